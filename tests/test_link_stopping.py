"""Stop requests (SIGINT, SIGTERM) that arrive while a link closes are dropped, so
Ctrl-C never prints a KeyboardInterrupt traceback from the closing code; outside the block the
process's handler runs as before."""

from __future__ import annotations

import os
import signal
import threading
import time
from collections.abc import Iterator

import pytest

from sitl.link.stopping import stop_requests_held


class Interrupted(Exception):
    pass


@pytest.fixture
def raising_handler() -> Iterator[None]:
    def interrupt(signum: int, frame: object) -> None:
        raise Interrupted(signum)

    previous = {s: signal.signal(s, interrupt) for s in (signal.SIGINT, signal.SIGTERM)}
    yield
    for s, handler in previous.items():
        signal.signal(s, handler)


def test_signals_during_the_block_are_dropped_and_the_handler_works_after(
        raising_handler: None) -> None:
    closed = []
    with stop_requests_held():
        os.kill(os.getpid(), signal.SIGTERM)
        os.kill(os.getpid(), signal.SIGINT)
        closed.append("bye sent")
    assert closed == ["bye sent"]
    with pytest.raises(Interrupted):
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(0.01)  # the handler runs at the latest here


def test_a_background_thread_does_not_let_a_stop_request_through(raising_handler: None) -> None:
    idle = threading.Event()
    other = threading.Thread(target=idle.wait, daemon=True)  # the OS may pick it for a signal
    other.start()
    try:
        with stop_requests_held():
            for _ in range(20):
                os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(0.05)
    finally:
        idle.set()
        other.join()


def test_an_exception_in_the_block_still_restores_the_handlers(raising_handler: None) -> None:
    before = signal.getsignal(signal.SIGTERM)
    with pytest.raises(ValueError), stop_requests_held():
        raise ValueError("close failed")
    assert signal.getsignal(signal.SIGTERM) is before
