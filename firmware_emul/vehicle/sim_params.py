"""ArduPilot's SITL parameters (SIM_*) on this vehicle, and MAV_CMD_INJECT_FAILURE mapped
onto them.

The SIM_* parameters live in the firmware's parameter table (a GCS lists and sets them like
any other), and they take effect at once:

- the physical ones (motors, wind, push, twist, battery) go to the physics as a SimSettings
  block with the next ACTUATORS answer (``sim_settings``; docs/link-protocol.md);
- the sensor ones make the board's chips fail (``sensor_faults``, ``hal.faults``);
- SIM_RC_FAIL = 1 drops the pilot's RC input (the firmware reads ``rc_failed``).

MAV_CMD_INJECT_FAILURE (what MAVSDK's failure plugin sends: param1 FAILURE_UNIT, param2
FAILURE_TYPE, param3 instance, 0 = all) sets the same parameters (``failure_params``), so an
injected failure shows in the parameter list and is cleared the same way. ArduPilot itself
answers that command UNSUPPORTED (it uses these parameters); PX4 runs it once SYS_FAILURE_EN
is set. Here it always runs: the vehicle is always a simulation.
"""

from __future__ import annotations

from collections.abc import Mapping

from firmware_emul.hal.faults import NO_FAULTS, SensorFaults
from firmware_emul.vehicle.params import ParamStore, ParamValue
from sitl.samples import (
    SIM_BATTERY,
    SIM_GROUPS,
    SIM_MOTORS,
    SIM_SHOVE,
    SIM_TWIST,
    SIM_WIND,
    SimSettings,
)

#: Which SimSettings group each physical SIM_* parameter belongs to.
PHYSICAL_PARAMS: dict[str, int] = {
    "SIM_ENGINE_FAIL": SIM_MOTORS, "SIM_ENGINE_MUL": SIM_MOTORS,
    "SIM_WIND_SPD": SIM_WIND, "SIM_WIND_DIR": SIM_WIND, "SIM_WIND_TURB": SIM_WIND,
    "SIM_SHOVE_X": SIM_SHOVE, "SIM_SHOVE_Y": SIM_SHOVE, "SIM_SHOVE_Z": SIM_SHOVE,
    "SIM_SHOVE_TIME": SIM_SHOVE,
    "SIM_TWIST_X": SIM_TWIST, "SIM_TWIST_Y": SIM_TWIST, "SIM_TWIST_Z": SIM_TWIST,
    "SIM_TWIST_TIME": SIM_TWIST,
    "SIM_BATT_VOLTAGE": SIM_BATTERY,
}

#: The parameters of the board's sensor failures (hal.faults).
SENSOR_PARAMS: tuple[str, ...] = (
    "SIM_GPS_DISABLE", "SIM_GPS_GLITCH_X", "SIM_GPS_GLITCH_Y", "SIM_GPS_GLITCH_Z",
    "SIM_GPS1_ENABLE", "SIM_GPS1_GLTCH_X", "SIM_GPS1_GLTCH_Y", "SIM_GPS1_GLTCH_Z",
    "SIM_GPS1_HZ", "SIM_GPS1_LAG_MS", "SIM_GPS1_BYTELOS", "SIM_GPS1_FREEZE",
    "SIM_BARO_DISABLE", "SIM_BARO_DRIFT", "SIM_BARO_GLITCH", "SIM_BARO_FREEZE", "SIM_BARO_RND",
    "SIM_MAG1_FAIL", "SIM_MAG1_OFS_X", "SIM_MAG1_OFS_Y", "SIM_MAG1_OFS_Z",
    "SIM_GYR_FAIL_MSK", "SIM_ACC_FAIL_MSK", "SIM_BATT_FAIL", "SIM_BATT_V_OFS",
)

#: The rate [Hz] at which the physics computes GPS fixes: SIM_GPS1_HZ at or above it thins
#: nothing.
GPS_RECEIVER_HZ = 5.0

#: The time parameters of a push and a twist: setting one above 0 starts it, and the
#: firmware sets it back to 0 when it is over (as ArduPilot does).
PULSE_TIME_PARAMS: dict[str, int] = {"SIM_SHOVE_TIME": SIM_SHOVE, "SIM_TWIST_TIME": SIM_TWIST}


def physical_group(name: str, value: ParamValue) -> int:
    """The SimSettings group a change of ``name`` to ``value`` sends (0: none). A push or
    twist is sent when its time is set above 0, not when a component or the end changes."""
    group = PHYSICAL_PARAMS.get(name, 0)
    if group in (SIM_SHOVE, SIM_TWIST) and not (name in PULSE_TIME_PARAMS and value > 0):
        return 0
    return group


