"""The UDP transport of the physics <-> firmware link (loopback by default).

The physics binds the link port of its instance, 127.0.0.1:9002 + 10 N, and waits; a firmware
connects to it from an ephemeral port. Every datagram is one codec message
(``sitl/link/codec.py``); the protocol over it (handshake, lockstep, re-sends on silence,
refusals, BYE) is the link ends' (``sitl/link/ends.py``, ``sitl/link/session.py``): this module
only moves datagrams. UDP may lose one, so the sessions re-send (``docs/link-protocol.md``,
section 5). A source is the peer's (host, port).

Waiting (sitl/link/waiting.py): the socket is non-blocking; a wait polls it for the spin
window, yielding the core between polls, then sleeps in ``select`` until a datagram arrives or
the deadline passes.
"""

from __future__ import annotations

import logging
import os
import select
import socket
import time

from sitl.link.codec import LinkError
from sitl.link.ends import DropReport, FirmwareLink, PhysicsLink, unreported_drop
from sitl.link.session import DEFAULT_RETRY_INTERVAL_S, DEFAULT_SILENCE_TIMEOUT_S
from sitl.link.waiting import DEFAULT_SPIN_S, SpinPolicy

Address = tuple[str, int]

BASE_PORT = 9002  #: link port of instance 0
PORT_STRIDE = 10  #: instance N uses BASE_PORT + PORT_STRIDE * N
_MAX_DATAGRAM = 65536


def link_address(instance: int = 0, host: str = "127.0.0.1") -> Address:
    """The physics link endpoint of instance N: (host, 9002 + 10 N)."""
    if not (isinstance(instance, int) and 0 <= instance <= 6000):
        raise ValueError(f"instance {instance!r} must be an integer in 0..6000")
    return (host, BASE_PORT + PORT_STRIDE * instance)


def format_address(address: object) -> str:
    """``HOST:PORT`` of a (host, port) address; ``?`` for anything else."""
    if isinstance(address, tuple) and len(address) >= 2:
        return f"{address[0]}:{address[1]}"
    return "?"


def _bound_socket(bind: Address, role: str) -> socket.socket:
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        sock.bind(bind)
    except OSError as error:
        sock.close()
        raise LinkError(f"{role}: cannot bind the link to {bind[0]}:{bind[1]}: {error}") from None
    return sock


class UdpTransport:
    """One UDP socket of a link end.

    Args:
        sock: a bound UDP socket (made non-blocking here).
        peer: where a firmware end sends (the physics' address); None on the physics end.
        spin_s: wall time a wait polls the socket before it sleeps [s] (0: sleep at once).
    """

    lossless = False

    def __init__(self, sock: socket.socket, peer: Address | None = None,
                 spin_s: float = DEFAULT_SPIN_S) -> None:
        self.sock = sock
        self.peer = peer
        self.spin = SpinPolicy(spin_s)
        self.drop: DropReport = unreported_drop
        sock.setblocking(False)

    @property
    def address(self) -> Address:
        """The local (host, port) the socket is bound to."""
        host, port = self.sock.getsockname()[:2]
        return (host, port)

    @property
    def where(self) -> str:
        return format_address(self.address)

    def describe(self, source: object) -> str:
        return format_address(source)

    def open(self, deadline: float | None) -> bool:
        """Nothing to wait for: a datagram can be sent at once."""
        return True

    def send(self, data: bytes, destination: object) -> bool:
        try:
            self.sock.sendto(data, destination)  # type: ignore[call-overload]
        except BlockingIOError:  # the socket's send buffer is full: as good as lost
            return False
        return True

    def receive(self, deadline: float | None) -> tuple[bytes, object] | None:
        sock = self.sock
        recvfrom = sock.recvfrom
        clock = time.monotonic
        started: float | None = None
        spin_end = 0.0
        while True:
            try:
                got = recvfrom(_MAX_DATAGRAM)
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
            return got

    def close(self) -> None:
        self.sock.close()


class UdpPhysicsLink(PhysicsLink):
    """The physics end over UDP: a PhysicsLink on a socket bound to the link port.

    Args:
        bind: local address; default 127.0.0.1:9002 (instance 0, see link_address). Port 0
            binds an ephemeral port (tests); read it back from ``address``.
        spin_s: wall time a wait polls the socket before it sleeps [s] (0: sleep at once;
            see sitl/link/waiting.py).
        sock: an already bound UDP socket to use instead of binding ``bind``.
        retry_interval_s, silence_timeout_s, log: as PhysicsLink.
    """

    def __init__(self, bind: Address | None = None, *,
                 retry_interval_s: float = DEFAULT_RETRY_INTERVAL_S,
                 silence_timeout_s: float | None = DEFAULT_SILENCE_TIMEOUT_S,
                 spin_s: float = DEFAULT_SPIN_S, log: logging.Logger | None = None,
                 sock: socket.socket | None = None) -> None:
        if sock is None:
            sock = _bound_socket(bind if bind is not None else link_address(0), "physics")
        self.udp = UdpTransport(sock, None, spin_s)
        super().__init__(self.udp, retry_interval_s=retry_interval_s,
                         silence_timeout_s=silence_timeout_s, log=log)

    @property
    def address(self) -> Address:
        """The local (host, port) the link is bound to."""
        return self.udp.address


class UdpFirmwareLink(FirmwareLink):
    """The firmware end over UDP: a FirmwareLink on an ephemeral socket, talking to the
    physics at ``physics``.

    Args:
        physics: the physics link address (default 127.0.0.1:9002, instance 0).
        bind: local address (default an ephemeral port on 127.0.0.1).
        spin_s: wall time a wait polls the socket before it sleeps [s] (0: sleep at once).
        sock: an already bound UDP socket to use instead of binding ``bind``.
        name, retry_interval_s, silence_timeout_s, log: as FirmwareLink.
    """

    def __init__(self, physics: Address | None = None, *, name: str = "firmware-emul",
                 bind: Address = ("127.0.0.1", 0),
                 retry_interval_s: float = DEFAULT_RETRY_INTERVAL_S,
                 silence_timeout_s: float | None = DEFAULT_SILENCE_TIMEOUT_S,
                 spin_s: float = DEFAULT_SPIN_S, log: logging.Logger | None = None,
                 sock: socket.socket | None = None) -> None:
        if sock is None:
            sock = _bound_socket(bind, "firmware")
        self.udp = UdpTransport(sock, physics if physics is not None else link_address(0),
                                spin_s)
        super().__init__(self.udp, name=name, retry_interval_s=retry_interval_s,
                         silence_timeout_s=silence_timeout_s, log=log)
