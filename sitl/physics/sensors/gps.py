"""GNSS receiver physics imitating a u-blox M8/M9 (NEO-M8N / NEO-M9N) in a 3D fix.

Input: the true position (offset from home) and velocity in the paper's earth frame
EF = NWU. Output: a GpsSample with WGS-84 latitude/longitude, altitude MSL and NED velocity.

A receiver's output is the product of its own navigation filter, so its errors are given
per fix, not as a noise density:
  position error (north, east, down) = first-order Gauss-Markov processes,
      e_k+1 = a e_k + sigma sqrt(1 - a^2) n_k,   a = exp(-dt / tau),
  started from their stationary distribution N(0, sigma^2) (the turn-on error) and wandering
  with correlation time tau (the drift, bounded as a real receiver's is);
  velocity error = white noise of std sigma_vel per NED axis (Doppler velocity is unbiased).
The reported accuracies are the 1-sigma per-axis figures the errors are drawn with:
h_acc = sigma_h, v_acc = sigma_v, s_acc = sigma_vel (as ArduPilot's EKF uses them, per axis).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from sitl.frames import Vec3, ned_to_nwu, nwu_to_ned
from sitl.geodesy import DEFAULT_HOME, Home, nwu_to_geodetic
from sitl.physics.sensors.noise import (
    GaussianStream,
    SampleClock,
    check_finite_nonnegative,
    check_rate,
)
from sitl.samples import GpsSample

FIX_3D = 3
"""GpsSample.fix_type of a 3D fix."""


@dataclass(frozen=True)
class GpsParams:
    """GNSS error model; defaults imitate a u-blox M8/M9 with good sky view (datasheet:
    CEP 2.0-2.5 m autonomous, velocity accuracy 0.05 m/s, navigation rate up to 10-25 Hz).

    Attributes:
        rate_hz: navigation rate [Hz], 1 to 10; 5 (ArduPilot's u-blox default).
        horizontal_sigma_m: 1 sigma of the north and of the east position error [m]; 0.5
            (steady-state quality of a modern receiver over minutes; CEP covers hours).
        vertical_sigma_m: 1 sigma of the down position error [m]; 1.0.
        position_tau_s: correlation time of the position errors [s]; 60. 0 makes them white.
        velocity_sigma_mps: 1 sigma of each NED velocity component [m/s]; 0.05.
        num_sats: satellites used, reported constant [-]; 12.
    """

    rate_hz: float = 5.0
    horizontal_sigma_m: float = 0.5
    vertical_sigma_m: float = 1.0
    position_tau_s: float = 60.0
    velocity_sigma_mps: float = 0.05
    num_sats: int = 12

    def __post_init__(self) -> None:
        check_finite_nonnegative(
            "GpsParams",
            horizontal_sigma_m=self.horizontal_sigma_m,
            vertical_sigma_m=self.vertical_sigma_m,
            position_tau_s=self.position_tau_s,
            velocity_sigma_mps=self.velocity_sigma_mps,
        )
        check_rate("GpsParams", self.rate_hz, 1.0, 10.0)
        if isinstance(self.num_sats, bool) or not isinstance(self.num_sats, int) or not (
            4 <= self.num_sats <= 64
        ):
            raise ValueError(
                f"GpsParams.num_sats must be an int in [4, 64] for a 3D fix, got "
                f"{self.num_sats!r}"
            )


class GpsModel:
    """GNSS receiver; ``sample()`` at ``rate_hz``."""

    __slots__ = ("params", "home", "_noise", "_clock", "_error_ned")

    def __init__(
        self, params: GpsParams, noise: GaussianStream, home: Home = DEFAULT_HOME
    ) -> None:
        self.params = params
        self.home = home
        self._noise = noise
        self._clock = SampleClock("GpsModel")
        sigmas = (params.horizontal_sigma_m, params.horizontal_sigma_m, params.vertical_sigma_m)
        self._error_ned = [s * noise.next() if s > 0.0 else 0.0 for s in sigmas]

    @property
    def rate_hz(self) -> float:
        """Navigation rate [Hz]."""
        return self.params.rate_hz

    @property
    def period_us(self) -> int:
        """Fix period [us], rounded to the microsecond."""
        return round(1e6 / self.params.rate_hz)

    @property
    def position_error_ned(self) -> Vec3:
        """The current position error [m, NED] (truth, for tests and logs)."""
        e = self._error_ned
        return (e[0], e[1], e[2])

    def _advance_errors(self, dt_s: float) -> None:
        params = self.params
        tau = params.position_tau_s
        if dt_s <= 0.0:
            return
        a = math.exp(-dt_s / tau) if tau > 0.0 else 0.0
        kick = math.sqrt(1.0 - a * a)
        sigmas = (params.horizontal_sigma_m, params.horizontal_sigma_m, params.vertical_sigma_m)
        errors = self._error_ned
        for axis, sigma in enumerate(sigmas):
            if sigma > 0.0:
                errors[axis] = a * errors[axis] + sigma * kick * self._noise.next()

    def sample(self, t_us: int, p_ef_nwu: Vec3, v_ef_nwu: Vec3) -> GpsSample:
        """One fix at ``t_us`` [us].

        Args:
            t_us: fix time [us]; never earlier than the previous fix.
            p_ef_nwu: true position, offset from home [m] in EF = NWU.
            v_ef_nwu: true velocity [m/s] in EF = NWU.

        Returns:
            GpsSample: lat/lon [deg WGS-84], alt [m MSL], velocity [m/s NED], a 3D fix.
        """
        values = (*p_ef_nwu, *v_ef_nwu)
        if not all(math.isfinite(v) for v in values):
            raise ValueError(
                f"GpsModel.sample: inputs must be finite, got p_ef_nwu={p_ef_nwu!r}, "
                f"v_ef_nwu={v_ef_nwu!r}"
            )
        self._advance_errors(self._clock.step_s(t_us))
        ex, ey, ez = ned_to_nwu(self.position_error_ned)
        lat, lon, alt = nwu_to_geodetic(
            self.home, (p_ef_nwu[0] + ex, p_ef_nwu[1] + ey, p_ef_nwu[2] + ez)
        )
        vn, ve, vd = nwu_to_ned(v_ef_nwu)
        params = self.params
        sv = params.velocity_sigma_mps
        if sv > 0.0:
            nxt = self._noise.next
            vn, ve, vd = vn + sv * nxt(), ve + sv * nxt(), vd + sv * nxt()
        return GpsSample(
            t_us=t_us,
            lat_deg=lat,
            lon_deg=lon,
            alt_msl_m=alt,
            vel_ned=(vn, ve, vd),
            fix_type=FIX_3D,
            num_sats=params.num_sats,
            h_acc_m=params.horizontal_sigma_m,
            v_acc_m=params.vertical_sigma_m,
            s_acc_mps=sv,
        )
