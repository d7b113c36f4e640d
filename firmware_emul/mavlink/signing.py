"""MAVLink 2 message signing (pymavlink's MAVLink.signing on every packer and parser).

Once a key is set (at start, or by SETUP_SIGNING), incoming messages must carry a valid
signature with a timestamp newer than the last one from the same (link id, sysid, compid);
unsigned messages are accepted only for RADIO_STATUS and RADIO (ArduPilot's policy); everything
else is dropped without an answer and counted as ``signing_unsigned``, ``signing_bad_signature``
or ``signing_replay``. Outgoing messages are signed with link_id = the link's index.

Timestamps: units of 10 us since 2015-01-01T00:00:00Z. Ours come from simulated time plus the
fixed tlog epoch (2025-01-01), and never go backwards (pymavlink also raises ours to the newest
timestamp it has accepted).

A SETUP_SIGNING with an all-zero key disables signing. A provisioned key is written to the key
file when one is configured (32 raw bytes, mode 0600).
"""

from __future__ import annotations

import hashlib
import os
import string
from pathlib import Path
from typing import TYPE_CHECKING

from firmware_emul.mavlink.dialect import MAVLink, MAVLinkMessage, mavlink2
from firmware_emul.mavlink.tlog import TLOG_EPOCH_US

if TYPE_CHECKING:
    from firmware_emul.mavlink.server import Handler, MavlinkServer, Source

KEY_LEN = 32
SIGNING_EPOCH_UNIX_S = 1_420_070_400
"""2015-01-01T00:00:00Z, the origin of MAVLink signing timestamps [s since 1970]."""
UNSIGNED_ALLOWED = frozenset({mavlink2.MAVLINK_MSG_ID_RADIO_STATUS, mavlink2.MAVLINK_MSG_ID_RADIO})
SIGNATURE_LEN = 13


def load_key(path: str | os.PathLike[str]) -> bytes:
    """A signing key from a file: 32 raw bytes, or 64 hexadecimal characters (surrounding
    whitespace allowed). ValueError naming the file and the problem otherwise."""
    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        raise ValueError(f"signing key file {str(path)!r}: cannot read: {exc}") from exc
    if len(data) == KEY_LEN:
        return data
    text = data.strip()
    if len(text) == 2 * KEY_LEN and all(chr(c) in string.hexdigits for c in text):
        return bytes.fromhex(text.decode("ascii"))
    raise ValueError(
        f"signing key file {str(path)!r}: expected 32 raw bytes or 64 hex characters, "
        f"got {len(data)} bytes")


def passphrase_key(passphrase: str) -> bytes:
    """The key MAVProxy's ``signing setup PASSPHRASE`` uses: sha256(passphrase)."""
    return hashlib.sha256(passphrase.encode("utf-8")).digest()


def signing_timestamp(now_us: int) -> int:
    """Signing timestamp of simulated time ``now_us`` [10 us since 2015-01-01]."""
    return (TLOG_EPOCH_US - SIGNING_EPOCH_UNIX_S * 1_000_000 + now_us) // 10


def _allow_unsigned(mav: MAVLink, message_id: int) -> bool:
    return message_id in UNSIGNED_ALLOWED


class SigningService:
    """Holds the key, configures every MAVLink object, classifies rejections."""

    def __init__(self, server: MavlinkServer, key_file: str | os.PathLike[str] | None) -> None:
        self._server = server
        self._key_file = Path(key_file) if key_file is not None else None
        self.key: bytes | None = None

    @property
    def enabled(self) -> bool:
        return self.key is not None

    def handlers(self) -> dict[str, Handler]:
        return {"SETUP_SIGNING": self._on_setup_signing}

    def set_key(self, key: bytes | None, initial_timestamp: int = 0) -> None:
        """Start signing with a 32-byte ``key`` (None or all zeros: stop signing)."""
        if key is not None and (not isinstance(key, bytes | bytearray) or len(key) != KEY_LEN):
            raise ValueError(f"signing key must be {KEY_LEN} bytes, got {key!r}")
        self.key = None if key is None or not any(key) else bytes(key)
        for index, mav in enumerate(self._server.mavlink_objects()):
            self.configure(mav, link_id=index if index < len(self._server.links) else 0)
            mav.signing.timestamp = max(mav.signing.timestamp, int(initial_timestamp))

    def configure(self, mav: MAVLink, link_id: int = 0) -> None:
        """Apply the current key (or no key) to one packer or parser."""
        signing = mav.signing
        signing.secret_key = self.key
        signing.sign_outgoing = self.key is not None
        signing.allow_unsigned_callback = _allow_unsigned if self.key is not None else None
        signing.link_id = link_id & 0xFF
        if self.key is not None:
            signing.timestamp = max(signing.timestamp, signing_timestamp(self._server.now_us))

    def tick(self, now_us: int) -> None:
        """Keep outgoing timestamps at least at simulated time and at the newest timestamp
        accepted from any peer (a peer rejects a new stream more than 60 s older than its own
        clock, so our timestamps follow the clients' once they have spoken)."""
        if self.key is None:
            return
        objects = self._server.mavlink_objects()
        stamp = max([signing_timestamp(now_us)] + [mav.signing.timestamp for mav in objects])
        for mav in objects:
            mav.signing.timestamp = stamp

    def adopt(self, parser: MAVLink) -> None:
        """After a parser accepted a signed message: our packers' timestamps follow it, so the
        very next reply is not older than the peer's clock."""
        if self.key is None:
            return
        stamp = parser.signing.timestamp
        for mav in self._server.mavlink_objects():
            if mav.signing.timestamp < stamp:
                mav.signing.timestamp = stamp

    def classify_rejection(self, frame: bytes) -> str:
        """Why a frame failed the signature check: 'signing_unsigned' (no signature),
        'signing_replay' (a correct signature with an old timestamp), or
        'signing_bad_signature'."""
        if len(frame) < 1 or frame[0] != 0xFD or len(frame) < 3 or not frame[2] & 0x01:
            return "signing_unsigned"
        if self.key is not None and len(frame) > SIGNATURE_LEN:
            digest = hashlib.sha256(self.key + frame[:-6]).digest()[:6]
            if digest == frame[-6:]:
                return "signing_replay"
        return "signing_bad_signature"

    def _on_setup_signing(self, message: MAVLinkMessage, source: Source) -> None:
        key = bytes(message.secret_key)
        if len(key) != KEY_LEN:
            self._server.stats["signing_bad_key"] += 1
            return
        self.set_key(key, message.initial_timestamp)
        if self._key_file is not None:
            if self.key is None:
                self._key_file.unlink(missing_ok=True)
            else:
                self._key_file.write_bytes(self.key)
                self._key_file.chmod(0o600)
        self._server.stats["signing_key_set" if self.key else "signing_disabled"] += 1
