"""sitl.frames against the paper's matrices (1)-(15) and the FLU/NWU <-> FRD/NED conventions
(DESIGN.md section 3): property tests with hypothesis.

T = diag(1, -1, -1) is the 180 deg turn about x that takes FLU to FRD and NWU to NED, so a
body-to-earth rotation R in the paper's frames is T R T in MAVLink's.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sitl import frames
from tests import reference_model as ref

SETTINGS = settings(max_examples=100, deadline=None)
T = np.diag([1.0, -1.0, -1.0])

angle = st.floats(-math.pi, math.pi, allow_nan=False)
pitch = st.floats(-1.5, 1.5, allow_nan=False)  # within 4.4 deg of gimbal lock at most
any_pitch = st.floats(-math.pi / 2, math.pi / 2, allow_nan=False)
component = st.floats(-1e3, 1e3, allow_nan=False)
vectors = st.tuples(component, component, component)
quat_part = st.floats(-1.0, 1.0, allow_nan=False)


@st.composite
def quaternions(draw):
    q = np.array([draw(quat_part) for _ in range(4)])
    norm = np.linalg.norm(q)
    if norm < 0.1:
        q, norm = np.array([1.0, 0.0, 0.0, 0.0]), 1.0
    return tuple((q / norm).tolist())


def mat(m) -> np.ndarray:
    return np.array(m, dtype=float)


def angle_gap(a: float, b: float) -> float:
    """|a - b| modulo 2 pi [rad]."""
    return abs(math.remainder(a - b, 2.0 * math.pi))


# --- eqs (1)-(8) ------------------------------------------------------------------------


@SETTINGS
@given(angle, any_pitch, angle)
def test_elementary_rotations_are_eqs_1_to_3(phi, theta, psi):
    np.testing.assert_allclose(mat(frames.c_x(phi)), ref.c_x(phi), atol=1e-15)
    np.testing.assert_allclose(mat(frames.c_y(theta)), ref.c_y(theta), atol=1e-15)
    np.testing.assert_allclose(mat(frames.c_z(psi)), ref.c_z(psi), atol=1e-15)


@SETTINGS
@given(angle, any_pitch, angle)
def test_r_b_s_is_cx_cy_cz_orthonormal_with_det_1(phi, theta, psi):
    r = mat(frames.r_b_s(phi, theta, psi))
    np.testing.assert_allclose(r, ref.c_x(phi) @ ref.c_y(theta) @ ref.c_z(psi), atol=1e-15)
    np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-14)
    assert np.linalg.det(r) == pytest.approx(1.0, abs=1e-14)
    np.testing.assert_allclose(mat(frames.r_s_b(phi, theta, psi)), r.T, atol=0.0)
    product = mat(frames.mat_mul(frames.c_x(phi), frames.mat_mul(frames.c_y(theta),
                                                                 frames.c_z(psi))))
    np.testing.assert_allclose(product, r, atol=1e-15)


@SETTINGS
@given(angle, any_pitch, angle, vectors)
def test_matrix_helpers_agree_with_numpy(phi, theta, psi, v):
    r = frames.r_b_s(phi, theta, psi)
    np.testing.assert_allclose(frames.mat_vec(r, v), mat(r) @ np.array(v), rtol=1e-14,
                               atol=1e-11)
    np.testing.assert_allclose(mat(frames.transpose(r)), mat(r).T, atol=0.0)


# --- quaternions --------------------------------------------------------------------------


@SETTINGS
@given(angle, pitch, angle)
def test_euler_quaternion_euler_round_trip_away_from_gimbal_lock(phi, theta, psi):
    q = frames.euler_to_quat(phi, theta, psi)
    assert math.fsum(x * x for x in q) == pytest.approx(1.0, abs=1e-15)
    phi2, theta2, psi2 = frames.quat_to_euler(q)
    assert theta2 == pytest.approx(theta, abs=1e-12)
    assert angle_gap(phi2, phi) <= 1e-12
    assert angle_gap(psi2, psi) <= 1e-12
    assert -math.pi < phi2 <= math.pi and -math.pi < psi2 <= math.pi


@SETTINGS
@given(quaternions())
def test_quaternion_euler_quaternion_round_trip(q):
    phi, theta, psi = frames.quat_to_euler(q)
    if abs(theta) > 1.5:
        return  # gimbal lock neighbourhood: see test_quat_to_euler_at_gimbal_lock
    q2 = np.array(frames.euler_to_quat(phi, theta, psi))
    sign = 1.0 if q2 @ np.array(q) >= 0.0 else -1.0  # q and -q are the same attitude
    np.testing.assert_allclose(sign * q2, q, atol=1e-12)


@SETTINGS
@given(angle, any_pitch, angle)
def test_quat_to_matrix_equals_r_s_b(phi, theta, psi):
    r = mat(frames.quat_to_matrix(frames.euler_to_quat(phi, theta, psi)))
    np.testing.assert_allclose(r, mat(frames.r_s_b(phi, theta, psi)), atol=1e-14)
    np.testing.assert_allclose(r, ref.r_s_b(phi, theta, psi), atol=1e-14)


@SETTINGS
@given(quaternions())
def test_quat_to_matrix_equals_rodrigues_form(q):
    np.testing.assert_allclose(mat(frames.quat_to_matrix(q)), ref.quat_matrix(q), atol=1e-14)


@pytest.mark.parametrize("theta", [math.pi / 2, -math.pi / 2])
@pytest.mark.parametrize("phi, psi", [(3.1051, 0.1035), (0.3, -1.2), (-2.0, 2.5), (1.0, 1.0)])
def test_quat_to_euler_at_gimbal_lock(phi, theta, psi):
    """The docstring promises: at theta = +-pi/2 the phi/psi split is arbitrary, 'but the
    attitude is still exact', i.e. r_s_b(quat_to_euler(q)) is the rotation of q."""
    q = frames.euler_to_quat(phi, theta, psi)
    euler = frames.quat_to_euler(q)
    error = float(np.max(np.abs(mat(frames.r_s_b(*euler)) - mat(frames.quat_to_matrix(q)))))
    assert error < 1e-9, (
        f"BUG in sitl.frames.quat_to_euler (reported to the lead): at gimbal lock the Euler "
        f"angles {euler} returned for q = euler_to_quat{(phi, theta, psi)} describe a "
        f"different attitude (rotation matrices differ by {error:.3g}); phi and psi come "
        f"from atan2 of two rounding-noise numbers"
    )


