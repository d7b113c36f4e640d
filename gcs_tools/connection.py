"""A small MAVLink ground-station client on pymavlink (ardupilotmega dialect, MAVLink 2).

It knows the vehicle only through MAVLink, with ArduPilot Copter conventions, so it works
against any ArduPilot-style copter:

    vehicle = connect("udpin:127.0.0.1:14550", timeout=10.0)
    vehicle.set_mode("GUIDED"); vehicle.arm(); vehicle.takeoff(5.0)
    vehicle.telemetry.relative_alt_m

`Vehicle` reads every message through `recv`, which feeds the `Telemetry` aggregator and sends
our GCS heartbeat (sysid 255, MAV_TYPE_GCS) once a second. Commands are COMMAND_LONG /
COMMAND_INT sent with retries until their COMMAND_ACK comes; a refusal raises `CommandRefused`
carrying the ACK's result name and the STATUSTEXTs the vehicle sent with it ("PreArm: ...").
Waits raise `VehicleTimeout`. Units: SI (m, m/s, s), angles in degrees at this API's edge,
frames NED/FRD as in MAVLink. Time: the host's monotonic clock.
"""

from __future__ import annotations

import math
import os
import time
from collections import deque
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field

os.environ["MAVLINK20"] = "1"  # pymavlink reads it at import: speak MAVLink 2

from pymavlink import mavutil  # noqa: E402

from gcs_tools.missionfiles import GLOBAL_FRAMES, MissionItem  # noqa: E402

mavlink = mavutil.mavlink

DEFAULT_URL = "udpin:127.0.0.1:14550"
"""Where a vehicle sends to a ground station by default (QGroundControl's port)."""

GCS_SYSTEM_ID = 255
"""Our MAVLink system id: ArduPilot's default SYSID_MYGCS."""
GCS_COMPONENT_ID = mavlink.MAV_COMP_ID_MISSIONPLANNER  # 190

COPTER_MODES: dict[str, int] = {
    "STABILIZE": 0, "ACRO": 1, "ALT_HOLD": 2, "AUTO": 3, "GUIDED": 4, "LOITER": 5, "RTL": 6,
    "CIRCLE": 7, "LAND": 9, "DRIFT": 11, "SPORT": 13, "FLIP": 14, "AUTOTUNE": 15,
    "POSHOLD": 16, "BRAKE": 17, "THROW": 18, "AVOID_ADSB": 19, "GUIDED_NOGPS": 20,
    "SMART_RTL": 21, "FLOWHOLD": 22, "FOLLOW": 23, "ZIGZAG": 24, "SYSTEMID": 25,
    "AUTOROTATE": 26, "AUTO_RTL": 27, "TURTLE": 28,
}
"""ArduCopter flight modes: name -> HEARTBEAT custom_mode."""

FORCE_ARM_MAGIC = 2989.0
FORCE_DISARM_MAGIC = 21196.0

LANDED_STATES = {0: "UNDEFINED", 1: "ON_GROUND", 2: "IN_AIR", 3: "TAKEOFF", 4: "LANDING"}
"""MAV_LANDED_STATE (EXTENDED_SYS_STATE.landed_state) names."""

GPS_FIX_NAMES = {0: "NO_GPS", 1: "NO_FIX", 2: "2D", 3: "3D", 4: "DGPS", 5: "RTK_FLOAT",
                 6: "RTK_FIXED", 7: "STATIC", 8: "PPP"}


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


def mode_number(name: str) -> int:
    """ArduCopter custom_mode of a mode name (case-insensitive) or of a number given as text."""
    key = name.strip().upper()
    if key in COPTER_MODES:
        return COPTER_MODES[key]
    if key.isdigit() and int(key) in COPTER_MODES.values():
        return int(key)
    raise ValueError(f"unknown ArduCopter mode {name!r} (known: {', '.join(COPTER_MODES)})")


def mode_name(number: int) -> str:
    """Name of an ArduCopter custom_mode; `MODE(n)` for a number Copter does not define."""
    for name, value in COPTER_MODES.items():
        if value == number:
            return name
    return f"MODE({number})"


def result_name(result: int) -> str:
    """MAV_RESULT name without its prefix: 0 -> ACCEPTED, 4 -> FAILED."""
    entry = mavlink.enums["MAV_RESULT"].get(result)
    return entry.name.removeprefix("MAV_RESULT_") if entry else f"RESULT({result})"


def mission_result_name(result: int) -> str:
    """MAV_MISSION_RESULT name without its prefix: 0 -> ACCEPTED, 4 -> NO_SPACE."""
    entry = mavlink.enums["MAV_MISSION_RESULT"].get(result)
    return entry.name.removeprefix("MAV_MISSION_") if entry else f"RESULT({result})"


def euler_to_quaternion(roll_deg: float, pitch_deg: float, yaw_deg: float
                        ) -> tuple[float, float, float, float]:
    """Quaternion (w, x, y, z) of aerospace ZYX Euler angles [deg] (body FRD w.r.t. NED), as
    SET_ATTITUDE_TARGET.q carries it."""
    half = math.radians(0.5)
    cr, sr = math.cos(roll_deg * half), math.sin(roll_deg * half)
    cp, sp = math.cos(pitch_deg * half), math.sin(pitch_deg * half)
    cy, sy = math.cos(yaw_deg * half), math.sin(yaw_deg * half)
    return (cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy)


