"""What the MAVLink services share, one small type per need (issue 13): a service's constructor
names the pieces it uses, so its dependencies read off its signature and no service reaches
into a sibling through the server.

- ``Clock``: the simulated time of the server's current update [us].
- ``Source`` and ``Handler``: where a message came from, and what handles one.
- ``Outbox``: builds and sends messages (one packer per link, the telemetry log, STATUSTEXT).
- ``TelemetryCache``: the vehicle's telemetry snapshot of this update, and who watches it.
- ``Alarm``: the earliest simulated time at which some service has work; until then the
  server's update returns at once (unless a peer sent something).
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from firmware_emul.mavlink.dialect import MAVLink, MAVLinkMessage, new_mavlink
from firmware_emul.mavlink.links import Link, Peer
from firmware_emul.mavlink.tlog import TlogWriter
from firmware_emul.vehicle_api import Telemetry, VehicleApi

STATUSTEXT_CHUNK = 50
"""Characters per STATUSTEXT; longer texts are sent in chunks (MAVLink 2 id / chunk_seq)."""

NEVER_US = 2**62
"""A due time that never comes [us] (a service with nothing scheduled)."""


class Clock:
    """The simulated time of the server's current update.

    Attributes:
        now_us: simulated time [us]; the server sets it at the start of every update
    """

    def __init__(self) -> None:
        self.now_us = 0


@dataclass(frozen=True, slots=True)
class Source:
    """Where a message came from: the link index, the peer on that link, and the sender's
    MAVLink system and component ids (replies are addressed to these)."""

    link: int
    peer: Peer
    sysid: int
    compid: int


Handler = Callable[[MAVLinkMessage, Source], None]
TelemetryObserver = Callable[[Telemetry], None]


class Alarm:
    """The earliest simulated time [us] at which a service has periodic work (a stream or
    HEARTBEAT due, a parameter list or log download being sent, a mission item to re-request,
    the signing clock to store). The server sets it after every update it served from the
    services' own due times; a service that schedules work between updates moves it earlier
    with ``wake_at``."""

    def __init__(self) -> None:
        self.due_us = 0

    def wake_at(self, t_us: int) -> None:
        """Make sure the server serves the update at simulated time ``t_us`` [us]."""
        if t_us < self.due_us:
            self.due_us = t_us


class Outbox:
    """Packs and sends messages on the links: one packer per link (its own sequence numbers),
    every frame sent written once to the telemetry log, stamped with the clock's time.

    Args:
        links: the transports, in the server's order (a Source's ``link`` indexes them)
        sysid: our MAVLink system id
        clock: the update's simulated time (tlog stamps, UDP peer timeouts)
        stats: the server's counters (``statustext_duplicate``)
        tlog: the telemetry log, or None
    """

    def __init__(self, links: Sequence[Link], sysid: int, clock: Clock, stats: Counter[str],
                 tlog: TlogWriter | None) -> None:
        self._links: tuple[Link, ...] = tuple(links)
        self._clock = clock
        self._stats = stats
        self._tlog = tlog
        self.sysid = sysid
        self.packers: list[MAVLink] = [new_mavlink(sysid) for _ in self._links]
        # builds messages (``mav.x_encode(...)``); packing uses each link's own packer
        self.mav: MAVLink = self.packers[0] if self.packers else new_mavlink(sysid)
        self.sent_count = 0
        self._statustext_id = 0
        self._last_statustext: tuple[int, str, Source | None] | None = None

    def send(self, message: MAVLinkMessage, to: Source | None = None) -> None:
        """Send ``message`` to one peer (``to``) or to every peer of every link (None)."""
        now_us = self._clock.now_us
        logged = False
        for index, link in enumerate(self._links):
            if to is not None and index != to.link:
                continue
            packer = self.packers[index]
            frame = bytes(message.pack(packer))
            packer.seq = (packer.seq + 1) & 0xFF
            if to is None:
                link.broadcast(frame, now_us)
            else:
                link.send_to(to.peer, frame)
            self.sent_count += 1
            if self._tlog is not None and not logged:
                self._tlog.write(now_us, frame)
                logged = True

    def send_on_link(self, link_index: int, message: MAVLinkMessage) -> None:
        """Send ``message`` to every peer of one link (stream messages)."""
        now_us = self._clock.now_us
        packer = self.packers[link_index]
        frame = bytes(message.pack(packer))
        packer.seq = (packer.seq + 1) & 0xFF
        self._links[link_index].broadcast(frame, now_us)
        self.sent_count += 1
        if self._tlog is not None:
            self._tlog.write(now_us, frame)

    def statustext(self, severity: int, text: str, to: Source | None = None) -> None:
        """STATUSTEXT (MAV_SEVERITY ``severity``); texts over 50 characters go in chunks.

        The same text to the same peers twice in one update is sent once: a refused command's
        reason comes both from the vehicle's own messages and from the command handler."""
        key = (self._clock.now_us, text, to)
        if key == self._last_statustext:
            self._stats["statustext_duplicate"] += 1
            return
        self._last_statustext = key
        encoded = text.encode("utf-8", errors="replace")
        if len(encoded) <= STATUSTEXT_CHUNK:
            self.send(self.mav.statustext_encode(severity, encoded), to)
            return
        self._statustext_id = self._statustext_id % 0xFFFF + 1
        chunks = [encoded[i:i + STATUSTEXT_CHUNK]
                  for i in range(0, len(encoded), STATUSTEXT_CHUNK)]
        for number, chunk in enumerate(chunks[:256]):
            self.send(self.mav.statustext_encode(severity, chunk, self._statustext_id, number),
                      to)

    def queued_bytes(self, to: Source) -> int:
        """Bytes the link still holds for the peer ``to`` (a bulk sender keeps this low)."""
        return self._links[to.link].queued_bytes(to.peer)


class TelemetryCache:
    """The vehicle's telemetry, built at most once per update, and the observers that see
    every snapshot built (mode and arm changes, mission progress).

    Args:
        vehicle: the flight controller
    """

    def __init__(self, vehicle: VehicleApi) -> None:
        self._vehicle = vehicle
        self._snapshot: Telemetry | None = None
        self._observers: list[TelemetryObserver] = []

    def get(self) -> Telemetry:
        """This update's snapshot (built now if it is not yet)."""
        if self._snapshot is None:
            self._snapshot = self._vehicle.telemetry()
            for observer in self._observers:
                observer(self._snapshot)
        return self._snapshot

    def invalidate(self) -> None:
        """Forget the snapshot: the next ``get`` builds a new one (a new update, or the
        vehicle's state changed by a command)."""
        self._snapshot = None

    def observe(self, observer: TelemetryObserver) -> None:
        """Call ``observer(telemetry)`` every time a snapshot is built."""
        self._observers.append(observer)
