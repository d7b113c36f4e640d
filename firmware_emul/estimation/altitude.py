"""Altitude estimation: barometric altitude fused with the earth-frame vertical acceleration.

Barometric altitude relative to the reference pressure p_ref (taken at initialisation and
again at arming with ``rezero``), ISA troposphere with the standard lapse rate:

    h_baro = (T_ref / L) * (1 - (p / p_ref) ** (R L / (g M)))      [m, up]
           = 44330.8 * (1 - (p / p_ref) ** 0.190263)               for T_ref = 288.15 K

Fusion: a third-order complementary filter (as ArduPilot's former AP_InertialNav), run at
every acceleration sample with the latest baro altitude held:

    e      = h_baro - h
    h     += (v + k1 e) dt          k1 = 3 / tc
    v     += (a_up - b + k2 e) dt   k2 = 3 / tc^2
    b     -= k3 e dt                k3 = 1 / tc^3   (accelerometer bias along up)

All three poles sit at -1/tc: the baro sets the altitude at low frequency, the accelerometer
the climb rate and the fast altitude changes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

from firmware_emul.control.gains import ap, check_gains
from sitl.samples import BaroSample

ISA_LAPSE = 0.0065  # K/m
ISA_EXPONENT = 8.31446 * ISA_LAPSE / (9.80665 * 0.0289644)  # R L / (g M) = 0.190263


@dataclass(frozen=True)
class AltitudeFilterGains:
    """Altitude filter settings.

    Attributes:
        inav_tc_z: filter time constant tc [s] (ArduPilot INAV_TC_Z) (default 2.0)
        ground_temp_k: reference temperature T_ref of the ISA formula [K] (default 288.15)
        baro_timeout_s: no baro for this long makes the estimate invalid [s] (default 0.5)
        accel_bias_max: accelerometer-bias estimate limit [m/s^2] (default 1.0)
    """

    inav_tc_z: float = ap(2.0, "INAV_TC_Z")
    ground_temp_k: float = 288.15
    baro_timeout_s: float = 0.5
    accel_bias_max: float = 1.0

    def __post_init__(self) -> None:
        check_gains(self)
        if self.inav_tc_z <= 0.0 or self.ground_temp_k <= 0.0:
            raise ValueError(f"INAV_TC_Z and ground_temp_k must be > 0, got "
                             f"{self.inav_tc_z!r}, {self.ground_temp_k!r}")


# A named tuple: built every tick, where a frozen dataclass costs about 1-2 us more.
class AltitudeEstimate(NamedTuple):
    """Altitude above the reference (up) [m], climb rate (up) [m/s], the accelerometer-bias
    estimate (up) [m/s^2], the latest raw baro altitude [m], and whether the estimate is
    valid (a recent baro sample)."""

    t_us: int
    altitude: float
    climb_rate: float
    accel_bias: float
    baro_altitude: float
    valid: bool


def baro_altitude(pressure_pa: float, reference_pa: float, ground_temp_k: float = 288.15) -> float:
    """ISA altitude of ``pressure_pa`` above the level where the pressure is ``reference_pa``
    [m]."""
    if not (math.isfinite(pressure_pa) and pressure_pa > 0.0):
        raise ValueError(f"pressure must be finite and > 0 Pa, got {pressure_pa!r}")
    if not (math.isfinite(reference_pa) and reference_pa > 0.0):
        raise ValueError(f"reference pressure must be finite and > 0 Pa, got {reference_pa!r}")
    return ground_temp_k / ISA_LAPSE * (1.0 - (pressure_pa / reference_pa) ** ISA_EXPONENT)


class AltitudeFilter:
    """Baro + accelerometer altitude. Feed ``update_baro`` and ``update_accel`` in time order.

    Args:
        gains: AltitudeFilterGains.
    """

    def __init__(self, gains: AltitudeFilterGains | None = None) -> None:
        self.gains = gains or AltitudeFilterGains()
        self.reset()

    def reset(self) -> None:
        """Forget everything; the next baro sample becomes the reference."""
        self.reference_pa: float | None = None
        self._pressure = 0.0
        self._h = self._v = self._bias = 0.0
        self._h_baro = 0.0
        self._t_us = 0
        self._t_baro_us: int | None = None
        self._t_accel_us: int | None = None

    def rezero(self) -> None:
        """Make the filtered altitude the new zero (at arming): the reference becomes the
        pressure at the current altitude estimate (not one noisy sample), the climb rate and
        accelerometer bias are kept."""
        if self.reference_pa is None:
            raise ValueError("cannot rezero the altitude before the first baro sample")
        t0 = self.gains.ground_temp_k
        ratio = 1.0 - self._h * ISA_LAPSE / t0
        self.reference_pa *= ratio ** (1.0 / ISA_EXPONENT)
        self._h_baro = baro_altitude(self._pressure, self.reference_pa, t0)
        self._h = 0.0

    def update_baro(self, sample: BaroSample) -> None:
        """A barometer sample [Pa]."""
        p = sample.pressure_pa
        if not (math.isfinite(p) and p > 0.0):
            raise ValueError(f"baro pressure must be finite and > 0 Pa, got {p!r}")
        if self.reference_pa is None:
            self.reference_pa = p
            self._h = self._v = self._bias = 0.0
        self._pressure = p
        self._h_baro = baro_altitude(p, self.reference_pa, self.gains.ground_temp_k)
        self._t_baro_us = sample.t_us
        self._t_us = max(self._t_us, sample.t_us)

    def update_accel(self, t_us: int, accel_up: float) -> None:
        """Vertical acceleration [m/s^2, up, earth frame] at ``t_us``: -accel_ned[2] of the
        attitude estimate. Before the first baro sample this only notes the time."""
        if not math.isfinite(accel_up):
            raise ValueError(f"vertical acceleration must be finite, got {accel_up!r}")
        prev = self._t_accel_us
        self._t_accel_us = t_us
        self._t_us = max(self._t_us, t_us)
        if prev is None or self.reference_pa is None:
            return
        dt = (t_us - prev) * 1e-6
        if dt <= 0.0:
            raise ValueError(f"acceleration sample time must increase: {t_us} after {prev}")
        g = self.gains
        tc = g.inav_tc_z
        k1, k2, k3 = 3.0 / tc, 3.0 / (tc * tc), 1.0 / (tc * tc * tc)
        h, v, bias = self._h, self._v, self._bias
        e = self._h_baro - h
        self._h = h + (v + k1 * e) * dt
        self._v = v + (accel_up - bias + k2 * e) * dt
        bmax = g.accel_bias_max
        bias = bias - k3 * e * dt
        bias = min(bmax, bias)
        self._bias = max(-bmax, bias)

    def estimate(self) -> AltitudeEstimate:
        """The current estimate."""
        valid = (self._t_baro_us is not None
                 and self._t_us - self._t_baro_us <= self.gains.baro_timeout_s * 1e6)
        return AltitudeEstimate(self._t_us, self._h, self._v, self._bias, self._h_baro, valid)
