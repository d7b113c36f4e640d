"""`gcs fly`: scenario parsing and validation, the check semantics on a scripted fake vehicle,
JUnit XML, the command line, and determinism of the in-process runner (same bytes twice, with
random sleeps in the loop, and with the machine loaded)."""

from __future__ import annotations

import math
import pickle
import random
import subprocess
import sys
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from firmware_emul.mavlink.dialect import mavlink2
from gcs_tools import fly as fly_cli
from gcs_tools.junit import junit_xml
from gcs_tools.missionfiles import read_mission
from gcs_tools.runner import (
    ERROR,
    FAIL,
    PASS,
    SKIPPED,
    FlightRunner,
    InProcessVehicle,
    MemoryLink,
    SpeedupPacer,
    fly,
)
from gcs_tools.scenario import (
    AttitudeStep,
    DisturbStep,
    ExpectStep,
    FailStep,
    GotoStep,
    ModeStep,
    ScenarioError,
    load_scenario,
    parse_scenario,
)
from sitl.geodesy import parse_home
from sitl.physics.disturbances import parse_impulse
from sitl.physics.wind import parse_gust, parse_turbulence, parse_wind

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def scenario(steps: str, vehicle: str = "seed = 1") -> str:
    return f"name = \"t\"\n[vehicle]\n{vehicle}\n{steps}"


# --- parsing ----------------------------------------------------------------------------


def test_parse_every_step_kind(tmp_path):
    (tmp_path / "m.plan").write_text((EXAMPLES / "square.plan").read_text())
    text = scenario("""
[[step]]
mode = "guided"
[[step]]
arm = true
timeout = 3
[[step]]
takeoff = 5.0
[[step]]
wait = 8.0
[[step]]
attitude = { roll = 10.0, pitch = 0.0, yaw = 0.0, thrust = 0.5 }
for = 3.0
[[step]]
goto = { lat = 52.4031, lon = 16.9511, alt = 5 }
[[step]]
goto = { north = 10, east = -5, alt = 5 }
[[step]]
land = true
[[step]]
rtl = true
[[step]]
param = { FS_GCS_ENABLE = 1, WPNAV_SPEED = 400.5 }
[[step]]
mission = "m.plan"
[[step]]
disturb = { torque = [0.5, 0, 0], duration = 0.2 }
[[step]]
disturb = { gust = 5.0, from = 270, duration = 2.0 }
[[step]]
heartbeat = false
[[step]]
expect = "relative_alt"
between = [4.5, 5.5]
within = 10
for = 2
[[step]]
expect = "mode"
equals = "rtl"
name = "back home"
""", 'seed = 7\nspeedup = 4\ndynamics = "rigid-body"\nwind = "3,270"\nturbulence = "light"\n'
         'home = "52.4,16.95,60,90"\ngusts = ["5,2,4,90"]\nimpulses = ["1,0.1,0,0,0,0.1,0,0"]\n'
         'params = { SYSID_THISMAV = 1 }')
    s = parse_scenario(text, "t.toml", tmp_path)
    assert len(s.steps) == 16 and s.checks == 2
    assert isinstance(s.steps[0], ModeStep) and s.steps[0].number == 4
    assert s.steps[1].timeout_s == 3.0
    assert isinstance(s.steps[4], AttitudeStep) and s.steps[4].seconds == 3.0
    assert isinstance(s.steps[6], GotoStep) and s.steps[6].east_m == -5.0
    assert s.steps[9].values == (("FS_GCS_ENABLE", 1.0), ("WPNAV_SPEED", 400.5))
    assert isinstance(s.steps[12], DisturbStep) and s.steps[12].gust_speed_mps == 5.0
    check = s.steps[14]
    assert isinstance(check, ExpectStep) and check.within_s == 10 and check.hold_s == 2
    assert s.steps[15].equals == "RTL" and s.steps[15].label == "back home"
    v = s.vehicle
    assert (v.seed, v.speedup, v.dynamics) == (7, 4.0, "rigid-body")
    assert v.turbulence_w20_mps == parse_turbulence("light")
    assert v.steady_wind_nwu == parse_wind("3,270") and v.home == parse_home("52.4,16.95,60,90")
    assert v.gusts == (parse_gust("5,2,4,90"),)
    assert v.impulses == (parse_impulse("1,0.1,0,0,0,0.1,0,0"),)
    assert s.steps[10].items == tuple(read_mission(tmp_path / "m.plan"))
    assert pickle.loads(pickle.dumps(s)) == s  # as a sweep sends it to its workers


