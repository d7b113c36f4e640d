"""Scheduled body-frame impulses: timing edges, overlaps, parsing."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sitl.physics.disturbances import DisturbanceSchedule, Impulse, parse_impulse

ZERO = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))


def test_empty_schedule_is_zero() -> None:
    s = DisturbanceSchedule()
    assert s.at(0.0) == ZERO
    assert s.at(1e9) == ZERO


def test_start_inclusive_end_exclusive() -> None:
    s = DisturbanceSchedule([Impulse(1.0, 0.5, (2.0, 0.0, 0.0), (0.0, 0.0, 0.3))])
    assert s.at(0.999999) == ZERO
    assert s.at(1.0) == ((2.0, 0.0, 0.0), (0.0, 0.0, 0.3))
    assert s.at(1.499999) == ((2.0, 0.0, 0.0), (0.0, 0.0, 0.3))
    assert s.at(1.5) == ZERO
    assert s.at(100.0) == ZERO


def test_overlaps_sum_and_back_to_back_do_not_double() -> None:
    a = Impulse(1.0, 2.0, (1.0, 0.0, 0.0))
    b = Impulse(2.0, 2.0, (0.0, 2.0, 0.0), (0.1, 0.0, 0.0))
    c = Impulse(4.0, 1.0, (0.0, 0.0, -3.0))  # starts exactly where b ends
    s = DisturbanceSchedule([c, b, a])  # order of the input does not matter
    assert s.at(1.5) == ((1.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    assert s.at(2.0) == ((1.0, 2.0, 0.0), (0.1, 0.0, 0.0))
    assert s.at(2.999) == ((1.0, 2.0, 0.0), (0.1, 0.0, 0.0))
    assert s.at(3.0) == ((0.0, 2.0, 0.0), (0.1, 0.0, 0.0))
    assert s.at(4.0) == ((0.0, 0.0, -3.0), (0.0, 0.0, 0.0))
    assert s.at(5.0) == ZERO
    assert s.impulses == (a, b, c)


@settings(max_examples=100, deadline=None)
@given(
    st.lists(
        st.tuples(st.floats(0.0, 10.0), st.floats(0.01, 5.0), st.floats(-10.0, 10.0)),
        max_size=6,
    ),
    st.floats(-1.0, 20.0),
)
def test_schedule_matches_brute_force_sum(windows: list, t: float) -> None:
    impulses = [Impulse(s, d, (fx, 0.0, 0.0), (0.0, 0.0, -fx)) for s, d, fx in windows]
    force, torque = DisturbanceSchedule(impulses).at(t)
    active = [i for i in impulses if i.start_s <= t < i.end_s]
    assert force[0] == pytest.approx(sum(i.force_n[0] for i in active), abs=1e-9)
    assert torque[2] == pytest.approx(sum(i.torque_nm[2] for i in active), abs=1e-9)


def test_parse_impulse() -> None:
    imp = parse_impulse("5, 0.2, 1, -2, 3, 0.5, 0, -0.1")
    assert imp == Impulse(5.0, 0.2, (1.0, -2.0, 3.0), (0.5, 0.0, -0.1))
    assert imp.end_s == pytest.approx(5.2)


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("1,2,3", r"--impulse '1,2,3': expected START,DURATION,FX,FY,FZ,TX,TY,TZ \(8 numbers\)"),
        ("1,2,3,4,5,6,7,y", "'y' is not a number"),
        ("1,2,3,4,5,6,7,inf", "'inf' is not a finite number"),
        ("-1,2,0,0,0,0,0,0", "start -1 s is negative"),
        ("1,0,0,0,0,0,0,0", "duration 0 s is not > 0"),
    ],
)
def test_parse_impulse_errors(text: str, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        parse_impulse(text)


def test_bad_impulse_and_time(refused) -> None:
    with pytest.raises(ValueError, match="duration -1"):
        Impulse(0.0, -1.0)
    with pytest.raises(ValueError, match="force"):
        Impulse(0.0, 1.0, (0.0, math.nan, 0.0))
    with refused("torque"):
        Impulse(0.0, 1.0, (0.0, 0.0, 0.0), (1.0, 2.0))  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="time nan"):
        DisturbanceSchedule([Impulse(0.0, 1.0)]).at(math.nan)
