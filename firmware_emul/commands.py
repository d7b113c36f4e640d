"""The commands of ``vehicle_api.VehicleApi``: what a GCS asks of the vehicle (arm, modes,
takeoff, GUIDED targets, heading, pilot input, home, missions, reboot), checked as ArduCopter
checks them and handed to the parts of the firmware that fly them.

``Firmware`` answers the MAVLink layer's calls with these; the failsafes and the land
detector use the same mode change and disarm (``change_mode``, ``disarm_with``).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from firmware_emul.flight import PilotInput
from firmware_emul.logger.onboard import ARM_METHOD_MAVLINK, ERR_FLIGHT_MODE
from firmware_emul.mission import (
    AUTO_COMMANDS,
    DO_JUMP,
    DO_LAND_START,
    FLOWN_FRAMES,
    SPEED_TYPE_AIRSPEED,
    SPEED_TYPE_CLIMB,
    SPEED_TYPE_DESCENT,
    SPEED_TYPE_GROUNDSPEED,
)
from firmware_emul.telemetry import prearm_inputs
from firmware_emul.vehicle.failsafe import (
    MAV_SEVERITY_CRITICAL,
    MAV_SEVERITY_INFO,
    MAV_SEVERITY_WARNING,
)
from firmware_emul.vehicle.modes import Mode
from firmware_emul.vehicle.params import ParamError
from firmware_emul.vehicle.radio import stick, throttle
from firmware_emul.vehicle_api import ACCEPTED, CommandOutcome, MissionItem, Result
from sitl.frames import quat_to_euler

if TYPE_CHECKING:
    from firmware_emul.firmware import Firmware

#: The largest magnitude of a GUIDED position [m], velocity [m/s] or heading [rad] target: a
#: float's range is not a place (1.7e308 m would overflow the controllers' arithmetic).
TARGET_LIMIT = 1e6


def _target_problem(values: tuple[float, ...]) -> str:
    """What is wrong with a target's values ("" when each is finite and within TARGET_LIMIT)."""
    if not all(math.isfinite(v) for v in values):
        return "non-finite value"
    if not all(abs(v) <= TARGET_LIMIT for v in values):
        return f"value beyond {TARGET_LIMIT:g}"
    return ""


