"""Action: commands to the vehicle (COMMAND_LONG / COMMAND_INT with COMMAND_ACK handling) and
the ArduCopter actions built on them: arm, disarm, mode, takeoff, land, RTL, goto, attitude
targets, failure injection, message intervals.

A command is sent every ``retry_s`` of the core's clock until its COMMAND_ACK (IN_PROGRESS
keeps waiting), for ``timeout_s`` at most (default the core's ``answer_timeout_s``). The
``confirmation`` field counts the sends since the last answer (0 for a first send). A refusal
raises `CommandRefused` with the ACK's result name and the STATUSTEXTs the vehicle sent with it
("PreArm: ..."), received for ``settle_s`` after the ACK; with ``retry_refused`` a refused
command is sent again every ``retry_s`` until the vehicle accepts it or the time is up (pre-arm
checks that pass once the estimator converges). Silence until the end raises VehicleTimeout.
The ``wait`` actions then wait (``timeout_s`` of the core, or ``within``) for the heartbeat or
the position to show the result. Units: SI, angles in degrees, frames NED/FRD as MAVLink.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from gcs_tools.client.core import CommandRefused, Core, VehicleTimeout, check_finite
from gcs_tools.client.dialect import mavlink
from gcs_tools.client.telemetry import COPTER_MODES, Telemetry, mode_name, mode_number
from sitl.frames import euler_to_quat
from sitl.geodesy import distance_m

FORCE_ARM_MAGIC = 2989.0
FORCE_DISARM_MAGIC = 21196.0


def _enum_names(enum: str, prefixes: tuple[str, ...]) -> dict[str, int]:
    """The entries of a MAVLink enum by their names without ``prefixes`` (ENUM_END left out)."""
    names: dict[str, int] = {}
    for value, entry in mavlink.enums[enum].items():
        if entry.name.endswith("_ENUM_END"):
            continue
        name = entry.name
        for prefix in prefixes:
            name = name.removeprefix(prefix)
        names[name] = value
    return names


FAILURE_UNITS: dict[str, int] = _enum_names(
    "FAILURE_UNIT", ("FAILURE_UNIT_SENSOR_", "FAILURE_UNIT_SYSTEM_"))
"""MAV_CMD_INJECT_FAILURE units by short name: GYRO, ACCEL, MAG, BARO, GPS, ..., BATTERY,
MOTOR, SERVO, AVOIDANCE, RC_SIGNAL, MAVLINK_SIGNAL."""
FAILURE_TYPES: dict[str, int] = _enum_names("FAILURE_TYPE", ("FAILURE_TYPE_",))
"""MAV_CMD_INJECT_FAILURE types: OK (clear), OFF, STUCK, GARBAGE, WRONG, SLOW, DELAYED,
INTERMITTENT."""


def failure_code(kind: str, text: str) -> int:
    """The FAILURE_UNIT (``kind`` "unit") or FAILURE_TYPE ("type") number of a short name
    (case-insensitive); ValueError naming the known ones."""
    table = FAILURE_UNITS if kind == "unit" else FAILURE_TYPES
    key = text.strip().upper()
    if key not in table:
        raise ValueError(f"unknown failure {kind} {text!r} (known: {', '.join(table)})")
    return table[key]


def result_name(result: int) -> str:
    """MAV_RESULT name without its prefix: 0 -> ACCEPTED, 4 -> FAILED."""
    entry = mavlink.enums["MAV_RESULT"].get(result)
    return entry.name.removeprefix("MAV_RESULT_") if entry else f"RESULT({result})"


IGNORE_BODY_RATES = (mavlink.ATTITUDE_TARGET_TYPEMASK_BODY_ROLL_RATE_IGNORE
                     | mavlink.ATTITUDE_TARGET_TYPEMASK_BODY_PITCH_RATE_IGNORE
                     | mavlink.ATTITUDE_TARGET_TYPEMASK_BODY_YAW_RATE_IGNORE)
"""SET_ATTITUDE_TARGET.type_mask of an attitude and thrust target."""

GUIDED_MODES = frozenset({COPTER_MODES["GUIDED"], COPTER_MODES["GUIDED_NOGPS"]})
"""The modes that fly SET_ATTITUDE_TARGET."""


class Action:
    """Commands and actions on the vehicle of ``core`` (see the module docstring)."""

    def __init__(self, core: Core) -> None:
        self.core = core

    def command(self, command: int, params: Sequence[float] = (), *, what: str = "",
                frame: int | None = None, timeout_s: float | None = None,
                retry_refused: bool = False) -> None:
        """Send a command until it is ACCEPTED (see the module docstring): COMMAND_LONG, or
        COMMAND_INT in ``frame`` when given, with params 5 and 6 (x, y) as latitude and
        longitude [deg], sent as 1e7 deg integers. ``what`` names it in errors."""
        core = self.core
        if not what:
            entry = mavlink.enums["MAV_CMD"].get(command)
            what = entry.name if entry else f"command {command}"
        timeout = core.answer_timeout_s if timeout_s is None else timeout_s
        p = [float(v) for v in params] + [0.0] * (7 - len(params))
        start = core.now_s
        end = start + timeout
        refusal: str | None = None  # the result of the last refusal
        confirmation = 0
        while True:
            if frame is None:
                core.mav.command_long_send(core.target_system, core.target_component, command,
                                           confirmation, *p)
            else:
                core.mav.command_int_send(
                    core.target_system, core.target_component, frame, command, 0, 0,
                    p[0], p[1], p[2], p[3], round(p[4] * 1e7), round(p[5] * 1e7), p[6])
            sent = core.now_s
            ack = core.wait_for(
                lambda m: m.get_type() == "COMMAND_ACK" and m.command == command
                and m.result != mavlink.MAV_RESULT_IN_PROGRESS,
                min(core.retry_s, max(0.0, end - core.now_s)))
            if ack is not None and ack.result == mavlink.MAV_RESULT_ACCEPTED:
                return
            if ack is None:
                confirmation = min(confirmation + 1, 255)
            else:
                refusal = result_name(ack.result)
                confirmation = 0
                if not retry_refused:
                    core.run_for(core.settle_s)  # the STATUSTEXT explaining it follows the ACK
                    raise CommandRefused(what, refusal, core.texts_since(start))
            if core.now_s >= end:
                core.run_for(core.settle_s)
                if refusal is not None:
                    raise CommandRefused(what, refusal, core.texts_since(start))
                raise VehicleTimeout(f"no COMMAND_ACK for {what} within {timeout:g} s")
            core.run_for(max(0.0, sent + core.retry_s - core.now_s))

    def set_message_interval(self, message_id: int, interval_us: int, *,
                             timeout_s: float | None = None,
                             retry_refused: bool = False) -> None:
        """MAV_CMD_SET_MESSAGE_INTERVAL: the vehicle sends message ``message_id`` every
        ``interval_us`` [us] (-1 stops it, 0 its default rate)."""
        self.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, (message_id, interval_us),
                     what=f"SET_MESSAGE_INTERVAL {message_id}", timeout_s=timeout_s,
                     retry_refused=retry_refused)

    def arm(self, force: bool = False, *, timeout_s: float | None = None,
            retry_refused: bool = False, wait: bool = True) -> None:
        """Arm (MAV_CMD_COMPONENT_ARM_DISARM, p2 2989 to force); with ``wait``, then wait for
        SAFETY_ARMED in the heartbeat."""
        self.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM,
                     (1, FORCE_ARM_MAGIC if force else 0), what="arm", timeout_s=timeout_s,
                     retry_refused=retry_refused)
        if wait:
            self.core.wait_until(lambda t: t.armed is True, self.core.timeout_s,
                                 "the heartbeat to show armed")

    def disarm(self, force: bool = False, *, timeout_s: float | None = None,
               retry_refused: bool = False, wait: bool = True) -> None:
        """Disarm (p2 21196 forces it in flight); with ``wait``, then wait for the heartbeat
        to show disarmed."""
        self.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM,
                     (0, FORCE_DISARM_MAGIC if force else 0), what="disarm",
                     timeout_s=timeout_s, retry_refused=retry_refused)
        if wait:
            self.core.wait_until(lambda t: t.armed is False, self.core.timeout_s,
                                 "the heartbeat to show disarmed")

    def set_mode(self, mode: str | int, *, timeout_s: float | None = None,
                 retry_refused: bool = False, wait: bool = True) -> int:
        """MAV_CMD_DO_SET_MODE to an ArduCopter mode (a name, or its custom_mode number);
        with ``wait``, then wait for the mode in the heartbeat. Returns the custom_mode."""
        number = mode if isinstance(mode, int) else mode_number(mode)
        self.command(mavlink.MAV_CMD_DO_SET_MODE,
                     (mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, number),
                     what=f"mode {mode_name(number)}", timeout_s=timeout_s,
                     retry_refused=retry_refused)
        if wait:
            self.core.wait_until(lambda t: t.mode == number, self.core.timeout_s,
                                 f"the heartbeat to show mode {mode_name(number)}")
        return number

    def takeoff(self, altitude_m: float, *, tolerance_m: float = 0.5,
                within: float | None = 60.0, timeout_s: float | None = None,
                retry_refused: bool = False) -> None:
        """MAV_CMD_NAV_TAKEOFF to ``altitude_m`` above home; unless ``within`` is None, then
        wait up to ``within`` [s] until the relative altitude is within ``tolerance_m`` of it."""
        check_finite(altitude_m=altitude_m, tolerance_m=tolerance_m)
        self.command(mavlink.MAV_CMD_NAV_TAKEOFF, (0, 0, 0, math.nan, 0, 0, altitude_m),
                     what=f"takeoff to {altitude_m:g} m", timeout_s=timeout_s,
                     retry_refused=retry_refused)
        if within is not None:
            self.core.wait_until(
                lambda t: t.relative_alt_m is not None
                and abs(t.relative_alt_m - altitude_m) <= tolerance_m,
                within, f"the altitude to reach {altitude_m:g} +- {tolerance_m:g} m")

    def land(self, *, within: float | None = 120.0, timeout_s: float | None = None,
             retry_refused: bool = False) -> None:
        """MAV_CMD_NAV_LAND here; unless ``within`` is None, then wait up to ``within`` [s]
        until the vehicle is on the ground and disarmed (ArduCopter disarms on touchdown)."""
        self.command(mavlink.MAV_CMD_NAV_LAND, (0, 0, 0, math.nan), what="land",
                     timeout_s=timeout_s, retry_refused=retry_refused)
        if within is not None:
            self.core.wait_until(lambda t: t.armed is False and t.landed_state in (None, 1),
                                 within, "landing (on the ground and disarmed)")

    def rtl(self, *, timeout_s: float | None = None, retry_refused: bool = False,
            wait: bool = True) -> None:
        """MAV_CMD_NAV_RETURN_TO_LAUNCH; with ``wait``, then wait for mode RTL in the
        heartbeat."""
        self.command(mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH, what="RTL", timeout_s=timeout_s,
                     retry_refused=retry_refused)
        if wait:
            number = COPTER_MODES["RTL"]
            self.core.wait_until(lambda t: t.mode == number, self.core.timeout_s,
                                 "the heartbeat to show mode RTL")

    def goto(self, lat_deg: float, lon_deg: float, rel_alt_m: float, *, radius_m: float = 1.0,
             within: float | None = 120.0, timeout_s: float | None = None,
             retry_refused: bool = False) -> None:
        """MAV_CMD_DO_REPOSITION as COMMAND_INT (frame GLOBAL_RELATIVE_ALT_INT, flag "change
        to GUIDED") to a point [deg, m above home]; unless ``within`` is None, then wait up to
        ``within`` [s] until the vehicle is within ``radius_m`` horizontally and 1 m
        vertically of it."""
        check_finite(lat_deg=lat_deg, lon_deg=lon_deg, rel_alt_m=rel_alt_m, radius_m=radius_m)
        if abs(lat_deg) > 90 or abs(lon_deg) > 180:
            raise ValueError(f"latitude/longitude out of range: {lat_deg}, {lon_deg}")
        self.command(mavlink.MAV_CMD_DO_REPOSITION,
                     (-1, mavlink.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE, 0, math.nan,
                      lat_deg, lon_deg, rel_alt_m),
                     what=f"goto {lat_deg:.7f} {lon_deg:.7f} {rel_alt_m:g} m",
                     frame=mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, timeout_s=timeout_s,
                     retry_refused=retry_refused)
        if within is None:
            return

        def arrived(t: Telemetry) -> bool:
            return (t.lat_deg is not None and t.lon_deg is not None
                    and t.relative_alt_m is not None
                    and distance_m(t.lat_deg, t.lon_deg, lat_deg, lon_deg) <= radius_m
                    and abs(t.relative_alt_m - rel_alt_m) <= 1.0)

        self.core.wait_until(arrived, within, f"arrival within {radius_m:g} m of the point")

    def inject_failure(self, unit: str, failure_type: str, instance: int = 0, *,
                       timeout_s: float | None = None, retry_refused: bool = False) -> None:
        """MAV_CMD_INJECT_FAILURE (what MAVSDK's failure plugin sends): ``unit`` and
        ``failure_type`` by short name (FAILURE_UNITS, FAILURE_TYPES; OK clears it),
        ``instance`` 0 = all, n = the n-th. CommandRefused when the vehicle cannot make it
        (UNSUPPORTED)."""
        if isinstance(instance, bool) or not isinstance(instance, int) or instance < 0:
            raise ValueError(f"failure instance must be an integer >= 0, got {instance!r}")
        self.command(mavlink.MAV_CMD_INJECT_FAILURE,
                     (failure_code("unit", unit), failure_code("type", failure_type), instance),
                     what=f"inject failure {unit.upper()} {failure_type.upper()}",
                     timeout_s=timeout_s, retry_refused=retry_refused)

    def attitude(self, roll_deg: float, pitch_deg: float, yaw_deg: float | None,
                 thrust: float, duration_s: float, *, rate_hz: float = 20.0,
                 check_mode: bool = True) -> int:
        """SET_ATTITUDE_TARGET (body rates ignored) every 1/``rate_hz`` [s] for ``duration_s``
        (at least once): roll, pitch, yaw [deg, FRD w.r.t. NED] (yaw None: the current yaw),
        thrust 0..1 (0.5 holds altitude in ArduPilot's guided attitude control). There is no
        ACK; with ``check_mode`` it is refused (CommandRefused, nothing sent) unless the mode
        is GUIDED or GUIDED_NOGPS. Returns how many targets were sent."""
        check_finite(roll_deg=roll_deg, pitch_deg=pitch_deg, thrust=thrust,
                     duration_s=duration_s)
        if not abs(roll_deg) <= 90 or not abs(pitch_deg) <= 90:
            raise ValueError(f"roll and pitch must be within +-90 deg, got {roll_deg}, "
                             f"{pitch_deg}")
        if not 0.0 <= thrust <= 1.0:
            raise ValueError(f"thrust must be in 0..1, got {thrust}")
        if duration_s < 0:
            raise ValueError(f"duration must be >= 0 s, got {duration_s}")
        core = self.core
        if check_mode or yaw_deg is None:
            core.wait_until(lambda t: t.mode is not None and t.yaw_deg is not None,
                            core.timeout_s, "the heartbeat and ATTITUDE")
        if check_mode and core.telemetry.mode not in GUIDED_MODES:
            raise CommandRefused("attitude", "not sent",
                                 [f"attitude targets need GUIDED or GUIDED_NOGPS, mode is "
                                  f"{core.telemetry.mode_name}"])
        if yaw_deg is None:
            yaw_deg = core.telemetry.yaw_deg
        check_finite(yaw_deg=yaw_deg)
        q = euler_to_quat(math.radians(roll_deg), math.radians(pitch_deg),
                          math.radians(yaw_deg))
        start = core.now_s
        end = start + duration_s
        period = 1.0 / rate_hz
        sends = 0
        while sends == 0 or core.now_s < end - 1e-9:
            if core.now_s >= start + sends * period - 1e-9:
                core.mav.set_attitude_target_send(
                    core.boot_ms, core.target_system, core.target_component,
                    IGNORE_BODY_RATES, q, 0.0, 0.0, 0.0, thrust)
                sends += 1
            core.tick(max(0.0, min(start + sends * period, end) - core.now_s))
        return sends
