"""Fixtures of the interop tests: a real vehicle, started as a user starts it.

``start_vehicle(...)`` runs ``sitl --instance N --speedup X ...`` on a free instance number
(30 and up, its TCP, link and API ports all free), waits for its READY line and returns the
ports; every vehicle a test started is stopped with SIGTERM (its clean stop) afterwards.
``pymavlink_link(...)`` opens a MAVLink 2 pymavlink connection as a ground station.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

os.environ["MAVLINK20"] = "1"
from pymavlink import mavutil  # noqa: E402

if mavutil.mavlink.WIRE_PROTOCOL_VERSION != "2.0":
    # mavutil was imported before MAVLINK20 was set: load the MAVLink 2 dialect now.
    mavutil.set_dialect("ardupilotmega")

INSTANCE_FIRST = 30
INSTANCE_LAST = 199
LAUNCH_TRIES = 3
"""Launches that may end before READY (ports taken meanwhile) before start_vehicle gives up."""
READY_TIMEOUT_S = 60.0
"""Wall seconds a vehicle may take to print READY (a loaded 2-core machine)."""
STOP_TIMEOUT_S = 10.0
"""Wall seconds a vehicle may take to stop after SIGTERM before it is killed."""
DEFAULT_SPEEDUP = "4"
"""Simulated seconds per wall second of the interop vehicles: about what this 2-core machine
sustains with the clients running (it runs at ``max`` when it cannot keep up)."""


@dataclass(frozen=True)
class RunningVehicle:
    """One started vehicle: its ports on 127.0.0.1 and its process.

    Attributes:
        instance: SITL instance N.
        sysid: MAVLink system id (1 + N).
        tcp_port: the TCP server (5760 + 10 N).
        api_port: the UDP port the vehicle sends to for an API client (14540 + N).
        out_ports: UDP ports given with ``--out`` (a client listens there with udpin).
        ready_line: the READY line as printed.
        process: the ``sitl`` process.
        log_path: where its standard error (both children's output) goes.
    """

    instance: int
    sysid: int
    tcp_port: int
    api_port: int
    out_ports: tuple[int, ...]
    ready_line: str
    process: subprocess.Popen
    log_path: Path

    def log_text(self) -> str:
        """The vehicle's output so far (for assertion messages)."""
        try:
            return self.log_path.read_text(errors="replace")[-4000:]
        except OSError:
            return ""


def _udp_free(port: int) -> bool:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        try:
            s.bind(("127.0.0.1", port))
        except OSError:
            return False
    return True


def _tcp_free(port: int) -> bool:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind(("127.0.0.1", port))
        except OSError:
            return False
    return True


def instance_ports_free(instance: int) -> bool:
    """True when instance N's TCP (5760+10N), link (9002+10N) and API (14540+N) ports are free."""
    return (_tcp_free(5760 + 10 * instance) and _udp_free(9002 + 10 * instance)
            and _udp_free(14540 + instance))


def free_udp_port() -> int:
    """A UDP port on 127.0.0.1 that nothing is bound to now (never 14550)."""
    while True:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.bind(("127.0.0.1", 0))
            port = s.getsockname()[1]
        if port != 14550:
            return port


def _candidate_instances() -> Iterator[int]:
    """Instance numbers to try, starting at one spread by the process id (so two test runs at
    once rarely try the same numbers)."""
    span = INSTANCE_LAST - INSTANCE_FIRST + 1
    start = os.getpid() % span
    for k in range(span):
        yield INSTANCE_FIRST + (start + k) % span


def _launch(tmp_dir: Path, instance: int, out_ports: tuple[int, ...], speedup: str,
            extra: tuple[str, ...]) -> RunningVehicle | None:
    """Start ``sitl`` on ``instance``; None when it ended before READY (ports taken meanwhile)."""
    log_path = tmp_dir / f"sitl-{instance}.log"
    argv = [sys.executable, "-m", "sitl", "--instance", str(instance), "--speedup", speedup,
            *(a for p in out_ports for a in ("--out", f"udp:127.0.0.1:{p}")),
            "--dataflash-dir", str(tmp_dir / f"logs-{instance}"), *extra]
    with open(log_path, "w") as log:
        process = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=log, text=True,
                                   cwd=tmp_dir, env=dict(os.environ, PYTHONUNBUFFERED="1"))
    lines: list[str] = []
    got_ready = threading.Event()

    def read_stdout() -> None:
        for line in iter(process.stdout.readline, ""):
            lines.append(line.rstrip("\n"))
            if line.startswith("READY "):
                got_ready.set()

    threading.Thread(target=read_stdout, daemon=True).start()
    deadline = time.monotonic() + READY_TIMEOUT_S
    while not got_ready.wait(0.05):
        if process.poll() is not None:
            return None
        if time.monotonic() > deadline:
            _stop(process)
            raise RuntimeError(f"no READY from sitl --instance {instance} within "
                               f"{READY_TIMEOUT_S} s: {log_path.read_text()[-2000:]}")
    ready = next(line for line in lines if line.startswith("READY "))
    fields = dict(item.split("=", 1) for item in ready.split()[1:])
    return RunningVehicle(instance=instance, sysid=int(fields["sysid"]),
                          tcp_port=int(fields["tcp"].rsplit(":", 1)[1]),
                          api_port=14540 + instance, out_ports=out_ports, ready_line=ready,
                          process=process, log_path=log_path)


