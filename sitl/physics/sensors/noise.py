"""Noise building blocks shared by every sensor model.

Every random draw of the sensor physics comes from one ``numpy.random.Generator`` that the
world seeds from ``--seed`` and passes in; :class:`GaussianStream` turns it into cheap scalar
draws for the 1 kHz physics step. :class:`DriftingBias` is the three-part error used by most
sensors: a turn-on bias drawn once, plus a random walk (the bias drift).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable

import numpy as np


class GaussianStream:
    """Standard normal draws, one Python float at a time, refilled in blocks.

    ``next()`` returns one draw from N(0, 1) as a Python float; the generator is asked for
    ``block`` numbers at a time with ``rng.standard_normal(block)``. ``next`` is the bound
    ``__next__`` of an iterator over the blocks (about 50 ns a call, half the cost of a
    Python method). For the same generator state and the same sequence of calls the stream
    is bit-for-bit reproducible.
    """

    __slots__ = ("next", "block")

    def __init__(self, rng: np.random.Generator, block: int = 4096) -> None:
        if not isinstance(rng, np.random.Generator):
            raise ValueError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
        if isinstance(block, bool) or not isinstance(block, int) or block < 1:
            raise ValueError(f"block must be a positive int, got {block!r}")
        self.block = block
        blocks = iter(lambda: rng.standard_normal(block).tolist(), None)
        self.next: Callable[[], float] = itertools.chain.from_iterable(blocks).__next__


class DriftingBias:
    """A scalar bias: a turn-on value drawn once from N(0, turn_on_sigma^2), then a random
    walk whose variance grows by ``drift_density**2`` per second.

    ``drift_density`` has the sensor's unit per sqrt(second) (e.g. rad/s/sqrt(s)); the bias
    after a time T has drifted by a zero-mean Gaussian of standard deviation
    ``drift_density * sqrt(T)``. Either term is switched off by setting it to 0 (then no
    random number is drawn for it).
    """

    __slots__ = ("value", "_drift_density", "_noise")

    def __init__(self, turn_on_sigma: float, drift_density: float, noise: GaussianStream) -> None:
        check_finite_nonnegative(
            "DriftingBias", turn_on_sigma=turn_on_sigma, drift_density=drift_density
        )
        self.value = turn_on_sigma * noise.next() if turn_on_sigma > 0.0 else 0.0
        self._drift_density = drift_density
        self._noise = noise

    def advance(self, dt_s: float) -> float:
        """Advance the random walk by ``dt_s`` seconds (>= 0) and return the new bias."""
        if self._drift_density > 0.0 and dt_s > 0.0:
            self.value += self._drift_density * math.sqrt(dt_s) * self._noise.next()
        return self.value


def check_finite_nonnegative(owner: str, **values: float) -> None:
    """Raise ValueError unless every named parameter of ``owner`` is finite and >= 0."""
    for name, value in values.items():
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0.0):
            raise ValueError(f"{owner}.{name} must be a finite number >= 0, got {value!r}")


def check_rate(owner: str, rate_hz: float, low: float, high: float) -> None:
    """Raise ValueError unless ``rate_hz`` is a finite number in [low, high] Hz."""
    if not (
        isinstance(rate_hz, (int, float)) and math.isfinite(rate_hz) and low <= rate_hz <= high
    ):
        raise ValueError(f"{owner}.rate_hz must be in [{low}, {high}] Hz, got {rate_hz!r}")


class SampleClock:
    """Checks that sample times never go backwards and gives the step since the last one."""

    __slots__ = ("_owner", "_last_t_us")

    def __init__(self, owner: str) -> None:
        self._owner = owner
        self._last_t_us: int | None = None

    def step_s(self, t_us: int) -> float:
        """Seconds since the previous sample (0 for the first one); ValueError if t_us is not
        an int or is earlier than the previous sample time."""
        if type(t_us) is not int:
            raise ValueError(f"{self._owner}: t_us must be an int [us], got {t_us!r}")
        last = self._last_t_us
        if last is None:
            self._last_t_us = t_us
            return 0.0
        if t_us < last:
            raise ValueError(
                f"{self._owner}: sample time went backwards: t_us={t_us} after {last}"
            )
        self._last_t_us = t_us
        return (t_us - last) * 1e-6
