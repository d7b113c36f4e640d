"""Where the runs of `gcs sweep` and `gcs tune` are flown: local processes or a Dask cluster.

Both fleets take a picklable function of one argument and the list of its arguments, and
give back ``(index, result)`` pairs as runs finish (``as_completed``) or the results in order
(``map``, what scipy's differential_evolution calls as its ``workers``). A run's result never
depends on where it was flown: every run builds its own vehicle from its own arguments.

- ``LocalFleet(workers)``: a ``concurrent.futures.ProcessPoolExecutor`` of ``workers``
  processes (spawned, so a worker starts from a clean interpreter). A worker that dies (killed,
  out of memory) breaks the pool; the fleet then starts a new pool and flies again every run
  that had not come back, so nothing is lost. If pools keep breaking with no run finishing in
  between (a run that kills its worker every time), it gives up with a FleetError.
- ``DaskFleet(address)``: a ``distributed.Client`` on a scheduler started with the ordinary
  ``dask scheduler`` / ``dask worker`` commands (or dask-jobqueue, Kubernetes). The scheduler
  reruns the runs of a worker that dies on the workers that remain.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from multiprocessing import get_context
from typing import Any, Protocol

MAX_BROKEN_POOLS = 3
"""LocalFleet gives up after this many broken pools in a row without a finished run."""

CONNECT_TIMEOUT_S = 10.0
"""How long DaskFleet waits for the scheduler [s, wall]."""


class FleetError(RuntimeError):
    """The fleet cannot fly the runs: the scheduler is unreachable, or workers keep dying."""


class Fleet(Protocol):
    """Local processes or a Dask cluster (see the module docstring)."""

    description: str

    def as_completed(self, fn: Callable[[Any], Any], args: Sequence[Any]
                     ) -> Iterator[tuple[int, Any]]: ...

    def map(self, fn: Callable[[Any], Any], args: Sequence[Any]) -> list[Any]: ...

    def close(self) -> None: ...


def _ordered(fleet: Fleet, fn: Callable[[Any], Any], args: Sequence[Any]) -> list[Any]:
    results: list[Any] = [None] * len(args)
    for index, result in fleet.as_completed(fn, list(args)):
        results[index] = result
    return results


class LocalFleet:
    """``workers`` local processes (default: the number of cores)."""

    def __init__(self, workers: int | None = None,
                 on_broken: Callable[[int], None] | None = None) -> None:
        self.workers = workers or os.cpu_count() or 1
        self.description = f"{self.workers} local worker process(es)"
        self.broken_pools = 0
        self.on_broken = on_broken  #: called with the number of runs to fly again
        self._pool: ProcessPoolExecutor | None = None

    def _new_pool(self) -> ProcessPoolExecutor:
        return ProcessPoolExecutor(max_workers=self.workers, mp_context=get_context("spawn"))

    def as_completed(self, fn: Callable[[Any], Any], args: Sequence[Any]
                     ) -> Iterator[tuple[int, Any]]:
        pending = set(range(len(args)))
        broken_in_a_row = 0
        while pending:
            if self._pool is None:
                self._pool = self._new_pool()
            futures: dict[Future[Any], int] = {
                self._pool.submit(fn, args[i]): i for i in sorted(pending)}
            broken = False
            while futures and not broken:
                done, _ = wait(futures, return_when=FIRST_COMPLETED)
                for future in done:
                    index = futures.pop(future)
                    try:
                        result = future.result()
                    except BrokenProcessPool:
                        broken = True
                        continue
                    pending.discard(index)
                    broken_in_a_row = 0
                    yield index, result
            if broken:
                self.broken_pools += 1
                broken_in_a_row += 1
                if self.on_broken is not None:
                    self.on_broken(len(pending))
                self._pool.shutdown(wait=False, cancel_futures=True)
                self._pool = None
                if broken_in_a_row >= MAX_BROKEN_POOLS:
                    raise FleetError(f"local workers died {broken_in_a_row} times in a row "
                                     f"with {len(pending)} run(s) left")

    def map(self, fn: Callable[[Any], Any], args: Sequence[Any]) -> list[Any]:
        return _ordered(self, fn, args)

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None


class DaskFleet:
    """The workers of the Dask scheduler at ``address`` (``tcp://HOST:PORT``)."""

    def __init__(self, address: str, timeout_s: float = CONNECT_TIMEOUT_S) -> None:
        from distributed import Client

        try:
            self._client = Client(address, timeout=timeout_s)
        except (OSError, TimeoutError, ValueError) as exc:
            reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            raise FleetError(f"cannot reach the Dask scheduler at {address}: {reason}") from None
        workers = len(self._client.scheduler_info().get("workers", {}))
        self.description = f"Dask scheduler {address} ({workers} worker(s) now)"

    def as_completed(self, fn: Callable[[Any], Any], args: Sequence[Any]
                     ) -> Iterator[tuple[int, Any]]:
        from distributed import as_completed
        from distributed.scheduler import KilledWorker

        futures = self._client.map(fn, list(args), pure=False)
        index_of = {future.key: i for i, future in enumerate(futures)}
        try:
            for future in as_completed(futures):
                try:
                    result = future.result()
                except KilledWorker as exc:
                    raise FleetError(f"Dask workers kept dying on one run: {exc}") from None
                yield index_of[future.key], result
        finally:
            self._client.cancel(futures)

    def map(self, fn: Callable[[Any], Any], args: Sequence[Any]) -> list[Any]:
        return _ordered(self, fn, args)

    def close(self) -> None:
        self._client.close()


def open_fleet(workers: int | None = None, scheduler: str | None = None) -> Fleet:
    """A DaskFleet on ``scheduler`` if given, else a LocalFleet of ``workers`` processes."""
    if scheduler is not None:
        return DaskFleet(scheduler)
    return LocalFleet(workers, _report_broken)


def _report_broken(runs_left: int) -> None:
    print(f"fleet: a local worker died; flying its runs again ({runs_left} run(s) left)",
          file=sys.stderr, flush=True)
