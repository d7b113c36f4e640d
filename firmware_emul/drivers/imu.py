"""Inertial sensor: the InertialSensor frontend and the MPU-6000 backend (SPI).

The backend follows ArduPilot's AP_InertialSensor_Invensense: probe WHO_AM_I, reset, wake
on the gyro PLL, set the sample rate and ranges, reset and enable the FIFO; then, every tick,
read FIFO_COUNT and as many whole frames as it holds. Samples come out in SI in the body
FRD frame (the chip is mounted aligned with FRD): gyro [rad/s], specific force [m/s^2],
die temperature [degC]. Each sample is time-stamped by counting back from the read time at
the configured output period (the FIFO carries no time stamps).
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass

from firmware_emul.drivers.frontend import (
    PROBE_OK,
    ProbeResult,
    SensorBackend,
    SensorFrontend,
    SensorReadError,
)
from firmware_emul.hal.bus import Device
from sitl.samples import ImuSample

WHO_AM_I_MPU6000 = 0x68
STANDARD_GRAVITY = 9.80665  # [m/s^2]
_REG_SMPLRT_DIV = 0x19
_REG_CONFIG = 0x1A
_REG_GYRO_CONFIG = 0x1B
_REG_ACCEL_CONFIG = 0x1C
_REG_FIFO_EN = 0x23
_REG_TEMP_OUT_H = 0x41
_REG_SIGNAL_PATH_RESET = 0x68
_REG_USER_CTRL = 0x6A
_REG_PWR_MGMT_1 = 0x6B
_REG_FIFO_COUNT_H = 0x72
_REG_FIFO_R_W = 0x74
_REG_WHO_AM_I = 0x75
_USER_CTRL_I2C_IF_DIS = 0x10
_USER_CTRL_FIFO_EN = 0x40
_USER_CTRL_FIFO_RESET = 0x04
_PWR1_RESET = 0x80
_PWR1_CLK_ZGYRO = 0x03
_FIFO_SIZE = 1024

_GYRO_RANGES_DPS = {250: (0, 131.0), 500: (1, 65.5), 1000: (2, 32.8), 2000: (3, 16.4)}
_ACCEL_RANGES_G = {2: (0, 16384.0), 4: (1, 8192.0), 8: (2, 4096.0), 16: (3, 2048.0)}


@dataclass(frozen=True)
class Mpu6000Settings:
    """MPU-6000 configuration.

    gyro_range_dps: 250, 500, 1000 or 2000 [deg/s] (default 2000).
    accel_range_g: 2, 4, 8 or 16 [g] (default 16).
    dlpf_cfg: CONFIG DLPF_CFG 1..6 (1 kHz internal rate; 0 and 7, 8 kHz, are not offered:
        the emulated chip is fed at 1 kHz). Default 1.
    sample_rate_div: SMPLRT_DIV, output rate = 1 kHz / (1 + div) (default 0: 1 kHz).
    fifo_temperature: put TEMP_OUT in the FIFO (14-byte frames) (default True).
    period_us: FIFO read period [us] (default 2000: 500 Hz).
    """

    gyro_range_dps: int = 2000
    accel_range_g: int = 16
    dlpf_cfg: int = 1
    sample_rate_div: int = 0
    fifo_temperature: bool = True
    period_us: int = 2000

    def __post_init__(self) -> None:
        if self.gyro_range_dps not in _GYRO_RANGES_DPS:
            raise ValueError(f"MPU-6000 gyro range must be one of {sorted(_GYRO_RANGES_DPS)} "
                             f"deg/s, got {self.gyro_range_dps!r}")
        if self.accel_range_g not in _ACCEL_RANGES_G:
            raise ValueError(f"MPU-6000 accel range must be one of {sorted(_ACCEL_RANGES_G)} "
                             f"g, got {self.accel_range_g!r}")
        if not 1 <= self.dlpf_cfg <= 6:
            raise ValueError(f"MPU-6000 DLPF_CFG must be 1..6, got {self.dlpf_cfg!r}")
        if not 0 <= self.sample_rate_div <= 255:
            raise ValueError(f"MPU-6000 SMPLRT_DIV must be 0..255, got {self.sample_rate_div!r}")


def _s16(value: int) -> int:
    return value - 0x10000 if value & 0x8000 else value


class Mpu6000Backend(SensorBackend[ImuSample]):
    """MPU-6000 over an SPI ``Device`` (see module docstring)."""

    def __init__(self, dev: Device, settings: Mpu6000Settings | None = None) -> None:
        settings = settings or Mpu6000Settings()
        super().__init__(dev, settings.period_us)
        self.dev = dev
        self.settings = settings
        fs_sel, gyro_lsb = _GYRO_RANGES_DPS[settings.gyro_range_dps]
        afs_sel, accel_lsb = _ACCEL_RANGES_G[settings.accel_range_g]
        self._fs_sel = fs_sel
        self._afs_sel = afs_sel
        self._gyro_rad_per_lsb = math.pi / 180.0 / gyro_lsb
        self._accel_mps2_per_lsb = STANDARD_GRAVITY / accel_lsb
        self.sample_period_us = 1000 * (1 + settings.sample_rate_div)
        self.frame_bytes = 14 if settings.fifo_temperature else 12
        self._frame = struct.Struct(">7h" if settings.fifo_temperature else ">6h")
        self.fifo_resets = 0
        # ArduPilot counts an accel sample beyond the range less 0.5 g as clipped
        self.clip_limit_mps2 = (settings.accel_range_g - 0.5) * STANDARD_GRAVITY

    def probe(self) -> ProbeResult:
        dev = self.dev
        dev.set_read_flag(0x80)
        who = dev.read_registers(_REG_WHO_AM_I, 1)[0]
        if who != WHO_AM_I_MPU6000:
            return ProbeResult(False, f"IMU: WHO_AM_I 0x{who:02X} != 0x{WHO_AM_I_MPU6000:02X} "
                                      f"on {dev.location}")
        dev.write_register(_REG_PWR_MGMT_1, _PWR1_RESET)
        dev.write_register(_REG_SIGNAL_PATH_RESET, 0x07)
        dev.write_register(_REG_PWR_MGMT_1, _PWR1_CLK_ZGYRO)
        pwr = dev.read_registers(_REG_PWR_MGMT_1, 1)[0]
        if pwr != _PWR1_CLK_ZGYRO:
            return ProbeResult(False, f"IMU: did not wake, PWR_MGMT_1 0x{pwr:02X} on "
                                      f"{dev.location}")
        s = self.settings
        dev.write_register(_REG_USER_CTRL, _USER_CTRL_I2C_IF_DIS)
        dev.write_register(_REG_CONFIG, s.dlpf_cfg)
        dev.write_register(_REG_SMPLRT_DIV, s.sample_rate_div)
        dev.write_register(_REG_GYRO_CONFIG, self._fs_sel << 3)
        dev.write_register(_REG_ACCEL_CONFIG, self._afs_sel << 3)
        gyro_cfg, accel_cfg = dev.read_registers(_REG_GYRO_CONFIG, 2)
        if gyro_cfg != self._fs_sel << 3 or accel_cfg != self._afs_sel << 3:
            return ProbeResult(False, f"IMU: range registers read back 0x{gyro_cfg:02X} "
                                      f"0x{accel_cfg:02X} on {dev.location}")
        self._reset_fifo()
        return PROBE_OK

    def _reset_fifo(self) -> None:
        """ArduPilot's sequence: FIFO off, reset it (with FIFO_EN = 0), FIFO on."""
        dev = self.dev
        dev.write_register(_REG_FIFO_EN, 0)
        dev.write_register(_REG_USER_CTRL, _USER_CTRL_I2C_IF_DIS)
        dev.write_register(_REG_USER_CTRL, _USER_CTRL_I2C_IF_DIS | _USER_CTRL_FIFO_RESET)
        dev.write_register(_REG_USER_CTRL, _USER_CTRL_I2C_IF_DIS | _USER_CTRL_FIFO_EN)
        dev.write_register(_REG_FIFO_EN, 0xF8 if self.settings.fifo_temperature else 0x78)
        self.fifo_resets += 1

    def update(self) -> list[ImuSample]:
        dev = self.dev
        count_bytes = dev.read_registers(_REG_FIFO_COUNT_H, 2)
        n_bytes = (count_bytes[0] << 8) | count_bytes[1]
        frame_bytes = self.frame_bytes
        if n_bytes >= _FIFO_SIZE or n_bytes % frame_bytes:
            self._reset_fifo()
            raise SensorReadError(f"IMU: FIFO overflow or misaligned ({n_bytes} bytes), reset")
        n_frames = n_bytes // frame_bytes
        if not n_frames:
            return []
        data = dev.read_registers(_REG_FIFO_R_W, n_bytes)
        now = self.now_us()
        period = self.sample_period_us
        g = self._gyro_rad_per_lsb
        a = self._accel_mps2_per_lsb
        frames = self._frame.iter_unpack(data)  # whole frames: n_bytes % frame_bytes == 0
        out = []
        t = now - (n_frames - 1) * period
        if frame_bytes == 14:
            for ax, ay, az, temp, gx, gy, gz in frames:
                out.append(ImuSample(t, (gx * g, gy * g, gz * g), (ax * a, ay * a, az * a),
                                     temp / 340.0 + 36.53))
                t += period
        else:  # no temperature in the FIFO: every sample gets the latest TEMP_OUT
            th, tl = dev.read_registers(_REG_TEMP_OUT_H, 2)
            temp_c = _s16((th << 8) | tl) / 340.0 + 36.53
            for ax, ay, az, gx, gy, gz in frames:
                out.append(ImuSample(t, (gx * g, gy * g, gz * g), (ax * a, ay * a, az * a),
                                     temp_c))
                t += period
        return out


