"""The PARAM protocol over the vehicle's ParamStore.

PARAM_REQUEST_LIST: every parameter as PARAM_VALUE with one constant param_count and
param_index 0..N-1 (the store's sorted order), paced PARAMS_PER_UPDATE per update as ArduPilot
paces them (a GCS re-requests any it missed with PARAM_REQUEST_READ). PARAM_REQUEST_READ: by
param_index when it is >= 0, else by name. PARAM_SET: range-checked by the store; the stored
value is echoed as PARAM_VALUE to every link (a refused set echoes the unchanged value and sends
a STATUSTEXT with the reason) and, as ArduPilot's set_and_save, written to the instance's
parameter store at once (a store that cannot be written is reported in a STATUSTEXT and counted
under ``param_store_failed``; the value stays set for this run). Integer parameters travel
C-cast to float with param_type MAV_PARAM_TYPE_INT32, floats as MAV_PARAM_TYPE_REAL32
(ArduPilot's convention).
"""

from __future__ import annotations

from collections import Counter, deque

from firmware_emul.mavlink.context import NEVER_US, Handler, Outbox, Source
from firmware_emul.mavlink.dialect import MAVLinkMessage
from firmware_emul.vehicle.param_storage import ParamStorage
from firmware_emul.vehicle.params import ParamError, ParamStore, ParamValue

MAV_PARAM_TYPE_INT32 = 6
MAV_PARAM_TYPE_REAL32 = 9
PARAMS_PER_UPDATE = 5
"""PARAM_VALUEs of a PARAM_REQUEST_LIST sent per update (500 Hz: 2500 per second)."""
MAV_SEVERITY_WARNING = 4


class ParamService:
    """PARAM_REQUEST_LIST / PARAM_REQUEST_READ / PARAM_SET.

    Args:
        outbox: where PARAM_VALUE and the refusals' STATUSTEXT go
        params: the vehicle's parameters
        storage: where a PARAM_SET is kept for the next boot (None: nothing is kept)
        stats: the server's counters
    """

    def __init__(self, outbox: Outbox, params: ParamStore, storage: ParamStorage | None,
                 stats: Counter[str]) -> None:
        self._outbox = outbox
        self._params = params
        self._storage = storage
        self._stats = stats
        self._pending: dict[Source, deque[int]] = {}

    def handlers(self) -> dict[str, Handler]:
        return {
            "PARAM_REQUEST_LIST": self._on_request_list,
            "PARAM_REQUEST_READ": self._on_request_read,
            "PARAM_SET": self._on_set,
        }

    @property
    def sending(self) -> bool:
        """A PARAM_REQUEST_LIST is still being answered."""
        return bool(self._pending)

    def next_due_us(self) -> int:
        """0 (due at once) while a list is being sent, else never [us]."""
        return 0 if self._pending else NEVER_US

    def tick(self, now_us: int) -> None:
        budget = PARAMS_PER_UPDATE
        for source in list(self._pending):
            queue = self._pending[source]
            while queue and budget > 0:
                self._outbox.send(self.param_value(queue.popleft()), source)
                budget -= 1
            if not queue:
                del self._pending[source]
            if budget == 0:
                break

    def param_value(self, index: int) -> MAVLinkMessage:
        """PARAM_VALUE of the parameter at ``index``."""
        store = self._params
        name = store.name_at(index)
        kind = store.definition(name).kind
        param_type = MAV_PARAM_TYPE_INT32 if kind == "int" else MAV_PARAM_TYPE_REAL32
        return self._outbox.mav.param_value_encode(
            name.encode("ascii"), store.as_float(name), param_type, store.count, index)

    def _on_request_list(self, message: MAVLinkMessage, source: Source) -> None:
        self._pending[source] = deque(range(self._params.count))

    def _on_request_read(self, message: MAVLinkMessage, source: Source) -> None:
        store = self._params
        try:
            if message.param_index >= 0:
                index = message.param_index
                store.name_at(index)
            else:
                index = store.index_of(_name(message.param_id))
        except ParamError:
            self._stats["param_unknown"] += 1
            return
        self._outbox.send(self.param_value(index), source)

    def _on_set(self, message: MAVLinkMessage, source: Source) -> None:
        store = self._params
        name = _name(message.param_id)
        if name not in store:
            self._stats["param_unknown"] += 1
            self._outbox.statustext(MAV_SEVERITY_WARNING, f"Param {name!r} not found", source)
            return
        try:
            value = store.set(name, float(message.param_value))
        except ParamError as exc:
            self._stats["param_set_refused"] += 1
            self._outbox.statustext(MAV_SEVERITY_WARNING, str(exc), source)
        else:
            self._save(name, value, source)
        self._outbox.send(self.param_value(store.index_of(name)))

    def _save(self, name: str, value: ParamValue, source: Source) -> None:
        storage = self._storage
        if storage is None:
            return
        try:
            storage.record(name, value)
        except OSError as exc:
            self._stats["param_store_failed"] += 1
            self._outbox.statustext(MAV_SEVERITY_WARNING,
                                    f"Param {name} not stored: {exc.strerror}", source)


def _name(param_id: object) -> str:
    """The parameter name of a param_id field (str or bytes, NUL-padded)."""
    if isinstance(param_id, bytes):
        param_id = param_id.decode("ascii", errors="replace")
    return str(param_id).split("\x00", 1)[0].strip()