def distance_m(lat1: float, lon1: float, lat2: float, lon2: float) -> float:
    """Horizontal distance [m] between two points [deg] (equirectangular; metres apart)."""
    radius = 6378137.0
    north = math.radians(lat2 - lat1) * radius
    east = math.radians(lon2 - lon1) * radius * math.cos(math.radians(0.5 * (lat1 + lat2)))
    return math.hypot(north, east)


class GcsError(Exception):
    """Base of the errors of this client; the message is meant for the user."""


class NoHeartbeat(GcsError):
    """No heartbeat from a vehicle's autopilot within the timeout."""


class VehicleTimeout(GcsError):
    """The vehicle did not answer, or a state was not reached, in time."""


class CommandRefused(GcsError):
    """The vehicle refused: `result` is the result name, `texts` the STATUSTEXTs with it."""

    def __init__(self, what: str, result: str, texts: Sequence[str] = ()) -> None:
        self.what = what
        self.result = result
        self.texts = tuple(texts)
        reason = f": {'; '.join(self.texts)}" if self.texts else ""
        super().__init__(f"{what} refused: {result}{reason}")


@dataclass
class StatusText:
    """One (reassembled) STATUSTEXT: `at` host monotonic time [s], MAV_SEVERITY, text."""

    at: float
    severity: int
    text: str


