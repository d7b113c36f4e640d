"""Closing a link while the process is being stopped.

Both vehicle processes turn Ctrl-C and SIGTERM into KeyboardInterrupt, and say BYE to their
peer on the way out. When a stop request arrives while that BYE is being sent (the launcher
stops the physics right after the firmware ended, or a second Ctrl-C), the KeyboardInterrupt
would escape from the closing code as a traceback. ``stop_requests_held`` drops those signals
while a link closes: the process is ending, which is what they asked for.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager

STOP_SIGNALS = frozenset({signal.SIGINT, signal.SIGTERM})


def _stopping_already(signum: int, frame: object) -> None:
    """A stop request that came while closing: the process is stopping already."""


@contextmanager
def stop_requests_held() -> Iterator[None]:
    """Drop SIGINT and SIGTERM during the block (their handlers do nothing meanwhile), then
    put the process's handlers back. Python runs signal handlers in the main thread only, so
    this holds whichever thread the OS delivers a signal to. Outside the main thread (where
    handlers cannot be changed) the block runs as it is."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {s: signal.getsignal(s) for s in STOP_SIGNALS}
    for s in STOP_SIGNALS:
        signal.signal(s, _stopping_already)
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler if handler is not None else signal.SIG_DFL)