def test_every_example_parses():
    files = sorted(EXAMPLES.glob("*.toml"))
    assert len(files) >= 6
    for path in files:
        assert load_scenario(path).checks >= 3, path


@pytest.mark.parametrize("steps, vehicle, fragment", [
    ("[[step]]\nfly = 1", "", "exactly one action"),
    ("[[step]]\nmode = \"GUIDED\"\narm = true", "", "exactly one action"),
    ("[[step]]\nmode = \"HOVER\"", "", "unknown mode 'HOVER'"),
    ("[[step]]\narm = 1", "", "expected true or false"),
    ("[[step]]\ntakeoff = -1", "", "must be > 0"),
    ("[[step]]\nwait = nan", "", "finite number"),
    ("[[step]]\nwait = 1\nwithin = 2", "", "unknown key(s) within"),
    ("[[step]]\nattitude = { roll = 10 }", "", "needs for = SECONDS"),
    ("[[step]]\nattitude = { roll = 95 }\nfor = 1", "", "not within +-90"),
    ("[[step]]\nattitude = { thrust = 2 }\nfor = 1", "", "not in [0, 1]"),
    ("[[step]]\ngoto = { lat = 1, alt = 5 }", "", "both lat and lon"),
    ("[[step]]\ngoto = { lat = 1, lon = 2, north = 3, alt = 5 }", "", "lat and lon, or north"),
    ("[[step]]\nmission = \"nope.plan\"", "", "does not exist"),
    ("[[step]]\ndisturb = { torque = [1, 0], duration = 1 }", "", "3 numbers"),
    ("[[step]]\ndisturb = { torque = [1, 0, 0] }", "", "missing key(s) duration"),
    ("[[step]]\ndisturb = { torque = [1,0,0], gust = 3, duration = 1 }", "", "not both"),
    ("[[step]]\nparam = { \"BAD NAME\" = 1 }", "", "not a parameter name"),
    ("[[step]]\nfail = \"GPS\"", "", "expected \"UNIT TYPE\""),
    ("[[step]]\nfail = \"ENGINE OFF\"", "", "unknown failure unit 'ENGINE'"),
    ("[[step]]\nfail = \"GPS BROKEN\"", "", "unknown failure type 'BROKEN'"),
    ("[[step]]\nfail = \"MOTOR OFF -1\"", "", "instance '-1' is not an integer"),
    ("[[step]]\nexpect = \"altitude\"\nbetween = [1, 2]", "", "unknown telemetry field"),
    ("[[step]]\nexpect = \"roll\"", "", "exactly one of between"),
    ("[[step]]\nexpect = \"roll\"\nbetween = [2, 1]", "", "lo > hi"),
    ("[[step]]\nexpect = \"armed\"\nbetween = [0, 1]", "", "use equals"),
    ("[[step]]\nexpect = \"armed\"\nequals = 1", "", "true or false"),
    ("[[step]]\nexpect = \"mode\"\nequals = \"HOVER\"", "", "is not a mode"),
    ("[[step]]\nexpect = \"roll\"\nbetween = [1, 2]\nfor = -1", "", "must be >= 0"),
    ("[[step]]\nwait = 1", "colour = 1", "unknown key(s) colour"),
    ("[[step]]\nwait = 1", "seed = -1", "integer >= 0"),
    ("[[step]]\nwait = 1", "speedup = 0", "must be > 0"),
    ("[[step]]\nwait = 1", "dynamics = \"magic\"", "choose one of"),
    ("[[step]]\nwait = 1", "without = [\"drag\"]", "not a term of the rigid-body model"),
    ("[[step]]\nwait = 1", "with = [\"rockets\"]", "unknown addition"),
    ("[[step]]\nwait = 1", "wind = \"fast\"", "[vehicle] wind"),
    ("[[step]]\nwait = 1", "home = \"1,2\"", "[vehicle] home"),
    ("[[step]]\nwait = 1", "params = \"nope.parm\"", "does not exist"),
    ("", "", "no steps"),
])
def test_bad_scenarios_name_the_problem(tmp_path, steps, vehicle, fragment):
    with pytest.raises(ScenarioError) as info:
        parse_scenario(scenario(steps, vehicle), "bad.toml", tmp_path)
    assert fragment in str(info.value)
    assert str(info.value).startswith("bad.toml: ")


