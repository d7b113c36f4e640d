"""How a link end waits for its peer: poll for a moment, then sleep.

In a lockstep run at ``--speedup max`` the answer to a frame comes back within about a
hundred microseconds, less than it takes the kernel to put a sleeping process to sleep and
wake it again (measured on loopback UDP: about 80 us per blocking round trip against about
10 us polling). So a waiting end first polls, yielding the core between polls so that a
third process (a GCS) still runs, and only then sleeps. Polling is worth it only when the
peer answers quickly: at ``--speedup 1`` the firmware waits most of every 2 ms exchange for
the paced physics, and polling would burn a quarter of a core for nothing. The rule: a wait
polls first only if the previous wait was over within the polling window.

Wall-clock time decides only how a process waits, never what it computes.
"""

from __future__ import annotations

DEFAULT_SPIN_S = 0.0005  #: wall time a waiting end polls before it sleeps [s]


def check_spin_s(value: float) -> float:
    """``value`` as the polling window [s]; ValueError unless a finite number >= 0."""
    if not (isinstance(value, (int, float)) and 0.0 <= value < float("inf")):
        raise ValueError(f"spin_s must be a finite number of seconds >= 0, got {value!r}")
    return float(value)


class SpinPolicy:
    """Whether the next wait polls first, learnt from how long the last one took.

    Args:
        spin_s: the polling window [s, wall] (0: never poll, sleep at once).
    """

    def __init__(self, spin_s: float = DEFAULT_SPIN_S) -> None:
        self.spin_s = check_spin_s(spin_s)
        self._poll_next = self.spin_s > 0.0

    def spin_end(self, now: float) -> float:
        """Until when [s, monotonic] a wait that starts at ``now`` polls (``now``: at once
        to sleep)."""
        return now + self.spin_s if self._poll_next else now

    def waited(self, seconds: float) -> None:
        """Record how long [s, wall] a wait took until its message came."""
        self._poll_next = 0.0 < self.spin_s and seconds <= self.spin_s
