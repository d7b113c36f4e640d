"""Flight scenarios for `gcs fly`: the TOML format, parsed and validated into frozen records.

A scenario is a ``[vehicle]`` table (how to build the in-process vehicle) and an array of
``[[step]]`` tables run in order. Each step has exactly one action key (``mode``, ``arm``,
``takeoff``, ``wait``, ``attitude``, ``goto``, ``land``, ``rtl``, ``param``, ``mission``,
``fail``, ``disturb``, ``heartbeat``, ``expect``) and the modifiers that action takes (``for``,
``within``, ``between``, ``equals``, ``timeout``, ``name``). Everything is checked before the
flight starts: a bad scenario is a ValueError naming the file, the step and the value, never a
failure half-way through a flight. Units: SI, angles in degrees, times in simulated seconds.
See docs/gcs.md, section "gcs fly".
"""

from __future__ import annotations

import math
import sys
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from gcs_tools.client.action import FAILURE_TYPES, FAILURE_UNITS
from gcs_tools.client.telemetry import COPTER_MODES, LANDED_STATES
from gcs_tools.missionfiles import MissionFileError, MissionItem, read_mission
from sitl.geodesy import DEFAULT_HOME, Home

if TYPE_CHECKING:
    from sitl.physics.disturbances import Impulse
    from sitl.physics.wind import DiscreteGust

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

#: MAV_STATE names of HEARTBEAT.system_status.
SYSTEM_STATUS_NAMES: dict[int, str] = {
    0: "UNINIT", 1: "BOOT", 2: "CALIBRATING", 3: "STANDBY", 4: "ACTIVE", 5: "CRITICAL",
    6: "EMERGENCY", 7: "POWEROFF", 8: "FLIGHT_TERMINATION",
}


@dataclass(frozen=True)
class TelemetryField:
    """A value a check can test: its kind (``number``, ``bool`` or ``text``), unit, source."""

    kind: str
    unit: str
    source: str


#: The telemetry fields of ``expect``, all from MAVLink messages (gcs_tools.client.telemetry,
#: read by gcs_tools.runner.field_value). Angles are those of ATTITUDE: FRD w.r.t. NED.
FIELDS: dict[str, TelemetryField] = {
    "relative_alt": TelemetryField("number", "m", "GLOBAL_POSITION_INT.relative_alt (above home)"),
    "alt": TelemetryField("number", "m", "GLOBAL_POSITION_INT.alt (MSL)"),
    "lat": TelemetryField("number", "deg", "GLOBAL_POSITION_INT.lat"),
    "lon": TelemetryField("number", "deg", "GLOBAL_POSITION_INT.lon"),
    "roll": TelemetryField("number", "deg", "ATTITUDE.roll"),
    "pitch": TelemetryField("number", "deg", "ATTITUDE.pitch"),
    "yaw": TelemetryField("number", "deg", "ATTITUDE.yaw, 0..360"),
    "rollspeed": TelemetryField("number", "deg/s", "ATTITUDE.rollspeed"),
    "pitchspeed": TelemetryField("number", "deg/s", "ATTITUDE.pitchspeed"),
    "yawspeed": TelemetryField("number", "deg/s", "ATTITUDE.yawspeed"),
    "heading": TelemetryField("number", "deg", "VFR_HUD.heading, 0..360"),
    "groundspeed": TelemetryField("number", "m/s", "VFR_HUD.groundspeed"),
    "climb": TelemetryField("number", "m/s", "VFR_HUD.climb (+ up)"),
    "battery_voltage": TelemetryField("number", "V", "SYS_STATUS.voltage_battery"),
    "battery_current": TelemetryField("number", "A", "SYS_STATUS.current_battery"),
    "battery_remaining": TelemetryField("number", "%", "SYS_STATUS.battery_remaining"),
    "distance_to_home": TelemetryField(
        "number", "m", "horizontal, GLOBAL_POSITION_INT to HOME_POSITION"),
    "satellites": TelemetryField("number", "", "GPS_RAW_INT.satellites_visible"),
    "gps_fix": TelemetryField("number", "", "GPS_RAW_INT.fix_type (3 = 3D)"),
    "mission_seq": TelemetryField("number", "", "MISSION_CURRENT.seq"),
    "armed": TelemetryField("bool", "", "HEARTBEAT.base_mode & SAFETY_ARMED"),
    "landed": TelemetryField("bool", "", "EXTENDED_SYS_STATE.landed_state == ON_GROUND"),
    "mode": TelemetryField("text", "", "HEARTBEAT.custom_mode as an ArduCopter mode name"),
    "system_status": TelemetryField("text", "", "HEARTBEAT.system_status as a MAV_STATE name"),
    "landed_state": TelemetryField("text", "", "EXTENDED_SYS_STATE.landed_state name "
                                   "(ON_GROUND, IN_AIR, TAKEOFF, LANDING)"),
}

