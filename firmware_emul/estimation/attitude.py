"""Attitude estimation: a Mahony complementary filter, as the paper describes the robot's IMU
(section 2: "gyroscopes are used to determine the orientation ... the accelerometers are used
to reset the gyro drift"), aided by the GPS velocity when there is one.

State: the unit quaternion q = (w, x, y, z) rotating FRD body vectors into NED, the gyro
bias estimate b [rad/s, FRD] and, with GPS, an inertial velocity v [m/s, NED]. Every IMU
sample (gyro w_m, specific force f, f_hat = f / |f|):

    without GPS velocity (gravity reference; before the first fix, or after a timeout):
    v_m    = -f_hat                         measured "down" in body axes
    v_est  = R(q)^T (0, 0, 1)               estimated "down"
    e_acc  = k_acc (v_m x v_est)            tilt error; k_acc = 1 - ||f| - g| / (gate g),
                                            clamped to [0, 1] (no correction while
                                            accelerating hard)
    w_acc  = Kp e_acc,  b_dot = -Ki e_acc

    with GPS velocity (velocity reference, as ArduPilot's DCM uses GPS velocity):
    v     += (R(q) f + (0, 0, g)) dt        inertial velocity from the accelerometer
    at each fix:  dv = v_gps - v,  v += (1 - exp(-Kv T)) dv   (T: time since last fix)
    e_vel  = (f_hat x R(q)^T dv) / g        tilt error seen through the velocity innovation
    w_acc  = Kt e_vel,  b_dot = -Kb e_vel   (dv held until the next fix)

    e_mag  = wrap(D - azimuth(R(q) m)) v_est   heading error from the tilt-compensated
                                            magnetometer m (declination D), about the earth
                                            down axis expressed in body axes
    omega  = w_m - b + w_acc + Kp_yaw e_mag
    b     <- clamp(b + b_dot dt - Ki e_mag dt, +-bias_max)
    q     <- q * exp(omega dt / 2)          exact rotation over the sample interval

The gravity reference is blind to a sustained acceleration (a banked, accelerating vehicle
reads its specific force along body z and the estimate creeps towards level); the velocity
reference compares the accelerometer with the GPS over the same interval and is not: a tilt
error phi makes the integrated velocity run away at g phi, which the loop removes. The
velocity loop is third order, s^3 + Kv s^2 + Kt s + Kb, with the defaults' three poles at
-0.4 1/s (Kv = 1.2 [1/s], Kt = 0.48 [1/s^2], Kb = 0.064 [1/s^3]): slow enough that the GPS
velocity noise (0.05 m/s at 5 Hz) moves the tilt by about 0.1 deg, fast enough to settle
within seconds. What it cannot see is a horizontal accelerometer bias b, which is
indistinguishable from a tilt b / g (0.1 deg for 0.02 m/s^2).

Initial alignment (the first IMU sample): roll and pitch from the accelerometer, yaw from the
tilt-compensated magnetometer when a mag sample has arrived (else at the first one).
During the first ``align_time_s`` the proportional gains are ``kp_align`` (fast settling).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

from firmware_emul.control.gains import ap, check_gains
from sitl.frames import (
    Mat3,
    Quat,
    Vec3,
    cross,
    euler_to_quat,
    mat_vec,
    norm,
    quat_to_euler,
    quat_to_matrix,
    quat_turn,
    scale,
    transpose,
    wrap_pi,
)
from sitl.samples import ImuSample, MagSample, SensorFrame


@dataclass(frozen=True)
class AttitudeFilterGains:
    """Mahony filter tuning (SI units).

    Attributes:
        ahrs_rp_p: tilt correction gain Kp [1/s] (ArduPilot AHRS_RP_P) (default 0.3)
        ahrs_yaw_p: heading correction gain Kp_yaw [1/s] (AHRS_YAW_P) (default 0.3)
        ki: gyro-bias integral gain Ki [1/s^2] (default 0.1)
        kp_align: both proportional gains during the alignment period [1/s] (default 10)
        align_time_s: alignment period after the first sample [s] (default 2)
        bias_max: gyro-bias estimate limit per axis [rad/s] (default 0.1)
        accel_gate: accelerometer correction fades to zero when ||f| - g| reaches this
            fraction of g (default 0.2)
        gps_vel_p: velocity-reference loop: velocity correction Kv [1/s] (default 1.2)
        gps_tilt_p: velocity-reference loop: tilt correction Kt [1/s^2] (default 0.48)
        gps_bias_i: velocity-reference loop: gyro-bias gain Kb [1/s^3] (default 0.064)
        gps_timeout_s: a GPS velocity older than this is not used; the filter falls back
            to the gravity reference [s] (default 0.5)
        gps_use: use the GPS velocity when there is one (default True)
        compass_dec: magnetic declination D [rad] (COMPASS_DEC) (default 0)
        compass_use: use the magnetometer for heading (COMPASS_USE) (default True)
        mag_timeout_s: a mag sample older than this is not used [s] (default 0.5)
        converged_tilt: tilt error below which the filter is converged [rad] (default 2 deg)
        converged_yaw: heading error below which the filter is converged [rad] (default 5 deg)
        error_tc_s: time constant of the error low-pass used for ``converged`` [s] (0.5)
        gravity: g [m/s^2] (default 9.81)
    """

    ahrs_rp_p: float = ap(0.3, "AHRS_RP_P")
    ahrs_yaw_p: float = ap(0.3, "AHRS_YAW_P")
    ki: float = 0.1
    kp_align: float = 10.0
    align_time_s: float = 2.0
    bias_max: float = 0.1
    accel_gate: float = 0.2
    gps_vel_p: float = 1.2
    gps_tilt_p: float = 0.48
    gps_bias_i: float = 0.064
    gps_timeout_s: float = 0.5
    gps_use: bool = True
    compass_dec: float = ap(0.0, "COMPASS_DEC")
    compass_use: bool = True
    mag_timeout_s: float = 0.5
    converged_tilt: float = math.radians(2.0)
    converged_yaw: float = math.radians(5.0)
    error_tc_s: float = 0.5
    gravity: float = 9.81

    def __post_init__(self) -> None:
        check_gains(self, signed=("compass_dec",))


# A named tuple: built every tick, where a frozen dataclass costs about 1-2 us more.
class AttitudeEstimate(NamedTuple):
    """The attitude estimate at ``t_us`` [us].

    Attributes:
        q: unit quaternion (w, x, y, z), FRD body -> NED earth
        roll, pitch, yaw: 3-2-1 Euler angles [rad] as MAVLink reports them (yaw in (-pi, pi])
        rates: body rates (p, q, r) [rad/s, FRD], gyro bias removed
        gyro_bias: the gyro-bias estimate [rad/s, FRD]
        accel_ned: acceleration of the vehicle [m/s^2, NED] = R f + (0, 0, g) from the last
            specific-force sample (zero at rest)
        converged: aligned, past the alignment period, tilt (and, with the compass, heading)
            errors low: usable for arming
    """

    t_us: int
    q: Quat
    roll: float
    pitch: float
    yaw: float
    rates: Vec3
    gyro_bias: Vec3
    accel_ned: Vec3
    converged: bool


class MahonyFilter:
    """The attitude estimator. Feed it ``update_imu`` / ``update_mag`` (or ``update_frame``)
    in time order; read ``estimate()``.

    Args:
        gains: AttitudeFilterGains.
    """

    def __init__(self, gains: AttitudeFilterGains | None = None) -> None:
        self.gains = gains or AttitudeFilterGains()
        self.reset()

    def reset(self) -> None:
        """Forget everything; the next IMU sample aligns the filter again."""
        self.aligned = False
        self.heading_aligned = False
        self._q: Quat = (1.0, 0.0, 0.0, 0.0)
        self._bias: Vec3 = (0.0, 0.0, 0.0)
        self._rates: Vec3 = (0.0, 0.0, 0.0)
        self._accel_ned: Vec3 = (0.0, 0.0, 0.0)
        self._vel: Vec3 | None = None  # inertial velocity [m/s, NED], with GPS only
        self._dv: Vec3 = (0.0, 0.0, 0.0)  # GPS velocity innovation held until the next fix
        self._t_gps_us = 0
        self._t_us = 0
        self._t_align_us = 0
        self._mag: Vec3 | None = None
        self._t_mag_us = 0
        self._tilt_err = math.inf
        self._yaw_err = math.inf

    # -- inputs -----------------------------------------------------------------------------

    def update_frame(self, frame: SensorFrame) -> AttitudeEstimate:
        """Every IMU sample of a frame (oldest first) and its mag sample, if any."""
        if frame.mag is not None:
            self.update_mag(frame.mag)
        for sample in frame.imu:
            self.update_imu(sample)
        return self.estimate()

    def update_mag(self, sample: MagSample) -> None:
        """Store a magnetometer sample [gauss, FRD] for heading correction."""
        m = sample.field_gauss
        if not all(math.isfinite(c) for c in m) or m[0] * m[0] + m[1] * m[1] + m[2] * m[2] == 0:
            raise ValueError(f"magnetometer field must be finite and non-zero, got {m!r}")
        self._mag = (float(m[0]), float(m[1]), float(m[2]))
        self._t_mag_us = sample.t_us
        if self.aligned and not self.heading_aligned and self.gains.compass_use:
            self._align_heading()

    def update_gps_velocity(self, t_us: int, vel_ned: Vec3) -> None:
        """A GPS velocity [m/s, NED] at ``t_us`` [us]: the tilt is then corrected against it
        (the velocity reference of the module docstring). The first one, or the first after
        a timeout, starts the inertial velocity at it."""
        if not all(math.isfinite(c) for c in vel_ned):
            raise ValueError(f"GPS velocity must be finite, got {vel_ned!r}")
        g = self.gains
        if not g.gps_use or not self.aligned:
            return
        vn, ve, vd = float(vel_ned[0]), float(vel_ned[1]), float(vel_ned[2])
        if self._vel is None or not self._gps_fresh() or self._aligning():
            self._vel = (vn, ve, vd)
            self._dv = (0.0, 0.0, 0.0)
        else:
            dt = (t_us - self._t_gps_us) * 1e-6
            if dt <= 0.0:
                raise ValueError(f"GPS velocity time must increase: {t_us} after "
                                 f"{self._t_gps_us}")
            pn, pe, pd = self._vel
            dn, de, dd = vn - pn, ve - pe, vd - pd
            k = 1.0 - math.exp(-g.gps_vel_p * dt)
            self._vel = (pn + k * dn, pe + k * de, pd + k * dd)
            self._dv = (dn, de, dd)
        self._t_gps_us = t_us

    def update_imu(self, sample: ImuSample) -> None:
        """One IMU sample: gyro [rad/s, FRD], specific force [m/s^2, FRD] (the update of the
        module docstring)."""
        gx, gy, gz = sample.gyro
        f = sample.accel
        fx, fy, fz = f
        if not math.isfinite(gx + gy + gz + fx + fy + fz):  # a NaN or inf in any of them
            raise ValueError(f"IMU sample must be finite: gyro={sample.gyro!r}, "
                             f"accel={sample.accel!r}")
        g = self.gains
        if not self.aligned:
            self._align(sample)
            return
        t_us = sample.t_us
        dt = (t_us - self._t_us) * 1e-6
        if dt <= 0.0:
            raise ValueError(f"IMU sample time must increase: {t_us} after {self._t_us}")
        self._t_us = t_us
        aligning = self._aligning()
        kp = g.kp_align if aligning else g.ahrs_rp_p
        kp_yaw = g.kp_align if aligning else g.ahrs_yaw_p
        gps_fresh = self._gps_fresh()

        rot = quat_to_matrix(self._q)  # R(q), body FRD -> NED; its third row is R^T (0, 0, 1)
        down_est = rot[2]  # v_est, the estimated down in body axes
        f_norm = norm(f)
        e: Vec3 = (0.0, 0.0, 0.0)  # tilt error [rad, body]
        if not aligning and gps_fresh:
            # velocity reference: e_vel = (f_hat x R^T dv) / g
            kt, kb = g.gps_tilt_p, g.gps_bias_i
            if f_norm > 0.0:
                e = scale(1.0 / (f_norm * g.gravity), cross(f, mat_vec(transpose(rot), self._dv)))
            # a tilt error phi leaves a velocity innovation of about g phi / Kv
            tilt = min(math.pi, g.gps_vel_p * norm(e))
        else:
            # gravity reference: e_acc = k_acc (v_m x v_est)
            kt, kb = kp, g.ki
            weight = 0.0  # k_acc
            if f_norm > 0.0:
                weight = 1.0 - abs(f_norm - g.gravity) / (g.accel_gate * g.gravity)
            if weight > 0.0:
                weight = min(1.0, weight)
                down_meas = (-fx / f_norm, -fy / f_norm, -fz / f_norm)  # v_m = -f_hat
                e = scale(weight, cross(down_meas, down_est))
                tilt = math.asin(min(1.0, norm(e) / weight))
            else:
                tilt = self._tilt_err

        yaw_err = 0.0
        e_mag: Vec3 = (0.0, 0.0, 0.0)  # heading error about the earth down axis [rad, body]
        if self._mag_fresh():
            yaw_err = self._heading_error(rot, self._mag)  # type: ignore[arg-type]
            e_mag = scale(yaw_err, down_est)

        a = dt / (g.error_tc_s + dt)
        self._tilt_err = _low_pass(self._tilt_err, tilt, a)
        self._yaw_err = _low_pass(self._yaw_err, abs(yaw_err), a)

        # b <- clamp(b + b_dot dt - Ki e_mag dt, +-bias_max), b_dot = -kb e
        bmax, kb_dt, ki_dt = g.bias_max, kb * dt, g.ki * dt
        bx, by, bz = self._bias
        bx = _clamp(bx - kb_dt * e[0] - ki_dt * e_mag[0], bmax)
        by = _clamp(by - kb_dt * e[1] - ki_dt * e_mag[1], bmax)
        bz = _clamp(bz - kb_dt * e[2] - ki_dt * e_mag[2], bmax)
        self._bias = (bx, by, bz)
        p, q, r = gx - bx, gy - by, gz - bz
        self._rates = (p, q, r)
        # omega = w_m - b + w_acc + Kp_yaw e_mag;  q <- q * exp(omega dt / 2)
        omega = (p + kt * e[0] + kp_yaw * e_mag[0], q + kt * e[1] + kp_yaw * e_mag[1],
                 r + kt * e[2] + kp_yaw * e_mag[2])
        self._q = quat_turn(self._q, scale(dt, omega))

        # acceleration [m/s^2, NED]: R(q) f + (0, 0, g) with the new q
        an, ae, ad = mat_vec(quat_to_matrix(self._q), f)
        accel = (an, ae, ad + g.gravity)
        self._accel_ned = accel
        vel = self._vel
        if gps_fresh and vel is not None:  # v += (R(q) f + (0, 0, g)) dt
            self._vel = (vel[0] + accel[0] * dt, vel[1] + accel[1] * dt, vel[2] + accel[2] * dt)

    # -- output -----------------------------------------------------------------------------

    @property
    def velocity_aided(self) -> bool:
        """Whether the tilt is corrected against the GPS velocity (else against gravity)."""
        return not self._aligning() and self._gps_fresh()

    @property
    def converged(self) -> bool:
        """Aligned, past the alignment period, and tilt (and heading) errors low."""
        g = self.gains
        if not self.aligned or self._aligning():
            return False
        if self._tilt_err > g.converged_tilt:
            return False
        if g.compass_use and (not self.heading_aligned or not self._mag_fresh()
                              or self._yaw_err > g.converged_yaw):
            return False
        return True

    @property
    def accel_ned(self) -> Vec3:
        """The vehicle's acceleration [m/s^2, NED] from the last IMU sample (the estimate's
        ``accel_ned``, without building the whole estimate: read at every IMU sample)."""
        return self._accel_ned

    def estimate(self) -> AttitudeEstimate:
        """The current estimate (all zeros and not converged before the first sample)."""
        roll, pitch, yaw = quat_to_euler(self._q)
        return AttitudeEstimate(self._t_us, self._q, roll, pitch, yaw, self._rates,
                                self._bias, self._accel_ned, self.converged)

    # -- internals --------------------------------------------------------------------------

    def _aligning(self) -> bool:
        return self._t_us - self._t_align_us < self.gains.align_time_s * 1e6

    def _gps_fresh(self) -> bool:
        return (self._vel is not None
                and self._t_us - self._t_gps_us <= self.gains.gps_timeout_s * 1e6)

    def _mag_fresh(self) -> bool:
        return (self.gains.compass_use and self._mag is not None and self.heading_aligned
                and self._t_us - self._t_mag_us <= self.gains.mag_timeout_s * 1e6)

    def _heading_error(self, rot: Mat3, m: Vec3) -> float:
        """True yaw minus estimated yaw [rad], wrap(D - azimuth(R m)), from the field m [FRD]
        seen through the estimated attitude R (body FRD -> NED)."""
        north, east, _ = mat_vec(rot, m)
        return wrap_pi(self.gains.compass_dec - math.atan2(east, north))

    def _align(self, sample: ImuSample) -> None:
        fx, fy, fz = sample.accel
        if fx * fx + fy * fy + fz * fz == 0.0:
            raise ValueError("cannot align on a zero accelerometer sample")
        roll = math.atan2(-fy, -fz)
        pitch = math.atan2(fx, math.sqrt(fy * fy + fz * fz))
        self._q = euler_to_quat(roll, pitch, 0.0)
        self._t_us = self._t_align_us = sample.t_us
        self._rates = tuple(float(c) for c in sample.gyro)  # type: ignore[assignment]
        self.aligned = True
        if self._mag is not None and self.gains.compass_use:
            self._align_heading()

    def _align_heading(self) -> None:
        yaw_err = self._heading_error(quat_to_matrix(self._q), self._mag)  # type: ignore[arg-type]
        roll, pitch, yaw = quat_to_euler(self._q)
        self._q = euler_to_quat(roll, pitch, wrap_pi(yaw + yaw_err))
        self.heading_aligned = True


def _low_pass(state: float, x: float, a: float) -> float:
    """One step of the first-order low-pass y += a (x - y); the first value (state +inf)
    starts it at x."""
    return x if math.isinf(state) else state + a * (x - state)


def _clamp(x: float, limit: float) -> float:
    """x limited to [-limit, limit]."""
    return max(-limit, min(limit, x))
