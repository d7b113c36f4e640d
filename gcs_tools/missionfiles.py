"""Mission files: QGroundControl `.plan` (JSON) and the `QGC WPL 110` text format.

A mission is a list of `MissionItem` in the order the vehicle stores it. ArduPilot stores the
home position as item 0, so:

- a WPL 110 file is that list line by line (line 1 after the header is item 0, home), as
  Mission Planner and QGroundControl write it for ArduPilot;
- a `.plan` file keeps home apart (`mission.plannedHomePosition`, [lat, lon, alt MSL]) and its
  `mission.items` are items 1, 2, ...; reading one gives home as item 0 (a NAV_WAYPOINT, frame
  GLOBAL), as QGroundControl sends it to an ArduPilot vehicle.

Coordinates are as MAVLink carries them in MISSION_ITEM: `x`, `y` latitude and longitude [deg]
in the global frames, metres in the local ones; `z` altitude [m] in the item's frame. A `.plan`
writes an unset parameter (NaN) as `null`, WPL as `nan`.

Bad files raise `MissionFileError` (a `ValueError`) naming the file, the line (WPL) or item
(`.plan`) and the problem.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

WPL_HEADER = "QGC WPL 110"
"""The first line of a WPL 110 file."""

MAV_CMD_NAV_WAYPOINT = 16
MAV_FRAME_GLOBAL = 0
MAV_FRAME_GLOBAL_RELATIVE_ALT = 3

GLOBAL_FRAMES = frozenset({0, 3, 5, 6, 10, 11})
"""MAV_FRAMEs whose x, y are latitude and longitude (MISSION_ITEM_INT: 1e7 deg)."""

_ALTITUDE_MODE = {MAV_FRAME_GLOBAL_RELATIVE_ALT: 1, MAV_FRAME_GLOBAL: 2, 10: 3}
"""QGroundControl's AltitudeMode of a frame: 1 relative to home, 2 AMSL, 3 terrain."""


class MissionFileError(ValueError):
    """A mission file that cannot be read or written; the message names file, place, problem."""


@dataclass(frozen=True)
class MissionItem:
    """One mission item as MISSION_ITEM carries it.

    frame: MAV_FRAME; command: MAV_CMD; current: 1 for the current item; autocontinue: 0/1;
    param1..param4: the command's parameters (NaN = unset); x, y: latitude, longitude [deg]
    in the global frames (`GLOBAL_FRAMES`), metres otherwise (param5, param6); z: altitude [m]
    or param7.
    """

    frame: int
    command: int
    current: int = 0
    autocontinue: int = 1
    param1: float = 0.0
    param2: float = 0.0
    param3: float = 0.0
    param4: float = 0.0
    x: float = 0.0
    y: float = 0.0
    z: float = 0.0

    def params(self) -> tuple[float, float, float, float, float, float, float]:
        """param1..param4, x, y, z: the seven parameters as `.plan` and WPL list them."""
        return (self.param1, self.param2, self.param3, self.param4, self.x, self.y, self.z)


def home_item(lat_deg: float, lon_deg: float, alt_msl_m: float) -> MissionItem:
    """Item 0 of an ArduPilot mission: home, a NAV_WAYPOINT in frame GLOBAL (alt MSL [m])."""
    return MissionItem(frame=MAV_FRAME_GLOBAL, command=MAV_CMD_NAV_WAYPOINT, current=0,
                       autocontinue=1, x=lat_deg, y=lon_deg, z=alt_msl_m)


def _check_item(item: MissionItem, where: str) -> None:
    """Field ranges every format (and MAVLink) can hold; `where` prefixes the message."""
    if not 0 <= item.frame <= 255:
        raise MissionFileError(f"{where}: frame must be 0..255, got {item.frame}")
    if not 0 <= item.command <= 65535:
        raise MissionFileError(f"{where}: command must be 0..65535, got {item.command}")
    if item.current not in (0, 1):
        raise MissionFileError(f"{where}: current must be 0 or 1, got {item.current}")
    if item.autocontinue not in (0, 1):
        raise MissionFileError(f"{where}: autocontinue must be 0 or 1, got {item.autocontinue}")
    for name in ("x", "y", "z"):
        value = getattr(item, name)
        if not math.isfinite(value):
            raise MissionFileError(f"{where}: {name} must be finite, got {value!r}")
    if item.frame in GLOBAL_FRAMES and not (abs(item.x) <= 90.0 and abs(item.y) <= 180.0):
        raise MissionFileError(
            f"{where}: latitude/longitude out of range: {item.x!r}, {item.y!r}")


# --------------------------------------------------------------------------- WPL 110


def _number_text(value: float) -> str:
    """The shortest text that reads back to the same float (integers without a point)."""
    if math.isnan(value):
        return "nan"
    if value.is_integer() and abs(value) < 1e15:
        return str(int(value))
    return repr(value)