DEFAULT_COMMAND_TIMEOUT_S = 10.0
"""How long a command step retries until the vehicle accepts it [s, simulated]."""

DEFAULT_SCENARIO_TIMEOUT_S = 600.0
"""A flight that runs longer than this is stopped [s, simulated]."""


class ScenarioError(ValueError):
    """A scenario that cannot be flown; the message names the file, the step and the value."""


# --- steps ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class Step:
    """What every step has: its 1-based position and a label for reports."""

    index: int
    label: str


@dataclass(frozen=True)
class CommandStep(Step):
    """A step that sends a command and waits for the vehicle to accept it."""

    timeout_s: float


@dataclass(frozen=True)
class ModeStep(CommandStep):
    """``mode = "GUIDED"``: MAV_CMD_DO_SET_MODE with the ArduCopter mode number."""

    mode: str
    number: int


@dataclass(frozen=True)
class ArmStep(CommandStep):
    """``arm = true`` (or false to disarm): MAV_CMD_COMPONENT_ARM_DISARM, retried until the
    pre-arm checks pass or the timeout."""

    arm: bool


@dataclass(frozen=True)
class TakeoffStep(CommandStep):
    """``takeoff = 5.0``: MAV_CMD_NAV_TAKEOFF to this altitude above home [m]."""

    alt_m: float


@dataclass(frozen=True)
class LandStep(CommandStep):
    """``land = true``: MAV_CMD_NAV_LAND."""


@dataclass(frozen=True)
class RtlStep(CommandStep):
    """``rtl = true``: MAV_CMD_NAV_RETURN_TO_LAUNCH."""


@dataclass(frozen=True)
class GotoStep(CommandStep):
    """``goto = { lat, lon, alt }`` or ``{ north, east, alt }``: MAV_CMD_DO_REPOSITION.

    ``lat_deg``/``lon_deg`` absolute, or ``north_m``/``east_m`` from home (resolved against
    HOME_POSITION at the time of the step); ``alt_m`` above home [m].
    """

    alt_m: float
    lat_deg: float | None = None
    lon_deg: float | None = None
    north_m: float | None = None
    east_m: float | None = None


@dataclass(frozen=True)
class ParamStep(CommandStep):
    """``param = { NAME = value, ... }``: PARAM_SET each, checked against the PARAM_VALUE echo."""

    values: tuple[tuple[str, float], ...]


@dataclass(frozen=True)
class FailStep(CommandStep):
    """``fail = "UNIT TYPE [INSTANCE]"`` (``"GPS OFF"``, ``"MOTOR OFF 1"``, ``"GPS OK"`` to
    clear): MAV_CMD_INJECT_FAILURE, until the vehicle accepts it."""

    unit: str
    failure_type: str
    instance: int


@dataclass(frozen=True)
class MissionStep(CommandStep):
    """``mission = "file.plan"``: upload the mission items of a .plan or QGC WPL 110 file
    (read when the scenario is parsed; ``path`` names it in reports)."""

    path: Path
    items: tuple[MissionItem, ...]


@dataclass(frozen=True)
class WaitStep(Step):
    """``wait = 8.0``: let simulated time pass [s]."""

    seconds: float


