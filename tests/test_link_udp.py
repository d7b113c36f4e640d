"""UDP link end to end on 127.0.0.1 (ephemeral ports only): same trajectory as in-process,
losses re-sent and counted, late duplicates, version refusals, silent peers, run_physics."""

from __future__ import annotations

import io
import logging
import socket
import threading
import time
from pathlib import Path

import pytest

from sitl.link import codec
from sitl.link.inprocess import InProcessLink
from sitl.link.udp import UdpFirmwareLink, UdpPhysicsLink, link_address
from sitl.physics.lockstep import Lockstep
from sitl.physics.process import (
    EXIT_OK,
    EXIT_PEER_BYE,
    EXIT_PEER_SILENT,
    TRUTH_COLUMNS,
    run_physics,
)
from sitl.physics.world import World
from sitl.samples import ActuatorFrame
from tests.link_rig import (
    CONFIG,
    HELLO,
    LOOPBACK,
    SLACK,
    CountingFirmware,
    FirmwareThread,
    LossySocket,
    feedback,
    in_process_trajectory,
    trajectory,
    udp_run,
)

# --- same trajectory -----------------------------------------------------------------------


def test_udp_trajectory_is_identical_to_in_process_for_one_second() -> None:
    firmware = CountingFirmware()
    rows, physics, fw_link, reason = udp_run(1.0, firmware)
    reference = in_process_trajectory(1.0)
    assert len(rows) == 500
    assert [tuple(map(repr, r)) for r in rows] == [tuple(map(repr, r)) for r in reference]
    # the vehicle really flew: off the ground, turning
    assert rows[-1][3] > 0.05 and max(abs(v) for v in rows[-1][10:13]) > 1e-3
    assert firmware.handled == list(range(1, 501))
    assert physics.stats.sent == 500 + physics.stats.resends + 2  # + HELLO and BYE
    assert physics.stats.dropped == {} and fw_link.stats.dropped == {}
    assert "said bye after frame 500: test over" in reason
    # and identical to the controller called directly, without any link
    direct = trajectory(Lockstep(World(CONFIG), CountingFirmware()), 1.0)
    assert direct == reference


def test_a_lost_sensor_packet_is_resent_counted_and_changes_nothing() -> None:
    lossy = LossySocket(lambda h: h.msg_type == codec.SENSORS and h.frame == 5)
    firmware = CountingFirmware()
    rows, physics, fw_link, _ = udp_run(0.2, firmware, firmware_sock=lossy)
    assert [h.frame for h in lossy.lost] == [5]
    again = [h for h in lossy.seen if h.msg_type == codec.SENSORS and h.frame == 5]
    assert len(again) >= 2 and again[1].flags == codec.FLAG_RESEND
    assert physics.stats.resends >= 1
    assert firmware.handled == list(range(1, 101))
    assert rows == in_process_trajectory(0.2)


def test_a_lost_answer_is_answered_again_from_the_cache_not_handled_twice() -> None:
    lossy = LossySocket(lambda h: h.msg_type == codec.ACTUATORS and h.frame == 7)
    firmware = CountingFirmware()
    rows, physics, fw_link, _ = udp_run(0.2, firmware, physics_sock=lossy)
    assert [h.frame for h in lossy.lost] == [7]
    assert physics.stats.resends >= 1
    assert fw_link.stats.resends >= 1 and fw_link.stats.late >= 1
    assert firmware.handled == list(range(1, 101))
    assert rows == in_process_trajectory(0.2)


def test_a_slow_answer_gives_late_duplicates_dropped_and_counted() -> None:
    firmware = CountingFirmware(delay_at={3: 0.1})
    rows, physics, fw_link, _ = udp_run(0.1, firmware, retry_interval_s=0.02)
    assert physics.stats.resends >= 1  # 0.1 s of silence: copies at doubling waits
    assert physics.stats.late >= 1  # the answers to the copies arrived after frame 3
    assert fw_link.stats.late == physics.stats.resends
    assert firmware.handled == list(range(1, 51))
    assert rows == in_process_trajectory(0.1)


