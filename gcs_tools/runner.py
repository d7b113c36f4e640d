"""The `gcs fly` runner: a scenario's steps flown against a vehicle, over MAVLink only.

Two vehicles:

- ``InProcessVehicle``: the runner builds its own vehicle (sitl.simulation.InProcessSim) and
  steps it itself, one lockstep exchange (2 ms of simulated time) per tick. Its MAVLink server
  has one link, a ``MemoryLink``: what the runner sends is read by the server at the next
  exchange and what the server sends is read by the runner after that exchange, with no
  socket and no thread in between. Every command therefore reaches the vehicle at a defined
  simulated time, so the same scenario and seed give the same ``truth.csv`` byte for byte,
  however loaded the machine is. The sim object is used only to advance time, to write
  ``truth.csv`` and to apply ``disturb`` steps (world events); the runner reads the vehicle's
  state only from MAVLink messages.
- ``ConnectedVehicle``: a vehicle already running (``--connect URL``), flown in its own time
  (the time_boot_ms of its messages); not deterministic, since the wall clock decides when a
  command arrives.

Times in this module are simulated seconds of the vehicle; units SI, angles in degrees.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Protocol, TextIO

from gcs_tools.connection import (
    FAILURE_TYPES,
    FAILURE_UNITS,
    GCS_COMPONENT_ID,
    GCS_SYSTEM_ID,
    LANDED_STATES,
    GcsError,
    Telemetry,
    distance_m,
    euler_to_quaternion,
    mavlink,
    mission_result_name,
    result_name,
)
from gcs_tools.missionfiles import GLOBAL_FRAMES, MissionItem
from gcs_tools.scenario import (
    SYSTEM_STATUS_NAMES,
    ArmStep,
    AttitudeStep,
    CommandStep,
    DisturbStep,
    ExpectStep,
    FailStep,
    GotoStep,
    HeartbeatStep,
    LandStep,
    MissionStep,
    ModeStep,
    ParamStep,
    RtlStep,
    Scenario,
    ScenarioError,
    Step,
    TakeoffStep,
    VehicleSpec,
    WaitStep,
)

if TYPE_CHECKING:
    from sitl.simulation import InProcessSim

RETRY_S = 1.0
"""A command without an ACCEPTED answer is sent again after this long [s]."""

HEARTBEAT_PERIOD_S = 1.0
"""The runner's GCS heartbeat period [s] (MAV_TYPE_GCS, system 255)."""

CONNECT_TIMEOUT_S = 5.0
"""How long the runner waits for the vehicle's first heartbeat [s]."""

#: The streams the runner asks for at the start (message id -> interval [us]): the fields of
#: the checks at a useful resolution, at a cost the firmware does not notice.
STREAM_INTERVALS_US: dict[int, int] = {
    mavlink.MAVLINK_MSG_ID_ATTITUDE: 40_000,  # 25 Hz
    mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 100_000,  # 10 Hz
    mavlink.MAVLINK_MSG_ID_VFR_HUD: 100_000,
    mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 200_000,
    mavlink.MAVLINK_MSG_ID_SYS_STATUS: 500_000,
    mavlink.MAVLINK_MSG_ID_MISSION_CURRENT: 500_000,
}

PASS, FAIL, ERROR, SKIPPED = "pass", "fail", "error", "skipped"


# --- telemetry ---------------------------------------------------------------------------


class FlightTelemetry(Telemetry):
    """gcs_tools.connection.Telemetry plus the body rates [deg/s] and MISSION_CURRENT.seq,
    and ``value(field)``: a scenario field's current value (None until its message came)."""

    def __init__(self) -> None:
        super().__init__()
        self.rates_dps: tuple[float, float, float] | None = None
        self.mission_seq: int | None = None

    def _on_ATTITUDE(self, msg, now: float) -> None:
        super()._on_ATTITUDE(msg, now)
        self.rates_dps = (math.degrees(msg.rollspeed), math.degrees(msg.pitchspeed),
                          math.degrees(msg.yawspeed))

    def _on_MISSION_CURRENT(self, msg, now: float) -> None:
        self.mission_seq = msg.seq

    def value(self, name: str) -> float | bool | str | None:
        """The current value of scenario field ``name`` (gcs_tools.scenario.FIELDS)."""
        if name == "distance_to_home":
            if self.home is None or self.lat_deg is None or self.lon_deg is None:
                return None
            return distance_m(self.home[0], self.home[1], self.lat_deg, self.lon_deg)
        if name in ("rollspeed", "pitchspeed", "yawspeed"):
            if self.rates_dps is None:
                return None
            return self.rates_dps[("rollspeed", "pitchspeed", "yawspeed").index(name)]
        if name == "landed":
            return None if self.landed_state is None else self.landed_state == 1
        if name == "landed_state":
            return None if self.landed_state is None else LANDED_STATES.get(
                self.landed_state, str(self.landed_state))
        if name == "mode":
            return self.mode_name
        if name == "system_status":
            return None if self.system_status is None else SYSTEM_STATUS_NAMES.get(
                self.system_status, str(self.system_status))
        attribute = _TELEMETRY_ATTRIBUTES[name]
        return getattr(self, attribute)


