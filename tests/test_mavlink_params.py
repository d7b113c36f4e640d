"""PARAM protocol (list with constant count and every index, read by name/index, set with
range refusal) and the FTP NAKs."""

from __future__ import annotations

import struct

import pytest

from tests.mavlink_vehicle_double import Rig


@pytest.fixture
def rig():
    r = Rig()
    r.connect()
    yield r
    r.close()


def _value(rig: Rig):
    return rig.run_until(lambda m: m.get_type() == "PARAM_VALUE", max_ticks=3)[0]


def test_list_has_constant_count_every_index_and_is_paced(rig: Rig) -> None:
    rig.gcs.mav.param_request_list_send(1, 1)
    rig.step(1)
    assert rig.server.param_protocol.sending  # not all at once
    rig.run(200)
    values = [m for m in rig.received if m.get_type() == "PARAM_VALUE"]
    count = rig.params.count
    assert len(values) == count
    assert {m.param_count for m in values} == {count}
    assert sorted(m.param_index for m in values) == list(range(count))
    by_name = {m.param_id: m for m in values}
    assert by_name["SYSID_MYGCS"].param_value == 255.0 and by_name["SYSID_MYGCS"].param_type == 6
    float_names = [n for n in rig.params.names if rig.params.definition(n).kind == "float"]
    assert by_name[float_names[0]].param_type == 9


def test_read_by_name_and_index(rig: Rig) -> None:
    rig.gcs.mav.param_request_read_send(1, 1, b"FS_GCS_TIMEOUT", -1)
    got = _value(rig)
    assert got.param_id == "FS_GCS_TIMEOUT" and got.param_value == 5.0
    assert got.param_index == rig.params.index_of("FS_GCS_TIMEOUT")
    rig.gcs.mav.param_request_read_send(1, 1, b"", 0)
    assert _value(rig).param_id == rig.params.name_at(0)
    rig.gcs.mav.param_request_read_send(1, 1, b"NO_SUCH_PARAM", -1)
    rig.gcs.mav.param_request_read_send(1, 1, b"", 30000)
    rig.step(3)
    assert rig.server.stats["param_unknown"] == 2


def test_set_echoes_stored_value_and_refusal_echoes_unchanged(rig: Rig) -> None:
    rig.gcs.mav.param_set_send(1, 1, b"FS_GCS_TIMEOUT", 8.5, 9)
    got = _value(rig)
    assert got.param_value == 8.5 and rig.params.get("FS_GCS_TIMEOUT") == 8.5
    rig.gcs.mav.param_set_send(1, 1, b"FS_GCS_TIMEOUT", 1000.0, 9)  # range 2..120
    got = _value(rig)
    assert got.param_value == 8.5 and rig.params.get("FS_GCS_TIMEOUT") == 8.5
    text = rig.run_until(lambda m: m.get_type() == "STATUSTEXT", max_ticks=3)[0]
    assert "FS_GCS_TIMEOUT" in text.text
    rig.gcs.mav.param_set_send(1, 1, b"FS_GCS_TIMEOUT", float("nan"), 9)
    assert _value(rig).param_value == 8.5
    rig.gcs.mav.param_set_send(1, 1, b"SYSID_MYGCS", 250.0, 6)  # int: C-cast float
    got = _value(rig)
    assert got.param_value == 250.0 and rig.params.get("SYSID_MYGCS") == 250
    rig.gcs.mav.param_set_send(1, 1, b"NOPE", 1.0, 9)
    rig.run_until(lambda m: m.get_type() == "STATUSTEXT" and "NOPE" in m.text, max_ticks=3)
    assert rig.server.stats["param_set_refused"] == 2 and rig.server.stats["param_unknown"] == 1


def _ftp(rig: Rig, seq: int, opcode: int, session: int = 0, data: bytes = b""):
    payload = struct.pack("<HBBBBBBI", seq, session, opcode, len(data), 0, 0, 0, 0) + data
    rig.gcs.mav.file_transfer_protocol_send(0, 1, 1, list(payload.ljust(251, b"\0")))
    reply = rig.run_until(lambda m: m.get_type() == "FILE_TRANSFER_PROTOCOL", max_ticks=3)[0]
    assert (reply.target_system, reply.target_component) == (255, 190)
    return bytes(reply.payload)


def test_ftp_param_pck_nak_bytes(rig: Rig) -> None:
    reply = _ftp(rig, 41, 4, data=b"@PARAM/param.pck")
    assert reply[:14] == bytes([42, 0, 0, 129, 1, 4, 0, 0, 0, 0, 0, 0, 10, 0])
    assert len(reply) == 251


@pytest.mark.parametrize(("opcode", "reply_opcode", "error"), [
    (1, 129, 4), (5, 129, 4), (15, 129, 4), (7, 129, 4),
    (3, 129, 10), (6, 129, 10), (11, 129, 10), (14, 129, 10),
    (99, 129, 7), (0, 129, 7),
])
def test_ftp_other_opcodes_nak(rig: Rig, opcode: int, reply_opcode: int, error: int) -> None:
    reply = _ftp(rig, 65535, opcode, session=3)
    seq, session, op, size, req = struct.unpack_from("<HBBBB", reply)
    assert (seq, session, op, size, req, reply[12]) == (0, 3, reply_opcode, 1, opcode, error)


def test_ftp_reset_sessions_ack(rig: Rig) -> None:
    reply = _ftp(rig, 1, 2)
    assert struct.unpack_from("<HBBBB", reply) == (2, 0, 128, 0, 2)
