"""Wind: conventions, Dryden statistics, gust shape, wind field composition, CLI parsing."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sitl.physics.wind import (
    KNOT_MPS,
    DiscreteGust,
    DrydenTurbulence,
    WindField,
    _second_order_coefficients,
    dryden_scales,
    parse_gust,
    parse_turbulence,
    parse_wind,
    steady_wind,
    turbulence_intensity,
)

# --- steady wind -------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("from_deg", "expected"),
    [
        (0.0, (-5.0, 0.0, 0.0)),  # from north: blows south
        (90.0, (0.0, 5.0, 0.0)),  # from east: blows west, NWU +y
        (180.0, (5.0, 0.0, 0.0)),  # from south: blows north
        (270.0, (0.0, -5.0, 0.0)),  # from west: blows east, NWU -y
        (360.0, (-5.0, 0.0, 0.0)),
    ],
)
def test_steady_wind_direction_convention(from_deg: float, expected: tuple) -> None:
    assert steady_wind(5.0, from_deg) == pytest.approx(expected, abs=1e-12)


def test_steady_wind_diagonal_and_vertical() -> None:
    # from north-east (45 deg): blows towards south-west: south (-x) and west (+y)
    x, y, z = steady_wind(2.0, 45.0, vertical_mps=-0.5)
    assert x == pytest.approx(-math.sqrt(2.0))
    assert y == pytest.approx(math.sqrt(2.0))
    assert z == -0.5


@pytest.mark.parametrize(
    ("args", "match"),
    [((-1.0, 0.0), "negative"), ((math.nan, 0.0), "speed nan"), ((1.0, math.inf), "direction")],
)
def test_steady_wind_bad_input(args: tuple, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        steady_wind(*args)


# --- Dryden scales and intensities -------------------------------------------------------


def test_named_intensities() -> None:
    assert turbulence_intensity("light") == pytest.approx(7.7167, abs=1e-4)
    assert turbulence_intensity("Moderate") == pytest.approx(30 * KNOT_MPS)
    assert turbulence_intensity("severe") == pytest.approx(23.150, abs=1e-3)
    assert turbulence_intensity(4.5) == 4.5
    with pytest.raises(ValueError, match="'calm' is not one of"):
        turbulence_intensity("calm")
    with pytest.raises(ValueError, match="W20 -1"):
        turbulence_intensity(-1.0)


def test_dryden_scales_hand_values() -> None:
    # 100 ft: k = 0.177 + 0.0823 = 0.2593; L_u = 100 / k^1.2 = 505.17 ft; sigma_u/sigma_w = 1.7158
    s = dryden_scales(100 * 0.3048, 10.0)
    assert s.sigma_w == pytest.approx(1.0)
    assert s.sigma_u == s.sigma_v == pytest.approx(1.71585, rel=1e-5)
    assert s.length_u_m == s.length_v_m == pytest.approx(505.169 * 0.3048, rel=1e-5)
    assert s.length_w_m == pytest.approx(30.48)
    # at 1000 ft (and above: clamped) u, v and w have the same scales
    for h in (304.8, 2000.0):
        s = dryden_scales(h, 10.0)
        assert s.sigma_u == pytest.approx(1.0) and s.length_u_m == pytest.approx(304.8)
        assert s.length_w_m == pytest.approx(304.8)
    # below 10 ft: clamped to 10 ft
    assert dryden_scales(0.0, 10.0) == dryden_scales(-5.0, 10.0) == dryden_scales(3.048, 10.0)


@settings(max_examples=100, deadline=None)
@given(st.floats(1e-7, 20.0))
def test_second_order_discretisation_keeps_stationary_covariance(r: float) -> None:
    """P = Phi P Phi^T + Q with the stationary P = [[1, 1/2], [1/2, 1/2]] for any dt / T."""
    e, re, l11, l21, l22 = _second_order_coefficients(r)
    phi = np.array([[e, 0.0], [re, e]])
    chol = np.array([[l11, 0.0], [l21, l22]])
    p = np.array([[1.0, 0.5], [0.5, 0.5]])
    np.testing.assert_allclose(phi @ p @ phi.T + chol @ chol.T, p, rtol=1e-12, atol=1e-15)
    # and the noise covariance itself is right for small r (leading terms 2r, r^2, 2r^3/3)
    if r < 1e-3:
        assert l11 * l11 == pytest.approx(2 * r, rel=2 * r + 1e-9)
        assert l11 * l21 == pytest.approx(r * r, rel=3 * r + 1e-9)
        assert l21 * l21 + l22 * l22 == pytest.approx(2 * r**3 / 3, rel=3 * r + 1e-9)


# --- Dryden statistics -------------------------------------------------------------------


def _autocorrelation(x: np.ndarray, max_lag: int) -> np.ndarray:
    x = x - x.mean()
    n = len(x)
    f = np.fft.rfft(x, 2 * n)
    acov = np.fft.irfft(f * np.conj(f))[:max_lag] / np.arange(n, n - max_lag, -1)
    return acov / acov[0]


@pytest.fixture(scope="module")
def long_run() -> tuple[np.ndarray, float, float]:
    """100 000 steps of 0.05 s (5000 s) at 5 m AGL, 30 m/s airspeed, mean wind north."""
    dt, speed = 0.05, 30.0
    turb = DrydenTurbulence(10.0, np.random.default_rng(20240501), dt)
    out = np.array([turb.step(5.0, speed, (4.0, 0.0, 0.0)) for _ in range(100_000)])
    return out, dt, speed


def test_dryden_standard_deviations(long_run: tuple[np.ndarray, float, float]) -> None:
    out, _, _ = long_run
    s = dryden_scales(5.0, 10.0)
    assert s.sigma_u == pytest.approx(1.94107, rel=1e-5)  # 1 / (0.177 + 0.0135)^0.4
    assert s.sigma_w == pytest.approx(1.0)
    # over 30 seeds the largest error was 2.6 %: 6 % is a > 4-sigma bound
    np.testing.assert_allclose(out.std(axis=0), [s.sigma_u, s.sigma_v, s.sigma_w], rtol=0.06)
    np.testing.assert_allclose(out.mean(axis=0), 0.0, atol=0.15)


def test_dryden_longitudinal_correlation_length(long_run: tuple[np.ndarray, float, float]) -> None:
    """u has R(xi) = exp(-xi / L_u): the lag where it falls to 1/e, times V, is L_u."""
    out, dt, speed = long_run
    acf = _autocorrelation(out[:, 0], 200)
    k = int(np.argmax(acf < math.exp(-1.0)))
    lag_s = (k - 1 + (acf[k - 1] - math.exp(-1.0)) / (acf[k - 1] - acf[k])) * dt
    length_u = dryden_scales(5.0, 10.0).length_u_m
    assert length_u == pytest.approx(36.567, rel=1e-4)
    # over 30 seeds the largest error was 8.5 %
    assert lag_s * speed == pytest.approx(length_u, rel=0.15)


def test_dryden_lateral_and_vertical_autocorrelation(
    long_run: tuple[np.ndarray, float, float],
) -> None:
    """v and w have the Dryden R(xi) = (1 - xi / 2L) exp(-xi / L), zero at xi = 2L."""
    out, dt, speed = long_run
    s = dryden_scales(5.0, 10.0)
    xi = np.arange(80) * dt * speed
    for column, length, tol in ((1, s.length_v_m, 0.08), (2, s.length_w_m, 0.04)):
        theory = (1.0 - xi / (2.0 * length)) * np.exp(-xi / length)
        acf = _autocorrelation(out[:, column], 80)
        np.testing.assert_allclose(acf, theory, atol=tol)


def test_dryden_at_1ms_vertical_sigma() -> None:
    """The 1 ms physics step: 60 s at 10 ft AGL, 30 m/s (600 correlation times of w)."""
    turb = DrydenTurbulence("moderate", np.random.default_rng(7), 0.001)
    w = np.array([turb.step(1.0, 30.0, (0.0, 0.0, 0.0))[2] for _ in range(60_000)])
    assert w.std() == pytest.approx(0.1 * 30 * KNOT_MPS, rel=0.10)


def test_dryden_determinism() -> None:
    def run(seed: int) -> list:
        t = DrydenTurbulence(8.0, np.random.default_rng(seed), 0.001)
        return [t.step(20.0, 5.0 + 0.001 * i, (2.0, 1.0, 0.0)) for i in range(5000)]

    a, b, c = run(3), run(3), run(4)
    assert a == b
    assert a != c
    assert all(math.isfinite(v) for row in a for v in row)


def test_dryden_hover_airspeed_rule() -> None:
    """|airspeed| below 1 m/s (and negative values) use V = 1 m/s."""

    def run(speed: float) -> list:
        t = DrydenTurbulence(8.0, np.random.default_rng(11), 0.01)
        return [t.step(10.0, speed, (0.0, 0.0, 0.0)) for _ in range(500)]

    assert run(0.0) == run(0.4) == run(1.0) == run(-1.0)
    assert run(0.0) != run(2.0)


def test_dryden_axes_follow_the_mean_wind() -> None:
    """Same noise, mean wind towards north vs towards west: the gust turns by 90 deg."""
    north = DrydenTurbulence(8.0, np.random.default_rng(5), 0.01)
    west = DrydenTurbulence(8.0, np.random.default_rng(5), 0.01)
    for _ in range(300):
        gn = north.step(30.0, 6.0, (6.0, 0.0, 0.0))
        gw = west.step(30.0, 6.0, (0.0, 6.0, 0.0))
        assert gw == pytest.approx((-gn[1], gn[0], gn[2]), abs=1e-12)


def test_dryden_zero_intensity_is_calm() -> None:
    t = DrydenTurbulence(0.0, np.random.default_rng(0), 0.001)
    assert {t.step(50.0, 3.0, (1.0, 0.0, 0.0)) for _ in range(100)} == {(0.0, 0.0, 0.0)}


def test_dryden_bad_input() -> None:
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match="dt 0"):
        DrydenTurbulence(5.0, rng, 0.0)
    with pytest.raises(ValueError, match="Generator"):
        DrydenTurbulence(5.0, 42, 0.001)  # type: ignore[arg-type]
    t = DrydenTurbulence(5.0, rng, 0.001)
    with pytest.raises(ValueError, match="altitude nan"):
        t.step(math.nan, 1.0, (0.0, 0.0, 0.0))
    with pytest.raises(ValueError, match="airspeed inf"):
        t.step(10.0, math.inf, (0.0, 0.0, 0.0))


# --- discrete gust and the wind field ----------------------------------------------------


def test_gust_shape() -> None:
    g = DiscreteGust(2.0, 4.0, (3.0, -1.0, 2.0))
    assert g.velocity(1.999) == (0.0, 0.0, 0.0)
    assert g.velocity(2.0) == pytest.approx((0.0, 0.0, 0.0), abs=1e-15)
    assert g.velocity(4.0) == pytest.approx((3.0, -1.0, 2.0), abs=1e-15)
    assert g.velocity(6.0) == (0.0, 0.0, 0.0)
    assert g.velocity(5.9999) == pytest.approx((0.0, 0.0, 0.0), abs=1e-7)
    assert g.velocity(3.0) == pytest.approx((1.5, -0.5, 1.0))  # quarter: half amplitude
    assert g.velocity(3.3) == pytest.approx(g.velocity(4.7))  # symmetric about the middle
    samples = [g.velocity(2.0 + 0.01 * i)[0] for i in range(401)]
    assert max(samples) == pytest.approx(3.0) and min(samples) >= 0.0


@pytest.mark.parametrize(
    ("args", "match"),
    [
        ((-1.0, 1.0, (0.0, 0.0, 0.0)), "start -1"),
        ((0.0, 0.0, (0.0, 0.0, 0.0)), "duration 0"),
        ((0.0, 1.0, (0.0, math.nan, 0.0)), "amplitude"),
    ],
)
def test_gust_bad_input(args: tuple, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        DiscreteGust(*args)


def test_wind_field_sums_steady_gusts_and_turbulence() -> None:
    steady = steady_wind(5.0, 270.0)
    gusts = (DiscreteGust(1.0, 2.0, (0.0, 0.0, 2.0)), DiscreteGust(1.5, 1.0, (1.0, 0.0, 0.0)))
    calm = WindField(steady, None, gusts)
    assert calm.step(0.5, 10.0, 3.0) == pytest.approx(steady)
    assert calm.step(2.0, 10.0, 3.0) == pytest.approx((1.0, -5.0, 2.0))  # both at their peak
    assert calm.step(3.0, 10.0, 3.0) == pytest.approx(steady)

    field = WindField(steady, DrydenTurbulence(8.0, np.random.default_rng(9), 0.01), gusts)
    twin = DrydenTurbulence(8.0, np.random.default_rng(9), 0.01)
    for i in range(400):
        t = 0.01 * i
        expected = np.add(calm.step(t, 20.0, 4.0), twin.step(20.0, 4.0, steady))
        assert field.step(t, 20.0, 4.0) == pytest.approx(tuple(expected), abs=1e-12)


def test_wind_field_bad_input() -> None:
    with pytest.raises(ValueError, match="steady wind"):
        WindField((1.0, math.nan, 0.0))
    with pytest.raises(ValueError, match="time nan"):
        WindField().step(math.nan, 1.0, 1.0)


# --- command-line text -------------------------------------------------------------------


def test_parse_wind() -> None:
    assert parse_wind("5,270") == pytest.approx((0.0, -5.0, 0.0), abs=1e-12)
    assert parse_wind(" 3 , 180 , -0.5 ") == pytest.approx((3.0, 0.0, -0.5), abs=1e-12)


def test_parse_turbulence() -> None:
    assert parse_turbulence("light") == pytest.approx(15 * KNOT_MPS)
    assert parse_turbulence("SEVERE") == pytest.approx(45 * KNOT_MPS)
    assert parse_turbulence("6.5") == 6.5


def test_parse_gust() -> None:
    g = parse_gust("10,2,4,90")
    assert (g.start_s, g.duration_s) == (10.0, 2.0)
    assert g.amplitude_nwu == pytest.approx((0.0, 4.0, 0.0), abs=1e-12)
    assert parse_gust("0,1,0,0,3").amplitude_nwu == (0.0, 0.0, 3.0)


@pytest.mark.parametrize(
    ("parser", "text", "match"),
    [
        (parse_wind, "5", r"--wind '5': expected SPEED,FROM_DEG\[,VERTICAL\]"),
        (parse_wind, "5,x", "'x' is not a number"),
        (parse_wind, "-5,10", "speed -5 m/s is negative"),
        (parse_wind, "5,400", "direction 400 deg is not in"),
        (parse_wind, "5,nan", "not a finite number"),
        (parse_turbulence, "stormy", "--turbulence 'stormy': expected light"),
        (parse_turbulence, "-3", "W20 must be"),
        (parse_gust, "1,2,3", "--gust '1,2,3': expected START"),
        (parse_gust, "1,0,3,4", "duration 0 s"),
        (parse_gust, "-1,1,3,4", "start -1 s"),
        (parse_gust, "1,1,-3,4", "speed -3"),
        (parse_gust, "1,1,3,-4", "direction -4"),
    ],
)
def test_parse_errors(parser, text: str, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        parser(text)
