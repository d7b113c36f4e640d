"""The shared-memory transport of the physics <-> firmware link (two processes, one machine).

The physics creates the segment of its instance, a file ``/dev/shm/hornet-link-N`` mapped by
both processes, and holds an exclusive ``flock`` on it for as long as it runs; the firmware
maps the same file. The segment holds two single-slot mailboxes, one each way, and every
message is the very datagram the UDP transport would send (``sitl/link/codec.py``: header,
CRC and all), so the firmware decodes the same bytes and a seed gives the same trajectory
over either transport. The handshake is UDP's: CONNECT -> HELLO -> HELLO_ACK.

Segment layout (little-endian; ``docs/link-protocol.md`` section 10):

    0   4s  magic b"HNSM"          4  u16 layout version (1)   6  u16 reserved (0)
    8   u32 pid of the physics    12..63 reserved (0)
    64  mailbox physics -> firmware; 64 + MAILBOX_SIZE  mailbox firmware -> physics

Mailbox: 0 u64 sequence, 8 u64 length, 16 u64 taken (the sequence the reader took last,
written by the reader), 24 the message (at most SLOT_CAPACITY bytes). A writer waits until
the previous message is taken (at most FREE_WAIT_S: in lockstep it always is, since the
peer answered it), makes the sequence odd, writes the message and its length, then makes
the sequence even again (one message = +2); a reader takes a message when the sequence is
even and differs from the last it took, and reads the sequence again after the copy: a
changed sequence (a torn read) is retried, and the codec's CRC checks the bytes too. Only
one process writes each mailbox. A message overwritten unread (only when the peer hangs) is
counted in ``dropped["overrun"]``.

Waiting is spin-then-sleep (sitl/link/waiting.py): poll the mailbox for ``spin_s`` of wall time
(yielding the core between polls) when the last wait was that short, then sleep in steps
growing from 20 us to 1 ms, so an idle or paced peer costs little.
There is no loss, hence no re-send; a peer that is paused pauses the flight; one that dies
is found by the launcher (its process ended), or by its silence after the link timeout
(PeerSilent on the physics side after ``silence_timeout_s``, 300 s by default, None never;
``recv_sensors`` returning None on the firmware side); a silence of more than a second is
logged once. A BYE ends the run; another protocol version is refused in the handshake with a
BYE written in that version, as over UDP.

Stale segments: a segment whose file no process holds locked is left over from a run that
crashed; the physics replaces it with a fresh file (a new inode, so a process still mapping
the old one cannot reach the new run), a firmware ignores it and waits for a live one. A
second physics of the same instance is refused (LinkError), and so is a second firmware
(``/dev/shm/hornet-link-N.firmware`` is its lock). The physics removes the segment and the
firmware its lock file when they close.
"""

from __future__ import annotations

import fcntl
import logging
import mmap
import os
import struct
import time
from collections.abc import Callable
from pathlib import Path

