"""What the sensors measure: the samples that cross the physics <-> firmware link.

These immutable records are the only view of the world the flight controller gets (the link
codec of ``docs/link-protocol.md`` carries exactly these fields). They are named tuples: both
processes build several of them every 2 ms exchange, and a named tuple is built about three
times faster than a frozen dataclass. Frames are MAVLink's: body
FRD, earth NED. Times are integer microseconds of simulated time. SI units, except where a
field name says otherwise (degrees of latitude/longitude, gauss, degrees Celsius).
"""

from __future__ import annotations

from typing import NamedTuple

Vec3 = tuple[float, float, float]


class ImuSample(NamedTuple):
    """One IMU sample: gyro [rad/s, FRD], accelerometer specific force [m/s^2, FRD]
    (at rest and level it reads (0, 0, -9.81)), die temperature [degC]."""

    t_us: int
    gyro: Vec3
    accel: Vec3
    temperature_c: float


class BaroSample(NamedTuple):
    """Barometer: static pressure [Pa] and the sensor's temperature [degC]."""

    t_us: int
    pressure_pa: float
    temperature_c: float


class PowerSample(NamedTuple):
    """Power meter: battery terminal voltage [V] and current drawn [A]."""

    t_us: int
    voltage_v: float
    current_a: float


class GpsSample(NamedTuple):
    """GNSS fix: WGS-84 position [deg, deg, m above mean sea level], velocity [m/s, NED],
    fix type (0 none, 2 2D, 3 3D), satellites used, accuracies [m, m, m/s]."""

    t_us: int
    lat_deg: float
    lon_deg: float
    alt_msl_m: float
    vel_ned: Vec3
    fix_type: int
    num_sats: int
    h_acc_m: float
    v_acc_m: float
    s_acc_mps: float


class MagSample(NamedTuple):
    """Magnetometer: magnetic field [gauss, FRD]."""

    t_us: int
    field_gauss: Vec3


class TruthSample(NamedTuple):
    """The physics' true state, for SIMSTATE and logs only (no flight code may read it):
    attitude roll, pitch, yaw [rad, FRD to NED], body rates [rad/s, FRD], position
    [deg, deg, m MSL], velocity [m/s, NED]."""

    t_us: int
    roll: float
    pitch: float
    yaw: float
    rates_frd: Vec3
    lat_deg: float
    lon_deg: float
    alt_msl_m: float
    vel_ned: Vec3


class SensorFrame(NamedTuple):
    """Everything the physics delivers at one exchange: every IMU sample since the previous
    frame (oldest first, as a FIFO delivers them) and the slower sensors when they are due."""

    frame: int
    t_us: int
    imu: tuple[ImuSample, ...]
    baro: BaroSample | None = None
    power: PowerSample | None = None
    gps: GpsSample | None = None
    mag: MagSample | None = None
    truth: TruthSample | None = None


#: SimSettings.groups bits: which physical SIM_* settings a SimSettings block changes.
SIM_MOTORS = 0x01  #: SIM_ENGINE_FAIL, SIM_ENGINE_MUL
SIM_WIND = 0x02  #: SIM_WIND_SPD, SIM_WIND_DIR, SIM_WIND_TURB
SIM_SHOVE = 0x04  #: SIM_SHOVE_X/Y/Z, SIM_SHOVE_TIME (a push starts when the block arrives)
SIM_TWIST = 0x08  #: SIM_TWIST_X/Y/Z, SIM_TWIST_TIME (a twist starts when the block arrives)
SIM_BATTERY = 0x10  #: SIM_BATT_VOLTAGE (the pack is recharged to that resting voltage)
SIM_GROUPS = SIM_MOTORS | SIM_WIND | SIM_SHOVE | SIM_TWIST | SIM_BATTERY


class SimSettings(NamedTuple):
    """The physical SIM_* parameters of the firmware (ArduPilot's libraries/SITL/SITL.cpp
    names), carried to the physics with the ACTUATORS answer after one of them changed.

    ``groups`` (bits SIM_MOTORS ...) says which settings changed; the physics applies only
    those, so a setting never touched (a ``--wind`` given on the command line, say) stays
    as it was.

    Attributes:
        groups: the changed groups (SIM_* bits above), never 0 in a block that is sent.
        engine_fail_mask: SIM_ENGINE_FAIL, bit k = motor output k + 1 (rotor k + 1 of the
            paper); engine_mul: SIM_ENGINE_MUL, thrust factor [0..1] of those motors.
        wind_speed_mps: SIM_WIND_SPD [m/s]; wind_from_deg: SIM_WIND_DIR, where the wind comes
            from [deg, clockwise from true north]; wind_turbulence_mps: SIM_WIND_TURB, the
            Dryden turbulence intensity at 20 ft [m/s] (0: none).
        shove_frd: SIM_SHOVE_X/Y/Z, acceleration [m/s^2, body FRD]; shove_ms: SIM_SHOVE_TIME,
            how long [ms of simulated time] (0: no push).
        twist_frd: SIM_TWIST_X/Y/Z, angular acceleration [rad/s^2, body FRD]; twist_ms:
            SIM_TWIST_TIME [ms] (0: no twist).
        battery_voltage_v: SIM_BATT_VOLTAGE, the pack's resting voltage [V] (clipped to the
            pack's full voltage).
    """

    groups: int
    engine_fail_mask: int
    engine_mul: float
    wind_speed_mps: float
    wind_from_deg: float
    wind_turbulence_mps: float
    shove_frd: Vec3
    shove_ms: int
    twist_frd: Vec3
    twist_ms: int
    battery_voltage_v: float


class ActuatorFrame(NamedTuple):
    """The firmware's answer: the frame it answers, four normalised motor commands in [0, 1]
    (rotor order 1..4 of the paper), whether the vehicle is armed, and the physical SIM_*
    settings when one of them changed since the previous answer (else None)."""

    frame: int
    motors: tuple[float, float, float, float]
    armed: bool
    sim: SimSettings | None = None
