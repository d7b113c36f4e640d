"""Telemetry streams: which message goes out on which link how often, and how each message is
built from the vehicle's Telemetry (SI units and NED/FRD frames inside, MAVLink's integer
units here at the edge).

Rate of a message on a link, first match wins:
1. a per-message interval set by SET_MESSAGE_INTERVAL (MAV_CMD 511) on that link;
2. the rate of the message's ArduPilot stream group, once set on that link by
   REQUEST_DATA_STREAM or by the SRn_<group> parameter (link n < 3);
3. the default rate of DEFAULT_RATES_HZ (so a client sees telemetry before it asks).
Scheduling compares integer due times in simulated microseconds; a message due at t is next due
at t + interval (no drift), at most one copy per update (the update rate caps a stream).
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Callable
from types import MappingProxyType

from firmware_emul.mavlink.context import Alarm, Clock, Handler, Outbox, Source, TelemetryCache
from firmware_emul.mavlink.dialect import MAVLink, MAVLinkMessage, mavlink2
from firmware_emul.mavlink.tlog import TLOG_EPOCH_US
from firmware_emul.vehicle.params import ParamError, ParamStore
from firmware_emul.vehicle_api import Result, Telemetry

GRAVITY = 9.80665
"""Standard gravity [m/s^2] (RAW_IMU / SCALED_IMU accelerations are in milli-g)."""
EARTH_RADIUS_M = 6_378_137.0
"""WGS-84 equatorial radius [m] (HOME_POSITION local x, y from lat/lon, flat-earth)."""

# ArduPilot stream groups: REQUEST_DATA_STREAM id -> SRn_ parameter suffix
STREAM_IDS: MappingProxyType[int, str] = MappingProxyType({
    1: "RAW_SENS", 2: "EXT_STAT", 3: "RC_CHAN", 4: "RAW_CTRL", 6: "POSITION",
    10: "EXTRA1", 11: "EXTRA2", 12: "EXTRA3",
})
MAV_DATA_STREAM_ALL = 0
GROUPS: tuple[str, ...] = (
    "RAW_SENS", "EXT_STAT", "RC_CHAN", "RAW_CTRL", "POSITION", "EXTRA1", "EXTRA2", "EXTRA3",
    "PARAMS", "ADSB",
)
"""Every SRn_ group (PARAMS, ADSB and RAW_CTRL carry none of our messages, as in ArduCopter
where they carry messages this vehicle does not have)."""

GROUP_OF: MappingProxyType[str, str] = MappingProxyType({
    "RAW_IMU": "RAW_SENS", "SCALED_IMU": "RAW_SENS", "SCALED_PRESSURE": "RAW_SENS",
    "SYS_STATUS": "EXT_STAT", "GPS_RAW_INT": "EXT_STAT", "MISSION_CURRENT": "EXT_STAT",
    "NAV_CONTROLLER_OUTPUT": "EXT_STAT",
    "SERVO_OUTPUT_RAW": "RC_CHAN", "RC_CHANNELS": "RC_CHAN",
    "GLOBAL_POSITION_INT": "POSITION", "LOCAL_POSITION_NED": "POSITION",
    "ATTITUDE": "EXTRA1", "SIMSTATE": "EXTRA1",
    "VFR_HUD": "EXTRA2",
    "SYSTEM_TIME": "EXTRA3", "BATTERY_STATUS": "EXTRA3", "EKF_STATUS_REPORT": "EXTRA3",
    "VIBRATION": "EXTRA3",
})
"""The group of each grouped message (as ArduCopter's GCS_Mavlink.cpp STREAM_*_msgs)."""

DEFAULT_RATES_HZ: MappingProxyType[str, float] = MappingProxyType({
    "SYS_STATUS": 2.0, "SYSTEM_TIME": 1.0, "ATTITUDE": 10.0, "GLOBAL_POSITION_INT": 5.0,
    "LOCAL_POSITION_NED": 5.0, "GPS_RAW_INT": 2.0, "VFR_HUD": 4.0, "BATTERY_STATUS": 1.0,
    "EXTENDED_SYS_STATE": 1.0, "HOME_POSITION": 1.0, "MISSION_CURRENT": 1.0,
    "EKF_STATUS_REPORT": 1.0,
})
"""Rates [Hz] every link starts with; every other streamable message starts off."""

MAX_GROUP_RATE_HZ = 50
"""REQUEST_DATA_STREAM rates are clamped to this (the SRn_* parameters' maximum) [Hz]."""

MAX_INTERVAL_US = 2**31 - 1


def _int(value: float, lo: int, hi: int, default: int = 0) -> int:
    """round(value) clamped to [lo, hi]; ``default`` for NaN/inf."""
    if not math.isfinite(value):
        return default
    number = round(value)
    return lo if number < lo else hi if number > hi else number


def _i16(value: float) -> int:
    return _int(value, -32768, 32767)


def _i32(value: float) -> int:
    return _int(value, -(2**31), 2**31 - 1)


def _deg7(value: float) -> int:
    """Degrees as 1e7 deg, int32."""
    return _i32(value * 1e7)


def _time_boot_ms(t_us: int) -> int:
    return (t_us // 1000) & 0xFFFFFFFF


def _heading_cdeg(degrees: float) -> int:
    if not math.isfinite(degrees):
        return 65535
    return _int((degrees % 360.0) * 100.0, 0, 35999)


def _sensor_bits(t: Telemetry) -> tuple[int, int, int]:
    h = t.health
    present = enabled = healthy = 0
    for bit, flags in (
        (mavlink2.MAV_SYS_STATUS_SENSOR_3D_GYRO, h.gyro),
        (mavlink2.MAV_SYS_STATUS_SENSOR_3D_ACCEL, h.accel),
        (mavlink2.MAV_SYS_STATUS_SENSOR_3D_MAG, h.mag),
        (mavlink2.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE, h.baro),
        (mavlink2.MAV_SYS_STATUS_SENSOR_GPS, h.gps),
        (mavlink2.MAV_SYS_STATUS_SENSOR_BATTERY, h.battery),
        (mavlink2.MAV_SYS_STATUS_AHRS, h.ahrs),
        (mavlink2.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS, h.motors),
    ):
        if flags[0]:
            present |= bit
        if flags[1]:
            enabled |= bit
        if flags[2]:
            healthy |= bit
    # ArduPilot reports the geofence healthy whenever it is not breached, fence or no fence
    # (MAVProxy announces "fence breach" otherwise).
    geofence = mavlink2.MAV_SYS_STATUS_GEOFENCE
    if t.fence_enabled:
        present |= geofence
        enabled |= geofence
    if not t.fence_breached:
        healthy |= geofence
    prearm = mavlink2.MAV_SYS_STATUS_PREARM_CHECK
    present |= prearm
    enabled |= prearm
    if h.prearm_ok:
        healthy |= prearm
    return present, enabled, healthy


def _sys_status(mav: MAVLink, t: Telemetry, now_us: int) -> MAVLinkMessage:
    present, enabled, healthy = _sensor_bits(t)
    return mav.sys_status_encode(
        present, enabled, healthy, 0,
        _int(t.battery_voltage_v * 1000.0, 0, 65534, 65535),
        _int(t.battery_current_a * 100.0, -1, 32767, -1),
        _int(t.battery_remaining_pct, -1, 100, -1), 0, 0, 0, 0, 0, 0)


def _system_time(mav: MAVLink, t: Telemetry, now_us: int) -> MAVLinkMessage:
    return mav.system_time_encode(TLOG_EPOCH_US + now_us, _time_boot_ms(now_us))


def _attitude(mav: MAVLink, t: Telemetry, now_us: int) -> MAVLinkMessage:
    return mav.attitude_encode(_time_boot_ms(t.t_us), t.roll, t.pitch, t.yaw,
                               t.rollspeed, t.pitchspeed, t.yawspeed)


def _attitude_quaternion(mav: MAVLink, t: Telemetry, now_us: int) -> MAVLinkMessage:
    w, x, y, z = t.quaternion
    return mav.attitude_quaternion_encode(_time_boot_ms(t.t_us), w, x, y, z,
                                          t.rollspeed, t.pitchspeed, t.yawspeed)


def _global_position_int(mav: MAVLink, t: Telemetry, now_us: int) -> MAVLinkMessage:
    vn, ve, vd = t.velocity_ned
    return mav.global_position_int_encode(
        _time_boot_ms(t.t_us), _deg7(t.lat_deg), _deg7(t.lon_deg), _i32(t.alt_msl_m * 1000.0),
        _i32(t.relative_alt_m * 1000.0), _i16(vn * 100.0), _i16(ve * 100.0), _i16(vd * 100.0),
        _heading_cdeg(t.heading_deg))


def _local_position_ned(mav: MAVLink, t: Telemetry, now_us: int) -> MAVLinkMessage:
    x, y, z = t.position_ned
    vx, vy, vz = t.velocity_ned
    return mav.local_position_ned_encode(_time_boot_ms(t.t_us), x, y, z, vx, vy, vz)


def _gps_raw_int(mav: MAVLink, t: Telemetry, now_us: int) -> MAVLinkMessage:
    g = t.gps
    if g is None:
        return mav.gps_raw_int_encode(now_us, 0, 0, 0, 0, 65535, 65535, 65535, 65535, 0)
    vn, ve, _ = g.vel_ned
    speed = math.hypot(vn, ve) if finite_pair(vn, ve) else 0.0
    cog = _heading_cdeg(math.degrees(math.atan2(ve, vn))) if speed > 0.0 else 0
    return mav.gps_raw_int_encode(
        max(0, g.t_us), _int(g.fix_type, 0, 8), _deg7(g.lat_deg), _deg7(g.lon_deg),
        _i32(g.alt_msl_m * 1000.0), _int(g.h_acc_m * 100.0, 0, 65534, 65535),
        _int(g.v_acc_m * 100.0, 0, 65534, 65535), _int(speed * 100.0, 0, 65534, 65535), cog,
        _int(g.num_sats, 0, 254, 255), 0, _int(g.h_acc_m * 1000.0, 0, 2**32 - 1),
        _int(g.v_acc_m * 1000.0, 0, 2**32 - 1), _int(g.s_acc_mps * 1000.0, 0, 2**32 - 1))


def finite_pair(a: float, b: float) -> bool:
    return math.isfinite(a) and math.isfinite(b)


def _vfr_hud(mav: MAVLink, t: Telemetry, now_us: int) -> MAVLinkMessage:
    heading = _int(t.heading_deg % 360.0, 0, 359) if math.isfinite(t.heading_deg) else 0
    return mav.vfr_hud_encode(t.groundspeed, t.groundspeed, heading,
                              _int(t.throttle_pct, 0, 100), t.alt_msl_m, t.climb_rate)


def _battery_status(mav: MAVLink, t: Telemetry, now_us: int) -> MAVLinkMessage:
    cells = [_int(t.battery_voltage_v * 1000.0, 0, 65534, 65535)] + [65535] * 9
    return mav.battery_status_encode(
        0, mavlink2.MAV_BATTERY_FUNCTION_ALL, mavlink2.MAV_BATTERY_TYPE_LIPO, 32767, cells,
        _int(t.battery_current_a * 100.0, -1, 32767, -1),
        _int(t.battery_consumed_mah, -1, 2**31 - 1, -1), -1,
        _int(t.battery_remaining_pct, -1, 100, -1))


def _imu_ints(t: Telemetry) -> tuple[int, ...] | None:
    imu = t.imu
    if imu is None:
        return None
    acc = [_i16(a / GRAVITY * 1000.0) for a in imu.accel]  # milli-g
    gyro = [_i16(g * 1000.0) for g in imu.gyro]  # mrad/s
    mag = [_i16(m * 1000.0) for m in t.mag.field_gauss] if t.mag is not None else [0, 0, 0]
    return (*acc, *gyro, *mag)


def _raw_imu(mav: MAVLink, t: Telemetry, now_us: int) -> MAVLinkMessage | None:
    values = _imu_ints(t)
    if values is None or t.imu is None:
        return None
    return mav.raw_imu_encode(max(0, t.imu.t_us), *values, 0,
                              _i16(t.imu.temperature_c * 100.0))


def _scaled_imu(mav: MAVLink, t: Telemetry, now_us: int) -> MAVLinkMessage | None:
    values = _imu_ints(t)
    if values is None or t.imu is None:
        return None
    return mav.scaled_imu_encode(_time_boot_ms(t.imu.t_us), *values,
                                 _i16(t.imu.temperature_c * 100.0))


def _highres_imu(mav: MAVLink, t: Telemetry, now_us: int) -> MAVLinkMessage | None:
    if t.imu is None:
        return None
    fields = 0x3F | 0x1000  # accel, gyro, temperature
    mag = (0.0, 0.0, 0.0)
    if t.mag is not None:
        mag = t.mag.field_gauss
        fields |= 0x1C0
    pressure_hpa = 0.0
    if t.baro is not None:
        pressure_hpa = t.baro.pressure_pa / 100.0
        fields |= 0x200
    return mav.highres_imu_encode(max(0, t.imu.t_us), *t.imu.accel, *t.imu.gyro, *mag,
                                  pressure_hpa, 0.0, t.alt_msl_m, t.imu.temperature_c, fields)


def _scaled_pressure(mav: MAVLink, t: Telemetry, now_us: int) -> MAVLinkMessage | None:
    if t.baro is None:
        return None
    return mav.scaled_pressure_encode(_time_boot_ms(t.baro.t_us), t.baro.pressure_pa / 100.0,
                                      0.0, _i16(t.baro.temperature_c * 100.0))


def _servo_output_raw(mav: MAVLink, t: Telemetry, now_us: int) -> MAVLinkMessage:
    pwm = [_int(1000.0 + 1000.0 * u, 1000, 2000, 1000) for u in t.motors]
    return mav.servo_output_raw_encode(now_us & 0xFFFFFFFF, 0, *pwm, 0, 0, 0, 0)


def _rc_channels(mav: MAVLink, t: Telemetry, now_us: int) -> MAVLinkMessage:
    channels = [_int(c, 0, 65535) for c in t.rc_channels[:18]]
    count = sum(1 for c in channels if c != 0)
    channels += [0] * (18 - len(channels))
    return mav.rc_channels_encode(_time_boot_ms(now_us), count,
                                  *[c if c != 0 else 65535 for c in channels], 255)


def _extended_sys_state(mav: MAVLink, t: Telemetry, now_us: int) -> MAVLinkMessage:
    return mav.extended_sys_state_encode(0, _int(t.landed_state, 0, 4))


def _local_offset(lat: float, lon: float, alt: float,
                  origin: tuple[float, float, float] | None) -> tuple[float, float, float]:
    """Flat-earth NED offset [m] of a point from the EKF origin (0 without an origin)."""
    if origin is None:
        return 0.0, 0.0, 0.0
    north = math.radians(lat - origin[0]) * EARTH_RADIUS_M
    east = math.radians(lon - origin[1]) * EARTH_RADIUS_M * math.cos(math.radians(origin[0]))
    return north, east, -(alt - origin[2])


def _home_position(mav: MAVLink, t: Telemetry, now_us: int) -> MAVLinkMessage | None:
    if t.home is None:
        return None
    lat, lon, alt = t.home
    x, y, z = _local_offset(lat, lon, alt, t.origin)
    return mav.home_position_encode(_deg7(lat), _deg7(lon), _i32(alt * 1000.0), x, y, z,
                                    [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, now_us)


def _gps_global_origin(mav: MAVLink, t: Telemetry, now_us: int) -> MAVLinkMessage | None:
    if t.origin is None:
        return None
    lat, lon, alt = t.origin
    return mav.gps_global_origin_encode(_deg7(lat), _deg7(lon), _i32(alt * 1000.0), now_us)


MODE_AUTO = 3


def _mission_current(mav: MAVLink, t: Telemetry, now_us: int) -> MAVLinkMessage:
    # MISSION_STATE: 1 no mission, 2 not started, 3 active, 5 complete
    count = t.mission_count
    if count <= 1:
        state = 1
    elif t.mission_current >= count:
        state = 5
    else:
        state = 3 if t.custom_mode == MODE_AUTO else 2
    return mav.mission_current_encode(_int(min(t.mission_current, max(count - 1, 0)), 0, 65535),
                                      _int(count, 0, 65535), state,
                                      1 if t.custom_mode == MODE_AUTO else 0)


def _nav_controller_output(mav: MAVLink, t: Telemetry, now_us: int) -> MAVLinkMessage:
    return mav.nav_controller_output_encode(
        math.degrees(t.roll), math.degrees(t.pitch), _i16(t.nav_bearing_deg),
        _i16(t.target_bearing_deg), _int(t.wp_distance_m, 0, 65535), t.alt_error_m, 0.0, 0.0)


def _ekf_status_report(mav: MAVLink, t: Telemetry, now_us: int) -> MAVLinkMessage:
    return mav.ekf_status_report_encode(_int(t.ekf_flags, 0, 65535), *t.estimator_variances)


def _simstate(mav: MAVLink, t: Telemetry, now_us: int) -> MAVLinkMessage | None:
    truth = t.truth
    if truth is None:
        return None
    accel = t.imu.accel if t.imu is not None else (0.0, 0.0, 0.0)
    return mav.simstate_encode(truth.roll, truth.pitch, truth.yaw, *accel, *truth.rates_frd,
                               _deg7(truth.lat_deg), _deg7(truth.lon_deg))


def _vibration(mav: MAVLink, t: Telemetry, now_us: int) -> MAVLinkMessage:
    """VIBRATION of the one IMU: levels [m/s^2] and its clipping count as clipping_0 (1 and 2
    are the absent second and third IMU's, 0)."""
    vx, vy, vz = [v if math.isfinite(v) else 0.0 for v in t.vibration]
    clip = _int(t.accel_clipping, 0, 2**32 - 1)
    return mav.vibration_encode(max(0, t.t_us), vx, vy, vz, clip, 0, 0)


Builder = Callable[[MAVLink, Telemetry, int], MAVLinkMessage | None]

BUILDERS: MappingProxyType[str, Builder] = MappingProxyType({
    "SYS_STATUS": _sys_status, "SYSTEM_TIME": _system_time, "ATTITUDE": _attitude,
    "ATTITUDE_QUATERNION": _attitude_quaternion, "GLOBAL_POSITION_INT": _global_position_int,
    "LOCAL_POSITION_NED": _local_position_ned, "GPS_RAW_INT": _gps_raw_int, "VFR_HUD": _vfr_hud,
    "BATTERY_STATUS": _battery_status, "RAW_IMU": _raw_imu, "SCALED_IMU": _scaled_imu,
    "HIGHRES_IMU": _highres_imu, "SCALED_PRESSURE": _scaled_pressure,
    "SERVO_OUTPUT_RAW": _servo_output_raw, "RC_CHANNELS": _rc_channels,
    "EXTENDED_SYS_STATE": _extended_sys_state, "HOME_POSITION": _home_position,
    "GPS_GLOBAL_ORIGIN": _gps_global_origin, "MISSION_CURRENT": _mission_current,
    "NAV_CONTROLLER_OUTPUT": _nav_controller_output, "EKF_STATUS_REPORT": _ekf_status_report,
    "SIMSTATE": _simstate, "VIBRATION": _vibration,
})
"""Every streamable message and how it is built (None when the data is not there yet, e.g.
HOME_POSITION before home is set, SIMSTATE without a truth sample)."""

MESSAGE_IDS: MappingProxyType[str, int] = MappingProxyType({
    name: getattr(mavlink2, "MAVLINK_MSG_ID_" + name) for name in BUILDERS
})
NAMES_BY_ID: MappingProxyType[int, str] = MappingProxyType(
    {number: name for name, number in MESSAGE_IDS.items()})
ABSENT_SENSOR_MESSAGES: MappingProxyType[int, str] = MappingProxyType({
    mavlink2.MAVLINK_MSG_ID_SCALED_IMU2: "SCALED_IMU2: this board has one IMU",
    mavlink2.MAVLINK_MSG_ID_SCALED_IMU3: "SCALED_IMU3: this board has one IMU",
    mavlink2.MAVLINK_MSG_ID_SCALED_PRESSURE2: "SCALED_PRESSURE2: this board has one barometer",
})
"""Messages of sensors this board does not have: a request for one is refused (FAILED) with
this reason as STATUSTEXT."""


def _interval_of_rate(rate_hz: float) -> int:
    return round(1e6 / rate_hz) if rate_hz > 0 else 0


class _LinkStreams:
    """Stream state of one link: group rates, per-message overrides and the schedule."""

    def __init__(self) -> None:
        self.group_rate: dict[str, int | None] = dict.fromkeys(GROUPS)
        self.override_us: dict[str, int] = {}  # 0 = disabled
        self.schedule: dict[str, list[int]] = {}  # name -> [due_us, interval_us]

    def interval_us(self, name: str) -> int:
        """The interval of ``name`` on this link [us]; 0 = not sent."""
        if name in self.override_us:
            return self.override_us[name]
        group = GROUP_OF.get(name)
        if group is not None:
            rate = self.group_rate[group]
            if rate is not None:
                return _interval_of_rate(rate)
        return _interval_of_rate(DEFAULT_RATES_HZ.get(name, 0.0))


class StreamService:
    """Stream rates per link, REQUEST_DATA_STREAM, and the message builders for the command
    module (SET/GET_MESSAGE_INTERVAL, REQUEST_MESSAGE).

    Args:
        outbox: where the stream messages go (each on its own link)
        telemetry: the snapshot every message is built from
        params: the SRn_* stream-rate parameters (read at start, written by
            REQUEST_DATA_STREAM, watched for changes)
        link_count: how many links the server has
        clock: the update's simulated time
        alarm: told of a schedule that moves the next due message earlier
        stats: the server's counters
    """

    def __init__(self, outbox: Outbox, telemetry: TelemetryCache, params: ParamStore,
                 link_count: int, clock: Clock, alarm: Alarm, stats: Counter[str]) -> None:
        self._outbox = outbox
        self._telemetry = telemetry
        self._params = params
        self._clock = clock
        self._alarm = alarm
        self._stats = stats
        self._links = [_LinkStreams() for _ in range(link_count)]
        self._next_due_us = 0
        self._applying_param = False
        self.sent: dict[str, int] = {}
        try:
            params.on_change("SR", self._on_param)
        except ParamError:
            pass  # a parameter table without SRn_* rates: groups are set by messages only
        for link in range(min(3, len(self._links))):
            for group in GROUPS:
                name = f"SR{link}_{group}"
                if name in params and params.get(name) != 0:
                    self._links[link].group_rate[group] = int(params.get(name))
        for link in range(len(self._links)):
            self._reschedule(link)

    def handlers(self) -> dict[str, Handler]:
        return {"REQUEST_DATA_STREAM": self._on_request_data_stream}

    # --- scheduling ---------------------------------------------------------------------
    def tick(self, now_us: int) -> None:
        if now_us < self._next_due_us:
            return
        built: dict[str, MAVLinkMessage | None] = {}
        next_due = now_us + 3_600_000_000
        for index, link in enumerate(self._links):
            for name, entry in link.schedule.items():
                if entry[0] <= now_us:
                    entry[0] += entry[1]
                    if entry[0] <= now_us:
                        entry[0] = now_us + entry[1]
                    if name not in built:
                        built[name] = self.build(name)
                    message = built[name]
                    if message is not None:
                        self._outbox.send_on_link(index, message)
                        self.sent[name] = self.sent.get(name, 0) + 1
                if entry[0] < next_due:
                    next_due = entry[0]
        self._next_due_us = next_due

    def next_due_us(self) -> int:
        """When the next stream message is due on any link [us of simulated time]."""
        return self._next_due_us

    def build(self, name: str) -> MAVLinkMessage | None:
        """Build the message ``name`` from this update's telemetry (None if unavailable)."""
        try:
            return BUILDERS[name](self._outbox.mav, self._telemetry.get(), self._clock.now_us)
        except Exception:  # noqa: BLE001 - bad vehicle data must not stop the loop
            self._stats["build_error_" + name] += 1
            return None

    def _reschedule(self, link_index: int) -> None:
        link = self._links[link_index]
        now = self._clock.now_us
        schedule: dict[str, list[int]] = {}
        for name in BUILDERS:
            interval = link.interval_us(name)
            if interval <= 0:
                continue
            old = link.schedule.get(name)
            schedule[name] = [old[0], interval] if old and old[1] == interval else [now, interval]
        link.schedule = schedule
        for entry in schedule.values():
            if entry[0] < self._next_due_us:
                self._next_due_us = entry[0]
        self._alarm.wake_at(self._next_due_us)

    # --- rate changes -------------------------------------------------------------------
    def interval_us(self, link_index: int, name: str) -> int:
        """The current interval of ``name`` on a link [us], 0 if not sent."""
        return self._links[link_index].interval_us(name)

    def set_group_rate(self, link_index: int, group: str, rate_hz: int) -> None:
        """Set a stream group's rate on one link [Hz] (written to SRn_<group> for n < 3)."""
        rate = max(0, min(MAX_GROUP_RATE_HZ, int(rate_hz)))
        self._links[link_index].group_rate[group] = rate
        name = f"SR{link_index}_{group}"
        if link_index < 3 and name in self._params:
            self._applying_param = True
            try:
                self._params.set(name, rate)
            finally:
                self._applying_param = False
        self._reschedule(link_index)

    def set_message_interval(self, link_index: int, message_id: int, interval_us: int) -> Result:
        """SET_MESSAGE_INTERVAL on one link: -1 disables, 0 restores the default or group
        rate, > 0 sets the interval [us]."""
        name = NAMES_BY_ID.get(message_id)
        if name is None:
            return Result.DENIED
        link = self._links[link_index]
        if interval_us == -1:
            link.override_us[name] = 0
        elif interval_us == 0:
            link.override_us.pop(name, None)
        elif 0 < interval_us <= MAX_INTERVAL_US:
            link.override_us[name] = interval_us
        else:
            return Result.DENIED
        self._reschedule(link_index)
        return Result.ACCEPTED

    def _on_param(self, name: str, value: object) -> None:
        if self._applying_param:
            return
        prefix, _, group = name.partition("_")
        if not (prefix[2:].isdigit() and group in GROUPS):
            return
        link_index = int(prefix[2:])
        if link_index < len(self._links) and isinstance(value, int):
            self._links[link_index].group_rate[group] = value
            self._reschedule(link_index)

    def _on_request_data_stream(self, message: MAVLinkMessage, source: Source) -> None:
        rate = message.req_message_rate if message.start_stop else 0
        if message.req_stream_id == MAV_DATA_STREAM_ALL:
            for group in STREAM_IDS.values():
                self.set_group_rate(source.link, group, rate)
        elif message.req_stream_id in STREAM_IDS:
            self.set_group_rate(source.link, STREAM_IDS[message.req_stream_id], rate)
        else:
            self._stats["unknown_stream_id"] += 1
