"""MAVLink transports: a UDP link that sends to a fixed ground-station address, a TCP server
that accepts several clients, and the parser of ``--out udp:HOST:PORT`` options.

Every link is non-blocking: ``receive(now_us)`` asks the kernel once which of its sockets
have something to read (one ``epoll``/``kqueue`` call through ``selectors``), reads only
those, and returns the datagrams or byte chunks that arrived, each tagged with the peer it
came from; ``send_to`` answers one peer; ``broadcast`` sends telemetry to every peer.
``LinkPoller`` asks every socket link of a server at once: each link's selector is itself a
descriptor, readable when one of the link's sockets is, so one system call per update (about
1 us, where a selector call per link costs about 1 us each) says which links to read.

A peer is a hashable key: the (host, port) address for UDP, ("tcp", n) for the n-th accepted
TCP client. Socket errors of a peer (a refused datagram, a reset connection) are counted in
``errors`` and never raised; a TCP client that disconnects is dropped and reported once by
``closed_peers()``.

Times are integer microseconds of the firmware's simulated clock.
"""

from __future__ import annotations

import selectors
import socket
from collections.abc import Hashable, Sequence
from dataclasses import dataclass
from typing import Protocol

Peer = Hashable
Address = tuple[str, int]

MAX_DATAGRAMS_PER_POLL = 256
"""A UDP link reads at most this many datagrams per update (a flood cannot stall the loop; the
rest waits in the socket buffer)."""

MAX_TCP_BYTES_PER_POLL = 65536
"""A TCP client's bytes read per update."""

TCP_OUTBOX_LIMIT = 1 << 20
"""Bytes queued for a slow TCP client before the client is dropped [bytes]."""

PEER_TIMEOUT_US = 10_000_000
"""A UDP peer that has been silent this long no longer gets telemetry (it is still answered
when it talks again) [us]."""


def parse_out(spec: str) -> Address:
    """The (host, port) of an ``--out`` option, e.g. ``"udp:127.0.0.1:14551"``.

    Raises ValueError naming the text for anything that is not ``udp:HOST:PORT`` with a port in
    1..65535.
    """
    if not isinstance(spec, str):
        raise ValueError(f"--out must be text like udp:127.0.0.1:14551, got {spec!r}")
    parts = spec.strip().split(":")
    if len(parts) != 3 or parts[0].lower() != "udp":
        raise ValueError(f"--out must be udp:HOST:PORT (e.g. udp:127.0.0.1:14551), got {spec!r}")
    host, port_text = parts[1], parts[2]
    if not host:
        raise ValueError(f"--out {spec!r}: empty host")
    try:
        port = int(port_text)
    except ValueError:
        raise ValueError(f"--out {spec!r}: port {port_text!r} is not a number") from None
    if not 1 <= port <= 65535:
        raise ValueError(f"--out {spec!r}: port {port} outside 1..65535")
    return host, port


@dataclass(frozen=True)
class InstanceEndpoints:
    """Default endpoints of SITL instance N (DESIGN.md section 5).

    Attributes:
        sysid: MAVLink system id, 1 + N
        udp_targets: UDP out links: the GCS (127.0.0.1:14550) and the API client
            (127.0.0.1:14540 + N)
        tcp_bind: TCP server address, 127.0.0.1:5760 + 10 N
    """

    sysid: int
    udp_targets: tuple[Address, ...]
    tcp_bind: Address

    @classmethod
    def for_instance(cls, instance: int, host: str = "127.0.0.1") -> InstanceEndpoints:
        """The defaults of instance ``instance`` (0..254); ValueError outside that range."""
        if isinstance(instance, bool) or not isinstance(instance, int) or not 0 <= instance <= 254:
            raise ValueError(f"instance must be an integer in 0..254, got {instance!r}")
        return cls(
            sysid=1 + instance,
            udp_targets=((host, 14550), (host, 14540 + instance)),
            tcp_bind=(host, 5760 + 10 * instance),
        )


