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


class ActuatorFrame(NamedTuple):
    """The firmware's answer: the frame it answers, four normalised motor commands in [0, 1]
    (rotor order 1..4 of the paper), and whether the vehicle is armed."""

    frame: int
    motors: tuple[float, float, float, float]
    armed: bool
