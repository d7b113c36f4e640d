"""InvenSense MPU-6000 six-axis IMU on SPI: register map, FIFO, ranges, sleep and reset.

Modelled after the MPU-6000/6050 Register Map rev 4.2 (RM-MPU-6000A-00). The chip is
mounted aligned with the body FRD frame: chip X = forward, Y = right, Z = down, so the raw
axes are the FRD components of ``sitl.samples.ImuSample`` (the accelerometer measures the
specific force: level and at rest, ACCEL_ZOUT reads -1 g).

Behaviour modelled:
- SPI: the first byte is the register address, bit 7 set for a read. Bursts auto-increment
  the address (wrapping 0x7F -> 0x00), except at FIFO_R_W (0x74), where every byte read pops
  the FIFO; a burst write writes successive registers.
- Power-up and DEVICE_RESET (PWR_MGMT_1 bit 7, self-clearing): every register to its reset
  value (all 0x00 except PWR_MGMT_1 = 0x40 and WHO_AM_I = 0x68), FIFO emptied. The part
  wakes asleep (SLEEP, bit 6): fed samples are ignored until SLEEP is cleared; CLKSEL = 7
  (clock stopped) also stops sampling.
- Output registers ACCEL_XOUT_H..GYRO_ZOUT_L (0x3B..0x48): big-endian int16, quantised to the
  range chosen by GYRO_CONFIG FS_SEL (250/500/1000/2000 dps: 131/65.5/32.8/16.4 LSB per
  deg/s) and ACCEL_CONFIG AFS_SEL (2/4/8/16 g: 16384/8192/4096/2048 LSB per g, g =
  9.80665 m/s^2), rounded to nearest and saturated at -32768..32767;
  TEMP_OUT = (T - 36.53) * 340.
- INT_STATUS (0x3A): DATA_RDY_INT (bit 0) on every new sample, FIFO_OFLOW_INT (bit 4) on FIFO
  overflow; cleared by reading INT_STATUS.
- Sample rate: the fed samples are the 1 kHz internal samples; the output rate is
  internal / (1 + SMPLRT_DIV) with internal = 1 kHz for DLPF_CFG 1..6 and 8 kHz for 0 and 7,
  so the chip keeps every (1 + SMPLRT_DIV) / (8 or 1)-th fed sample (every sample when that
  is below 1). The digital low-pass filter itself is not modelled (simplification): the
  physics' sensor model provides the bandwidth.
- FIFO: 1024 bytes, enabled by USER_CTRL FIFO_EN (bit 6); each kept sample writes the
  registers selected by FIFO_EN (0x23: TEMP bit 7, XG 6, YG 5, ZG 4, ACCEL 3) in register
  order: 12 bytes for accel + gyro, 14 with temperature. When full, the oldest bytes are
  overwritten (the frames lose their alignment, as on the real part) and FIFO_OFLOW_INT is
  set. FIFO_COUNT_H/L (0x72/0x73) is the byte count. Reading an empty FIFO returns the last
  byte read. USER_CTRL FIFO_RESET (bit 2, self-clearing) empties the FIFO only when the
  written value has FIFO_EN = 0, as the register map specifies; SIG_COND_RESET (bit 0) and
  SIGNAL_PATH_RESET (0x68: GYRO 2, ACCEL 1, TEMP 0) clear the output registers.
- Registers not listed read 0x00; writes to read-only or unknown registers are ignored.
"""

from __future__ import annotations

import math
import struct

from sitl.samples import ImuSample

WHO_AM_I_VALUE = 0x68
STANDARD_GRAVITY = 9.80665  # [m/s^2], the g of the accelerometer's LSB/g scale
FIFO_SIZE = 1024  # [bytes]

REG_SMPLRT_DIV = 0x19
REG_CONFIG = 0x1A
REG_GYRO_CONFIG = 0x1B
REG_ACCEL_CONFIG = 0x1C
REG_FIFO_EN = 0x23
REG_INT_PIN_CFG = 0x37
REG_INT_ENABLE = 0x38
REG_INT_STATUS = 0x3A
REG_ACCEL_XOUT_H = 0x3B
REG_TEMP_OUT_H = 0x41
REG_GYRO_XOUT_H = 0x43
REG_SIGNAL_PATH_RESET = 0x68
REG_USER_CTRL = 0x6A
REG_PWR_MGMT_1 = 0x6B
REG_PWR_MGMT_2 = 0x6C
REG_FIFO_COUNT_H = 0x72
REG_FIFO_COUNT_L = 0x73
REG_FIFO_R_W = 0x74
REG_WHO_AM_I = 0x75

