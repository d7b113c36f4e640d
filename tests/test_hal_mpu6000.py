"""MPU-6000 register model: identity, reset, sleep, ranges, quantisation, FIFO."""

from __future__ import annotations

import math
import struct

import numpy as np
import pytest

from firmware_emul.hal.devices import mpu6000 as m
from sitl.samples import ImuSample

G = m.STANDARD_GRAVITY


def _read(chip: m.Mpu6000, reg: int, n: int) -> bytes:
    return chip.spi_transfer(bytes((reg | 0x80,)), n)


def _write(chip: m.Mpu6000, reg: int, value: int) -> None:
    chip.spi_transfer(bytes((reg, value)), 0)


def _awake(gyro_fs: int = 3, accel_fs: int = 3) -> m.Mpu6000:
    chip = m.Mpu6000()
    _write(chip, m.REG_PWR_MGMT_1, 0x03)
    _write(chip, m.REG_CONFIG, 1)
    _write(chip, m.REG_GYRO_CONFIG, gyro_fs << 3)
    _write(chip, m.REG_ACCEL_CONFIG, accel_fs << 3)
    return chip


def _sample(t: int, gyro=(0.0, 0.0, 0.0), accel=(0.0, 0.0, -G), temp=25.0) -> ImuSample:
    return ImuSample(t, gyro, accel, temp)


def _outputs(chip: m.Mpu6000) -> tuple[int, ...]:
    return struct.unpack(">7h", _read(chip, m.REG_ACCEL_XOUT_H, 14))


def test_who_am_i_and_reset_values() -> None:
    chip = m.Mpu6000()
    assert _read(chip, m.REG_WHO_AM_I, 1) == b"\x68"
    assert _read(chip, m.REG_PWR_MGMT_1, 1) == b"\x40"  # powers up asleep
    assert _read(chip, 0x01, 1) == b"\x00"  # unmodelled register reads 0


def test_asleep_gives_no_data_until_woken() -> None:
    chip = m.Mpu6000()
    chip.feed(_sample(1000, accel=(1.0, 2.0, 3.0)))
    assert _outputs(chip) == (0,) * 7
    assert _read(chip, m.REG_INT_STATUS, 1) == b"\x00"
    _write(chip, m.REG_PWR_MGMT_1, 0x03)
    chip.feed(_sample(2000, accel=(1.0, 2.0, 3.0)))
    assert _outputs(chip)[:3] == (round(16384 / G), round(32768 / G), round(49152 / G))
    assert _read(chip, m.REG_INT_STATUS, 1) == b"\x01"  # DATA_RDY, cleared by the read
    assert _read(chip, m.REG_INT_STATUS, 1) == b"\x00"


def test_device_reset_restores_defaults_and_sleeps() -> None:
    chip = _awake(1, 1)
    _write(chip, m.REG_USER_CTRL, m.USER_CTRL_FIFO_EN)
    _write(chip, m.REG_FIFO_EN, 0x78)
    chip.feed(_sample(1000))
    assert chip.fifo
    _write(chip, m.REG_PWR_MGMT_1, 0x80)
    assert _read(chip, m.REG_PWR_MGMT_1, 1) == b"\x40"
    assert _read(chip, m.REG_GYRO_CONFIG, 2) == b"\x00\x00"
    assert _read(chip, m.REG_FIFO_COUNT_H, 2) == b"\x00\x00"


@pytest.mark.parametrize("fs, lsb", list(enumerate(m.GYRO_LSB_PER_DPS)))
def test_gyro_range_quantisation_and_saturation(fs: int, lsb: float) -> None:
    chip = _awake(gyro_fs=fs)
    full_scale_rad = 32767 / lsb * math.pi / 180.0
    rng = np.random.default_rng(fs)
    for t, rate in enumerate(rng.uniform(-0.99, 0.99, 50) * full_scale_rad):
        chip.feed(_sample(t, gyro=(float(rate), -float(rate), 0.0)))
        gx, gy = _outputs(chip)[4:6]
        lsb_rad = math.pi / 180.0 / lsb
        assert abs(gx * lsb_rad - rate) <= 0.5 * lsb_rad + 1e-12
        assert abs(gy * lsb_rad + rate) <= 0.5 * lsb_rad + 1e-12
    chip.feed(_sample(99, gyro=(2.0 * full_scale_rad, -2.0 * full_scale_rad, 0.0)))
    assert _outputs(chip)[4:6] == (32767, -32768)


