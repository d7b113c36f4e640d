"""IMU physics: a 3-axis gyro and 3-axis accelerometer imitating an InvenSense MPU-6000.

Inputs are the truth in the paper's body frame BF = FLU; the sample is in FRD, as the
flight controller's chip delivers it. Saturation, quantisation and the register map belong
to the firmware's device model, not here.

Per axis:  measured = truth + bias(t) + white noise,  with
  white noise std = noise_density * sqrt(rate_hz),
  bias(t)         = turn-on bias (drawn once) + random walk of drift density.
Die temperature: ambient + a self-heating excess rising as a first-order lag towards
``self_heating_k`` with time constant ``self_heating_tau_s``, + white noise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from sitl.frames import Vec3, flu_to_frd, rates_paper_to_frd
from sitl.physics.sensors.noise import (
    DriftingBias,
    GaussianStream,
    SampleClock,
    check_finite_nonnegative,
    check_rate,
)
from sitl.samples import ImuSample

STANDARD_GRAVITY = 9.80665
"""Standard gravity [m/s^2], to turn datasheet g units into SI."""


@dataclass(frozen=True)
class ImuParams:
    """IMU error model; defaults imitate the MPU-6000 datasheet (PS-MPU-6000A-00 rev 3.4).

    Attributes:
        rate_hz: sample rate [Hz]; 1000 (the physics step; MPU-6000 gyro ODR up to 8 kHz).
        gyro_noise_density: gyro white noise [rad/s/sqrt(Hz)]; 0.005 deg/s/sqrt(Hz)
            (datasheet "rate noise spectral density"), 0.158 deg/s RMS at 1 kHz.
        gyro_bias_sigma: turn-on gyro bias, 1 sigma per axis [rad/s]; 0.1 deg/s (a
            calibrated part; the datasheet's uncalibrated ZRO tolerance is +-20 deg/s).
        gyro_drift_density: gyro bias random walk [rad/s/sqrt(s)]; 4e-5 (about 0.14 deg/s
            after one hour; the order of the RotorS/PX4 SITL default 3.9e-5).
        accel_noise_density: accel white noise [m/s^2/sqrt(Hz)]; 400 ug/sqrt(Hz)
            (datasheet "power spectral density"), 0.124 m/s^2 RMS at 1 kHz.
        accel_bias_sigma: turn-on accel bias, 1 sigma per axis [m/s^2]; 0.02 (about 2 mg).
        accel_drift_density: accel bias random walk [m/s^2/sqrt(s)]; 1e-3 (0.06 m/s^2
            after one hour).
        self_heating_k: die temperature excess over ambient once settled [K]; 10.
        self_heating_tau_s: time constant of the self-heating [s]; 120. 0 = settled at once.
        temperature_noise_std_k: white noise of the die thermometer [K]; 0.02 (per sample,
            the datasheet resolution is 1/340 K per LSB).
    """

    rate_hz: float = 1000.0
    gyro_noise_density: float = math.radians(0.005)
    gyro_bias_sigma: float = math.radians(0.1)
    gyro_drift_density: float = 4e-5
    accel_noise_density: float = 400e-6 * STANDARD_GRAVITY
    accel_bias_sigma: float = 0.02
    accel_drift_density: float = 1e-3
    self_heating_k: float = 10.0
    self_heating_tau_s: float = 120.0
    temperature_noise_std_k: float = 0.02

    def __post_init__(self) -> None:
        check_finite_nonnegative(
            "ImuParams",
            gyro_noise_density=self.gyro_noise_density,
            gyro_bias_sigma=self.gyro_bias_sigma,
            gyro_drift_density=self.gyro_drift_density,
            accel_noise_density=self.accel_noise_density,
            accel_bias_sigma=self.accel_bias_sigma,
            accel_drift_density=self.accel_drift_density,
            self_heating_k=self.self_heating_k,
            self_heating_tau_s=self.self_heating_tau_s,
            temperature_noise_std_k=self.temperature_noise_std_k,
        )
        check_rate("ImuParams", self.rate_hz, 1.0, 100_000.0)

    @property
    def gyro_noise_std(self) -> float:
        """Per-sample gyro white noise, 1 sigma per axis [rad/s]."""
        return self.gyro_noise_density * math.sqrt(self.rate_hz)

    @property
    def accel_noise_std(self) -> float:
        """Per-sample accel white noise, 1 sigma per axis [m/s^2]."""
        return self.accel_noise_density * math.sqrt(self.rate_hz)


class ImuModel:
    """Gyro + accelerometer + die thermometer; ``sample()`` once per physics step.

    Scalar math, compiled with the hot path; every random number comes from the
    ``GaussianStream`` given at construction (the turn-on biases are drawn there, gyro x, y, z
    then accel x, y, z, in FRD; then per sample the bias walks in that order, then the white
    noise).
    """

    __slots__ = (
        "params",
        "_noise",
        "_clock",
        "_biases",
        "_gyro_std",
        "_accel_std",
        "_step_dt_s",
        "_heating_excess_k",
        "_heating_gain",
    )

    def __init__(self, params: ImuParams, noise: GaussianStream) -> None:
        self.params = params
        self._noise = noise
        self._clock = SampleClock("ImuModel")
        # The biases in FRD, the frame the chip measures in: gyro p, q, r then accel x, y, z.
        self._biases = [
            DriftingBias(params.gyro_bias_sigma, params.gyro_drift_density, noise)
            for _ in range(3)
        ] + [
            DriftingBias(params.accel_bias_sigma, params.accel_drift_density, noise)
            for _ in range(3)
        ]
        self._gyro_std = params.gyro_noise_std
        self._accel_std = params.accel_noise_std
        # Self-heating gain for the last step length (steps are almost always the same
        # length, so it is recomputed only when that changes).
        self._step_dt_s = 0.0
        self._heating_gain = 0.0
        self._heating_excess_k = 0.0 if params.self_heating_tau_s > 0.0 else params.self_heating_k

    @property
    def rate_hz(self) -> float:
        """Sample rate [Hz]."""
        return self.params.rate_hz

    @property
    def period_us(self) -> int:
        """Sample period [us], rounded to the microsecond."""
        return round(1e6 / self.params.rate_hz)

    @property
    def gyro_bias_frd(self) -> Vec3:
        """The current gyro bias [rad/s, FRD] (truth, for tests and logs)."""
        b = self._biases
        return (b[0].value, b[1].value, b[2].value)

    @property
    def accel_bias_frd(self) -> Vec3:
        """The current accelerometer bias [m/s^2, FRD] (truth, for tests and logs)."""
        b = self._biases
        return (b[3].value, b[4].value, b[5].value)

    def _set_step(self, dt_s: float) -> None:
        self._step_dt_s = dt_s
        tau = self.params.self_heating_tau_s
        self._heating_gain = 1.0 - math.exp(-dt_s / tau) if tau > 0.0 else 1.0

    def sample(
        self, t_us: int, specific_force_b: Vec3, omega_b: Vec3, temperature_c: float
    ) -> ImuSample:
        """One IMU sample at simulated time ``t_us`` [us].

        Args:
            t_us: sample time [us]; never earlier than the previous sample.
            specific_force_b: non-gravitational acceleration (thrust + drag + support) / m
                [m/s^2] in BF = FLU; (0, 0, +g) at rest and level.
            omega_b: body rates (wx, wy, wz) [rad/s] in BF = FLU.
            temperature_c: ambient air temperature [degC].

        Returns:
            ImuSample with gyro [rad/s] and accel [m/s^2] in FRD (accel (0, 0, -g) at rest and
            level), die temperature [degC].
        """
        fx, fy, fz = specific_force_b
        wx, wy, wz = omega_b
        check = fx + fy + fz + wx + wy + wz + temperature_c
        if not math.isfinite(check) or temperature_c < -273.15:
            raise ValueError(
                "ImuModel.sample: inputs must be finite (and the temperature above -273.15 "
                "degC), got specific_force_b="
                f"{specific_force_b!r}, omega_b={omega_b!r}, temperature_c={temperature_c!r}"
            )
        dt_s = self._clock.step_s(t_us)
        nxt = self._noise.next
        bg_p, bg_q, bg_r, ba_x, ba_y, ba_z = [bias.advance(dt_s) for bias in self._biases]
        if dt_s > 0.0:
            if dt_s != self._step_dt_s:
                self._set_step(dt_s)
            # First-order lag of the die's excess temperature towards self_heating_k.
            self._heating_excess_k += (
                self.params.self_heating_k - self._heating_excess_k
            ) * self._heating_gain
        p, q, r = rates_paper_to_frd(wx, wy, wz)  # FLU -> FRD
        ax, ay, az = flu_to_frd(specific_force_b)
        std = self._gyro_std
        if std > 0.0:
            gyro = (bg_p + p + std * nxt(), bg_q + q + std * nxt(), bg_r + r + std * nxt())
        else:
            gyro = (bg_p + p, bg_q + q, bg_r + r)
        std = self._accel_std
        if std > 0.0:
            accel = (ba_x + ax + std * nxt(), ba_y + ay + std * nxt(),
                     ba_z + az + std * nxt())
        else:
            accel = (ba_x + ax, ba_y + ay, ba_z + az)
        die_c = temperature_c + self._heating_excess_k
        std = self.params.temperature_noise_std_k
        if std > 0.0:
            die_c += std * nxt()
        return ImuSample(t_us, gyro, accel, die_c)
