"""The physics <-> firmware link codec: versioned, little-endian, fixed layouts.

Every datagram is one message: a 20-byte header then a payload whose layout the message type
fixes (``docs/link-protocol.md`` gives every byte). Floats are IEEE-754 float64 everywhere, so
a value decodes bit for bit (NaN payloads and infinities included) and the in-process and UDP
transports, which both round-trip through this codec, feed the firmware identical numbers.

Header (offsets in bytes): 0 magic ``b"HNLK"``, 4 protocol version (uint8), 5 message type
(uint8), 6 flags (uint16), 8 payload length (uint32), 12 frame counter (uint32), 16 CRC-32
(uint32, zlib polynomial) over header bytes 0..15 followed by the payload.

Decoding a malformed datagram raises a LinkError subclass whose message is the reason
("bad magic", "version 3 != 1", "size 17 != 44", "crc mismatch", "unknown type 9"); its
``kind`` names the counter the receiver increments. A BYE is decoded whatever its version (its
layout is frozen), so a peer speaking another version can always read why it was refused.
"""

from __future__ import annotations

import math
import struct
import zlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import ClassVar, NamedTuple

from sitl.samples import (
    SIM_GROUPS,
    ActuatorFrame,
    BaroSample,
    GpsSample,
    ImuSample,
    MagSample,
    PowerSample,
    SensorFrame,
    SimSettings,
    TruthSample,
)

#: Protocol version this codec speaks (header byte 4). Version 2 added the SIM settings
#: block to ACTUATORS (docs/link-protocol.md, "Versions").
PROTOCOL_VERSION = 2
MAGIC = b"HNLK"

# Message types (header byte 5).
CONNECT = 1  #: firmware -> physics: "I am here" (first message of a run)
HELLO = 2  #: physics -> firmware: the parameters of the run
HELLO_ACK = 3  #: firmware -> physics: accepted, or refused with a reason
SENSORS = 4  #: physics -> firmware: one sensor frame
ACTUATORS = 5  #: firmware -> physics: the answer to one sensor frame
BYE = 6  #: either way: clean stop, with a reason
TYPE_NAMES = {
    CONNECT: "CONNECT", HELLO: "HELLO", HELLO_ACK: "HELLO_ACK",
    SENSORS: "SENSORS", ACTUATORS: "ACTUATORS", BYE: "BYE",
}

#: Header flag bit 0: this datagram is a retransmission of one sent before.
FLAG_RESEND = 0x0001
_KNOWN_FLAGS = FLAG_RESEND

# SENSORS presence bitmask bits, in payload order.
HAS_BARO = 0x01
HAS_POWER = 0x02
HAS_GPS = 0x04
HAS_MAG = 0x08
HAS_TRUTH = 0x10
_KNOWN_PRESENCE = HAS_BARO | HAS_POWER | HAS_GPS | HAS_MAG | HAS_TRUTH

MAX_IMU_SAMPLES = 255  #: n_imu is one byte
MAX_TEXT_BYTES = 255  #: names and reasons: one length byte, UTF-8, truncated to fit
_UINT32 = 0xFFFFFFFF

HEADER = struct.Struct("<4sBBHIII")  # magic, version, type, flags, length, frame, crc
_HEADER_CRC_SPAN = 16  # the CRC covers header bytes 0..15, then the payload
_SENSORS_HEAD = struct.Struct("<qB")  # t_us, n_imu
_IMU = struct.Struct("<q7d")  # t_us, gyro xyz, accel xyz, temperature
_PRESENCE = struct.Struct("<B")
_BARO = struct.Struct("<q2d")  # t_us, pressure, temperature
_POWER = struct.Struct("<q2d")  # t_us, voltage, current
_GPS = struct.Struct("<q9dBB")  # t_us, lat, lon, alt, vel NED, h/v/s acc, fix, sats
_MAG = struct.Struct("<q3d")  # t_us, field xyz
_TRUTH = struct.Struct("<q12d")  # t_us, roll, pitch, yaw, p, q, r, lat, lon, alt, vel NED
_ACTUATORS = struct.Struct("<4dBB")  # motors 1..4, armed, SIM settings groups
# engine fail mask, engine mul, wind speed, wind from, turbulence, shove xyz, shove ms,
# twist xyz, twist ms, battery voltage
_SIM_SETTINGS = struct.Struct("<I4d3dI3dId")
_HELLO = struct.Struct("<HQII4dB")  # instance, seed, dt_us, exchange_us, home x4, sysid
_ACCEPTED = struct.Struct("<B")
_TEXT_LEN = struct.Struct("<B")

