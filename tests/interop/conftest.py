"""Fixtures of the interop tests: a real vehicle, started as a user starts it.

``start_vehicle(...)`` runs ``sitl --instance N --speedup X ...`` on a free instance number
(30 and up, its TCP, link and API ports all free), waits for its READY line and returns the
ports; every vehicle a test started is stopped with SIGTERM (its clean stop) afterwards.
``pymavlink_link(...)`` opens a MAVLink 2 pymavlink connection as a ground station, and
``ground_link`` a recording one (GroundLink) that ``setup_hover`` flies to a GUIDED hover.
``mavproxy(master)`` runs MAVProxy as its own process (MavproxyConsole; ``poll_until``,
``arm_when_ready``); ``first_that`` waits on a MAVSDK subscription. The interop modules share
these from here and import no test module.
"""

from __future__ import annotations

import asyncio
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import AsyncIterator, Callable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TypeVar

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
WAIT_S = 30.0
"""Wall seconds any one condition a client waits for may take (startup, arming checks, a
landing)."""
POLL_S = 0.25
"""Wall seconds between two readings of a condition MAVProxy only shows when asked."""
PREARM_CHECK_BIT = 0x10000000
"""SYS_STATUS MAV_SYS_STATUS_PREARM_CHECK: pre-arm checks pass."""
DEFAULT_SPEEDUP = "4"
"""Simulated seconds per wall second of the interop vehicles: about what this 2-core machine
sustains with the clients running (it runs at ``max`` when it cannot keep up)."""
DEFAULT_PARAMS: Mapping[str, float] = {"DISARM_DELAY": 0}
"""Parameters every interop vehicle boots with (``--params``) unless a test gives its own. A
client arms, then takes off in a later command, and the vehicle's clock runs on between the
two at DEFAULT_SPEEDUP: the default DISARM_DELAY of 10 s would be 2.5 s of wall time, which a
slow client on a loaded machine can outlast (the vehicle disarms and refuses the takeoff).
With 0 an armed vehicle waits on the ground; landings still disarm on touchdown."""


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
            params: Mapping[str, float], extra: tuple[str, ...]) -> RunningVehicle | None:
    """Start ``sitl`` on ``instance`` with ``params`` (a --params file); None when it ended
    before READY (ports taken meanwhile)."""
    log_path = tmp_dir / f"sitl-{instance}.log"
    params_path = tmp_dir / f"test-{instance}.parm"
    params_path.write_text("".join(f"{name} {value}\n" for name, value in params.items()))
    argv = [sys.executable, "-m", "sitl", "--instance", str(instance), "--speedup", speedup,
            "--params", str(params_path),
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
    """``start_vehicle(outs=0, speedup=DEFAULT_SPEEDUP, params=DEFAULT_PARAMS, extra=())``
    starts a vehicle on a free instance with ``outs`` extra UDP outs on free ports, booted with
    ``params``; all are stopped after the test."""
    started: list[RunningVehicle] = []

    def start(outs: int = 0, speedup: str = DEFAULT_SPEEDUP,
              params: Mapping[str, float] = DEFAULT_PARAMS,
              extra: tuple[str, ...] = ()) -> RunningVehicle:
        failed: list[Path] = []
        for instance in _candidate_instances():
            if not instance_ports_free(instance):
                continue
            out_ports = tuple(free_udp_port() for _ in range(outs))
            vehicle = _launch(tmp_path, instance, out_ports, speedup, params, tuple(extra))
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


# --- a pymavlink ground station flying to a hover ---------------------------------------------


def setup_hover(gcs: GroundLink, altitude_m: float = 5.0, attitude_interval_us: int = 20_000
                ) -> None:
    """GUIDED (once the EKF has a position), armed, climbed to ``altitude_m`` [m] and settled;
    ATTITUDE every ``attitude_interval_us`` of simulated time, GLOBAL_POSITION_INT at 10 Hz,
    SYS_STATUS and EKF_STATUS_REPORT at 5 Hz."""
    ML = mavutil.mavlink
    gcs.wait("HEARTBEAT", timeout=10.0)
    for message_id, interval_us in ((ML.MAVLINK_MSG_ID_ATTITUDE, attitude_interval_us),
                                    (ML.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, 100_000),
                                    (ML.MAVLINK_MSG_ID_SYS_STATUS, 200_000),
                                    (ML.MAVLINK_MSG_ID_EKF_STATUS_REPORT, 200_000)):
        assert gcs.command(ML.MAV_CMD_SET_MESSAGE_INTERVAL, message_id,
                           interval_us).result == ML.MAV_RESULT_ACCEPTED
    # GUIDED needs a position: wait for it on the vehicle's clock, however slow the machine.
    gcs.wait("EKF_STATUS_REPORT", lambda m: m.flags & ML.EKF_POS_HORIZ_ABS, 60.0,
             "with an absolute horizontal position")
    assert gcs.command(ML.MAV_CMD_DO_SET_MODE, 1, 4).result == ML.MAV_RESULT_ACCEPTED
    gcs.wait("SYS_STATUS",
             lambda m: m.onboard_control_sensors_health & ML.MAV_SYS_STATUS_PREARM_CHECK, 30.0,
             "ready to arm")
    assert gcs.command(ML.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == ML.MAV_RESULT_ACCEPTED
    takeoff = gcs.command(ML.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, altitude_m)
    assert takeoff.result == ML.MAV_RESULT_ACCEPTED
    gcs.wait("GLOBAL_POSITION_INT", lambda m: m.relative_alt > (altitude_m - 0.2) * 1000,
             30.0, f"at {altitude_m:g} m")
    gcs.wait("GLOBAL_POSITION_INT", lambda m: abs(m.vz) < 20, 30.0, "with |climb| < 0.2 m/s")


# --- MAVProxy, as its own process ------------------------------------------------------------


class MavproxyConsole:
    """A running ``mavproxy.py``: commands in on stdin, console lines out."""

    def __init__(self, master: str, work_dir: Path) -> None:
        script = shutil.which("mavproxy.py", path=os.path.dirname(sys.executable))
        if script is None:
            pytest.fail("mavproxy.py is not installed in this environment (make setup "
                        "installs it: pip install --no-deps MAVProxy)")
        env = dict(os.environ, PYTHONUNBUFFERED="1", HOME=str(work_dir))
        self.process = subprocess.Popen(
            [sys.executable, script, f"--master={master}", f"--state-basedir={work_dir}"],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
            cwd=work_dir, env=env)
        self.lines: list[str] = []
        self._changed = threading.Condition()
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        for line in iter(self.process.stdout.readline, ""):
            with self._changed:
                self.lines.append(line.rstrip("\n"))
                self._changed.notify_all()

    def send(self, command: str) -> int:
        """Type one command; returns the console position to search from for its effects."""
        with self._changed:
            mark = len(self.lines)
        self.process.stdin.write(command + "\n")
        self.process.stdin.flush()
        return mark

    def wait_for(self, pattern: str, since: int = 0, timeout: float = WAIT_S) -> re.Match:
        """The first console line from position ``since`` on matching ``pattern`` (regex)."""
        regex = re.compile(pattern)
        deadline = time.monotonic() + timeout
        index = since
        with self._changed:
            while True:
                while index < len(self.lines):
                    found = regex.search(self.lines[index])
                    if found:
                        return found
                    index += 1
                left = deadline - time.monotonic()
                if left <= 0 or self.process.poll() is not None:
                    tail = "\n".join(self.lines[-40:])
                    pytest.fail(f"MAVProxy never printed /{pattern}/ in {timeout} s:\n{tail}")
                self._changed.wait(min(left, 0.2))

    def text(self, since: int = 0) -> str:
        with self._changed:
            return "\n".join(self.lines[since:])

    def close(self) -> None:
        if self.process.poll() is None:
            try:
                self.send("exit")
                self.process.stdin.close()
                self.process.wait(5)
            except (OSError, subprocess.TimeoutExpired):
                self.process.kill()
                self.process.wait()


@pytest.fixture
def mavproxy(tmp_path: Path) -> Iterator:
    consoles: list[MavproxyConsole] = []

    def open_console(master: str) -> MavproxyConsole:
        console = MavproxyConsole(master, tmp_path)
        consoles.append(console)
        return console

    yield open_console
    for console in consoles:
        console.close()


def poll_until(console: MavproxyConsole, command: str, pattern: str,
               accept: Callable[[re.Match], bool], timeout: float = WAIT_S) -> re.Match:
    """Give ``command`` again (every POLL_S) until its answer matches ``pattern`` and
    ``accept(match)`` holds; MAVProxy's ``status`` and ``param show`` print what it last
    heard, so the condition is re-read, not waited on."""
    deadline = time.monotonic() + timeout
    while True:
        mark = console.send(command)
        found = console.wait_for(pattern, mark, 10.0)
        if accept(found):
            return found
        if time.monotonic() > deadline:
            pytest.fail(f"'{command}' still answers {found.group(0)!r} after {timeout} s:\n"
                        + console.text()[-3000:])
        time.sleep(POLL_S)


def arm_when_ready(console: MavproxyConsole) -> None:
    """Wait until SYS_STATUS says "ready to fly" (the PREARM_CHECK health bit, what QGC shows;
    set a few simulated seconds after boot: GPS fix, estimator settled), then ``arm throttle``."""
    poll_until(console, "status SYS_STATUS",
               r"SYS_STATUS \{.*onboard_control_sensors_health : (\d+)",
               lambda m: bool(int(m.group(1)) & PREARM_CHECK_BIT))
    mark = console.send("arm throttle")
    console.wait_for(r"COMPONENT_ARM_DISARM: ACCEPTED", mark)
    console.wait_for(r"\bARMED\b", mark)


# --- MAVSDK ----------------------------------------------------------------------------------


T = TypeVar("T")


async def first_that(stream: AsyncIterator[T], accept: Callable[[T], bool], what: str,
                     timeout: float = WAIT_S) -> T:
    """The first item of a MAVSDK subscription that ``accept`` takes, within ``timeout`` s."""
    last: list[T] = []

    async def scan() -> T:
        async for item in stream:
            last[:] = [item]
            if accept(item):
                return item
        raise AssertionError(f"{what}: the subscription ended")

    try:
        return await asyncio.wait_for(scan(), timeout)
    except asyncio.TimeoutError:
        pytest.fail(f"{what}: not within {timeout} s; last update: {last[0] if last else None}")
    finally:
        await stream.aclose()
