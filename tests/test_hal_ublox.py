"""u-blox NAV-PVT encoder and the driver's UBX parser: checksum, fields, resync."""

from __future__ import annotations

import math

from hypothesis import given, settings
from hypothesis import strategies as st

from firmware_emul.drivers.ubx import MAX_PAYLOAD, UbxParser, decode_nav_pvt, ubx_checksum
from firmware_emul.hal.clock import SimClock
from firmware_emul.hal.devices.ublox import (
    CLASS_NAV,
    ID_NAV_PVT,
    UbloxGps,
    UbloxParams,
    encode_nav_pvt,
    fletcher8,
    ubx_frame,
)
from firmware_emul.hal.scheduler import Scheduler
from firmware_emul.hal.serial import Uart
from sitl.samples import GpsSample


def _fix(t: int = 1_500_000, lat: float = 52.2297, lon: float = 21.0122) -> GpsSample:
    return GpsSample(t, lat, lon, 110.5, (1.5, -2.25, 0.125), 3, 14, 0.8, 1.4, 0.2)


def test_frame_layout_and_checksum() -> None:
    frame = ubx_frame(CLASS_NAV, ID_NAV_PVT, encode_nav_pvt(_fix(), UbloxParams()))
    assert frame[:4] == b"\xb5\x62\x01\x07"
    assert int.from_bytes(frame[4:6], "little") == 92 and len(frame) == 100
    assert tuple(frame[-2:]) == fletcher8(frame[2:-2]) == ubx_checksum(frame[2:-2])
    assert fletcher8(b"\x01\x02") == (3, 4)


def test_nav_pvt_fields() -> None:
    params = UbloxParams(geoid_separation_m=35.0)
    pvt = decode_nav_pvt(encode_nav_pvt(_fix(), params))
    assert math.isclose(pvt.lat_deg, 52.2297, abs_tol=1e-7)
    assert math.isclose(pvt.lon_deg, 21.0122, abs_tol=1e-7)
    assert pvt.h_msl_m == 110.5 and pvt.height_m == 145.5
    assert pvt.vel_ned == (1.5, -2.25, 0.125)
    assert (pvt.fix_type, pvt.gnss_fix_ok, pvt.num_sv) == (3, True, 14)
    assert (pvt.h_acc_m, pvt.v_acc_m, pvt.s_acc_mps) == (0.8, 1.4, 0.2)
    # 2024-06-01 12:00:01.5 UTC is a Saturday: 6 days + 12 h + 18 leap s into the GPS week
    assert pvt.itow_ms == ((6 * 24 + 12) * 3600 + 1 + 18) * 1000 + 500


def test_receiver_writes_one_frame_per_fix() -> None:
    uart = Uart(Scheduler(SimClock()))
    gps = UbloxGps(uart)
    gps.feed(_fix())
    gps.feed(_fix(2_000_000))
    messages = UbxParser().feed(uart.read())
    assert [(m.msg_class, m.msg_id) for m in messages] == [(1, 7), (1, 7)]


@settings(max_examples=150, deadline=None)
@given(
    garbage=st.lists(st.binary(max_size=40), min_size=3, max_size=3),
    flip=st.tuples(st.integers(0, 99), st.integers(1, 255)),
    chunk=st.integers(1, 64),
)
def test_parser_resynchronises_after_garbage_and_corruption(garbage, flip, chunk) -> None:
    good = [ubx_frame(1, 7, encode_nav_pvt(_fix(t=1000 * i), UbloxParams())) for i in range(3)]
    bad = bytearray(good[1])
    bad[flip[0]] ^= flip[1]  # one corrupted byte somewhere in the middle frame
    # then an idle line long enough to complete any plausible length: a corrupted length byte
    # makes the parser wait for that many bytes before the checksum rejects the frame (as on
    # a live port, where the next frames complete it)
    idle = bytes(MAX_PAYLOAD + 8)
    stream = garbage[0] + good[0] + garbage[1] + bytes(bad) + garbage[2] + good[2] + idle
    parser = UbxParser()
    out = []
    for i in range(0, len(stream), chunk):
        out.extend(parser.feed(stream[i:i + chunk]))
    payloads = [m.payload for m in out if (m.msg_class, m.msg_id) == (1, 7)]
    # the two intact frames always come through, in order; the corrupted one never does
    assert good[0][6:-2] in payloads and good[2][6:-2] in payloads
    assert payloads.index(good[0][6:-2]) < payloads.index(good[2][6:-2])
    assert bytes(bad[6:-2]) not in payloads or bytes(bad) == good[1]


def test_bad_fix_is_a_clear_error() -> None:
    import pytest

    with pytest.raises(ValueError, match="non-finite"):
        encode_nav_pvt(_fix(lat=math.nan), UbloxParams())
    with pytest.raises(ValueError, match="out of range"):
        encode_nav_pvt(_fix(lat=95.0), UbloxParams())