def test_not_toml_and_unreadable(tmp_path):
    with pytest.raises(ScenarioError, match="not valid TOML"):
        parse_scenario("[[step]\nmode = ", "x.toml")
    with pytest.raises(ScenarioError, match="cannot read"):
        load_scenario(tmp_path / "missing.toml")


@settings(max_examples=150, deadline=None)
@given(st.text(max_size=200))
def test_any_text_is_a_scenario_or_a_scenario_error(text):
    try:
        parse_scenario(text, "fuzz.toml")
    except ScenarioError as exc:
        assert str(exc).startswith("fuzz.toml: ")


# --- check semantics on a scripted vehicle ------------------------------------------------


class ScriptedVehicle:
    """A fake FlightVehicle: 20 ms ticks; HEARTBEAT at 1 Hz (GUIDED, armed), ATTITUDE every
    tick with roll = roll_of(t) [deg]; every COMMAND_LONG is ACKed ACCEPTED."""

    def __init__(self, roll_of) -> None:
        self.link = MemoryLink()
        self.mav = mavlink2.MAVLink(self.link, srcSystem=255, srcComponent=190)
        self._vehicle = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
        self._parser = mavlink2.MAVLink(None)
        self._reply = mavlink2.MAVLink(None)
        self._t_ms = 0
        self.roll_of = roll_of

    @property
    def now_s(self) -> float:
        return self._t_ms / 1000.0

    def _msg(self, msg):
        buf = msg.pack(self._vehicle)
        return self._reply.parse_buffer(buf)[0]

    def receive(self, max_wait_s: float) -> list:
        self._t_ms += 20
        out = []
        for _, data in self.link.receive(0):
            for m in self._parser.parse_buffer(data) or []:
                if m.get_type() == "COMMAND_LONG":
                    out.append(self._msg(mavlink2.MAVLink_command_ack_message(m.command, 0)))
        if self._t_ms % 1000 == 20:
            out.append(self._msg(mavlink2.MAVLink_heartbeat_message(2, 3, 209, 4, 4, 3)))
        roll = math.radians(self.roll_of(self.now_s))
        out.append(self._msg(mavlink2.MAVLink_attitude_message(self._t_ms, roll, 0, 0, 0, 0, 0)))
        return out

    def disturb(self, step) -> None:
        raise AssertionError("not used")

    def close(self) -> None:
        pass


def fly_scripted(steps: str, roll_of, timeout: str = "") -> list:
    s = parse_scenario(timeout + scenario(steps))
    return list(FlightRunner(s, ScriptedVehicle(roll_of)).run().results)


def test_within_passes_when_reached_and_reports_time():
    [r] = fly_scripted("[[step]]\nexpect = \"roll\"\nbetween = [4, 6]\nwithin = 5",
                       lambda t: t)  # roll [deg] = t [s]
    assert r.outcome == PASS
    assert 4.0 <= r.end_s <= 4.1 and "roll = 4.0" in r.message


def test_within_fails_with_last_and_closest_value():
    [r] = fly_scripted("[[step]]\nexpect = \"roll\"\nbetween = [10, 20]\nwithin = 2",
                       lambda t: 8.0 * math.sin(t))
    assert r.outcome == FAIL
    assert "not in [10.000, 20.000] within 2 s" in r.message
    assert "closest 8.000" in r.message  # max of 8 sin(t) on [0, 2] at t = pi/2
    assert r.end_s == pytest.approx(r.start_s + 2.0, abs=0.021)


