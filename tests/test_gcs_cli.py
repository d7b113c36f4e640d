"""The `gcs` command line against a real vehicle: `sitl` and every `gcs` as subprocesses on
loopback (the first free instance from 64, an extra UDP target on a free port; never the
default ports)."""

from __future__ import annotations

import json
import signal
import socket
import struct
import subprocess
import sys
import threading
from collections.abc import Iterator
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gcs_tools.cli import UsageError, float32_text, main, parse_parm
from gcs_tools.client.dialect import mavlink
from gcs_tools.client.telemetry import COPTER_MODES, Telemetry, mode_name, mode_number
from gcs_tools.missionfiles import parse_plan, read_mission
from gcs_tools.pytest_plugin import free_instance


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def first_line(proc: subprocess.Popen, timeout: float) -> str:
    """The first line ``proc`` writes on stdout within ``timeout`` wall seconds ("" if none)."""
    line: list[str] = []
    reader = threading.Thread(target=lambda: line.append(proc.stdout.readline()), daemon=True)
    reader.start()
    reader.join(timeout)
    return line[0] if line else ""


FIRST_INSTANCE = 64  #: the shared vehicle runs on the first free instance from here
LAUNCH_TRIES = 3
"""Starts of a vehicle that may find their instance taken meanwhile (another test run
beside this one started a vehicle there between the look and the start)."""


def start_sitl(work_dir: Path, first_instance: int, *args: str
               ) -> tuple[subprocess.Popen, int]:
    """A `sitl` with ``args`` on the first free instance from ``first_instance``, once it said
    READY; (its process, its instance). Its stderr goes to WORK_DIR/sitl.err."""
    for _ in range(LAUNCH_TRIES):
        instance = free_instance(first_instance)
        with open(work_dir / "sitl.err", "w") as err:
            proc = subprocess.Popen([sys.executable, "-m", "sitl", "--instance", str(instance),
                                     *args], stdout=subprocess.PIPE, stderr=err, text=True,
                                    cwd=work_dir)
        if first_line(proc, 30.0).startswith("READY"):
            return proc, instance
        proc.kill()
        proc.wait()
        said = (work_dir / "sitl.err").read_text()
        assert f"instance {instance} is in use" in said, f"no READY line from sitl: {said}"
    raise AssertionError(f"the instance was taken before sitl started {LAUNCH_TRIES} times")


@pytest.fixture(scope="module")
def vehicle(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[str, int]]:
    """(url, sysid) of a vehicle at speedup 5 sending to udpin:127.0.0.1:PORT, in a temporary
    working directory (its parameter store starts empty), on the first free instance from
    FIRST_INSTANCE.

    Each step of a test is its own `gcs` process, and the vehicle's clock runs on while the next
    one starts (slowly, on a loaded machine), so nothing the vehicle does by itself after a
    simulated delay may fall between two steps: DISARM_DELAY 0 keeps an armed vehicle on the
    ground armed until `takeoff` comes (the default 10 s would be 2 s of wall time here)."""
    port = free_udp_port()
    work_dir = tmp_path_factory.mktemp("sitl")
    (work_dir / "steps.parm").write_text("DISARM_DELAY 0\n")
    proc, instance = start_sitl(work_dir, FIRST_INSTANCE, "--speedup", "5", "--out",
                                f"udp:127.0.0.1:{port}", "--params", "steps.parm")
    try:
        yield f"udpin:127.0.0.1:{port}", 1 + instance
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=15)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


@pytest.fixture
def url(vehicle: tuple[str, int]) -> str:
    """Where the shared vehicle is (udpin:127.0.0.1:PORT)."""
    return vehicle[0]


@pytest.fixture
def sysid(vehicle: tuple[str, int]) -> int:
    """The shared vehicle's MAVLink system id."""
    return vehicle[1]


