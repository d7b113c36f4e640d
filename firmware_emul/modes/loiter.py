"""LOITER: the position is held; the sticks fly a velocity, the throttle a climb rate."""

from __future__ import annotations

import math
from typing import ClassVar

from firmware_emul.control.position import LeanTarget
from firmware_emul.flight import Navigator, NavState, PilotInput, Setpoint
from firmware_emul.modes.base import PilotMode
from firmware_emul.vehicle.modes import Mode


class Loiter(PilotMode):
    """LOITER (ArduCopter ModeLoiter)."""

    number: ClassVar[Mode] = Mode.LOITER
    climb_rate_demand: ClassVar[bool] = True

    def setpoint(self, nav: Navigator, state: NavState, pilot: PilotInput) -> Setpoint:
        climb = nav.stick_climb(pilot.throttle)
        return Setpoint(*nav.lean, nav.target_yaw, nav.pilot_yaw(pilot),  # type: ignore[arg-type]
                        climb=climb, altitude=nav.climb_altitude(climb, state))

    def lean(self, nav: Navigator, state: NavState, pos: tuple[float, float],
             vel: tuple[float, float], pilot: PilotInput, dt: float) -> LeanTarget:
        """Sticks fly a velocity (forward/right along the heading, up to the move speed) and
        the held position follows the vehicle; centred sticks hold the position."""
        if not (pilot.roll or pilot.pitch):
            return nav.track_target(state, pos, vel, dt)
        c, s = math.cos(state.yaw), math.sin(state.yaw)
        fwd, right = -pilot.pitch * nav.speed, pilot.roll * nav.speed
        return nav.track_velocity((c * fwd - s * right, s * fwd + c * right), state, pos, vel,
                                  dt)