def groups_set_at_boot(params: ParamStore) -> int:
    """The groups whose parameters differ from their defaults (a `.parm` file loaded before
    the firmware started): sent with the first answer."""
    groups = 0
    for name in PHYSICAL_PARAMS:
        if params.get(name) != params.definition(name).default:
            groups |= physical_group(name, params.get(name))
    return groups


def sim_settings(params: ParamStore, groups: int) -> SimSettings:
    """The SimSettings block of the ``groups`` that changed, from the parameters now."""
    f = params.as_float
    return SimSettings(
        groups & SIM_GROUPS, int(params.get("SIM_ENGINE_FAIL")), f("SIM_ENGINE_MUL"),
        f("SIM_WIND_SPD"), f("SIM_WIND_DIR"), f("SIM_WIND_TURB"),
        (f("SIM_SHOVE_X"), f("SIM_SHOVE_Y"), f("SIM_SHOVE_Z")), int(params.get("SIM_SHOVE_TIME")),
        (f("SIM_TWIST_X"), f("SIM_TWIST_Y"), f("SIM_TWIST_Z")), int(params.get("SIM_TWIST_TIME")),
        f("SIM_BATT_VOLTAGE"),
    )


def sensor_faults(params: ParamStore, baro_drift_start_us: int) -> SensorFaults:
    """The board's sensor failures the SIM_* parameters ask for (NO_FAULTS when none)."""
    f = params.as_float
    hz = f("SIM_GPS1_HZ")
    faults = SensorFaults(
        gps_disabled=bool(params.get("SIM_GPS_DISABLE")),
        gps_no_lock=not params.get("SIM_GPS1_ENABLE"),
        gps_glitch=(f("SIM_GPS_GLITCH_X") + f("SIM_GPS1_GLTCH_X"),
                    f("SIM_GPS_GLITCH_Y") + f("SIM_GPS1_GLTCH_Y"),
                    f("SIM_GPS_GLITCH_Z") + f("SIM_GPS1_GLTCH_Z")),
        gps_frozen=bool(params.get("SIM_GPS1_FREEZE")),
        gps_rate_hz=hz if hz < GPS_RECEIVER_HZ else 0.0,
        gps_lag_us=int(params.get("SIM_GPS1_LAG_MS")) * 1000,
        gps_byte_loss=f("SIM_GPS1_BYTELOS") / 100.0,
        baro_disabled=bool(params.get("SIM_BARO_DISABLE")),
        baro_frozen=bool(params.get("SIM_BARO_FREEZE")),
        baro_glitch_m=f("SIM_BARO_GLITCH"),
        baro_drift_mps=f("SIM_BARO_DRIFT"),
        baro_drift_start_us=baro_drift_start_us if f("SIM_BARO_DRIFT") else 0,
        baro_noise_m=f("SIM_BARO_RND"),
        mag_failed=bool(params.get("SIM_MAG1_FAIL")),
        mag_offset_gauss=(f("SIM_MAG1_OFS_X") * 1e-3, f("SIM_MAG1_OFS_Y") * 1e-3,
                          f("SIM_MAG1_OFS_Z") * 1e-3),
        imu_stopped=bool(int(params.get("SIM_GYR_FAIL_MSK")) & 1
                         or int(params.get("SIM_ACC_FAIL_MSK")) & 1),
        battery_disabled=bool(params.get("SIM_BATT_FAIL")),
        battery_voltage_offset_v=f("SIM_BATT_V_OFS"),
    )
    return NO_FAULTS if faults == NO_FAULTS else faults


# --- MAV_CMD_INJECT_FAILURE ---------------------------------------------------------------

# FAILURE_UNIT
FAILURE_UNIT_SENSOR_GYRO = 0
FAILURE_UNIT_SENSOR_ACCEL = 1
FAILURE_UNIT_SENSOR_MAG = 2
FAILURE_UNIT_SENSOR_BARO = 3
FAILURE_UNIT_SENSOR_GPS = 4
FAILURE_UNIT_SYSTEM_BATTERY = 100
FAILURE_UNIT_SYSTEM_MOTOR = 101
FAILURE_UNIT_SYSTEM_RC_SIGNAL = 104
# FAILURE_TYPE
FAILURE_TYPE_OK = 0
FAILURE_TYPE_OFF = 1
FAILURE_TYPE_STUCK = 2
FAILURE_TYPE_GARBAGE = 3
FAILURE_TYPE_WRONG = 4
FAILURE_TYPE_SLOW = 5
FAILURE_TYPE_DELAYED = 6
FAILURE_TYPE_INTERMITTENT = 7

