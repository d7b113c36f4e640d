"""The `rigid-body` variant: Newton-Euler equations of a rigid body with spinning rotors, with
the paper's errata E1-E3 corrected and a singularity-free (quaternion) attitude (E6).

State (a 13-tuple of floats):
    x, y, z            position in EF (NWU) [m]
    vx, vy, vz         velocity in BF (FLU) [m/s]
    qw, qx, qy, qz     unit quaternion rotating BF vectors into EF
    wx, wy, wz         body rates in BF [rad/s]

Equations (BF, with R = R_S^B(q), the body-to-earth rotation of eq 8):
    dv/dt     = F/m + R^T (0, 0, -g) - Omega x v        (E3: transport term once, no rotor
                                                         "Coriolis" force)
    I dOmega/dt = tau - Omega x (I Omega) - Omega x h   (E1, E2: h = Iw (w1 - w2 + w3 - w4) e_z,
                                                         the net momentum of counter-rotating pairs)
    dq/dt     = q (x) (0, Omega) / 2
    dp/dt     = R v
Forces and torques are those of eqs (38)-(41), as in the paper variant.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import ClassVar

from sitl.frames import euler_to_quat, quat_to_euler
from sitl.physics.dynamics.paper import ZERO3, State, Vec3, check_terms, euler_coupling
from sitl.physics.params import PAPER, QuadParams

#: The inputs held over a step as the right-hand side reads them: the specific force
#: (ax, ay, az) [m/s^2] of the thrust (39) and the external force, the angular accelerations
#: (dwx0, dwy0, dwz0) [rad/s^2] of the rotor and external torques (41), and the rotors' net
#: momentum over Ix and Iy [1/s] (E2).
HeldInputs = tuple[float, float, float, float, float, float, float, float]

#: Terms of this variant that can be switched off by name.
TERMS: dict[str, str] = {
    "body-coriolis": "the transport term -Omega x v of the translational equation",
    "rotor-gyro": "the rotors' gyroscopic torque -Omega x h",
    "euler-coupling": "the rigid body's -Omega x (I Omega), all three axes",
    "euler-coupling-x": "the x axis of -Omega x (I Omega) only (eq 52)",
}


class RigidBodyModel:
    """Newton-Euler with errata E1-E3 corrected, quaternion attitude, classic RK4."""

    name: ClassVar[str] = "rigid-body"

    def __init__(self, params: QuadParams = PAPER, without: Iterable[str] = ()) -> None:
        self.params = params
        self.without = check_terms(without, TERMS)
        off = self.without
        p = params
        self._transport = 0.0 if "body-coriolis" in off else 1.0
        self._rotor_gyro = 0.0 if "rotor-gyro" in off else 1.0
        self._ex, self._ey, self._ez = euler_coupling(p, off)

    def initial_state(
        self,
        position: Vec3 = ZERO3,
        euler: Vec3 = ZERO3,
        velocity_b: Vec3 = ZERO3,
        omega_b: Vec3 = ZERO3,
    ) -> State:
        """A state from position EF [m], Euler angles [rad], BF velocity [m/s] and rates."""
        return (*position, *velocity_b, *euler_to_quat(*euler), *omega_b)

    @staticmethod
    def euler(state: State) -> Vec3:
        """Euler angles (phi, theta, psi) [rad] of the attitude quaternion."""
        return quat_to_euler((state[6], state[7], state[8], state[9]))

    @staticmethod
    def outputs(state: State) -> State:
        """(x, y, z, vx, vy, vz, phi, theta, psi, wx, wy, wz), the paper variant's layout."""
        return (*state[0:6], *RigidBodyModel.euler(state), *state[10:13])

    def derivative(
        self,
        state: State,
        rotor_speeds: tuple[float, float, float, float],
        force_b: Vec3 = ZERO3,
        torque_b: Vec3 = ZERO3,
        thrust_scale: float = 1.0,
    ) -> State:
        """d(state)/dt."""
        _, _, _, vx, vy, vz, qw, qx, qy, qz, wx, wy, wz = state
        held = self.held_inputs(rotor_speeds, force_b, torque_b, thrust_scale)
        return self.rates(held, vx, vy, vz, qw, qx, qy, qz, wx, wy, wz)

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
        b = p.b * thrust_scale
        h = self._rotor_gyro * p.Iw * (w1 - w2 + w3 - w4)  # E2: net rotor momentum along z
        return (
            force_b[0] / p.m,
            force_b[1] / p.m,
            (b * (q1 + q2 + q3 + q4) + force_b[2]) / p.m,  # eq (39)
            (p.l * b * (q4 - q2) + torque_b[0]) / p.Ix,  # eq (41)
            (p.l * b * (q3 - q1) + torque_b[1]) / p.Iy,
            (p.d * thrust_scale * (q2 + q4 - q1 - q3) + torque_b[2]) / p.Iz,
            h / p.Ix,
            h / p.Iy,
        )

    def rates(self, held: HeldInputs, vx: float, vy: float, vz: float, qw: float, qx: float,
              qy: float, qz: float, wx: float, wy: float, wz: float) -> State:
        """d(state)/dt at (v_BF, q, Omega) for inputs held fixed; position does not enter."""
        ax, ay, az, dwx0, dwy0, dwz0, hx, hy = held
        g, kt = self.params.g, self._transport
        ex, ey, ez = self._ex, self._ey, self._ez
        # Third row of R = R_S^B(q): gravity in BF is -g times it.
        r20 = 2.0 * (qx * qz - qw * qy)
        r21 = 2.0 * (qy * qz + qw * qx)
        r22 = 1.0 - 2.0 * (qx * qx + qy * qy)
        r00 = 1.0 - 2.0 * (qy * qy + qz * qz)
        r01 = 2.0 * (qx * qy - qw * qz)
        r02 = 2.0 * (qx * qz + qw * qy)
        r10 = 2.0 * (qx * qy + qw * qz)
        r11 = 1.0 - 2.0 * (qx * qx + qz * qz)
        r12 = 2.0 * (qy * qz - qw * qx)
        return (
            r00 * vx + r01 * vy + r02 * vz,
            r10 * vx + r11 * vy + r12 * vz,
            r20 * vx + r21 * vy + r22 * vz,
            -g * r20 - kt * (wy * vz - wz * vy) + ax,
            -g * r21 - kt * (wz * vx - wx * vz) + ay,
            -g * r22 - kt * (wx * vy - wy * vx) + az,
            0.5 * (-qx * wx - qy * wy - qz * wz),
            0.5 * (qw * wx + qy * wz - qz * wy),
            0.5 * (qw * wy - qx * wz + qz * wx),
            0.5 * (qw * wz + qx * wy - qy * wx),
            dwx0 - ex * wy * wz - hx * wy,
            dwy0 - ey * wx * wz + hy * wx,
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
        """Advance one step of dt [s] with classic RK4; the quaternion is renormalised."""
        held = self.held_inputs(rotor_speeds, force_b, torque_b, thrust_scale)
        rates = self.rates
        x, y, z, vx, vy, vz, qw, qx, qy, qz, wx, wy, wz = state
        h = 0.5 * dt
        a0, a1, a2, a3, a4, a5, a6, a7, a8, a9, a10, a11, a12 = rates(
            held, vx, vy, vz, qw, qx, qy, qz, wx, wy, wz)
        b0, b1, b2, b3, b4, b5, b6, b7, b8, b9, b10, b11, b12 = rates(
            held, vx + h * a3, vy + h * a4, vz + h * a5, qw + h * a6, qx + h * a7, qy + h * a8,
            qz + h * a9, wx + h * a10, wy + h * a11, wz + h * a12,
        )
        c0, c1, c2, c3, c4, c5, c6, c7, c8, c9, c10, c11, c12 = rates(
            held, vx + h * b3, vy + h * b4, vz + h * b5, qw + h * b6, qx + h * b7, qy + h * b8,
            qz + h * b9, wx + h * b10, wy + h * b11, wz + h * b12,
        )
        d0, d1, d2, d3, d4, d5, d6, d7, d8, d9, d10, d11, d12 = rates(
            held, vx + dt * c3, vy + dt * c4, vz + dt * c5, qw + dt * c6, qx + dt * c7,
            qy + dt * c8, qz + dt * c9, wx + dt * c10, wy + dt * c11, wz + dt * c12,
        )
        c = dt / 6.0
        x1 = x + c * (a0 + 2.0 * b0 + 2.0 * c0 + d0)
        y1 = y + c * (a1 + 2.0 * b1 + 2.0 * c1 + d1)
        z1 = z + c * (a2 + 2.0 * b2 + 2.0 * c2 + d2)
        vx1 = vx + c * (a3 + 2.0 * b3 + 2.0 * c3 + d3)
        vy1 = vy + c * (a4 + 2.0 * b4 + 2.0 * c4 + d4)
        vz1 = vz + c * (a5 + 2.0 * b5 + 2.0 * c5 + d5)
        qw1 = qw + c * (a6 + 2.0 * b6 + 2.0 * c6 + d6)
        qx1 = qx + c * (a7 + 2.0 * b7 + 2.0 * c7 + d7)
        qy1 = qy + c * (a8 + 2.0 * b8 + 2.0 * c8 + d8)
        qz1 = qz + c * (a9 + 2.0 * b9 + 2.0 * c9 + d9)
        wx1 = wx + c * (a10 + 2.0 * b10 + 2.0 * c10 + d10)
        wy1 = wy + c * (a11 + 2.0 * b11 + 2.0 * c11 + d11)
        wz1 = wz + c * (a12 + 2.0 * b12 + 2.0 * c12 + d12)

        n = 1.0 / math.sqrt(qw1 ** 2 + qx1 ** 2 + qy1 ** 2 + qz1 ** 2)
        return (x1, y1, z1, vx1, vy1, vz1, qw1 * n, qx1 * n, qy1 * n, qz1 * n, wx1, wy1, wz1)

    @staticmethod
    def pose(state: State) -> tuple[Vec3, Vec3, Vec3, Vec3]:
        """(p_EF, v_EF, euler, omega_BF)."""
        qw, qx, qy, qz = state[6:10]
        vx, vy, vz = state[3:6]
        v_ef = (
            (1.0 - 2.0 * (qy * qy + qz * qz)) * vx + 2.0 * (qx * qy - qw * qz) * vy
            + 2.0 * (qx * qz + qw * qy) * vz,
            2.0 * (qx * qy + qw * qz) * vx + (1.0 - 2.0 * (qx * qx + qz * qz)) * vy
            + 2.0 * (qy * qz - qw * qx) * vz,
            2.0 * (qx * qz - qw * qy) * vx + 2.0 * (qy * qz + qw * qx) * vy
            + (1.0 - 2.0 * (qx * qx + qy * qy)) * vz,
        )
        return ((state[0], state[1], state[2]), v_ef, RigidBodyModel.euler(state),
                (state[10], state[11], state[12]))

    @staticmethod
    def from_pose(p_ef: Vec3, v_ef: Vec3, euler: Vec3, omega_b: Vec3) -> State:
        """Inverse of pose(): v_BF = R^T v_EF."""
        qw, qx, qy, qz = euler_to_quat(*euler)
        ve = v_ef
        vb = (
            (1.0 - 2.0 * (qy * qy + qz * qz)) * ve[0] + 2.0 * (qx * qy + qw * qz) * ve[1]
            + 2.0 * (qx * qz - qw * qy) * ve[2],
            2.0 * (qx * qy - qw * qz) * ve[0] + (1.0 - 2.0 * (qx * qx + qz * qz)) * ve[1]
            + 2.0 * (qy * qz + qw * qx) * ve[2],
            2.0 * (qx * qz + qw * qy) * ve[0] + 2.0 * (qy * qz - qw * qx) * ve[1]
            + (1.0 - 2.0 * (qx * qx + qy * qy)) * ve[2],
        )
        return (*p_ef, *vb, qw, qx, qy, qz, *omega_b)
