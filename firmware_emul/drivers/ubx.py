"""UBX protocol parsing for the GPS driver: frames, checksum, NAV-PVT decoding.

Frame: 0xB5 0x62, class, id, uint16 LE payload length, payload, CK_A, CK_B (8-bit Fletcher
over class..payload). The parser accepts arbitrary chunks of a byte stream and
resynchronises after garbage: on a bad checksum or an implausible length it discards only
the sync byte it had locked on and searches again, so a real frame hidden inside a corrupted
one is still found.
"""

from __future__ import annotations

import struct
from typing import NamedTuple

SYNC = b"\xb5\x62"
CLASS_NAV = 0x01
ID_NAV_PVT = 0x07
NAV_PVT_LEN = 92
MAX_PAYLOAD = 1024  # longer lengths are taken as corruption
_NAV_PVT = struct.Struct("<IHBBBBBBIiBBBBiiiiIIiiiiiIIH6xihH")


def ubx_checksum(data: bytes | bytearray) -> tuple[int, int]:
    """(CK_A, CK_B) of ``data`` (class, id, length, payload)."""
    ck_a = ck_b = 0
    for byte in data:
        ck_a = (ck_a + byte) & 0xFF
        ck_b = (ck_b + ck_a) & 0xFF
    return ck_a, ck_b


class UbxMessage(NamedTuple):
    """One checked UBX message."""

    msg_class: int
    msg_id: int
    payload: bytes


class UbxParser:
    """Incremental UBX frame parser with resynchronisation (see module docstring)."""

    def __init__(self) -> None:
        self._buf = bytearray()
        self.checksum_errors = 0
        self.length_errors = 0
        self.discarded_bytes = 0

    def feed(self, data: bytes) -> list[UbxMessage]:
        """Add bytes; returns the complete, checksum-valid messages found, in order."""
        buf = self._buf
        buf += data
        out: list[UbxMessage] = []
        while True:
            start = buf.find(SYNC)
            if start < 0:
                keep = 1 if buf and buf[-1] == SYNC[0] else 0
                self.discarded_bytes += len(buf) - keep
                del buf[:len(buf) - keep]
                return out
            if start:
                self.discarded_bytes += start
                del buf[:start]
            if len(buf) < 6:
                return out
            length = buf[4] | (buf[5] << 8)
            if length > MAX_PAYLOAD:
                self.length_errors += 1
                self.discarded_bytes += 1
                del buf[:1]
                continue
            end = 6 + length + 2
            if len(buf) < end:
                return out
            ck_a, ck_b = ubx_checksum(buf[2:6 + length])
            if ck_a != buf[end - 2] or ck_b != buf[end - 1]:
                self.checksum_errors += 1
                self.discarded_bytes += 1
                del buf[:1]
                continue
            out.append(UbxMessage(buf[2], buf[3], bytes(buf[6:6 + length])))
            del buf[:end]


class NavPvt(NamedTuple):
    """The NAV-PVT fields the driver uses, in SI / degrees."""

    itow_ms: int
    fix_type: int
    gnss_fix_ok: bool
    num_sv: int
    lon_deg: float
    lat_deg: float
    height_m: float
    h_msl_m: float
    h_acc_m: float
    v_acc_m: float
    vel_ned: tuple[float, float, float]
    s_acc_mps: float


def decode_nav_pvt(payload: bytes) -> NavPvt:
    """Decode a 92-byte NAV-PVT payload."""
    if len(payload) != NAV_PVT_LEN:
        raise ValueError(f"NAV-PVT payload must be {NAV_PVT_LEN} bytes, got {len(payload)}")
    f = _NAV_PVT.unpack(payload)
    return NavPvt(
        itow_ms=f[0], fix_type=f[10], gnss_fix_ok=bool(f[11] & 1), num_sv=f[13],
        lon_deg=f[14] / 1e7, lat_deg=f[15] / 1e7, height_m=f[16] / 1000.0,
        h_msl_m=f[17] / 1000.0, h_acc_m=f[18] / 1000.0, v_acc_m=f[19] / 1000.0,
        vel_ned=(f[20] / 1000.0, f[21] / 1000.0, f[22] / 1000.0), s_acc_mps=f[25] / 1000.0,
    )
