"""The in-process transport: the firmware called directly, no sockets, the same codec.

Every sensor frame is encoded and decoded before the firmware sees it, and every answer is
encoded and decoded before the physics uses it, exactly as over UDP. The firmware therefore
receives the very values a UDP peer decodes, and the two transports give bit-identical
trajectories for the same seed.
"""

from __future__ import annotations

from typing import Protocol

from sitl.link import codec
from sitl.samples import ActuatorFrame, SensorFrame


class Firmware(Protocol):
    """What the link hands sensor frames to."""

    def handle(self, frame: SensorFrame) -> ActuatorFrame: ...


class InProcessLink:
    """A Lockstep controller that carries frames to an in-process firmware through the codec.

    Args:
        firmware: anything with ``handle(SensorFrame) -> ActuatorFrame``.
        name: how reports name the firmware.

    Counters: ``sent`` (SENSORS encoded), ``received`` (ACTUATORS decoded).
    """

    def __init__(self, firmware: Firmware, name: str = "in-process firmware") -> None:
        self.firmware = firmware
        self.peer_name = name
        self.hello: codec.Hello | None = None
        self.sent = 0
        self.received = 0

    def connect(self, hello: codec.Hello) -> str:
        """The handshake: the HELLO round-trips through the codec, is checked as a UDP
        firmware link checks it (LinkError naming the problem), and is kept in ``hello``.
        Returns the firmware's name."""
        decoded = codec.decode_hello(codec.encode_hello(hello))
        problem = codec.hello_problem(decoded)
        if problem is not None:
            raise codec.LinkError(f"{self.peer_name} refused the run: {problem}")
        self.hello = decoded
        return self.peer_name

    def handle(self, frame: SensorFrame) -> ActuatorFrame:
        """Encode the frame, decode it, let the firmware answer, encode and decode the answer.

        A firmware answer for another frame raises LinkError (lockstep is broken)."""
        delivered = codec.decode_sensors(codec.encode_sensors(frame))
        self.sent += 1
        answer = codec.decode_actuators(codec.encode_actuators(self.firmware.handle(delivered)))
        self.received += 1
        if answer.frame != frame.frame:
            raise codec.LinkError(
                f"{self.peer_name} answered frame {answer.frame} to frame {frame.frame}"
            )
        return answer

    def close(self, reason: str = "") -> None:
        """Nothing to release in-process (the counterpart of the UDP link's BYE)."""
