"""The vehicle's parameter table: ArduPilot Copter names where ArduPilot has one, ours (marked
"ours" in the description) where it has none.

Defaults are chosen for the paper's vehicle (Gardecki et al. section 7: m = 2.3 kg,
Ix = 0.025 kg m^2, motors linear in speed up to 35 rad/s, hover 22.157 rad/s, first-order motor
lag 0.04 s) and may be retuned. Units are ArduPilot's (cm, cm/s, cdeg, deg/s, mAh, V, ms) except
the attitude rate and angle PIDs, whose units follow this firmware's controllers (rate PIDs map
a rate error in rad/s to an angular acceleration in rad/s^2; ArduPilot's map it to a normalised
motor output, so its numbers do not carry over).
"""

from __future__ import annotations

from firmware_emul.vehicle.params import ParamDef, ParamStore

STREAM_GROUPS: tuple[str, ...] = (
    "RAW_SENS", "EXT_STAT", "RC_CHAN", "RAW_CTRL", "POSITION",
    "EXTRA1", "EXTRA2", "EXTRA3", "PARAMS", "ADSB",
)
"""ArduPilot's telemetry stream groups (SRn_<group>, message rate in Hz)."""

STREAM_LINKS = 3
"""SR0_* .. SR2_*: one set of stream rates per link."""


def _f(name: str, default: float, lo: float, hi: float, units: str, text: str) -> ParamDef:
    return ParamDef(name, float(default), float(lo), float(hi), "float", units, text)


def _i(name: str, default: int, lo: int, hi: int, units: str, text: str) -> ParamDef:
    return ParamDef(name, default, lo, hi, "int", units, text)


def _rate_pid(axis: str, label: str, p: float, i: float, d: float, imax: float,
              fltd: float) -> tuple[ParamDef, ...]:
    prefix = f"ATC_RAT_{axis}_"
    return (
        _f(prefix + "P", p, 0, 500, "1/s", f"{label} rate PID P gain"),
        _f(prefix + "I", i, 0, 500, "1/s^2", f"{label} rate PID I gain"),
        _f(prefix + "D", d, 0, 50, "", f"{label} rate PID D gain"),
        _f(prefix + "IMAX", imax, 0, 1000, "rad/s^2", f"{label} rate PID integrator limit"),
        _f(prefix + "FLTD", fltd, 0, 500, "Hz",
           f"{label} rate PID derivative filter cutoff, 0 = off"),
    )


def _paper_pid(axis: str, label: str, p: float, i: float, d: float, imax: float,
               fltd: float) -> tuple[ParamDef, ...]:
    prefix = f"PAP_{axis}_"
    ours = f"ours: {label} angle PID of the paper structure (ATC_STRUCT = 1)"
    return (
        _f(prefix + "P", p, 0, 1000, "1/s^2", f"{ours}, P gain"),
        _f(prefix + "I", i, 0, 1000, "1/s^3", f"{ours}, I gain"),
        _f(prefix + "D", d, 0, 200, "1/s", f"{ours}, D gain"),
        _f(prefix + "IMAX", imax, 0, 1000, "rad/s^2", f"{ours}, integrator limit"),
        _f(prefix + "FLTD", fltd, 0, 500, "Hz", f"{ours}, derivative filter cutoff, 0 = off"),
    )


def _stream_rates() -> tuple[ParamDef, ...]:
    return tuple(
        _i(f"SR{n}_{group}", 0, 0, 50, "Hz", f"Link {n} telemetry rate of the {group} group")
        for n in range(STREAM_LINKS)
        for group in STREAM_GROUPS
    )


