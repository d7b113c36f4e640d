"""Barometer physics imitating a TE Connectivity (MEAS) MS5611-01BA03.

Input: the true static pressure and air temperature at the vehicle (the composer takes them
from the ISA atmosphere). Output: a BaroSample [Pa, degC].
  pressure    = truth + bias(t) + white noise (std = density * sqrt(rate)),
  temperature = truth + turn-on offset + white noise,
where bias(t) is a turn-on offset plus a slow random walk (the drift that makes baro
altitude wander by decimetres over minutes).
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
from sitl.samples import BaroSample


@dataclass(frozen=True)
class BaroParams:
    """Barometer error model; defaults imitate the MS5611 datasheet (DA5611-01BA03, OSR 4096).

    Attributes:
        rate_hz: sample rate [Hz]; 50 (a pressure + temperature conversion pair at OSR 4096
            takes about 2 x 9 ms, so a driver gets about 50 pressure readings a second).
        pressure_noise_density: white noise [Pa/sqrt(Hz)]; 0.17, i.e. 1.2 Pa RMS at 50 Hz
            (datasheet resolution RMS 0.012 mbar at OSR 4096; about 10 cm of altitude).
        pressure_bias_sigma: turn-on pressure offset, 1 sigma [Pa]; 10 (the datasheet's
            absolute accuracy is +-150 Pa; boards are zeroed at boot, so this is left small).
        pressure_drift_density: pressure random walk [Pa/sqrt(s)]; 0.05 (about 0.3 Pa, 2.3 cm,
            after 30 s; 3 Pa, 25 cm, after an hour: a slow wander well under the datasheet's
            long-term stability, as a still room's weather adds; ArduPilot's SITL default
            drift is 0).
        temperature_noise_std_k: white noise of the temperature reading [K]; 0.01
            (datasheet resolution RMS 0.002 degC, plus self-heating jitter).
        temperature_bias_sigma_k: turn-on temperature offset, 1 sigma [K]; 0.3 (datasheet
            accuracy +-0.8 degC at 20 to 85 degC).
    """

    rate_hz: float = 50.0
    pressure_noise_density: float = 1.2 / math.sqrt(50.0)
    pressure_bias_sigma: float = 10.0
    pressure_drift_density: float = 0.05
    temperature_noise_std_k: float = 0.01
    temperature_bias_sigma_k: float = 0.3

    def __post_init__(self) -> None:
        check_finite_nonnegative(
            "BaroParams",
            pressure_noise_density=self.pressure_noise_density,
            pressure_bias_sigma=self.pressure_bias_sigma,
            pressure_drift_density=self.pressure_drift_density,
            temperature_noise_std_k=self.temperature_noise_std_k,
            temperature_bias_sigma_k=self.temperature_bias_sigma_k,
        )
        check_rate("BaroParams", self.rate_hz, 0.1, 1000.0)

    @property
    def pressure_noise_std(self) -> float:
        """Per-sample pressure white noise, 1 sigma [Pa]."""
        return self.pressure_noise_density * math.sqrt(self.rate_hz)


class BaroModel:
    """Static pressure and temperature sensor; ``sample()`` at ``rate_hz``."""

    __slots__ = ("params", "_noise", "_clock", "_pressure_bias", "_temperature_offset_k")

    def __init__(self, params: BaroParams, noise: GaussianStream) -> None:
        self.params = params
        self._noise = noise
        self._clock = SampleClock("BaroModel")
        self._pressure_bias = DriftingBias(
            params.pressure_bias_sigma, params.pressure_drift_density, noise
        )
        self._temperature_offset_k = (
            params.temperature_bias_sigma_k * noise.next()
            if params.temperature_bias_sigma_k > 0.0
            else 0.0
        )

    @property
    def rate_hz(self) -> float:
        """Sample rate [Hz]."""
        return self.params.rate_hz

    @property
    def period_us(self) -> int:
        """Sample period [us], rounded to the microsecond."""
        return round(1e6 / self.params.rate_hz)

    @property
    def pressure_bias_pa(self) -> float:
        """The current pressure bias [Pa] (truth, for tests and logs)."""
        return self._pressure_bias.value

    def sample(self, t_us: int, pressure_pa: float, temperature_c: float) -> BaroSample:
        """One reading at ``t_us`` [us] of true static pressure ``pressure_pa`` [Pa, > 0] and
        air temperature ``temperature_c`` [degC, above absolute zero]."""
        if not (math.isfinite(pressure_pa) and pressure_pa > 0.0):
            raise ValueError(f"BaroModel.sample: pressure_pa must be finite and > 0, "
                             f"got {pressure_pa!r}")
        if not (math.isfinite(temperature_c) and temperature_c > -273.15):
            raise ValueError(f"BaroModel.sample: temperature_c must be finite and above "
                             f"-273.15 degC, got {temperature_c!r}")
        dt_s = self._clock.step_s(t_us)
        params = self.params
        pressure = pressure_pa + self._pressure_bias.advance(dt_s)
        if params.pressure_noise_density > 0.0:
            pressure += params.pressure_noise_std * self._noise.next()
        temperature = temperature_c + self._temperature_offset_k
        if params.temperature_noise_std_k > 0.0:
            temperature += params.temperature_noise_std_k * self._noise.next()
        return BaroSample(t_us, pressure, temperature)
