"""The paper variant against the printed eqs (8), (15), (42)-(52), term by term.

The reference (tests/reference_model.py) is written from the paper, in the vector form of each
term; the model under test is sitl.physics.dynamics.paper. Frames: BF = FLU, EF = NWU.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sitl import frames
from sitl.physics.dynamics import TERMS, make_model
from sitl.physics.params import PAPER
from tests import reference_model as ref

SETTINGS = settings(max_examples=100, deadline=None)

# Bounded states: theta at most 75 deg away from level (away from the E6 singularity).
angle = st.floats(-math.pi, math.pi, allow_nan=False)
pitch = st.floats(-1.3, 1.3, allow_nan=False)
speed = st.floats(-10.0, 10.0, allow_nan=False)
rate = st.floats(-5.0, 5.0, allow_nan=False)
rotor = st.floats(0.0, 40.0, allow_nan=False)
position = st.floats(-100.0, 100.0, allow_nan=False)

states = st.tuples(
    position, position, position, speed, speed, speed, angle, pitch, angle, rate, rate, rate
)
rotor_sets = st.tuples(rotor, rotor, rotor, rotor)

# Derivatives reach ~200 rad/s^2 (eq 49 at 40 rad/s); the two sides differ by rounding only.
RTOL, ATOL = 1e-11, 1e-10


def model_derivative(without, state, rotors):
    return np.array(make_model("paper", without=without).derivative(state, rotors))


def test_paper_variant_offers_exactly_the_papers_switchable_terms():
    assert set(TERMS["paper"]) == set(ref.PAPER_TERMS)


@SETTINGS
@given(states, rotor_sets)
def test_full_model_equals_printed_sum_of_terms(state, rotors):
    expected = ref.paper_derivative(state, rotors, PAPER)
    np.testing.assert_allclose(model_derivative((), state, rotors), expected, RTOL, ATOL)


@pytest.mark.parametrize("term", ref.PAPER_TERMS)
@SETTINGS
@given(state=states, rotors=rotor_sets)
def test_model_without_a_term_equals_reference_sum_minus_that_term(term, state, rotors):
    expected = ref.paper_derivative(state, rotors, PAPER, without={term})
    np.testing.assert_allclose(model_derivative({term}, state, rotors), expected, RTOL, ATOL)


# Where in the 12-vector each term enters: the acceleration (3:6) or dOmega/dt (9:12).
TERM_SLOT = {
    "body-coriolis": slice(3, 6),
    "rotor-coriolis": slice(3, 6),
    "rotor-gyro": slice(9, 12),
    "euler-coupling": slice(9, 12),
    "euler-coupling-x": slice(9, 12),
}


@pytest.mark.parametrize("term", ref.PAPER_TERMS)
@SETTINGS
@given(state=states, rotors=rotor_sets)
def test_switching_a_term_off_removes_that_printed_term_and_nothing_else(term, state, rotors):
    removed = model_derivative((), state, rotors) - model_derivative({term}, state, rotors)
    expected = np.zeros(12)
    expected[TERM_SLOT[term]] = ref.paper_terms(state, rotors, PAPER)[term]
    np.testing.assert_allclose(removed, expected, RTOL, ATOL)


@SETTINGS
@given(states, rotor_sets)
def test_wge_switch_removes_exactly_eq_52_from_the_x_axis(state, rotors):
    removed = model_derivative((), state, rotors) - model_derivative(
        {"euler-coupling-x"}, state, rotors
    )
    wy, wz = state[10], state[11]
    eq52 = -wy * wz * (PAPER.Iz - PAPER.Iy) / PAPER.Ix
    assert removed[9] == pytest.approx(eq52, rel=1e-12, abs=1e-13)
    assert np.all(np.abs(np.delete(removed, 9)) <= 1e-13), removed


@SETTINGS
@given(states, rotor_sets)
def test_position_kinematics_is_r_s_b_times_body_velocity_eq_8(state, rotors):
    phi, theta, psi = state[6:9]
    v = np.array(state[3:6])
    expected = ref.r_s_b(phi, theta, psi) @ v
    np.testing.assert_allclose(model_derivative((), state, rotors)[0:3], expected, 1e-12, 1e-12)


@SETTINGS
@given(states, rotor_sets)
def test_euler_rates_are_p_s_b_times_body_rates_eq_15(state, rotors):
    phi, theta = state[6], state[7]
    omega = np.array(state[9:12])
    rates = model_derivative((), state, rotors)[6:9]
    np.testing.assert_allclose(rates, ref.p_s_b_printed(phi, theta) @ omega, 1e-12, 1e-11)
    # and back: P_B^S (eq 11) turns them into the body rates again (eq 12)
    np.testing.assert_allclose(ref.p_b_s(phi, theta) @ rates, omega, 1e-12, 1e-11)
    np.testing.assert_allclose(np.array(frames.p_s_b(phi, theta)) @ omega, rates, 1e-12, 1e-11)


@SETTINGS
@given(angle, pitch)
def test_p_b_s_times_p_s_b_is_identity(phi, theta):
    product = np.array(frames.p_b_s(phi, theta)) @ np.array(frames.p_s_b(phi, theta))
    np.testing.assert_allclose(product, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(np.array(frames.p_b_s(phi, theta)), ref.p_b_s(phi, theta),
                               atol=1e-15)


# --- hover (erratum E4) -------------------------------------------------------------------


def test_hover_rotor_speed_is_sqrt_mg_over_4b_not_the_texts_21():
    assert PAPER.hover_rotor_speed == pytest.approx(22.157, abs=5e-4)
    assert PAPER.hover_rotor_speed == math.sqrt(PAPER.m * PAPER.g / (4 * PAPER.b))


@pytest.mark.parametrize("variant", ["paper", "rigid-body"])
def test_level_hover_at_rest_is_an_equilibrium(variant):
    model = make_model(variant)
    w = PAPER.hover_rotor_speed
    rotors = (w, w, w, w)
    start = model.initial_state(position=(3.0, -2.0, 10.0), euler=(0.0, 0.0, 0.7))
    assert max(abs(x) for x in model.derivative(start, rotors)) <= 1e-12
    state = start
    for _ in range(10_000):  # 10 s at 1 ms
        state = model.step(state, rotors, 1e-3)
    assert max(abs(a - b) for a, b in zip(state, start)) <= 1e-9


def test_at_the_texts_21_rad_s_the_robot_sinks():
    rotors = (21.0,) * 4
    model = make_model("paper")
    az = model.derivative(model.initial_state(), rotors)[5]
    assert az == pytest.approx(4 * PAPER.b * 21.0**2 / PAPER.m - PAPER.g, rel=1e-12)
    assert az == pytest.approx(-0.998, abs=1e-3)


# --- free fall and a pure roll torque ----------------------------------------------------


@pytest.mark.parametrize("variant", ["paper", "rigid-body"])
def test_free_fall_with_rotors_stopped_is_exact_parabola(variant):
    model = make_model(variant)
    z0, dt = 100.0, 1e-3
    state = model.initial_state(position=(1.0, 2.0, z0), euler=(0.0, 0.0, 1.0))
    for k in range(1, 3001):
        state = model.step(state, (0.0,) * 4, dt)
        if k % 500 == 0:
            t = k * dt
            assert state[2] == pytest.approx(z0 - 0.5 * PAPER.g * t * t, abs=1e-9)
            assert state[5] == pytest.approx(-PAPER.g * t, abs=1e-9)
    assert state[0:2] == (1.0, 2.0)


def roll_rotors(delta: float = 2.0):
    """w4 = c + delta > w2 = c - delta, w1 = w3 = sqrt(c^2 + delta^2): yaw torque zero."""
    c = PAPER.hover_rotor_speed
    a = math.sqrt(c * c + delta * delta)
    return (a, c - delta, a, c + delta)


def test_pure_roll_torque_initial_acceleration_eq_49():
    rotors = roll_rotors()
    model = make_model("paper")
    d = model.derivative(model.initial_state(), rotors)
    w1, w2, w3, w4 = rotors
    assert d[9] == pytest.approx(PAPER.l * PAPER.b * (w4**2 - w2**2) / PAPER.Ix, rel=1e-12)
    assert d[10] == pytest.approx(0.0, abs=1e-12)
    assert d[11] == pytest.approx(0.0, abs=1e-12)


def test_pure_roll_torque_follows_the_quadratic_and_w4_above_w2_lifts_the_left_side():
    """phi(t) = alpha t^2 / 2 (1 + gx gy t^2 / 12) for short times, alpha = l b (w4^2 - w2^2)/Ix;
    gx = Iw S/Ix, gy = Iw S/Iy are the eq (51) couplings through wy = -gy alpha t^2 / 2.

    Sign: w4 > w2 gives positive phi, and positive phi in FLU raises the left arm (rotor 4, +y):
    more thrust on the left pushes the left side up.
    """
    rotors = roll_rotors()
    w1, w2, w3, w4 = rotors
    alpha = PAPER.l * PAPER.b * (w4**2 - w2**2) / PAPER.Ix
    s = sum(rotors)
    gxgy = (PAPER.Iw * s) ** 2 / (PAPER.Ix * PAPER.Iy)
    model = make_model("paper")
    state = model.initial_state()
    dt = 1e-3
    for k in range(1, 201):
        state = model.step(state, rotors, dt)
        t = k * dt
        phi = state[6]
        # measured: 2.1e-4 off the bare quadratic at 0.2 s; 3.5e-7 off the corrected one at 0.1 s
        assert phi == pytest.approx(0.5 * alpha * t * t, rel=5e-4)
        if t <= 0.1:
            assert phi == pytest.approx(0.5 * alpha * t * t * (1 + gxgy * t * t / 12), rel=1e-6)
    assert phi > 0.0
    left_arm_ef = ref.r_s_b(*state[6:9]) @ np.array([0.0, PAPER.l, 0.0])
    right_arm_ef = ref.r_s_b(*state[6:9]) @ np.array([0.0, -PAPER.l, 0.0])
    assert left_arm_ef[2] > 0.0 > right_arm_ef[2]


# --- erratum E1 ---------------------------------------------------------------------------


def test_e1_paper_variant_y_gyro_term_has_eq_51_sign_opposite_to_eq_25_27():
    rotors = (25.0, 20.0, 23.0, 21.0)
    s = sum(rotors)
    state = make_model("paper").initial_state(euler=(0.1, -0.2, 0.3), omega_b=(1.5, 0.0, 0.0))
    gyro = model_derivative((), state, rotors) - model_derivative({"rotor-gyro"}, state, rotors)
    printed_51 = -1.5 * PAPER.Iw * s / PAPER.Iy
    derived_27 = ref.rotor_gyro_27(np.array(state[9:12]), rotors, PAPER)[1]
    assert gyro[10] == pytest.approx(printed_51, rel=1e-12)
    assert derived_27 == pytest.approx(+1.5 * PAPER.Iw * s / PAPER.Iy, rel=1e-12)
    assert math.copysign(1.0, gyro[10]) == -math.copysign(1.0, derived_27)
    assert gyro[9] == 0.0 and gyro[11] == 0.0  # wy = 0: no x term; z never has one


def rk4_over_derivative(model, state, rotors, dt, force, torque, scale):
    """Classic RK4 composed from model.derivative(), the operations in step()'s order."""
    def f(s):
        return model.derivative(s, rotors, force, torque, scale)

    h = 0.5 * dt
    k1 = f(state)
    k2 = f(tuple(s + h * k for s, k in zip(state, k1)))
    k3 = f(tuple(s + h * k for s, k in zip(state, k2)))
    k4 = f(tuple(s + dt * k for s, k in zip(state, k3)))
    c = dt / 6.0
    return tuple(s + c * (a + 2.0 * (b + cc) + d) for s, a, b, cc, d in zip(state, k1, k2, k3, k4))