def test_for_holds_the_whole_window_and_reports_the_range():
    [r] = fly_scripted("[[step]]\nexpect = \"roll\"\nbetween = [-1, 1]\nfor = 3",
                       lambda t: 0.5 * math.sin(t))
    assert r.outcome == PASS and "range" in r.message
    assert r.end_s - r.start_s == pytest.approx(3.0, abs=0.021)


def test_for_fails_at_the_first_violation_but_keeps_the_timeline():
    results = fly_scripted("[[step]]\nexpect = \"roll\"\nbetween = [-1, 1]\nfor = 3\n"
                           "[[step]]\nexpect = \"roll\"\nbetween = [-100, 100]",
                           lambda t: 0.0 if t < 2.0 else 5.0)
    r, after = results
    assert r.outcome == FAIL
    assert "roll = 5.000 at t = 2.0" in r.message and "range 0.000 .. 5.000" in r.message
    assert r.end_s - r.start_s == pytest.approx(3.0, abs=0.021)
    assert after.outcome == PASS  # a failed check does not stop the flight


def test_equals_on_mode_and_armed_and_instant_check():
    results = fly_scripted("[[step]]\nexpect = \"mode\"\nequals = \"GUIDED\"\n"
                           "[[step]]\nexpect = \"armed\"\nequals = false\n"
                           "[[step]]\nexpect = \"system_status\"\nequals = \"ACTIVE\"",
                           lambda t: 0.0)
    assert [r.outcome for r in results] == [PASS, FAIL, PASS]
    assert "armed = true, not == false" in results[1].message


def test_scenario_timeout_is_an_error_and_skips_the_rest():
    results = fly_scripted("[[step]]\nwait = 5\n[[step]]\nexpect = \"roll\"\nequals = 0",
                           lambda t: 0.0, timeout="timeout = 2\n")
    assert [r.outcome for r in results] == [ERROR, SKIPPED]
    assert "scenario timeout" in results[0].message


# --- junit and the command line -----------------------------------------------------------


def test_junit_one_testcase_per_check_with_the_measured_value():
    s = parse_scenario(scenario("[[step]]\nwait = 0.5\n"
                                "[[step]]\nexpect = \"roll\"\nbetween = [-1, 1]\n"
                                "[[step]]\nexpect = \"roll\"\nbetween = [5, 6]"))
    flight = FlightRunner(s, ScriptedVehicle(lambda t: 0.25)).run()
    root = ET.fromstring(junit_xml([flight]))
    suite = root.find("testsuite")
    assert (suite.get("tests"), suite.get("failures"), suite.get("errors")) == ("2", "1", "0")
    failure = suite.find("testcase/failure")
    assert "roll = 0.250, not in [5.000, 6.000]" in failure.get("message")


SHORT = """
[[step]]
mode = "GUIDED"
[[step]]
expect = "mode"
equals = "GUIDED"
[[step]]
expect = "armed"
equals = true
"""


def test_cli_exit_status_junit_and_log(tmp_path, capsys):
    path = tmp_path / "short.toml"
    path.write_text(scenario(SHORT))
    junit = tmp_path / "out" / "report.xml"
    status = fly_cli.main([str(path), "--junit", str(junit), "--log", str(tmp_path / "log"),
                           "--quiet"])
    out = capsys.readouterr().out
    assert status == 1  # the vehicle is not armed
    assert "FAILED: 1/2 checks passed" in out and "armed = false, not == true" in out
    suite = ET.parse(junit).getroot().find("testsuite")
    assert (suite.get("tests"), suite.get("failures")) == ("2", "1")
    assert (tmp_path / "log" / "truth.csv").is_file()
    assert (tmp_path / "log" / "flight.tlog").stat().st_size > 1000


