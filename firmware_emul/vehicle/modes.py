"""ArduPilot Copter flight modes: numbers, names, what this vehicle implements, which modes need
a position estimate or allow arming, the HEARTBEAT base_mode bits and system_status, and a
``ModeManager`` that accepts or refuses mode changes with ArduCopter's messages.

Sources (ArduCopter 4.x): mode numbers from ``Mode::Number`` (mode.h); ``requires_GPS()`` and
``allows_arming()`` per mode class (mode.h; GUIDED and GUIDED_NOGPS allow arming from a GCS,
AUTO only with AUTO_OPTIONS bit 0; see vehicle.arming); ``base_mode()`` and
``vehicle_system_status()`` in GCS_Mavlink.cpp; the refusal texts of ``Copter::set_mode`` and
``mode_change_failed`` (mode.cpp).
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum
from types import MappingProxyType


class Mode(IntEnum):
    """ArduPilot Copter custom_mode numbers."""

    STABILIZE = 0
    ACRO = 1
    ALT_HOLD = 2
    AUTO = 3
    GUIDED = 4
    LOITER = 5
    RTL = 6
    CIRCLE = 7
    LAND = 9
    DRIFT = 11
    SPORT = 13
    FLIP = 14
    AUTOTUNE = 15
    POSHOLD = 16
    BRAKE = 17
    THROW = 18
    GUIDED_NOGPS = 20
    SMART_RTL = 21


# MAVLink MAV_MODE_FLAG bits (HEARTBEAT.base_mode)
MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = 1
MAV_MODE_FLAG_GUIDED_ENABLED = 8
MAV_MODE_FLAG_STABILIZE_ENABLED = 16
MAV_MODE_FLAG_MANUAL_INPUT_ENABLED = 64
MAV_MODE_FLAG_SAFETY_ARMED = 128

# MAVLink MAV_STATE (HEARTBEAT.system_status)
MAV_STATE_BOOT = 1
MAV_STATE_STANDBY = 3
MAV_STATE_ACTIVE = 4
MAV_STATE_CRITICAL = 5


@dataclass(frozen=True)
class ModeInfo:
    """What the vehicle knows about one mode.

    Attributes:
        mode: the mode number
        implemented: this vehicle flies it
        requires_position: needs a valid horizontal position estimate (ArduPilot requires_GPS)
        allows_arming: may be armed in, from a GCS command (ArduPilot allows_arming)
        guided_flag: ArduCopter sets MAV_MODE_FLAG_GUIDED_ENABLED in this mode
        is_landing: the mode ends on the ground by itself (EXTENDED_SYS_STATE LANDING, and the
            land detector's auto-disarm)
    """

    mode: Mode
    implemented: bool
    requires_position: bool
    allows_arming: bool
    guided_flag: bool
    is_landing: bool = False

    @property
    def name(self) -> str:
        """The mode's name, as pymavlink's mode mapping spells it (e.g. "ALT_HOLD")."""
        return self.mode.name


def _info(mode: Mode, implemented: bool, position: bool, arming: bool, guided: bool,
          landing: bool = False) -> ModeInfo:
    return ModeInfo(mode, implemented, position, arming, guided, landing)


MODES: MappingProxyType[int, ModeInfo] = MappingProxyType({
    info.mode.value: info
    for info in (
        #     mode               impl   pos    arm    guided landing
        _info(Mode.STABILIZE,    True,  False, True,  False),
        _info(Mode.ACRO,         False, False, True,  False),
        _info(Mode.ALT_HOLD,     True,  False, True,  False),
        _info(Mode.AUTO,         True,  True,  False, True),
        _info(Mode.GUIDED,       True,  True,  True,  True),
        _info(Mode.LOITER,       True,  True,  True,  True),
        _info(Mode.RTL,          True,  True,  False, True,  landing=True),
        _info(Mode.CIRCLE,       False, True,  False, True),
        _info(Mode.LAND,         True,  False, False, False, landing=True),
        _info(Mode.DRIFT,        False, True,  True,  False),
        _info(Mode.SPORT,        False, False, True,  False),
        _info(Mode.FLIP,         False, False, False, False),
        _info(Mode.AUTOTUNE,     False, False, False, False),
        _info(Mode.POSHOLD,      False, True,  True,  True),
        _info(Mode.BRAKE,        True,  True,  False, True),
        _info(Mode.THROW,        False, True,  True,  False),
        _info(Mode.GUIDED_NOGPS, True,  False, True,  False),
        _info(Mode.SMART_RTL,    False, True,  False, True,  landing=True),
    )
})
"""Every ArduPilot Copter mode this vehicle knows, by number."""

IMPLEMENTED_MODES: tuple[Mode, ...] = tuple(i.mode for i in MODES.values() if i.implemented)
"""The modes this vehicle flies."""


def mode_info(number: int) -> ModeInfo:
    """The ModeInfo of a mode number; ValueError "No such mode N" for a number ArduPilot Copter
    does not define."""
    try:
        return MODES[number]
    except (KeyError, TypeError):
        raise ValueError(f"No such mode {number!r}") from None


def mode_from_name(name: str) -> Mode:
    """The mode named ``name`` (case-insensitive, e.g. "guided"); ValueError if unknown."""
    try:
        return Mode[name.strip().upper()]
    except KeyError:
        raise ValueError(f"unknown mode name {name!r}") from None


def base_mode(mode: int, armed: bool) -> int:
    """HEARTBEAT.base_mode as ArduCopter computes it: STABILIZE_ENABLED | MANUAL_INPUT_ENABLED |
    CUSTOM_MODE_ENABLED always, GUIDED_ENABLED in the position-navigating modes, SAFETY_ARMED
    when armed."""
    bits = (
        MAV_MODE_FLAG_STABILIZE_ENABLED
        | MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
        | MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    )
    if mode_info(mode).guided_flag:
        bits |= MAV_MODE_FLAG_GUIDED_ENABLED
    if armed:
        bits |= MAV_MODE_FLAG_SAFETY_ARMED
    return bits


def system_status(initialised: bool, landed: bool, failsafe: bool) -> int:
    """HEARTBEAT.system_status as ArduCopter's vehicle_system_status(): CRITICAL while any
    failsafe is active, else STANDBY on the ground (armed or not), BOOT before the vehicle is
    initialised, ACTIVE in the air."""
    if failsafe:
        return MAV_STATE_CRITICAL
    if landed:
        return MAV_STATE_STANDBY
    if not initialised:
        return MAV_STATE_BOOT
    return MAV_STATE_ACTIVE


@dataclass(frozen=True)
class ModeChange:
    """One accepted mode change: from, to, why (e.g. "GCS_COMMAND", "GCS_FAILSAFE") and when
    [us of simulated time]."""

    previous: Mode
    mode: Mode
    reason: str
    time_us: int


class ModeManager:
    """The current flight mode and the rules for changing it.

    Args:
        initial: mode at boot (default STABILIZE, as ArduCopter's INITIAL_MODE).
    """

    def __init__(self, initial: Mode = Mode.STABILIZE) -> None:
        if not mode_info(initial).implemented:
            raise ValueError(f"initial mode {Mode(initial).name} is not implemented")
        self._mode = Mode(initial)
        self._reason = "INITIALISED"
        self._last_change: ModeChange | None = None

    @property
    def mode(self) -> Mode:
        """The current mode."""
        return self._mode

    @property
    def info(self) -> ModeInfo:
        """ModeInfo of the current mode."""
        return MODES[self._mode.value]

    @property
    def reason(self) -> str:
        """Why the current mode was entered."""
        return self._reason

    @property
    def last_change(self) -> ModeChange | None:
        """The latest accepted change (None before the first one)."""
        return self._last_change

    def check(self, mode: int, position_ok: bool, ignore_checks: bool = False) -> str:
        """The refusal text for a change to ``mode``, or "" if it would be accepted.

        Refusals, as ArduCopter words them: "No such mode N" (a number Copter does not define),
        "Mode change to X failed: not implemented" (a Copter mode this vehicle does not fly),
        "Mode change to X failed: requires position" (the mode needs a position estimate and
        ``position_ok`` is False; skipped with ``ignore_checks``, as ArduPilot's failsafes do).
        """
        try:
            info = mode_info(mode)
        except ValueError as exc:
            return str(exc)
        if not info.implemented:
            return f"Mode change to {info.name} failed: not implemented"
        if info.requires_position and not position_ok and not ignore_checks:
            return f"Mode change to {info.name} failed: requires position"
        return ""

    def request(self, mode: int, reason: str, position_ok: bool, now_us: int = 0,
                ignore_checks: bool = False) -> tuple[bool, str]:
        """Change to ``mode`` for ``reason``; returns (accepted, refusal text or "").

        A request for the current mode is accepted and changes nothing (ArduCopter does not
        re-enter the mode). The caller sends the refusal as a STATUSTEXT (severity WARNING).
        """
        refusal = self.check(mode, position_ok, ignore_checks)
        if refusal:
            return False, refusal
        new = Mode(mode)
        if new != self._mode:
            self._last_change = ModeChange(self._mode, new, reason, now_us)
            self._mode = new
            self._reason = reason
        return True, ""
