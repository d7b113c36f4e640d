"""ISA troposphere against the standard table (ISO 2533 / ICAO)."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sitl.physics.atmosphere import RHO0_KGM3, Atmosphere, density_ratio, isa

# Geopotential altitude [m], pressure [Pa], temperature [K], density [kg/m^3]: the ICAO /
# US 1976 standard atmosphere tabulated by geopotential altitude. (Tables by geometric
# altitude differ slightly: at 5000 m geometric rho = 0.73643, at 5000 m geopotential 0.73612.)
TABLE = [
    (0.0, 101325.0, 288.15, 1.2250),
    (1000.0, 89874.6, 281.65, 1.1116),
    (2000.0, 79495.2, 275.15, 1.0065),
    (5000.0, 54019.9, 255.65, 0.73612),
    (11000.0, 22632.06, 216.65, 0.36392),
    (-1000.0, 113929.1, 294.65, 1.3470),
]


@pytest.mark.parametrize(("alt", "p", "t", "rho"), TABLE)
def test_standard_table(alt: float, p: float, t: float, rho: float) -> None:
    a = isa(alt)
    assert isinstance(a, Atmosphere)
    assert a.pressure_pa == pytest.approx(p, rel=2e-6)
    assert a.temperature_k == pytest.approx(t, abs=1e-9)
    assert a.density_kgm3 == pytest.approx(rho, rel=1e-4)


def test_sea_level_density_constant() -> None:
    assert pytest.approx(1.2250, rel=1e-5) == RHO0_KGM3
    assert density_ratio(0.0) == pytest.approx(1.0, abs=1e-15)


def test_temperature_offset_changes_temperature_and_density_not_pressure() -> None:
    std, hot = isa(1000.0), isa(1000.0, 20.0)
    assert hot.pressure_pa == std.pressure_pa
    assert hot.temperature_k == pytest.approx(301.65)
    assert hot.density_kgm3 == pytest.approx(std.density_kgm3 * 281.65 / 301.65, rel=1e-12)
    assert density_ratio(1000.0, 20.0) == pytest.approx(hot.density_kgm3 / RHO0_KGM3, rel=1e-12)


@settings(max_examples=150, deadline=None)
@given(
    st.floats(-2000.0, 10999.0),
    st.floats(0.5, 1000.0),
    st.floats(-40.0, 40.0),
)
def test_pressure_and_density_fall_with_altitude(alt: float, step: float, dt: float) -> None:
    lo, hi = isa(alt, dt), isa(min(alt + step, 11000.0), dt)
    assert hi.pressure_pa < lo.pressure_pa
    assert hi.density_kgm3 < lo.density_kgm3
    assert density_ratio(alt, dt) == pytest.approx(lo.density_kgm3 / RHO0_KGM3, rel=1e-12)


@pytest.mark.parametrize(
    ("alt", "offset", "match"),
    [
        (11000.5, 0.0, "outside the ISA troposphere"),
        (-2500.0, 0.0, "outside the ISA troposphere"),
        (math.nan, 0.0, "nan"),
        (math.inf, 0.0, "inf"),
        (0.0, 150.0, "temperature offset 150"),
        (0.0, math.nan, "temperature offset nan"),
    ],
)
def test_bad_input_raises(alt: float, offset: float, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        isa(alt, offset)
    with pytest.raises(ValueError, match=match):
        density_ratio(alt, offset)
