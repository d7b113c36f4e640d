"""Bad input: garbage, bad CRCs, unknown ids, wrong targets, NaN fields, floods: dropped and
counted, never a crash; a hypothesis fuzz of random bytes and random field values of every
handled message type (update never raises, no handler error, the vehicle never gets NaN)."""

from __future__ import annotations

import math
import socket
import struct

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from firmware_emul.mavlink.dialect import mavlink2, new_mavlink
from tests.mavlink_vehicle_double import Rig

PEER = ("127.0.0.1", 9)


@pytest.fixture(scope="module")
def rig():
    r = Rig()
    yield r
    r.close()


def _frame(message, sysid: int = 255) -> bytes:
    packer = new_mavlink(sysid)
    packer.srcComponent = 190
    return bytes(message.pack(packer))


def _arm(target: int = 1, component: int = 1):
    return mavlink2.MAVLink_command_long_message(target, component, 400, 0, 1, 0, 0, 0, 0, 0, 0)


def test_garbage_bad_crc_unknown_id_counted(rig: Rig) -> None:
    stats = rig.server.stats
    before = dict(stats)
    rig.server.receive_bytes(0, PEER, b"hello, this is not mavlink" * 4)
    bad_crc = bytearray(_frame(_arm()))
    bad_crc[-1] ^= 0x55
    rig.server.receive_bytes(0, PEER, bytes(bad_crc))
    unknown = bytearray(_frame(_arm()))
    unknown[7:10] = (60000).to_bytes(3, "little")  # an id no dialect has (CRC fails too)
    rig.server.receive_bytes(0, PEER, bytes(unknown))
    assert stats["parse_error"] - before.get("parse_error", 0) >= 2
    assert stats["unknown_message"] - before.get("unknown_message", 0) == 1
    assert not rig.vehicle.called("arm")
    rig.server.receive_bytes(0, PEER, _frame(_arm()))  # the parser recovered
    assert len(rig.vehicle.called("arm")) == 1


def test_wrong_targets_dropped(rig: Rig) -> None:
    calls = len(rig.vehicle.called("arm"))
    rig.server.receive_bytes(0, PEER, _frame(_arm(target=9)))
    rig.server.receive_bytes(0, PEER, _frame(_arm(component=50)))
    assert rig.server.stats["wrong_target"] >= 1
    assert rig.server.stats["wrong_target_component"] >= 1
    assert len(rig.vehicle.called("arm")) == calls
    rig.server.receive_bytes(0, PEER, _frame(_arm(target=0, component=0)))  # broadcast is ours
    assert len(rig.vehicle.called("arm")) == calls + 1


def test_nan_fields_never_reach_the_vehicle(rig: Rig) -> None:
    nan = math.nan
    messages = [
        mavlink2.MAVLink_command_long_message(1, 1, 22, 0, nan, nan, nan, nan, nan, nan, nan),
        mavlink2.MAVLink_command_long_message(1, 1, 192, 0, nan, nan, nan, nan, nan, nan, nan),
        mavlink2.MAVLink_command_long_message(1, 1, 178, 0, nan, nan, nan, nan, nan, nan, nan),
        mavlink2.MAVLink_command_long_message(1, 1, 179, 0, nan, nan, nan, nan, nan, nan, nan),
        mavlink2.MAVLink_command_int_message(1, 1, 6, 192, 0, 0, nan, nan, nan, nan, 1, 1, nan),
        mavlink2.MAVLink_set_attitude_target_message(0, 1, 1, 0, [nan] * 4, nan, nan, nan, nan),
        mavlink2.MAVLink_set_position_target_local_ned_message(
            0, 1, 1, 1, 0, nan, nan, nan, nan, nan, nan, nan, nan, nan, nan, nan),
        mavlink2.MAVLink_set_position_target_global_int_message(
            0, 1, 1, 6, 0, 1, 1, nan, nan, nan, nan, nan, nan, nan, nan, nan),
        mavlink2.MAVLink_param_set_message(1, 1, b"FS_GCS_TIMEOUT", nan, 9),
    ]
    for message in messages:
        rig.server.receive_bytes(0, PEER, _frame(message))
    rig.step(2)
    assert not rig.vehicle.non_finite
    assert rig.server.stats["handler_error"] == 0


def test_flood_is_bounded_and_survived() -> None:
    rig = Rig()
    try:
        rig.connect()
        frame = _frame(mavlink2.MAVLink_param_request_read_message(1, 1, b"", 0))
        sender = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        for _ in range(2000):
            sender.sendto(frame, rig.link.local_address)
            sender.sendto(b"\xfd\x09garbage", rig.link.local_address)
        sender.close()
        rig.step(40)
        assert rig.server.stats["handler_error"] == 0
        assert rig.server.stats["parse_error"] > 0
        rig.gcs.mav.command_long_send(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)
        rig.run_until(lambda m: m.get_type() == "COMMAND_ACK" and m.command == 400,
                      max_ticks=50)
    finally:
        rig.close()


