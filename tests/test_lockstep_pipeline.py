"""The pipelined lockstep: each command acts one exchange later, the same trajectory in-process,
over UDP (losses included) and over shared memory, and byte-identical truth.csv of a flight."""

from __future__ import annotations

import os
import threading
from pathlib import Path

import pytest

from firmware_emul.firmware import Firmware
from firmware_emul.vehicle.modes import Mode
from sitl.link import codec
from sitl.link.inprocess import InProcessLink
from sitl.link.shm import ShmFirmwareLink, ShmPhysicsLink
from sitl.link.udp import UdpFirmwareLink, UdpPhysicsLink
from sitl.physics.lockstep import Lockstep
from sitl.physics.process import run_physics
from sitl.physics.world import World, WorldConfig
from sitl.samples import ActuatorFrame, SensorFrame
from tests.link_rig import (
    CONFIG,
    HELLO,
    LOOPBACK,
    SLACK,
    CountingFirmware,
    FirmwareThread,
    LossySocket,
    ShmFirmwareThread,
    in_process_trajectory,
    trajectory,
)


class NumberedCommands:
    """Answers frame n with motors (n/1000, 0, 0, 0): the command shows which frame it
    answers."""

    def handle(self, frame: SensorFrame) -> ActuatorFrame:
        return ActuatorFrame(frame.frame, (frame.frame / 1000.0, 0.0, 0.0, 0.0), frame.frame > 2)


def test_each_command_acts_one_exchange_later_than_in_the_plain_lockstep() -> None:
    plain = Lockstep(World(CONFIG), NumberedCommands())
    piped = Lockstep(World(CONFIG), NumberedCommands(), pipelined=True)
    for n in range(1, 6):
        plain.exchange()
        piped.exchange()
        # after exchange n the next interval flies with the answer to n (plain), n - 1 (piped)
        assert plain.commands[0] == n / 1000.0
        assert piped.commands[0] == (n - 1) / 1000.0
        assert plain.armed == (n > 2) and piped.armed == (n - 1 > 2)
    assert plain.t_us == piped.t_us == 10_000 and piped.exchanges == 5


def test_pipelined_trajectory_is_the_same_in_process_over_udp_and_over_shm(tmp_path) -> None:
    reference = in_process_trajectory(0.5, pipelined=True)
    plain = in_process_trajectory(0.5)
    assert reference != plain  # the delay is real: the vehicle flies differently
    assert reference[-1][3] > 0.01  # and it flies

    udp = UdpPhysicsLink(LOOPBACK, silence_timeout_s=SLACK)
    firmware = CountingFirmware()
    fw = FirmwareThread(udp.address, firmware)
    udp.connect(HELLO, SLACK)
    rows = trajectory(Lockstep(World(CONFIG), udp, pipelined=True), 0.5)
    udp.close("test over")
    fw.join()
    assert rows == reference
    assert firmware.handled == list(range(1, 251))

    path = Path("/dev/shm") / f"hornet-link-test-pipe-{os.getpid()}"
    shm = ShmPhysicsLink(path, silence_timeout_s=SLACK)
    firmware = CountingFirmware()
    sfw = ShmFirmwareThread(path, firmware)
    shm.connect(HELLO, SLACK)
    rows = trajectory(Lockstep(World(CONFIG), shm, pipelined=True), 0.5)
    shm.close("test over")
    sfw.join()
    assert rows == reference
    assert firmware.handled == list(range(1, 251))
    assert shm.stats.dropped == {} and not path.exists()