@dataclass(frozen=True)
class AttitudeStep(Step):
    """``attitude = { roll, pitch, yaw, thrust }`` with ``for = S``: SET_ATTITUDE_TARGET at
    RATE_HZ for S seconds; angles [deg] FRD/NED, thrust 0..1 (0.5 holds altitude)."""

    roll_deg: float
    pitch_deg: float
    yaw_deg: float
    thrust: float
    seconds: float

    RATE_HZ = 20.0


@dataclass(frozen=True)
class DisturbStep(Step):
    """``disturb = { ... }``: a world event starting when the step is reached.

    Either a body-frame impulse (``force`` [N] and/or ``torque`` [N m], BF = FLU as
    sitl.physics.disturbances) or a 1-cosine gust (``gust`` peak speed [m/s], ``from`` [deg,
    where it comes from], ``vertical`` [m/s, + up]) over ``duration`` [s].
    """

    duration_s: float
    force_n: tuple[float, float, float] = (0.0, 0.0, 0.0)
    torque_nm: tuple[float, float, float] = (0.0, 0.0, 0.0)
    gust_speed_mps: float | None = None
    gust_from_deg: float = 0.0
    gust_vertical_mps: float = 0.0


@dataclass(frozen=True)
class HeartbeatStep(Step):
    """``heartbeat = false``: stop the ground station's heartbeat (a GCS loss); true resumes."""

    on: bool


@dataclass(frozen=True)
class ExpectStep(Step):
    """``expect = FIELD`` with ``between = [lo, hi]`` or ``equals = value``.

    ``within_s``: the condition must come true within this many seconds (the step ends when it
    does); ``hold_s``: it must then hold for this many seconds (every tick). Neither: it must
    be true now.
    """

    field: str
    between: tuple[float, float] | None
    equals: float | bool | str | None
    within_s: float | None
    hold_s: float | None


@dataclass(frozen=True)
class VehicleSpec:
    """The ``[vehicle]`` table: how `gcs fly` builds its own in-process vehicle.

    Attributes:
        seed: seed of every random draw (sensor noise, turbulence), >= 0.
        speedup: simulated seconds per wall second; None = as fast as possible ("max").
        dynamics: ``paper`` or ``rigid-body``.
        without: paper terms switched off (sitl.physics.dynamics.TERMS).
        additions: world additions (sitl.physics.world.ADDITIONS); None = all.
        params: firmware parameters set over the defaults (after ``params_file``).
        params_file: an ArduPilot .parm file, resolved against the scenario's folder.
        home: the start point (``home = "LAT,LON,ALT,HDG"``, sitl.geodesy.parse_home).
        steady_wind_nwu: ``wind = "SPEED,FROM_DEG[,VERTICAL]"`` as a velocity NWU [m/s]
            (sitl.physics.wind.parse_wind).
        turbulence_w20_mps: ``turbulence = light|moderate|severe|W20`` as W20 [m/s], 0 = none.
        gusts: ``gusts = ["START,DURATION,SPEED,FROM_DEG[,VERTICAL]", ...]``.
        impulses: ``impulses = ["START,DURATION,FX,FY,FZ,TX,TY,TZ", ...]`` (from t = 0).
    """

    seed: int = 0
    speedup: float | None = None
    dynamics: str = "rigid-body"
    without: frozenset[str] = frozenset()
    additions: frozenset[str] | None = None
    params: tuple[tuple[str, float], ...] = ()
    params_file: Path | None = None
    home: Home = DEFAULT_HOME
    steady_wind_nwu: tuple[float, float, float] = (0.0, 0.0, 0.0)
    turbulence_w20_mps: float = 0.0
    gusts: tuple[DiscreteGust, ...] = ()
    impulses: tuple[Impulse, ...] = ()


@dataclass(frozen=True)
class Scenario:
    """A parsed scenario: its name, source file, vehicle, steps and overall time limit [s]."""

    name: str
    path: Path | None
    vehicle: VehicleSpec
    steps: tuple[Step, ...]
    timeout_s: float = DEFAULT_SCENARIO_TIMEOUT_S
    description: str = ""
    checks: int = field(init=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "checks", sum(isinstance(s, ExpectStep) for s in self.steps))


# --- parsing -------------------------------------------------------------------------------

