"""GUIDED and GUIDED_NOGPS: the GCS flies the vehicle with targets (a position, a velocity,
an attitude with a climb rate, a takeoff); without one the vehicle holds where it is."""

from __future__ import annotations

from typing import ClassVar

from firmware_emul.control.position import LeanTarget
from firmware_emul.flight import Navigator, NavState, PilotInput, Setpoint
from firmware_emul.modes.base import FlightMode
from firmware_emul.vehicle.modes import Mode


class Guided(FlightMode):
    """GUIDED (ArduCopter ModeGuided)."""

    number: ClassVar[Mode] = Mode.GUIDED
    in_guided_mode: ClassVar[bool] = True
    flies_position_targets: ClassVar[bool] = True
    accepts_heading_commands: ClassVar[bool] = True
    auto_heading: ClassVar[bool] = True

    def setpoint(self, nav: Navigator, state: NavState, pilot: PilotInput) -> Setpoint:
        att = nav.attitude_target
        if att is not None and not nav.attitude_target_active(state.t_us):
            # The attitude targets stopped: brake and hold where the vehicle comes to rest.
            nav.attitude_target = None
            nav.hold_stopping_point(state)
            att = None
        if att is not None:
            roll, pitch, yaw, yaw_rate, climb = att
            altitude = nav.climb_altitude(climb, state)
            if yaw_rate is not None:
                return Setpoint(roll, pitch, nav.advance_yaw(yaw_rate), yaw_rate,
                                climb=climb, altitude=altitude)
            nav.target_yaw = yaw
            return Setpoint(roll, pitch, yaw, climb=climb, altitude=altitude)
        return self.without_attitude_target(nav, state)

    def without_attitude_target(self, nav: Navigator, state: NavState) -> Setpoint:
        """The setpoint when no attitude target is in force: a velocity target while it is
        renewed, else fly to and hold the position target."""
        if nav.velocity_target is not None:
            if nav.velocity_target_active(state.t_us):
                climb = nav.velocity_target[2]
                return Setpoint(*nav.lean, nav.target_yaw, climb=climb,  # type: ignore[arg-type]
                                altitude=nav.climb_altitude(climb, state))
            # The velocity targets stopped: brake and hold where the vehicle comes to rest.
            nav.velocity_target = None
            nav.hold_stopping_point(state)
        return nav.hold(state)

    def lean(self, nav: Navigator, state: NavState, pos: tuple[float, float],
             vel: tuple[float, float], pilot: PilotInput, dt: float) -> LeanTarget:
        """A velocity target flies the velocity loop, as the sticks do in LOITER; else the
        position target is flown."""
        if nav.velocity_target_active(state.t_us):
            v_north, v_east, _ = nav.velocity_target  # type: ignore[misc]
            return nav.track_velocity((v_north, v_east), state, pos, vel, dt)
        return nav.track_target(state, pos, vel, dt)

    def throttle_zero(self, nav: Navigator, state: NavState, pilot: PilotInput | None,
                      touched_down: bool) -> bool:
        """An attitude target's climb rate not above 0; else no takeoff and an altitude
        target at most 0.2 m above the altitude."""
        if nav.attitude_target is not None:
            return nav.attitude_target[4] <= 0.0
        return not nav.taking_off and (nav.target_alt or 0.0) <= state.altitude + 0.2


class GuidedNoGps(Guided):
    """GUIDED_NOGPS (ArduCopter ModeGuidedNoGPS): attitude targets only; without one the
    vehicle holds level and its altitude (no position to hold)."""

    number: ClassVar[Mode] = Mode.GUIDED_NOGPS
    climb_rate_demand: ClassVar[bool] = True
    flies_position_targets: ClassVar[bool] = False
    accepts_heading_commands: ClassVar[bool] = False
    auto_heading: ClassVar[bool] = False

    def without_attitude_target(self, nav: Navigator, state: NavState) -> Setpoint:
        return nav.hold(state)._replace(roll=0.0, pitch=0.0)

    def lean(self, nav: Navigator, state: NavState, pos: tuple[float, float],
             vel: tuple[float, float], pilot: PilotInput, dt: float) -> LeanTarget:
        """No velocity targets here: the position target is flown (as every mode's)."""
        return nav.track_target(state, pos, vel, dt)
