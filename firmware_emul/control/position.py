"""Horizontal position control: position [m, NED] -> velocity target -> acceleration target ->
lean angles (roll, pitch [rad], MAVLink's), as ArduPilot's AC_PosControl xy:

    v_t  = PSC_POSXY_P (p_t - p), magnitude limited to WPNAV_SPEED, + v_ff     (position mode)
    a_t  = PID_VELXY(v_t - v) per axis (PSC_VELXY_P/I/D/IMAX/FLTD) + a_ff, magnitude limited
           to g tan(ANGLE_MAX)
    a_fwd   =  a_N cos(yaw) + a_E sin(yaw)          (rotated into the heading frame)
    a_right = -a_N sin(yaw) + a_E cos(yaw)
    pitch = atan(-a_fwd / g)                         (nose down to accelerate forward)
    roll  = atan(a_right cos(pitch) / g)             (right side down to accelerate right)
    both limited to ANGLE_MAX.

The target p_t of a leg is not the destination itself but a kinematic point (``ShapedTarget``)
that moves to it with limited speed, acceleration and jerk, as AC_PosControl's shaped
position target (AC_WPNav's S-curve, here a jerk-limited sqrt-controller approach); its
velocity and acceleration are v_ff and a_ff, so the PID only corrects what the model misses.

Units SI: PSC_POSXY_P [1/s], PSC_VELXY_P [1/s], _I [1/s^2], _D [-], _IMAX [m/s^2] (ArduPilot
cm/s^2), WPNAV_SPEED [m/s] (ArduPilot cm/s), WPNAV_ACCEL [m/s^2] (ArduPilot cm/s^2),
PSC_JERK_XY [m/s^3], ANGLE_MAX [rad] (ArduPilot cdeg).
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
    wpnav_accel: float = ap(2.5, "WPNAV_ACCEL", CM)
    psc_jerk_xy: float = ap(5.0, "PSC_JERK_XY")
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
               velocity_ff: tuple[float, float] = (0.0, 0.0),
               accel_ff: tuple[float, float] = (0.0, 0.0)) -> LeanTarget:
        """Position mode: lean angles that take ``position`` (north, east) [m] to ``target``;
        ``velocity`` (north, east) [m/s] is the estimate, ``velocity_ff`` [m/s] and
        ``accel_ff`` [m/s^2] the target's own motion (fed forward)."""
        for v in (*target, *position, *velocity_ff):
            if not math.isfinite(v):
                raise ValueError(f"position controller input must be finite: target={target!r},"
                                 f" position={position!r}, velocity_ff={velocity_ff!r}")
        g = self.gains
        vn = g.psc_posxy_p * (target[0] - position[0])
        ve = g.psc_posxy_p * (target[1] - position[1])
        speed = math.hypot(vn, ve)
        if speed > g.wpnav_speed > 0.0:
            vn, ve = vn * g.wpnav_speed / speed, ve * g.wpnav_speed / speed
        return self.update_velocity((vn + velocity_ff[0], ve + velocity_ff[1]), velocity, yaw,
                                    dt, accel_ff)

    def update_velocity(self, velocity_target: tuple[float, float],
                        velocity: tuple[float, float], yaw: float, dt: float,
                        accel_ff: tuple[float, float] = (0.0, 0.0)) -> LeanTarget:
        """Velocity mode: lean angles that hold ``velocity_target`` (north, east) [m/s], with
        ``accel_ff`` [m/s^2] the target's acceleration."""
        for v in (*velocity_target, *velocity, yaw, *accel_ff):
            if not math.isfinite(v):
                raise ValueError(f"velocity controller input must be finite: "
                                 f"target={velocity_target!r}, velocity={velocity!r}, "
                                 f"yaw={yaw!r}, accel_ff={accel_ff!r}")
        g = self.gains
        an = self._pid_n.update(velocity_target[0], velocity[0], dt, self._limited) + accel_ff[0]
        ae = self._pid_e.update(velocity_target[1], velocity[1], dt, self._limited) + accel_ff[1]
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


def sqrt_controller(error: float, p: float, accel: float) -> float:
    """The speed [m/s] at which to close ``error`` [m >= 0] so that decelerating at ``accel``
    [m/s^2] stops on it: ``p`` error (P gain ``p`` [1/s]) near it, sqrt(2 accel error) far from
    it, joined where both have the slope p (ArduPilot's AC_PosControl sqrt_controller)."""
    if accel <= 0.0 or p <= 0.0:
        return p * error
    linear = accel / (p * p)
    if error <= linear:
        return p * error
    return math.sqrt(2.0 * accel * (error - 0.5 * linear))