def format_wpl(items: Sequence[MissionItem]) -> str:
    """The WPL 110 text of `items` (item 0 is home), tab-separated, one item a line."""
    lines = [WPL_HEADER]
    for seq, item in enumerate(items):
        _check_item(item, f"item {seq}")
        fields = [str(seq), str(item.current), str(item.frame), str(item.command)]
        fields += [_number_text(float(v)) for v in item.params()]
        fields.append(str(item.autocontinue))
        lines.append("\t".join(fields))
    return "\n".join(lines) + "\n"


def _int_field(text: str, name: str, where: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise MissionFileError(f"{where}: {name} is not an integer: {text!r}") from None


def _float_field(text: str, name: str, where: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise MissionFileError(f"{where}: {name} is not a number: {text!r}") from None
    if math.isinf(value):
        raise MissionFileError(f"{where}: {name} is infinite: {text!r}")
    return value


_WPL_PARAM_NAMES = ("param1", "param2", "param3", "param4", "x (param5)", "y (param6)",
                    "z (param7)")


def parse_wpl(text: str, source: str = "<text>") -> list[MissionItem]:
    """Items of a WPL 110 text. Each line after the header: INDEX CURRENT FRAME COMMAND
    PARAM1..4 X Y Z AUTOCONTINUE, separated by tabs or spaces; indexes must run 0, 1, 2...
    Blank lines are skipped. `source` names the file in errors."""
    lines = text.splitlines()
    if not lines or lines[0].strip() != WPL_HEADER:
        first = lines[0].strip() if lines else ""
        raise MissionFileError(f"{source}:1: expected the header {WPL_HEADER!r}, got {first!r}")
    items: list[MissionItem] = []
    for number, line in enumerate(lines[1:], start=2):
        if not line.strip():
            continue
        where = f"{source}:{number}"
        fields = line.split()
        if len(fields) != 12:
            raise MissionFileError(f"{where}: expected 12 fields, got {len(fields)}: {line!r}")
        index = _int_field(fields[0], "index", where)
        if index != len(items):
            raise MissionFileError(f"{where}: index {index} out of sequence (expected "
                                   f"{len(items)})")
        current = _int_field(fields[1], "current", where)
        frame = _int_field(fields[2], "frame", where)
        command = _int_field(fields[3], "command", where)
        values = [_float_field(f, n, where) for f, n in zip(fields[4:11], _WPL_PARAM_NAMES)]
        autocontinue = _int_field(fields[11], "autocontinue", where)
        item = MissionItem(frame, command, current, autocontinue, *values)
        _check_item(item, where)
        items.append(item)
    return items


# --------------------------------------------------------------------------- .plan


def _json_number(value: float) -> float | int | None:
    if math.isnan(value):
        return None
    if value.is_integer() and abs(value) < 1e15:
        return int(value)
    return value


def format_plan(items: Sequence[MissionItem]) -> str:
    """A QGroundControl `.plan` (JSON) of `items`: item 0 becomes plannedHomePosition, the rest
    `mission.items` (SimpleItem, doJumpId 1, 2, ...). Empty geofence and rally points."""
    if not items:
        raise MissionFileError("a .plan needs at least item 0 (home)")
    for seq, item in enumerate(items):
        _check_item(item, f"item {seq}")
    home = items[0]
    plan_items = []
    for jump_id, item in enumerate(items[1:], start=1):
        entry = {
            "autoContinue": bool(item.autocontinue),
            "command": item.command,
            "doJumpId": jump_id,
            "frame": item.frame,
            "params": [_json_number(float(v)) for v in item.params()],
            "type": "SimpleItem",
        }
        if item.frame in _ALTITUDE_MODE:
            entry["AMSLAltAboveTerrain"] = None
            entry["Altitude"] = _json_number(item.z)
            entry["AltitudeMode"] = _ALTITUDE_MODE[item.frame]
        plan_items.append(entry)
    plan = {
        "fileType": "Plan",
        "geoFence": {"circles": [], "polygons": [], "version": 2},
        "groundStation": "QGroundControl",
        "mission": {
            "cruiseSpeed": 15,
            "firmwareType": 3,  # MAV_AUTOPILOT_ARDUPILOTMEGA
            "globalPlanAltitudeMode": 1,
            "hoverSpeed": 5,
            "items": plan_items,
            "plannedHomePosition": [home.x, home.y, home.z],
            "vehicleType": 2,  # MAV_TYPE_QUADROTOR
            "version": 2,
        },
        "rallyPoints": {"points": [], "version": 2},
        "version": 1,
    }
    return json.dumps(plan, indent=4, allow_nan=False) + "\n"


def _plan_number(value: object, name: str, where: str, allow_null: bool) -> float:
    if value is None and allow_null:
        return math.nan
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise MissionFileError(f"{where}: {name} must be a number, got {value!r}")
    if not math.isfinite(value):
        raise MissionFileError(f"{where}: {name} must be finite, got {value!r}")
    return float(value)


def _plan_int(value: object, name: str, where: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise MissionFileError(f"{where}: {name} must be an integer, got {value!r}")
    return value


def parse_plan(text: str, source: str = "<text>") -> list[MissionItem]:
    """Items of a `.plan` text: home (plannedHomePosition) as item 0, then `mission.items`.
    Only SimpleItems: a ComplexItem (survey, corridor scan, structure scan) is refused, since
    QGroundControl computes its waypoints itself. `source` names the file in errors."""
    try:
        plan = json.loads(text)
    except json.JSONDecodeError as error:
        raise MissionFileError(f"{source}:{error.lineno}: not valid JSON: {error.msg}") from None
    if not isinstance(plan, dict) or plan.get("fileType") != "Plan":
        raise MissionFileError(f"{source}: not a QGroundControl plan (fileType is not 'Plan')")
    mission = plan.get("mission")
    if not isinstance(mission, dict):
        raise MissionFileError(f"{source}: no 'mission' object")
    home = mission.get("plannedHomePosition")
    if not isinstance(home, list) or len(home) != 3:
        raise MissionFileError(f"{source}: mission.plannedHomePosition must be [lat, lon, alt], "
                               f"got {home!r}")
    where = f"{source}: plannedHomePosition"
    lat, lon, alt = (_plan_number(v, n, where, False) for v, n in zip(home, ("lat", "lon", "alt")))
    items = [home_item(lat, lon, alt)]
    _check_item(items[0], where)
    raw_items = mission.get("items", [])
    if not isinstance(raw_items, list):
        raise MissionFileError(f"{source}: mission.items must be a list")
    for number, raw in enumerate(raw_items, start=1):
        where = f"{source}: mission item {number}"
        if not isinstance(raw, dict):
            raise MissionFileError(f"{where}: must be an object, got {raw!r}")
        kind = raw.get("type")
        if kind != "SimpleItem":
            detail = raw.get("complexItemType", kind)
            raise MissionFileError(f"{where}: only SimpleItem is supported, got {detail!r}")
        for key in ("command", "frame", "params"):
            if key not in raw:
                raise MissionFileError(f"{where}: missing {key!r}")
        params = raw["params"]
        if not isinstance(params, list) or len(params) != 7:
            raise MissionFileError(f"{where}: params must be a list of 7, got {params!r}")
        values = [_plan_number(v, f"params[{i}]", where, i < 4) for i, v in enumerate(params)]
        auto = raw.get("autoContinue", True)
        if not isinstance(auto, bool):
            raise MissionFileError(f"{where}: autoContinue must be true or false, got {auto!r}")
        item = MissionItem(_plan_int(raw["frame"], "frame", where),
                           _plan_int(raw["command"], "command", where), 0, int(auto), *values)
        _check_item(item, where)
        items.append(item)
    return items


# --------------------------------------------------------------------------- files


def parse_mission(text: str, source: str = "<text>") -> list[MissionItem]:
    """Items of a mission text, the format told by its content: JSON (`{`) is a `.plan`,
    a first line `QGC WPL 110` is WPL."""
    stripped = text.lstrip()
    if stripped.startswith("{"):
        return parse_plan(text, source)
    if stripped.startswith("QGC WPL"):
        return parse_wpl(text, source)
    first = stripped.splitlines()[0][:40] if stripped else ""
    raise MissionFileError(f"{source}:1: neither a QGroundControl .plan (JSON) nor a "
                           f"{WPL_HEADER} file: {first!r}")


def read_mission(path: str | os.PathLike[str]) -> list[MissionItem]:
    """Read a `.plan` or WPL 110 file (told by content, not by name)."""
    try:
        text = Path(path).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as error:
        raise MissionFileError(f"{path}: cannot read: {error}") from None
    return parse_mission(text, str(path))


def write_mission(path: str | os.PathLike[str], items: Sequence[MissionItem]) -> str:
    """Write `items` to `path`: a `.plan` when the name ends in `.plan`, WPL 110 otherwise
    (`.waypoints`, `.txt`). Returns the format written ("plan" or "wpl")."""
    kind = "plan" if str(path).lower().endswith(".plan") else "wpl"
    try:
        text = format_plan(items) if kind == "plan" else format_wpl(items)
    except MissionFileError as error:
        raise MissionFileError(f"{path}: {error}") from None
    try:
        Path(path).write_text(text, encoding="utf-8")
    except OSError as error:
        raise MissionFileError(f"{path}: cannot write: {error}") from None
    return kind