# --- handshake refusals --------------------------------------------------------------------


def test_a_connect_of_another_version_is_refused_with_a_reason_then_a_good_one_flies(
        caplog: pytest.LogCaptureFixture) -> None:
    physics = UdpPhysicsLink(LOOPBACK, silence_timeout_s=SLACK)
    stranger = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    stranger.bind(LOOPBACK)
    stranger.settimeout(SLACK)
    stranger.sendto(codec.encode_connect(codec.Connect("v1-firmware"), version=1),
                    physics.address)
    good: list[FirmwareThread] = []

    def answer_stranger_then_connect_good_firmware() -> None:
        data, _ = stranger.recvfrom(65536)
        header, message = codec.decode_with_header(data)
        good.append(FirmwareThread(physics.address, CountingFirmware(), stop_after=3))
        good.append(message)  # type: ignore[arg-type]
        good.append(header)  # type: ignore[arg-type]

    helper = threading.Thread(target=answer_stranger_then_connect_good_firmware)
    with caplog.at_level(logging.WARNING, logger="sitl.link"):
        helper.start()
        assert physics.connect(HELLO, SLACK) == "test-firmware"
    helper.join(SLACK)
    firmware, bye, header = good
    assert bye == codec.Bye("physics speaks link protocol version 2, not 1")
    assert header.version == 1  # the BYE is written in the stranger's version
    assert physics.stats.dropped == {"version": 1}
    assert "version 1 != 2" in caplog.text
    link = Lockstep(World(CONFIG), physics)
    link.run_for(0.006)
    physics.close()
    assert firmware.join() == "stopped"
    stranger.close()


def test_a_hello_of_another_version_is_refused_by_the_firmware_with_a_reason() -> None:
    fake_physics = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    fake_physics.bind(LOOPBACK)
    fake_physics.settimeout(SLACK)
    got: list[object] = []

    def speak_version_1() -> None:
        data, addr = fake_physics.recvfrom(65536)
        got.append(codec.decode(data))
        fake_physics.sendto(codec.encode_hello(HELLO, version=1), addr)
        got.append(codec.decode_with_header(fake_physics.recvfrom(65536)[0]))

    helper = threading.Thread(target=speak_version_1)
    helper.start()
    link = UdpFirmwareLink(fake_physics.getsockname(), name="fw-v1")
    with pytest.raises(codec.HandshakeRefused, match="speaks link protocol version 2, not 1"):
        link.connect(SLACK)
    helper.join(SLACK)
    (header, bye) = got[1]  # type: ignore[misc]
    assert got[0] == codec.Connect("fw-v1")
    assert header.version == 1 and "version 2, not 1" in bye.reason
    assert link.stats.dropped == {"version": 1}
    link.close()
    fake_physics.close()


def test_a_firmware_that_refuses_the_run_says_why() -> None:
    physics = UdpPhysicsLink(LOOPBACK, silence_timeout_s=SLACK)
    fw = FirmwareThread(physics.address, CountingFirmware(), name="picky",
                        accept=lambda hello: f"cannot run at {hello.exchange_period_us} us")
    with pytest.raises(codec.HandshakeRefused,
                       match=r"firmware 'picky' at 127\.0\.0\.1:\d+ refused the run: "
                             r"cannot run at 2000 us"):
        physics.connect(HELLO, SLACK)
    with pytest.raises(codec.HandshakeRefused, match="picky refused the run"):
        fw.join()
    physics.close()


def test_no_firmware_within_the_connect_timeout_is_reported() -> None:
    with UdpPhysicsLink(LOOPBACK) as physics:
        start = time.monotonic()
        with pytest.raises(codec.PeerSilent, match="no firmware connected to 127.0.0.1"):
            physics.connect(HELLO, 0.1)
        assert time.monotonic() - start >= 0.1  # not before the timeout


# --- silence, bye, junk --------------------------------------------------------------------


