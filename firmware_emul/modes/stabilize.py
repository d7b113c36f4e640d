"""STABILIZE: the sticks are lean angles and a yaw rate, the throttle is the thrust."""

from __future__ import annotations

from typing import ClassVar

from firmware_emul.flight import Navigator, NavState, PilotInput, Setpoint
from firmware_emul.modes.base import PilotMode
from firmware_emul.vehicle.modes import Mode


class Stabilize(PilotMode):
    """STABILIZE (ArduCopter ModeStabilize)."""

    number: ClassVar[Mode] = Mode.STABILIZE
    manual_throttle: ClassVar[bool] = True
    climb_rate_demand: ClassVar[bool] = True

    def setpoint(self, nav: Navigator, state: NavState, pilot: PilotInput) -> Setpoint:
        return Setpoint(*nav.stick_attitude(pilot), nav.pilot_yaw(pilot),
                        thrust=nav.throttle_curve(pilot.throttle))
