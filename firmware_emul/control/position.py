"""Horizontal position control: position [m, NED] -> velocity target -> acceleration target ->
lean angles (roll, pitch [rad], MAVLink's), as ArduPilot's AC_PosControl xy:

    v_t  = PSC_POSXY_P (p_t - p) + v_ff, magnitude limited to WPNAV_SPEED   (position mode)
    a_t  = PID_VELXY(v_t - v) per axis (PSC_VELXY_P/I/D/IMAX/FLTD), magnitude limited to
           g tan(ANGLE_MAX)
    a_fwd   =  a_N cos(yaw) + a_E sin(yaw)          (rotated into the heading frame)
    a_right = -a_N sin(yaw) + a_E cos(yaw)
    pitch = atan(-a_fwd / g)                         (nose down to accelerate forward)
    roll  = atan(a_right cos(pitch) / g)             (right side down to accelerate right)
    both limited to ANGLE_MAX.

Units SI: PSC_POSXY_P [1/s], PSC_VELXY_P [1/s], _I [1/s^2], _D [-], _IMAX [m/s^2] (ArduPilot
cm/s^2), WPNAV_SPEED [m/s] (ArduPilot cm/s), ANGLE_MAX [rad] (ArduPilot cdeg).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

from firmware_emul.control.gains import CDEG, CM, ap, check_gains
from firmware_emul.control.pid import Pid, PidGains


@dataclass(frozen=True)
class PositionGains:
    """Horizontal position controller tuning (SI units; the ArduPilot name of each field is
    its upper-cased name)."""

    psc_posxy_p: float = ap(1.0, "PSC_POSXY_P")
    psc_velxy_p: float = ap(1.5, "PSC_VELXY_P")
    psc_velxy_i: float = ap(0.5, "PSC_VELXY_I")
    psc_velxy_d: float = ap(0.0, "PSC_VELXY_D")
    psc_velxy_imax: float = ap(10.0, "PSC_VELXY_IMAX", CM)
    psc_velxy_fltd: float = ap(5.0, "PSC_VELXY_FLTD")
    wpnav_speed: float = ap(5.0, "WPNAV_SPEED", CM)
    angle_max: float = ap(math.radians(30.0), "ANGLE_MAX", CDEG)
    gravity: float = 9.81

    def __post_init__(self) -> None:
        check_gains(self)
        if not 0.0 < self.angle_max < 0.5 * math.pi:
            raise ValueError(f"ANGLE_MAX must be in (0, 90) deg, got {self.angle_max!r} rad")


# A named tuple: built every position-loop tick (50 Hz), where a frozen dataclass costs
# about 1-2 us more.
class LeanTarget(NamedTuple):
    """The position loop's output: roll and pitch targets [rad] (FRD relative to NED), the
    velocity target (north, east) [m/s] and acceleration target (north, east) [m/s^2], and
    whether the acceleration was limited by ANGLE_MAX."""

    roll: float
    pitch: float
    velocity_target: tuple[float, float]
    accel_target: tuple[float, float]
    limited: bool


class PositionController:
    """Horizontal position / velocity loop; call at the position-loop rate (default 50 Hz).

    Args:
        gains: PositionGains.
    """

    def __init__(self, gains: PositionGains | None = None) -> None:
        self.gains = gains or PositionGains()
        g = self.gains
        pid = PidGains(p=g.psc_velxy_p, i=g.psc_velxy_i, d=g.psc_velxy_d,
                       imax=g.psc_velxy_imax, fltd=g.psc_velxy_fltd)
        self._pid_n = Pid(pid)
        self._pid_e = Pid(pid)
        self._limited = False

    def reset(self) -> None:
        """Clear integrators and filters."""
        self._pid_n.reset()
        self._pid_e.reset()
        self._limited = False

    def update(self, target: tuple[float, float], position: tuple[float, float],
               velocity: tuple[float, float], yaw: float, dt: float,
               velocity_ff: tuple[float, float] = (0.0, 0.0)) -> LeanTarget:
        """Position mode: lean angles that take ``position`` (north, east) [m] to ``target``;
        ``velocity`` (north, east) [m/s] is the estimate, ``velocity_ff`` a feed-forward."""
        for v in (*target, *position, *velocity_ff):
            if not math.isfinite(v):
                raise ValueError(f"position controller input must be finite: target={target!r},"
                                 f" position={position!r}, velocity_ff={velocity_ff!r}")
        g = self.gains
        vn = g.psc_posxy_p * (target[0] - position[0]) + velocity_ff[0]
        ve = g.psc_posxy_p * (target[1] - position[1]) + velocity_ff[1]
        speed = math.hypot(vn, ve)
        if speed > g.wpnav_speed > 0.0:
            vn, ve = vn * g.wpnav_speed / speed, ve * g.wpnav_speed / speed
        return self.update_velocity((vn, ve), velocity, yaw, dt)

    def update_velocity(self, velocity_target: tuple[float, float],
                        velocity: tuple[float, float], yaw: float, dt: float) -> LeanTarget:
        """Velocity mode: lean angles that hold ``velocity_target`` (north, east) [m/s]."""
        for v in (*velocity_target, *velocity, yaw):
            if not math.isfinite(v):
                raise ValueError(f"velocity controller input must be finite: "
                                 f"target={velocity_target!r}, velocity={velocity!r}, "
                                 f"yaw={yaw!r}")
        g = self.gains
        an = self._pid_n.update(velocity_target[0], velocity[0], dt, self._limited)
        ae = self._pid_e.update(velocity_target[1], velocity[1], dt, self._limited)
        a_max = g.gravity * math.tan(g.angle_max)
        a = math.hypot(an, ae)
        self._limited = a > a_max
        if self._limited:
            an, ae = an * a_max / a, ae * a_max / a
        cy, sy = math.cos(yaw), math.sin(yaw)
        a_fwd = an * cy + ae * sy
        a_right = -an * sy + ae * cy
        pitch = math.atan(-a_fwd / g.gravity)
        roll = math.atan(a_right * math.cos(pitch) / g.gravity)
        lim = g.angle_max
        pitch = max(-lim, min(lim, pitch))
        roll = max(-lim, min(lim, roll))
        return LeanTarget(roll, pitch, (velocity_target[0], velocity_target[1]), (an, ae),
                          self._limited)
