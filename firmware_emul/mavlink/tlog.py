"""Telemetry log: every MAVLink frame sent and received, in pymavlink's ``.tlog`` format.

Each record is an 8-byte big-endian unsigned timestamp [us since the Unix epoch] followed by
the raw MAVLink frame. ``pymavlink.mavutil.mavlink_connection(path)`` reads it.

The timestamps are simulated time plus the fixed epoch TLOG_EPOCH_US (2025-01-01T00:00:00Z),
never the wall clock, so the log of a run is reproducible byte for byte.
"""

from __future__ import annotations

import os
import struct
from pathlib import Path
from typing import BinaryIO

TLOG_EPOCH_US = 1_735_689_600_000_000
"""Simulated time 0 in the log: 2025-01-01T00:00:00Z [us since 1970-01-01]."""

TLOG_NAME = "flight.tlog"

_STAMP = struct.Struct(">Q")


class TlogWriter:
    """Writes DIR/flight.tlog (the directory is created if needed).

    Args:
        directory: where the log goes
    """

    def __init__(self, directory: str | os.PathLike[str]) -> None:
        folder = Path(directory)
        folder.mkdir(parents=True, exist_ok=True)
        self.path = folder / TLOG_NAME
        self._file: BinaryIO = open(self.path, "wb")  # noqa: SIM115 - closed by close()
        self.records = 0

    def write(self, t_us: int, frame: bytes) -> None:
        """Append one frame stamped with simulated time ``t_us`` [us]."""
        self._file.write(_STAMP.pack(TLOG_EPOCH_US + max(0, int(t_us))) + bytes(frame))
        self.records += 1

    def flush(self) -> None:
        self._file.flush()

    def close(self) -> None:
        if not self._file.closed:
            self._file.close()
