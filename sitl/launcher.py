"""`sitl`: one vehicle, as two supervised OS processes.

The launcher starts the physics (`sitl physics`) and the flight controller (`firmware-emul`)
as separate processes wired by the link of instance N, waits until the firmware reports
MAVLink up, prints exactly one line

    READY sysid=<n> udp=<host:port,...> tcp=<host:port>

and supervises: when the physics ends the run (``--duration`` reached) both stop and the exit
status is 0; when either process dies otherwise, the other is stopped and the launcher exits
with status 1 and a message naming the process and its exit status or signal. Ctrl-C or
SIGTERM stops both cleanly (exit status 0).
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TextIO

from sitl.link.kinds import DEFAULT_LINK, link_kind

READY_TIMEOUT_S = 60.0
MAX_INSTANCE = 254
PR_SET_PDEATHSIG = 1  #: prctl option: the signal a child gets when its parent dies
CHILD_LINES_KEPT = 50  #: a child's last output lines kept for the exit message
STOP_TIMEOUT_S = 5.0


@dataclass
class Child:
    """One supervised process."""

    name: str
    argv: list[str]
    process: subprocess.Popen | None = None
    lines: deque[str] = field(default_factory=lambda: deque(maxlen=CHILD_LINES_KEPT))

    def describe_exit(self) -> str:
        code = self.process.returncode if self.process else None
        if code is None:
            return "is still running"
        if code < 0:
            try:
                name = signal.Signals(-code).name
            except ValueError:
                name = str(-code)
            return f"was killed by signal {name}"
        return f"exited with status {code}"


def instance_ports(instance: int, link: str = DEFAULT_LINK) -> list[tuple[str, int]]:
    """The local ports instance N binds on loopback: its TCP server 5760 + 10 N and the UDP
    ports of its link (on the UDP link, the physics' port 9002 + 10 N), as (kind, port) with
    kind "TCP" or "UDP"."""
    return [("TCP", 5760 + 10 * instance),
            *(("UDP", port) for port in link_kind(link).udp_ports(instance))]


def port_taken(kind: str, port: int, host: str = "127.0.0.1") -> str | None:
    """Why (kind, port) cannot be bound now (the OS's reason), or None when it can. A TCP
    port held only by closing connections (TIME_WAIT) counts as free, as the vehicle's TCP
    server binds it with SO_REUSEADDR."""
    if port > 65535:
        return "beyond port 65535"
    with socket.socket(socket.AF_INET,
                       socket.SOCK_STREAM if kind == "TCP" else socket.SOCK_DGRAM) as probe:
        if kind == "TCP":
            probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            probe.bind((host, port))
        except OSError as error:
            return error.strerror or str(error)
    return None


def instance_in_use(instance: int, link: str = DEFAULT_LINK) -> str | None:
    """What of instance N is taken (``TCP 127.0.0.1:6310: Address already in use``), or None
    when a vehicle can start on it."""
    for kind, port in instance_ports(instance, link):
        reason = port_taken(kind, port)
        if reason is not None:
            return f"{kind} 127.0.0.1:{port}: {reason}"
    return None


def free_instance(start: int = 0, link: str = DEFAULT_LINK) -> int | None:
    """The first instance from ``start`` whose ports are free, or None if none up to 254."""
    for instance in range(start, MAX_INSTANCE + 1):
        if instance_in_use(instance, link) is None:
            return instance
    return None


def child_commands(physics_args: Sequence[str], firmware_args: Sequence[str]
                   ) -> tuple[Child, Child]:
    """The two processes, run with this interpreter (so a venv's packages are theirs too)."""
    py = sys.executable
    return (Child("physics", [py, "-m", "sitl", "physics", *physics_args]),
            Child("firmware", [py, "-m", "firmware_emul", *firmware_args]))


def _die_with_parent() -> None:
    """In the child before exec: SIGTERM when the launcher dies, however it dies (Linux's
    PR_SET_PDEATHSIG; elsewhere nothing), so no child outlives a killed launcher."""
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c"), use_errno=True)
        libc.prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
    except (OSError, AttributeError, TypeError):
        pass


def _relay(child: Child, stream, out: TextIO, ready: threading.Event, ready_line: list[str],
           echo: bool) -> None:
    """Copy a child's output lines to ``out`` (prefixed), catching the READY line. It keeps
    reading whatever happens to ``out``, so a child never blocks on a full pipe."""
    for raw in iter(stream.readline, ""):
        line = raw.rstrip("\n")
        child.lines.append(line)
        if line.startswith("READY ") and not ready.is_set():
            ready_line.append(line)
            ready.set()
        elif echo:
            try:
                print(f"[{child.name}] {line}", file=out, flush=True)
            except (OSError, ValueError):
                echo = False  # our own output is gone (closed terminal): keep draining


def run(physics_args: Sequence[str], firmware_args: Sequence[str], out: TextIO | None = None,
        err: TextIO | None = None) -> int:
    """Start, announce and supervise both processes; return the launcher's exit status."""
    out = out or sys.stdout
    err = err or sys.stderr
    physics, firmware = child_commands(physics_args, firmware_args)
    stop = threading.Event()

    def request_stop(signum, frame) -> None:
        stop.set()

    previous = {s: signal.signal(s, request_stop)
                for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)}
    ready = threading.Event()
    ready_line: list[str] = []
    threads = []
    try:
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        for child in (physics, firmware):
            child.process = subprocess.Popen(
                child.argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                encoding="utf-8", errors="replace", env=env, start_new_session=True,
                preexec_fn=_die_with_parent,
            )
            t = threading.Thread(target=_relay, args=(child, child.process.stdout, err, ready,
                                                      ready_line, True), daemon=True)
            t.start()
            threads.append(t)
        deadline = time.monotonic() + READY_TIMEOUT_S
        announced = False
        while True:
            if ready.is_set() and not announced:
                print(ready_line[0], file=out, flush=True)
                announced = True
            if stop.is_set():
                _stop_all((firmware, physics))
                return 0
            for child in (physics, firmware):
                if child.process.poll() is not None:
                    return _one_ended(child, physics, firmware, announced, ready_line, out, err,
                                      threads)
            if not announced and time.monotonic() > deadline:
                print(f"sitl: no READY from the firmware within {READY_TIMEOUT_S} s", file=err)
                _stop_all((firmware, physics))
                return 1
            time.sleep(0.02)
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
        _stop_all((firmware, physics))


def _one_ended(child: Child, physics: Child, firmware: Child, announced: bool,
               ready_line: list[str], out: TextIO, err: TextIO, threads) -> int:
    """A child has ended: a physics that reached its duration ends the run cleanly; anything
    else stops the other and fails, naming who died and how. A firmware that exits 0 does so
    because the physics said BYE, and may be seen first (a fast link: the physics is still
    exiting): the physics' own status then decides."""
    if child is firmware and firmware.process.returncode == 0:
        try:
            physics.process.wait(STOP_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            pass
        if physics.process.returncode is not None:
            child = physics
    if child is physics and physics.process.returncode == 0:
        try:
            firmware.process.wait(STOP_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            _stop_all((firmware,))
        for t in threads:
            t.join(1.0)
        if not announced and ready_line:
            print(ready_line[0], file=out, flush=True)
        return 0
    other = firmware if child is physics else physics
    _stop_all((other,))
    for t in threads:
        t.join(1.0)
    why = child.lines[-1] if child.lines else ""
    print(f"sitl: the {child.name} process {child.describe_exit()}"
          + (f" ({why})" if why else "") + f"; stopped the {other.name}", file=err)
    return 1


def _stop_all(children: Sequence[Child]) -> None:
    """SIGTERM each running child (its clean stop; with a SIGCONT, so that a stopped one
    acts on it at once), then SIGKILL what is left."""
    running = [c for c in children if c.process is not None and c.process.poll() is None]
    for c in running:
        try:
            c.process.send_signal(signal.SIGTERM)
            c.process.send_signal(signal.SIGCONT)
        except ProcessLookupError:
            pass
    for c in running:
        try:
            c.process.wait(STOP_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            c.process.kill()
            c.process.wait()
