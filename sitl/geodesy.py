"""Geodesy for the GPS model: the home position, the local plane around it, and WGS-84
distance and bearing.

The world is flat: positions are NWU offsets [m] from home (paper frame EF, x north,
y west, z up). They map to WGS-84 latitude/longitude by the radii of curvature of the
ellipsoid at home (a local tangent plane, linear in both directions):

    lat = lat0 + x / (M0 + h0)                     M0 = a (1 - e^2) / (1 - e^2 sin^2 lat0)^1.5
    lon = lon0 - y / ((N0 + h0) cos lat0)          N0 = a / sqrt(1 - e^2 sin^2 lat0)
    alt = h0 + z

with h0 the home altitude (MSL is used for the ellipsoidal height; the geoid undulation of
tens of metres changes the radii by 1e-5). The round trip is exact to rounding. Against the
true ellipsoid, the geodesic distance from home is kept to about 1e-5 of the offset; the
direction is not: an offset d due east lies on home's parallel, while the geodesic leaving
home due east curves towards the equator, so the fix sits d^2 tan(lat0) / (2 R) off the
geodesic of the same length and initial direction. At Poznan (52.4 N) that is 0.10 m at
1 km, 0.41 m at 2 km and 2.5 m at 5 km (measured; docs/sensors.md). Altitude is height above
home along the flat world's vertical, so GPS altitude stays consistent with the barometer's
ISA altitude.

``distance_m`` and ``bearing_deg`` solve the inverse geodesic problem on the WGS-84
ellipsoid (Vincenty 1975), accurate to well under a millimetre.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

Vec3 = tuple[float, float, float]

WGS84_A_M = 6378137.0
"""WGS-84 semi-major axis [m]."""
WGS84_F = 1.0 / 298.257223563
"""WGS-84 flattening [-]."""
WGS84_B_M = WGS84_A_M * (1.0 - WGS84_F)
"""WGS-84 semi-minor axis [m]."""
WGS84_E2 = WGS84_F * (2.0 - WGS84_F)
"""WGS-84 first eccentricity squared [-]."""

POLAR_LIMIT_DEG = 89.5
"""The local plane is refused for a home closer to a pole than this latitude [deg]: the
east scale 1 / cos(lat) runs away and longitudes fold over the pole."""

ALT_MSL_RANGE_M = (-500.0, 11000.0)
"""Accepted home altitudes [m MSL]: from below the Dead Sea shore to the top of the ISA
troposphere."""


def _wrap_180(angle_deg: float) -> float:
    """Wrap an angle to [-180, 180) [deg]."""
    return (angle_deg + 180.0) % 360.0 - 180.0


def _check_lat_lon(where: str, lat_deg: float, lon_deg: float) -> None:
    if not (isinstance(lat_deg, (int, float)) and math.isfinite(lat_deg)
            and -90.0 <= lat_deg <= 90.0):
        raise ValueError(f"{where}: latitude must be in [-90, 90] deg, got {lat_deg!r}")
    if not (isinstance(lon_deg, (int, float)) and math.isfinite(lon_deg)
            and -180.0 <= lon_deg <= 180.0):
        raise ValueError(f"{where}: longitude must be in [-180, 180] deg, got {lon_deg!r}")


@dataclass(frozen=True)
class Home:
    """Where the vehicle starts.

    Attributes:
        lat_deg: WGS-84 latitude [deg], in [-90, 90], north positive.
        lon_deg: WGS-84 longitude [deg], in [-180, 180], east positive.
        alt_msl_m: altitude of the ground at home [m above mean sea level], in
            ALT_MSL_RANGE_M.
        heading_deg: compass heading the vehicle faces at start [deg, 0 = north, 90 = east];
            any finite value, stored wrapped to [0, 360). The world applies it; this module
            only carries it.
    """

    lat_deg: float
    lon_deg: float
    alt_msl_m: float
    heading_deg: float = 0.0

    def __reduce__(self) -> tuple[type[Home], tuple[float, float, float, float]]:
        """Pickled as its constructor call (a sweep sends it to its workers): compiled, a
        frozen record cannot be restored field by field."""
        return Home, (self.lat_deg, self.lon_deg, self.alt_msl_m, self.heading_deg)

    def __post_init__(self) -> None:
        _check_lat_lon("Home", self.lat_deg, self.lon_deg)
        low, high = ALT_MSL_RANGE_M
        if not (isinstance(self.alt_msl_m, (int, float)) and math.isfinite(self.alt_msl_m)
                and low <= self.alt_msl_m <= high):
            raise ValueError(
                f"Home: altitude must be in [{low}, {high}] m MSL, got {self.alt_msl_m!r}"
            )
        if not (isinstance(self.heading_deg, (int, float)) and math.isfinite(self.heading_deg)):
            raise ValueError(f"Home: heading must be a finite number of degrees, "
                             f"got {self.heading_deg!r}")
        object.__setattr__(self, "lat_deg", float(self.lat_deg))
        object.__setattr__(self, "lon_deg", float(self.lon_deg))
        object.__setattr__(self, "alt_msl_m", float(self.alt_msl_m))
        object.__setattr__(self, "heading_deg", float(self.heading_deg) % 360.0)


DEFAULT_HOME = Home(52.4030, 16.9510, 60.0, 0.0)
"""The paper's lab: Poznan University of Technology, Piotrowo campus, 60 m MSL, facing north."""


