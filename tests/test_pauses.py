"""A paused process pauses the flight and changes nothing in it (issue 15): SIGSTOP of the
physics or of the firmware for longer than the old 1 s timeouts, then SIGCONT, gives a
truth.csv byte-identical to an unpaused run of the same seed and duration; only silence
longer than --link-timeout ends a run, and the message names the silent process.

Instances from 20 up, found free at the start of each test (gcs_tools.pytest_plugin).
"""

from __future__ import annotations

import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from gcs_tools.pytest_plugin import free_instance
from tests.rigs import launcher_children
from tests.scripted_firmware import TAKEOFF_ALT_M, TAKEOFF_FRAME

SITL = [sys.executable, "-m", "sitl"]
PAUSE_S = 3.0  #: wall time a process stays stopped (the old timeouts were 1 s)
REPO = Path(__file__).resolve().parent.parent


def _stopped(pid: int) -> bool:
    """Whether the process is in the stopped state (T) now."""
    stat = Path(f"/proc/{pid}/stat").read_text()
    return stat.rsplit(")", 1)[1].split()[0] == "T"


def pause(pid: int, seconds: float = PAUSE_S) -> None:
    """SIGSTOP the process, check that it stopped, keep it stopped, SIGCONT."""
    import os

    os.kill(pid, signal.SIGSTOP)
    deadline = time.monotonic() + 5.0
    while not _stopped(pid) and time.monotonic() < deadline:
        time.sleep(0.01)
    assert _stopped(pid), f"process {pid} did not stop"
    time.sleep(seconds)
    os.kill(pid, signal.SIGCONT)


class Lines:
    """A process's output lines, read in a thread; ``wait_for`` a line that starts so."""

    def __init__(self, stream) -> None:
        self.lines: list[str] = []
        self._seen = threading.Condition()
        self._thread = threading.Thread(target=self._read, args=(stream,), daemon=True)
        self._thread.start()

    def _read(self, stream) -> None:
        for line in iter(stream.readline, ""):
            with self._seen:
                self.lines.append(line.rstrip("\n"))
                self._seen.notify_all()

    def wait_for(self, start: str, timeout: float = 60.0) -> str:
        with self._seen:
            found = self._seen.wait_for(
                lambda: next((x for x in self.lines if x.startswith(start)), None), timeout)
        assert found, f"no line starting {start!r} in {self.lines}"
        return found

    def text(self) -> str:
        self._thread.join(10.0)
        return "\n".join(self.lines)


def scripted_flight(log_dir: Path, paused: str | None) -> tuple[bytes, str, str]:
    """`sitl physics --speedup max --duration 10` and the scripted firmware process (takeoff
    at 3 s), the ``paused`` one ("physics" / "firmware") stopped for PAUSE_S as soon as the
    takeoff line is read (a wall-clock delay there could outlast the flight on a fast machine);
    return truth.csv and both processes' stderr."""
    instance = free_instance()
    physics = subprocess.Popen(
        [*SITL, "physics", "--instance", str(instance), "--speedup", "max", "--duration", "10",
         "--seed", "5", "--log", str(log_dir)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    firmware = subprocess.Popen(
        [sys.executable, "-m", "tests.scripted_firmware", "--instance", str(instance),
         "--no-default-links"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=REPO)
    try:
        out = Lines(firmware.stdout)
        line = out.wait_for("scripted:")
        assert line.endswith("done"), line
        if paused is not None:  # at once: the climb has begun, and 7 s of the flight remain
            pause((physics if paused == "physics" else firmware).pid)
        _, f_err = firmware.communicate(timeout=120)
        _, p_err = physics.communicate(timeout=120)
    finally:
        for process in (physics, firmware):
            if process.poll() is None:
                process.kill()
                process.wait()
    assert physics.returncode == 0, p_err
    assert firmware.returncode == 0, f_err
    return (log_dir / "truth.csv").read_bytes(), p_err, f_err


@pytest.mark.slow
def test_pausing_either_process_mid_flight_changes_no_byte_of_the_truth(tmp_path: Path):
    reference, _, _ = scripted_flight(tmp_path / "unpaused", None)
    rows = reference.decode().splitlines()
    assert len(rows) == 1 + 1001  # header, t = 0 .. 10 s every 10 ms
    takeoff_row = 1 + TAKEOFF_FRAME * 2 // 10
    climbed = max(float(row.split(",")[3]) for row in rows[takeoff_row:])
    assert climbed > 0.8 * TAKEOFF_ALT_M  # a flight: the pauses come while it flies
    physics_paused, _, f_err = scripted_flight(tmp_path / "physics-paused", "physics")
    assert "the flight is paused until it answers" in f_err
    assert "physics back at frame" in f_err
    assert physics_paused == reference
    firmware_paused, p_err, _ = scripted_flight(tmp_path / "firmware-paused", "firmware")
    assert "physics link: firmware 'firmware-emul' at 127.0.0.1:" in p_err
    assert "; the flight is paused until it answers (link timeout 300.0 s)" in p_err
    assert "; the flight goes on" in p_err
    assert firmware_paused == reference


def start_sitl(*args: str) -> tuple[subprocess.Popen, dict[str, int]]:
    """`sitl` on a free instance with ``args``; return it and its children once READY."""
    proc = subprocess.Popen([*SITL, "--instance", str(free_instance()), *args],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    Lines(proc.stdout).wait_for("READY ")
    children = launcher_children(proc.pid)
    assert set(children) == {"physics", "firmware"}, children
    return proc, children


@pytest.mark.slow
def test_sitl_paused_in_either_process_exits_0_with_the_same_truth(tmp_path: Path):
    """The whole `sitl` (no GCS: the vehicle waits on the ground), each process stopped
    3 s in turn: exit 0 and the truth of an unpaused run."""
    # 20 s simulated: still running when the first pause comes, even compiled on a quiet machine
    common = ("--speedup", "max", "--duration", "20", "--seed", "3")
    done = subprocess.run([*SITL, "--instance", str(free_instance()), *common,
                           "--log", str(tmp_path / "unpaused")],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    proc, children = start_sitl(*common, "--log", str(tmp_path / "paused"))
    try:
        pause(children["firmware"])
        pause(children["physics"])
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, err
    reference = (tmp_path / "unpaused" / "truth.csv").read_bytes()
    assert len(reference.splitlines()) == 2002  # header, t = 0 .. 20 s every 10 ms
    assert (tmp_path / "paused" / "truth.csv").read_bytes() == reference


@pytest.mark.parametrize("stopped, reporter, reason", [
    ("firmware", "physics",
     "physics: firmware 'firmware-emul' at 127.0.0.1:"),
    ("physics", "firmware",
     "firmware-emul: physics at 127.0.0.1:"),
])
def test_silence_longer_than_the_link_timeout_ends_sitl_naming_the_silent_process(
        stopped: str, reporter: str, reason: str):
    import os

    proc, children = start_sitl("--speedup", "max", "--link-timeout", "1")
    try:
        os.kill(children[stopped], signal.SIGSTOP)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 1, err
    last = err.strip().splitlines()[-1]
    assert last.startswith(f"sitl: the {reporter} process exited with status 5 ({reason}"), last
    assert "silent for 1.0 s" in last and f"stopped the {stopped}" in last