from sitl.link import codec
from sitl.link.codec import (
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
from sitl.link.serving import serve_frames
from sitl.link.udp import (
    DEFAULT_RETRY_INTERVAL_S,
    DEFAULT_SILENCE_TIMEOUT_S,
    LOG_FIRST_PER_KIND,
    PAUSE_REPORT_S,
    LinkStats,
    check_timeout,
    report_pause,
    report_resume,
)
from sitl.link.waiting import DEFAULT_SPIN_S, SpinPolicy
from sitl.samples import ActuatorFrame, SensorFrame

SEGMENT_MAGIC = b"HNSM"
LAYOUT_VERSION = 1  #: version of the segment layout (not of the message protocol)
SHM_DIRECTORY = Path("/dev/shm")
SEGMENT_HEADER_SIZE = 64
MAILBOX_HEADER_SIZE = 24
SLOT_CAPACITY = 65536  #: largest message a mailbox carries [bytes] (the UDP datagram limit)
MAILBOX_SIZE = MAILBOX_HEADER_SIZE + SLOT_CAPACITY
SEGMENT_SIZE = SEGMENT_HEADER_SIZE + 2 * MAILBOX_SIZE
TO_FIRMWARE_OFFSET = SEGMENT_HEADER_SIZE
TO_PHYSICS_OFFSET = SEGMENT_HEADER_SIZE + MAILBOX_SIZE
FIRST_SLEEP_S = 20e-6  #: first sleep after the spin [s]; doubled up to MAX_SLEEP_S
MAX_SLEEP_S = 0.001
#: How long a send waits for the peer to take the previous message of the box [s, wall]. In
#: lockstep it has always been taken; a BYE sent right after an answer may wait a moment.
FREE_WAIT_S = 0.2

_SEGMENT_HEAD = struct.Struct("<4sHHI")  # magic, layout version, reserved, physics pid


def segment_path(instance: int = 0, directory: str | Path = SHM_DIRECTORY) -> Path:
    """The segment of instance N: ``/dev/shm/hornet-link-N``."""
    if not (isinstance(instance, int) and 0 <= instance <= 6000):
        raise ValueError(f"instance {instance!r} must be an integer in 0..6000")
    return Path(directory) / f"hornet-link-{instance}"


def _check_seconds(name: str, value: float, allow_zero: bool = False) -> float:
    ok = isinstance(value, (int, float)) and value < float("inf")
    ok = ok and (value >= 0.0 if allow_zero else value > 0.0)
    if not ok:
        raise ValueError(f"{name} must be a finite number of seconds "
                         f"{'>=' if allow_zero else '>'} 0, got {value!r}")
    return float(value)


def _is_locked(fd: int) -> bool:
    """Whether some open file (a live physics) holds an exclusive flock on fd's file."""
    try:
        fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
    except BlockingIOError:
        return True
    fcntl.flock(fd, fcntl.LOCK_UN)
    return False


def _same_file(fd: int, path: Path) -> bool:
    try:
        return os.stat(path).st_ino == os.fstat(fd).st_ino
    except FileNotFoundError:
        return False


def _lock_fresh(path: Path, role: str, size: int) -> int:
    """Open path with an exclusive flock, as a fresh file of ``size`` zero bytes; a stale
    file (nobody holds its lock) is unlinked and replaced by a new inode. LinkError when a
    live process holds it."""
    while True:
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o600)
        except OSError as error:
            raise LinkError(f"{role}: cannot open the shared-memory link {path}: "
                            f"{error.strerror}") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            raise LinkError(f"{role}: the shared-memory link {path} is in use by another "
                            f"{role}") from None
        if not _same_file(fd, path):  # replaced or removed while we locked it: again
            os.close(fd)
            continue
        if os.fstat(fd).st_size != 0:  # left over from a run that crashed: a new inode
            os.unlink(path)
            os.close(fd)
            continue
        if size:
            os.ftruncate(fd, size)
        return fd


def _unlink_if_ours(fd: int, path: Path) -> None:
    if _same_file(fd, path):
        try:
            os.unlink(path)
        except FileNotFoundError:
            pass