class VehicleCommands:
    """The VehicleApi commands of one firmware (see the module docstring)."""

    def __init__(self, firmware: Firmware) -> None:
        self.fw = firmware

    # -- arming and modes ----------------------------------------------------------------------

    def arm(self, force: bool = False) -> CommandOutcome:
        fw = self.fw
        if fw.arming.armed:
            return ACCEPTED
        inputs = prearm_inputs(fw)
        if fw.altitude.reference_pa is None and not fw.arming.failures(
                inputs, fw.modes.mode, force):
            # Not even forced: without a first pressure there is no altitude to hold.
            reason = "Arm: waiting for the barometer"
            fw.text(MAV_SEVERITY_CRITICAL, reason)
            return CommandOutcome(Result.TEMPORARILY_REJECTED, reason)
        ok, reasons = fw.arming.arm(inputs, fw.modes.mode, fw.now_us, force)
        if not ok:
            for reason in reasons:
                fw.text(MAV_SEVERITY_CRITICAL, reason)
            return CommandOutcome(Result.FAILED, reasons[0])
        fw.altitude.rezero()
        fw.set_home_here(baro_zero=True)
        fw.landed = True
        fw.touched_down = False
        fw.nav.enter(fw.flight_mode, fw.nav_state())
        if fw.logger is not None:
            fw.logger.armed(force)
        fw.text(MAV_SEVERITY_INFO, "Arming motors")
        return ACCEPTED

    def disarm_with(self, text: str, force: bool = False,
                    method: int = ARM_METHOD_MAVLINK) -> CommandOutcome:
        """Disarm (refused in the air unless ``force``), saying ``text``; ``method`` is the
        DataFlash ARM message's reason (ArduPilot's AP_Arming::Method)."""
        fw = self.fw
        ok, reason = fw.arming.disarm(not fw.landed, force)
        if not ok:
            fw.text(MAV_SEVERITY_CRITICAL, reason)
            return CommandOutcome(Result.FAILED, reason)
        fw.motors = (0.0, 0.0, 0.0, 0.0)
        fw.landed = True
        fw.text(MAV_SEVERITY_INFO, text)
        if fw.logger is not None:
            fw.logger.disarmed(force, method)
        return ACCEPTED

    def disarm(self, force: bool = False) -> CommandOutcome:
        if not self.fw.arming.armed:
            return ACCEPTED
        return self.disarm_with("Disarming motors", force)

    def change_mode(self, mode: int, reason: str, ignore_checks: bool = False) -> CommandOutcome:
        """Change to ``mode`` for ``reason`` (e.g. "GCS_COMMAND", "GPS_FAILSAFE"); the mode
        manager's checks (skipped with ``ignore_checks``, as the failsafes do) may refuse it.
        Entering the mode sets its targets from where the vehicle is; AUTO is entered again
        even when it is the current mode (the mission restarts where it stands)."""
        fw = self.fw
        previous = fw.modes.mode
        ok, refusal = True, ""
        if mode == Mode.AUTO and fw.arming.armed and fw.landed:
            # ArduCopter's ModeAuto::init, whatever ignore_checks says: armed on the ground,
            # AUTO needs a mission that starts with a takeoff (a flip otherwise)
            if not fw.mission_executor.starts_with_takeoff(list(fw.missions[0])):
                fw.text(MAV_SEVERITY_CRITICAL, "Auto: Missing Takeoff Cmd")
                ok, refusal = False, "Mode change to AUTO failed: init failed"
        if ok:
            ok, refusal = fw.modes.request(mode, reason, fw.position_valid, fw.now_us,
                                           ignore_checks)
        if not ok:
            if fw.logger is not None:
                fw.logger.error(ERR_FLIGHT_MODE, int(mode) & 0xFF)
            fw.text(MAV_SEVERITY_WARNING, refusal)
            return CommandOutcome(Result.FAILED, refusal)
        fw.flight_mode = fw.flight_modes[fw.modes.mode]
        if fw.modes.mode != previous and fw.logger is not None:
            fw.logger.mode_changed(int(fw.modes.mode), reason)
        if fw.modes.mode != previous or mode == Mode.AUTO:
            if fw.modes.mode == Mode.AUTO:
                fw.mission_executor.items = list(fw.missions[0])
            fw.nav.enter(fw.flight_mode, fw.nav_state())
        return ACCEPTED

    def set_mode(self, custom_mode: int) -> CommandOutcome:
        return self.change_mode(custom_mode, "GCS_COMMAND")

    def takeoff(self, altitude_m: float) -> CommandOutcome:
        fw = self.fw
        if not math.isfinite(altitude_m) or altitude_m <= 0.0 or altitude_m > 1000.0:
            return CommandOutcome(Result.DENIED, f"Takeoff: bad altitude {altitude_m!r}")
        if not fw.flight_mode.in_guided_mode:
            return CommandOutcome(Result.FAILED, "Takeoff: mode must be GUIDED")
        if not fw.arming.armed:
            return CommandOutcome(Result.FAILED, "Takeoff: not armed")
        if not fw.landed:
            return CommandOutcome(Result.FAILED, "Takeoff: already flying")
        fw.nav.takeoff(altitude_m, fw.nav_state())
        return ACCEPTED

    def land(self) -> CommandOutcome:
        return self.change_mode(Mode.LAND, "GCS_COMMAND")

    def return_to_launch(self) -> CommandOutcome:
        return self.change_mode(Mode.RTL, "GCS_COMMAND")

    # -- GUIDED targets ------------------------------------------------------------------------

    def _guided_only(self, what: str) -> CommandOutcome | None:
        fw = self.fw
        if not fw.flight_mode.flies_position_targets:
            return CommandOutcome(Result.FAILED, f"{what}: mode must be GUIDED")
        if not fw.position_valid:
            return CommandOutcome(Result.FAILED, f"{what}: no position estimate")
        if fw.landed and not fw.nav.taking_off:
            # As ArduCopter: on the ground a position target waits for a NAV_TAKEOFF.
            return CommandOutcome(Result.TEMPORARILY_REJECTED, f"{what}: take off first")
        return None

    def reposition(self, lat_deg: float, lon_deg: float, relative_alt_m: float,
                   change_mode: bool = False) -> CommandOutcome:
        fw = self.fw
        for v in (lat_deg, lon_deg, relative_alt_m):
            if not math.isfinite(v):
                return CommandOutcome(Result.DENIED, "Reposition: non-finite target")
        if not (-90.0 <= lat_deg <= 90.0 and -180.0 <= lon_deg <= 180.0):
            return CommandOutcome(Result.DENIED, "Reposition: latitude/longitude out of range")
        if change_mode and not fw.flight_mode.flies_position_targets:
            # MAV_DO_REPOSITION_FLAGS_CHANGE_MODE, as ArduCopter: check that the target can be
            # flown in GUIDED, then switch to GUIDED and go there.
            if not fw.position_valid:
                return CommandOutcome(Result.FAILED, "Reposition: no position estimate")
            if fw.landed:
                return CommandOutcome(Result.TEMPORARILY_REJECTED, "Reposition: take off first")
            changed = self.change_mode(Mode.GUIDED, "GCS_COMMAND")
            if not changed.ok:
                return changed
        elif not fw.flight_mode.flies_position_targets:
            return CommandOutcome(Result.DENIED, "Reposition: mode must be GUIDED (or the "
                                  "change-mode flag set)")
        refusal = self._guided_only("Reposition")
        if refusal:
            return refusal
        north, east = fw.frame.to_local(lat_deg, lon_deg)  # a valid position has an origin
        fw.nav.go_to(north, east, relative_alt_m, None)
        return ACCEPTED

    def set_position_target_ned(self, north_m: float, east_m: float, down_m: float,
                                yaw_rad: float | None = None) -> CommandOutcome:
        values = (north_m, east_m, down_m) + ((yaw_rad,) if yaw_rad is not None else ())
        problem = _target_problem(values)
        if problem:
            return CommandOutcome(Result.DENIED, f"Position target: {problem}")
        refusal = self._guided_only("Position target")
        if refusal:
            return refusal
        # Altitude targets are relative to home; the local frame's origin is the EKF origin.
        self.fw.nav.go_to(north_m, east_m, -down_m, yaw_rad)
        return ACCEPTED

    def set_velocity_target_ned(self, v_north: float, v_east: float, v_down: float,
                                yaw_rad: float | None = None,
                                body: bool = False) -> CommandOutcome:
        fw = self.fw
        values = (v_north, v_east, v_down) + ((yaw_rad,) if yaw_rad is not None else ())
        problem = _target_problem(values)
        if problem:
            return CommandOutcome(Result.DENIED, f"Velocity target: {problem}")
        refusal = self._guided_only("Velocity target")
        if refusal:
            return refusal
        if body:  # forward, right, down along the heading (MAV_FRAME_BODY_NED)
            yaw = fw.ahrs.estimate().yaw
            c, s = math.cos(yaw), math.sin(yaw)
            v_north, v_east = c * v_north - s * v_east, s * v_north + c * v_east
        fw.nav.set_velocity(v_north, v_east, v_down, yaw_rad, fw.now_us)
        return ACCEPTED

    def set_attitude_target(self, quaternion, body_rates, thrust: float) -> CommandOutcome:
        fw = self.fw
        if not fw.flight_mode.in_guided_mode:
            return CommandOutcome(Result.FAILED, "Attitude target: mode must be GUIDED")
        if not math.isfinite(thrust) or not 0.0 <= thrust <= 1.0:
            return CommandOutcome(Result.DENIED, f"Attitude target: bad thrust {thrust!r}")
        yaw_rate = None
        if quaternion is not None:
            w, x, y, z = quaternion
            norm = math.sqrt(w * w + x * x + y * y + z * z)
            if not math.isfinite(norm) or abs(norm - 1.0) > 1e-3:
                return CommandOutcome(Result.DENIED, "Attitude target: quaternion not unit")
            roll, pitch, yaw = quat_to_euler((w, x, y, z))  # NED from the FRD -> NED quaternion
        else:
            att = fw.ahrs.estimate()
            roll, pitch, yaw = att.roll, att.pitch, att.yaw
        if body_rates is not None:
            if not all(math.isfinite(r) for r in body_rates):
                return CommandOutcome(Result.DENIED, "Attitude target: non-finite rates")
            if quaternion is None:
                yaw_rate = max(-fw.yaw_rate_max, min(fw.yaw_rate_max, body_rates[2]))
        lim = fw.nav.limits
        # ArduPilot reads thrust as a climb rate: 0.5 holds altitude.
        climb = (thrust - 0.5) * 2.0 * (lim.speed_up if thrust >= 0.5 else lim.speed_down)
        angle_max = lim.angle_max
        roll = max(-angle_max, min(angle_max, roll))
        pitch = max(-angle_max, min(angle_max, pitch))
        fw.nav.set_attitude(roll, pitch, yaw, yaw_rate, climb, fw.now_us)
        return ACCEPTED

    # -- heading and speed ---------------------------------------------------------------------

    def condition_yaw(self, angle_deg: float, rate_dps: float, direction: int,
                      relative: bool) -> CommandOutcome:
        fw = self.fw
        if not (math.isfinite(angle_deg) and 0.0 <= angle_deg <= 360.0):
            return CommandOutcome(Result.DENIED, f"Yaw: angle must be in 0..360 deg, got "
                                  f"{angle_deg!r}")
        if not math.isfinite(rate_dps):
            return CommandOutcome(Result.DENIED, f"Yaw: bad rate {rate_dps!r}")
        if not fw.flight_mode.accepts_heading_commands:
            return CommandOutcome(Result.FAILED, "Yaw: mode must be GUIDED or AUTO")
        if not fw.arming.armed or fw.landed:
            return CommandOutcome(Result.FAILED, "Yaw: not flying")
        fw.nav.set_fixed_yaw(angle_deg, rate_dps, direction, relative, fw.ahrs.estimate().yaw)
        return ACCEPTED

    def set_roi(self, lat_deg: float | None, lon_deg: float | None) -> CommandOutcome:
        fw = self.fw
        if lat_deg is None or lon_deg is None:
            fw.nav.set_roi(None)
            return ACCEPTED
        if not (math.isfinite(lat_deg) and math.isfinite(lon_deg) and abs(lat_deg) <= 90.0
                and abs(lon_deg) <= 180.0):
            return CommandOutcome(Result.DENIED, f"ROI: bad location {lat_deg!r}, {lon_deg!r}")
        if not fw.flight_mode.accepts_heading_commands:
            return CommandOutcome(Result.FAILED, "ROI: mode must be GUIDED or AUTO")
        if fw.frame.origin is None:
            return CommandOutcome(Result.FAILED, "ROI: no position origin yet")
        fw.nav.set_roi(fw.frame.to_local(lat_deg, lon_deg))
        return ACCEPTED

    def change_speed(self, speed_mps: float, speed_type: int = 1) -> CommandOutcome:
        if not math.isfinite(speed_mps) or speed_mps <= 0.0 or speed_mps > 50.0:
            return CommandOutcome(Result.DENIED, f"Change speed: bad speed {speed_mps!r}")
        if speed_type in (SPEED_TYPE_CLIMB, SPEED_TYPE_DESCENT):
            self.fw.nav.set_vertical_speed(speed_mps, climb=speed_type == SPEED_TYPE_CLIMB)
        elif speed_type in (SPEED_TYPE_AIRSPEED, SPEED_TYPE_GROUNDSPEED):
            self.fw.nav.set_speed(speed_mps)
        else:
            return CommandOutcome(Result.DENIED, f"Change speed: bad speed type {speed_type!r}")
        return ACCEPTED

    # -- pilot input ---------------------------------------------------------------------------

    def manual_control(self, x: float, y: float, z: float, r: float) -> None:
        fw = self.fw
        if fw.rc_failed or not all(math.isfinite(v) for v in (x, y, z, r)):
            return  # SIM_RC_FAIL: the receiver gives no pulses
        clamp = lambda v, lo, hi: max(lo, min(hi, v))  # noqa: E731
        fw.pilot = PilotInput(clamp(y, -1.0, 1.0), clamp(x, -1.0, 1.0), clamp(r, -1.0, 1.0),
                              clamp(z, 0.0, 1.0))
        fw.pilot_us = fw.now_us

    def rc_override(self, channels: tuple[int, ...]) -> None:
        fw = self.fw
        if fw.rc_failed:
            return  # SIM_RC_FAIL: the receiver gives no pulses
        chans = list(fw.rc_channels)
        for i, pwm in enumerate(channels[:8]):
            if pwm == 0:
                chans[i] = 0  # released
            elif pwm != 65535 and 800 <= pwm <= 2200:  # 65535: leave as it is
                chans[i] = int(pwm)
        fw.rc_channels = tuple(chans)
        roll_cfg, pitch_cfg, throttle_cfg, yaw_cfg = fw.rc_config
        roll = stick(chans[0], roll_cfg) if chans[0] else 0.0
        pitch = stick(chans[1], pitch_cfg) if chans[1] else 0.0
        yaw = stick(chans[3], yaw_cfg) if chans[3] else 0.0
        # A released throttle is a centred stick (hold altitude), never "throttle 0".
        thr = throttle(chans[2], throttle_cfg) if chans[2] else 0.5
        # Pitch stick up (high PWM) is nose up: MANUAL_CONTROL x is forward.
        self.manual_control(-pitch, roll, thr, yaw)

    # -- home and missions ---------------------------------------------------------------------

    def set_home(self, lat_deg, lon_deg, alt_msl_m) -> CommandOutcome:
        fw = self.fw
        if lat_deg is None:
            fw.set_home_here()
            return ACCEPTED if fw.frame.home else CommandOutcome(Result.FAILED, "No GPS fix")
        for v in (lat_deg, lon_deg, alt_msl_m):
            if v is None or not math.isfinite(v):
                return CommandOutcome(Result.DENIED, "Set home: non-finite value")
        if not (-90.0 <= lat_deg <= 90.0 and -180.0 <= lon_deg <= 180.0):
            return CommandOutcome(Result.DENIED, "Set home: latitude/longitude out of range")
        fw.frame.set_home(lat_deg, lon_deg, alt_msl_m)
        return ACCEPTED

    def mission_start(self, first: int = 0) -> CommandOutcome:
        fw = self.fw
        if not fw.missions[0]:
            return CommandOutcome(Result.FAILED, "Mission: no mission loaded")
        if first < 0 or first >= len(fw.missions[0]):
            return CommandOutcome(Result.DENIED, f"Mission: no item {first}")
        fw.mission_executor.index = first
        return self.change_mode(Mode.AUTO, "MISSION_START")

    def start_landing_sequence(self) -> CommandOutcome:
        fw = self.fw
        for index, item in enumerate(fw.missions[0]):
            if index > 0 and item.command == DO_LAND_START:
                fw.mission_executor.index = index
                fw.mission_executor.done = False
                # ArduCopter flies this in its AUTO_RTL mode (27); this vehicle flies it in AUTO.
                return self.change_mode(Mode.AUTO, "GCS_COMMAND")
        return CommandOutcome(Result.FAILED, "Mission: no DO_LAND_START item")

    def set_mission(self, mission_type: int, items: list[MissionItem]) -> CommandOutcome:
        fw = self.fw
        if mission_type not in fw.missions:
            return CommandOutcome(Result.DENIED, f"Mission type {mission_type} unknown")
        if mission_type == 0:
            for item in items:
                if item.seq > 0 and item.command in AUTO_COMMANDS and (
                        item.frame not in FLOWN_FRAMES):
                    return CommandOutcome(Result.DENIED,
                                          f"Mission: frame {item.frame} at #{item.seq} not "
                                          f"supported")
                if item.seq > 0 and item.command == DO_JUMP and not (
                        1 <= item.param1 < len(items) and item.param1 == int(item.param1)):
                    # As ArduPilot's upload check: a jump to item 0 or past the end.
                    return CommandOutcome(Result.DENIED,
                                          f"Mission: DO_JUMP at #{item.seq} to a missing item "
                                          f"{item.param1:g}")
                if item.seq > 0 and item.command not in AUTO_COMMANDS:
                    fw.text(MAV_SEVERITY_WARNING,
                            f"Mission: command {item.command} at #{item.seq} not supported")
        previous = fw.missions[mission_type]
        fw.missions[mission_type] = list(items)
        if mission_type == 1:
            outcome = fw.failsafes.place_fence_zones()
            if not outcome.ok:
                fw.missions[1] = previous
                fw.failsafes.place_fence_zones()
                return outcome
        if mission_type == 0:
            fw.mission_executor.items = list(items)
            fw.mission_executor.index = 0
            if fw.modes.mode == Mode.AUTO:
                fw.mission_executor.start(0, fw.nav_state())
        return ACCEPTED

    def mission(self, mission_type: int) -> list[MissionItem]:
        return list(self.fw.missions.get(mission_type, []))

    def set_mission_current(self, seq: int) -> CommandOutcome:
        fw = self.fw
        if not 0 <= seq < len(fw.missions[0]):
            return CommandOutcome(Result.DENIED, f"Mission: no item {seq}")
        if fw.modes.mode == Mode.AUTO:
            fw.mission_executor.start(seq, fw.nav_state())
        else:
            fw.mission_executor.index = seq
        return ACCEPTED

    # -- the GCS link and the board ------------------------------------------------------------

    def gcs_heartbeat(self, sysid: int, t_us: int) -> None:
        fw = self.fw
        fw.gcs_failsafe.heartbeat(sysid, max(0, min(t_us, fw.now_us)))

    def reboot(self) -> CommandOutcome:
        fw = self.fw
        if fw.arming.armed:
            return CommandOutcome(Result.FAILED, "Reboot: disarm first")  # as ArduPilot
        if fw.param_sources is not None:
            sysid = fw.sysid  # the instance's, kept as a restarted process would set it
            try:
                fw.param_sources.apply(fw.params)
            except ParamError as exc:
                return CommandOutcome(Result.FAILED, f"Reboot: {exc}")
            fw.params.set("SYSID_THISMAV", sysid)
        fw.boot(start_us=fw.now_us)
        fw.mission_executor.items = list(fw.missions[0])
        if fw.missions[1]:
            fw.fence.zones = None  # placed again once the new origin exists
        fw.text(MAV_SEVERITY_INFO, "Rebooted")
        return ACCEPTED
