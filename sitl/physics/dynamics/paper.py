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
from typing import ClassVar

from sitl.physics.params import PAPER, QuadParams

State = tuple[float, ...]
Vec3 = tuple[float, float, float]
ZERO3: Vec3 = (0.0, 0.0, 0.0)
#: The inputs held over a step as the right-hand side reads them: the specific force
#: (ax, ay, az) [m/s^2] of the thrust (45) and the external force, the angular accelerations
#: (dwx0, dwy0, dwz0) [rad/s^2] of the rotor and external torques (49), the rotor Coriolis
#: factor cr [1/s] of (44) and the rotor gyroscopic factors (gx, gy) [1/s] of (51).
HeldInputs = tuple[float, float, float, float, float, float, float, float, float]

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

    name: ClassVar[str] = "paper"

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
        _, _, _, vx, vy, vz, phi, th, psi, wx, wy, wz = state
        held = self.held_inputs(rotor_speeds, force_b, torque_b, thrust_scale)
        return self.rates(held, vx, vy, vz, phi, th, psi, wx, wy, wz)

    def held_inputs(
        self,
        rotor_speeds: tuple[float, float, float, float],
        force_b: Vec3 = ZERO3,
        torque_b: Vec3 = ZERO3,
        thrust_scale: float = 1.0,
    ) -> HeldInputs:
        """What the right-hand side reads of inputs held fixed over a step (see HeldInputs)."""
        p = self.params
        w1, w2, w3, w4 = rotor_speeds
        q1, q2, q3, q4 = w1 * w1, w2 * w2, w3 * w3, w4 * w4
        s = w1 + w2 + w3 + w4  # the S of eqs (23), (33)
        b = p.b * thrust_scale
        return (
            force_b[0] / p.m,
            force_b[1] / p.m,
            (b * (q1 + q2 + q3 + q4) + force_b[2]) / p.m,  # eq (45)
            (p.l * b * (q4 - q2) + torque_b[0]) / p.Ix,  # eq (49)
            (p.l * b * (q3 - q1) + torque_b[1]) / p.Iy,
            (p.d * thrust_scale * (q2 + q4 - q1 - q3) + torque_b[2]) / p.Iz,
            self._rotor_coriolis * s,  # eq (44)
            self._gyro_iw * s / p.Ix,  # eq (51)
            self._gyro_iw * s / p.Iy,
        )

    def rates(self, held: HeldInputs, vx: float, vy: float, vz: float, phi: float, th: float,
              psi: float, wx: float, wy: float, wz: float) -> State:
        """d(state)/dt at (v_BF, Euler angles, Omega) for inputs held fixed; position does not
        enter the right-hand side."""
        ax, ay, az, dwx0, dwy0, dwz0, cr, gx, gy = held
        g, cb, ex, ey, ez = self.params.g, self._body_coriolis, self._ex, self._ey, self._ez
        sf, cf = math.sin(phi), math.cos(phi)
        st, ct = math.sin(th), math.cos(th)
        sp, cp = math.sin(psi), math.cos(psi)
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
        held = self.held_inputs(rotor_speeds, force_b, torque_b, thrust_scale)
        rates = self.rates
        x, y, z, vx, vy, vz, phi, th, psi, wx, wy, wz = state
        h = 0.5 * dt
        a0, a1, a2, a3, a4, a5, a6, a7, a8, a9, a10, a11 = rates(
            held, vx, vy, vz, phi, th, psi, wx, wy, wz)
        b0, b1, b2, b3, b4, b5, b6, b7, b8, b9, b10, b11 = rates(
            held, vx + h * a3, vy + h * a4, vz + h * a5, phi + h * a6, th + h * a7,
            psi + h * a8, wx + h * a9, wy + h * a10, wz + h * a11)
        c0, c1, c2, c3, c4, c5, c6, c7, c8, c9, c10, c11 = rates(
            held, vx + h * b3, vy + h * b4, vz + h * b5, phi + h * b6, th + h * b7,
            psi + h * b8, wx + h * b9, wy + h * b10, wz + h * b11)
        d0, d1, d2, d3, d4, d5, d6, d7, d8, d9, d10, d11 = rates(
            held, vx + dt * c3, vy + dt * c4, vz + dt * c5, phi + dt * c6, th + dt * c7,
            psi + dt * c8, wx + dt * c9, wy + dt * c10, wz + dt * c11)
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
