"""The link codec: bit-exact round trips, every decode error with its reason, layout, speed."""

from __future__ import annotations

import math
import struct
import zlib

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sitl.link import codec
from sitl.link.inprocess import InProcessLink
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

any_float = st.floats(allow_nan=True, allow_infinity=True, width=64)
t_us = st.integers(min_value=-(2**63), max_value=2**63 - 1)
vec3 = st.tuples(any_float, any_float, any_float)
imu_samples = st.builds(ImuSample, t_us, vec3, vec3, any_float)
baro = st.builds(BaroSample, t_us, any_float, any_float)
power = st.builds(PowerSample, t_us, any_float, any_float)
gps = st.builds(GpsSample, t_us, any_float, any_float, any_float, vec3,
                st.integers(0, 255), st.integers(0, 255), any_float, any_float, any_float)
mag = st.builds(MagSample, t_us, vec3)
truth = st.builds(TruthSample, t_us, any_float, any_float, any_float, vec3, any_float,
                  any_float, any_float, vec3)
frames = st.builds(
    SensorFrame, st.integers(0, 2**32 - 1), t_us, st.lists(imu_samples, max_size=8).map(tuple),
    st.none() | baro, st.none() | power, st.none() | gps, st.none() | mag, st.none() | truth,
)
finite = st.floats(allow_nan=False, allow_infinity=False, min_value=-1e6, max_value=1e6)
positive = st.floats(allow_nan=False, allow_infinity=False, min_value=0.0, max_value=1e6)
sim_settings = st.builds(
    SimSettings, st.integers(1, SIM_GROUPS), st.integers(0, 2**32 - 1),
    st.floats(0.0, 1.0), positive, finite, positive, st.tuples(finite, finite, finite),
    st.integers(0, 2**32 - 1), st.tuples(finite, finite, finite), st.integers(0, 2**32 - 1),
    positive)
actuators = st.builds(ActuatorFrame, st.integers(0, 2**32 - 1),
                      st.tuples(any_float, any_float, any_float, any_float), st.booleans(),
                      st.none() | sim_settings)


def float_bits(value: object) -> object:
    """Every float replaced by its 8 bytes, so NaN == NaN only when the bits agree."""
    if isinstance(value, float):
        return struct.pack("<d", value)
    if isinstance(value, tuple):
        return tuple(float_bits(v) for v in value)
    if hasattr(value, "__slots__"):
        return (type(value).__name__,
                tuple(float_bits(getattr(value, name)) for name in value.__slots__))
    return value


def typical_frame() -> SensorFrame:
    imu = tuple(ImuSample(1000 * k, (0.01, -0.02, 0.003), (0.1, 0.2, -9.81), 25.0)
                for k in (1, 2))
    return SensorFrame(7, 2000, imu, baro=BaroSample(2000, 101325.0, 24.5))


def with_crc(data: bytes) -> bytes:
    """Recompute the CRC after a test has edited header or payload bytes."""
    crc = zlib.crc32(data[codec.HEADER_SIZE:], zlib.crc32(data[:16]))
    return data[:16] + crc.to_bytes(4, "little") + data[codec.HEADER_SIZE:]


# --- round trips ---------------------------------------------------------------------------


@settings(max_examples=200, deadline=None)
@given(frames)
def test_sensor_frames_round_trip_bit_for_bit(frame: SensorFrame) -> None:
    data = codec.encode_sensors(frame)
    decoded = codec.decode_sensors(data)
    assert float_bits(decoded) == float_bits(frame)
    expected = (codec.HEADER_SIZE + codec.SENSORS_BASE_SIZE
                + codec.IMU_SAMPLE_SIZE * len(frame.imu)
                + 24 * (frame.baro is not None) + 24 * (frame.power is not None)
                + 82 * (frame.gps is not None) + 32 * (frame.mag is not None)
                + 104 * (frame.truth is not None))
    assert len(data) == expected


@settings(max_examples=200, deadline=None)
@given(actuators)
def test_actuator_frames_round_trip_bit_for_bit(answer: ActuatorFrame) -> None:
    data = codec.encode_actuators(answer)
    if answer.sim is None:
        assert len(data) == codec.HEADER_SIZE + codec.ACTUATORS_SIZE == 54
    else:
        assert len(data) == codec.HEADER_SIZE + codec.ACTUATORS_SIZE + 100 == 154
    assert float_bits(codec.decode(data)) == float_bits(answer)


