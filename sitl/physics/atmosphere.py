"""International Standard Atmosphere (ISA, ISO 2533 / ICAO Doc 7488), troposphere only.

Altitudes are metres above mean sea level, treated as geopotential altitude (the difference
from geometric altitude is 0.08 % at 5 km and is ignored). Valid from -2000 m (the lower end
of the ISO 2533 table) to 11 000 m (the tropopause); outside that range the functions raise
ValueError rather than extrapolate a lapse rate that does not hold there.

Non-standard days: ``temperature_offset_k`` is the ISA deviation (ISA + dT). Following the
usual aviation convention the pressure keeps its standard profile p(h) (the altitude is a
pressure altitude); the offset changes the temperature and therefore the density,
rho = p / (R T).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

P0_PA = 101325.0
"""Sea-level standard pressure [Pa]."""
T0_K = 288.15
"""Sea-level standard temperature [K]."""
LAPSE_K_PER_M = -0.0065
"""Troposphere temperature lapse rate dT/dh [K/m]."""
R_AIR = 287.05287
"""Specific gas constant of dry air [J/(kg K)]."""
G0 = 9.80665
"""Standard gravity used by the ISA [m/s^2]."""
RHO0_KGM3 = P0_PA / (R_AIR * T0_K)
"""Sea-level standard density, 1.2250 [kg/m^3]."""

MIN_ALT_M = -2000.0
"""Lowest altitude accepted [m MSL] (lower end of the ISO 2533 table)."""
MAX_ALT_M = 11000.0
"""Highest altitude accepted [m MSL] (the tropopause: the constant lapse rate ends here)."""
MAX_TEMPERATURE_OFFSET_K = 100.0
"""Largest |ISA deviation| accepted [K]."""

_PRESSURE_EXPONENT = -G0 / (LAPSE_K_PER_M * R_AIR)  # 5.25588


@dataclass(frozen=True, slots=True)
class Atmosphere:
    """Static air state at one altitude: pressure [Pa], temperature [K], density [kg/m^3]."""

    pressure_pa: float
    temperature_k: float
    density_kgm3: float


def _check(alt_msl_m: float, temperature_offset_k: float) -> None:
    if not math.isfinite(alt_msl_m) or not MIN_ALT_M <= alt_msl_m <= MAX_ALT_M:
        raise ValueError(
            f"altitude {alt_msl_m!r} m MSL is outside the ISA troposphere "
            f"[{MIN_ALT_M:g}, {MAX_ALT_M:g}] m"
        )
    if not math.isfinite(temperature_offset_k) or abs(temperature_offset_k) > (
        MAX_TEMPERATURE_OFFSET_K
    ):
        raise ValueError(
            f"temperature offset {temperature_offset_k!r} K is not a finite value within "
            f"+-{MAX_TEMPERATURE_OFFSET_K:g} K"
        )


def isa(alt_msl_m: float, temperature_offset_k: float = 0.0) -> Atmosphere:
    """ISA troposphere at ``alt_msl_m`` [m MSL] with ISA deviation ``temperature_offset_k`` [K].

    T_std = T0 + L h,  p = p0 (T_std / T0)^(-g0 / (L R)),  T = T_std + dT,  rho = p / (R T).
    Raises ValueError outside [-2000, 11000] m or for |dT| > 100 K or non-finite input.
    """
    if not (MIN_ALT_M <= alt_msl_m <= MAX_ALT_M  # false for NaN: _check names the problem
            and -MAX_TEMPERATURE_OFFSET_K <= temperature_offset_k <= MAX_TEMPERATURE_OFFSET_K):
        _check(alt_msl_m, temperature_offset_k)
    t_std = T0_K + LAPSE_K_PER_M * alt_msl_m
    pressure = P0_PA * (t_std / T0_K) ** _PRESSURE_EXPONENT
    temperature = t_std + temperature_offset_k
    return Atmosphere(pressure, temperature, pressure / (R_AIR * temperature))


def density_ratio(alt_msl_m: float, temperature_offset_k: float = 0.0) -> float:
    """Density ratio sigma = rho / rho0 [-] at ``alt_msl_m`` [m MSL], ISA deviation [K].

    Rotor thrust (b w^2) and reaction torque (d w^2) scale with sigma for a fixed rotor
    speed, and so does body drag; 1.0 at sea level on a standard day. Same validity and
    errors as ``isa``.
    """
    # Called every physics step: the range test inline, _check only to raise.
    if not (MIN_ALT_M <= alt_msl_m <= MAX_ALT_M  # false for NaN: _check names the problem
            and -MAX_TEMPERATURE_OFFSET_K <= temperature_offset_k <= MAX_TEMPERATURE_OFFSET_K):
        _check(alt_msl_m, temperature_offset_k)
    t_std = T0_K + LAPSE_K_PER_M * alt_msl_m
    return (t_std / T0_K) ** _PRESSURE_EXPONENT * T0_K / (t_std + temperature_offset_k)