VIBE_FLOOR_HZ = 5.0
"""Cut-off of the accel filter the vibration is measured against [Hz] (ArduPilot's
AP_INERTIAL_SENSOR_ACCEL_VIBE_FLOOR_FILT_HZ)."""
VIBE_HZ = 2.0
"""Cut-off of the filter of the squared deviation [Hz] (AP_INERTIAL_SENSOR_ACCEL_VIBE_FILT_HZ)."""


def _alpha(cutoff_hz: float, dt: float) -> float:
    """First-order low-pass gain for one step of ``dt`` [s] (ArduPilot's calc_lowpass_alpha)."""
    rc = 1.0 / (2.0 * math.pi * cutoff_hz)
    return dt / (dt + rc)


class VibrationMonitor:
    """Accel vibration and clipping as ArduPilot's AP_InertialSensor computes them for the
    VIBRATION message: per axis, the accel low-passed at 5 Hz is the floor; the deviation from
    it, squared and low-passed at 2 Hz, is the vibration's mean square; the level is its root
    [m/s^2]. A sample beyond ``clip_limit`` [m/s^2] on any axis counts as one clipping event.

    Args:
        sample_period_us: the IMU's sample period [us].
        clip_limit: the clipping threshold [m/s^2].
    """

    def __init__(self, sample_period_us: int, clip_limit: float) -> None:
        dt = sample_period_us * 1e-6
        self._floor_alpha = _alpha(VIBE_FLOOR_HZ, dt)
        self._vibe_alpha = _alpha(VIBE_HZ, dt)
        self._clip_limit = clip_limit
        self._floor = (0.0, 0.0, 0.0)
        self._mean_square = (0.0, 0.0, 0.0)
        self._started = False
        self.clipping = 0

    def add(self, samples: list[ImuSample]) -> None:
        """Feed samples (oldest first)."""
        if not samples:
            return
        if not self._started:
            self._floor = samples[0].accel
            self._started = True
        fa, va, limit = self._floor_alpha, self._vibe_alpha, self._clip_limit
        fx, fy, fz = self._floor
        mx, my, mz = self._mean_square
        for sample in samples:
            x, y, z = sample.accel
            if abs(x) > limit or abs(y) > limit or abs(z) > limit:
                self.clipping += 1
            fx += fa * (x - fx)
            fy += fa * (y - fy)
            fz += fa * (z - fz)
            dx, dy, dz = x - fx, y - fy, z - fz
            mx += va * (dx * dx - mx)
            my += va * (dy * dy - my)
            mz += va * (dz * dz - mz)
        self._floor = (fx, fy, fz)
        self._mean_square = (mx, my, mz)

    def levels(self) -> tuple[float, float, float]:
        """The vibration level of each FRD axis [m/s^2]."""
        mx, my, mz = self._mean_square
        return (math.sqrt(mx), math.sqrt(my), math.sqrt(mz))


class InertialSensor(SensorFrontend[ImuSample]):
    """The IMU frontend: ``read()`` returns every sample since the last read (FRD, SI);
    ``vibration`` measures every sample's vibration and clipping (the VIBRATION message).

    Args:
        backend: the chip.
        stale_after_us: no sample for this long [us] is unhealthy.
        sample_period_us: the chip's sample period [us].
        clip_limit_mps2: accel clipping threshold [m/s^2] (default: a 16 g range less 0.5 g).
    """

    def __init__(self, backend: SensorBackend[ImuSample], stale_after_us: int = 20_000,
                 sample_period_us: int = 1000,
                 clip_limit_mps2: float = 15.5 * STANDARD_GRAVITY) -> None:
        super().__init__("IMU", backend, stale_after_us, max_pending=1024)
        self.vibration = VibrationMonitor(sample_period_us, clip_limit_mps2)

    def update(self) -> None:
        """One scheduler tick: the frontend's update, then the new samples' vibration."""
        before = self._samples
        super().update()
        new = self._samples - before
        if new:
            self.vibration.add(self._pending[-new:])
