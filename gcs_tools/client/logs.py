"""Logs: the vehicle's onboard (DataFlash) logs over MAVLink: LOG_REQUEST_LIST / LOG_ENTRY,
LOG_REQUEST_DATA / LOG_DATA, LOG_REQUEST_END, LOG_ERASE. ArduPilot answers only while
disarmed. Gaps are measured in seconds of the core's clock."""

from __future__ import annotations

from dataclasses import dataclass

from gcs_tools.client.core import Core, GcsError, VehicleTimeout
from gcs_tools.client.param import ProgressCallback


@dataclass(frozen=True)
class LogEntry:
    """One onboard log as LOG_ENTRY lists it: id (1..N, oldest first), size [bytes] and
    time_utc [s since 1970, 0 = unknown]."""

    id: int
    size: int
    time_utc: int


def missing_ranges(pieces: dict[int, bytes], size: int) -> list[tuple[int, int]]:
    """The (offset, count) ranges of [0, size) that ``pieces`` (offset -> bytes) lack."""
    gaps: list[tuple[int, int]] = []
    at = 0
    for ofs in sorted(pieces):
        if ofs > at:
            gaps.append((at, ofs - at))
        at = max(at, ofs + len(pieces[ofs]))
    if at < size:
        gaps.append((at, size - at))
    return gaps


class Logs:
    """The onboard logs of the vehicle of ``core``; ``retries``: how many times a list or a
    missing piece is asked for again before giving up."""

    def __init__(self, core: Core, retries: int = 3) -> None:
        self.core = core
        self.retries = retries

    def list(self, gap_timeout_s: float = 1.0) -> list[LogEntry]:
        """The vehicle's onboard logs (LOG_REQUEST_LIST, one LOG_ENTRY each), oldest first;
        asked again when nothing new came for ``gap_timeout_s`` and the list is incomplete."""
        core = self.core
        entries: dict[int, LogEntry] = {}
        total: int | None = None
        for _ in range(self.retries):
            core.mav.log_request_list_send(core.target_system, core.target_component, 0, 0xFFFF)
            heard = core.now_s
            while (wait := heard + gap_timeout_s - core.now_s) > 0:
                for msg in core.tick(wait):
                    if msg.get_type() != "LOG_ENTRY":
                        continue
                    heard = core.now_s
                    total = msg.num_logs
                    if msg.id > 0:
                        entries[msg.id] = LogEntry(msg.id, msg.size, msg.time_utc)
                    if len(entries) >= total:
                        return [entries[k] for k in sorted(entries)]
        if total is None:
            raise VehicleTimeout(f"no LOG_ENTRY after {self.retries} LOG_REQUEST_LISTs")
        raise VehicleTimeout(f"got {len(entries)} of {total} LOG_ENTRYs")

    def download(self, log_id: int, progress: ProgressCallback | None = None,
                 gap_timeout_s: float = 1.0) -> bytes:
        """The bytes of onboard log ``log_id``: LOG_REQUEST_DATA for the whole log, then for
        every piece still missing (LOG_DATA lost on the way) until complete, then
        LOG_REQUEST_END. GcsError for an id the vehicle does not list."""
        core = self.core
        sizes = {e.id: e.size for e in self.list()}
        if log_id not in sizes:
            raise GcsError(f"no log {log_id} on the vehicle (it has "
                           f"{', '.join(map(str, sizes)) or 'none'})")
        size = sizes[log_id]
        pieces: dict[int, bytes] = {}
        requests = [(0, size)]
        stalls = 0
        while requests:
            for ofs, count in requests:
                core.mav.log_request_data_send(core.target_system, core.target_component,
                                               log_id, ofs, count)
            got_any = False
            heard = core.now_s
            complete = False
            while not complete and (wait := heard + gap_timeout_s - core.now_s) > 0:
                for msg in core.tick(wait):
                    if msg.get_type() != "LOG_DATA" or msg.id != log_id:
                        continue
                    heard = core.now_s
                    got_any = True
                    if msg.count and msg.ofs < size:
                        pieces[msg.ofs] = bytes(msg.data[:msg.count])
                    if progress is not None:
                        progress(sum(len(p) for p in pieces.values()), size)
                    complete = not missing_ranges(pieces, size)
            requests = missing_ranges(pieces, size)
            stalls = 0 if got_any else stalls + 1
            if requests and stalls >= self.retries:
                core.mav.log_request_end_send(core.target_system, core.target_component)
                raise VehicleTimeout(f"log {log_id}: no LOG_DATA for {requests[0][1]} bytes "
                                     f"at offset {requests[0][0]} after {self.retries} tries")
        core.mav.log_request_end_send(core.target_system, core.target_component)
        data = b"".join(pieces[o] for o in sorted(pieces))
        return data[:size]

    def erase(self) -> None:
        """LOG_ERASE, then check that the vehicle lists no log (GcsError otherwise)."""
        core = self.core
        core.mav.log_erase_send(core.target_system, core.target_component)
        core.run_for(0.2)
        left = self.list()
        if left:
            raise GcsError(f"log erase: the vehicle still lists {len(left)} log(s)")