_TELEMETRY_ATTRIBUTES = {
    "relative_alt": "relative_alt_m", "alt": "alt_msl_m", "lat": "lat_deg", "lon": "lon_deg",
    "roll": "roll_deg", "pitch": "pitch_deg", "yaw": "yaw_deg", "heading": "heading_deg",
    "groundspeed": "groundspeed_mps", "climb": "climb_mps", "battery_voltage": "battery_v",
    "battery_current": "battery_a", "battery_remaining": "battery_pct",
    "satellites": "satellites", "gps_fix": "gps_fix", "mission_seq": "mission_seq",
    "armed": "armed",
}


# --- vehicles ----------------------------------------------------------------------------


class FlightVehicle(Protocol):
    """What the runner flies: a MAVLink packer to it, its clock, and one tick at a time."""

    mav: object  # a pymavlink MAVLink whose *_send methods reach the vehicle

    @property
    def now_s(self) -> float: ...

    def advance(self) -> list: ...

    def disturb(self, step: DisturbStep) -> None: ...

    def close(self) -> None: ...


class MemoryLink:
    """A MAVLink link of the in-process vehicle's server with the runner as its one peer.

    Server side (the firmware_emul.mavlink.links interface): ``receive``, ``send_to``,
    ``broadcast``, ``closed_peers``, ``close``. Runner side: ``write`` (the file of the
    runner's pymavlink packer) and ``take`` (everything the server sent since the last take).
    """

    name = "memory"
    PEER = "gcs-fly"

    def __init__(self) -> None:
        self._inbox: list[bytes] = []
        self._outbox = bytearray()

    def receive(self, now_us: int) -> list[tuple[str, bytes]]:
        if not self._inbox:
            return []
        data = b"".join(self._inbox)
        self._inbox.clear()
        return [(self.PEER, data)]

    def send_to(self, peer: object, data: bytes) -> None:
        self._outbox += data

    def broadcast(self, data: bytes, now_us: int) -> None:
        self._outbox += data

    def closed_peers(self) -> list[str]:
        return []

    def close(self) -> None:
        self._inbox.clear()

    def write(self, data: bytes) -> None:
        """Bytes from the runner to the vehicle (read at the next server update)."""
        self._inbox.append(bytes(data))

    def take(self) -> bytes:
        """Bytes the vehicle sent since the previous take."""
        data = bytes(self._outbox)
        self._outbox.clear()
        return data


class SpeedupPacer:
    """Holds an in-process run to ``speedup`` simulated seconds per wall second by sleeping
    to absolute deadlines (delays do not accumulate); wall time never changes a result."""

    def __init__(self, speedup: float, clock: Callable[[], float] = time.monotonic,
                 sleep: Callable[[float], None] = time.sleep) -> None:
        if not (math.isfinite(speedup) and speedup > 0.0):
            raise ValueError(f"speedup must be a finite number > 0, got {speedup!r}")
        self.speedup = speedup
        self._clock = clock
        self._sleep = sleep
        self._wall0: float | None = None

    def __call__(self, t_s: float) -> None:
        if self._wall0 is None:
            self._wall0 = self._clock() - t_s / self.speedup
        delay = self._wall0 + t_s / self.speedup - self._clock()
        if delay > 0.0:
            self._sleep(delay)


def world_config_of(spec: VehicleSpec):
    """The sitl WorldConfig of a ``[vehicle]`` table (parsed by gcs_tools.scenario)."""
    from sitl.physics.world import ADDITIONS, WorldConfig

    return WorldConfig(
        dynamics=spec.dynamics, without=spec.without,
        additions=frozenset(ADDITIONS) if spec.additions is None else spec.additions,
        seed=spec.seed, home=spec.home, steady_wind_nwu=spec.steady_wind_nwu,
        turbulence_w20=spec.turbulence_w20_mps, gusts=spec.gusts, impulses=spec.impulses,
    )