def test_a_silent_firmware_is_reported_by_name_within_the_timeout() -> None:
    physics = UdpPhysicsLink(LOOPBACK, silence_timeout_s=0.2)
    mute = UdpFirmwareLink(physics.address, name="mute")
    helper = threading.Thread(target=mute.connect, args=(SLACK,))
    helper.start()
    physics.connect(HELLO, SLACK)
    helper.join(SLACK)
    world = World(CONFIG)
    lockstep = Lockstep(world, physics)
    start = time.monotonic()
    with pytest.raises(codec.PeerSilent,
                       match=r"firmware 'mute' at 127\.0\.0\.1:\d+ silent for 0\.2 s at frame 1"):
        lockstep.exchange()
    assert time.monotonic() - start >= 0.2  # not before the timeout
    assert physics.stats.resends >= 1
    physics.close()
    mute.close()


def test_a_silent_physics_makes_recv_sensors_return_none() -> None:
    physics = UdpPhysicsLink(LOOPBACK, silence_timeout_s=SLACK)
    fw = UdpFirmwareLink(physics.address, silence_timeout_s=0.2)
    helper = threading.Thread(target=physics.connect, args=(HELLO, SLACK))
    helper.start()
    assert fw.connect(SLACK) == HELLO
    helper.join(SLACK)
    start = time.monotonic()
    assert fw.recv_sensors() is None
    assert time.monotonic() - start >= 0.2  # not before the timeout
    assert "silent for 0.2 s after frame 0" in fw.serve(feedback)
    physics.transport.close()
    fw.close()


def test_junk_and_foreign_datagrams_are_dropped_counted_and_logged(
        caplog: pytest.LogCaptureFixture) -> None:
    physics = UdpPhysicsLink(LOOPBACK, silence_timeout_s=SLACK)
    fw = FirmwareThread(physics.address, CountingFirmware(), stop_after=5)
    physics.connect(HELLO, SLACK)
    stranger = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    stranger.bind(LOOPBACK)
    bad_crc = bytearray(codec.encode_actuators(ActuatorFrame(1, (0.5,) * 4, True)))
    bad_crc[-2] ^= 0xFF
    for datagram in (b"junk", b"XXXX" + bytes(bad_crc[4:]), bytes(bad_crc),
                     codec.encode_actuators(ActuatorFrame(1, (1.0,) * 4, True))):
        stranger.sendto(datagram, physics.address)
    time.sleep(0.05)  # let them queue ahead of the first answer
    with caplog.at_level(logging.WARNING, logger="sitl.link"):
        Lockstep(World(CONFIG), physics).run_for(0.01)
    assert physics.stats.dropped == {"size": 1, "magic": 1, "crc": 1, "foreign": 1}
    assert "crc mismatch" in caplog.text and "bad magic" in caplog.text
    physics.close()
    assert fw.join() == "stopped"
    stranger.close()


def test_instance_ports_and_a_taken_port() -> None:
    assert link_address(0) == ("127.0.0.1", 9002)
    assert link_address(3) == ("127.0.0.1", 9032)
    with pytest.raises(ValueError, match="instance -1"):
        link_address(-1)
    with UdpPhysicsLink(LOOPBACK) as first:
        with pytest.raises(codec.LinkError, match="cannot bind the link to 127.0.0.1"):
            UdpPhysicsLink(first.address)
    with pytest.raises(ValueError, match="retry_interval_s"):
        UdpPhysicsLink(LOOPBACK, retry_interval_s=0.0)


# --- run_physics ---------------------------------------------------------------------------