# --- paper frames <-> MAVLink frames ------------------------------------------------------


@SETTINGS
@given(vectors)
def test_flu_frd_and_nwu_ned_are_involutions_equal_to_t(v):
    for convert in (frames.flu_to_frd, frames.nwu_to_ned, frames.frd_to_flu, frames.ned_to_nwu):
        assert convert(convert(v)) == v
        np.testing.assert_array_equal(convert(v), T @ np.array(v))


@SETTINGS
@given(angle, any_pitch, angle)
def test_euler_paper_to_ned_maps_the_rotation_matrix_by_t_r_t(phi, theta, psi):
    ned = frames.euler_paper_to_ned(phi, theta, psi)
    expected = T @ mat(frames.r_s_b(phi, theta, psi)) @ T
    np.testing.assert_allclose(mat(frames.r_s_b(*ned)), expected, atol=1e-14)
    assert frames.euler_ned_to_paper(*ned) == (phi, theta, psi)


@SETTINGS
@given(angle, any_pitch, angle, vectors)
def test_euler_paper_to_ned_maps_body_vectors_consistently(phi, theta, psi, v_flu):
    """v_NED = R_ned v_FRD must be nwu_to_ned(R_paper v_FLU)."""
    v_ef = frames.mat_vec(frames.r_s_b(phi, theta, psi), v_flu)
    r_ned = frames.r_s_b(*frames.euler_paper_to_ned(phi, theta, psi))
    np.testing.assert_allclose(frames.mat_vec(r_ned, frames.flu_to_frd(v_flu)),
                               frames.nwu_to_ned(v_ef), rtol=1e-13, atol=1e-10)


@SETTINGS
@given(angle, any_pitch, angle)
def test_quat_paper_to_ned_agrees_with_euler_paper_to_ned(phi, theta, psi):
    q = frames.euler_to_quat(phi, theta, psi)
    q_ned = np.array(frames.quat_paper_to_ned(q))
    np.testing.assert_allclose(mat(frames.quat_to_matrix(tuple(q_ned))),
                               T @ mat(frames.quat_to_matrix(q)) @ T, atol=1e-14)
    q_from_euler = np.array(frames.euler_to_quat(*frames.euler_paper_to_ned(phi, theta, psi)))
    sign = 1.0 if q_from_euler @ q_ned >= 0.0 else -1.0
    np.testing.assert_allclose(sign * q_from_euler, q_ned, atol=1e-14)


