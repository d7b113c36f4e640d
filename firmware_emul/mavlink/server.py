"""The MAVLink server: polls the links, parses each peer's bytes, dispatches every message to
the capability module that owns it, and runs each module's periodic work, all on the
firmware's simulated clock (``update(now_us)`` once per firmware tick).

Capability modules (one per part of the protocol, as MAVSDK's plugins): heartbeat (identity),
streams (telemetry rates), commands, params, missions, ftp, logs (onboard log download),
signing. Each module exposes
``handlers()`` (message type -> handler); the server owns the dispatch table, the links, one
packer per link (its own sequence numbers) and one parser per peer.

Robustness: bad bytes (garbage, bad CRC, bad signature) are dropped and counted; a message for
another system or component is dropped and counted; a handler that still raises is counted
under ``handler_error`` (the tests assert that it never happens) and never escapes update().
Every counter is in ``stats`` (reason -> count).
"""

from __future__ import annotations

import math
import os
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from firmware_emul.logger.onboard import OnboardLogger
from firmware_emul.mavlink.commands import CommandService
from firmware_emul.mavlink.dialect import OUR_COMPONENT, MAVLink, MAVLinkMessage, new_mavlink
from firmware_emul.mavlink.ftp import FtpService
from firmware_emul.mavlink.heartbeat import HeartbeatService
from firmware_emul.mavlink.links import Link, Peer
from firmware_emul.mavlink.logs import LogTransferService
from firmware_emul.mavlink.missions import MissionService
from firmware_emul.mavlink.params import ParamService
from firmware_emul.mavlink.signing import SigningService, load_signing_file
from firmware_emul.mavlink.streams import StreamService
from firmware_emul.mavlink.tlog import TlogWriter
from firmware_emul.vehicle.param_storage import ParamStorage
from firmware_emul.vehicle.params import ParamStore
from firmware_emul.vehicle_api import Telemetry, VehicleApi

STATUSTEXT_CHUNK = 50
"""Characters per STATUSTEXT; longer texts are sent in chunks (MAVLink 2 id / chunk_seq)."""

MAV_SEVERITY_CRITICAL = 2
MAV_SEVERITY_WARNING = 4
MAV_SEVERITY_INFO = 6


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
StatustextObserver = Callable[[int, str], None]


def finite(*values: float) -> bool:
    """True when every value is a finite number."""
    for value in values:
        if not math.isfinite(value):
            return False
    return True