def stopping_distance(speed: float, gains: PositionGains) -> float:
    """How far [m] a ShapedTarget moving at ``speed`` [m/s] goes before it stops: the braking
    distance at WPNAV_ACCEL plus the jerk limit's lag (WPNAV_ACCEL / PSC_JERK_XY) at speed
    (AC_PosControl's stopping point)."""
    accel = gains.wpnav_accel
    if accel <= 0.0:
        return 0.0
    lag = accel / gains.psc_jerk_xy if gains.psc_jerk_xy > 0.0 else 0.0
    return speed * speed / (2.0 * accel) + speed * lag


class ShapedTarget:
    """The kinematic point the position loop follows to a destination (north, east) [m]: its
    speed toward the destination is the sqrt controller's (WPNAV_ACCEL, PSC_POSXY_P), at most
    WPNAV_SPEED; its acceleration moves toward what that speed asks at most PSC_JERK_XY per
    second and is at most WPNAV_ACCEL; so it starts, cruises and stops along a jerk-limited
    trapezoid, as AC_PosControl's shaped target. Position [m], velocity [m/s], acceleration
    [m/s^2] NED north/east."""

    def __init__(self) -> None:
        self.position = (0.0, 0.0)
        self.velocity = (0.0, 0.0)
        self.accel = (0.0, 0.0)

    def reset(self, position: tuple[float, float], velocity: tuple[float, float]) -> None:
        """Start from the vehicle's ``position`` [m] and ``velocity`` [m/s], not accelerating."""
        self.position = position
        self.velocity = velocity
        self.accel = (0.0, 0.0)

    def step(self, destination: tuple[float, float], gains: PositionGains, dt: float) -> None:
        """Move toward ``destination`` [m] by one tick ``dt`` [s]."""
        accel_max = gains.wpnav_accel
        en = destination[0] - self.position[0]
        ee = destination[1] - self.position[1]
        distance = math.hypot(en, ee)
        # The acceleration follows the velocity error with the time constant tau (the jerk
        # limit's lag a/j, at least one tick); the speed the stop asks closes the distance with
        # at most 1/(4 tau) per second near the point, so the pair is critically damped and
        # the point is not passed (tau s^2 + s + k = 0 has real roots).
        tau = max(accel_max / gains.psc_jerk_xy if gains.psc_jerk_xy > 0.0 else 0.0, dt)
        k = min(gains.psc_posxy_p, 0.25 / tau)
        speed = min(gains.wpnav_speed, sqrt_controller(distance, k, accel_max))
        if distance > 0.0:
            vn_want, ve_want = speed * en / distance, speed * ee / distance
        else:
            vn_want = ve_want = 0.0
        # The acceleration that closes the velocity error within tau, limited to WPNAV_ACCEL,
        # reached at most PSC_JERK_XY per second.
        an_want = (vn_want - self.velocity[0]) / tau
        ae_want = (ve_want - self.velocity[1]) / tau
        a = math.hypot(an_want, ae_want)
        if a > accel_max:
            an_want, ae_want = an_want * accel_max / a, ae_want * accel_max / a
        dan, dae = an_want - self.accel[0], ae_want - self.accel[1]
        step = math.hypot(dan, dae)
        jerk_step = gains.psc_jerk_xy * dt
        if gains.psc_jerk_xy > 0.0 and step > jerk_step:
            dan, dae = dan * jerk_step / step, dae * jerk_step / step
        an, ae = self.accel[0] + dan, self.accel[1] + dae
        vn, ve = self.velocity[0] + an * dt, self.velocity[1] + ae * dt
        pn = self.position[0] + (self.velocity[0] + vn) * 0.5 * dt
        pe = self.position[1] + (self.velocity[1] + ve) * 0.5 * dt
        if distance < 1e-3 and math.hypot(vn, ve) < 1e-2:
            pn, pe, vn, ve, an, ae = destination[0], destination[1], 0.0, 0.0, 0.0, 0.0
        self.position = (pn, pe)
        self.velocity = (vn, ve)
        self.accel = (an, ae)
