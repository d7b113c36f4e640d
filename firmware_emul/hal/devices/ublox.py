"""A u-blox GNSS receiver on a UART that emits UBX NAV-PVT for each fed fix.

UBX frame: sync 0xB5 0x62, class, id, little-endian uint16 payload length, payload, and the
8-bit Fletcher checksum (CK_A, CK_B) over class, id, length and payload (u-blox protocol
specification, "UBX checksum"). NAV-PVT is class 0x01, id 0x07, 92 bytes (protocol 15+
layout: iTOW, UTC date and time, validity flags, fix type, numSV, lon/lat 1e-7 deg, height
and hMSL mm, hAcc/vAcc mm, velN/E/D mm/s, gSpeed mm/s, headMot 1e-5 deg, sAcc mm/s,
headAcc 1e-5 deg, pDOP 0.01, headVeh, magDec, magAcc).

Modelling choices: the receiver starts already configured to send NAV-PVT only (a real one
sends NMEA until configured) and discards what the driver sends it. Time: the simulated time
``t_us`` is counted from ``UbloxParams.start_utc``; iTOW is the GPS time of week (UTC +
``leap_seconds``). Height above the ellipsoid is hMSL + ``geoid_separation_m``. Validity
flags say date, time and fully resolved; gnssFixOK is set for 2D and 3D fixes.
"""

from __future__ import annotations

import math
import random
import struct
from dataclasses import dataclass
from datetime import datetime, timedelta, timezone

from firmware_emul.hal.serial import Uart
from sitl.samples import GpsSample

UBX_SYNC = b"\xb5\x62"
CLASS_NAV = 0x01
ID_NAV_PVT = 0x07
NAV_PVT_LEN = 92
NAV_PVT_STRUCT = struct.Struct("<IHBBBBBBIiBBBBiiiiIIiiiiiIIH6xihH")
GPS_EPOCH = datetime(1980, 1, 6, tzinfo=timezone.utc)


def fletcher8(data: bytes) -> tuple[int, int]:
    """UBX checksum (CK_A, CK_B) of ``data`` (class, id, length and payload)."""
    ck_a = ck_b = 0
    for byte in data:
        ck_a = (ck_a + byte) & 0xFF
        ck_b = (ck_b + ck_a) & 0xFF
    return ck_a, ck_b


def ubx_frame(msg_class: int, msg_id: int, payload: bytes) -> bytes:
    """A complete UBX frame: sync, class, id, length, payload, checksum."""
    body = bytes((msg_class, msg_id)) + struct.pack("<H", len(payload)) + payload
    return UBX_SYNC + body + bytes(fletcher8(body))


@dataclass(frozen=True)
class UbloxParams:
    """Receiver settings.

    start_utc: UTC date and time at simulated time 0 (default 2024-06-01 12:00:00 UTC).
    leap_seconds: GPS - UTC [s] (18 since 2017).
    geoid_separation_m: ellipsoid height minus MSL height [m] (default 0).
    pdop: position dilution of precision reported (default 1.5).
    time_accuracy_ns: tAcc reported [ns] (default 20).
    """

    start_utc: datetime = datetime(2024, 6, 1, 12, 0, 0, tzinfo=timezone.utc)
    leap_seconds: int = 18
    geoid_separation_m: float = 0.0
    pdop: float = 1.5
    time_accuracy_ns: int = 20


def _mm(value: float) -> int:
    return round(value * 1000.0)


def encode_nav_pvt(sample: GpsSample, params: UbloxParams) -> bytes:
    """The 92-byte NAV-PVT payload for one fix."""
    values = (sample.lat_deg, sample.lon_deg, sample.alt_msl_m, *sample.vel_ned,
              sample.h_acc_m, sample.v_acc_m, sample.s_acc_mps)
    if not all(math.isfinite(v) for v in values):
        raise ValueError(f"u-blox: non-finite value in {sample!r}")
    if not (-90.0 <= sample.lat_deg <= 90.0 and -180.0 <= sample.lon_deg <= 180.0):
        raise ValueError(f"u-blox: latitude/longitude out of range: {sample.lat_deg!r}, "
                         f"{sample.lon_deg!r}")
    if sample.fix_type not in (0, 1, 2, 3, 4, 5) or not 0 <= sample.num_sats <= 255:
        raise ValueError(f"u-blox: bad fix type {sample.fix_type!r} or satellite count "
                         f"{sample.num_sats!r}")
    if sample.t_us < 0:
        raise ValueError(f"u-blox: negative time {sample.t_us!r} us")
    utc = params.start_utc + timedelta(microseconds=sample.t_us)
    gps_ms = (utc - GPS_EPOCH) // timedelta(milliseconds=1) + params.leap_seconds * 1000
    itow = gps_ms % (7 * 86400 * 1000)
    nano = utc.microsecond * 1000
    vn, ve, vd = sample.vel_ned
    g_speed = math.hypot(vn, ve)
    head_mot = math.degrees(math.atan2(ve, vn)) % 360.0
    head_acc = 180.0 if g_speed <= sample.s_acc_mps else math.degrees(
        math.asin(sample.s_acc_mps / g_speed))
    fix_ok = 1 if sample.fix_type in (2, 3, 4) else 0
    return NAV_PVT_STRUCT.pack(
        itow, utc.year, utc.month, utc.day, utc.hour, utc.minute, utc.second, 0x07,
        params.time_accuracy_ns, nano, sample.fix_type, fix_ok, 0, sample.num_sats,
        round(sample.lon_deg * 1e7), round(sample.lat_deg * 1e7),
        _mm(sample.alt_msl_m + params.geoid_separation_m), _mm(sample.alt_msl_m),
        max(0, _mm(sample.h_acc_m)), max(0, _mm(sample.v_acc_m)),
        _mm(vn), _mm(ve), _mm(vd), _mm(g_speed), round(head_mot * 1e5) % 36000000,
        max(0, _mm(sample.s_acc_mps)), round(head_acc * 1e5), round(params.pdop * 100.0),
        0, 0, 0,
    )


class UbloxGps:
    """The receiver: each fed fix goes out on the UART as one NAV-PVT frame."""

    def __init__(self, uart: Uart, params: UbloxParams | None = None) -> None:
        self.uart = uart
        self.params = params or UbloxParams()
        self.frames_sent = 0

    def feed(self, sample: GpsSample) -> None:
        """Send the NAV-PVT of ``sample``; drop whatever the driver has sent us."""
        self.uart.device_read()
        payload = encode_nav_pvt(sample, self.params)
        self.uart.device_write(ubx_frame(CLASS_NAV, ID_NAV_PVT, payload))
        self.frames_sent += 1

    def feed_lossy(self, sample: GpsSample, loss: float, rng: random.Random) -> None:
        """``feed`` on a line that loses each byte with probability ``loss`` (one draw of
        ``rng`` per byte): a frame that lost a byte fails its checksum in the driver."""
        self.uart.device_read()
        frame = ubx_frame(CLASS_NAV, ID_NAV_PVT, encode_nav_pvt(sample, self.params))
        self.uart.device_write(bytes([b for b in frame if rng.random() >= loss]))
        self.frames_sent += 1
