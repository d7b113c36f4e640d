"""The default flight-controller board: which chip sits on which bus, and the sample feed.

| chip | bus | where |
| --- | --- | --- |
| MPU-6000 IMU | SPI ``spi0`` | CS 0 |
| MS5611 barometer | SPI ``spi0`` | CS 1 |
| INA226 power monitor | I2C ``i2c0`` | 0x40 |
| HMC5883L compass | I2C ``i2c0`` | 0x1E |
| u-blox GNSS | UART ``uart0`` (GPS port) | |

``Board.feed(frame)`` hands each sample of a ``SensorFrame`` to its chip (IMU samples in
order, oldest first); ``Board.step(frame)`` feeds and then runs the scheduler up to the
frame's time. A chip can be left out (``BoardConfig(omit=frozenset({"ms5611"}))``): its bus
position is then empty and its samples are dropped, so the driver's probe fails as on a board
with a dead chip. A chip can also fail in flight (``Board.set_faults``, ``hal.faults``): it
drops off its bus, stops sampling, freezes or reads offset, and the drivers find out as they
would on a real board.
"""

from __future__ import annotations

import random
from collections import deque
from dataclasses import dataclass, field

from firmware_emul.hal.clock import SimClock
from firmware_emul.hal.devices.hmc5883l import Hmc5883l
from firmware_emul.hal.devices.ina226 import DEFAULT_SHUNT_OHM, Ina226
from firmware_emul.hal.devices.mpu6000 import Mpu6000
from firmware_emul.hal.devices.ms5611 import Ms5611, Ms5611Calibration
from firmware_emul.hal.devices.ublox import UbloxGps, UbloxParams
from firmware_emul.hal.faults import NO_FAULTS, SensorFaults, fault_noise
from firmware_emul.hal.i2c import I2cBus
from firmware_emul.hal.scheduler import Scheduler
from firmware_emul.hal.serial import Uart
from firmware_emul.hal.spi import SpiBus
from sitl.samples import GpsSample, SensorFrame

IMU_CS = 0
BARO_CS = 1
INA226_ADDRESS = 0x40
HMC5883L_ADDRESS = 0x1E
CHIP_NAMES = frozenset({"mpu6000", "ms5611", "ina226", "hmc5883l", "ublox"})


@dataclass(frozen=True)
class BoardConfig:
    """Board build options.

    omit: chips to leave off the board (names from ``CHIP_NAMES``).
    ina226_shunt_ohm: the power monitor's shunt [ohm] (default 0.5 milliohm).
    ms5611_calibration: the barometer's factory PROM (default: the datasheet example part).
    ublox: receiver settings (start date, leap seconds, geoid separation).
    spi_floating_miso: what an empty chip select reads, 0x00 or 0xFF.
    gps_uart_buffer: receive buffer of the GPS UART [bytes].
    """

    omit: frozenset[str] = frozenset()
    ina226_shunt_ohm: float = DEFAULT_SHUNT_OHM
    ms5611_calibration: Ms5611Calibration = field(default_factory=Ms5611Calibration)
    ublox: UbloxParams = field(default_factory=UbloxParams)
    spi_floating_miso: int = 0x00
    gps_uart_buffer: int = 4096