HEADER_SIZE = HEADER.size
SENSORS_BASE_SIZE = _SENSORS_HEAD.size + _PRESENCE.size
IMU_SAMPLE_SIZE = _IMU.size
ACTUATORS_SIZE = _ACTUATORS.size
SIM_SETTINGS_SIZE = _SIM_SETTINGS.size
HELLO_SIZE = _HELLO.size
_SLOW_SIZES = ((HAS_BARO, _BARO.size), (HAS_POWER, _POWER.size), (HAS_GPS, _GPS.size),
               (HAS_MAG, _MAG.size), (HAS_TRUTH, _TRUTH.size))


# --- errors --------------------------------------------------------------------------------


class LinkError(Exception):
    """Base of every link failure; ``str(error)`` is the reason, ``kind`` the counter name."""

    kind: ClassVar[str] = "link"


class DecodeError(LinkError, ValueError):
    """A datagram that is not a valid message of this protocol."""

    kind = "malformed"


class BadMagic(DecodeError):
    kind = "magic"


class VersionMismatch(DecodeError):
    """The header's version is not PROTOCOL_VERSION; ``version`` is the one received."""

    kind = "version"

    def __init__(self, reason: str, version: int) -> None:
        super().__init__(reason)
        self.version = version


class SizeMismatch(DecodeError):
    kind = "size"


class CrcMismatch(DecodeError):
    kind = "crc"


class UnknownType(DecodeError):
    kind = "type"


class PeerSilent(LinkError):
    """The peer did not answer within the silence timeout; the message names it."""

    kind = "silent"


class PeerBye(LinkError):
    """The peer stopped with a BYE; the message names it and gives its reason."""

    kind = "bye"


class HandshakeRefused(LinkError):
    """The handshake failed: the peer refused the run, or speaks another version."""

    kind = "refused"


# --- the non-sample messages ---------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class Connect:
    """CONNECT: a firmware announces itself; ``name`` identifies it in reports."""

    name: str


@dataclass(frozen=True, slots=True)
class Hello:
    """HELLO: the parameters of the run, sent by the physics.

    Attributes:
        instance: vehicle instance N (ports 9002 + 10 N etc.).
        seed: seed of the world's random generator (uint64).
        dt_us: physics step [us].
        exchange_period_us: simulated time between two SENSORS frames [us].
        home_lat_deg, home_lon_deg: WGS-84 home [deg]; home_alt_msl_m [m]; home_heading_deg
            [deg, clockwise from north].
        sysid: MAVLink system id of the vehicle (1 + N by default).
    """

    instance: int
    seed: int
    dt_us: int
    exchange_period_us: int
    home_lat_deg: float
    home_lon_deg: float
    home_alt_msl_m: float
    home_heading_deg: float
    sysid: int


@dataclass(frozen=True, slots=True)
class HelloAck:
    """HELLO_ACK: the firmware accepts the run, or refuses it with a reason."""

    accepted: bool
    reason: str = ""


@dataclass(frozen=True, slots=True)
class Bye:
    """BYE: the sender stops; ``reason`` says why."""

    reason: str


Message = Connect | Hello | HelloAck | SensorFrame | ActuatorFrame | Bye


class Header(NamedTuple):
    """The decoded fixed header of a datagram (a named tuple: decoded 500 times a second on
    each side, and a tuple is built several times faster than a frozen dataclass)."""

    version: int
    msg_type: int
    flags: int
    length: int
    frame: int
    crc: int


# --- encoding ------------------------------------------------------------------------------


def _frame_message(msg_type: int, frame: int, payload: bytes, flags: int,
                   version: int = PROTOCOL_VERSION) -> bytes:
    if not 0 <= frame <= _UINT32:
        raise ValueError(f"frame counter {frame!r} is outside uint32")
    head = HEADER.pack(MAGIC, version, msg_type, flags, len(payload), frame, 0)
    crc = zlib.crc32(payload, zlib.crc32(head[:_HEADER_CRC_SPAN]))
    return head[:_HEADER_CRC_SPAN] + crc.to_bytes(4, "little") + payload


