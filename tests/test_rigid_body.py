"""The rigid-body variant (Newton-Euler, errata E1-E3 corrected, quaternion attitude) against
the independent reference (tests/reference_model.py) and the laws of mechanics.

Frames: BF = FLU, EF = NWU; quaternions (w, x, y, z) rotate BF vectors into EF.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from sitl.physics.dynamics import TERMS, make_model
from sitl.physics.params import PAPER, QuadParams
from tests import reference_model as ref

SETTINGS = settings(max_examples=100, deadline=None)

speed = st.floats(-10.0, 10.0, allow_nan=False)
rate = st.floats(-5.0, 5.0, allow_nan=False)
rotor = st.floats(0.0, 40.0, allow_nan=False)
position = st.floats(-100.0, 100.0, allow_nan=False)
quat_part = st.floats(-1.0, 1.0, allow_nan=False)

STOPPED = (0.0, 0.0, 0.0, 0.0)


@st.composite
def states(draw):
    q = np.array([draw(quat_part) for _ in range(4)])
    assume(np.linalg.norm(q) > 0.1)
    q = q / np.linalg.norm(q)
    return (
        *(draw(position) for _ in range(3)),
        *(draw(speed) for _ in range(3)),
        *q.tolist(),
        *(draw(rate) for _ in range(3)),
    )


rotor_sets = st.tuples(rotor, rotor, rotor, rotor)


def energy(state, p=PAPER) -> float:
    """Rotational kinetic energy 1/2 Omega . I Omega [J]."""
    w = np.array(state[10:13])
    return 0.5 * float(w @ ref.inertia(p) @ w)


def momentum_ef(state, p=PAPER) -> np.ndarray:
    """Angular momentum of the body in EF, R I Omega [kg m^2/s]."""
    return ref.quat_matrix(state[6:10]) @ ref.inertia(p) @ np.array(state[10:13])


# --- the equations, at random states ----------------------------------------------------


@SETTINGS
@given(states(), rotor_sets)
def test_derivative_equals_the_newton_euler_reference(state, rotors):
    model = make_model("rigid-body")
    expected = ref.rigid_body_derivative(state, rotors, PAPER)
    np.testing.assert_allclose(np.array(model.derivative(state, rotors)), expected, 1e-11, 1e-10)


@SETTINGS
@given(states(), rotor_sets)
def test_switchable_terms_remove_their_reference_term(state, rotors):
    assert set(TERMS["rigid-body"]) == {"body-coriolis", "rotor-gyro", "euler-coupling",
                                        "euler-coupling-x"}
    full = np.array(make_model("rigid-body").derivative(state, rotors))
    v, omega = np.array(state[3:6]), np.array(state[10:13])
    i_mat = ref.inertia(PAPER)
    expected = {
        "body-coriolis": (slice(3, 6), -np.cross(omega, v)),
        "rotor-gyro": (slice(10, 13), -np.linalg.solve(
            i_mat, np.cross(omega, ref.rotor_momentum(rotors, PAPER)))),
        "euler-coupling": (slice(10, 13), ref.euler_coupling_50(omega, PAPER)),
        "euler-coupling-x": (slice(10, 13), ref.euler_coupling_x_52(omega, PAPER)),
    }
    for term, (slot, value) in expected.items():
        removed = full - np.array(make_model("rigid-body", without={term}).derivative(
            state, rotors))
        want = np.zeros(13)
        want[slot] = value
        np.testing.assert_allclose(removed, want, 1e-11, 1e-10, err_msg=term)


def test_e1_e2_corrected_gyro_torque_is_minus_omega_cross_h():
    """h = Iw (w1 - w2 + w3 - w4) e_z: the y term is +wx h / Iy (eqs 25 + 27), not eq (51)."""
    rotors = (25.0, 20.0, 23.0, 21.0)
    h = PAPER.Iw * (25.0 - 20.0 + 23.0 - 21.0)
    model = make_model("rigid-body")
    state = model.initial_state(omega_b=(1.5, -0.7, 0.0))
    gyro = np.array(model.derivative(state, rotors)) - np.array(
        make_model("rigid-body", without={"rotor-gyro"}).derivative(state, rotors)
    )
    assert gyro[10] == pytest.approx(0.7 * h / PAPER.Ix, rel=1e-12)  # -wy h / Ix, wy = -0.7
    assert gyro[11] == pytest.approx(+1.5 * h / PAPER.Iy, rel=1e-12)
    assert gyro[12] == 0.0
    # counter-rotating pairs at equal speeds carry no net momentum (E2)
    level = (22.0,) * 4
    assert make_model("rigid-body").derivative(state, level)[10:13] == make_model(
        "rigid-body", without={"rotor-gyro"}).derivative(state, level)[10:13]


# --- torque-free motion -------------------------------------------------------------------


def test_torque_free_tumble_conserves_energy_and_ef_angular_momentum():
    """Rotors stopped: gravity only moves the centre of mass. Start near the intermediate
    axis x (Iy < Ix < Iz), so the body tumbles (Dzhanibekov) and every rate swings widely.

    Measured over 10 s at dt = 1 ms: energy drift 5e-15, momentum drift 6e-14 relative.
    """
    model = make_model("rigid-body")
    state = model.initial_state(euler=(0.3, -0.4, 1.0), omega_b=(3.0, 0.05, 0.05))
    e0, l0 = energy(state), momentum_ef(state)
    min_wx = 3.0
    for k in range(1, 10_001):
        state = model.step(state, STOPPED, 1e-3)
        min_wx = min(min_wx, state[10])
        if k % 1000 == 0:
            assert abs(energy(state) - e0) <= 1e-9 * e0
            assert np.linalg.norm(momentum_ef(state) - l0) <= 1e-9 * np.linalg.norm(l0)
    assert min_wx < -2.0, "the tumble should flip the x rate; the test would be too easy"
    t = 10.0
    assert state[2] == pytest.approx(-0.5 * PAPER.g * t * t, abs=1e-8)


def test_axisymmetric_body_precesses_at_the_analytic_rate():
    """Ix = Iy: (wx + i wy) = A exp(i lambda t), lambda = (Iz - Ix)/Ix wz, wz constant.

    Measured: 4.5e-12 rad/s off the analytic rates over 5 s (lambda = 2.7 rad/s).
    """
    params = QuadParams(Iy=PAPER.Ix)
    model = make_model("rigid-body", params)
    a, wz = 0.8, 3.0
    lam = (params.Iz - params.Ix) / params.Ix * wz
    state = model.initial_state(euler=(0.2, 0.1, -0.3), omega_b=(a, 0.0, wz))
    dt = 1e-3
    for k in range(1, 5001):
        state = model.step(state, STOPPED, dt)
        if k % 250 == 0:
            t = k * dt
            np.testing.assert_allclose(
                state[10:13], (a * math.cos(lam * t), a * math.sin(lam * t), wz), atol=1e-10
            )


# --- where the errata vanish, the two variants agree ------------------------------------


def test_rigid_body_and_paper_agree_where_the_errata_terms_vanish():
    """Equal rotor speeds (no torque, h = 0), paper rotor-gyro off; the translational transport
    terms (the E3 difference) off in both, so velocity may grow. Tilted, spinning start.

    Measured: at most 2.1e-12 apart over 2 s at dt = 1 ms (|theta| stays below 0.92 rad).
    """
    paper = make_model("paper", without={"rotor-gyro", "body-coriolis", "rotor-coriolis"})
    rigid = make_model("rigid-body", without={"body-coriolis"})
    start = dict(position=(1.0, 2.0, 30.0), euler=(0.4, 0.3, -0.5), velocity_b=(1.0, -2.0, 0.5),
                 omega_b=(0.7, -0.5, 1.2))
    sp, sr = paper.initial_state(**start), rigid.initial_state(**start)
    rotors = (21.0,) * 4
    worst, max_theta = 0.0, 0.0
    for k in range(1, 2001):
        sp = paper.step(sp, rotors, 1e-3)
        sr = rigid.step(sr, rotors, 1e-3)
        if k % 100 == 0:
            pose_p, pose_r = paper.pose(sp), rigid.pose(sr)
            for i in (0, 1, 3):  # position and velocity in EF, body rates
                diff = np.array(pose_p[i]) - np.array(pose_r[i])
                worst = max(worst, float(np.max(np.abs(diff))))
            # attitude compared as rotation matrices (Euler angles may wrap differently)
            r_p = ref.r_s_b(*paper.euler(sp))
            r_r = ref.quat_matrix(sr[6:10])
            worst = max(worst, float(np.max(np.abs(r_p - r_r))))
            max_theta = max(max_theta, abs(paper.euler(sp)[1]))
    assert max_theta < 1.0
    assert worst < 1e-9, worst


# --- straight through theta = 90 deg (E6) -----------------------------------------------


def test_pure_pitch_loop_passes_straight_through_vertical():
    """Omega = (0, 3, 0) from level, hover rotors: a loop; R(t) is the turn by 3 t about y."""
    model = make_model("rigid-body")
    w = PAPER.hover_rotor_speed
    state = model.initial_state(omega_b=(0.0, 3.0, 0.0))
    dt = 1e-3
    passed_vertical = False
    for k in range(1, 2095):  # 2.094 s: a full turn
        state = model.step(state, (w,) * 4, dt)
        a = 3.0 * k * dt
        c, s = math.cos(a), math.sin(a)
        expected = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
        np.testing.assert_allclose(ref.quat_matrix(state[6:10]), expected, atol=1e-9)
        passed_vertical = passed_vertical or abs(a - math.pi / 2) < 2e-3
    assert passed_vertical
    assert sum(x * x for x in state[6:10]) == pytest.approx(1.0, abs=1e-14)


def loop_start():
    return dict(euler=(0.0, 1.2, 0.2), omega_b=(0.05, 3.0, 0.0))


def test_tumbling_loop_through_vertical_rigid_body_follows_paper_does_not():
    """From theta = 1.2 rad, Omega = (0.05, 3, 0): the nose passes within 0.1 deg of vertical
    and over the top. A DOP853 integration of dR/dt = R [Omega]x (no attitude parameters at
    all) is the reference. The quaternion model follows it at 1 ms (measured 2e-12); the
    paper's Euler kinematics (47), with 1/cos(theta) ~ 600 there, do not (measured 0.40 in the
    rotation matrix): erratum E6.
    """
    rotors = (PAPER.hover_rotor_speed,) * 4
    rigid, paper = make_model("rigid-body"), make_model("paper")
    state, state_p = rigid.initial_state(**loop_start()), paper.initial_state(**loop_start())
    y0 = np.concatenate([state[0:6], ref.quat_matrix(state[6:10]).ravel(), state[10:13]])
    dt, n = 1e-3, 2000
    sol = solve_ivp(lambda t, y: ref.rigid_body_matrix_derivative(y, rotors, PAPER),
                    (0.0, n * dt), y0, method="DOP853", rtol=1e-12, atol=1e-12,
                    t_eval=np.arange(1, n + 1) * dt)
    assert sol.success
    r_refs = sol.y[6:15].T.reshape(-1, 3, 3)
    worst_rigid = worst_paper = 0.0
    for i in range(n):
        state = rigid.step(state, rotors, dt)
        state_p = paper.step(state_p, rotors, dt)
        worst_rigid = max(worst_rigid, float(np.max(np.abs(
            ref.quat_matrix(state[6:10]) - r_refs[i]))))
        worst_paper = max(worst_paper, float(np.max(np.abs(
            ref.r_s_b(*paper.euler(state_p)) - r_refs[i]))))
    np.testing.assert_allclose(state[10:13], sol.y[15:18, -1], atol=1e-9)
    # sin(theta) = -R[2][0]; positive theta in FLU/NWU is nose down
    assert np.max(-r_refs[:, 2, 0]) > 0.99999  # straight down...
    assert np.min(r_refs[:, 2, 2]) < -0.99  # ...and over, upside down
    assert worst_rigid < 1e-9, worst_rigid
    assert worst_paper > 0.1, f"E6: expected the paper's Euler form to lose the loop, {worst_paper}"


def test_paper_euler_kinematics_blow_up_at_vertical_while_the_quaternion_stays_bounded():
    """E6: near theta = 90 deg the paper's psi rate grows as 1/cos(theta)."""
    paper, rigid = make_model("paper"), make_model("rigid-body")
    rotors = (PAPER.hover_rotor_speed,) * 4
    omega = (0.1, 3.0, 0.2)
    psi_rates = []
    for eps in (1e-2, 1e-4, 1e-6):
        euler = (0.05, math.pi / 2 - eps, 0.2)
        psi_rates.append(abs(paper.derivative(paper.initial_state(euler=euler, omega_b=omega),
                                              rotors)[8]))
        dq = rigid.derivative(rigid.initial_state(euler=euler, omega_b=omega), rotors)[6:10]
        assert math.sqrt(sum(x * x for x in dq)) == pytest.approx(
            0.5 * math.hypot(*omega), rel=1e-12)  # |dq/dt| = |Omega|/2 at every attitude
    assert psi_rates[1] / psi_rates[0] == pytest.approx(100.0, rel=1e-3)
    assert psi_rates[2] / psi_rates[1] == pytest.approx(100.0, rel=1e-3)
    assert psi_rates[2] > 1e5


