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
        self._rotor_gyro = 0.0 if "rotor-gyro" in off else 1.0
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
        gx = self._rotor_gyro * p.Iw * s / p.Ix  # eq (51)
        gy = self._rotor_gyro * p.Iw * s / p.Iy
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
        """Advance one step of dt [s] with classic RK4, inputs held over the step.

        Written out for speed: this is the hot loop of the physics process.
        """
        f = self.right_hand_side(rotor_speeds, force_b, torque_b, thrust_scale)
        x, y, z, vx, vy, vz, phi, th, psi, wx, wy, wz = state
        h = 0.5 * dt
        k1 = f(vx, vy, vz, phi, th, psi, wx, wy, wz)
        k2 = f(
            vx + h * k1[3], vy + h * k1[4], vz + h * k1[5], phi + h * k1[6], th + h * k1[7],
            psi + h * k1[8], wx + h * k1[9], wy + h * k1[10], wz + h * k1[11],
        )
        k3 = f(
            vx + h * k2[3], vy + h * k2[4], vz + h * k2[5], phi + h * k2[6], th + h * k2[7],
            psi + h * k2[8], wx + h * k2[9], wy + h * k2[10], wz + h * k2[11],
        )
        k4 = f(
            vx + dt * k3[3], vy + dt * k3[4], vz + dt * k3[5], phi + dt * k3[6],
            th + dt * k3[7], psi + dt * k3[8], wx + dt * k3[9], wy + dt * k3[10],
            wz + dt * k3[11],
        )
        c = dt / 6.0
        return (
            x + c * (k1[0] + 2.0 * (k2[0] + k3[0]) + k4[0]),
            y + c * (k1[1] + 2.0 * (k2[1] + k3[1]) + k4[1]),
            z + c * (k1[2] + 2.0 * (k2[2] + k3[2]) + k4[2]),
            vx + c * (k1[3] + 2.0 * (k2[3] + k3[3]) + k4[3]),
            vy + c * (k1[4] + 2.0 * (k2[4] + k3[4]) + k4[4]),
            vz + c * (k1[5] + 2.0 * (k2[5] + k3[5]) + k4[5]),
            phi + c * (k1[6] + 2.0 * (k2[6] + k3[6]) + k4[6]),
            th + c * (k1[7] + 2.0 * (k2[7] + k3[7]) + k4[7]),
            psi + c * (k1[8] + 2.0 * (k2[8] + k3[8]) + k4[8]),
            wx + c * (k1[9] + 2.0 * (k2[9] + k3[9]) + k4[9]),
            wy + c * (k1[10] + 2.0 * (k2[10] + k3[10]) + k4[10]),
            wz + c * (k1[11] + 2.0 * (k2[11] + k3[11]) + k4[11]),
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
