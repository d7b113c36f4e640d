"""MAVLink 2 message signing, as ArduPilot's GCS_Signing.cpp and the MAVLink C library's
mavlink_signature_check do it.

Once a key is set (at start, from the key file, or by SETUP_SIGNING), incoming messages must
carry a valid signature; unsigned messages are accepted only for RADIO_STATUS and RADIO
(ArduPilot's policy); everything else is dropped without an answer and counted.

Replay protection: one timestamp record per (link id, system id, component id) stream, shared by
every link and every peer of the vehicle (ArduPilot's static ``GCS_MAVLINK::signing_streams``):
a frame is accepted only with a timestamp newer than the last one accepted on its stream, so a
captured frame replayed from a new TCP connection or a new UDP port meets the same record. A
stream seen for the first time is accepted only if its timestamp is at most 60 s behind the
vehicle's signing clock. The signature is checked before the timestamp, so a forged frame never
moves a record. At most MAX_STREAMS streams are tracked (MAVLINK_MAX_SIGNING_STREAMS); a further
new stream is refused. Counters: ``signing_unsigned``, ``signing_bad_signature``,
``signing_replay`` (not newer than its stream's record), ``signing_old_timestamp`` (a new stream
more than 60 s behind the clock), ``signing_too_many_streams``.

The vehicle's signing clock (units of 10 us since 2015-01-01T00:00:00Z) is the highest of: the
vehicle's UTC (simulated time plus the fixed epoch of SYSTEM_TIME and the tlog, 2025-01-01:
ArduPilot follows its RTC, which GPS time sets), every timestamp it has accepted, the timestamp
restored at boot, and its own last outgoing timestamp + 1 (pymavlink counts up once per signed
frame). Every outgoing frame (link_id = the link's index) carries it, so the vehicle's
timestamps are never behind the last one it accepted.

Persistence: the key file holds the key and the latest signing timestamp (ArduPilot's
SigningKey). The timestamp is written when a batch of received bytes raised the highest
accepted timestamp to the stored one (storing it plus SAVE_LEASE), every SAVE_INTERVAL_US of
simulated time, and when the server closes; at boot the clock starts at the stored timestamp +
60 s (ArduPilot's load_signing_key), so a restart never rewinds it: every frame accepted before
the restart, even one killed without a clean shutdown, is then more than 60 s behind and refused,
and a client that already follows our timestamps keeps accepting ours.

Key file formats (``load_signing_file``): 32 raw bytes (the key; timestamp 0), 40 raw bytes
(the key, then the timestamp as a little-endian uint64), or 64 hexadecimal characters,
optionally followed by whitespace and the timestamp in decimal. A file is rewritten in the
form it was read in (raw 40 bytes or text), atomically, mode 0600.

A SETUP_SIGNING with an all-zero key disables signing (and removes the key file).
"""

from __future__ import annotations

import hashlib
import os
import string
import struct
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from firmware_emul.mavlink.context import Clock, Handler, Source
from firmware_emul.mavlink.dialect import OUR_COMPONENT, MAVLink, MAVLinkMessage, mavlink2
from firmware_emul.mavlink.tlog import TLOG_EPOCH_US

KEY_LEN = 32
SIGNING_EPOCH_UNIX_S = 1_420_070_400
"""2015-01-01T00:00:00Z, the origin of MAVLink signing timestamps [s since 1970]."""
UNSIGNED_ALLOWED = frozenset({mavlink2.MAVLINK_MSG_ID_RADIO_STATUS, mavlink2.MAVLINK_MSG_ID_RADIO})
SIGNATURE_LEN = 13
NEW_STREAM_WINDOW = 6_000_000
"""A new stream's first timestamp may be this far behind the signing clock [10 us] (60 s, the
MAVLink C library's 6000*1000UL)."""
BOOT_ADVANCE = 6_000_000
"""The clock starts this far past the stored timestamp [10 us] (60 s, ArduPilot's
load_signing_key)."""
MAX_STREAMS = 16
"""Streams tracked at once (MAVLINK_MAX_SIGNING_STREAMS)."""
SAVE_INTERVAL_US = 30_000_000
"""The clock is also written to the key file this often [us of simulated time] (ArduPilot: 30 s)."""
SAVE_LEASE = 100_000
"""A save that an accepted timestamp T triggers stores at least T + this [10 us] (1 s): a client
sending many frames a second then causes about one write per second of its clock, and every
frame accepted before a crash stays older than the stored value."""
_TIMESTAMP = struct.Struct("<Q")


