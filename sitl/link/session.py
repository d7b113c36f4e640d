"""The link protocol of each end as a state machine that does no I/O (sans-I/O).

A session turns received bytes into what they mean (a sensor frame for the firmware, the
answer to a frame for the physics, a refusal, a BYE) and what it has to say into bytes; it
never touches a socket, a mailbox or a clock. Whoever drives it (``sitl/link/ends.py``) hands
it every message with the monotonic time it arrived [s, wall], sends what it puts in
``outbox``, and calls its ``timed_out(now)`` when ``deadline`` passes without a message. So
the same rules run over every transport (UDP, shared memory, in-process), and each rule can
be tested with bytes and times alone. The rules themselves: ``docs/link-protocol.md``
(sections 4 to 7).

Sources and destinations are opaque to a session: whatever the transport names a peer by
(a UDP address, or None on a transport with a single peer). A session compares them, and
asks the transport's ``describe(source)`` how messages name them.

On a lossless transport (``lossless=True``: shared memory, in-process) nothing is ever re-sent
(a message cannot be lost, so a silent peer is a paused one); on a lossy one (UDP) the
handshake is re-sent every ``retry_interval_s`` and a sensor frame after the re-send timeout
learnt from the round trips (``sitl/link/resend.py``). Wall-clock time decides only when
something is re-sent or reported, never what a firmware is given: a frame it has answered is
answered again from the cache.
"""

from __future__ import annotations

import logging
from collections.abc import Callable

from sitl.link import codec
from sitl.link.codec import (
    FLAG_RESEND,
    Bye,
    Connect,
    DecodeError,
    HandshakeRefused,
    Hello,
    HelloAck,
    LinkError,
    Message,
    PeerBye,
    PeerSilent,
    VersionMismatch,
)
from sitl.link.resend import INITIAL_RESEND_S, LossReport, ResendTimer
from sitl.samples import ActuatorFrame, SensorFrame

DEFAULT_RETRY_INTERVAL_S = INITIAL_RESEND_S  #: re-send interval of the handshake [s, wall]
#: The link timeout: silence of the peer [s, wall] after which it is given up (long enough
#: for a debugger breakpoint; None waits for ever). A peer that dies is found at once by the
#: launcher (its process ended) or by its BYE, not by this.
DEFAULT_SILENCE_TIMEOUT_S: float | None = 300.0
LOG_FIRST_PER_KIND = 5  #: drops logged at WARNING per reason; later ones at DEBUG
#: Silence of the peer [s, wall] after which the physics end logs (once) that the flight waits.
PAUSE_REPORT_S = 1.0

#: How messages name a source (whoever a message came from or goes to, as the transport
#: names it: opaque here): ``127.0.0.1:9002`` or ``shm /dev/shm/hornet-link-0``.
Describe = Callable[[object], str]


class LinkStats:
    """Counters of one link end.

    Attributes:
        sent: messages sent (re-sends included).
        received: valid messages received.
        resends: messages sent again because the peer had not answered (physics) or had sent
            a frame again (firmware: the cached answer re-sent).
        late: valid messages that arrived after they were needed (duplicates, stale answers).
        dropped: invalid or unexpected messages per reason (magic, size, crc, type, version,
            malformed, foreign, unexpected; overrun on shared memory, send-buffer-full).
    """

    def __init__(self) -> None:
        self.sent = 0
        self.received = 0
        self.resends = 0
        self.late = 0
        self.dropped: dict[str, int] = {}

    @property
    def dropped_total(self) -> int:
        return sum(self.dropped.values())


def check_interval(name: str, value: float) -> float:
    """``value`` as an interval [s]: a finite number > 0 (ValueError naming ``name``)."""
    if not (isinstance(value, (int, float)) and 0.0 < value < float("inf")):
        raise ValueError(f"{name} must be a finite number of seconds > 0, got {value!r}")
    return float(value)


def check_timeout(name: str, value: float | None) -> float | None:
    """``value`` as a timeout [s]: a finite number > 0, or None (wait for ever)."""
    return None if value is None else check_interval(name, value)


