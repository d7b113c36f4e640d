"""What every sensor frontend shares: probe results, health, and the backend contract.

A backend knows one chip and uses only its bus handle (``Device`` or ``Uart``). A frontend
owns one backend, runs it from the scheduler, keeps the samples (SI units, FRD / NED frames,
records of ``sitl.samples``) since the last ``read()``, and reports health.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass
from typing import Generic, Protocol, TypeVar

from firmware_emul.hal.bus import BusError
from firmware_emul.hal.scheduler import Scheduler

S = TypeVar("S")


class SensorReadError(Exception):
    """A backend read that produced no valid data (the message says why)."""


@dataclass(frozen=True, slots=True)
class ProbeResult:
    """Outcome of a probe: ``ok``, or the reason it failed (``bool(result)`` is ``ok``)."""

    ok: bool
    reason: str = ""

    def __bool__(self) -> bool:
        return self.ok


PROBE_OK = ProbeResult(True)


@dataclass(frozen=True, slots=True)
class SensorHealth:
    """Health of one sensor.

    healthy: probed successfully and updated within ``stale_after_us``.
    probe: the last probe result (None before the first probe).
    last_update_us: simulated time of the last good update [us] (None if never).
    error_count: failed reads since start; last_error: the latest one's message.
    samples: good samples delivered; dropped: samples discarded because nobody read them.
    """

    name: str
    healthy: bool
    probe: ProbeResult | None
    last_update_us: int | None
    error_count: int
    last_error: str
    samples: int
    dropped: int


class BusHandle(Protocol):
    """What a backend needs from its bus handle to be scheduled and named."""

    location: str
    scheduler: Scheduler

    def register_periodic_callback(self, period_us: int, fn: Callable[[], object]) -> str: ...


class SensorBackend(ABC, Generic[S]):
    """One chip's driver. ``probe`` sets the chip up; ``update`` returns new samples or
    raises ``SensorReadError`` / ``BusError``."""

    #: retry the probe from update() until it succeeds (receivers that are detected by the
    #: data they send, like a GPS on a UART)
    detect_at_runtime = False

    def __init__(self, bus: BusHandle, period_us: int) -> None:
        if not isinstance(period_us, int) or period_us <= 0:
            raise ValueError(f"{type(self).__name__}: period must be a positive int [us], "
                             f"got {period_us!r}")
        self.bus = bus
        self.period_us = period_us

    def now_us(self) -> int:
        """Simulated time [us]."""
        return self.bus.scheduler.clock.now_us()

    @abstractmethod
    def probe(self) -> ProbeResult:
        """Identify and configure the chip."""

    @abstractmethod
    def update(self) -> list[S]:
        """Read the chip; the samples that are new since the last call."""


class SensorFrontend(Generic[S]):
    """A sensor as the rest of the firmware sees it (see module docstring)."""

    def __init__(self, name: str, backend: SensorBackend[S], stale_after_us: int,
                 max_pending: int = 256) -> None:
        self.name = name
        self.backend = backend
        self.stale_after_us = stale_after_us
        self.max_pending = max_pending
        self._probe: ProbeResult | None = None
        self._pending: list[S] = []
        self._latest: S | None = None
        self._last_update_us: int | None = None
        self._errors = 0
        self._last_error = ""
        self._samples = 0
        self._dropped = 0
        self._task: str | None = None

    def probe(self) -> ProbeResult:
        """Probe the chip; a bus error becomes a failed probe naming it."""
        try:
            result = self.backend.probe()
        except BusError as exc:
            result = ProbeResult(False, f"{self.name}: {exc} at {self.backend.bus.location}")
        self._probe = result
        return result

    def start(self) -> str:
        """Register ``update`` with the scheduler at the backend's period; returns the task
        name. Starting twice is an error."""
        if self._task is not None:
            raise ValueError(f"{self.name}: already started as task {self._task!r}")
        self._task = self.backend.bus.register_periodic_callback(self.backend.period_us,
                                                                 self.update)
        return self._task

    def update(self) -> None:
        """One scheduler tick: run the backend, keep its samples, count its errors."""
        if self._probe is None or not self._probe.ok:
            if not self.backend.detect_at_runtime:
                return
            self.probe()
            if not self._probe.ok:  # type: ignore[union-attr]
                return
        try:
            samples = self.backend.update()
        except (SensorReadError, BusError) as exc:
            self._errors += 1
            self._last_error = str(exc)
            return
        if not samples:
            return
        self._last_update_us = self.backend.now_us()
        self._samples += len(samples)
        self._latest = samples[-1]
        pending = self._pending
        pending.extend(samples)
        excess = len(pending) - self.max_pending
        if excess > 0:
            del pending[:excess]
            self._dropped += excess

    def read(self) -> list[S]:
        """The samples since the last ``read`` (oldest first)."""
        out = self._pending
        self._pending = []
        return out

    def latest(self) -> S | None:
        """The newest sample (None before the first)."""
        return self._latest

    def health(self) -> SensorHealth:
        """Health now (see ``SensorHealth``)."""
        last = self._last_update_us
        fresh = last is not None and self.backend.now_us() - last <= self.stale_after_us
        probe_ok = self._probe is not None and self._probe.ok
        return SensorHealth(self.name, probe_ok and fresh, self._probe, last, self._errors,
                            self._last_error, self._samples, self._dropped)
