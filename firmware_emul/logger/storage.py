"""The onboard log directory, as ArduPilot's file backend keeps it (AP_Logger_File).

Files ``NNNNNNNN.BIN`` (eight digits) numbered from 1; ``LASTLOG.TXT`` holds the number of the
newest. A new log takes the next number. A GCS sees the logs as list entries 1..N, oldest
first (LOG_ENTRY.id), as ArduPilot numbers them for MAVLink.

Writes are buffered in memory and reach the file when the buffer passes ``FLUSH_BYTES``, and
at every ``flush()`` (disarming, a GCS listing the logs, closing).

Each write to a file also stamps its modification time with ``LogFile.time_utc_s``, the
vehicle's UTC clock as the logger sets it: as on a board whose clock the GPS sets (its file
system stamps files from that clock), a log written before any GPS time is stamped 0. A
GCS's list gives that stamp (LOG_ENTRY.time_utc).

A file that cannot be created or written (a directory that is a file, no space left) never
raises into the firmware: the log is closed, and ``take_error()`` gives the reason once.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO

LASTLOG = "LASTLOG.TXT"
LOG_NAME = re.compile(r"^(\d{8})\.BIN$")
MAX_LOG_NUMBER = 99_999_999
FLUSH_BYTES = 64 * 1024
"""Buffered bytes that trigger a write to the file."""


def log_file_name(number: int) -> str:
    """``00000007.BIN`` for log 7."""
    return f"{number:08d}.BIN"


@dataclass(frozen=True, slots=True)
class LogEntry:
    """One log as a GCS sees it: list entry ``id`` (1..N, oldest first), the file's log
    number and path, its size [bytes] and its time stamp [UTC s since 1970, 0 = unknown]."""

    id: int
    number: int
    path: Path
    size: int
    time_utc: int


class LogFile:
    """An open log being written: ``write`` buffers, ``flush`` appends the buffer to the
    file."""

    def __init__(self, number: int, path: Path) -> None:
        self.number = number
        self.path = path
        self._file: BinaryIO = open(path, "wb")  # noqa: SIM115 - closed by close()
        self._buffer = bytearray()
        self.bytes_written = 0
        self.error: str | None = None  # why the file could not be written (it is closed)
        #: the UTC time [s since 1970] the file is stamped with at each write (0: unknown)
        self.time_utc_s = 0

    def write(self, data: bytes) -> None:
        if self.error is not None:
            return
        self._buffer += data
        self.bytes_written += len(data)
        if len(self._buffer) >= FLUSH_BYTES:
            self.flush()

    def flush(self) -> None:
        if not self._buffer or self._file.closed:
            return
        try:
            self._file.write(self._buffer)
            self._file.flush()
            os.utime(self._file.fileno(), (self.time_utc_s, self.time_utc_s))
        except OSError as exc:
            self.error = f"{self.path}: {exc.strerror or exc}"
            self._file.close()
        self._buffer.clear()

    def close(self) -> None:
        self.flush()
        if not self._file.closed:
            try:
                self._file.close()
            except OSError as exc:
                self.error = f"{self.path}: {exc.strerror or exc}"


class LogStorage:
    """The log directory (created when the first log starts).

    Args:
        directory: where the logs go (ArduPilot SITL: ``logs`` in the working directory)
    """

    def __init__(self, directory: str | os.PathLike[str]) -> None:
        self.directory = Path(directory)
        self.current: LogFile | None = None
        self._error: str | None = None

    def last_number(self) -> int:
        """The number in LASTLOG.TXT, else the newest file's, else 0."""
        try:
            text = (self.directory / LASTLOG).read_text().strip()
            if text.isdigit():
                return int(text)
        except OSError:
            pass
        numbers = [e.number for e in self.entries()]
        return max(numbers, default=0)

    def start(self) -> LogFile | None:
        """Close any open log and open the next number (LASTLOG.TXT updated); None when the
        file cannot be made (the reason is kept for ``take_error``)."""
        self.stop()
        number = self.last_number() % MAX_LOG_NUMBER + 1
        path = self.directory / log_file_name(number)
        try:
            self.directory.mkdir(parents=True, exist_ok=True)
            (self.directory / LASTLOG).write_text(f"{number}\r\n")
            self.current = LogFile(number, path)
        except OSError as exc:
            self._error = f"{exc.filename or path}: {exc.strerror or exc}"
        return self.current

    def stop(self) -> None:
        """Close the open log, if any."""
        if self.current is not None:
            self.current.close()
            if self.current.error is not None:
                self._error = self.current.error
            self.current = None

    def flush(self) -> None:
        if self.current is not None:
            self.current.flush()

    def take_error(self) -> str | None:
        """Why the last log could not be made or written (once; the failed log is closed),
        else None."""
        if self.current is not None and self.current.error is not None:
            self.stop()
        error, self._error = self._error, None
        return error

    def entries(self) -> list[LogEntry]:
        """Every log file, oldest (lowest number) first, as list entries 1..N (the open log
        flushed first, so its size is what a download gets)."""
        self.flush()
        try:
            names = os.listdir(self.directory)
        except OSError:
            return []
        numbers = sorted(int(m.group(1)) for m in map(LOG_NAME.match, names) if m)
        out: list[LogEntry] = []
        for number in numbers:
            path = self.directory / log_file_name(number)
            try:
                stat = path.stat()
            except OSError:
                continue
            out.append(LogEntry(len(out) + 1, number, path, stat.st_size,
                                max(0, int(stat.st_mtime))))
        return out

    def read(self, entry: LogEntry, offset: int, count: int) -> bytes:
        """Up to ``count`` bytes of the log from ``offset`` (fewer at its end)."""
        self.flush()
        try:
            with open(entry.path, "rb") as handle:
                handle.seek(offset)
                return handle.read(count)
        except OSError:
            return b""  # the file went away: the download ends as at its end

    def erase_all(self) -> int:
        """Close the open log and delete every log and LASTLOG.TXT; returns how many logs
        were deleted."""
        self.stop()
        entries = self.entries()
        deleted = 0
        for path in [e.path for e in entries] + [self.directory / LASTLOG]:
            try:
                path.unlink(missing_ok=True)
                if path.suffix == ".BIN":
                    deleted += 1
            except OSError as exc:
                self._error = f"{path}: {exc.strerror or exc}"
        return deleted