def param_store_of(spec: VehicleSpec):
    """The firmware's parameters: defaults, then ``params_file``, then ``params``
    (ScenarioError naming a refused one)."""
    from firmware_emul.vehicle.param_defs import default_store
    from firmware_emul.vehicle.params import ParamError

    store = default_store()
    try:
        if spec.params_file is not None:
            store.load(spec.params_file)
        store.set_many(dict(spec.params))
    except ParamError as exc:
        raise ScenarioError(f"[vehicle] params: {exc}") from None
    return store


class InProcessVehicle:
    """The runner's own vehicle, stepped in lockstep (see the module docstring).

    Args:
        spec: the scenario's ``[vehicle]`` table.
        log_dir: where ``truth.csv`` (sitl.physics.process's columns and row format, every
            10 ms), ``flight.tlog`` and the firmware's onboard DataFlash logs
            (``logs/NNNNNNNN.BIN``) go; None writes nothing.
        pace: called with the simulated time [s] after every exchange (a SpeedupPacer, or
            None for as fast as possible).
        on_exchange: called with the InProcessSim after every exchange (e.g. the flight
            metrics of `gcs sweep`, gcs_tools.metrics.FlightRecorder); it must only read.
    """

    def __init__(self, spec: VehicleSpec, log_dir: str | Path | None = None,
                 pace: Callable[[float], None] | None = None,
                 on_exchange: Callable[[InProcessSim], None] | None = None) -> None:
        from firmware_emul.mavlink.dialect import mavlink2
        from sitl.physics.process import TRUTH_COLUMNS, TRUTH_PERIOD_US, truth_row
        from sitl.simulation import InProcessSim

        self.link = MemoryLink()
        self.sim = InProcessSim(world=world_config_of(spec), params=param_store_of(spec),
                                mavlink_links=[self.link], log_dir=log_dir,
                                dataflash_dir=Path(log_dir) / "logs" if log_dir else None)
        self.mav = mavlink2.MAVLink(self.link, srcSystem=GCS_SYSTEM_ID,
                                    srcComponent=GCS_COMPONENT_ID)
        self._parser = mavlink2.MAVLink(None, srcSystem=GCS_SYSTEM_ID,
                                        srcComponent=GCS_COMPONENT_ID)
        self._parser.robust_parsing = True
        self._pace = pace
        self._on_exchange = on_exchange
        self._truth: TextIO | None = None
        self.truth_row = truth_row
        self._truth_period_us = TRUTH_PERIOD_US
        self._next_row_us = 0
        if log_dir is not None:
            Path(log_dir).mkdir(parents=True, exist_ok=True)
            self._truth = open(Path(log_dir) / "truth.csv", "w", newline="")  # noqa: SIM115
            self._truth.write(",".join(TRUTH_COLUMNS) + "\n")
            self._truth.write(truth_row(self.sim.world))
            self._next_row_us = TRUTH_PERIOD_US

    @property
    def now_s(self) -> float:
        return self.sim.t_us / 1e6

    def advance(self) -> list:
        """One lockstep exchange; the messages the vehicle sent during it."""
        sim = self.sim
        sim.loop.exchange()
        t_us = sim.t_us
        if self._truth is not None and t_us >= self._next_row_us:
            self._truth.write(self.truth_row(sim.world))
            while self._next_row_us <= t_us:
                self._next_row_us += self._truth_period_us
        if self._on_exchange is not None:
            self._on_exchange(sim)
        if self._pace is not None:
            self._pace(t_us / 1e6)
        data = self.link.take()
        if not data:
            return []
        return [m for m in self._parser.parse_buffer(data) or [] if m.get_type() != "BAD_DATA"]

    def disturb(self, step: DisturbStep) -> None:
        """Start the step's impulse or gust now, in the world (a world event, not MAVLink;
        sitl.physics.world.World.add_impulse / add_gust switch the addition on if it was off)."""
        from sitl.physics.disturbances import Impulse
        from sitl.physics.wind import DiscreteGust, steady_wind

        world = self.sim.world
        start = world.time_s
        if step.gust_speed_mps is None:
            world.add_impulse(Impulse(start, step.duration_s, step.force_n, step.torque_nm))
        else:
            world.add_gust(DiscreteGust(start, step.duration_s, steady_wind(
                step.gust_speed_mps, step.gust_from_deg, step.gust_vertical_mps)))

    def close(self) -> None:
        if self._truth is not None:
            self._truth.close()
            self._truth = None
        self.sim.close()


