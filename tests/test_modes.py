"""Flight modes (numbers, base_mode bits, system_status, ModeManager refusals, the mode
classes' rules) and the failsafe monitors (GCS heartbeat loss, battery, sensor link) at exact
simulated times."""

from __future__ import annotations

import math

import pytest

from firmware_emul.control.position import PositionController
from firmware_emul.flight import Navigator, NavLimits, NavState
from firmware_emul.mission import MissionExecutor
from firmware_emul.modes.registry import flight_modes
from firmware_emul.nav_frame import NavFrame
from firmware_emul.vehicle.failsafe import (
    BATTERY_CRITICAL,
    BATTERY_LOW,
    BatteryFailsafe,
    BatteryFailsafeConfig,
    FailsafeAction,
    GcsFailsafe,
    GcsFailsafeConfig,
    SensorFailsafeConfig,
    SensorLinkFailsafe,
    resolve_action,
)
from firmware_emul.vehicle.modes import (
    IMPLEMENTED_MODES,
    MODES,
    Mode,
    ModeManager,
    base_mode,
    mode_from_name,
    mode_info,
    system_status,
)
from firmware_emul.vehicle.param_defs import default_store

S = 1_000_000  # us per s

# --- modes -----------------------------------------------------------------------------------


def test_ardupilot_mode_numbers() -> None:
    expected = {
        "STABILIZE": 0, "ACRO": 1, "ALT_HOLD": 2, "AUTO": 3, "GUIDED": 4, "LOITER": 5,
        "RTL": 6, "CIRCLE": 7, "LAND": 9, "DRIFT": 11, "SPORT": 13, "FLIP": 14,
        "AUTOTUNE": 15, "POSHOLD": 16, "BRAKE": 17, "THROW": 18, "GUIDED_NOGPS": 20,
        "SMART_RTL": 21,
    }
    assert {m.name: m.value for m in Mode} == expected
    assert {number: info.name for number, info in MODES.items()} == {
        v: k for k, v in expected.items()
    }


def test_mode_properties() -> None:
    for m in (Mode.STABILIZE, Mode.ALT_HOLD, Mode.GUIDED, Mode.GUIDED_NOGPS, Mode.LOITER,
              Mode.LAND, Mode.RTL, Mode.AUTO, Mode.BRAKE):
        assert m in IMPLEMENTED_MODES
    assert Mode.ACRO not in IMPLEMENTED_MODES
    assert {m for m in IMPLEMENTED_MODES if MODES[m].requires_position} == {
        Mode.GUIDED, Mode.LOITER, Mode.RTL, Mode.AUTO, Mode.BRAKE
    }
    not_armable = {m for m in Mode if not MODES[m].allows_arming}
    assert not_armable == {Mode.AUTO, Mode.RTL, Mode.CIRCLE, Mode.LAND, Mode.FLIP,
                           Mode.AUTOTUNE, Mode.BRAKE, Mode.SMART_RTL}
    assert mode_from_name(" guided ") == Mode.GUIDED
    with pytest.raises(ValueError, match="unknown mode name 'HOVER'"):
        mode_from_name("HOVER")
    with pytest.raises(ValueError, match="No such mode 8"):
        mode_info(8)


@pytest.mark.parametrize(
    ("mode", "armed", "bits"),
    [
        (Mode.STABILIZE, False, 1 | 16 | 64),
        (Mode.STABILIZE, True, 1 | 16 | 64 | 128),
        (Mode.ALT_HOLD, True, 81 + 128),
        (Mode.GUIDED, False, 1 | 8 | 16 | 64),
        (Mode.GUIDED, True, 217),
        (Mode.GUIDED_NOGPS, True, 209),
        (Mode.LOITER, False, 89),
        (Mode.RTL, True, 217),
        (Mode.AUTO, True, 217),
        (Mode.LAND, True, 209),
        (Mode.LAND, False, 81),
    ],
)
def test_base_mode_bits_as_arducopter(mode: Mode, armed: bool, bits: int) -> None:
    assert base_mode(mode, armed) == bits


