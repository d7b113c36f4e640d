"""Sensor failures injected on the board: what a failing chip does, set by ArduPilot's SITL
parameters (libraries/SITL/SITL.cpp) while the vehicle flies.

The physics knows nothing of these: the samples it sends are true to the world, and the
board changes what its chips do with them, so the drivers see exactly what a real driver
sees of a failing chip:

- SIM_GPS_DISABLE = 1 (ArduPilot 4.4's name): the receiver sends nothing on its UART;
- SIM_GPS1_ENABLE = 0 (ArduPilot 4.5's): the receiver keeps sending, without a fix (fix type
  0, 3 satellites, as ArduPilot's simulated u-blox reports a disabled GPS);
- SIM_GPS_GLITCH_X, _Y [deg], _Z [m] and SIM_GPS1_GLTCH_X, _Y, _Z (the 4.4 and 4.5 names,
  the two offsets add): the fix is offset in latitude, longitude and altitude (fix type and
  satellites stay);
- SIM_GPS1_FREEZE = 1 (this vehicle's own; ArduPilot has none for the GPS): the receiver
  repeats the first fix after the freeze (position, velocity, accuracies) with new times;
- SIM_GPS1_HZ [Hz]: the receiver sends at most that many fixes a second (the physics
  computes 5 a second: a lower rate drops fixes until 1/HZ s passed since the last sent);
- SIM_GPS1_LAG_MS [ms]: each fix reaches the UART that much later (the receiver's latency);
- SIM_GPS1_BYTELOS [%]: each byte on the GPS UART is lost with this probability (a frame
  that loses one fails its checksum: the driver drops it);
- SIM_BARO_DISABLE = 1: the MS5611 is off the SPI bus (its ADC reads 0: every read fails);
- SIM_BARO_FREEZE = 1: every conversion reads the last pressure the membrane saw;
- SIM_BARO_GLITCH [m], SIM_BARO_DRIFT [m/s]: the pressure reads as if the vehicle were that
  much higher (the drift grows from when it was set);
- SIM_BARO_RND [m]: and by a uniform random altitude in [-RND, RND], a new one per sample
  (ArduPilot's AP_Baro_SITL adds noise x rand_float() the same way);
- SIM_MAG1_FAIL = 1: the HMC5883L is off the I2C bus (no ACK);
- SIM_MAG1_OFS_X, _Y, _Z [mGauss]: an offset on the field the HMC5883L measures (body FRD);
- SIM_GYR_FAIL_MSK or SIM_ACC_FAIL_MSK bit 0: the MPU-6000 stops sampling, its FIFO no longer
  fills (one FIFO carries both sensors, so either mask stops both);
- SIM_BATT_FAIL = 1 (this vehicle's own): the INA226 power monitor is off the I2C bus;
- SIM_BATT_V_OFS [V] (this vehicle's own): the INA226 measures the bus voltage that much
  off (clamped at 0 V).

``Board.set_faults`` applies a ``SensorFaults``; ``Board.feed`` then transforms or drops the
samples (one test per frame while no fault is set). The random draws come from one
``random.Random`` per firmware, seeded from the run's seed (``fault_noise``): the same seed
gives the same noise.
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass

from sitl.samples import BaroSample, GpsSample, MagSample, PowerSample

#: Specific gas constant of dry air [J/(kg K)] and standard gravity [m/s^2]: a pressure
#: read "dh higher" is p exp(-g dh / (R T)) (the isothermal barometric formula over dh).
R_AIR = 287.05287
G0 = 9.80665
#: What ArduPilot's simulated u-blox reports while SIM_GPS1_ENABLE is 0: no fix, 3 satellites.
NO_LOCK_SATS = 3


@dataclass(frozen=True, slots=True)
class SensorFaults:
    """The sensor failures in effect (see the module docstring for each).

    Attributes:
        gps_disabled: the GPS sends nothing.
        gps_no_lock: the GPS sends fixes without a fix (fix type 0).
        gps_glitch: (latitude [deg], longitude [deg], altitude [m]) added to every fix.
        gps_frozen: the GPS repeats the first fix after the freeze.
        gps_rate_hz: at most this many fixes a second (0: every fix).
        gps_lag_us: latency added to every fix [us].
        gps_byte_loss: probability that a byte on the GPS UART is lost [0..1].
        baro_disabled: the barometer is off its bus.
        baro_frozen: the barometer keeps reading the last pressure it was fed.
        baro_glitch_m: altitude offset [m] the pressure reads as.
        baro_drift_mps: altitude drift rate [m/s] from ``baro_drift_start_us``.
        baro_drift_start_us: simulated time the drift started from [us].
        baro_noise_m: amplitude [m] of the uniform altitude noise of the barometer.
        mag_failed: the compass is off its bus.
        mag_offset_gauss: offset [gauss, body FRD] on the field the compass measures.
        imu_stopped: the IMU's FIFO stops filling.
        battery_disabled: the power monitor is off its bus.
        battery_voltage_offset_v: offset [V] on the voltage the power monitor measures.
    """

    gps_disabled: bool = False
    gps_no_lock: bool = False
    gps_glitch: tuple[float, float, float] = (0.0, 0.0, 0.0)
    gps_frozen: bool = False
    gps_rate_hz: float = 0.0
    gps_lag_us: int = 0
    gps_byte_loss: float = 0.0
    baro_disabled: bool = False
    baro_frozen: bool = False
    baro_glitch_m: float = 0.0
    baro_drift_mps: float = 0.0
    baro_drift_start_us: int = 0
    baro_noise_m: float = 0.0
    mag_failed: bool = False
    mag_offset_gauss: tuple[float, float, float] = (0.0, 0.0, 0.0)
    imu_stopped: bool = False
    battery_disabled: bool = False
    battery_voltage_offset_v: float = 0.0

    def baro_offset_m(self, t_us: int) -> float:
        """The altitude offset [m] the barometer reads at ``t_us``: glitch plus drift."""
        return self.baro_glitch_m + self.baro_drift_mps * (t_us - self.baro_drift_start_us) * 1e-6

    def baro_sample(self, sample: BaroSample, noise: float = 0.0) -> BaroSample:
        """The pressure the chip measures with the glitch and drift applied, and ``noise``
        (a draw in [-1, 1]) times baro_noise_m."""
        dh = self.baro_offset_m(sample.t_us) + self.baro_noise_m * noise
        if dh == 0.0:
            return sample
        temperature_k = sample.temperature_c + 273.15
        return sample._replace(pressure_pa=sample.pressure_pa
                               * math.exp(-G0 * dh / (R_AIR * temperature_k)))

    def mag_sample(self, sample: MagSample) -> MagSample:
        """The field the compass measures with the offset applied."""
        ox, oy, oz = self.mag_offset_gauss
        if ox == 0.0 and oy == 0.0 and oz == 0.0:
            return sample
        fx, fy, fz = sample.field_gauss
        return sample._replace(field_gauss=(fx + ox, fy + oy, fz + oz))

    def gps_sample(self, sample: GpsSample) -> GpsSample:
        """The fix the receiver reports with the glitch applied, and without a fix while
        the GPS has no lock."""
        dlat, dlon, dalt = self.gps_glitch
        if dlat != 0.0 or dlon != 0.0 or dalt != 0.0:
            sample = sample._replace(lat_deg=sample.lat_deg + dlat,
                                     lon_deg=sample.lon_deg + dlon,
                                     alt_msl_m=sample.alt_msl_m + dalt)
        if self.gps_no_lock:
            sample = sample._replace(fix_type=0, num_sats=NO_LOCK_SATS)
        return sample

    def power_sample(self, sample: PowerSample) -> PowerSample:
        """The voltage and current the power monitor measures, with the voltage offset."""
        if self.battery_voltage_offset_v == 0.0:
            return sample
        return sample._replace(
            voltage_v=max(0.0, sample.voltage_v + self.battery_voltage_offset_v))


NO_FAULTS = SensorFaults()


def fault_noise_seed(seed: int) -> str:
    """What seeds the sensor-failure noise of a run of seed ``seed``: a string, which
    ``random.Random`` hashes with SHA-512 (the same stream on every platform and Python
    version, and none of the world's numpy streams)."""
    return f"hornet-sim-sensor-faults-{seed}"


def fault_noise(seed: int) -> random.Random:
    """The generator of a run's sensor-failure noise (see fault_noise_seed)."""
    return random.Random(fault_noise_seed(seed))
