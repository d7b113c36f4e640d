"""What the sensors measure: the samples that cross the physics <-> firmware link.

These frozen records are the only view of the world the flight controller gets (the link
codec of ``docs/link-protocol.md`` carries exactly these fields). Frames are MAVLink's: body
FRD, earth NED. Times are integer microseconds of simulated time. SI units, except where a
field name says otherwise (degrees of latitude/longitude, gauss, degrees Celsius).
"""

from __future__ import annotations

from dataclasses import dataclass

Vec3 = tuple[float, float, float]


@dataclass(frozen=True, slots=True)
class ImuSample:
    """One IMU sample: gyro [rad/s, FRD], accelerometer specific force [m/s^2, FRD]
    (at rest and level it reads (0, 0, -9.81)), die temperature [degC]."""

    t_us: int
    gyro: Vec3
    accel: Vec3
    temperature_c: float


@dataclass(frozen=True, slots=True)
class BaroSample:
    """Barometer: static pressure [Pa] and the sensor's temperature [degC]."""

    t_us: int
    pressure_pa: float
    temperature_c: float


@dataclass(frozen=True, slots=True)
class PowerSample:
    """Power meter: battery terminal voltage [V] and current drawn [A]."""

    t_us: int
    voltage_v: float
    current_a: float


@dataclass(frozen=True, slots=True)
class GpsSample:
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


@dataclass(frozen=True, slots=True)
class MagSample:
    """Magnetometer: magnetic field [gauss, FRD]."""

    t_us: int
    field_gauss: Vec3


@dataclass(frozen=True, slots=True)
class TruthSample:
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


@dataclass(frozen=True, slots=True)
class SensorFrame:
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


@dataclass(frozen=True, slots=True)
class ActuatorFrame:
    """The firmware's answer: the frame it answers, four normalised motor commands in [0, 1]
    (rotor order 1..4 of the paper), and whether the vehicle is armed."""

    frame: int
    motors: tuple[float, float, float, float]
    armed: bool
