"""The two-process vehicle: the `sitl` launcher, `sitl physics`, `firmware-emul`, supervision,
lockstep determinism across transports and speedups, and the sensor-link failsafe.

Each test takes the first free instance from 20 (gcs_tools.pytest_plugin.free_instance), off
the default ports of a vehicle a developer runs and of vehicles other test runs started.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading

import pytest

from firmware_emul.firmware import Firmware
from firmware_emul.vehicle.modes import Mode
from gcs_tools.pytest_plugin import free_instance
from sitl.compiled import build_mode
from sitl.link.inprocess import InProcessLink
from sitl.link.udp import UdpFirmwareLink, UdpPhysicsLink
from sitl.physics.process import run_physics
from sitl.physics.world import WorldConfig
from tests.rigs import launcher_children, wait_gone

SITL = [sys.executable, "-m", "sitl"]
FIRST_INSTANCE = 20


LAUNCH_TRIES = 3
"""Starts of `sitl` that may find their instance taken meanwhile (another test run beside
this one started a vehicle there between the look and the start)."""


def read_ready(proc: subprocess.Popen, timeout: float = 30.0) -> str:
    """The first stdout line of ``proc`` ("" when it ended without one)."""
    result: list[str] = []
    reader = threading.Thread(target=lambda: result.append(proc.stdout.readline()), daemon=True)
    reader.start()
    reader.join(timeout)
    assert result, "no READY line"
    return result[0].strip()


def start_vehicle(*args: str) -> tuple[subprocess.Popen, int, str]:
    """`sitl --instance N *args` on the first free instance N from FIRST_INSTANCE; the process,
    N and its READY line."""
    for _ in range(LAUNCH_TRIES):
        n = free_instance(FIRST_INSTANCE)
        proc = subprocess.Popen([*SITL, "--instance", str(n), *args], stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True)
        ready = read_ready(proc)
        if ready:
            return proc, n, ready
        _, err = proc.communicate(timeout=30)
        assert f"instance {n} is in use" in err, err
    raise AssertionError(f"every instance tried was taken before sitl started {LAUNCH_TRIES} times")


def test_ready_line_instance_ports_duration_and_logs(tmp_path):
    proc, n, ready = start_vehicle("--speedup", "max", "--duration", "2", "--log", str(tmp_path))
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err
    assert ready == (f"READY sysid={n + 1} udp=127.0.0.1:14550,127.0.0.1:{14540 + n} "
                     f"tcp=127.0.0.1:{5760 + 10 * n} build={build_mode()}")
    assert "READY" not in out  # exactly one READY line
    truth = (tmp_path / "truth.csv").read_text().splitlines()
    assert truth[0] == "t,x,y,z,vx,vy,vz,phi,theta,psi,wx,wy,wz,w1,w2,w3,w4"
    assert len(truth) == 1 + 201  # t = 0 .. 2 s every 10 ms
    assert (tmp_path / "flight.tlog").stat().st_size > 0


@pytest.mark.parametrize("victim", ["physics", "firmware"])
def test_killing_either_process_stops_the_other_and_names_it(victim):
    proc, _, _ = start_vehicle()
    kids = launcher_children(proc.pid)
    assert set(kids) == {"physics", "firmware"}
    os.kill(kids[victim], signal.SIGKILL)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 1
    assert f"the {victim} process was killed by signal SIGKILL" in err
    assert wait_gone(kids.values()) == []


def test_sigterm_stops_both_cleanly():
    proc, _, _ = start_vehicle()
    kids = launcher_children(proc.pid)
    proc.send_signal(signal.SIGTERM)
    proc.communicate(timeout=30)
    assert proc.returncode == 0
    assert wait_gone(kids.values()) == []


def test_bad_flag_is_one_line_and_exit_2():
    done = subprocess.run([*SITL, "--home", "95,16,60,0"], capture_output=True, text=True,
                          timeout=30)
    assert done.returncode == 2
    assert done.stderr.count("\n") == 1 and "95" in done.stderr


class ScriptedFirmware:
    """The real firmware, commanded at fixed frames (so the run is deterministic):
    GUIDED + arm at frame 1500 (3 s), takeoff to 3 m."""

    def __init__(self):
        self.firmware = Firmware()

    def handle(self, frame):
        fw = self.firmware
        if frame.frame == 1500:
            assert fw.set_mode(Mode.GUIDED).ok and fw.arm().ok and fw.takeoff(3.0).ok
        return fw.handle(frame)


def run_over_udp(log_dir, speedup):
    physics = UdpPhysicsLink(("127.0.0.1", 0))
    scripted = ScriptedFirmware()
    firmware = UdpFirmwareLink(physics.address)
    errors = []

    def serve():
        try:
            firmware.connect(10.0)
            firmware.serve(scripted.handle, 5.0)
        except Exception as exc:  # reported below: the test must see it
            errors.append(exc)

    thread = threading.Thread(target=serve, daemon=True)
    thread.start()
    code = run_physics(WorldConfig(seed=11), physics, 8.0, log_dir, speedup)
    thread.join(10)
    firmware.close()
    assert not errors
    return code, scripted.firmware


@pytest.mark.slow
def test_lockstep_flight_is_byte_identical_across_transports_and_speedups(tmp_path):
    scripted = ScriptedFirmware()
    code = run_physics(WorldConfig(seed=11), InProcessLink(scripted), 8.0, tmp_path / "inproc")
    assert code == 0
    assert scripted.firmware.arming.armed
    udp_code, udp_fw = run_over_udp(tmp_path / "udp", None)
    paced_code, _ = run_over_udp(tmp_path / "paced", 8.0)
    assert udp_code == paced_code == 0
    reference = (tmp_path / "inproc" / "truth.csv").read_bytes()
    assert (tmp_path / "udp" / "truth.csv").read_bytes() == reference
    assert (tmp_path / "paced" / "truth.csv").read_bytes() == reference
    last = reference.decode().splitlines()[-1].split(",")
    assert float(last[3]) > 2.0  # it really took off: the comparison is of a flight


@pytest.mark.slow
def test_sensor_link_loss_lands_then_disarms():
    """The firmware's clock run on without frames (idle, in-process): the sensor-link
    failsafe switches to LAND and then disarms. (The firmware process never does this: a
    silent physics pauses its flight, tests/test_pauses.py.)"""
    from sitl.simulation import InProcessSim

    sim = InProcessSim()
    fw = sim.firmware
    sim.run_for(4.0)
    assert fw.set_mode(Mode.GUIDED).ok and fw.arm().ok and fw.takeoff(4.0).ok
    sim.run_for(6.0)
    assert not fw.landed
    fw.statustexts()
    now = fw.now_us
    fw.idle(now + 600_000)
    assert fw.modes.mode == Mode.LAND
    assert fw.arming.armed
    fw.idle(now + 4_000_000)
    assert not fw.arming.armed
    texts = [t for _, t in fw.statustexts()]
    assert any("sensor link lost; LAND" in t for t in texts)
    assert any("Disarming" in t for t in texts)


def test_physics_and_firmware_run_as_separate_commands(tmp_path):
    n = free_instance(FIRST_INSTANCE)
    physics = subprocess.Popen([*SITL, "physics", "--instance", str(n), "--speedup", "max",
                                "--duration", "1", "--log", str(tmp_path)],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    firmware = subprocess.Popen([sys.executable, "-m", "firmware_emul", "--instance", str(n)],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    f_out, f_err = firmware.communicate(timeout=60)
    p_out, p_err = physics.communicate(timeout=60)
    assert physics.returncode == 0, p_err
    assert firmware.returncode == 0, f_err
    assert f_out.startswith(f"READY sysid={n + 1} ")
    assert "said bye" in f_err and "duration 1.0 s reached" in f_err
    assert len((tmp_path / "truth.csv").read_text().splitlines()) == 102


def test_firmware_without_a_physics_says_so_and_exits_3():
    n = free_instance(FIRST_INSTANCE)
    done = subprocess.run([sys.executable, "-m", "firmware_emul", "--instance", str(n),
                           "--connect-timeout", "0.5"], capture_output=True, text=True,
                          timeout=60)
    assert done.returncode == 3
    assert f"physics at 127.0.0.1:{9002 + 10 * n} silent for 0.5 s" in done.stderr


def test_a_hangup_of_the_launcher_stops_both_children():
    proc, _, _ = start_vehicle()
    kids = launcher_children(proc.pid)
    proc.send_signal(signal.SIGHUP)
    proc.communicate(timeout=30)
    assert proc.returncode == 0
    assert wait_gone(kids.values()) == []


def test_children_die_with_a_killed_launcher():
    proc, _, _ = start_vehicle()
    kids = launcher_children(proc.pid)
    proc.kill()
    proc.wait(10)
    assert wait_gone(kids.values()) == []


def test_abbreviated_options_are_refused():
    done = subprocess.run([*SITL, "--par", "x.parm"], capture_output=True, text=True,
                          timeout=30)
    assert done.returncode == 2
    assert "unrecognized arguments: --par" in done.stderr


def test_a_bad_gps_outage_is_one_line_and_exit_2():
    done = subprocess.run([*SITL, "--gps-outage", "5"], capture_output=True, text=True,
                          timeout=30)
    assert done.returncode == 2
    assert done.stderr.strip() == ("sitl: error: --gps-outage '5': expected START,DURATION "
                                   "in seconds")