class Mailbox:
    """One direction of the segment: a single-slot message box at ``offset``.

    ``send`` is for the one writer of the box, ``take`` for its one reader; each end keeps
    its own sequence count (starting from the box's current sequence, so a reader attaching
    to a running segment ignores what was there before it came). The sequence and length
    are read and written through a memoryview of 64-bit words, one aligned 8-byte load or
    store each (``struct.pack_into`` would not do: it zeroes the field before writing it,
    and a reader polling at that instant would see sequence 0)."""

    def __init__(self, buffer: mmap.mmap, words: memoryview, offset: int) -> None:
        self.buffer = buffer
        self.words = words
        self.offset = offset
        self._seq_word = offset // 8
        self._len_word = offset // 8 + 1
        self._taken_word = offset // 8 + 2
        self._start = offset + MAILBOX_HEADER_SIZE
        self.sequence = words[self._seq_word] & ~1
        self.overruns = 0

    def attach_reader(self) -> None:
        """Mark everything in the box as taken (a reader starting on a running segment)."""
        self.words[self._taken_word] = self.sequence

    def send(self, data: bytes, free_wait_s: float = FREE_WAIT_S) -> None:
        """Write one message (ValueError if it exceeds SLOT_CAPACITY), once the previous one
        is taken or free_wait_s [s, wall] have passed."""
        size = len(data)
        if size > SLOT_CAPACITY:
            raise ValueError(f"message of {size} bytes exceeds the mailbox ({SLOT_CAPACITY})")
        words, sequence, start = self.words, self.sequence, self._start
        if words[self._taken_word] != sequence and free_wait_s > 0.0:
            give_up = time.monotonic() + free_wait_s
            while words[self._taken_word] != sequence and time.monotonic() < give_up:
                time.sleep(FIRST_SLEEP_S)
        words[self._seq_word] = sequence + 1
        self.buffer[start:start + size] = data
        words[self._len_word] = size
        words[self._seq_word] = sequence + 2
        self.sequence = sequence + 2

    def take(self) -> bytes | None:
        """The message the writer has put since the last take, or None (nothing new, or the
        writer is in the middle of writing one)."""
        words = self.words
        sequence = words[self._seq_word]
        if sequence == self.sequence or sequence & 1:
            return None
        size = words[self._len_word]
        start = self._start
        data = self.buffer[start:start + min(size, SLOT_CAPACITY)]
        if words[self._seq_word] != sequence:
            return None  # overwritten while copied: the next poll takes the newer one
        if sequence - self.sequence > 2:
            self.overruns += (sequence - self.sequence) // 2 - 1
        self.sequence = sequence
        words[self._taken_word] = sequence
        return data


class _ShmEndpoint:
    """What both ends share: the mapped segment, the counters, waiting with a deadline
    (spin, then sleep), and UDP's drop / log / answer-another-version rules."""

    role = "?"

    def __init__(self, path: Path, retry_interval_s: float, silence_timeout_s: float | None,
                 spin_s: float, log: logging.Logger | None) -> None:
        self.path = Path(path)
        self.retry_interval_s = _check_seconds("retry_interval_s", retry_interval_s)
        self.silence_timeout_s = check_timeout("silence_timeout_s", silence_timeout_s)
        self.spin = SpinPolicy(spin_s)
        self.log = log if log is not None else logging.getLogger("sitl.link")
        self.stats = LinkStats()
        self._fd: int | None = None
        self._map: mmap.mmap | None = None
        self._words: memoryview | None = None
        self._inbox: Mailbox | None = None
        self._outbox: Mailbox | None = None

    @property
    def where(self) -> str:
        """The link as reports name it: ``shm /dev/shm/hornet-link-N``."""
        return f"shm {self.path}"

    def _attach(self, fd: int, inbox_offset: int, outbox_offset: int) -> None:
        self._fd = fd
        self._map = mmap.mmap(fd, SEGMENT_SIZE)
        self._words = memoryview(self._map).cast("Q")
        self._inbox = Mailbox(self._map, self._words, inbox_offset)
        self._inbox.attach_reader()
        self._outbox = Mailbox(self._map, self._words, outbox_offset)

    def _send(self, data: bytes) -> None:
        assert self._outbox is not None
        self._outbox.send(data)
        self.stats.sent += 1

    def _drop(self, kind: str, reason: str) -> None:
        dropped = self.stats.dropped
        count = dropped[kind] = dropped.get(kind, 0) + 1
        level = logging.WARNING if count <= LOG_FIRST_PER_KIND else logging.DEBUG
        self.log.log(level, "%s link: dropped a message on %s: %s (%d %s so far)",
                     self.role, self.where, reason, count, kind)

    def _take_valid(self) -> tuple[Header, Message] | None:
        """One new valid message from the inbox, or None. Invalid ones are dropped, counted
        and logged; one of another version is answered with a BYE in that version."""
        inbox = self._inbox
        assert inbox is not None
        while True:
            overruns = inbox.overruns
            data = inbox.take()
            if data is None:
                return None
            if inbox.overruns != overruns:
                self._drop("overrun", f"{inbox.overruns - overruns} message(s) overwritten "
                           "before they were read")
            try:
                header, message = codec.decode_with_header(data)
            except VersionMismatch as error:
                self._drop(error.kind, str(error))
                reason = (f"{self.role} speaks link protocol version {codec.PROTOCOL_VERSION}, "
                          f"not {error.version}")
                self._send(codec.encode_bye(Bye(reason), error.version))
                self._refused_version(error.version, reason)
                continue
            except DecodeError as error:
                self._drop(error.kind, str(error))
                continue
            self.stats.received += 1
            return header, message

    def _receive(self, deadline: float | None) -> tuple[Header, Message] | None:
        """The next valid message before the monotonic deadline (None: as long as it takes),
        or None at the deadline: poll for spin_s, then sleep in growing steps."""
        got = self._take_valid()
        if got is not None:
            self.spin.waited(0.0)
            return got
        clock = time.monotonic
        started = now = clock()
        spin_end = self.spin.spin_end(now)
        if deadline is not None and deadline < spin_end:
            spin_end = deadline
        yield_core = os.sched_yield
        while now < spin_end:
            yield_core()
            got = self._take_valid()
            if got is not None:
                self.spin.waited(clock() - started)
                return got
            now = clock()
        pause = FIRST_SLEEP_S
        while True:
            if deadline is not None:
                if now >= deadline:
                    return None
                time.sleep(min(pause, deadline - now))
            else:
                time.sleep(pause)
            got = self._take_valid()
            if got is not None:
                self.spin.waited(clock() - started)
                return got
            if pause < MAX_SLEEP_S:
                pause = min(2.0 * pause, MAX_SLEEP_S)
            now = clock()

    def _refused_version(self, version: int, reason: str) -> None:
        """Hook: a peer of another version was answered with a BYE (the physics waits on
        for a firmware it can talk to; a firmware raises HandshakeRefused)."""

    def _release(self, unlink_path: Path | None) -> None:
        if self._map is not None:
            self._inbox = self._outbox = None
            if self._words is not None:
                self._words.release()
                self._words = None
            self._map.close()
            self._map = None
        if self._fd is not None:
            if unlink_path is not None:
                _unlink_if_ours(self._fd, unlink_path)
            os.close(self._fd)
            self._fd = None