def test_cli_bad_scenario_is_status_2(tmp_path, capsys):
    path = tmp_path / "bad.toml"
    path.write_text(scenario("[[step]]\nmode = \"HOVER\""))
    assert fly_cli.main([str(path)]) == 2
    assert "unknown mode 'HOVER'" in capsys.readouterr().err


def test_cli_set_and_wind_reach_the_vehicle(tmp_path, capsys):
    path = tmp_path / "short.toml"
    path.write_text(scenario(SHORT))
    assert fly_cli.main([str(path), "--set", "NO_SUCH_PARAM=1"]) == 2
    assert "NO_SUCH_PARAM" in capsys.readouterr().err
    assert fly_cli.main([str(path), "--set", "PSC_POSZ_P=1e9"]) == 2
    assert "PSC_POSZ_P: 1000000000.0 out of range" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        fly_cli.main([str(path), "--wind", "3,400"])
    assert "--wind" in capsys.readouterr().err
    status = fly_cli.main([str(path), "--set", "PSC_POSZ_P=1.5", "--wind", "3,90", "--quiet"])
    assert status == 1 and "FAILED: 1/2 checks passed" in capsys.readouterr().out


def test_checks_report_their_measured_value():
    s = parse_scenario(scenario(
        '[[step]]\nexpect = "armed"\nequals = true\n'
        '[[step]]\nexpect = "relative_alt"\nbetween = [-1, 1]\nfor = 0.5\n'
        '[[step]]\nexpect = "mode"\nequals = "GUIDED"\nwithin = 0.2\n'
        '[[step]]\nwait = 0.1\n'))
    armed, alt, mode, wait = fly(s).results
    assert armed.measured is False and armed.outcome == "fail"
    assert isinstance(alt.measured, float) and -1.0 <= alt.measured <= 1.0
    assert mode.measured == "STABILIZE" and mode.outcome == "fail"
    assert wait.measured is None


def test_refused_command_is_an_error_and_the_rest_is_skipped(tmp_path):
    s = parse_scenario(scenario("[[step]]\ntakeoff = 3\ntimeout = 1.5\n"
                                "[[step]]\nexpect = \"relative_alt\"\nbetween = [2, 4]"))
    flight = fly(s)
    first, second = flight.results
    assert first.outcome == ERROR and "FAILED after 1.5 s" in first.message
    assert "Takeoff" in first.message  # the vehicle's STATUSTEXT explains it
    assert second.outcome == SKIPPED and not flight.ok


def test_fail_steps_send_inject_failure_and_an_unsupported_one_is_an_error():
    s = parse_scenario(scenario("[[step]]\nwait = 1\n[[step]]\nfail = \"motor off 2\"\n"
                                "[[step]]\nfail = \"GPS OK\"\n"
                                "[[step]]\nfail = \"gps garbage\"\ntimeout = 1.5"))
    assert isinstance(s.steps[1], FailStep)
    assert (s.steps[1].unit, s.steps[1].failure_type, s.steps[1].instance) == ("MOTOR", "OFF", 2)
    flight = fly(s)
    _, motor, clear, garbage = flight.results
    assert motor.outcome == PASS and "accepted" in motor.message
    assert clear.outcome == PASS
    assert garbage.outcome == ERROR and "UNSUPPORTED after 1.5 s" in garbage.message
    assert "GPS GARBAGE not supported" in garbage.message  # the vehicle's STATUSTEXT


# --- determinism ----------------------------------------------------------------------------

LIFT = """
[[step]]
mode = "GUIDED"
[[step]]
arm = true
[[step]]
takeoff = 2.0
[[step]]
disturb = { torque = [0.2, 0, 0], duration = 0.1 }
[[step]]
expect = "relative_alt"
between = [1.0, 3.0]
within = 4.0
"""


def truth_bytes(tmp_path: Path, name: str, pace=None) -> bytes:
    s = parse_scenario(scenario(LIFT, "seed = 11"))
    flight = fly(s, log_dir=tmp_path / name, pace=pace)
    assert flight.ok, flight.results
    log = tmp_path / name
    return ((log / "truth.csv").read_bytes() + (log / "flight.tlog").read_bytes()
            + (log / "logs" / "00000001.BIN").read_bytes())


