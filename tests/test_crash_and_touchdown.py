"""After a touchdown it did not plan, the vehicle ends disarmed as ArduCopter's does: the crash
check (more than 30 deg from the attitude target for 2 s while not accelerating -> "Crash:
Disarming"), AUTO idling on the ground after a touchdown and the DISARM_DELAY auto-disarm; an
empty battery is reported (STATUSTEXT CRITICAL, and the firmware process's console)."""

from __future__ import annotations

import io
import math
import re

import pytest

from firmware_emul.firmware import Firmware
from firmware_emul.process import console_printer
from firmware_emul.vehicle.crash_check import (
    MAV_SEVERITY_EMERGENCY,
    CrashCheck,
    CrashCheckConfig,
    thrust_angle_error,
)
from firmware_emul.vehicle.failsafe import BatteryFailsafe, BatteryFailsafeConfig
from firmware_emul.vehicle.modes import Mode
from firmware_emul.vehicle.param_defs import default_store
from firmware_emul.vehicle_api import MissionItem
from sitl.physics.battery import BatteryParams
from sitl.physics.world import WorldConfig
from sitl.simulation import InProcessSim
from tests.rigs import airborne

DEG = math.pi / 180.0
STEP_US = 20_000  # the land-detector task's period


def _run(check: CrashCheck, seconds: float, error_deg: float, accel: float = 0.0,
         mode: Mode = Mode.STABILIZE, landed: bool = False, start_us: int = 0) -> list[str]:
    texts = []
    for k in range(round(seconds * 1e6 / STEP_US)):
        text = check.update(start_us + k * STEP_US, True, landed, mode, error_deg * DEG,
                            (accel, 0.0, 0.0))
        if text is not None:
            texts.append(text)
    return texts


def test_crash_after_two_seconds_beyond_30_deg_at_rest() -> None:
    check = CrashCheck()
    texts = _run(check, 1.9, 45.0)
    assert texts == []
    texts = _run(check, 0.2, 45.0, start_us=1_900_000)
    assert texts == ["Crash: Disarming: AngErr=45>30, Accel=0.0<3.0"]


@pytest.mark.parametrize("kwargs", [
    {"error_deg": 30.0},  # not beyond 30 deg
    {"error_deg": 60.0, "accel": 4.0},  # still accelerating (falling, sliding)
    {"error_deg": 60.0, "landed": True},
    {"error_deg": 60.0, "mode": Mode.ACRO},
])
def test_no_crash(kwargs) -> None:
    assert _run(CrashCheck(), 5.0, **kwargs) == []


def test_disabled_and_interrupted() -> None:
    assert _run(CrashCheck(CrashCheckConfig(enable=0)), 5.0, 60.0) == []
    check = CrashCheck()
    assert _run(check, 1.5, 60.0) == []
    assert _run(check, 0.1, 10.0, start_us=1_500_000) == []  # the timer starts again
    assert _run(check, 1.9, 60.0, start_us=1_600_000) == []
    assert len(_run(check, 0.2, 60.0, start_us=3_500_000)) == 1


def test_thrust_angle_error() -> None:
    assert thrust_angle_error(0.0, 0.0, 0.0, 0.0) == 0.0
    assert thrust_angle_error(40 * DEG, 0.0, 0.0, 0.0) == pytest.approx(40 * DEG)
    assert thrust_angle_error(0.0, -30 * DEG, 0.0, 10 * DEG) == pytest.approx(40 * DEG)
    assert thrust_angle_error(30 * DEG, 0.0, 0.0, 30 * DEG) == pytest.approx(
        math.acos(math.cos(30 * DEG) ** 2))


def test_crash_check_config_refuses_bad_values() -> None:
    with pytest.raises(ValueError, match="FS_CRASH_CHECK"):
        CrashCheckConfig(enable=2)
    with pytest.raises(ValueError, match="accel_max"):
        CrashCheckConfig(accel_max=math.nan)


def test_battery_empty_reported_once() -> None:
    monitor = BatteryFailsafe(BatteryFailsafeConfig(capacity_mah=1000.0))
    assert monitor.check_empty(13.0, 999.0) is None and not monitor.empty
    event = monitor.check_empty(12.61, 1000.4)
    assert event is not None and event.severity == 2 and event.mode is None
    assert event.message == "Battery 1 is empty: 12.61 V, 1000 mAh used of 1000 mAh"
    assert monitor.check_empty(12.5, 1100.0) is None and monitor.empty
    assert BatteryFailsafe(BatteryFailsafeConfig(capacity_mah=0.0)).check_empty(1, 9e9) is None


