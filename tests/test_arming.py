"""Arming: pre-arm refusals with ArduPilot's exact texts, ARMING_CHECK bits, force paths,
disarm rules; land detector timing, auto-disarm and landed_state."""

from __future__ import annotations

import math
from dataclasses import replace

import pytest

from firmware_emul.vehicle.arming import (
    Arming,
    ArmingConfig,
    PrearmInputs,
    prearm_checks,
)
from firmware_emul.vehicle.land_detector import (
    MAV_LANDED_STATE_IN_AIR,
    MAV_LANDED_STATE_LANDING,
    MAV_LANDED_STATE_ON_GROUND,
    MAV_LANDED_STATE_TAKEOFF,
    LandDetector,
    LandDetectorConfig,
    landed_state,
)
from firmware_emul.vehicle.modes import Mode
from firmware_emul.vehicle.param_defs import default_store

S = 1_000_000

READY = PrearmInputs(
    gyro_healthy=True, accel_healthy=True, baro_healthy=True, compass_healthy=True,
    gps_healthy=True, gps_fix_type=3, ahrs_converged=True, position_valid=True,
    roll=0.01, pitch=-0.02, gyro_p=0.001, gyro_q=-0.002, gyro_r=0.0,
    accel_magnitude=9.79, battery_voltage=16.4,
)


def config(**changes: float) -> ArmingConfig:
    store = default_store()
    for name, value in changes.items():
        store.set(name, value)
    return ArmingConfig.from_params(store)


def test_ready_vehicle_arms_and_records_time() -> None:
    arming = Arming(config())
    assert arming.arm(READY, Mode.GUIDED, now_us=7 * S) == (True, [])
    assert arming.armed and arming.arm_time_us == 7 * S
    assert arming.armed_time_us(9 * S) == 2 * S
    assert arming.arm(READY, Mode.GUIDED, now_us=8 * S) == (True, [])  # already armed
    assert arming.arm_time_us == 7 * S


@pytest.mark.parametrize(
    ("changes", "mode", "text"),
    [
        ({"gyro_healthy": False}, Mode.STABILIZE, "PreArm: Gyros not healthy"),
        ({"accel_healthy": False}, Mode.STABILIZE, "PreArm: Accels not healthy"),
        ({"baro_healthy": False}, Mode.STABILIZE, "PreArm: Barometer not healthy"),
        ({"compass_healthy": False}, Mode.STABILIZE, "PreArm: Compass not healthy"),
        ({"gps_healthy": False}, Mode.STABILIZE, "PreArm: GPS not healthy"),
        ({"gps_fix_type": 2}, Mode.LOITER, "PreArm: Need 3D Fix"),
        ({"ahrs_converged": False}, Mode.STABILIZE, "PreArm: AHRS not converged"),
        ({"roll": math.radians(31.0)}, Mode.STABILIZE, "Arm: Leaning"),
        ({"gyro_q": math.radians(6.0)}, Mode.STABILIZE, "PreArm: Vehicle moving"),
        ({"accel_magnitude": 10.8}, Mode.STABILIZE, "PreArm: Vehicle moving"),
        ({"position_valid": False}, Mode.GUIDED, "PreArm: Need Position Estimate"),
        ({}, Mode.LAND, "Arm: Mode not armable"),
        ({}, Mode.RTL, "Arm: Mode not armable"),
        ({}, Mode.AUTO, "Arm: Mode not armable"),
    ],
)
def test_each_refusal_has_arducopters_text(changes: dict, mode: Mode, text: str) -> None:
    arming = Arming(config())
    ok, reasons = arming.arm(replace(READY, **changes), mode, now_us=0)
    assert not ok and reasons == [text]
    assert not arming.armed and arming.arm_time_us is None


def test_limits_are_exclusive_of_the_threshold() -> None:
    # 2D fix is fine for a mode that needs no position; tilt just under ANGLE_MAX is fine
    inputs = replace(READY, gps_fix_type=2, roll=math.radians(29.9), pitch=0.0,
                     gyro_p=math.radians(4.9), accel_magnitude=9.80665 + 0.74)
    assert prearm_checks(inputs, Mode.STABILIZE, config()) == []
    # combined roll and pitch: tilt acos(cos r cos p) = 31.6 deg > 30 deg
    tilted = replace(READY, roll=math.radians(22.0), pitch=math.radians(22.0))
    assert prearm_checks(tilted, Mode.STABILIZE, config()) == ["Arm: Leaning"]
    assert prearm_checks(tilted, Mode.STABILIZE, config(ANGLE_MAX=4500)) == []


