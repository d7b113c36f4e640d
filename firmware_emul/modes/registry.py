"""Every flight mode this vehicle flies, built for one vehicle."""

from __future__ import annotations

from firmware_emul.mission import MissionExecutor
from firmware_emul.modes.alt_hold import AltHold
from firmware_emul.modes.auto import Auto
from firmware_emul.modes.base import FlightMode
from firmware_emul.modes.brake import Brake
from firmware_emul.modes.guided import Guided, GuidedNoGps
from firmware_emul.modes.land import Land
from firmware_emul.modes.loiter import Loiter
from firmware_emul.modes.rtl import Rtl
from firmware_emul.modes.stabilize import Stabilize


def flight_modes(mission: MissionExecutor) -> dict[int, FlightMode]:
    """One object per mode this vehicle flies, by mode number (AUTO flies ``mission``)."""
    modes: tuple[FlightMode, ...] = (Stabilize(), AltHold(), Loiter(), Guided(), GuidedNoGps(),
                                     Auto(mission), Rtl(), Land(), Brake())
    return {int(mode.number): mode for mode in modes}
