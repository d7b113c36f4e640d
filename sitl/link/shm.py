"""The shared-memory transport of the physics <-> firmware link (two processes, one machine).

The physics creates the segment of its instance, a file ``/dev/shm/hornet-link-N`` mapped by
both processes, and holds an exclusive ``flock`` on it for as long as it runs; the firmware
maps the same file. The segment holds two single-slot mailboxes, one each way, and every
message is the very datagram the UDP transport would send (``sitl/link/codec.py``: header,
CRC and all), so the firmware decodes the same bytes and a seed gives the same trajectory
over either transport. The protocol over it is the link ends' (``sitl/link/ends.py``,
``sitl/link/session.py``), with nothing re-sent: a mailbox loses nothing. There is one peer,
so a source is always None.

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
from pathlib import Path

from sitl.link.codec import HandshakeRefused, LinkError
from sitl.link.ends import DropReport, FirmwareLink, PhysicsLink, unreported_drop
from sitl.link.session import DEFAULT_RETRY_INTERVAL_S, DEFAULT_SILENCE_TIMEOUT_S, check_interval
from sitl.link.waiting import DEFAULT_SPIN_S, SpinPolicy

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


class _ShmTransport:
    """What both ends share: the mapped segment and waiting on the inbox with a deadline
    (spin, then sleep)."""

    lossless = True
    peer: object = None

    def __init__(self, path: Path, spin_s: float) -> None:
        self.path = Path(path)
        self.spin = SpinPolicy(spin_s)
        self.drop: DropReport = unreported_drop
        self._fd: int | None = None
        self._map: mmap.mmap | None = None
        self._words: memoryview | None = None
        self._inbox: Mailbox | None = None
        self._outbox: Mailbox | None = None
        self._overruns_reported = 0  # of the inbox's overruns

    @property
    def where(self) -> str:
        """The link as reports name it: ``shm /dev/shm/hornet-link-N``."""
        return f"shm {self.path}"

    def describe(self, source: object) -> str:
        return self.where

    def _attach(self, fd: int, inbox_offset: int, outbox_offset: int) -> None:
        self._fd = fd
        self._map = mmap.mmap(fd, SEGMENT_SIZE)
        self._words = memoryview(self._map).cast("Q")
        self._inbox = Mailbox(self._map, self._words, inbox_offset)
        self._inbox.attach_reader()
        self._outbox = Mailbox(self._map, self._words, outbox_offset)

    def send(self, data: bytes, destination: object) -> bool:
        outbox = self._outbox
        if outbox is None:
            raise LinkError(f"{self.where}: a message sent before the segment is mapped")
        outbox.send(data)
        return True

    def _take(self) -> tuple[bytes, object] | None:
        """One new message from the inbox, or None; overwritten ones are reported dropped."""
        inbox = self._inbox
        assert inbox is not None
        data = inbox.take()
        if data is None:
            return None
        if inbox.overruns != self._overruns_reported:
            lost = inbox.overruns - self._overruns_reported
            self._overruns_reported = inbox.overruns
            self.drop("overrun", f"{lost} message(s) overwritten before they were read", None)
        return data, None

    def receive(self, deadline: float | None) -> tuple[bytes, object] | None:
        """The next message before the monotonic deadline (None: as long as it takes), or
        None at the deadline: poll for spin_s, then sleep in growing steps."""
        got = self._take()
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
            got = self._take()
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
            got = self._take()
            if got is not None:
                self.spin.waited(clock() - started)
                return got
            if pause < MAX_SLEEP_S:
                pause = min(2.0 * pause, MAX_SLEEP_S)
            now = clock()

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


class ShmPhysicsTransport(_ShmTransport):
    """The physics side: creates (or replaces a stale) segment and holds its lock.

    Raises LinkError if another live physics holds the segment."""

    def __init__(self, path: Path, spin_s: float = DEFAULT_SPIN_S) -> None:
        super().__init__(path, spin_s)
        fd = _lock_fresh(self.path, "physics", SEGMENT_SIZE)
        self._attach(fd, TO_PHYSICS_OFFSET, TO_FIRMWARE_OFFSET)
        assert self._map is not None
        _SEGMENT_HEAD.pack_into(self._map, 0, SEGMENT_MAGIC, LAYOUT_VERSION, 0,
                                os.getpid() & 0xFFFFFFFF)

    def open(self, deadline: float | None) -> bool:
        return True

    def close(self) -> None:
        """Unmap and remove the segment (if it is still this physics' file)."""
        self._release(self.path)


class ShmFirmwareTransport(_ShmTransport):
    """The firmware side: takes the firmware's lock and maps a live physics' segment.

    Args:
        path: the segment file; the lock is the file next to it with the suffix ``.firmware``.
        retry_interval_s: interval at which a missing or stale segment is looked for again [s].
        spin_s: wall time a wait polls before it sleeps [s] (0: sleep at once).
    """

    def __init__(self, path: Path, retry_interval_s: float = DEFAULT_RETRY_INTERVAL_S,
                 spin_s: float = DEFAULT_SPIN_S) -> None:
        super().__init__(path, spin_s)
        self.retry_interval_s = check_interval("retry_interval_s", retry_interval_s)
        self.lock_path = self.path.with_name(self.path.name + ".firmware")
        self._lock_fd: int | None = None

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

    def open(self, deadline: float | None) -> bool:
        """Take the firmware's lock (HandshakeRefused if another firmware holds it), then
        wait until a live physics holds the segment and map it; False at the deadline."""
        if self._lock_fd is None:
            try:
                self._lock_fd = _lock_fresh(self.lock_path, "firmware", 0)
            except LinkError as error:
                raise HandshakeRefused(str(error)) from None
        while self._map is None:
            fd = self._open_live_segment()
            if fd is not None:
                self._attach(fd, TO_FIRMWARE_OFFSET, TO_PHYSICS_OFFSET)
                break
            now = time.monotonic()
            if deadline is not None and now >= deadline:
                return False
            pause = self.retry_interval_s
            time.sleep(pause if deadline is None else min(pause, deadline - now))
        return True

    def close(self) -> None:
        """Unmap the segment and remove the firmware's lock."""
        self._release(None)
        if self._lock_fd is not None:
            _unlink_if_ours(self._lock_fd, self.lock_path)
            os.close(self._lock_fd)
            self._lock_fd = None


class ShmPhysicsLink(PhysicsLink):
    """The physics end over shared memory: a PhysicsLink on a fresh segment.

    Args:
        path: the segment file; default ``/dev/shm/hornet-link-0`` (see segment_path).
        spin_s: wall time a wait polls before it sleeps [s] (0: sleep at once).
        silence_timeout_s, log: as PhysicsLink (nothing is re-sent, so no retry interval).

    Raises LinkError if another live physics holds the segment.
    """

    def __init__(self, path: str | Path | None = None, *,
                 silence_timeout_s: float | None = DEFAULT_SILENCE_TIMEOUT_S,
                 spin_s: float = DEFAULT_SPIN_S, log: logging.Logger | None = None) -> None:
        super().__init__(ShmPhysicsTransport(Path(path) if path is not None else segment_path(0),
                                             spin_s),
                         silence_timeout_s=silence_timeout_s, log=log)


class ShmFirmwareLink(FirmwareLink):
    """The firmware end over shared memory: a FirmwareLink that maps a live physics' segment.

    Args:
        path: the segment file; default ``/dev/shm/hornet-link-0`` (see segment_path).
        retry_interval_s: interval at which a missing or stale segment is looked for again [s].
        spin_s: wall time a wait polls before it sleeps [s] (0: sleep at once).
        name, silence_timeout_s, log: as FirmwareLink.
    """

    def __init__(self, path: str | Path | None = None, *, name: str = "firmware-emul",
                 retry_interval_s: float = DEFAULT_RETRY_INTERVAL_S,
                 silence_timeout_s: float | None = DEFAULT_SILENCE_TIMEOUT_S,
                 spin_s: float = DEFAULT_SPIN_S, log: logging.Logger | None = None) -> None:
        self.shm = ShmFirmwareTransport(Path(path) if path is not None else segment_path(0),
                                        retry_interval_s, spin_s)
        super().__init__(self.shm, name=name, silence_timeout_s=silence_timeout_s, log=log)

    @property
    def lock_path(self) -> Path:
        """The firmware's lock file beside the segment."""
        return self.shm.lock_path