def _text(value: str) -> bytes:
    raw = value.encode("utf-8")
    if len(raw) > MAX_TEXT_BYTES:
        raw = raw[:MAX_TEXT_BYTES].decode("utf-8", "ignore").encode("utf-8")
    return _TEXT_LEN.pack(len(raw)) + raw


def encode_sensors(frame: SensorFrame, flags: int = 0) -> bytes:
    """SENSORS datagram of a sensor frame (ValueError if a field does not fit its type)."""
    imu = frame.imu
    if len(imu) > MAX_IMU_SAMPLES:
        raise ValueError(f"{len(imu)} IMU samples in one frame; at most {MAX_IMU_SAMPLES}")
    try:
        parts = [_SENSORS_HEAD.pack(frame.t_us, len(imu))]
        pack_imu = _IMU.pack
        for s in imu:
            g = s.gyro
            a = s.accel
            parts.append(pack_imu(s.t_us, g[0], g[1], g[2], a[0], a[1], a[2], s.temperature_c))
        presence = 0
        slow = []
        if frame.baro is not None:
            b = frame.baro
            presence |= HAS_BARO
            slow.append(_BARO.pack(b.t_us, b.pressure_pa, b.temperature_c))
        if frame.power is not None:
            p = frame.power
            presence |= HAS_POWER
            slow.append(_POWER.pack(p.t_us, p.voltage_v, p.current_a))
        if frame.gps is not None:
            fix = frame.gps
            v = fix.vel_ned
            presence |= HAS_GPS
            slow.append(_GPS.pack(fix.t_us, fix.lat_deg, fix.lon_deg, fix.alt_msl_m,
                                  v[0], v[1], v[2], fix.h_acc_m, fix.v_acc_m, fix.s_acc_mps,
                                  fix.fix_type, fix.num_sats))
        if frame.mag is not None:
            m = frame.mag.field_gauss
            presence |= HAS_MAG
            slow.append(_MAG.pack(frame.mag.t_us, m[0], m[1], m[2]))
        if frame.truth is not None:
            tr = frame.truth
            presence |= HAS_TRUTH
            slow.append(_TRUTH.pack(tr.t_us, tr.roll, tr.pitch, tr.yaw, *tr.rates_frd,
                                    tr.lat_deg, tr.lon_deg, tr.alt_msl_m, *tr.vel_ned))
        parts.append(_PRESENCE.pack(presence))
    except struct.error as error:
        raise ValueError(f"SENSORS frame {frame.frame}: a field does not fit: {error}") from None
    parts.extend(slow)
    return _frame_message(SENSORS, frame.frame, b"".join(parts), flags)


def encode_actuators(answer: ActuatorFrame, flags: int = 0) -> bytes:
    """ACTUATORS datagram of the firmware's answer."""
    m = answer.motors
    if len(m) != 4:
        raise ValueError(f"ACTUATORS frame {answer.frame}: {len(m)} motor commands, expected 4")
    sim = answer.sim
    try:
        payload = _ACTUATORS.pack(m[0], m[1], m[2], m[3], 1 if answer.armed else 0,
                                  0 if sim is None else sim.groups)
        if sim is not None:
            problem = sim_settings_problem(sim)
            if problem:
                raise ValueError(problem)
            payload += _SIM_SETTINGS.pack(
                sim.engine_fail_mask, sim.engine_mul, sim.wind_speed_mps, sim.wind_from_deg,
                sim.wind_turbulence_mps, *sim.shove_frd, sim.shove_ms, *sim.twist_frd,
                sim.twist_ms, sim.battery_voltage_v)
    except struct.error as error:
        raise ValueError(f"ACTUATORS frame {answer.frame}: {error}") from None
    return _frame_message(ACTUATORS, answer.frame, payload, flags)


