"""Mission files: QGroundControl .plan and QGC WPL 110, round trips and error messages."""

from __future__ import annotations

import json
import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gcs_tools.missionfiles import (
    MissionFileError,
    MissionItem,
    format_plan,
    format_wpl,
    home_item,
    parse_mission,
    parse_plan,
    parse_wpl,
    read_mission,
    write_mission,
)

QGC_PLAN = {
    "fileType": "Plan", "version": 1, "groundStation": "QGroundControl",
    "geoFence": {"circles": [], "polygons": [], "version": 2},
    "rallyPoints": {"points": [], "version": 2},
    "mission": {
        "version": 2, "firmwareType": 3, "vehicleType": 2, "cruiseSpeed": 15, "hoverSpeed": 5,
        "plannedHomePosition": [52.4030014, 16.9509968, 60.5],
        "items": [
            {"type": "SimpleItem", "autoContinue": True, "command": 22, "doJumpId": 1,
             "frame": 3, "params": [0, 0, 0, None, 0, 0, 10], "AltitudeMode": 1,
             "Altitude": 10, "AMSLAltAboveTerrain": None},
            {"type": "SimpleItem", "autoContinue": True, "command": 16, "doJumpId": 2,
             "frame": 3, "params": [2, 0, 0, None, 52.4031, 16.9512, 12.5]},
            {"type": "SimpleItem", "autoContinue": False, "command": 20, "doJumpId": 3,
             "frame": 2, "params": [0, 0, 0, 0, 0, 0, 0]},
        ],
    },
}

finite = st.floats(min_value=-1e6, max_value=1e6, allow_nan=False, allow_infinity=False)
param = st.one_of(finite, st.just(math.nan))


@st.composite
def mission_items(draw) -> MissionItem:
    frame = draw(st.sampled_from([0, 2, 3, 1, 10]))
    if frame in (0, 3, 10):
        x = draw(st.floats(min_value=-90, max_value=90, allow_nan=False))
        y = draw(st.floats(min_value=-180, max_value=180, allow_nan=False))
    else:
        x, y = draw(finite), draw(finite)
    return MissionItem(frame=frame, command=draw(st.integers(0, 65535)),
                       current=draw(st.integers(0, 1)), autocontinue=draw(st.integers(0, 1)),
                       param1=draw(param), param2=draw(param), param3=draw(param),
                       param4=draw(param), x=x, y=y, z=draw(finite))


def same(a: list[MissionItem], b: list[MissionItem]) -> bool:
    """Equal item by item, NaN equal to NaN."""
    def key(item: MissionItem) -> tuple:
        return tuple("nan" if isinstance(v, float) and math.isnan(v) else v
                     for v in item.__dict__.values())
    return [key(i) for i in a] == [key(i) for i in b]


def test_qgc_plan_reads_home_as_item_0_and_null_as_nan():
    items = parse_plan(json.dumps(QGC_PLAN), "m.plan")
    assert len(items) == 4
    assert items[0] == home_item(52.4030014, 16.9509968, 60.5)
    assert items[1].command == 22 and items[1].frame == 3 and items[1].z == 10.0
    assert math.isnan(items[1].param4)
    assert (items[2].param1, items[2].x, items[2].y, items[2].z) == (2.0, 52.4031, 16.9512, 12.5)
    assert items[3].autocontinue == 0 and items[3].frame == 2


def test_wpl_text_is_mission_planner_layout():
    items = parse_plan(json.dumps(QGC_PLAN))
    text = format_wpl(items)
    lines = text.splitlines()
    assert lines[0] == "QGC WPL 110"
    assert lines[1] == "0\t0\t0\t16\t0\t0\t0\t0\t52.4030014\t16.9509968\t60.5\t1"
    assert lines[2] == "1\t0\t3\t22\t0\t0\t0\tnan\t0\t0\t10\t1"
    assert lines[4] == "3\t0\t2\t20\t0\t0\t0\t0\t0\t0\t0\t0"
    assert same(parse_wpl(text), items)


def test_plan_written_is_qgc_shaped_and_reads_back():
    items = parse_plan(json.dumps(QGC_PLAN))
    plan = json.loads(format_plan(items))
    assert plan["fileType"] == "Plan"
    assert plan["mission"]["plannedHomePosition"] == [52.4030014, 16.9509968, 60.5]
    first = plan["mission"]["items"][0]
    assert first["params"] == [0, 0, 0, None, 0, 0, 10]
    assert (first["doJumpId"], first["AltitudeMode"], first["Altitude"]) == (1, 1, 10)
    assert same(parse_plan(json.dumps(plan)), items)


@settings(max_examples=150, deadline=None)
@given(st.lists(mission_items(), min_size=0, max_size=8))
def test_wpl_round_trip_is_exact(items):
    assert same(parse_wpl(format_wpl(items)), items)


@settings(max_examples=150, deadline=None)
@given(st.builds(home_item, st.floats(-90, 90), st.floats(-180, 180), finite),
       st.lists(mission_items(), max_size=8))
def test_plan_round_trip_is_exact(home, rest):
    rest = [MissionItem(**{**i.__dict__, "current": 0}) for i in rest]  # .plan has no current
    items = [home, *rest]
    assert same(parse_plan(format_plan(items)), items)


