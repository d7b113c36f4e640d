"""The two ends of the physics <-> firmware link, over any transport.

``PhysicsLink`` and ``FirmwareLink`` are what the physics process and the firmware process use,
whatever carries the bytes: each drives its protocol session (``sitl/link/session.py``, which
does no I/O) with the messages its transport receives and the monotonic time, and sends what
the session has to say. A transport only moves bytes:

- UDP between two processes on any hosts (``sitl/link/udp.py``), lossy: the session re-sends;
- shared memory between two processes on one machine (``sitl/link/shm.py``), lossless;
- in-process, the firmware called at once (``sitl/link/inprocess.py``), lossless.

Which transports a command line can name, and how each is opened: ``sitl/link/kinds.py``.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from typing import Protocol

from mypy_extensions import mypyc_attr

from sitl.link import codec
from sitl.link.codec import Hello, LinkError, PeerBye
from sitl.link.resend import ResendTimer
from sitl.link.session import (
    DEFAULT_RETRY_INTERVAL_S,
    DEFAULT_SILENCE_TIMEOUT_S,
    FirmwareSession,
    LinkStats,
    PhysicsSession,
    Session,
)
from sitl.samples import ActuatorFrame, SensorFrame

#: A transport's own drops (a full send buffer, an overwritten mailbox): kind, reason, source.
DropReport = Callable[[str, str, object], None]


def unreported_drop(kind: str, reason: str, source: object) -> None:
    """The drop report of a transport until a link end takes it over."""


class Transport(Protocol):
    """Moves whole messages (one codec datagram each) between this end and its peer(s).

    Attributes:
        lossless: no message is ever lost (shared memory, in-process): nothing is re-sent.
        where: this end as messages name it (``127.0.0.1:9002``, ``shm /dev/shm/...``).
        peer: where a firmware end sends (the physics); None on the physics end.
        drop: called for a message the transport itself lost (set by the link end).
    """

    drop: DropReport

    @property
    def lossless(self) -> bool: ...

    @property
    def where(self) -> str: ...

    @property
    def peer(self) -> object: ...

    def describe(self, source: object) -> str:
        """A source as messages name it."""
        ...

    def open(self, deadline: float | None) -> bool:
        """Be ready to send (a firmware end waiting for its physics); False at the monotonic
        deadline [s] (None: wait as long as it takes)."""
        ...

    def send(self, data: bytes, destination: object) -> bool:
        """Send one message; False when it could not be (counted as dropped by the caller)."""
        ...

    def receive(self, deadline: float | None) -> tuple[bytes, object] | None:
        """The next message and its source, or None at the monotonic deadline [s] (None:
        wait as long as it takes). The wait is spin-then-sleep (sitl/link/waiting.py)."""
        ...

    def close(self) -> None:
        """Release what the transport holds (idempotent)."""
        ...


@mypyc_attr(allow_interpreted_subclasses=True)  # compiled; UdpPhysicsLink & co. build on it
class _End:
    """What both ends share: the transport, the session, sending its outbox, the BYE."""

    def __init__(self, transport: Transport, session: Session) -> None:
        self.transport = transport
        self._session = session
        transport.drop = session.drop
        self._closed = False

    @property
    def stats(self) -> LinkStats:
        """The counters of this end (docs/link-protocol.md, section 7)."""
        return self._session.stats

    @property
    def silence_timeout_s(self) -> float | None:
        """The link timeout [s, wall]; None waits for ever."""
        return self._session.silence_timeout_s

    def _send(self, data: bytes, destination: object) -> None:
        if self.transport.send(data, destination):
            self._session.stats.sent += 1
        else:
            self._session.drop("send-buffer-full", f"{len(data)} bytes not sent", destination)

    def _flush(self) -> None:
        """Send what the session has to say, in order."""
        outbox = self._session.outbox
        while outbox:
            data, destination = outbox.pop(0)
            self._send(data, destination)

    def _close(self, bye: bytes | None, destination: object) -> None:
        """Send the BYE (if there is one to send) and release the transport, once."""
        if self._closed:
            return
        self._closed = True
        try:
            if bye is not None:
                self._send(bye, destination)
        except OSError:
            pass  # the peer's side is gone: nothing to tell
        finally:
            self.transport.close()


@mypyc_attr(allow_interpreted_subclasses=True)
class PhysicsLink(_End):
    """The physics end: waits for a firmware, then is the Lockstep controller (``handle``, or
    ``send_frame`` + ``receive_answer`` for the pipelined lockstep).

    Args:
        transport: what carries the bytes (a physics-side transport).
        retry_interval_s: wall time without an answer after which the HELLO is re-sent, and
            the first re-send timeout of a frame until round trips are measured [s] (lossy
            transports only; sitl/link/resend.py).
        silence_timeout_s: the link timeout: wall time without the answer to a frame (or the
            HELLO_ACK) after which the firmware is reported silent [s]; None waits for ever.
        log: logger of drops and reports (default ``sitl.link``).
    """

    def __init__(self, transport: Transport, *,
                 retry_interval_s: float = DEFAULT_RETRY_INTERVAL_S,
                 silence_timeout_s: float | None = DEFAULT_SILENCE_TIMEOUT_S,
                 log: logging.Logger | None = None) -> None:
        session = PhysicsSession(transport.where, transport.describe, transport.lossless,
                                 retry_interval_s, silence_timeout_s, log)
        super().__init__(transport, session)
        self.session = session

    @property
    def peer_name(self) -> str:
        """The connected firmware's name (``firmware`` before one connected)."""
        return self.session.peer_name

    @property
    def hello(self) -> Hello | None:
        return self.session.hello

    @property
    def resend_timer(self) -> ResendTimer:
        return self.session.resend_timer

    def describe_peer(self) -> str:
        """The firmware as reports name it: ``firmware 'NAME' at WHERE``."""
        return self.session.describe_peer()

    def connect(self, hello: Hello, timeout_s: float | None = None) -> str:
        """Wait for a firmware's CONNECT, send it the run parameters, wait for its HELLO_ACK;
        return its name. CONNECTs of another protocol version are answered with a BYE and
        waited past.

        Raises PeerSilent when no firmware connects within timeout_s (None: wait as long as
        it takes) or the connected one does not acknowledge within the silence timeout;
        HandshakeRefused when it refuses the run; PeerBye when it says bye."""
        session = self.session
        receive = self.transport.receive
        clock = time.monotonic
        session.start(hello, clock(), timeout_s)
        while True:
            got = receive(session.deadline)
            now = clock()
            try:
                if got is None:
                    session.handshake_timed_out(now)
                elif session.handshake(got[0], got[1], now):
                    return session.peer_name
            finally:
                self._flush()

    def send_frame(self, frame: SensorFrame) -> None:
        """Send a sensor frame without waiting for its answer (the first half of ``handle``,
        for the pipelined lockstep); at most one frame waits for its answer at a time."""
        session = self.session
        self._send(session.send_frame(frame, time.monotonic()), session.peer)

    def receive_answer(self) -> ActuatorFrame:
        """The firmware's answer to the frame sent last (the second half of ``handle``).

        Over a lossy transport the frame is re-sent after the learnt re-send timeout, then
        after doubled waits (sitl/link/resend.py); a silence of a second is logged once.
        Raises PeerSilent("firmware 'NAME' at WHERE silent for 300.0 s at frame N") after
        the link timeout since the send (never when it is None), PeerBye if the firmware
        says bye."""
        session = self.session
        if not session.in_flight:
            raise LinkError("physics link: receive_answer() without a frame sent")
        receive = self.transport.receive
        clock = time.monotonic
        while True:
            got = receive(session.deadline)
            if got is None:
                session.answer_timed_out(clock())
            else:
                answer = session.answer(got[0], got[1], clock())
                if answer is not None:
                    if session.outbox:
                        self._flush()
                    return answer
            if session.outbox:
                self._flush()

    def handle(self, frame: SensorFrame) -> ActuatorFrame:
        """Send the frame and return the firmware's answer to it (Lockstep's controller):
        ``send_frame`` then ``receive_answer``."""
        self.send_frame(frame)
        return self.receive_answer()

    def close(self, reason: str = "physics stopped") -> None:
        """Say BYE to the firmware (if one connected) and release the transport."""
        self._close(self.session.bye(reason), self.session.peer)

    def __enter__(self) -> PhysicsLink:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


