"""Pre-arm checks and the armed/disarmed state machine, as ArduCopter's AP_Arming.

The firmware gathers a ``PrearmInputs`` record (sensor health, estimator state, attitude, IMU,
battery, GPS) and calls ``Arming.arm``; the result lists every failed check with ArduPilot's
wording ("PreArm: Gyros not healthy" ...), which the caller sends as STATUSTEXT (severity
CRITICAL) and answers the command with MAV_RESULT_FAILED.

Checks (ARMING_CHECK bit that enables them; 1 = all, 0 = none):

=====================================================  ==========================================
text                                                   condition
=====================================================  ==========================================
PreArm: Gyros not healthy                   (INS 16)   a gyro is not probed or not healthy
PreArm: Accels not healthy                  (INS 16)   an accelerometer is not probed or healthy
PreArm: AHRS not converged                  (INS 16)   the attitude estimator has not converged
PreArm: Vehicle moving                      (INS 16)   a body rate > ARMING_RATE_MAX, or
                                                       | |a| - g | > ARMING_ACC_ERR (ours)
Arm: Leaning                                (INS 16)   tilt acos(cos roll cos pitch) > ANGLE_MAX
PreArm: Barometer not healthy              (BARO 2)   the barometer is not probed or not healthy
PreArm: Compass not healthy             (COMPASS 4)   the compass is not probed or not healthy
PreArm: GPS not healthy                     (GPS 8)   the GPS is not probed or not healthy
PreArm: Need 3D Fix                         (GPS 8)   fix type < 3 in a mode that needs position
PreArm: Battery 1 below minimum arming      (BATTERY   BATT_ARM_VOLT > 0 and the voltage is
voltage                                      256)      below it
=====================================================  ==========================================

Mandatory checks, run even with ARMING_CHECK = 0 and with forced arming (param2 = 2989), as
ArduCopter's arm_checks "always check" and mandatory_gps_checks do:
"Arm: Mode not armable" (the mode's allows_arming is False) and "PreArm: Need Position Estimate"
(the mode needs position and the position estimate is not valid). AUTO is armable only with
AUTO_OPTIONS bit 0, as in ArduCopter.

Disarming in flight needs the force magic (param2 = 21196), as ArduCopter refuses a MAVLink
disarm while not landed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from firmware_emul.vehicle.modes import Mode, mode_info
from firmware_emul.vehicle.params import ParamStore

FORCE_ARM_MAGIC = 2989
"""MAV_CMD_COMPONENT_ARM_DISARM param2 that arms without the pre-arm checks."""
FORCE_DISARM_MAGIC = 21196
"""MAV_CMD_COMPONENT_ARM_DISARM param2 that disarms even in flight."""

ARMING_CHECK_ALL = 1
ARMING_CHECK_BARO = 2
ARMING_CHECK_COMPASS = 4
ARMING_CHECK_GPS = 8
ARMING_CHECK_INS = 16
ARMING_CHECK_BATTERY = 256
AUTO_OPTIONS_ALLOW_ARMING = 1
"""AUTO_OPTIONS bit 0: AUTO may be armed in."""

GPS_FIX_3D = 3
"""GPS_RAW_INT fix_type of a 3D fix (higher values: DGPS, RTK)."""

STANDARD_GRAVITY = 9.80665


@dataclass(frozen=True)
class ArmingConfig:
    """Settings of the checks (SI units).

    Attributes:
        arming_check: ARMING_CHECK bitmask (default 1: all checks)
        angle_max: largest tilt for arming [rad] (ANGLE_MAX, default 30 deg)
        rate_max: largest body rate of a still vehicle [rad/s] (ARMING_RATE_MAX, default 5 deg/s)
        accel_error_max: largest | |specific force| - g | of a still vehicle [m/s^2]
            (ARMING_ACC_ERR, default 0.75)
        arm_voltage_min: lowest battery voltage for arming [V], 0 = no check (BATT_ARM_VOLT)
        gravity: g [m/s^2] (default 9.80665)
        auto_arming: AUTO may be armed in (AUTO_OPTIONS bit 0, "allow arming")
    """

    arming_check: int = 1
    angle_max: float = math.radians(30.0)
    rate_max: float = math.radians(5.0)
    accel_error_max: float = 0.75
    arm_voltage_min: float = 0.0
    gravity: float = STANDARD_GRAVITY
    auto_arming: bool = False

    def __post_init__(self) -> None:
        if isinstance(self.arming_check, bool) or not isinstance(self.arming_check, int) or (
            self.arming_check < 0
        ):
            raise ValueError(f"ArmingConfig.arming_check must be an int >= 0, "
                             f"got {self.arming_check!r}")
        for name in ("angle_max", "rate_max", "accel_error_max", "arm_voltage_min", "gravity"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"ArmingConfig.{name} must be finite and >= 0, got {value!r}")

    @classmethod
    def from_params(cls, params: ParamStore) -> ArmingConfig:
        """The config from ARMING_CHECK, ANGLE_MAX [cdeg], ARMING_RATE_MAX [deg/s],
        ARMING_ACC_ERR [m/s^2], BATT_ARM_VOLT [V] and AUTO_OPTIONS (bit 0)."""
        return cls(
            arming_check=int(params.get("ARMING_CHECK")),
            angle_max=math.radians(params.get("ANGLE_MAX") / 100.0),
            rate_max=math.radians(params.get("ARMING_RATE_MAX")),
            accel_error_max=float(params.get("ARMING_ACC_ERR")),
            arm_voltage_min=float(params.get("BATT_ARM_VOLT")),
            auto_arming=bool(int(params.get("AUTO_OPTIONS")) & AUTO_OPTIONS_ALLOW_ARMING),
        )

    def enabled(self, bit: int) -> bool:
        """Whether the checks of ``bit`` run (bit 1 'all' enables every check)."""
        return bool(self.arming_check & ARMING_CHECK_ALL) or bool(self.arming_check & bit)


@dataclass(frozen=True)
class PrearmInputs:
    """What the checks look at, gathered by the firmware.

    Attributes:
        gyro_healthy, accel_healthy, baro_healthy, compass_healthy, gps_healthy: the sensor's
            driver probed the chip successfully and reports it healthy
        gps_fix_type: GPS_RAW_INT fix_type (0-1 none, 2 2D, 3 3D, 4+ DGPS/RTK)
        ahrs_converged: the attitude estimator's ``converged`` flag
        position_valid: the position estimator's ``valid`` flag
        roll, pitch: estimated attitude [rad] (FRD/NED, MAVLink's)
        gyro_p, gyro_q, gyro_r: body rates [rad/s] (FRD)
        accel_magnitude: magnitude of the measured specific force [m/s^2] (g at rest)
        battery_voltage: battery voltage [V]
    """

    gyro_healthy: bool
    accel_healthy: bool
    baro_healthy: bool
    compass_healthy: bool
    gps_healthy: bool
    gps_fix_type: int
    ahrs_converged: bool
    position_valid: bool
    roll: float
    pitch: float
    gyro_p: float
    gyro_q: float
    gyro_r: float
    accel_magnitude: float
    battery_voltage: float

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            # the annotation's name (a type object once compiled, a string otherwise)
            kind = f.type if isinstance(f.type, str) else getattr(f.type, "__name__", "")
            if kind == "bool":
                if not isinstance(value, bool):
                    raise ValueError(f"PrearmInputs.{f.name} must be a bool, got {value!r}")
            elif kind == "int":
                if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                    raise ValueError(f"PrearmInputs.{f.name} must be an int >= 0, got {value!r}")
            elif isinstance(value, bool) or not isinstance(value, (int, float)) or not (
                math.isfinite(value)
            ):
                raise ValueError(f"PrearmInputs.{f.name} must be a finite number, got {value!r}")


def mandatory_checks(inputs: PrearmInputs, mode: int, auto_arming: bool = False) -> list[str]:
    """Failures of the checks that ARMING_CHECK = 0 and forced arming do not skip;
    ``auto_arming``: AUTO may be armed in (AUTO_OPTIONS bit 0)."""
    info = mode_info(mode)
    failures: list[str] = []
    if not info.allows_arming and not (auto_arming and mode == Mode.AUTO):
        failures.append("Arm: Mode not armable")
    if info.requires_position and not inputs.position_valid:
        failures.append("PreArm: Need Position Estimate")
    return failures


def prearm_checks(inputs: PrearmInputs, mode: int, config: ArmingConfig) -> list[str]:
    """Failures of the checks that ARMING_CHECK enables, in ArduPilot's wording (empty: all
    pass). Does not include the mandatory checks."""
    failures: list[str] = []
    if config.enabled(ARMING_CHECK_INS):
        if not inputs.gyro_healthy:
            failures.append("PreArm: Gyros not healthy")
        if not inputs.accel_healthy:
            failures.append("PreArm: Accels not healthy")
        if not inputs.ahrs_converged:
            failures.append("PreArm: AHRS not converged")
        rate = max(abs(inputs.gyro_p), abs(inputs.gyro_q), abs(inputs.gyro_r))
        accel_error = abs(inputs.accel_magnitude - config.gravity)
        if rate > config.rate_max or accel_error > config.accel_error_max:
            failures.append("PreArm: Vehicle moving")
        cos_tilt = math.cos(inputs.roll) * math.cos(inputs.pitch)
        if math.acos(max(-1.0, min(1.0, cos_tilt))) > config.angle_max:
            failures.append("Arm: Leaning")
    if config.enabled(ARMING_CHECK_BARO) and not inputs.baro_healthy:
        failures.append("PreArm: Barometer not healthy")
    if config.enabled(ARMING_CHECK_COMPASS) and not inputs.compass_healthy:
        failures.append("PreArm: Compass not healthy")
    if config.enabled(ARMING_CHECK_GPS):
        if not inputs.gps_healthy:
            failures.append("PreArm: GPS not healthy")
        elif mode_info(mode).requires_position and inputs.gps_fix_type < GPS_FIX_3D:
            failures.append("PreArm: Need 3D Fix")
    if (
        config.enabled(ARMING_CHECK_BATTERY)
        and config.arm_voltage_min > 0.0
        and inputs.battery_voltage < config.arm_voltage_min
    ):
        failures.append("PreArm: Battery 1 below minimum arming voltage")
    return failures


class Arming:
    """Armed state, arm time and the arm/disarm rules.

    Args:
        config: the check settings (replace with ``set_config`` when parameters change).
    """

    def __init__(self, config: ArmingConfig | None = None) -> None:
        self._config = config if config is not None else ArmingConfig()
        self._armed = False
        self._arm_time_us: int | None = None

    @property
    def armed(self) -> bool:
        """True while the motors are armed."""
        return self._armed

    @property
    def arm_time_us(self) -> int | None:
        """Simulated time of the latest arming [us]; None while disarmed."""
        return self._arm_time_us

    @property
    def config(self) -> ArmingConfig:
        """The current check settings."""
        return self._config

    def set_config(self, config: ArmingConfig) -> None:
        """Use new check settings from now on (e.g. after ARMING_CHECK changed)."""
        self._config = config

    def armed_time_us(self, now_us: int) -> int:
        """How long the vehicle has been armed at ``now_us`` [us]; 0 while disarmed."""
        if self._arm_time_us is None:
            return 0
        return max(0, now_us - self._arm_time_us)

    def failures(self, inputs: PrearmInputs, mode: int, force: bool = False) -> list[str]:
        """Every reason that would refuse arming now (empty: arming would succeed)."""
        failures = mandatory_checks(inputs, mode, self._config.auto_arming)
        if not force:
            failures += prearm_checks(inputs, mode, self._config)
        return failures

    def arm(self, inputs: PrearmInputs, mode: int, now_us: int,
            force: bool = False) -> tuple[bool, list[str]]:
        """Arm if the checks pass; returns (armed, failure texts). ``force`` (param2 = 2989)
        skips all but the mandatory checks. Arming while armed succeeds and keeps the arm
        time."""
        _check_time(now_us)
        if self._armed:
            return True, []
        failures = self.failures(inputs, mode, force)
        if failures:
            return False, failures
        self._armed = True
        self._arm_time_us = now_us
        return True, []

    def disarm(self, in_flight: bool, force: bool = False) -> tuple[bool, str]:
        """Disarm; returns (disarmed, refusal text or ""). In flight (the land detector says
        not landed) only with ``force`` (param2 = 21196). Disarming while disarmed succeeds."""
        if not self._armed:
            return True, ""
        if in_flight and not force:
            return False, "Disarm: vehicle is flying (force with 21196)"
        self._armed = False
        self._arm_time_us = None
        return True, ""


def _check_time(now_us: int) -> None:
    if isinstance(now_us, bool) or not isinstance(now_us, int) or now_us < 0:
        raise ValueError(f"time must be an int >= 0 us, got {now_us!r}")