@dataclass
class Telemetry:
    """The latest vehicle state, fed by `update(message)` with every message of the vehicle.

    Angles [deg] (roll, pitch, yaw of ATTITUDE: FRD w.r.t. NED), altitudes [m] (relative to
    home, and MSL), speeds [m/s], battery voltage [V], current [A] and remaining [%],
    lat/lon [deg]. None until the message that carries a value has been seen.
    """

    mode: int | None = None
    armed: bool | None = None
    system_status: int | None = None
    roll_deg: float | None = None
    pitch_deg: float | None = None
    yaw_deg: float | None = None
    lat_deg: float | None = None
    lon_deg: float | None = None
    alt_msl_m: float | None = None
    relative_alt_m: float | None = None
    climb_mps: float | None = None
    groundspeed_mps: float | None = None
    heading_deg: float | None = None
    battery_v: float | None = None
    battery_a: float | None = None
    battery_pct: int | None = None
    gps_fix: int | None = None
    satellites: int | None = None
    landed_state: int | None = None
    home: tuple[float, float, float] | None = None  # lat, lon [deg], alt MSL [m]
    last_text: StatusText | None = None
    texts: deque[StatusText] = field(default_factory=lambda: deque(maxlen=100))
    heartbeats: int = 0
    last_message_at: float | None = None
    _chunks: dict[int, list[str]] = field(default_factory=dict, repr=False)

    @property
    def mode_name(self) -> str | None:
        return None if self.mode is None else mode_name(self.mode)

    def update(self, msg: object, now: float) -> None:
        """Take what `msg` (a pymavlink message of the vehicle) says; `now` host time [s]."""
        self.last_message_at = now
        handler = getattr(self, "_on_" + msg.get_type(), None)
        if handler is not None:
            handler(msg, now)

    def _on_HEARTBEAT(self, msg, now: float) -> None:
        self.heartbeats += 1
        self.mode = msg.custom_mode
        self.armed = bool(msg.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
        self.system_status = msg.system_status

    def _on_ATTITUDE(self, msg, now: float) -> None:
        self.roll_deg = math.degrees(msg.roll)
        self.pitch_deg = math.degrees(msg.pitch)
        self.yaw_deg = math.degrees(msg.yaw) % 360.0

    def _on_GLOBAL_POSITION_INT(self, msg, now: float) -> None:
        if msg.lat != 0 or msg.lon != 0:
            self.lat_deg = msg.lat * 1e-7
            self.lon_deg = msg.lon * 1e-7
        self.alt_msl_m = msg.alt * 1e-3
        self.relative_alt_m = msg.relative_alt * 1e-3
        self.groundspeed_mps = math.hypot(msg.vx, msg.vy) * 0.01
        self.climb_mps = -msg.vz * 0.01
        if msg.hdg != 65535:
            self.heading_deg = msg.hdg * 0.01

    def _on_VFR_HUD(self, msg, now: float) -> None:
        self.groundspeed_mps = float(msg.groundspeed)
        self.climb_mps = float(msg.climb)
        self.heading_deg = float(msg.heading)

    def _on_SYS_STATUS(self, msg, now: float) -> None:
        if msg.voltage_battery not in (0, 65535):
            self.battery_v = msg.voltage_battery * 1e-3
        self.battery_a = None if msg.current_battery == -1 else msg.current_battery * 0.01
        self.battery_pct = None if msg.battery_remaining == -1 else msg.battery_remaining

    def _on_GPS_RAW_INT(self, msg, now: float) -> None:
        self.gps_fix = msg.fix_type
        self.satellites = None if msg.satellites_visible == 255 else msg.satellites_visible

    def _on_EXTENDED_SYS_STATE(self, msg, now: float) -> None:
        self.landed_state = msg.landed_state

    def _on_HOME_POSITION(self, msg, now: float) -> None:
        self.home = (msg.latitude * 1e-7, msg.longitude * 1e-7, msg.altitude * 1e-3)

    def _on_STATUSTEXT(self, msg, now: float) -> None:
        text = msg.text if isinstance(msg.text, str) else msg.text.decode("utf-8", "replace")
        text = text.rstrip("\0")
        chunk_id = getattr(msg, "id", 0)
        if chunk_id:
            parts = self._chunks.setdefault(chunk_id, [])
            parts.append(text)
            if len(text) >= 50:  # a full chunk: more follow
                return
            text = "".join(self._chunks.pop(chunk_id))
        entry = StatusText(now, msg.severity, text)
        self.texts.append(entry)
        self.last_text = entry

    def texts_since(self, since: float, max_severity: int = mavlink.MAV_SEVERITY_WARNING
                    ) -> list[str]:
        """Texts received at or after `since` with severity at most `max_severity` (the
        warnings, errors and criticals that explain a refusal), oldest first, no repeats."""
        found: list[str] = []
        for entry in self.texts:
            if entry.at >= since and entry.severity <= max_severity and entry.text not in found:
                found.append(entry.text)
        return found


@dataclass(frozen=True)
class LogEntry:
    """One onboard log as LOG_ENTRY lists it: id (1..N, oldest first), size [bytes] and
    time_utc [s since 1970, 0 = unknown]."""

    id: int
    size: int
    time_utc: int


@dataclass(frozen=True)
class ParamValue:
    """One parameter as PARAM_VALUE carries it: value (an int for the integer MAV_PARAM_TYPEs,
    which ArduPilot sends C-cast to float), MAV_PARAM_TYPE, index."""

    name: str
    value: float | int
    param_type: int
    index: int


INTEGER_PARAM_TYPES = frozenset({1, 2, 3, 4, 5, 6, 7, 8})
"""MAV_PARAM_TYPE UINT8 .. INT64."""


def _param_value(msg) -> ParamValue:
    name = msg.param_id if isinstance(msg.param_id, str) else msg.param_id.decode()
    name = name.rstrip("\0")
    value: float | int = float(msg.param_value)
    if msg.param_type in INTEGER_PARAM_TYPES and math.isfinite(value):
        value = int(value)
    return ParamValue(name, value, msg.param_type, msg.param_index)


ProgressCallback = Callable[[int, int], None]
"""progress(done, total): items or parameters transferred so far out of total."""


def check_param_name(name: str) -> str:
    """A parameter name as MAVLink carries it: 1..16 printable ASCII characters, no spaces."""
    if not 1 <= len(name) <= 16 or not all(33 <= ord(c) < 127 for c in name):
        raise ValueError(f"bad parameter name {name!r}: 1..16 printable characters, no spaces")
    return name


class Vehicle:
    """One vehicle (system id `target_system`, component `target_component`) on an open
    pymavlink connection. `timeout` [s]: default wait for each answer; `retries`: how many
    times a command or request is sent before giving up; `ack_timeout` [s] between tries."""

    def __init__(self, master: mavutil.mavfile, target_system: int, target_component: int = 1,
                 timeout: float = 10.0, retries: int = 3, ack_timeout: float = 1.0) -> None:
        self.master = master
        self.target_system = target_system
        self.target_component = target_component
        self.timeout = timeout
        self.retries = retries
        self.ack_timeout = ack_timeout
        self.telemetry = Telemetry()
        self._next_heartbeat = 0.0
        self._start = time.monotonic()

    # ----------------------------------------------------------------- receiving

    def close(self) -> None:
        self.master.close()

    def send_heartbeat(self) -> None:
        """Our GCS heartbeat (MAV_TYPE_GCS, autopilot INVALID)."""
        self.master.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID,
                                       0, 0, mavlink.MAV_STATE_ACTIVE)
        self._next_heartbeat = time.monotonic() + 1.0

    def recv(self, timeout: float) -> object | None:
        """The next message of our vehicle within `timeout` [s] (None if none came). Every
        message of the vehicle updates `telemetry`; the GCS heartbeat is sent when due."""
        deadline = time.monotonic() + max(0.0, timeout)
        while True:
            now = time.monotonic()
            if now >= self._next_heartbeat:
                self.send_heartbeat()
            wait = min(deadline, self._next_heartbeat) - now
            msg = self.master.recv_match(blocking=True, timeout=max(0.0, wait))
            now = time.monotonic()
            if msg is not None and msg.get_type() != "BAD_DATA" \
                    and msg.get_srcSystem() == self.target_system:
                if msg.get_srcComponent() == self.target_component:
                    self.telemetry.update(msg, now)
                return msg
            if now >= deadline:
                return None

    def wait_for(self, predicate: Callable[[object], bool], timeout: float, what: str):
        """The first message for which `predicate(msg)` is true; `VehicleTimeout` naming
        `what` after `timeout` [s]."""
        deadline = time.monotonic() + timeout
        while True:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                raise VehicleTimeout(f"timed out after {timeout:g} s waiting for {what}")
            msg = self.recv(remaining)
            if msg is not None and predicate(msg):
                return msg

    def wait_until(self, condition: Callable[[Telemetry], bool], timeout: float,
                   what: str) -> None:
        """Receive until `condition(telemetry)` holds; `VehicleTimeout` after `timeout` [s]."""
        if condition(self.telemetry):
            return
        self.wait_for(lambda _msg: condition(self.telemetry), timeout, what)

    def pump(self, duration: float) -> None:
        """Receive (and aggregate) for `duration` [s]."""
        deadline = time.monotonic() + duration
        while (remaining := deadline - time.monotonic()) > 0:
            self.recv(remaining)

    def _from_vehicle(self, msg, kind: str | Iterable[str]) -> bool:
        kinds = {kind} if isinstance(kind, str) else set(kind)
        return msg.get_type() in kinds and msg.get_srcComponent() == self.target_component

    # ----------------------------------------------------------------- commands

    def command(self, command: int, params: Sequence[float] = (), *, use_int: bool = False,
                frame: int = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, what: str = "",
                ) -> int:
        """Send COMMAND_LONG (or COMMAND_INT with `use_int`: params[4], params[5] are x, y as
        1e7 deg integers) until its COMMAND_ACK comes, `retries` tries `ack_timeout` apart
        (IN_PROGRESS keeps waiting). Returns the MAV_RESULT; raises `CommandRefused` for any
        result but ACCEPTED (with the STATUSTEXTs of the vehicle since the first send, and for
        0.3 s after the ACK), `VehicleTimeout` without an ACK."""
        if not what:
            entry = mavlink.enums["MAV_CMD"].get(command)
            what = entry.name if entry else f"command {command}"
        p = [float(v) for v in params] + [0.0] * (7 - len(params))
        sent_at = time.monotonic()
        for attempt in range(self.retries):
            if use_int:
                self.master.mav.command_int_send(
                    self.target_system, self.target_component, frame, command, 0, 0,
                    p[0], p[1], p[2], p[3], int(p[4]), int(p[5]), p[6])
            else:
                self.master.mav.command_long_send(
                    self.target_system, self.target_component, command, attempt,
                    p[0], p[1], p[2], p[3], p[4], p[5], p[6])
            try:
                ack = self.wait_for(
                    lambda m: self._from_vehicle(m, "COMMAND_ACK") and m.command == command
                    and m.result != mavlink.MAV_RESULT_IN_PROGRESS,
                    self.ack_timeout, f"the COMMAND_ACK of {what}")
            except VehicleTimeout:
                continue
            if ack.result == mavlink.MAV_RESULT_ACCEPTED:
                return ack.result
            self.pump(0.3)  # the STATUSTEXT explaining a refusal may follow the ACK
            raise CommandRefused(what, result_name(ack.result),
                                 self.telemetry.texts_since(sent_at))
        raise VehicleTimeout(f"no COMMAND_ACK for {what} after {self.retries} tries "
                             f"{self.ack_timeout:g} s apart")

    def arm(self, force: bool = False, retry_for: float = 0.0) -> None:
        """Arm (MAV_CMD_COMPONENT_ARM_DISARM, p2 2989 to force) and wait for SAFETY_ARMED in
        the heartbeat. A refused arm is tried again every second for `retry_for` [s] (pre-arm
        checks that pass once the estimator converges); the last refusal is raised."""
        deadline = time.monotonic() + retry_for
        while True:
            try:
                self.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM,
                             [1, FORCE_ARM_MAGIC if force else 0], what="arm")
                break
            except CommandRefused:
                if time.monotonic() + 1.0 > deadline:
                    raise
                self.pump(1.0)
        self.wait_until(lambda t: t.armed is True, self.timeout, "the heartbeat to show armed")

    def inject_failure(self, unit: str, failure_type: str, instance: int = 0) -> None:
        """MAV_CMD_INJECT_FAILURE (what MAVSDK's failure plugin sends): ``unit`` and
        ``failure_type`` by short name (FAILURE_UNITS, FAILURE_TYPES; OK clears it),
        ``instance`` 0 = all, n = the n-th. CommandRefused when the vehicle cannot make it
        (UNSUPPORTED)."""
        if isinstance(instance, bool) or not isinstance(instance, int) or instance < 0:
            raise ValueError(f"failure instance must be an integer >= 0, got {instance!r}")
        self.command(mavlink.MAV_CMD_INJECT_FAILURE,
                     [failure_code("unit", unit), failure_code("type", failure_type), instance],
                     what=f"inject failure {unit.upper()} {failure_type.upper()}")

    def disarm(self, force: bool = False) -> None:
        """Disarm (p2 21196 forces it in flight) and wait for the heartbeat to show disarmed."""
        self.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM,
                     [0, FORCE_DISARM_MAGIC if force else 0], what="disarm")
        self.wait_until(lambda t: t.armed is False, self.timeout,
                        "the heartbeat to show disarmed")

    def set_mode(self, name: str) -> int:
        """MAV_CMD_DO_SET_MODE to an ArduCopter mode (name or number); waits for the mode in
        the heartbeat. Returns the custom_mode."""
        number = mode_number(name)
        self.command(mavlink.MAV_CMD_DO_SET_MODE,
                     [mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, number],
                     what=f"mode {mode_name(number)}")
        self.wait_until(lambda t: t.mode == number, self.timeout,
                        f"the heartbeat to show mode {mode_name(number)}")
        return number

    def takeoff(self, altitude_m: float, tolerance_m: float = 0.5, within: float = 60.0
                ) -> None:
        """MAV_CMD_NAV_TAKEOFF to `altitude_m` above home, then wait (up to `within` [s])
        until the relative altitude is within `tolerance_m` of it."""
        _check_finite(altitude_m=altitude_m, tolerance_m=tolerance_m, within=within)
        self.command(mavlink.MAV_CMD_NAV_TAKEOFF, [0, 0, 0, math.nan, 0, 0, altitude_m],
                     what=f"takeoff to {altitude_m:g} m")
        self.wait_until(
            lambda t: t.relative_alt_m is not None
            and abs(t.relative_alt_m - altitude_m) <= tolerance_m,
            within, f"the altitude to reach {altitude_m:g} +- {tolerance_m:g} m")

    def land(self, within: float = 120.0) -> None:
        """MAV_CMD_NAV_LAND here, then wait (up to `within` [s]) until the vehicle is on the
        ground and disarmed (ArduCopter disarms on touchdown in LAND)."""
        self.command(mavlink.MAV_CMD_NAV_LAND, [0, 0, 0, math.nan, 0, 0, 0], what="land")
        self.wait_until(lambda t: t.armed is False and t.landed_state in (None, 1), within,
                        "landing (on the ground and disarmed)")

    def rtl(self) -> None:
        """MAV_CMD_NAV_RETURN_TO_LAUNCH; waits for mode RTL in the heartbeat."""
        self.command(mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH, what="RTL")
        number = COPTER_MODES["RTL"]
        self.wait_until(lambda t: t.mode == number, self.timeout,
                        "the heartbeat to show mode RTL")

    def goto(self, lat_deg: float, lon_deg: float, rel_alt_m: float, radius_m: float = 1.0,
             within: float | None = 120.0) -> None:
        """MAV_CMD_DO_REPOSITION as COMMAND_INT (frame GLOBAL_RELATIVE_ALT_INT, flag "change
        to GUIDED"), then, unless `within` is None, wait up to `within` [s] until the vehicle
        is within `radius_m` horizontally and 1 m vertically of the point."""
        _check_finite(lat_deg=lat_deg, lon_deg=lon_deg, rel_alt_m=rel_alt_m, radius_m=radius_m)
        if abs(lat_deg) > 90 or abs(lon_deg) > 180:
            raise ValueError(f"latitude/longitude out of range: {lat_deg}, {lon_deg}")
        self.command(mavlink.MAV_CMD_DO_REPOSITION,
                     [-1, mavlink.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE, 0, math.nan,
                      round(lat_deg * 1e7), round(lon_deg * 1e7), rel_alt_m],
                     use_int=True, what=f"goto {lat_deg:.7f} {lon_deg:.7f} {rel_alt_m:g} m")
        if within is None:
            return

        def arrived(t: Telemetry) -> bool:
            return (t.lat_deg is not None and t.relative_alt_m is not None
                    and distance_m(t.lat_deg, t.lon_deg, lat_deg, lon_deg) <= radius_m
                    and abs(t.relative_alt_m - rel_alt_m) <= 1.0)

        self.wait_until(arrived, within, f"arrival within {radius_m:g} m of the point")

    def attitude(self, roll_deg: float, pitch_deg: float, yaw_deg: float | None,
                 thrust: float, duration: float, rate_hz: float = 20.0) -> None:
        """SET_ATTITUDE_TARGET (body rates ignored) at `rate_hz` for `duration` [s]: roll,
        pitch, yaw [deg] (yaw None: the current yaw), thrust 0..1 (0.5 holds altitude in
        ArduPilot's guided attitude control). Needs GUIDED or GUIDED_NOGPS (no ACK exists)."""
        _check_finite(roll_deg=roll_deg, pitch_deg=pitch_deg, thrust=thrust, duration=duration)
        if not abs(roll_deg) <= 90 or not abs(pitch_deg) <= 90:
            raise ValueError(f"roll and pitch must be within +-90 deg, got {roll_deg}, "
                             f"{pitch_deg}")
        if not 0.0 <= thrust <= 1.0:
            raise ValueError(f"thrust must be in 0..1, got {thrust}")
        if duration < 0:
            raise ValueError(f"duration must be >= 0 s, got {duration}")
        self.wait_until(lambda t: t.mode is not None and t.yaw_deg is not None, self.timeout,
                        "the heartbeat and ATTITUDE")
        guided = {COPTER_MODES["GUIDED"], COPTER_MODES["GUIDED_NOGPS"]}
        if self.telemetry.mode not in guided:
            raise CommandRefused("attitude", "not sent",
                                 [f"attitude targets need GUIDED or GUIDED_NOGPS, mode is "
                                  f"{self.telemetry.mode_name}"])
        if yaw_deg is None:
            yaw_deg = self.telemetry.yaw_deg
        _check_finite(yaw_deg=yaw_deg)
        q = euler_to_quaternion(roll_deg, pitch_deg, yaw_deg)
        ignore_rates = (mavlink.ATTITUDE_TARGET_TYPEMASK_BODY_ROLL_RATE_IGNORE
                        | mavlink.ATTITUDE_TARGET_TYPEMASK_BODY_PITCH_RATE_IGNORE
                        | mavlink.ATTITUDE_TARGET_TYPEMASK_BODY_YAW_RATE_IGNORE)
        start = time.monotonic()
        period = 1.0 / rate_hz
        sends = 0
        while True:
            now = time.monotonic()
            if now - start >= duration and sends > 0:
                break
            boot_ms = int((now - self._start) * 1000) & 0xFFFFFFFF
            self.master.mav.set_attitude_target_send(
                boot_ms, self.target_system, self.target_component, ignore_rates, q,
                0.0, 0.0, 0.0, thrust)
            sends += 1
            next_send = start + sends * period
            self.pump(max(0.0, min(next_send, start + duration) - time.monotonic()))

    # ----------------------------------------------------------------- parameters

    def param_list(self, progress: ProgressCallback | None = None, gap_timeout: float = 0.5
                   ) -> dict[str, ParamValue]:
        """All parameters (PARAM_REQUEST_LIST), in index order. When nothing new comes for
        `gap_timeout` [s], the missing indexes are re-requested (PARAM_REQUEST_READ, up to 20
        at a time), `retries` rounds without progress at most; `progress(received, total)`
        after each new one."""
        by_index: dict[int, ParamValue] = {}
        total: int | None = None
        self.master.mav.param_request_list_send(self.target_system, self.target_component)
        idle_rounds = 0
        while total is None or len(by_index) < total:
            try:
                msg = self.wait_for(lambda m: self._from_vehicle(m, "PARAM_VALUE"),
                                    gap_timeout, "PARAM_VALUE")
            except VehicleTimeout:
                idle_rounds += 1
                if idle_rounds > self.retries:
                    got = "nothing" if total is None else f"{len(by_index)} of {total}"
                    raise VehicleTimeout(f"parameter download stalled: got {got}") from None
                if total is None:
                    self.master.mav.param_request_list_send(self.target_system,
                                                            self.target_component)
                else:
                    missing = [i for i in range(total) if i not in by_index][:20]
                    for index in missing:
                        self.master.mav.param_request_read_send(
                            self.target_system, self.target_component, b"", index)
                continue
            value = _param_value(msg)
            total = msg.param_count if total is None else total
            if 0 <= value.index < total and value.index not in by_index:
                by_index[value.index] = value
                idle_rounds = 0
                if progress is not None:
                    progress(len(by_index), total)
        return {v.name: v for _, v in sorted(by_index.items())}

    def param_get(self, name: str) -> ParamValue:
        """One parameter by name (PARAM_REQUEST_READ, `retries` tries)."""
        check_param_name(name)
        for _ in range(self.retries):
            self.master.mav.param_request_read_send(self.target_system, self.target_component,
                                                    name.encode(), -1)
            try:
                msg = self.wait_for(lambda m: self._from_vehicle(m, "PARAM_VALUE")
                                    and _param_value(m).name == name,
                                    self.ack_timeout, f"PARAM_VALUE {name}")
            except VehicleTimeout:
                continue
            return _param_value(msg)
        raise VehicleTimeout(f"no parameter {name} on the vehicle (no PARAM_VALUE after "
                             f"{self.retries} requests)")

    def param_set(self, name: str, value: float, param_type: int | None = None) -> ParamValue:
        """PARAM_SET and wait for the echoed PARAM_VALUE. `param_type` (MAV_PARAM_TYPE): from
        a `param_get` when None. A value the vehicle did not store (the echo differs) raises
        `CommandRefused` with the vehicle's STATUSTEXT."""
        check_param_name(name)
        _check_finite(value=value)
        if param_type is None:
            param_type = self.param_get(name).param_type
        if param_type in INTEGER_PARAM_TYPES and not float(value).is_integer():
            raise ValueError(f"{name} is an integer parameter, got {value!r}")
        sent_at = time.monotonic()
        for _ in range(self.retries):
            self.master.mav.param_set_send(self.target_system, self.target_component,
                                           name.encode(), float(value), param_type)
            try:
                msg = self.wait_for(lambda m: self._from_vehicle(m, "PARAM_VALUE")
                                    and _param_value(m).name == name,
                                    self.ack_timeout, f"the PARAM_VALUE echo of {name}")
            except VehicleTimeout:
                continue
            echoed = _param_value(msg)
            if not math.isclose(float(echoed.value), float(value), rel_tol=1e-6, abs_tol=1e-6):
                self.pump(0.3)
                raise CommandRefused(f"set {name} {value:g}", f"kept {echoed.value:g}",
                                     self.telemetry.texts_since(sent_at))
            return echoed
        raise VehicleTimeout(f"no PARAM_VALUE echo for {name} after {self.retries} tries")

    # ----------------------------------------------------------------- missions

    def _item_int(self, seq: int, item: MissionItem, mission_type: int) -> None:
        scale = 1e7 if item.frame in GLOBAL_FRAMES else 1e4
        self.master.mav.mission_item_int_send(
            self.target_system, self.target_component, seq, item.frame, item.command,
            item.current, item.autocontinue, item.param1, item.param2, item.param3,
            item.param4, round(item.x * scale), round(item.y * scale), item.z, mission_type)

    def mission_upload(self, items: Sequence[MissionItem], mission_type: int = 0,
                       progress: ProgressCallback | None = None) -> None:
        """Upload `items` (item 0 is home for ArduPilot): MISSION_COUNT, then each
        MISSION_ITEM_INT the vehicle requests, until its MISSION_ACK. Silence for
        `ack_timeout` resends the last message, `retries` times at most. A MISSION_ACK other
        than ACCEPTED raises `CommandRefused` naming the result and the item."""
        count = len(items)
        self.master.mav.mission_count_send(self.target_system, self.target_component, count,
                                           mission_type)
        resend_seq: int | None = None  # what silence resends: None the count, else that item
        last_seq = -1
        silent = 0
        kinds = ("MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK")
        while True:
            try:
                msg = self.wait_for(
                    lambda m: self._from_vehicle(m, kinds)
                    and getattr(m, "mission_type", 0) == mission_type,
                    self.ack_timeout, "a mission request")
            except VehicleTimeout:
                silent += 1
                if silent > self.retries:
                    raise VehicleTimeout(f"mission upload stalled after item {last_seq} of "
                                         f"{count}") from None
                if resend_seq is None:
                    self.master.mav.mission_count_send(self.target_system,
                                                       self.target_component, count,
                                                       mission_type)
                else:
                    self._item_int(resend_seq, items[resend_seq], mission_type)
                continue
            silent = 0
            if msg.get_type() == "MISSION_ACK":
                if msg.type != mavlink.MAV_MISSION_ACCEPTED:
                    where = f" (at item {last_seq})" if last_seq >= 0 else ""
                    raise CommandRefused(f"mission upload{where}",
                                         mission_result_name(msg.type))
                if last_seq != count - 1:
                    raise GcsError(f"vehicle accepted the mission after item {last_seq} of "
                                   f"{count}")
                return
            seq = msg.seq
            if not 0 <= seq < count:
                continue
            self._item_int(seq, items[seq], mission_type)
            resend_seq = seq
            if seq > last_seq:
                last_seq = seq
                if progress is not None:
                    progress(seq + 1, count)

    def mission_download(self, mission_type: int = 0,
                         progress: ProgressCallback | None = None) -> list[MissionItem]:
        """The vehicle's items: MISSION_REQUEST_LIST -> MISSION_COUNT, MISSION_REQUEST_INT
        for each seq (`retries` tries each), then MISSION_ACK ACCEPTED."""
        count_msg = None
        for _ in range(self.retries):
            self.master.mav.mission_request_list_send(self.target_system, self.target_component,
                                                      mission_type)
            try:
                count_msg = self.wait_for(
                    lambda m: self._from_vehicle(m, "MISSION_COUNT")
                    and getattr(m, "mission_type", 0) == mission_type,
                    self.ack_timeout, "MISSION_COUNT")
                break
            except VehicleTimeout:
                continue
        if count_msg is None:
            raise VehicleTimeout(f"no MISSION_COUNT after {self.retries} requests")
        items: list[MissionItem] = []
        for seq in range(count_msg.count):
            items.append(self._download_item(seq, mission_type))
            if progress is not None:
                progress(seq + 1, count_msg.count)
        self.master.mav.mission_ack_send(self.target_system, self.target_component,
                                         mavlink.MAV_MISSION_ACCEPTED, mission_type)
        return items

    def _download_item(self, seq: int, mission_type: int) -> MissionItem:
        for _ in range(self.retries):
            self.master.mav.mission_request_int_send(self.target_system, self.target_component,
                                                     seq, mission_type)
            try:
                msg = self.wait_for(
                    lambda m: (self._from_vehicle(m, ("MISSION_ITEM_INT", "MISSION_ITEM"))
                               and m.seq == seq) or self._from_vehicle(m, "MISSION_ACK"),
                    self.ack_timeout, f"mission item {seq}")
            except VehicleTimeout:
                continue
            if msg.get_type() == "MISSION_ACK":
                raise CommandRefused(f"mission download of item {seq}",
                                     mission_result_name(msg.type))
            if msg.get_type() == "MISSION_ITEM_INT":
                scale = 1e7 if msg.frame in GLOBAL_FRAMES else 1e4
                x, y = msg.x / scale, msg.y / scale
            else:
                x, y = float(msg.x), float(msg.y)
            return MissionItem(msg.frame, msg.command, msg.current, msg.autocontinue,
                               float(msg.param1), float(msg.param2), float(msg.param3),
                               float(msg.param4), x, y, float(msg.z))
        raise VehicleTimeout(f"no mission item {seq} after {self.retries} requests")

    def mission_clear(self, mission_type: int = 0) -> None:
        """MISSION_CLEAR_ALL until its MISSION_ACK (`CommandRefused` unless ACCEPTED)."""
        for _ in range(self.retries):
            self.master.mav.mission_clear_all_send(self.target_system, self.target_component,
                                                   mission_type)
            try:
                ack = self.wait_for(lambda m: self._from_vehicle(m, "MISSION_ACK"),
                                    self.ack_timeout, "MISSION_ACK")
            except VehicleTimeout:
                continue
            if ack.type != mavlink.MAV_MISSION_ACCEPTED:
                raise CommandRefused("mission clear", mission_result_name(ack.type))
            return
        raise VehicleTimeout(f"no MISSION_ACK for the mission clear after {self.retries} tries")

    # ------------------------------------------------------------------ onboard logs

    def log_list(self, gap_timeout: float = 1.0) -> list[LogEntry]:
        """The vehicle's onboard logs (LOG_REQUEST_LIST, one LOG_ENTRY each), oldest first;
        re-asked `retries` times when the list stays incomplete."""
        entries: dict[int, LogEntry] = {}
        total: int | None = None
        for _ in range(self.retries):
            self.master.mav.log_request_list_send(self.target_system, self.target_component,
                                                  0, 0xFFFF)
            heard = time.monotonic()
            while (wait := heard + gap_timeout - time.monotonic()) > 0:
                msg = self.recv(wait)
                if msg is None or not self._from_vehicle(msg, "LOG_ENTRY"):
                    continue
                heard = time.monotonic()
                total = msg.num_logs
                if msg.id > 0:
                    entries[msg.id] = LogEntry(msg.id, msg.size, msg.time_utc)
                if len(entries) >= total:
                    return [entries[k] for k in sorted(entries)]
        if total is None:
            raise VehicleTimeout(f"no LOG_ENTRY after {self.retries} LOG_REQUEST_LISTs")
        raise VehicleTimeout(f"got {len(entries)} of {total} LOG_ENTRYs")

    def log_download(self, log_id: int, progress: ProgressCallback | None = None,
                     gap_timeout: float = 1.0) -> bytes:
        """The bytes of onboard log `log_id`: LOG_REQUEST_DATA for the whole log, then for
        every piece still missing (LOG_DATA lost on the way) until complete, then
        LOG_REQUEST_END. `GcsError` for an id the vehicle does not list."""
        sizes = {e.id: e.size for e in self.log_list()}
        if log_id not in sizes:
            raise GcsError(f"no log {log_id} on the vehicle (it has "
                           f"{', '.join(map(str, sizes)) or 'none'})")
        size = sizes[log_id]
        pieces: dict[int, bytes] = {}
        requests = [(0, size)]
        stalls = 0
        while requests:
            for ofs, count in requests:
                self.master.mav.log_request_data_send(self.target_system,
                                                      self.target_component, log_id, ofs, count)
            got_any = False
            heard = time.monotonic()
            while (wait := heard + gap_timeout - time.monotonic()) > 0:
                msg = self.recv(wait)
                if msg is None or not (self._from_vehicle(msg, "LOG_DATA") and msg.id == log_id):
                    continue
                heard = time.monotonic()
                got_any = True
                if msg.count and msg.ofs < size:
                    pieces[msg.ofs] = bytes(msg.data[:msg.count])
                if progress is not None:
                    progress(sum(len(p) for p in pieces.values()), size)
                if not _missing(pieces, size):
                    break
            requests = _missing(pieces, size)
            stalls = 0 if got_any else stalls + 1
            if requests and stalls >= self.retries:
                self.master.mav.log_request_end_send(self.target_system, self.target_component)
                raise VehicleTimeout(f"log {log_id}: no LOG_DATA for {requests[0][1]} bytes "
                                     f"at offset {requests[0][0]} after {self.retries} tries")
        self.master.mav.log_request_end_send(self.target_system, self.target_component)
        data = b"".join(pieces[o] for o in sorted(pieces))
        return data[:size]

    def log_erase(self) -> None:
        """LOG_ERASE, then check that the vehicle lists no log (`GcsError` otherwise)."""
        self.master.mav.log_erase_send(self.target_system, self.target_component)
        self.pump(0.2)
        left = self.log_list()
        if left:
            raise GcsError(f"log erase: the vehicle still lists {len(left)} log(s)")