_ACTIONS = ("mode", "arm", "takeoff", "wait", "attitude", "goto", "land", "rtl", "param",
            "mission", "fail", "disturb", "heartbeat", "expect")
_MODIFIERS: dict[str, frozenset[str]] = {
    "mode": frozenset({"timeout"}), "arm": frozenset({"timeout"}),
    "takeoff": frozenset({"timeout"}), "land": frozenset({"timeout"}),
    "rtl": frozenset({"timeout"}), "goto": frozenset({"timeout"}),
    "param": frozenset({"timeout"}), "mission": frozenset({"timeout"}),
    "fail": frozenset({"timeout"}),
    "wait": frozenset(), "attitude": frozenset({"for"}), "disturb": frozenset(),
    "heartbeat": frozenset(), "expect": frozenset({"between", "equals", "within", "for"}),
}
_VEHICLE_KEYS = frozenset({"seed", "speedup", "dynamics", "without", "with", "params", "home",
                           "wind", "turbulence", "gusts", "impulses"})
_TOP_KEYS = frozenset({"name", "description", "timeout", "vehicle", "step"})


def _is_number(value: object) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _number(where: str, value: object, *, low: float | None = None, positive: bool = False,
            nonnegative: bool = False) -> float:
    if not _is_number(value) or not math.isfinite(float(value)):  # type: ignore[arg-type]
        raise ScenarioError(f"{where}: expected a finite number, got {value!r}")
    number = float(value)  # type: ignore[arg-type]
    if positive and number <= 0.0:
        raise ScenarioError(f"{where}: must be > 0, got {value!r}")
    if nonnegative and number < 0.0:
        raise ScenarioError(f"{where}: must be >= 0, got {value!r}")
    if low is not None and number < low:
        raise ScenarioError(f"{where}: must be >= {low:g}, got {value!r}")
    return number


def _vec3(where: str, value: object) -> tuple[float, float, float]:
    if not isinstance(value, list) or len(value) != 3:
        raise ScenarioError(f"{where}: expected [x, y, z] (3 numbers), got {value!r}")
    x, y, z = (_number(f"{where}[{i}]", v) for i, v in enumerate(value))
    return (x, y, z)


def _table(where: str, value: object, allowed: frozenset[str],
           required: frozenset[str] = frozenset()) -> dict[str, Any]:
    if not isinstance(value, dict):
        raise ScenarioError(f"{where}: expected a table {{ ... }}, got {value!r}")
    unknown = sorted(set(value) - allowed)
    if unknown:
        raise ScenarioError(f"{where}: unknown key(s) {', '.join(unknown)}; "
                            f"allowed: {', '.join(sorted(allowed))}")
    missing = sorted(required - set(value))
    if missing:
        raise ScenarioError(f"{where}: missing key(s) {', '.join(missing)}")
    return value


def _true(where: str, value: object) -> None:
    if value is not True:
        raise ScenarioError(f"{where}: expected true, got {value!r}")


def _label(action: str, value: object, table: Mapping[str, object]) -> str:
    def fmt(v: object) -> str:
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, str):
            return f'"{v}"'
        if isinstance(v, dict):
            return "{ " + ", ".join(f"{k} = {fmt(x)}" for k, x in v.items()) + " }"
        if isinstance(v, list):
            return "[" + ", ".join(fmt(x) for x in v) + "]"
        return f"{v!r}"

    text = f"{action} = {fmt(value)}"
    for key in ("between", "equals", "within", "for"):
        if key in table:
            text += f", {key} = {fmt(table[key])}"
    return text


