"""A cooperative scheduler in simulated time: every task runs at its own period.

Semantics (deterministic, independent of machine load):

- ``add_task(name, period_us, fn)`` makes the task due one period after the current clock
  time, then every ``period_us`` after that.
- ``run_until(t_us)`` moves the clock to ``t_us`` and runs, once each, every task whose next
  due time is ``<= t_us``, in order of due time; equal due times run in registration order.
  A task sees ``clock.now_us() == t_us`` (as real firmware reads the time at which it really
  runs, not the time at which it was due).
- A task runs at most once per ``run_until`` call. If, after it ran, its next slot is still not
  in the future (``run_until`` was called less often than the task's period), the missed slots
  are skipped, not run in a burst, and counted as overruns; the task is re-aligned to its
  period grid. This is ArduPilot's behaviour for a task the loop cannot keep up with.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from firmware_emul.hal.clock import SimClock


@dataclass(frozen=True, slots=True)
class TaskStats:
    """A snapshot of one task's counters: runs, skipped slots, worst lateness [us]."""

    name: str
    period_us: int
    runs: int
    overruns: int
    max_late_us: int
    next_due_us: int


class _Task:
    __slots__ = ("name", "period_us", "fn", "next_due_us", "runs", "overruns", "max_late_us",
                 "order")

    def __init__(self, name: str, period_us: int, fn: Callable[[], object], due_us: int,
                 order: int) -> None:
        self.name = name
        self.period_us = period_us
        self.fn = fn
        self.next_due_us = due_us
        self.runs = 0
        self.overruns = 0
        self.max_late_us = 0
        self.order = order


class Scheduler:
    """Runs registered tasks at their own periods in simulated time (see module docstring)."""

    __slots__ = ("clock", "_tasks", "_names", "_earliest_due_us")

    def __init__(self, clock: SimClock) -> None:
        self.clock = clock
        self._tasks: list[_Task] = []
        self._names: set[str] = set()
        self._earliest_due_us: int | None = None

    def add_task(self, name: str, period_us: int, fn: Callable[[], object]) -> None:
        """Register ``fn`` (no arguments) to run every ``period_us`` [us], first one period
        after the current clock time. Names are unique."""
        if not name:
            raise ValueError("task name must not be empty")
        if name in self._names:
            raise ValueError(f"task name {name!r} is already registered")
        if not isinstance(period_us, int) or isinstance(period_us, bool) or period_us <= 0:
            raise ValueError(
                f"task {name!r}: period must be a positive int [us], got {period_us!r}")
        if not callable(fn):
            raise ValueError(f"task {name!r}: fn must be callable, got {fn!r}")
        due = self.clock.now_us() + period_us
        self._tasks.append(_Task(name, period_us, fn, due, len(self._tasks)))
        self._names.add(name)
        if self._earliest_due_us is None or due < self._earliest_due_us:
            self._earliest_due_us = due

    def run_until(self, t_us: int) -> int:
        """Advance the clock to ``t_us`` [us] and run every due task once; returns how many
        tasks ran."""
        self.clock.advance_to(t_us)
        earliest = self._earliest_due_us
        if earliest is None or earliest > t_us:
            return 0
        tasks = self._tasks
        due = [task for task in tasks if task.next_due_us <= t_us]
        if len(due) > 1:
            due.sort(key=_due_order)
        for task in due:
            due_us = task.next_due_us
            late = t_us - due_us
            if late > task.max_late_us:
                task.max_late_us = late
            task.fn()
            task.runs += 1
            period = task.period_us
            nxt = due_us + period
            if nxt <= t_us:
                skipped = (t_us - nxt) // period + 1
                task.overruns += skipped
                nxt += skipped * period
            task.next_due_us = nxt
        # the earliest due time, as a plain loop (this runs at every tick)
        earliest = tasks[0].next_due_us
        for task in tasks:
            if task.next_due_us < earliest:
                earliest = task.next_due_us
        self._earliest_due_us = earliest
        return len(due)

    def stats(self) -> list[TaskStats]:
        """Counters of every task, in registration order."""
        return [
            TaskStats(t.name, t.period_us, t.runs, t.overruns, t.max_late_us, t.next_due_us)
            for t in self._tasks
        ]

    @property
    def overruns(self) -> int:
        """Total skipped task slots over all tasks."""
        return sum(t.overruns for t in self._tasks)


def _due_order(task: _Task) -> tuple[int, int]:
    return (task.next_due_us, task.order)
