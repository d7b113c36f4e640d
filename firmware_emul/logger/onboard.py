"""The onboard logger: what the firmware writes to its DataFlash log, and when, as ArduCopter.

Controlled by three of ArduPilot's parameters:
- ``LOG_BITMASK``: which groups are logged (ArduCopter's bits, below; default 176126 as
  ArduCopter: ATTITUDE_MED, GPS, PM, CTUN, NTUN, RCIN, IMU, CMD, CURRENT, RCOUT, OPTFLOW,
  COMPASS, CAMERA, MOTBATT).
- ``LOG_DISARMED``: 0 (default) logs only while armed: the first log starts at arming;
  1 starts a log at boot and logs on the ground too.
- ``LOG_FILE_DSRMROT``: 1 closes the log at disarming, so every arming starts a new file.

Rates, as ArduCopter's scheduler writes them (simulated time; TimeUS is the firmware's clock):

| message | when | bit |
| --- | --- | --- |
| ATT, RATE | every fast loop (500 Hz) with ATTITUDE_FAST, else 10 Hz with ATTITUDE_MED | 0 / 1 |
| PIDR, PIDP, PIDY, PIDA | with ATT and RATE (loop rate with ATTITUDE_FAST, else 10 Hz) | PID (12) |
| XKF1 (the estimator's state) | 25 Hz with ATTITUDE_FAST, else 10 Hz | always |
| XKF3 (the last GPS fix's innovations) | with XKF1, once a fix was fused | always |
| POS, AHR2 (the position GLOBAL_POSITION_INT reports) | with XKF1, with a position | always |
| ORGN (EKF origin, home) | at a log's start and when either is set (checked at 10 Hz) | always |
| ARM | each arming and disarming | always |
| VIBE | 10 Hz | IMU (7) |
| PM | every 10 s | PM (3) |
| MOTB | 10 Hz | MOTBATT (17) |
| GPS | every fix (5 Hz) | GPS (2) |
| IMU | 25 Hz | IMU (7) |
| BARO | 10 Hz | IMU (7) |
| CTUN | 10 Hz | CTUN (4) |
| PSCN, PSCE, PSCD | 10 Hz in the modes that hold a position | NTUN (5) |
| RCIN / RCOU | 10 Hz | RCIN (6) / RCOUT (10) |
| MAG | 10 Hz | COMPASS (13) |
| BAT, POWR | 10 Hz | CURRENT (9) |
| CMD | each mission command started | CMD (8) |
| MODE, EV, ERR, MSG, PARM | mode change; arming, landing; failsafe; text; parameter set | always |

Periodic messages are written while armed (or with LOG_DISARMED); the event messages
whenever a log is open. Every file starts with the FMT, UNIT, MULT and FMTU headers, the
firmware's name, every parameter (PARM) and the current mode. While a GCS lists or downloads
logs nothing is written, so the bytes it gets are the file's.

LOG_ENTRY.time_utc: every write stamps the log file with the vehicle's UTC clock (the log's
epoch, ``TLOG_EPOCH_S``, once the GPS has had a 3D fix), else 0 (``storage``).

Units as ArduPilot logs them: angles in degrees (XKF1: centidegrees), rates in deg/s,
positions in m, velocities in m/s (NED), RC in PWM us (a motor command m in [0, 1] is
1000 + 1000 m). Where this firmware's quantity differs from ArduCopter's it is said: RATE's
ROut/POut/YOut are the rate loops' outputs in rad/s^2 (ArduCopter: normalised -1..1), AEKF is
0 (the estimator is a complementary filter, as ArduPilot's DCM), POWR.Vcc is the nominal 5 V
of the board.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TYPE_CHECKING

from firmware_emul.control.pid import Pid
from firmware_emul.estimation.position import local_tangent_plane
from firmware_emul.logger import structure as ls
from firmware_emul.logger.storage import LogEntry, LogStorage
from firmware_emul.vehicle.modes import mode_info
from firmware_emul.vehicle.params import ParamStore, ParamValue

if TYPE_CHECKING:
    from firmware_emul.firmware import Firmware
    from firmware_emul.vehicle_api import MissionItem
    from sitl.samples import GpsSample

MASK_LOG_ATTITUDE_FAST = 1 << 0
MASK_LOG_ATTITUDE_MED = 1 << 1
MASK_LOG_GPS = 1 << 2
MASK_LOG_PM = 1 << 3
MASK_LOG_CTUN = 1 << 4
MASK_LOG_NTUN = 1 << 5
MASK_LOG_RCIN = 1 << 6
MASK_LOG_IMU = 1 << 7
MASK_LOG_CMD = 1 << 8
MASK_LOG_CURRENT = 1 << 9
MASK_LOG_RCOUT = 1 << 10
MASK_LOG_PID = 1 << 12
MASK_LOG_COMPASS = 1 << 13
MASK_LOG_MOTBATT = 1 << 17
DEFAULT_LOG_BITMASK = 176126
"""ArduCopter's default LOG_BITMASK."""

