"""The link sessions without any transport: bytes and times in, bytes and decisions out
(sitl/link/session.py). Re-sends, the pause report and the link timeout follow the times
given; a frame answered once is answered again from the cache, never delivered twice."""

from __future__ import annotations

import logging

import pytest

from sitl.link import codec
from sitl.link.session import FirmwareSession, PhysicsSession
from sitl.samples import ActuatorFrame, ImuSample, SensorFrame

HELLO = codec.Hello(0, 1, 1000, 2000, 52.4, 16.95, 60.0, 0.0, 1)
FIRMWARE = ("127.0.0.1", 40000)  # a source, as a UDP transport names it
STRANGER = ("127.0.0.1", 40001)


def frame(n: int) -> SensorFrame:
    imu = (ImuSample(n * 2000, (0.0, 0.0, 0.01 * n), (0.0, 0.0, -9.81), 25.0),)
    return SensorFrame(n, n * 2000, imu, None, None, None, None, None)


def connected(lossless: bool, silence_timeout_s: float | None = 2.0) -> PhysicsSession:
    """A physics session through the handshake at t = 0."""
    session = PhysicsSession("here", lambda source: "peer", lossless, 0.02, silence_timeout_s)
    session.start(HELLO, 0.0, None)
    assert session.deadline is None  # a CONNECT may take as long as it takes
    assert not session.handshake(codec.encode_connect(codec.Connect("fw")), FIRMWARE, 0.0)
    [(hello, to)] = session.outbox
    assert to == FIRMWARE and codec.decode(hello) == HELLO
    session.outbox.clear()
    ack = codec.encode_hello_ack(codec.HelloAck(True, ""))
    assert session.handshake(ack, FIRMWARE, 0.001) and session.connected
    return session


def test_a_lossy_physics_session_resends_at_doubling_waits_then_gives_up(
        caplog: pytest.LogCaptureFixture) -> None:
    session = connected(lossless=False)
    sent = session.send_frame(frame(1), 1.0)
    assert codec.decode(sent) == frame(1)
    assert session.deadline == pytest.approx(1.02)  # the re-send timeout before any round trip
    times = []
    with caplog.at_level(logging.WARNING, logger="sitl.link"):
        while session.deadline is not None and session.deadline < 2.9:
            now = session.deadline
            session.answer_timed_out(now)
            times.append(round(now - 1.0, 3))
        with pytest.raises(codec.PeerSilent, match="firmware 'fw' at peer silent for 2.0 s at "
                                                   "frame 1"):
            session.answer_timed_out(3.0)
    assert times[:5] == [0.02, 0.06, 0.14, 0.3, 0.62]  # each wait doubled ...
    assert times[5:] == [1.0, 1.12, 1.62]  # ... the pause reported at 1 s, waits at most 0.5 s
    resent = [header for header in (codec.decode_header(d) for d, _ in session.outbox)]
    assert len(resent) == 7 == session.stats.resends
    assert all(h.flags == codec.FLAG_RESEND and h.frame == 1 for h in resent)
    assert "silent for 1.0 s at frame 1; the flight is paused" in caplog.text


def test_an_answer_learns_the_round_trip_and_a_late_copy_is_counted() -> None:
    session = connected(lossless=False)
    session.send_frame(frame(1), 1.0)
    answer = ActuatorFrame(1, (0.5, 0.5, 0.5, 0.5), True)
    assert session.answer(codec.encode_actuators(answer), FIRMWARE, 1.004) == answer
    assert session.resend_timer.srtt_s == pytest.approx(0.004)
    assert session.deadline is None
    session.send_frame(frame(2), 2.0)
    assert session.answer(codec.encode_actuators(answer), FIRMWARE, 2.001) is None  # late
    assert session.answer(codec.encode_actuators(answer), STRANGER, 2.001) is None  # foreign
    assert session.stats.late == 1 and session.stats.dropped == {"foreign": 1}


def test_a_lossless_physics_session_never_resends_and_waits_for_ever_without_a_timeout(
        caplog: pytest.LogCaptureFixture) -> None:
    session = connected(lossless=True, silence_timeout_s=None)
    session.send_frame(frame(1), 5.0)
    assert session.deadline == 6.0  # only the pause report
    with caplog.at_level(logging.WARNING, logger="sitl.link"):
        session.answer_timed_out(6.0)
    assert session.deadline is None and session.outbox == []
    assert "link timeout ever" in caplog.text
    with pytest.raises(codec.LinkError, match="frame 2 sent while frame 1 waits"):
        session.send_frame(frame(2), 7.0)


def test_a_firmware_session_delivers_each_frame_once_and_answers_copies_from_its_cache() -> None:
    physics = ("127.0.0.1", 9002)
    session = FirmwareSession(physics, "fw", lambda source: "physics", False)
    session.start(0.0, 1.0)
    [(connect, to)] = session.outbox
    assert to == physics and codec.decode(connect) == codec.Connect("fw")
    session.outbox.clear()
    session.handshake_timed_out(0.02)  # no HELLO yet: CONNECT again
    assert [codec.decode(d) for d, _ in session.outbox] == [codec.Connect("fw")]
    session.outbox.clear()
    assert session.handshake(codec.encode_hello(HELLO), physics, 0.03) == HELLO
    assert codec.decode(session.outbox.pop()[0]) == codec.HelloAck(True, "")
    data = codec.encode_sensors(frame(1))
    assert session.sensors(data, physics) == frame(1)
    answer = ActuatorFrame(1, (0.1, 0.2, 0.3, 0.4), True)
    session.answer(answer)
    assert session.sensors(codec.encode_sensors(frame(1), codec.FLAG_RESEND), physics) is None
    [(again, _)] = session.outbox
    assert codec.decode(again) == answer and codec.decode_header(again).flags == codec.FLAG_RESEND
    with pytest.raises(ValueError, match="answer to frame 1, but the frame waiting"):
        session.answer(answer)
    with pytest.raises(codec.PeerBye, match="physics at physics said bye after frame 1: done"):
        session.sensors(codec.encode_bye(codec.Bye("done")), physics)
