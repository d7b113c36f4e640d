"""Altitude control: altitude [m, up] -> climb-rate target -> vertical acceleration target ->
collective thrust [N], as ArduPilot's AC_PosControl z axis:

    climb_t = clamp(PSC_POSZ_P (h_t - h) + climb_ff, -PILOT_SPEED_DN, PILOT_SPEED_UP)
                                                                             (altitude mode)
    climb_t = clamp(pilot climb rate, ...)                                   (climb-rate mode)
    a_t     = clamp(PSC_VELZ_P (climb_t - climb), -PILOT_ACCEL_Z, PILOT_ACCEL_Z)
    a_cmd   = a_t + PID_ACCZ(a_t - a_meas)        (PSC_ACCZ_P/I/IMAX/FLTE; feed-forward a_t)
    T       = m (g + a_cmd) / max(cos(roll) cos(pitch), min_tilt_cos), clamped to [0, T_max]

The hover thrust m g is the feed-forward; the ACCZ integrator absorbs the difference between
the airframe's assumed and real mass/thrust. Units are SI: PSC_VELZ_P [1/s], PSC_ACCZ_P [-],
PSC_ACCZ_I [1/s], PSC_ACCZ_IMAX [m/s^2] (ArduPilot's ACCZ gains map to throttle, so their
numbers differ); PILOT_SPEED_UP/DN and PILOT_ACCEL_Z are cm/s and cm/s^2 in ArduPilot.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

from firmware_emul.control.airframe import DEFAULT_AIRFRAME, Airframe
from firmware_emul.control.gains import CM, ap, check_gains
from firmware_emul.control.pid import Pid, PidGains


@dataclass(frozen=True)
class AltitudeGains:
    """Vertical position controller tuning (SI units; the ArduPilot name of each field is its
    upper-cased name)."""

    psc_posz_p: float = ap(1.0, "PSC_POSZ_P")
    psc_velz_p: float = ap(5.0, "PSC_VELZ_P")
    psc_accz_p: float = ap(0.5, "PSC_ACCZ_P")
    psc_accz_i: float = ap(1.0, "PSC_ACCZ_I")
    psc_accz_imax: float = ap(3.0, "PSC_ACCZ_IMAX")
    psc_accz_flte: float = ap(20.0, "PSC_ACCZ_FLTE")
    pilot_speed_up: float = ap(2.5, "PILOT_SPEED_UP", CM)
    pilot_speed_dn: float = ap(2.5, "PILOT_SPEED_DN", CM)
    pilot_accel_z: float = ap(2.5, "PILOT_ACCEL_Z", CM)
    min_tilt_cos: float = 0.5
    """Floor of cos(roll) cos(pitch) in the tilt compensation (at most 2x thrust boost)."""

    def __post_init__(self) -> None:
        check_gains(self)
        if not 0.0 < self.min_tilt_cos <= 1.0:
            raise ValueError(f"min_tilt_cos must be in (0, 1], got {self.min_tilt_cos!r}")


# A named tuple: built every tick, where a frozen dataclass costs about 1-2 us more.
class ThrustDemand(NamedTuple):
    """The altitude loop's output: collective thrust [N] and its intermediate targets, climb
    rate [m/s, up] and vertical acceleration [m/s^2, up]."""

    thrust: float
    climb_target: float
    accel_target: float


class AltitudeController:
    """Altitude / climb-rate loop; call at the position-loop rate (default 50 Hz) or faster.

    Args:
        gains: AltitudeGains.
        airframe: mass, gravity and max thrust.
    """

    def __init__(self, gains: AltitudeGains | None = None,
                 airframe: Airframe = DEFAULT_AIRFRAME) -> None:
        self.gains = gains or AltitudeGains()
        self.airframe = airframe
        g = self.gains
        self._accz = Pid(PidGains(p=g.psc_accz_p, i=g.psc_accz_i, imax=g.psc_accz_imax,
                                  flte=g.psc_accz_flte))

    def reset(self) -> None:
        """Clear the acceleration integrator and filter."""
        self._accz.reset()

    @property
    def accel_pid(self) -> Pid:
        """The vertical-acceleration PID (for the onboard log)."""
        return self._accz

    def update(self, altitude_target: float, altitude: float, climb_rate: float,
               accel_up: float, roll: float, pitch: float, dt: float,
               limit: bool = False, climb_ff: float = 0.0) -> ThrustDemand:
        """Altitude mode: thrust that takes ``altitude`` [m, up] to ``altitude_target``.
        ``accel_up`` is the measured vertical acceleration [m/s^2, up]; roll and pitch [rad]
        set the tilt compensation; ``limit`` is the mixer's thrust saturation flag;
        ``climb_ff`` [m/s, up] the rate at which the target moves (feed-forward)."""
        if not (math.isfinite(altitude_target) and math.isfinite(altitude)
                and math.isfinite(climb_ff)):
            raise ValueError(f"altitude, target and climb feed-forward must be finite, got "
                             f"{altitude!r}, {altitude_target!r}, {climb_ff!r}")
        climb = self.gains.psc_posz_p * (altitude_target - altitude) + climb_ff
        return self.update_climb(climb, climb_rate, accel_up, roll, pitch, dt, limit)

    def update_climb(self, climb_target: float, climb_rate: float, accel_up: float,
                     roll: float, pitch: float, dt: float, limit: bool = False) -> ThrustDemand:
        """Climb-rate mode (pilot input): thrust that holds ``climb_target`` [m/s, up]."""
        if not math.isfinite(climb_target + climb_rate + accel_up + roll + pitch):
            for name, v in (("climb_target", climb_target), ("climb_rate", climb_rate),
                            ("accel_up", accel_up), ("roll", roll), ("pitch", pitch)):
                if not math.isfinite(v):
                    raise ValueError(f"altitude controller input {name} must be finite, "
                                     f"got {v!r}")
        g, af = self.gains, self.airframe
        limit_up, limit_dn = g.pilot_speed_up, -g.pilot_speed_dn
        climb_t = min(limit_up, climb_target)
        climb_t = max(limit_dn, climb_t)
        accel_t = g.psc_velz_p * (climb_t - climb_rate)
        accel_max = g.pilot_accel_z
        accel_t = min(accel_max, accel_t)
        accel_t = max(-accel_max, accel_t)
        accel_cmd = self._accz.update(accel_t, accel_up, dt, limit, accel_t)
        tilt = math.cos(roll) * math.cos(pitch)
        tilt = max(g.min_tilt_cos, tilt)
        thrust = af.mass * (af.gravity + accel_cmd) / tilt
        max_thrust = af.max_thrust
        thrust = min(max_thrust, thrust)
        thrust = max(0.0, thrust)
        return ThrustDemand(thrust, climb_t, accel_t)