HEADER_SIZE_PLUS_GROUPS = 20 + 34  # the SIM settings block starts after the groups byte


def test_sim_settings_that_cannot_be_applied_are_refused_both_ways() -> None:
    good = SimSettings(SIM_GROUPS, 1, 0.5, 3.0, 90.0, 1.0, (1.0, 0.0, 0.0), 500,
                       (0.0, 0.0, 2.0), 300, 15.0)
    data = codec.encode_actuators(ActuatorFrame(7, (0.5,) * 4, True, good))
    assert codec.decode_actuators(data).sim == good
    for bad, reason in ((good._replace(groups=0x20), "groups 0x20"),
                        (good._replace(engine_mul=1.5), "thrust factor 1.5"),
                        (good._replace(wind_speed_mps=math.nan), "not finite"),
                        (good._replace(battery_voltage_v=-1.0), "negative")):
        with pytest.raises(ValueError, match=reason):
            codec.encode_actuators(ActuatorFrame(7, (0.5,) * 4, True, bad))
        # the same block forged on the wire is dropped as malformed
        raw = bytearray(data)
        raw[HEADER_SIZE_PLUS_GROUPS - 1] = bad.groups
        raw[HEADER_SIZE_PLUS_GROUPS:] = struct.pack(
            "<I4d3dI3dId", bad.engine_fail_mask, bad.engine_mul, bad.wind_speed_mps,
            bad.wind_from_deg, bad.wind_turbulence_mps, *bad.shove_frd, bad.shove_ms,
            *bad.twist_frd, bad.twist_ms, bad.battery_voltage_v)
        with pytest.raises(codec.DecodeError, match=reason) as error:
            codec.decode(with_crc(bytes(raw)))
        assert error.value.kind == "malformed"



@settings(max_examples=100, deadline=None)
@given(st.text(max_size=80), st.booleans())
def test_text_messages_round_trip(text: str, accepted: bool) -> None:
    assert codec.decode(codec.encode(codec.Bye(text))) == codec.Bye(text)
    assert codec.decode(codec.encode(codec.Connect(text))) == codec.Connect(text)
    ack = codec.HelloAck(accepted, text)
    assert codec.decode(codec.encode(ack)) == ack


def test_hello_round_trip_and_layout() -> None:
    hello = codec.Hello(3, 2**64 - 1, 1000, 2000, 52.403, 16.951, 60.0, 90.0, 4)
    data = codec.encode(hello)
    assert len(data) == codec.HEADER_SIZE + codec.HELLO_SIZE == 71
    assert codec.decode(data) == hello
    assert data[20:22] == (3).to_bytes(2, "little")
    assert data[22:30] == (2**64 - 1).to_bytes(8, "little")
    assert struct.unpack_from("<d", data, 38)[0] == 52.403
    assert data[-1] == 4


def test_long_text_is_truncated_on_a_character_boundary() -> None:
    reason = "é" * 200  # 400 bytes of UTF-8
    decoded = codec.decode(codec.encode_bye(codec.Bye(reason)))
    assert decoded == codec.Bye("é" * 127)


def test_header_layout_byte_by_byte() -> None:
    data = codec.encode_sensors(typical_frame(), codec.FLAG_RESEND)
    magic, version, msg_type, flags, length, frame, crc = struct.unpack_from("<4sBBHIII", data)
    assert (magic, version, msg_type, flags) == (b"HNLK", 2, codec.SENSORS, 1)
    assert (length, frame) == (len(data) - 20, 7)
    assert crc == zlib.crc32(data[20:], zlib.crc32(data[:16]))
    # payload: t_us, n_imu, first IMU sample's time and gyro x, presence, baro pressure
    assert struct.unpack_from("<qB", data, 20) == (2000, 2)
    assert struct.unpack_from("<qd", data, 29) == (1000, 0.01)
    assert data[29 + 2 * 64] == codec.HAS_BARO
    assert struct.unpack_from("<qdd", data, 29 + 2 * 64 + 1) == (2000, 101325.0, 24.5)
    answer = codec.encode_actuators(ActuatorFrame(7, (0.25, 0.5, 0.75, 1.0), True))
    assert struct.unpack_from("<4dB", answer, 20) == (0.25, 0.5, 0.75, 1.0, 1)


