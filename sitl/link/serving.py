"""The firmware end's plain serving loop, shared by every transport."""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol

from sitl.link.codec import PeerBye
from sitl.samples import ActuatorFrame, SensorFrame


class FirmwareEnd(Protocol):
    """The firmware end of a link, as the serving loop uses it."""

    def recv_sensors(self, timeout_s: float | None = None) -> SensorFrame | None: ...

    def send_actuators(self, answer: ActuatorFrame) -> None: ...


def serve_frames(link: FirmwareEnd, firmware: Callable[[SensorFrame], ActuatorFrame],
                 wait_s: float | None, physics: str) -> str:
    """Answer the sensor frames ``link.recv_sensors`` delivers with ``firmware(frame)`` until
    the physics stops; return why: its BYE reason, or that it stayed silent for ``wait_s``
    [s wall; None waits for ever] (``physics`` names it). For firmwares without a loop of
    their own (tests, benches); the real firmware process runs its own (firmware_emul/
    process.py)."""
    answered = 0
    while True:
        try:
            frame = link.recv_sensors(wait_s)
        except PeerBye as bye:
            return str(bye)
        if frame is None:
            return f"physics at {physics} silent for {wait_s} s after frame {answered}"
        link.send_actuators(firmware(frame))
        answered = frame.frame