def describe_timeout(value: float | None) -> str:
    """A timeout as messages give it: ``300.0 s`` or ``ever`` (None)."""
    return "ever" if value is None else f"{value} s"


def _later(now: float, seconds: float | None) -> float | None:
    """The monotonic deadline ``seconds`` after ``now`` (None: none)."""
    return None if seconds is None else now + seconds


def _earliest(a: float | None, b: float | None) -> float | None:
    """The earlier of two deadlines, None meaning never."""
    if a is None:
        return b
    if b is None:
        return a
    return a if a < b else b


class Session:
    """What both ends share: the counters, the outbox, decoding with the drop / log /
    answer-another-version rules.

    Args:
        role: ``physics`` or ``firmware`` (in messages and logs).
        describe: how the transport names a source in messages.
        lossless: the transport never loses a message (no re-sends).
        retry_interval_s: the handshake's re-send interval [s, wall].
        silence_timeout_s: the link timeout [s, wall]; None waits for ever.
        log: logger of drops and reports (default ``sitl.link``).
    """

    def __init__(self, role: str, describe: Describe, lossless: bool, retry_interval_s: float,
                 silence_timeout_s: float | None, log: logging.Logger | None) -> None:
        self.role = role
        self.describe = describe
        self.lossless = lossless
        self.retry_interval_s = check_interval("retry_interval_s", retry_interval_s)
        self.silence_timeout_s = check_timeout("silence_timeout_s", silence_timeout_s)
        self.log = log if log is not None else logging.getLogger("sitl.link")
        self.stats = LinkStats()
        #: messages to send, with their destinations, in order; the driver empties it
        self.outbox: list[tuple[bytes, object]] = []
        #: when ``timed_out`` is due [s, monotonic]; None: nothing is timed
        self.deadline: float | None = None

    def drop(self, kind: str, reason: str, source: object) -> None:
        """Count and log a message that is not used (also for a transport's own drops)."""
        dropped = self.stats.dropped
        count = dropped[kind] = dropped.get(kind, 0) + 1
        level = logging.WARNING if count <= LOG_FIRST_PER_KIND else logging.DEBUG
        self.log.log(level, "%s link: dropped a message from %s: %s (%d %s so far)",
                     self.role, self.describe(source), reason, count, kind)

    def _decode(self, data: bytes, source: object) -> Message | None:
        """The message in ``data``, or None when it is dropped (counted and logged); one of
        another protocol version is answered with a BYE in that version."""
        try:
            message = codec.decode(data)
        except VersionMismatch as mismatch:  # (a name of its own: mypyc types it once)
            self.drop(mismatch.kind, str(mismatch), source)
            reason = (f"{self.role} speaks link protocol version {codec.PROTOCOL_VERSION}, "
                      f"not {mismatch.version}")
            self.outbox.append((codec.encode_bye(Bye(reason), mismatch.version), source))
            self._refused_version(source, reason)
            return None
        except DecodeError as error:
            self.drop(error.kind, str(error), source)
            return None
        self.stats.received += 1
        return message

    def _refused_version(self, source: object, reason: str) -> None:
        """Hook: a peer of another version was answered with a BYE."""


