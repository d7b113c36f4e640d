"""Shared-memory link end to end (segments under /dev/shm, unique per test): the same
trajectory as in-process, version refusals, silent and dead peers, BYE, stale segments, a
second physics or firmware refused, clean-up, the mailbox itself, and the commands."""

from __future__ import annotations

import io
import itertools
import logging
import mmap
import os
import signal
import subprocess
import sys
import threading
from collections.abc import Iterator
from pathlib import Path

import pytest

from sitl.link import codec
from sitl.link.shm import (
    SEGMENT_MAGIC,
    SEGMENT_SIZE,
    SLOT_CAPACITY,
    TO_PHYSICS_OFFSET,
    Mailbox,
    ShmFirmwareLink,
    ShmPhysicsLink,
    segment_path,
)
from sitl.physics.lockstep import Lockstep
from sitl.physics.process import EXIT_OK, EXIT_PEER_BYE, EXIT_PEER_SILENT, run_physics
from sitl.physics.world import World
from tests.link_rig import (
    CONFIG,
    HELLO,
    SLACK,
    CountingFirmware,
    ShmFirmwareThread,
    in_process_trajectory,
    trajectory,
)

ROOT = Path(__file__).resolve().parent.parent
_serial = itertools.count()


@pytest.fixture
def seg() -> Iterator[Path]:
    """A segment path of this test alone; whatever is left of it is removed afterwards."""
    path = Path("/dev/shm") / f"hornet-link-test-{os.getpid()}-{next(_serial)}"
    yield path
    for leftover in (path, path.with_name(path.name + ".firmware")):
        leftover.unlink(missing_ok=True)


# --- same trajectory -----------------------------------------------------------------------


def test_shm_trajectory_is_identical_to_in_process_and_cleans_up(seg: Path) -> None:
    physics = ShmPhysicsLink(seg, silence_timeout_s=SLACK)
    firmware = CountingFirmware()
    fw = ShmFirmwareThread(seg, firmware)
    assert physics.connect(HELLO, SLACK) == "test-firmware"
    assert fw.link.lock_path.exists()
    rows = trajectory(Lockstep(World(CONFIG), physics), 1.0)
    physics.close("test over")
    reason = fw.join()
    assert rows == in_process_trajectory(1.0)
    assert len(rows) == 500 and rows[-1][3] > 0.05
    assert firmware.handled == list(range(1, 501))
    assert physics.stats.sent == 502  # HELLO + 500 SENSORS + BYE, never a re-send
    assert fw.link.stats.sent == 503  # CONNECT + HELLO_ACK + 500 ACTUATORS + BYE
    assert physics.stats.dropped == {} and fw.link.stats.dropped == {}
    assert reason == (f"physics at shm {seg} said bye after frame 500: test over")
    assert not seg.exists() and not fw.link.lock_path.exists()


# --- handshake -----------------------------------------------------------------------------


def _mapped(path: Path) -> tuple[int, mmap.mmap, memoryview]:
    fd = os.open(path, os.O_RDWR)
    buffer = mmap.mmap(fd, SEGMENT_SIZE)
    return fd, buffer, memoryview(buffer).cast("Q")


def test_a_connect_of_another_version_is_refused_then_a_good_one_flies(
        seg: Path, caplog: pytest.LogCaptureFixture) -> None:
    physics = ShmPhysicsLink(seg, silence_timeout_s=SLACK)
    fd, buffer, words = _mapped(seg)
    stranger_out = Mailbox(buffer, words, TO_PHYSICS_OFFSET)
    stranger_out.send(codec.encode_connect(codec.Connect("v1-firmware"), version=1))
    from_physics = Mailbox(buffer, words, 64)
    answers: list = []

    def read_the_bye_then_connect_a_good_firmware() -> None:
        import time
        while (data := from_physics.take()) is None:
            time.sleep(0.001)
        answers.append(codec.decode_with_header(data))
        answers.append(ShmFirmwareThread(seg, CountingFirmware(), stop_after=3))

    helper = threading.Thread(target=read_the_bye_then_connect_a_good_firmware)
    with caplog.at_level(logging.WARNING, logger="sitl.link"):
        helper.start()
        assert physics.connect(HELLO, SLACK) == "test-firmware"
    helper.join(SLACK)
    (header, bye), firmware = answers
    assert bye == codec.Bye("physics speaks link protocol version 2, not 1")
    assert header.version == 1
    assert physics.stats.dropped == {"version": 1}
    assert "version 1 != 2" in caplog.text
    Lockstep(World(CONFIG), physics).run_for(0.006)
    physics.close()
    assert firmware.join() == "stopped"
    words.release()
    buffer.close()
    os.close(fd)