def _parse_step(index: int, table: object, base: Path) -> Step:
    where = f"step {index}"
    if not isinstance(table, dict):
        raise ScenarioError(f"{where}: expected a table, got {table!r}")
    actions = [k for k in table if k in _ACTIONS]
    if len(actions) != 1:
        raise ScenarioError(f"{where}: needs exactly one action key of {', '.join(_ACTIONS)}; "
                            f"got {', '.join(actions) or 'none'}")
    action = actions[0]
    value = table[action]
    allowed = _MODIFIERS[action] | {action, "name"}
    unknown = sorted(set(table) - allowed)
    if unknown:
        raise ScenarioError(f"{where} ({action}): unknown key(s) {', '.join(unknown)}; "
                            f"allowed: {', '.join(sorted(allowed))}")
    name = table.get("name")
    if name is not None and not isinstance(name, str):
        raise ScenarioError(f"{where}: name must be text, got {name!r}")
    label = name or _label(action, value, table)
    where = f"{where} ({action})"
    timeout = DEFAULT_COMMAND_TIMEOUT_S
    if "timeout" in table:
        timeout = _number(f"{where} timeout", table["timeout"], positive=True)
    if action == "mode":
        if not isinstance(value, str) or value.upper() not in COPTER_MODES:
            raise ScenarioError(f"{where}: unknown mode {value!r}; known: "
                                f"{', '.join(COPTER_MODES)}")
        return ModeStep(index, label, timeout, value.upper(), COPTER_MODES[value.upper()])
    if action == "arm":
        if not isinstance(value, bool):
            raise ScenarioError(f"{where}: expected true or false, got {value!r}")
        return ArmStep(index, label, timeout, value)
    if action == "takeoff":
        alt = _number(where, value, positive=True)
        if alt > 10000.0:
            raise ScenarioError(f"{where}: altitude {alt:g} m is above 10000 m")
        return TakeoffStep(index, label, timeout, alt)
    if action == "land":
        _true(where, value)
        return LandStep(index, label, timeout)
    if action == "rtl":
        _true(where, value)
        return RtlStep(index, label, timeout)
    if action == "goto":
        t = _table(where, value, frozenset({"lat", "lon", "north", "east", "alt"}),
                   frozenset({"alt"}))
        alt = _number(f"{where} alt", t["alt"])
        geodetic = {"lat", "lon"} & set(t)
        local = {"north", "east"} & set(t)
        if geodetic and local or not (geodetic or local):
            raise ScenarioError(f"{where}: give lat and lon, or north and east [m from home]")
        if geodetic:
            if geodetic != {"lat", "lon"}:
                raise ScenarioError(f"{where}: give both lat and lon")
            lat = _number(f"{where} lat", t["lat"])
            lon = _number(f"{where} lon", t["lon"])
            if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
                raise ScenarioError(f"{where}: lat {lat!r} / lon {lon!r} out of range")
            return GotoStep(index, label, timeout, alt, lat_deg=lat, lon_deg=lon)
        if local != {"north", "east"}:
            raise ScenarioError(f"{where}: give both north and east")
        return GotoStep(index, label, timeout, alt, north_m=_number(f"{where} north", t["north"]),
                        east_m=_number(f"{where} east", t["east"]))
    if action == "param":
        if not isinstance(value, dict) or not value:
            raise ScenarioError(f"{where}: expected {{ NAME = value, ... }}, got {value!r}")
        return ParamStep(index, label, timeout, _param_values(where, value))
    if action == "fail":
        return _parse_fail(index, label, where, timeout, value)
    if action == "mission":
        if not isinstance(value, str):
            raise ScenarioError(f"{where}: expected a file name, got {value!r}")
        path = (base / value).resolve()
        if not path.is_file():
            raise ScenarioError(f"{where}: mission file {str(path)!r} does not exist")
        try:
            items = tuple(read_mission(path))
        except MissionFileError as exc:
            raise ScenarioError(f"{where}: {exc}") from None
        return MissionStep(index, label, timeout, path, items)
    if action == "wait":
        return WaitStep(index, label, _number(where, value, nonnegative=True))
    if action == "attitude":
        t = _table(where, value, frozenset({"roll", "pitch", "yaw", "thrust"}))
        angles = {}
        for key in ("roll", "pitch", "yaw"):
            angles[key] = _number(f"{where} {key}", t.get(key, 0.0))
        for key in ("roll", "pitch"):
            if abs(angles[key]) >= 90.0:
                raise ScenarioError(f"{where}: {key} {angles[key]:g} deg is not within +-90")
        thrust = _number(f"{where} thrust", t.get("thrust", 0.5))
        if not 0.0 <= thrust <= 1.0:
            raise ScenarioError(f"{where}: thrust {thrust!r} is not in [0, 1]")
        if "for" not in table:
            raise ScenarioError(f"{where}: needs for = SECONDS")
        seconds = _number(f"{where} for", table["for"], positive=True)
        return AttitudeStep(index, label, angles["roll"], angles["pitch"], angles["yaw"],
                            thrust, seconds)
    if action == "disturb":
        return _parse_disturb(index, label, where, value)
    if action == "heartbeat":
        if not isinstance(value, bool):
            raise ScenarioError(f"{where}: expected true or false, got {value!r}")
        return HeartbeatStep(index, label, value)
    return _parse_expect(index, label, where, value, table)