def test_run_physics_writes_the_same_truth_over_udp_and_in_process(tmp_path: Path) -> None:
    physics = UdpPhysicsLink(LOOPBACK, silence_timeout_s=SLACK)
    fw = FirmwareThread(physics.address, CountingFirmware())
    assert run_physics(CONFIG, physics, 0.3, tmp_path / "udp", None) == EXIT_OK
    assert "said bye after frame 150: duration 0.3 s reached" in fw.join()
    code = run_physics(CONFIG, InProcessLink(CountingFirmware()), 0.3, tmp_path / "inproc")
    assert code == EXIT_OK
    udp = (tmp_path / "udp" / "truth.csv").read_bytes()
    assert udp == (tmp_path / "inproc" / "truth.csv").read_bytes()
    lines = udp.decode().splitlines()
    assert lines[0] == ",".join(TRUTH_COLUMNS)
    assert len(lines) == 1 + 31  # t = 0, 0.01, ..., 0.3
    assert [line.split(",")[0] for line in lines[1:4]] == ["0.0", "0.01", "0.02"]


def test_run_physics_paces_to_absolute_deadlines() -> None:
    wall = [100.0]

    def clock() -> float:
        wall[0] += 0.0003  # every look at the clock costs 0.3 ms of "work"
        return wall[0]

    sleeps: list[float] = []

    def sleep(seconds: float) -> None:
        sleeps.append(seconds)
        wall[0] += seconds

    code = run_physics(CONFIG, InProcessLink(CountingFirmware()), 0.1, speedup=2.0,
                       clock=clock, sleep=sleep)
    assert code == EXIT_OK
    # 0.1 s simulated at 2x takes 0.05 s of wall time from the first clock reading,
    # whatever the per-exchange work: deadlines are absolute, so no drift accumulates
    assert len(sleeps) == 50
    assert wall[0] - 100.0003 == pytest.approx(0.05, abs=1e-9)


def test_run_physics_paces_on_from_a_pause_instead_of_making_it_up() -> None:
    wall = [100.0]
    looks = [0]

    def clock() -> float:
        looks[0] += 1
        wall[0] += 0.0003 if looks[0] != 10 else 3.0  # a 3 s pause at the 10th look
        return wall[0]

    sleeps: list[float] = []

    def sleep(seconds: float) -> None:
        sleeps.append(seconds)
        wall[0] += seconds

    code = run_physics(CONFIG, InProcessLink(CountingFirmware()), 0.1, speedup=2.0,
                       clock=clock, sleep=sleep)
    assert code == EXIT_OK
    # the exchange of the pause does not sleep and paces on from there, no flat-out
    # catch-up: the other 49 of the 50 exchanges sleep, and the run takes the pause plus
    # their 49 x 1 ms (without the new start: 8 sleeps, then flat out)
    assert len(sleeps) == 49
    assert wall[0] - 100.0003 == pytest.approx(3.0 + 0.049, abs=5e-4)


def test_run_physics_reports_a_silent_firmware_by_name() -> None:
    physics = UdpPhysicsLink(LOOPBACK, silence_timeout_s=0.2)
    fw = FirmwareThread(physics.address, CountingFirmware(), name="sleepy", stop_after=10,
                        say_bye=False)
    err = io.StringIO()
    assert run_physics(CONFIG, physics, 5.0, err=err) == EXIT_PEER_SILENT
    assert fw.join() == "stopped"
    assert "firmware 'sleepy' at 127.0.0.1:" in err.getvalue()
    assert "silent for 0.2 s at frame 11; stopping at t = 0.022 s" in err.getvalue()


def test_run_physics_stops_when_the_firmware_says_bye() -> None:
    physics = UdpPhysicsLink(LOOPBACK, silence_timeout_s=SLACK)
    fw = FirmwareThread(physics.address, CountingFirmware(), name="polite", stop_after=10)
    err = io.StringIO()
    assert run_physics(CONFIG, physics, None, err=err) == EXIT_PEER_BYE
    assert fw.join() == "stopped"
    assert "firmware 'polite'" in err.getvalue()
    assert "said bye at frame 11: test firmware done" in err.getvalue()


def test_run_physics_refuses_bad_arguments() -> None:
    link = InProcessLink(CountingFirmware())
    with pytest.raises(ValueError, match="speedup"):
        run_physics(CONFIG, link, 1.0, speedup=0.0)
    with pytest.raises(ValueError, match="duration_s"):
        run_physics(CONFIG, link, float("nan"))
