"""LAND: descend where the vehicle is (holding the position if there is one) and disarm on
the ground."""

from __future__ import annotations

from typing import ClassVar

from firmware_emul.flight import Navigator, NavState, PilotInput, Setpoint
from firmware_emul.modes.base import FlightMode
from firmware_emul.vehicle.modes import Mode


class Land(FlightMode):
    """LAND (ArduCopter ModeLand)."""

    number: ClassVar[Mode] = Mode.LAND

    def enter(self, nav: Navigator, state: NavState) -> None:
        nav.landing = True

    def setpoint(self, nav: Navigator, state: NavState, pilot: PilotInput) -> Setpoint:
        return nav.land(state)
