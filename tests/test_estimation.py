"""Estimators on synthetic sensor samples of a known motion (fixed seeds)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from firmware_emul.estimation.attitude import AttitudeFilterGains, MahonyFilter
from sitl.frames import euler_to_quat, quat_to_euler, quat_to_matrix, transpose, wrap_pi
from sitl.samples import ImuSample, MagSample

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
