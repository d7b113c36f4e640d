"""Scheduled external disturbances: force and torque pulses in the body frame BF (FLU).

They play the part of the "external disturbance" of the paper's figs 5-7: a push or a twist
applied for a while, then removed, to watch the controller recover. An ``Impulse`` is a
constant force [N] and torque [N m] in BF applied over [start, start + duration) (start
inclusive, end exclusive); its impulse is force x duration [N s]. Overlapping impulses add.
"""

from __future__ import annotations

import math
from bisect import bisect_right
from collections.abc import Iterable
from dataclasses import dataclass

from sitl.frames import Vec3

_ZERO: Vec3 = (0.0, 0.0, 0.0)


def _finite_vec3(name: str, value: Vec3) -> Vec3:
    if len(value) != 3 or not all(math.isfinite(c) for c in value):
        raise ValueError(f"impulse {name} {value!r} is not 3 finite numbers")
    return (float(value[0]), float(value[1]), float(value[2]))


@dataclass(frozen=True, slots=True)
class Impulse:
    """A constant body-frame force and torque over [start_s, start_s + duration_s).

    ``start_s`` [s] >= 0, ``duration_s`` [s] > 0, ``force_n`` [N, BF FLU],
    ``torque_nm`` [N m, BF FLU, about the centre of mass].
    """

    start_s: float
    duration_s: float
    force_n: Vec3 = _ZERO
    torque_nm: Vec3 = _ZERO

    def __reduce__(self) -> tuple[type[Impulse], tuple[float, float, Vec3, Vec3]]:
        """Pickled as its constructor call (a sweep sends it to its workers): compiled, a
        frozen record cannot be restored field by field."""
        return Impulse, (self.start_s, self.duration_s, self.force_n, self.torque_nm)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.start_s) and self.start_s >= 0.0):
            raise ValueError(f"impulse start {self.start_s!r} s is not a finite number >= 0")
        if not (math.isfinite(self.duration_s) and self.duration_s > 0.0):
            raise ValueError(f"impulse duration {self.duration_s!r} s is not a finite number > 0")
        object.__setattr__(self, "force_n", _finite_vec3("force", self.force_n))
        object.__setattr__(self, "torque_nm", _finite_vec3("torque", self.torque_nm))

    @property
    def end_s(self) -> float:
        """End of the impulse [s] (exclusive)."""
        return self.start_s + self.duration_s


class DisturbanceSchedule:
    """The sum of a set of impulses as a function of time.

    The start and end times are sorted once into boundaries; between two boundaries the set
    of active impulses does not change, so each interval's summed force and torque is
    precomputed and ``at`` is one binary search.
    """

    def __init__(self, impulses: Iterable[Impulse] = ()) -> None:
        self.impulses: tuple[Impulse, ...] = tuple(sorted(impulses, key=lambda i: i.start_s))
        bounds = sorted({b for i in self.impulses for b in (i.start_s, i.end_s)})
        self._bounds = bounds
        # _loads[k] holds for t in [bounds[k - 1], bounds[k]); _loads[0] before the first
        loads: list[tuple[Vec3, Vec3]] = [(_ZERO, _ZERO)]
        for b in bounds:
            f = [0.0, 0.0, 0.0]
            m = [0.0, 0.0, 0.0]
            for imp in self.impulses:
                if imp.start_s <= b < imp.end_s:
                    for j in range(3):
                        f[j] += imp.force_n[j]
                        m[j] += imp.torque_nm[j]
            loads.append(((f[0], f[1], f[2]), (m[0], m[1], m[2])))
        self._loads = loads

    def at(self, t_s: float) -> tuple[Vec3, Vec3]:
        """(force [N], torque [N m]) in BF acting at time ``t_s`` [s]: the active impulses'
        sum, zeros when none is active."""
        if t_s != t_s:
            raise ValueError("disturbance time nan is not a number")
        return self._loads[bisect_right(self._bounds, t_s)]


def parse_impulse(text: str) -> Impulse:
    """``--impulse START,DURATION,FX,FY,FZ,TX,TY,TZ`` -> Impulse.

    START [s] >= 0, DURATION [s] > 0, force FX, FY, FZ [N] and torque TX, TY, TZ [N m] in
    the body frame BF (FLU: x forward, y left, z up). Example: "5,0.2,0,0,0,0.5,0,0" is a
    0.5 N m roll torque for 0.2 s starting at 5 s.
    """
    form = "START,DURATION,FX,FY,FZ,TX,TY,TZ"
    parts = [p.strip() for p in text.split(",")]
    if len(parts) != 8:
        raise ValueError(f"--impulse {text!r}: expected {form} (8 numbers), got {len(parts)}")
    values = []
    for p in parts:
        try:
            v = float(p)
        except ValueError:
            raise ValueError(f"--impulse {text!r}: {p!r} is not a number ({form})") from None
        if not math.isfinite(v):
            raise ValueError(f"--impulse {text!r}: {p!r} is not a finite number ({form})")
        values.append(v)
    if values[0] < 0.0:
        raise ValueError(f"--impulse {text!r}: start {values[0]:g} s is negative")
    if values[1] <= 0.0:
        raise ValueError(f"--impulse {text!r}: duration {values[1]:g} s is not > 0")
    return Impulse(
        values[0], values[1], (values[2], values[3], values[4]), (values[5], values[6], values[7])
    )
