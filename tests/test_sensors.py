"""Sensor physics: noise statistics, bias drift, reproducibility, frames, bad input."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from sitl.frames import mat_vec, r_b_s
from sitl.geodesy import DEFAULT_HOME, Home, geodetic_to_nwu
from sitl.physics.sensors import (
    FIX_3D,
    STANDARD_GRAVITY,
    BaroModel,
    BaroParams,
    DriftingBias,
    GaussianStream,
    GpsModel,
    GpsParams,
    ImuModel,
    ImuParams,
    MagModel,
    MagParams,
    PowerMeterModel,
    PowerMeterParams,
)
from sitl.samples import PowerSample

G = 9.81
REST_LEVEL_FLU = (0.0, 0.0, G)
ZERO = (0.0, 0.0, 0.0)

IMU_IDEAL = ImuParams(
    gyro_noise_density=0.0,
    gyro_bias_sigma=0.0,
    gyro_drift_density=0.0,
    accel_noise_density=0.0,
    accel_bias_sigma=0.0,
    accel_drift_density=0.0,
    self_heating_k=0.0,
    temperature_noise_std_k=0.0,
)
MAG_IDEAL = MagParams(
    hard_iron_gauss=ZERO, noise_density=0.0, bias_sigma_gauss=0.0, drift_density=0.0
)


def stream(seed: int = 1) -> GaussianStream:
    return GaussianStream(np.random.default_rng(seed))


def at_rest_specific_force_flu(phi: float, theta: float, psi: float) -> tuple:
    """The support force per mass at rest, (0, 0, +g) in EF = NWU seen in BF = FLU."""
    return mat_vec(r_b_s(phi, theta, psi), (0.0, 0.0, G))


# --- GaussianStream -------------------------------------------------------------------


def test_stream_gives_python_floats_independent_of_block_size() -> None:
    small = GaussianStream(np.random.default_rng(3), block=7)
    large = GaussianStream(np.random.default_rng(3))
    a = [small.next() for _ in range(50)]
    b = [large.next() for _ in range(50)]
    assert a == b
    assert all(type(x) is float for x in a)
    assert a == np.random.default_rng(3).standard_normal(50).tolist()


def test_stream_statistics() -> None:
    s = stream(11)
    draws = np.array([s.next() for _ in range(40_000)])
    assert abs(draws.mean()) < 0.02  # 4 sigma of the mean: 4 / sqrt(40000)
    assert abs(draws.std() - 1.0) < 0.015


@pytest.mark.parametrize("block", [0, -3, 2.5])
def test_stream_rejects_bad_block(block: object, refused) -> None:
    with refused("block"):
        GaussianStream(np.random.default_rng(0), block=block)  # type: ignore[arg-type]


def test_stream_rejects_global_rng() -> None:
    with pytest.raises(ValueError, match="Generator"):
        GaussianStream(np.random)  # type: ignore[arg-type]


# --- bias random walk -------------------------------------------------------------------


def test_drifting_bias_rejects_bad_parameters() -> None:
    with pytest.raises(ValueError, match="drift_density"):
        DriftingBias(0.1, -1.0, stream())
    with pytest.raises(ValueError, match="turn_on_sigma"):
        DriftingBias(math.nan, 0.0, stream())


def test_drifting_bias_variance_grows_linearly() -> None:
    density = 0.3
    noise = stream(21)
    walks = [DriftingBias(0.0, density, noise) for _ in range(3000)]
    dt_s = 0.05
    variances = {}
    for step in range(1, 41):
        values = [w.advance(dt_s) for w in walks]
        if step in (10, 20, 40):
            variances[step * dt_s] = float(np.var(values))
    # Sample variance of 3000 Gaussians: 2.6 % relative sd; 12 % is > 4 sigma.
    for t_s, var in variances.items():
        assert var == pytest.approx(density**2 * t_s, rel=0.12)
    assert 3.2 < variances[2.0] / variances[0.5] < 4.8


def test_imu_gyro_and_accel_bias_drift_grows_linearly() -> None:
    params = replace(IMU_IDEAL, gyro_drift_density=1e-3, accel_drift_density=2e-2)
    noise = stream(22)
    models = [ImuModel(params, noise) for _ in range(1500)]
    gyro_var, accel_var = {}, {}
    for step in range(0, 21):
        t_us = step * 50_000
        for model in models:
            model.sample(t_us, REST_LEVEL_FLU, ZERO, 20.0)
        if step in (5, 20):
            gyro_var[t_us * 1e-6] = np.var([m.gyro_bias_frd[0] for m in models])
            accel_var[t_us * 1e-6] = np.var([m.accel_bias_frd[2] for m in models])
    for t_s in (0.25, 1.0):
        # 1500 samples: 3.7 % relative sd of the variance; 16 % is > 4 sigma.
        assert gyro_var[t_s] == pytest.approx(1e-3**2 * t_s, rel=0.16)
        assert accel_var[t_s] == pytest.approx(2e-2**2 * t_s, rel=0.16)


def test_turn_on_bias_spread() -> None:
    noise = stream(23)
    params = replace(IMU_IDEAL, gyro_bias_sigma=math.radians(0.1), accel_bias_sigma=0.02)
    models = [ImuModel(params, noise) for _ in range(2000)]
    gyro = np.array([m.gyro_bias_frd for m in models])
    accel = np.array([m.accel_bias_frd for m in models])
    # 6000 draws per sensor: 0.9 % relative sd of the std; 5 % is > 5 sigma.
    assert gyro.std() == pytest.approx(math.radians(0.1), rel=0.05)
    assert accel.std() == pytest.approx(0.02, rel=0.05)
    sample = models[0].sample(0, REST_LEVEL_FLU, ZERO, 20.0)
    assert sample.gyro == pytest.approx(models[0].gyro_bias_frd, abs=1e-15)


# --- IMU ----------------------------------------------------------------------------------


def imu_run(params: ImuParams, n: int, seed: int = 5) -> tuple[np.ndarray, np.ndarray]:
    model = ImuModel(params, stream(seed))
    period = model.period_us
    samples = [model.sample(k * period, REST_LEVEL_FLU, ZERO, 20.0) for k in range(n)]
    return np.array([s.gyro for s in samples]), np.array([s.accel for s in samples])


def test_imu_white_noise_matches_density() -> None:
    params = replace(IMU_IDEAL, gyro_noise_density=ImuParams().gyro_noise_density,
                     accel_noise_density=ImuParams().accel_noise_density)
    gyro, accel = imu_run(params, 20_000)
    # std = density * sqrt(rate): 0.005 deg/s/rtHz * sqrt(1000) = 0.158 deg/s, and
    # 400 ug/rtHz * sqrt(1000) = 0.124 m/s^2. 20 000 samples: 0.5 % relative sd of the std.
    assert math.degrees(params.gyro_noise_std) == pytest.approx(0.1581, rel=1e-3)
    assert params.accel_noise_std == pytest.approx(0.1240, rel=1e-3)
    for axis in range(3):
        assert gyro[:, axis].std() == pytest.approx(params.gyro_noise_std, rel=0.03)
        assert accel[:, axis].std() == pytest.approx(params.accel_noise_std, rel=0.03)
    assert np.abs(gyro.mean(axis=0)).max() < 4 * params.gyro_noise_std / math.sqrt(20_000)
    assert accel.mean(axis=0) == pytest.approx((0.0, 0.0, -G), abs=0.004)


def test_imu_noise_scales_with_rate() -> None:
    params = replace(IMU_IDEAL, rate_hz=250.0, gyro_noise_density=1e-3)
    gyro, _ = imu_run(params, 10_000)
    assert gyro[:, 0].std() == pytest.approx(1e-3 * math.sqrt(250.0), rel=0.04)


def test_imu_level_at_rest_reads_minus_g_frd() -> None:
    model = ImuModel(IMU_IDEAL, stream())
    sample = model.sample(0, at_rest_specific_force_flu(0.0, 0.0, 0.7), ZERO, 20.0)
    assert sample.accel == pytest.approx((0.0, 0.0, -G), abs=1e-12)
    assert sample.gyro == (0.0, 0.0, 0.0)


def test_imu_rolled_right_30_deg_gravity_on_frd_y() -> None:
    # Right wing down: phi = +30 deg (same sign in both frames). The support force points up,
    # up has a component along -y_FRD (the right wing points partly down), so accel y < 0.
    model = ImuModel(IMU_IDEAL, stream())
    sample = model.sample(0, at_rest_specific_force_flu(math.radians(30.0), 0.0, 0.0), ZERO, 20.0)
    assert sample.accel == pytest.approx((0.0, -G / 2.0, -G * math.sqrt(3.0) / 2.0), abs=1e-12)


def test_imu_nose_up_gravity_on_frd_x() -> None:
    # Nose up 10 deg is theta_NED = +10 deg, theta_paper = -10 deg; accel x = +g sin 10 deg.
    model = ImuModel(IMU_IDEAL, stream())
    force = at_rest_specific_force_flu(0.0, math.radians(-10.0), 0.0)
    sample = model.sample(0, force, ZERO, 20.0)
    assert sample.accel[0] == pytest.approx(G * math.sin(math.radians(10.0)), abs=1e-12)
    assert sample.accel[2] == pytest.approx(-G * math.cos(math.radians(10.0)), abs=1e-12)


def test_imu_rates_flu_to_frd() -> None:
    model = ImuModel(IMU_IDEAL, stream())
    # Yaw rate CCW from above (wz > 0 in FLU) is r < 0 in FRD; roll keeps its sign,
    # pitch flips.
    sample = model.sample(0, REST_LEVEL_FLU, (0.1, 0.2, 0.3), 20.0)
    assert sample.gyro == (0.1, -0.2, -0.3)


def test_imu_self_heating_settles() -> None:
    params = replace(IMU_IDEAL, self_heating_k=10.0, self_heating_tau_s=2.0)
    model = ImuModel(params, stream())
    temps = {}
    for k in range(0, 20_001):
        sample = model.sample(k * 1000, REST_LEVEL_FLU, ZERO, 15.0)
        if k in (0, 2000, 20_000):
            temps[k] = sample.temperature_c
    assert temps[0] == 15.0
    assert temps[2000] == pytest.approx(15.0 + 10.0 * (1.0 - math.exp(-1.0)), abs=1e-9)
    assert temps[20_000] == pytest.approx(25.0, abs=1e-3)


def test_imu_temperature_noise() -> None:
    params = replace(IMU_IDEAL, self_heating_tau_s=0.0, self_heating_k=10.0,
                     temperature_noise_std_k=0.02)
    model = ImuModel(params, stream(8))
    temps = np.array(
        [model.sample(k * 1000, REST_LEVEL_FLU, ZERO, 15.0).temperature_c for k in range(10_000)]
    )
    assert temps.mean() == pytest.approx(25.0, abs=0.001)
    assert temps.std() == pytest.approx(0.02, rel=0.04)


def test_imu_rejects_bad_input(refused) -> None:
    model = ImuModel(ImuParams(), stream())
    with pytest.raises(ValueError, match="finite"):
        model.sample(0, (0.0, math.nan, G), ZERO, 20.0)
    with pytest.raises(ValueError, match="finite"):
        model.sample(0, REST_LEVEL_FLU, (math.inf, 0.0, 0.0), 20.0)
    with pytest.raises(ValueError, match="finite"):
        model.sample(0, REST_LEVEL_FLU, ZERO, math.nan)
    with pytest.raises(ValueError, match="-273.15"):
        model.sample(0, REST_LEVEL_FLU, ZERO, -300.0)
    model.sample(2000, REST_LEVEL_FLU, ZERO, 20.0)
    with pytest.raises(ValueError, match="backwards"):
        model.sample(1000, REST_LEVEL_FLU, ZERO, 20.0)
    with refused("int"):
        model.sample(3000.0, REST_LEVEL_FLU, ZERO, 20.0)  # type: ignore[arg-type]
    # The state is untouched by the refused calls.
    assert all(math.isfinite(v) for v in model.gyro_bias_frd + model.accel_bias_frd)


@pytest.mark.parametrize(
    "change",
    [{"gyro_noise_density": -1.0}, {"accel_bias_sigma": math.nan}, {"rate_hz": 0.0},
     {"self_heating_tau_s": math.inf}],
)
def test_imu_params_validated(change: dict) -> None:
    with pytest.raises(ValueError, match="ImuParams"):
        ImuParams(**change)


def test_imu_defaults_and_rate() -> None:
    params = ImuParams()
    assert params.rate_hz == 1000.0
    assert ImuModel(params, stream()).period_us == 1000
    assert params.accel_noise_density == pytest.approx(400e-6 * STANDARD_GRAVITY)
    assert params.gyro_noise_density == pytest.approx(math.radians(0.005))


# --- barometer ----------------------------------------------------------------------------


def test_baro_noise_drift_and_temperature() -> None:
    params = replace(BaroParams(), pressure_bias_sigma=0.0, pressure_drift_density=0.0,
                     temperature_bias_sigma_k=0.0)
    model = BaroModel(params, stream(31))
    period = model.period_us
    assert period == 20_000
    samples = [model.sample(k * period, 95_000.0, 10.0) for k in range(10_000)]
    pressure = np.array([s.pressure_pa for s in samples])
    temperature = np.array([s.temperature_c for s in samples])
    assert params.pressure_noise_std == pytest.approx(1.2, rel=1e-3)
    assert pressure.std() == pytest.approx(1.2, rel=0.04)
    assert pressure.mean() == pytest.approx(95_000.0, abs=0.06)
    assert temperature.std() == pytest.approx(0.01, rel=0.04)


def test_baro_drift_variance() -> None:
    params = BaroParams(pressure_noise_density=0.0, pressure_bias_sigma=0.0,
                        pressure_drift_density=0.2, temperature_noise_std_k=0.0,
                        temperature_bias_sigma_k=0.0)
    noise = stream(32)
    models = [BaroModel(params, noise) for _ in range(2000)]
    for t_us in (0, 50_000_000, 100_000_000):
        readings = [m.sample(t_us, 100_000.0, 15.0).pressure_pa for m in models]
    # After 100 s: std 0.2 * sqrt(100) = 2 Pa. 2000 samples: 3.2 % sd of the variance.
    assert np.var(readings) == pytest.approx(0.2**2 * 100.0, rel=0.14)


def test_baro_rejects_bad_input() -> None:
    model = BaroModel(BaroParams(), stream())
    with pytest.raises(ValueError, match="pressure_pa"):
        model.sample(0, -5.0, 15.0)
    with pytest.raises(ValueError, match="pressure_pa"):
        model.sample(0, math.nan, 15.0)
    with pytest.raises(ValueError, match="temperature_c"):
        model.sample(0, 100_000.0, -300.0)
    with pytest.raises(ValueError, match="BaroParams"):
        BaroParams(pressure_drift_density=-0.1)


# --- power meter -------------------------------------------------------------------------


def test_power_meter_scale_error_and_noise() -> None:
    params = PowerMeterParams()
    noise = stream(41)
    models = [PowerMeterModel(params, noise) for _ in range(2000)]
    scales = np.array([m.voltage_scale for m in models])
    assert (scales - 1.0).std() == pytest.approx(0.01, rel=0.07)
    assert np.array([m.current_scale for m in models]).std() == pytest.approx(0.02, rel=0.07)

    quiet = replace(params, voltage_bias_sigma=0.0, voltage_drift_density=0.0,
                    current_bias_sigma=0.0, current_drift_density=0.0)
    model = PowerMeterModel(quiet, stream(42))
    samples = [model.sample(k * model.period_us, 16.0, 30.0) for k in range(10_000)]
    voltage = np.array([s.voltage_v for s in samples])
    current = np.array([s.current_a for s in samples])
    assert voltage.std() == pytest.approx(0.02, rel=0.04)
    assert current.std() == pytest.approx(0.2, rel=0.04)
    assert voltage.mean() == pytest.approx(16.0 * model.voltage_scale, abs=0.001)
    assert current.mean() == pytest.approx(30.0 * model.current_scale, abs=0.01)


def test_power_meter_ideal_and_bad_input() -> None:
    ideal = PowerMeterParams(
        voltage_noise_density=0.0, voltage_scale_sigma=0.0, voltage_bias_sigma=0.0,
        voltage_drift_density=0.0, current_noise_density=0.0, current_scale_sigma=0.0,
        current_bias_sigma=0.0, current_drift_density=0.0,
    )
    model = PowerMeterModel(ideal, stream())
    assert model.sample(0, 12.6, 4.5) == PowerSample(0, 12.6, 4.5)
    assert model.period_us == 100_000
    with pytest.raises(ValueError, match="voltage_v"):
        model.sample(100_000, -1.0, 0.0)
    with pytest.raises(ValueError, match="current_a"):
        model.sample(100_000, 12.0, math.nan)
    with pytest.raises(ValueError, match="rate_hz"):
        PowerMeterParams(rate_hz=-1.0)


# --- GPS ------------------------------------------------------------------------------------


def test_gps_ideal_fix_at_home_and_offsets() -> None:
    params = GpsParams(horizontal_sigma_m=0.0, vertical_sigma_m=0.0, velocity_sigma_mps=0.0)
    model = GpsModel(params, stream(), DEFAULT_HOME)
    fix = model.sample(0, ZERO, (1.0, 2.0, 3.0))
    assert (fix.lat_deg, fix.lon_deg, fix.alt_msl_m) == pytest.approx((52.4030, 16.9510, 60.0))
    assert fix.vel_ned == (1.0, -2.0, -3.0)
    assert fix.fix_type == FIX_3D and fix.num_sats == 12
    assert (fix.h_acc_m, fix.v_acc_m, fix.s_acc_mps) == (0.0, 0.0, 0.0)
    # 100 m north, 50 m west, 20 m up.
    fix = model.sample(200_000, (100.0, 50.0, 20.0), ZERO)
    assert fix.lat_deg > DEFAULT_HOME.lat_deg and fix.lon_deg < DEFAULT_HOME.lon_deg
    assert fix.alt_msl_m == pytest.approx(80.0)
    assert geodetic_to_nwu(DEFAULT_HOME, fix.lat_deg, fix.lon_deg, fix.alt_msl_m) == (
        pytest.approx((100.0, 50.0, 20.0), abs=1e-6)
    )


def test_gps_errors_are_gauss_markov_and_match_reported_accuracy() -> None:
    params = GpsParams(rate_hz=10.0, position_tau_s=1.0)
    home = Home(-33.9, 151.2, 5.0)
    model = GpsModel(params, stream(51), home)
    n = 20_000
    errors = np.empty((n, 3))
    velocity = np.empty((n, 3))
    for k in range(n):
        fix = model.sample(k * model.period_us, (10.0, -20.0, 5.0), (3.0, 0.0, -1.0))
        errors[k] = geodetic_to_nwu(home, fix.lat_deg, fix.lon_deg, fix.alt_msl_m)
        velocity[k] = fix.vel_ned
    errors -= (10.0, -20.0, 5.0)  # NWU error
    # 2000 correlation times: about 1000 independent values, 2.2 % sd of the std.
    assert errors[:, 0].std() == pytest.approx(fix.h_acc_m, rel=0.10)
    assert errors[:, 1].std() == pytest.approx(fix.h_acc_m, rel=0.10)
    assert errors[:, 2].std() == pytest.approx(fix.v_acc_m, rel=0.10)
    # Lag-one-tau autocorrelation exp(-1) = 0.368 (10 fixes at 10 Hz).
    north = errors[:, 0] - errors[:, 0].mean()
    lag = 10
    rho = float(np.dot(north[:-lag], north[lag:]) / np.dot(north, north))
    assert rho == pytest.approx(math.exp(-1.0), abs=0.06)
    # Velocity: white noise of s_acc per NED axis (20 000 samples: 0.5 % sd).
    velocity -= (3.0, 0.0, 1.0)
    for axis in range(3):
        assert velocity[:, axis].std() == pytest.approx(fix.s_acc_mps, rel=0.03)
    lag_one = float(np.corrcoef(velocity[:-1, 0], velocity[1:, 0])[0, 1])
    assert abs(lag_one) < 0.03


def test_gps_turn_on_error_spread() -> None:
    noise = stream(52)
    models = [GpsModel(GpsParams(), noise) for _ in range(3000)]
    errors = np.array([m.position_error_ned for m in models])
    assert errors[:, :2].std() == pytest.approx(0.5, rel=0.05)
    assert errors[:, 2].std() == pytest.approx(1.0, rel=0.06)


@pytest.mark.parametrize("rate", [0.5, 11.0, math.nan])
def test_gps_rate_range(rate: float) -> None:
    with pytest.raises(ValueError, match="rate_hz"):
        GpsParams(rate_hz=rate)


def test_gps_rejects_bad_input() -> None:
    model = GpsModel(GpsParams(), stream())
    with pytest.raises(ValueError, match="finite"):
        model.sample(0, (math.nan, 0.0, 0.0), ZERO)
    with pytest.raises(ValueError, match="num_sats"):
        GpsParams(num_sats=2)
    assert GpsParams().rate_hz == 5.0 and model.period_us == 200_000


# --- magnetometer -------------------------------------------------------------------------


def test_mag_level_north_points_north_and_down() -> None:
    model = MagModel(MAG_IDEAL, stream())
    field = model.sample(0, ZERO).field_gauss
    north, east, down = MAG_IDEAL.earth_field_ned
    assert field == pytest.approx((north, east, down), abs=1e-12)
    assert field[0] > 0.0 and field[2] > 0.0 and field[2] > field[0]
    assert math.hypot(*field) == pytest.approx(0.50)
    assert math.degrees(math.atan2(field[2], math.hypot(field[0], field[1]))) == (
        pytest.approx(67.5)
    )
    assert math.degrees(math.atan2(east, north)) == pytest.approx(6.5)


def test_mag_heading_east_and_rolled() -> None:
    model = MagModel(MAG_IDEAL, stream())
    north, east, down = MAG_IDEAL.earth_field_ned
    # Facing east: yaw_NED = +90 deg is psi_paper = -90 deg. Body x = east, body y = south.
    field = model.sample(0, (0.0, 0.0, math.radians(-90.0))).field_gauss
    assert field == pytest.approx((east, -north, down), abs=1e-12)
    # Facing north, rolled right 90 deg: body y points down, body z points west.
    field = model.sample(10_000, (math.radians(90.0), 0.0, 0.0)).field_gauss
    assert field == pytest.approx((north, down, -east), abs=1e-12)


def test_mag_hard_iron_and_noise() -> None:
    params = replace(MAG_IDEAL, hard_iron_gauss=(0.05, -0.02, 0.01), noise_density=0.0002)
    model = MagModel(params, stream(61))
    fields = np.array([model.sample(k * model.period_us, ZERO).field_gauss
                       for k in range(10_000)])
    expected = np.array(MAG_IDEAL.earth_field_ned) + (0.05, -0.02, 0.01)
    assert fields.mean(axis=0) == pytest.approx(expected, abs=1e-4)
    assert fields.std(axis=0) == pytest.approx([0.002] * 3, rel=0.04)
    assert model.rate_hz == 100.0 and model.period_us == 10_000


def test_mag_rejects_bad_input(refused) -> None:
    model = MagModel(MagParams(), stream())
    with pytest.raises(ValueError, match="finite"):
        model.sample(0, (0.0, math.nan, 0.0))
    with pytest.raises(ValueError, match="inclination"):
        MagParams(inclination_deg=95.0)
    with refused("hard_iron"):
        MagParams(hard_iron_gauss=(0.0, 0.0))  # type: ignore[arg-type]


# --- reproducibility ------------------------------------------------------------------------


def run_all(seed: int) -> list:
    noise = GaussianStream(np.random.default_rng(seed))
    imu = ImuModel(ImuParams(), noise)
    baro = BaroModel(BaroParams(), noise)
    power = PowerMeterModel(PowerMeterParams(), noise)
    gps = GpsModel(GpsParams(), noise)
    mag = MagModel(MagParams(), noise)
    out = []
    for k in range(2000):
        t_us = k * 1000
        out.append(imu.sample(t_us, REST_LEVEL_FLU, (0.01, 0.0, 0.02), 20.0))
        if k % 20 == 0:
            out.append(baro.sample(t_us, 101_000.0, 18.0))
        if k % 100 == 0:
            out.append(power.sample(t_us, 16.2, 12.0))
        if k % 200 == 0:
            out.append(gps.sample(t_us, (k * 0.01, 0.0, 2.0), (10.0, 0.0, 0.0)))
        if k % 10 == 0:
            out.append(mag.sample(t_us, (0.1, -0.05, 1.0)))
    return out


def test_same_seed_same_samples_other_seed_differs() -> None:
    first = run_all(1234)
    assert run_all(1234) == first
    other = run_all(1235)
    assert len(other) == len(first) and other != first
