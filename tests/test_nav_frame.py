"""The navigation frame: origin and home, and lat/lon <-> local NED on the firmware's plane."""

from __future__ import annotations

import pytest

from firmware_emul.estimation.position import local_tangent_plane
from firmware_emul.nav_frame import NavFrame

LAT0, LON0 = 52.4030, 16.9510


def test_to_latlon_inverts_to_local_within_its_two_steps() -> None:
    frame = NavFrame()
    frame.set_origin(LAT0, LON0, 60.0)
    assert frame.to_latlon(0.0, 0.0) == (LAT0, LON0)
    for north, east in ((100.0, -250.0), (-3000.0, 1500.0)):
        lat, lon = frame.to_latlon(north, east)
        error = 2e-5 * max(abs(north), abs(east))  # [m]: 2 cm per km from the origin
        assert frame.to_local(lat, lon) == pytest.approx((north, east), abs=error)
    assert frame.to_local(LAT0 + 0.001, LON0) == local_tangent_plane(LAT0 + 0.001, LON0,
                                                                     LAT0, LON0)


def test_home_is_placed_on_the_plane_whichever_comes_first() -> None:
    home_first = NavFrame()
    home_first.set_home(LAT0 + 0.001, LON0, 70.0)
    assert home_first.home_ne == (0.0, 0.0) and home_first.home_msl == 70.0
    home_first.set_origin(LAT0, LON0, 60.0)
    origin_first = NavFrame()
    origin_first.set_origin(LAT0, LON0, 60.0)
    origin_first.set_home(LAT0 + 0.001, LON0, 70.0)
    assert home_first.home_ne == origin_first.home_ne
    assert home_first.home_ne[0] == pytest.approx(111.3, abs=0.2)


def test_the_baro_zero_moves_only_with_a_home_where_the_baro_reads_zero() -> None:
    frame = NavFrame()
    frame.set_home(LAT0, LON0, 60.0, baro_zero=True)
    frame.set_home(LAT0, LON0, 80.0)  # DO_SET_HOME elsewhere: altitudes keep their zero
    assert frame.zero_msl == 60.0 and frame.home_msl == 80.0
