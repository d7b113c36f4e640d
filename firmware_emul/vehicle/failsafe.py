"""Failsafe monitors driven by simulated time: GCS heartbeat loss, battery low/critical and
loss of the sensor link.

Each monitor is polled by the firmware (e.g. at 10 Hz) and returns a ``FailsafeEvent`` only when
its state changes: when it triggers (with the action to take and a STATUSTEXT-like message) and,
for the GCS and sensor monitors, when the cause goes away. The caller turns an event's action
into a mode change (``ModeManager.request(..., ignore_checks=True)``) or a forced disarm, and
reports system_status CRITICAL while any monitor is ``active``.

Actions, as ArduCopter's failsafe handling resolves them (``resolve_action``): nothing while
disarmed; a disarm when landed (should_disarm_on_failsafe); RTL becomes LAND without a position
estimate (set_mode_RTL_or_land_with_pause); SmartRTL is not implemented and maps to RTL or LAND
as the parameter's fallback says.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum

from firmware_emul.vehicle.modes import Mode
from firmware_emul.vehicle.params import ParamStore

MAV_SEVERITY_CRITICAL = 2
MAV_SEVERITY_WARNING = 4
MAV_SEVERITY_INFO = 6


class FailsafeAction(IntEnum):
    """What the firmware does when a failsafe triggers."""

    NONE = 0
    LAND = 1
    RTL = 2
    DISARM = 3


ACTION_MODE: dict[FailsafeAction, Mode] = {FailsafeAction.LAND: Mode.LAND,
                                           FailsafeAction.RTL: Mode.RTL}
"""The mode each mode-changing action requests."""


@dataclass(frozen=True, slots=True)
class FailsafeEvent:
    """A change of one monitor's state.

    Attributes:
        source: "GCS", "BATTERY" or "SENSORS"
        triggered: True when the failsafe starts (or escalates), False when it clears
        action: what to do now (NONE for a clear)
        message: STATUSTEXT text, e.g. "Failsafe: GCS lost; RTL"
        severity: MAV_SEVERITY of the message (CRITICAL on trigger, INFO on clear)
    """

    source: str
    triggered: bool
    action: FailsafeAction
    message: str
    severity: int

    @property
    def mode(self) -> Mode | None:
        """The mode to switch to (LAND or RTL), or None."""
        return ACTION_MODE.get(self.action)


def resolve_action(wanted: FailsafeAction, armed: bool, landed: bool,
                   position_ok: bool) -> FailsafeAction:
    """The action to take for a configured one: NONE while disarmed, DISARM when landed,
    LAND instead of RTL without a position estimate."""
    if wanted == FailsafeAction.NONE or not armed:
        return FailsafeAction.NONE
    if landed:
        return FailsafeAction.DISARM
    if wanted == FailsafeAction.RTL and not position_ok:
        return FailsafeAction.LAND
    return wanted


def _action_text(action: FailsafeAction) -> str:
    return {FailsafeAction.NONE: "no action", FailsafeAction.LAND: "LAND",
            FailsafeAction.RTL: "RTL", FailsafeAction.DISARM: "disarming"}[action]


def _check_time(label: str, value: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or value < 0:
        raise ValueError(f"{label} must be an int >= 0 us, got {value!r}")


def _check_choice(label: str, value: int, hi: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= hi:
        raise ValueError(f"{label} must be an int in [0, {hi}], got {value!r}")


# --- GCS heartbeat loss ----------------------------------------------------------------------
@dataclass(frozen=True)
class GcsFailsafeConfig:
    """GCS failsafe settings.

    Attributes:
        enable: FS_GCS_ENABLE (0 off, 1 RTL, 2 continue in AUTO else RTL, 3 RTL (SmartRTL or
            RTL), 4 LAND (SmartRTL or LAND), 5 LAND) (default 0)
        timeout_us: FS_GCS_TIMEOUT [us] (default 5 s)
        gcs_sysid: SYSID_MYGCS, the system id whose heartbeats count (default 255)
    """

    enable: int = 0
    timeout_us: int = 5_000_000
    gcs_sysid: int = 255

    def __post_init__(self) -> None:
        _check_choice("FS_GCS_ENABLE", self.enable, 5)
        _check_time("FS_GCS_TIMEOUT", self.timeout_us)
        _check_choice("SYSID_MYGCS", self.gcs_sysid, 255)

    @classmethod
    def from_params(cls, params: ParamStore) -> GcsFailsafeConfig:
        """From FS_GCS_ENABLE, FS_GCS_TIMEOUT [s] and SYSID_MYGCS."""
        return cls(
            enable=int(params.get("FS_GCS_ENABLE")),
            timeout_us=round(params.get("FS_GCS_TIMEOUT") * 1_000_000),
            gcs_sysid=int(params.get("SYSID_MYGCS")),
        )

    def action(self, mode: Mode) -> FailsafeAction:
        """The configured action in ``mode`` (before ``resolve_action``)."""
        if self.enable == 0 or (self.enable == 2 and mode == Mode.AUTO):
            return FailsafeAction.NONE
        if self.enable in (4, 5) or mode == Mode.LAND:
            return FailsafeAction.LAND  # a landing in progress continues
        return FailsafeAction.RTL


class GcsFailsafe:
    """Heartbeat-loss monitor: triggers when no HEARTBEAT from SYSID_MYGCS has arrived for
    FS_GCS_TIMEOUT, only after one has been seen; clears on the next heartbeat."""

    def __init__(self, config: GcsFailsafeConfig | None = None) -> None:
        self._config = config if config is not None else GcsFailsafeConfig()
        self._last_heartbeat_us: int | None = None
        self._active = False

    @property
    def active(self) -> bool:
        """The failsafe is in effect."""
        return self._active

    @property
    def last_heartbeat_us(self) -> int | None:
        """Time of the latest GCS heartbeat [us]; None before the first."""
        return self._last_heartbeat_us

    def set_config(self, config: GcsFailsafeConfig) -> None:
        """New settings (e.g. after FS_GCS_ENABLE changed); disabling clears the failsafe at the
        next check."""
        self._config = config

    def heartbeat(self, sysid: int, now_us: int) -> None:
        """Record a HEARTBEAT from system ``sysid`` (others than SYSID_MYGCS are ignored)."""
        _check_time("heartbeat time", now_us)
        if sysid == self._config.gcs_sysid:
            self._last_heartbeat_us = now_us

    def check(self, now_us: int, mode: Mode, armed: bool, landed: bool,
              position_ok: bool) -> FailsafeEvent | None:
        """The state change at ``now_us``, if any."""
        _check_time("time", now_us)
        c = self._config
        lost = (
            c.enable != 0
            and self._last_heartbeat_us is not None
            and now_us - self._last_heartbeat_us > c.timeout_us
        )
        if lost and not self._active:
            self._active = True
            action = resolve_action(c.action(mode), armed, landed, position_ok)
            return FailsafeEvent("GCS", True, action,
                                 f"Failsafe: GCS lost; {_action_text(action)}",
                                 MAV_SEVERITY_CRITICAL)
        if not lost and self._active:
            self._active = False
            return FailsafeEvent("GCS", False, FailsafeAction.NONE,
                                 "Failsafe: GCS back; cleared", MAV_SEVERITY_INFO)
        return None


# --- battery ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class BatteryFailsafeConfig:
    """Battery failsafe settings (a threshold of 0 disables it).

    Attributes:
        low_voltage, critical_voltage: BATT_LOW_VOLT, BATT_CRT_VOLT [V] (14.0, 13.2)
        low_timer_us: BATT_LOW_TIMER [us]: the voltage must stay below a threshold this long
            (default 10 s)
        capacity_mah: BATT_CAPACITY [mAh] (5000)
        low_mah, critical_mah: BATT_LOW_MAH, BATT_CRT_MAH: remaining capacity thresholds [mAh]
            (0, 0)
        low_action, critical_action: BATT_FS_LOW_ACT, BATT_FS_CRT_ACT (0 none, 1 LAND, 2 RTL,
            3 RTL (SmartRTL or RTL), 4 LAND (SmartRTL or LAND)) (0, 0)
    """

    low_voltage: float = 14.0
    critical_voltage: float = 13.2
    low_timer_us: int = 10_000_000
    capacity_mah: float = 5000.0
    low_mah: float = 0.0
    critical_mah: float = 0.0
    low_action: int = 0
    critical_action: int = 0

    def __post_init__(self) -> None:
        for name in ("low_voltage", "critical_voltage", "capacity_mah", "low_mah",
                     "critical_mah"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"BatteryFailsafeConfig.{name} must be finite and >= 0, "
                                 f"got {value!r}")
        _check_time("BATT_LOW_TIMER", self.low_timer_us)
        _check_choice("BATT_FS_LOW_ACT", self.low_action, 4)
        _check_choice("BATT_FS_CRT_ACT", self.critical_action, 4)

    @classmethod
    def from_params(cls, params: ParamStore) -> BatteryFailsafeConfig:
        """From the BATT_* parameters."""
        return cls(
            low_voltage=float(params.get("BATT_LOW_VOLT")),
            critical_voltage=float(params.get("BATT_CRT_VOLT")),
            low_timer_us=int(params.get("BATT_LOW_TIMER")) * 1_000_000,
            capacity_mah=float(params.get("BATT_CAPACITY")),
            low_mah=float(params.get("BATT_LOW_MAH")),
            critical_mah=float(params.get("BATT_CRT_MAH")),
            low_action=int(params.get("BATT_FS_LOW_ACT")),
            critical_action=int(params.get("BATT_FS_CRT_ACT")),
        )


BATTERY_ACTIONS = (FailsafeAction.NONE, FailsafeAction.LAND, FailsafeAction.RTL,
                   FailsafeAction.RTL, FailsafeAction.LAND)
"""BATT_FS_*_ACT value -> action (3 SmartRTL-or-RTL and 4 SmartRTL-or-LAND use the fallback)."""

BATTERY_OK, BATTERY_LOW, BATTERY_CRITICAL = 0, 1, 2


class BatteryFailsafe:
    """Low and critical battery monitor: voltage below its threshold for BATT_LOW_TIMER, or
    remaining capacity below its threshold (at once). Latches as in ArduPilot (a loaded pack's
    voltage recovers at rest, so the failsafe does not clear); critical may follow low."""

    def __init__(self, config: BatteryFailsafeConfig | None = None) -> None:
        self._config = config if config is not None else BatteryFailsafeConfig()
        self._level = BATTERY_OK
        self._low_since_us: int | None = None
        self._critical_since_us: int | None = None
        self._empty = False

    @property
    def empty(self) -> bool:
        """The pack's capacity has been used up (latched)."""
        return self._empty

    def check_empty(self, voltage: float, consumed_mah: float) -> FailsafeEvent | None:
        """Once, when the consumed charge reaches BATT_CAPACITY (0 = unknown capacity: never):
        a CRITICAL "Battery 1 is empty" report. It takes no action of its own (the low and
        critical failsafes act as configured)."""
        c = self._config
        if self._empty or c.capacity_mah <= 0.0 or consumed_mah < c.capacity_mah:
            return None
        self._empty = True
        return FailsafeEvent(
            "BATTERY", True, FailsafeAction.NONE,
            f"Battery 1 is empty: {voltage:.2f} V, {consumed_mah:.0f} mAh used of "
            f"{c.capacity_mah:.0f} mAh", MAV_SEVERITY_CRITICAL)

    @property
    def level(self) -> int:
        """BATTERY_OK (0), BATTERY_LOW (1) or BATTERY_CRITICAL (2)."""
        return self._level

    @property
    def active(self) -> bool:
        """A battery failsafe is in effect."""
        return self._level != BATTERY_OK

    def set_config(self, config: BatteryFailsafeConfig) -> None:
        """New settings from the next check on."""
        self._config = config

    def check(self, now_us: int, voltage: float, consumed_mah: float, armed: bool,
              landed: bool, position_ok: bool) -> FailsafeEvent | None:
        """The state change at ``now_us`` for a measured ``voltage`` [V] and ``consumed_mah``
        [mAh], if any."""
        _check_time("time", now_us)
        if not (math.isfinite(voltage) and math.isfinite(consumed_mah)):
            raise ValueError(f"battery readings must be finite: voltage={voltage!r}, "
                             f"consumed_mah={consumed_mah!r}")
        c = self._config
        remaining = c.capacity_mah - consumed_mah
        self._low_since_us = _below_since(self._low_since_us, voltage, c.low_voltage, now_us)
        self._critical_since_us = _below_since(self._critical_since_us, voltage,
                                               c.critical_voltage, now_us)
        critical = (
            _held(self._critical_since_us, now_us, c.low_timer_us)
            or (c.critical_mah > 0.0 and remaining < c.critical_mah)
        )
        low = critical or (
            _held(self._low_since_us, now_us, c.low_timer_us)
            or (c.low_mah > 0.0 and remaining < c.low_mah)
        )
        level = BATTERY_CRITICAL if critical else BATTERY_LOW if low else BATTERY_OK
        if level <= self._level:
            return None
        self._level = level
        wanted = BATTERY_ACTIONS[c.critical_action if critical else c.low_action]
        action = resolve_action(wanted, armed, landed, position_ok)
        word = "critical" if critical else "low"
        return FailsafeEvent(
            "BATTERY", True, action,
            f"Failsafe: battery {word} ({voltage:.2f} V, {consumed_mah:.0f} mAh used); "
            f"{_action_text(action)}",
            MAV_SEVERITY_CRITICAL,
        )