# LogEvent (AP_Logger.h)
EV_ARMED = 10
EV_DISARMED = 11
EV_LAND_COMPLETE = 18
EV_NOT_LANDED = 28

# AP_Arming::Method (AP_Arming.h): how the vehicle was armed or disarmed (ARM.Method)
ARM_METHOD_MAVLINK = 1
ARM_METHOD_BATTERYFAILSAFE = 7
ARM_METHOD_CRASH = 12
ARM_METHOD_LANDED = 13
ARM_METHOD_FENCEBREACH = 15
ARM_METHOD_RADIOFAILSAFE = 16
ARM_METHOD_DISARMDELAY = 17
ARM_METHOD_GCSFAILSAFE = 18
ARM_METHOD_EKFFAILSAFE = 24
ARM_METHOD_UNKNOWN = 100
FAILSAFE_DISARM_METHODS: dict[str, int] = {
    "GCS": ARM_METHOD_GCSFAILSAFE, "BATTERY": ARM_METHOD_BATTERYFAILSAFE,
    "FENCE": ARM_METHOD_FENCEBREACH, "EKF": ARM_METHOD_EKFFAILSAFE,
    "PILOT": ARM_METHOD_RADIOFAILSAFE,
}
"""The firmware's failsafe sources -> ARM.Method of the disarm they make (a source without
one of ArduPilot's methods, the sensor link, is UNKNOWN)."""

# AP_AHRS::LogOriginType (ORGN.Type)
ORIGIN_TYPE_EKF = 0
ORIGIN_TYPE_HOME = 1

PM_PERIOD_US = 10_000_000
"""PM every 10 s: ArduCopter runs AP_Scheduler::update_logging at 0.1 Hz."""
MOTB_FAIL_FLAGS = 2
"""MOTB.FailFlags of a quadrotor: bit 1 "motors balanced" set, bit 0 "motor failed" clear
(AP_MotorsMatrix::check_for_failed_motor only clears the balance with six or more motors)."""


def failsafe_disarm_method(source: str) -> int:
    """ARM.Method of a disarm by the failsafe of ``source``."""
    return FAILSAFE_DISARM_METHODS.get(source, ARM_METHOD_UNKNOWN)


# LogErrorSubsystem (AP_Logger.h); codes: 1 failsafe occurred, 0 resolved
ERR_FAILSAFE_RADIO = 5
ERR_FAILSAFE_BATT = 6
ERR_FAILSAFE_GCS = 8
ERR_FAILSAFE_FENCE = 9
ERR_FLIGHT_MODE = 10
ERR_FAILSAFE_EKFINAV = 17
ERR_FAILSAFE_SENSORS = 26
FAILSAFE_SUBSYSTEMS: dict[str, int] = {
    "GCS": ERR_FAILSAFE_GCS, "BATTERY": ERR_FAILSAFE_BATT, "SENSORS": ERR_FAILSAFE_SENSORS,
    "FENCE": ERR_FAILSAFE_FENCE, "EKF": ERR_FAILSAFE_EKFINAV, "PILOT": ERR_FAILSAFE_RADIO,
}
"""The firmware's failsafe sources -> ERR.Subsys."""

# ModeReason (AP_Vehicle/ModeReason.h)
MODE_REASONS: dict[str, int] = {
    "UNKNOWN": 0, "RC_COMMAND": 1, "GCS_COMMAND": 2, "MISSION_START": 2,
    "PILOT_FAILSAFE": 3, "BATTERY_FAILSAFE": 4, "GCS_FAILSAFE": 5, "EKF_FAILSAFE": 6,
    "MISSION_END": 8, "FENCE_FAILSAFE": 10, "SENSORS_FAILSAFE": 25, "STARTUP": 31,
}
"""The firmware's mode-change reasons -> MODE.Rsn (0 UNKNOWN for any other)."""

