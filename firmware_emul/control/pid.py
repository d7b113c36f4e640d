"""A PID controller in pure scalar floats (it runs in the 500 Hz attitude loop).

    e   = target - measurement            (optionally low-passed, FLTE)
    P   = p e
    I  += i e dt, clamped to [-imax, imax]; frozen while the output stage is limited and the
          error would grow the integrator (anti-windup, as ArduPilot's AC_PID)
    D   = d * LPF_FLTD( de/dt )           derivative on error, or
    D   = d * LPF_FLTD( -dy/dt )          derivative on measurement (the default: a target
                                          step then gives no derivative kick)
    out = clamp(P + I + D + ff, -out_max, out_max)

The low-pass filters are first order, y += a (x - y) with a = dt / (dt + 1 / (2 pi f_c));
a cutoff of 0 switches a filter off. The first update after a reset has no derivative (there is
no previous sample). Units: the output's unit per the error's unit (p), per error unit-second
(i), per error unit per second (d); the caller documents them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from firmware_emul.control.gains import check_gains
from sitl.frames import wrap_pi

TWO_PI = 2.0 * math.pi


@dataclass(frozen=True)
class PidGains:
    """Gains of one PID (ArduPilot AC_PID: ..._P, _I, _D, _IMAX, _FLTE, _FLTD).

    Attributes:
        p: proportional gain (default 0)
        i: integral gain [1/s times p's unit] (default 0)
        d: derivative gain [s times p's unit] (default 0)
        imax: integrator limit, in output units (default +inf: no limit)
        flte: error low-pass cutoff [Hz], 0 = off (default 0)
        fltd: derivative low-pass cutoff [Hz], 0 = off (default 0)
        out_max: output limit, in output units (default +inf: no limit)
        d_on_measurement: True: D acts on -d(measurement)/dt (default); False: on de/dt
    """

    p: float = 0.0
    i: float = 0.0
    d: float = 0.0
    imax: float = math.inf
    flte: float = 0.0
    fltd: float = 0.0
    out_max: float = math.inf
    d_on_measurement: bool = True

    def __post_init__(self) -> None:
        check_gains(self)


def lowpass_alpha(cutoff_hz: float, dt: float) -> float:
    """Smoothing factor of a first-order low-pass at ``cutoff_hz`` sampled every ``dt`` [s];
    1.0 (no filtering) for a cutoff of 0."""
    if cutoff_hz <= 0.0:
        return 1.0
    return dt / (dt + 1.0 / (TWO_PI * cutoff_hz))


def check_dt(dt: float) -> None:
    """ValueError unless dt is a finite time step > 0 [s]."""
    if not (math.isfinite(dt) and dt > 0.0):
        raise ValueError(f"time step dt must be finite and > 0 s, got {dt!r}")


class Pid:
    """One PID loop with its state (integrator, filters, previous sample).

    Args:
        gains: the PidGains.
        angle_wrap: treat error and measurement as angles [rad]: the error and the
            measurement's change are wrapped to (-pi, pi] (for yaw).
    """

    def __init__(self, gains: PidGains, angle_wrap: bool = False) -> None:
        self.gains = gains
        self.angle_wrap = angle_wrap
        self.reset()

    def reset(self, integrator: float = 0.0) -> None:
        """Forget the history; start the integrator at ``integrator`` (clamped to imax)."""
        imax = self.gains.imax
        self.integrator = max(-imax, min(imax, integrator))
        self.p_term = 0.0
        self.d_term = 0.0
        self.output = 0.0
        self._error = 0.0
        self._prev_error = 0.0
        self._prev_measurement = 0.0
        self._derivative = 0.0
        self._started = False
        self._dt = -1.0  # the dt the cached filter factors are for
        self._alpha_e = self._alpha_d = 1.0

    def update(
        self,
        target: float,
        measurement: float,
        dt: float,
        limit: bool = False,
        feed_forward: float = 0.0,
    ) -> float:
        """Advance by dt [s] and return the output.

        ``limit`` says the actuator downstream saturated in this loop's axis (the mixer's
        flag): the integrator may then only shrink. ``feed_forward`` is added to the output
        before the output limit.
        """
        if not math.isfinite(target + measurement):  # a NaN or inf in either
            raise ValueError(f"PID input must be finite: target={target!r}, "
                             f"measurement={measurement!r}")
        g = self.gains
        if dt != self._dt:  # the loop rate is fixed: the filter factors are computed once
            check_dt(dt)
            self._alpha_e, self._alpha_d = lowpass_alpha(g.flte, dt), lowpass_alpha(g.fltd, dt)
            self._dt = dt
        raw_error = target - measurement
        if self.angle_wrap:
            raw_error = wrap_pi(raw_error)
        if not self._started:
            self._error = raw_error
            self._prev_error = raw_error
            self._prev_measurement = measurement
            self._derivative = 0.0
            self._started = True
        else:
            self._error += self._alpha_e * (raw_error - self._error)
            if g.d_on_measurement:
                change = measurement - self._prev_measurement
                if self.angle_wrap:
                    change = wrap_pi(change)
                rate = -change / dt
            else:
                rate = (self._error - self._prev_error) / dt
            self._derivative += self._alpha_d * (rate - self._derivative)
        error = self._error
        self._prev_error = error
        self._prev_measurement = measurement

        integrator = self.integrator
        if g.i > 0.0:
            step = g.i * error * dt
            if not limit or integrator * step < 0.0:
                imax = g.imax
                integrator += step
                integrator = min(imax, integrator)
                integrator = max(-imax, integrator)
                self.integrator = integrator
        p_term = self.p_term = g.p * error
        d_term = self.d_term = g.d * self._derivative
        out = p_term + integrator + d_term + feed_forward
        out_max = g.out_max
        out = min(out_max, out)
        out = max(-out_max, out)
        self.output = out
        return out
