"""Onboard log download: LOG_REQUEST_LIST / LOG_ENTRY, LOG_REQUEST_DATA / LOG_DATA,
LOG_REQUEST_END and LOG_ERASE, as ArduPilot answers them (AP_Logger_MAVLinkLogTransfer).

- LOG_REQUEST_LIST (start, end; 0xFFFF = the last): one LOG_ENTRY per log from start to
  end, id 1..N oldest first, num_logs N, last_log_num the last id sent, time_utc the
  file's UTC stamp (the GPS time of its last write; 0 when written before any GPS time),
  size in bytes. With no logs, one LOG_ENTRY with every field 0.
- LOG_REQUEST_DATA (id, ofs, count): LOG_DATA of 90 bytes each from ofs, up to count bytes
  or the end of the log; the last one is shorter (count < 90, the rest zero), and a request
  from the end offset gets one LOG_DATA with count 0. A new request replaces the one being
  served (a GCS re-requests the pieces it lost). An unknown id ends the transfer.
- LOG_REQUEST_END ends a transfer; LOG_ERASE deletes every log.
- While armed, log requests are ignored and "Disarm for log download" is sent once.
While LOG_DATA is being sent the onboard logger writes nothing, so the bytes are the file's.
Pacing: at most DATA_PER_UPDATE LOG_DATA and ENTRIES_PER_UPDATE LOG_ENTRY per update, and
none while the link still queues more than MAX_QUEUED_BYTES for the peer (a TCP client that
reads slowly is never overrun).
"""

from __future__ import annotations

from collections import Counter, deque

from firmware_emul.logger.onboard import OnboardLogger
from firmware_emul.logger.storage import LogEntry
from firmware_emul.mavlink.context import NEVER_US, Handler, Outbox, Source, TelemetryCache
from firmware_emul.mavlink.dialect import MAVLinkMessage

LOG_DATA_LEN = 90
DATA_PER_UPDATE = 40
"""LOG_DATA per update (ArduPilot SITL sends 40 per call)."""
ENTRIES_PER_UPDATE = 10
MAX_QUEUED_BYTES = 32 * 1024
LAST_ENTRY = 0xFFFF
MAV_SEVERITY_ERROR = 3


class _Download:
    """A LOG_REQUEST_DATA being served: the log, the next offset and the bytes left."""

    def __init__(self, entry: LogEntry, offset: int, remaining: int, source: Source) -> None:
        self.entry = entry
        self.offset = offset
        self.remaining = remaining
        self.source = source


class LogTransferService:
    """The LOG_* messages over the firmware's onboard logger.

    Args:
        outbox: where LOG_ENTRY and LOG_DATA go (and how much a peer's link still queues)
        telemetry: whether the vehicle is armed (no download then)
        logger: the onboard logger (None: the vehicle has no onboard log; every request is
            then answered as for an empty log directory)
        stats: the server's counters
    """

    def __init__(self, outbox: Outbox, telemetry: TelemetryCache,
                 logger: OnboardLogger | None, stats: Counter[str]) -> None:
        self._outbox = outbox
        self._telemetry = telemetry
        self._stats = stats
        self._logger = logger
        # (entry, num_logs, last_log_num, to whom); entry None: the "no logs" answer
        self._listing: deque[tuple[LogEntry | None, int, int, Source]] = deque()
        self._download: _Download | None = None
        self._warned_armed = False

    def handlers(self) -> dict[str, Handler]:
        return {
            "LOG_REQUEST_LIST": self._on_request_list,
            "LOG_REQUEST_DATA": self._on_request_data,
            "LOG_REQUEST_END": self._on_request_end,
            "LOG_ERASE": self._on_erase,
        }

    # -- requests --------------------------------------------------------------------------

    def _allowed(self, source: Source) -> bool:
        """Log requests are served only while disarmed (as ArduPilot)."""
        if self._telemetry.get().armed:
            self._stats["log_request_armed"] += 1
            if not self._warned_armed:
                self._outbox.statustext(MAV_SEVERITY_ERROR, "Disarm for log download", source)
                self._warned_armed = True
            return False
        self._warned_armed = False
        return True

    def _entries(self) -> list[LogEntry]:
        return self._logger.entries() if self._logger is not None else []

    def _on_request_list(self, message: MAVLinkMessage, source: Source) -> None:
        if not self._allowed(source):
            return
        entries = self._entries()
        if not entries:
            self._listing.append((None, 0, 0, source))
            return
        last = len(entries) if message.end == LAST_ENTRY else min(message.end, len(entries))
        first = max(1, message.start)
        for entry in entries[first - 1:last]:
            self._listing.append((entry, len(entries), last, source))

    def _on_request_data(self, message: MAVLinkMessage, source: Source) -> None:
        if not self._allowed(source):
            return
        entries = self._entries()
        if not 1 <= message.id <= len(entries):
            self._stats["log_unknown_id"] += 1
            self._end_download()
            return
        entry = entries[message.id - 1]
        offset = message.ofs
        remaining = max(0, min(message.count, entry.size - offset))
        self._download = _Download(entry, offset, remaining, source)
        self._set_transfer(True)

    def _on_request_end(self, message: MAVLinkMessage, source: Source) -> None:
        self._end_download()

    def _on_erase(self, message: MAVLinkMessage, source: Source) -> None:
        if not self._allowed(source) or self._logger is None:
            return
        self._end_download()
        self._listing.clear()
        self._stats["log_erased"] += self._logger.erase_all()

    # -- sending ---------------------------------------------------------------------------

    def next_due_us(self) -> int:
        """0 (due at once) while a listing or a download is being sent, else never [us]."""
        return 0 if self._listing or self._download is not None else NEVER_US

    def tick(self, now_us: int) -> None:
        """Send what the pending list and download allow this update (an arming ends a
        download: the vehicle logs its flight)."""
        if self._download is not None and self._telemetry.get().armed:
            self._end_download()
        for _ in range(ENTRIES_PER_UPDATE):
            if not self._listing:
                break
            entry, num_logs, last, source = self._listing[0]
            if self._backlog(source) > MAX_QUEUED_BYTES:
                break
            self._listing.popleft()
            if entry is None:
                msg = self._outbox.mav.log_entry_encode(0, 0, 0, 0, 0)
            else:
                msg = self._outbox.mav.log_entry_encode(entry.id, num_logs, last, entry.time_utc,
                                                        entry.size)
            self._outbox.send(msg, source)
        download = self._download
        if download is None or self._logger is None:
            return
        for _ in range(DATA_PER_UPDATE):
            if self._backlog(download.source) > MAX_QUEUED_BYTES:
                return
            length = min(LOG_DATA_LEN, download.remaining)
            data = self._logger.read(download.entry, download.offset, length) if length else b""
            padded = list(data) + [0] * (LOG_DATA_LEN - len(data))
            self._outbox.send(self._outbox.mav.log_data_encode(
                download.entry.id, download.offset, len(data), padded), download.source)
            download.offset += len(data)
            download.remaining -= len(data)
            if len(data) < LOG_DATA_LEN or download.remaining == 0:
                self._end_download()
                return

    def _backlog(self, source: Source) -> int:
        return self._outbox.queued_bytes(source)

    def _end_download(self) -> None:
        self._download = None
        self._set_transfer(False)

    def _set_transfer(self, active: bool) -> None:
        if self._logger is not None:
            self._logger.transfer_active = active
