"""MAVLink FTP (FILE_TRANSFER_PROTOCOL) without a file system: every request is answered
with a NAK, so a client falls back at once (QGroundControl's ArduPilot plugin asks for
``@PARAM/param.pck`` first and uses PARAM_REQUEST_LIST after a FileNotFound).

Payload layout (MAVLink FTP): seq uint16, session uint8, opcode uint8, size uint8,
req_opcode uint8, burst_complete uint8, padding uint8, offset uint32, data[239]. A reply has
seq = request seq + 1, the request's session, opcode NAK (129), req_opcode = the request's
opcode, size 1 and data[0] = the error:
- ResetSessions (2): ACK (128), size 0 (there are no sessions to reset);
- TerminateSession, ReadFile, BurstReadFile, WriteFile (1, 5, 15, 7): InvalidSession (4);
- ListDirectory, OpenFileRO, CreateFile, RemoveFile, CreateDirectory, RemoveDirectory,
  OpenFileWO, TruncateFile, Rename, CalcFileCRC32 (3, 4, 6, 8-14): FileNotFound (10);
- anything else: UnknownCommand (7).
AUTOPILOT_VERSION does not advertise MAV_PROTOCOL_CAPABILITY_FTP.
"""

from __future__ import annotations

import struct
from collections import Counter

from firmware_emul.mavlink.context import Handler, Outbox, Source
from firmware_emul.mavlink.dialect import MAVLinkMessage

OP_ACK = 128
OP_NAK = 129
OP_RESET_SESSIONS = 2
ERR_INVALID_SESSION = 4
ERR_UNKNOWN_COMMAND = 7
ERR_FILE_NOT_FOUND = 10
SESSION_OPCODES = frozenset({1, 5, 7, 15})
PATH_OPCODES = frozenset({3, 4, 6, 8, 9, 10, 11, 12, 13, 14})
PAYLOAD_LEN = 251
_HEADER = struct.Struct("<HBBBBBBI")


def ftp_reply(seq: int, session: int, opcode: int, req_opcode: int,
              data: bytes = b"") -> list[int]:
    """A 251-byte FTP payload answering request ``seq``."""
    header = _HEADER.pack((seq + 1) & 0xFFFF, session, opcode, len(data), req_opcode, 0, 0, 0)
    payload = header + data
    return list(payload + bytes(PAYLOAD_LEN - len(payload)))


class FtpService:
    """Answers FILE_TRANSFER_PROTOCOL requests with NAKs (no files).

    Args:
        outbox: where the replies go
        stats: the server's counters
    """

    def __init__(self, outbox: Outbox, stats: Counter[str]) -> None:
        self._outbox = outbox
        self._stats = stats

    def handlers(self) -> dict[str, Handler]:
        return {"FILE_TRANSFER_PROTOCOL": self._on_ftp}

    def _on_ftp(self, message: MAVLinkMessage, source: Source) -> None:
        payload = bytes(message.payload)
        if len(payload) < _HEADER.size:
            self._stats["ftp_short_payload"] += 1
            return
        seq, session, opcode = _HEADER.unpack_from(payload)[:3]
        if opcode in (OP_ACK, OP_NAK):
            self._stats["ftp_reply_received"] += 1
            return
        if opcode == OP_RESET_SESSIONS:
            reply = ftp_reply(seq, session, OP_ACK, opcode)
        elif opcode in SESSION_OPCODES:
            reply = ftp_reply(seq, session, OP_NAK, opcode, bytes([ERR_INVALID_SESSION]))
        elif opcode in PATH_OPCODES:
            reply = ftp_reply(seq, session, OP_NAK, opcode, bytes([ERR_FILE_NOT_FOUND]))
        else:
            reply = ftp_reply(seq, session, OP_NAK, opcode, bytes([ERR_UNKNOWN_COMMAND]))
        self._outbox.send(self._outbox.mav.file_transfer_protocol_encode(
            0, source.sysid, source.compid, reply), source)
