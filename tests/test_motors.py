"""Tests of sitl.physics.motors: mapping, first-order lag, clamping, bad commands, disabled mode."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sitl.physics.motors import SPIN_DIRECTION, MotorParams, Motors
from sitl.physics.params import PAPER

DT = 0.001


def test_spin_direction_matches_eq41_yaw_torque() -> None:
    # Reaction torque on the body opposes rotor spin: -dir_i * d w^2 summed over rotors
    # must equal eq (41)'s d (w2^2 + w4^2 - w1^2 - w3^2).
    w = (1.0, 2.0, 3.0, 4.0)
    d = PAPER.d
    reaction = sum(-s * d * wi * wi for s, wi in zip(SPIN_DIRECTION, w, strict=True))
    eq41 = d * (w[1] ** 2 + w[3] ** 2 - w[0] ** 2 - w[2] ** 2)
    assert reaction == pytest.approx(eq41)


def test_hover_command_on_paper_vehicle() -> None:
    motors = Motors(MotorParams())
    u = motors.command_for_speed(PAPER.hover_rotor_speed)
    assert u == pytest.approx(22.157 / 35.0, abs=1e-4)
    assert u == pytest.approx(0.633, abs=5e-4)


def test_step_response_reaches_63_percent_at_tau() -> None:
    params = MotorParams(max_speed_radps=35.0, time_constant_s=0.04)
    motors = Motors(params)
    n = round(params.time_constant_s / DT)
    for _ in range(n):
        speeds = motors.step((1.0, 1.0, 1.0, 1.0), DT)
    expected = 35.0 * (1.0 - math.exp(-1.0))  # exact discretisation: no step-size error
    assert speeds[0] == pytest.approx(expected, rel=1e-12)
    assert speeds[0] / 35.0 == pytest.approx(0.632, abs=1e-3)


def test_exact_discretisation_independent_of_step_size() -> None:
    fine, coarse = Motors(), Motors()
    for _ in range(100):
        fine.step((0.5, 0.2, 0.8, 1.0), 0.001)
    for _ in range(10):
        coarse.step((0.5, 0.2, 0.8, 1.0), 0.010)
    for a, b in zip(fine.speeds, coarse.speeds, strict=True):
        assert a == pytest.approx(b, rel=1e-12)


def test_commands_clamped_to_unit_range() -> None:
    motors = Motors(enabled=False)
    assert motors.step((-0.5, 1.5, 1e9, -1e9), DT) == (0.0, 35.0, 35.0, 0.0)
    assert motors.bad_commands == 0


def test_nan_and_inf_commands_stop_the_motor_and_are_counted() -> None:
    motors = Motors()
    for _ in range(500):
        motors.step((1.0, 1.0, 1.0, 1.0), DT)
    for _ in range(2000):
        speeds = motors.step((math.nan, math.inf, -math.inf, 1.0), DT)
    assert all(math.isfinite(s) for s in speeds)
    assert speeds[0] == pytest.approx(0.0, abs=1e-9)
    assert speeds[1] == pytest.approx(0.0, abs=1e-9)
    assert speeds[2] == pytest.approx(0.0, abs=1e-9)
    assert speeds[3] == pytest.approx(35.0)
    assert motors.bad_commands == 3 * 2000


def test_disabled_mode_gives_target_at_once() -> None:
    motors = Motors(MotorParams(), enabled=False)
    assert motors.step((0.633, 0.0, 1.0, 0.5), DT) == (0.633 * 35.0, 0.0, 35.0, 17.5)
    assert motors.speeds == (0.633 * 35.0, 0.0, 35.0, 17.5)


def test_voltage_ratio_scales_max_speed() -> None:
    motors = Motors(enabled=False)
    assert motors.step((1.0, 0.5, 1.0, 1.0), DT, voltage_ratio=0.8) == (28.0, 14.0, 28.0, 28.0)
    # above 1 is treated as 1: the ESC cannot exceed the full-pack speed
    assert motors.step((1.0, 1.0, 1.0, 1.0), DT, voltage_ratio=1.2) == (35.0,) * 4
    assert motors.command_for_speed(28.0, voltage_ratio=0.8) == pytest.approx(1.0)
    assert motors.command_for_speed(14.0, voltage_ratio=0.8) == pytest.approx(0.5)


def test_reset_stops_rotors() -> None:
    motors = Motors()
    motors.step((1.0, 1.0, 1.0, math.nan), DT)
    motors.reset()
    assert motors.speeds == (0.0, 0.0, 0.0, 0.0)
    assert motors.bad_commands == 0


@pytest.mark.parametrize("dt", [0.0, -0.001, math.nan, math.inf])
def test_bad_dt_raises(dt: float) -> None:
    with pytest.raises(ValueError, match="dt"):
        Motors().step((0.5, 0.5, 0.5, 0.5), dt)


@pytest.mark.parametrize("ratio", [-0.1, math.nan, math.inf])
def test_bad_voltage_ratio_raises(ratio: float) -> None:
    with pytest.raises(ValueError, match="voltage_ratio"):
        Motors().step((0.5, 0.5, 0.5, 0.5), DT, voltage_ratio=ratio)


def test_bad_params_raise() -> None:
    with pytest.raises(ValueError, match="max_speed_radps"):
        MotorParams(max_speed_radps=0.0)
    with pytest.raises(ValueError, match="time_constant_s"):
        MotorParams(time_constant_s=math.nan)


def test_command_for_speed_rejects_nan_and_clamps() -> None:
    motors = Motors()
    with pytest.raises(ValueError, match="speed_radps"):
        motors.command_for_speed(math.nan)
    assert motors.command_for_speed(-3.0) == 0.0
    assert motors.command_for_speed(100.0) == 1.0


@settings(max_examples=150, deadline=None)
@given(
    commands=st.lists(
        st.tuples(*(st.floats(allow_nan=True, allow_infinity=True) for _ in range(4))),
        min_size=1,
        max_size=30,
    ),
    ratio=st.floats(min_value=0.0, max_value=2.0),
)
def test_speeds_always_within_range(commands: list, ratio: float) -> None:
    motors = Motors()
    for c in commands:
        speeds = motors.step(c, DT, voltage_ratio=ratio)
        assert all(0.0 <= s <= 35.0 for s in speeds)


@settings(max_examples=150, deadline=None)
@given(u=st.floats(min_value=0.0, max_value=1.0))
def test_command_for_speed_inverts_mapping(u: float) -> None:
    motors = Motors(enabled=False)
    w = motors.step((u, u, u, u), DT)[0]
    assert motors.command_for_speed(w) == pytest.approx(u, abs=1e-12)
