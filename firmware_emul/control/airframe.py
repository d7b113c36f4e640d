"""The airframe constants the flight controller holds as its own parameters.

A real flight controller does not read the simulator's parameters: it is configured with its
own estimate of the vehicle. The defaults are the paper's section 7 values, so the controller
and the default world agree; a user can detune them to study model mismatch.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields


@dataclass(frozen=True)
class Airframe:
    """Vehicle constants used by the controllers and the mixer (SI units).

    Attributes:
        mass: total mass [kg] (paper: 2.3)
        arm_length: centre to rotor axis [m] (paper l: 0.2825)
        ixx, iyy, izz: principal moments of inertia about body x, y, z [kg m^2]
            (paper: 0.025, 0.023, 0.0475; the same about FRD and FLU axes)
        thrust_coeff: rotor thrust F = b w^2 [N s^2] (paper b: 0.01149, eq 38)
        drag_coeff: rotor reaction torque tau = d w^2 [N m s^2] (paper d: 0.001, eq 41)
        max_rotor_speed: rotor speed at command u = 1 [rad/s] (35)
        gravity: gravitational acceleration [m/s^2] (9.81)
    """

    mass: float = 2.3
    arm_length: float = 0.2825
    ixx: float = 0.025
    iyy: float = 0.023
    izz: float = 0.0475
    thrust_coeff: float = 0.01149
    drag_coeff: float = 0.001
    max_rotor_speed: float = 35.0
    gravity: float = 9.81

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"Airframe.{f.name} must be finite and > 0, got {value!r}")

    @property
    def hover_thrust(self) -> float:
        """Thrust that carries the weight, m g [N]."""
        return self.mass * self.gravity

    @property
    def max_thrust(self) -> float:
        """Thrust of four rotors at max speed, 4 b w_max^2 [N] (eq 38)."""
        return 4.0 * self.thrust_coeff * self.max_rotor_speed**2


DEFAULT_AIRFRAME = Airframe()
