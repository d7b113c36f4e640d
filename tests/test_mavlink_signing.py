"""MAVLink 2 signing: unsigned and badly signed messages dropped and counted, signed ones
accepted and answered signed, replays refused, SETUP_SIGNING provisioning, load_key."""

from __future__ import annotations

import os
import socket
import time

import pytest

from firmware_emul.mavlink.dialect import mavlink2, new_mavlink
from firmware_emul.mavlink.links import TcpServerLink, UdpOutLink
from firmware_emul.mavlink.server import MavlinkServer
from firmware_emul.mavlink.signing import (
    BOOT_ADVANCE,
    MAX_STREAMS,
    SAVE_LEASE,
    SigningFile,
    load_key,
    load_signing_file,
    passphrase_key,
    save_signing_file,
    signing_timestamp,
)
from tests.mavlink_vehicle_double import TICK_US, Rig

KEY = passphrase_key("hornet test")


def _arm_frame(packer) -> bytes:
    frame = bytes(packer.command_long_encode(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0).pack(packer))
    packer.seq = (packer.seq + 1) & 0xFF
    return frame


def _gcs_packer(key: bytes | None, timestamp: int):
    packer = new_mavlink(255)
    packer.srcComponent = 190
    if key is not None:
        packer.signing.secret_key = key
        packer.signing.sign_outgoing = True
        packer.signing.link_id = 3
        packer.signing.timestamp = timestamp
    return packer


@pytest.fixture
def rig():
    r = Rig(signing_key=KEY)
    yield r
    r.close()


def test_unsigned_dropped_signed_accepted_and_answered_signed(rig: Rig) -> None:
    rig.connect()
    rig.gcs.mav.command_long_send(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)
    rig.step(3)
    assert not rig.vehicle.called("arm") and rig.server.stats["signing_unsigned"] == 1
    rig.gcs.setup_signing(KEY, sign_outgoing=True)
    rig.gcs.mav.command_long_send(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)
    ack = rig.run_until(lambda m: m.get_type() == "COMMAND_ACK", max_ticks=5)[0]
    assert ack.result == 0 and ack._signed  # the client verified our signature
    assert rig.vehicle.called("arm") == [(False,)]


def test_replay_and_bad_signature_refused(rig: Rig) -> None:
    peer = ("127.0.0.1", 1)
    packer = _gcs_packer(KEY, signing_timestamp(0) + 100)
    frame = _arm_frame(packer)
    rig.server.receive_bytes(0, peer, frame)
    assert len(rig.vehicle.called("arm")) == 1
    rig.server.receive_bytes(0, peer, frame)  # the same frame again
    assert rig.server.stats["signing_replay"] == 1
    bad = bytearray(_arm_frame(packer))
    bad[-1] ^= 0xFF
    rig.server.receive_bytes(0, peer, bytes(bad))
    assert rig.server.stats["signing_bad_signature"] == 1
    wrong_key = _gcs_packer(bytes(32 * [7]), signing_timestamp(0) + 10_000)
    rig.server.receive_bytes(0, peer, _arm_frame(wrong_key))
    assert rig.server.stats["signing_bad_signature"] == 2
    assert len(rig.vehicle.called("arm")) == 1


def test_radio_status_accepted_unsigned(rig: Rig) -> None:
    packer = _gcs_packer(None, 0)
    frame = bytes(packer.radio_status_encode(200, 190, 100, 100, 50, 0, 0).pack(packer))
    rig.server.receive_bytes(0, ("127.0.0.1", 1), frame)
    assert rig.server.stats["ignored_RADIO_STATUS"] == 1
    assert rig.server.stats["signing_unsigned"] == 0