class ShmPhysicsLink(_ShmEndpoint):
    """The physics end: creates (or replaces a stale) segment, waits for a firmware, then is
    the Lockstep controller (``handle``, or ``send_frame`` + ``receive_answer`` pipelined).

    Args:
        path: the segment file; default ``/dev/shm/hornet-link-0`` (see segment_path).
        retry_interval_s: polling interval while waiting for a CONNECT [s, wall].
        silence_timeout_s: the link timeout: wall time without the answer to a frame (or the
            HELLO_ACK) after which the firmware is reported silent [s]; None waits for ever.
        spin_s: wall time a wait polls before it sleeps [s] (0: sleep at once).
        log: logger for dropped messages (default ``sitl.link``).

    Raises LinkError if another live physics holds the segment.
    """

    role = "physics"

    def __init__(self, path: str | Path | None = None, *,
                 retry_interval_s: float = DEFAULT_RETRY_INTERVAL_S,
                 silence_timeout_s: float | None = DEFAULT_SILENCE_TIMEOUT_S,
                 spin_s: float = DEFAULT_SPIN_S, log: logging.Logger | None = None) -> None:
        super().__init__(Path(path) if path is not None else segment_path(0),
                         retry_interval_s, silence_timeout_s, spin_s, log)
        fd = _lock_fresh(self.path, "physics", SEGMENT_SIZE)
        self._attach(fd, TO_PHYSICS_OFFSET, TO_FIRMWARE_OFFSET)
        assert self._map is not None
        _SEGMENT_HEAD.pack_into(self._map, 0, SEGMENT_MAGIC, LAYOUT_VERSION, 0,
                                os.getpid() & 0xFFFFFFFF)
        self.peer_name = "firmware"
        self.peer_known = False  # a CONNECT was taken: the peer is told BYE on close
        self.connected = False
        self.hello: Hello | None = None
        self._pending: int | None = None  # the frame sent and not yet answered
        self._pending_since = 0.0

    def describe_peer(self) -> str:
        """The firmware as reports name it: ``firmware 'NAME' at shm PATH``."""
        return f"firmware {self.peer_name!r} at {self.where}"

    def connect(self, hello: Hello, timeout_s: float | None = None) -> str:
        """Wait for a firmware's CONNECT, send it the run parameters, wait for its HELLO_ACK;
        return its name. A CONNECT of another protocol version is answered with a BYE and
        waited past.

        Raises PeerSilent when no firmware connects within timeout_s (None: wait as long as
        it takes) or the connected one does not acknowledge within the silence timeout;
        HandshakeRefused when it refuses the run; PeerBye when it says bye."""
        problem = codec.hello_problem(hello)
        if problem is not None:
            raise ValueError(f"HELLO cannot describe a run: {problem}")
        self.hello = hello
        start = time.monotonic()
        deadline = None if timeout_s is None else start + timeout_s
        connecting = False  # a CONNECT was taken: waiting for the HELLO_ACK until ack_deadline
        ack_deadline: float | None = None
        while True:
            got = self._receive(ack_deadline if connecting else deadline)
            if got is None:
                if not connecting:
                    raise PeerSilent(f"no firmware connected to {self.where} within "
                                     f"{timeout_s} s")
                raise PeerSilent(f"{self.describe_peer()} silent for "
                                 f"{self.silence_timeout_s} s during the handshake")
            _, message = got
            if isinstance(message, Connect):
                if not connecting:
                    self.peer_name = message.name
                    self.peer_known = connecting = True
                    if self.silence_timeout_s is not None:
                        ack_deadline = time.monotonic() + self.silence_timeout_s
                    self._send(codec.encode_hello(hello))
                else:
                    self.stats.late += 1
            elif not connecting:
                self._drop("unexpected", f"{type(message).__name__} before a CONNECT")
            elif isinstance(message, HelloAck):
                if not message.accepted:
                    raise HandshakeRefused(f"{self.describe_peer()} refused the run: "
                                           f"{message.reason}")
                self.connected = True
                return self.peer_name
            elif isinstance(message, Bye):
                raise PeerBye(f"{self.describe_peer()} said bye: {message.reason}")
            else:
                self._drop("unexpected", f"{type(message).__name__} during the handshake")

    def send_frame(self, frame: SensorFrame) -> None:
        """Send a sensor frame without waiting (the pipelined half of ``handle``); at most one
        frame may wait for its answer (LinkError otherwise)."""
        if not self.connected:
            raise LinkError("physics link: send_frame() before a firmware connected "
                            "(connect())")
        if self._pending is not None:
            raise LinkError(f"physics link: frame {frame.frame} sent while frame "
                            f"{self._pending} waits for its answer")
        self._send(codec.encode_sensors(frame))
        self._pending = frame.frame
        self._pending_since = time.monotonic()

    def receive_answer(self) -> ActuatorFrame:
        """The firmware's answer to the frame sent last.

        Raises PeerSilent("firmware 'NAME' at shm PATH silent for 300.0 s at frame N") when
        no answer comes within the link timeout of the send (never when it is None),
        PeerBye if it says bye."""
        number = self._pending
        if number is None:
            raise LinkError("physics link: receive_answer() without a frame sent")
        timeout = self.silence_timeout_s
        start = self._pending_since
        silent_at = None if timeout is None else start + timeout
        report_at: float | None = start + PAUSE_REPORT_S  # None: the silence was reported
        while True:
            until = silent_at
            if report_at is not None and (until is None or report_at < until):
                until = report_at
            got = self._receive(until)
            if got is None:
                if report_at is not None and (silent_at is None or report_at < silent_at):
                    report_pause(self.log, self.describe_peer(), number, timeout)
                    report_at = None
                    continue
                raise PeerSilent(f"{self.describe_peer()} silent for "
                                 f"{self.silence_timeout_s} s at frame {number}")
            _, message = got
            if isinstance(message, ActuatorFrame):
                if message.frame == number:
                    self._pending = None
                    if report_at is None:
                        report_resume(self.log, self.describe_peer(), number, start)
                    return message
                if message.frame < number:
                    self.stats.late += 1
                else:
                    self._drop("unexpected", f"answer to frame {message.frame}, which was "
                               f"never sent (waiting for {number})")
            elif isinstance(message, Bye):
                raise PeerBye(f"{self.describe_peer()} said bye at frame {number}: "
                              f"{message.reason}")
            elif isinstance(message, Connect):
                # Only a second firmware sends a CONNECT now (no re-sends in shared memory).
                self._drop("foreign", "CONNECT from a firmware that is not "
                           f"{self.describe_peer()}")
                self._send(codec.encode_bye(Bye(f"physics at {self.where} is already "
                                                f"flying with {self.describe_peer()}")))
            else:
                self._drop("unexpected", f"{type(message).__name__} at frame {number}")

    def handle(self, frame: SensorFrame) -> ActuatorFrame:
        """Send the frame and return the firmware's answer to it (Lockstep's controller)."""
        self.send_frame(frame)
        return self.receive_answer()

    def close(self, reason: str = "physics stopped") -> None:
        """Say BYE to the firmware (if one connected), unmap and remove the segment."""
        if self._map is None:
            return
        if self.peer_known:
            self._send(codec.encode_bye(Bye(reason)))
        self._release(self.path)

    def __enter__(self) -> ShmPhysicsLink:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class ShmFirmwareLink(_ShmEndpoint):
    """The firmware end: maps a live physics's segment and answers its sensor frames.

    Args:
        path: the segment file; default ``/dev/shm/hornet-link-0`` (see segment_path). The
            firmware's lock is the file next to it with the suffix ``.firmware``.
        name: how the physics names this firmware in reports.
        retry_interval_s: interval at which a missing or stale segment is looked for again [s].
        silence_timeout_s: default wait of recv_sensors and serve [s] (None: for ever).
        spin_s: wall time a wait polls before it sleeps [s] (0: sleep at once).
        log: logger for dropped messages (default ``sitl.link``).
    """

    role = "firmware"

    def __init__(self, path: str | Path | None = None, *, name: str = "firmware-emul",
                 retry_interval_s: float = DEFAULT_RETRY_INTERVAL_S,
                 silence_timeout_s: float | None = DEFAULT_SILENCE_TIMEOUT_S,
                 spin_s: float = DEFAULT_SPIN_S, log: logging.Logger | None = None) -> None:
        super().__init__(Path(path) if path is not None else segment_path(0),
                         retry_interval_s, silence_timeout_s, spin_s, log)
        self.name = name
        self.lock_path = self.path.with_name(self.path.name + ".firmware")
        self.hello: Hello | None = None
        self._lock_fd: int | None = None
        self._delivered = 0  # the newest frame handed to the firmware
        self._answered = 0  # the newest frame answered

    @property
    def physics(self) -> str:
        """The physics as reports name it: ``shm /dev/shm/hornet-link-N``."""
        return self.where

    def _refused_version(self, version: int, reason: str) -> None:
        raise HandshakeRefused(f"physics at {self.where} refused: {reason}")

    def _open_live_segment(self) -> int | None:
        """An fd of the segment if a live physics holds it and it is initialised, else None."""
        try:
            fd = os.open(self.path, os.O_RDWR)
        except FileNotFoundError:
            return None
        except OSError as error:
            raise LinkError(f"firmware: cannot open the shared-memory link {self.path}: "
                            f"{error.strerror}") from None
        if not _is_locked(fd) or os.fstat(fd).st_size != SEGMENT_SIZE:
            os.close(fd)
            return None  # stale (its physics is gone) or still being created
        head = os.pread(fd, _SEGMENT_HEAD.size, 0)
        magic, layout, _, _ = _SEGMENT_HEAD.unpack(head)
        if magic != SEGMENT_MAGIC:
            os.close(fd)
            return None  # created, not yet initialised
        if layout != LAYOUT_VERSION:
            os.close(fd)
            raise HandshakeRefused(f"physics at {self.where} uses shared-memory layout "
                                   f"{layout}; this firmware speaks {LAYOUT_VERSION}")
        return fd

    def connect(self, timeout_s: float | None = None,
                accept: codec.AcceptRun = codec.hello_problem) -> Hello:
        """Wait for a live segment, send CONNECT, wait for HELLO; answer with HELLO_ACK,
        accepted if ``accept(hello)`` returns None. Return the HELLO.

        Raises PeerSilent if no physics answers within timeout_s (None: as long as it
        takes); HandshakeRefused if this firmware refuses the run, the physics speaks
        another protocol version or another firmware holds the link; PeerBye if the
        physics says bye (it refused us)."""
        if self._lock_fd is None:
            try:
                self._lock_fd = _lock_fresh(self.lock_path, "firmware", 0)
            except LinkError as error:
                raise HandshakeRefused(str(error)) from None
        start = time.monotonic()
        deadline = None if timeout_s is None else start + timeout_s

        def silent() -> PeerSilent:
            return PeerSilent(f"physics at {self.where} silent for {timeout_s} s: "
                              "no answer to CONNECT")

        while self._map is None:
            fd = self._open_live_segment()
            if fd is not None:
                self._attach(fd, TO_FIRMWARE_OFFSET, TO_PHYSICS_OFFSET)
                break
            now = time.monotonic()
            if deadline is not None and now >= deadline:
                raise silent()
            pause = self.retry_interval_s
            time.sleep(pause if deadline is None else min(pause, deadline - now))
        self._send(codec.encode_connect(Connect(self.name)))
        while True:
            got = self._receive(deadline)  # HandshakeRefused for another version
            if got is None:
                raise silent()
            _, message = got
            if isinstance(message, Hello):
                problem = accept(message)
                self._send(codec.encode_hello_ack(HelloAck(problem is None, problem or "")))
                if problem is not None:
                    raise HandshakeRefused(f"{self.name} refused the run of the physics at "
                                           f"{self.where}: {problem}")
                self.hello = message
                return message
            if isinstance(message, Bye):
                raise PeerBye(f"physics at {self.where} said bye: {message.reason}")
            self._drop("unexpected", f"{type(message).__name__} during the handshake")

    def recv_sensors(self, timeout_s: float | None = None) -> SensorFrame | None:
        """The next new sensor frame, or None if the physics stays silent for timeout_s
        [s, wall] (default: the silence timeout; None with no timeout waits for ever).
        Raises PeerBye when the physics says bye."""
        if self.hello is None:
            raise LinkError("firmware link: recv_sensors() before connect()")
        wait = self.silence_timeout_s if timeout_s is None else timeout_s
        deadline = None if wait is None else time.monotonic() + wait
        while True:
            got = self._receive(deadline)
            if got is None:
                return None
            _, message = got
            if isinstance(message, SensorFrame):
                if message.frame > self._delivered:
                    self._delivered = message.frame
                    return message
                self._drop("unexpected", f"frame {message.frame} again (delivered up to "
                           f"{self._delivered})")
            elif isinstance(message, Bye):
                raise PeerBye(f"physics at {self.where} said bye after frame "
                              f"{self._answered}: {message.reason}")
            else:
                self._drop("unexpected", f"{type(message).__name__} from the physics")

    def send_actuators(self, answer: ActuatorFrame) -> None:
        """Send the answer to the frame recv_sensors returned last (ValueError otherwise)."""
        if answer.frame != self._delivered or answer.frame == self._answered:
            raise ValueError(f"firmware link: answer to frame {answer.frame}, but the frame "
                             f"waiting for an answer is {self._delivered} (answered: "
                             f"{self._answered})")
        self._send(codec.encode_actuators(answer))
        self._answered = answer.frame

    def serve(self, firmware: Callable[[SensorFrame], ActuatorFrame],
              timeout_s: float | None = None) -> str:
        """Answer sensor frames with ``firmware(frame)`` until the physics stops; return why
        (its BYE reason, or that it stayed silent for timeout_s, default the silence
        timeout). For firmwares without a failsafe of their own (tests, benches)."""
        wait = self.silence_timeout_s if timeout_s is None else timeout_s
        return serve_frames(self, firmware, wait, self.where)

    def close(self, reason: str = "firmware stopped") -> None:
        """Say BYE to the physics (if connected), unmap, and remove the firmware's lock."""
        if self._map is not None and self.hello is not None:
            self._send(codec.encode_bye(Bye(reason)))
        self._release(None)
        if self._lock_fd is not None:
            _unlink_if_ours(self._lock_fd, self.lock_path)
            os.close(self._lock_fd)
            self._lock_fd = None

    def __enter__(self) -> ShmFirmwareLink:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
