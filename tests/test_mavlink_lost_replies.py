"""No exchange ends in doubt when its final message is lost: a UDP relay between the vehicle's
MAVLink server and a pymavlink client drops one chosen vehicle -> client frame, the client
re-sends its last request as a GCS does on a timeout, and the vehicle answers again (mission
upload's final MISSION_ACK, also for a refused item; mission download's last item and its
count; MISSION_CLEAR_ALL; PARAM_SET's echo; PARAM_REQUEST_LIST's last value; an FTP NAK; a
COMMAND_ACK; a log's LOG_ENTRY and its last LOG_DATA)."""

from __future__ import annotations

import socket
import struct
from collections.abc import Callable

import pytest

from firmware_emul.mavlink.dialect import mavlink2
from tests.mavlink_vehicle_double import Rig

NAV_WAYPOINT = 16
WAIT_TICKS = 250
"""How long the client waits for an answer before it re-sends [ticks of 2 ms simulated]."""


class LossyRelay:
    """A UDP relay: what the vehicle sends goes on to the client except one frame matching the
    drop rule; what the client sends goes back to the vehicle."""

    def __init__(self) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.setblocking(False)
        self.client: tuple[str, int] | None = None
        self.vehicle: tuple[str, int] | None = None
        self._parser = mavlink2.MAVLink(None)
        self._parser.robust_parsing = True
        self.drop_rule: Callable[[object], bool] | None = None
        self.dropped: list = []

    @property
    def address(self) -> tuple[str, int]:
        host, port = self.sock.getsockname()[:2]
        return str(host), int(port)

    def pump(self) -> None:
        while True:
            try:
                data, address = self.sock.recvfrom(65535)
            except BlockingIOError:
                return
            if address == self.client:
                if self.vehicle is not None:
                    self.sock.sendto(data, self.vehicle)
                continue
            self.vehicle = address
            messages = self._parser.parse_buffer(data) or []
            rule = self.drop_rule
            if rule is not None and any(rule(m) for m in messages):
                self.dropped += messages
                self.drop_rule = None
                continue
            if self.client is not None:
                self.sock.sendto(data, self.client)

    def close(self) -> None:
        self.sock.close()


class LossyRig(Rig):
    """The Rig with the relay between its link and its client."""

    def __init__(self, dataflash_dir: str | None = None) -> None:
        self.relay = LossyRelay()
        super().__init__(udp_target=self.relay.address, dataflash_dir=dataflash_dir)
        self.relay.client = ("127.0.0.1", self.gcs.port.getsockname()[1])

    def step(self, ticks: int = 1) -> None:
        for _ in range(ticks):
            super().step(1)
            self.relay.pump()

    def close(self) -> None:
        super().close()
        self.relay.close()


@pytest.fixture
def rig():
    r = LossyRig()
    r.connect()
    yield r
    r.close()


def _kind(kind: str) -> Callable[[object], bool]:
    return lambda m: m.get_type() == kind


def _answered_after_loss(rig: LossyRig, request: Callable[[], None],
                         answer: Callable[[object], bool]) -> object:
    """Drop the first answer to ``request``; the client waits, sends the request again and
    gets the answer. The answer."""
    rig.relay.drop_rule = answer
    request()
    with pytest.raises(AssertionError, match="no matching message"):
        rig.run_until(answer, max_ticks=WAIT_TICKS)
    assert rig.relay.dropped and rig.relay.drop_rule is None
    request()
    return rig.run_until(answer, max_ticks=WAIT_TICKS)[0]


def _item(rig: Rig, seq: int, z: float = 20.0) -> Callable[[], None]:
    return lambda: rig.gcs.mav.mission_item_int_send(
        1, 1, seq, 6, NAV_WAYPOINT, 0, 1, 0, 0, 0, 0, 522300000 + seq, 210100000, z, 0)


def _request_items(rig: Rig, count: int) -> None:
    rig.gcs.mav.mission_count_send(1, 1, count, 0)
    for seq in range(count - 1):
        assert rig.run_until(_kind("MISSION_REQUEST_INT"))[0].seq == seq
        _item(rig, seq)()
    assert rig.run_until(_kind("MISSION_REQUEST_INT"))[0].seq == count - 1


def test_upload_whose_final_ack_is_lost_is_acknowledged_again(rig: LossyRig) -> None:
    _request_items(rig, 3)
    ack = _answered_after_loss(rig, _item(rig, 2), _kind("MISSION_ACK"))
    assert ack.type == mavlink2.MAV_MISSION_ACCEPTED and ack.mission_type == 0
    assert len(rig.vehicle.called("set_mission")) == 1  # stored once
    assert [i.seq for i in rig.vehicle.missions[0]] == [0, 1, 2]
    assert rig.server.stats["mission_final_item_repeated"] == 1
    assert rig.server.stats["mission_item_unexpected"] == 0
    rig.gcs.mav.mission_count_send(1, 1, 1, 0)  # a new upload forgets the old one
    rig.run_until(_kind("MISSION_REQUEST_INT"))
    rig.gcs.mav.mission_ack_send(1, 1, mavlink2.MAV_MISSION_OPERATION_CANCELLED, 0)
    rig.step(3)
    _item(rig, 2)()
    rig.step(5)
    assert rig.server.stats["mission_item_unexpected"] == 1


