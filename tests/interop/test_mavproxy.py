"""MAVProxy, headless, flies the vehicle over TCP and over UDP (issue 5).

MAVProxy runs as a user runs it, as its own process reading commands on standard input (its
``--non-interactive`` option stops it reading them, so it is not used), with the vehicle's TCP
server as master, or ``udpin`` on a port the vehicle was given with ``--out``. The test reads
only MAVProxy's console: what it says is what a MAVProxy user sees.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from tests.interop.conftest import RunningVehicle, VehicleStarter

pytestmark = pytest.mark.interop

WAIT_S = 30.0
"""Wall seconds any one console condition may take (startup, arming checks, a landing)."""
TAKEOFF_ALT_M = 5.0
POLL_S = 0.25
"""Wall seconds between two readings of a condition MAVProxy only shows when asked."""
PREARM_CHECK_BIT = 0x10000000
"""SYS_STATUS MAV_SYS_STATUS_PREARM_CHECK: pre-arm checks pass."""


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


RELATIVE_ALT = r"GLOBAL_POSITION_INT \{.*relative_alt : (-?\d+)"


def wait_for_alt(console: MavproxyConsole, above_m: float) -> float:
    """Wait until GLOBAL_POSITION_INT.relative_alt is above ``above_m`` [m]; returns it."""
    found = poll_until(console, "status GLOBAL_POSITION_INT", RELATIVE_ALT,
                       lambda m: int(m.group(1)) / 1000.0 > above_m)
    return int(found.group(1)) / 1000.0


def arm_when_ready(console: MavproxyConsole) -> None:
    """Wait until SYS_STATUS says "ready to fly" (the PREARM_CHECK health bit, what QGC shows;
    set a few simulated seconds after boot: GPS fix, estimator settled), then ``arm throttle``."""
    poll_until(console, "status SYS_STATUS",
               r"SYS_STATUS \{.*onboard_control_sensors_health : (\d+)",
               lambda m: bool(int(m.group(1)) & PREARM_CHECK_BIT))
    mark = console.send("arm throttle")
    console.wait_for(r"COMPONENT_ARM_DISARM: ACCEPTED", mark)
    console.wait_for(r"\bARMED\b", mark)


def fly_and_check_params(console: MavproxyConsole, vehicle: RunningVehicle) -> None:
    console.wait_for(rf"online system {vehicle.sysid}\b")
    received = console.wait_for(r"Received (\d+) parameters")
    assert int(received.group(1)) > 50

    mark = console.send("param show SYSID_THISMAV")
    console.wait_for(rf"SYSID_THISMAV\s+{vehicle.sysid}\.0", mark)
    mark = console.send("param show FS_GCS_TIMEOUT")
    console.wait_for(r"FS_GCS_TIMEOUT\s+5\.0", mark)
    mark = console.send("param set FS_GCS_TIMEOUT 7")
    # MAVProxy's cache takes the value from the vehicle's PARAM_VALUE answer
    poll_until(console, "param show FS_GCS_TIMEOUT", r"FS_GCS_TIMEOUT\s+(\d+\.\d+)",
               lambda found: found.group(1) == "7.0")
    mark = console.send("param fetch FS_GCS_TIMEOUT")
    console.wait_for(r"FS_GCS_TIMEOUT = 7\.0", mark)
    assert "Failed to set" not in console.text()

    mark = console.send("mode GUIDED")
    console.wait_for(r"DO_SET_MODE: ACCEPTED", mark)
    console.wait_for(r"Mode GUIDED", mark)
    arm_when_ready(console)
    mark = console.send(f"takeoff {TAKEOFF_ALT_M:g}")
    console.wait_for(r"NAV_TAKEOFF: ACCEPTED", mark)
    alt = wait_for_alt(console, TAKEOFF_ALT_M - 0.5)
    assert alt < TAKEOFF_ALT_M + 1.5, f"climbed past the takeoff altitude: {alt} m"

    mark = console.send("mode LAND")
    console.wait_for(r"DO_SET_MODE: ACCEPTED", mark)
    console.wait_for(r"Mode LAND", mark)
    console.wait_for(r"\bDISARMED\b", mark, 60.0)
    mark = console.send("status GLOBAL_POSITION_INT")
    landed_alt_m = int(console.wait_for(RELATIVE_ALT, mark).group(1)) / 1000.0
    assert abs(landed_alt_m) < 0.5
    assert "ERROR" not in console.text()


def test_mavproxy_over_tcp(start_vehicle: VehicleStarter, mavproxy) -> None:
    vehicle = start_vehicle()
    console = mavproxy(f"tcp:127.0.0.1:{vehicle.tcp_port}")
    fly_and_check_params(console, vehicle)


def test_mavproxy_over_udp(start_vehicle: VehicleStarter, mavproxy) -> None:
    vehicle = start_vehicle(outs=1)
    console = mavproxy(f"udpin:127.0.0.1:{vehicle.out_ports[0]}")
    fly_and_check_params(console, vehicle)