def test_setup_signing_provisions_and_stores_the_key(tmp_path) -> None:
    key_file = tmp_path / "signing.key"
    rig = Rig(key_file=str(key_file))
    try:
        rig.connect()
        rig.gcs.mav.setup_signing_send(1, 1, list(KEY), signing_timestamp(0))
        rig.step(2)
        assert rig.server.signing.enabled and key_file.read_bytes()[:32] == KEY
        assert oct(key_file.stat().st_mode & 0o777) == "0o600"
        stored = load_signing_file(key_file)
        assert stored.key == KEY and stored.timestamp > signing_timestamp(0)
        rig.gcs.mav.command_long_send(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)
        rig.step(2)
        assert not rig.vehicle.called("arm")
        rig.gcs.setup_signing(KEY, sign_outgoing=True)
        rig.gcs.mav.setup_signing_send(1, 1, [0] * 32, 0)  # all zeros: signing off
        rig.step(2)
        assert not rig.server.signing.enabled and not key_file.exists()
    finally:
        rig.close()


def test_load_key_formats_and_errors(tmp_path) -> None:
    raw = tmp_path / "raw.key"
    raw.write_bytes(KEY)
    text = tmp_path / "hex.key"
    text.write_text(KEY.hex().upper() + "\n")
    assert load_key(raw) == load_key(text) == KEY
    short = tmp_path / "short.key"
    short.write_bytes(b"abc")
    with pytest.raises(ValueError, match="32 raw bytes or 64 hex"):
        load_key(short)
    bad_hex = tmp_path / "badhex.key"
    bad_hex.write_text("zz" * 32)
    with pytest.raises(ValueError, match="badhex.key"):
        load_key(bad_hex)
    with pytest.raises(ValueError, match="cannot read"):
        load_key(os.path.join(str(tmp_path), "missing.key"))


def test_outgoing_frames_are_signed(rig: Rig) -> None:
    rig.connect()
    beat = next(m for m in rig.received if m.get_type() == "HEARTBEAT")
    frame = beat.get_msgbuf()
    assert frame[2] & mavlink2.MAVLINK_IFLAG_SIGNED


# --- replay protection across connections, time and restarts ----------------------------------
GCS_AHEAD = 365 * 86_400 * 100_000
"""The client's signing clock runs a year ahead of the vehicle's UTC [10 us] (a GCS on the wall
clock, a vehicle whose GPS time is the simulated 2025): the vehicle's clock follows the GCS's."""


def _sent(conn, message) -> bytes:
    """Send ``message`` from a pymavlink connection; the bytes on the wire (the capture)."""
    frame = bytes(message.pack(conn.mav))
    conn.mav.seq = (conn.mav.seq + 1) & 0xFF
    conn.write(frame)
    return frame


def _replay_same_socket(rig: Rig, frame: bytes) -> None:
    """The captured frame again from the client's own socket."""
    rig.gcs.write(frame)
    rig.step(3)