class ConnectedVehicle:
    """A vehicle already running, reached by a pymavlink URL (``tcp:127.0.0.1:5760``,
    ``udpin:127.0.0.1:14550`` ...). Its clock is the newest time_boot_ms it sent; with
    ``log_dir`` the messages received are logged to ``flight.tlog`` (wall-clock stamps).

    Raises GcsError when no heartbeat comes within ``timeout_s`` [s, wall].
    """

    SILENCE_S = 5.0  #: no message for this long [s, wall] ends the flight

    def __init__(self, url: str, log_dir: str | Path | None = None,
                 timeout_s: float = 10.0) -> None:
        from gcs_tools.connection import connect

        self._vehicle = connect(url, timeout=timeout_s)
        self.master = self._vehicle.master
        self.mav = self.master.mav
        self.target = self._vehicle.target_system
        if log_dir is not None:
            Path(log_dir).mkdir(parents=True, exist_ok=True)
            self.master.setup_logfile(str(Path(log_dir) / "flight.tlog"), mode="wb")
        self._now_s = 0.0
        self._last_heard = time.monotonic()

    @property
    def now_s(self) -> float:
        return self._now_s

    def advance(self) -> list:
        """The messages that came within about 5 ms of wall time."""
        messages = []
        msg = self.master.recv_match(blocking=True, timeout=0.005)
        while msg is not None:
            if msg.get_type() != "BAD_DATA" and msg.get_srcSystem() == self.target:
                messages.append(msg)
                boot_ms = getattr(msg, "time_boot_ms", None)
                if boot_ms is not None:
                    self._now_s = max(self._now_s, boot_ms / 1000.0)
            msg = self.master.recv_match(blocking=False)
        wall = time.monotonic()
        if messages:
            self._last_heard = wall
        elif wall - self._last_heard > self.SILENCE_S:
            raise GcsError(f"the vehicle has been silent for {self.SILENCE_S:g} s")
        return messages

    def disturb(self, step: DisturbStep) -> None:
        raise ScenarioError(f"step {step.index} (disturb) needs the vehicle gcs fly starts "
                            f"itself, not --connect")

    def close(self) -> None:
        if self.master.logfile is not None:
            self.master.logfile.close()
        self.master.close()


# --- results -----------------------------------------------------------------------------


@dataclass(frozen=True)
class StepResult:
    """How one step went: outcome (pass, fail, error, skipped), simulated start and end [s],
    and what was measured or went wrong.

    ``measured`` is a check's value (None for other steps and before the field's message
    came): the value when it was tested; with ``within`` alone the value that satisfied it, or
    the closest one; with ``for`` the worst value of the window (for ``between``, the one
    nearest to or farthest outside an edge of the band; otherwise the first one that was not
    equal, else the last).
    """

    step: Step
    outcome: str
    start_s: float
    end_s: float
    message: str
    measured: float | bool | str | None = None

    @property
    def is_check(self) -> bool:
        return isinstance(self.step, ExpectStep)


@dataclass(frozen=True)
class FlightResult:
    """A flown scenario: every step's result, simulated and wall duration [s]."""

    scenario: Scenario
    results: tuple[StepResult, ...]
    sim_s: float
    wall_s: float

    @property
    def ok(self) -> bool:
        return all(r.outcome == PASS for r in self.results)

    def count(self, outcome: str) -> int:
        return sum(r.outcome == outcome for r in self.results)


class _StepFailed(Exception):
    """A command step that could not be done (its message says why)."""


class _ScenarioTimeout(Exception):
    """The scenario's overall time limit passed."""


# --- the runner --------------------------------------------------------------------------


def _fmt(value: object) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return f"{value:.3f}"
    return str(value)