def _stop(process: subprocess.Popen) -> None:
    """SIGTERM (the clean stop), then SIGKILL if it has not ended in STOP_TIMEOUT_S."""
    if process.poll() is None:
        process.send_signal(signal.SIGTERM)
        try:
            process.wait(STOP_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()


VehicleStarter = Callable[..., RunningVehicle]


@pytest.fixture
def start_vehicle(tmp_path: Path) -> Iterator[VehicleStarter]:
    """``start_vehicle(outs=0, speedup=DEFAULT_SPEEDUP, extra=())`` starts a vehicle on a free
    instance with ``outs`` extra UDP outs on free ports; all are stopped after the test."""
    started: list[RunningVehicle] = []

    def start(outs: int = 0, speedup: str = DEFAULT_SPEEDUP,
              extra: tuple[str, ...] = ()) -> RunningVehicle:
        failed: list[Path] = []
        for instance in _candidate_instances():
            if not instance_ports_free(instance):
                continue
            out_ports = tuple(free_udp_port() for _ in range(outs))
            vehicle = _launch(tmp_path, instance, out_ports, speedup, tuple(extra))
            if vehicle is not None:
                started.append(vehicle)
                return vehicle
            failed.append(tmp_path / f"sitl-{instance}.log")
            if len(failed) == LAUNCH_TRIES:
                raise RuntimeError(f"sitl ended before READY {LAUNCH_TRIES} times; last output: "
                                   + failed[-1].read_text()[-2000:])
        raise RuntimeError(f"no free SITL instance in {INSTANCE_FIRST}..{INSTANCE_LAST}")

    yield start
    for vehicle in started:
        _stop(vehicle.process)


def pymavlink_link(address: str, sysid: int = 255, compid: int = 190):
    """A pymavlink connection (MAVLink 2) as a ground station, e.g. ``tcp:127.0.0.1:6060`` or
    ``udpin:127.0.0.1:PORT``."""
    return mavutil.mavlink_connection(address, source_system=sysid, source_component=compid,
                                      autoreconnect=False)


GCS_HEARTBEAT_PERIOD_S = 1.0
"""Wall seconds between the ground station's heartbeats (QGC, MAVProxy: 1 Hz)."""


class GroundLink:
    """A pymavlink ground station (sysid 255, compid 190 as QGroundControl) that records every
    message it receives and sends its 1 Hz heartbeat while it waits.

    Attributes:
        conn: the pymavlink connection.
        target: the vehicle's system id.
        received: every message received, in order of arrival.
    """

    def __init__(self, address: str, target: int) -> None:
        self.conn = pymavlink_link(address)
        self.target = target
        self.received: list = []
        self._next_heartbeat = 0.0

    @property
    def mav(self):
        return self.conn.mav

    def _heartbeat_if_due(self) -> None:
        now = time.monotonic()
        if now >= self._next_heartbeat and getattr(self.conn, "last_address", True):
            self.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GCS,
                                    mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            self._next_heartbeat = now + GCS_HEARTBEAT_PERIOD_S

    def wait(self, message_type: str | tuple[str, ...], accept: Callable[..., bool] | None = None,
             timeout: float = 5.0, what: str = ""):
        """The next message of ``message_type`` from the vehicle (component 1) that
        ``accept`` takes, within ``timeout`` wall seconds; fails the test otherwise."""
        types = (message_type,) if isinstance(message_type, str) else message_type
        deadline = time.monotonic() + timeout
        while True:
            self._heartbeat_if_due()
            left = deadline - time.monotonic()
            if left <= 0:
                seen = sorted({m.get_type() for m in self.received[-200:]})
                pytest.fail(f"no {'/'.join(types)} {what} within {timeout} s; recently seen: "
                            f"{seen}")
            message = self.conn.recv_match(blocking=True, timeout=min(left, 0.1))
            if message is None or message.get_type() == "BAD_DATA":
                continue
            self.received.append(message)
            if (message.get_type() in types and message.get_srcSystem() == self.target
                    and message.get_srcComponent() == 1
                    and (accept is None or accept(message))):
                return message

    def command(self, command: int, *params: float, timeout: float = 1.0):
        """COMMAND_LONG to the autopilot; returns its COMMAND_ACK (addressed to us)."""
        padded = [float(p) for p in params] + [0.0] * (7 - len(params))
        self.mav.command_long_send(self.target, 1, command, 0, *padded)
        return self.wait("COMMAND_ACK", lambda a: a.command == command
                         and a.target_system in (0, 255), timeout, f"for command {command}")

    def close(self) -> None:
        self.conn.close()


@pytest.fixture
def ground_link() -> Iterator[Callable[[str, int], GroundLink]]:
    """``ground_link(address, sysid)`` opens a GroundLink; all are closed after the test."""
    links: list[GroundLink] = []

    def open_link(address: str, target: int) -> GroundLink:
        link = GroundLink(address, target)
        links.append(link)
        return link

    yield open_link
    for link in links:
        link.close()
