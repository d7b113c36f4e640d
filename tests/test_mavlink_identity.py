"""Identity: HEARTBEAT, AUTOPILOT_VERSION, the GCS heartbeat, and QGroundControl's connect
sequence (CLIENTS.md) step by step against the server over UDP."""

from __future__ import annotations

import struct
from dataclasses import replace

import pytest

from firmware_emul.mavlink.heartbeat import CAPABILITIES, FLIGHT_SW_VERSION
from firmware_emul.mavlink.tlog import TLOG_EPOCH_US
from tests.mavlink_vehicle_double import TICK_US, Rig


@pytest.fixture
def rig():
    r = Rig()
    r.connect()
    yield r
    r.close()


def _of(messages, kind):
    return [m for m in messages if m.get_type() == kind]


def test_heartbeat_identity_and_rate(rig: Rig) -> None:
    rig.clear()
    rig.run(5000)  # 10 s
    beats = _of(rig.received, "HEARTBEAT")
    assert len(beats) == 10
    beat = beats[0]
    assert beat.get_srcSystem() == 1 and beat.get_srcComponent() == 1
    assert (beat.type, beat.autopilot) == (2, 3)
    assert beat.base_mode == 1 | 16 | 64  # custom, stabilize, manual input
    assert (beat.custom_mode, beat.system_status) == (0, 3)
    assert beat.get_msgbuf()[0] == 0xFD  # MAVLink 2


def test_extra_heartbeat_after_arm_and_mode_change(rig: Rig) -> None:
    rig.step(10)
    rig.drain()
    rig.gcs.mav.command_long_send(1, 1, 176, 0, 1, 4, 0, 0, 0, 0, 0)  # GUIDED
    got = rig.run_until(lambda m: m.get_type() == "HEARTBEAT", max_ticks=5)
    assert got[0].custom_mode == 4 and got[0].base_mode & 8
    rig.gcs.mav.command_long_send(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)
    got = rig.run_until(lambda m: m.get_type() == "HEARTBEAT", max_ticks=5)
    assert got[0].base_mode & 128


def test_mode_change_seen_in_telemetry_gets_a_heartbeat(rig: Rig) -> None:
    rig.step(10)
    rig.drain()
    rig.vehicle.state = replace(rig.vehicle.state, custom_mode=9, system_status=5)  # failsafe LAND
    got = rig.run_until(lambda m: m.get_type() == "HEARTBEAT", max_ticks=60)  # < 0.12 s
    assert (got[0].custom_mode, got[0].system_status) == (9, 5)


def test_autopilot_version_fields(rig: Rig) -> None:
    rig.gcs.mav.command_long_send(1, 1, 520, 0, 1, 0, 0, 0, 0, 0, 0)
    version = rig.run_until(lambda m: m.get_type() == "AUTOPILOT_VERSION", max_ticks=5)[0]
    assert version.flight_sw_version == FLIGHT_SW_VERSION == 0x040500FF
    for bit in (8192, 4, 8, 2, 64, 128, 256, 16384, 32768):
        assert version.capabilities & bit
    assert not version.capabilities & 32  # no FTP advertised
    assert version.capabilities == CAPABILITIES
    assert version.uid != 0


def test_gcs_heartbeat_forwarded_and_other_vehicles_ignored(rig: Rig) -> None:
    rig.gcs.mav.heartbeat_send(6, 8, 0, 0, 0)
    rig.step(2)
    calls = rig.vehicle.called("gcs_heartbeat")
    assert calls and calls[0][0] == 255
    other = Rig()
    try:
        other.gcs.mav.srcSystem = 7
        rig.gcs.mav.srcSystem = 7
        rig.gcs.mav.heartbeat_send(2, 3, 0, 0, 0)  # another vehicle
        rig.step(2)
        assert len(rig.vehicle.called("gcs_heartbeat")) == 1
        assert rig.server.stats["other_vehicle_heartbeat"] == 1
    finally:
        other.close()