class UdpOutLink:
    """UDP from an ephemeral local port to a fixed target (a GCS listening there).

    Replies go to the address a message came from; telemetry (``broadcast``) goes to the fixed
    target and to every peer heard within PEER_TIMEOUT_US.

    Args:
        target: (host, port) the telemetry is sent to
        bind: local address; port 0 = ephemeral
    """

    def __init__(self, target: Address = ("127.0.0.1", 14550),
                 bind: Address = ("127.0.0.1", 0)) -> None:
        self.target: Address = (str(target[0]), int(target[1]))
        self.name = f"udp:{self.target[0]}:{self.target[1]}"
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._sock.setblocking(False)
        self._sock.bind(bind)
        self._readable = selectors.DefaultSelector()
        self._readable.register(self._sock, selectors.EVENT_READ)
        self._last_heard: dict[Address, int] = {}
        self.errors = 0

    @property
    def local_address(self) -> Address:
        """The (host, port) this link sends from and receives on."""
        host, port = self._sock.getsockname()[:2]
        return str(host), int(port)

    def fileno(self) -> int:
        """A descriptor that is readable when a datagram waits (the link's selector)."""
        return self._readable.fileno()

    def receive(self, now_us: int) -> list[tuple[Peer, bytes]]:
        """The datagrams waiting now (at most MAX_DATAGRAMS_PER_POLL), with their senders."""
        received: list[tuple[Peer, bytes]] = []
        if not self._readable.select(0):
            return received
        for _ in range(MAX_DATAGRAMS_PER_POLL):
            try:
                data, address = self._sock.recvfrom(65535)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:
                # ICMP port unreachable of an earlier datagram surfaces here on Linux
                self.errors += 1
                continue
            peer = (str(address[0]), int(address[1]))
            self._last_heard[peer] = now_us
            received.append((peer, data))
        return received

    def send_to(self, peer: Peer, data: bytes) -> None:
        """Send one frame to one peer (an address)."""
        try:
            self._sock.sendto(data, peer)  # type: ignore[arg-type,call-overload]
        except OSError:
            self.errors += 1

    def queued_bytes(self, peer: Peer) -> int:
        """Bytes waiting to go to ``peer``: UDP queues nothing (a datagram is sent or lost)."""
        return 0

    def broadcast(self, data: bytes, now_us: int) -> None:
        """Send one frame to the target and to every recently heard peer."""
        self.send_to(self.target, data)
        stale = []
        for peer, heard in self._last_heard.items():
            if now_us - heard > PEER_TIMEOUT_US:
                stale.append(peer)
            elif peer != self.target:
                self.send_to(peer, data)
        for peer in stale:
            del self._last_heard[peer]

    def closed_peers(self) -> list[Peer]:
        """UDP has no connections: always empty."""
        return []

    def close(self) -> None:
        self._readable.close()
        self._sock.close()


class _TcpClient:
    def __init__(self, sock: socket.socket) -> None:
        self.sock = sock
        self.outbox = bytearray()


class TcpServerLink:
    """A TCP server accepting several clients, each its own peer.

    Args:
        bind: (host, port) to listen on; port 0 = ephemeral (tests)
    """

    def __init__(self, bind: Address = ("127.0.0.1", 5760)) -> None:
        self._listener = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self._listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self._listener.setblocking(False)
        try:
            self._listener.bind(bind)
        except OSError as error:
            self._listener.close()
            raise OSError(f"cannot listen on TCP {bind[0]}:{bind[1]}: {error.strerror} "
                          "(another vehicle on this instance?)") from None
        self._listener.listen(8)
        host, port = self._listener.getsockname()[:2]
        self.name = f"tcp:{host}:{port}"
        self._readable = selectors.DefaultSelector()  # the listener and every client
        self._readable.register(self._listener, selectors.EVENT_READ, None)
        self._clients: dict[Peer, _TcpClient] = {}
        self._closed: list[Peer] = []
        self._accepted = 0
        self.errors = 0

    @property
    def local_address(self) -> Address:
        host, port = self._listener.getsockname()[:2]
        return str(host), int(port)

    @property
    def peer_count(self) -> int:
        """Clients connected now."""
        return len(self._clients)

    def fileno(self) -> int:
        """A descriptor that is readable when a client connects or sends (the selector of the
        listener and every client)."""
        return self._readable.fileno()

    def has_pending(self) -> bool:
        """Work that does not wait for a socket to be readable: bytes a client's socket did
        not take yet (``receive`` goes on sending them), or a disconnect not yet reported by
        ``closed_peers``."""
        if self._closed:
            return True
        for client in self._clients.values():
            if client.outbox:
                return True
        return False

    def receive(self, now_us: int) -> list[tuple[Peer, bytes]]:
        """Accept waiting clients, read what each client sent, and go on sending what a
        client's socket did not take before."""
        received: list[tuple[Peer, bytes]] = []
        for key, _ in self._readable.select(0):
            peer = key.data
            if peer is None:
                self._accept_waiting()
                continue
            client = self._clients.get(peer)
            if client is None:
                continue
            try:
                data = client.sock.recv(MAX_TCP_BYTES_PER_POLL)
            except (BlockingIOError, InterruptedError):
                continue
            except OSError:
                self._drop(peer)
                continue
            if not data:
                self._drop(peer)
                continue
            received.append((peer, data))
        for peer, client in list(self._clients.items()):
            if client.outbox:
                self._flush(peer, client)
        return received

    def _accept_waiting(self) -> None:
        while True:
            try:
                sock, _ = self._listener.accept()
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                self.errors += 1
                return
            sock.setblocking(False)
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            peer = ("tcp", self._accepted)
            self._clients[peer] = _TcpClient(sock)
            self._readable.register(sock, selectors.EVENT_READ, peer)
            self._accepted += 1

    def send_to(self, peer: Peer, data: bytes) -> None:
        client = self._clients.get(peer)
        if client is None:
            return
        client.outbox += data
        self._flush(peer, client)

    def queued_bytes(self, peer: Peer) -> int:
        """Bytes waiting in ``peer``'s outbox (a bulk sender keeps this low)."""
        client = self._clients.get(peer)
        return len(client.outbox) if client is not None else 0

    def broadcast(self, data: bytes, now_us: int) -> None:
        for peer in list(self._clients):
            self.send_to(peer, data)

    def closed_peers(self) -> list[Peer]:
        """Peers that disconnected since the last call."""
        closed, self._closed = self._closed, []
        return closed

    def _flush(self, peer: Peer, client: _TcpClient) -> None:
        if not client.outbox:
            return
        try:
            sent = client.sock.send(client.outbox)
        except (BlockingIOError, InterruptedError):
            sent = 0
        except OSError:
            self._drop(peer)
            return
        del client.outbox[:sent]
        if len(client.outbox) > TCP_OUTBOX_LIMIT:
            self.errors += 1
            self._drop(peer)

    def _drop(self, peer: Peer) -> None:
        client = self._clients.pop(peer, None)
        if client is None:
            return
        self._readable.unregister(client.sock)
        try:
            client.sock.close()
        except OSError:
            self.errors += 1
        self._closed.append(peer)

    def close(self) -> None:
        for peer in list(self._clients):
            self._drop(peer)
        self._readable.close()
        self._listener.close()


