"""Body drag: quadratic aerodynamic force and linear rotational damping, in BF (FLU).

The paper's model (eqs 42-51) has no aerodynamic terms; this module is an addition that the
world composer can switch off to recover the printed model.

Force: F_i = -1/2 rho CdA_i |v| v_i for i = x, y, z, with v = v_air_b the velocity of the
body relative to the air (body velocity minus wind, both in BF) and |v| its full magnitude.
Each component opposes its own velocity component, so F . v <= 0 (drag never feeds energy
in); for an isotropic CdA the force is exactly antiparallel to v.

Torque: M_i = -k_i w_i, linear damping of the body rates (rotor inflow and frame drag
lumped together).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from sitl.frames import Vec3


@dataclass(frozen=True)
class DragParams:
    """Drag parameters, per BF axis (x forward, y left, z up).

    cd_area_m2: drag coefficient times reference area, Cd_i A_i [m^2]. Default
        (0.04, 0.04, 0.08): a 2.3 kg quadrotor with a frontal area near 0.04 m^2 and a
        larger plan area (frame and propeller discs) seen from above. Terminal velocity
        falling flat: sqrt(2 m g / (rho CdA_z)) = 21.5 m/s at sea level.
    rotational_damping_nms: linear damping k_i [N m s/rad]. Default (0.003, 0.003, 0.005):
        small assumed values (not measured, not from the paper) whose time constants with
        the paper's inertias are I_i / k_i = 8.3 s, 7.7 s, 9.5 s, far slower than the
        attitude loop, so they barely change closed-loop behaviour.
    """

    cd_area_m2: Vec3 = (0.04, 0.04, 0.08)
    rotational_damping_nms: Vec3 = (0.003, 0.003, 0.005)

    def __post_init__(self) -> None:
        for name, value in (
            ("cd_area_m2", self.cd_area_m2),
            ("rotational_damping_nms", self.rotational_damping_nms),
        ):
            if len(value) != 3 or not all(math.isfinite(c) and c >= 0.0 for c in value):
                raise ValueError(f"drag {name} {value!r} is not 3 finite numbers >= 0")
            object.__setattr__(self, name, tuple(float(c) for c in value))


class BodyDrag:
    """Aerodynamic drag force and damping torque on the body, BF (FLU)."""

    def __init__(self, params: DragParams | None = None) -> None:
        self.params = params if params is not None else DragParams()
        self._half_cda = tuple(0.5 * c for c in self.params.cd_area_m2)
        self._k = self.params.rotational_damping_nms

    def force_body(self, v_air_b: Vec3, density_kgm3: float) -> Vec3:
        """Drag force [N, BF] for air-relative velocity ``v_air_b`` [m/s, BF] and air
        density ``density_kgm3`` [kg/m^3]: F_i = -1/2 rho CdA_i |v| v_i."""
        vx, vy, vz = v_air_b
        speed2 = vx * vx + vy * vy + vz * vz
        if not speed2 < math.inf:  # a sum of squares >= 0: false for inf and NaN
            raise ValueError(f"drag air velocity {v_air_b!r} m/s is not finite")
        if not 0.0 <= density_kgm3 < math.inf:
            raise ValueError(f"air density {density_kgm3!r} kg/m^3 is not a finite number >= 0")
        q = -density_kgm3 * math.sqrt(speed2)
        cx, cy, cz = self._half_cda
        return (q * cx * vx, q * cy * vy, q * cz * vz)

    def torque_body(self, omega_b: Vec3) -> Vec3:
        """Damping torque [N m, BF] for body rates ``omega_b`` [rad/s, BF]: M_i = -k_i w_i."""
        wx, wy, wz = omega_b
        total = wx + wy + wz
        if not math.isfinite(total):  # a rate that is not finite (or rates that overflow)
            raise ValueError(f"drag body rates {omega_b!r} rad/s are not finite")
        kx, ky, kz = self._k
        return (-kx * wx, -ky * wy, -kz * wz)