class MavlinkServer:
    """MAVLink for one vehicle over any number of links.

    Args:
        vehicle: the flight controller (the only way this layer reaches the vehicle)
        params: the parameter store (PARAM protocol; SRn_* stream rates)
        links: the transports; link n < 3 uses the SRn_* stream-rate parameters
        sysid: our MAVLink system id (1..255)
        tlog: optional telemetry log; every frame sent and received is written to it
        signing_key: optional 32-byte MAVLink 2 signing key active from the start
        signing_key_file: the key file (optional): its key and timestamp are restored at start
            when it exists and no ``signing_key`` is given; the key and the signing clock are
            stored in it (signing.py)
        logs: the vehicle's onboard logger, for log download (None: no onboard log)
        param_storage: the instance's persistent parameters: a PARAM_SET is stored there and
            MAV_CMD_PREFLIGHT_STORAGE resets it (None: nothing is kept, the reset is refused)
    """

    def __init__(self, vehicle: VehicleApi, params: ParamStore, links: Sequence[Link],
                 sysid: int, tlog: TlogWriter | None = None, signing_key: bytes | None = None,
                 signing_key_file: str | None = None,
                 logs: OnboardLogger | None = None,
                 param_storage: ParamStorage | None = None) -> None:
        if isinstance(sysid, bool) or not isinstance(sysid, int) or not 1 <= sysid <= 255:
            raise ValueError(f"sysid must be an integer in 1..255, got {sysid!r}")
        self.vehicle = vehicle
        self.params = params
        self.param_storage = param_storage
        self.links: tuple[Link, ...] = tuple(links)
        self.sysid = sysid
        self.tlog = tlog
        self.now_us = 0
        self.stats: Counter[str] = Counter()
        self.sent_count = 0
        self.received_count = 0
        self.last_handler_error = ""
        self._packers: list[MAVLink] = [new_mavlink(sysid) for _ in self.links]
        self._parsers: dict[tuple[int, Peer], MAVLink] = {}
        self._telemetry: Telemetry | None = None
        self._telemetry_observers: list[TelemetryObserver] = []
        self._statustext_observers: list[StatustextObserver] = []
        self._statustext_id = 0
        self._last_statustext: tuple | None = None

        self.signing = SigningService(self, signing_key_file)
        self.heartbeat = HeartbeatService(self)
        self.streams = StreamService(self)
        self.commands = CommandService(self)
        self.param_protocol = ParamService(self)
        self.missions = MissionService(self)
        self.ftp = FtpService(self)
        self.logs = LogTransferService(self, logs)
        self._handlers: dict[str, Handler] = {}
        for service in (self.signing, self.heartbeat, self.streams, self.commands,
                        self.param_protocol, self.missions, self.ftp, self.logs):
            self._handlers.update(service.handlers())
        if signing_key is not None:
            self.signing.set_key(signing_key)
        elif signing_key_file is not None and os.path.exists(signing_key_file):
            self.signing.restore(load_signing_file(signing_key_file))

    # --- the loop -----------------------------------------------------------------------
    def update(self, now_us: int) -> None:
        """One firmware tick at simulated time ``now_us`` [us]: read every link, handle what
        arrived, send what is due. Never raises for anything a peer sends."""
        self.now_us = int(now_us)
        self._telemetry = None
        self.signing.tick(self.now_us)
        for index, link in enumerate(self.links):
            for peer in link.closed_peers():
                self._parsers.pop((index, peer), None)
                self.stats["peer_closed"] += 1
            for peer, data in link.receive(self.now_us):
                self.receive_bytes(index, peer, data)
        self.heartbeat.tick(self.now_us)
        self.streams.tick(self.now_us)
        self.param_protocol.tick(self.now_us)
        self.missions.tick(self.now_us)
        self.logs.tick(self.now_us)
        for severity, text in self.vehicle.statustexts():
            self.statustext(severity, text)
            for observer in self._statustext_observers:
                observer(severity, text)

    def close(self) -> None:
        """Store the signing clock; close every link and the log."""
        self.signing.save()
        for link in self.links:
            link.close()
        if self.tlog is not None:
            self.tlog.close()

    # --- receiving ----------------------------------------------------------------------
    def receive_bytes(self, link_index: int, peer: Peer, data: bytes) -> None:
        """Handle bytes a peer sent on link ``link_index``, as if the link had read them (used
        by update(); also for in-process transports and tests)."""
        key = (link_index, peer)
        parser = self._parsers.get(key)
        if parser is None:
            parser = self.signing.new_parser()
            self._parsers[key] = parser
        try:
            messages = parser.parse_buffer(data) or []
        except Exception:  # noqa: BLE001 - pymavlink's parser must never stop the loop
            self.stats["parse_error"] += 1
            parser.buf = bytearray()
            parser.buf_index = 0
            return
        if messages:
            self.signing.accepted()
        for message in messages:
            if message.get_type() == "BAD_DATA":
                reason = str(getattr(message, "reason", ""))
                if reason == "Invalid signature":
                    if self.signing.unsigned(bytes(message.get_msgbuf())):
                        self.stats["signing_unsigned"] += 1
                else:
                    self.stats["parse_error"] += 1
                continue
            self.received_count += 1
            if self.tlog is not None:
                self.tlog.write(self.now_us, bytes(message.get_msgbuf()))
            source = Source(link_index, peer, message.get_srcSystem(),
                            message.get_srcComponent())
            self.dispatch(message, source)

    def dispatch(self, message: MAVLinkMessage, source: Source) -> None:
        """Hand one parsed message to its handler after the target checks."""
        message_type = message.get_type()
        if message_type.startswith("UNKNOWN_"):
            self.stats["unknown_message"] += 1
            return
        handler = self._handlers.get(message_type)
        if handler is None:
            self.stats["ignored_" + message_type] += 1
            return
        target_system = getattr(message, "target_system", 0)
        if target_system not in (0, self.sysid):
            self.stats["wrong_target"] += 1
            return
        target_component = getattr(message, "target_component", 0)
        if target_component not in (0, OUR_COMPONENT):
            self.stats["wrong_target_component"] += 1
            return
        try:
            handler(message, source)
        except Exception as exc:  # noqa: BLE001 - a handler bug must not stop the vehicle
            self.stats["handler_error"] += 1
            self.last_handler_error = f"{message_type}: {type(exc).__name__}: {exc}"

    # --- sending ------------------------------------------------------------------------
    def send(self, message: MAVLinkMessage, to: Source | None = None) -> None:
        """Send ``message`` to one peer (``to``) or to every peer of every link (None)."""
        logged = False
        for index, link in enumerate(self.links):
            if to is not None and index != to.link:
                continue
            packer = self._packers[index]
            frame = bytes(message.pack(packer))
            packer.seq = (packer.seq + 1) & 0xFF
            if to is None:
                link.broadcast(frame, self.now_us)
            else:
                link.send_to(to.peer, frame)
            self.sent_count += 1
            if self.tlog is not None and not logged:
                self.tlog.write(self.now_us, frame)
                logged = True

    def send_on_link(self, link_index: int, message: MAVLinkMessage) -> None:
        """Send ``message`` to every peer of one link (stream messages)."""
        packer = self._packers[link_index]
        frame = bytes(message.pack(packer))
        packer.seq = (packer.seq + 1) & 0xFF
        self.links[link_index].broadcast(frame, self.now_us)
        self.sent_count += 1
        if self.tlog is not None:
            self.tlog.write(self.now_us, frame)

    def statustext(self, severity: int, text: str, to: Source | None = None) -> None:
        """STATUSTEXT (MAV_SEVERITY ``severity``); texts over 50 characters go in chunks.

        The same text to the same peers twice in one tick is sent once: a refused command's
        reason comes both from the vehicle's own messages and from the command handler."""
        key = (self.now_us, text, to)
        if key == self._last_statustext:
            self.stats["statustext_duplicate"] += 1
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

    @property
    def mav(self) -> MAVLink:
        """A MAVLink object for building messages (``mav.x_encode(...)``)."""
        return self._packers[0] if self._packers else new_mavlink(self.sysid)

    def packers(self) -> list[MAVLink]:
        """The packer of every link, in link order (signing configures them)."""
        return self._packers

    def parsers(self) -> list[MAVLink]:
        """The parser of every peer (signing configures them)."""
        return list(self._parsers.values())

    # --- telemetry ----------------------------------------------------------------------
    def telemetry(self) -> Telemetry:
        """The vehicle's telemetry, built at most once per update()."""
        if self._telemetry is None:
            self._telemetry = self.vehicle.telemetry()
            for observer in self._telemetry_observers:
                observer(self._telemetry)
        return self._telemetry

    def observe_statustexts(self, observer: StatustextObserver) -> None:
        """Call ``observer(severity, text)`` for every message of the vehicle's own (failsafes,
        crash, battery), as it is sent (the firmware process prints the serious ones)."""
        self._statustext_observers.append(observer)

    def observe_telemetry(self, observer: TelemetryObserver) -> None:
        """Call ``observer(telemetry)`` every time a snapshot is built (mode/arm changes,
        mission progress)."""
        self._telemetry_observers.append(observer)
