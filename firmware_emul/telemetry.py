"""What the firmware reports: the ``vehicle_api.Telemetry`` snapshot the MAVLink streams read,
the sensor health of SYS_STATUS, and the sensor state the pre-arm checks read.

Built on demand (at stream rates, not every tick) from the firmware's estimates, sensors,
arming, modes, failsafes and navigation frame.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from firmware_emul.vehicle.arming import PrearmInputs
from firmware_emul.vehicle.land_detector import landed_state
from firmware_emul.vehicle.modes import system_status
from firmware_emul.vehicle_api import SensorHealth, Telemetry

if TYPE_CHECKING:
    from firmware_emul.firmware import Firmware

EKF_FLAGS_ATTITUDE = 1 | 2 | 4  # attitude, horizontal and vertical velocity
EKF_FLAGS_POSITION = 8 | 16 | 32 | 128 | 256  # pos horiz rel/abs, vert abs, const pos, pred


def prearm_inputs(fw: Firmware) -> PrearmInputs:
    """The sensor and estimator state the arming checks read."""
    health = {s.name: s.health() for s in fw.sensors.all()}
    att = fw.ahrs.estimate()
    imu = fw.sensors.imu.latest()
    accel = math.sqrt(sum(a * a for a in imu.accel)) if imu else 0.0
    fix = fw.sensors.gps.latest()
    return PrearmInputs(
        gyro_healthy=health["IMU"].healthy, accel_healthy=health["IMU"].healthy,
        baro_healthy=health["Baro"].healthy, compass_healthy=health["Compass"].healthy,
        gps_healthy=health["GPS"].healthy, gps_fix_type=fix.fix_type if fix else 0,
        ahrs_converged=att.converged, position_valid=fw.position_valid,
        roll=att.roll, pitch=att.pitch, gyro_p=att.rates[0], gyro_q=att.rates[1],
        gyro_r=att.rates[2], accel_magnitude=accel, battery_voltage=fw.battery_voltage,
    )


def sensor_health(fw: Firmware) -> SensorHealth:
    """Present / enabled / healthy of each sensor class (SYS_STATUS), and the pre-arm verdict."""
    h = {s.name: s.health() for s in fw.sensors.all()}

    def trio(name: str) -> tuple[bool, bool, bool]:
        probe = h[name].probe
        present = probe is not None and probe.ok or name == "GPS"
        return (present, present, h[name].healthy)

    imu = trio("IMU")
    converged = fw.ahrs.estimate().converged
    prearm = not fw.arming.failures(prearm_inputs(fw), fw.modes.mode)
    return SensorHealth(
        gyro=imu, accel=imu, mag=trio("Compass"), baro=trio("Baro"), gps=trio("GPS"),
        battery=trio("Battery"), ahrs=(True, True, converged),
        motors=(True, fw.arming.armed, True), prearm_ok=prearm,
    )


def build_telemetry(fw: Firmware) -> Telemetry:
    """The vehicle's snapshot for the MAVLink streams (units and frames: ``Telemetry``)."""
    att = fw.ahrs.estimate()
    nav = fw.nav_state(att)
    alt = fw.altitude.estimate()
    fix = fw.sensors.gps.latest()
    frame = fw.frame
    origin = frame.origin
    home = frame.home
    lat = lon = 0.0
    # The baro is zeroed at the altitude of the first home; a home moved later (DO_SET_HOME)
    # changes the relative altitude, not the altitude above the sea.
    alt_msl = frame.zero_msl + alt.altitude
    relative_alt = alt_msl - home[2] if home else alt.altitude
    if origin is not None and nav.position_valid:
        lat, lon = frame.to_latlon(nav.north, nav.east)
    target = fw.nav.target_ne
    wp_dist = math.hypot(target[0] - nav.north, target[1] - nav.east) if target else 0.0
    bearing = (math.degrees(math.atan2(target[1] - nav.east, target[0] - nav.north)) % 360.0
               if target else 0.0)
    capacity = fw.params.as_float("BATT_CAPACITY")
    remaining = (-1 if capacity <= 0 else
                 max(0, min(100, round(100.0 * (1.0 - fw.consumed_mah / capacity)))))
    mode = fw.modes.mode
    failsafe = (fw.gcs_failsafe.active or fw.battery_failsafe.active
                or fw.sensor_failsafe.active or fw.fence.active or fw.failsafes.position_lost)
    landing = fw.flight_mode.info.is_landing or fw.nav.landing
    flags = EKF_FLAGS_ATTITUDE if att.converged else 0
    if nav.position_valid:
        flags |= EKF_FLAGS_POSITION
    pos = fw.position.estimate()
    groundspeed = math.hypot(nav.v_north, nav.v_east)
    return Telemetry(
        t_us=fw.now_us, armed=fw.arming.armed, custom_mode=int(mode),
        system_status=system_status(True, fw.landed, failsafe),
        landed_state=landed_state(fw.landed, landing and fw.arming.armed, fw.nav.taking_off),
        roll=att.roll, pitch=att.pitch, yaw=att.yaw, rollspeed=att.rates[0],
        pitchspeed=att.rates[1], yawspeed=att.rates[2], quaternion=att.q,
        attitude_valid=att.converged,
        lat_deg=lat, lon_deg=lon, alt_msl_m=alt_msl, relative_alt_m=relative_alt,
        position_ned=(nav.north, nav.east, -alt.altitude),
        velocity_ned=(nav.v_north, nav.v_east, -alt.climb_rate),
        position_valid=nav.position_valid, heading_deg=math.degrees(att.yaw) % 360.0,
        groundspeed=groundspeed, climb_rate=alt.climb_rate,
        throttle_pct=round(100.0 * sum(fw.motors) / 4.0),
        battery_voltage_v=fw.battery_voltage, battery_current_a=fw.battery_current,
        battery_consumed_mah=fw.consumed_mah, battery_remaining_pct=remaining,
        health=sensor_health(fw), motors=fw.motors, home=home, origin=origin,
        imu=fw.sensors.imu.latest(), mag=fw.sensors.compass.latest(),
        baro=fw.sensors.baro.latest(), gps=fix,
        mission_current=fw.mission_executor.index,
        wp_distance_m=wp_dist, nav_bearing_deg=bearing, target_bearing_deg=bearing,
        alt_error_m=(fw.nav.target_alt or alt.altitude) - alt.altitude,
        rc_channels=fw.rc_channels, ekf_flags=flags,
        estimator_variances=(pos.vel_std, pos.pos_std, 0.1, 0.05, 0.0),
        truth=fw.truth, fence_enabled=bool(fw.fence.config.enable),
        fence_breached=fw.fence.active, mission_count=len(fw.missions[0]),
        vibration=fw.sensors.imu.vibration.levels(),
        accel_clipping=fw.sensors.imu.vibration.clipping,
    )