def meridian_radius_m(lat_deg: float) -> float:
    """WGS-84 meridian radius of curvature M at ``lat_deg`` [m] (metres north per radian)."""
    s = math.sin(math.radians(lat_deg))
    return WGS84_A_M * (1.0 - WGS84_E2) / (1.0 - WGS84_E2 * s * s) ** 1.5


def prime_vertical_radius_m(lat_deg: float) -> float:
    """WGS-84 prime-vertical radius of curvature N at ``lat_deg`` [m]; metres east per radian
    of longitude are N cos(lat)."""
    s = math.sin(math.radians(lat_deg))
    return WGS84_A_M / math.sqrt(1.0 - WGS84_E2 * s * s)


def _plane_scales(home: Home) -> tuple[float, float]:
    """Metres per degree north and per degree east of the local plane at home."""
    if abs(home.lat_deg) > POLAR_LIMIT_DEG:
        raise ValueError(
            f"local plane: home latitude {home.lat_deg!r} deg is within "
            f"{90.0 - POLAR_LIMIT_DEG} deg of a pole, where the plane is undefined"
        )
    m_per_deg_north = math.radians(meridian_radius_m(home.lat_deg) + home.alt_msl_m)
    m_per_deg_east = math.radians(
        (prime_vertical_radius_m(home.lat_deg) + home.alt_msl_m)
        * math.cos(math.radians(home.lat_deg))
    )
    return m_per_deg_north, m_per_deg_east


def nwu_to_geodetic(home: Home, p_nwu: Vec3) -> tuple[float, float, float]:
    """Local offset from home ``p_nwu`` [m, NWU] -> (lat [deg], lon [deg], alt [m MSL]).

    Longitude is wrapped to [-180, 180). Raises ValueError for a non-finite offset or a home
    within POLAR_LIMIT_DEG of a pole.
    """
    x, y, z = p_nwu
    if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(z)):
        raise ValueError(f"nwu_to_geodetic: offset must be finite, got {p_nwu!r}")
    m_per_deg_north, m_per_deg_east = _plane_scales(home)
    lat = home.lat_deg + x / m_per_deg_north
    lon = _wrap_180(home.lon_deg - y / m_per_deg_east)
    return lat, lon, home.alt_msl_m + z


def geodetic_to_nwu(home: Home, lat_deg: float, lon_deg: float, alt_msl_m: float) -> Vec3:
    """(lat [deg], lon [deg], alt [m MSL]) -> local offset from home [m, NWU].

    The longitude difference is taken the short way round (across the antimeridian if need
    be). The inverse of :func:`nwu_to_geodetic`.
    """
    _check_lat_lon("geodetic_to_nwu", lat_deg, lon_deg)
    if not math.isfinite(alt_msl_m):
        raise ValueError(f"geodetic_to_nwu: altitude must be finite, got {alt_msl_m!r}")
    m_per_deg_north, m_per_deg_east = _plane_scales(home)
    north = (lat_deg - home.lat_deg) * m_per_deg_north
    east = _wrap_180(lon_deg - home.lon_deg) * m_per_deg_east
    return (north, -east, alt_msl_m - home.alt_msl_m)