class FlightRunner:
    """Fly ``scenario`` against ``vehicle``; ``run()`` returns the FlightResult.

    ``progress``: where a line per finished step goes (None: nowhere).
    """

    def __init__(self, scenario: Scenario, vehicle: FlightVehicle,
                 progress: TextIO | None = None) -> None:
        self.scenario = scenario
        self.vehicle = vehicle
        self.telemetry = FlightTelemetry()
        self.target: int | None = None
        self._progress = progress
        self._heartbeat_on = True
        self._next_heartbeat_s = 0.0
        self._received: list = []
        self._deadline_s = math.inf

    # -- time ----------------------------------------------------------------------------

    @property
    def now_s(self) -> float:
        return self.vehicle.now_s

    def _tick(self) -> None:
        """Send the heartbeat when due, advance the vehicle one tick, take its messages."""
        now = self.vehicle.now_s
        if self._heartbeat_on and now >= self._next_heartbeat_s:
            self.vehicle.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID,
                                            0, 0, mavlink.MAV_STATE_ACTIVE)
            self._next_heartbeat_s = now + HEARTBEAT_PERIOD_S
        messages = self.vehicle.advance()
        now = self.vehicle.now_s
        received = []
        for msg in messages:
            if self.target is None:
                if (msg.get_type() == "HEARTBEAT" and msg.get_srcComponent() == 1
                        and msg.autopilot != mavlink.MAV_AUTOPILOT_INVALID):
                    self.target = msg.get_srcSystem()
                else:
                    continue
            if msg.get_srcSystem() == self.target and msg.get_srcComponent() == 1:
                self.telemetry.update(msg, now)
                received.append(msg)
        self._received = received
        if now > self._deadline_s:
            raise _ScenarioTimeout()

    def _wait_for(self, predicate: Callable[[object], bool], seconds: float):
        """Tick until a message of the vehicle matches (returned) or ``seconds`` pass (None).
        Only messages of the ticks after the call count: an answer to something sent just
        before cannot have come earlier."""
        end = self.now_s + seconds
        while self.now_s < end - 1e-9:
            self._tick()
            for msg in self._received:
                if predicate(msg):
                    return msg
        return None

    def _run_for(self, seconds: float) -> None:
        end = self.now_s + seconds
        while self.now_s < end - 1e-9:
            self._tick()

    # -- the flight ----------------------------------------------------------------------

    def run(self) -> FlightResult:
        wall0 = time.monotonic()
        start_s = self.now_s
        self._deadline_s = start_s + self.scenario.timeout_s
        results: list[StepResult] = []
        steps = list(self.scenario.steps)
        stopped: str | None = None
        try:
            self._connect()
        except (_StepFailed, GcsError) as exc:
            stopped = f"not started: {exc}"
        except _ScenarioTimeout:
            stopped = "not started: scenario timeout"
        for step in steps:
            if stopped is not None:
                results.append(StepResult(step, SKIPPED, self.now_s, self.now_s, stopped))
                continue
            t0 = self.now_s
            measured: float | bool | str | None = None
            try:
                outcome, message, measured = self._do(step)
            except _StepFailed as exc:
                outcome, message = ERROR, str(exc)
                stopped = f"skipped after step {step.index} failed"
            except _ScenarioTimeout:
                outcome = ERROR
                message = f"scenario timeout: {self.scenario.timeout_s:g} s reached"
                stopped = "skipped after the scenario timeout"
            except GcsError as exc:
                outcome, message = ERROR, str(exc)
                stopped = f"skipped: {exc}"
            result = StepResult(step, outcome, t0, self.now_s, message, measured)
            results.append(result)
            if self._progress is not None:
                print(f"  [{self.now_s:8.3f} s] {outcome.upper():5} {step.label}"
                      + (f": {message}" if message else ""), file=self._progress, flush=True)
        return FlightResult(self.scenario, tuple(results), self.now_s - start_s,
                            time.monotonic() - wall0)

    def _connect(self) -> None:
        """Wait for the vehicle's heartbeat, then ask for the streams the checks read."""
        end = self.now_s + CONNECT_TIMEOUT_S
        while self.target is None:
            if self.now_s >= end:
                raise _StepFailed(f"no heartbeat from the vehicle within {CONNECT_TIMEOUT_S:g} s")
            self._tick()
        for message_id, interval_us in STREAM_INTERVALS_US.items():
            self._command(f"SET_MESSAGE_INTERVAL {message_id}",
                          mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, (message_id, interval_us),
                          CONNECT_TIMEOUT_S)

    def _do(self, step: Step) -> tuple[str, str, float | bool | str | None]:
        """Run one step: (outcome, message, the measured value of a check or None)."""
        if isinstance(step, ExpectStep):
            return self._expect(step)
        if isinstance(step, WaitStep):
            self._run_for(step.seconds)
            return PASS, "", None
        if isinstance(step, AttitudeStep):
            return (*self._attitude(step), None)
        if isinstance(step, DisturbStep):
            self.vehicle.disturb(step)
            return PASS, f"started at t = {self.now_s:.3f} s", None
        if isinstance(step, HeartbeatStep):
            self._heartbeat_on = step.on
            self._next_heartbeat_s = self.now_s
            return PASS, "", None
        if isinstance(step, CommandStep):
            return PASS, self._command_step(step), None
        raise ScenarioError(f"step {step.index}: no way to run {type(step).__name__}")

    # -- commands ------------------------------------------------------------------------

    def _command(self, what: str, command: int, params: tuple[float, ...], timeout_s: float,
                 frame: int | None = None) -> str:
        """Send a command (COMMAND_INT in ``frame`` when given: params 5, 6 are lat, lon
        [deg]) every RETRY_S until it is ACCEPTED; _StepFailed after ``timeout_s``."""
        p = [float(v) for v in params] + [0.0] * (7 - len(params))
        start = self.now_s
        end = start + timeout_s
        last = "no COMMAND_ACK"
        while True:
            if frame is None:
                self.vehicle.mav.command_long_send(self.target, 1, command, 0, *p)
            else:
                self.vehicle.mav.command_int_send(
                    self.target, 1, frame, command, 0, 0, p[0], p[1], p[2], p[3],
                    round(p[4] * 1e7), round(p[5] * 1e7), p[6])
            sent = self.now_s
            ack = self._wait_for(
                lambda m: m.get_type() == "COMMAND_ACK" and m.command == command
                and m.result != mavlink.MAV_RESULT_IN_PROGRESS,
                min(RETRY_S, max(0.0, end - self.now_s)))
            if ack is not None and ack.result == mavlink.MAV_RESULT_ACCEPTED:
                return f"accepted at t = {self.now_s:.3f} s"
            if ack is not None:
                last = result_name(ack.result)
            if self.now_s >= end:
                self._run_for(0.1)  # the STATUSTEXT that explains a refusal follows the ACK
                texts = self.telemetry.texts_since(start)
                reason = f" ({'; '.join(texts[-3:])})" if texts else ""
                raise _StepFailed(f"{what}: {last} after {timeout_s:g} s{reason}")
            self._run_for(max(0.0, sent + RETRY_S - self.now_s))

    def _command_step(self, step: CommandStep) -> str:
        t = step.timeout_s
        if isinstance(step, ModeStep):
            return self._command(f"mode {step.mode}", mavlink.MAV_CMD_DO_SET_MODE,
                                 (mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, step.number), t)
        if isinstance(step, ArmStep):
            return self._command("arm" if step.arm else "disarm",
                                 mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (1 if step.arm else 0,), t)
        if isinstance(step, TakeoffStep):
            return self._command(f"takeoff to {step.alt_m:g} m", mavlink.MAV_CMD_NAV_TAKEOFF,
                                 (0, 0, 0, math.nan, 0, 0, step.alt_m), t)
        if isinstance(step, LandStep):
            return self._command("land", mavlink.MAV_CMD_NAV_LAND, (0, 0, 0, math.nan), t)
        if isinstance(step, RtlStep):
            return self._command("RTL", mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH, (), t)
        if isinstance(step, GotoStep):
            lat, lon = self._goto_point(step)
            return self._command(
                f"goto {lat:.7f} {lon:.7f} {step.alt_m:g} m", mavlink.MAV_CMD_DO_REPOSITION,
                (-1, mavlink.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE, 0, math.nan, lat, lon,
                 step.alt_m), t, frame=mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT)
        if isinstance(step, ParamStep):
            return "; ".join(self._param_set(name, value, t) for name, value in step.values)
        if isinstance(step, FailStep):
            return self._command(
                f"fail {step.unit} {step.failure_type}", mavlink.MAV_CMD_INJECT_FAILURE,
                (FAILURE_UNITS[step.unit], FAILURE_TYPES[step.failure_type], step.instance), t)
        if isinstance(step, MissionStep):
            return self._mission_upload(step)
        raise ScenarioError(f"step {step.index}: no way to run {type(step).__name__}")

    def _goto_point(self, step: GotoStep) -> tuple[float, float]:
        if step.lat_deg is not None and step.lon_deg is not None:
            return step.lat_deg, step.lon_deg
        from sitl.geodesy import Home, nwu_to_geodetic

        if self.telemetry.home is None:
            self._wait_for(lambda m: m.get_type() == "HOME_POSITION", step.timeout_s)
        if self.telemetry.home is None:
            raise _StepFailed(f"goto: no HOME_POSITION within {step.timeout_s:g} s")
        lat0, lon0, alt0 = self.telemetry.home
        lat, lon, _ = nwu_to_geodetic(Home(lat0, lon0, alt0), (step.north_m, -step.east_m, 0.0))
        return lat, lon

    def _param_set(self, name: str, value: float, timeout_s: float) -> str:
        def echo(m) -> bool:
            if m.get_type() != "PARAM_VALUE":
                return False
            pid = m.param_id if isinstance(m.param_id, str) else m.param_id.decode()
            return pid.rstrip("\0") == name

        start = self.now_s
        end = start + timeout_s
        current = None
        while current is None and self.now_s < end:
            self.vehicle.mav.param_request_read_send(self.target, 1, name.encode(), -1)
            current = self._wait_for(echo, min(RETRY_S, end - self.now_s))
        if current is None:
            raise _StepFailed(f"param {name}: no such parameter on the vehicle (no PARAM_VALUE "
                              f"within {timeout_s:g} s)")
        answer = None
        while answer is None and self.now_s < end:
            self.vehicle.mav.param_set_send(self.target, 1, name.encode(), value,
                                            current.param_type)
            answer = self._wait_for(echo, min(RETRY_S, end - self.now_s))
        if answer is None:
            raise _StepFailed(f"param {name}: no PARAM_VALUE echo within {timeout_s:g} s")
        if not math.isclose(answer.param_value, value, rel_tol=1e-6, abs_tol=1e-6):
            self._run_for(0.1)
            texts = self.telemetry.texts_since(start)
            raise _StepFailed(f"param {name} = {value:g} refused, kept {answer.param_value:g}"
                              + (f" ({'; '.join(texts[-2:])})" if texts else ""))
        return f"{name} = {answer.param_value:g}"

    def _mission_upload(self, step: MissionStep) -> str:
        items = step.items
        mav = self.vehicle.mav
        count = len(items)
        end = self.now_s + step.timeout_s
        kinds = ("MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK")
        mav.mission_count_send(self.target, 1, count, 0)
        resend: int | None = None
        last_seq = -1
        while True:
            if self.now_s >= end:
                raise _StepFailed(f"mission upload stalled after item {last_seq} of {count} "
                                  f"({step.timeout_s:g} s)")
            msg = self._wait_for(lambda m: m.get_type() in kinds
                                 and getattr(m, "mission_type", 0) == 0, RETRY_S)
            if msg is None:
                if resend is None:
                    mav.mission_count_send(self.target, 1, count, 0)
                else:
                    self._send_item(resend, items[resend])
                continue
            if msg.get_type() == "MISSION_ACK":
                if msg.type != mavlink.MAV_MISSION_ACCEPTED:
                    raise _StepFailed(f"mission upload refused at item {last_seq}: "
                                      f"{mission_result_name(msg.type)}")
                return f"{count} items uploaded ({step.path.name})"
            if 0 <= msg.seq < count:
                self._send_item(msg.seq, items[msg.seq])
                resend = msg.seq
                last_seq = max(last_seq, msg.seq)

    def _send_item(self, seq: int, item: MissionItem) -> None:
        scale = 1e7 if item.frame in GLOBAL_FRAMES else 1e4
        self.vehicle.mav.mission_item_int_send(
            self.target, 1, seq, item.frame, item.command, item.current, item.autocontinue,
            item.param1, item.param2, item.param3, item.param4, round(item.x * scale),
            round(item.y * scale), item.z, 0)

    # -- setpoints and checks ------------------------------------------------------------

    def _attitude(self, step: AttitudeStep) -> tuple[str, str]:
        q = euler_to_quaternion(step.roll_deg, step.pitch_deg, step.yaw_deg)
        ignore_rates = (mavlink.ATTITUDE_TARGET_TYPEMASK_BODY_ROLL_RATE_IGNORE
                        | mavlink.ATTITUDE_TARGET_TYPEMASK_BODY_PITCH_RATE_IGNORE
                        | mavlink.ATTITUDE_TARGET_TYPEMASK_BODY_YAW_RATE_IGNORE)
        start = self.now_s
        period = 1.0 / AttitudeStep.RATE_HZ
        sends = 0
        while self.now_s < start + step.seconds - 1e-9:
            if self.now_s >= start + sends * period - 1e-9:
                self.vehicle.mav.set_attitude_target_send(
                    int(self.now_s * 1000) & 0xFFFFFFFF, self.target, 1, ignore_rates, q,
                    0.0, 0.0, 0.0, step.thrust)
                sends += 1
            self._tick()
        return PASS, f"{sends} SET_ATTITUDE_TARGET at {AttitudeStep.RATE_HZ:g} Hz"

    def _expect(self, step: ExpectStep) -> tuple[str, str, float | bool | str | None]:
        def satisfied(value: object) -> bool:
            if value is None:
                return False
            if step.between is not None:
                return step.between[0] <= value <= step.between[1]  # type: ignore[operator]
            return value == step.equals

        want = (f"in [{_fmt(step.between[0])}, {_fmt(step.between[1])}]"
                if step.between is not None else f"== {_fmt(step.equals)}")
        field = step.field
        value = self.telemetry.value(field)
        if step.within_s is not None:
            end = self.now_s + step.within_s
            closest = value
            while not satisfied(value):
                if self.now_s >= end:
                    return FAIL, (f"{field} not {want} within {step.within_s:g} s: last "
                                  f"{_fmt(value)}" + self._closest_text(step, closest)), \
                        closest if step.between is not None else value
                self._tick()
                value = self.telemetry.value(field)
                closest = self._closer(step, closest, value)
        if step.hold_s is None:
            if satisfied(value):
                return PASS, f"{field} = {_fmt(value)} at t = {self.now_s:.3f} s", value
            return FAIL, f"{field} = {_fmt(value)}, not {want}, at t = {self.now_s:.3f} s", value
        start = self.now_s
        end = start + step.hold_s
        first_bad: tuple[float, object] | None = None
        low = high = value if isinstance(value, float | int) and value is not None \
            and not isinstance(value, bool) else None
        while True:
            if not satisfied(value) and first_bad is None:
                first_bad = (self.now_s, value)
            if low is not None and isinstance(value, float | int):
                low, high = min(low, value), max(high, value)
            if self.now_s >= end - 1e-9:
                break
            self._tick()
            value = self.telemetry.value(field)
        span = f" (range {_fmt(low)} .. {_fmt(high)})" if low is not None else ""
        worst: float | bool | str | None = value if first_bad is None else first_bad[1]
        if step.between is not None and low is not None and high is not None:
            lo, hi = step.between
            worst = low if min(low - lo, hi - low) <= min(high - lo, hi - high) else high
        if first_bad is None:
            return PASS, f"{field} {want} for {step.hold_s:g} s{span}", worst
        return FAIL, (f"{field} = {_fmt(first_bad[1])} at t = {first_bad[0]:.3f} s, not {want} "
                      f"(held {first_bad[0] - start:.3f} of {step.hold_s:g} s){span}"), worst

    @staticmethod
    def _closer(step: ExpectStep, best: object, value: object) -> object:
        if step.between is None or value is None or isinstance(value, bool | str):
            return value if best is None else best
        if best is None:
            return value
        lo, hi = step.between

        def gap(v: float) -> float:
            return max(lo - v, v - hi, 0.0)

        return value if gap(value) < gap(best) else best  # type: ignore[arg-type]

    @staticmethod
    def _closest_text(step: ExpectStep, closest: object) -> str:
        if step.between is None or closest is None or isinstance(closest, bool | str):
            return ""
        return f", closest {_fmt(closest)}"