@dataclass(frozen=True)
class SigningFile:
    """What a key file holds.

    Attributes:
        key: the 32-byte secret key
        timestamp: the latest signing timestamp saved with it [10 us since 2015-01-01]; 0 if the
            file had none
        text: the file was text (64 hex characters), not raw bytes
    """

    key: bytes
    timestamp: int
    text: bool


def load_signing_file(path: str | os.PathLike[str]) -> SigningFile:
    """The key and timestamp of a key file (formats: see the module docstring). ValueError
    naming the file and the problem otherwise."""
    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        raise ValueError(f"signing key file {str(path)!r}: cannot read: {exc}") from exc
    if len(data) == KEY_LEN:
        return SigningFile(data, 0, False)
    if len(data) == KEY_LEN + _TIMESTAMP.size:
        return SigningFile(data[:KEY_LEN], _TIMESTAMP.unpack(data[KEY_LEN:])[0], False)
    words = data.split()
    if words and len(words[0]) == 2 * KEY_LEN and all(chr(c) in string.hexdigits
                                                      for c in words[0]):
        key = bytes.fromhex(words[0].decode("ascii"))
        if len(words) == 1:
            return SigningFile(key, 0, True)
        if len(words) == 2 and words[1].isdigit() and int(words[1]) < 1 << 48:
            return SigningFile(key, int(words[1]), True)
        raise ValueError(
            f"signing key file {str(path)!r}: after the key expected one decimal timestamp "
            f"below 2**48, got {data[2 * KEY_LEN:].strip()[:40]!r}")
    raise ValueError(
        f"signing key file {str(path)!r}: expected 32 raw bytes or 64 hex characters, "
        f"got {len(data)} bytes")


def load_key(path: str | os.PathLike[str]) -> bytes:
    """The 32-byte key of a key file (``load_signing_file(path).key``)."""
    return load_signing_file(path).key