def sim_settings_problem(sim: SimSettings) -> str | None:
    """Why a SIM settings block cannot be applied (None if it can): no group or an unknown
    group bit, a value that is not finite, a thrust factor outside [0, 1], a negative wind
    speed, turbulence or battery voltage."""
    if not sim.groups or sim.groups & ~SIM_GROUPS:
        return f"SIM settings groups 0x{sim.groups:02x} are empty or unknown"
    values = (sim.engine_mul, sim.wind_speed_mps, sim.wind_from_deg, sim.wind_turbulence_mps,
              *sim.shove_frd, *sim.twist_frd, sim.battery_voltage_v)
    if not all(math.isfinite(v) for v in values):
        return f"SIM settings hold a value that is not finite: {sim!r}"
    if not 0.0 <= sim.engine_mul <= 1.0:
        return f"SIM engine thrust factor {sim.engine_mul!r} is outside [0, 1]"
    if sim.wind_speed_mps < 0.0 or sim.wind_turbulence_mps < 0.0 or sim.battery_voltage_v < 0.0:
        return f"SIM wind speed, turbulence or battery voltage is negative: {sim!r}"
    return None


def encode_hello(hello: Hello, flags: int = 0, version: int = PROTOCOL_VERSION) -> bytes:
    """HELLO datagram (``version`` other than PROTOCOL_VERSION only to test refusals)."""
    try:
        payload = _HELLO.pack(hello.instance, hello.seed, hello.dt_us, hello.exchange_period_us,
                              hello.home_lat_deg, hello.home_lon_deg, hello.home_alt_msl_m,
                              hello.home_heading_deg, hello.sysid)
    except struct.error as error:
        raise ValueError(f"HELLO {hello}: a field does not fit: {error}") from None
    return _frame_message(HELLO, 0, payload, flags, version)


def encode_hello_ack(ack: HelloAck, flags: int = 0) -> bytes:
    """HELLO_ACK datagram."""
    return _frame_message(HELLO_ACK, 0, _ACCEPTED.pack(1 if ack.accepted else 0)
                          + _text(ack.reason), flags)


def encode_connect(connect: Connect, flags: int = 0, version: int = PROTOCOL_VERSION) -> bytes:
    """CONNECT datagram (``version`` other than PROTOCOL_VERSION only to test refusals)."""
    return _frame_message(CONNECT, 0, _text(connect.name), flags, version)


def encode_bye(bye: Bye, version: int = PROTOCOL_VERSION) -> bytes:
    """BYE datagram; a BYE refusing a peer of another version is sent in that version."""
    return _frame_message(BYE, 0, _text(bye.reason), 0, version)


def encode(message: Message, flags: int = 0) -> bytes:
    """Encode any message of the protocol."""
    if isinstance(message, SensorFrame):
        return encode_sensors(message, flags)
    if isinstance(message, ActuatorFrame):
        return encode_actuators(message, flags)
    if isinstance(message, Hello):
        return encode_hello(message, flags)
    if isinstance(message, HelloAck):
        return encode_hello_ack(message, flags)
    if isinstance(message, Connect):
        return encode_connect(message, flags)
    if isinstance(message, Bye):
        return encode_bye(message)
    raise TypeError(f"not a link message: {type(message).__name__}")


# --- decoding ------------------------------------------------------------------------------


def decode_header(data: bytes) -> Header:
    """Check magic, size, CRC and flags of a datagram and return its header. The version is
    returned, not checked (decode() checks it), so a receiver can answer a peer of another
    version."""
    n = len(data)
    if n < HEADER_SIZE:
        raise SizeMismatch(f"size {n} < header {HEADER_SIZE}")
    magic, version, msg_type, flags, length, frame, crc = HEADER.unpack_from(data)
    if magic != MAGIC:
        raise BadMagic(f"bad magic {magic!r}")
    if n != HEADER_SIZE + length:
        raise SizeMismatch(f"size {n} != {HEADER_SIZE + length} (header says payload {length})")
    if zlib.crc32(data[HEADER_SIZE:], zlib.crc32(data[:_HEADER_CRC_SPAN])) != crc:
        raise CrcMismatch("crc mismatch")
    if flags & ~_KNOWN_FLAGS:
        raise DecodeError(f"reserved flag bits set: 0x{flags:04x}")
    return Header(version, msg_type, flags, length, frame, crc)


def _check_size(what: str, n: int, expected: int) -> None:
    if n != expected:
        raise SizeMismatch(f"size {n} != {expected} ({what} payload)")


def _decode_text(what: str, data: bytes, offset: int) -> tuple[str, int]:
    if len(data) < offset + 1:
        raise SizeMismatch(f"size {len(data) - HEADER_SIZE} < {offset + 1 - HEADER_SIZE} "
                           f"({what} payload)")
    n = data[offset]
    end = offset + 1 + n
    try:
        text = bytes(data[offset + 1:end]).decode("utf-8")
    except UnicodeDecodeError:
        raise DecodeError(f"{what}: text is not UTF-8") from None
    return text, end


