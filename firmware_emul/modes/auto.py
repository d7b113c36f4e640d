"""AUTO: fly the stored mission (its item sequencing is ``firmware_emul.mission``)."""

from __future__ import annotations

from typing import ClassVar

from firmware_emul.control.position import LeanTarget
from firmware_emul.flight import AutoYaw, Navigator, NavState, PilotInput, Setpoint
from firmware_emul.mission import NAV_DELAY, NAV_TAKEOFF, MissionExecutor
from firmware_emul.modes.base import FlightMode
from firmware_emul.vehicle.modes import Mode


class Auto(FlightMode):
    """AUTO (ArduCopter ModeAuto), flying ``mission``."""

    number: ClassVar[Mode] = Mode.AUTO
    accepts_heading_commands: ClassVar[bool] = True
    auto_heading: ClassVar[bool] = True

    def __init__(self, mission: MissionExecutor) -> None:
        super().__init__()
        self.mission = mission

    def enter(self, nav: Navigator, state: NavState) -> None:
        self.mission.resume(state)

    def setpoint(self, nav: Navigator, state: NavState, pilot: PilotInput) -> Setpoint:
        """The mission's setpoint; the pilot's yaw stick, where AUTO_OPTIONS lets it, turns
        the heading at its rate and holds it from then on (ArduCopter's AutoYaw pilot rate)
        until the next NAV command sets the heading mode again."""
        if pilot.yaw != 0.0 and self.mission.uses_pilot_yaw():
            nav.auto_yaw = AutoYaw.HOLD
            rate = nav.pilot_yaw(pilot)
            return self.mission.step(state)._replace(yaw_rate=rate)
        return self.mission.step(state)

    def lean(self, nav: Navigator, state: NavState, pos: tuple[float, float],
             vel: tuple[float, float], pilot: PilotInput, dt: float) -> LeanTarget:
        """A LOITER_TURNS circle or a SPLINE_WAYPOINT curve moves the target point along it
        (its velocity the feed-forward); else the position target is flown."""
        if nav.circling:
            nav.step_circle(dt)
        elif nav.spline is not None:
            nav.step_spline(pos, dt)
        else:
            return nav.track_target(state, pos, vel, dt)
        return nav.pos_ctl.update(nav.target_ne, pos, vel, state.yaw, dt,  # type: ignore[arg-type]
                                  nav.velocity_ff)

    def idle(self, nav: Navigator, state: NavState) -> None:
        """On the ground the mission's clock runs on: a NAV_DELAY ends at its time and the
        next item starts (ArduCopter runs the mission on the ground too; the other items
        wait for the takeoff)."""
        item = self.mission.current_item
        if item is not None and not self.mission.done and item.command == NAV_DELAY:
            self.mission.step(state)

    def throttle_zero(self, nav: Navigator, state: NavState, pilot: PilotInput | None,
                      touched_down: bool) -> bool:
        """ArduCopter's AUTO idles on the ground (make_safe_ground_handling) unless a takeoff
        item is flying, and that waits for the pilot's throttle
        (``MissionExecutor.waits_for_throttle``)."""
        item = self.mission.current_item
        if item is None or self.mission.done or item.command != NAV_TAKEOFF:
            return True
        return self.mission.waits_for_throttle(None if pilot is None else pilot.throttle)
