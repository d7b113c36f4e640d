"""The MISSION protocol for mission_type 0 (mission), 1 (fence) and 2 (rally).

Upload: MISSION_COUNT -> MISSION_REQUEST_INT for each seq (re-sent after ITEM_TIMEOUT_US of
simulated time without the item, at most ITEM_RETRIES times, then MISSION_ACK
OPERATION_CANCELLED) -> MISSION_ITEM_INT or MISSION_ITEM -> MISSION_ACK ACCEPTED, and the
list goes to ``vehicle.set_mission``. An out-of-sequence item is answered by re-requesting the
expected one. A count above MAX_ITEMS -> MISSION_ACK NO_SPACE. When the final MISSION_ACK is
lost, the GCS sends the last item again: the item that ended the latest upload of a mission type,
repeated by the same uploader, is answered with the same MISSION_ACK again and nothing is stored
twice (PX4's mavlink_mission.cpp does the same; until the next MISSION_COUNT or CLEAR_ALL).
Download: MISSION_REQUEST_LIST -> MISSION_COUNT, then MISSION_REQUEST_INT / MISSION_REQUEST for
each item. MISSION_CLEAR_ALL stores an empty list (mission_type 255 clears all three).
MISSION_SET_CURRENT sets the current item. MISSION_CURRENT and MISSION_ITEM_REACHED are sent when
telemetry.mission_current changes.

Items are checked before they are stored: the frame must be a MAV_FRAME (else
UNSUPPORTED_FRAME), the command a MAV_CMD (else UNSUPPORTED), no parameter infinite, and a
parameter the command reads not NaN (else INVALID_PARAM1..4 / INVALID_PARAM7), and for global
frames |lat| <= 90, |lon| <= 180 (else INVALID_PARAM5_X / 6_Y). NaN is the "unset" marker
MAVSDK sends for the parameters a command does not use (its RTL item has NaN param1-4, its
speed item a NaN z); such an item is accepted and the NaN stored as 0.0, as ArduPilot stores
(and sends back) an unused parameter, so no NaN reaches the vehicle. ArduPilot's own check is
stricter for param1-4 of commands other than WAYPOINT, LAND and TAKEOFF (it refuses MAVSDK's
RTL item, ArduPilot issue 31650); z is checked only where a command has a location, as there.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, field, replace
from types import MappingProxyType

from firmware_emul.mavlink.context import NEVER_US, Clock, Handler, Outbox, Source, TelemetryCache
from firmware_emul.mavlink.dialect import MAVLinkMessage, mavlink2
from firmware_emul.vehicle_api import MissionItem, Result, Telemetry, VehicleApi

MISSION_TYPES = (0, 1, 2)
MISSION_TYPE_ALL = 255
MAX_ITEMS = 700
"""Most items of one mission_type (ArduPilot's storage on a 16 kB FRAM board holds ~700)."""
ITEM_TIMEOUT_US = 1_500_000
"""Re-request a missing upload item after this much simulated time [us]."""
ITEM_RETRIES = 5
PARAMS_READ: MappingProxyType[int, frozenset[int]] = MappingProxyType({
    16: frozenset({1}),  # NAV_WAYPOINT: hold time (2, 3 radii and 4 yaw unused by a copter)
    17: frozenset({3}),  # NAV_LOITER_UNLIM: radius / direction
    18: frozenset({1, 3}),  # NAV_LOITER_TURNS: turns, radius / direction
    19: frozenset({1, 3}),  # NAV_LOITER_TIME: time, radius / direction
    20: frozenset(),  # NAV_RETURN_TO_LAUNCH
    21: frozenset(),  # NAV_LAND (param1 abort altitude and 4 yaw: planes)
    22: frozenset(),  # NAV_TAKEOFF (param1 minimum pitch: planes; 4 yaw)
    82: frozenset({1}),  # NAV_SPLINE_WAYPOINT: hold time
    93: frozenset({1, 2, 3, 4}),  # NAV_DELAY: seconds, or hour, minute, second
    115: frozenset({1, 2, 3, 4}),  # CONDITION_YAW: angle, rate, direction, relative
    177: frozenset({1, 2}),  # DO_JUMP: item, repeat count
    178: frozenset({1, 2, 3}),  # DO_CHANGE_SPEED: type, speed, throttle
    189: frozenset(),  # DO_LAND_START
    195: frozenset(),  # DO_SET_ROI_LOCATION (param1 gimbal id)
    197: frozenset(),  # DO_SET_ROI_NONE
    201: frozenset({1}),  # DO_SET_ROI: ROI mode
})
"""The param1-4 each command flown here reads; NaN is accepted in the others. Every other
command may have NaN only in param4 of NAV_WAYPOINT, NAV_LAND and NAV_TAKEOFF (ArduPilot's
rule), which the table already allows."""
LOCATION_COMMANDS = frozenset({16, 17, 18, 19, 21, 22, 30, 31, 82, 92, 179, 189, 191, 195, 201})
"""Commands with a location (ArduPilot's AP_Mission::stored_in_location): z must not be NaN."""

ACCEPTED = mavlink2.MAV_MISSION_ACCEPTED
ERROR = mavlink2.MAV_MISSION_ERROR
UNSUPPORTED_FRAME = mavlink2.MAV_MISSION_UNSUPPORTED_FRAME
UNSUPPORTED = mavlink2.MAV_MISSION_UNSUPPORTED
NO_SPACE = mavlink2.MAV_MISSION_NO_SPACE
INVALID_PARAMS = (mavlink2.MAV_MISSION_INVALID_PARAM1, mavlink2.MAV_MISSION_INVALID_PARAM2,
                  mavlink2.MAV_MISSION_INVALID_PARAM3, mavlink2.MAV_MISSION_INVALID_PARAM4)
INVALID_X = mavlink2.MAV_MISSION_INVALID_PARAM5_X
INVALID_Y = mavlink2.MAV_MISSION_INVALID_PARAM6_Y
INVALID_Z = mavlink2.MAV_MISSION_INVALID_PARAM7
INVALID_SEQUENCE = mavlink2.MAV_MISSION_INVALID_SEQUENCE
DENIED = mavlink2.MAV_MISSION_DENIED
CANCELLED = mavlink2.MAV_MISSION_OPERATION_CANCELLED

KNOWN_FRAMES = frozenset(mavlink2.enums["MAV_FRAME"]) - {mavlink2.MAV_FRAME_ENUM_END}
KNOWN_COMMANDS = frozenset(mavlink2.enums["MAV_CMD"]) - {mavlink2.MAV_CMD_ENUM_END}
GLOBAL_FRAMES = frozenset({0, 3, 5, 6, 10, 11})
"""MAV_FRAME_GLOBAL, _RELATIVE_ALT, _INT, _RELATIVE_ALT_INT, _TERRAIN_ALT, _TERRAIN_ALT_INT."""
LOCAL_SCALE = 1e4
"""MISSION_ITEM_INT carries local-frame x, y as metres * 1e4."""


@dataclass
class _Upload:
    source: Source
    mission_type: int
    count: int
    items: list[MissionItem] = field(default_factory=list)
    due_us: int = 0
    retries: int = 0


@dataclass(frozen=True)
class _Finished:
    """How the latest upload of a mission type ended: the uploader, the seq of the item that
    ended it, and the MISSION_ACK result sent."""

    source: Source
    seq: int
    result: int


def check_item(item: MissionItem) -> int:
    """MAV_MISSION_RESULT of one item: ACCEPTED or the reason it is refused."""
    if item.frame not in KNOWN_FRAMES:
        return UNSUPPORTED_FRAME
    if item.command not in KNOWN_COMMANDS:
        return UNSUPPORTED
    read = PARAMS_READ.get(item.command, frozenset({1, 2, 3, 4}))
    for number, code, value in zip((1, 2, 3, 4), INVALID_PARAMS,
                                   (item.param1, item.param2, item.param3, item.param4),
                                   strict=True):
        if math.isinf(value) or (math.isnan(value) and number in read):
            return code
    if math.isinf(item.z) or (math.isnan(item.z) and item.command in LOCATION_COMMANDS):
        return INVALID_Z
    if item.frame in GLOBAL_FRAMES:
        if abs(item.x) > 900_000_000:
            return INVALID_X
        if abs(item.y) > 1_800_000_000:
            return INVALID_Y
    return ACCEPTED


def without_nan(item: MissionItem) -> MissionItem:
    """The item as it is stored: an unused parameter sent as NaN becomes 0.0."""
    values = (item.param1, item.param2, item.param3, item.param4, item.z)
    if not any(math.isnan(v) for v in values):
        return item
    p1, p2, p3, p4, z = (0.0 if math.isnan(v) else v for v in values)
    return replace(item, param1=p1, param2=p2, param3=p3, param4=p4, z=z)


class MissionService:
    """Mission upload/download/clear/set-current for the three mission types.

    Args:
        outbox: where the protocol's replies and MISSION_CURRENT go
        telemetry: watched for the current item (MISSION_CURRENT, MISSION_ITEM_REACHED)
        vehicle: holds the missions (``mission``, ``set_mission``, ``set_mission_current``)
        clock: the update's simulated time (item re-request times)
        stats: the server's counters
    """

    def __init__(self, outbox: Outbox, telemetry: TelemetryCache, vehicle: VehicleApi,
                 clock: Clock, stats: Counter[str]) -> None:
        self._outbox = outbox
        self._vehicle = vehicle
        self._clock = clock
        self._stats = stats
        self._uploads: dict[int, _Upload] = {}
        self._finished: dict[int, _Finished] = {}
        self._last_current: int | None = None
        telemetry.observe(self._observe)

    def handlers(self) -> dict[str, Handler]:
        return {
            "MISSION_COUNT": self._on_count,
            "MISSION_ITEM_INT": self._on_item_int,
            "MISSION_ITEM": self._on_item_float,
            "MISSION_REQUEST_LIST": self._on_request_list,
            "MISSION_REQUEST_INT": self._on_request_int,
            "MISSION_REQUEST": self._on_request_float,
            "MISSION_CLEAR_ALL": self._on_clear_all,
            "MISSION_SET_CURRENT": self._on_set_current,
            "MISSION_ACK": self._on_ack,
        }

    @property
    def uploads_in_progress(self) -> int:
        return len(self._uploads)

    # --- upload -------------------------------------------------------------------------
    def _ack(self, source: Source, result: int, mission_type: int) -> None:
        self._outbox.send(self._outbox.mav.mission_ack_encode(
            source.sysid, source.compid, result, mission_type), source)

    def _request(self, upload: _Upload) -> None:
        seq = len(upload.items)
        self._outbox.send(self._outbox.mav.mission_request_int_encode(
            upload.source.sysid, upload.source.compid, seq, upload.mission_type), upload.source)
        upload.due_us = self._clock.now_us + ITEM_TIMEOUT_US

    def _on_count(self, m: MAVLinkMessage, source: Source) -> None:
        mission_type = m.mission_type
        if mission_type not in MISSION_TYPES:
            self._ack(source, UNSUPPORTED, mission_type)
            return
        active = self._uploads.get(mission_type)
        if active is not None and active.source != source:
            self._stats["mission_upload_busy"] += 1
            self._ack(source, DENIED, mission_type)
            return
        self._finished.pop(mission_type, None)
        if m.count > MAX_ITEMS:
            self._stats["mission_no_space"] += 1
            self._uploads.pop(mission_type, None)
            self._ack(source, NO_SPACE, mission_type)
            return
        if m.count == 0:
            self._uploads.pop(mission_type, None)
            self._store(source, mission_type, [])
            return
        upload = _Upload(source, mission_type, m.count)
        self._uploads[mission_type] = upload
        self._finished.pop(mission_type, None)
        self._request(upload)

    def _on_item_int(self, m: MAVLinkMessage, source: Source) -> None:
        self._on_item(m, source, m.x, m.y)

    def _on_item_float(self, m: MAVLinkMessage, source: Source) -> None:
        scale = 1e7 if m.frame in GLOBAL_FRAMES else LOCAL_SCALE
        x, y = m.x * scale, m.y * scale
        if not (math.isfinite(x) and math.isfinite(y)
                and abs(x) < 2**31 and abs(y) < 2**31):
            result = INVALID_X if not (math.isfinite(x) and abs(x) < 2**31) else INVALID_Y
            upload = self._uploads.pop(m.mission_type, None)
            if upload is not None and upload.source == source:
                self._finished[m.mission_type] = _Finished(source, m.seq, result)
            self._ack(source, result, m.mission_type)
            return
        self._on_item(m, source, round(x), round(y))

    def _on_item(self, m: MAVLinkMessage, source: Source, x: int, y: int) -> None:
        upload = self._uploads.get(m.mission_type)
        if upload is None or upload.source != source:
            finished = self._finished.get(m.mission_type)
            if finished is not None and finished.source == source and finished.seq == m.seq:
                self._stats["mission_final_item_repeated"] += 1
                self._ack(source, finished.result, m.mission_type)
                return
            self._stats["mission_item_unexpected"] += 1
            return
        expected = len(upload.items)
        if m.seq != expected:
            self._stats["mission_item_out_of_sequence"] += 1
            self._request(upload)
            return
        item = MissionItem(m.seq, m.frame, m.command, m.current, m.autocontinue, m.param1,
                           m.param2, m.param3, m.param4, x, y, m.z, m.mission_type)
        result = check_item(item)
        if result != ACCEPTED:
            self._stats["mission_item_refused"] += 1
            del self._uploads[m.mission_type]
            self._finished[m.mission_type] = _Finished(source, m.seq, result)
            self._ack(source, result, m.mission_type)
            return
        upload.items.append(without_nan(item))
        upload.retries = 0
        if len(upload.items) < upload.count:
            self._request(upload)
        else:
            del self._uploads[m.mission_type]
            result = self._store(source, m.mission_type, upload.items)
            self._finished[m.mission_type] = _Finished(source, m.seq, result)

    def _store(self, source: Source, mission_type: int, items: list[MissionItem]) -> int:
        """Hand the items to the vehicle and send the final MISSION_ACK; its result."""
        outcome = self._vehicle.set_mission(mission_type, items)
        if outcome.ok:
            result = ACCEPTED
        else:
            result = DENIED if outcome.result == Result.DENIED else ERROR
            if outcome.reason:
                self._outbox.statustext(4, outcome.reason, source)
        self._ack(source, result, mission_type)
        return result

    def next_due_us(self) -> int:
        """When a missing upload item is next re-requested [us of simulated time]."""
        due = NEVER_US
        for upload in self._uploads.values():
            if upload.due_us < due:
                due = upload.due_us
        return due

    def tick(self, now_us: int) -> None:
        for mission_type in list(self._uploads):
            upload = self._uploads[mission_type]
            if now_us < upload.due_us:
                continue
            if upload.retries >= ITEM_RETRIES:
                self._stats["mission_upload_timeout"] += 1
                del self._uploads[mission_type]
                self._ack(upload.source, CANCELLED, mission_type)
                continue
            upload.retries += 1
            self._stats["mission_item_retry"] += 1
            self._request(upload)

    # --- download -----------------------------------------------------------------------
    def _on_request_list(self, m: MAVLinkMessage, source: Source) -> None:
        if m.mission_type not in MISSION_TYPES:
            self._ack(source, UNSUPPORTED, m.mission_type)
            return
        count = len(self._vehicle.mission(m.mission_type))
        self._outbox.send(self._outbox.mav.mission_count_encode(
            source.sysid, source.compid, count, m.mission_type), source)

    def _item(self, m: MAVLinkMessage, source: Source) -> MissionItem | None:
        if m.mission_type not in MISSION_TYPES:
            self._ack(source, UNSUPPORTED, m.mission_type)
            return None
        items = self._vehicle.mission(m.mission_type)
        if not 0 <= m.seq < len(items):
            self._stats["mission_request_bad_seq"] += 1
            self._ack(source, INVALID_SEQUENCE, m.mission_type)
            return None
        return items[m.seq]

    def _on_request_int(self, m: MAVLinkMessage, source: Source) -> None:
        item = self._item(m, source)
        if item is None:
            return
        self._outbox.send(self._outbox.mav.mission_item_int_encode(
            source.sysid, source.compid, item.seq, item.frame, item.command, item.current,
            item.autocontinue, item.param1, item.param2, item.param3, item.param4, item.x,
            item.y, item.z, m.mission_type), source)

    def _on_request_float(self, m: MAVLinkMessage, source: Source) -> None:
        item = self._item(m, source)
        if item is None:
            return
        scale = 1e7 if item.frame in GLOBAL_FRAMES else LOCAL_SCALE
        self._outbox.send(self._outbox.mav.mission_item_encode(
            source.sysid, source.compid, item.seq, item.frame, item.command, item.current,
            item.autocontinue, item.param1, item.param2, item.param3, item.param4,
            item.x / scale, item.y / scale, item.z, m.mission_type), source)

    def _on_ack(self, m: MAVLinkMessage, source: Source) -> None:
        upload = self._uploads.get(m.mission_type)
        if upload is not None and upload.source == source:
            self._stats["mission_upload_cancelled_by_gcs"] += 1
            del self._uploads[m.mission_type]

    # --- clear / current ----------------------------------------------------------------
    def _on_clear_all(self, m: MAVLinkMessage, source: Source) -> None:
        if m.mission_type == MISSION_TYPE_ALL:
            types: tuple[int, ...] = MISSION_TYPES
        elif m.mission_type in MISSION_TYPES:
            types = (m.mission_type,)
        else:
            self._ack(source, UNSUPPORTED, m.mission_type)
            return
        result = ACCEPTED
        for mission_type in types:
            self._uploads.pop(mission_type, None)
            self._finished.pop(mission_type, None)
            if not self._vehicle.set_mission(mission_type, []).ok:
                result = ERROR
        self._ack(source, result, m.mission_type)

    def _on_set_current(self, m: MAVLinkMessage, source: Source) -> None:
        outcome = self._vehicle.set_mission_current(m.seq)
        if outcome.ok:
            self.announce_current(m.seq)
        else:
            self._stats["mission_set_current_refused"] += 1
            if outcome.reason:
                self._outbox.statustext(4, outcome.reason, source)

    def announce_current(self, seq: int) -> None:
        """Send MISSION_CURRENT ``seq`` to every link now."""
        total = len(self._vehicle.mission(0))
        self._outbox.send(self._outbox.mav.mission_current_encode(
            max(0, min(65535, seq)), max(0, min(65535, total))))

    def _observe(self, telemetry: Telemetry) -> None:
        current = telemetry.mission_current
        previous = self._last_current
        self._last_current = current
        if previous is None or current == previous:
            return
        if current > previous >= 0:
            self._outbox.send(self._outbox.mav.mission_item_reached_encode(
                min(65535, previous)))
        self.announce_current(current)