def _decode_sensors(data: bytes, frame: int) -> SensorFrame:
    n = len(data)
    o = HEADER_SIZE
    if n < o + SENSORS_BASE_SIZE:
        raise SizeMismatch(f"size {n - o} < {SENSORS_BASE_SIZE} (SENSORS payload)")
    t_us, n_imu = _SENSORS_HEAD.unpack_from(data, o)
    o += _SENSORS_HEAD.size
    imu_end = o + n_imu * IMU_SAMPLE_SIZE
    if n < imu_end + _PRESENCE.size:
        raise SizeMismatch(f"size {n - HEADER_SIZE} < {imu_end + 1 - HEADER_SIZE} "
                           f"(SENSORS payload with {n_imu} IMU samples)")
    presence = data[imu_end]
    if presence & ~_KNOWN_PRESENCE:
        raise DecodeError(f"SENSORS presence bits 0x{presence:02x} include unknown sensors")
    expected = imu_end + 1
    for bit, size in _SLOW_SIZES:
        if presence & bit:
            expected += size
    if n != expected:  # the check of _check_size, without formatting its text every frame
        _check_size(f"SENSORS with {n_imu} IMU samples, presence 0x{presence:02x}",
                    n - HEADER_SIZE, expected - HEADER_SIZE)
    unpack_imu = _IMU.unpack_from
    samples = []
    for _ in range(n_imu):
        ts, gx, gy, gz, ax, ay, az, temp = unpack_imu(data, o)
        samples.append(ImuSample(ts, (gx, gy, gz), (ax, ay, az), temp))
        o += IMU_SAMPLE_SIZE
    o += 1
    baro = power = gps = mag = None
    if presence & HAS_BARO:
        baro = BaroSample(*_BARO.unpack_from(data, o))
        o += _BARO.size
    if presence & HAS_POWER:
        power = PowerSample(*_POWER.unpack_from(data, o))
        o += _POWER.size
    if presence & HAS_GPS:
        ts, lat, lon, alt, vn, ve, vd, hacc, vacc, sacc, fix, sats = _GPS.unpack_from(data, o)
        gps = GpsSample(ts, lat, lon, alt, (vn, ve, vd), fix, sats, hacc, vacc, sacc)
        o += _GPS.size
    if presence & HAS_MAG:
        ts, mx, my, mz = _MAG.unpack_from(data, o)
        mag = MagSample(ts, (mx, my, mz))
        o += _MAG.size
    truth = None
    if presence & HAS_TRUTH:
        ts, roll, pitch, yaw, p, q, r, lat, lon, alt, vn, ve, vd = _TRUTH.unpack_from(data, o)
        truth = TruthSample(ts, roll, pitch, yaw, (p, q, r), lat, lon, alt, (vn, ve, vd))
    return SensorFrame(frame, t_us, tuple(samples), baro, power, gps, mag, truth)


def _decode_actuators(data: bytes, frame: int) -> ActuatorFrame:
    n = len(data) - HEADER_SIZE
    if n < ACTUATORS_SIZE:
        _check_size("ACTUATORS", n, ACTUATORS_SIZE)
    m1, m2, m3, m4, armed, groups = _ACTUATORS.unpack_from(data, HEADER_SIZE)
    if armed > 1:
        raise DecodeError(f"ACTUATORS armed byte {armed} is neither 0 nor 1")
    if not groups:  # every answer but the one after a SIM_* change
        _check_size("ACTUATORS", n, ACTUATORS_SIZE)
        return ActuatorFrame(frame, (m1, m2, m3, m4), armed == 1)
    _check_size("ACTUATORS with SIM settings", n, ACTUATORS_SIZE + SIM_SETTINGS_SIZE)
    (mask, mul, wind, wind_from, turbulence, sx, sy, sz, shove_ms, tx, ty, tz, twist_ms,
     volts) = _SIM_SETTINGS.unpack_from(data, HEADER_SIZE + ACTUATORS_SIZE)
    sim = SimSettings(groups, mask, mul, wind, wind_from, turbulence, (sx, sy, sz), shove_ms,
                      (tx, ty, tz), twist_ms, volts)
    problem = sim_settings_problem(sim)
    if problem:
        raise DecodeError(f"ACTUATORS: {problem}")
    return ActuatorFrame(frame, (m1, m2, m3, m4), armed == 1, sim)


