"""The firmware's navigation frame: the EKF origin, home, and the conversions between
latitude/longitude and the local NED plane every position of the firmware is on.

One owner for the navigator, the commands, the fence and the telemetry:

- the origin (lat, lon [deg], alt MSL [m]) is the first 3D GPS fix, as ArduPilot's EKF origin;
  it never moves afterwards (local positions are north/east [m] from it);
- home (lat, lon [deg], alt MSL [m]) is set at the first fix and at arming, or by DO_SET_HOME;
  altitudes of the mode logic are above home;
- ``zero_msl`` is the altitude above the sea [m] where the baro altitude is 0 (the first home,
  and every arming: the baro is zeroed there).

The plane is the firmware's own (``estimation.position.local_tangent_plane``, the one its
position filter uses), not ``sitl.geodesy``'s: a flight controller has its own geodesy, and the
two differ in the last bits of the floating-point arithmetic, so sharing one would change the
flights' bytes.
"""

from __future__ import annotations

import math

from firmware_emul.estimation.position import local_tangent_plane

LatLonAlt = tuple[float, float, float]


class NavFrame:
    """The origin, home and the lat/lon <-> local NED conversions (see the module docstring).
    A fresh frame (at boot) has neither."""

    def __init__(self) -> None:
        self.origin: LatLonAlt | None = None
        self.home: LatLonAlt | None = None
        #: altitude above the sea where the baro altitude is 0 [m]
        self.zero_msl = 0.0
        #: home on the origin's plane, north/east [m] ((0, 0) until both exist)
        self.home_ne: tuple[float, float] = (0.0, 0.0)

    @property
    def home_msl(self) -> float | None:
        """Home's altitude above the sea [m] (None until home is set)."""
        return self.home[2] if self.home is not None else None

    def set_origin(self, lat_deg: float, lon_deg: float, alt_msl_m: float) -> None:
        """The EKF origin (once, at the first 3D fix); a home set before it is placed now."""
        self.origin = (lat_deg, lon_deg, alt_msl_m)
        if self.home is not None:
            self.home_ne = self.to_local(self.home[0], self.home[1])

    def set_home(self, lat_deg: float, lon_deg: float, alt_msl_m: float,
                 baro_zero: bool = False) -> None:
        """Home here [deg, deg, m MSL]; ``baro_zero`` when the baro altitude is zero there (the
        first fix on the ground, arming), so home is also where altitudes start."""
        self.home = (lat_deg, lon_deg, alt_msl_m)
        if baro_zero:
            self.zero_msl = alt_msl_m
        if self.origin is not None:
            self.home_ne = self.to_local(lat_deg, lon_deg)

    def to_local(self, lat_deg: float, lon_deg: float) -> tuple[float, float]:
        """(north, east) [m] of a point [deg] from the origin (which must exist)."""
        assert self.origin is not None, "no origin yet"
        return local_tangent_plane(lat_deg, lon_deg, self.origin[0], self.origin[1])

    def to_latlon(self, north: float, east: float) -> tuple[float, float]:
        """(lat, lon) [deg] of the point north/east [m] of the origin (which must exist): the
        inverse of ``to_local`` by two Newton steps (``to_local`` of the result is within
        about 2 cm per km of the distance from the origin)."""
        assert self.origin is not None, "no origin yet"
        lat0, lon0 = self.origin[0], self.origin[1]
        lat, lon = lat0, lon0
        for _ in range(2):
            n, e = local_tangent_plane(lat, lon, lat0, lon0)
            k_lat = 1.0 / 111_132.954  # deg per metre, refined by the Newton step below
            k_lon = k_lat / max(1e-6, math.cos(math.radians(lat0)))
            lat += (north - n) * k_lat
            lon += (east - e) * k_lon
        return lat, lon
