"""Vehicle parameters: the paper's section 7 values as the default vehicle."""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class QuadParams:
    """Rigid-body and rotor parameters of the quadrotor (paper section 7).

    Attributes (SI units):
        m: total mass [kg]
        m_w: mass of one propeller-rotor [kg] (eqs 32-33, 44)
        l: arm length, centre to rotor axis [m] (eq 41)
        Ix, Iy, Iz: principal moments of inertia about BF x, y, z [kg m^2] (eq 18)
        Iw: moment of inertia of one rotor about its axis [kg m^2] (eq 22)
        b: thrust coefficient, F_i = b w_i^2 [N s^2] (eq 38)
        d: reaction-torque coefficient, tau_i = d w_i^2 [N m s^2] (eq 41)
        g: gravitational acceleration [m/s^2]; 9.81 reproduces the hover speed
           22.157 rad/s of erratum E4.
    """

    m: float = 2.3
    m_w: float = 0.01
    l: float = 0.2825
    Ix: float = 0.0250
    Iy: float = 0.0230
    Iz: float = 0.0475
    Iw: float = 0.000065
    b: float = 0.01149
    d: float = 0.001
    g: float = 9.81

    @property
    def hover_rotor_speed(self) -> float:
        """Rotor speed at which the four rotors carry the weight [rad/s] (E4: 22.157)."""
        return math.sqrt(self.m * self.g / (4.0 * self.b))


PAPER = QuadParams()
