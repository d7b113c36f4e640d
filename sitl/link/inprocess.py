"""The in-process transport: the firmware called directly, no sockets, the same protocol.

The physics end is a PhysicsLink like any other; its transport hands each message at once to
a firmware session (``sitl/link/session.py``) in the same process, which decodes it, lets the
firmware answer a new sensor frame, and puts the answer's bytes where the physics receives
them. So every frame and every answer crosses the codec, exactly as over UDP or shared memory:
the firmware receives the very values a peer process decodes, and every transport gives a
bit-identical trajectory for the same seed. Nothing is lost and nothing waits.
"""

from __future__ import annotations

import time
from collections import deque
from typing import Protocol

from sitl.link import codec
from sitl.link.ends import DropReport, PhysicsLink, unreported_drop
from sitl.link.session import FirmwareSession
from sitl.samples import ActuatorFrame, SensorFrame

WHERE = "in-process"  #: how messages name either end


class Firmware(Protocol):
    """What the link hands sensor frames to."""

    def handle(self, frame: SensorFrame) -> ActuatorFrame: ...


class InProcessTransport:
    """The physics side of a link whose firmware runs in this process.

    Args:
        firmware: anything with ``handle(SensorFrame) -> ActuatorFrame``.
        name: how reports name the firmware.
        accept: the firmware's HELLO check (``codec.hello_problem`` by default).
    """

    lossless = True
    peer: object = None
    where = WHERE

    def __init__(self, firmware: Firmware, name: str = "in-process firmware",
                 accept: codec.AcceptRun = codec.hello_problem) -> None:
        self.firmware = firmware
        self.drop: DropReport = unreported_drop
        self._inbox: deque[bytes] = deque()  # what the firmware said, for the physics
        self.session = FirmwareSession(None, name, self.describe, True)
        self.session.start(time.monotonic(), None, accept)  # the CONNECT
        self._take_outbox()

    def describe(self, source: object) -> str:
        return WHERE

    def _take_outbox(self) -> None:
        outbox = self.session.outbox
        self._inbox.extend(data for data, _ in outbox)
        outbox.clear()

    def open(self, deadline: float | None) -> bool:
        return True

    def send(self, data: bytes, destination: object) -> bool:
        """Hand the message to the firmware; a new sensor frame is answered at once."""
        session = self.session
        try:
            if session.hello is None:
                session.handshake(data, None, time.monotonic())
            else:
                frame = session.sensors(data, None)
                if frame is not None:
                    self._inbox.append(session.answer(self.firmware.handle(frame)))
        except codec.HandshakeRefused:
            pass  # the refusing HELLO_ACK is in the outbox: the physics end raises
        except codec.PeerBye:
            pass  # the physics' BYE: the run is over
        self._take_outbox()
        return True

    def receive(self, deadline: float | None) -> tuple[bytes, object] | None:
        """The firmware's next message (it never waits: the firmware has answered already).
        LinkError when it has nothing to say, which only a broken protocol would cause."""
        if not self._inbox:
            raise codec.LinkError(f"{WHERE} link: the firmware has no message for the physics")
        return self._inbox.popleft(), None

    def close(self) -> None:
        """Nothing to release in-process."""


class InProcessLink(PhysicsLink):
    """The physics end of a link to an in-process firmware (a Lockstep controller).

    Args:
        firmware: anything with ``handle(SensorFrame) -> ActuatorFrame``.
        name: how reports name the firmware.
        accept: the firmware's HELLO check (``codec.hello_problem`` by default).
    """

    def __init__(self, firmware: Firmware, name: str = "in-process firmware",
                 accept: codec.AcceptRun = codec.hello_problem) -> None:
        super().__init__(InProcessTransport(firmware, name, accept), silence_timeout_s=None)