def _below_since(since_us: int | None, voltage: float, threshold: float,
                 now_us: int) -> int | None:
    if threshold <= 0.0 or voltage >= threshold:
        return None
    return now_us if since_us is None else since_us


def _held(since_us: int | None, now_us: int, duration_us: int) -> bool:
    return since_us is not None and now_us - since_us >= duration_us


# --- sensor link -----------------------------------------------------------------------------
@dataclass(frozen=True)
class SensorFailsafeConfig:
    """Sensor-link failsafe settings (ours).

    Attributes:
        enable: FS_SENS_ENABLE (0 off, 1 LAND then disarm) (default 1)
        timeout_us: FS_SENS_TIMEOUT: firmware time without a sensor frame [us] (500 ms)
        disarm_after_us: FS_SENS_DISARM: time after the LAND at which to disarm [us] (3 s)
    """

    enable: int = 1
    timeout_us: int = 500_000
    disarm_after_us: int = 3_000_000

    def __post_init__(self) -> None:
        _check_choice("FS_SENS_ENABLE", self.enable, 1)
        _check_time("FS_SENS_TIMEOUT", self.timeout_us)
        _check_time("FS_SENS_DISARM", self.disarm_after_us)

    @classmethod
    def from_params(cls, params: ParamStore) -> SensorFailsafeConfig:
        """From FS_SENS_ENABLE, FS_SENS_TIMEOUT [ms] and FS_SENS_DISARM [s]."""
        return cls(
            enable=int(params.get("FS_SENS_ENABLE")),
            timeout_us=int(params.get("FS_SENS_TIMEOUT")) * 1000,
            disarm_after_us=round(params.get("FS_SENS_DISARM") * 1_000_000),
        )