def test_resend_flag_changes_only_the_flag_and_crc() -> None:
    first = codec.encode_sensors(typical_frame())
    again = codec.encode_sensors(typical_frame(), codec.FLAG_RESEND)
    assert codec.decode_with_header(again)[0].flags == codec.FLAG_RESEND
    assert first[20:] == again[20:] and first[:6] == again[:6] and first[8:16] == again[8:16]
    assert codec.decode(first) == codec.decode(again)


# --- decode errors -------------------------------------------------------------------------


def test_truncated_datagrams_are_refused_with_their_size() -> None:
    data = codec.encode_sensors(typical_frame())
    for n in (0, 5, 19):
        with pytest.raises(codec.SizeMismatch, match=f"size {n} < header 20"):
            codec.decode(data[:n])
    with pytest.raises(codec.SizeMismatch, match=f"size {len(data) - 1} != {len(data)}"):
        codec.decode(data[:-1])
    with pytest.raises(codec.SizeMismatch):
        codec.decode(data + b"\0")


def test_payload_size_must_match_the_message() -> None:
    good = codec.encode_actuators(ActuatorFrame(1, (0.0, 0.0, 0.0, 0.0), False))
    short = bytearray(good[:-1])
    short[8:12] = (33).to_bytes(4, "little")
    with pytest.raises(codec.SizeMismatch, match=r"size 33 != 34 \(ACTUATORS payload\)"):
        codec.decode(with_crc(bytes(short)))
    # SENSORS claiming 3 IMU samples while carrying 2
    sensors = bytearray(codec.encode_sensors(typical_frame()))
    sensors[28] = 3
    with pytest.raises(codec.SizeMismatch, match="3 IMU samples"):
        codec.decode(with_crc(bytes(sensors)))
    # a presence bit whose sample is missing
    sensors = bytearray(codec.encode_sensors(typical_frame()))
    sensors[29 + 128] |= codec.HAS_MAG
    with pytest.raises(codec.SizeMismatch, match=r"size 162 != 194"):
        codec.decode(with_crc(bytes(sensors)))


def test_wrong_version_is_refused_with_both_versions() -> None:
    data = bytearray(codec.encode_sensors(typical_frame()))
    data[4] = 3
    with pytest.raises(codec.VersionMismatch, match=r"version 3 != 2") as error:
        codec.decode(with_crc(bytes(data)))
    assert error.value.version == 3 and error.value.kind == "version"
    assert isinstance(error.value, codec.LinkError)


def test_bye_of_another_version_is_still_read() -> None:
    data = codec.encode_bye(codec.Bye("speaks version 1, not 2"), version=2)
    assert codec.decode(data) == codec.Bye("speaks version 1, not 2")


def test_bad_magic_bad_crc_unknown_type_and_reserved_flags() -> None:
    good = codec.encode_sensors(typical_frame())
    with pytest.raises(codec.BadMagic, match="bad magic"):
        codec.decode(with_crc(b"XXXX" + good[4:]))
    flipped = bytearray(good)
    flipped[40] ^= 0x01
    with pytest.raises(codec.CrcMismatch, match="crc mismatch"):
        codec.decode(bytes(flipped))
    renumbered = bytearray(good)
    renumbered[12] ^= 0x01  # the CRC covers the header's frame counter too
    with pytest.raises(codec.CrcMismatch):
        codec.decode(bytes(renumbered))
    typed = bytearray(good)
    typed[5] = 9
    with pytest.raises(codec.UnknownType, match="unknown type 9"):
        codec.decode(with_crc(bytes(typed)))
    flagged = bytearray(good)
    flagged[6] = 0x02
    with pytest.raises(codec.DecodeError, match="reserved flag bits"):
        codec.decode(with_crc(bytes(flagged)))


def test_invalid_field_values_are_refused() -> None:
    answer = bytearray(codec.encode_actuators(ActuatorFrame(1, (0.0, 0.0, 0.0, 0.0), True)))
    answer[-2] = 2  # the armed byte (the SIM settings groups byte follows it)
    with pytest.raises(codec.DecodeError, match="armed byte 2"):
        codec.decode(with_crc(bytes(answer)))
    sensors = bytearray(codec.encode_sensors(typical_frame()))
    sensors[29 + 128] |= 0x80
    with pytest.raises(codec.DecodeError, match="presence bits 0x81"):
        codec.decode(with_crc(bytes(sensors)))
    bye = bytearray(codec.encode_bye(codec.Bye("ab")))
    bye[21:23] = b"\xff\xfe"
    with pytest.raises(codec.DecodeError, match="not UTF-8"):
        codec.decode(with_crc(bytes(bye)))
    with pytest.raises(codec.DecodeError, match="expected ACTUATORS, got SensorFrame"):
        codec.decode_actuators(codec.encode_sensors(typical_frame()))


