"""Parameter store: get/set, ranges, unknown names, NaN, listeners, index order, .parm files,
and the sync of docs/vehicle.md's parameter table with the definitions."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from firmware_emul.vehicle.param_defs import (
    PARAM_DEFS,
    STREAM_GROUPS,
    default_store,
    param_table_markdown,
)
from firmware_emul.vehicle.params import ParamDef, ParamError, ParamStore, parse_parm_text

DOC = Path(__file__).resolve().parent.parent / "docs" / "vehicle.md"
TABLE_BEGIN = "<!-- param-table-begin -->"
TABLE_END = "<!-- param-table-end -->"


def small_store() -> ParamStore:
    return ParamStore(
        [
            ParamDef("B_FLOAT", 1.5, 0.0, 10.0, "float", "m", "a float"),
            ParamDef("A_INT", 3, 1, 255, "int", "", "an int"),
            ParamDef("C_GROUP_X", 0.0, -1.0, 1.0, "float", "", "group member"),
            ParamDef("C_GROUP_Y", 0.0, -1.0, 1.0, "float", "", "group member"),
        ]
    )


def test_defaults_and_types() -> None:
    s = default_store()
    assert s.get("SYSID_THISMAV") == 1 and isinstance(s.get("SYSID_THISMAV"), int)
    assert s.get("SYSID_MYGCS") == 255
    assert s.get("FS_GCS_ENABLE") == 0
    assert s.get("FS_GCS_TIMEOUT") == 5.0 and isinstance(s.get("FS_GCS_TIMEOUT"), float)
    assert s.get("ANGLE_MAX") == 3000
    assert s.get("WPNAV_SPEED") == 500.0
    assert s.get("RTL_ALT") == 1500
    assert s.get("LAND_SPEED") == 50
    assert s.get("DISARM_DELAY") == 10
    assert s.get("ARMING_CHECK") == 1
    assert s.get("BATT_CAPACITY") == 5000
    assert s.get("SCHED_LOOP_RATE") == 500
    assert s.get("FRAME_IXX") == 0.025
    assert s.as_float("SYSID_THISMAV") == 1.0 and isinstance(s.as_float("SYSID_THISMAV"), float)


def test_every_stream_rate_exists_and_is_zero() -> None:
    s = default_store()
    for n in range(3):
        for group in STREAM_GROUPS:
            assert s.get(f"SR{n}_{group}") == 0
    assert "SR3_EXTRA1" not in s


def test_names_fit_mavlink_and_index_is_sorted() -> None:
    s = default_store()
    assert all(len(n) <= 16 for n in s.names)
    assert list(s.names) == sorted(d.name for d in PARAM_DEFS)
    assert s.count == len(PARAM_DEFS)
    for i, name in enumerate(s.names):
        assert s.index_of(name) == i and s.name_at(i) == name
    with pytest.raises(ParamError, match=f"index {s.count} outside"):
        s.name_at(s.count)
    with pytest.raises(ParamError, match="index -1"):
        s.name_at(-1)


def test_set_in_range_and_int_from_float() -> None:
    s = default_store()
    assert s.set("SYSID_THISMAV", 7.0) == 7
    assert isinstance(s.get("SYSID_THISMAV"), int)
    assert s.set("FS_GCS_TIMEOUT", 2) == 2.0 and isinstance(s.get("FS_GCS_TIMEOUT"), float)
    assert s.set("SYSID_THISMAV", 255) == 255


def test_float32_rounding_at_a_bound_means_the_bound() -> None:
    s = default_store()
    sent = float(np.float32(0.9))  # what a PARAM_SET of 0.9 carries
    assert sent < 0.9
    assert s.set("MOT_SPIN_MAX", sent) == 0.9
    with pytest.raises(ParamError, match="MOT_SPIN_MAX: 0.8999 out of range"):
        s.set("MOT_SPIN_MAX", 0.8999)


@pytest.mark.parametrize(
    ("name", "value", "message"),
    [
        ("SYSID_THISMAV", 256, r"SYSID_THISMAV: 256 out of range \[1, 255\]"),
        ("SYSID_THISMAV", 0, r"SYSID_THISMAV: 0 out of range"),
        ("SYSID_THISMAV", 2.5, r"SYSID_THISMAV: integer parameter, got 2.5"),
        ("FS_GCS_TIMEOUT", math.nan, r"FS_GCS_TIMEOUT: value must be finite, got nan"),
        ("FS_GCS_TIMEOUT", math.inf, r"FS_GCS_TIMEOUT: value must be finite, got inf"),
        ("FS_GCS_TIMEOUT", "5", r"FS_GCS_TIMEOUT: value must be a number, got '5'"),
        ("FS_GCS_TIMEOUT", True, r"value must be a number, got True"),
        ("NO_SUCH_PARAM", 1.0, r"unknown parameter 'NO_SUCH_PARAM'"),
    ],
)
def test_refused_values_leave_the_store_unchanged(name: str, value: object, message: str) -> None:
    s = default_store()
    before = s.values()
    with pytest.raises(ParamError, match=message):
        s.set(name, value)
    assert s.values() == before


def test_get_unknown_name() -> None:
    with pytest.raises(ParamError, match="unknown parameter 'ATC_RAT_RLL_Q'"):
        default_store().get("ATC_RAT_RLL_Q")


def test_listeners_by_name_and_prefix() -> None:
    s = small_store()
    seen: list[tuple[str, float]] = []
    group: list[str] = []
    s.on_change("B_FLOAT", lambda n, v: seen.append((n, v)))
    remove = s.on_change("C_GROUP_", lambda n, v: group.append(n))
    s.set("B_FLOAT", 2.0)
    s.set("B_FLOAT", 2.0)  # no change: no call
    s.set("C_GROUP_Y", 0.5)
    s.set("A_INT", 4)
    assert seen == [("B_FLOAT", 2.0)]
    assert group == ["C_GROUP_Y"]
    remove()
    s.set("C_GROUP_X", 0.25)
    assert group == ["C_GROUP_Y"]
    with pytest.raises(ParamError, match="no parameter matches 'D_'"):
        s.on_change("D_", lambda n, v: None)


def test_listener_sees_the_new_value_in_the_store() -> None:
    s = small_store()
    observed: list[float] = []
    s.on_change("B_FLOAT", lambda n, v: observed.append(s.get("B_FLOAT")))
    s.set("B_FLOAT", 9.0)
    assert observed == [9.0]


def test_set_many_is_all_or_nothing() -> None:
    s = small_store()
    with pytest.raises(ParamError) as err:
        s.set_many({"B_FLOAT": 2.0, "A_INT": 999, "ZZZ": 1})
    assert "A_INT: 999 out of range" in str(err.value) and "'ZZZ'" in str(err.value)
    assert s.get("B_FLOAT") == 1.5
    s.set_many({"B_FLOAT": 2.0, "A_INT": 9})
    assert (s.get("B_FLOAT"), s.get("A_INT")) == (2.0, 9)
    s.reset_defaults()
    assert (s.get("B_FLOAT"), s.get("A_INT")) == (1.5, 3)


def test_bad_definitions() -> None:
    with pytest.raises(ValueError, match="17 characters"):
        ParamDef("ABCDEFGHIJKLMNOPQ", 0, 0, 1, "int", "", "")
    with pytest.raises(ValueError, match="default 5 outside"):
        ParamDef("X", 5, 0, 1, "int", "", "")
    with pytest.raises(ValueError, match="must be int"):
        ParamDef("X", 0.5, 0, 1, "int", "", "")
    with pytest.raises(ValueError, match="defined twice"):
        ParamStore([ParamDef("X", 0, 0, 1, "int", "", "")] * 2)


def test_parm_round_trip(tmp_path: Path) -> None:
    s = default_store()
    s.set("ATC_RAT_RLL_P", 0.1 + 0.2)  # a float without a short decimal
    s.set("SYSID_THISMAV", 42)
    s.set("FRAME_IXX", 0.0251234567890123)
    path = tmp_path / "vehicle.parm"
    s.save(path)
    text = path.read_text()
    assert "SYSID_THISMAV,42\n" in text and "ANGLE_MAX,3000\n" in text
    fresh = default_store()
    assert fresh.load(path) == []
    assert fresh.values() == s.values()
    assert all(type(fresh.get(n)) is type(s.get(n)) for n in s.names)


def test_parm_formats_comments_and_last_wins(tmp_path: Path) -> None:
    path = tmp_path / "mixed.parm"
    path.write_text(
        "# a comment\n\nSYSID_THISMAV,3\nRTL_ALT   2500 # trailing comment\n"
        "FS_GCS_TIMEOUT\t7.5\nSYSID_THISMAV, 4\n"
    )
    s = default_store()
    s.load(path)
    assert (s.get("SYSID_THISMAV"), s.get("RTL_ALT"), s.get("FS_GCS_TIMEOUT")) == (4, 2500, 7.5)


def test_parm_errors_name_file_and_line_and_apply_nothing(tmp_path: Path) -> None:
    path = tmp_path / "bad.parm"
    path.write_text(
        "SYSID_THISMAV,9\n"
        "RTL_ALT,abc\n"
        "NOT_A_PARAM,1\n"
        "ANGLE_MAX,99999\n"
        "LAND_SPEED,nan\n"
        "JUSTONEFIELD\n"
    )
    s = default_store()
    with pytest.raises(ParamError) as err:
        s.load(path)
    message = str(err.value)
    assert f"{path}:2: RTL_ALT: value is not a number: 'abc'" in message
    assert f"{path}:6: expected NAME,VALUE or NAME VALUE: 'JUSTONEFIELD'" in message
    assert f"{path}:3" not in message  # malformed lines are reported before names are checked
    assert s.get("SYSID_THISMAV") == 1

    path.write_text("SYSID_THISMAV,9\nNOT_A_PARAM,1\nANGLE_MAX,99999\nLAND_SPEED,nan\n")
    with pytest.raises(ParamError) as err:
        s.load(path)
    message = str(err.value)
    assert f"{path}:2: unknown parameter 'NOT_A_PARAM' (value 1.0)" in message
    assert f"{path}:3: ANGLE_MAX: 99999.0 out of range [1000, 8000]" in message
    assert f"{path}:4: LAND_SPEED: value must be finite, got nan" in message
    assert s.get("SYSID_THISMAV") == 1


def test_parm_ignore_unknown(tmp_path: Path) -> None:
    path = tmp_path / "ardupilot.parm"
    path.write_text("SYSID_THISMAV,5\nEK3_ENABLE,1\n")
    s = default_store()
    assert s.load(path, ignore_unknown=True) == ["EK3_ENABLE"]
    assert s.get("SYSID_THISMAV") == 5


def test_parm_missing_file(tmp_path: Path) -> None:
    with pytest.raises(ParamError, match="cannot read parameter file"):
        default_store().load(tmp_path / "absent.parm")


def test_load_runs_listeners(tmp_path: Path) -> None:
    path = tmp_path / "p.parm"
    path.write_text("ATC_RAT_RLL_P,30\n")
    s = default_store()
    seen: list[str] = []
    s.on_change("ATC_RAT_", lambda n, v: seen.append(n))
    s.load(path)
    assert seen == ["ATC_RAT_RLL_P"]


@settings(max_examples=100, deadline=None)
@given(st.floats(allow_nan=True, allow_infinity=True))
def test_float_param_never_holds_a_bad_value(value: float) -> None:
    s = default_store()
    try:
        s.set("FS_GCS_TIMEOUT", value)
    except ParamError:
        pass
    stored = s.get("FS_GCS_TIMEOUT")
    assert math.isfinite(stored) and 2.0 <= stored <= 120.0


@settings(max_examples=100, deadline=None)
@given(st.text(max_size=40))
def test_parser_never_crashes(text: str) -> None:
    try:
        parse_parm_text(text)
    except ParamError:
        pass


def test_doc_table_in_sync() -> None:
    doc = DOC.read_text()
    begin = doc.index(TABLE_BEGIN) + len(TABLE_BEGIN)
    end = doc.index(TABLE_END)
    assert doc[begin:end].strip() == param_table_markdown().strip(), (
        "docs/vehicle.md parameter table is stale: regenerate it with "
        "firmware_emul.vehicle.param_defs.param_table_markdown()"
    )
