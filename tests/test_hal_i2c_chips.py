"""INA226 power monitor and HMC5883L magnetometer register models."""

from __future__ import annotations

import struct

import pytest

from firmware_emul.hal.devices import hmc5883l as hmc
from firmware_emul.hal.devices import ina226 as ina
from sitl.samples import MagSample, PowerSample


def _ina_read(chip: ina.Ina226, reg: int) -> int:
    chip.i2c_write(bytes((reg,)))
    return int.from_bytes(chip.i2c_read(2), "big")


def _ina_write(chip: ina.Ina226, reg: int, value: int) -> None:
    chip.i2c_write(bytes((reg, value >> 8, value & 0xFF)))


def test_ina226_ids_and_reset_values() -> None:
    chip = ina.Ina226()
    assert _ina_read(chip, 0xFE) == 0x5449
    assert _ina_read(chip, 0xFF) == 0x2260
    assert _ina_read(chip, 0x00) == 0x4127


def test_ina226_values_and_calibration() -> None:
    chip = ina.Ina226(shunt_ohm=0.0005)
    chip.feed(PowerSample(0, 16.8, 20.0))
    assert _ina_read(chip, ina.REG_CURRENT) == 0  # not calibrated yet
    assert _ina_read(chip, ina.REG_SHUNT_VOLTAGE) == round(20.0 * 0.0005 / 2.5e-6)
    current_lsb = 0.005
    cal = int(0.00512 / (current_lsb * 0.0005))
    _ina_write(chip, ina.REG_CALIBRATION, cal)
    chip.feed(PowerSample(0, 16.8, 20.0))
    bus = _ina_read(chip, ina.REG_BUS_VOLTAGE)
    assert abs(bus * 1.25e-3 - 16.8) <= 0.5 * 1.25e-3
    assert _ina_read(chip, ina.REG_CURRENT) * current_lsb == pytest.approx(20.0, abs=0.005)
    assert _ina_read(chip, ina.REG_POWER) * 25 * current_lsb == pytest.approx(336.0, rel=0.01)
    chip.feed(PowerSample(0, 12.0, -3.0))  # charging: negative current
    raw = _ina_read(chip, ina.REG_CURRENT)
    assert (raw - 0x10000) * current_lsb == pytest.approx(-3.0, abs=0.005)
    chip.feed(PowerSample(0, 60.0, 500.0))  # saturation of both ADCs
    assert _ina_read(chip, ina.REG_BUS_VOLTAGE) == 0x7FFF
    assert _ina_read(chip, ina.REG_SHUNT_VOLTAGE) == 0x7FFF


def test_ina226_power_down_and_cvrf() -> None:
    chip = ina.Ina226()
    _ina_write(chip, ina.REG_CONFIG, 0x4120)  # mode 0: power-down
    chip.feed(PowerSample(0, 16.0, 1.0))
    assert _ina_read(chip, ina.REG_BUS_VOLTAGE) == 0
    _ina_write(chip, ina.REG_CONFIG, 0x4123)  # triggered shunt + bus: one conversion
    chip.feed(PowerSample(0, 16.0, 1.0))
    chip.feed(PowerSample(0, 10.0, 1.0))
    assert _ina_read(chip, ina.REG_BUS_VOLTAGE) == round(16.0 / 1.25e-3)
    assert _ina_read(chip, ina.REG_MASK_ENABLE) & ina.MASK_CVRF
    assert not _ina_read(chip, ina.REG_MASK_ENABLE) & ina.MASK_CVRF  # cleared by the read
    _ina_write(chip, ina.REG_CONFIG, 0x8000)
    assert _ina_read(chip, ina.REG_CONFIG) == 0x4127
    with pytest.raises(ValueError, match="shunt"):
        ina.Ina226(shunt_ohm=0.0)


def _hmc_read(chip: hmc.Hmc5883l, reg: int, n: int) -> bytes:
    chip.i2c_write(bytes((reg,)))
    return chip.i2c_read(n)


def test_hmc5883l_identification_and_defaults() -> None:
    chip = hmc.Hmc5883l()
    assert _hmc_read(chip, 0x0A, 3) == b"H43"
    assert _hmc_read(chip, 0x00, 3) == b"\x10\x20\x01"


def test_hmc5883l_data_order_is_x_z_y_and_gain() -> None:
    chip = hmc.Hmc5883l()
    chip.i2c_write(b"\x02\x00")  # continuous
    chip.feed(MagSample(0, (0.25, -0.125, 0.5)))
    assert _hmc_read(chip, 0x09, 1)[0] & 1
    x, z, y = struct.unpack(">3h", _hmc_read(chip, 0x03, 6))
    assert (x, y, z) == (round(0.25 * 1090), round(-0.125 * 1090), round(0.5 * 1090))
    assert not _hmc_read(chip, 0x09, 1)[0] & 1  # RDY cleared by reading data
    chip.i2c_write(bytes((0x01, 7 << 5)))  # gain 230 LSB/gauss
    chip.feed(MagSample(1, (5.0, 9.0, -1.0)))
    x, z, y = struct.unpack(">3h", _hmc_read(chip, 0x03, 6))
    assert (x, y, z) == (1150, -4096, -230)  # Y overflows at 2048 LSB


def test_hmc5883l_single_then_idle() -> None:
    chip = hmc.Hmc5883l()  # powers up in single mode
    chip.feed(MagSample(0, (0.1, 0.0, 0.0)))
    assert _hmc_read(chip, 0x02, 1)[0] & 3 == hmc.MODE_IDLE
    first = _hmc_read(chip, 0x03, 2)
    chip.feed(MagSample(1, (0.2, 0.0, 0.0)))  # idle: no new data
    assert _hmc_read(chip, 0x03, 2) == first
    assert not _hmc_read(chip, 0x09, 1)[0] & 1
    chip.i2c_write(b"\x02\x01")  # another single measurement
    chip.feed(MagSample(2, (0.2, 0.0, 0.0)))
    assert struct.unpack(">h", _hmc_read(chip, 0x03, 2))[0] == 218
    with pytest.raises(ValueError, match="non-finite"):
        chip.i2c_write(b"\x02\x00")
        chip.feed(MagSample(3, (float("inf"), 0.0, 0.0)))
