"""The paper's complete model, eqs (42)-(51), exactly as printed, plus the position
kinematics d(p_EF)/dt = R_S^B(Theta) v_BF (eq 8) that the paper leaves out.

State (a 12-tuple of floats):
    x, y, z        position in EF (NWU) [m]
    vx, vy, vz     velocity in BF (FLU) [m/s]
    phi, theta, psi  Euler angles, 3-2-1, BF relative to EF [rad]
    wx, wy, wz     body rates Omega in BF [rad/s]
Inputs: rotor speeds w1..w4 [rad/s] (held over the step), an external force [N] and torque
[N m] in BF (drag, wind, disturbances, held over the step), and a thrust scale (air density
ratio; 1 for the printed model) applied to b and d.

The printed model carries errata E1-E6 of DESIGN.md (docs/model.md): this module keeps them,
on purpose. Each term can be switched off by name (TERMS) to rerun the paper's experiments.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

from sitl.params import PAPER, QuadParams

State = tuple[float, ...]
Vec3 = tuple[float, float, float]
ZERO3: Vec3 = (0.0, 0.0, 0.0)

#: Terms of the printed model that can be switched off, with the equation each one is.
TERMS: dict[str, str] = {
    "body-coriolis": "eq (43): -2 Omega x v, the Coriolis force of the whole robot",
    "rotor-coriolis": "eq (44): the rotors' Coriolis force, 2 m_w/m (v_y S, -v_x S, 0)",
    "rotor-gyro": "eq (51): the rotors' gyroscopic torque, -(w_y Iw S/Ix, w_x Iw S/Iy, 0)",
    "euler-coupling": "eq (50): the rigid body's Euler coupling -w x (I w), all three axes",
    "euler-coupling-x": "eq (52): the x axis of eq (50) only, the paper's 'WGE' runs",
}

STATE_NAMES = ("x", "y", "z", "vx", "vy", "vz", "phi", "theta", "psi", "wx", "wy", "wz")


def check_terms(without: Iterable[str], allowed: Iterable[str] = TERMS) -> frozenset[str]:
    """Validate term names to switch off; ValueError naming an unknown one."""
    names = frozenset(without)
    allowed = frozenset(allowed)
    for name in sorted(names):
        if name not in allowed:
            raise ValueError(f"unknown model term {name!r}; known: {', '.join(sorted(allowed))}")
    return names


def euler_coupling(p: QuadParams, off: frozenset[str]) -> Vec3:
    """Coefficients of the Euler coupling -Omega x (I Omega), eq (50), per axis:
    ((Iz - Iy)/Ix, (Ix - Iz)/Iy, (Iy - Ix)/Iz), zero where a switch takes the term off
    (``euler-coupling`` all three, ``euler-coupling-x`` eq (52) only)."""
    coupling = "euler-coupling" not in off
    return (
        (p.Iz - p.Iy) / p.Ix if coupling and "euler-coupling-x" not in off else 0.0,
        (p.Ix - p.Iz) / p.Iy if coupling else 0.0,
        (p.Iy - p.Ix) / p.Iz if coupling else 0.0,
    )


class PaperModel:
    """Eqs (42)-(51) as printed, integrated with classic fixed-step RK4.

    Args:
        params: the vehicle (default: the paper's section 7 values).
        without: names of TERMS to switch off.
    """

    name = "paper"

    def __init__(self, params: QuadParams = PAPER, without: Iterable[str] = ()) -> None:
        self.params = params
        self.without = check_terms(without)
        off = self.without
        p = params
        self._body_coriolis = 0.0 if "body-coriolis" in off else 2.0
        self._rotor_coriolis = 0.0 if "rotor-coriolis" in off else 2.0 * p.m_w / p.m
        # eq (51)'s switch times Iw: the leading product of gx and gy
        self._gyro_iw = (0.0 if "rotor-gyro" in off else 1.0) * p.Iw
        self._ex, self._ey, self._ez = euler_coupling(p, off)

    # -- state helpers ------------------------------------------------------------------

    def initial_state(
        self,
        position: Vec3 = ZERO3,
        euler: Vec3 = ZERO3,
        velocity_b: Vec3 = ZERO3,
        omega_b: Vec3 = ZERO3,
    ) -> State:
        """A state from position EF [m], Euler angles [rad], BF velocity [m/s] and rates."""
        return (*position, *velocity_b, *euler, *omega_b)

    @staticmethod
    def outputs(state: State) -> State:
        """(x, y, z, vx, vy, vz, phi, theta, psi, wx, wy, wz): the state itself."""
        return state

    @staticmethod
    def euler(state: State) -> Vec3:
        """Euler angles (phi, theta, psi) [rad]."""
        return (state[6], state[7], state[8])

    # -- the model ----------------------------------------------------------------------

    def derivative(
        self,
        state: State,
        rotor_speeds: tuple[float, float, float, float],
        force_b: Vec3 = ZERO3,
        torque_b: Vec3 = ZERO3,
        thrust_scale: float = 1.0,
    ) -> State:
        """d(state)/dt, eqs (8), (42)-(51), term by term as printed."""
        return self.right_hand_side(rotor_speeds, force_b, torque_b, thrust_scale)(*state[3:])

    def right_hand_side(self, rotor_speeds, force_b=ZERO3, torque_b=ZERO3, thrust_scale=1.0):
        """The model for inputs held fixed: f(vx, vy, vz, phi, theta, psi, wx, wy, wz) ->
        d(state)/dt. Position does not enter the right-hand side."""
        p = self.params
        w1, w2, w3, w4 = rotor_speeds
        q1, q2, q3, q4 = w1 * w1, w2 * w2, w3 * w3, w4 * w4
        s = w1 + w2 + w3 + w4  # the S of eqs (23), (33)
        b = p.b * thrust_scale
        ax = force_b[0] / p.m
        ay = force_b[1] / p.m
        az = (b * (q1 + q2 + q3 + q4) + force_b[2]) / p.m  # eq (45)
        dwx0 = (p.l * b * (q4 - q2) + torque_b[0]) / p.Ix  # eq (49)
        dwy0 = (p.l * b * (q3 - q1) + torque_b[1]) / p.Iy
        dwz0 = (p.d * thrust_scale * (q2 + q4 - q1 - q3) + torque_b[2]) / p.Iz
        cr = self._rotor_coriolis * s  # eq (44)
        gx = self._gyro_iw * s / p.Ix  # eq (51)
        gy = self._gyro_iw * s / p.Iy
        g = p.g
        cb, ex, ey, ez = self._body_coriolis, self._ex, self._ey, self._ez
        sin, cos = math.sin, math.cos

        def f(vx, vy, vz, phi, th, psi, wx, wy, wz):
            sf, cf = sin(phi), cos(phi)
            st, ct = sin(th), cos(th)
            sp, cp = sin(psi), cos(psi)
            sfst, cfst = sf * st, cf * st
            e = (wy * sf + wz * cf) / ct
            return (
                # eq (8): d(p_EF)/dt = R_S^B v_BF
                ct * cp * vx + (sfst * cp - cf * sp) * vy + (cfst * cp + sf * sp) * vz,
                ct * sp * vx + (sfst * sp + cf * cp) * vy + (cfst * sp - sf * cp) * vz,
                -st * vx + sf * ct * vy + cf * ct * vz,
                # eqs (42)-(45): gravity, body Coriolis (43), rotor Coriolis (44), thrust
                g * st - cb * (vz * wy - vy * wz) + cr * vy + ax,
                -g * sf * ct - cb * (vx * wz - vz * wx) - cr * vx + ay,
                -g * cf * ct - cb * (vy * wx - vx * wy) + az,
                # eq (47)
                wx + e * st,
                wy * cf - wz * sf,
                e,
                # eqs (49)-(51): torques, Euler coupling (50), rotor gyro (51)
                dwx0 - ex * wy * wz - gx * wy,
                dwy0 - ey * wx * wz - gy * wx,
                dwz0 - ez * wx * wy,
            )

        return f

    def step(
        self,
        state: State,
        rotor_speeds: tuple[float, float, float, float],
        dt: float,
        force_b: Vec3 = ZERO3,
        torque_b: Vec3 = ZERO3,
        thrust_scale: float = 1.0,
    ) -> State:
        """Advance one step of dt [s] with classic RK4, inputs held over the step."""
        # Written out for speed (the hot loop of the physics process): the four stages of
        # right_hand_side's f inline, the same operations in the same order as f, so the
        # result is bit-identical to RK4 over derivative() (tests/test_paper_model.py).
        p = self.params
        w1, w2, w3, w4 = rotor_speeds
        q1, q2, q3, q4 = w1 * w1, w2 * w2, w3 * w3, w4 * w4
        s = w1 + w2 + w3 + w4  # the S of eqs (23), (33)
        b = p.b * thrust_scale
        m = p.m
        ax = force_b[0] / m
        ay = force_b[1] / m
        az = (b * (q1 + q2 + q3 + q4) + force_b[2]) / m  # eq (45)
        dwx0 = (p.l * b * (q4 - q2) + torque_b[0]) / p.Ix  # eq (49)
        dwy0 = (p.l * b * (q3 - q1) + torque_b[1]) / p.Iy
        dwz0 = (p.d * thrust_scale * (q2 + q4 - q1 - q3) + torque_b[2]) / p.Iz
        cr = self._rotor_coriolis * s  # eq (44)
        gx = self._gyro_iw * s / p.Ix  # eq (51)
        gy = self._gyro_iw * s / p.Iy
        g = p.g
        cb, ex, ey, ez = self._body_coriolis, self._ex, self._ey, self._ez
        sin, cos = math.sin, math.cos
        x, y, z, vx, vy, vz, phi, th, psi, wx, wy, wz = state
        h = 0.5 * dt
        # Each stage: eq (8) position kinematics (0-2), eqs (42)-(45) with the body (43) and
        # rotor (44) Coriolis terms (3-5), eq (47) Euler rates (6-8), eqs (49)-(51) with the
        # Euler coupling (50) and the rotor gyro (51) (9-11).
        # k1 at the state
        sf, cf = sin(phi), cos(phi)
        st, ct = sin(th), cos(th)
        sp, cp = sin(psi), cos(psi)
        sfst, cfst = sf * st, cf * st
        e = (wy * sf + wz * cf) / ct
        a0 = ct * cp * vx + (sfst * cp - cf * sp) * vy + (cfst * cp + sf * sp) * vz
        a1 = ct * sp * vx + (sfst * sp + cf * cp) * vy + (cfst * sp - sf * cp) * vz
        a2 = -st * vx + sf * ct * vy + cf * ct * vz
        a3 = g * st - cb * (vz * wy - vy * wz) + cr * vy + ax
        a4 = -g * sf * ct - cb * (vx * wz - vz * wx) - cr * vx + ay
        a5 = -g * cf * ct - cb * (vy * wx - vx * wy) + az
        a6 = wx + e * st
        a7 = wy * cf - wz * sf
        a8 = e
        a9 = dwx0 - ex * wy * wz - gx * wy
        a10 = dwy0 - ey * wx * wz - gy * wx
        a11 = dwz0 - ez * wx * wy
        vx2 = vx + h * a3
        vy2 = vy + h * a4
        vz2 = vz + h * a5
        phi2 = phi + h * a6
        th2 = th + h * a7
        psi2 = psi + h * a8
        wx2 = wx + h * a9
        wy2 = wy + h * a10
        wz2 = wz + h * a11
        # k2 at the state + dt/2 k1
        sf, cf = sin(phi2), cos(phi2)
        st, ct = sin(th2), cos(th2)
        sp, cp = sin(psi2), cos(psi2)
        sfst, cfst = sf * st, cf * st
        e = (wy2 * sf + wz2 * cf) / ct
        b0 = ct * cp * vx2 + (sfst * cp - cf * sp) * vy2 + (cfst * cp + sf * sp) * vz2
        b1 = ct * sp * vx2 + (sfst * sp + cf * cp) * vy2 + (cfst * sp - sf * cp) * vz2
        b2 = -st * vx2 + sf * ct * vy2 + cf * ct * vz2
        b3 = g * st - cb * (vz2 * wy2 - vy2 * wz2) + cr * vy2 + ax
        b4 = -g * sf * ct - cb * (vx2 * wz2 - vz2 * wx2) - cr * vx2 + ay
        b5 = -g * cf * ct - cb * (vy2 * wx2 - vx2 * wy2) + az
        b6 = wx2 + e * st
        b7 = wy2 * cf - wz2 * sf
        b8 = e
        b9 = dwx0 - ex * wy2 * wz2 - gx * wy2
        b10 = dwy0 - ey * wx2 * wz2 - gy * wx2
        b11 = dwz0 - ez * wx2 * wy2
        vx3 = vx + h * b3
        vy3 = vy + h * b4
        vz3 = vz + h * b5
        phi3 = phi + h * b6
        th3 = th + h * b7
        psi3 = psi + h * b8
        wx3 = wx + h * b9
        wy3 = wy + h * b10
        wz3 = wz + h * b11
        # k3 at the state + dt/2 k2
        sf, cf = sin(phi3), cos(phi3)
        st, ct = sin(th3), cos(th3)
        sp, cp = sin(psi3), cos(psi3)
        sfst, cfst = sf * st, cf * st
        e = (wy3 * sf + wz3 * cf) / ct
        c0 = ct * cp * vx3 + (sfst * cp - cf * sp) * vy3 + (cfst * cp + sf * sp) * vz3
        c1 = ct * sp * vx3 + (sfst * sp + cf * cp) * vy3 + (cfst * sp - sf * cp) * vz3
        c2 = -st * vx3 + sf * ct * vy3 + cf * ct * vz3
        c3 = g * st - cb * (vz3 * wy3 - vy3 * wz3) + cr * vy3 + ax
        c4 = -g * sf * ct - cb * (vx3 * wz3 - vz3 * wx3) - cr * vx3 + ay
        c5 = -g * cf * ct - cb * (vy3 * wx3 - vx3 * wy3) + az
        c6 = wx3 + e * st
        c7 = wy3 * cf - wz3 * sf
        c8 = e
        c9 = dwx0 - ex * wy3 * wz3 - gx * wy3
        c10 = dwy0 - ey * wx3 * wz3 - gy * wx3
        c11 = dwz0 - ez * wx3 * wy3
        vx4 = vx + dt * c3
        vy4 = vy + dt * c4
        vz4 = vz + dt * c5
        phi4 = phi + dt * c6
        th4 = th + dt * c7
        psi4 = psi + dt * c8
        wx4 = wx + dt * c9
        wy4 = wy + dt * c10
        wz4 = wz + dt * c11
        # k4 at the state + dt k3
        sf, cf = sin(phi4), cos(phi4)
        st, ct = sin(th4), cos(th4)
        sp, cp = sin(psi4), cos(psi4)
        sfst, cfst = sf * st, cf * st
        e = (wy4 * sf + wz4 * cf) / ct
        d0 = ct * cp * vx4 + (sfst * cp - cf * sp) * vy4 + (cfst * cp + sf * sp) * vz4
        d1 = ct * sp * vx4 + (sfst * sp + cf * cp) * vy4 + (cfst * sp - sf * cp) * vz4
        d2 = -st * vx4 + sf * ct * vy4 + cf * ct * vz4
        d3 = g * st - cb * (vz4 * wy4 - vy4 * wz4) + cr * vy4 + ax
        d4 = -g * sf * ct - cb * (vx4 * wz4 - vz4 * wx4) - cr * vx4 + ay
        d5 = -g * cf * ct - cb * (vy4 * wx4 - vx4 * wy4) + az
        d6 = wx4 + e * st
        d7 = wy4 * cf - wz4 * sf
        d8 = e
        d9 = dwx0 - ex * wy4 * wz4 - gx * wy4
        d10 = dwy0 - ey * wx4 * wz4 - gy * wx4
        d11 = dwz0 - ez * wx4 * wy4

        c = dt / 6.0
        return (
            x + c * (a0 + 2.0 * (b0 + c0) + d0),
            y + c * (a1 + 2.0 * (b1 + c1) + d1),
            z + c * (a2 + 2.0 * (b2 + c2) + d2),
            vx + c * (a3 + 2.0 * (b3 + c3) + d3),
            vy + c * (a4 + 2.0 * (b4 + c4) + d4),
            vz + c * (a5 + 2.0 * (b5 + c5) + d5),
            phi + c * (a6 + 2.0 * (b6 + c6) + d6),
            th + c * (a7 + 2.0 * (b7 + c7) + d7),
            psi + c * (a8 + 2.0 * (b8 + c8) + d8),
            wx + c * (a9 + 2.0 * (b9 + c9) + d9),
            wy + c * (a10 + 2.0 * (b10 + c10) + d10),
            wz + c * (a11 + 2.0 * (b11 + c11) + d11),
        )

    # -- the composer's view: pose in the earth frame ------------------------------------

    @staticmethod
    def pose(state: State) -> tuple[Vec3, Vec3, Vec3, Vec3]:
        """(p_EF, v_EF, euler, omega_BF): position and velocity in EF, attitude, rates."""
        x, y, z, vx, vy, vz, phi, th, psi, wx, wy, wz = state
        sf, cf = math.sin(phi), math.cos(phi)
        st, ct = math.sin(th), math.cos(th)
        sp, cp = math.sin(psi), math.cos(psi)
        v_ef = (
            ct * cp * vx + (sf * st * cp - cf * sp) * vy + (cf * st * cp + sf * sp) * vz,
            ct * sp * vx + (sf * st * sp + cf * cp) * vy + (cf * st * sp - sf * cp) * vz,
            -st * vx + sf * ct * vy + cf * ct * vz,
        )
        return (x, y, z), v_ef, (phi, th, psi), (wx, wy, wz)

    @staticmethod
    def from_pose(p_ef: Vec3, v_ef: Vec3, euler: Vec3, omega_b: Vec3) -> State:
        """Inverse of pose(): v_BF = R_B^S v_EF (eq 5)."""
        phi, th, psi = euler
        sf, cf = math.sin(phi), math.cos(phi)
        st, ct = math.sin(th), math.cos(th)
        sp, cp = math.sin(psi), math.cos(psi)
        ve = v_ef
        vb = (
            ct * cp * ve[0] + ct * sp * ve[1] - st * ve[2],
            (sf * st * cp - cf * sp) * ve[0] + (sf * st * sp + cf * cp) * ve[1] + sf * ct * ve[2],
            (cf * st * cp + sf * sp) * ve[0] + (cf * st * sp - sf * cp) * ve[1] + cf * ct * ve[2],
        )
        return (*p_ef, *vb, *euler, *omega_b)