def _parse_fail(index: int, label: str, where: str, timeout: float, value: object) -> FailStep:
    words = value.split() if isinstance(value, str) else []
    if len(words) not in (2, 3):
        raise ScenarioError(f"{where}: expected \"UNIT TYPE\" or \"UNIT TYPE INSTANCE\" "
                            f"(\"GPS OFF\", \"MOTOR OFF 1\"), got {value!r}")
    unit, kind = words[0].upper(), words[1].upper()
    if unit not in FAILURE_UNITS:
        raise ScenarioError(f"{where}: unknown failure unit {words[0]!r}; known: "
                            f"{', '.join(FAILURE_UNITS)}")
    if kind not in FAILURE_TYPES:
        raise ScenarioError(f"{where}: unknown failure type {words[1]!r}; known: "
                            f"{', '.join(FAILURE_TYPES)}")
    instance = 0
    if len(words) == 3:
        if not words[2].isdigit() or int(words[2]) > 255:
            raise ScenarioError(f"{where}: instance {words[2]!r} is not an integer 0..255")
        instance = int(words[2])
    return FailStep(index, label, timeout, unit, kind, instance)


def _param_values(where: str, table: Mapping[str, object]) -> tuple[tuple[str, float], ...]:
    values = []
    for name, v in table.items():
        if not name or len(name) > 16 or not name.replace("_", "").isalnum():
            raise ScenarioError(f"{where}: {name!r} is not a parameter name (<= 16 characters)")
        if isinstance(v, bool):
            v = int(v)
        values.append((name, _number(f"{where} {name}", v)))
    return tuple(values)


def _parse_disturb(index: int, label: str, where: str, value: object) -> DisturbStep:
    t = _table(where, value, frozenset({"force", "torque", "duration", "gust", "from",
                                        "vertical"}), frozenset({"duration"}))
    duration = _number(f"{where} duration", t["duration"], positive=True)
    impulse = {"force", "torque"} & set(t)
    gust = {"gust", "from", "vertical"} & set(t)
    if impulse and gust or not (impulse or gust):
        raise ScenarioError(f"{where}: give force/torque [N, N m, body FLU] or "
                            f"gust/from/vertical [m/s, deg], not both")
    if impulse:
        force = _vec3(f"{where} force", t.get("force", [0.0, 0.0, 0.0]))
        torque = _vec3(f"{where} torque", t.get("torque", [0.0, 0.0, 0.0]))
        return DisturbStep(index, label, duration, force_n=force, torque_nm=torque)
    if "gust" not in t:
        raise ScenarioError(f"{where}: a gust needs gust = PEAK_SPEED [m/s]")
    speed = _number(f"{where} gust", t["gust"], nonnegative=True)
    direction = _number(f"{where} from", t.get("from", 0.0))
    if not 0.0 <= direction <= 360.0:
        raise ScenarioError(f"{where}: from {direction:g} deg is not in [0, 360]")
    return DisturbStep(index, label, duration, gust_speed_mps=speed, gust_from_deg=direction,
                       gust_vertical_mps=_number(f"{where} vertical", t.get("vertical", 0.0)))