def test_a_hello_of_another_version_is_refused_by_the_firmware(seg: Path) -> None:
    physics = ShmPhysicsLink(seg, silence_timeout_s=SLACK)
    link = ShmFirmwareLink(seg, silence_timeout_s=SLACK)
    result: list = []

    def connect() -> None:
        try:
            link.connect(SLACK)
        except codec.LinkError as error:
            result.append(error)

    thread = threading.Thread(target=connect)
    thread.start()
    transport = physics.transport  # the test plays a physics of version 1 on it
    got = transport.receive(None)
    assert got is not None and isinstance(codec.decode(got[0]), codec.Connect)
    transport.send(codec.encode_hello(HELLO, version=1), None)
    got = transport.receive(None)
    assert got is not None
    header, bye = codec.decode_with_header(got[0])
    thread.join(SLACK)
    assert isinstance(result[0], codec.HandshakeRefused)
    assert "speaks link protocol version 2, not 1" in str(result[0])
    assert header.version == 1 and "version 2, not 1" in bye.reason
    link.close()
    physics.close()


def test_a_firmware_that_refuses_the_run_says_why(seg: Path) -> None:
    physics = ShmPhysicsLink(seg, silence_timeout_s=SLACK)
    fw = ShmFirmwareThread(seg, CountingFirmware(), accept=lambda hello: "no thanks")
    with pytest.raises(codec.HandshakeRefused,
                       match=f"firmware 'test-firmware' at shm {seg} refused the run: no thanks"):
        physics.connect(HELLO, SLACK)
    physics.close()
    with pytest.raises(codec.HandshakeRefused, match="no thanks"):
        fw.join()


def test_no_firmware_and_no_physics_within_the_timeouts_are_reported(seg: Path) -> None:
    physics = ShmPhysicsLink(seg)
    with pytest.raises(codec.PeerSilent, match=f"no firmware connected to shm {seg} within 0.1 s"):
        physics.connect(HELLO, 0.1)
    physics.close()
    assert not seg.exists()
    firmware = ShmFirmwareLink(seg)
    with pytest.raises(codec.PeerSilent,
                       match=f"physics at shm {seg} silent for 0.1 s: no answer to CONNECT"):
        firmware.connect(0.1)
    firmware.close()


# --- silence, death, bye -------------------------------------------------------------------


def test_a_silent_firmware_is_reported_by_name_and_run_physics_exits_5(seg: Path) -> None:
    physics = ShmPhysicsLink(seg, silence_timeout_s=0.3)
    fw = ShmFirmwareThread(seg, CountingFirmware(), stop_after=4, say_bye=False)
    err = io.StringIO()
    code = run_physics(CONFIG, physics, 10.0, err=err)
    assert code == EXIT_PEER_SILENT
    assert (f"firmware 'test-firmware' at shm {seg} silent for 0.3 s at frame 5"
            in err.getvalue())
    fw.join()


def test_a_firmware_that_says_bye_stops_run_physics_with_4(seg: Path) -> None:
    physics = ShmPhysicsLink(seg, silence_timeout_s=SLACK)
    fw = ShmFirmwareThread(seg, CountingFirmware(), stop_after=10)
    err = io.StringIO()
    assert run_physics(CONFIG, physics, 10.0, err=err) == EXIT_PEER_BYE
    assert "said bye at frame 11: test firmware done" in err.getvalue()
    fw.join()


def test_a_silent_physics_makes_recv_sensors_return_none(seg: Path) -> None:
    physics = ShmPhysicsLink(seg, silence_timeout_s=SLACK)
    link = ShmFirmwareLink(seg, silence_timeout_s=SLACK)
    thread = threading.Thread(target=link.connect, args=(SLACK,))
    thread.start()
    physics.connect(HELLO, SLACK)
    thread.join(SLACK)
    assert link.recv_sensors(0.05) is None
    physics.close("over")
    with pytest.raises(codec.PeerBye, match="said bye after frame 0: over"):
        link.recv_sensors(SLACK)
    link.close()


SLEEPING_PHYSICS = """
import sys, time
sys.path.insert(0, {root!r})
from sitl.link.shm import ShmPhysicsLink
link = ShmPhysicsLink({path!r})
print("up", flush=True)
time.sleep(60)
"""


def test_a_dead_physics_leaves_a_stale_segment_that_the_next_one_replaces(seg: Path) -> None:
    child = subprocess.Popen([sys.executable, "-c",
                              SLEEPING_PHYSICS.format(root=str(ROOT), path=str(seg))],
                             stdout=subprocess.PIPE, text=True)
    try:
        assert child.stdout is not None and child.stdout.readline() == "up\n"
        with pytest.raises(codec.LinkError, match="in use by another physics"):
            ShmPhysicsLink(seg)
        old_inode = seg.stat().st_ino
    finally:
        child.send_signal(signal.SIGKILL)
        child.wait(10)
    assert seg.exists()  # SIGKILL: nobody cleaned up
    # a firmware does not attach to the dead physics' segment: it waits for a live one
    waiting = ShmFirmwareLink(seg)
    with pytest.raises(codec.PeerSilent, match="silent for 0.1 s"):
        waiting.connect(0.1)
    waiting.close()
    physics = ShmPhysicsLink(seg, silence_timeout_s=SLACK)
    assert seg.stat().st_ino != old_inode and seg.stat().st_size == SEGMENT_SIZE
    assert seg.read_bytes()[:4] == SEGMENT_MAGIC
    fw = ShmFirmwareThread(seg, CountingFirmware(), stop_after=2)
    physics.connect(HELLO, SLACK)
    Lockstep(World(CONFIG), physics).run_for(0.004)
    physics.close()
    assert fw.join() == "stopped"