PWR1_DEVICE_RESET = 0x80
PWR1_SLEEP = 0x40
PWR1_CLKSEL_STOP = 0x07
USER_CTRL_FIFO_EN = 0x40
USER_CTRL_FIFO_RESET = 0x04
USER_CTRL_SIG_COND_RESET = 0x01
INT_DATA_RDY = 0x01
INT_FIFO_OFLOW = 0x10
FIFO_EN_TEMP = 0x80
FIFO_EN_XG = 0x40
FIFO_EN_YG = 0x20
FIFO_EN_ZG = 0x10
FIFO_EN_ACCEL = 0x08

GYRO_LSB_PER_DPS = (131.0, 65.5, 32.8, 16.4)  # by FS_SEL
ACCEL_LSB_PER_G = (16384.0, 8192.0, 4096.0, 2048.0)  # by AFS_SEL

_WRITABLE = frozenset((REG_SMPLRT_DIV, REG_CONFIG, REG_GYRO_CONFIG, REG_ACCEL_CONFIG,
                       REG_FIFO_EN, REG_INT_PIN_CFG, REG_INT_ENABLE, REG_SIGNAL_PATH_RESET,
                       REG_USER_CTRL, REG_PWR_MGMT_1, REG_PWR_MGMT_2))
_PACK_OUT = struct.Struct(">7h")
_RAD_TO_DEG = 180.0 / math.pi


def _saturate16(r: int) -> int:
    """Saturate a rounded reading to int16."""
    if r > 32767:
        return 32767
    if r < -32768:
        return -32768
    return r


