"""MS5611 model: PROM and CRC-4, ADC timing, compensation round trip over the grid."""

from __future__ import annotations

import numpy as np
import pytest

from firmware_emul.drivers.baro import compensate, prom_crc4
from firmware_emul.hal.clock import SimClock
from firmware_emul.hal.devices import ms5611 as ms
from sitl.samples import BaroSample


def _cmd(chip: ms.Ms5611, cmd: int, n: int = 0) -> bytes:
    return chip.spi_transfer(bytes((cmd,)), n)


def _prom(chip: ms.Ms5611) -> list[int]:
    return [int.from_bytes(_cmd(chip, 0xA0 + 2 * k, 2), "big") for k in range(8)]


def _convert(chip: ms.Ms5611, clock: SimClock, cmd: int) -> int:
    """One OSR 4096 conversion, waited for and read."""
    _cmd(chip, cmd)
    clock.advance_to(clock.now_us() + ms.CONVERSION_TIME_US[4096])
    return int.from_bytes(_cmd(chip, ms.CMD_ADC_READ, 3), "big")


def test_prom_needs_reset_and_carries_a_valid_crc() -> None:
    chip = ms.Ms5611(SimClock())
    assert _prom(chip) == [0] * 8
    _cmd(chip, ms.CMD_RESET)
    prom = _prom(chip)
    cal = ms.Ms5611Calibration()
    assert prom[1:7] == [cal.c1, cal.c2, cal.c3, cal.c4, cal.c5, cal.c6]
    assert prom[7] & 0xF == ms.crc4(prom) == prom_crc4(prom)
    corrupted = list(prom)
    corrupted[3] ^= 0x0100
    assert prom_crc4(corrupted) != prom[7] & 0xF


def test_datasheet_example_values() -> None:
    # datasheet typical example: D1 = 9085466, D2 = 8569150 -> 20.07 degC, 1000.09 mbar
    prom = ms.Ms5611Calibration().prom()
    pressure, temperature = compensate(9085466, 8569150, prom)
    assert pressure == pytest.approx(100009, abs=1.0)
    assert temperature == pytest.approx(20.07, abs=0.01)


@pytest.mark.parametrize("osr", ms.OSR_VALUES)
def test_adc_read_too_early_repeated_or_unstarted_gives_zero(osr: int) -> None:
    clock = SimClock()
    chip = ms.Ms5611(clock)
    _cmd(chip, ms.CMD_RESET)
    chip.feed(BaroSample(0, 101325.0, 20.0))
    assert _cmd(chip, ms.CMD_ADC_READ, 3) == b"\x00\x00\x00"  # nothing started
    code = ms.OSR_VALUES.index(osr) * 2
    conv = ms.CONVERSION_TIME_US[osr]
    _cmd(chip, ms.CMD_CONVERT_D1 + code)
    clock.advance_to(conv - 1)
    assert _cmd(chip, ms.CMD_ADC_READ, 3) == b"\x00\x00\x00"  # too early: spoilt
    clock.advance_to(conv + 10)
    assert _cmd(chip, ms.CMD_ADC_READ, 3) == b"\x00\x00\x00"  # the spoilt result is gone
    _cmd(chip, ms.CMD_CONVERT_D2 + code)
    clock.advance_to(2 * conv + 20)
    d2 = int.from_bytes(_cmd(chip, ms.CMD_ADC_READ, 3), "big")
    assert d2 > 0
    assert _cmd(chip, ms.CMD_ADC_READ, 3) == b"\x00\x00\x00"  # read twice


def test_round_trip_over_the_operating_grid() -> None:
    """-20..60 degC x 300..1100 mbar: the datasheet algorithm gets the fed values back far
    inside the OSR 4096 resolution (0.012 mbar = 1.2 Pa, 0.002 degC)."""
    clock = SimClock()
    chip = ms.Ms5611(clock)
    _cmd(chip, ms.CMD_RESET)
    prom = _prom(chip)
    worst_p = worst_t = 0.0
    rng = np.random.default_rng(7)
    for temperature in np.linspace(-20.0, 60.0, 17):
        for pressure in np.linspace(30000.0, 110000.0, 17):
            p_in = float(pressure + rng.uniform(-50, 50))
            t_in = float(temperature + rng.uniform(-0.2, 0.2))
            chip.feed(BaroSample(clock.now_us(), p_in, t_in))
            d2, d1 = (_convert(chip, clock, cmd) for cmd in (ms.CMD_CONVERT_D2 + 8,
                                                              ms.CMD_CONVERT_D1 + 8))
            p_out, t_out = compensate(d1, d2, prom)
            worst_p = max(worst_p, abs(p_out - p_in))
            worst_t = max(worst_t, abs(t_out - t_in))
    assert worst_p < 0.05  # [Pa]
    assert worst_t < 1e-4  # [degC]


def test_bad_input() -> None:
    chip = ms.Ms5611(SimClock())
    with pytest.raises(ValueError, match="non-finite"):
        chip.feed(BaroSample(0, float("nan"), 20.0))
    with pytest.raises(ValueError, match="c3"):
        ms.Ms5611Calibration(c3=70000).prom()


def test_d1_is_encoded_with_the_temperature_of_the_last_d2() -> None:
    """A driver compensates D1 with the previous D2, taken from an earlier fed sample: it
    must get the D1 sample's pressure to the code resolution (0.02 Pa), however the fed
    temperature moved in between. (Encoded with its own sample's temperature, the pair was
    off by about 200 Pa/K of temperature change.) Before any D2 since RESET, D1 uses the
    fed temperature."""
    clock = SimClock()
    chip = ms.Ms5611(clock)
    _cmd(chip, ms.CMD_RESET)
    prom = _prom(chip)
    chip.feed(BaroSample(0, 100610.0, 14.3))
    d1 = _convert(chip, clock, ms.CMD_CONVERT_D1 + 8)
    assert d1 == ms.invert_compensation(100610.0, 14.3, prom)[0]
    d2 = _convert(chip, clock, ms.CMD_CONVERT_D2 + 8)
    rng = np.random.default_rng(5)
    worst = 0.0
    for step in range(200):
        p_in = float(100610.0 + rng.normal(0.0, 1.2))
        t_in = float(14.3 + rng.normal(0.0, 0.01) + (5.0 if step % 50 == 49 else 0.0))
        chip.feed(BaroSample(clock.now_us(), p_in, t_in))
        d1 = _convert(chip, clock, ms.CMD_CONVERT_D1 + 8)
        worst = max(worst, abs(compensate(d1, d2, prom)[0] - p_in))
        if step % 2:  # the next D2 from the same sample, as an alternating driver reads it
            d2 = _convert(chip, clock, ms.CMD_CONVERT_D2 + 8)
            assert compensate(d1, d2, prom)[1] == pytest.approx(t_in, abs=1e-4)
    assert worst < 0.02  # [Pa]
    chip.feed(BaroSample(clock.now_us(), 100610.0, 30.0))
    _cmd(chip, ms.CMD_RESET)  # forgets the last D2
    assert _convert(chip, clock, ms.CMD_CONVERT_D1 + 8) == ms.invert_compensation(
        100610.0, 30.0, prom)[0]