def test_battery_arming_voltage() -> None:
    low = replace(READY, battery_voltage=14.5)
    assert prearm_checks(low, Mode.STABILIZE, config()) == []  # BATT_ARM_VOLT 0: off
    assert prearm_checks(low, Mode.STABILIZE, config(BATT_ARM_VOLT=14.8)) == [
        "PreArm: Battery 1 below minimum arming voltage"
    ]


def test_all_failures_listed_in_order() -> None:
    broken = replace(READY, gyro_healthy=False, baro_healthy=False, gps_healthy=False)
    ok, reasons = Arming(config()).arm(broken, Mode.ALT_HOLD, 0)
    assert not ok
    assert reasons == ["PreArm: Gyros not healthy", "PreArm: Barometer not healthy",
                       "PreArm: GPS not healthy"]


def test_arming_check_bits() -> None:
    broken = replace(READY, gyro_healthy=False, baro_healthy=False, compass_healthy=False)
    assert prearm_checks(broken, Mode.ALT_HOLD, config(ARMING_CHECK=0)) == []
    assert prearm_checks(broken, Mode.ALT_HOLD, config(ARMING_CHECK=2)) == [
        "PreArm: Barometer not healthy"
    ]
    assert prearm_checks(broken, Mode.ALT_HOLD, config(ARMING_CHECK=4 | 16)) == [
        "PreArm: Gyros not healthy", "PreArm: Compass not healthy"
    ]
    assert len(prearm_checks(broken, Mode.ALT_HOLD, config(ARMING_CHECK=1))) == 3


def test_checks_disabled_still_run_mandatory_ones() -> None:
    broken = replace(READY, gyro_healthy=False, position_valid=False)
    arming = Arming(config(ARMING_CHECK=0))
    assert arming.arm(broken, Mode.LAND, 0) == (False, ["Arm: Mode not armable"])
    assert arming.arm(broken, Mode.LOITER, 0) == (False, ["PreArm: Need Position Estimate"])
    assert arming.arm(broken, Mode.STABILIZE, 0) == (True, [])


def test_forced_arming_skips_prearm_but_not_mandatory() -> None:
    broken = replace(READY, gyro_healthy=False, ahrs_converged=False, roll=1.0)
    arming = Arming(config())
    assert arming.arm(broken, Mode.RTL, 0, force=True) == (False, ["Arm: Mode not armable"])
    assert arming.arm(broken, Mode.ALT_HOLD, 3, force=True) == (True, [])
    assert arming.arm_time_us == 3


def test_disarm_rules() -> None:
    arming = Arming(config())
    assert arming.disarm(in_flight=False) == (True, "")  # already disarmed
    arming.arm(READY, Mode.GUIDED, 0)
    ok, reason = arming.disarm(in_flight=True)
    assert not ok and reason == "Disarm: vehicle is flying (force with 21196)"
    assert arming.armed
    assert arming.disarm(in_flight=True, force=True) == (True, "")
    assert not arming.armed and arming.armed_time_us(5 * S) == 0
    arming.arm(READY, Mode.GUIDED, 0)
    assert arming.disarm(in_flight=False) == (True, "") and not arming.armed


def test_bad_inputs_are_named(refused) -> None:
    with pytest.raises(ValueError, match="PrearmInputs.battery_voltage must be a finite"):
        replace(READY, battery_voltage=math.nan)
    with refused("PrearmInputs.gyro_healthy must be a bool"):
        replace(READY, gyro_healthy=1)
    with refused("PrearmInputs.gps_fix_type must be an int"):
        replace(READY, gps_fix_type=3.0)
    with refused("time must be an int"):
        Arming().arm(READY, Mode.GUIDED, now_us=1.5)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="No such mode 8"):
        Arming().arm(READY, 8, 0)


# --- land detector ---------------------------------------------------------------------------

STEP = 2_500  # 400 Hz


def run(det: LandDetector, start: int, end: int, **inputs):
    """Update every STEP from start to end inclusive; return the (time, status) list."""
    base = dict(armed=True, thrust_fraction=1.0, motors_at_lower_limit=False,
                climb_rate=0.0, rotation_rate=0.0, landing_mode=False, throttle_zero=False)
    base.update(inputs)
    return [(t, det.update(t, **base)) for t in range(start, end + 1, STEP)]


def first_time(history, attribute: str) -> int | None:
    return next((t for t, s in history if getattr(s, attribute)), None)


def airborne_detector(config: LandDetectorConfig | None = None) -> LandDetector:
    det = LandDetector(config)
    run(det, 0, 0)  # landed on arming
    run(det, STEP, STEP, thrust_fraction=0.9)  # throttle above half hover: took off
    assert not det.landed
    return det