class Mpu6000:
    """The MPU-6000 register map and FIFO; ``feed`` one 1 kHz sample at a time."""

    def __init__(self) -> None:
        self.regs = bytearray(128)
        self.fifo = bytearray()
        self.fifo_overflows = 0
        self.samples_ignored = 0
        self._last_fifo_byte = 0
        self._power_on_reset()

    # --- reset and configuration ---
    def _power_on_reset(self) -> None:
        self.regs[:] = bytes(128)
        self.regs[REG_PWR_MGMT_1] = PWR1_SLEEP
        self.regs[REG_WHO_AM_I] = WHO_AM_I_VALUE
        self.fifo.clear()
        self._last_fifo_byte = 0
        self._decim_count = 0
        self._update_config()

    def _update_config(self) -> None:
        regs = self.regs
        self._gyro_scale = GYRO_LSB_PER_DPS[(regs[REG_GYRO_CONFIG] >> 3) & 3] * _RAD_TO_DEG
        self._accel_scale = ACCEL_LSB_PER_G[(regs[REG_ACCEL_CONFIG] >> 3) & 3] / STANDARD_GRAVITY
        dlpf = regs[REG_CONFIG] & 0x07
        internal_khz = 8 if dlpf in (0, 7) else 1
        self._decimation = max(1, (1 + regs[REG_SMPLRT_DIV]) // internal_khz)
        pwr = regs[REG_PWR_MGMT_1]
        self._sampling = not (pwr & PWR1_SLEEP) and (pwr & 0x07) != PWR1_CLKSEL_STOP
        self._fifo_on = bool(regs[REG_USER_CTRL] & USER_CTRL_FIFO_EN)
        en = regs[REG_FIFO_EN]
        # byte ranges of the output registers that go into the FIFO, in register order
        wanted = []
        if en & FIFO_EN_ACCEL:
            wanted.append((0x3B, 0x41))
        if en & FIFO_EN_TEMP:
            wanted.append((0x41, 0x43))
        for bit, start in ((FIFO_EN_XG, 0x43), (FIFO_EN_YG, 0x45), (FIFO_EN_ZG, 0x47)):
            if en & bit:
                wanted.append((start, start + 2))
        merged: list[tuple[int, int]] = []
        for start, end in wanted:
            if merged and merged[-1][1] == start:
                merged[-1] = (merged[-1][0], end)
            else:
                merged.append((start, end))
        self._fifo_ranges = tuple(merged)
        self.fifo_frame_bytes = sum(end - start for start, end in merged)

    def _write(self, reg: int, value: int) -> None:
        if reg not in _WRITABLE:
            return
        regs = self.regs
        if reg == REG_PWR_MGMT_1 and value & PWR1_DEVICE_RESET:
            self._power_on_reset()
            return
        if reg == REG_SIGNAL_PATH_RESET:
            if value & 0x04:
                regs[0x43:0x49] = bytes(6)
            if value & 0x02:
                regs[0x3B:0x41] = bytes(6)
            if value & 0x01:
                regs[0x41:0x43] = bytes(2)
            return
        if reg == REG_USER_CTRL:
            if value & USER_CTRL_FIFO_RESET and not value & USER_CTRL_FIFO_EN:
                self.fifo.clear()
                self._update_fifo_count()
            if value & USER_CTRL_SIG_COND_RESET:
                regs[0x3B:0x49] = bytes(14)
            value &= ~(USER_CTRL_FIFO_RESET | USER_CTRL_SIG_COND_RESET | 0x02)
        regs[reg] = value
        self._update_config()

    def _update_fifo_count(self) -> None:
        n = len(self.fifo)
        self.regs[REG_FIFO_COUNT_H] = n >> 8
        self.regs[REG_FIFO_COUNT_L] = n & 0xFF

    # --- SPI ---
    def spi_transfer(self, send: bytes, recv_len: int) -> bytes:
        """SPI transaction: address byte (bit 7 = read), then data (see module docstring)."""
        if not send:
            return bytes(recv_len)
        addr = send[0]
        reg = addr & 0x7F
        if not addr & 0x80:
            for value in send[1:]:
                self._write(reg, value)
                reg = (reg + 1) & 0x7F
            return bytes(recv_len)
        if reg == REG_FIFO_R_W:
            return self._pop_fifo(recv_len)
        end = reg + recv_len
        if end <= REG_INT_STATUS or (reg > REG_INT_STATUS and end <= REG_FIFO_R_W):
            return bytes(self.regs[reg:end])
        out = bytearray()
        for i in range(recv_len):
            r = (reg + i) & 0x7F
            if r == REG_FIFO_R_W:
                out += self._pop_fifo(1)
            else:
                out.append(self.regs[r])
                if r == REG_INT_STATUS:
                    self.regs[REG_INT_STATUS] = 0
        return bytes(out)

    def _pop_fifo(self, n: int) -> bytes:
        fifo = self.fifo
        if n <= len(fifo):
            out = bytes(fifo[:n])
            del fifo[:n]
        else:
            out = bytes(fifo) + bytes((fifo[-1] if fifo else self._last_fifo_byte,)) * (
                n - len(fifo))
            fifo.clear()
        if out:
            self._last_fifo_byte = out[-1]
        n_left = len(fifo)
        self.regs[REG_FIFO_COUNT_H] = n_left >> 8
        self.regs[REG_FIFO_COUNT_L] = n_left & 0xFF
        return out

    # --- the world ---
    def feed(self, sample: ImuSample) -> None:
        """One internal 1 kHz sample from the physics [rad/s, m/s^2, degC; FRD]."""
        if not self._sampling:
            self.samples_ignored += 1
            return
        self._decim_count += 1
        if self._decim_count < self._decimation:
            return
        self._decim_count = 0
        g = self._gyro_scale
        a = self._accel_scale
        gx, gy, gz = sample.gyro
        ax, ay, az = sample.accel
        # Quantised (rounded to nearest) here, saturated by the packing: a reading in range
        # packs as it is (the common case, one call), one beyond full scale makes the
        # packing fail and is then saturated to int16.
        try:
            raw = (round(ax * a), round(ay * a), round(az * a),
                   round((sample.temperature_c - 36.53) * 340.0),
                   round(gx * g), round(gy * g), round(gz * g))
        except (ValueError, OverflowError, TypeError):
            raise ValueError(f"MPU-6000: sample has a non-finite or non-numeric value: "
                             f"{sample!r}") from None
        regs = self.regs
        try:
            _PACK_OUT.pack_into(regs, REG_ACCEL_XOUT_H, *raw)
        except struct.error:
            _PACK_OUT.pack_into(regs, REG_ACCEL_XOUT_H, *[_saturate16(r) for r in raw])
        regs[REG_INT_STATUS] |= INT_DATA_RDY
        if self._fifo_on and self._fifo_ranges:
            fifo = self.fifo
            for start, end in self._fifo_ranges:
                fifo += regs[start:end]
            excess = len(fifo) - FIFO_SIZE
            if excess > 0:
                del fifo[:excess]
                regs[REG_INT_STATUS] |= INT_FIFO_OFLOW
                self.fifo_overflows += 1
            n = len(fifo)
            regs[REG_FIFO_COUNT_H] = n >> 8
            regs[REG_FIFO_COUNT_L] = n & 0xFF
