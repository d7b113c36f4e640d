"""Frames and rotations: the paper's matrices (1)-(15), and the one place where the paper's
frames are converted to MAVLink's.

Paper frames: body BF = FLU (x forward to rotor 1, y left to rotor 4, z up), earth EF = NWU
(x north, y west, z up). MAVLink frames: body FRD, earth NED. BF->FRD and NWU->NED are the
same 180 deg turn about x, (x, y, z) -> (x, -y, -z), so phi_NED = phi, theta_NED = -theta,
psi_NED = -psi and the body rates (p, q, r) = (wx, -wy, -wz).

Matrices are returned as tuples of three row tuples; vectors as 3-tuples of floats. Euler
angles follow the paper's 3-2-1 sequence (yaw psi, pitch theta, roll phi), in radians.
Quaternions are (w, x, y, z) and rotate body vectors into the earth frame, in whichever
frame pair (paper or MAVLink) their Euler angles belong to: the 3-2-1 formulas are the same.
"""

from __future__ import annotations

import math

Vec3 = tuple[float, float, float]
Mat3 = tuple[Vec3, Vec3, Vec3]
Quat = tuple[float, float, float, float]


def c_x(phi: float) -> Mat3:
    """Rotation about the x axis by phi, eq (1)."""
    c, s = math.cos(phi), math.sin(phi)
    return ((1.0, 0.0, 0.0), (0.0, c, s), (0.0, -s, c))


def c_y(theta: float) -> Mat3:
    """Rotation about the y axis by theta, eq (2)."""
    c, s = math.cos(theta), math.sin(theta)
    return ((c, 0.0, -s), (0.0, 1.0, 0.0), (s, 0.0, c))


def c_z(psi: float) -> Mat3:
    """Rotation about the z axis by psi, eq (3)."""
    c, s = math.cos(psi), math.sin(psi)
    return ((c, s, 0.0), (-s, c, 0.0), (0.0, 0.0, 1.0))


def mat_mul(a: Mat3, b: Mat3) -> Mat3:
    """Matrix product a b."""
    return tuple(
        tuple(sum(a[i][k] * b[k][j] for k in range(3)) for j in range(3)) for i in range(3)
    )  # type: ignore[return-value]


def mat_vec(a: Mat3, v: Vec3) -> Vec3:
    """Matrix-vector product a v."""
    return (
        a[0][0] * v[0] + a[0][1] * v[1] + a[0][2] * v[2],
        a[1][0] * v[0] + a[1][1] * v[1] + a[1][2] * v[2],
        a[2][0] * v[0] + a[2][1] * v[1] + a[2][2] * v[2],
    )


def cross(a: Vec3, b: Vec3) -> Vec3:
    """Cross product a x b."""
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def norm(v: Vec3) -> float:
    """Euclidean length |v|."""
    return math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])


def scale(k: float, v: Vec3) -> Vec3:
    """The vector k v."""
    return (k * v[0], k * v[1], k * v[2])


def transpose(a: Mat3) -> Mat3:
    """Transpose; the inverse of a rotation matrix, eq (6)."""
    return ((a[0][0], a[1][0], a[2][0]), (a[0][1], a[1][1], a[2][1]), (a[0][2], a[1][2], a[2][2]))


def r_b_s(phi: float, theta: float, psi: float) -> Mat3:
    """R_B^S, earth (SF/EF) to body (BF): C_X(phi) C_Y(theta) C_Z(psi), eqs (4)-(5)."""
    sf, cf = math.sin(phi), math.cos(phi)
    st, ct = math.sin(theta), math.cos(theta)
    sp, cp = math.sin(psi), math.cos(psi)
    return (
        (ct * cp, ct * sp, -st),
        (sf * st * cp - cf * sp, sf * st * sp + cf * cp, sf * ct),
        (cf * st * cp + sf * sp, cf * st * sp - sf * cp, cf * ct),
    )


def r_s_b(phi: float, theta: float, psi: float) -> Mat3:
    """R_S^B, body (BF) to earth (SF/EF): the transpose of R_B^S, eqs (6)-(8)."""
    return transpose(r_b_s(phi, theta, psi))


def p_b_s(phi: float, theta: float) -> Mat3:
    """P_B^S, Euler rates to body rates, Omega = P_B^S dTheta/dt, eqs (12)-(13)."""
    sf, cf = math.sin(phi), math.cos(phi)
    st, ct = math.sin(theta), math.cos(theta)
    return ((1.0, 0.0, -st), (0.0, cf, sf * ct), (0.0, -sf, cf * ct))


def p_s_b(phi: float, theta: float) -> Mat3:
    """P_S^B, body rates to Euler rates, dTheta/dt = P_S^B Omega, eqs (14)-(15).

    Singular at theta = +-90 deg (erratum E6): the caller gets a ZeroDivisionError or huge
    numbers there, as the printed equations do.
    """
    sf, cf = math.sin(phi), math.cos(phi)
    ct, tt = math.cos(theta), math.tan(theta)
    return ((1.0, sf * tt, cf * tt), (0.0, cf, -sf), (0.0, sf / ct, cf / ct))