def test_qgroundcontrol_connect_sequence(rig: Rig) -> None:
    """CLIENTS.md: the steps QGroundControl takes, each answered at once."""
    mav = rig.gcs.mav
    acks = lambda cmd: (lambda m: m.get_type() == "COMMAND_ACK" and m.command == cmd)  # noqa: E731
    # 1. AUTOPILOT_VERSION via REQUEST_MESSAGE
    mav.command_long_send(1, 1, 512, 0, 148, 0, 0, 0, 0, 0, 0)
    ack = rig.run_until(acks(512), max_ticks=3)[0]
    assert ack.result == 0 and (ack.target_system, ack.target_component) == (255, 190)
    rig.run_until(lambda m: m.get_type() == "AUTOPILOT_VERSION", max_ticks=3)
    # 2. PROTOCOL_VERSION, AVAILABLE_MODES, component metadata: UNSUPPORTED at once
    for message_id in (300, 435, 397, 395):
        mav.command_long_send(1, 1, 512, 0, message_id, 0, 0, 0, 0, 0, 0)
        assert rig.run_until(acks(512), max_ticks=2)[0].result == 3
    # 3. FTP param.pck -> NAK FileNotFound, then the parameter list
    payload = struct.pack("<HBBBBBBI", 7, 0, 4, 16, 0, 0, 0, 0) + b"@PARAM/param.pck"
    mav.file_transfer_protocol_send(0, 1, 1, list(payload.ljust(251, b"\0")))
    nak = rig.run_until(lambda m: m.get_type() == "FILE_TRANSFER_PROTOCOL", max_ticks=3)[0]
    seq, _, opcode, size, req_opcode = struct.unpack_from("<HBBBB", bytes(nak.payload))
    assert (seq, opcode, size, req_opcode, nak.payload[12]) == (8, 129, 1, 4, 10)
    mav.param_request_list_send(1, 1)
    count = rig.params.count
    seen: set[int] = set()
    for _ in range(400):
        rig.step()
        for m in rig.drain():
            if m.get_type() == "PARAM_VALUE":
                assert m.param_count == count
                seen.add(m.param_index)
        if len(seen) == count:
            break
    assert seen == set(range(count))
    # 4. mission lists of the three types
    for mission_type in (0, 1, 2):
        mav.mission_request_list_send(1, 1, mission_type)
        got = rig.run_until(lambda m: m.get_type() == "MISSION_COUNT", max_ticks=3)[0]
        assert (got.count, got.mission_type) == (0, mission_type)
    # 5. streams: REQUEST_DATA_STREAM and SET_MESSAGE_INTERVAL for HOME_POSITION / EXT_SYS_STATE
    mav.request_data_stream_send(1, 1, 0, 4, 1)
    for message_id in (242, 245):
        mav.command_long_send(1, 1, 511, 0, message_id, 1_000_000, 0, 0, 0, 0, 0)
        assert rig.run_until(acks(511), max_ticks=3)[0].result == 0
    rig.clear()
    rig.run(1000)
    kinds = {m.get_type() for m in rig.received}
    for kind in ("ATTITUDE", "GLOBAL_POSITION_INT", "SYS_STATUS", "GPS_RAW_INT", "VFR_HUD",
                 "BATTERY_STATUS", "HOME_POSITION", "EXTENDED_SYS_STATE", "MISSION_CURRENT",
                 "SYSTEM_TIME", "HEARTBEAT"):
        assert kind in kinds, kind
    assert rig.server.stats["handler_error"] == 0


def test_system_time_counts_simulated_time(rig: Rig) -> None:
    rig.gcs.mav.command_long_send(1, 1, 512, 0, 2, 0, 0, 0, 0, 0, 0)
    before = rig.now_us
    rig.clear()
    got = rig.run_until(lambda m: m.get_type() == "SYSTEM_TIME", max_ticks=3)[0]
    assert TLOG_EPOCH_US + before <= got.time_unix_usec <= TLOG_EPOCH_US + before + 3 * TICK_US