def _replay_udp(rig: Rig, frame: bytes) -> None:
    """The captured frame from a new UDP port."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.sendto(frame, rig.link.local_address)
        rig.step(3)


def _replay_tcp(rig: Rig, tcp: TcpServerLink, frame: bytes) -> None:
    """The captured frame over a new TCP connection."""
    with socket.create_connection(tcp.local_address, timeout=5) as sock:
        rig.step(2)
        sock.sendall(frame)
        for _ in range(20):
            rig.step(1)
            time.sleep(0.001)  # let loopback deliver; the outcome never depends on it


def _wpnav(rig: Rig) -> float:
    return rig.params.get("WPNAV_SPEED")


def _obeys_fresh_commands(rig: Rig, value: float) -> None:
    arms = len(rig.vehicle.called("arm"))
    rig.gcs.mav.param_set_send(1, 1, b"WPNAV_SPEED", value, 9)
    rig.gcs.mav.command_long_send(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)
    rig.run_until(lambda m: m.get_type() == "COMMAND_ACK", max_ticks=10)
    assert _wpnav(rig) == value and len(rig.vehicle.called("arm")) == arms + 1


def test_captured_commands_replayed_over_every_route_are_refused(tmp_path) -> None:
    key_file = tmp_path / "signing.key"
    key_file.write_bytes(KEY)
    tcp = TcpServerLink(("127.0.0.1", 0))
    rig = Rig(extra_links=(tcp,), key_file=str(key_file))
    try:
        rig.gcs.setup_signing(KEY, sign_outgoing=True, link_id=3,
                              initial_timestamp=signing_timestamp(0) + GCS_AHEAD)
        rig.run(10)  # the client learns our address (it refuses our frames: a year behind)
        rig.gcs.mav.heartbeat_send(6, 8, 0, 0, 0)  # our clock follows the GCS's from here
        rig.connect()
        param_set = _sent(rig.gcs, rig.gcs.mav.param_set_encode(1, 1, b"WPNAV_SPEED", 750, 9))
        arm = _sent(rig.gcs, rig.gcs.mav.command_long_encode(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0))
        rig.run_until(lambda m: m.get_type() == "COMMAND_ACK", max_ticks=10)
        assert _wpnav(rig) == 750 and len(rig.vehicle.called("arm")) == 1
        _obeys_fresh_commands(rig, 600)

        def refused(route, counter: str, value: float) -> None:
            before = rig.server.stats[counter]
            arms = len(rig.vehicle.called("arm"))
            route(param_set)
            route(arm)
            assert rig.server.stats[counter] == before + 2, route
            assert _wpnav(rig) == value and len(rig.vehicle.called("arm")) == arms

        refused(lambda frame: _replay_same_socket(rig, frame), "signing_replay", 600)
        refused(lambda frame: _replay_udp(rig, frame), "signing_replay", 600)
        refused(lambda frame: _replay_tcp(rig, tcp, frame), "signing_replay", 600)
        _obeys_fresh_commands(rig, 650)
        rig.now_us += 66_000_000
        rig.step(5)
        refused(lambda frame: _replay_udp(rig, frame), "signing_replay", 650)
        refused(lambda frame: _replay_tcp(rig, tcp, frame), "signing_replay", 650)
        _obeys_fresh_commands(rig, 700)

        # A restart without a clean shutdown (the process killed): links gone, nothing saved
        # at close. The new server's simulated time starts at 0 again.
        before_restart = rig.server.signing.clock()
        for link in rig.server.links:
            link.close()
        rig.link = UdpOutLink(target=rig.link.target)
        tcp = TcpServerLink(("127.0.0.1", 0))
        rig.server = MavlinkServer(rig.vehicle, rig.params, (rig.link, tcp), 1,
                                   signing_key_file=str(key_file))
        rig.now_us = 0
        rig.step(1)
        assert rig.server.signing.clock() > before_restart  # not rewound
        rig.connect()  # the client accepts our signed heartbeat: our stream moved on
        refused(lambda frame: _replay_same_socket(rig, frame), "signing_old_timestamp", 700)
        refused(lambda frame: _replay_udp(rig, frame), "signing_old_timestamp", 700)
        refused(lambda frame: _replay_tcp(rig, tcp, frame), "signing_old_timestamp", 700)
        _obeys_fresh_commands(rig, 800)
        assert rig.server.stats["handler_error"] == 0
    finally:
        rig.close()


def test_restart_restores_the_clock_a_minute_past_the_stored_one(tmp_path) -> None:
    key_file = tmp_path / "signing.key"
    key_file.write_text(KEY.hex() + "\n")
    rig = Rig(key_file=str(key_file))
    try:
        rig.connect()
        rig.step(100)
        rig.server.close()  # a clean shutdown stores the clock
        stored = load_signing_file(key_file)
        assert stored.key == KEY and stored.text
        assert stored.timestamp >= signing_timestamp(rig.now_us - TICK_US)
        assert key_file.read_text().split()[0] == KEY.hex()
        restarted = MavlinkServer(rig.vehicle, rig.params, (), 1, signing_key_file=str(key_file))
        assert restarted.signing.clock() == stored.timestamp + BOOT_ADVANCE
        restarted.close()
        assert load_signing_file(key_file).timestamp >= stored.timestamp + BOOT_ADVANCE
    finally:
        rig.gcs.close()


def test_forged_frame_does_not_move_the_stream_record(rig: Rig) -> None:
    peer = ("127.0.0.1", 1)
    packer = _gcs_packer(KEY, signing_timestamp(0) + 100)
    rig.server.receive_bytes(0, peer, _arm_frame(packer))
    forged = bytearray(_arm_frame(_gcs_packer(bytes(32 * [7]), 2**47)))  # same stream
    rig.server.receive_bytes(0, peer, bytes(forged))
    assert rig.server.stats["signing_bad_signature"] == 1
    rig.server.receive_bytes(0, ("127.0.0.1", 2), _arm_frame(packer))
    assert len(rig.vehicle.called("arm")) == 2


def test_too_many_streams_refused(rig: Rig) -> None:
    for link_id in range(MAX_STREAMS + 1):
        packer = _gcs_packer(KEY, signing_timestamp(0) + 100)
        packer.signing.link_id = link_id
        rig.server.receive_bytes(0, ("127.0.0.1", 1), _arm_frame(packer))
    assert len(rig.vehicle.called("arm")) == MAX_STREAMS
    assert rig.server.stats["signing_too_many_streams"] == 1


def test_key_file_with_timestamp_formats(tmp_path) -> None:
    raw = tmp_path / "raw.key"
    save_signing_file(raw, SigningFile(KEY, 12345, False))
    assert raw.read_bytes() == KEY + (12345).to_bytes(8, "little")
    assert load_signing_file(raw) == SigningFile(KEY, 12345, False)
    text = tmp_path / "text.key"
    text.write_text(f"{KEY.hex()}  678\n")
    assert load_signing_file(text) == SigningFile(KEY, 678, True)
    text.write_text(f"{KEY.hex()} soon\n")
    with pytest.raises(ValueError, match="text.key.*decimal timestamp"):
        load_signing_file(text)


def test_outgoing_timestamp_never_behind_the_last_accepted(rig: Rig) -> None:
    ahead = signing_timestamp(0) + GCS_AHEAD
    rig.server.receive_bytes(0, ("127.0.0.1", 1), _arm_frame(_gcs_packer(KEY, ahead)))
    assert len(rig.vehicle.called("arm")) == 1
    rig.gcs.setup_signing(KEY, sign_outgoing=False, initial_timestamp=ahead)
    beat = rig.run_until(lambda m: m.get_type() == "HEARTBEAT", max_ticks=600)[0]
    assert beat._signed  # the client, a year ahead, accepted it as a new stream
    stamp = int.from_bytes(bytes(beat.get_msgbuf())[-12:-6], "little")
    assert stamp >= ahead and rig.server.signing.clock() > ahead


def test_a_burst_of_frames_saves_the_clock_once_a_second_of_the_clients_clock(tmp_path) -> None:
    key_file = tmp_path / "signing.key"
    key_file.write_bytes(KEY)
    rig = Rig(key_file=str(key_file))
    try:
        start = signing_timestamp(0) + GCS_AHEAD
        packer = _gcs_packer(KEY, start)
        for frame in range(50):  # 50 frames 20 ms apart on the client's clock
            packer.signing.timestamp = start + frame * 2_000
            rig.server.receive_bytes(0, ("127.0.0.1", 1), _arm_frame(packer))
        assert len(rig.vehicle.called("arm")) == 50
        # saved once, at the first frame, a lease of SAVE_LEASE ahead of it
        assert load_signing_file(key_file).timestamp == start + SAVE_LEASE
        packer.signing.timestamp = start + SAVE_LEASE
        rig.server.receive_bytes(0, ("127.0.0.1", 1), _arm_frame(packer))
        assert load_signing_file(key_file).timestamp == start + 2 * SAVE_LEASE
    finally:
        rig.close()