FIRMWARE_NAME = "Hornet SITL (ArduCopter conventions)"

TLOG_EPOCH_S = 1_735_689_600
"""Simulated time 0 in UTC: 2025-01-01T00:00:00Z (as the tlog's stamps)."""
GPS_EPOCH_OFFSET_S = 315_964_800 - 18
"""UTC seconds of the GPS epoch (1980-01-06), less the 18 leap seconds GPS time is ahead."""

NOMINAL_VCC_V = 5.0
ISA_GROUND_TEMP_C = 15.0
"""BARO.GndTemp: the altitude filter's ISA reference temperature (288.15 K)."""
PWM_MIN = 1000
PWM_RANGE = 1000


def _deg(rad: float) -> float:
    return math.degrees(rad)


def _heading(rad: float) -> float:
    return math.degrees(rad) % 360.0


def _i16(value: float) -> int:
    """Rounded and clamped to int16 (a field that must never fail to pack)."""
    if not math.isfinite(value):
        return 0
    return max(-32768, min(32767, round(value)))


def _u16(value: float) -> int:
    if not math.isfinite(value):
        return 0
    return max(0, min(65535, round(value)))


def _i32(value: float) -> int:
    if not math.isfinite(value):
        return 0
    return max(-2**31, min(2**31 - 1, round(value)))


def gps_time(t_us: int) -> tuple[int, int]:
    """(GPS week, ms of the week) of simulated time ``t_us`` [us] (time 0 = TLOG_EPOCH_S)."""
    gps_ms = (TLOG_EPOCH_S - GPS_EPOCH_OFFSET_S) * 1000 + t_us // 1000
    return gps_ms // 604_800_000, gps_ms % 604_800_000