@pytest.mark.parametrize("afs, lsb", list(enumerate(m.ACCEL_LSB_PER_G)))
def test_accel_range_quantisation_and_saturation(afs: int, lsb: float) -> None:
    chip = _awake(accel_fs=afs)
    full_scale = 32767 / lsb * G
    for t, a in enumerate(np.linspace(-0.99, 0.99, 41) * full_scale):
        chip.feed(_sample(t, accel=(float(a), 0.0, -G)))
        assert abs(_outputs(chip)[0] * G / lsb - a) <= 0.5 * G / lsb + 1e-12
    chip.feed(_sample(99, accel=(3.0 * full_scale, -3.0 * full_scale, 0.0)))
    assert _outputs(chip)[:2] == (32767, -32768)


def test_temperature_formula() -> None:
    chip = _awake()
    chip.feed(_sample(1, temp=50.0))
    assert _outputs(chip)[3] == round((50.0 - 36.53) * 340)


def test_fifo_order_count_and_frame_size() -> None:
    chip = _awake(3, 3)
    _write(chip, m.REG_USER_CTRL, m.USER_CTRL_FIFO_EN)
    _write(chip, m.REG_FIFO_EN, 0xF8)  # accel, temp, gyro: 14 bytes
    assert chip.fifo_frame_bytes == 14
    samples = [_sample(i, gyro=(0.01 * i, 0.0, 0.0), accel=(0.1 * i, 0.0, -G)) for i in range(5)]
    for s in samples:
        chip.feed(s)
    count = struct.unpack(">H", _read(chip, m.REG_FIFO_COUNT_H, 2))[0]
    assert count == 70
    data = _read(chip, m.REG_FIFO_R_W, count)
    frames = [struct.unpack_from(">7h", data, 14 * i) for i in range(5)]
    assert [f[0] for f in frames] == [round(0.1 * i * 2048 / G) for i in range(5)]
    assert [f[4] for f in frames] == [round(0.01 * i * 16.4 * 180 / math.pi) for i in range(5)]
    assert _read(chip, m.REG_FIFO_COUNT_H, 2) == b"\x00\x00"
    _write(chip, m.REG_FIFO_EN, 0x78)  # no temperature: 12 bytes
    chip.feed(samples[0])
    assert _read(chip, m.REG_FIFO_COUNT_L, 1) == b"\x0c"
    # reading an empty FIFO repeats the last byte read
    last = _read(chip, m.REG_FIFO_R_W, 12)[-1]
    assert _read(chip, m.REG_FIFO_R_W, 2) == bytes((last, last))


def test_fifo_overflow_sets_flag_and_keeps_newest_bytes() -> None:
    chip = _awake()
    _write(chip, m.REG_USER_CTRL, m.USER_CTRL_FIFO_EN)
    _write(chip, m.REG_FIFO_EN, 0xF8)
    for i in range(80):  # 80 * 14 = 1120 bytes > 1024
        chip.feed(_sample(i, accel=(0.001 * i, 0.0, -G)))
    assert struct.unpack(">H", _read(chip, m.REG_FIFO_COUNT_H, 2))[0] == 1024
    assert _read(chip, m.REG_INT_STATUS, 1)[0] & m.INT_FIFO_OFLOW
    assert chip.fifo_overflows > 0
    tail = _read(chip, m.REG_FIFO_R_W, 1024)[-14:]
    assert struct.unpack(">7h", tail)[0] == round(0.079 * 2048 / G)


def test_fifo_reset_needs_fifo_en_clear() -> None:
    chip = _awake()
    _write(chip, m.REG_USER_CTRL, m.USER_CTRL_FIFO_EN)
    _write(chip, m.REG_FIFO_EN, 0x78)
    chip.feed(_sample(1))
    _write(chip, m.REG_USER_CTRL, m.USER_CTRL_FIFO_EN | m.USER_CTRL_FIFO_RESET)
    assert len(chip.fifo) == 12  # ignored while FIFO_EN = 1, as the register map says
    _write(chip, m.REG_USER_CTRL, m.USER_CTRL_FIFO_RESET)
    assert len(chip.fifo) == 0
    assert _read(chip, m.REG_USER_CTRL, 1) == b"\x00"  # the reset bit self-clears


def test_sample_rate_divider_decimates() -> None:
    chip = _awake()
    _write(chip, m.REG_SMPLRT_DIV, 3)  # 1 kHz / 4
    _write(chip, m.REG_USER_CTRL, m.USER_CTRL_FIFO_EN)
    _write(chip, m.REG_FIFO_EN, 0x78)
    for i in range(40):
        chip.feed(_sample(i))
    assert len(chip.fifo) == 10 * 12


def test_nan_sample_is_a_clear_error() -> None:
    chip = _awake()
    with pytest.raises(ValueError, match="MPU-6000: sample has a non-finite"):
        chip.feed(_sample(1, gyro=(math.nan, 0.0, 0.0)))
