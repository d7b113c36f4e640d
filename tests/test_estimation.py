"""Estimators on synthetic sensor samples of a known motion (fixed seeds)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from firmware_emul.estimation.altitude import AltitudeFilter, AltitudeFilterGains, baro_altitude
from firmware_emul.estimation.attitude import AttitudeFilterGains, MahonyFilter
from firmware_emul.estimation.position import PositionFilter, local_tangent_plane
from sitl.frames import euler_to_quat, quat_to_euler, quat_to_matrix, transpose, wrap_pi
from sitl.samples import BaroSample, GpsSample, ImuSample, MagSample

G = 9.81
MAG_NED = (0.21, 0.01, 0.42)  # gauss, a mid-latitude field
BIAS = (0.02, -0.015, 0.01)  # rad/s (1.1, -0.9, 0.6 deg/s)
GAINS = AttitudeFilterGains(compass_dec=math.atan2(MAG_NED[1], MAG_NED[0]))  # 2.7 deg east


def body_rate(t):
    """A known motion: slow swinging about all three axes [rad/s, FRD]."""
    return (0.3 * math.sin(0.7 * t), 0.25 * math.cos(0.5 * t), 0.2 * math.sin(0.3 * t + 1.0))


def quat_mul_rotvec(q, v):
    angle = math.sqrt(sum(c * c for c in v))
    if angle == 0:
        return q
    s = math.sin(0.5 * angle) / angle
    r = (math.cos(0.5 * angle), v[0] * s, v[1] * s, v[2] * s)
    w, x, y, z = q
    a, b, c, d = r
    out = (w * a - x * b - y * c - z * d, w * b + x * a + y * d - z * c,
           w * c - x * d + y * a + z * b, w * d + x * c - y * b + z * a)
    n = math.sqrt(sum(e * e for e in out))
    return tuple(e / n for e in out)


def synthetic_flight(seconds, euler0, moving, seed, gyro_noise=0.003, accel_noise=0.05,
                     mag_noise=0.003):
    """Yield (imu, mag or None, true quaternion) at 1 kHz (mag at 100 Hz); the vehicle turns
    but does not translate, so the specific force is -g rotated into the body."""
    rng = np.random.default_rng(seed)
    n = int(seconds * 1000)
    gn = rng.normal(0.0, gyro_noise, (n, 3))
    an = rng.normal(0.0, accel_noise, (n, 3))
    mn = rng.normal(0.0, mag_noise, (n, 3))
    q = euler_to_quat(*euler0)
    for k in range(n):
        t = k * 1e-3
        w = body_rate(t) if moving else (0.0, 0.0, 0.0)
        if k:
            q = quat_mul_rotvec(q, tuple(c * 1e-3 for c in w))
        rt = transpose(quat_to_matrix(q))
        f = tuple(float(-G * rt[i][2] + an[k, i]) for i in range(3))
        gyro = tuple(float(w[i] + BIAS[i] + gn[k, i]) for i in range(3))
        imu = ImuSample(1000 * k, gyro, f, 30.0)
        mag = None
        if k % 10 == 0:
            m = tuple(float(sum(rt[i][j] * MAG_NED[j] for j in range(3)) + mn[k, i])
                      for i in range(3))
            mag = MagSample(1000 * k, m)
        yield imu, mag, q


def angle_errors_deg(est, q_true):
    r, p, y = quat_to_euler(q_true)
    return (math.degrees(abs(est.roll - r)), math.degrees(abs(est.pitch - p)),
            math.degrees(abs(wrap_pi(est.yaw - y))))


def run_filter(seconds, euler0, moving, seed, gains=GAINS):
    f = MahonyFilter(gains)
    worst_late = 0.0
    for imu, mag, q in synthetic_flight(seconds, euler0, moving, seed):
        if mag is not None:
            f.update_mag(mag)
        f.update_imu(imu)
        if imu.t_us >= (seconds - 10.0) * 1e6:
            worst_late = max(worst_late, *angle_errors_deg(f.estimate(), q))
    return f, worst_late


def test_initial_alignment_is_fast():
    f = MahonyFilter(GAINS)
    euler0 = (math.radians(10.0), math.radians(-20.0), math.radians(135.0))
    samples = synthetic_flight(0.05, euler0, False, seed=1)
    imu, mag, q = next(samples)
    f.update_mag(mag)
    f.update_imu(imu)
    assert f.aligned and f.heading_aligned and not f.converged
    assert max(angle_errors_deg(f.estimate(), q)) < 1.5  # one noisy sample


def test_static_converges_and_estimates_bias():
    euler0 = (math.radians(12.0), math.radians(-8.0), math.radians(-100.0))
    f, worst = run_filter(40.0, euler0, False, seed=2)
    est = f.estimate()
    assert worst < 1.0
    assert est.converged
    for b, b_true in zip(est.gyro_bias, BIAS):
        assert b == pytest.approx(b_true, abs=0.002)  # 0.1 deg/s
    for r in est.rates:
        assert abs(r) < 0.015  # bias removed (noise 0.003 per sample)
    assert all(abs(a) < 0.2 for a in est.accel_ned)  # at rest: zero acceleration


def test_moving_converges_and_estimates_bias():
    euler0 = (math.radians(-5.0), math.radians(3.0), math.radians(170.0))
    f, worst = run_filter(40.0, euler0, True, seed=3)
    est = f.estimate()
    print(f"moving: worst error over the last 10 s {worst:.3f} deg, bias {est.gyro_bias}")
    assert worst < 1.0
    assert est.converged
    for b, b_true in zip(est.gyro_bias, BIAS):
        assert b == pytest.approx(b_true, abs=0.003)


def test_without_correction_the_bias_drifts():
    # the same flight with the corrections off must drift: the test can fail
    gains = AttitudeFilterGains(ahrs_rp_p=0.0, ahrs_yaw_p=0.0, ki=0.0, kp_align=0.0,
                                compass_dec=GAINS.compass_dec)
    f, worst = run_filter(20.0, (0.0, 0.0, 0.0), False, seed=4, gains=gains)
    assert worst > 10.0  # 0.02 rad/s for 20 s is 23 deg


def test_accel_gate_ignores_hard_acceleration():
    f = MahonyFilter()
    f.update_imu(ImuSample(0, (0.0, 0.0, 0.0), (0.0, 0.0, -G), 30.0))
    for k in range(1, 2000):  # 2 s of a 1.5 g sideways push: no tilt correction
        f.update_imu(ImuSample(1000 * k, (0.0, 0.0, 0.0), (0.0, 1.5 * G, -G), 30.0))
    assert abs(f.estimate().roll) < 1e-9


def accelerating_flight(seconds, accel_east, seed, with_gps):
    """A level vehicle accelerating east at ``accel_east`` [m/s^2] with a 1 s ramp (a banked,
    constant-altitude push seen by a strapdown IMU: the specific force tilts, the attitude does
    not); GPS velocity at 5 Hz with 0.05 m/s noise. Returns the worst roll error [deg] over the
    last 2 s and the filter."""
    rng = np.random.default_rng(seed)
    f = MahonyFilter(AttitudeFilterGains(compass_use=False))
    f.update_imu(ImuSample(0, (0.0, 0.0, 0.0), (0.0, 0.0, -G), 30.0))
    v_east = 0.0
    worst = 0.0
    for k in range(1, int(seconds * 1000)):
        t = k * 1e-3
        a = accel_east * min(1.0, max(0.0, t - 5.0))  # still for 5 s, then the push
        v_east += a * 1e-3
        noise = rng.normal(0.0, 0.03, 3)
        f.update_imu(ImuSample(1000 * k, (0.0, 0.0, 0.0),
                               (float(noise[0]), float(a + noise[1]), float(-G + noise[2])),
                               30.0))
        if with_gps and k % 200 == 0:
            vn, ve, vd = rng.normal(0.0, 0.05, 3)
            f.update_gps_velocity(1000 * k, (float(vn), float(v_east + ve), float(vd)))
        if t > seconds - 2.0:
            worst = max(worst, math.degrees(abs(f.estimate().roll)))
    return worst, f


def test_gps_velocity_reference_is_not_fooled_by_acceleration():
    # 2.6 m/s^2 east for 12 s: a 15 deg bank's worth. With gravity alone the estimate leans
    # towards the specific force (the filter cannot tell a push from a tilt); with the GPS
    # velocity it stays level.
    worst_gravity, f_gravity = accelerating_flight(18.0, 2.6, seed=5, with_gps=False)
    worst_gps, f_gps = accelerating_flight(18.0, 2.6, seed=5, with_gps=True)
    print(f"roll error, gravity reference {worst_gravity:.2f} deg, GPS velocity {worst_gps:.2f}")
    assert not f_gravity.velocity_aided and f_gps.velocity_aided
    assert worst_gravity > 5.0
    assert worst_gps < 0.5


def test_gps_velocity_times_out_to_gravity():
    f = MahonyFilter(AttitudeFilterGains(compass_use=False, align_time_s=0.0))
    f.update_imu(ImuSample(0, (0.0, 0.0, 0.0), (0.0, 0.0, -G), 30.0))
    f.update_imu(ImuSample(1000, (0.0, 0.0, 0.0), (0.0, 0.0, -G), 30.0))
    f.update_gps_velocity(1000, (0.0, 0.0, 0.0))
    assert f.velocity_aided
    for k in range(2, 600):
        f.update_imu(ImuSample(1000 * k, (0.0, 0.0, 0.0), (0.0, 0.0, -G), 30.0))
    assert not f.velocity_aided  # 0.5 s without a fix
    with pytest.raises(ValueError, match="GPS velocity"):
        f.update_gps_velocity(700_000, (float("nan"), 0.0, 0.0))


def test_bad_samples_rejected():
    f = MahonyFilter()
    with pytest.raises(ValueError, match="IMU"):
        f.update_imu(ImuSample(0, (float("nan"), 0.0, 0.0), (0.0, 0.0, -G), 30.0))
    f.update_imu(ImuSample(1000, (0.0, 0.0, 0.0), (0.0, 0.0, -G), 30.0))
    with pytest.raises(ValueError, match="increase"):
        f.update_imu(ImuSample(1000, (0.0, 0.0, 0.0), (0.0, 0.0, -G), 30.0))
    with pytest.raises(ValueError, match="magnetometer"):
        f.update_mag(MagSample(0, (0.0, 0.0, 0.0)))
    with pytest.raises(ValueError, match="ahrs_rp_p"):
        AttitudeFilterGains(ahrs_rp_p=-1.0)


# --- altitude ------------------------------------------------------------------------------

P0 = 101325.0


def isa_pressure(h):
    return P0 * (1.0 - 0.0065 * h / 288.15) ** (1.0 / 0.190263)


def test_baro_altitude_isa():
    assert baro_altitude(P0, P0) == 0.0
    assert baro_altitude(isa_pressure(100.0), P0) == pytest.approx(100.0, abs=0.01)
    assert baro_altitude(89874.6, P0) == pytest.approx(1000.0, abs=0.5)  # ISA table
    with pytest.raises(ValueError, match="pressure"):
        baro_altitude(-1.0, P0)


def test_altitude_filter_tracks_climb_with_accel_bias():
    # climb at 1 m/s after 5 s; baro noise 0.3 m (about 3.6 Pa); accelerometer bias 0.2 m/s^2
    rng = np.random.default_rng(7)
    f = AltitudeFilter(AltitudeFilterGains(inav_tc_z=2.0))
    n = 30000
    noise = rng.normal(0.0, 3.6, n // 20)
    acc_noise = rng.normal(0.0, 0.1, n)
    errs, rate_errs = [], []
    for k in range(n):
        t = k * 1e-3
        h = 0.0 if t < 5.0 else t - 5.0
        v = 0.0 if t < 5.0 else 1.0
        if k % 20 == 0:  # 50 Hz baro
            f.update_baro(BaroSample(1000 * k, isa_pressure(h) + noise[k // 20], 25.0))
        f.update_accel(1000 * k, 0.2 + float(acc_noise[k]))
        if t > 20.0:
            est = f.estimate()
            errs.append(abs(est.altitude - h))
            rate_errs.append(abs(est.climb_rate - v))
    est = f.estimate()
    assert est.valid
    assert est.accel_bias == pytest.approx(0.2, abs=0.05)
    assert max(errs) < 0.5
    assert max(rate_errs) < 0.15
    f.rezero()
    # The filtered altitude becomes zero; the baro altitude keeps its offset from it.
    after = f.estimate()
    assert after.altitude == 0.0
    assert after.baro_altitude == pytest.approx(est.baro_altitude - est.altitude, abs=1e-3)
    assert after.climb_rate == est.climb_rate and after.accel_bias == est.accel_bias


def test_altitude_invalid_without_baro():
    f = AltitudeFilter()
    assert not f.estimate().valid
    f.update_baro(BaroSample(0, P0, 25.0))
    f.update_accel(0, 0.0)
    f.update_accel(2_000_000, 0.0)
    assert not f.estimate().valid  # baro stale
    with pytest.raises(ValueError, match="pressure"):
        f.update_baro(BaroSample(0, float("nan"), 25.0))


# --- position ------------------------------------------------------------------------------

LAT0, LON0 = 52.4, 16.95  # Poznan


def test_local_tangent_plane():
    n, e = local_tangent_plane(LAT0 + 0.001, LON0, LAT0, LON0)
    assert n == pytest.approx(111.3, abs=0.2) and e == 0.0
    n, e = local_tangent_plane(LAT0, LON0 + 0.001, LAT0, LON0)
    assert e == pytest.approx(111.3 * math.cos(math.radians(LAT0)), abs=0.2)
    with pytest.raises(ValueError, match="latitude"):
        local_tangent_plane(91.0, 0.0, 0.0, 0.0)


def test_position_filter_smooths_gps():
    # fly east at 2 m/s accelerating north at 0.5 m/s^2 for 4 s; GPS at 10 Hz, 1 m noise
    rng = np.random.default_rng(11)
    f = PositionFilter()
    f.set_origin(LAT0, LON0)
    n_steps = 20000
    gps_noise = rng.normal(0.0, 1.0, (n_steps // 100, 2))
    vel_noise = rng.normal(0.0, 0.1, (n_steps // 100, 2))
    lat_per_m = 1.0 / 111_250.0
    errs, raw_errs = [], []
    for k in range(n_steps):
        t = k * 1e-3
        a_n = 0.5 if 5.0 <= t < 9.0 else 0.0
        v_n = 0.5 * min(max(t - 5.0, 0.0), 4.0)
        p_n = 0.25 * min(max(t - 5.0, 0.0), 4.0) ** 2 + 2.0 * max(t - 9.0, 0.0)
        p_e = 2.0 * t
        if k % 100 == 0:
            j = k // 100
            lat = LAT0 + (p_n + float(gps_noise[j, 0])) * lat_per_m
            n_true, _ = local_tangent_plane(LAT0 + p_n * lat_per_m, LON0, LAT0, LON0)
            m_east = local_tangent_plane(LAT0, LON0 + 1e-3, LAT0, LON0)[1] / 1e-3
            lon = LON0 + (p_e + float(gps_noise[j, 1])) / m_east
            f.update_gps(GpsSample(1000 * k, lat, lon, 100.0,
                                   (float(v_n + vel_noise[j, 0]),
                                    float(2.0 + vel_noise[j, 1]), 0.0),
                                   3, 12, 1.0, 1.5, 0.1))
            if t > 3.0:
                n_gps, e_gps = local_tangent_plane(lat, lon, LAT0, LON0)
                raw_errs.append(math.hypot(n_gps - n_true, e_gps - p_e))
        f.update_accel(1000 * k, a_n, 0.0)
        if t > 3.0 and k % 100 == 50:
            est = f.estimate()
            n_true, _ = local_tangent_plane(LAT0 + p_n * lat_per_m, LON0, LAT0, LON0)
            errs.append(math.hypot(est.north - n_true, est.east - p_e))
    est = f.estimate()
    assert est.valid
    rms = math.sqrt(sum(e * e for e in errs) / len(errs))
    rms_raw = math.sqrt(sum(e * e for e in raw_errs) / len(raw_errs))
    print(f"position rms error {rms:.3f} m (raw GPS {rms_raw:.3f} m)")
    assert rms < 0.5 * rms_raw
    assert est.v_east == pytest.approx(2.0, abs=0.3)  # 3 sigma of the 0.1 m/s GPS velocity
    assert est.v_north == pytest.approx(2.0, abs=0.3)


def test_position_needs_a_good_fix():
    f = PositionFilter()
    f.update_gps(GpsSample(0, LAT0, LON0, 100.0, (0.0, 0.0, 0.0), 2, 12, 1.0, 1.5, 0.1))
    assert not f.estimate().valid and f.origin is None  # 2D fix ignored
    f.update_gps(GpsSample(0, LAT0, LON0, 100.0, (0.0, 0.0, 0.0), 3, 5, 1.0, 1.5, 0.1))
    assert not f.estimate().valid  # too few satellites
    f.update_gps(GpsSample(0, LAT0, LON0, 100.0, (0.0, 0.0, 0.0), 3, 10, 1.0, 1.5, 0.1))
    assert f.estimate().valid and f.origin == (LAT0, LON0)
    f.update_accel(0, 0.0, 0.0)
    f.update_accel(1_500_000, 0.0, 0.0)
    assert not f.estimate().valid  # GPS timed out
