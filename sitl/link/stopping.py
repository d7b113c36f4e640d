"""Closing a link while the process is being stopped.

Both vehicle processes turn Ctrl-C and SIGTERM into KeyboardInterrupt, and say BYE to their
peer on the way out. When a stop request arrives while that BYE is being sent (the launcher
stops the physics right after the firmware ended, or a second Ctrl-C), the KeyboardInterrupt
would escape from the closing code as a traceback. ``stop_requests_held`` holds those signals
while a link closes and then drops them: the process is ending, which is what they asked for.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager

STOP_SIGNALS = frozenset({signal.SIGINT, signal.SIGTERM})


@contextmanager
def stop_requests_held() -> Iterator[None]:
    """Hold SIGINT and SIGTERM during the block, then discard any that arrived. Outside the
    main thread (where no Python signal handler runs) the block runs as it is."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, STOP_SIGNALS)
    try:
        yield
    finally:
        while signal.sigtimedwait(STOP_SIGNALS, 0) is not None:
            pass  # a stop request that came while closing: we are stopping already
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)
