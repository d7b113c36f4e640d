"""The UDP transport of the physics <-> firmware link (loopback by default).

The physics binds the link port of its instance, 127.0.0.1:9002 + 10 N, and waits; a firmware
connects to it: CONNECT (firmware, re-sent every retry interval until answered) -> HELLO
(physics: the run parameters) -> HELLO_ACK (firmware: accepted, or refused with a reason).
Then the lockstep: the physics sends SENSORS frame n and waits for the ACTUATORS that answers
frame n; nothing else advances the physics, so a peer that is paused or slow pauses the
flight and changes nothing in it.

Faults (``docs/link-protocol.md`` has the rules in full):
- no answer within the re-send timeout (``ResendTimer``: a few smoothed round trips, at least
  1 ms, doubled for each re-send of the same frame up to 0.5 s): the physics re-sends the
  same SENSORS (flag RESEND; counted in ``resends``). The firmware answers a frame it has
  already answered with its cached answer, never by handling the frame again, so a loss
  changes no result. Sustained loss (``LossReport``) is logged once, with its rate.
- an answer to an older frame is a late duplicate: dropped and counted in ``late``.
- a malformed datagram (bad magic, size, CRC, type) is dropped, counted in ``dropped`` by
  reason and logged; a message of another protocol version is answered with a BYE, in the
  sender's version, that gives the reason.
- no answer for ``silence_timeout_s`` (the link timeout, default 300 s wall; None waits for
  ever): PeerSilent naming the peer (physics side); on the firmware side ``recv_sensors``
  returns None after the wait it is given.
Wall-clock time sets only these timeouts, never a result.
"""

from __future__ import annotations

import logging
import os
import select
import socket
import time
from collections.abc import Callable
from dataclasses import dataclass, field

from sitl.link import codec
from sitl.link.codec import (
    FLAG_RESEND,
    Bye,
    Connect,
    DecodeError,
    HandshakeRefused,
    Header,
    Hello,
    HelloAck,
    LinkError,
    Message,
    PeerBye,
    PeerSilent,
    VersionMismatch,
)
from sitl.link.resend import INITIAL_RESEND_S, LossReport, ResendTimer
from sitl.link.serving import serve_frames
from sitl.link.waiting import DEFAULT_SPIN_S, SpinPolicy
from sitl.samples import ActuatorFrame, SensorFrame

Address = tuple[str, int]

BASE_PORT = 9002  #: link port of instance 0
PORT_STRIDE = 10  #: instance N uses BASE_PORT + PORT_STRIDE * N
DEFAULT_RETRY_INTERVAL_S = INITIAL_RESEND_S  #: re-send interval of the handshake [s, wall]
#: The link timeout: silence of the peer [s, wall] after which it is given up (long enough
#: for a debugger breakpoint; None waits for ever). A peer that dies is found at once by the
#: launcher (its process ended) or by its BYE, not by this.
DEFAULT_SILENCE_TIMEOUT_S: float | None = 300.0
LOG_FIRST_PER_KIND = 5  #: drops logged at WARNING per reason; later ones at DEBUG
#: Silence of the peer [s, wall] after which a link end logs (once) that the flight waits.
PAUSE_REPORT_S = 1.0
_MAX_DATAGRAM = 65536


def link_address(instance: int = 0, host: str = "127.0.0.1") -> Address:
    """The physics link endpoint of instance N: (host, 9002 + 10 N)."""
    if not (isinstance(instance, int) and 0 <= instance <= 6000):
        raise ValueError(f"instance {instance!r} must be an integer in 0..6000")
    return (host, BASE_PORT + PORT_STRIDE * instance)


@dataclass
class LinkStats:
    """Counters of one link endpoint.

    Attributes:
        sent: datagrams sent (re-sends included).
        received: valid datagrams received.
        resends: datagrams sent again because the peer had not answered (physics) or had sent
            a frame again (firmware: the cached answer re-sent).
        late: valid datagrams that arrived after they were needed (duplicates, stale answers).
        dropped: invalid or unexpected datagrams per reason (magic, size, crc, type,
            version, malformed, foreign, unexpected).
    """

    sent: int = 0
    received: int = 0
    resends: int = 0
    late: int = 0
    dropped: dict[str, int] = field(default_factory=dict)

    @property
    def dropped_total(self) -> int:
        return sum(self.dropped.values())


