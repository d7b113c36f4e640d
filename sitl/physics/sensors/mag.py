"""Magnetometer physics imitating a Honeywell HMC5883L 3-axis compass.

The Earth's field at home is a constant vector (no spatial variation over a flight of a few
km): from declination D, inclination I and total intensity F,
    B_NED = F (cos I cos D, cos I sin D, sin I).
It is turned into the paper's earth frame EF = NWU, rotated into the body BF = FLU with the
paper's R_B^S(phi, theta, psi) (eqs 4-5), and delivered in FRD:
    measured_FRD = flu_to_frd(R_B^S nwu(B_NED)) + hard_iron + bias(t) + white noise.
hard_iron is the vehicle's own fixed field (what a compass calibration's offsets remove);
bias(t) is a small turn-on offset plus a random walk.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from sitl.frames import Vec3, flu_to_frd, mat_vec, ned_to_nwu, r_b_s
from sitl.physics.sensors.noise import (
    DriftingBias,
    GaussianStream,
    SampleClock,
    check_finite_nonnegative,
    check_rate,
)
from sitl.samples import MagSample


@dataclass(frozen=True)
class MagParams:
    """Magnetometer error model; defaults imitate the HMC5883L datasheet and the Earth's field
    at Poznan.

    Attributes:
        rate_hz: sample rate [Hz]; 100 (the project's compass rate; the HMC5883L itself
            reaches 75 Hz continuous, 160 Hz in single-measurement mode).
        declination_deg: magnetic declination at home [deg, east positive]; +6.5.
        inclination_deg: magnetic inclination (dip) at home [deg, down positive]; +67.5.
        intensity_gauss: total field intensity at home [gauss]; 0.50.
            (The three field values are approximate WMM2025 values for Poznan, 52.4 N
            16.95 E, in 2026: NOAA's WMM calculator gives about +6.5 deg, +67.5 deg and
            50 000 nT; round figures, not a model evaluation.)
        hard_iron_gauss: the vehicle's fixed field at the sensor [gauss, FRD];
            (0.015, -0.010, 0.020), a small, typical uncalibrated offset.
        noise_density: white noise [gauss/sqrt(Hz)]; 0.0002, i.e. 2 mG RMS at 100 Hz
            (datasheet noise floor 2 milli-gauss at gain 1.3 Ga).
        bias_sigma_gauss: turn-on offset, 1 sigma per axis [gauss]; 0.002.
        drift_density: offset random walk [gauss/sqrt(s)]; 1e-5.
    """

    rate_hz: float = 100.0
    declination_deg: float = 6.5
    inclination_deg: float = 67.5
    intensity_gauss: float = 0.50
    hard_iron_gauss: Vec3 = (0.015, -0.010, 0.020)
    noise_density: float = 0.0002
    bias_sigma_gauss: float = 0.002
    drift_density: float = 1e-5

    def __post_init__(self) -> None:
        check_finite_nonnegative(
            "MagParams",
            intensity_gauss=self.intensity_gauss,
            noise_density=self.noise_density,
            bias_sigma_gauss=self.bias_sigma_gauss,
            drift_density=self.drift_density,
        )
        check_rate("MagParams", self.rate_hz, 1.0, 1000.0)
        if not (math.isfinite(self.declination_deg) and -180.0 <= self.declination_deg <= 180.0):
            raise ValueError(
                f"MagParams.declination_deg must be in [-180, 180], got {self.declination_deg!r}"
            )
        if not (math.isfinite(self.inclination_deg) and -90.0 <= self.inclination_deg <= 90.0):
            raise ValueError(
                f"MagParams.inclination_deg must be in [-90, 90], got {self.inclination_deg!r}"
            )
        if len(self.hard_iron_gauss) != 3 or not all(
            math.isfinite(v) for v in self.hard_iron_gauss
        ):
            raise ValueError(
                f"MagParams.hard_iron_gauss must be 3 finite numbers, got {self.hard_iron_gauss!r}"
            )

    @property
    def earth_field_ned(self) -> Vec3:
        """The Earth's field at home [gauss, NED]."""
        d = math.radians(self.declination_deg)
        i = math.radians(self.inclination_deg)
        f = self.intensity_gauss
        return (f * math.cos(i) * math.cos(d), f * math.cos(i) * math.sin(d), f * math.sin(i))


class MagModel:
    """3-axis magnetometer; ``sample()`` at ``rate_hz``."""

    __slots__ = ("params", "_noise", "_clock", "_field_nwu", "_bias", "_noise_std")

    def __init__(self, params: MagParams, noise: GaussianStream) -> None:
        self.params = params
        self._noise = noise
        self._clock = SampleClock("MagModel")
        self._field_nwu = ned_to_nwu(params.earth_field_ned)
        self._bias = tuple(
            DriftingBias(params.bias_sigma_gauss, params.drift_density, noise) for _ in range(3)
        )
        self._noise_std = params.noise_density * math.sqrt(params.rate_hz)

    @property
    def rate_hz(self) -> float:
        """Sample rate [Hz]."""
        return self.params.rate_hz

    @property
    def period_us(self) -> int:
        """Sample period [us], rounded to the microsecond."""
        return round(1e6 / self.params.rate_hz)

    def sample(self, t_us: int, euler: Vec3) -> MagSample:
        """One reading at ``t_us`` [us] for the attitude ``euler`` = (phi, theta, psi) [rad] in
        the paper's frames (BF = FLU relative to EF = NWU, 3-2-1). Returns gauss in FRD."""
        phi, theta, psi = euler
        if not (math.isfinite(phi) and math.isfinite(theta) and math.isfinite(psi)):
            raise ValueError(f"MagModel.sample: euler angles must be finite, got {euler!r}")
        dt_s = self._clock.step_s(t_us)
        body_frd = flu_to_frd(mat_vec(r_b_s(phi, theta, psi), self._field_nwu))  # eqs (4)-(5)
        hard_iron = self.params.hard_iron_gauss
        std = self._noise_std
        nxt = self._noise.next
        bx, by, bz = self._bias
        # Axis by axis, the bias's drift draw before the axis's noise draw (the stream order).
        field = (
            body_frd[0] + hard_iron[0] + bx.advance(dt_s) + (std * nxt() if std > 0.0 else 0.0),
            body_frd[1] + hard_iron[1] + by.advance(dt_s) + (std * nxt() if std > 0.0 else 0.0),
            body_frd[2] + hard_iron[2] + bz.advance(dt_s) + (std * nxt() if std > 0.0 else 0.0),
        )
        return MagSample(t_us, field)
