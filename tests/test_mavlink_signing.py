"""MAVLink 2 signing: unsigned and badly signed messages dropped and counted, signed ones
accepted and answered signed, replays refused, SETUP_SIGNING provisioning, load_key."""

from __future__ import annotations

import os

import pytest

from firmware_emul.mavlink.dialect import mavlink2, new_mavlink
from firmware_emul.mavlink.signing import load_key, passphrase_key, signing_timestamp
from tests.mavlink_vehicle_double import Rig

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
        assert rig.server.signing.enabled and key_file.read_bytes() == KEY
        assert oct(key_file.stat().st_mode & 0o777) == "0o600"
        assert load_key(key_file) == KEY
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