def save_signing_file(path: str | os.PathLike[str], contents: SigningFile) -> None:
    """Write a key file atomically (a temporary file beside it, then a rename), mode 0600.
    OSError if it cannot be written."""
    target = Path(path)
    if contents.text:
        data = f"{contents.key.hex()} {contents.timestamp}\n".encode("ascii")
    else:
        data = contents.key + _TIMESTAMP.pack(contents.timestamp)
    temporary = target.with_name(target.name + ".tmp")
    descriptor = os.open(temporary, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    try:
        os.write(descriptor, data)
    finally:
        os.close(descriptor)
    os.chmod(temporary, 0o600)
    os.replace(temporary, target)


def passphrase_key(passphrase: str) -> bytes:
    """The key MAVProxy's ``signing setup PASSPHRASE`` uses: sha256(passphrase)."""
    return hashlib.sha256(passphrase.encode("utf-8")).digest()


def signing_timestamp(now_us: int) -> int:
    """Signing timestamp of simulated time ``now_us`` [10 us since 2015-01-01]."""
    return (TLOG_EPOCH_US - SIGNING_EPOCH_UNIX_S * 1_000_000 + now_us) // 10


def _allow_unsigned(mav: MAVLink, message_id: int) -> bool:
    return message_id in UNSIGNED_ALLOWED


class SigningStreams:
    """The timestamp record of every signed stream, shared by all links and peers, and the
    vehicle's signing clock (the highest timestamp accepted or restored).

    ``check`` is mavlink_signature_check: signature first, then the stream's timestamp; each
    refusal is counted in ``stats`` under its reason.

    Attributes:
        key: the secret key (None: signing off)
        clock: the highest timestamp accepted, restored or reached by the vehicle's UTC
            [10 us since 2015-01-01]
        accepted_max: the highest timestamp accepted from any stream [10 us]
        timestamps: (link id, sysid, compid) -> the stream's last accepted timestamp [10 us]
    """

    def __init__(self, stats: Counter[str]) -> None:
        self.key: bytes | None = None
        self.clock = 0
        self.accepted_max = 0
        self.timestamps: dict[tuple[int, int, int], int] = {}
        self._stats = stats

    def _refuse(self, reason: str) -> bool:
        self._stats[reason] += 1
        return False

    def check(self, frame: bytes, sysid: int, compid: int) -> bool:
        """Accept one signed frame (the whole frame, signature last) from (sysid, compid)."""
        key = self.key
        if key is None or len(frame) <= SIGNATURE_LEN:
            return self._refuse("signing_bad_signature")
        if hashlib.sha256(key + frame[:-6]).digest()[:6] != frame[-6:]:
            return self._refuse("signing_bad_signature")
        link_id = frame[-SIGNATURE_LEN]
        timestamp = int.from_bytes(frame[-12:-6], "little")
        stream = (link_id, sysid, compid)
        last = self.timestamps.get(stream)
        if last is None:
            if len(self.timestamps) >= MAX_STREAMS:
                return self._refuse("signing_too_many_streams")
            if timestamp + NEW_STREAM_WINDOW < self.clock:
                return self._refuse("signing_old_timestamp")
        elif timestamp <= last:
            return self._refuse("signing_replay")
        self.timestamps[stream] = timestamp
        if timestamp > self.accepted_max:
            self.accepted_max = timestamp
        if timestamp > self.clock:
            self.clock = timestamp
        return True


class SigningParser(MAVLink):
    """A pymavlink parser whose signature check is the shared ``SigningStreams.check``
    (pymavlink's own keeps one record per parser and moves it before the signature is checked).
    """

    def __init__(self, sysid: int, streams: SigningStreams) -> None:
        super().__init__(None, srcSystem=sysid, srcComponent=OUR_COMPONENT)
        self.robust_parsing = True
        self.streams = streams

    def check_signature(self, msgbuf: bytearray, srcSystem: int, srcComponent: int) -> bool:
        return self.streams.check(bytes(msgbuf), srcSystem, srcComponent)


class SigningService:
    """Holds the key and the shared stream records, configures every packer and parser, keeps
    the outgoing timestamps and stores the clock with the key.

    Args:
        sysid: our system id (the parsers' own id)
        packers: the packer of every link, in link order (the outbox's)
        parsers: the parser of every peer now (the server's)
        clock: the update's simulated time (the vehicle's UTC)
        stats: the server's counters (the refusals, ``signing_save_error``)
        key_file: where the key and the timestamp are kept (optional)
    """

    def __init__(self, sysid: int, packers: list[MAVLink], parsers: Callable[[], list[MAVLink]],
                 clock: Clock, stats: Counter[str],
                 key_file: str | os.PathLike[str] | None) -> None:
        self._sysid = sysid
        self._packers = packers
        self._parsers = parsers
        self._clock = clock
        self._stats = stats
        self._key_file = Path(key_file) if key_file is not None else None
        self._text_file = False
        self.streams = SigningStreams(stats)
        self._saved = 0
        self._next_save_us = SAVE_INTERVAL_US

    @property
    def key(self) -> bytes | None:
        return self.streams.key

    @property
    def enabled(self) -> bool:
        return self.streams.key is not None

    def handlers(self) -> dict[str, Handler]:
        return {"SETUP_SIGNING": self._on_setup_signing}

    def new_parser(self) -> SigningParser:
        """A parser for one peer, configured for the current key."""
        parser = SigningParser(self._sysid, self.streams)
        self._configure(parser, 0)
        return parser

    def restore(self, contents: SigningFile) -> None:
        """Start signing with a key file's key; the clock starts BOOT_ADVANCE past its
        timestamp (a restart does not rewind it)."""
        self._text_file = contents.text
        self.set_key(contents.key)
        if self.enabled and contents.timestamp > 0:
            self._raise_clock(contents.timestamp + BOOT_ADVANCE)
            self._saved = contents.timestamp

    def set_key(self, key: bytes | None, initial_timestamp: int = 0) -> None:
        """Start signing with a 32-byte ``key`` (None or all zeros: stop signing); the clock is
        raised to ``initial_timestamp`` (never lowered)."""
        if key is not None and (not isinstance(key, bytes | bytearray) or len(key) != KEY_LEN):
            raise ValueError(f"signing key must be {KEY_LEN} bytes, got {key!r}")
        new_key = None if key is None or not any(key) else bytes(key)
        if new_key != self.streams.key:
            self.streams.timestamps.clear()
        self.streams.key = new_key
        for index, packer in enumerate(self._packers):
            self._configure(packer, index)
        for parser in self._parsers():
            self._configure(parser, 0)
        if new_key is not None:
            self._raise_clock(max(int(initial_timestamp), signing_timestamp(self._clock.now_us)))

    def _configure(self, mav: MAVLink, link_id: int) -> None:
        signing = mav.signing
        key = self.streams.key
        signing.secret_key = key
        signing.sign_outgoing = key is not None
        signing.allow_unsigned_callback = _allow_unsigned if key is not None else None
        signing.link_id = link_id & 0xFF
        if key is not None and signing.timestamp < self.streams.clock:
            signing.timestamp = self.streams.clock

    def clock(self) -> int:
        """The signing clock now: the shared clock and every packer's next timestamp."""
        stamp = self.streams.clock
        for packer in self._packers:
            if packer.signing.timestamp > stamp:
                stamp = packer.signing.timestamp
        return stamp

    def _raise_clock(self, stamp: int) -> None:
        if stamp > self.streams.clock:
            self.streams.clock = stamp
        for packer in self._packers:
            if packer.signing.timestamp < self.streams.clock:
                packer.signing.timestamp = self.streams.clock

    def tick(self, now_us: int) -> None:
        """Keep the outgoing timestamps at least at the vehicle's UTC and the highest accepted
        timestamp; store the clock every SAVE_INTERVAL_US."""
        if self.streams.key is None:
            return
        self._raise_clock(max(signing_timestamp(now_us), self.clock()))
        if now_us >= self._next_save_us:
            self._next_save_us = now_us + SAVE_INTERVAL_US
            self.save()

    def accepted(self) -> None:
        """After a batch of bytes was parsed: outgoing timestamps follow what was accepted (the
        very next reply is not older than the peer's clock), and a raised highest accepted
        timestamp is stored at once."""
        if self.streams.key is None:
            return
        self._raise_clock(self.streams.clock)
        if self.streams.accepted_max >= self._saved:
            self.save(self.streams.accepted_max + SAVE_LEASE)

    def save(self, at_least: int = 0) -> None:
        """Write the key and the clock (at least ``at_least``, and above every accepted
        timestamp) to the key file when one is configured; a failure is counted
        ``signing_save_error``."""
        key = self.streams.key
        if key is None or self._key_file is None:
            return
        stamp = max(self.clock(), self.streams.accepted_max + 1, at_least)
        try:
            save_signing_file(self._key_file, SigningFile(key, stamp, self._text_file))
        except OSError:
            self._stats["signing_save_error"] += 1
            return
        self._saved = stamp

    @staticmethod
    def unsigned(frame: bytes) -> bool:
        """The frame carries no signature (a refused signed frame was counted by the check)."""
        return len(frame) < 3 or frame[0] != 0xFD or not frame[2] & mavlink2.MAVLINK_IFLAG_SIGNED

    def _on_setup_signing(self, message: MAVLinkMessage, source: Source) -> None:
        key = bytes(message.secret_key)
        if len(key) != KEY_LEN:
            self._stats["signing_bad_key"] += 1
            return
        self.set_key(key, message.initial_timestamp)
        if self._key_file is not None:
            if self.streams.key is None:
                self._key_file.unlink(missing_ok=True)
            else:
                self.save()
        self._stats["signing_key_set" if self.streams.key else "signing_disabled"] += 1