# --- paper frames <-> MAVLink frames ------------------------------------------------------


def flu_to_frd(v: Vec3) -> Vec3:
    """Body vector BF (FLU) -> FRD. The same map converts FRD back to FLU."""
    return (v[0], -v[1], -v[2])


def nwu_to_ned(v: Vec3) -> Vec3:
    """Earth vector EF (NWU) -> NED. The same map converts NED back to NWU."""
    return (v[0], -v[1], -v[2])


frd_to_flu = flu_to_frd
ned_to_nwu = nwu_to_ned


def euler_paper_to_ned(phi: float, theta: float, psi: float) -> Vec3:
    """Paper Euler angles (BF relative to NWU) -> MAVLink roll, pitch, yaw (FRD to NED)."""
    return (phi, -theta, -psi)


euler_ned_to_paper = euler_paper_to_ned


def rates_paper_to_frd(wx: float, wy: float, wz: float) -> Vec3:
    """Body rates in BF (wx, wy, wz) -> MAVLink (p, q, r) in FRD."""
    return (wx, -wy, -wz)


# --- Euler angles <-> quaternions --------------------------------------------------------


def euler_to_quat(phi: float, theta: float, psi: float) -> Quat:
    """3-2-1 Euler angles -> unit quaternion (w, x, y, z) rotating body vectors to earth."""
    cf, sf = math.cos(0.5 * phi), math.sin(0.5 * phi)
    ct, st = math.cos(0.5 * theta), math.sin(0.5 * theta)
    cp, sp = math.cos(0.5 * psi), math.sin(0.5 * psi)
    return (
        cf * ct * cp + sf * st * sp,
        sf * ct * cp - cf * st * sp,
        cf * st * cp + sf * ct * sp,
        cf * ct * sp - sf * st * cp,
    )


def quat_to_euler(q: Quat) -> Vec3:
    """Unit quaternion (w, x, y, z) -> 3-2-1 Euler angles (phi, theta, psi) [rad].

    phi and psi in (-pi, pi], theta in [-pi/2, pi/2]. At theta = +-pi/2 (gimbal lock) only
    phi -+ psi is defined: phi = 0 is returned and psi carries the rest, so the attitude of the
    returned angles is still exact (to 1e-15 at the lock, 1e-7 at the switch-over).
    """
    w, x, y, z = q
    r00 = 1.0 - 2.0 * (y * y + z * z)
    r10 = 2.0 * (x * y + w * z)
    cos_theta = math.hypot(r00, r10)
    theta = math.atan2(2.0 * (w * y - z * x), cos_theta)
    if cos_theta < 1e-8:
        # Gimbal lock: only phi -+ psi is defined; put it all in psi (phi = 0).
        psi = math.atan2(-2.0 * (x * y - w * z), 1.0 - 2.0 * (x * x + z * z))
        return (0.0, theta, math.pi if psi == -math.pi else psi)
    phi = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    psi = math.atan2(r10, r00)
    # atan2 returns -pi for a -0.0 numerator; the documented range is (-pi, pi].
    return (math.pi if phi == -math.pi else phi, theta, math.pi if psi == -math.pi else psi)


def quat_to_matrix(q: Quat) -> Mat3:
    """Unit quaternion -> rotation matrix, body to earth (the R_S^B of eq 8)."""
    w, x, y, z = q
    return (
        (1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - w * z), 2.0 * (x * z + w * y)),
        (2.0 * (x * y + w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - w * x)),
        (2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y)),
    )


def quat_turn(q: Quat, rotation: Vec3) -> Quat:
    """q * exp(rotation / 2), renormalised: the attitude q turned by the rotation vector
    ``rotation`` [rad] about the body axes (the exact update over a step of constant body
    rate Omega, with rotation = Omega dt)."""
    ax, ay, az = rotation
    angle = math.sqrt(ax * ax + ay * ay + az * az)
    if angle > 1e-12:
        s = math.sin(0.5 * angle) / angle
        c = math.cos(0.5 * angle)
    else:
        s, c = 0.5, 1.0
    rx, ry, rz = ax * s, ay * s, az * s
    w, x, y, z = q
    nw = w * c - x * rx - y * ry - z * rz
    nx = w * rx + x * c + y * rz - z * ry
    ny = w * ry - x * rz + y * c + z * rx
    nz = w * rz + x * ry - y * rx + z * c
    n = 1.0 / math.sqrt(nw * nw + nx * nx + ny * ny + nz * nz)
    return (nw * n, nx * n, ny * n, nz * n)


def quat_paper_to_ned(q: Quat) -> Quat:
    """Attitude quaternion BF->NWU -> FRD->NED: conjugation by the 180 deg turn about x."""
    w, x, y, z = q
    return (w, x, -y, -z)


def wrap_pi(angle: float) -> float:
    """Wrap an angle to (-pi, pi] [rad]."""
    a = math.fmod(angle + math.pi, 2.0 * math.pi)
    if a <= 0.0:
        a += 2.0 * math.pi
    return a - math.pi