def test_system_status() -> None:
    assert system_status(initialised=True, landed=True, failsafe=False) == 3
    assert system_status(initialised=True, landed=False, failsafe=False) == 4
    assert system_status(initialised=True, landed=False, failsafe=True) == 5
    assert system_status(initialised=True, landed=True, failsafe=True) == 5
    assert system_status(initialised=False, landed=False, failsafe=False) == 1


def test_mode_manager_changes_and_refusals() -> None:
    mm = ModeManager()
    assert mm.mode == Mode.STABILIZE and mm.last_change is None
    assert mm.request(Mode.ALT_HOLD, "GCS_COMMAND", position_ok=False, now_us=5) == (True, "")
    assert mm.last_change is not None
    assert (mm.last_change.previous, mm.last_change.mode, mm.last_change.time_us) == (
        Mode.STABILIZE, Mode.ALT_HOLD, 5
    )
    assert mm.request(Mode.LOITER, "GCS_COMMAND", position_ok=False) == (
        False, "Mode change to LOITER failed: requires position"
    )
    assert mm.mode == Mode.ALT_HOLD
    assert mm.request(Mode.ACRO, "GCS_COMMAND", position_ok=True) == (
        False, "Mode change to ACRO failed: not implemented"
    )
    assert mm.request(12, "GCS_COMMAND", position_ok=True) == (False, "No such mode 12")
    assert mm.request(Mode.GUIDED, "GCS_COMMAND", position_ok=True) == (True, "")
    assert mm.mode == Mode.GUIDED and mm.reason == "GCS_COMMAND"
    # a failsafe may enter a position mode without the check (it falls back itself)
    assert mm.request(Mode.RTL, "GCS_FAILSAFE", position_ok=False, ignore_checks=True)[0]
    assert mm.mode == Mode.RTL and mm.reason == "GCS_FAILSAFE"
    before = mm.last_change
    assert mm.request(Mode.RTL, "AGAIN", position_ok=True) == (True, "")
    assert mm.last_change is before and mm.reason == "GCS_FAILSAFE"


def test_mode_manager_initial_must_be_implemented() -> None:
    with pytest.raises(ValueError, match="initial mode FLIP is not implemented"):
        ModeManager(Mode.FLIP)


def navigator() -> Navigator:
    limits = NavLimits(angle_max=0.5, wpnav_speed=5.0, speed_up=2.5, speed_down=1.5,
                       wp_radius=2.0, rtl_alt=15.0, land_speed=0.5, land_speed_high=1.5,
                       land_alt_low=10.0, pilot_yaw_rate=1.5, alt_leash_up=2.5,
                       alt_leash_down=1.5, hover_thrust=22.6, max_thrust=56.3, rtl_speed=5.0,
                       rtl_alt_final=0.0, rtl_loiter_s=5.0)
    return Navigator(PositionController(), limits, NavFrame())


def test_every_implemented_mode_has_its_flight_mode_class() -> None:
    modes = flight_modes(MissionExecutor(navigator(), NavFrame()))
    assert set(modes) == set(IMPLEMENTED_MODES)
    for number, mode in modes.items():
        assert mode.number == number and mode.info is MODES[number]
    # the rules the firmware and the commands read, as ArduCopter's modes have them
    assert {m for m, mode in modes.items() if mode.manual_throttle} == {Mode.STABILIZE}
    assert {m for m, mode in modes.items() if mode.in_guided_mode} == {
        Mode.GUIDED, Mode.GUIDED_NOGPS}
    assert {m for m, mode in modes.items() if mode.flies_position_targets} == {Mode.GUIDED}
    assert {m for m, mode in modes.items() if mode.accepts_heading_commands} == {
        Mode.GUIDED, Mode.AUTO}
    assert {m for m, mode in modes.items() if mode.auto_heading} == {
        Mode.GUIDED, Mode.AUTO, Mode.RTL}
    assert {m for m, mode in modes.items() if mode.climb_rate_demand} == {
        Mode.STABILIZE, Mode.ALT_HOLD, Mode.LOITER, Mode.GUIDED_NOGPS}