def _check_interval(name: str, value: float) -> float:
    if not (isinstance(value, (int, float)) and value > 0.0 and value < float("inf")):
        raise ValueError(f"{name} must be a finite number of seconds > 0, got {value!r}")
    return float(value)


def check_timeout(name: str, value: float | None) -> float | None:
    """``value`` as a timeout [s]: a finite number > 0, or None (wait for ever)."""
    return None if value is None else _check_interval(name, value)


def describe_timeout(value: float | None) -> str:
    """A timeout as messages give it: ``300.0 s`` or ``ever`` (None)."""
    return "ever" if value is None else f"{value} s"


def _later(now: float, seconds: float | None) -> float | None:
    """The monotonic deadline ``seconds`` after ``now`` (None: none)."""
    return None if seconds is None else now + seconds


def _bound_socket(bind: Address, role: str) -> socket.socket:
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        sock.bind(bind)
    except OSError as error:
        sock.close()
        raise LinkError(f"{role}: cannot bind the link to {bind[0]}:{bind[1]}: {error}") from None
    return sock


class _Endpoint:
    """What both ends share: a UDP socket, the counters, receiving with a deadline, and the
    drop/log/answer-another-version rules."""

    def __init__(self, sock: socket.socket, role: str, retry_interval_s: float,
                 silence_timeout_s: float | None, spin_s: float,
                 log: logging.Logger | None) -> None:
        self.sock = sock
        self.role = role
        self.retry_interval_s = _check_interval("retry_interval_s", retry_interval_s)
        self.silence_timeout_s = check_timeout("silence_timeout_s", silence_timeout_s)
        self.log = log if log is not None else logging.getLogger("sitl.link")
        self.stats = LinkStats()
        self.spin = SpinPolicy(spin_s)
        sock.setblocking(False)  # waits poll, then select (_receive)

    @property
    def address(self) -> Address:
        """The local (host, port) the link is bound to."""
        host, port = self.sock.getsockname()[:2]
        return (host, port)

    def _send(self, data: bytes, addr: Address) -> None:
        try:
            self.sock.sendto(data, addr)
        except BlockingIOError:  # the socket's send buffer is full: as good as lost
            self._drop("send-buffer-full", f"{len(data)} bytes not sent", addr)
            return
        self.stats.sent += 1

    def _drop(self, kind: str, reason: str, addr: Address | None) -> None:
        dropped = self.stats.dropped
        count = dropped[kind] = dropped.get(kind, 0) + 1
        level = logging.WARNING if count <= LOG_FIRST_PER_KIND else logging.DEBUG
        self.log.log(level, "%s link: dropped a datagram from %s: %s (%d %s so far)",
                     self.role, _fmt(addr), reason, count, kind)

    def _receive(self, deadline: float | None) -> tuple[Address, Header, Message] | None:
        """The next valid datagram before the monotonic deadline (None: wait as long as it
        takes), or None at the deadline. Invalid ones are dropped, counted and logged.

        The socket is non-blocking: a wait polls it for the spin window (sitl/link/waiting.py),
        then sleeps in ``select`` until a datagram arrives or the deadline passes."""
        sock = self.sock
        recvfrom = sock.recvfrom
        clock = time.monotonic
        started: float | None = None
        spin_end = 0.0
        while True:
            try:
                data, addr = recvfrom(_MAX_DATAGRAM)
            except BlockingIOError:
                now = clock()
                if started is None:
                    started = now
                    spin_end = self.spin.spin_end(now)
                if deadline is not None and now >= deadline:
                    return None
                if now < spin_end:
                    os.sched_yield()
                else:
                    select.select((sock,), (), (), None if deadline is None else deadline - now)
                continue
            except ConnectionError:  # an ICMP error of an earlier send: nobody listens yet
                continue
            self.spin.waited(0.0 if started is None else clock() - started)
            addr = (addr[0], addr[1])
            try:
                header, message = codec.decode_with_header(data)
            except VersionMismatch as error:
                self._drop(error.kind, str(error), addr)
                reason = (f"{self.role} speaks link protocol version {codec.PROTOCOL_VERSION}, "
                          f"not {error.version}")
                sock.sendto(codec.encode_bye(Bye(reason), error.version), addr)
                self._refused_version(addr, error.version, reason)
                continue
            except DecodeError as error:
                self._drop(error.kind, str(error), addr)
                continue
            self.stats.received += 1
            return addr, header, message

    def _refused_version(self, addr: Address, version: int, reason: str) -> None:
        """Hook: a peer of another version was answered with a BYE."""

    def close_socket(self) -> None:
        self.sock.close()


