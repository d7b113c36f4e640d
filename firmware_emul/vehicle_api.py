"""The flight controller as the MAVLink layer sees it: one telemetry record and a set of
commands. `firmware_emul.firmware.Firmware` implements this; `firmware_emul.mavlink` uses only
this, so the protocol code never reaches into estimators or controllers.

Units: SI and radians; frames NED (earth) and FRD (body), as MAVLink. Conversion to MAVLink's
integer units (cdeg, mm, 1e7 deg, cm/s, mV, cA) happens in the MAVLink layer. Times are integer
microseconds of the firmware's simulated clock.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum
from typing import Protocol

from sitl.samples import BaroSample, GpsSample, ImuSample, MagSample, TruthSample

Vec3 = tuple[float, float, float]


class Result(IntEnum):
    """MAV_RESULT values a command can end with."""

    ACCEPTED = 0
    TEMPORARILY_REJECTED = 1
    DENIED = 2
    UNSUPPORTED = 3
    FAILED = 4
    IN_PROGRESS = 5


@dataclass(frozen=True, slots=True)
class CommandOutcome:
    """What a command did: the MAV_RESULT, and a reason for a refusal (sent as STATUSTEXT)."""

    result: Result
    reason: str = ""

    @property
    def ok(self) -> bool:
        return self.result == Result.ACCEPTED


ACCEPTED = CommandOutcome(Result.ACCEPTED)


@dataclass(frozen=True, slots=True)
class SensorHealth:
    """Present / enabled / healthy for each sensor class, as SYS_STATUS reports them."""

    gyro: tuple[bool, bool, bool]
    accel: tuple[bool, bool, bool]
    mag: tuple[bool, bool, bool]
    baro: tuple[bool, bool, bool]
    gps: tuple[bool, bool, bool]
    battery: tuple[bool, bool, bool]
    ahrs: tuple[bool, bool, bool]
    motors: tuple[bool, bool, bool]
    prearm_ok: bool


@dataclass(frozen=True, slots=True)
class Telemetry:
    """A snapshot of the vehicle, built on demand (at stream rates, not every tick).

    Attitude (NED/FRD): roll, pitch, yaw [rad], body rates [rad/s], quaternion (w, x, y, z).
    Position: lat/lon [deg], alt_msl_m and relative_alt_m (above home) [m], local NED position
    from the EKF origin [m], velocity NED [m/s]. Battery: volts, amps, consumed mAh, remaining
    percent (-1 unknown). motors: the four normalised commands in [0, 1] (rotor order 1..4).
    landed_state: MAV_LANDED_STATE (1 on ground, 2 in air, 3 takeoff, 4 landing).
    system_status: MAV_STATE (3 standby, 4 active, 5 critical).
    """

    t_us: int
    armed: bool
    custom_mode: int
    system_status: int
    landed_state: int
    roll: float
    pitch: float
    yaw: float
    rollspeed: float
    pitchspeed: float
    yawspeed: float
    quaternion: tuple[float, float, float, float]
    attitude_valid: bool
    lat_deg: float
    lon_deg: float
    alt_msl_m: float
    relative_alt_m: float
    position_ned: Vec3
    velocity_ned: Vec3
    position_valid: bool
    heading_deg: float
    groundspeed: float
    climb_rate: float
    throttle_pct: int
    battery_voltage_v: float
    battery_current_a: float
    battery_consumed_mah: float
    battery_remaining_pct: int
    health: SensorHealth
    motors: tuple[float, float, float, float]
    home: tuple[float, float, float] | None  # lat, lon [deg], alt MSL [m]; None until set
    origin: tuple[float, float, float] | None
    imu: ImuSample | None
    mag: MagSample | None
    baro: BaroSample | None
    gps: GpsSample | None
    mission_current: int
    wp_distance_m: float
    nav_bearing_deg: float
    target_bearing_deg: float
    alt_error_m: float
    rc_channels: tuple[int, ...]  # PWM us, 8 channels (0 = not received)
    ekf_flags: int  # EKF_STATUS_FLAGS bits
    estimator_variances: tuple[float, float, float, float, float]  # vel, pos_h, pos_v, mag, terr
    truth: TruthSample | None  # the physics' own state (SIMSTATE), when the link carries it
    fence_enabled: bool = False
    fence_breached: bool = False
    mission_count: int = 0  # items of the stored mission (item 0 is home)
    vibration: Vec3 = (0.0, 0.0, 0.0)  # accel vibration levels, FRD [m/s^2] (VIBRATION)
    accel_clipping: int = 0  # accel samples beyond the IMU's range since boot


@dataclass(frozen=True, slots=True)
class MissionItem:
    """One mission item as MISSION_ITEM_INT carries it (x, y are 1e7 deg for global frames)."""

    seq: int
    frame: int
    command: int
    current: int
    autocontinue: int
    param1: float
    param2: float
    param3: float
    param4: float
    x: int
    y: int
    z: float
    mission_type: int = 0


class VehicleApi(Protocol):
    """What the MAVLink layer may call. Every command returns a CommandOutcome."""

    sysid: int

    def telemetry(self) -> Telemetry: ...

    def statustexts(self) -> list[tuple[int, str]]:
        """Messages (MAV_SEVERITY, text) since the last call, oldest first."""
        ...

    def arm(self, force: bool = False) -> CommandOutcome: ...

    def disarm(self, force: bool = False) -> CommandOutcome: ...

    def set_mode(self, custom_mode: int) -> CommandOutcome: ...

    def takeoff(self, altitude_m: float) -> CommandOutcome:
        """NAV_TAKEOFF: climb to altitude_m above home (GUIDED, armed, landed)."""
        ...

    def land(self) -> CommandOutcome: ...

    def return_to_launch(self) -> CommandOutcome: ...

    def reposition(self, lat_deg: float, lon_deg: float, relative_alt_m: float,
                   change_mode: bool = False) -> CommandOutcome:
        """DO_REPOSITION / SET_POSITION_TARGET_GLOBAL_INT: fly to a point (GUIDED); with
        ``change_mode`` (MAV_DO_REPOSITION_FLAGS_CHANGE_MODE) switch to GUIDED first."""
        ...

    def condition_yaw(self, angle_deg: float, rate_dps: float, direction: int,
                      relative: bool) -> CommandOutcome:
        """CONDITION_YAW in GUIDED or AUTO: turn to ``angle_deg`` [deg from north, clockwise]
        or by it (``relative``), ``direction`` -1 counter-clockwise, 1 clockwise, 0 the short
        way, at ``rate_dps`` [deg/s] (0: ATC_SLEW_YAW)."""
        ...

    def set_roi(self, lat_deg: float | None, lon_deg: float | None) -> CommandOutcome:
        """DO_SET_ROI_LOCATION / DO_SET_ROI: face this point (GUIDED, AUTO); None
        (DO_SET_ROI_NONE) gives the heading back to WP_YAW_BEHAVIOR."""
        ...

    def start_landing_sequence(self) -> CommandOutcome:
        """DO_LAND_START as a command: fly the mission from its first DO_LAND_START item
        (AUTO)."""
        ...

    def set_position_target_ned(self, north_m: float, east_m: float, down_m: float,
                                yaw_rad: float | None = None) -> CommandOutcome:
        """SET_POSITION_TARGET_LOCAL_NED (position relative to the EKF origin, GUIDED)."""
        ...

    def set_velocity_target_ned(self, v_north: float, v_east: float, v_down: float,
                                yaw_rad: float | None = None,
                                body: bool = False) -> CommandOutcome:
        """SET_POSITION_TARGET_* with only velocities, GUIDED: fly this velocity [m/s, NED;
        with ``body``, forward/right/down along the heading] for up to 3 s, then stop and
        hold (as ArduCopter); the horizontal speed is limited to WPNAV_SPEED."""
        ...

    def change_speed(self, speed_mps: float, speed_type: int = 1) -> CommandOutcome:
        """MAV_CMD_DO_CHANGE_SPEED: ``speed_type`` 0 (air) or 1 (ground) the horizontal move
        speed, 2 the climb and 3 the descent speed [m/s] (ArduCopter's SPEED_TYPE)."""
        ...

    def set_attitude_target(self, quaternion: tuple[float, float, float, float] | None,
                            body_rates: Vec3 | None, thrust: float) -> CommandOutcome:
        """SET_ATTITUDE_TARGET in GUIDED / GUIDED_NOGPS: attitude (w, x, y, z NED) and/or body
        rates [rad/s FRD], thrust 0..1 (0.5 = hold altitude, as ArduPilot reads it)."""
        ...

    def manual_control(self, x: float, y: float, z: float, r: float) -> None:
        """MANUAL_CONTROL normalised: x pitch, y roll, r yaw in [-1, 1], z throttle in [0, 1]."""
        ...

    def rc_override(self, channels: tuple[int, ...]) -> None:
        """RC_CHANNELS_OVERRIDE: PWM per channel (0 or 65535 = release), AETR order."""
        ...

    def set_home(self, lat_deg: float | None, lon_deg: float | None,
                 alt_msl_m: float | None) -> CommandOutcome:
        """DO_SET_HOME; None means the current position."""
        ...

    def mission_start(self, first: int = 0) -> CommandOutcome: ...

    def set_mission(self, mission_type: int, items: list[MissionItem]) -> CommandOutcome:
        """A completed upload replaces the stored list of that type (0 mission, 1 fence,
        2 rally); MISSION_CLEAR_ALL stores an empty list."""
        ...

    def mission(self, mission_type: int) -> list[MissionItem]: ...

    def set_mission_current(self, seq: int) -> CommandOutcome: ...

    def gcs_heartbeat(self, sysid: int, t_us: int) -> None:
        """A GCS HEARTBEAT was received (feeds the GCS failsafe)."""
        ...

    def reboot(self) -> CommandOutcome:
        """PREFLIGHT_REBOOT_SHUTDOWN: restart the firmware state (disarmed, landed only)."""
        ...
