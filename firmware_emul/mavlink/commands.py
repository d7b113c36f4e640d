"""Commands: COMMAND_LONG and COMMAND_INT (each answered with a COMMAND_ACK addressed to the
sender), SET_MODE, and the setpoint streams SET_ATTITUDE_TARGET, SET_POSITION_TARGET_LOCAL_NED,
SET_POSITION_TARGET_GLOBAL_INT, MANUAL_CONTROL and RC_CHANNELS_OVERRIDE (no ACK, as ArduPilot).

Parameter checks happen here, before the vehicle is called: a parameter the command uses must be
finite and in range, else the ACK is DENIED and the reason counted; unused parameters may be
anything (MAVSDK sends NaN for them). A refusal's reason is sent as STATUSTEXT. A repeated
command (same sender, same command, confirmation > 0) is answered with the first result and not
run again.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

from firmware_emul.mavlink.context import Clock, Handler, Outbox, Source, TelemetryCache
from firmware_emul.mavlink.dialect import MAVLinkMessage, mavlink2
from firmware_emul.mavlink.streams import ABSENT_SENSOR_MESSAGES, NAMES_BY_ID
from firmware_emul.vehicle.param_storage import ParamStorage
from firmware_emul.vehicle.params import ParamError, ParamStore
from firmware_emul.vehicle.sim_params import TYPE_NAMES, UNIT_NAMES, failure_params
from firmware_emul.vehicle_api import CommandOutcome, Result, Telemetry, VehicleApi

# MAV_CMD numbers
CMD_NAV_RETURN_TO_LAUNCH = 20
CMD_NAV_LAND = 21
CMD_NAV_TAKEOFF = 22
CMD_CONDITION_YAW = 115
CMD_DO_SET_MODE = 176
CMD_DO_CHANGE_SPEED = 178
CMD_DO_SET_HOME = 179
CMD_DO_LAND_START = 189
CMD_DO_REPOSITION = 192
CMD_DO_SET_ROI_LOCATION = 195
CMD_DO_SET_ROI_NONE = 197
CMD_DO_SET_ROI = 201
CMD_DO_SET_MISSION_CURRENT = 224
CMD_PREFLIGHT_STORAGE = 245
CMD_PREFLIGHT_REBOOT_SHUTDOWN = 246
CMD_MISSION_START = 300
CMD_COMPONENT_ARM_DISARM = 400
CMD_GET_MESSAGE_INTERVAL = 510
CMD_SET_MESSAGE_INTERVAL = 511
CMD_REQUEST_MESSAGE = 512
CMD_REQUEST_PROTOCOL_VERSION = 519
CMD_REQUEST_AUTOPILOT_CAPABILITIES = 520
CMD_INJECT_FAILURE = 420

FORCE_ARM_MAGIC = 2989.0
FORCE_DISARM_MAGIC = 21196.0
MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = 1
MAV_DO_REPOSITION_FLAGS_CHANGE_MODE = 1
MSG_ID_AUTOPILOT_VERSION = 148
MSG_ID_SET_MODE = 11
MAV_SEVERITY_WARNING = 4
#: MAV_CMD_PREFLIGHT_STORAGE param1 values ArduPilot runs: PARAM_RESET_CONFIG_DEFAULT and
#: PARAM_RESET_ALL_DEFAULT erase the stored parameters (the defaults after the next reboot);
#: reading and writing are refused, every PARAM_SET being stored at once.
STORAGE_RESET_ACTIONS = (2.0, 4.0)
#: MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN param1: 1 reboot, 3 reboot and stay in the bootloader
#: (a SITL has none: it reboots)
REBOOT_ACTIONS = (1.0, 3.0)

MAX_TAKEOFF_ALT_M = 10_000.0
"""NAV_TAKEOFF altitudes above this are refused [m]."""
MAX_SPEED_MPS = 100.0
"""DO_CHANGE_SPEED speeds above this are refused [m/s]."""
DUPLICATE_WINDOW_US = 3_000_000
"""A repeat (confirmation > 0) within this time of the first is answered, not re-run [us]."""
QUATERNION_NORM_TOLERANCE = 1e-3
"""SET_ATTITUDE_TARGET quaternions with |norm - 1| above this are rejected."""

GLOBAL_FRAMES_RELATIVE = (3, 6)  # MAV_FRAME_GLOBAL_RELATIVE_ALT(_INT)
GLOBAL_FRAMES_MSL = (0, 5)  # MAV_FRAME_GLOBAL(_INT)
MAV_FRAME_LOCAL_NED = 1
#: Frames of a velocity target: along north/east/down, or along the heading (forward, right,
#: down: MAV_FRAME_BODY_NED and BODY_OFFSET_NED, which ArduCopter rotates by the yaw only).
VELOCITY_FRAMES_EARTH = (MAV_FRAME_LOCAL_NED, 7)  # LOCAL_NED, LOCAL_OFFSET_NED
VELOCITY_FRAMES_HEADING = (8, 9)  # BODY_NED, BODY_OFFSET_NED

# SET_ATTITUDE_TARGET.type_mask
ATT_IGNORE_ROLL_RATE, ATT_IGNORE_PITCH_RATE, ATT_IGNORE_YAW_RATE = 1, 2, 4
ATT_IGNORE_THRUST, ATT_IGNORE_ATTITUDE = 64, 128
# POSITION_TARGET_TYPEMASK
POS_IGNORE_XYZ = 0x7
VEL_IGNORE_XYZ = 0x38
POS_IGNORE_YAW = 0x400

MANUAL_AXIS_LIMIT = 1000
RC_RELEASE = (0, 65535)
RC_PWM_RANGE = (800, 2200)


@dataclass(frozen=True, slots=True)
class CommandRequest:
    """A COMMAND_LONG or COMMAND_INT in one shape: params 1-7 as floats (COMMAND_INT's x, y
    become degrees, 1e-7 scaled) and the frame (COMMAND_LONG: global relative altitude)."""

    command: int
    params: tuple[float, float, float, float, float, float, float]
    frame: int
    confirmation: int
    is_int: bool


class Identity(Protocol):
    """What commands need of the heartbeat module (heartbeat.HeartbeatService)."""

    def heartbeat(self, telemetry: Telemetry) -> MAVLinkMessage: ...

    def send_heartbeat(self) -> None: ...

    def autopilot_version(self) -> MAVLinkMessage: ...


class MessageRates(Protocol):
    """What commands need of the streams module (streams.StreamService)."""

    def interval_us(self, link_index: int, name: str) -> int: ...

    def set_message_interval(self, link_index: int, message_id: int,
                             interval_us: int) -> Result: ...

    def build(self, name: str) -> MAVLinkMessage | None: ...


class MissionProgress(Protocol):
    """What commands need of the missions module (missions.MissionService)."""

    def announce_current(self, seq: int) -> None: ...


class ParamAnnouncer(Protocol):
    """What commands need of the parameter module (params.ParamService)."""

    def param_value(self, index: int) -> MAVLinkMessage: ...


def _denied(reason: str) -> CommandOutcome:
    return CommandOutcome(Result.DENIED, reason)


def _ok_int(value: float, lo: int, hi: int) -> bool:
    return math.isfinite(value) and lo <= value <= hi and value == int(value)


class CommandService:
    """COMMAND_LONG / COMMAND_INT / SET_MODE and the setpoint messages.

    Args:
        outbox: where the COMMAND_ACKs, the replies and the refusals' STATUSTEXT go
        telemetry: the snapshot (home, altitude; renewed after an arm or mode change)
        vehicle: runs the commands and takes the setpoints
        params: the parameters MAV_CMD_INJECT_FAILURE sets
        storage: the stored parameters MAV_CMD_PREFLIGHT_STORAGE erases (None: none kept)
        identity: HEARTBEAT and AUTOPILOT_VERSION on request, a HEARTBEAT after a change
        rates: the streams' intervals (SET/GET_MESSAGE_INTERVAL) and builders
            (REQUEST_MESSAGE)
        missions: announces the current mission item after DO_SET_MISSION_CURRENT
        param_values: the PARAM_VALUE of each parameter an injected failure set
        sysid: our system id (MANUAL_CONTROL's target)
        clock: the update's simulated time (the duplicate-command window)
        stats: the server's counters
    """

    def __init__(self, outbox: Outbox, telemetry: TelemetryCache, vehicle: VehicleApi,
                 params: ParamStore, storage: ParamStorage | None, identity: Identity,
                 rates: MessageRates, missions: MissionProgress, param_values: ParamAnnouncer,
                 sysid: int, clock: Clock, stats: Counter[str]) -> None:
        self._outbox = outbox
        self._telemetry = telemetry
        self._vehicle = vehicle
        self._params = params
        self._storage = storage
        self._identity = identity
        self._rates = rates
        self._missions = missions
        self._param_values = param_values
        self._sysid = sysid
        self._clock = clock
        self._stats = stats
        self._last_results: dict[tuple[int, int, int, int], tuple[int, int]] = {}
        self._table: dict[int, Callable[[CommandRequest, Source], CommandOutcome]] = {
            CMD_COMPONENT_ARM_DISARM: self._arm_disarm,
            CMD_DO_SET_MODE: self._set_mode,
            CMD_NAV_TAKEOFF: self._takeoff,
            CMD_NAV_LAND: lambda r, s: self._vehicle.land(),
            CMD_NAV_RETURN_TO_LAUNCH: lambda r, s: self._vehicle.return_to_launch(),
            CMD_DO_REPOSITION: self._reposition,
            CMD_CONDITION_YAW: self._condition_yaw,
            CMD_DO_SET_ROI_LOCATION: self._set_roi_location,
            CMD_DO_SET_ROI: self._set_roi_location,
            CMD_DO_SET_ROI_NONE: lambda r, s: self._vehicle.set_roi(None, None),
            CMD_DO_LAND_START: lambda r, s: self._vehicle.start_landing_sequence(),
            CMD_DO_CHANGE_SPEED: self._change_speed,
            CMD_MISSION_START: self._mission_start,
            CMD_DO_SET_HOME: self._set_home,
            CMD_DO_SET_MISSION_CURRENT: self._set_mission_current,
            CMD_SET_MESSAGE_INTERVAL: self._set_message_interval,
            CMD_GET_MESSAGE_INTERVAL: self._get_message_interval,
            CMD_REQUEST_MESSAGE: self._request_message,
            CMD_REQUEST_AUTOPILOT_CAPABILITIES: self._request_capabilities,
            CMD_REQUEST_PROTOCOL_VERSION: self._unsupported,
            CMD_PREFLIGHT_STORAGE: self._preflight_storage,
            CMD_PREFLIGHT_REBOOT_SHUTDOWN: self._reboot,
            CMD_INJECT_FAILURE: self._inject_failure,
        }
        self._after_ack: list[tuple[MAVLinkMessage, Source | None]] = []

    @property
    def supported_commands(self) -> tuple[int, ...]:
        """Every MAV_CMD number this vehicle runs (everything else is ACKed UNSUPPORTED)."""
        return tuple(sorted(self._table))

    def handlers(self) -> dict[str, Handler]:
        return {
            "COMMAND_LONG": self._on_command_long,
            "COMMAND_INT": self._on_command_int,
            "SET_MODE": self._on_set_mode,
            "SET_ATTITUDE_TARGET": self._on_set_attitude_target,
            "SET_POSITION_TARGET_LOCAL_NED": self._on_position_target_local,
            "SET_POSITION_TARGET_GLOBAL_INT": self._on_position_target_global,
            "MANUAL_CONTROL": self._on_manual_control,
            "RC_CHANNELS_OVERRIDE": self._on_rc_override,
        }

    # --- COMMAND_LONG / COMMAND_INT -----------------------------------------------------
    def _on_command_long(self, m: MAVLinkMessage, source: Source) -> None:
        params = (m.param1, m.param2, m.param3, m.param4, m.param5, m.param6, m.param7)
        self._run(CommandRequest(m.command, params, GLOBAL_FRAMES_RELATIVE[0], m.confirmation,
                                 False), source)

    def _on_command_int(self, m: MAVLinkMessage, source: Source) -> None:
        params = (m.param1, m.param2, m.param3, m.param4, m.x * 1e-7, m.y * 1e-7, m.z)
        self._run(CommandRequest(m.command, params, m.frame, 0, True), source)

    def _run(self, request: CommandRequest, source: Source) -> None:
        key = (source.link, source.sysid, source.compid, request.command)
        previous = self._last_results.get(key)
        if (request.confirmation > 0 and previous is not None
                and self._clock.now_us - previous[1] <= DUPLICATE_WINDOW_US):
            self._stats["command_duplicate"] += 1
            self._ack(request.command, previous[0], source)
            return
        handler = self._table.get(request.command)
        if handler is None:
            self._stats["command_unsupported"] += 1
            outcome = CommandOutcome(Result.UNSUPPORTED)
        else:
            outcome = handler(request, source)
        self._last_results[key] = (int(outcome.result), self._clock.now_us)
        self._ack(request.command, int(outcome.result), source)
        if not outcome.ok and outcome.reason:
            severity = 2 if request.command == CMD_COMPONENT_ARM_DISARM else 4
            self._outbox.statustext(severity, outcome.reason)
        if outcome.result == Result.DENIED:
            self._stats["command_denied"] += 1
        for message, target in self._after_ack:
            self._outbox.send(message, target)
        self._after_ack.clear()

    def _ack(self, command: int, result: int, source: Source) -> None:
        self._outbox.send(self._outbox.mav.command_ack_encode(
            command, result, 0, 0, source.sysid, source.compid), source)

    # --- the commands -------------------------------------------------------------------
    def _arm_disarm(self, r: CommandRequest, source: Source) -> CommandOutcome:
        p1, p2 = r.params[0], r.params[1]
        if p1 == 1.0:
            outcome = self._vehicle.arm(force=p2 == FORCE_ARM_MAGIC)
        elif p1 == 0.0:
            outcome = self._vehicle.disarm(force=p2 == FORCE_DISARM_MAGIC)
        else:
            return _denied(f"Arm: param1 must be 1 (arm) or 0 (disarm), got {p1!r}")
        if outcome.ok:
            self._state_changed()
        return outcome

    def _set_mode(self, r: CommandRequest, source: Source) -> CommandOutcome:
        p1, p2 = r.params[0], r.params[1]
        if not _ok_int(p1, 0, 255) or not int(p1) & MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return _denied(f"Mode: param1 must have the custom-mode flag 1, got {p1!r}")
        if not _ok_int(p2, 0, 255):
            return _denied(f"Mode: no such mode {p2!r}")
        return self._change_mode(int(p2))

    def _change_mode(self, mode: int) -> CommandOutcome:
        outcome = self._vehicle.set_mode(mode)
        if outcome.ok:
            self._state_changed()
        return outcome

    def _state_changed(self) -> None:
        """Arm state or mode changed: a fresh snapshot and an extra HEARTBEAT now."""
        self._telemetry.invalidate()
        self._identity.send_heartbeat()

    def _takeoff(self, r: CommandRequest, source: Source) -> CommandOutcome:
        altitude = r.params[6]
        if not (math.isfinite(altitude) and 0.0 < altitude <= MAX_TAKEOFF_ALT_M):
            return _denied(f"Takeoff: altitude must be in (0, {MAX_TAKEOFF_ALT_M:g}] m, "
                           f"got {altitude!r}")
        return self._vehicle.takeoff(altitude)

    def _relative_alt(self, frame: int, altitude: float) -> float | None:
        """Altitude above home [m] of a command altitude in ``frame``; None if impossible."""
        if not math.isfinite(altitude):
            return None
        if frame in GLOBAL_FRAMES_RELATIVE:
            return altitude
        if frame in GLOBAL_FRAMES_MSL:
            home = self._telemetry.get().home
            return None if home is None else altitude - home[2]
        return None

    def _reposition(self, r: CommandRequest, source: Source) -> CommandOutcome:
        lat, lon, alt = r.params[4], r.params[5], r.params[6]
        if not (math.isfinite(lat) and math.isfinite(lon) and abs(lat) <= 90.0
                and abs(lon) <= 180.0):
            return _denied(f"Reposition: bad latitude/longitude {lat!r}, {lon!r}")
        if r.frame not in GLOBAL_FRAMES_RELATIVE + GLOBAL_FRAMES_MSL:
            return _denied(f"Reposition: unsupported frame {r.frame}")
        relative: float | None
        if math.isnan(alt):
            relative = self._telemetry.get().relative_alt_m
            relative = relative if math.isfinite(relative) else None
        else:
            relative = self._relative_alt(r.frame, alt)
        if relative is None:
            return _denied(f"Reposition: bad altitude {alt!r} (frame {r.frame})")
        flags = r.params[1]
        change_mode = (math.isfinite(flags) and 0 <= flags < 2**31
                       and bool(int(flags) & MAV_DO_REPOSITION_FLAGS_CHANGE_MODE))
        return self._vehicle.reposition(lat, lon, relative, change_mode)

    def _condition_yaw(self, r: CommandRequest, source: Source) -> CommandOutcome:
        """CONDITION_YAW: p1 heading [deg, 0..360], p2 rate [deg/s] (0 or NaN: the default),
        p3 direction (-1 counter-clockwise, 1 clockwise, 0 the short way), p4 1 relative /
        0 absolute, as ArduCopter reads them."""
        angle, rate, direction, relative = r.params[0], r.params[1], r.params[2], r.params[3]
        if not (math.isfinite(angle) and 0.0 <= angle <= 360.0):
            return _denied(f"Yaw: angle must be in 0..360 deg, got {angle!r}")
        if math.isnan(rate):
            rate = 0.0
        if not (math.isfinite(rate) and rate >= 0.0):
            return _denied(f"Yaw: rate must be >= 0 deg/s, got {rate!r}")
        if math.isnan(direction):
            direction = 0.0
        if relative not in (0.0, 1.0):
            return _denied(f"Yaw: param4 must be 0 (absolute) or 1 (relative), got {relative!r}")
        turn = -1 if direction < 0.0 else 1 if direction > 0.0 else 0
        return self._vehicle.condition_yaw(angle, rate, turn, relative == 1.0)

    def _set_roi_location(self, r: CommandRequest, source: Source) -> CommandOutcome:
        """DO_SET_ROI_LOCATION / DO_SET_ROI: p5, p6 the point [deg]; lat = lon = 0 switches
        the ROI off, as ArduPilot."""
        lat, lon = r.params[4], r.params[5]
        if not (math.isfinite(lat) and math.isfinite(lon) and abs(lat) <= 90.0
                and abs(lon) <= 180.0):
            return _denied(f"ROI: bad latitude/longitude {lat!r}, {lon!r}")
        if lat == 0.0 and lon == 0.0:
            return self._vehicle.set_roi(None, None)
        return self._vehicle.set_roi(lat, lon)

    def _change_speed(self, r: CommandRequest, source: Source) -> CommandOutcome:
        speed = r.params[1]
        if speed == -1.0:
            return CommandOutcome(Result.ACCEPTED)
        if not (math.isfinite(speed) and 0.0 < speed <= MAX_SPEED_MPS):
            return _denied(f"Speed: must be in (0, {MAX_SPEED_MPS:g}] m/s, got {speed!r}")
        speed_type = r.params[0]
        if speed_type not in (0.0, 1.0, 2.0, 3.0):  # SPEED_TYPE: air, ground, climb, descent
            return _denied(f"Speed: unknown speed type {speed_type!r}")
        return self._vehicle.change_speed(speed, int(speed_type))

    def _mission_start(self, r: CommandRequest, source: Source) -> CommandOutcome:
        first = r.params[0]
        if math.isnan(first):
            first = 0.0
        if not _ok_int(first, 0, 65535):
            return _denied(f"Mission start: bad first item {first!r}")
        return self._vehicle.mission_start(int(first))

    def _set_home(self, r: CommandRequest, source: Source) -> CommandOutcome:
        if r.params[0] == 1.0:
            return self._vehicle.set_home(None, None, None)
        lat, lon, alt = r.params[4], r.params[5], r.params[6]
        if not (math.isfinite(lat) and math.isfinite(lon) and math.isfinite(alt)
                and abs(lat) <= 90.0 and abs(lon) <= 180.0 and -1000.0 <= alt <= 20_000.0):
            return _denied(f"Set home: bad location {lat!r}, {lon!r}, {alt!r}")
        return self._vehicle.set_home(lat, lon, alt)

    def _set_mission_current(self, r: CommandRequest, source: Source) -> CommandOutcome:
        seq = r.params[0]
        if not _ok_int(seq, 0, 65535):
            return _denied(f"Mission: bad item number {seq!r}")
        outcome = self._vehicle.set_mission_current(int(seq))
        if outcome.ok:
            self._missions.announce_current(int(seq))
        return outcome

    def _set_message_interval(self, r: CommandRequest, source: Source) -> CommandOutcome:
        message_id, interval = r.params[0], r.params[1]
        if not _ok_int(message_id, 0, 2**24 - 1) or not _ok_int(interval, -1, 2**31 - 1):
            return _denied(f"Message interval: bad id/interval {message_id!r}, {interval!r}")
        if int(message_id) in ABSENT_SENSOR_MESSAGES:
            return CommandOutcome(Result.FAILED, ABSENT_SENSOR_MESSAGES[int(message_id)])
        return CommandOutcome(self._rates.set_message_interval(
            source.link, int(message_id), int(interval)))

    def _get_message_interval(self, r: CommandRequest, source: Source) -> CommandOutcome:
        message_id = r.params[0]
        if not _ok_int(message_id, 0, 2**24 - 1):
            return _denied(f"Message interval: bad message id {message_id!r}")
        number = int(message_id)
        if number == mavlink2.MAVLINK_MSG_ID_HEARTBEAT:
            interval = 1_000_000
        elif number in NAMES_BY_ID:
            interval = self._rates.interval_us(source.link, NAMES_BY_ID[number]) or -1
        else:
            interval = 0
        self._after_ack.append((self._outbox.mav.message_interval_encode(number, interval),
                                source))
        return CommandOutcome(Result.ACCEPTED)

    def _request_message(self, r: CommandRequest, source: Source) -> CommandOutcome:
        message_id = r.params[0]
        if not _ok_int(message_id, 0, 2**24 - 1):
            return _denied(f"Request message: bad message id {message_id!r}")
        number = int(message_id)
        if number == MSG_ID_AUTOPILOT_VERSION:
            return self._request_capabilities(r, source)
        if number == mavlink2.MAVLINK_MSG_ID_HEARTBEAT:
            self._after_ack.append((self._identity.heartbeat(self._telemetry.get()), source))
            return CommandOutcome(Result.ACCEPTED)
        if number in ABSENT_SENSOR_MESSAGES:
            return CommandOutcome(Result.FAILED, ABSENT_SENSOR_MESSAGES[number])
        name = NAMES_BY_ID.get(number)
        if name is None:
            return CommandOutcome(Result.UNSUPPORTED)
        message = self._rates.build(name)
        if message is None:
            return CommandOutcome(Result.FAILED)
        self._after_ack.append((message, source))
        return CommandOutcome(Result.ACCEPTED)

    def _request_capabilities(self, r: CommandRequest, source: Source) -> CommandOutcome:
        self._after_ack.append((self._identity.autopilot_version(), source))
        return CommandOutcome(Result.ACCEPTED)

    def _unsupported(self, r: CommandRequest, source: Source) -> CommandOutcome:
        return CommandOutcome(Result.UNSUPPORTED)

    def _preflight_storage(self, r: CommandRequest, source: Source) -> CommandOutcome:
        """ArduPilot's PREFLIGHT_STORAGE: param1 2 or 4 erases the stored parameters, which
        keep their values until a reboot reloads the defaults (and any --params file)."""
        if r.params[0] not in STORAGE_RESET_ACTIONS:
            return _denied(f"Storage: action {r.params[0]:g} refused: parameters are stored on "
                           "every PARAM_SET; 2 resets them to the defaults")
        storage = self._storage
        if storage is None:
            return CommandOutcome(Result.FAILED, "Storage: this vehicle stores no parameters")
        try:
            storage.erase()
        except OSError as exc:
            return CommandOutcome(Result.FAILED, f"Storage: cannot erase: {exc.strerror}")
        self._outbox.statustext(MAV_SEVERITY_WARNING, "All parameters reset, reboot board")
        return CommandOutcome(Result.ACCEPTED)

    def _reboot(self, r: CommandRequest, source: Source) -> CommandOutcome:
        """MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN as ArduPilot's handle_preflight_reboot: armed,
        FAILED whatever param1 asks; param1 1 or 3 reboots; anything else (0 "do nothing",
        2 shut down, NaN) is UNSUPPORTED."""
        if self._vehicle.telemetry().armed:
            return CommandOutcome(Result.FAILED, "Reboot: disarm first")
        action = r.params[0]
        if action in REBOOT_ACTIONS:
            outcome = self._vehicle.reboot()
            if outcome.ok:
                self._state_changed()
            return outcome
        return CommandOutcome(Result.UNSUPPORTED)

    def _inject_failure(self, r: CommandRequest, source: Source) -> CommandOutcome:
        """MAV_CMD_INJECT_FAILURE: param1 FAILURE_UNIT, param2 FAILURE_TYPE, param3 instance
        (0 all). Sets the SIM_* parameters of that failure (vehicle.sim_params), each
        announced with PARAM_VALUE; UNSUPPORTED for a failure this vehicle cannot make."""
        unit, kind, instance = r.params[0], r.params[1], r.params[2]
        if math.isnan(instance):
            instance = 0.0
        if not (_ok_int(unit, 0, 255) and _ok_int(kind, 0, 255) and _ok_int(instance, 0, 255)):
            return _denied(f"Inject failure: unit {unit!r}, type {kind!r}, instance "
                           f"{instance!r} must be small integers")
        store = self._params
        values = failure_params(int(unit), int(kind), int(instance), store.values())
        if values is None:
            name = (f"{UNIT_NAMES.get(int(unit), f'unit {int(unit)}')} "
                    f"{TYPE_NAMES.get(int(kind), f'type {int(kind)}')}")
            return CommandOutcome(Result.UNSUPPORTED, f"Inject failure: {name} not supported")
        try:
            store.set_many(values)
        except ParamError as exc:  # the table's values are in range; a guard, not a path
            return CommandOutcome(Result.FAILED, f"Inject failure: {exc}")
        for name in values:  # every link learns the new values, as after a PARAM_SET
            self._after_ack.append((self._param_values.param_value(
                store.index_of(name)), None))
        return CommandOutcome(Result.ACCEPTED)

    # --- SET_MODE -----------------------------------------------------------------------
    def _on_set_mode(self, m: MAVLinkMessage, source: Source) -> None:
        if not m.base_mode & MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            outcome = _denied(f"Mode: base_mode {m.base_mode} lacks the custom-mode flag")
        elif m.custom_mode > 255:
            outcome = _denied(f"Mode: no such mode {m.custom_mode}")
        else:
            outcome = self._change_mode(m.custom_mode)
        self._ack(MSG_ID_SET_MODE, int(outcome.result), source)
        if not outcome.ok and outcome.reason:
            self._outbox.statustext(4, outcome.reason)

    # --- setpoints ----------------------------------------------------------------------
    def _on_set_attitude_target(self, m: MAVLinkMessage, source: Source) -> None:
        mask = m.type_mask
        quaternion: tuple[float, float, float, float] | None = None
        if not mask & ATT_IGNORE_ATTITUDE:
            q = tuple(float(v) for v in m.q)
            norm = math.sqrt(sum(v * v for v in q)) if all(math.isfinite(v) for v in q) else -1.0
            if abs(norm - 1.0) > QUATERNION_NORM_TOLERANCE:
                self._stats["attitude_target_bad_quaternion"] += 1
                return
            quaternion = (q[0] / norm, q[1] / norm, q[2] / norm, q[3] / norm)
        rates: tuple[float, float, float] | None = None
        if mask & 7 != 7:
            given = (m.body_roll_rate, m.body_pitch_rate, m.body_yaw_rate)
            rates = tuple(  # type: ignore[assignment]
                0.0 if mask & bit else value
                for bit, value in zip((1, 2, 4), given, strict=True))
            if not all(math.isfinite(v) for v in rates):  # type: ignore[union-attr]
                self._stats["attitude_target_non_finite"] += 1
                return
        thrust = 0.5
        if not mask & ATT_IGNORE_THRUST:
            thrust = m.thrust
            if not (math.isfinite(thrust) and 0.0 <= thrust <= 1.0):
                self._stats["attitude_target_bad_thrust"] += 1
                return
        if quaternion is None and rates is None:
            self._stats["attitude_target_empty"] += 1
            return
        outcome = self._vehicle.set_attitude_target(quaternion, rates, thrust)
        if not outcome.ok:
            self._stats["attitude_target_refused"] += 1

    @staticmethod
    def _velocity_only(type_mask: int) -> bool:
        """Every position ignored and no velocity: a velocity target (as ArduCopter)."""
        return (type_mask & POS_IGNORE_XYZ == POS_IGNORE_XYZ
                and not type_mask & VEL_IGNORE_XYZ)

    def _velocity_target(self, m: MAVLinkMessage, heading_frame: bool) -> None:
        yaw = None if m.type_mask & POS_IGNORE_YAW else m.yaw
        values = (m.vx, m.vy, m.vz) + (() if yaw is None else (yaw,))
        if not all(math.isfinite(v) and abs(v) <= 1e6 for v in values):
            self._stats["position_target_out_of_range"] += 1
            return
        outcome = self._vehicle.set_velocity_target_ned(m.vx, m.vy, m.vz, yaw,
                                                               heading_frame)
        if not outcome.ok:
            self._stats["velocity_target_refused"] += 1

    def _on_position_target_local(self, m: MAVLinkMessage, source: Source) -> None:
        frame = m.coordinate_frame
        if self._velocity_only(m.type_mask):
            if frame not in VELOCITY_FRAMES_EARTH + VELOCITY_FRAMES_HEADING:
                self._stats["position_target_unsupported_frame"] += 1
                return
            self._velocity_target(m, frame in VELOCITY_FRAMES_HEADING)
            return
        if frame != MAV_FRAME_LOCAL_NED:
            self._stats["position_target_unsupported_frame"] += 1
            return
        if m.type_mask & POS_IGNORE_XYZ:
            self._stats["position_target_unsupported_mask"] += 1
            return
        yaw = None if m.type_mask & POS_IGNORE_YAW else m.yaw
        values = (m.x, m.y, m.z) + (() if yaw is None else (yaw,))
        if not all(math.isfinite(v) and abs(v) <= 1e6 for v in values):
            self._stats["position_target_out_of_range"] += 1
            return
        outcome = self._vehicle.set_position_target_ned(m.x, m.y, m.z, yaw)
        if not outcome.ok:
            self._stats["position_target_refused"] += 1

    def _on_position_target_global(self, m: MAVLinkMessage, source: Source) -> None:
        if m.coordinate_frame not in GLOBAL_FRAMES_RELATIVE + GLOBAL_FRAMES_MSL:
            self._stats["position_target_unsupported_frame"] += 1
            return
        if self._velocity_only(m.type_mask):
            self._velocity_target(m, False)  # velocities of a global target are north/east/down
            return
        if m.type_mask & POS_IGNORE_XYZ:
            self._stats["position_target_unsupported_mask"] += 1
            return
        lat, lon = m.lat_int * 1e-7, m.lon_int * 1e-7
        if abs(lat) > 90.0 or abs(lon) > 180.0:
            self._stats["position_target_out_of_range"] += 1
            return
        relative = self._relative_alt(m.coordinate_frame, m.alt)
        if relative is None:
            self._stats["position_target_out_of_range"] += 1
            return
        outcome = self._vehicle.reposition(lat, lon, relative)
        if not outcome.ok:
            self._stats["position_target_refused"] += 1

    def _on_manual_control(self, m: MAVLinkMessage, source: Source) -> None:
        if m.target not in (0, self._sysid):
            self._stats["wrong_target"] += 1
            return
        limit = MANUAL_AXIS_LIMIT
        if not (abs(m.x) <= limit and abs(m.y) <= limit and abs(m.r) <= limit
                and 0 <= m.z <= limit):
            self._stats["manual_control_out_of_range"] += 1
            return
        self._vehicle.manual_control(m.x / limit, m.y / limit, m.z / limit, m.r / limit)

    def _on_rc_override(self, m: MAVLinkMessage, source: Source) -> None:
        channels = tuple(getattr(m, f"chan{n}_raw") for n in range(1, 9))
        low, high = RC_PWM_RANGE
        if not all(c in RC_RELEASE or low <= c <= high for c in channels):
            self._stats["rc_override_out_of_range"] += 1
            return
        self._vehicle.rc_override(channels)