class Link(Protocol):
    """What the server needs of a transport (UdpOutLink, TcpServerLink, or an in-process one
    such as the ``gcs fly`` runner's)."""

    name: str

    def receive(self, now_us: int) -> list[tuple[Peer, bytes]]: ...

    def send_to(self, peer: Peer, data: bytes) -> None: ...

    def broadcast(self, data: bytes, now_us: int) -> None: ...

    def queued_bytes(self, peer: Peer) -> int: ...

    def closed_peers(self) -> list[Peer]: ...

    def close(self) -> None: ...


@dataclass(frozen=True, slots=True)
class LinkInput:
    """What one link had for the server in one poll: the peers that disconnected since the
    last poll, then the bytes that arrived, each with its peer."""

    link: int
    closed: list[Peer]
    received: list[tuple[Peer, bytes]]


class LinkPoller:
    """Reads every link that has something, asking the socket links together.

    The selectors of the socket links are registered in one outer selector (an epoll or
    kqueue descriptor is readable when one of its sockets is), so ``poll`` makes one system
    call for all of them and reads only the links it names, and the TCP links that still have
    bytes to send or a disconnect to report. A link that is not a socket link (an in-process
    transport) is read at every poll.

    Args:
        links: the server's links, in its order (LinkInput.link indexes them)
    """

    def __init__(self, links: Sequence[Link]) -> None:
        self._links: tuple[Link, ...] = tuple(links)
        self._ready = selectors.DefaultSelector()
        self._tcp: list[tuple[int, TcpServerLink]] = []
        self._in_process: list[int] = []
        for index, link in enumerate(self._links):
            if isinstance(link, UdpOutLink | TcpServerLink):
                self._ready.register(link.fileno(), selectors.EVENT_READ, index)
                if isinstance(link, TcpServerLink):
                    self._tcp.append((index, link))
            else:
                self._in_process.append(index)

    def poll(self, now_us: int) -> list[LinkInput]:
        """What every link with something has now, in link order (empty: nothing at all)."""
        indexes = [key.data for key, _ in self._ready.select(0)]
        for index, tcp in self._tcp:
            if tcp.has_pending():
                indexes.append(index)
        indexes += self._in_process
        inputs: list[LinkInput] = []
        for index in sorted(set(indexes)):
            link = self._links[index]
            closed = link.closed_peers()
            received = link.receive(now_us)
            if closed or received:
                inputs.append(LinkInput(index, closed, received))
        return inputs

    def close(self) -> None:
        self._ready.close()


__all__ = [
    "Address", "InstanceEndpoints", "Link", "LinkInput", "LinkPoller", "MAX_DATAGRAMS_PER_POLL",
    "PEER_TIMEOUT_US", "Peer", "TcpServerLink", "UdpOutLink", "parse_out",
]
