"""The firmware's clock: simulated time in integer microseconds, never wall-clock time."""

from __future__ import annotations


class SimClock:
    """Monotonic simulated time [us].

    The firmware's main loop advances it to the time stamp of each sensor frame it receives
    from the physics (lockstep); chips and drivers only read it.
    """

    __slots__ = ("_now_us",)

    def __init__(self, start_us: int = 0) -> None:
        if not isinstance(start_us, int) or start_us < 0:
            raise ValueError(f"clock start time must be a non-negative int [us], got {start_us!r}")
        self._now_us = start_us

    def now_us(self) -> int:
        """Current simulated time [us]."""
        return self._now_us

    def advance_to(self, t_us: int) -> None:
        """Move the clock to ``t_us`` [us]; simulated time never runs backwards."""
        if t_us < self._now_us:
            raise ValueError(f"simulated time cannot go back: {t_us} us < now {self._now_us} us")
        self._now_us = int(t_us)