def test_landed_while_disarmed_and_takeoff_at_half_hover() -> None:
    det = LandDetector()
    assert run(det, 0, 0, armed=False)[0][1].landed
    assert run(det, STEP, STEP, thrust_fraction=0.5)[0][1].landed  # not above half
    assert not run(det, 2 * STEP, 2 * STEP, thrust_fraction=0.51)[0][1].landed


def test_land_detection_timing() -> None:
    det = airborne_detector()
    t0 = 10 * S
    history = run(det, t0, t0 + 2 * S, thrust_fraction=0.1, climb_rate=-0.3,
                  rotation_rate=0.05)
    assert first_time(history, "maybe_landed") == t0 + 200_000
    assert first_time(history, "landed") == t0 + 1_000_000


@pytest.mark.parametrize(
    "spoiler",
    [
        {"thrust_fraction": 0.3},  # throttle not low
        {"climb_rate": -1.2},  # still descending fast
        {"rotation_rate": 0.5},  # tumbling
    ],
)
def test_any_failed_condition_prevents_landing(spoiler: dict) -> None:
    det = airborne_detector()
    inputs = dict(thrust_fraction=0.1, climb_rate=0.0, rotation_rate=0.0)
    inputs.update(spoiler)
    history = run(det, S, 4 * S, **inputs)
    assert first_time(history, "maybe_landed") is None


def test_motor_lower_limit_counts_as_low_throttle() -> None:
    det = airborne_detector()
    history = run(det, S, 3 * S, thrust_fraction=0.3, motors_at_lower_limit=True)
    assert first_time(history, "landed") == 2 * S


def test_interruption_restarts_the_timer() -> None:
    det = airborne_detector()
    low = dict(thrust_fraction=0.1)
    run(det, S, S + 900_000, **low)
    run(det, S + 902_500, S + 902_500, climb_rate=2.0, **low)  # a bounce
    history = run(det, S + 905_000, 3 * S, **low)
    assert first_time(history, "landed") == S + 905_000 + 1_000_000


def test_auto_disarm_after_disarm_delay_with_throttle_zero() -> None:
    cfg = LandDetectorConfig.from_params(default_store())  # DISARM_DELAY 10 s
    det = airborne_detector(cfg)
    history = run(det, S, 15 * S, thrust_fraction=0.05, throttle_zero=True)
    landed_at = first_time(history, "landed")
    assert landed_at == 2 * S
    disarm_at = first_time(history, "disarm")
    assert disarm_at == landed_at + 10 * S
    assert dict(history)[disarm_at].disarm_reason == "disarm delay"


def test_no_auto_disarm_without_throttle_zero_or_with_delay_zero() -> None:
    det = airborne_detector()
    history = run(det, S, 15 * S, thrust_fraction=0.05)
    assert first_time(history, "landed") == 2 * S and first_time(history, "disarm") is None
    det = airborne_detector(LandDetectorConfig(disarm_delay_us=0))
    history = run(det, S, 15 * S, thrust_fraction=0.05, throttle_zero=True)
    assert first_time(history, "disarm") is None


def test_landing_mode_disarms_on_touchdown() -> None:
    det = airborne_detector(LandDetectorConfig(disarm_delay_us=0))
    history = run(det, S, 3 * S, thrust_fraction=0.05, landing_mode=True)
    disarm_at = first_time(history, "disarm")
    assert disarm_at == first_time(history, "landed") == 2 * S
    assert dict(history)[disarm_at].disarm_reason == "landed"
    det = airborne_detector(LandDetectorConfig(landing_disarm_delay_us=500_000))
    history = run(det, S, 3 * S, thrust_fraction=0.05, landing_mode=True)
    assert first_time(history, "disarm") == 2 * S + 500_000


def test_land_detector_rejects_bad_input() -> None:
    det = LandDetector()
    run(det, S, S)
    with pytest.raises(ValueError, match="time went backwards"):
        run(det, 0, 0)
    with pytest.raises(ValueError, match="climb_rate=nan"):
        run(det, 2 * S, 2 * S, climb_rate=math.nan)
    with pytest.raises(ValueError, match="maybe_time_us"):
        LandDetectorConfig(maybe_time_us=2 * S)


def test_landed_state() -> None:
    assert landed_state(landed=True, landing=True, taking_off=False) == MAV_LANDED_STATE_ON_GROUND
    assert landed_state(False, True, False) == MAV_LANDED_STATE_LANDING
    assert landed_state(False, False, True) == MAV_LANDED_STATE_TAKEOFF
    assert landed_state(False, False, False) == MAV_LANDED_STATE_IN_AIR
