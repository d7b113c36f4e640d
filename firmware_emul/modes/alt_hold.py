"""ALT_HOLD: the sticks are lean angles and a yaw rate, the throttle a climb rate."""

from __future__ import annotations

from typing import ClassVar

from firmware_emul.flight import Navigator, NavState, PilotInput, Setpoint
from firmware_emul.modes.base import PilotMode
from firmware_emul.vehicle.modes import Mode


class AltHold(PilotMode):
    """ALT_HOLD (ArduCopter ModeAltHold)."""

    number: ClassVar[Mode] = Mode.ALT_HOLD
    climb_rate_demand: ClassVar[bool] = True

    def setpoint(self, nav: Navigator, state: NavState, pilot: PilotInput) -> Setpoint:
        climb = nav.stick_climb(pilot.throttle)
        return Setpoint(*nav.stick_attitude(pilot), nav.pilot_yaw(pilot), climb=climb,
                        altitude=nav.climb_altitude(climb, state))