def test_console_shows_the_serious_messages_only() -> None:
    err = io.StringIO()
    show = console_printer(err)
    show(2, "Battery 1 is empty: 12.61 V, 5000 mAh used of 5000 mAh")
    show(0, "Crash: Disarming: AngErr=45>30, Accel=0.0<3.0")
    show(6, "Landed")
    assert err.getvalue().splitlines() == [
        "firmware-emul: Battery 1 is empty: 12.61 V, 5000 mAh used of 5000 mAh",
        "firmware-emul: Crash: Disarming: AngErr=45>30, Accel=0.0<3.0"]


def _texts(fw: Firmware, into: list[tuple[int, str]]) -> list[tuple[int, str]]:
    into += fw.statustexts()
    return into


def test_held_level_on_the_ground_far_from_its_target_the_vehicle_disarms() -> None:
    """STABILIZE with full roll stick and a throttle that unloads the legs but cannot lift:
    the ground holds the airframe level, 45 deg from the target -> crash check."""
    store = default_store()
    store.set("ANGLE_MAX", 4500)
    sim = InProcessSim(params=store)
    fw = sim.firmware
    assert sim.run_until(lambda s: fw.arm().ok, 20.0)
    texts: list[tuple[int, str]] = []
    for _ in range(30):  # 6 s
        fw.manual_control(0.0, 1.0, 0.4, 0.0)  # roll stick right, throttle 0.8 x hover
        sim.run_for(0.2)
        _texts(fw, texts)
        if not fw.arming.armed:
            break
    crash = [t for t in texts if t[1].startswith("Crash: Disarming")]
    assert crash and crash[0][0] == MAV_SEVERITY_EMERGENCY, texts
    assert re.fullmatch(r"Crash: Disarming: AngErr=\d+>30, Accel=\d\.\d<3\.0", crash[0][1])
    assert not fw.arming.armed and sim.world.outputs()[2] == 0.0


def test_a_lean_within_30_deg_held_on_the_ground_is_no_crash() -> None:
    sim = InProcessSim()
    fw = sim.firmware
    assert sim.run_until(lambda s: fw.arm().ok, 20.0)
    for _ in range(30):
        fw.manual_control(0.0, 0.8, 0.4, 0.0)  # 24 deg
        sim.run_for(0.2)
    assert fw.arming.armed and not any("Crash" in t for _, t in fw.statustexts())


@pytest.mark.slow
def test_auto_touchdown_mid_mission_idles_and_disarms_after_disarm_delay() -> None:
    """A waypoint 3 m below home (MSL frame): AUTO flies into the ground; once landed the
    motors idle (ArduCopter's ground handling) and DISARM_DELAY (10 s) later it disarms."""
    sim = airborne(altitude=4.0)
    fw = sim.firmware
    lat, lon, home_msl = fw.frame.home
    below = MissionItem(1, 0, 16, 0, 1, 0.0, 0.0, 0.0, 0.0, round((lat + 8e-5) * 1e7),
                        round(lon * 1e7), home_msl - 3.0)
    beyond = MissionItem(2, 3, 16, 0, 1, 0.0, 0.0, 0.0, 0.0, round((lat + 3e-4) * 1e7),
                         round(lon * 1e7), 10.0)
    home = MissionItem(0, 0, 16, 0, 1, 0.0, 0.0, 0.0, 0.0, round(lat * 1e7), round(lon * 1e7),
                       home_msl)
    assert fw.set_mission(0, [home, below, beyond]).ok
    assert fw.set_mode(Mode.AUTO).ok
    texts: list[tuple[int, str]] = []
    assert sim.run_until(lambda s: fw.landed and fw.touched_down, 40.0), _texts(fw, texts)
    landed_us = sim.t_us
    sim.run_for(1.0)
    assert fw.arming.armed and fw.motors == (fw.spin_arm,) * 4  # idling on the ground
    assert sim.run_until(lambda s: not fw.arming.armed, 12.0)
    assert 9.0 <= (sim.t_us - landed_us) / 1e6 <= 11.0
    _texts(fw, texts)
    assert (6, "Disarming: disarm delay") in texts
    assert fw.modes.mode == Mode.AUTO and sim.world.outputs()[2] == 0.0


