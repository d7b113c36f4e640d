"""Identity: HEARTBEAT at 1 Hz (and once more right after an arm or mode change),
AUTOPILOT_VERSION, and the GCS heartbeats that feed the vehicle's GCS failsafe.

HEARTBEAT: type MAV_TYPE_QUADROTOR (2), autopilot MAV_AUTOPILOT_ARDUPILOTMEGA (3), base_mode
from ``firmware_emul.vehicle.modes.base_mode`` (ArduCopter's bits: CUSTOM_MODE_ENABLED,
STABILIZE_ENABLED, MANUAL_INPUT_ENABLED always, GUIDED_ENABLED in the navigating modes,
SAFETY_ARMED when armed), custom_mode and system_status from the telemetry.

AUTOPILOT_VERSION reports ArduCopter 4.5.0 (flight_sw_version 0x040500FF): clients switch
features on ArduPilot's version (QGroundControl's ArduPilot plugin and MAVProxy treat 4.x as the
current MAVLink 2 / MISSION_INT / COMMAND_INT behaviour), and 4.5 is the Copter release whose
conventions this vehicle follows.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable

from firmware_emul.mavlink.context import Clock, Handler, Outbox, Source, TelemetryCache
from firmware_emul.mavlink.dialect import MAVLinkMessage, mavlink2
from firmware_emul.vehicle.modes import base_mode
from firmware_emul.vehicle_api import Telemetry

GcsHeartbeatSink = Callable[[int, int], None]
"""Told (GCS system id, simulated time [us]) of every GCS heartbeat (VehicleApi.gcs_heartbeat:
the GCS failsafe)."""

HEARTBEAT_PERIOD_US = 1_000_000
"""HEARTBEAT every 1 s of simulated time."""

MAV_TYPE_QUADROTOR = 2
MAV_TYPE_GCS = 6
MAV_AUTOPILOT_ARDUPILOTMEGA = 3
MAV_AUTOPILOT_INVALID = 8

FLIGHT_SW_MAJOR, FLIGHT_SW_MINOR, FLIGHT_SW_PATCH = 4, 5, 0
FLIGHT_SW_VERSION = (FLIGHT_SW_MAJOR << 24) | (FLIGHT_SW_MINOR << 16) | (FLIGHT_SW_PATCH << 8) | 255
"""major<<24 | minor<<16 | patch<<8 | 255 (FIRMWARE_VERSION_TYPE_OFFICIAL): ArduCopter 4.5.0."""

UID_BASE = 0x484F524E45540000
"""AUTOPILOT_VERSION.uid = this ("HORNET" in ASCII, then zeros) | sysid: stable per vehicle."""

_CAP = mavlink2
CAPABILITIES = (
    _CAP.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT
    | _CAP.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
    | _CAP.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    | _CAP.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
    | _CAP.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
    | _CAP.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
    | _CAP.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
    | _CAP.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    | _CAP.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE
    | _CAP.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY
)
"""What AUTOPILOT_VERSION advertises (no FTP: the FTP module only answers with NAKs)."""


def heartbeat_base_mode(custom_mode: int, armed: bool) -> int:
    """base_mode of ``custom_mode`` (ArduCopter's bits); an unknown mode number gets the bits
    every mode has (CUSTOM_MODE_ENABLED | STABILIZE | MANUAL_INPUT, plus SAFETY_ARMED)."""
    try:
        return base_mode(custom_mode, armed)
    except ValueError:
        return base_mode(0, armed)


class HeartbeatService:
    """HEARTBEAT scheduling, AUTOPILOT_VERSION, and GCS heartbeat intake.

    Args:
        outbox: where HEARTBEAT goes (every link)
        telemetry: the snapshot HEARTBEAT reports; watched for arm and mode changes
        gcs_heartbeat: told of every GCS heartbeat (the vehicle's GCS failsafe)
        sysid: our system id (a HEARTBEAT from it is another vehicle's echo; the uid)
        clock: the update's simulated time
        stats: the server's counters
    """

    def __init__(self, outbox: Outbox, telemetry: TelemetryCache,
                 gcs_heartbeat: GcsHeartbeatSink, sysid: int, clock: Clock,
                 stats: Counter[str]) -> None:
        self._outbox = outbox
        self._telemetry = telemetry
        self._gcs_heartbeat = gcs_heartbeat
        self._sysid = sysid
        self._clock = clock
        self._stats = stats
        self._due_us = 0
        self._last_state: tuple[bool, int] | None = None
        self.sent = 0
        telemetry.observe(self._observe)

    def handlers(self) -> dict[str, Handler]:
        return {"HEARTBEAT": self._on_heartbeat}

    def tick(self, now_us: int) -> None:
        if now_us >= self._due_us:
            self.send_heartbeat()
            self._due_us += HEARTBEAT_PERIOD_US
            if self._due_us <= now_us:
                self._due_us = now_us + HEARTBEAT_PERIOD_US

    def next_due_us(self) -> int:
        """When the next HEARTBEAT is due [us of simulated time]."""
        return self._due_us

    def heartbeat(self, telemetry: Telemetry) -> MAVLinkMessage:
        """HEARTBEAT of a telemetry snapshot (a mode or status out of range reads 0)."""
        custom_mode = telemetry.custom_mode if 0 <= telemetry.custom_mode <= 0xFFFFFFFF else 0
        system_status = telemetry.system_status if 0 <= telemetry.system_status <= 8 else 0
        return self._outbox.mav.heartbeat_encode(
            MAV_TYPE_QUADROTOR, MAV_AUTOPILOT_ARDUPILOTMEGA,
            heartbeat_base_mode(custom_mode, telemetry.armed), custom_mode, system_status)

    def send_heartbeat(self) -> None:
        """Send one HEARTBEAT on every link now."""
        telemetry = self._telemetry.get()
        self._last_state = (telemetry.armed, telemetry.custom_mode)
        self._outbox.send(self.heartbeat(telemetry))
        self.sent += 1

    def _observe(self, telemetry: Telemetry) -> None:
        state = (telemetry.armed, telemetry.custom_mode)
        if self._last_state is not None and state != self._last_state:
            self.send_heartbeat()

    def autopilot_version(self) -> MAVLinkMessage:
        """AUTOPILOT_VERSION of this vehicle."""
        return self._outbox.mav.autopilot_version_encode(
            CAPABILITIES, FLIGHT_SW_VERSION, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0,
            UID_BASE | self._sysid)

    def _on_heartbeat(self, message: MAVLinkMessage, source: Source) -> None:
        if source.sysid == self._sysid:
            self._stats["own_sysid_heartbeat"] += 1
            return
        if message.type == MAV_TYPE_GCS or message.autopilot == MAV_AUTOPILOT_INVALID:
            self._gcs_heartbeat(source.sysid, self._clock.now_us)
        else:
            self._stats["other_vehicle_heartbeat"] += 1
