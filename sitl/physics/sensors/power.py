"""Power meter physics: battery voltage and current as a hall-effect / shunt power module
(3DR / Mauch "Power Module"-like, read by the flight controller's ADC) measures them.

  measured = truth * (1 + scale error) + offset(t) + white noise (std = density * sqrt(rate)),
per channel; the scale error and the turn-on offset are drawn once (one board's calibration
error), the offset then drifts as a random walk.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from sitl.physics.sensors.noise import (
    DriftingBias,
    GaussianStream,
    SampleClock,
    check_finite_nonnegative,
    check_rate,
)
from sitl.samples import PowerSample


@dataclass(frozen=True)
class PowerMeterParams:
    """Power meter error model; defaults are typical of an analog power module on a 12-bit ADC.

    Attributes:
        rate_hz: sample rate [Hz]; 10 (ArduPilot's battery monitor runs at 10 Hz).
        voltage_noise_density: voltage white noise [V/sqrt(Hz)]; 0.0063, i.e. 0.02 V RMS at
            10 Hz (a few ADC counts of a 0-25 V divider).
        voltage_scale_sigma: voltage divider scale error, 1 sigma [-]; 0.01 (1 %).
        voltage_bias_sigma: turn-on voltage offset, 1 sigma [V]; 0.02.
        voltage_drift_density: voltage offset random walk [V/sqrt(s)]; 0.0005.
        current_noise_density: current white noise [A/sqrt(Hz)]; 0.063, i.e. 0.2 A RMS at
            10 Hz (hall sensors are noisy).
        current_scale_sigma: current sensor scale error, 1 sigma [-]; 0.02 (2 %).
        current_bias_sigma: turn-on current offset (zero-current reading), 1 sigma [A]; 0.1.
        current_drift_density: current offset random walk [A/sqrt(s)]; 0.002.
    """

    rate_hz: float = 10.0
    voltage_noise_density: float = 0.02 / math.sqrt(10.0)
    voltage_scale_sigma: float = 0.01
    voltage_bias_sigma: float = 0.02
    voltage_drift_density: float = 0.0005
    current_noise_density: float = 0.2 / math.sqrt(10.0)
    current_scale_sigma: float = 0.02
    current_bias_sigma: float = 0.1
    current_drift_density: float = 0.002

    def __post_init__(self) -> None:
        check_finite_nonnegative(
            "PowerMeterParams",
            voltage_noise_density=self.voltage_noise_density,
            voltage_scale_sigma=self.voltage_scale_sigma,
            voltage_bias_sigma=self.voltage_bias_sigma,
            voltage_drift_density=self.voltage_drift_density,
            current_noise_density=self.current_noise_density,
            current_scale_sigma=self.current_scale_sigma,
            current_bias_sigma=self.current_bias_sigma,
            current_drift_density=self.current_drift_density,
        )
        check_rate("PowerMeterParams", self.rate_hz, 0.1, 1000.0)


class PowerMeterModel:
    """Battery voltage and current sensor; ``sample()`` at ``rate_hz``."""

    __slots__ = (
        "params",
        "_noise",
        "_clock",
        "voltage_scale",
        "current_scale",
        "_voltage_bias",
        "_current_bias",
        "_voltage_std",
        "_current_std",
    )

    def __init__(self, params: PowerMeterParams, noise: GaussianStream) -> None:
        self.params = params
        self._noise = noise
        self._clock = SampleClock("PowerMeterModel")
        # Channel gains, 1 + the scale error drawn once [-].
        self.voltage_scale = 1.0 + (
            params.voltage_scale_sigma * noise.next() if params.voltage_scale_sigma > 0.0 else 0.0
        )
        self.current_scale = 1.0 + (
            params.current_scale_sigma * noise.next() if params.current_scale_sigma > 0.0 else 0.0
        )
        self._voltage_bias = DriftingBias(
            params.voltage_bias_sigma, params.voltage_drift_density, noise
        )
        self._current_bias = DriftingBias(
            params.current_bias_sigma, params.current_drift_density, noise
        )
        self._voltage_std = params.voltage_noise_density * math.sqrt(params.rate_hz)
        self._current_std = params.current_noise_density * math.sqrt(params.rate_hz)

    @property
    def rate_hz(self) -> float:
        """Sample rate [Hz]."""
        return self.params.rate_hz

    @property
    def period_us(self) -> int:
        """Sample period [us], rounded to the microsecond."""
        return round(1e6 / self.params.rate_hz)

    def sample(self, t_us: int, voltage_v: float, current_a: float) -> PowerSample:
        """One reading at ``t_us`` [us] of the true terminal voltage ``voltage_v`` [V, >= 0]
        and current drawn ``current_a`` [A]."""
        if not (math.isfinite(voltage_v) and voltage_v >= 0.0):
            raise ValueError(f"PowerMeterModel.sample: voltage_v must be finite and >= 0, "
                             f"got {voltage_v!r}")
        if not math.isfinite(current_a):
            raise ValueError(f"PowerMeterModel.sample: current_a must be finite, "
                             f"got {current_a!r}")
        dt_s = self._clock.step_s(t_us)
        voltage = voltage_v * self.voltage_scale + self._voltage_bias.advance(dt_s)
        if self._voltage_std > 0.0:
            voltage += self._voltage_std * self._noise.next()
        current = current_a * self.current_scale + self._current_bias.advance(dt_s)
        if self._current_std > 0.0:
            current += self._current_std * self._noise.next()
        return PowerSample(t_us, voltage, current)