def test_entering_a_mode_sets_its_own_targets() -> None:
    nav = navigator()
    modes = flight_modes(MissionExecutor(nav, NavFrame()))
    here = NavState(0, 0.0, 0.0, 0.3, 1.0, 2.0, 0.0, 0.0, 5.0, 0.0, True, False)
    nav.enter(modes[Mode.RTL], here)
    assert nav.rtl_stage == "climb" and not nav.landing
    nav.enter(modes[Mode.LAND], here)
    assert nav.landing and nav.rtl_stage == ""
    nav.enter(modes[Mode.LOITER], here)
    assert not nav.landing and nav.target_ne == (1.0, 2.0) and nav.target_alt == 5.0


# --- GCS failsafe ----------------------------------------------------------------------------


def gcs_monitor(enable: int = 1, timeout_s: float = 5.0) -> GcsFailsafe:
    store = default_store()
    store.set("FS_GCS_ENABLE", enable)
    store.set("FS_GCS_TIMEOUT", timeout_s)
    return GcsFailsafe(GcsFailsafeConfig.from_params(store))


def flying_check(fs: GcsFailsafe, t: int, mode: Mode = Mode.GUIDED, position_ok: bool = True):
    return fs.check(t, mode, armed=True, landed=False, position_ok=position_ok)


def test_gcs_failsafe_triggers_after_timeout_and_clears() -> None:
    fs = gcs_monitor()
    assert flying_check(fs, 100 * S) is None  # never seen a GCS: no failsafe
    fs.heartbeat(255, 10 * S)
    fs.heartbeat(1, 12 * S)  # another system: ignored
    assert flying_check(fs, 15 * S) is None  # exactly the timeout: not yet
    event = flying_check(fs, 15 * S + 1)
    assert event is not None and event.triggered and event.source == "GCS"
    assert event.action == FailsafeAction.RTL and event.mode == Mode.RTL
    assert event.message == "Failsafe: GCS lost; RTL" and event.severity == 2
    assert fs.active
    assert flying_check(fs, 16 * S) is None  # reported once
    fs.heartbeat(255, 20 * S)
    cleared = flying_check(fs, 20 * S)
    assert cleared is not None and not cleared.triggered
    assert cleared.message == "Failsafe: GCS back; cleared" and not fs.active


@pytest.mark.parametrize(
    ("enable", "mode", "position_ok", "action"),
    [
        (1, Mode.GUIDED, True, FailsafeAction.RTL),
        (1, Mode.GUIDED, False, FailsafeAction.LAND),  # RTL needs position
        (1, Mode.LAND, True, FailsafeAction.LAND),  # a landing continues
        (2, Mode.AUTO, True, FailsafeAction.NONE),  # continue the mission
        (2, Mode.LOITER, True, FailsafeAction.RTL),
        (3, Mode.ALT_HOLD, True, FailsafeAction.RTL),
        (4, Mode.ALT_HOLD, True, FailsafeAction.LAND),
        (5, Mode.GUIDED, True, FailsafeAction.LAND),
    ],
)
def test_gcs_failsafe_actions(enable: int, mode: Mode, position_ok: bool,
                              action: FailsafeAction) -> None:
    fs = gcs_monitor(enable)
    fs.heartbeat(255, 0)
    event = flying_check(fs, 6 * S, mode, position_ok)
    assert event is not None and event.action == action


def test_gcs_failsafe_disabled_landed_disarmed() -> None:
    fs = gcs_monitor(enable=0)
    fs.heartbeat(255, 0)
    assert flying_check(fs, 60 * S) is None and not fs.active
    fs = gcs_monitor()
    fs.heartbeat(255, 0)
    event = fs.check(6 * S, Mode.GUIDED, armed=True, landed=True, position_ok=True)
    assert event is not None and event.action == FailsafeAction.DISARM
    fs = gcs_monitor()
    fs.heartbeat(255, 0)
    event = fs.check(6 * S, Mode.GUIDED, armed=False, landed=True, position_ok=True)
    assert event is not None and event.action == FailsafeAction.NONE
    assert event.message == "Failsafe: GCS lost; no action" and fs.active


def test_gcs_config_rejects_bad_values() -> None:
    with pytest.raises(ValueError, match=r"FS_GCS_ENABLE must be an int in \[0, 5\], got 6"):
        GcsFailsafeConfig(enable=6)