class SensorLinkFailsafe:
    """Sensor-link monitor: triggers LAND after FS_SENS_TIMEOUT of firmware time without a
    frame, then a forced disarm FS_SENS_DISARM later; clears when frames arrive again. Before
    the first frame it stays quiet (nothing to lose yet). Only a caller that runs the
    firmware's clock on without frames (``Firmware.idle``, in-process) can trip it: in the
    firmware process the clock is the physics' frames, so a silent physics pauses the flight
    instead (docs/link-protocol.md section 5)."""

    def __init__(self, config: SensorFailsafeConfig | None = None) -> None:
        self._config = config if config is not None else SensorFailsafeConfig()
        self._stage = 0  # 0 ok, 1 LAND sent, 2 disarm sent

    @property
    def active(self) -> bool:
        """The failsafe is in effect."""
        return self._stage != 0

    def set_config(self, config: SensorFailsafeConfig) -> None:
        """New settings from the next check on."""
        self._config = config

    def check(self, now_us: int, last_sensor_us: int | None, armed: bool,
              landed: bool) -> FailsafeEvent | None:
        """The state change at firmware time ``now_us`` given the time the latest sensor frame
        arrived (``last_sensor_us``, None before the first), if any."""
        _check_time("time", now_us)
        c = self._config
        if last_sensor_us is None or c.enable == 0:
            silence = 0
        else:
            _check_time("last sensor frame time", last_sensor_us)
            silence = now_us - last_sensor_us
        if silence <= c.timeout_us:
            if self._stage == 0:
                return None
            self._stage = 0
            return FailsafeEvent("SENSORS", False, FailsafeAction.NONE,
                                 "Failsafe: sensors back; cleared", MAV_SEVERITY_INFO)
        if self._stage == 0:
            self._stage = 1
            action = resolve_action(FailsafeAction.LAND, armed, landed, False)
            return FailsafeEvent("SENSORS", True, action,
                                 f"Failsafe: sensor link lost; {_action_text(action)}",
                                 MAV_SEVERITY_CRITICAL)
        if self._stage == 1 and silence > c.timeout_us + c.disarm_after_us:
            self._stage = 2
            action = FailsafeAction.DISARM if armed else FailsafeAction.NONE
            return FailsafeEvent("SENSORS", True, action,
                                 f"Failsafe: sensor link lost; {_action_text(action)}",
                                 MAV_SEVERITY_CRITICAL)
        return None
