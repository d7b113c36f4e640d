"""Horizontal position and velocity (NED) from GPS and the earth-frame acceleration.

GPS latitude/longitude become north/east metres on the local tangent plane at the origin
(the first good fix, or ``set_origin``), with the WGS-84 radii of curvature at the origin:

    north = (lat - lat0) * R_M,   east = (lon - lon0) * R_N * cos(lat0)
    R_M = a (1 - e^2) / (1 - e^2 sin^2 lat0)^1.5,   R_N = a / sqrt(1 - e^2 sin^2 lat0)

(good to centimetres within a few kilometres of the origin).

Fusion: per axis (north, east) a two-state Kalman filter x = (position, velocity):
prediction at every acceleration sample, x <- F x + B a, P <- F P F' + Q with
F = [[1, dt], [0, 1]], B = (dt^2/2, dt), Q that of white acceleration noise of spectral
density sigma_a^2 (``accel_noise`` = sigma_a); correction at every GPS fix
with the position and the velocity measured separately (scalar updates), their variances from
the fix's own accuracies h_acc and s_acc (floored at ``gps_pos_noise`` / ``gps_vel_noise``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

from firmware_emul.control.gains import check_gains
from sitl.samples import GpsSample

WGS84_A = 6378137.0  # m
WGS84_E2 = 6.69437999014e-3


@dataclass(frozen=True)
class PositionFilterGains:
    """Position filter settings (SI units).

    Attributes:
        accel_noise: acceleration process noise sigma_a [m/s^2] (default 0.1: the earth-frame
            acceleration of the GPS-aided attitude estimate is good to a few cm/s^2; a larger
            value makes the velocity jump at every fix, and the position loop with it)
        gps_pos_noise: least GPS position standard deviation used [m] (default 0.5)
        gps_vel_noise: least GPS velocity standard deviation used [m/s] (default 0.1)
        gps_min_fix: least fix type that is used (3 = 3D) (default 3)
        gps_min_sats: least satellites that are used (ArduPilot's pre-arm: 6) (default 6)
        gps_timeout_s: no usable fix for this long makes the estimate invalid [s] (default 1)
        max_pos_std: the estimate is valid while its position std is below this [m] (5)
    """

    accel_noise: float = 0.1
    gps_pos_noise: float = 0.5
    gps_vel_noise: float = 0.1
    gps_min_fix: int = 3
    gps_min_sats: int = 6
    gps_timeout_s: float = 1.0
    max_pos_std: float = 5.0

    def __post_init__(self) -> None:
        check_gains(self)


# A named tuple: built every tick, where a frozen dataclass costs about 1-2 us more.
class PositionEstimate(NamedTuple):
    """Horizontal position (north, east) [m] relative to the origin, velocity (north, east)
    [m/s], their standard deviations [m, m/s], and whether the estimate is usable."""

    t_us: int
    north: float
    east: float
    v_north: float
    v_east: float
    pos_std: float
    vel_std: float
    valid: bool


def local_tangent_plane(lat_deg: float, lon_deg: float, lat0_deg: float,
                        lon0_deg: float) -> tuple[float, float]:
    """(north, east) [m] of (lat, lon) [deg] from the origin (lat0, lon0) [deg]."""
    for name, v in (("lat", lat_deg), ("lon", lon_deg), ("lat0", lat0_deg), ("lon0", lon0_deg)):
        if not math.isfinite(v):
            raise ValueError(f"{name} must be finite, got {v!r}")
    if abs(lat_deg) > 90.0 or abs(lat0_deg) > 90.0:
        raise ValueError(f"latitude must be in [-90, 90] deg, got {lat_deg!r}, {lat0_deg!r}")
    s = math.sin(math.radians(lat0_deg))
    w = 1.0 - WGS84_E2 * s * s
    r_m = WGS84_A * (1.0 - WGS84_E2) / (w * math.sqrt(w))
    r_n = WGS84_A / math.sqrt(w)
    d_lon = (lon_deg - lon0_deg + 180.0) % 360.0 - 180.0
    return (math.radians(lat_deg - lat0_deg) * r_m,
            math.radians(d_lon) * r_n * math.cos(math.radians(lat0_deg)))


class _Axis:
    """One axis' Kalman filter: state (p, v), covariance (ppp, ppv, pvv)."""

    __slots__ = ("p", "v", "ppp", "ppv", "pvv")

    def __init__(self, p: float, v: float, var_p: float, var_v: float) -> None:
        self.p, self.v = p, v
        self.ppp, self.ppv, self.pvv = var_p, 0.0, var_v

    def predict(self, a: float, dt: float, q: float) -> None:
        """x <- F x + B a, P <- F P F' + Q over ``dt`` [s] with the acceleration ``a``
        [m/s^2]; Q is that of continuous white acceleration of density ``q`` [m^2/s^3]."""
        dt2 = dt * dt
        v = self.v
        self.p += v * dt + 0.5 * a * dt2
        self.v = v + a * dt
        ppv, pvv = self.ppv, self.pvv
        self.ppp = self.ppp + 2.0 * dt * ppv + dt2 * pvv + q * dt2 * dt / 3.0
        self.ppv = ppv + dt * pvv + q * dt2 / 2.0
        self.pvv = pvv + q * dt

    def correct_position(self, z: float, r: float) -> None:
        s = self.ppp + r
        kp, kv = self.ppp / s, self.ppv / s
        innov = z - self.p
        self.p += kp * innov
        self.v += kv * innov
        ppp, ppv, pvv = self.ppp, self.ppv, self.pvv
        self.ppp, self.ppv, self.pvv = (1.0 - kp) * ppp, (1.0 - kp) * ppv, pvv - kv * ppv

    def correct_velocity(self, z: float, r: float) -> None:
        s = self.pvv + r
        kp, kv = self.ppv / s, self.pvv / s
        innov = z - self.v
        self.p += kp * innov
        self.v += kv * innov
        ppp, ppv, pvv = self.ppp, self.ppv, self.pvv
        self.ppp, self.ppv, self.pvv = ppp - kp * ppv, (1.0 - kv) * ppv, (1.0 - kv) * pvv


class PositionFilter:
    """GPS + accelerometer horizontal position. Feed ``update_gps`` and ``update_accel`` in
    time order.

    Args:
        gains: PositionFilterGains.
    """

    def __init__(self, gains: PositionFilterGains | None = None) -> None:
        self.gains = gains or PositionFilterGains()
        self.origin: tuple[float, float] | None = None
        self.reset()

    def reset(self) -> None:
        """Forget the state (the origin stays)."""
        self._north: _Axis | None = None
        self._east: _Axis | None = None
        self._t_us = 0
        self._t_accel_us: int | None = None
        self._t_fix_us: int | None = None

    def set_origin(self, lat_deg: float, lon_deg: float) -> None:
        """Set the origin of the local frame (home) [deg]; the state restarts."""
        local_tangent_plane(lat_deg, lon_deg, lat_deg, lon_deg)  # validates
        self.origin = (lat_deg, lon_deg)
        self.reset()

    def usable(self, fix: GpsSample) -> bool:
        """Whether a fix is good enough to use (fix type and satellites)."""
        return fix.fix_type >= self.gains.gps_min_fix and fix.num_sats >= self.gains.gps_min_sats

    def update_gps(self, fix: GpsSample) -> None:
        """A GPS fix; ignored unless ``usable``. The first usable fix sets the origin if none
        is set, and starts the filter at the fix."""
        if not self.usable(fix):
            return
        vals = (fix.lat_deg, fix.lon_deg, *fix.vel_ned[:2], fix.h_acc_m, fix.s_acc_mps)
        if not all(math.isfinite(v) for v in vals):
            raise ValueError(f"GPS fix must be finite: {fix!r}")
        if self.origin is None:
            self.origin = (fix.lat_deg, fix.lon_deg)
        north, east = local_tangent_plane(fix.lat_deg, fix.lon_deg, *self.origin)
        g = self.gains
        r_pos = max(fix.h_acc_m, g.gps_pos_noise) ** 2
        r_vel = max(fix.s_acc_mps, g.gps_vel_noise) ** 2
        vn, ve = fix.vel_ned[0], fix.vel_ned[1]
        if self._north is None or self._east is None:
            self._north = _Axis(north, vn, r_pos, r_vel)
            self._east = _Axis(east, ve, r_pos, r_vel)
        else:
            self._north.correct_position(north, r_pos)
            self._north.correct_velocity(vn, r_vel)
            self._east.correct_position(east, r_pos)
            self._east.correct_velocity(ve, r_vel)
        self._t_fix_us = fix.t_us
        self._t_us = max(self._t_us, fix.t_us)

    def update_accel(self, t_us: int, accel_north: float, accel_east: float) -> None:
        """Horizontal acceleration [m/s^2, NED] at ``t_us`` (the attitude estimate's
        accel_ned[0:2])."""
        if not (math.isfinite(accel_north) and math.isfinite(accel_east)):
            raise ValueError(f"acceleration must be finite, got {accel_north!r}, "
                             f"{accel_east!r}")
        prev = self._t_accel_us
        self._t_accel_us = t_us
        self._t_us = max(self._t_us, t_us)
        n, e = self._north, self._east
        if prev is None or n is None or e is None:
            return
        dt = (t_us - prev) * 1e-6
        if dt <= 0.0:
            raise ValueError(f"acceleration sample time must increase: {t_us} after {prev}")
        q = self.gains.accel_noise ** 2
        n.predict(accel_north, dt, q)
        e.predict(accel_east, dt, q)

    def estimate(self) -> PositionEstimate:
        """The current estimate (zeros and invalid before the first usable fix)."""
        n, e = self._north, self._east
        if n is None or e is None or self._t_fix_us is None:
            return PositionEstimate(self._t_us, 0.0, 0.0, 0.0, 0.0, math.inf, math.inf, False)
        pos_std = math.sqrt(max(n.ppp, e.ppp))
        vel_std = math.sqrt(max(n.pvv, e.pvv))
        valid = (self._t_us - self._t_fix_us <= self.gains.gps_timeout_s * 1e6
                 and pos_std <= self.gains.max_pos_std)
        return PositionEstimate(self._t_us, n.p, e.p, n.v, e.v, pos_std, vel_std, valid)
