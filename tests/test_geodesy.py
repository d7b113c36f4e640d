"""Geodesy: the local plane around home, WGS-84 distance and bearing, parse_home."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import quad

from sitl.geodesy import (
    DEFAULT_HOME,
    POLAR_LIMIT_DEG,
    WGS84_A_M,
    Home,
    bearing_deg,
    distance_m,
    geodetic_to_nwu,
    meridian_radius_m,
    nwu_to_geodetic,
    parse_home,
)

homes = st.builds(
    Home,
    lat_deg=st.floats(-POLAR_LIMIT_DEG, POLAR_LIMIT_DEG),
    lon_deg=st.floats(-180.0, 180.0),
    alt_msl_m=st.floats(-400.0, 5000.0),
    heading_deg=st.floats(0.0, 359.0),
)
offsets = st.floats(-10_000.0, 10_000.0)


@settings(max_examples=200, deadline=None)
@given(home=homes, x=offsets, y=offsets, z=st.floats(-300.0, 3000.0))
def test_nwu_round_trip(home: Home, x: float, y: float, z: float) -> None:
    lat, lon, alt = nwu_to_geodetic(home, (x, y, z))
    assert -180.0 <= lon < 180.0
    back = geodetic_to_nwu(home, lat, lon, alt)
    assert back == pytest.approx((x, y, z), abs=1e-6)


@settings(max_examples=200, deadline=None)
@given(home=homes, dlat=st.floats(-0.05, 0.05), dlon=st.floats(-0.05, 0.05))
def test_geodetic_round_trip(home: Home, dlat: float, dlon: float) -> None:
    lat = max(-90.0, min(90.0, home.lat_deg + dlat))
    lon = (home.lon_deg + dlon + 180.0) % 360.0 - 180.0
    x, y, z = geodetic_to_nwu(home, lat, lon, 123.0)
    lat2, lon2, alt2 = nwu_to_geodetic(home, (x, y, z))
    assert lat2 == pytest.approx(lat, abs=1e-10)
    assert (lon2 - lon + 180.0) % 360.0 - 180.0 == pytest.approx(0.0, abs=1e-10)
    assert alt2 == pytest.approx(123.0)


def test_one_km_north_at_poznan() -> None:
    lat, lon, alt = nwu_to_geodetic(DEFAULT_HOME, (1000.0, 0.0, 0.0))
    assert lat - DEFAULT_HOME.lat_deg == pytest.approx(0.00899, abs=1e-5)
    assert lon == pytest.approx(DEFAULT_HOME.lon_deg, abs=1e-12)
    assert alt == 60.0
    assert distance_m(DEFAULT_HOME.lat_deg, DEFAULT_HOME.lon_deg, lat, lon) == (
        pytest.approx(1000.0, abs=0.02)
    )


def test_east_west_signs_and_scale() -> None:
    # 1 km west is y = +1000 in NWU: longitude decreases by 1000 / ((N + h) cos lat),
    # N = 6 391 581.6 m at 52.403 N.
    lat, lon, _ = nwu_to_geodetic(DEFAULT_HOME, (0.0, 1000.0, 0.0))
    assert lat == DEFAULT_HOME.lat_deg
    assert DEFAULT_HOME.lon_deg - lon == pytest.approx(0.0146929, abs=1e-7)
    assert bearing_deg(DEFAULT_HOME.lat_deg, DEFAULT_HOME.lon_deg, lat, lon) == (
        pytest.approx(270.0, abs=0.01)
    )


@pytest.mark.parametrize("d", [1000.0, 2000.0, 5000.0])
def test_documented_plane_accuracy(d: float) -> None:
    # An east offset keeps its length to 1e-5 and its direction to d tan(lat) / (2 R).
    home = DEFAULT_HOME
    lat, lon, _ = nwu_to_geodetic(home, (0.0, -d, 0.0))
    assert distance_m(home.lat_deg, home.lon_deg, lat, lon) == pytest.approx(d, rel=2e-5)
    bearing_error = math.radians(bearing_deg(home.lat_deg, home.lon_deg, lat, lon) - 90.0)
    predicted = -d * math.tan(math.radians(home.lat_deg)) / (2.0 * 6.38e6)
    assert bearing_error == pytest.approx(predicted, rel=0.03)
    assert abs(d * bearing_error) < {1000.0: 0.11, 2000.0: 0.42, 5000.0: 2.6}[d]


def test_vincenty_flinders_peak_to_buninyong() -> None:
    # Geoscience Australia's worked example (GRS80 = WGS-84 to 0.1 mm here).
    lat1 = -(37 + 57 / 60 + 3.72030 / 3600)
    lon1 = 144 + 25 / 60 + 29.52440 / 3600
    lat2 = -(37 + 39 / 60 + 10.15610 / 3600)
    lon2 = 143 + 55 / 60 + 35.38390 / 3600
    assert distance_m(lat1, lon1, lat2, lon2) == pytest.approx(54_972.271, abs=0.002)
    assert bearing_deg(lat1, lon1, lat2, lon2) == pytest.approx(
        306 + 52 / 60 + 5.37 / 3600, abs=1e-5
    )


def test_distance_along_meridian_matches_integrated_arc() -> None:
    arc, _ = quad(lambda lat: meridian_radius_m(math.degrees(lat)), 0.0, math.radians(1.0))
    assert distance_m(0.0, 10.0, 1.0, 10.0) == pytest.approx(arc, abs=1e-3)
    assert arc == pytest.approx(110_574.4, abs=0.1)


def test_distance_along_equator_and_special_cases() -> None:
    assert distance_m(0.0, 0.0, 0.0, 1.0) == pytest.approx(WGS84_A_M * math.radians(1.0))
    assert distance_m(10.0, 20.0, 10.0, 20.0) == 0.0
    assert bearing_deg(10.0, 20.0, 10.0, 20.0) == 0.0
    # Across the antimeridian the short way round.
    assert distance_m(0.0, 179.5, 0.0, -179.5) == pytest.approx(WGS84_A_M * math.radians(1.0))
    assert bearing_deg(0.0, 179.5, 0.0, -179.5) == pytest.approx(90.0)
    assert bearing_deg(52.0, 17.0, 51.0, 17.0) == pytest.approx(180.0)
    with pytest.raises(ValueError, match="antipodal"):
        distance_m(0.0, 0.0, 0.5, 179.7)
    with pytest.raises(ValueError, match="latitude"):
        distance_m(91.0, 0.0, 0.0, 0.0)


def test_plane_across_antimeridian() -> None:
    home = Home(-17.0, 179.999, 0.0)
    lat, lon, _ = nwu_to_geodetic(home, (0.0, -1000.0, 0.0))  # 1 km east
    assert -180.0 <= lon < -179.98
    assert geodetic_to_nwu(home, lat, lon, 0.0) == pytest.approx((0.0, -1000.0, 0.0), abs=1e-6)


def test_parse_home() -> None:
    assert parse_home("52.4030,16.9510,60,0") == DEFAULT_HOME
    home = parse_home(" -35.363, 149.165 , 584.0, -90 ")
    assert home == Home(-35.363, 149.165, 584.0, 270.0)
    assert home.heading_deg == 270.0
    assert DEFAULT_HOME == Home(52.4030, 16.9510, 60.0, 0.0)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("52.4,16.9,60", "4 comma-separated"),
        ("52.4,16.9,60,0,1", "4 comma-separated"),
        ("", "4 comma-separated"),
        ("north,16.9,60,0", "LAT is not a number"),
        ("52.4,,60,0", "LON is not a number"),
        ("52.4,16.9,nan,0", "ALT must be finite"),
        ("52.4,16.9,60,inf", "HDG must be finite"),
        ("90.5,16.9,60,0", "latitude"),
        ("-91,16.9,60,0", "latitude"),
        ("52.4,180.01,60,0", "longitude"),
        ("52.4,-181,60,0", "longitude"),
        ("52.4,16.9,12000,0", "altitude"),
        ("52.4,16.9,-600,0", "altitude"),
    ],
)
def test_parse_home_errors(text: str, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        parse_home(text)


def test_parse_home_rejects_non_text(refused) -> None:
    with refused("text"):
        parse_home(None)  # type: ignore[arg-type]


def test_plane_refused_at_the_poles() -> None:
    pole = Home(90.0, 0.0, 0.0)  # a valid home, but no local plane there
    with pytest.raises(ValueError, match="pole"):
        nwu_to_geodetic(pole, (1.0, 0.0, 0.0))
    with pytest.raises(ValueError, match="finite"):
        nwu_to_geodetic(DEFAULT_HOME, (math.nan, 0.0, 0.0))
    with pytest.raises(ValueError, match="latitude"):
        geodetic_to_nwu(DEFAULT_HOME, 100.0, 0.0, 0.0)