def _missing(pieces: dict[int, bytes], size: int) -> list[tuple[int, int]]:
    """The (offset, count) ranges of [0, size) that ``pieces`` (offset -> bytes) lack."""
    gaps: list[tuple[int, int]] = []
    at = 0
    for ofs in sorted(pieces):
        if ofs > at:
            gaps.append((at, ofs - at))
        at = max(at, ofs + len(pieces[ofs]))
    if at < size:
        gaps.append((at, size - at))
    return gaps


def _check_finite(**values: float) -> None:
    for name, value in values.items():
        if not isinstance(value, int | float) or not math.isfinite(value):
            raise ValueError(f"{name} must be a finite number, got {value!r}")


def connect(url: str = DEFAULT_URL, timeout: float = 10.0, sysid: int | None = None,
            retries: int = 3, ack_timeout: float = 1.0) -> Vehicle:
    """Open a pymavlink connection (`url` as mavutil takes it: udpin:HOST:PORT,
    udpout:HOST:PORT, tcp:HOST:PORT, a serial device...) and wait up to `timeout` [s] for
    the heartbeat of a vehicle's autopilot (component 1, autopilot not INVALID, type not
    GCS; system `sysid` when given). Raises `NoHeartbeat` or `GcsError` (bad URL)."""
    try:
        master = mavutil.mavlink_connection(url, source_system=GCS_SYSTEM_ID,
                                            source_component=GCS_COMPONENT_ID,
                                            dialect="ardupilotmega", autoreconnect=False)
    except Exception as error:  # pymavlink raises what the transport raises
        raise GcsError(f"cannot open {url!r}: {error}") from None
    deadline = time.monotonic() + timeout
    while True:
        remaining = deadline - time.monotonic()
        if remaining <= 0:
            master.close()
            who = "a vehicle" if sysid is None else f"system {sysid}"
            raise NoHeartbeat(f"no heartbeat from {who} on {url} within {timeout:g} s")
        msg = master.recv_match(type="HEARTBEAT", blocking=True, timeout=min(remaining, 1.0))
        if msg is None:
            continue
        if (msg.get_srcComponent() == mavlink.MAV_COMP_ID_AUTOPILOT1
                and msg.autopilot != mavlink.MAV_AUTOPILOT_INVALID
                and msg.type != mavlink.MAV_TYPE_GCS
                and (sysid is None or msg.get_srcSystem() == sysid)):
            vehicle = Vehicle(master, msg.get_srcSystem(), msg.get_srcComponent(), timeout,
                              retries, ack_timeout)
            vehicle.telemetry.update(msg, time.monotonic())
            return vehicle
