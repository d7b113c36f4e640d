"""BRAKE: stop where the mode was entered and hold there (position and altitude)."""

from __future__ import annotations

from typing import ClassVar

from firmware_emul.flight import Navigator, NavState, PilotInput, Setpoint
from firmware_emul.modes.base import FlightMode
from firmware_emul.vehicle.modes import Mode


class Brake(FlightMode):
    """BRAKE (ArduCopter ModeBrake)."""

    number: ClassVar[Mode] = Mode.BRAKE

    def setpoint(self, nav: Navigator, state: NavState, pilot: PilotInput) -> Setpoint:
        return nav.hold(state)