def test_files_are_told_by_content_and_written_by_name(tmp_path):
    items = parse_plan(json.dumps(QGC_PLAN))
    assert write_mission(tmp_path / "a.waypoints", items) == "wpl"
    assert write_mission(tmp_path / "b.plan", items) == "plan"
    (tmp_path / "plan-as.txt").write_text((tmp_path / "b.plan").read_text())
    for name in ("a.waypoints", "b.plan", "plan-as.txt"):
        assert same(read_mission(tmp_path / name), items)


@pytest.mark.parametrize(("text", "message"), [
    ("QGC WPL 120\n", "m.txt:1: expected the header 'QGC WPL 110', got 'QGC WPL 120'"),
    ("QGC WPL 110\n0\t0\t0\t16\t0\t0\t0\t0\t1\t2\t3\n",
     "m.txt:2: expected 12 fields, got 11"),
    ("QGC WPL 110\n0\t0\t0\t16\t0\t0\t0\t0\t1\t2\t3\t1\n2\t0\t0\t16\t0\t0\t0\t0\t1\t2\t3\t1\n",
     "m.txt:3: index 2 out of sequence (expected 1)"),
    ("QGC WPL 110\n0\t0\t0\t16\t0\tabc\t0\t0\t1\t2\t3\t1\n",
     "m.txt:2: param2 is not a number: 'abc'"),
    ("QGC WPL 110\n0\t0\t0.5\t16\t0\t0\t0\t0\t1\t2\t3\t1\n",
     "m.txt:2: frame is not an integer: '0.5'"),
    ("QGC WPL 110\n0\t0\t0\t16\t0\t0\t0\t0\t95\t2\t3\t1\n",
     "m.txt:2: latitude/longitude out of range: 95.0, 2.0"),
    ("QGC WPL 110\n0\t0\t0\t16\t0\t0\t0\t0\t1\t2\tnan\t1\n",
     "m.txt:2: z must be finite"),
    ("QGC WPL 110\n0\t3\t0\t16\t0\t0\t0\t0\t1\t2\t3\t1\n", "m.txt:2: current must be 0 or 1"),
    ("QGC WPL 110\n0\t0\t0\t16\t0\t0\t0\tinf\t1\t2\t3\t1\n", "m.txt:2: param4 is infinite"),
    ("hello\n", "m.txt:1: neither a QGroundControl .plan (JSON) nor a QGC WPL 110 file"),
    ("", "m.txt:1: neither"),
])
def test_wpl_errors_name_file_line_and_problem(text, message):
    with pytest.raises(MissionFileError) as caught:
        parse_mission(text, "m.txt")
    assert str(caught.value).startswith(message)


def _plan_with(**changes) -> str:
    plan = json.loads(json.dumps(QGC_PLAN))
    for key, value in changes.items():
        index, field = key.split("__")
        plan["mission"]["items"][int(index)][field] = value
    return json.dumps(plan)


@pytest.mark.parametrize(("text", "message"), [
    ('{"fileType": "Plan",', "m.plan:1: not valid JSON"),
    ('{"fileType": "Fence"}', "m.plan: not a QGroundControl plan"),
    ('{"fileType": "Plan"}', "m.plan: no 'mission' object"),
    (_plan_with(**{"1__type": "ComplexItem", "1__complexItemType": "survey"}),
     "m.plan: mission item 2: only SimpleItem is supported, got 'survey'"),
    (_plan_with(**{"0__params": [0, 0, 0]}), "m.plan: mission item 1: params must be a list of 7"),
    (_plan_with(**{"2__params": [0, 0, 0, 0, None, 0, 0]}),
     "m.plan: mission item 3: params[4] must be a number, got None"),
    (_plan_with(**{"1__params": [0, 0, 0, 0, 91, 16, 10]}),
     "m.plan: mission item 2: latitude/longitude out of range"),
    (_plan_with(**{"0__frame": 3.5}), "m.plan: mission item 1: frame must be an integer"),
    (_plan_with(**{"0__command": 70000}), "m.plan: mission item 1: command must be 0..65535"),
    (_plan_with(**{"0__autoContinue": 1}),
     "m.plan: mission item 1: autoContinue must be true or false"),
])
def test_plan_errors_name_file_item_and_problem(text, message):
    with pytest.raises(MissionFileError) as caught:
        parse_mission(text, "m.plan")
    assert str(caught.value).startswith(message)


def test_plan_home_errors_and_unreadable_file(tmp_path):
    plan = json.loads(json.dumps(QGC_PLAN))
    plan["mission"]["plannedHomePosition"] = [52.4, 16.9]
    with pytest.raises(MissionFileError, match=r"m.plan: mission.plannedHomePosition must be"):
        parse_plan(json.dumps(plan), "m.plan")
    with pytest.raises(MissionFileError, match=r"missing.plan: cannot read"):
        read_mission(tmp_path / "missing.plan")
    with pytest.raises(MissionFileError, match=r"empty.plan: a .plan needs at least item 0"):
        write_mission(tmp_path / "empty.plan", [])
