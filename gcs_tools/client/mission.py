"""Mission: upload, download and clear the vehicle's mission with the MAVLink mission
protocol (MISSION_COUNT / MISSION_REQUEST_INT / MISSION_ITEM_INT / MISSION_ACK).

Items are gcs_tools.missionfiles.MissionItem (item 0 is home for ArduPilot); x, y travel as
1e7 deg integers in the global frames, 1e4 m otherwise. Silence for ``retry_s`` of the core's
clock resends the last message; ``timeout_s`` without an answer (default the core's
``answer_timeout_s``) gives up with VehicleTimeout.
"""

from __future__ import annotations

from collections.abc import Sequence

from gcs_tools.client.core import CommandRefused, Core, GcsError, VehicleTimeout, is_message
from gcs_tools.client.dialect import mavlink
from gcs_tools.client.param import ProgressCallback
from gcs_tools.missionfiles import GLOBAL_FRAMES, MissionItem


def mission_result_name(result: int) -> str:
    """MAV_MISSION_RESULT name without its prefix: 0 -> ACCEPTED, 4 -> NO_SPACE."""
    entry = mavlink.enums["MAV_MISSION_RESULT"].get(result)
    return entry.name.removeprefix("MAV_MISSION_") if entry else f"RESULT({result})"


def _xy_scale(frame: int) -> float:
    return 1e7 if frame in GLOBAL_FRAMES else 1e4


class Mission:
    """The mission of the vehicle of ``core`` (see the module docstring)."""

    def __init__(self, core: Core) -> None:
        self.core = core

    def _send_item(self, seq: int, item: MissionItem, mission_type: int) -> None:
        core = self.core
        scale = _xy_scale(item.frame)
        core.mav.mission_item_int_send(
            core.target_system, core.target_component, seq, item.frame, item.command,
            item.current, item.autocontinue, item.param1, item.param2, item.param3,
            item.param4, round(item.x * scale), round(item.y * scale), item.z, mission_type)

    def upload(self, items: Sequence[MissionItem], mission_type: int = 0,
               progress: ProgressCallback | None = None, timeout_s: float | None = None
               ) -> None:
        """Upload ``items``: MISSION_COUNT, then each MISSION_ITEM_INT the vehicle requests,
        until its MISSION_ACK. A MISSION_ACK other than ACCEPTED raises CommandRefused naming
        the result and the item; an ACCEPTED one before the last item was requested raises
        GcsError (the vehicle did not get the whole mission); ``timeout_s`` without a request
        raises VehicleTimeout. ``progress(items sent, count)`` at each new item."""
        core = self.core
        timeout = core.answer_timeout_s if timeout_s is None else timeout_s
        count = len(items)
        kinds = ("MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK")
        core.mav.mission_count_send(core.target_system, core.target_component, count,
                                    mission_type)
        resend_seq: int | None = None  # what silence resends: None the count, else that item
        last_seq = -1
        heard = core.now_s
        while True:
            if core.now_s - heard >= timeout:
                raise VehicleTimeout(f"mission upload stalled after item {last_seq} of {count} "
                                     f"({timeout:g} s)")
            msg = core.wait_for(lambda m: is_message(m, kinds, mission_type), core.retry_s)
            if msg is None:
                if resend_seq is None:
                    core.mav.mission_count_send(core.target_system, core.target_component,
                                                count, mission_type)
                else:
                    self._send_item(resend_seq, items[resend_seq], mission_type)
                continue
            heard = core.now_s
            if msg.get_type() == "MISSION_ACK":
                if msg.type != mavlink.MAV_MISSION_ACCEPTED:
                    where = f" (at item {last_seq})" if last_seq >= 0 else ""
                    raise CommandRefused(f"mission upload{where}", mission_result_name(msg.type))
                if last_seq != count - 1:
                    raise GcsError(f"the vehicle accepted the mission after item {last_seq} of "
                                   f"{count}")
                return
            if not 0 <= msg.seq < count:
                continue
            self._send_item(msg.seq, items[msg.seq], mission_type)
            resend_seq = msg.seq
            if msg.seq > last_seq:
                last_seq = msg.seq
                if progress is not None:
                    progress(msg.seq + 1, count)

    def _request(self, send, predicate, what: str, timeout_s: float | None):
        """``send()`` every retry_s until a message matches ``predicate`` (returned);
        VehicleTimeout naming ``what`` after ``timeout_s``."""
        core = self.core
        timeout = core.answer_timeout_s if timeout_s is None else timeout_s
        end = core.now_s + timeout
        while core.now_s < end:
            send()
            msg = core.wait_for(predicate, min(core.retry_s, end - core.now_s))
            if msg is not None:
                return msg
        raise VehicleTimeout(f"no {what} within {timeout:g} s")

    def download(self, mission_type: int = 0, progress: ProgressCallback | None = None,
                 timeout_s: float | None = None) -> list[MissionItem]:
        """The vehicle's items: MISSION_REQUEST_LIST -> MISSION_COUNT, MISSION_REQUEST_INT
        for each seq, then MISSION_ACK ACCEPTED. CommandRefused when the vehicle answers an
        item request with a MISSION_ACK."""
        core = self.core
        target = (core.target_system, core.target_component)
        count_msg = self._request(
            lambda: core.mav.mission_request_list_send(*target, mission_type),
            lambda m: is_message(m, "MISSION_COUNT", mission_type), "MISSION_COUNT", timeout_s)
        items: list[MissionItem] = []
        for seq in range(count_msg.count):
            msg = self._request(
                lambda seq=seq: core.mav.mission_request_int_send(*target, seq, mission_type),
                lambda m, seq=seq: (is_message(m, ("MISSION_ITEM_INT", "MISSION_ITEM"))
                                    and m.seq == seq) or is_message(m, "MISSION_ACK"),
                f"mission item {seq}", timeout_s)
            if msg.get_type() == "MISSION_ACK":
                raise CommandRefused(f"mission download of item {seq}",
                                     mission_result_name(msg.type))
            if msg.get_type() == "MISSION_ITEM_INT":
                scale = _xy_scale(msg.frame)
                x, y = msg.x / scale, msg.y / scale
            else:
                x, y = float(msg.x), float(msg.y)
            items.append(MissionItem(msg.frame, msg.command, msg.current, msg.autocontinue,
                                     float(msg.param1), float(msg.param2), float(msg.param3),
                                     float(msg.param4), x, y, float(msg.z)))
            if progress is not None:
                progress(seq + 1, count_msg.count)
        core.mav.mission_ack_send(*target, mavlink.MAV_MISSION_ACCEPTED, mission_type)
        return items

    def clear(self, mission_type: int = 0, timeout_s: float | None = None) -> None:
        """MISSION_CLEAR_ALL until its MISSION_ACK (CommandRefused unless ACCEPTED)."""
        core = self.core
        ack = self._request(
            lambda: core.mav.mission_clear_all_send(core.target_system, core.target_component,
                                                    mission_type),
            lambda m: is_message(m, "MISSION_ACK"), "MISSION_ACK for the mission clear",
            timeout_s)
        if ack.type != mavlink.MAV_MISSION_ACCEPTED:
            raise CommandRefused("mission clear", mission_result_name(ack.type))