class Board:
    """Clock, scheduler, buses and chips of the default board (see module docstring)."""

    def __init__(self, config: BoardConfig | None = None, start_us: int = 0,
                 noise: random.Random | None = None) -> None:
        config = config or BoardConfig()
        unknown = set(config.omit) - CHIP_NAMES
        if unknown:
            raise ValueError(f"unknown chip(s) to omit: {sorted(unknown)}; "
                             f"known: {sorted(CHIP_NAMES)}")
        self.config = config
        self.clock = SimClock(start_us)
        self.scheduler = Scheduler(self.clock)
        self.spi = SpiBus(self.scheduler, "spi0", config.spi_floating_miso)
        self.i2c = I2cBus(self.scheduler, "i2c0")
        self.gps_uart = Uart(self.scheduler, "uart0", config.gps_uart_buffer)
        omit = config.omit
        self.mpu6000 = None if "mpu6000" in omit else Mpu6000()
        self.ms5611 = None if "ms5611" in omit else Ms5611(self.clock, config.ms5611_calibration)
        self.ina226 = None if "ina226" in omit else Ina226(config.ina226_shunt_ohm)
        self.hmc5883l = None if "hmc5883l" in omit else Hmc5883l()
        self.ublox = None if "ublox" in omit else UbloxGps(self.gps_uart, config.ublox)
        if self.mpu6000 is not None:
            self.spi.attach(IMU_CS, self.mpu6000)
        if self.ms5611 is not None:
            self.spi.attach(BARO_CS, self.ms5611)
        if self.ina226 is not None:
            self.i2c.attach(INA226_ADDRESS, self.ina226)
        if self.hmc5883l is not None:
            self.i2c.attach(HMC5883L_ADDRESS, self.hmc5883l)
        self.faults = NO_FAULTS
        #: the random draws of the sensor failures (noise), seeded by the run
        self.noise = noise if noise is not None else fault_noise(0)
        # a failing GPS: the fix a freeze repeats, fixes waiting out a lag, the last time
        # [us] a fix went out (a lowered rate)
        self._gps_held: GpsSample | None = None
        self._gps_lagging: deque[GpsSample] = deque()
        self._gps_sent_us: int | None = None

    def set_faults(self, faults: SensorFaults) -> None:
        """Make the chips fail (or recover) as ``faults`` says, from now on: a failed baro
        or compass leaves its bus (and comes back on it when cleared)."""
        if self.ms5611 is not None and faults.baro_disabled != self.faults.baro_disabled:
            if faults.baro_disabled:
                self.spi.detach(BARO_CS)
            else:
                self.spi.attach(BARO_CS, self.ms5611)
        if self.hmc5883l is not None and faults.mag_failed != self.faults.mag_failed:
            if faults.mag_failed:
                self.i2c.detach(HMC5883L_ADDRESS)
            else:
                self.i2c.attach(HMC5883L_ADDRESS, self.hmc5883l)
        if self.ina226 is not None and faults.battery_disabled != self.faults.battery_disabled:
            if faults.battery_disabled:
                self.i2c.detach(INA226_ADDRESS)
            else:
                self.i2c.attach(INA226_ADDRESS, self.ina226)
        if not faults.gps_frozen:
            self._gps_held = None
        if not faults.gps_lag_us:
            self._gps_lagging.clear()
        self.faults = faults

    def feed(self, frame: SensorFrame) -> None:
        """Give every sample of ``frame`` to its chip (omitted chips drop theirs; failing
        ones do what ``self.faults`` says)."""
        if self.faults is not NO_FAULTS:
            self._feed_failing(frame)
            return
        mpu = self.mpu6000
        if mpu is not None:
            for sample in frame.imu:
                mpu.feed(sample)
        if frame.baro is not None and self.ms5611 is not None:
            self.ms5611.feed(frame.baro)
        if frame.power is not None and self.ina226 is not None:
            self.ina226.feed(frame.power)
        if frame.mag is not None and self.hmc5883l is not None:
            self.hmc5883l.feed(frame.mag)
        if frame.gps is not None and self.ublox is not None:
            self.ublox.feed(frame.gps)

    def _feed_failing(self, frame: SensorFrame) -> None:
        """``feed`` with sensor failures set (see hal.faults)."""
        faults = self.faults
        mpu = self.mpu6000
        if mpu is not None and not faults.imu_stopped:
            for sample in frame.imu:
                mpu.feed(sample)
        if frame.baro is not None and self.ms5611 is not None and not faults.baro_frozen:
            draw = 2.0 * self.noise.random() - 1.0 if faults.baro_noise_m else 0.0
            self.ms5611.feed(faults.baro_sample(frame.baro, draw))
        if frame.power is not None and self.ina226 is not None:
            self.ina226.feed(faults.power_sample(frame.power))
        if frame.mag is not None and self.hmc5883l is not None:
            self.hmc5883l.feed(faults.mag_sample(frame.mag))
        if self.ublox is not None and not faults.gps_disabled:
            self._feed_failing_gps(frame.gps, frame.t_us)

    def _feed_failing_gps(self, fix: GpsSample | None, t_us: int) -> None:
        """The GPS with failures: frozen, lagging, thinned, glitched, without lock, losing
        bytes (hal.faults), in that order; ``fix`` the frame's fix (None: none this frame),
        ``t_us`` the frame's time [us]."""
        faults = self.faults
        ublox = self.ublox
        assert ublox is not None
        if fix is not None and faults.gps_frozen:
            if self._gps_held is None:
                self._gps_held = fix
            fix = self._gps_held._replace(t_us=fix.t_us)
        if faults.gps_lag_us:
            if fix is not None:
                self._gps_lagging.append(fix)
            lagging = self._gps_lagging
            fix = None
            if lagging and lagging[0].t_us + faults.gps_lag_us <= t_us:
                fix = lagging.popleft()  # one a frame: fixes are 200 ms apart, frames 2 ms
        if fix is None:
            return
        if faults.gps_rate_hz > 0.0:
            period_us = round(1e6 / faults.gps_rate_hz)
            # a millisecond of slack: the physics' fixes are 200 ms apart to the microsecond
            if self._gps_sent_us is not None and fix.t_us - self._gps_sent_us < period_us - 1000:
                return
        self._gps_sent_us = fix.t_us
        if faults.gps_byte_loss > 0.0:
            ublox.feed_lossy(faults.gps_sample(fix), faults.gps_byte_loss, self.noise)
        else:
            ublox.feed(faults.gps_sample(fix))

    def step(self, frame: SensorFrame) -> int:
        """Feed ``frame``, then run the scheduler to ``frame.t_us``; returns tasks run."""
        self.feed(frame)
        return self.scheduler.run_until(frame.t_us)