@SETTINGS
@given(angle, pitch, angle, vectors)
def test_rates_paper_to_frd_give_the_ned_euler_rates(phi, theta, psi, omega):
    """Euler rates from FRD rates with NED angles = the paper's Euler rates, mapped."""
    p, q, r = frames.rates_paper_to_frd(*omega)
    assert (p, q, r) == frames.flu_to_frd(omega)
    phi_n, theta_n, _ = frames.euler_paper_to_ned(phi, theta, psi)
    rates_ned = frames.mat_vec(frames.p_s_b(phi_n, theta_n), (p, q, r))
    rates_paper = frames.mat_vec(frames.p_s_b(phi, theta), omega)
    np.testing.assert_allclose(rates_ned, frames.euler_paper_to_ned(*rates_paper),
                               rtol=1e-12, atol=1e-9)


# --- eqs (13)-(15) and wrap_pi ------------------------------------------------------------


@SETTINGS
@given(angle, pitch)
def test_p_matrices_are_eqs_13_14_and_inverse(phi, theta):
    np.testing.assert_allclose(mat(frames.p_b_s(phi, theta)), ref.p_b_s_printed(phi, theta),
                               atol=1e-15)
    np.testing.assert_allclose(mat(frames.p_b_s(phi, theta)), ref.p_b_s(phi, theta),
                               atol=1e-15)  # eq (13) is what eq (11) says
    np.testing.assert_allclose(mat(frames.p_s_b(phi, theta)), ref.p_s_b_printed(phi, theta),
                               rtol=1e-14, atol=1e-14)
    np.testing.assert_allclose(mat(frames.p_s_b(phi, theta)) @ ref.p_b_s(phi, theta),
                               np.eye(3), atol=1e-12)


@SETTINGS
@given(st.floats(-1e4, 1e4, allow_nan=False))
def test_wrap_pi_range_and_equivalence(a):
    w = frames.wrap_pi(a)
    assert -math.pi < w <= math.pi
    assert angle_gap(w, a) <= 1e-12 * max(1.0, abs(a))
    assert frames.wrap_pi(w) == pytest.approx(w, abs=1e-15)


def test_wrap_pi_edges():
    assert frames.wrap_pi(math.pi) == pytest.approx(math.pi, abs=1e-15)
    assert frames.wrap_pi(-math.pi) == pytest.approx(math.pi, abs=1e-15)
    assert frames.wrap_pi(0.0) == 0.0
    assert frames.wrap_pi(3 * math.pi / 2) == pytest.approx(-math.pi / 2, abs=1e-15)


# --- vectors and the quaternion update ----------------------------------------------------


@SETTINGS
@given(vectors, vectors, component)
def test_cross_norm_scale_are_numpys(a, b, k):
    np.testing.assert_allclose(frames.cross(a, b), np.cross(a, b), rtol=1e-12, atol=1e-9)
    assert frames.norm(a) == pytest.approx(float(np.linalg.norm(a)), rel=1e-14, abs=1e-300)
    assert frames.scale(k, a) == tuple((k * np.array(a)).tolist())


rotation_vectors = st.tuples(*[st.floats(-3.0, 3.0, allow_nan=False)] * 3)


@SETTINGS
@given(quaternions(), rotation_vectors)
def test_quat_turn_is_q_times_exp_of_half_the_rotation_vector(q, rotation):
    angle = float(np.linalg.norm(rotation))
    if angle > 0.0:
        turn = [math.cos(0.5 * angle), *(math.sin(0.5 * angle) / angle * np.array(rotation))]
    else:
        turn = [1.0, 0.0, 0.0, 0.0]
    expected = ref.quat_product(q, turn)
    turned = frames.quat_turn(q, rotation)
    np.testing.assert_allclose(turned, expected / np.linalg.norm(expected), atol=1e-14)
    assert sum(c * c for c in turned) == pytest.approx(1.0, abs=1e-15)


def test_quat_turn_about_body_z_adds_to_the_yaw():
    q = frames.euler_to_quat(0.0, 0.0, 0.3)
    np.testing.assert_allclose(frames.quat_turn(q, (0.0, 0.0, 0.5)),
                               frames.euler_to_quat(0.0, 0.0, 0.8), atol=1e-15)
    assert frames.quat_turn(q, (0.0, 0.0, 0.0)) == pytest.approx(q, abs=1e-15)
