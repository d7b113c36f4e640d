"""The link kinds a command line can choose (``--link NAME``), and how each end is opened.

One table, ``LINK_KINDS``, used by ``sitl``, ``sitl physics``, ``firmware-emul`` and the
launcher: a new transport is a new row here and nothing else changes in them. (The in-process
transport, ``sitl/link/inprocess.py``, is not a choice of a command: its firmware runs in the
physics' process.)
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from sitl.link.ends import FirmwareLink, PhysicsLink
from sitl.link.session import DEFAULT_SILENCE_TIMEOUT_S
from sitl.link.shm import ShmFirmwareLink, ShmPhysicsLink, segment_path
from sitl.link.udp import Address, UdpFirmwareLink, UdpPhysicsLink, link_address


@dataclass(frozen=True)
class LinkPlace:
    """Where the link of a run is, and how long its ends wait.

    Attributes:
        instance: SITL instance N (UDP port 9002 + 10 N, segment /dev/shm/hornet-link-N).
        address: UDP only: the physics' address (the one it binds, the one a firmware
            sends to); None: that of the instance on loopback.
        silence_timeout_s: the link timeout [s, wall]; None waits for ever.
        name: how the physics names the firmware end in reports.
    """

    instance: int = 0
    address: Address | None = None
    silence_timeout_s: float | None = DEFAULT_SILENCE_TIMEOUT_S
    name: str = "firmware-emul"


@dataclass(frozen=True)
class LinkKind:
    """One transport a command can name.

    Attributes:
        name: what ``--link`` takes.
        summary: one line for ``--help``.
        physics: opens the physics end (LinkError when the place is taken).
        firmware: opens the firmware end (it connects later, in ``connect``).
        udp_ports: the UDP ports the physics of instance N binds (checked before a start).
    """

    name: str
    summary: str
    physics: Callable[[LinkPlace], PhysicsLink]
    firmware: Callable[[LinkPlace], FirmwareLink]
    udp_ports: Callable[[int], tuple[int, ...]]


def _udp_physics(place: LinkPlace) -> PhysicsLink:
    return UdpPhysicsLink(place.address or link_address(place.instance),
                          silence_timeout_s=place.silence_timeout_s)


def _udp_firmware(place: LinkPlace) -> FirmwareLink:
    return UdpFirmwareLink(place.address or link_address(place.instance), name=place.name,
                           silence_timeout_s=place.silence_timeout_s)


def _no_address(place: LinkPlace) -> None:
    if place.address is not None:
        raise ValueError(f"the shm link has no address (it is {segment_path(place.instance)}); "
                         "an address is for --link udp")


def _shm_physics(place: LinkPlace) -> PhysicsLink:
    _no_address(place)
    return ShmPhysicsLink(segment_path(place.instance), silence_timeout_s=place.silence_timeout_s)


def _shm_firmware(place: LinkPlace) -> FirmwareLink:
    _no_address(place)
    return ShmFirmwareLink(segment_path(place.instance), name=place.name,
                           silence_timeout_s=place.silence_timeout_s)


LINK_KINDS: dict[str, LinkKind] = {
    kind.name: kind for kind in (
        LinkKind("udp", "UDP (default; the two processes on any hosts)", _udp_physics,
                 _udp_firmware, lambda instance: (link_address(instance)[1],)),
        LinkKind("shm", "shared memory /dev/shm/hornet-link-N (both processes on this "
                 "machine)", _shm_physics, _shm_firmware, lambda instance: ()),
    )
}
DEFAULT_LINK = "udp"


def link_kind(name: str) -> LinkKind:
    """The kind called ``name`` (ValueError naming the choices otherwise)."""
    try:
        return LINK_KINDS[name]
    except KeyError:
        raise ValueError(f"link {name!r}: choose one of {', '.join(LINK_KINDS)}") from None


def link_help() -> str:
    """The ``--link`` help text: every kind and what it is."""
    return "physics <-> firmware link: " + "; ".join(
        f"{kind.name}: {kind.summary}" for kind in LINK_KINDS.values())