@pytest.mark.parametrize("lost", [codec.SENSORS, codec.ACTUATORS])
def test_pipelined_udp_losses_are_resent_answered_from_the_cache_and_change_nothing(
        lost: int) -> None:
    lossy = LossySocket(lambda h: h.msg_type == lost and h.frame == 9)
    physics = UdpPhysicsLink(LOOPBACK, silence_timeout_s=SLACK,
                             sock=lossy if lost == codec.ACTUATORS else None)
    firmware = CountingFirmware()
    fw = FirmwareThread(physics.address, firmware,
                        sock=lossy if lost == codec.SENSORS else None)
    physics.connect(HELLO, SLACK)
    rows = trajectory(Lockstep(World(CONFIG), physics, pipelined=True), 0.1)
    physics.close("test over")
    fw.join()
    assert [h.frame for h in lossy.lost] == [9]
    assert physics.stats.resends >= 1
    if lost == codec.ACTUATORS:
        assert fw.link.stats.resends >= 1  # the cached answer, not a second handling
    assert firmware.handled == list(range(1, 51))
    assert rows == in_process_trajectory(0.1, pipelined=True)


def test_a_split_link_refuses_a_second_frame_in_flight() -> None:
    physics = UdpPhysicsLink(LOOPBACK, silence_timeout_s=SLACK)
    fw = FirmwareThread(physics.address, CountingFirmware())
    physics.connect(HELLO, SLACK)
    world = World(CONFIG)
    world.step((0.0, 0.0, 0.0, 0.0))
    frame = world.take_sensor_frame()
    physics.send_frame(frame)
    with pytest.raises(codec.LinkError, match="sent while frame 1 waits for its answer"):
        physics.send_frame(frame)
    assert physics.receive_answer().frame == 1
    with pytest.raises(codec.LinkError, match="without a frame sent"):
        physics.receive_answer()
    physics.close()
    fw.join()


class ScriptedFirmware:
    """The real firmware, commanded at fixed frames: GUIDED + arm at frame 1500 (3 s),
    takeoff to 2 m."""

    def __init__(self) -> None:
        self.firmware = Firmware()

    def handle(self, frame: SensorFrame) -> ActuatorFrame:
        fw = self.firmware
        if frame.frame == 1500:
            assert fw.set_mode(Mode.GUIDED).ok and fw.arm().ok and fw.takeoff(2.0).ok
        return fw.handle(frame)


def _two_process_flight(physics, firmware_link, log_dir: Path) -> int:
    scripted = ScriptedFirmware()
    errors: list[BaseException] = []

    def serve() -> None:
        try:
            firmware_link.connect(10.0)
            firmware_link.serve(scripted.handle, 5.0)
        except BaseException as exc:  # noqa: BLE001 - the test must see it
            errors.append(exc)

    thread = threading.Thread(target=serve, daemon=True)
    thread.start()
    code = run_physics(WorldConfig(seed=11), physics, 6.0, log_dir, None, pipelined=True)
    thread.join(10)
    firmware_link.close()
    assert not errors
    return code


@pytest.mark.slow
def test_pipelined_flight_gives_byte_identical_truth_in_process_udp_and_shm(tmp_path) -> None:
    scripted = ScriptedFirmware()
    code = run_physics(WorldConfig(seed=11), InProcessLink(scripted), 6.0, tmp_path / "inproc",
                       pipelined=True)
    assert code == 0 and scripted.firmware.arming.armed
    udp = UdpPhysicsLink(LOOPBACK)
    assert _two_process_flight(udp, UdpFirmwareLink(udp.address), tmp_path / "udp") == 0
    path = Path("/dev/shm") / f"hornet-link-test-flight-{os.getpid()}"
    shm = ShmPhysicsLink(path)
    assert _two_process_flight(shm, ShmFirmwareLink(path), tmp_path / "shm") == 0
    reference = (tmp_path / "inproc" / "truth.csv").read_bytes()
    assert (tmp_path / "udp" / "truth.csv").read_bytes() == reference
    assert (tmp_path / "shm" / "truth.csv").read_bytes() == reference
    plain = ScriptedFirmware()
    run_physics(WorldConfig(seed=11), InProcessLink(plain), 6.0, tmp_path / "plain")
    assert (tmp_path / "plain" / "truth.csv").read_bytes() != reference
    last = reference.decode().splitlines()[-1].split(",")
    assert float(last[3]) > 1.0  # it really took off
