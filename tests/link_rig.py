"""Rigs of the link tests: trivial firmwares, a lossy socket, firmware ends served in a thread,
and the trajectories they are compared with."""

from __future__ import annotations

import socket
import threading
import time
from collections.abc import Callable
from pathlib import Path

from sitl.link import codec
from sitl.link.ends import FirmwareLink
from sitl.link.inprocess import InProcessLink
from sitl.link.shm import ShmFirmwareLink
from sitl.link.udp import UdpFirmwareLink, UdpPhysicsLink
from sitl.physics.lockstep import Lockstep
from sitl.physics.process import hello_for
from sitl.physics.world import World, WorldConfig
from sitl.samples import ActuatorFrame, SensorFrame

LOOPBACK = ("127.0.0.1", 0)
CONFIG = WorldConfig(seed=7)
HELLO = hello_for(CONFIG)
SLACK = 5.0  # silence timeout of runs that must not time out on a loaded machine [s]


def feedback(frame: SensorFrame) -> ActuatorFrame:
    """A trivial firmware whose commands depend on the decoded sensor values (so every bit
    that crosses the link reaches the trajectory): near hover, damped by the gyro."""
    gx, gy, gz = frame.imu[-1].gyro if frame.imu else (0.0, 0.0, 0.0)
    ax = frame.imu[-1].accel[0] if frame.imu else 0.0
    base = 0.66 + 0.001 * ax
    return ActuatorFrame(frame.frame, (base - 0.01 * gy, base - 0.01 * gx, base + 0.01 * gy,
                                       base + 0.01 * gx + 0.001 * gz), True)


class CountingFirmware:
    """Counts how often each frame is handled (must be once: determinism)."""

    def __init__(self, delay_at: dict[int, float] | None = None) -> None:
        self.handled: list[int] = []
        self.delay_at = delay_at or {}

    def handle(self, frame: SensorFrame) -> ActuatorFrame:
        self.handled.append(frame.frame)
        if frame.frame in self.delay_at:
            time.sleep(self.delay_at[frame.frame])
        return feedback(frame)


class LossySocket:
    """A UDP socket that silently loses the first received copy of chosen datagrams."""

    def __init__(self, lose: Callable[[codec.Header], bool]) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(LOOPBACK)
        self.lose = lose
        self.lost: list[codec.Header] = []
        self.seen: list[codec.Header] = []

    def recvfrom(self, n: int):
        while True:
            data, addr = self.sock.recvfrom(n)
            header = codec.decode_header(data)
            self.seen.append(header)
            if not self.lost and self.lose(header):
                self.lost.append(header)
                continue
            return data, addr

    def __getattr__(self, name: str):
        return getattr(self.sock, name)


def trajectory(lockstep: Lockstep, seconds: float) -> list[tuple[float, ...]]:
    rows = []
    end = lockstep.t_us + round(seconds * 1e6)
    while lockstep.t_us < end:
        lockstep.exchange()
        rows.append((lockstep.t_us, *lockstep.world.outputs(), *lockstep.world.rotor_speeds))
    return rows


def in_process(firmware: CountingFirmware) -> InProcessLink:
    """An in-process link to ``firmware``, through the handshake of the run of CONFIG."""
    link = InProcessLink(firmware, "test-firmware")
    link.connect(HELLO)
    return link


def in_process_trajectory(seconds: float, pipelined: bool = False) -> list[tuple[float, ...]]:
    return trajectory(Lockstep(World(CONFIG), in_process(CountingFirmware()),
                               pipelined=pipelined), seconds)


class ServedFirmware:
    """A firmware link serving a firmware in a thread; errors re-raised by join().

    Args:
        link: the firmware end (connected in the thread).
        firmware: answers each frame.
        stop_after: answer this many frames, then stop (None: serve until the physics stops).
        accept: the firmware's HELLO check.
        say_bye: say BYE when done; otherwise the link is left open and silent, as a
            firmware that hangs (join() closes it).
    """

    def __init__(self, link: FirmwareLink, firmware: CountingFirmware,
                 stop_after: int | None = None, accept=codec.hello_problem,
                 say_bye: bool = True) -> None:
        self.link = link
        self.firmware = firmware
        self.stop_after = stop_after
        self.accept = accept
        self.say_bye = say_bye
        self.result: str | BaseException | None = None
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self) -> None:
        try:
            self.link.connect(SLACK, self.accept)
            if self.stop_after is None:
                self.result = self.link.serve(self.firmware.handle)
            else:
                for _ in range(self.stop_after):
                    frame = self.link.recv_sensors()
                    assert frame is not None
                    self.link.send_actuators(self.firmware.handle(frame))
                self.result = "stopped"
            if self.say_bye:
                self.link.close("test firmware done")
        except BaseException as error:  # noqa: BLE001 - handed to the test thread
            self.result = error
            self.link.close()

    def join(self) -> str:
        self.thread.join(10.0)
        assert not self.thread.is_alive(), "firmware thread did not stop"
        self.link.close()
        if isinstance(self.result, BaseException):
            raise self.result
        assert isinstance(self.result, str)
        return self.result


class FirmwareThread(ServedFirmware):
    """A UdpFirmwareLink to the physics at ``physics`` (on ``sock`` if given), served."""

    def __init__(self, physics: tuple[str, int], firmware: CountingFirmware,
                 name: str = "test-firmware", sock=None, **serving) -> None:
        super().__init__(UdpFirmwareLink(physics, name=name, silence_timeout_s=SLACK,
                                         sock=sock), firmware, **serving)


def udp_run(seconds: float, firmware: CountingFirmware, physics_sock=None, firmware_sock=None,
            retry_interval_s: float = 0.02):
    physics = UdpPhysicsLink(LOOPBACK, retry_interval_s=retry_interval_s,
                             silence_timeout_s=SLACK, sock=physics_sock)
    fw = FirmwareThread(physics.address, firmware, sock=firmware_sock)
    assert physics.connect(HELLO, SLACK) == "test-firmware"
    rows = trajectory(Lockstep(World(CONFIG), physics), seconds)
    physics.close("test over")
    reason = fw.join()
    return rows, physics, fw.link, reason


class ShmFirmwareThread(ServedFirmware):
    """A ShmFirmwareLink to the segment at ``path``, served."""

    def __init__(self, path: Path, firmware: CountingFirmware, **serving) -> None:
        super().__init__(ShmFirmwareLink(path, name="test-firmware", silence_timeout_s=SLACK),
                         firmware, **serving)
