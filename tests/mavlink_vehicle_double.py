"""A test double of VehicleApi for the MAVLink layer's tests: it records every call, refuses
what a test tells it to refuse, and flags any non-finite float it is given."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

from firmware_emul.vehicle.param_storage import ParamStorage
from firmware_emul.vehicle_api import (
    ACCEPTED,
    CommandOutcome,
    MissionItem,
    Result,
    SensorHealth,
    Telemetry,
)
from sitl.samples import BaroSample, GpsSample, ImuSample, MagSample, TruthSample

OK3 = (True, True, True)


def default_telemetry(t_us: int = 0) -> Telemetry:
    """A vehicle on the ground near Warsaw, disarmed, in STABILIZE, everything healthy."""
    return Telemetry(
        t_us=t_us, armed=False, custom_mode=0, system_status=3, landed_state=1,
        roll=0.01, pitch=-0.02, yaw=1.5, rollspeed=0.0, pitchspeed=0.0, yawspeed=0.0,
        quaternion=(1.0, 0.0, 0.0, 0.0), attitude_valid=True,
        lat_deg=52.2297, lon_deg=21.0122, alt_msl_m=110.0, relative_alt_m=0.0,
        position_ned=(0.0, 0.0, 0.0), velocity_ned=(0.0, 0.0, 0.0), position_valid=True,
        heading_deg=86.0, groundspeed=0.0, climb_rate=0.0, throttle_pct=0,
        battery_voltage_v=16.8, battery_current_a=0.5, battery_consumed_mah=0.0,
        battery_remaining_pct=100,
        health=SensorHealth(OK3, OK3, OK3, OK3, OK3, OK3, OK3, OK3, prearm_ok=True),
        motors=(0.0, 0.0, 0.0, 0.0), home=(52.2297, 21.0122, 110.0),
        origin=(52.2297, 21.0122, 110.0),
        imu=ImuSample(t_us, (0.0, 0.0, 0.0), (0.0, 0.0, -9.80665), 25.0),
        mag=MagSample(t_us, (0.2, 0.0, 0.4)), baro=BaroSample(t_us, 100_000.0, 25.0),
        gps=GpsSample(t_us, 52.2297, 21.0122, 110.0, (0.0, 0.0, 0.0), 3, 12, 1.0, 1.5, 0.2),
        mission_current=0, wp_distance_m=0.0, nav_bearing_deg=0.0, target_bearing_deg=0.0,
        alt_error_m=0.0, rc_channels=(1500, 1500, 1000, 1500, 0, 0, 0, 0), ekf_flags=0x3FF,
        estimator_variances=(0.1, 0.1, 0.1, 0.1, 0.0),
        truth=TruthSample(t_us, 0.01, -0.02, 1.5, (0.0, 0.0, 0.0), 52.2297, 21.0122, 110.0,
                          (0.0, 0.0, 0.0)),
    )


def _floats(values: object) -> list[float]:
    found: list[float] = []
    if isinstance(values, float):
        found.append(values)
    elif isinstance(values, (tuple, list)):
        for v in values:
            found += _floats(v)
    elif isinstance(values, MissionItem):
        found += [values.param1, values.param2, values.param3, values.param4, values.z]
    return found


@dataclass
class VehicleDouble:
    """Records calls as (name, args); ``refuse[name]`` makes that command return the outcome."""

    sysid: int = 1
    state: Telemetry = field(default_factory=default_telemetry)
    calls: list[tuple[str, tuple]] = field(default_factory=list)
    refuse: dict[str, CommandOutcome] = field(default_factory=dict)
    non_finite: list[tuple[str, tuple]] = field(default_factory=list)
    texts: list[tuple[int, str]] = field(default_factory=list)
    missions: dict[int, list[MissionItem]] = field(default_factory=lambda: {0: [], 1: [], 2: []})
    telemetry_builds: int = 0

    def _record(self, name: str, *args: object) -> CommandOutcome:
        self.calls.append((name, args))
        if any(not math.isfinite(v) for v in _floats(list(args))):
            self.non_finite.append((name, args))
        return self.refuse.get(name, ACCEPTED)

    def called(self, name: str) -> list[tuple]:
        return [args for n, args in self.calls if n == name]

    def telemetry(self) -> Telemetry:
        self.telemetry_builds += 1
        return self.state

    def statustexts(self) -> list[tuple[int, str]]:
        texts, self.texts = self.texts, []
        return texts

    def arm(self, force: bool = False) -> CommandOutcome:
        outcome = self._record("arm", force)
        if outcome.ok:
            self.state = replace(self.state, armed=True)
        return outcome

    def disarm(self, force: bool = False) -> CommandOutcome:
        outcome = self._record("disarm", force)
        if outcome.ok:
            self.state = replace(self.state, armed=False)
        return outcome

    def set_mode(self, custom_mode: int) -> CommandOutcome:
        outcome = self._record("set_mode", custom_mode)
        if outcome.ok:
            self.state = replace(self.state, custom_mode=custom_mode)
        return outcome

    def takeoff(self, altitude_m: float) -> CommandOutcome:
        return self._record("takeoff", altitude_m)

    def land(self) -> CommandOutcome:
        return self._record("land")

    def return_to_launch(self) -> CommandOutcome:
        return self._record("return_to_launch")

    def reposition(self, lat_deg: float, lon_deg: float, relative_alt_m: float,
                   change_mode: bool = False) -> CommandOutcome:
        if change_mode:
            return self._record("reposition", lat_deg, lon_deg, relative_alt_m, change_mode)
        return self._record("reposition", lat_deg, lon_deg, relative_alt_m)

    def condition_yaw(self, angle_deg: float, rate_dps: float, direction: int,
                      relative: bool) -> CommandOutcome:
        return self._record("condition_yaw", angle_deg, rate_dps, direction, relative)

    def set_roi(self, lat_deg: float | None, lon_deg: float | None) -> CommandOutcome:
        return self._record("set_roi", lat_deg, lon_deg)

    def start_landing_sequence(self) -> CommandOutcome:
        return self._record("start_landing_sequence")

    def set_position_target_ned(self, north_m: float, east_m: float, down_m: float,
                                yaw_rad: float | None = None) -> CommandOutcome:
        return self._record("set_position_target_ned", north_m, east_m, down_m, yaw_rad)

    def set_velocity_target_ned(self, v_north: float, v_east: float, v_down: float,
                                yaw_rad: float | None = None, body: bool = False):
        return self._record("set_velocity_target_ned", v_north, v_east, v_down, yaw_rad, body)

    def change_speed(self, speed_mps: float, speed_type: int = 1) -> CommandOutcome:
        return self._record("change_speed", speed_mps, speed_type)

    def set_attitude_target(self, quaternion: tuple[float, float, float, float] | None,
                            body_rates: tuple[float, float, float] | None,
                            thrust: float) -> CommandOutcome:
        return self._record("set_attitude_target", quaternion, body_rates, thrust)

    def manual_control(self, x: float, y: float, z: float, r: float) -> None:
        self._record("manual_control", x, y, z, r)

    def rc_override(self, channels: tuple[int, ...]) -> None:
        self._record("rc_override", channels)

    def set_home(self, lat_deg: float | None, lon_deg: float | None,
                 alt_msl_m: float | None) -> CommandOutcome:
        return self._record("set_home", lat_deg, lon_deg, alt_msl_m)

    def mission_start(self, first: int = 0) -> CommandOutcome:
        return self._record("mission_start", first)

    def set_mission(self, mission_type: int, items: list[MissionItem]) -> CommandOutcome:
        outcome = self._record("set_mission", mission_type, list(items))
        if outcome.ok:
            self.missions[mission_type] = list(items)
        return outcome

    def mission(self, mission_type: int) -> list[MissionItem]:
        return list(self.missions.get(mission_type, []))

    def set_mission_current(self, seq: int) -> CommandOutcome:
        outcome = self._record("set_mission_current", seq)
        if outcome.ok and seq >= len(self.missions[0]):
            return CommandOutcome(Result.DENIED, f"Mission: no item {seq}")
        if outcome.ok:
            self.state = replace(self.state, mission_current=seq)
        return outcome

    def gcs_heartbeat(self, sysid: int, t_us: int) -> None:
        self._record("gcs_heartbeat", sysid, t_us)

    def reboot(self) -> CommandOutcome:
        return self._record("reboot")


TICK_US = 2000
"""The firmware loop's period (500 Hz)."""


