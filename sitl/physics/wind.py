"""Wind: steady wind, Dryden turbulence (MIL-F-8785C low altitude), 1-cosine discrete gusts.

Frame: earth EF = NWU (x north, y west, z up). Every velocity here is the velocity of the air
relative to the earth [m/s]; the vehicle's air-relative velocity is its own velocity minus
this. Directions are where the wind blows FROM, degrees clockwise from north (ArduPilot's
SIM_WIND_DIR convention): a wind from 270 (west) blows towards the east, NWU y < 0.

The per-step calls (``DrydenTurbulence.step``, ``DiscreteGust.velocity``, ``WindField.step``)
are pure-Python scalar math, cheap enough for every 1 ms physics step.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from sitl.frames import Vec3

FT_M = 0.3048
"""One foot [m]."""
KNOT_MPS = 1852.0 / 3600.0
"""One knot [m/s]."""

TURBULENCE_W20_KT: dict[str, float] = {"light": 15.0, "moderate": 30.0, "severe": 45.0}
"""Named turbulence intensities: wind speed at 20 ft, W20 [kt] (MIL-F-8785C fig. 11)."""

H_MIN_FT = 10.0
"""Lowest altitude used in the Dryden scale formulas [ft]; lower altitudes are clamped."""
H_MAX_FT = 1000.0
"""Highest altitude of the low-altitude model [ft]; higher altitudes are clamped."""

_ZERO: Vec3 = (0.0, 0.0, 0.0)
_SQRT3 = math.sqrt(3.0)
_NOISE_BLOCK = 4096


def steady_wind(speed_mps: float, from_direction_deg: float, vertical_mps: float = 0.0) -> Vec3:
    """Steady wind velocity in NWU [m/s].

    ``speed_mps`` is the horizontal speed (>= 0), ``from_direction_deg`` where the wind comes
    from (clockwise from north), ``vertical_mps`` the vertical air velocity (+ up, updraft).
    north = -V cos(dir), east = -V sin(dir), so NWU = (-V cos(dir), V sin(dir), vertical).
    """
    for name, value in (
        ("speed", speed_mps),
        ("direction", from_direction_deg),
        ("vertical speed", vertical_mps),
    ):
        if not math.isfinite(value):
            raise ValueError(f"wind {name} {value!r} is not a finite number")
    if speed_mps < 0.0:
        raise ValueError(f"wind speed {speed_mps!r} m/s is negative")
    d = math.radians(from_direction_deg)
    return (-speed_mps * math.cos(d), speed_mps * math.sin(d), float(vertical_mps))


def turbulence_intensity(level: str | float) -> float:
    """W20, the wind speed at 20 ft that sets the turbulence intensity [m/s].

    ``level`` is "light" (15 kt), "moderate" (30 kt), "severe" (45 kt) as in MIL-F-8785C,
    or a number already in m/s (>= 0).
    """
    if isinstance(level, str):
        key = level.strip().lower()
        if key not in TURBULENCE_W20_KT:
            raise ValueError(
                f"turbulence level {level!r} is not one of {', '.join(TURBULENCE_W20_KT)}"
            )
        return TURBULENCE_W20_KT[key] * KNOT_MPS
    w20 = float(level)
    if not math.isfinite(w20) or w20 < 0.0:
        raise ValueError(f"turbulence intensity W20 {level!r} m/s is not a finite number >= 0")
    return w20


@dataclass(frozen=True, slots=True)
class DrydenScales:
    """Dryden turbulence scales at one altitude: standard deviations [m/s] of the
    longitudinal (u), lateral (v) and vertical (w) components and their scale lengths [m]
    (the L of MIL-F-8785C, in whose form L_v = L_u and L_w = h)."""

    sigma_u: float
    sigma_v: float
    sigma_w: float
    length_u_m: float
    length_v_m: float
    length_w_m: float


def dryden_scales(altitude_agl_m: float, intensity_w20_mps: float) -> DrydenScales:
    """MIL-F-8785C low-altitude scales (h in ft inside, clamped to [10, 1000] ft):

    L_w = h, L_u = L_v = h / (0.177 + 0.000823 h)^1.2,
    sigma_w = 0.1 W20, sigma_u = sigma_v = sigma_w / (0.177 + 0.000823 h)^0.4.
    """
    if not math.isfinite(altitude_agl_m):
        raise ValueError(f"turbulence altitude {altitude_agl_m!r} m is not a finite number")
    h_ft = min(max(altitude_agl_m / FT_M, H_MIN_FT), H_MAX_FT)
    k = 0.177 + 0.000823 * h_ft
    sigma_w = 0.1 * intensity_w20_mps
    sigma_uv = sigma_w / k**0.4
    length_uv = h_ft / k**1.2 * FT_M
    return DrydenScales(sigma_uv, sigma_uv, sigma_w, length_uv, length_uv, h_ft * FT_M)


class DrydenTurbulence:
    """Dryden continuous turbulence, MIL-F-8785C low altitude (MIL-HDBK-1797 form).

    Forming filters (T = L / V, white noise of unit intensity in):
        H_u(s) = sigma_u sqrt(2 L_u / (pi V)) / (1 + T_u s)
        H_v(s) = sigma_v sqrt(L_v / (pi V)) (1 + sqrt(3) T_v s) / (1 + T_v s)^2
        H_w(s) = sigma_w sqrt(L_w / (pi V)) (1 + sqrt(3) T_w s) / (1 + T_w s)^2
    (MIL-HDBK-1797 writes the last two with its half-lengths, 2 L_v = L_u and 2 L_w = h:
    the same filters.) Each second-order filter is realised as two cascaded unit-variance
    first-order lags z1, z2 with output sigma (sqrt(3) z1 + (1 - sqrt(3)) z2) / sqrt(2),
    and every lag is discretised exactly (zero-order-hold of the noise-free system and the
    exact covariance of the integrated white noise), so any dt gives the right statistics.
    The states are kept at unit variance, so a change of altitude or airspeed never makes
    the variance jump; the filters start in their stationary distribution.

    Airspeed: V = max(|airspeed|, ``min_airspeed_mps``) (1 m/s by default): in a hover the
    frozen turbulence pattern is taken to drift past the vehicle at 1 m/s rather than stop.
    The filter coefficients are recomputed when the clamped altitude or V has moved by more
    than ``retune_tolerance`` (relative, 1 % by default) since they were last computed.

    Axes: u along the horizontal mean wind (the direction it blows towards), v horizontal and
    90 deg to the left of u, w up. With a mean horizontal wind below 0.1 m/s, u is north.
    The normals are drawn from ``rng`` in blocks of 4096 steps x 5.
    """

    def __init__(
        self,
        intensity_w20_mps: str | float,
        rng: np.random.Generator,
        dt: float,
        *,
        min_airspeed_mps: float = 1.0,
        retune_tolerance: float = 0.01,
    ) -> None:
        self.intensity_w20_mps = turbulence_intensity(intensity_w20_mps)
        if not isinstance(rng, np.random.Generator):
            raise ValueError(f"rng must be a numpy.random.Generator, not {type(rng).__name__}")
        if not (math.isfinite(dt) and dt > 0.0):
            raise ValueError(f"turbulence time step dt {dt!r} s is not a finite number > 0")
        if not (math.isfinite(min_airspeed_mps) and min_airspeed_mps > 0.0):
            raise ValueError(f"min_airspeed_mps {min_airspeed_mps!r} is not a number > 0")
        if not (math.isfinite(retune_tolerance) and 0.0 <= retune_tolerance < 1.0):
            raise ValueError(f"retune_tolerance {retune_tolerance!r} is not in [0, 1)")
        self.dt = float(dt)
        self.min_airspeed_mps = float(min_airspeed_mps)
        self.retune_tolerance = float(retune_tolerance)
        self._rng = rng
        self._noise: list[list[float]] = []
        self._next = 0
        # stationary start: z1 ~ N(0, 1), z2 | z1 ~ N(z1 / 2, 1 / 4)
        n = rng.standard_normal(5).tolist()
        self._u = n[0]
        self._v1, self._v2 = n[1], 0.5 * n[1] + 0.5 * n[2]
        self._w1, self._w2 = n[3], 0.5 * n[3] + 0.5 * n[4]
        self._h_ft = -1.0
        self._speed = -1.0
        self._retune(H_MIN_FT, self.min_airspeed_mps)

    def _retune(self, h_ft: float, speed: float) -> None:
        """Recompute sigmas and discrete filter coefficients for altitude h_ft, airspeed V."""
        self._h_ft, self._speed = h_ft, speed
        scales = dryden_scales(h_ft * FT_M, self.intensity_w20_mps)
        self._sigma_u = scales.sigma_u
        self._gain_v = scales.sigma_v / math.sqrt(2.0)
        self._gain_w = scales.sigma_w / math.sqrt(2.0)
        e = math.exp(-self.dt * speed / scales.length_u_m)
        self._a_u, self._b_u = e, math.sqrt(-math.expm1(-2.0 * self.dt * speed / scales.length_u_m))
        self._coef_v = _second_order_coefficients(self.dt * speed / scales.length_v_m)
        self._coef_w = _second_order_coefficients(self.dt * speed / scales.length_w_m)

    def _refill(self) -> None:
        self._noise = self._rng.standard_normal((_NOISE_BLOCK, 5)).tolist()
        self._next = 0

    def step(self, altitude_agl_m: float, airspeed_mps: float, mean_wind_nwu: Vec3) -> Vec3:
        """Advance one dt and return the turbulence velocity in NWU [m/s].

        ``altitude_agl_m`` height above ground [m] (clamped to 10..1000 ft), ``airspeed_mps``
        the vehicle's speed relative to the air [m/s], ``mean_wind_nwu`` the mean wind [m/s]
        whose horizontal direction orients the u and v axes.
        """
        if not (math.isfinite(altitude_agl_m) and math.isfinite(airspeed_mps)):
            raise ValueError(
                f"turbulence step got altitude {altitude_agl_m!r} m, airspeed "
                f"{airspeed_mps!r} m/s: both must be finite"
            )
        h_ft = altitude_agl_m / FT_M
        h_ft = min(max(h_ft, H_MIN_FT), H_MAX_FT)
        speed = abs(airspeed_mps)
        if speed < self.min_airspeed_mps:
            speed = self.min_airspeed_mps
        tol = self.retune_tolerance
        if abs(h_ft - self._h_ft) > tol * self._h_ft or abs(speed - self._speed) > tol * (
            self._speed
        ):
            self._retune(h_ft, speed)

        if self._next >= len(self._noise):
            self._refill()
        n0, n1, n2, n3, n4 = self._noise[self._next]
        self._next += 1

        u = self._a_u * self._u + self._b_u * n0
        self._u = u
        e, re, l11, l21, l22 = self._coef_v
        v1 = e * self._v1 + l11 * n1
        v2 = re * self._v1 + e * self._v2 + l21 * n1 + l22 * n2
        self._v1, self._v2 = v1, v2
        e, re, l11, l21, l22 = self._coef_w
        w1 = e * self._w1 + l11 * n3
        w2 = re * self._w1 + e * self._w2 + l21 * n3 + l22 * n4
        self._w1, self._w2 = w1, w2

        gu = self._sigma_u * u
        gv = self._gain_v * (_SQRT3 * v1 + (1.0 - _SQRT3) * v2)
        gw = self._gain_w * (_SQRT3 * w1 + (1.0 - _SQRT3) * w2)

        mx, my = mean_wind_nwu[0], mean_wind_nwu[1]
        s = math.sqrt(mx * mx + my * my)
        if s < 0.1:
            return (gu, gv, gw)
        cx, cy = mx / s, my / s
        return (gu * cx - gv * cy, gu * cy + gv * cx, gw)


def _exp_tail(x: float, n: int) -> float:
    """e^-x * sum_{k >= n} x^k / k!, accurate for small x (no cancellation) [x >= 0]."""
    if x > 1.0:
        partial = sum(x**k / math.factorial(k) for k in range(n))
        return 1.0 - math.exp(-x) * partial
    term = x**n / math.factorial(n)
    total = 0.0
    k = n
    while term > 1e-17 * total or total == 0.0:
        total += term
        k += 1
        term *= x / k
        if term == 0.0:
            break
    return math.exp(-x) * total


def _second_order_coefficients(r: float) -> tuple[float, float, float, float, float]:
    """Exact discretisation of the cascade dz1 = (-z1 dt + sqrt(2T) dW) / T,
    dz2 = (z1 - z2) dt / T over one step, r = dt / T.

    Transition e^(A dt) = e^-r [[1, 0], [r, 1]]; noise covariance
    Q11 = 1 - e^-2r, Q12 = (1 - e^-2r (1 + 2r)) / 2, Q22 = (1 - e^-2r (1 + 2r + 2r^2)) / 2.
    Returns (e^-r, r e^-r, and the Cholesky factor L11, L21, L22 of Q).
    """
    e = math.exp(-r)
    q11 = -math.expm1(-2.0 * r)
    q12 = 0.5 * _exp_tail(2.0 * r, 2)
    q22 = 0.5 * _exp_tail(2.0 * r, 3)
    l11 = math.sqrt(q11)
    l21 = q12 / l11
    l22 = math.sqrt(max(q22 - l21 * l21, 0.0))
    return (e, r * e, l11, l21, l22)


@dataclass(frozen=True, slots=True)
class DiscreteGust:
    """The 1-cosine discrete gust (MIL-F-8785C 3.7.2), in time rather than distance:

    v(t) = A (1 - cos(2 pi (t - start) / duration)) / 2 for start <= t < start + duration,
    else 0. It rises from 0 to the amplitude A at the middle and back to 0 (the 8785C ramp
    of half-length d_m = duration / 2, then its mirror). ``start_s`` [s] >= 0,
    ``duration_s`` [s] > 0, ``amplitude_nwu`` the peak air velocity [m/s, NWU].
    """

    start_s: float
    duration_s: float
    amplitude_nwu: Vec3

    def __reduce__(self) -> tuple[type[DiscreteGust], tuple[float, float, Vec3]]:
        """Pickled as its constructor call (a sweep sends it to its workers): compiled, a
        frozen record cannot be restored field by field."""
        return DiscreteGust, (self.start_s, self.duration_s, self.amplitude_nwu)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.start_s) and self.start_s >= 0.0):
            raise ValueError(f"gust start {self.start_s!r} s is not a finite number >= 0")
        if not (math.isfinite(self.duration_s) and self.duration_s > 0.0):
            raise ValueError(f"gust duration {self.duration_s!r} s is not a finite number > 0")
        if len(self.amplitude_nwu) != 3 or not all(math.isfinite(a) for a in self.amplitude_nwu):
            raise ValueError(f"gust amplitude {self.amplitude_nwu!r} is not 3 finite numbers")
        object.__setattr__(self, "amplitude_nwu", tuple(float(a) for a in self.amplitude_nwu))

    @property
    def end_s(self) -> float:
        """End of the gust [s] (exclusive)."""
        return self.start_s + self.duration_s

    def velocity(self, t_s: float) -> Vec3:
        """Gust air velocity at time ``t_s`` [s], NWU [m/s]."""
        x = t_s - self.start_s
        if not 0.0 <= x < self.duration_s:  # also false for NaN
            return _ZERO
        f = 0.5 * (1.0 - math.cos(2.0 * math.pi * x / self.duration_s))
        a = self.amplitude_nwu
        return (a[0] * f, a[1] * f, a[2] * f)


class WindField:
    """Total air velocity over the earth: steady wind + discrete gusts + Dryden turbulence.

    ``steady_nwu`` the steady wind [m/s, NWU] (also the mean wind that orients the
    turbulence axes), ``turbulence`` a DrydenTurbulence or None, ``gusts`` DiscreteGusts
    (they add where they overlap). ``step`` must be called once per turbulence dt.
    """

    def __init__(
        self,
        steady_nwu: Vec3 = _ZERO,
        turbulence: DrydenTurbulence | None = None,
        gusts: Iterable[DiscreteGust] = (),
    ) -> None:
        if len(steady_nwu) != 3 or not all(math.isfinite(c) for c in steady_nwu):
            raise ValueError(f"steady wind {steady_nwu!r} is not 3 finite numbers [m/s]")
        self.steady_nwu: Vec3 = (float(steady_nwu[0]), float(steady_nwu[1]), float(steady_nwu[2]))
        self.turbulence = turbulence
        self.gusts: tuple[DiscreteGust, ...] = tuple(sorted(gusts, key=lambda g: g.start_s))
        self._last_gust_end = max((g.end_s for g in self.gusts), default=-math.inf)

    def step(self, t_s: float, altitude_agl_m: float, airspeed_mps: float) -> Vec3:
        """Advance one step and return the air velocity at time ``t_s`` [s] in NWU [m/s].

        ``altitude_agl_m`` [m] and ``airspeed_mps`` [m/s] feed the turbulence scales.
        """
        if not math.isfinite(t_s):
            raise ValueError(f"wind time {t_s!r} s is not a finite number")
        x, y, z = self.steady_nwu
        if t_s < self._last_gust_end:
            for g in self.gusts:
                if g.start_s > t_s:
                    break
                gx, gy, gz = g.velocity(t_s)
                x, y, z = x + gx, y + gy, z + gz
        if self.turbulence is not None:
            tx, ty, tz = self.turbulence.step(altitude_agl_m, airspeed_mps, self.steady_nwu)
            x, y, z = x + tx, y + ty, z + tz
        return (x, y, z)


# --- command-line text -------------------------------------------------------------------


def _numbers(flag: str, text: str, form: str, counts: tuple[int, ...]) -> list[float]:
    parts = [p.strip() for p in text.split(",")]
    if len(parts) not in counts:
        raise ValueError(
            f"{flag} {text!r}: expected {form} ({' or '.join(map(str, counts))} numbers), "
            f"got {len(parts)} field(s)"
        )
    values = []
    for p in parts:
        try:
            v = float(p)
        except ValueError:
            raise ValueError(f"{flag} {text!r}: {p!r} is not a number ({form})") from None
        if not math.isfinite(v):
            raise ValueError(f"{flag} {text!r}: {p!r} is not a finite number ({form})")
        values.append(v)
    return values


def _check_direction(flag: str, text: str, direction: float) -> None:
    if not 0.0 <= direction <= 360.0:
        raise ValueError(f"{flag} {text!r}: direction {direction:g} deg is not in [0, 360]")


def parse_wind(text: str) -> Vec3:
    """``--wind SPEED,FROM_DEG[,VERTICAL]`` -> steady wind NWU [m/s].

    SPEED [m/s] >= 0, FROM_DEG in [0, 360] (where the wind comes from, clockwise from
    north), VERTICAL [m/s] (+ up). Example: "5,270" is 5 m/s from the west.
    """
    form = "SPEED,FROM_DEG[,VERTICAL]"
    values = _numbers("--wind", text, form, (2, 3))
    if values[0] < 0.0:
        raise ValueError(f"--wind {text!r}: speed {values[0]:g} m/s is negative")
    _check_direction("--wind", text, values[1])
    return steady_wind(*values)


def parse_turbulence(text: str) -> float:
    """``--turbulence light|moderate|severe|W20`` -> W20 [m/s] (a number is W20 in m/s)."""
    key = text.strip().lower()
    if key in TURBULENCE_W20_KT:
        return turbulence_intensity(key)
    try:
        w20 = float(key)
    except ValueError:
        raise ValueError(
            f"--turbulence {text!r}: expected light, moderate, severe or W20 in m/s"
        ) from None
    if not math.isfinite(w20) or w20 < 0.0:
        raise ValueError(f"--turbulence {text!r}: W20 must be a finite number >= 0 m/s")
    return w20


def parse_gust(text: str) -> DiscreteGust:
    """``--gust START,DURATION,SPEED,FROM_DEG[,VERTICAL]`` -> DiscreteGust.

    START [s] >= 0, DURATION [s] > 0, SPEED [m/s] >= 0 the peak horizontal speed, FROM_DEG in
    [0, 360] where it comes from, VERTICAL [m/s] the peak vertical speed (+ up).
    """
    form = "START,DURATION,SPEED,FROM_DEG[,VERTICAL]"
    values = _numbers("--gust", text, form, (4, 5))
    start, duration, speed, direction = values[:4]
    if start < 0.0:
        raise ValueError(f"--gust {text!r}: start {start:g} s is negative")
    if duration <= 0.0:
        raise ValueError(f"--gust {text!r}: duration {duration:g} s is not > 0")
    if speed < 0.0:
        raise ValueError(f"--gust {text!r}: speed {speed:g} m/s is negative")
    _check_direction("--gust", text, direction)
    vertical = values[4] if len(values) == 5 else 0.0
    return DiscreteGust(start, duration, steady_wind(speed, direction, vertical))