@pytest.mark.slow
def test_same_scenario_and_seed_give_the_same_log_bytes_under_jitter_and_load(tmp_path):
    first = truth_bytes(tmp_path, "a")
    assert first.count(b"\n") > 300
    rng = random.Random(5)
    jitter = truth_bytes(tmp_path, "b", pace=lambda t: time.sleep(rng.random() * 2e-4)
                         if rng.random() < 0.05 else None)
    burner = subprocess.Popen([sys.executable, "-c", "while True: pass"])
    try:
        loaded = truth_bytes(tmp_path, "c")
    finally:
        burner.kill()
        burner.wait()
    assert first == jitter == loaded
    other_seed = fly(parse_scenario(scenario(LIFT, "seed = 12")), log_dir=tmp_path / "d")
    assert other_seed.ok
    assert (tmp_path / "d" / "truth.csv").read_bytes() != first


def test_truth_csv_has_the_physics_process_format(tmp_path):
    from sitl.physics.process import TRUTH_COLUMNS

    vehicle = InProcessVehicle(parse_scenario(scenario(SHORT)).vehicle, tmp_path)
    for _ in range(10):
        vehicle.receive()
    vehicle.close()
    lines = (tmp_path / "truth.csv").read_text().splitlines()
    assert lines[0] == ",".join(TRUTH_COLUMNS)
    times = [float(line.split(",")[0]) for line in lines[1:]]
    assert times == [0.0, 0.01, 0.02]


def test_speedup_pacer_holds_absolute_deadlines():
    now = [100.0]
    sleeps: list[float] = []

    def sleep(s: float) -> None:
        sleeps.append(s)
        now[0] += s

    pacer = SpeedupPacer(2.0, clock=lambda: now[0], sleep=sleep)
    pacer(0.0)
    now[0] += 0.1  # work took 0.1 s wall
    pacer(1.0)  # deadline 0.5 s after the start
    assert sleeps == [pytest.approx(0.4)]
    with pytest.raises(ValueError, match="speedup"):
        SpeedupPacer(0.0)


def test_connect_refuses_disturb_steps():
    s = parse_scenario(scenario("[[step]]\ndisturb = { torque = [1, 0, 0], duration = 1 }"))
    with pytest.raises(ScenarioError, match="--connect"):
        fly(s, connect="udpin:127.0.0.1:1")


@pytest.mark.slow
def test_attitude_and_goto_steps_fly_the_vehicle():
    s = parse_scenario(scenario("""
[[step]]
mode = "GUIDED"
[[step]]
arm = true
[[step]]
takeoff = 3.0
[[step]]
expect = "relative_alt"
between = [2.7, 3.3]
within = 10
[[step]]
attitude = { roll = 10.0, pitch = 0.0, yaw = 0.0, thrust = 0.5 }
for = 2.0
[[step]]
expect = "roll"
between = [8.0, 12.0]
[[step]]
goto = { north = 0.0, east = 0.0, alt = 3.0 }
[[step]]
expect = "roll"
between = [-3.0, 3.0]
within = 3.0
"""))
    flight = fly(s)
    assert flight.ok, [(r.step.label, r.outcome, r.message) for r in flight.results]
    assert "40 SET_ATTITUDE_TARGET at 20 Hz" in flight.results[4].message


def test_an_unwritable_junit_path_is_refused_before_flying(tmp_path):
    path = tmp_path / "hover.toml"
    path.write_text(scenario(""))
    (tmp_path / "a-file").write_text("")
    report = tmp_path / "a-file" / "report.xml"
    done = subprocess.run([sys.executable, "-m", "gcs_tools", "fly", str(path), "--junit",
                           str(report)], capture_output=True, text=True, timeout=120)
    assert done.returncode == 2 and done.stdout == ""  # no flight started
    assert done.stderr == (f"gcs: error: argument --junit: cannot write '{report}': "
                           f"'{report.parent}' is not a folder\n")