def test_unencodable_frames_raise_value_error_naming_the_problem(refused) -> None:
    with pytest.raises(ValueError, match="frame counter -1"):
        codec.encode_actuators(ActuatorFrame(-1, (0.0, 0.0, 0.0, 0.0), True))
    too_many = SensorFrame(1, 0, (typical_frame().imu[0],) * 256)
    with pytest.raises(ValueError, match="256 IMU samples"):
        codec.encode_sensors(too_many)
    with pytest.raises(ValueError, match="SENSORS frame 1"):
        codec.encode_sensors(SensorFrame(1, 2**63, ()))
    with refused("3 motor commands"):
        codec.encode_actuators(ActuatorFrame(1, (0.0, 0.0, 0.0), True))  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="HELLO"):
        codec.encode_hello(codec.Hello(-1, 0, 1000, 2000, 0.0, 0.0, 0.0, 0.0, 1))


def test_hello_problems_are_named() -> None:
    base = dict(instance=0, seed=0, dt_us=1000, exchange_period_us=2000, home_lat_deg=52.0,
                home_lon_deg=17.0, home_alt_msl_m=60.0, home_heading_deg=0.0, sysid=1)
    assert codec.hello_problem(codec.Hello(**base)) is None
    cases = {"exchange_period_us": (2500, "2500 us is not a positive multiple"),
             "dt_us": (0, "dt_us 0"), "home_lat_deg": (math.nan, "home_lat_deg nan"),
             "sysid": (0, "sysid 0")}
    for name, (value, reason) in cases.items():
        problem = codec.hello_problem(codec.Hello(**{**base, name: value}))
        assert problem is not None and reason in problem


# --- in-process link and speed -------------------------------------------------------------


HELLO = codec.Hello(0, 0, 1000, 2000, 52.0, 17.0, 60.0, 0.0, 1)


class Echo:
    def __init__(self) -> None:
        self.seen: list[SensorFrame] = []

    def handle(self, frame: SensorFrame) -> ActuatorFrame:
        self.seen.append(frame)
        return ActuatorFrame(frame.frame, (math.nan, -0.0, math.inf, 0.5), True)


def test_in_process_link_passes_decoded_values_both_ways() -> None:
    echo = Echo()
    link = InProcessLink(echo)
    assert link.connect(HELLO) == "in-process firmware"
    frame = typical_frame()
    answer = link.handle(frame)
    assert echo.seen == [frame] and echo.seen[0] is not frame
    assert float_bits(answer.motors) == float_bits((math.nan, -0.0, math.inf, 0.5))
    # HELLO + SENSORS out; CONNECT + HELLO_ACK + ACTUATORS in, all through the codec
    assert (link.stats.sent, link.stats.received) == (2, 3)


def test_in_process_firmware_refuses_a_run_as_a_firmware_process_does() -> None:
    link = InProcessLink(Echo(), "picky", accept=lambda hello: f"not at {hello.dt_us} us")
    with pytest.raises(codec.HandshakeRefused,
                       match="firmware 'picky' at in-process refused the run: not at 1000 us"):
        link.connect(HELLO)


def test_in_process_link_refuses_an_answer_to_another_frame() -> None:
    class Wrong:
        def handle(self, frame: SensorFrame) -> ActuatorFrame:
            return ActuatorFrame(frame.frame + 1, (0.0, 0.0, 0.0, 0.0), False)

    link = InProcessLink(Wrong())
    link.connect(HELLO)
    with pytest.raises(ValueError, match="answer to frame 8, but the frame waiting for an "
                                         "answer is 7"):
        link.handle(typical_frame())


def test_the_link_pulls_in_nothing_of_the_physics() -> None:
    """The firmware imports sitl.link: it must not drag the world (or numpy) along."""
    import subprocess
    import sys

    code = ("import sys, sitl.link; print(sorted(m for m in sys.modules if m.startswith('sitl')"
            " or m == 'numpy'))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    assert out.strip() == str(["sitl", "sitl.compiled", "sitl.link", "sitl.link.codec",
                               "sitl.link.ends", "sitl.link.inprocess", "sitl.link.kinds",
                               "sitl.link.resend", "sitl.link.session", "sitl.link.shm",
                               "sitl.link.udp", "sitl.link.waiting", "sitl.samples"])