class Rig:
    """A server on loopback with one UDP out link pointed at a pymavlink client (``gcs``),
    driven in simulated time by ``step``/``run``; ``extra_links`` are added after it;
    ``dataflash_dir``: an onboard log directory served by the LOG_* protocol; ``udp_target``
    sends the link's telemetry elsewhere (a relay in front of the client)."""

    def __init__(self, extra_links: tuple = (), signing_key: bytes | None = None,
                 tlog_dir: str | None = None, key_file: str | None = None,
                 sysid: int = 1, dataflash_dir: str | None = None,
                 udp_target: tuple[str, int] | None = None,
                 param_storage: ParamStorage | None = None) -> None:
        from pymavlink import mavutil

        from firmware_emul.logger.onboard import OnboardLogger
        from firmware_emul.logger.storage import LogStorage
        from firmware_emul.mavlink.links import UdpOutLink
        from firmware_emul.mavlink.server import MavlinkServer
        from firmware_emul.mavlink.tlog import TlogWriter
        from firmware_emul.vehicle.param_defs import default_store

        self.gcs = mavutil.mavlink_connection("udpin:127.0.0.1:0", source_system=255,
                                              source_component=190, dialect="ardupilotmega")
        port = self.gcs.port.getsockname()[1]
        self.vehicle = VehicleDouble(sysid=sysid)
        self.params = default_store()
        self.link = UdpOutLink(target=udp_target or ("127.0.0.1", port))
        tlog = TlogWriter(tlog_dir) if tlog_dir is not None else None
        self.logs = (OnboardLogger(LogStorage(dataflash_dir), self.params)
                     if dataflash_dir is not None else None)
        self.server = MavlinkServer(self.vehicle, self.params, (self.link, *extra_links), sysid,
                                    tlog=tlog, signing_key=signing_key,
                                    signing_key_file=key_file, logs=self.logs,
                                    param_storage=param_storage)
        self.now_us = 0
        self.received: list = []
        self._consumed: set[int] = set()

    def step(self, ticks: int = 1) -> None:
        for _ in range(ticks):
            self.server.update(self.now_us)
            self.now_us += TICK_US

    def clear(self) -> None:
        """Forget every message received so far."""
        self.drain()
        self.received.clear()
        self._consumed.clear()
        self._consumed: set[int] = set()

    def run(self, ticks: int) -> None:
        """Step ``ticks`` ticks, collecting what the client receives into ``received`` (drained
        every 10 ticks so the client's socket buffer never overflows)."""
        for done in range(ticks):
            self.step()
            if done % 10 == 9:
                self.drain()
        self.drain()

    def drain(self, conn=None) -> list:
        """Every message waiting at the client, also appended to ``received``."""
        conn = conn or self.gcs
        got = []
        while True:
            message = conn.recv_match(blocking=False)
            if message is None:
                break
            got.append(message)
        if conn is self.gcs:
            self.received += got
        return got

    def run_until(self, predicate, max_ticks: int = 2000, conn=None) -> list:
        """Step until a message satisfies ``predicate``; the matching messages. Messages that
        arrived earlier and were not matched by an earlier call count too."""
        own = conn is None or conn is self.gcs
        for _ in range(max_ticks + 1):
            if own:
                self.drain()
                found = [i for i in range(len(self.received))
                         if i not in self._consumed and predicate(self.received[i])]
                if found:
                    self._consumed.update(found)
                    return [self.received[i] for i in found]
            else:
                matches = [m for m in self.drain(conn) if predicate(m)]
                if matches:
                    return matches
            self.step()
        raise AssertionError("no matching message within "
                             f"{max_ticks * TICK_US / 1e6:.1f} s of simulated time")

    def connect(self) -> None:
        """Run until the client has heard a HEARTBEAT (it then knows where to send)."""
        self.run_until(lambda m: m.get_type() == "HEARTBEAT")

    def close(self) -> None:
        self.server.close()
        self.gcs.close()