def _rc_channels() -> tuple[ParamDef, ...]:
    """RCn_MIN/MAX/TRIM/DZ/REVERSED of channels 1-8 (those RC_CHANNELS_OVERRIDE fills here),
    with ArduCopter's defaults: 1100/1900/1500 us, dead zones 20 us on roll, pitch and yaw and
    30 us on throttle (channels 1-4, the RCMAP defaults), 0 on the others."""
    dead_zones = {1: 20, 2: 20, 3: 30, 4: 20}
    out: list[ParamDef] = []
    for n in range(1, 9):
        out += [
            _i(f"RC{n}_MIN", 1100, 800, 2200, "PWM", f"RC channel {n} lowest PWM"),
            _i(f"RC{n}_MAX", 1900, 800, 2200, "PWM", f"RC channel {n} highest PWM"),
            _i(f"RC{n}_TRIM", 1500, 800, 2200, "PWM", f"RC channel {n} centre (trim) PWM"),
            _i(f"RC{n}_DZ", dead_zones.get(n, 0), 0, 200, "PWM",
               f"RC channel {n} dead zone around the trim (throttle: above the minimum)"),
            _i(f"RC{n}_REVERSED", 0, 0, 1, "", f"RC channel {n} reversed: 0 normal, 1 reversed"),
        ]
    return tuple(out)


_MODE_NUMBERS = ("0 STABILIZE, 2 ALT_HOLD, 3 AUTO, 4 GUIDED, 5 LOITER, 6 RTL, 9 LAND, "
                 "17 BRAKE, 20 GUIDED_NOGPS (the modes flown here; other Copter numbers are "
                 "refused)")


def _flight_modes() -> tuple[ParamDef, ...]:
    return tuple(
        _i(f"FLTMODE{n}", 0, 0, 30, "", f"Flight mode of mode-switch position {n}: "
           f"{_MODE_NUMBERS}")
        for n in range(1, 7)
    )


_FS_ACTIONS = "0 none, 1 LAND, 2 RTL, 3 SmartRTL or RTL (RTL here), 4 SmartRTL or LAND (LAND here)"