def gcs(*args: str, url: str | None = None, timeout: float = 90.0
        ) -> subprocess.CompletedProcess:
    command = [sys.executable, "-m", "gcs_tools"]
    if url is not None:
        command += ["--connect", url]
    return subprocess.run([*command, *args], capture_output=True, text=True, timeout=timeout)


def ok(*args: str, url: str) -> str:
    done = gcs(*args, url=url)
    assert done.returncode == 0, f"gcs {' '.join(args)}: {done.stderr}"
    return done.stdout


@pytest.mark.parametrize(("args", "named"), [
    (["arm", "--bogus"], "--bogus"),
    (["mode", "FOO"], "'FOO'"),
    (["takeoff", "nan"], "'nan'"),
    (["attitude", "--thrust", "1.5", "--for", "1"], "--thrust"),
    (["goto", "95", "16", "10"], "LAT"),
    (["param", "set", "ANGLE_MAX"], "VALUE"),
    (["--timeout", "-1", "arm"], "--timeout"),
    (["fly-away"], "'fly-away'"),
    (["fail", "GPS", "BROKEN"], "'BROKEN'"),
    (["fail", "ENGINE", "OFF"], "'ENGINE'"),
    (["fail", "MOTOR", "OFF", "--instance", "-1"], "--instance"),
    (["--connect", "udpin:127.0.0.1:99999", "arm"], "99999"),
    (["--sysid", "256", "arm"], "'256'"),
    (["arm", "--sysid", "0"], "'0'"),
    (["arm", "--connect", "/no/such/device"], "/no/such/device"),
])
def test_bad_flag_or_value_is_one_line_and_exit_2(args, named, capsys):
    with pytest.raises(SystemExit) as caught:
        main(args)
    assert caught.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("gcs: error: ") and named in err, err


def test_bad_flag_from_the_console_is_exit_2():
    done = gcs("takeoff", "--within", "0", timeout=30)
    assert (done.returncode, done.stdout) == (2, "")
    assert done.stderr == "gcs: error: argument --within: must be > 0: '0'\n"


def test_no_heartbeat_is_a_clear_message_and_exit_1():
    port = free_udp_port()
    done = gcs("--timeout", "0.5", "arm", url=f"udpin:127.0.0.1:{port}", timeout=30)
    assert done.returncode == 1
    assert done.stderr == f"gcs: no heartbeat from a vehicle on udpin:127.0.0.1:{port} " \
                          "within 0.5 s\n"


@pytest.mark.slow
def test_flight_refused_arm_guided_arm_takeoff_watch_goto_attitude_land(url, sysid):
    assert ok("rtl", url=url) == "mode RTL\n"  # on the ground: a mode change only
    assert ok("mode", "LAND", url=url) == "mode LAND\n"
    refused = gcs("arm", url=url)
    assert refused.returncode == 1
    assert refused.stderr == (f"gcs: vehicle sysid {sysid} on {url}\n"
                              "gcs: arm refused: FAILED: Arm: Mode not armable\n")

    assert ok("mode", "guided", url=url) == "mode GUIDED\n"
    assert ok("arm", "--retry-for", "30", url=url) == "armed\n"
    took_off = ok("takeoff", "3", "--tolerance", "0.3", url=url)
    assert took_off.startswith("took off: ")
    assert abs(float(took_off.split()[2]) - 3.0) <= 0.3

    lines = ok("watch", "--plain", "--count", "3", "--interval", "0.3", url=url).splitlines()
    assert len(lines) == 3
    fields = dict(f.split("=", 1) for f in lines[-1].split(" ") if "=" in f)
    assert fields["mode"] == "GUIDED" and fields["armed"] == "yes"
    assert abs(float(fields["alt"]) - 3.0) < 0.6
    assert fields["gps"].startswith("3D/")

    screen = ok("watch", "--count", "1", "--interval", "0.3", url=url)
    assert screen.startswith("\x1b[H\x1b[2J")
    assert "mode GUIDED  ARMED  status ACTIVE" in screen
    assert "landed    IN_AIR" in screen

    lat, lon = (float(v) for v in screen.split("GPS")[1].split()[3:5])
    arrived = ok("goto", f"{lat + 2e-5:.7f}", f"{lon:.7f}", "4", url=url)  # 2.2 m north
    assert arrived.startswith("arrived: ")
    assert abs(float(arrived.split()[1]) - (lat + 2e-5)) < 1e-5  # within 1 m
    held = ok("attitude", "--roll", "5", "--for", "1", url=url)
    assert held.startswith("attitude held 1 s; now roll ")
    assert abs(float(held.split()[6]) - 5.0) < 2.0

    assert ok("land", "--within", "60", url=url) == "landed and disarmed\n"