def _vincenty_inverse(
    lat1_deg: float, lon1_deg: float, lat2_deg: float, lon2_deg: float
) -> tuple[float, float]:
    """Geodesic distance [m] and initial azimuth [rad] from point 1 to point 2 on WGS-84
    (T. Vincenty, Survey Review 23(176), 1975)."""
    _check_lat_lon("distance/bearing", lat1_deg, lon1_deg)
    _check_lat_lon("distance/bearing", lat2_deg, lon2_deg)
    f = WGS84_F
    u1 = math.atan((1.0 - f) * math.tan(math.radians(lat1_deg)))
    u2 = math.atan((1.0 - f) * math.tan(math.radians(lat2_deg)))
    big_l = math.radians(_wrap_180(lon2_deg - lon1_deg))
    sin_u1, cos_u1 = math.sin(u1), math.cos(u1)
    sin_u2, cos_u2 = math.sin(u2), math.cos(u2)
    lam = big_l
    for _ in range(200):
        sin_lam, cos_lam = math.sin(lam), math.cos(lam)
        sin_sigma = math.hypot(cos_u2 * sin_lam, cos_u1 * sin_u2 - sin_u1 * cos_u2 * cos_lam)
        if sin_sigma == 0.0:
            return 0.0, 0.0  # coincident points
        cos_sigma = sin_u1 * sin_u2 + cos_u1 * cos_u2 * cos_lam
        sigma = math.atan2(sin_sigma, cos_sigma)
        sin_alpha = cos_u1 * cos_u2 * sin_lam / sin_sigma
        cos2_alpha = 1.0 - sin_alpha * sin_alpha
        # On the equator cos2_alpha = 0 and the term below vanishes.
        cos_2sigma_m = cos_sigma - 2.0 * sin_u1 * sin_u2 / cos2_alpha if cos2_alpha else 0.0
        c = f / 16.0 * cos2_alpha * (4.0 + f * (4.0 - 3.0 * cos2_alpha))
        lam_prev = lam
        lam = big_l + (1.0 - c) * f * sin_alpha * (
            sigma + c * sin_sigma * (cos_2sigma_m + c * cos_sigma * (
                -1.0 + 2.0 * cos_2sigma_m * cos_2sigma_m))
        )
        if abs(lam - lam_prev) < 1e-12:
            break
    else:
        raise ValueError(
            "distance/bearing: the geodesic did not converge for nearly antipodal points "
            f"({lat1_deg!r}, {lon1_deg!r}) and ({lat2_deg!r}, {lon2_deg!r})"
        )
    u_sq = cos2_alpha * (WGS84_A_M**2 - WGS84_B_M**2) / WGS84_B_M**2
    big_a = 1.0 + u_sq / 16384.0 * (4096.0 + u_sq * (-768.0 + u_sq * (320.0 - 175.0 * u_sq)))
    big_b = u_sq / 1024.0 * (256.0 + u_sq * (-128.0 + u_sq * (74.0 - 47.0 * u_sq)))
    delta_sigma = big_b * sin_sigma * (
        cos_2sigma_m + big_b / 4.0 * (
            cos_sigma * (-1.0 + 2.0 * cos_2sigma_m**2)
            - big_b / 6.0 * cos_2sigma_m * (-3.0 + 4.0 * sin_sigma**2)
            * (-3.0 + 4.0 * cos_2sigma_m**2)
        )
    )
    distance = WGS84_B_M * big_a * (sigma - delta_sigma)
    azimuth = math.atan2(cos_u2 * math.sin(lam), cos_u1 * sin_u2 - sin_u1 * cos_u2 * math.cos(lam))
    return distance, azimuth


def distance_m(lat1_deg: float, lon1_deg: float, lat2_deg: float, lon2_deg: float) -> float:
    """Geodesic distance between two WGS-84 points [m] (heights ignored)."""
    return _vincenty_inverse(lat1_deg, lon1_deg, lat2_deg, lon2_deg)[0]


def bearing_deg(lat1_deg: float, lon1_deg: float, lat2_deg: float, lon2_deg: float) -> float:
    """Initial bearing of the geodesic from point 1 to point 2 [deg, 0 = north, clockwise,
    in [0, 360)]; 0 for coincident points."""
    return math.degrees(_vincenty_inverse(lat1_deg, lon1_deg, lat2_deg, lon2_deg)[1]) % 360.0


def parse_home(text: str) -> Home:
    """Parse ``"LAT,LON,ALT,HDG"`` (degrees, degrees, metres MSL, degrees) into a Home.

    Whitespace around the fields is allowed. Raises ValueError naming the problem for a
    wrong number of fields, a field that is not a finite number, or a value out of range.
    """
    if not isinstance(text, str):
        raise ValueError(f"home must be text 'LAT,LON,ALT,HDG', got {text!r}")
    fields = text.split(",")
    if len(fields) != 4:
        raise ValueError(
            f"home must be 'LAT,LON,ALT,HDG' (4 comma-separated numbers), got {text!r} "
            f"with {len(fields)} field(s)"
        )
    values = []
    for name, field in zip(("LAT", "LON", "ALT", "HDG"), fields, strict=True):
        try:
            value = float(field)
        except ValueError:
            raise ValueError(
                f"home {name} is not a number: {field.strip()!r} in {text!r}"
            ) from None
        if not math.isfinite(value):
            raise ValueError(f"home {name} must be finite, got {field.strip()!r} in {text!r}")
        values.append(value)
    lat, lon, alt, heading = values
    return Home(lat, lon, alt, heading)