vectors = st.tuples(st.floats(-5.0, 5.0), st.floats(-5.0, 5.0), st.floats(-5.0, 5.0))


@SETTINGS
@given(states, rotor_sets, vectors, vectors, st.floats(0.5, 1.2),
       st.sets(st.sampled_from(sorted(TERMS["paper"]))))
def test_step_is_bit_identical_to_rk4_over_the_derivative(state, rotors, force, torque, scale,
                                                          without):
    # step() writes the four stages out for speed; they must stay the derivative's equations.
    model = make_model("paper", without=without)
    expected = rk4_over_derivative(model, state, rotors, 0.001, force, torque, scale)
    assert model.step(state, rotors, 0.001, force, torque, scale) == expected


@pytest.mark.parametrize("variant", ["paper", "rigid-body"])
def test_a_coasting_vehicle_turns_only_in_the_printed_model(variant: str) -> None:
    """Level, at hover rotor speed, coasting at 2 m/s: the printed rotor Coriolis force (E3,
    eq 44) turns the velocity at 2 m_w S / m rad/s without changing the speed; the rigid body
    coasts straight (docs/model.md, "Which one flies")."""
    model = make_model(variant)
    w = math.sqrt(PAPER.m * PAPER.g / (4.0 * PAPER.b))
    state = model.initial_state(velocity_b=(2.0, 0.0, 0.0))
    for _ in range(1000):
        state = model.step(state, (w, w, w, w), 0.001)
    _, v_ef, euler, _ = model.pose(state)
    course = math.atan2(v_ef[1], v_ef[0])  # NWU: positive towards west
    turn_rate = 2.0 * PAPER.m_w * 4.0 * w / PAPER.m if variant == "paper" else 0.0
    assert course == pytest.approx(-turn_rate * 1.0, abs=1e-6)
    assert math.hypot(v_ef[0], v_ef[1]) == pytest.approx(2.0, abs=1e-9)
    assert max(abs(a) for a in euler) < 1e-12