@pytest.mark.slow
def test_sysid_chooses_among_vehicles_sharing_a_port(url, vehicle, tmp_path):
    """A second vehicle sends to the same UDP port: --sysid talks to either, and each `gcs`
    says which vehicle it talks to."""
    port = url.rsplit(":", 1)[1]
    proc, other = start_sitl(tmp_path, 55, "--out", f"udp:127.0.0.1:{port}")
    try:
        for sysid in (vehicle[1], 1 + other):
            done = gcs("--sysid", str(sysid), "param", "get", "SYSID_THISMAV", url=url)
            assert done.returncode == 0, done.stderr
            assert done.stdout == f"SYSID_THISMAV {sysid}\n"
            assert done.stderr == f"gcs: vehicle sysid {sysid} on {url}\n"
        absent = gcs("--sysid", "200", "--timeout", "2", "arm", url=url)
        assert absent.returncode == 1
        assert absent.stderr == f"gcs: no heartbeat from system 200 on {url} within 2 s\n"
    finally:
        proc.terminate()
        proc.wait(timeout=30)


def test_watch_exits_0_on_ctrl_c(url):
    proc = subprocess.Popen([sys.executable, "-m", "gcs_tools", "--connect", url, "watch",
                             "--plain", "--interval", "0.2"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    first = proc.stdout.readline()  # the first refresh (or "" if it exited)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=20)
    assert first.startswith("mode="), err
    assert proc.returncode == 0, err


@pytest.mark.slow
def test_param_get_set_save_load_round_trip(url, tmp_path):
    assert ok("param", "get", "ANGLE_MAX", url=url) == "ANGLE_MAX 3000\n"
    saved = tmp_path / "all.parm"
    done = gcs("param", "save", str(saved), url=url)
    assert done.returncode == 0, done.stderr
    lines = saved.read_text().splitlines()
    assert "ANGLE_MAX,3000" in lines and len(lines) > 50
    assert done.stdout == f"saved {len(lines)} parameters to {saved}\n"
    assert done.stderr.splitlines()[-1] == f"parameters {len(lines)}/{len(lines)}"

    assert ok("param", "set", "ANGLE_MAX", "3500", url=url) == "ANGLE_MAX 3500\n"
    assert "ANGLE_MAX" in ok("param", "list", "--filter", "angle", url=url)
    loaded = ok("param", "load", str(saved), url=url)
    assert loaded == f"loaded {saved}: 1 set, {len(lines) - 1} unchanged, 0 refused\n"
    assert ok("param", "get", "ANGLE_MAX", url=url) == "ANGLE_MAX 3000\n"

    refused = gcs("param", "set", "ANGLE_MAX", "99999", url=url)
    assert refused.returncode == 1
    assert "set ANGLE_MAX 99999 refused: kept 3000" in refused.stderr
    assert "out of range" in refused.stderr

    bad = tmp_path / "bad.parm"
    bad.write_text("# two refusals\nANGLE_MAX,99999\nNOT_A_PARAM,1\nARMING_CHECK,1\n")
    done = gcs("param", "load", str(bad), url=url)
    assert done.returncode == 1
    assert f"{bad}:2: set ANGLE_MAX 99999 refused" in done.stderr
    assert f"{bad}:3: NOT_A_PARAM: no such parameter on the vehicle" in done.stderr
    assert done.stdout == f"loaded {bad}: 0 set, 1 unchanged, 2 refused\n"

    malformed = tmp_path / "malformed.parm"
    malformed.write_text("ANGLE_MAX,3000\nANGLE_MAX 1 2\n")
    done = gcs("param", "load", str(malformed), url=url)
    assert done.returncode == 2
    assert done.stderr == f"gcs: {malformed}:2: expected NAME,VALUE: 'ANGLE_MAX 1 2'\n"


PLAN = {
    "fileType": "Plan", "version": 1, "groundStation": "QGroundControl",
    "geoFence": {"circles": [], "polygons": [], "version": 2},
    "rallyPoints": {"points": [], "version": 2},
    "mission": {
        "version": 2, "firmwareType": 3, "vehicleType": 2, "cruiseSpeed": 15, "hoverSpeed": 5,
        "plannedHomePosition": [52.4030014, 16.9509968, 60.5],
        "items": [
            {"type": "SimpleItem", "autoContinue": True, "command": 22, "doJumpId": 1,
             "frame": 3, "params": [0, 0, 0, 0, 0, 0, 10]},
            {"type": "SimpleItem", "autoContinue": True, "command": 16, "doJumpId": 2,
             "frame": 3, "params": [2, 0, 0, 0, 52.4031, 16.9512, 12.5]},
            {"type": "SimpleItem", "autoContinue": True, "command": 16, "doJumpId": 3,
             "frame": 3, "params": [0, 0, 0, 0, 52.4029, 16.9507, 12.5]},
            {"type": "SimpleItem", "autoContinue": True, "command": 20, "doJumpId": 4,
             "frame": 2, "params": [0, 0, 0, 0, 0, 0, 0]},
        ],
    },
}


@pytest.mark.slow
def test_mission_upload_plan_download_wpl_compare_and_clear(url, tmp_path):
    plan = tmp_path / "square.plan"
    plan.write_text(json.dumps(PLAN))
    done = gcs("mission", "upload", str(plan), url=url)
    assert done.returncode == 0, done.stderr
    assert done.stdout == f"uploaded 5 items from {plan}\n"
    assert done.stderr.splitlines()[-1] == "mission items 5/5"

    wpl = tmp_path / "back.waypoints"
    assert ok("mission", "download", str(wpl), url=url) == \
        f"downloaded 5 items to {wpl} (wpl)\n"
    assert wpl.read_text().startswith("QGC WPL 110\n")
    assert read_mission(wpl) == parse_plan(json.dumps(PLAN))
    as_plan = tmp_path / "back.plan"
    ok("mission", "download", str(as_plan), url=url)
    assert read_mission(as_plan) == read_mission(wpl)

    assert ok("mission", "clear", url=url) == "mission cleared\n"
    cleared = tmp_path / "cleared.txt"
    ok("mission", "download", str(cleared), url=url)
    assert len(read_mission(cleared)) <= 1  # at most ArduPilot's home item


def test_mission_refusals_and_bad_files(url, tmp_path):
    bad_frame = json.loads(json.dumps(PLAN))
    bad_frame["mission"]["items"][1]["frame"] = 99  # no such MAV_FRAME
    plan = tmp_path / "frame.plan"
    plan.write_text(json.dumps(bad_frame))
    done = gcs("mission", "upload", str(plan), url=url)
    assert done.returncode == 1
    assert done.stderr.splitlines()[-1] == \
        "gcs: mission upload (at item 2) refused: UNSUPPORTED_FRAME"

    bad = tmp_path / "bad.waypoints"
    bad.write_text("QGC WPL 110\n0\t0\t0\t16\t0\t0\t0\t0\t1\t2\n")
    done = gcs("mission", "upload", str(bad), url=url)
    assert done.returncode == 2
    assert done.stderr == f"gcs: {bad}:2: expected 12 fields, got 10: " \
                          f"'0\\t0\\t0\\t16\\t0\\t0\\t0\\t0\\t1\\t2'\n"


# ------------------------------------------------------------------ in-process units


def test_mode_names_and_numbers():
    assert [mode_number(n) for n in ("guided", "LAND", "20")] == [4, 9, 20]
    assert all(mode_number(mode_name(v)) == v for v in COPTER_MODES.values())
    assert mode_name(12) == "MODE(12)"
    with pytest.raises(ValueError, match="unknown ArduCopter mode 'HOVER'"):
        mode_number("HOVER")


def test_telemetry_joins_chunked_statustext_and_keeps_refusal_texts():
    t = Telemetry()
    long_text = "PreArm: " + "x" * 60
    t.update(mavlink.MAVLink_statustext_message(2, long_text[:50].encode(), 7, 0), 1.0)
    assert t.last_text is None  # a full chunk: more follow
    t.update(mavlink.MAVLink_statustext_message(2, long_text[50:].encode(), 7, 1), 1.1)
    t.update(mavlink.MAVLink_statustext_message(6, b"Arming motors", 0, 0), 1.2)
    assert t.last_text.text == "Arming motors"
    assert t.texts_since(1.0) == [long_text]  # INFO is not a reason
    assert t.texts_since(1.2) == []


@settings(max_examples=200, deadline=None)
@given(st.floats(width=32, allow_nan=False, allow_infinity=False))
def test_float32_text_reads_back_to_the_same_float32(value):
    text = float32_text(value)
    assert struct.pack("<f", float(text)) == struct.pack("<f", value)
    assert len(text) <= 16


def test_parm_parsing_and_its_errors():
    text = "# comment\nANGLE_MAX,3000\n\nPSC_POSZ_P 1.5  # trailing\n"
    assert parse_parm(text, "a.parm") == [("ANGLE_MAX", 3000.0, 2), ("PSC_POSZ_P", 1.5, 4)]
    with pytest.raises(UsageError) as caught:
        parse_parm("A,1,2\nB,nan\nTHIS_NAME_IS_TOO_LONG,1\nC,x\n", "b.parm")
    assert str(caught.value).splitlines() == [
        "b.parm:1: expected NAME,VALUE: 'A,1,2'",
        "b.parm:2: B: not a finite number: 'nan'",
        "b.parm:3: bad parameter name 'THIS_NAME_IS_TOO_LONG': 1..16 printable characters, "
        "no spaces",
        "b.parm:4: C: not a finite number: 'x'",
    ]


@pytest.mark.slow
def test_fail_injects_and_clears_a_failure_through_the_sim_parameters(url, sysid):
    assert ok("fail", "baro", "off", url=url) == "BARO: failure OFF injected\n"
    assert ok("param", "get", "SIM_BARO_DISABLE", url=url).split()[-1] == "1"
    assert ok("fail", "BARO", "OK", url=url) == "BARO: failure cleared\n"
    assert ok("param", "get", "SIM_BARO_DISABLE", url=url).split()[-1] == "0"
    assert ok("fail", "MOTOR", "OFF", "--instance", "3", url=url) == (
        "MOTOR 3: failure OFF injected\n")
    assert ok("param", "get", "SIM_ENGINE_FAIL", url=url).split()[-1] == "4"
    assert ok("fail", "MOTOR", "OK", url=url) == "MOTOR: failure cleared\n"
    refused = gcs("fail", "GPS", "GARBAGE", url=url)
    assert refused.returncode == 1
    said, reason = refused.stderr.splitlines()[:2]
    assert said == f"gcs: vehicle sysid {sysid} on {url}"
    assert reason.startswith("gcs: inject failure GPS GARBAGE refused: UNSUPPORTED")
