"""The physics <-> firmware link: a versioned binary codec (``codec``) and the transports
that carry it: UDP between two processes on any hosts (``udp``), shared memory between two
processes on one machine (``shm``), and in-process without sockets (``inprocess``). Every
transport round-trips each frame through the same codec, so they give the same trajectory for
the same seed. Byte-by-byte description: ``docs/link-protocol.md``.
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
from sitl.link.shm import ShmFirmwareLink, ShmPhysicsLink
from sitl.link.udp import LinkStats, UdpFirmwareLink, UdpPhysicsLink, link_address

__all__ = [
    "PROTOCOL_VERSION", "DecodeError", "HandshakeRefused", "Hello", "InProcessLink", "LinkError",
    "LinkStats", "PeerBye", "PeerSilent", "ShmFirmwareLink", "ShmPhysicsLink", "UdpFirmwareLink",
    "UdpPhysicsLink", "link_address",
]