class PhysicsSession(Session):
    """The physics end: waits for a CONNECT, sends the HELLO, then carries each sensor frame
    and waits for its answer (at most one frame in flight).

    Args:
        where: the local end as messages name it (``no firmware connected to WHERE``).
        The rest: as Session.
    """

    def __init__(self, where: str, describe: Describe, lossless: bool,
                 retry_interval_s: float = DEFAULT_RETRY_INTERVAL_S,
                 silence_timeout_s: float | None = DEFAULT_SILENCE_TIMEOUT_S,
                 log: logging.Logger | None = None) -> None:
        super().__init__("physics", describe, lossless, retry_interval_s, silence_timeout_s,
                         log)
        self.where = where
        self.peer: object = None  #: the firmware's source, once ``peer_known``
        self.peer_known = False  #: a CONNECT was taken (the peer is told BYE on close)
        self.peer_name = "firmware"
        self.connected = False  #: the handshake is over: frames may be sent
        self.hello: Hello | None = None
        self.resend_timer = ResendTimer(self.retry_interval_s)
        self.loss = LossReport()
        self._connect_timeout_s: float | None = None
        self._connect_deadline: float | None = None  # no CONNECT by then: PeerSilent
        self._ack_deadline: float | None = None  # no HELLO_ACK by then: PeerSilent
        self._hello_resend = b""
        self._pending: SensorFrame | None = None  # the frame sent and not yet answered
        self._sent_at = 0.0  # when it was first sent [s, monotonic]
        self._silent_at: float | None = None  # no answer by then: PeerSilent
        self._report_at: float | None = None  # no answer by then: the pause is reported
        self._retry_at: float | None = None  # no answer by then: the frame is re-sent
        self._wait = 0.0  # the wait before the next re-send [s]
        self._resend: bytes = b""  # the pending frame with the RESEND flag (b"": not yet)

    def describe_peer(self) -> str:
        """The firmware as reports name it: ``firmware 'NAME' at SOURCE``."""
        return f"firmware {self.peer_name!r} at {self.describe(self.peer)}"

    # --- handshake ----------------------------------------------------------------------

    def start(self, hello: Hello, now: float, timeout_s: float | None) -> None:
        """Wait for a CONNECT until ``timeout_s`` after ``now`` (None: as long as it takes);
        ValueError if the HELLO cannot describe a run."""
        problem = codec.hello_problem(hello)
        if problem is not None:
            raise ValueError(f"HELLO cannot describe a run: {problem}")
        self.hello = hello
        self._hello_resend = codec.encode_hello(hello, FLAG_RESEND)
        self._connect_timeout_s = timeout_s
        self._connect_deadline = _later(now, timeout_s)
        self.deadline = self._connect_deadline

    def handshake(self, data: bytes, source: object, now: float) -> bool:
        """Take one message of the handshake; True when the firmware accepted the run.

        Raises HandshakeRefused when it refuses, PeerBye when it says bye."""
        message = self._decode(data, source)
        if message is None:
            return False
        if isinstance(message, Connect):
            if not self.peer_known:
                assert self.hello is not None, "handshake() before start()"
                self.peer, self.peer_known, self.peer_name = source, True, message.name
                self._ack_deadline = _later(now, self.silence_timeout_s)
                self.outbox.append((codec.encode_hello(self.hello), source))
                self._handshake_deadline(now)
            elif source == self.peer and not self.lossless:
                self.stats.late += 1  # a CONNECT re-sent before our HELLO arrived
            else:
                self._refuse_foreign(source, message)
        elif not self.peer_known:
            self.drop("unexpected", f"{type(message).__name__} before a CONNECT", source)
        elif source != self.peer:
            self._refuse_foreign(source, message)
        elif isinstance(message, HelloAck):
            if not message.accepted:
                raise HandshakeRefused(f"{self.describe_peer()} refused the run: "
                                       f"{message.reason}")
            self.connected = True
            self.deadline = None
            return True
        elif isinstance(message, Bye):
            raise PeerBye(f"{self.describe_peer()} said bye: {message.reason}")
        else:
            self.drop("unexpected", f"{type(message).__name__} during the handshake", source)
        return False

    def _handshake_deadline(self, now: float) -> None:
        """After the HELLO went out: re-send it at the retry interval (lossy transports),
        give up at the acknowledgement deadline."""
        retry = None if self.lossless else now + self.retry_interval_s
        self.deadline = _earliest(retry, self._ack_deadline)

    def handshake_timed_out(self, now: float) -> None:
        """The handshake's deadline passed: PeerSilent, or the HELLO re-sent."""
        if not self.peer_known:
            raise PeerSilent(f"no firmware connected to {self.where} within "
                             f"{self._connect_timeout_s} s")
        if self._ack_deadline is not None and now >= self._ack_deadline:
            raise PeerSilent(f"{self.describe_peer()} silent for {self.silence_timeout_s} s "
                             "during the handshake")
        self.outbox.append((self._hello_resend, self.peer))
        self.stats.resends += 1
        self._handshake_deadline(now)

    def _refuse_foreign(self, source: object, message: Message) -> None:
        """A message from someone other than the connected firmware: dropped; a second
        firmware that tries to connect is told the link is taken."""
        self.drop("foreign", f"{type(message).__name__} from a peer that is not "
                  f"{self.describe_peer()}", source)
        if isinstance(message, Connect):
            self.outbox.append((codec.encode_bye(Bye(
                f"physics at {self.where} is already flying with {self.describe_peer()}")),
                source))

    # --- lockstep -----------------------------------------------------------------------

    def send_frame(self, frame: SensorFrame, now: float) -> bytes:
        """The bytes of a sensor frame for the firmware (sent at ``now``); LinkError before
        the handshake or while another frame waits for its answer."""
        if not self.connected:
            raise LinkError("physics link: a frame sent before a firmware connected "
                            "(connect())")
        if self._pending is not None:
            raise LinkError(f"physics link: frame {frame.frame} sent while frame "
                            f"{self._pending.frame} waits for its answer")
        self._pending = frame
        self._sent_at = now
        silent_at = _later(now, self.silence_timeout_s)
        report_at = now + PAUSE_REPORT_S
        self._silent_at = silent_at
        self._report_at = report_at
        deadline = report_at if silent_at is None or report_at < silent_at else silent_at
        if not self.lossless:
            self._resend = b""
            self._wait = wait = self.resend_timer.timeout_s
            self._retry_at = retry_at = now + wait
            if retry_at < deadline:
                deadline = retry_at
        self.deadline = deadline
        return codec.encode_sensors(frame)

    def answer(self, data: bytes, source: object, now: float) -> ActuatorFrame | None:
        """The firmware's answer to the frame in flight if ``data`` is it, else None (the
        message was late, foreign or dropped). Raises PeerBye if the firmware says bye."""
        frame = self._pending
        if frame is None:
            raise LinkError("physics link: an answer awaited without a frame sent")
        message = self._decode(data, source)
        if message is None:
            return None
        number = frame.frame
        if source != self.peer:
            self._refuse_foreign(source, message)
        elif isinstance(message, ActuatorFrame):
            if message.frame == number:
                self._pending = None
                self.deadline = None
                if not self.lossless:
                    self._answered(self._resend != b"", now)
                if self._report_at is None:
                    self.log.warning("physics link: %s answered frame %d after %.1f s; the "
                                     "flight goes on", self.describe_peer(), number,
                                     now - self._sent_at)
                return message
            if message.frame < number:
                self.stats.late += 1
                self.loss.late_answer()
            else:
                self.drop("unexpected", f"answer to frame {message.frame}, which was never "
                          f"sent (waiting for {number})", source)
        elif isinstance(message, Bye):
            raise PeerBye(f"{self.describe_peer()} said bye at frame {number}: "
                          f"{message.reason}")
        elif isinstance(message, (HelloAck, Connect)) and not self.lossless:
            self.stats.late += 1  # re-sent handshake messages overtaken by the run
        elif isinstance(message, Connect):
            self._refuse_foreign(source, message)  # nothing is re-sent: another firmware
        else:
            self.drop("unexpected", f"{type(message).__name__} at frame {number}", source)
        return None

    def answer_timed_out(self, now: float) -> None:
        """The frame in flight had no answer by ``deadline``: PeerSilent after the link
        timeout; the pause reported once after PAUSE_REPORT_S; the frame re-sent when its
        re-send is due (lossy transports), after doubled waits."""
        frame = self._pending
        if frame is None:
            raise LinkError("physics link: waiting for an answer without a frame sent")
        silent_at = self._silent_at
        if silent_at is not None and now >= silent_at:
            raise PeerSilent(f"{self.describe_peer()} silent for {self.silence_timeout_s} s "
                             f"at frame {frame.frame}")
        report_at = self._report_at
        if report_at is not None and now >= report_at:
            self.log.warning("physics link: %s silent for %.1f s at frame %d; the flight is "
                             "paused until it answers (link timeout %s)", self.describe_peer(),
                             PAUSE_REPORT_S, frame.frame,
                             describe_timeout(self.silence_timeout_s))
            self._report_at = report_at = None
        deadline = _earliest(silent_at, report_at)
        if not self.lossless:
            retry_at = self._retry_at
            assert retry_at is not None
            if now >= retry_at:
                if self._resend == b"":
                    self._resend = codec.encode_sensors(frame, FLAG_RESEND)
                self.outbox.append((self._resend, self.peer))
                self.stats.resends += 1
                self._wait = self.resend_timer.backoff(self._wait)
                self._retry_at = retry_at = now + self._wait
            deadline = _earliest(deadline, retry_at)
        self.deadline = deadline

    def _answered(self, resent: bool, now: float) -> None:
        """Learn from an answered exchange: its round trip (if it was not re-sent) and the
        share of lost exchanges, logged once at WARNING when loss is sustained."""
        timer = self.resend_timer
        if not resent:
            timer.measured(now - self._sent_at)
        rate = self.loss.exchange(resent)
        if rate is not None:
            rtt = "not measured" if timer.srtt_s is None else f"{timer.srtt_s * 1e3:.2f} ms"
            self.log.warning("physics link: sustained loss: %.1f %% of the last %d exchanges "
                             "with %s lost a datagram (round trip %s, re-send after "
                             "%.2f ms); the flight is unchanged, only slower",
                             100.0 * rate, self.loss.window, self.describe_peer(), rtt,
                             timer.timeout_s * 1e3)

    @property
    def in_flight(self) -> bool:
        """A frame has been sent and not yet answered."""
        return self._pending is not None

    def bye(self, reason: str) -> bytes | None:
        """The BYE for the firmware (None when none connected)."""
        return codec.encode_bye(Bye(reason)) if self.peer_known else None