def test_refused_final_item_gets_the_same_refusal_again(rig: LossyRig) -> None:
    _request_items(rig, 2)
    ack = _answered_after_loss(rig, _item(rig, 1, z=float("nan")), _kind("MISSION_ACK"))
    assert ack.type == mavlink2.MAV_MISSION_INVALID_PARAM7
    assert not rig.vehicle.called("set_mission")


def test_lost_download_item_count_and_clear_ack_are_answered_again(rig: LossyRig) -> None:
    _request_items(rig, 2)
    _item(rig, 1)()
    rig.run_until(_kind("MISSION_ACK"))
    count = _answered_after_loss(rig, lambda: rig.gcs.mav.mission_request_list_send(1, 1, 0),
                                 _kind("MISSION_COUNT"))
    assert count.count == 2
    item = _answered_after_loss(rig, lambda: rig.gcs.mav.mission_request_int_send(1, 1, 1, 0),
                                _kind("MISSION_ITEM_INT"))
    assert (item.seq, item.x) == (1, 522300001)
    ack = _answered_after_loss(rig, lambda: rig.gcs.mav.mission_clear_all_send(1, 1, 0),
                               _kind("MISSION_ACK"))
    assert ack.type == mavlink2.MAV_MISSION_ACCEPTED and rig.vehicle.missions[0] == []


def test_lost_param_set_echo_is_sent_again(rig: LossyRig) -> None:
    def echo(m) -> bool:
        return m.get_type() == "PARAM_VALUE" and m.param_id == "WPNAV_SPEED"

    value = _answered_after_loss(
        rig, lambda: rig.gcs.mav.param_set_send(1, 1, b"WPNAV_SPEED", 820.0, 9), echo)
    assert value.param_value == 820.0 and rig.params.get("WPNAV_SPEED") == 820.0
    assert value.param_index == rig.params.index_of("WPNAV_SPEED")


def test_param_list_whose_last_value_is_lost_is_completed_by_a_read(rig: LossyRig) -> None:
    last = rig.params.count - 1

    def last_value(m) -> bool:
        return m.get_type() == "PARAM_VALUE" and m.param_index == last

    rig.relay.drop_rule = last_value
    rig.gcs.mav.param_request_list_send(1, 1)
    rig.run(rig.params.count // 5 + 50)
    indexes = {m.param_index for m in rig.received if m.get_type() == "PARAM_VALUE"}
    assert indexes == set(range(last)) and rig.relay.dropped
    rig.gcs.mav.param_request_read_send(1, 1, b"", last)  # the GCS asks for the gap
    got = rig.run_until(last_value, max_ticks=WAIT_TICKS)[0]
    assert got.param_id == rig.params.name_at(last) and got.param_count == rig.params.count


def test_lost_ftp_nak_is_sent_again_for_the_same_request(rig: LossyRig) -> None:
    path = b"@PARAM/param.pck"
    payload = struct.pack("<HBBBBBBI", 7, 0, 4, len(path), 0, 0, 0, 0) + path
    payload += bytes(251 - len(payload))
    nak = _answered_after_loss(
        rig, lambda: rig.gcs.mav.file_transfer_protocol_send(0, 1, 1, list(payload)),
        _kind("FILE_TRANSFER_PROTOCOL"))
    seq, _session, opcode, size, req_opcode = struct.unpack_from("<HBBBB", bytes(nak.payload))
    assert (seq, opcode, size, req_opcode, nak.payload[12]) == (8, 129, 1, 4, 10)


def test_lost_command_ack_is_answered_without_running_the_command_twice(rig: LossyRig) -> None:
    confirmation = [0]

    def arm() -> None:
        rig.gcs.mav.command_long_send(1, 1, 400, confirmation[0], 1, 0, 0, 0, 0, 0, 0)
        confirmation[0] += 1  # a retry carries confirmation 1, as MAVSDK and QGC send it

    ack = _answered_after_loss(rig, arm, _kind("COMMAND_ACK"))
    assert ack.command == 400 and ack.result == 0
    assert rig.vehicle.called("arm") == [(False,)]
    assert rig.server.stats["command_duplicate"] == 1


def test_lost_log_entry_and_last_log_data_are_answered_again(tmp_path) -> None:
    """A GCS that misses the LOG_ENTRY or the last LOG_DATA of a download asks again (for the
    same offset) and gets the same bytes: the log protocol keeps no state to go wrong."""
    logs = tmp_path / "logs"
    logs.mkdir()
    onboard = bytes(range(256)) * 2 + b"end"  # 515 bytes: the last LOG_DATA carries 65
    (logs / "00000001.BIN").write_bytes(onboard)
    (logs / "LASTLOG.TXT").write_text("1\n")
    rig = LossyRig(dataflash_dir=str(logs))
    try:
        rig.connect()
        entry = _answered_after_loss(
            rig, lambda: rig.gcs.mav.log_request_list_send(1, 1, 0, 0xFFFF), _kind("LOG_ENTRY"))
        assert (entry.id, entry.num_logs, entry.size) == (1, 1, len(onboard))
        last = len(onboard) // 90 * 90

        def last_data(m) -> bool:
            return m.get_type() == "LOG_DATA" and m.ofs == last

        data = _answered_after_loss(
            rig, lambda: rig.gcs.mav.log_request_data_send(1, 1, 1, last, 90), last_data)
        assert bytes(data.data[:data.count]) == onboard[last:]
    finally:
        rig.close()