def _parse_expect(index: int, label: str, where: str, value: object,
                  table: Mapping[str, object]) -> ExpectStep:
    if not isinstance(value, str) or value not in FIELDS:
        raise ScenarioError(f"{where}: unknown telemetry field {value!r}; known: "
                            f"{', '.join(FIELDS)}")
    spec = FIELDS[value]
    if ("between" in table) == ("equals" in table):
        raise ScenarioError(f"{where}: give exactly one of between = [lo, hi] or equals = value")
    between = None
    equals: float | bool | str | None = None
    if "between" in table:
        if spec.kind != "number":
            raise ScenarioError(f"{where}: {value} is {spec.kind}; use equals")
        b = table["between"]
        if not isinstance(b, list) or len(b) != 2:
            raise ScenarioError(f"{where}: between must be [lo, hi], got {b!r}")
        lo, hi = _number(f"{where} between[0]", b[0]), _number(f"{where} between[1]", b[1])
        if lo > hi:
            raise ScenarioError(f"{where}: between [{lo:g}, {hi:g}] has lo > hi")
        between = (lo, hi)
    else:
        e = table["equals"]
        if spec.kind == "bool":
            if not isinstance(e, bool):
                raise ScenarioError(f"{where}: {value} is true or false, got {e!r}")
            equals = e
        elif spec.kind == "text":
            if not isinstance(e, str):
                raise ScenarioError(f"{where}: {value} is text, got {e!r}")
            e = e.upper()
            known = {"mode": list(COPTER_MODES),
                     "system_status": list(SYSTEM_STATUS_NAMES.values()),
                     "landed_state": list(LANDED_STATES.values())}[value]
            if e not in known:
                raise ScenarioError(f"{where}: {e!r} is not a {value}; known: "
                                    f"{', '.join(known)}")
            equals = e
        else:
            equals = _number(f"{where} equals", e)
    within = _number(f"{where} within", table["within"], nonnegative=True) \
        if "within" in table else None
    hold = _number(f"{where} for", table["for"], nonnegative=True) if "for" in table else None
    return ExpectStep(index, label, value, between, equals, within, hold)


def _parse_vehicle(table: object, base: Path) -> VehicleSpec:
    from sitl.geodesy import parse_home
    from sitl.physics.disturbances import parse_impulse
    from sitl.physics.dynamics import TERMS, VARIANTS
    from sitl.physics.wind import parse_gust, parse_turbulence, parse_wind
    from sitl.physics.world import parse_additions

    t = _table("[vehicle]", table, _VEHICLE_KEYS)
    seed = t.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ScenarioError(f"[vehicle] seed: expected an integer >= 0, got {seed!r}")
    speedup_value = t.get("speedup", "max")
    speedup = None
    if speedup_value != "max":
        speedup = _number("[vehicle] speedup (a number > 0 or \"max\")", speedup_value,
                          positive=True)
    dynamics = t.get("dynamics", "rigid-body")
    if dynamics not in VARIANTS:
        raise ScenarioError(f"[vehicle] dynamics: {dynamics!r}; choose one of "
                            f"{', '.join(VARIANTS)}")
    without = _names("[vehicle] without", t.get("without", []))
    for term in without:
        if term not in TERMS[dynamics]:
            raise ScenarioError(f"[vehicle] without: {term!r} is not a term of the {dynamics} "
                                f"model; known: {', '.join(sorted(TERMS[dynamics]))}")
    additions = None
    if "with" in t:
        try:
            additions = parse_additions(_names("[vehicle] with", t["with"]))
        except ValueError as exc:
            raise ScenarioError(f"[vehicle] {exc}") from None
    params: tuple[tuple[str, float], ...] = ()
    params_file = None
    raw_params = t.get("params", {})
    if isinstance(raw_params, str):
        params_file = (base / raw_params).resolve()
        if not params_file.is_file():
            raise ScenarioError(f"[vehicle] params: file {str(params_file)!r} does not exist")
    elif isinstance(raw_params, dict):
        params = _param_values("[vehicle] params", raw_params)
    else:
        raise ScenarioError(f"[vehicle] params: expected a file name or {{ NAME = value }}, "
                            f"got {raw_params!r}")
    values: dict[str, Any] = {}
    for key, parse in (("home", parse_home), ("wind", parse_wind),
                       ("turbulence", parse_turbulence)):
        raw = t.get(key)
        if raw is None:
            continue
        text = str(raw) if key == "turbulence" and _is_number(raw) else raw
        if not isinstance(text, str):
            raise ScenarioError(f"[vehicle] {key}: expected text, got {raw!r}")
        try:
            values[key] = parse(text)
        except ValueError as exc:
            raise ScenarioError(f"[vehicle] {key}: {exc}") from None
    events: dict[str, tuple[Any, ...]] = {}
    for key, parse in (("gusts", parse_gust), ("impulses", parse_impulse)):
        try:
            events[key] = tuple(parse(item)
                                for item in _names(f"[vehicle] {key}", t.get(key, [])))
        except ValueError as exc:
            raise ScenarioError(f"[vehicle] {key}: {exc}") from None
    return VehicleSpec(seed=seed, speedup=speedup, dynamics=dynamics,
                       without=frozenset(without), additions=additions, params=params,
                       params_file=params_file, home=values.get("home", DEFAULT_HOME),
                       steady_wind_nwu=values.get("wind", (0.0, 0.0, 0.0)),
                       turbulence_w20_mps=values.get("turbulence", 0.0),
                       gusts=events["gusts"], impulses=events["impulses"])