class FirmwareSession(Session):
    """The firmware end: sends CONNECT, accepts (or refuses) the HELLO, then hands each new
    sensor frame to the firmware and carries its answer.

    Args:
        physics: the physics' source (where every message goes; others are foreign).
        name: how the physics names this firmware in reports.
        The rest: as Session.
    """

    def __init__(self, physics: object, name: str, describe: Describe, lossless: bool,
                 retry_interval_s: float = DEFAULT_RETRY_INTERVAL_S,
                 silence_timeout_s: float | None = DEFAULT_SILENCE_TIMEOUT_S,
                 log: logging.Logger | None = None) -> None:
        super().__init__("firmware", describe, lossless, retry_interval_s, silence_timeout_s,
                         log)
        self.physics = physics
        self.name = name
        self.hello: Hello | None = None
        self._accept: codec.AcceptRun = codec.hello_problem
        self._connect = b""
        self._connect_timeout_s: float | None = None
        self._connect_deadline: float | None = None
        self._version_refused: str | None = None
        self._ack: bytes = b""  # the HELLO_ACK with the RESEND flag (a re-sent HELLO)
        self._delivered = 0  # the newest frame handed to the firmware
        self._answered = 0  # the newest frame answered
        self._answer: ActuatorFrame | None = None  # that answer (re-sent with the RESEND flag)

    @property
    def where_physics(self) -> str:
        """The physics as messages name it: ``127.0.0.1:9002`` or ``shm PATH``."""
        return self.describe(self.physics)

    @property
    def answered(self) -> int:
        """The newest frame answered (0: none yet)."""
        return self._answered

    def _refused_version(self, source: object, reason: str) -> None:
        if self.hello is None and source == self.physics:
            self._version_refused = f"physics at {self.describe(source)} refused: {reason}"

    # --- handshake ----------------------------------------------------------------------

    def start(self, now: float, timeout_s: float | None,
              accept: codec.AcceptRun = codec.hello_problem) -> None:
        """Send CONNECT (again every retry interval on a lossy transport) and wait for the
        HELLO until ``timeout_s`` after ``now`` (None: as long as it takes); ``accept(hello)``
        returns why this firmware refuses a run, or None."""
        self._accept = accept
        self._connect = codec.encode_connect(Connect(self.name))
        self._connect_timeout_s = timeout_s
        self._connect_deadline = _later(now, timeout_s)
        self.outbox.append((self._connect, self.physics))
        self._handshake_deadline(now)

    def _handshake_deadline(self, now: float) -> None:
        retry = None if self.lossless else now + self.retry_interval_s
        self.deadline = _earliest(retry, self._connect_deadline)

    def silent(self) -> PeerSilent:
        """The error of a physics that did not answer the CONNECT in time."""
        return PeerSilent(f"physics at {self.where_physics} silent for "
                          f"{self._connect_timeout_s} s: no answer to CONNECT")

    def handshake(self, data: bytes, source: object, now: float) -> Hello | None:
        """Take one message of the handshake; the HELLO once this firmware accepted it (the
        HELLO_ACK is in the outbox either way).

        Raises HandshakeRefused if this firmware refuses the run or the physics speaks
        another protocol version; PeerBye if the physics says bye (it refused us)."""
        message = self._decode(data, source)
        if self._version_refused is not None:
            raise HandshakeRefused(self._version_refused)
        if message is None:
            return None
        if source != self.physics:
            self.drop("foreign", f"{type(message).__name__} from a peer that is not the "
                      f"physics at {self.where_physics}", source)
        elif isinstance(message, Hello):
            problem = self._accept(message)
            ack = HelloAck(problem is None, problem or "")
            self.outbox.append((codec.encode_hello_ack(ack), source))
            if problem is not None:
                raise HandshakeRefused(f"{self.name} refused the run of the physics at "
                                       f"{self.where_physics}: {problem}")
            self.hello = message
            self._ack = codec.encode_hello_ack(ack, FLAG_RESEND)
            self.deadline = None
            return message
        elif isinstance(message, Bye):
            raise PeerBye(f"physics at {self.where_physics} said bye: {message.reason}")
        else:
            self.drop("unexpected", f"{type(message).__name__} during the handshake", source)
        return None

    def handshake_timed_out(self, now: float) -> None:
        """No HELLO by ``deadline``: PeerSilent at the connect timeout, else CONNECT again."""
        if self._connect_deadline is not None and now >= self._connect_deadline:
            raise self.silent()
        self.outbox.append((self._connect, self.physics))
        self.stats.resends += 1
        self._handshake_deadline(now)

    # --- lockstep -----------------------------------------------------------------------

    def sensors(self, data: bytes, source: object) -> SensorFrame | None:
        """The sensor frame in ``data`` if it is new (the firmware must answer it), else
        None: a frame already answered is answered again from the cache (never handled
        twice), a re-sent HELLO acknowledged again. Raises PeerBye when the physics says bye."""
        message = self._decode(data, source)
        if message is None:
            return None
        if source != self.physics:
            self.drop("foreign", f"{type(message).__name__} from a peer that is not the "
                      f"physics at {self.where_physics}", source)
        elif isinstance(message, SensorFrame):
            number = message.frame
            if number > self._delivered:
                self._delivered = number
                return message
            self.stats.late += 1
            answer = self._answer
            if number == self._answered and answer is not None:
                self.outbox.append((codec.encode_actuators(answer, FLAG_RESEND), source))
                self.stats.resends += 1
        elif isinstance(message, Hello):
            self.stats.late += 1
            if self._ack != b"":
                self.outbox.append((self._ack, source))
                self.stats.resends += 1
        elif isinstance(message, Bye):
            raise PeerBye(f"physics at {self.where_physics} said bye after frame "
                          f"{self._answered}: {message.reason}")
        else:
            self.drop("unexpected", f"{type(message).__name__} from the physics", source)
        return None

    def answer(self, answer: ActuatorFrame) -> bytes:
        """The bytes of the answer to the frame ``sensors`` returned last (ValueError for
        any other frame)."""
        if answer.frame != self._delivered or answer.frame == self._answered:
            raise ValueError(f"firmware link: answer to frame {answer.frame}, but the frame "
                             f"waiting for an answer is {self._delivered} (answered: "
                             f"{self._answered})")
        self._answered = answer.frame
        self._answer = answer
        return codec.encode_actuators(answer)

    def bye(self, reason: str) -> bytes | None:
        """The BYE for the physics (None before the handshake)."""
        return codec.encode_bye(Bye(reason)) if self.hello is not None else None
