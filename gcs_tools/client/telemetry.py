"""Telemetry: the latest vehicle state, aggregated from the vehicle's messages.

The core (gcs_tools.client.core) feeds every message of the vehicle to `Telemetry.update`.
Units: angles [deg] (ATTITUDE: FRD w.r.t. NED), altitudes [m], speeds [m/s], battery [V, A,
%], lat/lon [deg]; times [s] of the core's clock. A value is None until its message came.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

from gcs_tools.client.dialect import mavlink

LANDED_STATES = {0: "UNDEFINED", 1: "ON_GROUND", 2: "IN_AIR", 3: "TAKEOFF", 4: "LANDING"}
"""MAV_LANDED_STATE (EXTENDED_SYS_STATE.landed_state) names."""

GPS_FIX_NAMES = {0: "NO_GPS", 1: "NO_FIX", 2: "2D", 3: "3D", 4: "DGPS", 5: "RTK_FLOAT",
                 6: "RTK_FIXED", 7: "STATIC", 8: "PPP"}
"""GPS_FIX_TYPE (GPS_RAW_INT.fix_type) names."""

COPTER_MODES: dict[str, int] = {
    "STABILIZE": 0, "ACRO": 1, "ALT_HOLD": 2, "AUTO": 3, "GUIDED": 4, "LOITER": 5, "RTL": 6,
    "CIRCLE": 7, "LAND": 9, "DRIFT": 11, "SPORT": 13, "FLIP": 14, "AUTOTUNE": 15,
    "POSHOLD": 16, "BRAKE": 17, "THROW": 18, "AVOID_ADSB": 19, "GUIDED_NOGPS": 20,
    "SMART_RTL": 21, "FLOWHOLD": 22, "FOLLOW": 23, "ZIGZAG": 24, "SYSTEMID": 25,
    "AUTOROTATE": 26, "AUTO_RTL": 27, "TURTLE": 28,
}
"""ArduCopter flight modes: name -> HEARTBEAT custom_mode."""


def mode_number(name: str) -> int:
    """ArduCopter custom_mode of a mode name (case-insensitive) or of a number given as text."""
    key = name.strip().upper()
    if key in COPTER_MODES:
        return COPTER_MODES[key]
    if key.isdigit() and int(key) in COPTER_MODES.values():
        return int(key)
    raise ValueError(f"unknown ArduCopter mode {name!r} (known: {', '.join(COPTER_MODES)})")


def mode_name(number: int) -> str:
    """Name of an ArduCopter custom_mode; `MODE(n)` for a number Copter does not define."""
    for name, value in COPTER_MODES.items():
        if value == number:
            return name
    return f"MODE({number})"


@dataclass
class StatusText:
    """One (reassembled) STATUSTEXT: `at` [s of the clock], MAV_SEVERITY, text."""

    at: float
    severity: int
    text: str


@dataclass
class Telemetry:
    """The latest vehicle state, fed by `update(message, now)` with every message of the
    vehicle (units in the module docstring). ``rates_dps``: ATTITUDE's body rates (roll,
    pitch, yaw speed) [deg/s]; ``mission_seq``: MISSION_CURRENT.seq; ``home``: lat, lon
    [deg], alt MSL [m] of HOME_POSITION."""

    mode: int | None = None
    armed: bool | None = None
    system_status: int | None = None
    roll_deg: float | None = None
    pitch_deg: float | None = None
    yaw_deg: float | None = None
    rates_dps: tuple[float, float, float] | None = None
    lat_deg: float | None = None
    lon_deg: float | None = None
    alt_msl_m: float | None = None
    relative_alt_m: float | None = None
    climb_mps: float | None = None
    groundspeed_mps: float | None = None
    heading_deg: float | None = None
    battery_v: float | None = None
    battery_a: float | None = None
    battery_pct: int | None = None
    gps_fix: int | None = None
    satellites: int | None = None
    landed_state: int | None = None
    mission_seq: int | None = None
    home: tuple[float, float, float] | None = None
    last_text: StatusText | None = None
    texts: deque[StatusText] = field(default_factory=lambda: deque(maxlen=100))
    heartbeats: int = 0
    last_message_at: float | None = None
    _chunks: dict[int, list[str]] = field(default_factory=dict, repr=False)

    @property
    def mode_name(self) -> str | None:
        return None if self.mode is None else mode_name(self.mode)

    def update(self, msg: object, now: float) -> None:
        """Take what `msg` (a pymavlink message of the vehicle) says; `now` [s]."""
        self.last_message_at = now
        handler = getattr(self, "_on_" + msg.get_type(), None)
        if handler is not None:
            handler(msg, now)

    def _on_HEARTBEAT(self, msg, now: float) -> None:
        self.heartbeats += 1
        self.mode = msg.custom_mode
        self.armed = bool(msg.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
        self.system_status = msg.system_status

    def _on_ATTITUDE(self, msg, now: float) -> None:
        self.roll_deg = math.degrees(msg.roll)
        self.pitch_deg = math.degrees(msg.pitch)
        self.yaw_deg = math.degrees(msg.yaw) % 360.0
        self.rates_dps = (math.degrees(msg.rollspeed), math.degrees(msg.pitchspeed),
                          math.degrees(msg.yawspeed))

    def _on_GLOBAL_POSITION_INT(self, msg, now: float) -> None:
        if msg.lat != 0 or msg.lon != 0:
            self.lat_deg = msg.lat * 1e-7
            self.lon_deg = msg.lon * 1e-7
        self.alt_msl_m = msg.alt * 1e-3
        self.relative_alt_m = msg.relative_alt * 1e-3
        self.groundspeed_mps = math.hypot(msg.vx, msg.vy) * 0.01
        self.climb_mps = -msg.vz * 0.01
        if msg.hdg != 65535:
            self.heading_deg = msg.hdg * 0.01

    def _on_VFR_HUD(self, msg, now: float) -> None:
        self.groundspeed_mps = float(msg.groundspeed)
        self.climb_mps = float(msg.climb)
        self.heading_deg = float(msg.heading)

    def _on_SYS_STATUS(self, msg, now: float) -> None:
        if msg.voltage_battery not in (0, 65535):
            self.battery_v = msg.voltage_battery * 1e-3
        self.battery_a = None if msg.current_battery == -1 else msg.current_battery * 0.01
        self.battery_pct = None if msg.battery_remaining == -1 else msg.battery_remaining

    def _on_GPS_RAW_INT(self, msg, now: float) -> None:
        self.gps_fix = msg.fix_type
        self.satellites = None if msg.satellites_visible == 255 else msg.satellites_visible

    def _on_EXTENDED_SYS_STATE(self, msg, now: float) -> None:
        self.landed_state = msg.landed_state

    def _on_MISSION_CURRENT(self, msg, now: float) -> None:
        self.mission_seq = msg.seq

    def _on_HOME_POSITION(self, msg, now: float) -> None:
        self.home = (msg.latitude * 1e-7, msg.longitude * 1e-7, msg.altitude * 1e-3)

    def _on_STATUSTEXT(self, msg, now: float) -> None:
        text = msg.text if isinstance(msg.text, str) else msg.text.decode("utf-8", "replace")
        text = text.rstrip("\0")
        chunk_id = getattr(msg, "id", 0)
        if chunk_id:
            parts = self._chunks.setdefault(chunk_id, [])
            parts.append(text)
            if len(text) >= 50:  # a full chunk: more follow
                return
            text = "".join(self._chunks.pop(chunk_id))
        entry = StatusText(now, msg.severity, text)
        self.texts.append(entry)
        self.last_text = entry

    def texts_since(self, since: float, max_severity: int = mavlink.MAV_SEVERITY_WARNING
                    ) -> list[str]:
        """Texts received at or after `since` with severity at most `max_severity` (the
        warnings, errors and criticals that explain a refusal), oldest first, no repeats."""
        found: list[str] = []
        for entry in self.texts:
            if entry.at >= since and entry.severity <= max_severity and entry.text not in found:
                found.append(entry.text)
        return found