vectors = st.tuples(st.floats(-5.0, 5.0), st.floats(-5.0, 5.0), st.floats(-5.0, 5.0))


@SETTINGS
@given(states(), rotor_sets, vectors, vectors, st.floats(0.5, 1.2))
def test_step_is_bit_identical_to_rk4_over_the_derivative(state, rotors, force, torque, scale):
    # step() writes the stages out for speed; it must stay RK4 over derivative(), renormalised.
    model = make_model("rigid-body")
    dt = 0.001

    def f(s):
        return model.derivative(s, rotors, force, torque, scale)

    h = 0.5 * dt
    k1 = f(state)
    k2 = f(tuple(s + h * k for s, k in zip(state, k1)))
    k3 = f(tuple(s + h * k for s, k in zip(state, k2)))
    k4 = f(tuple(s + dt * k for s, k in zip(state, k3)))
    c = dt / 6.0
    out = [s + c * (a + 2.0 * b + 2.0 * e + d) for s, a, b, e, d in zip(state, k1, k2, k3, k4)]
    n = 1.0 / math.sqrt(out[6] ** 2 + out[7] ** 2 + out[8] ** 2 + out[9] ** 2)
    expected = (*out[:6], out[6] * n, out[7] * n, out[8] * n, out[9] * n, *out[10:])
    assert model.step(state, rotors, dt, force, torque, scale) == expected
