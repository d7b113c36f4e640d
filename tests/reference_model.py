"""An independent reference of the Gardecki et al. model, written from the paper for the tests.

Nothing here imports ``sitl``: every matrix and every term is built again, with numpy, from the
printed equations (1)-(52), in the vector (cross-product) form where the paper derives one, so a
test can hold the implementation against the paper term by term.

Frames: BF = FLU (x forward to rotor 1, y left to rotor 4, z up), EF = NWU. Angles in radians,
rates in rad/s, rotor speeds in rad/s, SI units throughout. Parameters are passed as any object
with the attributes of ``sitl.physics.params.QuadParams`` (m, m_w, l, Ix, Iy, Iz, Iw, b, d, g).

State layouts match the models under test:
    paper:      (x, y, z, vx, vy, vz, phi, theta, psi, wx, wy, wz)
    rigid-body: (x, y, z, vx, vy, vz, qw, qx, qy, qz, wx, wy, wz)
    matrix:     (x, y, z, vx, vy, vz, R (9, row-major, body to earth), wx, wy, wz), for
                integrating the rigid body without any attitude parametrisation.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Protocol

import numpy as np

PAPER_TERMS = ("body-coriolis", "rotor-coriolis", "rotor-gyro", "euler-coupling",
               "euler-coupling-x")


class Params(Protocol):
    """The vehicle parameters the reference needs (SI units, as in QuadParams)."""

    m: float
    m_w: float
    l: float
    Ix: float
    Iy: float
    Iz: float
    Iw: float
    b: float
    d: float
    g: float


# --- eqs (1)-(15): rotations and Euler-rate matrices -------------------------------------


def c_x(phi: float) -> np.ndarray:
    """Eq (1): rotation about x by phi (frame rotation)."""
    c, s = np.cos(phi), np.sin(phi)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, s], [0.0, -s, c]])


def c_y(theta: float) -> np.ndarray:
    """Eq (2): rotation about y by theta (frame rotation)."""
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, 0.0, -s], [0.0, 1.0, 0.0], [s, 0.0, c]])


def c_z(psi: float) -> np.ndarray:
    """Eq (3): rotation about z by psi (frame rotation)."""
    c, s = np.cos(psi), np.sin(psi)
    return np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])


def r_b_s(phi: float, theta: float, psi: float) -> np.ndarray:
    """Eq (4): R_B^S = C_X C_Y C_Z, earth (SF) to body (BF)."""
    return c_x(phi) @ c_y(theta) @ c_z(psi)


def r_s_b(phi: float, theta: float, psi: float) -> np.ndarray:
    """Eq (6): R_S^B = (R_B^S)^T, body to earth."""
    return r_b_s(phi, theta, psi).T


def p_b_s(phi: float, theta: float) -> np.ndarray:
    """Eqs (11)-(12): Omega = P_B^S dTheta/dt, built column by column from eq (11).

    Column 1 is the roll axis e_x, column 2 the pitch axis C_X e_y, column 3 the yaw axis
    C_X C_Y e_z; the printed eq (13) must come out of this.
    """
    ex, ey, ez = np.eye(3)
    return np.column_stack([ex, c_x(phi) @ ey, c_x(phi) @ c_y(theta) @ ez])


def p_b_s_printed(phi: float, theta: float) -> np.ndarray:
    """Eq (13) as printed."""
    sf, cf, st, ct = np.sin(phi), np.cos(phi), np.sin(theta), np.cos(theta)
    return np.array([[1.0, 0.0, -st], [0.0, cf, sf * ct], [0.0, -sf, cf * ct]])


def p_s_b_printed(phi: float, theta: float) -> np.ndarray:
    """Eq (14) as printed: (P_B^S)^-1, singular at theta = +-90 deg."""
    sf, cf, tt, ct = np.sin(phi), np.cos(phi), np.tan(theta), np.cos(theta)
    return np.array([[1.0, sf * tt, cf * tt], [0.0, cf, -sf], [0.0, sf / ct, cf / ct]])


def inertia(p: Params) -> np.ndarray:
    """Eq (18): the diagonal inertia matrix [kg m^2]."""
    return np.diag([p.Ix, p.Iy, p.Iz])


# --- eqs (38)-(41): forces and torques ---------------------------------------------------


def rotor_sum(rotors: Iterable[float]) -> float:
    """S = w1 + w2 + w3 + w4 of eqs (23), (33) [rad/s]."""
    return float(np.sum(np.asarray(list(rotors), dtype=float)))


def thrust_force(rotors: Iterable[float], p: Params) -> np.ndarray:
    """Eq (39): F = (0, 0, b sum w_i^2) in BF [N]."""
    w = np.asarray(list(rotors), dtype=float)
    return np.array([0.0, 0.0, p.b * np.sum(w * w)])


def torque(rotors: Iterable[float], p: Params) -> np.ndarray:
    """Eq (41): tau = (l b (w4^2 - w2^2), l b (w3^2 - w1^2), d (w2^2 + w4^2 - w1^2 - w3^2))."""
    w1, w2, w3, w4 = np.asarray(list(rotors), dtype=float) ** 2
    return np.array([p.l * p.b * (w4 - w2), p.l * p.b * (w3 - w1), p.d * (w2 + w4 - w1 - w3)])


# --- eqs (42)-(45): the terms of the linear acceleration in BF [m/s^2] --------------------


def gravity_42(phi: float, theta: float, psi: float, p: Params) -> np.ndarray:
    """Eq (42) from eq (34): -F_g / m = -R_B^S (0, 0, g)."""
    return -r_b_s(phi, theta, psi) @ np.array([0.0, 0.0, p.g])


def body_coriolis_43(v: np.ndarray, omega: np.ndarray) -> np.ndarray:
    """Eq (43) from eq (31): -F_co / m = -2 Omega x v."""
    return -2.0 * np.cross(omega, v)


def rotor_coriolis_44(v: np.ndarray, rotors: Iterable[float], p: Params) -> np.ndarray:
    """Eq (44) from eq (32): -F_cw / m = -2 (m_w / m) Omega_w x v, Omega_w = (0, 0, S)."""
    return -2.0 * p.m_w / p.m * np.cross(np.array([0.0, 0.0, rotor_sum(rotors)]), v)


def thrust_45(rotors: Iterable[float], p: Params) -> np.ndarray:
    """Eq (45): F / m."""
    return thrust_force(rotors, p) / p.m


# --- eqs (47), (8): kinematics -------------------------------------------------------------


def euler_rates_47(phi: float, theta: float, omega: np.ndarray) -> np.ndarray:
    """Eqs (15), (47): dTheta/dt = (P_B^S)^-1 Omega, the inverse taken numerically."""
    return np.linalg.solve(p_b_s(phi, theta), omega)


def position_rate_8(phi: float, theta: float, psi: float, v: np.ndarray) -> np.ndarray:
    """Eq (8): d(p_EF)/dt = R_S^B v_BF."""
    return r_s_b(phi, theta, psi) @ v


# --- eqs (49)-(52): the terms of the angular acceleration in BF [rad/s^2] ----------------


def torque_49(rotors: Iterable[float], p: Params) -> np.ndarray:
    """Eq (49): I^-1 tau."""
    return np.linalg.solve(inertia(p), torque(rotors, p))


def euler_coupling_50(omega: np.ndarray, p: Params) -> np.ndarray:
    """Eq (50) from eq (27): -I^-1 (Omega x (I Omega)), all three axes."""
    return -np.linalg.solve(inertia(p), np.cross(omega, inertia(p) @ omega))


def euler_coupling_x_52(omega: np.ndarray, p: Params) -> np.ndarray:
    """Eq (52), the x axis of eq (50) alone: (-wy wz (Iz - Iy) / Ix, 0, 0)."""
    return np.array([-omega[1] * omega[2] * (p.Iz - p.Iy) / p.Ix, 0.0, 0.0])


def rotor_gyro_51(omega: np.ndarray, rotors: Iterable[float], p: Params) -> np.ndarray:
    """Eq (51) as printed: (-wy Iw S / Ix, -wx Iw S / Iy, 0)."""
    s = rotor_sum(rotors)
    return np.array([-omega[1] * p.Iw * s / p.Ix, -omega[0] * p.Iw * s / p.Iy, 0.0])


def rotor_gyro_27(omega: np.ndarray, rotors: Iterable[float], p: Params) -> np.ndarray:
    """Eqs (24)-(27) as derived: -I^-1 tau_gyro with tau_gyro = Omega x (0, 0, Iw S).

    Its y component is +wx Iw S / Iy, the opposite sign of eq (51) (erratum E1).
    """
    l_p = np.array([0.0, 0.0, p.Iw * rotor_sum(rotors)])  # eq (23)
    return -np.linalg.solve(inertia(p), np.cross(omega, l_p))


# --- the complete paper model, eqs (8), (42)-(51) ---------------------------------------


def paper_terms(state: Iterable[float], rotors: Iterable[float], p: Params) -> dict:
    """Every term of the printed model at a state, by name, as numpy 3-vectors.

    Keys: 'gravity' (42), 'body-coriolis' (43), 'rotor-coriolis' (44), 'thrust' (45),
    'euler-rates' (47), 'position-rate' (8), 'torque' (49), 'euler-coupling' (50),
    'euler-coupling-x' (52), 'rotor-gyro' (51).
    """
    s = np.asarray(list(state), dtype=float)
    rotors = list(rotors)
    v, (phi, theta, psi), omega = s[3:6], s[6:9], s[9:12]
    return {
        "gravity": gravity_42(phi, theta, psi, p),
        "body-coriolis": body_coriolis_43(v, omega),
        "rotor-coriolis": rotor_coriolis_44(v, rotors, p),
        "thrust": thrust_45(rotors, p),
        "position-rate": position_rate_8(phi, theta, psi, v),
        "euler-rates": euler_rates_47(phi, theta, omega),
        "torque": torque_49(rotors, p),
        "euler-coupling": euler_coupling_50(omega, p),
        "euler-coupling-x": euler_coupling_x_52(omega, p),
        "rotor-gyro": rotor_gyro_51(omega, rotors, p),
    }


def paper_derivative(
    state: Iterable[float], rotors: Iterable[float], p: Params, without: Iterable[str] = ()
) -> np.ndarray:
    """d(state)/dt of the printed model, eqs (8), (42)-(51), with named terms left out.

    a = (42) + (43) + (44) + (45); dOmega/dt = (49) + (50) + (51); 'euler-coupling-x' removes
    eq (52) from eq (50) (a no-op when 'euler-coupling' is already off).
    """
    off = frozenset(without)
    unknown = off - frozenset(PAPER_TERMS)
    if unknown:
        raise ValueError(f"unknown paper terms {sorted(unknown)!r}")
    t = paper_terms(state, rotors, p)
    accel = t["gravity"] + t["thrust"]
    for name in ("body-coriolis", "rotor-coriolis"):
        if name not in off:
            accel = accel + t[name]
    alpha = t["torque"].copy()
    if "euler-coupling" not in off:
        alpha = alpha + t["euler-coupling"]
        if "euler-coupling-x" in off:
            alpha = alpha - t["euler-coupling-x"]
    if "rotor-gyro" not in off:
        alpha = alpha + t["rotor-gyro"]
    return np.concatenate([t["position-rate"], accel, t["euler-rates"], alpha])


# --- the rigid body (errata E1-E3 corrected) ---------------------------------------------


def skew(u: np.ndarray) -> np.ndarray:
    """[u]x, the matrix of u x ."""
    return np.array([[0.0, -u[2], u[1]], [u[2], 0.0, -u[0]], [-u[1], u[0], 0.0]])


def quat_matrix(q: Iterable[float]) -> np.ndarray:
    """Body-to-earth rotation of a unit quaternion (w, x, y, z), Rodrigues form
    R = I + 2 w [u]x + 2 [u]x^2 with u the vector part."""
    q = np.asarray(list(q), dtype=float)
    ux = skew(q[1:])
    return np.eye(3) + 2.0 * q[0] * ux + 2.0 * ux @ ux


def quat_product(a: Iterable[float], b: Iterable[float]) -> np.ndarray:
    """Hamilton product a (x) b of quaternions (w, x, y, z)."""
    a = np.asarray(list(a), dtype=float)
    b = np.asarray(list(b), dtype=float)
    w = a[0] * b[0] - a[1:] @ b[1:]
    vec = a[0] * b[1:] + b[0] * a[1:] + np.cross(a[1:], b[1:])
    return np.concatenate([[w], vec])


def rotor_momentum(rotors: Iterable[float], p: Params) -> np.ndarray:
    """E2: net rotor angular momentum h = Iw (w1 - w2 + w3 - w4) e_z in BF [kg m^2/s]
    (rotors 1 and 3 spin counter-clockwise seen from above, i.e. along +z)."""
    w1, w2, w3, w4 = np.asarray(list(rotors), dtype=float)
    return np.array([0.0, 0.0, p.Iw * (w1 - w2 + w3 - w4)])


def rigid_body_accelerations(
    rotation: np.ndarray, v: np.ndarray, omega: np.ndarray, rotors: Iterable[float], p: Params
) -> tuple[np.ndarray, np.ndarray]:
    """Newton-Euler in BF: (dv/dt, dOmega/dt).

    dv/dt = F/m + R^T (0, 0, -g) - Omega x v;  I dOmega/dt = tau - Omega x (I Omega) - Omega x h.
    """
    rotors = list(rotors)
    i_mat = inertia(p)
    dv = thrust_force(rotors, p) / p.m + rotation.T @ np.array([0.0, 0.0, -p.g])
    dv = dv - np.cross(omega, v)
    moment = torque(rotors, p) - np.cross(omega, i_mat @ omega)
    moment = moment - np.cross(omega, rotor_momentum(rotors, p))
    return dv, np.linalg.solve(i_mat, moment)


def rigid_body_derivative(
    state: Iterable[float], rotors: Iterable[float], p: Params
) -> np.ndarray:
    """d(state)/dt of the rigid body, quaternion layout (13 components)."""
    s = np.asarray(list(state), dtype=float)
    v, q, omega = s[3:6], s[6:10], s[10:13]
    rotation = quat_matrix(q)
    dv, domega = rigid_body_accelerations(rotation, v, omega, rotors, p)
    dq = 0.5 * quat_product(q, np.concatenate([[0.0], omega]))
    return np.concatenate([rotation @ v, dv, dq, domega])


def rigid_body_matrix_derivative(
    state: Iterable[float], rotors: Iterable[float], p: Params
) -> np.ndarray:
    """d(state)/dt of the rigid body, rotation-matrix layout (18 components), dR/dt = R [Omega]x."""
    s = np.asarray(list(state), dtype=float)
    v, rotation, omega = s[3:6], s[6:15].reshape(3, 3), s[15:18]
    dv, domega = rigid_body_accelerations(rotation, v, omega, rotors, p)
    d_rotation = rotation @ skew(omega)
    return np.concatenate([rotation @ v, dv, d_rotation.ravel(), domega])