UNIT_NAMES: dict[int, str] = {
    FAILURE_UNIT_SENSOR_GYRO: "GYRO", FAILURE_UNIT_SENSOR_ACCEL: "ACCEL",
    FAILURE_UNIT_SENSOR_MAG: "MAG", FAILURE_UNIT_SENSOR_BARO: "BARO",
    FAILURE_UNIT_SENSOR_GPS: "GPS", FAILURE_UNIT_SYSTEM_BATTERY: "BATTERY",
    FAILURE_UNIT_SYSTEM_MOTOR: "MOTOR", FAILURE_UNIT_SYSTEM_RC_SIGNAL: "RC_SIGNAL",
}
TYPE_NAMES: dict[int, str] = {
    FAILURE_TYPE_OK: "OK", FAILURE_TYPE_OFF: "OFF", FAILURE_TYPE_STUCK: "STUCK",
    FAILURE_TYPE_GARBAGE: "GARBAGE", FAILURE_TYPE_WRONG: "WRONG", FAILURE_TYPE_SLOW: "SLOW",
    FAILURE_TYPE_DELAYED: "DELAYED", FAILURE_TYPE_INTERMITTENT: "INTERMITTENT",
}

#: unit -> the SIM_* parameters of its failures and the values that clear them (OK). OK
#: sets the first ones listed (``ALWAYS_CLEARED``) always, so a GCS sees them as before the
#: SIM_GPS1_*, SIM_BATT_* and BARO/MAG WRONG entries existed, and each other one only when
#: it is not cleared already.
CLEAR_VALUES: dict[int, dict[str, ParamValue]] = {
    FAILURE_UNIT_SENSOR_GPS: {
        "SIM_GPS_DISABLE": 0, "SIM_GPS_GLITCH_X": 0.0, "SIM_GPS_GLITCH_Y": 0.0,
        "SIM_GPS_GLITCH_Z": 0.0, "SIM_GPS1_ENABLE": 1, "SIM_GPS1_GLTCH_X": 0.0,
        "SIM_GPS1_GLTCH_Y": 0.0, "SIM_GPS1_GLTCH_Z": 0.0, "SIM_GPS1_HZ": 5,
        "SIM_GPS1_LAG_MS": 0, "SIM_GPS1_BYTELOS": 0.0, "SIM_GPS1_FREEZE": 0},
    FAILURE_UNIT_SENSOR_BARO: {
        "SIM_BARO_DISABLE": 0, "SIM_BARO_FREEZE": 0, "SIM_BARO_GLITCH": 0.0,
        "SIM_BARO_DRIFT": 0.0, "SIM_BARO_RND": 0.0},
    FAILURE_UNIT_SENSOR_MAG: {
        "SIM_MAG1_FAIL": 0, "SIM_MAG1_OFS_X": 0.0, "SIM_MAG1_OFS_Y": 0.0, "SIM_MAG1_OFS_Z": 0.0},
    FAILURE_UNIT_SENSOR_GYRO: {"SIM_GYR_FAIL_MSK": 0},
    FAILURE_UNIT_SENSOR_ACCEL: {"SIM_ACC_FAIL_MSK": 0},
    FAILURE_UNIT_SYSTEM_RC_SIGNAL: {"SIM_RC_FAIL": 0},
    FAILURE_UNIT_SYSTEM_BATTERY: {"SIM_BATT_FAIL": 0, "SIM_BATT_V_OFS": 0.0},
}
ALWAYS_CLEARED = frozenset({
    "SIM_GPS_DISABLE", "SIM_GPS_GLITCH_X", "SIM_GPS_GLITCH_Y", "SIM_GPS_GLITCH_Z",
    "SIM_BARO_DISABLE", "SIM_BARO_FREEZE", "SIM_BARO_GLITCH", "SIM_BARO_DRIFT", "SIM_BARO_RND",
    "SIM_MAG1_FAIL", "SIM_MAG1_OFS_X", "SIM_MAG1_OFS_Y", "SIM_MAG1_OFS_Z",
    "SIM_GYR_FAIL_MSK", "SIM_ACC_FAIL_MSK", "SIM_RC_FAIL", "SIM_BATT_FAIL", "SIM_BATT_V_OFS",
})

#: What a WRONG reading is: the GPS 0.0003 deg (33 m) north, the barometer 5 m high, the
#: compass 200 mGauss off on body x (about 20 deg of heading here), the battery 2 V low.
GPS_WRONG_LAT_DEG = 0.0003
BARO_WRONG_M = 5.0
MAG_WRONG_MGAUSS = 200.0
BATT_WRONG_V = -2.0