@mypyc_attr(allow_interpreted_subclasses=True)
class FirmwareLink(_End):
    """The firmware end: connects to a physics and answers its sensor frames.

    Args:
        transport: what carries the bytes (a firmware-side transport; its ``peer`` is the
            physics).
        name: how the physics names this firmware in reports.
        retry_interval_s: interval of CONNECT re-sends while the physics does not answer [s]
            (lossy transports only).
        silence_timeout_s: default wait of recv_sensors and serve [s] (None: for ever).
        log: logger of drops (default ``sitl.link``).
    """

    def __init__(self, transport: Transport, *, name: str = "firmware-emul",
                 retry_interval_s: float = DEFAULT_RETRY_INTERVAL_S,
                 silence_timeout_s: float | None = DEFAULT_SILENCE_TIMEOUT_S,
                 log: logging.Logger | None = None) -> None:
        session = FirmwareSession(transport.peer, name, transport.describe,
                                  transport.lossless, retry_interval_s, silence_timeout_s, log)
        super().__init__(transport, session)
        self.session = session
        self.name = name

    @property
    def hello(self) -> Hello | None:
        """The run parameters the physics sent (None before the handshake)."""
        return self.session.hello

    @property
    def physics(self) -> str:
        """The physics as messages name it: ``HOST:PORT`` or ``shm PATH``."""
        return self.session.where_physics

    def connect(self, timeout_s: float | None = None,
                accept: codec.AcceptRun = codec.hello_problem) -> Hello:
        """Send CONNECT (again every retry interval on a lossy transport) until the physics
        sends HELLO; answer with HELLO_ACK, accepted if ``accept(hello)`` returns None.
        Return the HELLO.

        Raises PeerSilent if the physics does not answer within timeout_s (None: wait as
        long as it takes); HandshakeRefused if this firmware refuses the run or the physics
        speaks another protocol version; PeerBye if the physics says bye (it refused us)."""
        session = self.session
        transport = self.transport
        clock = time.monotonic
        start = clock()
        session.start(start, timeout_s, accept)  # the CONNECT, sent once the transport is open
        if not transport.open(None if timeout_s is None else start + timeout_s):
            session.outbox.clear()
            raise session.silent()
        self._flush()
        while True:
            got = transport.receive(session.deadline)
            now = clock()
            try:
                if got is None:
                    session.handshake_timed_out(now)
                else:
                    hello = session.handshake(got[0], got[1], now)
                    if hello is not None:
                        return hello
            finally:
                self._flush()

    def recv_sensors(self, timeout_s: float | None = None) -> SensorFrame | None:
        """The next new sensor frame, or None if the physics stays silent for timeout_s
        [s, wall] (default: the silence timeout; None with no timeout waits for ever).

        A frame already answered is answered again from the cache (never handled twice);
        a re-sent HELLO is acknowledged again. Raises PeerBye when the physics says bye."""
        session = self.session
        if session.hello is None:
            raise LinkError("firmware link: recv_sensors() before connect()")
        wait = session.silence_timeout_s if timeout_s is None else timeout_s
        deadline = None if wait is None else time.monotonic() + wait
        receive = self.transport.receive
        while True:
            got = receive(deadline)
            if got is None:
                return None
            frame = session.sensors(got[0], got[1])
            if session.outbox:
                self._flush()
            if frame is not None:
                return frame

    def send_actuators(self, answer: ActuatorFrame) -> None:
        """Send the answer to the frame recv_sensors returned last (ValueError otherwise)."""
        self._send(self.session.answer(answer), self.session.physics)

    def serve(self, firmware: Callable[[SensorFrame], ActuatorFrame],
              timeout_s: float | None = None) -> str:
        """Answer sensor frames with ``firmware(frame)`` until the physics stops; return why
        (its BYE reason, or that it stayed silent for timeout_s, default the silence
        timeout). For firmwares without a loop of their own (tests, benches); the firmware
        process runs its own (firmware_emul/process.py)."""
        wait = self.session.silence_timeout_s if timeout_s is None else timeout_s
        while True:
            try:
                frame = self.recv_sensors(wait)
            except PeerBye as bye:
                return str(bye)
            if frame is None:
                return (f"physics at {self.physics} silent for {wait} s after frame "
                        f"{self.session.answered}")
            self.send_actuators(firmware(frame))

    def close(self, reason: str = "firmware stopped") -> None:
        """Say BYE to the physics (if connected) and release the transport."""
        self._close(self.session.bye(reason), self.session.physics)

    def __enter__(self) -> FirmwareLink:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
