"""A flight mode's rules, as ArduCopter's ``Mode`` class carries them: what the mode needs
and allows (from ``vehicle.modes``' table of ArduCopter modes), which commands it takes, its
setpoint of each fast-loop tick, its lean angles of each position-loop tick, when it idles on
the ground, and what entering it sets up.

A mode object holds no flight state of its own: the targets are the navigator's
(``flight.Navigator``), shared by every mode as ArduCopter's modes share the position
controller; AUTO's place in its mission is its ``mission.MissionExecutor``'s.
"""

from __future__ import annotations

from typing import ClassVar

from firmware_emul.control.position import LeanTarget
from firmware_emul.flight import Navigator, NavState, PilotInput, Setpoint
from firmware_emul.vehicle.modes import Mode, ModeInfo, mode_info

#: Below this throttle [0, 1] the pilot asks for nothing: a landed vehicle idles.
THROTTLE_ZERO = 0.05


class FlightMode:
    """One flight mode (subclassed per mode; see the module docstring).

    Class attributes (each mode's rules):
        number: the ArduCopter mode number.
        manual_throttle: the pilot's throttle is the thrust (STABILIZE): without a pilot the
            last throttle stays, and a lost pilot is a failsafe.
        climb_rate_demand: the vertical demand is a climb rate, so while the vehicle sits
            on the ground its altitude target follows it (STABILIZE counts: switched to a
            climb-rate mode in the air it starts from where it is).
        in_guided_mode: takes NAV_TAKEOFF and attitude targets (ArduCopter in_guided_mode).
        flies_position_targets: takes GUIDED position and velocity targets.
        accepts_heading_commands: takes CONDITION_YAW and DO_SET_ROI.
        auto_heading: the heading follows the automatic heading mode (AutoYaw).
    """

    number: ClassVar[Mode]
    manual_throttle: ClassVar[bool] = False
    climb_rate_demand: ClassVar[bool] = False
    in_guided_mode: ClassVar[bool] = False
    flies_position_targets: ClassVar[bool] = False
    accepts_heading_commands: ClassVar[bool] = False
    auto_heading: ClassVar[bool] = False

    def __init__(self) -> None:
        #: requires_position, allows_arming, guided_flag, is_landing: ArduCopter's table
        self.info: ModeInfo = mode_info(self.number)

    def enter(self, nav: Navigator, state: NavState) -> None:
        """Set up the mode's own targets (after the navigator has reset the common ones to
        where the vehicle is). Most modes need nothing more."""

    def setpoint(self, nav: Navigator, state: NavState, pilot: PilotInput) -> Setpoint:
        """The fast loop's demand in this mode."""
        raise NotImplementedError

    def lean(self, nav: Navigator, state: NavState, pos: tuple[float, float],
             vel: tuple[float, float], pilot: PilotInput, dt: float) -> LeanTarget:
        """The position loop's lean angles (``pos``, ``vel``: north/east [m, m/s]): fly to and
        hold the position target."""
        return nav.track_target(state, pos, vel, dt)

    def idle(self, nav: Navigator, state: NavState) -> None:
        """A fast-loop tick on the ground with the motors idling (``throttle_zero``): what
        the mode still does then. Most modes do nothing."""

    def throttle_zero(self, nav: Navigator, state: NavState, pilot: PilotInput | None,
                      touched_down: bool) -> bool:
        """Landed, nothing asks to climb: the motors idle at MOT_SPIN_ARM (``pilot``: the
        pilot's input, None when there is none; ``touched_down``: the land detector saw a
        touchdown since arming)."""
        return True


class PilotMode(FlightMode):
    """A mode flown by the pilot's sticks (STABILIZE, ALT_HOLD, LOITER)."""

    def throttle_zero(self, nav: Navigator, state: NavState, pilot: PilotInput | None,
                      touched_down: bool) -> bool:
        """Without a pilot, or with the throttle at the bottom."""
        return pilot is None or pilot.throttle < THROTTLE_ZERO