def _decode_hello(data: bytes) -> Hello:
    _check_size("HELLO", len(data) - HEADER_SIZE, HELLO_SIZE)
    return Hello(*_HELLO.unpack_from(data, HEADER_SIZE))


def _decode_hello_ack(data: bytes) -> HelloAck:
    if len(data) < HEADER_SIZE + 1:
        raise SizeMismatch(f"size {len(data) - HEADER_SIZE} < 2 (HELLO_ACK payload)")
    accepted = data[HEADER_SIZE]
    if accepted > 1:
        raise DecodeError(f"HELLO_ACK accepted byte {accepted} is neither 0 nor 1")
    reason, end = _decode_text("HELLO_ACK", data, HEADER_SIZE + 1)
    _check_size("HELLO_ACK", len(data) - HEADER_SIZE, end - HEADER_SIZE)
    return HelloAck(accepted == 1, reason)


def _decode_single_text(what: str, data: bytes) -> str:
    text, end = _decode_text(what, data, HEADER_SIZE)
    _check_size(what, len(data) - HEADER_SIZE, end - HEADER_SIZE)
    return text


def decode_with_header(data: bytes) -> tuple[Header, Message]:
    """Decode one datagram into its header and message; DecodeError (a LinkError) with the
    reason if it is malformed, of another version (BYE excepted) or of an unknown type."""
    header = decode_header(data)
    msg_type = header.msg_type
    if header.version != PROTOCOL_VERSION and msg_type != BYE:
        raise VersionMismatch(f"version {header.version} != {PROTOCOL_VERSION}",
                              header.version)
    if msg_type == SENSORS:
        message: Message = _decode_sensors(data, header.frame)
    elif msg_type == ACTUATORS:
        message = _decode_actuators(data, header.frame)
    elif msg_type == HELLO:
        message = _decode_hello(data)
    elif msg_type == HELLO_ACK:
        message = _decode_hello_ack(data)
    elif msg_type == CONNECT:
        message = Connect(_decode_single_text("CONNECT", data))
    elif msg_type == BYE:
        message = Bye(_decode_single_text("BYE", data))
    else:
        raise UnknownType(f"unknown type {msg_type}")
    return header, message


def decode(data: bytes) -> Message:
    """Decode one datagram into its message (see decode_with_header)."""
    return decode_with_header(data)[1]


#: Decides whether a firmware accepts a run: None to accept, else the reason to refuse.
AcceptRun = Callable[[Hello], "str | None"]


def hello_problem(hello: Hello) -> str | None:
    """Why a HELLO cannot describe a run (None if it can): the checks every firmware makes."""
    if hello.dt_us <= 0:
        return f"dt_us {hello.dt_us} is not positive"
    if hello.exchange_period_us <= 0 or hello.exchange_period_us % hello.dt_us:
        return (f"exchange period {hello.exchange_period_us} us is not a positive multiple "
                f"of dt {hello.dt_us} us")
    for name in ("home_lat_deg", "home_lon_deg", "home_alt_msl_m", "home_heading_deg"):
        if not math.isfinite(getattr(hello, name)):
            return f"{name} {getattr(hello, name)!r} is not finite"
    if not 1 <= hello.sysid <= 255:
        return f"sysid {hello.sysid} is outside 1..255"
    return None


def _unexpected(expected: str, message: Message) -> DecodeError:
    return DecodeError(f"expected {expected}, got {type(message).__name__}")


def decode_sensors(data: bytes) -> SensorFrame:
    """Decode a datagram that must be SENSORS."""
    message = decode(data)
    if not isinstance(message, SensorFrame):
        raise _unexpected("SENSORS", message)
    return message


def decode_actuators(data: bytes) -> ActuatorFrame:
    """Decode a datagram that must be ACTUATORS."""
    message = decode(data)
    if not isinstance(message, ActuatorFrame):
        raise _unexpected("ACTUATORS", message)
    return message


def decode_hello(data: bytes) -> Hello:
    """Decode a datagram that must be HELLO."""
    message = decode(data)
    if not isinstance(message, Hello):
        raise _unexpected("HELLO", message)
    return message
