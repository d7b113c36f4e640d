"""Drivers end to end over the default board: feed samples, read them back in SI."""

from __future__ import annotations

import math

import numpy as np
import pytest

from firmware_emul.drivers.baro import Barometer, Ms5611Backend, Ms5611Settings
from firmware_emul.drivers.imu import InertialSensor, Mpu6000Backend, Mpu6000Settings
from firmware_emul.drivers.sensors import build_default_sensors
from firmware_emul.hal.board import Board, BoardConfig
from sitl.samples import BaroSample, GpsSample, ImuSample, MagSample, PowerSample, SensorFrame

G = 9.80665
GYRO_LSB_RAD = math.radians(1.0 / 16.4)  # 2000 dps range
ACCEL_LSB = G / 2048.0  # 16 g range


def _frames(n: int, rng: np.random.Generator, gps_every: int = 100):
    """500 Hz frames of two 1 kHz IMU samples, with baro/power/mag every frame."""
    for k in range(1, n + 1):
        t = 2000 * k
        gyro = rng.uniform(-3.0, 3.0, (2, 3))
        accel = rng.uniform(-30.0, 30.0, (2, 3))
        imu = tuple(ImuSample(t - 1000 + 1000 * i, tuple(map(float, gyro[i])),
                              tuple(map(float, accel[i])), 30.0 + 0.01 * k) for i in range(2))
        gps = None
        if k % gps_every == 0:
            gps = GpsSample(t, 52.0 + 1e-6 * k, 21.0, 100.0 + 0.01 * k, (1.0, -0.5, 0.25), 3,
                            12, 0.9, 1.5, 0.3)
        yield SensorFrame(k, t, imu, BaroSample(t, 90000.0 + k, 15.0 + 0.01 * k),
                          PowerSample(t, 16.0 - 0.001 * k, 10.0 + 0.01 * k), gps,
                          MagSample(t, (0.21, -0.05, 0.42)))


def test_default_board_end_to_end() -> None:
    board = Board()
    sensors = build_default_sensors(board)
    results = sensors.probe_all()
    assert all(results[name].ok for name in ("IMU", "Baro", "Battery", "Compass"))
    assert not results["GPS"].ok  # detected by its data, later
    sensors.start()
    rng = np.random.default_rng(42)
    fed: list[ImuSample] = []
    got: list[ImuSample] = []
    last = None
    for frame in _frames(500, rng):
        board.step(frame)
        fed.extend(frame.imu)
        got.extend(sensors.imu.read())
        last = frame
    assert len(got) == len(fed) == 1000
    for f, g in zip(fed, got, strict=True):
        assert g.t_us == f.t_us
        for a, b in zip(f.gyro, g.gyro, strict=True):
            assert abs(a - b) <= 0.5 * GYRO_LSB_RAD + 1e-12
        for a, b in zip(f.accel, g.accel, strict=True):
            assert abs(a - b) <= 0.5 * ACCEL_LSB + 1e-12
        assert abs(f.temperature_c - g.temperature_c) <= 0.5 / 340.0 + 1e-9
    assert last is not None
    baro = sensors.baro.latest()
    assert baro is not None and last.baro is not None
    assert baro.t_us >= last.t_us - 20_000
    # the reading is at most one conversion pair old: pressure rises 1 Pa per frame
    assert abs(baro.pressure_pa - last.baro.pressure_pa) <= 10.0
    assert abs(baro.temperature_c - last.baro.temperature_c) <= 0.1
    power = sensors.battery.latest()
    assert power is not None and last.power is not None
    assert abs(power.voltage_v - last.power.voltage_v) <= 0.1 + 0.000625
    assert abs(power.current_a - last.power.current_a) <= 0.6
    mag = sensors.compass.latest()
    assert mag is not None
    for a, b in zip(mag.field_gauss, (0.21, -0.05, 0.42), strict=True):
        assert abs(a - b) <= 0.5 / 1090.0 + 1e-12
    gps = sensors.gps.latest()
    assert gps is not None and gps.fix_type == 3 and gps.num_sats == 12
    assert gps.lat_deg == pytest.approx(52.0 + 1e-6 * 500, abs=1e-7)
    assert gps.alt_msl_m == pytest.approx(105.0, abs=1e-3)
    assert gps.vel_ned == (1.0, -0.5, 0.25)
    for sensor in sensors.all():
        health = sensor.health()
        assert health.healthy, health
        assert health.error_count == 0, health
    assert board.scheduler.overruns == 0


@pytest.mark.parametrize("chip, name, reason", [
    ("mpu6000", "IMU", "IMU: WHO_AM_I 0x00 != 0x68 on CS 0"),
    ("ms5611", "Baro", "Baro: PROM reads all 0x0000 on CS 1"),
    ("ina226", "Battery", "Battery: i2c0: no ACK from I2C address 0x40 at I2C address 0x40"),
    ("hmc5883l", "Compass", "Compass: i2c0: no ACK from I2C address 0x1E at I2C address 0x1E"),
])
def test_missing_chip_fails_its_probe(chip: str, name: str, reason: str) -> None:
    board = Board(BoardConfig(omit=frozenset({chip})))
    sensors = build_default_sensors(board)
    results = sensors.probe_all()
    assert results[name] == type(results[name])(False, reason)
    assert all(r.ok for n, r in results.items() if n not in (name, "GPS"))
    sensors.start()
    for frame in _frames(50, np.random.default_rng(1)):
        board.step(frame)
    assert not getattr(sensors, {"IMU": "imu", "Baro": "baro", "Battery": "battery",
                                 "Compass": "compass"}[name]).health().healthy


