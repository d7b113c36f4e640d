"""The physics <-> firmware link: a versioned binary codec (``codec``), the protocol of each
end as a state machine without I/O (``session``), the two ends that the physics and the
firmware process use whatever the transport (``ends``: PhysicsLink, FirmwareLink), and the
transports that only move bytes: UDP between two processes on any hosts (``udp``), shared
memory between two processes on one machine (``shm``), and in-process without sockets
(``inprocess``). The kinds a command line can choose: ``kinds``. Every transport carries
each message through the same codec and the same sessions, so they give the same trajectory
for the same seed. Byte-by-byte description: ``docs/link-protocol.md``.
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
from sitl.link.ends import FirmwareLink, PhysicsLink, Transport
from sitl.link.inprocess import InProcessLink
from sitl.link.kinds import LINK_KINDS, LinkKind, LinkPlace, link_kind
from sitl.link.session import LinkStats
from sitl.link.shm import ShmFirmwareLink, ShmPhysicsLink
from sitl.link.udp import UdpFirmwareLink, UdpPhysicsLink, link_address

__all__ = [
    "LINK_KINDS", "PROTOCOL_VERSION", "DecodeError", "FirmwareLink", "HandshakeRefused",
    "Hello", "InProcessLink", "LinkError", "LinkKind", "LinkPlace", "LinkStats", "PeerBye",
    "PeerSilent", "PhysicsLink", "ShmFirmwareLink", "ShmPhysicsLink", "Transport",
    "UdpFirmwareLink", "UdpPhysicsLink", "link_address", "link_kind",
]
