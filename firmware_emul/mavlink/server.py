"""The MAVLink server: polls the links, parses each peer's bytes, dispatches every message to
the capability module that owns it, and runs each module's periodic work, all on the
firmware's simulated clock (``update(now_us)`` once per firmware tick).

Capability modules (one per part of the protocol, as MAVSDK's plugins): heartbeat (identity),
streams (telemetry rates), commands, params, missions, ftp, logs (onboard log download),
signing. The server composes them: each gets, in its constructor, only the pieces it uses
(context.py: the clock, the outbox, the telemetry snapshot, the counters; the vehicle, the
parameter store; the one or two siblings a command needs), and exposes ``handlers()``
(message type -> handler), merged here into the one dispatch table. The server owns the links
and one parser per peer; the outbox owns one packer per link (its own sequence numbers).

An update with nothing to do returns at once: no peer sent anything (one poll of every socket
link together, links.LinkPoller), the vehicle has no STATUSTEXT, and the simulated time is
before the earliest due time of every service's periodic work (context.Alarm; only the
signing clock follows every tick). Each update that does something is exactly the update of a
server without this shortcut, so the bytes sent, their order and their time stamps do not
depend on it.

Robustness: bad bytes (garbage, bad CRC, bad signature) are dropped and counted; a message for
another system or component is dropped and counted; a handler that still raises is counted
under ``handler_error`` (the tests assert that it never happens) and never escapes update().
Every counter is in ``stats`` (reason -> count).
"""

from __future__ import annotations

import os
from collections import Counter
from collections.abc import Callable, Sequence

from firmware_emul.logger.onboard import OnboardLogger
from firmware_emul.mavlink.commands import CommandService
from firmware_emul.mavlink.context import Alarm, Clock, Handler, Outbox, Source, TelemetryCache
from firmware_emul.mavlink.dialect import OUR_COMPONENT, MAVLink, MAVLinkMessage
from firmware_emul.mavlink.ftp import FtpService
from firmware_emul.mavlink.heartbeat import HeartbeatService
from firmware_emul.mavlink.links import Link, LinkPoller, Peer
from firmware_emul.mavlink.logs import LogTransferService
from firmware_emul.mavlink.missions import MissionService
from firmware_emul.mavlink.params import ParamService
from firmware_emul.mavlink.signing import SigningService, load_signing_file
from firmware_emul.mavlink.streams import StreamService
from firmware_emul.mavlink.tlog import TlogWriter
from firmware_emul.vehicle.param_storage import ParamStorage
from firmware_emul.vehicle.params import ParamStore
from firmware_emul.vehicle_api import VehicleApi

StatustextObserver = Callable[[int, str], None]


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
        self.links: tuple[Link, ...] = tuple(links)
        self.sysid = sysid
        self.tlog = tlog
        self.stats: Counter[str] = Counter()
        self.received_count = 0
        self.last_handler_error = ""
        self.clock = Clock()
        self.alarm = Alarm()
        self.outbox = Outbox(self.links, sysid, self.clock, self.stats, tlog)
        self.telemetry = TelemetryCache(vehicle)
        self._poller = LinkPoller(self.links)
        self._parsers: dict[tuple[int, Peer], MAVLink] = {}
        self._statustext_observers: list[StatustextObserver] = []

        outbox, telemetry, clock, stats = self.outbox, self.telemetry, self.clock, self.stats
        self.signing = SigningService(sysid, outbox.packers, self.parsers, clock, stats,
                                      signing_key_file)
        self.heartbeat = HeartbeatService(outbox, telemetry, vehicle.gcs_heartbeat, sysid,
                                          clock, stats)
        self.streams = StreamService(outbox, telemetry, params, len(self.links), clock,
                                     self.alarm, stats)
        self.param_protocol = ParamService(outbox, params, param_storage, stats)
        self.missions = MissionService(outbox, telemetry, vehicle, clock, stats)
        self.commands = CommandService(outbox, telemetry, vehicle, params, param_storage,
                                       self.heartbeat, self.streams, self.missions,
                                       self.param_protocol, sysid, clock, stats)
        self.ftp = FtpService(outbox, stats)
        self.logs = LogTransferService(outbox, telemetry, logs, stats)
        self._handlers: dict[str, Handler] = {}
        for service in (self.signing, self.heartbeat, self.streams, self.commands,
                        self.param_protocol, self.missions, self.ftp, self.logs):
            self._handlers.update(service.handlers())
        if signing_key is not None:
            self.signing.set_key(signing_key)
        elif signing_key_file is not None and os.path.exists(signing_key_file):
            self.signing.restore(load_signing_file(signing_key_file))

    @property
    def now_us(self) -> int:
        """The simulated time of the latest update [us]."""
        return self.clock.now_us

    @property
    def sent_count(self) -> int:
        """Frames sent so far (one per link a message went out on)."""
        return self.outbox.sent_count

    # --- the loop -----------------------------------------------------------------------
    def update(self, now_us: int) -> None:
        """One firmware tick at simulated time ``now_us`` [us]: read every link, handle what
        arrived, send what is due. Never raises for anything a peer sends."""
        now = int(now_us)
        self.clock.now_us = now
        self.telemetry.invalidate()
        self.signing.tick(now)  # the outgoing signing timestamps follow the clock every tick
        inputs = self._poller.poll(now)
        texts = self.vehicle.statustexts()
        if not inputs and not texts and now < self.alarm.due_us:
            return
        for link_input in inputs:
            for peer in link_input.closed:
                self._parsers.pop((link_input.link, peer), None)
                self.stats["peer_closed"] += 1
            for peer, data in link_input.received:
                self.receive_bytes(link_input.link, peer, data)
        self.heartbeat.tick(now)
        self.streams.tick(now)
        self.param_protocol.tick(now)
        self.missions.tick(now)
        self.logs.tick(now)
        for severity, text in texts + self.vehicle.statustexts():
            self.outbox.statustext(severity, text)
            for observer in self._statustext_observers:
                observer(severity, text)
        self.alarm.due_us = min(self.heartbeat.next_due_us(), self.streams.next_due_us(),
                                self.param_protocol.next_due_us(), self.missions.next_due_us(),
                                self.logs.next_due_us())

    def close(self) -> None:
        """Store the signing clock; close every link and the log."""
        self.signing.save()
        self._poller.close()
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
                self.tlog.write(self.clock.now_us, bytes(message.get_msgbuf()))
            source = Source(link_index, peer, message.get_srcSystem(),
                            message.get_srcComponent())
            self.dispatch(message, source)
        # a handler may have scheduled work (a parameter list, a mission item request)
        self.alarm.wake_at(self.clock.now_us)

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

    def parsers(self) -> list[MAVLink]:
        """The parser of every peer (signing configures them)."""
        return list(self._parsers.values())

    def observe_statustexts(self, observer: StatustextObserver) -> None:
        """Call ``observer(severity, text)`` for every message of the vehicle's own (failsafes,
        crash, battery), as it is sent (the firmware process prints the serious ones)."""
        self._statustext_observers.append(observer)