PARAM_DEFS: tuple[ParamDef, ...] = (
    # --- identity ----------------------------------------------------------------------
    _i("SYSID_THISMAV", 1, 1, 255, "", "MAVLink system id of this vehicle"),
    _i("SYSID_MYGCS", 255, 1, 255, "", "MAVLink system id of the ground station (GCS failsafe)"),
    _i("FRAME_CLASS", 1, 1, 1, "", "Frame class: 1 quad (the only one)"),
    _i("FRAME_TYPE", 0, 0, 0, "", "Frame type: 0 plus (the paper's layout, the only one)"),
    # --- failsafes ---------------------------------------------------------------------
    _i("FS_GCS_ENABLE", 0, 0, 5, "",
       "GCS failsafe: 0 disabled, 1 RTL, 2 continue in AUTO else RTL, 3 SmartRTL or RTL "
       "(RTL here), 4 SmartRTL or LAND (LAND here), 5 LAND"),
    _f("FS_GCS_TIMEOUT", 5, 2, 120, "s", "GCS heartbeat loss time before the GCS failsafe"),
    _i("FS_SENS_ENABLE", 1, 0, 1, "",
       "ours: sensor-link failsafe: 0 disabled, 1 LAND, then disarm after FS_SENS_DISARM"),
    _i("FS_SENS_TIMEOUT", 500, 10, 10000, "ms",
       "ours: firmware time without a sensor frame before the sensor-link failsafe"),
    _f("FS_SENS_DISARM", 3, 0, 60, "s",
       "ours: time after the sensor-link failsafe's LAND at which the motors are disarmed"),
    _i("FS_CRASH_CHECK", 1, 0, 1, "",
       "Crash check: 1 disarms after 2 s more than 30 deg from the attitude target while not "
       "accelerating, 0 disabled"),
    _i("BATT_CAPACITY", 5000, 0, 1000000, "mAh", "Battery capacity (the 4S 5.0 Ah pack)"),
    _f("BATT_LOW_VOLT", 14.0, 0, 100, "V",
       "Low-battery failsafe voltage (3.5 V per cell of 4S), 0 = off"),
    _f("BATT_CRT_VOLT", 13.2, 0, 100, "V",
       "Critical-battery failsafe voltage (3.3 V per cell of 4S), 0 = off"),
    _i("BATT_LOW_TIMER", 10, 0, 120, "s",
       "Time the voltage must stay below a threshold before the failsafe"),
    _f("BATT_LOW_MAH", 0, 0, 1000000, "mAh", "Low-battery failsafe remaining capacity, 0 = off"),
    _f("BATT_CRT_MAH", 0, 0, 1000000, "mAh",
       "Critical-battery failsafe remaining capacity, 0 = off"),
    _i("BATT_FS_LOW_ACT", 0, 0, 4, "", f"Low-battery failsafe action: {_FS_ACTIONS}"),
    _i("BATT_FS_CRT_ACT", 0, 0, 4, "", f"Critical-battery failsafe action: {_FS_ACTIONS}"),
    _f("BATT_ARM_VOLT", 0, 0, 100, "V", "Minimum battery voltage to arm, 0 = no check"),
    # --- arming ------------------------------------------------------------------------
    _i("ARMING_CHECK", 1, 0, (1 << 21) - 1, "",
       "Pre-arm checks bitmask: 0 none, 1 all, 2 baro, 4 compass, 8 GPS, 16 INS, "
       "256 battery, 8192 system (AHRS)"),
    _f("ARMING_RATE_MAX", 5, 0.5, 90, "deg/s",
       "ours: largest body rate at which the vehicle counts as still for arming"),
    _f("ARMING_ACC_ERR", 0.75, 0.05, 5, "m/s^2",
       "ours: largest | |accel| - g | at which the vehicle counts as still for arming"),
    _i("DISARM_DELAY", 10, 0, 127, "s", "Auto-disarm delay after landing, 0 = never"),
    # --- attitude control --------------------------------------------------------------
    _i("ATC_STRUCT", 0, 0, 1, "",
       "ours: attitude structure: 0 cascade (angle P -> rate PID), 1 paper (PID per Euler angle)"),
    *_rate_pid("RLL", "Roll", 25.0, 10.0, 0.4, 20.0, 20.0),
    *_rate_pid("PIT", "Pitch", 25.0, 10.0, 0.4, 20.0, 20.0),
    *_rate_pid("YAW", "Yaw", 10.0, 2.0, 0.0, 10.0, 0.0),
    _f("ATC_ANG_RLL_P", 7.0, 0, 50, "1/s", "Roll angle P: angle error to rate target"),
    _f("ATC_ANG_PIT_P", 7.0, 0, 50, "1/s", "Pitch angle P: angle error to rate target"),
    _f("ATC_ANG_YAW_P", 4.0, 0, 50, "1/s", "Yaw angle P: angle error to rate target"),
    _f("ATC_RATE_R_MAX", 360, 0, 1080, "deg/s", "Roll rate target limit, 0 = none"),
    _f("ATC_RATE_P_MAX", 360, 0, 1080, "deg/s", "Pitch rate target limit, 0 = none"),
    _f("ATC_RATE_Y_MAX", 120, 0, 1080, "deg/s", "Yaw rate target limit, 0 = none"),
    _f("ATC_SLEW_YAW", 6000, 500, 18000, "cdeg/s",
       "Fastest turn of the automatic heading (WP_YAW_BEHAVIOR, ROI, CONDITION_YAW)"),
    *_paper_pid("RLL", "roll", 80.0, 2.0, 16.0, 20.0, 25.0),
    *_paper_pid("PIT", "pitch", 80.0, 2.0, 16.0, 20.0, 25.0),
    *_paper_pid("YAW", "yaw", 16.0, 0.2, 8.0, 10.0, 10.0),
    _i("ANGLE_MAX", 3000, 1000, 8000, "cdeg", "Largest lean angle"),
    # --- position control (ArduPilot's defaults and units) ------------------------------
    _f("PSC_POSZ_P", 1.0, 0, 10, "1/s", "Altitude error to climb-rate target"),
    _f("PSC_VELZ_P", 5.0, 0, 20, "1/s", "Climb-rate error to vertical-acceleration target"),
    _f("PSC_ACCZ_P", 0.5, 0, 5, "", "Vertical-acceleration PID P gain"),
    _f("PSC_ACCZ_I", 1.0, 0, 10, "", "Vertical-acceleration PID I gain"),
    _f("PSC_ACCZ_IMAX", 3.0, 0, 20, "m/s^2", "Vertical-acceleration PID integrator limit"),
    _f("PSC_ACCZ_FLTE", 20.0, 0, 100, "Hz", "Vertical-acceleration error filter cutoff"),
    _i("PILOT_ACCEL_Z", 250, 50, 500, "cm/s^2", "Vertical acceleration limit of climb changes"),
    _f("PSC_POSXY_P", 1.0, 0, 10, "1/s", "Horizontal position error to velocity target"),
    _f("PSC_VELXY_P", 1.5, 0, 20, "1/s", "Horizontal velocity PID P gain"),
    _f("PSC_VELXY_I", 0.5, 0, 20, "1/s^2", "Horizontal velocity PID I gain"),
    _f("PSC_VELXY_D", 0.0, 0, 5, "", "Horizontal velocity PID D gain"),
    _f("PSC_VELXY_IMAX", 1000, 0, 4500, "cm/s^2", "Horizontal velocity PID integrator limit"),
    _f("PSC_VELXY_FLTD", 5.0, 0, 100, "Hz", "Horizontal velocity PID derivative filter cutoff"),
    # --- pilot, navigation, RTL, land --------------------------------------------------
    _i("PILOT_SPEED_UP", 250, 50, 500, "cm/s", "Largest pilot climb rate"),
    _i("PILOT_SPEED_DN", 0, 0, 500, "cm/s", "Largest pilot descent rate, 0 = PILOT_SPEED_UP"),
    _f("WPNAV_SPEED", 500, 20, 2000, "cm/s", "Horizontal speed between waypoints"),
    _f("WPNAV_SPEED_UP", 250, 10, 1000, "cm/s", "Climb rate between waypoints"),
    _f("WPNAV_SPEED_DN", 150, 10, 500, "cm/s", "Descent rate between waypoints"),
    _f("WPNAV_ACCEL", 250, 50, 500, "cm/s^2", "Horizontal acceleration between waypoints"),
    _f("PSC_JERK_XY", 5.0, 1, 20, "m/s^3", "Horizontal jerk limit of the position target"),
    _f("WPNAV_RADIUS", 200, 5, 1000, "cm", "Distance at which a waypoint counts as reached"),
    _i("WP_YAW_BEHAVIOR", 2, 0, 3, "",
       "Heading in AUTO and GUIDED: 0 never change, 1 face the next waypoint, 2 face the next "
       "waypoint except in RTL, 3 face along the ground track"),
    _f("CIRCLE_RADIUS", 1000, 0, 200000, "cm", "LOITER_TURNS radius when the item gives none"),
    _f("CIRCLE_RATE", 20, -90, 90, "deg/s",
       "LOITER_TURNS angular rate (its size; the item's radius sign gives the direction)"),
    _i("AUTO_OPTIONS", 0, 0, 255, "",
       "AUTO options bitmask: 1 allow arming in AUTO, 2 allow takeoff without raising the "
       "throttle (without a pilot none is needed), 4 ignore pilot yaw (except while landing)"),
    _i("RTL_ALT", 1500, 200, 300000, "cm", "RTL return altitude above home"),
    _i("RTL_ALT_FINAL", 0, 0, 1000, "cm", "RTL final altitude, 0 = land"),
    _i("RTL_SPEED", 0, 0, 2000, "cm/s", "RTL horizontal speed, 0 = WPNAV_SPEED"),
    _i("RTL_LOIT_TIME", 5000, 0, 60000, "ms", "RTL loiter time above home before descending"),
    _i("LAND_SPEED", 50, 30, 200, "cm/s", "Descent rate of the final landing stage"),
    _i("LAND_SPEED_HIGH", 0, 0, 500, "cm/s", "Descent rate above LAND_ALT_LOW, 0 = WPNAV_SPEED_DN"),
    _i("LAND_ALT_LOW", 1000, 100, 10000, "cm", "Altitude below which LAND_SPEED applies"),
    # --- radio --------------------------------------------------------------------------
    *_flight_modes(),
    _i("FLTMODE_CH", 5, 0, 8, "",
       "RC channel of the flight-mode switch, 0 = none (six positions, FLTMODE1..6)"),
    *_rc_channels(),
    # --- motors and airframe -----------------------------------------------------------
    _f("MOT_SPIN_ARM", 0.10, 0, 0.2, "",
       "Command while armed on the ground (fraction of max rotor speed)"),
    _f("MOT_SPIN_MIN", 0.15, 0, 0.5, "",
       "Lowest command in flight (fraction of max rotor speed)"),
    _f("MOT_SPIN_MAX", 1.0, 0.9, 1.0, "", "Highest command (fraction of max rotor speed)"),
    _f("FRAME_MASS", 2.3, 0.05, 50, "kg", "ours: vehicle mass (paper m)"),
    _f("FRAME_ARM_LEN", 0.2825, 0.02, 2, "m", "ours: centre to rotor axis (paper l)"),
    _f("FRAME_IXX", 0.025, 1e-5, 10, "kg m^2", "ours: moment of inertia about body x (paper Ix)"),
    _f("FRAME_IYY", 0.023, 1e-5, 10, "kg m^2", "ours: moment of inertia about body y (paper Iy)"),
    _f("FRAME_IZZ", 0.0475, 1e-5, 10, "kg m^2", "ours: moment of inertia about body z (paper Iz)"),
    _f("FRAME_THRUST_K", 0.01149, 1e-6, 1, "N s^2", "ours: rotor thrust coefficient (paper b)"),
    _f("FRAME_DRAG_K", 0.001, 1e-7, 1, "N m s^2", "ours: rotor drag-torque coefficient (paper d)"),
    _f("FRAME_WMAX", 35.0, 1, 10000, "rad/s", "ours: rotor speed at full command"),
    # --- geofence ------------------------------------------------------------------------
    _i("FENCE_ENABLE", 0, 0, 1, "", "Geofence: 0 off, 1 on"),
    _i("FENCE_TYPE", 3, 0, 7, "", "Fence kinds, bitmask: 1 max altitude, 2 circle, 4 polygons"),
    _i("FENCE_ACTION", 1, 0, 5, "",
       "Breach action: 0 report only, 1 RTL or LAND, 2 LAND (3-5 as 1 or 2 here)"),
    _f("FENCE_ALT_MAX", 100, 10, 1000, "m", "Maximum altitude above home"),
    _f("FENCE_RADIUS", 300, 30, 10000, "m", "Circular fence radius around home"),
    _f("FENCE_MARGIN", 2, 1, 10, "m", "Distance inside the fence at which a breach clears"),
    # --- attitude estimator and compass -------------------------------------------------
    _f("AHRS_RP_P", 0.3, 0.05, 1, "1/s", "Attitude estimator roll/pitch correction gain"),
    _f("AHRS_YAW_P", 0.3, 0.05, 1, "1/s", "Attitude estimator heading correction gain"),
    _f("COMPASS_DEC", 0.113446, -3.142, 3.142, "rad",
       "Magnetic declination (default: the SITL world's field at Poznan, +6.5 deg)"),
    _i("COMPASS_USE", 1, 0, 1, "", "Use the compass for heading"),
    _f("COMPASS_OFS_X", -15.0, -400, 400, "mGauss",
       "Compass offset X, added to the reading (calibrated for the SITL world's board)"),
    _f("COMPASS_OFS_Y", 10.0, -400, 400, "mGauss", "Compass offset Y, added to the reading"),
    _f("COMPASS_OFS_Z", -20.0, -400, 400, "mGauss", "Compass offset Z, added to the reading"),
    # --- onboard log -----------------------------------------------------------------
    _i("LOG_BITMASK", 176126, 0, 16777215, "",
       "Onboard log groups (ArduCopter bits: 0 ATTITUDE_FAST, 1 ATTITUDE_MED, 2 GPS, 3 PM, "
       "4 CTUN, 5 NTUN, 6 RCIN, 7 IMU, 8 CMD, 9 CURRENT, 10 RCOUT, 12 PID, 13 COMPASS, "
       "17 MOTBATT)"),
    _i("LOG_DISARMED", 0, 0, 1, "", "Log while disarmed (a log starts at boot), 0 = only armed"),
    _i("LOG_FILE_DSRMROT", 0, 0, 1, "", "Close the log at disarming (a new file each arming)"),

    # --- simulation: ArduPilot's SITL parameters (libraries/SITL/SITL.cpp), in flight ----
    _i("SIM_ENGINE_FAIL", 0, 0, 15, "",
       "Engine fail mask: motors whose thrust SIM_ENGINE_MUL multiplies (bit 0 motor 1 ...)"),
    _f("SIM_ENGINE_MUL", 0, 0, 1, "", "Engine failure thrust scaler of the SIM_ENGINE_FAIL motors"),
    _f("SIM_WIND_SPD", 0, 0, 50, "m/s", "Simulated wind speed"),
    _f("SIM_WIND_DIR", 180, -360, 360, "deg", "Direction the simulated wind comes from (true)"),
    _f("SIM_WIND_TURB", 0, 0, 20, "m/s",
       "Simulated wind variation: Dryden turbulence intensity at 20 ft (0 = none)"),
    _f("SIM_SHOVE_X", 0, -100, 100, "m/s/s", "Acceleration of shove, body x (forward)"),
    _f("SIM_SHOVE_Y", 0, -100, 100, "m/s/s", "Acceleration of shove, body y (right)"),
    _f("SIM_SHOVE_Z", 0, -100, 100, "m/s/s", "Acceleration of shove, body z (down)"),
    _i("SIM_SHOVE_TIME", 0, 0, 60000, "ms",
       "Time length of the shove; setting it starts the shove, back to 0 when it ends"),
    _f("SIM_TWIST_X", 0, -100, 100, "rad/s/s", "Rotational acceleration of twist, body x"),
    _f("SIM_TWIST_Y", 0, -100, 100, "rad/s/s", "Rotational acceleration of twist, body y"),
    _f("SIM_TWIST_Z", 0, -100, 100, "rad/s/s", "Rotational acceleration of twist, body z"),
    _i("SIM_TWIST_TIME", 0, 0, 60000, "ms",
       "Time the twist is applied; setting it starts the twist, back to 0 when it ends"),
    _f("SIM_BATT_VOLTAGE", 16.8, 0, 16.8, "V",
       "Simulated battery resting voltage; a change recharges the pack to it (full: 16.8)"),
    _i("SIM_GPS_DISABLE", 0, 0, 1, "", "Disable the simulated GPS: 1 = no data"),
    _f("SIM_GPS_GLITCH_X", 0, -1, 1, "deg", "GPS glitch offset in latitude"),
    _f("SIM_GPS_GLITCH_Y", 0, -1, 1, "deg", "GPS glitch offset in longitude"),
    _f("SIM_GPS_GLITCH_Z", 0, -1000, 1000, "m", "GPS glitch offset in altitude"),
    # ArduPilot 4.5+ names of the first GPS (SIM_GPS1_*); the 4.4 names above act too
    _i("SIM_GPS1_ENABLE", 1, 0, 1, "",
       "GPS 1 enable: 0 = the receiver sends fixes without a fix (fix type 0, 3 satellites)"),
    _f("SIM_GPS1_GLTCH_X", 0, -1, 1, "deg", "GPS 1 glitch offset in latitude"),
    _f("SIM_GPS1_GLTCH_Y", 0, -1, 1, "deg", "GPS 1 glitch offset in longitude"),
    _f("SIM_GPS1_GLTCH_Z", 0, -1000, 1000, "m", "GPS 1 glitch offset in altitude"),
    _i("SIM_GPS1_HZ", 5, 1, 5, "Hz", "GPS 1 update rate (at most the receiver's 5 Hz)"),
    _i("SIM_GPS1_LAG_MS", 0, 0, 2000, "ms",
       "GPS 1 lag added to the receiver's fixes (ArduPilot 100; here 0: the fix has no lag)"),
    _f("SIM_GPS1_BYTELOS", 0, 0, 100, "%", "GPS 1 byte loss: percent of UART bytes lost"),
    _i("SIM_GPS1_FREEZE", 0, 0, 1, "",
       "GPS 1 frozen: 1 = repeats its last fix (this vehicle's own; not in ArduPilot)"),
    _i("SIM_BARO_DISABLE", 0, 0, 1, "", "Disable the barometer: 1 = off its bus, no data"),
    _f("SIM_BARO_DRIFT", 0, -10, 10, "m/s", "Barometer altitude drifts at this rate"),
    _f("SIM_BARO_GLITCH", 0, -1000, 1000, "m", "Barometer glitch height"),
    _i("SIM_BARO_FREEZE", 0, 0, 1, "", "Freeze the barometer at the last pressure it read"),
    _f("SIM_BARO_RND", 0, 0, 100, "m",
       "Barometer noise: uniform in +-this on the altitude (ArduPilot 0.2; here 0, the chip "
       "model is noisy already)"),
    _i("SIM_MAG1_FAIL", 0, 0, 1, "", "Simulated failure of MAG1: 1 = off its bus, no data"),
    _f("SIM_MAG1_OFS_X", 0, -2000, 2000, "mGauss", "Magnetometer offset injected, body x"),
    _f("SIM_MAG1_OFS_Y", 0, -2000, 2000, "mGauss", "Magnetometer offset injected, body y"),
    _f("SIM_MAG1_OFS_Z", 0, -2000, 2000, "mGauss", "Magnetometer offset injected, body z"),
    _i("SIM_GYR_FAIL_MSK", 0, 0, 1, "",
       "Gyro failure mask: bit 0 stops the IMU's readings (the MPU-6000's FIFO stops)"),
    _i("SIM_ACC_FAIL_MSK", 0, 0, 1, "",
       "Accelerometer failure mask: bit 0 stops the IMU's readings (the same FIFO)"),
    _i("SIM_BATT_FAIL", 0, 0, 1, "",
       "Power monitor failure: 1 = off its bus, no battery data (this vehicle's own)"),
    _f("SIM_BATT_V_OFS", 0, -20, 20, "V",
       "Power monitor voltage error: offset on the measured voltage (this vehicle's own)"),
    _i("SIM_RC_FAIL", 0, 0, 1, "",
       "Simulated RC signal failure: 1 = no pulses (RC override and MANUAL_CONTROL ignored)"),
    # --- telemetry, sensors, scheduler -------------------------------------------------
    *_stream_rates(),
    _i("SCHED_LOOP_RATE", 500, 500, 500, "Hz",
       "Main (attitude) loop rate; fixed: the physics exchanges a frame every 2 ms"),
)
"""Every parameter of the vehicle."""


def default_store() -> ParamStore:
    """A fresh ParamStore of PARAM_DEFS at their defaults."""
    return ParamStore(PARAM_DEFS)


def _table_number(value: float) -> str:
    return str(value) if isinstance(value, int) else f"{value:g}"


def param_table_markdown(defs: tuple[ParamDef, ...] = PARAM_DEFS) -> str:
    """The Markdown table of ``defs`` in index order (name, default, range, units,
    description), as docs/vehicle.md carries it."""
    rows = [
        "| name | default | range | units | description |",
        "| --- | --- | --- | --- | --- |",
    ]
    for d in sorted(defs, key=lambda d: d.name):
        rows.append(
            f"| {d.name} | {_table_number(d.default)} | {_table_number(d.minimum)} .. "
            f"{_table_number(d.maximum)} | {d.units} | {d.description} |"
        )
    return "\n".join(rows) + "\n"