def test_a_stale_file_of_junk_is_replaced(seg: Path) -> None:
    seg.write_bytes(b"junk from an old run")
    physics = ShmPhysicsLink(seg)
    assert seg.stat().st_size == SEGMENT_SIZE and seg.read_bytes()[:4] == SEGMENT_MAGIC
    physics.close()
    assert not seg.exists()


def test_a_second_firmware_is_refused(seg: Path) -> None:
    physics = ShmPhysicsLink(seg, silence_timeout_s=SLACK)
    fw = ShmFirmwareThread(seg, CountingFirmware(), stop_after=3)
    physics.connect(HELLO, SLACK)
    second = ShmFirmwareLink(seg)
    with pytest.raises(codec.HandshakeRefused, match="in use by another firmware"):
        second.connect(0.5)
    second.close()
    Lockstep(World(CONFIG), physics).run_for(0.006)
    physics.close()
    fw.join()


# --- the mailbox ---------------------------------------------------------------------------


def test_mailbox_takes_each_message_once_and_never_a_half_written_one() -> None:
    buffer = mmap.mmap(-1, SEGMENT_SIZE)
    words = memoryview(buffer).cast("Q")
    writer, reader = Mailbox(buffer, words, 64), Mailbox(buffer, words, 64)
    assert reader.take() is None
    writer.send(b"one")
    assert reader.take() == b"one" and reader.take() is None
    words[8] += 1  # a writer in the middle of a message: odd sequence
    assert reader.take() is None
    words[8] -= 1
    writer.send(b"two")
    writer.send(b"three", free_wait_s=0.0)  # a hung reader: "two" is overwritten unread
    assert reader.take() == b"three" and reader.overruns == 1
    with pytest.raises(ValueError, match="exceeds the mailbox"):
        writer.send(bytes(SLOT_CAPACITY + 1))
    words.release()
    buffer.close()


def test_segment_path_and_bad_arguments() -> None:
    assert segment_path(3) == Path("/dev/shm/hornet-link-3")
    with pytest.raises(ValueError, match="instance -1"):
        segment_path(-1)
    with pytest.raises(ValueError, match="spin_s"):
        ShmFirmwareLink(Path("/dev/shm/unused"), spin_s=float("nan"))


# --- the commands --------------------------------------------------------------------------


def test_physics_and_firmware_commands_over_shm(tmp_path: Path) -> None:
    instance = 30 + os.getpid() % 200
    physics = subprocess.Popen([sys.executable, "-m", "sitl", "physics", "--link", "shm",
                                "--instance", str(instance), "--speedup", "max",
                                "--duration", "1", "--log", str(tmp_path)],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                               cwd=ROOT)
    firmware = subprocess.Popen([sys.executable, "-m", "firmware_emul", "--link", "shm",
                                 "--instance", str(instance), "--no-default-links"],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                cwd=ROOT)
    f_out, f_err = firmware.communicate(timeout=60)
    p_out, p_err = physics.communicate(timeout=60)
    assert physics.returncode == EXIT_OK, p_err
    assert firmware.returncode == 0, f_err
    assert f_out.startswith(f"READY sysid={instance + 1} ")
    assert f"physics at shm /dev/shm/hornet-link-{instance} said bye" in f_err
    assert len((tmp_path / "truth.csv").read_text().splitlines()) == 102
    assert not segment_path(instance).exists()


def test_shm_flags_that_do_not_fit_are_one_line_and_exit_2() -> None:
    done = subprocess.run([sys.executable, "-m", "firmware_emul", "--link", "shm",
                           "--physics", "127.0.0.1:9002"], capture_output=True, text=True,
                          timeout=30, cwd=ROOT)
    assert done.returncode == 2 and "--physics" in done.stderr
    done = subprocess.run([sys.executable, "-m", "sitl", "physics", "--link", "shm",
                           "--bind", "127.0.0.1:9002"], capture_output=True, text=True,
                          timeout=30, cwd=ROOT)
    assert done.returncode == 2 and "--bind" in done.stderr


def test_the_vehicle_over_shm_pipelined_runs_and_ends_cleanly(tmp_path: Path) -> None:
    """`sitl --link shm --pipeline`: READY, exit 0 at the duration even though the firmware
    (told BYE over a fast link) may exit before the physics, and nothing left in /dev/shm."""
    instance = 30 + (os.getpid() + 1) % 200
    done = subprocess.run([sys.executable, "-m", "sitl", "--link", "shm", "--pipeline",
                           "--instance", str(instance), "--speedup", "max", "--duration", "2",
                           "--log", str(tmp_path)], capture_output=True, text=True, timeout=60,
                          cwd=ROOT)
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith(f"READY sysid={instance + 1} ")
    assert len((tmp_path / "truth.csv").read_text().splitlines()) == 202
    assert not segment_path(instance).exists()