def report_pause(log: logging.Logger, peer: str, frame: int, timeout_s: float | None) -> None:
    """Log that the firmware has not answered frame ``frame`` for PAUSE_REPORT_S."""
    log.warning("physics link: %s silent for %.1f s at frame %d; the flight is paused until "
                "it answers (link timeout %s)", peer, PAUSE_REPORT_S, frame,
                describe_timeout(timeout_s))


def report_resume(log: logging.Logger, peer: str, frame: int, sent_at: float) -> None:
    """Log that the firmware answered frame ``frame`` after a reported silence."""
    log.warning("physics link: %s answered frame %d after %.1f s; the flight goes on", peer,
                frame, time.monotonic() - sent_at)


def _fmt(addr: Address | None) -> str:
    return "?" if addr is None else f"{addr[0]}:{addr[1]}"


class UdpPhysicsLink(_Endpoint):
    """The physics end: binds the link port, waits for a firmware, then is the Lockstep
    controller (``handle``) that carries each sensor frame to it.

    Args:
        bind: local address; default 127.0.0.1:9002 (instance 0, see link_address). Port 0
            binds an ephemeral port (tests); read it back from ``address``.
        retry_interval_s: wall time without an answer after which the HELLO is re-sent, and
            the first re-send timeout of a frame until round trips are measured [s]
            (sitl/link/resend.py).
        silence_timeout_s: the link timeout: wall time without the answer to a frame (or the
            HELLO_ACK) after which the firmware is reported silent [s]; None waits for ever.
        spin_s: wall time a wait polls the socket before it sleeps [s] (0: sleep at once;
            see sitl/link/waiting.py).
        log: logger for dropped datagrams (default ``sitl.link``).
        sock: an already bound UDP socket to use instead of binding ``bind``.
    """

    def __init__(self, bind: Address | None = None, *,
                 retry_interval_s: float = DEFAULT_RETRY_INTERVAL_S,
                 silence_timeout_s: float | None = DEFAULT_SILENCE_TIMEOUT_S,
                 spin_s: float = DEFAULT_SPIN_S, log: logging.Logger | None = None,
                 sock: socket.socket | None = None) -> None:
        if sock is None:
            sock = _bound_socket(bind if bind is not None else link_address(0), "physics")
        super().__init__(sock, "physics", retry_interval_s, silence_timeout_s, spin_s, log)
        self.peer_addr: Address | None = None
        self.peer_name = "firmware"
        self.hello: Hello | None = None
        self.resend_timer = ResendTimer(self.retry_interval_s)
        self.loss = LossReport()
        self._pending: SensorFrame | None = None  # the frame sent and not yet answered
        self._pending_since = 0.0

    def describe_peer(self) -> str:
        """The firmware as reports name it: ``firmware 'NAME' at HOST:PORT``."""
        return f"firmware {self.peer_name!r} at {_fmt(self.peer_addr)}"

    def connect(self, hello: Hello, timeout_s: float | None = None) -> str:
        """Wait for a firmware's CONNECT, send it the run parameters, wait for its HELLO_ACK;
        return its name. CONNECTs of another protocol version are answered with a BYE and
        waited past.

        Raises PeerSilent when no firmware connects within timeout_s (None: wait as long as
        it takes) or the connected one does not acknowledge within the silence timeout;
        HandshakeRefused when it refuses the run; PeerBye when it says bye."""
        problem = codec.hello_problem(hello)
        if problem is not None:
            raise ValueError(f"HELLO cannot describe a run: {problem}")
        self.hello = hello
        data = codec.encode_hello(hello)
        resend = codec.encode_hello(hello, FLAG_RESEND)
        start = time.monotonic()
        deadline = None if timeout_s is None else start + timeout_s
        peer: Address | None = None
        ack_deadline: float | None = None
        while True:
            if peer is None:
                until = deadline
            else:
                until = time.monotonic() + self.retry_interval_s
                if ack_deadline is not None and ack_deadline < until:
                    until = ack_deadline
            got = self._receive(until)
            now = time.monotonic()
            if got is None:
                if peer is None:
                    raise PeerSilent(f"no firmware connected to {_fmt(self.address)} "
                                     f"within {timeout_s} s")
                if ack_deadline is not None and now >= ack_deadline:
                    raise PeerSilent(f"{self.describe_peer()} silent for "
                                     f"{self.silence_timeout_s} s during the handshake")
                self._send(resend, peer)
                self.stats.resends += 1
                continue
            addr, _, message = got
            if isinstance(message, Connect):
                if peer is None:
                    peer = self.peer_addr = addr
                    self.peer_name = message.name
                    ack_deadline = _later(now, self.silence_timeout_s)
                    self._send(data, addr)
                elif addr == peer:
                    self.stats.late += 1  # a CONNECT re-sent before our HELLO arrived
                else:
                    self._refuse_foreign(addr, message)
            elif addr != peer:
                self._refuse_foreign(addr, message)
            elif isinstance(message, HelloAck):
                if not message.accepted:
                    raise HandshakeRefused(f"{self.describe_peer()} refused the run: "
                                           f"{message.reason}")
                return self.peer_name
            elif isinstance(message, Bye):
                raise PeerBye(f"{self.describe_peer()} said bye: {message.reason}")
            else:
                self._drop("unexpected", f"{type(message).__name__} during the handshake", addr)

    def _refuse_foreign(self, addr: Address, message: Message) -> None:
        """A datagram from someone other than the connected firmware: dropped; a second
        firmware that tries to connect is told the link is taken."""
        self._drop("foreign", f"{type(message).__name__} from a peer that is not "
                   f"{self.describe_peer()}", addr)
        if isinstance(message, Connect):
            self.sock.sendto(codec.encode_bye(Bye(
                f"physics at {_fmt(self.address)} is already flying with "
                f"{self.describe_peer()}")), addr)

    def send_frame(self, frame: SensorFrame) -> None:
        """Send a sensor frame without waiting for its answer (the first half of ``handle``,
        for the pipelined lockstep); at most one frame waits for its answer at a time."""
        if self.peer_addr is None:
            raise LinkError("physics link: handle() before a firmware connected (connect())")
        if self._pending is not None:
            raise LinkError(f"physics link: frame {frame.frame} sent while frame "
                            f"{self._pending.frame} waits for its answer")
        self._send(codec.encode_sensors(frame), self.peer_addr)
        self._pending = frame
        self._pending_since = time.monotonic()

    def receive_answer(self) -> ActuatorFrame:
        """The firmware's answer to the frame sent last (the second half of ``handle``).

        Re-sends the frame after the learnt re-send timeout, then after doubled waits
        (sitl/link/resend.py); raises PeerSilent("firmware 'NAME' at ADDR silent for 300.0 s
        at frame N") after the link timeout since the send (never when it is None), PeerBye
        if the firmware says bye."""
        frame = self._pending
        peer = self.peer_addr
        if frame is None or peer is None:
            raise LinkError("physics link: receive_answer() without a frame sent")
        number = frame.frame
        start = self._pending_since
        silent_at = _later(start, self.silence_timeout_s)
        wait = self.resend_timer.timeout_s
        retry_at = start + wait
        resend: bytes | None = None
        paused = False  # the silence has been reported
        while True:
            got = self._receive(retry_at if silent_at is None else min(silent_at, retry_at))
            if got is None:
                now = time.monotonic()
                if silent_at is not None and now >= silent_at:
                    raise PeerSilent(f"{self.describe_peer()} silent for "
                                     f"{self.silence_timeout_s} s at frame {number}")
                if not paused and now - start >= PAUSE_REPORT_S:
                    report_pause(self.log, self.describe_peer(), number,
                                 self.silence_timeout_s)
                    paused = True
                if resend is None:
                    resend = codec.encode_sensors(frame, FLAG_RESEND)
                self._send(resend, peer)
                self.stats.resends += 1
                wait = self.resend_timer.backoff(wait)
                retry_at = now + wait
                continue
            addr, _, message = got
            if addr != peer:
                self._refuse_foreign(addr, message)
            elif isinstance(message, ActuatorFrame):
                if message.frame == number:
                    self._pending = None
                    self._answered(resend is not None, start)
                    if paused:
                        report_resume(self.log, self.describe_peer(), number, start)
                    return message
                if message.frame < number:
                    self.stats.late += 1
                    self.loss.late_answer()
                else:
                    self._drop("unexpected", f"answer to frame {message.frame}, which was "
                               f"never sent (waiting for {number})", addr)
            elif isinstance(message, Bye):
                raise PeerBye(f"{self.describe_peer()} said bye at frame {number}: "
                              f"{message.reason}")
            elif isinstance(message, (HelloAck, Connect)):
                self.stats.late += 1  # re-sent handshake messages overtaken by the run
            else:
                self._drop("unexpected", f"{type(message).__name__} at frame {number}", addr)

    def _answered(self, resent: bool, sent_at: float) -> None:
        """Learn from an answered exchange: its round trip (if it was not re-sent) and the
        share of lost exchanges, logged once at WARNING when loss is sustained."""
        if not resent:
            self.resend_timer.measured(time.monotonic() - sent_at)
        rate = self.loss.exchange(resent)
        if rate is not None:
            timer = self.resend_timer
            rtt = "not measured" if timer.srtt_s is None else f"{timer.srtt_s * 1e3:.2f} ms"
            self.log.warning("physics link: sustained loss: %.1f %% of the last %d exchanges "
                             "with %s lost a datagram (round trip %s, re-send after "
                             "%.2f ms); the flight is unchanged, only slower",
                             100.0 * rate, self.loss.window, self.describe_peer(), rtt,
                             timer.timeout_s * 1e3)

    def handle(self, frame: SensorFrame) -> ActuatorFrame:
        """Send the frame and return the firmware's answer to it (Lockstep's controller):
        ``send_frame`` then ``receive_answer``."""
        self.send_frame(frame)
        return self.receive_answer()

    def close(self, reason: str = "physics stopped") -> None:
        """Say BYE to the firmware (if one connected) and release the socket."""
        if self.sock.fileno() < 0:
            return
        if self.peer_addr is not None:
            try:
                self._send(codec.encode_bye(Bye(reason)), self.peer_addr)
            except OSError:
                pass  # the peer's side of loopback is gone: nothing to tell
        self.close_socket()

    def __enter__(self) -> UdpPhysicsLink:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class UdpFirmwareLink(_Endpoint):
    """The firmware end: connects to a physics and answers its sensor frames.

    Args:
        physics: the physics link address (default 127.0.0.1:9002, instance 0).
        name: how the physics names this firmware in reports.
        bind: local address (default an ephemeral port on 127.0.0.1).
        retry_interval_s: interval of CONNECT re-sends while the physics does not answer [s].
        silence_timeout_s: default wait of recv_sensors and serve [s] (None: for ever).
        spin_s: wall time a wait polls the socket before it sleeps [s] (0: sleep at once;
            see sitl/link/waiting.py).
        log: logger for dropped datagrams (default ``sitl.link``).
        sock: an already bound UDP socket to use instead of binding ``bind``.
    """

    def __init__(self, physics: Address | None = None, *, name: str = "firmware-emul",
                 bind: Address = ("127.0.0.1", 0),
                 retry_interval_s: float = DEFAULT_RETRY_INTERVAL_S,
                 silence_timeout_s: float | None = DEFAULT_SILENCE_TIMEOUT_S,
                 spin_s: float = DEFAULT_SPIN_S, log: logging.Logger | None = None,
                 sock: socket.socket | None = None) -> None:
        if sock is None:
            sock = _bound_socket(bind, "firmware")
        super().__init__(sock, "firmware", retry_interval_s, silence_timeout_s, spin_s, log)
        self.physics = physics if physics is not None else link_address(0)
        self.name = name
        self.hello: Hello | None = None
        self._ack: bytes | None = None
        self._delivered = 0  # the newest frame handed to the firmware
        self._answered = 0  # the newest frame answered
        self._answer: ActuatorFrame | None = None  # that answer (re-sent with the RESEND flag)
        self._version_refused: str | None = None

    def _refused_version(self, addr: Address, version: int, reason: str) -> None:
        if addr == self.physics:
            self._version_refused = f"physics at {_fmt(addr)} refused: {reason}"

    def connect(self, timeout_s: float | None = None,
                accept: codec.AcceptRun = codec.hello_problem) -> Hello:
        """Send CONNECT (again every retry interval) until the physics sends HELLO; answer
        with HELLO_ACK, accepted if ``accept(hello)`` returns None. Return the HELLO.

        Raises PeerSilent if the physics does not answer within timeout_s (None: wait as
        long as it takes); HandshakeRefused if this firmware refuses the run or the physics
        speaks another protocol version; PeerBye if the physics says bye (it refused us)."""
        data = codec.encode_connect(Connect(self.name))
        start = time.monotonic()
        deadline = None if timeout_s is None else start + timeout_s
        self._send(data, self.physics)
        while True:
            until = time.monotonic() + self.retry_interval_s
            if deadline is not None and deadline < until:
                until = deadline
            got = self._receive(until)
            if self._version_refused is not None:
                raise HandshakeRefused(self._version_refused)
            if got is None:
                if deadline is not None and time.monotonic() >= deadline:
                    raise PeerSilent(f"physics at {_fmt(self.physics)} silent for "
                                     f"{timeout_s} s: no answer to CONNECT")
                self._send(data, self.physics)
                self.stats.resends += 1
                continue
            addr, _, message = got
            if addr != self.physics:
                self._drop("foreign", f"{type(message).__name__} from a peer that is not "
                           f"the physics at {_fmt(self.physics)}", addr)
            elif isinstance(message, Hello):
                problem = accept(message)
                ack = HelloAck(problem is None, problem or "")
                self._send(codec.encode_hello_ack(ack), addr)
                if problem is not None:
                    raise HandshakeRefused(f"{self.name} refused the run of the physics at "
                                           f"{_fmt(addr)}: {problem}")
                self.hello = message
                self._ack = codec.encode_hello_ack(ack, FLAG_RESEND)
                return message
            elif isinstance(message, Bye):
                raise PeerBye(f"physics at {_fmt(addr)} said bye: {message.reason}")
            else:
                self._drop("unexpected", f"{type(message).__name__} during the handshake", addr)

    def recv_sensors(self, timeout_s: float | None = None) -> SensorFrame | None:
        """The next new sensor frame, or None if the physics stays silent for timeout_s
        [s, wall] (default: the silence timeout; None with no timeout waits for ever).

        A frame already answered is answered again from the cache (never handled twice);
        a re-sent HELLO is acknowledged again. Raises PeerBye when the physics says bye."""
        if self.hello is None:
            raise LinkError("firmware link: recv_sensors() before connect()")
        wait = self.silence_timeout_s if timeout_s is None else timeout_s
        deadline = _later(time.monotonic(), wait)
        physics = self.physics
        while True:
            got = self._receive(deadline)
            if got is None:
                return None
            addr, _, message = got
            if addr != physics:
                self._drop("foreign", f"{type(message).__name__} from a peer that is not "
                           f"the physics at {_fmt(physics)}", addr)
            elif isinstance(message, SensorFrame):
                number = message.frame
                if number > self._delivered:
                    self._delivered = number
                    return message
                self.stats.late += 1
                if number == self._answered and self._answer is not None:
                    self._send(codec.encode_actuators(self._answer, FLAG_RESEND), physics)
                    self.stats.resends += 1
            elif isinstance(message, Hello):
                self.stats.late += 1
                if self._ack is not None:
                    self._send(self._ack, physics)
                    self.stats.resends += 1
            elif isinstance(message, Bye):
                raise PeerBye(f"physics at {_fmt(addr)} said bye after frame "
                              f"{self._answered}: {message.reason}")
            else:
                self._drop("unexpected", f"{type(message).__name__} from the physics", addr)

    def send_actuators(self, answer: ActuatorFrame) -> None:
        """Send the answer to the frame recv_sensors returned last (ValueError otherwise)."""
        if answer.frame != self._delivered or answer.frame == self._answered:
            raise ValueError(f"firmware link: answer to frame {answer.frame}, but the frame "
                             f"waiting for an answer is {self._delivered} (answered: "
                             f"{self._answered})")
        self._send(codec.encode_actuators(answer), self.physics)
        self._answered = answer.frame
        self._answer = answer

    def serve(self, firmware: Callable[[SensorFrame], ActuatorFrame],
              timeout_s: float | None = None) -> str:
        """Answer sensor frames with ``firmware(frame)`` until the physics stops; return why
        (its BYE reason, or that it stayed silent for timeout_s, default the silence
        timeout). For firmwares without a failsafe of their own (tests, benches)."""
        wait = self.silence_timeout_s if timeout_s is None else timeout_s
        return serve_frames(self, firmware, wait, _fmt(self.physics))

    def close(self, reason: str = "firmware stopped") -> None:
        """Say BYE to the physics (if connected) and release the socket."""
        if self.sock.fileno() < 0:
            return
        if self.hello is not None:
            try:
                self._send(codec.encode_bye(Bye(reason)), self.physics)
            except OSError:
                pass  # nothing listens on the physics port any more
        self.close_socket()

    def __enter__(self) -> UdpFirmwareLink:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