def _names(where: str, value: object) -> list[str]:
    if isinstance(value, str):
        value = [value]
    if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
        raise ScenarioError(f"{where}: expected a list of text, got {value!r}")
    return list(value)


def parse_scenario(text: str, source: str = "<scenario>", base: Path | None = None) -> Scenario:
    """Parse and validate scenario TOML text (``source`` names it in errors; files named in it
    are resolved against ``base``, default the current folder)."""
    base = base or Path.cwd()
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{source}: not valid TOML: {exc}") from None
    try:
        unknown = sorted(set(data) - _TOP_KEYS)
        if unknown:
            raise ScenarioError(f"unknown top-level key(s) {', '.join(unknown)}; "
                                f"allowed: {', '.join(sorted(_TOP_KEYS))}")
        name = data.get("name", Path(source).stem)
        description = data.get("description", "")
        if not isinstance(name, str) or not isinstance(description, str):
            raise ScenarioError("name and description must be text")
        timeout = _number("timeout", data.get("timeout", DEFAULT_SCENARIO_TIMEOUT_S),
                          positive=True)
        vehicle = _parse_vehicle(data.get("vehicle", {}), base)
        raw_steps = data.get("step", [])
        if not isinstance(raw_steps, list) or not raw_steps:
            raise ScenarioError("no steps: add [[step]] tables")
        steps = tuple(_parse_step(i, s, base) for i, s in enumerate(raw_steps, start=1))
    except ScenarioError as exc:
        raise ScenarioError(f"{source}: {exc}") from None
    return Scenario(name, Path(source) if source != "<scenario>" else None, vehicle, steps,
                    timeout, description)


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario file (ScenarioError naming the file and the problem)."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise ScenarioError(f"{p}: cannot read: {exc.strerror}") from None
    except UnicodeDecodeError:
        raise ScenarioError(f"{p}: not UTF-8 text") from None
    return parse_scenario(text, str(p), p.resolve().parent)


def with_overrides(scenario: Scenario, params: tuple[tuple[str, float], ...] = (),
                   wind: str | None = None) -> Scenario:
    """The scenario with firmware parameters set over its ``[vehicle] params`` (later names
    win) and, when ``wind`` is given ("SPEED,FROM_DEG[,VERTICAL]"), its steady wind replaced:
    what `gcs fly --set NAME=VALUE --wind W` and every run of `gcs sweep` fly. The wind text is
    checked here (ScenarioError); parameter names and values are checked when the vehicle is
    built (gcs_tools.runner.param_store_of)."""
    from dataclasses import replace

    from sitl.physics.wind import parse_wind

    spec = scenario.vehicle
    if wind is not None:
        try:
            spec = replace(spec, steady_wind_nwu=parse_wind(wind))
        except ValueError as exc:
            raise ScenarioError(str(exc)) from None
    if params:
        merged = dict(spec.params)
        merged.update(params)
        spec = replace(spec, params=tuple(merged.items()))
    return replace(scenario, vehicle=spec)