def fly(scenario: Scenario, connect: str | None = None, log_dir: str | Path | None = None,
        progress: TextIO | None = None, pace: Callable[[float], None] | None = None,
        seed: int | None = None,
        on_exchange: Callable[[InProcessSim], None] | None = None) -> FlightResult:
    """Fly one scenario: on its own in-process vehicle (``connect`` None; ``pace`` default
    from ``[vehicle] speedup``; ``seed`` overrides ``[vehicle] seed``; ``on_exchange`` sees
    the sim after every exchange) or on the vehicle at URL ``connect``. ``log_dir`` keeps
    truth.csv (in-process only) and flight.tlog."""
    vehicle: FlightVehicle
    if connect is None:
        spec = scenario.vehicle if seed is None else replace(scenario.vehicle, seed=seed)
        if pace is None and spec.speedup is not None:
            pace = SpeedupPacer(spec.speedup)
        vehicle = InProcessVehicle(spec, log_dir, pace, on_exchange)
    else:
        for step in scenario.steps:
            if isinstance(step, DisturbStep):
                vehicle_error = (f"step {step.index} (disturb) needs the vehicle gcs fly starts "
                                 f"itself; --connect cannot push a running world")
                raise ScenarioError(vehicle_error)
        vehicle = ConnectedVehicle(connect, log_dir)
    try:
        return FlightRunner(scenario, vehicle, progress).run()
    finally:
        vehicle.close()