def test_resolve_action() -> None:
    assert resolve_action(FailsafeAction.RTL, True, False, False) == FailsafeAction.LAND
    assert resolve_action(FailsafeAction.NONE, True, True, True) == FailsafeAction.NONE


# --- battery failsafe ------------------------------------------------------------------------


def battery_monitor(**changes: float) -> BatteryFailsafe:
    store = default_store()
    store.set("BATT_FS_LOW_ACT", 2)
    store.set("BATT_FS_CRT_ACT", 1)
    for name, value in changes.items():
        store.set(name, value)
    return BatteryFailsafe(BatteryFailsafeConfig.from_params(store))


def batt(fs: BatteryFailsafe, t: int, volts: float, mah: float = 1000.0):
    return fs.check(t, volts, mah, armed=True, landed=False, position_ok=True)


def test_battery_low_needs_ten_seconds_below() -> None:
    fs = battery_monitor()
    assert batt(fs, 0, 13.9) is None
    assert batt(fs, 5 * S, 14.1) is None  # recovered: timer restarts
    assert batt(fs, 6 * S, 13.9) is None
    assert batt(fs, 16 * S - 1, 13.9) is None
    event = batt(fs, 16 * S, 13.9)
    assert event is not None and event.action == FailsafeAction.RTL
    assert event.message == "Failsafe: battery low (13.90 V, 1000 mAh used); RTL"
    assert fs.level == BATTERY_LOW and fs.active
    assert batt(fs, 17 * S, 15.0) is None and fs.active  # latched
    assert batt(fs, 20 * S, 13.1) is None
    event = batt(fs, 30 * S, 13.1)
    assert event is not None and event.action == FailsafeAction.LAND
    assert event.message.startswith("Failsafe: battery critical (13.10 V")
    assert fs.level == BATTERY_CRITICAL
    assert batt(fs, 60 * S, 12.0) is None


def test_battery_capacity_thresholds_act_at_once() -> None:
    fs = battery_monitor(BATT_LOW_MAH=1000, BATT_CRT_MAH=500)
    assert batt(fs, 0, 16.0, mah=3999) is None
    event = batt(fs, 1, 16.0, mah=4001)
    assert event is not None and fs.level == BATTERY_LOW
    event = batt(fs, 2, 16.0, mah=4600)
    assert event is not None and fs.level == BATTERY_CRITICAL
    assert event.action == FailsafeAction.LAND


def test_battery_thresholds_zero_disable_and_bad_input() -> None:
    fs = battery_monitor(BATT_LOW_VOLT=0, BATT_CRT_VOLT=0)
    assert batt(fs, 0, 1.0) is None and batt(fs, 100 * S, 1.0) is None
    with pytest.raises(ValueError, match="voltage=nan"):
        batt(fs, 0, math.nan)


# --- sensor-link failsafe --------------------------------------------------------------------


def test_sensor_link_lost_land_then_disarm_then_clear() -> None:
    fs = SensorLinkFailsafe(SensorFailsafeConfig.from_params(default_store()))
    assert fs.check(10 * S, None, armed=True, landed=False) is None  # no frame yet
    last = 1 * S
    assert fs.check(last + 500_000, last, armed=True, landed=False) is None
    event = fs.check(last + 500_001, last, armed=True, landed=False)
    assert event is not None and event.action == FailsafeAction.LAND
    assert event.message == "Failsafe: sensor link lost; LAND"
    assert fs.check(last + 3_500_000, last, armed=True, landed=False) is None
    event = fs.check(last + 3_500_001, last, armed=True, landed=False)
    assert event is not None and event.action == FailsafeAction.DISARM
    assert event.message == "Failsafe: sensor link lost; disarming"
    assert fs.check(last + 9 * S, last, armed=False, landed=True) is None
    back = fs.check(last + 9 * S, last + 9 * S, armed=False, landed=True)
    assert back is not None and not back.triggered and not fs.active


def test_sensor_link_disabled() -> None:
    fs = SensorLinkFailsafe(SensorFailsafeConfig(enable=0))
    assert fs.check(100 * S, 0, armed=True, landed=False) is None