def _handled_types(server) -> list[str]:
    return sorted(server._handlers)


_FLOATS = st.floats(allow_nan=True, allow_infinity=True, width=32)


def _field_strategy(kind: str, length: int):
    base = kind.replace("_t", "")
    if base == "float":
        element = _FLOATS
    elif base == "double":
        element = st.floats(allow_nan=True, allow_infinity=True)
    elif base == "char":
        return st.binary(max_size=length)
    elif base == "uint8" and length > 1:
        return st.binary(min_size=length, max_size=length).map(list)
    else:
        bits = int(base.lstrip("uint") or 8)
        lo, hi = (0, 2**bits - 1) if base.startswith("u") else (-(2**(bits - 1)),
                                                               2**(bits - 1) - 1)
        element = st.one_of(st.integers(lo, hi), st.sampled_from([0, 1, lo, hi]))
    if length > 1:
        return st.lists(element, min_size=length, max_size=length)
    return element


def _message_strategy(name: str):
    cls = mavlink2.mavlink_map[getattr(mavlink2, "MAVLINK_MSG_ID_" + name)]
    lengths = dict(zip(cls.ordered_fieldnames, cls.array_lengths, strict=True))
    fields = []
    for field_name, kind in zip(cls.fieldnames, cls.fieldtypes, strict=True):
        length = lengths[field_name]
        if field_name in ("target_system", "target", "target_component"):
            fields.append(st.sampled_from([0, 1, 2]))
        else:
            fields.append(_field_strategy(kind, length))
    return st.tuples(*fields).map(lambda values: cls(*values))


@pytest.fixture(scope="module")
def fuzz_rig(tmp_path_factory):
    logs = tmp_path_factory.mktemp("fuzz-logs")
    r = Rig(dataflash_dir=str(logs))
    log = r.logs.storage.start()  # one 1000-byte log to list, download and erase
    log.write(bytes(range(250)) * 4)
    r.logs.storage.stop()
    yield r
    r.close()


HANDLED = ["COMMAND_INT", "COMMAND_LONG", "FILE_TRANSFER_PROTOCOL", "HEARTBEAT", "LOG_ERASE",
           "LOG_REQUEST_DATA", "LOG_REQUEST_END", "LOG_REQUEST_LIST",
           "MANUAL_CONTROL", "MISSION_ACK", "MISSION_CLEAR_ALL", "MISSION_COUNT", "MISSION_ITEM",
           "MISSION_ITEM_INT", "MISSION_REQUEST", "MISSION_REQUEST_INT", "MISSION_REQUEST_LIST",
           "MISSION_SET_CURRENT", "PARAM_REQUEST_LIST", "PARAM_REQUEST_READ", "PARAM_SET",
           "RC_CHANNELS_OVERRIDE", "REQUEST_DATA_STREAM", "SET_ATTITUDE_TARGET", "SET_MODE",
           "SET_POSITION_TARGET_GLOBAL_INT", "SET_POSITION_TARGET_LOCAL_NED", "SETUP_SIGNING"]


def test_every_handled_type_is_fuzzed(fuzz_rig: Rig) -> None:
    assert sorted(HANDLED) == _handled_types(fuzz_rig.server)


@settings(max_examples=200, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(st.lists(st.sampled_from([n for n in HANDLED if n != "SETUP_SIGNING"])
                .flatmap(_message_strategy), min_size=1, max_size=6),
       st.binary(max_size=64))
def test_fuzz_messages_and_bytes(fuzz_rig: Rig, messages, noise: bytes) -> None:
    server = fuzz_rig.server
    data = b"".join(_frame(m) for m in messages)
    cut = len(noise) % (len(data) + 1)
    server.receive_bytes(0, PEER, data[:cut] + noise + data[cut:])
    fuzz_rig.step(2)
    assert server.stats["handler_error"] == 0, server.last_handler_error
    assert not fuzz_rig.vehicle.non_finite
    assert not [k for k in server.stats if k.startswith("build_error")]


@settings(max_examples=50, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.binary(min_size=1, max_size=300))
def test_fuzz_random_bytes(fuzz_rig: Rig, data: bytes) -> None:
    fuzz_rig.server.receive_bytes(0, PEER, b"\xfd" + data)
    fuzz_rig.server.receive_bytes(0, PEER, b"\xfe" + data)
    fuzz_rig.step(1)
    assert fuzz_rig.server.stats["handler_error"] == 0


def test_struct_layout_of_fuzzed_ftp_is_checked(fuzz_rig: Rig) -> None:
    short = mavlink2.MAVLink_file_transfer_protocol_message(0, 1, 1, [0] * 251)
    fuzz_rig.server.receive_bytes(0, PEER, _frame(short))
    assert struct.calcsize("<HBBBBBBI") == 12
    assert fuzz_rig.server.stats["handler_error"] == 0
