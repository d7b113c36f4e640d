"""The physics <-> firmware link: a versioned binary codec (``codec``) and two transports
that carry it, UDP between two processes (``udp``) and in-process without sockets
(``inprocess``). Both transports round-trip every frame through the same codec, so they give
the same trajectory for the same seed. Byte-by-byte description: ``docs/link-protocol.md``.
"""

from sitl.link.codec import (
    PROTOCOL_VERSION,
    DecodeError,
    HandshakeRefused,
    Hello,
    LinkError,
    PeerBye,
    PeerSilent,
)
from sitl.link.inprocess import InProcessLink
from sitl.link.udp import LinkStats, UdpFirmwareLink, UdpPhysicsLink, link_address

__all__ = [
    "PROTOCOL_VERSION", "DecodeError", "HandshakeRefused", "Hello", "InProcessLink", "LinkError",
    "LinkStats", "PeerBye", "PeerSilent", "UdpFirmwareLink", "UdpPhysicsLink", "link_address",
]
