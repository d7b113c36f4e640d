"""The fixed-step RK4 of both variants against scipy's DOP853 on the same derivative().

A manoeuvre: 5 s of a rotor schedule held piecewise constant over 0.2 s segments (zero-order
hold, as the physics loop holds a motor command over each step), rolling, pitching and yawing
back and forth while climbing and sinking. The reference integrates model.derivative() segment
by segment with DOP853 at rtol = atol = 1e-12, so the comparison isolates the integrator.

Measured (max abs state error over the segment boundaries): RK4 at 1 ms is 1.0e-10 (paper) and
5.6e-11 (rigid-body) off DOP853; at 8, 4, 2 ms the errors fall by 15.8x and 15.9x (order 3.98).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from sitl.physics.dynamics import make_model
from sitl.physics.params import PAPER

SEGMENT = 0.2  # [s], a whole number of steps at every dt used below
DURATION = 5.0  # [s]
N_SEGMENTS = round(DURATION / SEGMENT)


def rotor_schedule() -> list[tuple[float, float, float, float]]:
    """Rotor speeds [rad/s] of each segment: doublets (+, -, -, +) of roll, pitch and yaw (each
    returns its angle near zero), their signs varying from doublet to doublet, on a varying
    collective; mixed as eq (41) implies (roll: w4 - w2, pitch: w3 - w1, yaw: w2 + w4 - w1 - w3).
    """
    hover = PAPER.hover_rotor_speed
    doublet = (1.0, -1.0, -1.0, 1.0)
    schedule = []
    for k in range(N_SEGMENTS):
        j, shape = k // 4, doublet[k % 4]
        collective = hover * (1.0 + 0.05 * math.sin(0.7 * k))
        roll = 0.4 * shape * math.copysign(1.0, math.sin(1.3 * j + 0.5))
        pitch = 0.3 * shape * math.copysign(1.0, math.cos(0.9 * j + 0.5))
        yaw = 1.5 * shape * math.copysign(1.0, math.sin(2.1 * j + 1.0))
        schedule.append((
            collective - pitch - yaw,
            collective - roll + yaw,
            collective + pitch - yaw,
            collective + roll + yaw,
        ))
    return schedule


def start_state(model):
    return model.initial_state(
        position=(0.0, 0.0, 20.0), euler=(0.1, -0.05, 0.3), velocity_b=(1.0, -0.5, 0.2),
        omega_b=(0.05, -0.03, 0.1),
    )


def rk4_boundaries(model, dt: float) -> np.ndarray:
    """The model's own step() at dt: the state at every segment boundary."""
    steps = round(SEGMENT / dt)
    state = start_state(model)
    out = [state]
    for rotors in rotor_schedule():
        for _ in range(steps):
            state = model.step(state, rotors, dt)
        out.append(state)
    return np.array(out)


def dop853_boundaries(model) -> np.ndarray:
    """DOP853 on model.derivative(), restarted at every segment (the input jumps there)."""
    state = np.array(start_state(model))
    out = [state]
    for rotors in rotor_schedule():
        sol = solve_ivp(
            lambda t, y, r=rotors: model.derivative(tuple(y), r),
            (0.0, SEGMENT), state, method="DOP853", rtol=1e-12, atol=1e-12,
        )
        assert sol.success, sol.message
        state = sol.y[:, -1]
        out.append(state)
    return np.array(out)


@pytest.fixture(scope="module", params=["paper", "rigid-body"])
def case(request):
    model = make_model(request.param)
    return model, dop853_boundaries(model)


def test_manoeuvre_is_not_trivial(case):
    model, exact = case
    euler = np.array([model.outputs(tuple(s))[6:9] for s in exact])
    rates = exact[:, -3:]
    assert np.max(np.abs(euler[:, 0])) > 0.1  # rolls
    assert np.max(np.abs(euler[:, 1])) > 0.1  # pitches
    assert np.max(np.abs(rates[:, 2])) > 0.2  # yaws
    assert np.max(np.abs(euler[:, 1])) < 1.25  # and stays away from the E6 singularity


def test_rk4_at_1ms_agrees_with_dop853(case):
    model, exact = case
    error = np.max(np.abs(rk4_boundaries(model, 1e-3) - exact))
    assert error < 1e-8, f"{model.name}: RK4 at 1 ms is {error:.3g} off DOP853"


def test_rk4_converges_with_order_four(case):
    model, exact = case
    errors = [np.max(np.abs(rk4_boundaries(model, dt) - exact)) for dt in (8e-3, 4e-3, 2e-3)]
    orders = [math.log2(errors[i] / errors[i + 1]) for i in range(2)]
    for order in orders:
        assert 3.7 <= order <= 4.3, f"{model.name}: errors {errors}, orders {orders}"