#: (unit, type) -> the SIM_* parameter values that make that failure (OK: CLEAR_VALUES).
FAILURE_TABLE: dict[tuple[int, int], dict[str, ParamValue]] = {
    (FAILURE_UNIT_SENSOR_GPS, FAILURE_TYPE_OFF): {"SIM_GPS_DISABLE": 1},
    (FAILURE_UNIT_SENSOR_GPS, FAILURE_TYPE_STUCK): {"SIM_GPS1_FREEZE": 1},
    (FAILURE_UNIT_SENSOR_GPS, FAILURE_TYPE_WRONG): {"SIM_GPS1_GLTCH_X": GPS_WRONG_LAT_DEG},
    (FAILURE_UNIT_SENSOR_GPS, FAILURE_TYPE_SLOW): {"SIM_GPS1_HZ": 1},
    (FAILURE_UNIT_SENSOR_GPS, FAILURE_TYPE_DELAYED): {"SIM_GPS1_LAG_MS": 500},
    (FAILURE_UNIT_SENSOR_GPS, FAILURE_TYPE_INTERMITTENT): {"SIM_GPS1_BYTELOS": 1.0},
    (FAILURE_UNIT_SENSOR_BARO, FAILURE_TYPE_OFF): {"SIM_BARO_DISABLE": 1},
    (FAILURE_UNIT_SENSOR_BARO, FAILURE_TYPE_STUCK): {"SIM_BARO_FREEZE": 1},
    (FAILURE_UNIT_SENSOR_BARO, FAILURE_TYPE_WRONG): {"SIM_BARO_GLITCH": BARO_WRONG_M},
    (FAILURE_UNIT_SENSOR_BARO, FAILURE_TYPE_GARBAGE): {"SIM_BARO_RND": 20.0},
    (FAILURE_UNIT_SENSOR_MAG, FAILURE_TYPE_OFF): {"SIM_MAG1_FAIL": 1},
    (FAILURE_UNIT_SENSOR_MAG, FAILURE_TYPE_WRONG): {"SIM_MAG1_OFS_X": MAG_WRONG_MGAUSS},
    (FAILURE_UNIT_SENSOR_GYRO, FAILURE_TYPE_OFF): {"SIM_GYR_FAIL_MSK": 1},
    (FAILURE_UNIT_SENSOR_ACCEL, FAILURE_TYPE_OFF): {"SIM_ACC_FAIL_MSK": 1},
    (FAILURE_UNIT_SYSTEM_RC_SIGNAL, FAILURE_TYPE_OFF): {"SIM_RC_FAIL": 1},
    (FAILURE_UNIT_SYSTEM_BATTERY, FAILURE_TYPE_OFF): {"SIM_BATT_FAIL": 1},
    (FAILURE_UNIT_SYSTEM_BATTERY, FAILURE_TYPE_WRONG): {"SIM_BATT_V_OFS": BATT_WRONG_V},
}

MOTOR_COUNT = 4


def failure_params(unit: int, failure_type: int, instance: int,
                   current: Mapping[str, ParamValue]) -> dict[str, ParamValue] | None:
    """The SIM_* values MAV_CMD_INJECT_FAILURE(unit, failure_type, instance) sets, or None
    when this vehicle cannot make that failure (the command is then UNSUPPORTED).

    Sensors have one instance (0 = all, 1 = the only one). A motor failure (OFF) adds the
    motor (instance 1..4, 0 = all) to SIM_ENGINE_FAIL with SIM_ENGINE_MUL 0; OK takes it out
    again. ``current`` holds the parameter values now (for the motor mask)."""
    if unit == FAILURE_UNIT_SYSTEM_MOTOR:
        if failure_type not in (FAILURE_TYPE_OK, FAILURE_TYPE_OFF) or not (
                0 <= instance <= MOTOR_COUNT):
            return None
        bits = (1 << MOTOR_COUNT) - 1 if instance == 0 else 1 << (instance - 1)
        mask = int(current["SIM_ENGINE_FAIL"])
        if failure_type == FAILURE_TYPE_OFF:
            return {"SIM_ENGINE_FAIL": mask | bits, "SIM_ENGINE_MUL": 0.0}
        return {"SIM_ENGINE_FAIL": mask & ~bits}
    if instance not in (0, 1):
        return None
    if failure_type == FAILURE_TYPE_OK:
        cleared = CLEAR_VALUES.get(unit)
        if cleared is None:
            return None
        return {name: value for name, value in cleared.items()
                if name in ALWAYS_CLEARED or current[name] != value}
    values = FAILURE_TABLE.get((unit, failure_type))
    return dict(values) if values is not None else None