def test_imu_at_the_wrong_chip_select_and_floating_high() -> None:
    board = Board(BoardConfig(spi_floating_miso=0xFF))
    result = InertialSensor(Mpu6000Backend(board.spi.device(3))).probe()
    assert not result and result.reason == "IMU: WHO_AM_I 0xFF != 0x68 on CS 3"
    # the barometer's chip select answers too, but with the wrong identity
    result = InertialSensor(Mpu6000Backend(board.spi.device(1))).probe()
    assert not result and result.reason == "IMU: WHO_AM_I 0x00 != 0x68 on CS 1"


def test_imu_without_read_flag_sees_nothing() -> None:
    board = Board()
    dev = board.spi.device(0)
    # without set_read_flag(0x80) the address byte is a write: nothing comes back
    assert dev.read_registers(0x75, 1) == b"\x00"


def test_gps_missing_receiver_stays_unhealthy() -> None:
    board = Board(BoardConfig(omit=frozenset({"ublox"})))
    sensors = build_default_sensors(board)
    sensors.start()
    for frame in _frames(200, np.random.default_rng(2), gps_every=10):
        board.step(frame)
    health = sensors.gps.health()
    assert not health.healthy and health.probe is not None
    assert health.probe.reason == "GPS: no UBX frame received on uart0"


def test_imu_fifo_overflow_is_counted_and_recovered() -> None:
    board = Board()
    imu = InertialSensor(Mpu6000Backend(board.spi.device(0)))
    assert imu.probe()
    rng = np.random.default_rng(3)
    frames = list(_frames(60, rng))
    for frame in frames[:50]:  # 100 samples * 14 bytes without reading: overflow
        board.feed(frame)
    board.clock.advance_to(frames[49].t_us)
    imu.update()
    health = imu.health()
    assert health.error_count == 1 and "FIFO overflow" in health.last_error
    for frame in frames[50:]:
        board.feed(frame)
        board.clock.advance_to(frame.t_us)
        imu.update()
    assert len(imu.read()) == 20


def test_baro_settings_and_early_tick() -> None:
    with pytest.raises(ValueError, match="shorter than"):
        Ms5611Settings(osr=4096, period_us=5000)
    board = Board()
    baro = Barometer(Ms5611Backend(board.spi.device(1), Ms5611Settings(osr=1024,
                                                                        period_us=2500)))
    assert baro.probe()
    board.ms5611.feed(BaroSample(0, 100000.0, 20.0))  # type: ignore[union-attr]
    for t in range(1000, 20001, 1000):  # ticks faster than the conversions: never a 0 read
        board.clock.advance_to(t)
        baro.update()
    assert baro.health().error_count == 0
    sample = baro.latest()
    assert sample is not None and abs(sample.pressure_pa - 100000.0) < 0.05
    with pytest.raises(ValueError, match="gyro range"):
        Mpu6000Settings(gyro_range_dps=300)


@pytest.mark.parametrize("phase", range(10))
def test_baro_delivers_the_fed_pressures_without_adding_noise(phase: int) -> None:
    """The MS5611 driver on the board, fed 50 Hz samples with the physics' noise (pressure
    1.2 Pa, temperature 0.01 K, at 14 degC so the second order is active) in 2 ms frames, at
    every phase of the feed against the driver's 10 ms D2 / D1 ticks: every delivered
    pressure is the newest fed one to the 24-bit code resolution (0.02 Pa), and the delivered
    spread is the fed one. (When the chip encoded each D1 with its own sample's temperature,
    the phases where the driver's D2 and D1 came from different samples gave 3.09 Pa for a
    fed 1.16 Pa: the temperature noise reached the pressure at about 200 Pa/K.)"""
    board = Board()
    baro = Barometer(Ms5611Backend(board.spi.device(1)))
    assert baro.probe()
    baro.start()
    rng = np.random.default_rng(11)
    n = 500
    pressures = 100610.0 + 1.2 * rng.standard_normal(n + 1)
    temperatures = 14.3 + 0.01 * rng.standard_normal(n + 1)
    fed = [BaroSample(0, float(pressures[0]), float(temperatures[0]))]
    board.ms5611.feed(fed[0])  # type: ignore[union-attr]
    got: list[BaroSample] = []
    for k in range(1, 10 * n):  # 2 ms frames, a baro sample every 10th, at the given phase
        t = 2000 * k
        sample = None
        if k % 10 == phase:
            sample = BaroSample(t, float(pressures[len(fed)]), float(temperatures[len(fed)]))
            fed.append(sample)
        board.step(SensorFrame(k, t, (), sample))
        got.extend(baro.read())
    assert baro.health().error_count == 0
    assert len(got) >= n - 2
    fed_p = np.array([s.pressure_pa for s in fed])
    fed_t = [s.t_us for s in fed]
    for g in got:
        # the sample latched by the D1 conversion: the newest fed by the read
        latest = fed_p[np.searchsorted(fed_t, g.t_us, side="right") - 1]
        assert abs(g.pressure_pa - latest) < 0.02, (g, latest)
    got_p = np.array([s.pressure_pa for s in got])
    assert np.std(got_p) == pytest.approx(np.std(fed_p), rel=0.03)
