"""The default board's sensor set: one frontend per chip of ``hal.board``, built on the
board's buses, probed and started together."""

from __future__ import annotations

from dataclasses import dataclass

from firmware_emul.drivers.baro import Barometer, Ms5611Backend
from firmware_emul.drivers.battery import BatteryMonitor, Ina226Backend, Ina226Settings
from firmware_emul.drivers.compass import Compass, Hmc5883lBackend
from firmware_emul.drivers.frontend import ProbeResult
from firmware_emul.drivers.gps import Gps, UbloxBackend
from firmware_emul.drivers.imu import InertialSensor, Mpu6000Backend
from firmware_emul.hal.board import BARO_CS, HMC5883L_ADDRESS, IMU_CS, INA226_ADDRESS, Board


@dataclass(frozen=True)
class Sensors:
    """The frontends of the default board."""

    imu: InertialSensor
    baro: Barometer
    battery: BatteryMonitor
    compass: Compass
    gps: Gps

    def all(self) -> tuple[InertialSensor, Barometer, BatteryMonitor, Compass, Gps]:
        """Every frontend, IMU first."""
        return (self.imu, self.baro, self.battery, self.compass, self.gps)

    def probe_all(self) -> dict[str, ProbeResult]:
        """Probe every sensor; results by frontend name ("IMU", "Baro", ...)."""
        return {s.name: s.probe() for s in self.all()}

    def start(self) -> None:
        """Register every frontend's update with the scheduler (IMU first, so at equal due
        times it runs before the others)."""
        for sensor in self.all():
            sensor.start()


def build_default_sensors(board: Board) -> Sensors:
    """Drivers for the default board's chips, at the board's bus positions."""
    battery_settings = Ina226Settings(shunt_ohm=board.config.ina226_shunt_ohm)
    imu = Mpu6000Backend(board.spi.device(IMU_CS, "mpu6000"))
    return Sensors(
        imu=InertialSensor(imu, sample_period_us=imu.sample_period_us,
                           clip_limit_mps2=imu.clip_limit_mps2),
        baro=Barometer(Ms5611Backend(board.spi.device(BARO_CS, "ms5611"))),
        battery=BatteryMonitor(Ina226Backend(board.i2c.device(INA226_ADDRESS, "ina226"),
                                             battery_settings)),
        compass=Compass(Hmc5883lBackend(board.i2c.device(HMC5883L_ADDRESS, "hmc5883l"))),
        gps=Gps(UbloxBackend(board.gps_uart)),
    )