@pytest.mark.slow
def test_a_flat_battery_in_auto_is_reported_empty() -> None:
    """A soak at 15 m/s on a 0.3 Ah pack with ArduPilot's failsafe defaults (no action): the
    vehicle reports the empty pack once, then the low and critical voltages, and flies on in
    AUTO (the defaults take no action)."""
    store = default_store()
    store.set("BATT_CAPACITY", 300)
    store.set("WPNAV_SPEED", 1500)
    world = WorldConfig(dynamics="rigid-body", battery=BatteryParams(capacity_ah=0.3))
    sim = airborne(store, altitude=10.0, world=world)
    fw = sim.firmware
    lat, lon, _ = fw.frame.home
    items = [MissionItem(0, 0, 16, 0, 1, 0.0, 0.0, 0.0, 0.0, round(lat * 1e7), round(lon * 1e7),
                         0.0)]
    for seq in range(1, 40):
        north = 60.0 if seq % 2 else -60.0
        items.append(MissionItem(seq, 3, 16, 0, 1, 0.0, 0.0, 0.0, 0.0,
                                 round((lat + north / 111_320.0) * 1e7), round(lon * 1e7), 10.0))
    assert fw.set_mission(0, items).ok
    assert fw.set_mode(Mode.AUTO).ok
    texts: list[tuple[int, str]] = []

    def said(start: str) -> list[tuple[int, str]]:
        return [t for t in texts if t[1].startswith(start)]

    assert sim.run_until(lambda s: bool(_texts(fw, texts) and said("Battery 1 is empty")), 120.0)
    assert sim.world.battery.state.remaining_fraction < 0.05  # the pack is about empty
    assert sim.run_until(lambda s: bool(_texts(fw, texts) and said("Failsafe: battery crit")),
                         60.0)
    assert len(said("Battery 1 is empty")) == 1 and said("Battery 1 is empty")[0][0] == 2
    assert said("Battery 1 is empty")[0][1].endswith("mAh used of 300 mAh")
    assert said("Failsafe: battery low")[0][1].endswith("no action")
    assert fw.modes.mode == Mode.AUTO


def _disarms_after_touchdown(sim: InProcessSim, keep_going) -> tuple[float, list]:
    """Run until landed, then until disarmed; (seconds from landing to the disarm, texts)."""
    fw = sim.firmware
    texts: list[tuple[int, str]] = []
    for _ in range(400):  # 40 s
        keep_going()
        sim.run_for(0.1)
        _texts(fw, texts)
        if fw.landed:
            break
    assert fw.landed and fw.arming.armed, texts
    landed_us = sim.t_us
    while fw.arming.armed and sim.t_us - landed_us < 15_000_000:
        keep_going()
        sim.run_for(0.1)
    return (sim.t_us - landed_us) / 1e6, _texts(fw, texts)


@pytest.mark.slow
def test_guided_target_below_the_ground_lands_and_disarms_after_disarm_delay() -> None:
    sim = airborne(altitude=4.0)
    fw = sim.firmware
    nav = fw.nav_state()
    assert fw.set_position_target_ned(nav.north + 3.0, nav.east, 3.0).ok  # 3 m below home
    seconds, texts = _disarms_after_touchdown(sim, lambda: None)
    assert not fw.arming.armed and 9.5 <= seconds <= 10.5
    assert (6, "Disarming: disarm delay") in texts and fw.modes.mode == Mode.GUIDED


@pytest.mark.slow
def test_loiter_with_the_throttle_down_lands_and_disarms_after_disarm_delay() -> None:
    sim = airborne(altitude=4.0)
    fw = sim.firmware
    assert fw.set_mode(Mode.LOITER).ok
    seconds, texts = _disarms_after_touchdown(
        sim, lambda: fw.manual_control(0.0, 0.0, 0.0, 0.0))  # throttle stick at the bottom
    assert not fw.arming.armed and 9.5 <= seconds <= 10.5
    assert (6, "Disarming: disarm delay") in texts and fw.modes.mode == Mode.LOITER