class OnboardLogger:
    """Writes the firmware's DataFlash log (see the module docstring).

    Args:
        storage: the log directory.
        params: the parameter store (LOG_* are read from it, PARM records written from it).
        report: called with a text when a log cannot be made or written (the firmware sends
            it as a STATUSTEXT); logging then stops until the next arming.
    """

    def __init__(self, storage: LogStorage, params: ParamStore,
                 report: Callable[[str], None] | None = None) -> None:
        self.storage = storage
        self.params = params
        self.report = report
        self.firmware: Firmware | None = None
        self.transfer_active = False
        self._fast_task = False
        self._energy_wh = 0.0
        self._energy_t_us = -1
        # the origin and home ORGN last wrote to the open log (None: not yet written)
        self._logged_origin: tuple[float, float, float] | None = None
        self._logged_home: tuple[float, float, float] | None = None
        # the fast loop's scheduler counters at the last PM (runs, skipped slots)
        self._pm_runs = 0
        self._pm_overruns = 0
        #: UTC [s] of simulated time 0 once a 3D fix has set the clock (as GPS sets a board's
        #: RTC); None before: the log files are then stamped 0
        self.rtc_epoch_s: int | None = None
        #: the position filter's innovations of the last GPS fix it fused, predicted minus
        #: measured (velocity north, east [m/s], position north, east [m]); None: none yet
        self._gps_innovations: tuple[float, float, float, float] | None = None
        self._read_params()
        params.on_change("", self._param_changed)

    # -- parameters ------------------------------------------------------------------------

    def _read_params(self) -> None:
        p = self.params
        self.bitmask = int(p.get("LOG_BITMASK"))
        self.log_disarmed = bool(p.get("LOG_DISARMED"))
        self.rotate_at_disarm = bool(p.get("LOG_FILE_DSRMROT"))

    def _param_changed(self, name: str, value: ParamValue) -> None:
        if name.startswith("LOG_"):
            self._read_params()
            self._ensure_fast_task()
            if self.log_disarmed and self.storage.current is None:
                self._start()
        self._write_event(ls.PARM.encode(self._now(), ls.text_field(name), float(value),
                                         float(self.params.definition(name).default)))

    # -- the firmware's hooks --------------------------------------------------------------

    def boot(self, firmware: Firmware) -> None:
        """Power-on (and every reboot): close any log, register the logging tasks on the new
        scheduler, start a log when LOG_DISARMED asks for one."""
        self.storage.stop()
        self.firmware = firmware
        self._fast_task = False
        scheduler = firmware.board.scheduler
        scheduler.add_task("log_10hz", 100_000, self._ten_hz)
        scheduler.add_task("log_25hz", 40_000, self._twentyfive_hz)
        scheduler.add_task("log_pm", PM_PERIOD_US, self._performance)
        self._pm_runs = self._pm_overruns = 0
        self._gps_innovations = None
        self._ensure_fast_task()
        if self.log_disarmed:
            self._start()

    def armed(self, forced: bool) -> None:
        """The motors armed (``forced``: the pre-arm checks skipped): a new log unless one is
        open, then ARM and EV ARMED. The firmware arms only on MAVLink commands."""
        if self.storage.current is None:
            self._start()
        self._arm_record(True, forced, ARM_METHOD_MAVLINK)
        self.event(EV_ARMED)

    def disarmed(self, forced: bool, method: int) -> None:
        """ARM and EV DISARMED (``method``: ARM_METHOD_*); the log reaches the file;
        LOG_FILE_DSRMROT closes it."""
        self._arm_record(False, forced, method)
        self.event(EV_DISARMED)
        self.storage.flush()
        if self.rotate_at_disarm:
            self.storage.stop()
        self._check_storage()

    def _check_storage(self) -> None:
        """Report (once) a log that could not be made or written."""
        error = self.storage.take_error()
        if error is not None and self.report is not None:
            self.report(f"Logging failed: {error}")

    def _arm_record(self, armed: bool, forced: bool, method: int) -> None:
        """ARM: the new state, ARMING_CHECK (the checks enabled), forced, the method."""
        checks = int(self.params.get("ARMING_CHECK")) & 0xFFFFFFFF
        self._write_event(ls.ARM.encode(self._now(), 1 if armed else 0, checks,
                                        1 if forced else 0, method & 0xFF))

    def event(self, event_id: int) -> None:
        self._write_event(ls.EV.encode(self._now(), event_id))

    def error(self, subsystem: int, code: int) -> None:
        self._write_event(ls.ERR.encode(self._now(), subsystem, code))

    def failsafe(self, source: str, triggered: bool) -> None:
        """ERR for a failsafe of ``source`` starting (code 1) or clearing (code 0)."""
        subsystem = FAILSAFE_SUBSYSTEMS.get(source)
        if subsystem is not None:
            self.error(subsystem, 1 if triggered else 0)

    def message(self, text: str) -> None:
        self._write_event(ls.MSG.encode(self._now(), ls.text_field(text)))

    def mode_changed(self, mode: int, reason: str) -> None:
        self._write_event(ls.MODE.encode(self._now(), mode, mode, MODE_REASONS.get(reason, 0)))

    def command_started(self, item: MissionItem, total: int) -> None:
        """CMD for a mission item the vehicle starts (CTot: items of the mission)."""
        if self._should_log(MASK_LOG_CMD):
            self._write(ls.CMD.encode(
                self._now(), _u16(total), _u16(item.seq), _u16(item.command), item.param1,
                item.param2, item.param3, item.param4, _i32(item.x), _i32(item.y), item.z,
                item.frame & 0xFF))

    def gps_fix(self, fix: GpsSample) -> None:
        """GPS for every fix the driver delivers. The first 3D fix sets the log's clock."""
        if self.rtc_epoch_s is None and fix.fix_type >= 3:
            self.rtc_epoch_s = TLOG_EPOCH_S
        self._innovations(fix)
        if not self._should_log(MASK_LOG_GPS):
            return
        week, week_ms = gps_time(fix.t_us)
        vn, ve, vd = fix.vel_ned
        course = math.degrees(math.atan2(ve, vn)) % 360.0
        self._write(ls.GPS.encode(
            self._now(), 0, fix.fix_type, week_ms, week, fix.num_sats, 100,
            _i32(fix.lat_deg * 1e7), _i32(fix.lon_deg * 1e7), _i32(fix.alt_msl_m * 100.0),
            math.hypot(vn, ve), course, vd, 0.0, 1))

    def _innovations(self, fix: GpsSample) -> None:
        """The innovations of ``fix``, which the firmware fuses after this hook: the position
        filter's prediction now minus the fix (EKF3's sign), when the filter will use it."""
        fw = self.firmware
        if fw is None:
            return
        position = fw.position
        origin = position.origin
        predicted = position.estimate()
        if origin is None or not predicted.valid or not position.usable(fix):
            return
        north, east = local_tangent_plane(fix.lat_deg, fix.lon_deg, origin[0], origin[1])
        self._gps_innovations = (predicted.v_north - fix.vel_ned[0],
                                 predicted.v_east - fix.vel_ned[1],
                                 predicted.north - north, predicted.east - east)

    def close(self) -> None:
        """The firmware stops: the open log reaches the file and is closed."""
        self.storage.stop()

    # -- the GCS's log transfer (LOG_REQUEST_*) --------------------------------------------

    def entries(self) -> list[LogEntry]:
        return self.storage.entries()

    def read(self, entry: LogEntry, offset: int, count: int) -> bytes:
        return self.storage.read(entry, offset, count)

    def erase_all(self) -> int:
        """Delete every log (a new one starts at once with LOG_DISARMED)."""
        count = self.storage.erase_all()
        if self.log_disarmed:
            self._start()
        return count

    # -- writing ---------------------------------------------------------------------------

    def _now(self) -> int:
        return self.firmware.now_us if self.firmware is not None else 0

    def _armed(self) -> bool:
        return self.firmware is not None and self.firmware.arming.armed

    def _logging(self) -> bool:
        """Periodic messages are written: a log open, no transfer, armed or LOG_DISARMED."""
        return (self.storage.current is not None and not self.transfer_active
                and (self.log_disarmed or self._armed()))

    def _should_log(self, mask: int) -> bool:
        """A periodic group is due: logging, and the group's bit in LOG_BITMASK."""
        return bool(self.bitmask & mask) and self._logging()

    def _write(self, data: bytes) -> None:
        current = self.storage.current
        if current is not None:
            current.write(data)

    def _write_event(self, data: bytes) -> None:
        if not self.transfer_active:
            self._write(data)

    def _start(self) -> None:
        """A new file: the format headers, the firmware's name, every parameter, the mode."""
        log = self.storage.start()
        if log is None:
            self._check_storage()
            return
        t = self._now()
        log.write(ls.header_messages(t))
        log.write(ls.MSG.encode(t, ls.text_field(FIRMWARE_NAME)))
        log.write(ls.MSG.encode(t, ls.text_field("Frame: QUAD/X")))
        p = self.params
        for index in range(p.count):
            name = p.name_at(index)
            log.write(ls.PARM.encode(t, ls.text_field(name), p.as_float(name),
                                     float(p.definition(name).default)))
        self._logged_origin = self._logged_home = None
        if self.firmware is not None:
            mode = int(self.firmware.modes.mode)
            log.write(ls.MODE.encode(t, mode, mode, MODE_REASONS["STARTUP"]))
            self._origins(self.firmware)

    def _ensure_fast_task(self) -> None:
        """The loop-rate task is registered the first time ATTITUDE_FAST is asked for (so a
        default log costs the fast loop nothing)."""
        fw = self.firmware
        if fw is None or self._fast_task or not self.bitmask & MASK_LOG_ATTITUDE_FAST:
            return
        fw.board.scheduler.add_task("log_fast", fw.fast_period_us, self._fast)
        self._fast_task = True

    # -- the logging tasks -----------------------------------------------------------------

    def _fast(self) -> None:
        fw = self.firmware
        if fw is not None and self._should_log(MASK_LOG_ATTITUDE_FAST):
            self._attitude(fw)

    def _ten_hz(self) -> None:
        self._check_storage()
        fw = self.firmware
        if fw is None:
            return
        self._stamp_file()
        if self.storage.current is not None and not self.transfer_active:
            self._origins(fw)
        if not self._logging():
            return
        mask = self.bitmask
        fast = bool(mask & MASK_LOG_ATTITUDE_FAST)
        if not fast and mask & MASK_LOG_ATTITUDE_MED:
            self._attitude(fw)
        if not fast:
            self._ekf(fw)
            self._ahrs_position(fw)
        if mask & MASK_LOG_IMU:
            self._vibration(fw)
        if mask & MASK_LOG_MOTBATT:
            self._motors_battery(fw)
        if mask & MASK_LOG_RCIN:
            self._rcin(fw)
        if mask & MASK_LOG_RCOUT:
            self._rcout(fw)
        if mask & MASK_LOG_NTUN:
            self._position_control(fw)
        if mask & MASK_LOG_CTUN:
            self._ctun(fw)
        if mask & MASK_LOG_IMU:
            self._baro(fw)
        if mask & MASK_LOG_COMPASS:
            self._mag(fw)
        if mask & MASK_LOG_CURRENT:
            self._battery(fw)

    def _twentyfive_hz(self) -> None:
        fw = self.firmware
        if fw is None or not self._logging():
            return
        if self.bitmask & MASK_LOG_ATTITUDE_FAST:
            self._ekf(fw)
            self._ahrs_position(fw)
        if self.bitmask & MASK_LOG_IMU:
            self._imu(fw)

    def _performance(self) -> None:
        """PM (LOG_BITMASK bit PM): the fast loop's counters over the last 10 s."""
        fw = self.firmware
        if fw is None:
            return
        stats = next(s for s in fw.board.scheduler.stats() if s.name == "fast_loop")
        loops, self._pm_runs = stats.runs - self._pm_runs, stats.runs
        long_running, self._pm_overruns = stats.overruns - self._pm_overruns, stats.overruns
        if not self._should_log(MASK_LOG_PM):
            return
        max_time_us = fw.fast_period_us + stats.max_late_us
        self._write(ls.PM.encode(fw.now_us, _u16(long_running), _u16(loops),
                                 max_time_us & 0xFFFFFFFF, 0, 0, 0, 0, 0, 0, 0, 0, 0))

    # -- the messages ----------------------------------------------------------------------

    def _attitude(self, fw: Firmware) -> None:
        """ATT and RATE, and the PIDs with MASK_LOG_PID."""
        t = fw.now_us
        att = fw.ahrs.estimate()
        sp = fw.setpoint
        self._write(ls.ATT.encode(t, _deg(sp.roll), _deg(att.roll), _deg(sp.pitch),
                                  _deg(att.pitch), _heading(sp.yaw), _heading(att.yaw), 0))
        rt = fw.torque.rate_target
        rates = att.rates
        pids = fw.attitude_ctl.active_pids
        outs = (pids[0].output, pids[1].output, pids[2].output)
        thrust = fw.thrust_target
        accel_up = -att.accel_ned[2]
        max_thrust = fw.airframe.max_thrust
        self._write(ls.RATE.encode(
            t, _deg(rt[0]), _deg(rates[0]), outs[0], _deg(rt[1]), _deg(rates[1]), outs[1],
            _deg(rt[2]), _deg(rates[2]), outs[2], thrust.accel_target * 100.0,
            accel_up * 100.0, fw.thrust_demand / max(0.0, max_thrust)))
        if self.bitmask & MASK_LOG_PID:
            self._pids(fw)

    def _pids(self, fw: Firmware) -> None:
        """PIDR/PIDP/PIDY: the cascade's rate PIDs (target and measured rate [rad/s]) or
        the paper structure's angle PIDs (target and estimated angle [rad]); PIDA: the
        vertical-acceleration PID [m/s^2, up]. Limit: the mixer saturated that axis."""
        t = fw.now_us
        att = fw.ahrs.estimate()
        if fw.attitude_ctl.gains.structure == "paper":
            sp = fw.setpoint
            targets, actuals = (sp.roll, sp.pitch, sp.yaw), (att.roll, att.pitch, att.yaw)
        else:
            targets, actuals = fw.torque.rate_target, att.rates
        pids = fw.attitude_ctl.active_pids
        for axis, structure in enumerate((ls.PIDR, ls.PIDP, ls.PIDY)):
            self._write(self._pid_record(structure, t, pids[axis], targets[axis],
                                         actuals[axis], fw.limits[axis]))
        self._write(self._pid_record(ls.PIDA, t, fw.altitude_ctl.accel_pid,
                                     fw.thrust_target.accel_target, -att.accel_ned[2],
                                     fw.thrust_limited))

    @staticmethod
    def _pid_record(structure: ls.LogStructure, t_us: int, pid: Pid, target: float,
                    actual: float, limited: bool) -> bytes:
        return structure.encode(t_us, target, actual, target - actual, pid.p_term,
                                pid.integrator, pid.d_term, 0.0, 1.0, 0.0, 1 if limited else 0)

    def _ekf(self, fw: Firmware) -> None:
        """XKF1: the estimator's attitude, velocity, position and gyro biases (NED)."""
        att = fw.ahrs.estimate()
        alt = fw.altitude.estimate()
        pos = fw.position.estimate()
        bias = att.gyro_bias
        origin_alt = fw.origin[2] if fw.origin is not None else 0.0
        self._write(ls.XKF1.encode(
            fw.now_us, 0, _i16(_deg(att.roll) * 100.0), _i16(_deg(att.pitch) * 100.0),
            _u16(_heading(att.yaw) * 100.0) % 36000, pos.v_north, pos.v_east, -alt.climb_rate,
            -alt.climb_rate, pos.north, pos.east, -alt.altitude, _i16(_deg(bias[0]) * 100.0),
            _i16(_deg(bias[1]) * 100.0), _i16(_deg(bias[2]) * 100.0),
            _i32(origin_alt * 100.0)))
        innovations = self._gps_innovations
        if innovations is not None:
            ivn, ive, ipn, ipe = innovations
            self._write(ls.XKF3.encode(fw.now_us, 0, _i16(ivn * 100.0), _i16(ive * 100.0), 0,
                                       _i16(ipn * 100.0), _i16(ipe * 100.0), 0, 0, 0, 0, 0, 0))

    def _ahrs_position(self, fw: Firmware) -> None:
        """POS and AHR2: the position the vehicle reports (GLOBAL_POSITION_INT's, formed as
        ``Firmware.telemetry`` forms it) and, in AHR2, the attitude with it; written only
        with a position, as ArduPilot."""
        origin = fw.origin
        if origin is None or not fw.position_valid:
            return
        pos = fw.position.estimate()
        alt_msl = fw.frame.zero_msl + fw.altitude.estimate().altitude
        home = fw.frame.home
        lat_deg, lon_deg = fw.frame.to_latlon(pos.north, pos.east)
        lat, lon = _i32(lat_deg * 1e7), _i32(lon_deg * 1e7)
        t = fw.now_us
        self._write(ls.POS.encode(t, lat, lon, alt_msl,
                                  alt_msl - home[2] if home is not None
                                  else fw.altitude.estimate().altitude,
                                  alt_msl - origin[2]))
        att = fw.ahrs.estimate()
        w, x, y, z = att.q
        self._write(ls.AHR2.encode(
            t, _i16(_deg(att.roll) * 100.0), _i16(_deg(att.pitch) * 100.0),
            _u16(_heading(att.yaw) * 100.0) % 36000, alt_msl, lat, lon, w, x, y, z))

    def _origins(self, fw: Firmware) -> None:
        """ORGN for the EKF origin (Type 0) and home (Type 1) when either is new to the log."""
        t = fw.now_us
        for kind, point, logged in ((ORIGIN_TYPE_EKF, fw.origin, self._logged_origin),
                                    (ORIGIN_TYPE_HOME, fw.frame.home, self._logged_home)):
            if point is None or point == logged:
                continue
            self._write(ls.ORGN.encode(t, kind, _i32(point[0] * 1e7), _i32(point[1] * 1e7),
                                       _i32(point[2] * 100.0)))
            if kind == ORIGIN_TYPE_EKF:
                self._logged_origin = point
            else:
                self._logged_home = point

    def _vibration(self, fw: Firmware) -> None:
        """VIBE: the accel vibration levels [m/s/s, FRD] and clipping count (VIBRATION's)."""
        monitor = fw.sensors.imu.vibration
        vx, vy, vz = monitor.levels()
        self._write(ls.VIBE.encode(fw.now_us, 0, vx, vy, vz, monitor.clipping & 0xFFFFFFFF))

    def _motors_battery(self, fw: Firmware) -> None:
        """MOTB: this mixer has no battery-voltage compensation, current limit or
        throttle-mix limit, so LiftMax, BatVolt, ThLimit and ThrAvMx are 1, as ArduCopter's
        with MOT_BAT_VOLT_MAX and MOT_BAT_CURR_MAX 0; FailFlags MOTB_FAIL_FLAGS."""
        self._write(ls.MOTB.encode(fw.now_us, 1.0, 1.0, 1.0, 1.0, MOTB_FAIL_FLAGS))

    def _stamp_file(self) -> None:
        """The open log's time stamp: UTC now once the GPS has set the clock, else 0."""
        current = self.storage.current
        if current is not None and self.firmware is not None:
            epoch = self.rtc_epoch_s
            current.time_utc_s = 0 if epoch is None else epoch + self.firmware.now_us // 1_000_000

    def _imu(self, fw: Firmware) -> None:
        sample = fw.sensors.imu.latest()
        if sample is None:
            return
        healthy = 1 if fw.sensors.imu.health().healthy else 0
        g, a = sample.gyro, sample.accel
        rate_hz = round(1e6 / fw.sensors.imu.backend.period_us)
        self._write(ls.IMU.encode(fw.now_us, 0, g[0], g[1], g[2], a[0], a[1], a[2], 0, 0,
                                  sample.temperature_c, healthy, healthy, rate_hz, rate_hz))

    def _baro(self, fw: Firmware) -> None:
        sample = fw.sensors.baro.latest()
        if sample is None:
            return
        alt = fw.altitude.estimate()
        healthy = 1 if fw.sensors.baro.health().healthy else 0
        self._write(ls.BARO.encode(
            fw.now_us, 0, alt.baro_altitude, sample.pressure_pa,
            _i16(sample.temperature_c * 100.0), alt.climb_rate, (sample.t_us // 1000) & 0xFFFFFFFF,
            0.0, ISA_GROUND_TEMP_C, healthy))

    def _mag(self, fw: Firmware) -> None:
        sample = fw.sensors.compass.latest()
        if sample is None:
            return
        ofs = fw.compass_offsets
        f = sample.field_gauss
        healthy = 1 if fw.sensors.compass.health().healthy else 0
        self._write(ls.MAG.encode(
            fw.now_us, 0, _i16((f[0] + ofs[0]) * 1000.0), _i16((f[1] + ofs[1]) * 1000.0),
            _i16((f[2] + ofs[2]) * 1000.0), _i16(ofs[0] * 1000.0), _i16(ofs[1] * 1000.0),
            _i16(ofs[2] * 1000.0), 0, 0, 0, healthy, (sample.t_us // 1000) & 0xFFFFFFFF))

    def _battery(self, fw: Firmware) -> None:
        """BAT (energy integrated here from volts x amps at 10 Hz) and POWR."""
        t = fw.now_us
        volts, amps = fw.battery_voltage, fw.battery_current
        if self._energy_t_us >= 0:
            self._energy_wh += volts * amps * (t - self._energy_t_us) / 3.6e9
        self._energy_t_us = t
        self._write(ls.BAT.encode(t, 0, volts, volts, amps, fw.consumed_mah, self._energy_wh,
                                  0, 0.0))
        self._write(ls.POWR.encode(t, NOMINAL_VCC_V, 0.0, 0, 0, 0))

    def _ctun(self, fw: Firmware) -> None:
        alt = fw.altitude.estimate()
        max_thrust = fw.airframe.max_thrust
        scale = 1.0 / max(0.0, max_thrust)
        target_alt = fw.nav.target_alt if fw.nav.target_alt is not None else alt.altitude
        self._write(ls.CTUN.encode(
            fw.now_us, fw.pilot.throttle, 0.0, fw.thrust_demand * scale,
            fw.airframe.hover_thrust * scale, target_alt, alt.altitude,
            _i32(alt.baro_altitude * 100.0), 0.0, 0.0, 0.0,
            _i16(fw.thrust_target.climb_target * 100.0), _i16(alt.climb_rate * 100.0)))

    def _position_control(self, fw: Firmware) -> None:
        """PSCN, PSCE, PSCD in the modes that hold or track a position."""
        if not mode_info(fw.modes.mode).requires_position or not fw.position_valid:
            return
        t = fw.now_us
        pos = fw.position.estimate()
        alt = fw.altitude.estimate()
        accel = fw.ahrs.estimate().accel_ned
        lean = fw.nav.lean_target
        target = fw.nav.target_ne or (pos.north, pos.east)
        vt, at = lean.velocity_target, lean.accel_target
        self._write(ls.PSCN.encode(t, target[0], pos.north, vt[0], vt[0], pos.v_north, at[0],
                                   at[0], accel[0]))
        self._write(ls.PSCE.encode(t, target[1], pos.east, vt[1], vt[1], pos.v_east, at[1],
                                   at[1], accel[1]))
        target_alt = fw.nav.target_alt if fw.nav.target_alt is not None else alt.altitude
        thrust = fw.thrust_target
        self._write(ls.PSCD.encode(t, -target_alt, -alt.altitude, -thrust.climb_target,
                                   -thrust.climb_target, -alt.climb_rate,
                                   -thrust.accel_target, -thrust.accel_target, accel[2]))

    def _rcin(self, fw: Firmware) -> None:
        channels = (tuple(fw.rc_channels) + (0,) * 14)[:14]
        self._write(ls.RCIN.encode(fw.now_us, *channels))

    def _rcout(self, fw: Firmware) -> None:
        pwm = [PWM_MIN + round(PWM_RANGE * m) for m in fw.motors] + [0] * 10
        self._write(ls.RCOU.encode(fw.now_us, *pwm))
