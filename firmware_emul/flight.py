"""The navigator: the targets every flight mode flies, and the pieces the modes build their
setpoints from (as ArduCopter's modes share the position controller, WPNav and AutoYaw).

Each flight mode (``firmware_emul.modes``) reads the estimates and the pilot's or the GCS's
inputs and returns a ``Setpoint``: an attitude target (roll, pitch, yaw in NED) and a vertical
demand (a collective thrust, a climb rate, or an altitude). Horizontal position and velocity
targets become lean angles through the position controller here, at the position-loop rate;
the firmware's fast loop turns the setpoint into torques, thrust and motor commands. AUTO's
item sequencing is ``firmware_emul.mission``.

Positions are local NED relative to the EKF origin (the first GPS fix), altitudes are up,
relative to home (the barometer is zeroed at arming), all in SI units.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from enum import IntEnum
from typing import TYPE_CHECKING, NamedTuple

from firmware_emul.control.position import (
    LeanTarget,
    PositionController,
    ShapedTarget,
    stopping_distance,
)
from firmware_emul.nav_frame import NavFrame
from sitl.frames import wrap_pi

if TYPE_CHECKING:
    from firmware_emul.modes.base import FlightMode

#: WP_YAW_BEHAVIOR values (ArduCopter): where the nose points while flying to a waypoint.
WP_YAW_NONE = 0  # never change the heading
WP_YAW_LOOK_AT_NEXT_WP = 1  # face the next waypoint
WP_YAW_LOOK_AT_NEXT_WP_EXCEPT_RTL = 2  # face the next waypoint, but not in RTL (the default)
WP_YAW_LOOK_AHEAD = 3  # face along the ground track (course over ground)
#: Closer than this [m] to the waypoint, LOOK_AT_NEXT_WP stops turning (ArduCopter
#: WPNAV_YAW_DIST_MIN, 2 m), so the vehicle does not spin around the point it arrives at.
YAW_LOOK_DIST_MIN_M = 2.0
#: Below this ground speed [m/s], LOOK_AHEAD keeps the heading (ArduCopter
#: YAW_LOOK_AHEAD_MIN_SPEED, 1 m/s).
YAW_LOOK_AHEAD_MIN_SPEED = 1.0
#: A CONDITION_YAW has reached its heading within this [rad] (ArduCopter: 2 deg).
FIXED_YAW_REACHED_RAD = math.radians(2.0)
#: A SPLINE_WAYPOINT's target point moves on only while the vehicle is within this many
#: seconds at the move speed of it (at least 2 m).
SPLINE_LEASH_S = 1.0
#: Longest hold of a WAYPOINT / LOITER_TIME and longest NAV_DELAY [s] (ArduPilot stores the
#: hold time in 16 bits).
MAX_HOLD_S = 65535.0
#: Largest LOITER_TURNS radius [m] and number of turns (ArduPilot's storage: 255 m, or 255 x
#: 10 m for larger radii, and 255 turns).
MAX_CIRCLE_RADIUS_M = 2550.0
MAX_TURNS = 255.0


class AutoYaw(IntEnum):
    """What the heading follows in AUTO, GUIDED and RTL (ArduCopter's AutoYaw modes)."""

    HOLD = 0  # keep the heading target
    LOOK_AT_NEXT_WP = 1  # face the position target
    ROI = 2  # face the region of interest (DO_SET_ROI / DO_SET_ROI_LOCATION)
    FIXED = 3  # turn to a CONDITION_YAW heading at its rate
    LOOK_AHEAD = 4  # face along the velocity
    CIRCLE = 5  # face the centre of a LOITER_TURNS circle


def auto_yaw_default(behavior: int, rtl: bool) -> AutoYaw:
    """The heading mode WP_YAW_BEHAVIOR gives a leg (ArduCopter AutoYaw::default_mode);
    ``rtl`` for the legs of RTL."""
    if behavior == WP_YAW_NONE:
        return AutoYaw.HOLD
    if behavior == WP_YAW_LOOK_AT_NEXT_WP_EXCEPT_RTL:
        return AutoYaw.HOLD if rtl else AutoYaw.LOOK_AT_NEXT_WP
    if behavior == WP_YAW_LOOK_AHEAD:
        return AutoYaw.LOOK_AHEAD
    return AutoYaw.LOOK_AT_NEXT_WP


#: How long a SET_ATTITUDE_TARGET stays in force [us] (ArduPilot's GUID_TIMEOUT, 3 s).
ATTITUDE_TARGET_TIMEOUT_US = 3_000_000
#: How long a GUIDED velocity target stays in force [us]: ArduCopter stops a vehicle whose
#: velocity commands have not been renewed for 3 s.
VELOCITY_TARGET_TIMEOUT_US = 3_000_000


# A named tuple: built every tick, where a frozen dataclass costs about 1-2 us more.
class Setpoint(NamedTuple):
    """One tick's demand: attitude [rad, NED] with a yaw-rate feed-forward [rad/s], and one
    vertical demand: ``thrust`` [N] (direct), else ``altitude`` [m] (with ``climb`` [m/s up]
    as its feed-forward: the rate at which the altitude target moves), else ``climb``
    alone (a climb rate with no altitude held: the landing descent)."""

    roll: float
    pitch: float
    yaw: float
    yaw_rate: float = 0.0
    thrust: float | None = None
    climb: float | None = None
    altitude: float | None = None


# A named tuple: built every tick, where a frozen dataclass costs about 1-2 us more.
class NavState(NamedTuple):
    """The estimates the mode logic reads (NED, SI)."""

    t_us: int
    roll: float
    pitch: float
    yaw: float
    north: float
    east: float
    v_north: float
    v_east: float
    altitude: float
    climb_rate: float
    position_valid: bool
    landed: bool


# A named tuple, like the records above (built every tick in STABILIZE without a pilot).
class PilotInput(NamedTuple):
    """Sticks, normalised: roll, pitch (forward = nose down), yaw in [-1, 1], throttle [0, 1]."""

    roll: float = 0.0
    pitch: float = 0.0
    yaw: float = 0.0
    throttle: float = 0.0


@dataclass(frozen=True, slots=True)
class NavLimits:
    """Limits from the parameters: ANGLE_MAX [rad], speeds [m/s], radius [m], RTL altitude [m],
    pilot yaw rate [rad/s], how far a climb-rate mode's altitude target may lead the altitude
    above and below [m] (the error that saturates the climb rate: PILOT_SPEED_UP/DN over
    PSC_POSZ_P), hover thrust and maximum thrust [N], RTL speed [m/s], final altitude [m] and
    loiter time [s]; WP_YAW_BEHAVIOR, the heading slew rate of the automatic heading modes
    (ATC_SLEW_YAW) [rad/s], the LOITER_TURNS defaults CIRCLE_RADIUS [m] and CIRCLE_RATE
    [rad/s, positive clockwise], and the AUTO_OPTIONS bitmask."""

    angle_max: float
    wpnav_speed: float
    speed_up: float
    speed_down: float
    wp_radius: float
    rtl_alt: float
    land_speed: float
    land_speed_high: float
    land_alt_low: float
    pilot_yaw_rate: float
    alt_leash_up: float
    alt_leash_down: float
    hover_thrust: float
    max_thrust: float
    rtl_speed: float
    rtl_alt_final: float
    rtl_loiter_s: float
    wp_yaw_behavior: int = WP_YAW_LOOK_AT_NEXT_WP_EXCEPT_RTL
    yaw_slew: float = math.radians(60.0)
    circle_radius: float = 10.0
    circle_rate: float = math.radians(20.0)
    auto_options: int = 0


# A named tuple: built once per SPLINE_WAYPOINT item.
class Spline(NamedTuple):
    """A SPLINE_WAYPOINT leg: the cubic Hermite curve p(s), s in [0, 1], from ``start`` to
    ``end`` (north, east) [m] with the tangents dp/ds ``start_tangent`` and ``end_tangent``
    [m]."""

    start: tuple[float, float]
    start_tangent: tuple[float, float]
    end: tuple[float, float]
    end_tangent: tuple[float, float]

    def point(self, s: float) -> tuple[float, float]:
        """p(s) [m]."""
        s2, s3 = s * s, s * s * s
        h00, h10 = 2.0 * s3 - 3.0 * s2 + 1.0, s3 - 2.0 * s2 + s
        h01, h11 = -2.0 * s3 + 3.0 * s2, s3 - s2
        return (h00 * self.start[0] + h10 * self.start_tangent[0] + h01 * self.end[0]
                + h11 * self.end_tangent[0],
                h00 * self.start[1] + h10 * self.start_tangent[1] + h01 * self.end[1]
                + h11 * self.end_tangent[1])

    def tangent(self, s: float) -> tuple[float, float]:
        """dp/ds [m]."""
        s2 = s * s
        d00, d10 = 6.0 * s2 - 6.0 * s, 3.0 * s2 - 4.0 * s + 1.0
        d01, d11 = -6.0 * s2 + 6.0 * s, 3.0 * s2 - 2.0 * s
        return (d00 * self.start[0] + d10 * self.start_tangent[0] + d01 * self.end[0]
                + d11 * self.end_tangent[0],
                d00 * self.start[1] + d10 * self.start_tangent[1] + d01 * self.end[1]
                + d11 * self.end_tangent[1])


# A named tuple: built once per LOITER_TURNS item.
class Circle(NamedTuple):
    """A LOITER_TURNS circle: centre (north, east) [m from the origin], radius [m], angular
    rate [rad/s, positive clockwise seen from above] and the angle to fly [rad]."""

    north: float
    east: float
    radius: float
    rate: float
    angle_to_fly: float


NO_LEAN = LeanTarget(0.0, 0.0, (0.0, 0.0), (0.0, 0.0), False)
"""The position loop at rest: level, no velocity or acceleration target."""


class Navigator:
    """The targets and pieces of the flight modes (see the module docstring). One per
    vehicle; ``frame`` is the vehicle's navigation frame (home, for RTL)."""

    def __init__(self, position_controller: PositionController, limits: NavLimits,
                 frame: NavFrame) -> None:
        self.pos_ctl = position_controller
        self.limits = limits
        self.frame = frame
        self.reset()

    def reset(self) -> None:
        """Forget every target (at construction: the firmware builds a Navigator at boot)."""
        self.target_ne: tuple[float, float] | None = None
        self.target_alt: float | None = None
        self.target_yaw: float | None = None
        self.attitude_target: tuple[float, float, float, float | None, float] | None = None
        self.attitude_target_us = 0
        self.velocity_target: tuple[float, float, float] | None = None  # north, east, climb
        self.velocity_target_us = 0
        self.speed = self.limits.wpnav_speed
        #: DO_CHANGE_SPEED climb and descent speeds [m/s] (None: not changed; the altitude
        #: target then steps to each leg's altitude as before)
        self.climb_speed: float | None = None
        self.descent_speed: float | None = None
        self.paced_alt: float | None = None  # the altitude target moved at those speeds [m]
        self.paced_us = 0  # when it was moved last [us]
        self.lean = (0.0, 0.0)
        self.lean_target = NO_LEAN  # the position loop's last output (for the onboard log)
        # The kinematic point track_target flies to target_ne, and the position-loop tick it
        # last moved on (a gap: another loop flew the vehicle, so it starts from the vehicle).
        self.shaped = ShapedTarget()
        self.position_ticks = 0
        self.shaped_tick = -1
        self.warnings: list[str] = []
        self.rtl_stage = ""
        self.loiter_until_us: int | None = None
        self.landing = False
        self.taking_off = False
        self.auto_yaw = AutoYaw.HOLD
        self.roi_ne: tuple[float, float] | None = None
        self.fixed_yaw_offset = 0.0  # what a CONDITION_YAW still has to turn [rad]
        self.fixed_yaw_rate = 0.0  # [rad/s]
        self.circle: Circle | None = None
        self.circle_angle = 0.0  # bearing of the circle's target point from the centre [rad]
        self.circle_flown = 0.0  # angle flown around the circle [rad]
        self.circling = False  # on the circle (False: still flying to its edge)
        self.velocity_ff = (0.0, 0.0)  # the position target's own velocity [m/s, NE]
        self.spline: Spline | None = None  # the SPLINE_WAYPOINT leg being flown
        self.spline_s = 0.0  # where its target point is on it
        self.spline_end_tangent: tuple[float, float] | None = None  # of the last spline leg

    # -- targets given by commands -----------------------------------------------------------

    def enter(self, mode: FlightMode, nav: NavState) -> None:
        """Initialise a mode's targets from where the vehicle is, then the mode's own."""
        self.target_ne = (nav.north, nav.east) if nav.position_valid else None
        self.target_alt = nav.altitude
        self.target_yaw = nav.yaw
        self.attitude_target = None
        self.velocity_target = None
        self.landing = False
        self.taking_off = False
        self.rtl_stage = ""
        self.loiter_until_us = None
        self.end_circle()
        self.auto_yaw = AutoYaw.HOLD
        self.paced_alt = None
        self.pos_ctl.reset()
        mode.enter(self, nav)

    def takeoff(self, altitude: float, nav: NavState) -> None:
        """Climb to ``altitude`` [m above home] holding the current horizontal position."""
        self.target_ne = (nav.north, nav.east) if nav.position_valid else None
        self.target_alt = altitude
        self.target_yaw = nav.yaw
        self.attitude_target = None
        self.velocity_target = None
        self.taking_off = True
        self.auto_yaw = AutoYaw.HOLD

    def go_to(self, north: float, east: float, altitude: float, yaw: float | None) -> None:
        """GUIDED position target [m NED from origin, m above home]; heading ``yaw`` [rad],
        or None: the heading follows WP_YAW_BEHAVIOR (as ArduCopter's GUIDED)."""
        self.target_ne = (north, east)
        self.target_alt = altitude
        if yaw is not None:
            self.target_yaw = yaw
            self.auto_yaw = AutoYaw.HOLD
        elif self.auto_yaw != AutoYaw.ROI:
            self.auto_yaw = auto_yaw_default(self.limits.wp_yaw_behavior, rtl=False)
        self.attitude_target = None
        self.velocity_target = None
        self.taking_off = False

    def set_velocity(self, v_north: float, v_east: float, v_down: float, yaw: float | None,
                     now_us: int) -> None:
        """GUIDED velocity target [m/s, NED] (SET_POSITION_TARGET_* with only velocities),
        in force for VELOCITY_TARGET_TIMEOUT_US: the horizontal part limited to the move
        speed (WPNAV_SPEED or DO_CHANGE_SPEED), the vertical to the climb and descent
        speeds; the altitude target moves with the climb rate, as in the climb-rate modes."""
        speed = math.hypot(v_north, v_east)
        if speed > self.speed:
            v_north, v_east = v_north * self.speed / speed, v_east * self.speed / speed
        lim = self.limits
        climb = max(-(self.descent_speed or lim.speed_down),
                    min(self.climb_speed or lim.speed_up, -v_down))
        self.velocity_target = (v_north, v_east, climb)
        self.velocity_target_us = now_us
        if yaw is not None:
            self.target_yaw = yaw
            self.auto_yaw = AutoYaw.HOLD
        self.attitude_target = None
        self.taking_off = False

    def set_speed(self, speed: float) -> None:
        """DO_CHANGE_SPEED: horizontal speed of position moves [m/s], within (0, 50]."""
        self.speed = max(0.1, min(speed, 50.0))
        self.pos_ctl.gains = replace(self.pos_ctl.gains, wpnav_speed=self.speed)

    def set_vertical_speed(self, speed: float, climb: bool) -> None:
        """DO_CHANGE_SPEED speed types 2 (``climb``) and 3: the climb or descent speed of
        position moves [m/s], within (0, 50] (ArduCopter's wp_nav set_speed_up / _down): the
        altitude target then moves toward each leg's altitude at that speed."""
        speed = max(0.1, min(speed, 50.0))
        if climb:
            self.climb_speed = speed
        else:
            self.descent_speed = speed

    def set_fixed_yaw(self, angle_deg: float, rate_dps: float, direction: int, relative: bool,
                      heading: float) -> None:
        """CONDITION_YAW, as ArduCopter's AutoYaw::set_fixed_yaw: turn to ``angle_deg`` [deg
        clockwise from north], or by it with ``relative`` (``direction`` -1 counter-clockwise,
        else clockwise); an absolute heading is turned to the short way unless ``direction``
        is -1 (counter-clockwise) or 1 (clockwise). ``rate_dps`` [deg/s] 0 means ATC_SLEW_YAW,
        and no rate is faster than that. ``heading`` is the vehicle's heading now [rad]."""
        if self.target_yaw is None or (relative and self.auto_yaw == AutoYaw.HOLD):
            self.target_yaw = heading
        if relative:
            offset = math.radians(angle_deg) * (1.0 if direction >= 0 else -1.0)
        else:
            offset = wrap_pi(math.radians(angle_deg) - self.target_yaw)
            if direction < 0 and offset > 0.0:
                offset -= 2.0 * math.pi
            elif direction > 0 and offset < 0.0:
                offset += 2.0 * math.pi
        slew = self.limits.yaw_slew
        self.fixed_yaw_rate = slew if rate_dps <= 0.0 else min(slew, math.radians(rate_dps))
        self.fixed_yaw_offset = offset
        self.auto_yaw = AutoYaw.FIXED

    def fixed_yaw_reached(self, heading: float) -> bool:
        """The CONDITION_YAW turn is done and ``heading`` [rad] is within 2 deg of it."""
        if self.auto_yaw != AutoYaw.FIXED:
            return True
        return (self.fixed_yaw_offset == 0.0 and self.target_yaw is not None
                and abs(wrap_pi(heading - self.target_yaw)) <= FIXED_YAW_REACHED_RAD)

    def set_roi(self, north_east: tuple[float, float] | None) -> None:
        """DO_SET_ROI / DO_SET_ROI_LOCATION: face a point (north, east) [m from the origin];
        None (DO_SET_ROI_NONE) gives the heading back to WP_YAW_BEHAVIOR."""
        self.roi_ne = north_east
        if north_east is None:
            self.auto_yaw = auto_yaw_default(self.limits.wp_yaw_behavior, rtl=False)
        else:
            self.auto_yaw = AutoYaw.ROI

    def set_attitude(self, roll: float, pitch: float, yaw: float, yaw_rate: float | None,
                     climb: float, now_us: int) -> None:
        """GUIDED / GUIDED_NOGPS attitude target (SET_ATTITUDE_TARGET) with a climb rate."""
        self.attitude_target = (roll, pitch, yaw, yaw_rate, climb)
        self.attitude_target_us = now_us
        self.velocity_target = None

    # -- the setpoint ------------------------------------------------------------------------

    def attitude_target_active(self, now_us: int) -> bool:
        """A SET_ATTITUDE_TARGET is in force (received within ATTITUDE_TARGET_TIMEOUT_US)."""
        return (self.attitude_target is not None
                and now_us - self.attitude_target_us <= ATTITUDE_TARGET_TIMEOUT_US)

    def velocity_target_active(self, now_us: int) -> bool:
        """A GUIDED velocity target is in force (received within VELOCITY_TARGET_TIMEOUT_US)."""
        return (self.velocity_target is not None
                and now_us - self.velocity_target_us <= VELOCITY_TARGET_TIMEOUT_US)

    def update_position(self, mode: FlightMode, nav: NavState, pilot: PilotInput,
                        dt: float) -> None:
        """Position loop (50 Hz): the mode's lean angles, for the modes that hold or track a
        position, and the automatic heading of the modes that have one. While attitude
        targets fly the vehicle the loop rests (no integrator wind-up)."""
        self.position_ticks += 1
        if not nav.position_valid or self.attitude_target_active(nav.t_us):
            self.lean = (0.0, 0.0)
            self.lean_target = NO_LEAN
            self.pos_ctl.reset()
            return
        pos = (nav.north, nav.east)
        vel = (nav.v_north, nav.v_east)
        if self.target_ne is None:
            self.target_ne = pos
        lean = mode.lean(self, nav, pos, vel, pilot, dt)
        self.lean = (lean.roll, lean.pitch)
        self.lean_target = lean
        if self.auto_yaw != AutoYaw.HOLD and mode.auto_heading:
            self.update_heading(nav, dt)

    def track_target(self, nav: NavState, pos: tuple[float, float], vel: tuple[float, float],
                     dt: float) -> LeanTarget:
        """The lean angles that fly to (and hold) the position target: the shaped target
        moves to it (jerk- and acceleration-limited, at most the leg's speed), its velocity and
        acceleration fed forward; it starts from the vehicle when the previous tick flew
        otherwise."""
        shaped = self.shaped
        if self.shaped_tick != self.position_ticks - 1:
            shaped.reset(pos, vel)
        self.shaped_tick = self.position_ticks
        shaped.step(self.target_ne, self.pos_ctl.gains, dt)  # type: ignore[arg-type]
        return self.pos_ctl.update(shaped.position, pos, vel, nav.yaw, dt, shaped.velocity,
                                   shaped.accel)

    def track_velocity(self, velocity: tuple[float, float], nav: NavState,
                       pos: tuple[float, float], vel: tuple[float, float],
                       dt: float) -> LeanTarget:
        """The lean angles that fly ``velocity`` [m/s, north, east]; the held position is the
        vehicle's stopping point (``stopping_distance`` ahead along its velocity), so when the
        velocity demand ends it brakes to a stop without coming back."""
        lean = self.pos_ctl.update_velocity(velocity, vel, nav.yaw, dt)
        self.target_ne = self.stopping_point(pos, vel)
        return lean

    def stopping_point(self, pos: tuple[float, float], vel: tuple[float, float]
                       ) -> tuple[float, float]:
        """Where a vehicle at ``pos`` [m north, east] moving at ``vel`` [m/s] comes to rest
        braking as the shaped target does (``stopping_distance`` ahead along its velocity;
        AC_PosControl's stopping point)."""
        speed = math.hypot(vel[0], vel[1])
        if speed == 0.0:
            return pos
        ahead = stopping_distance(speed, self.pos_ctl.gains) / speed
        return (pos[0] + vel[0] * ahead, pos[1] + vel[1] * ahead)

    def hold_stopping_point(self, state: NavState) -> None:
        """Hold where the vehicle comes to rest from where it is now (a GUIDED attitude or
        velocity target timed out), at its altitude now."""
        self.target_ne = (self.stopping_point((state.north, state.east),
                                              (state.v_north, state.v_east))
                          if state.position_valid else None)
        self.target_alt = state.altitude

    def update_heading(self, nav: NavState, dt: float) -> None:
        """Move the heading target by the automatic heading mode (at the position-loop rate,
        ``dt`` [s]), at most ATC_SLEW_YAW per second (a CONDITION_YAW at its own rate)."""
        mode = self.auto_yaw
        if mode == AutoYaw.FIXED:
            offset = self.fixed_yaw_offset
            if offset != 0.0:
                limit = self.fixed_yaw_rate * dt
                step = max(-limit, min(limit, offset))
                self.fixed_yaw_offset = offset - step
                self.target_yaw = wrap_pi((self.target_yaw or 0.0) + step)
            return
        if mode == AutoYaw.LOOK_AHEAD:
            if math.hypot(nav.v_north, nav.v_east) <= YAW_LOOK_AHEAD_MIN_SPEED:
                return
            desired = math.atan2(nav.v_east, nav.v_north)
        else:
            if mode == AutoYaw.ROI:
                point, closest = self.roi_ne, 0.5
            elif mode == AutoYaw.CIRCLE and self.circle is not None:
                point, closest = (self.circle.north, self.circle.east), 0.5
            elif self.spline is not None:
                ff_north, ff_east = self.velocity_ff
                if math.hypot(ff_north, ff_east) < 0.5:
                    return
                point, closest = (nav.north + ff_north, nav.east + ff_east), 0.0
            else:
                point, closest = self.target_ne, YAW_LOOK_DIST_MIN_M
            if point is None:
                return
            d_north, d_east = point[0] - nav.north, point[1] - nav.east
            if math.hypot(d_north, d_east) < closest:
                return
            desired = math.atan2(d_east, d_north)
        current = self.target_yaw if self.target_yaw is not None else nav.yaw
        limit = self.limits.yaw_slew * dt
        self.target_yaw = wrap_pi(current + max(-limit, min(limit, wrap_pi(desired - current))))

    def step_circle(self, dt: float) -> None:
        """Move the LOITER_TURNS target point along its circle by one position-loop tick."""
        c = self.circle
        if c is None:
            return
        self.circle_angle += c.rate * dt
        self.circle_flown += abs(c.rate) * dt
        cos_a, sin_a = math.cos(self.circle_angle), math.sin(self.circle_angle)
        self.target_ne = (c.north + c.radius * cos_a, c.east + c.radius * sin_a)
        speed = c.rate * c.radius
        self.velocity_ff = (-speed * sin_a, speed * cos_a)

    def step_spline(self, position: tuple[float, float], dt: float) -> None:
        """Move the SPLINE_WAYPOINT target point along its curve at the move speed, by one
        position-loop tick, while the vehicle keeps within SPLINE_LEASH_S of it; at the end
        the leg becomes an ordinary arrival at its point."""
        spline = self.spline
        if spline is None:
            return
        target = self.target_ne or position
        leash = max(YAW_LOOK_DIST_MIN_M, self.speed * SPLINE_LEASH_S)
        if math.hypot(target[0] - position[0], target[1] - position[1]) > leash:
            self.velocity_ff = (0.0, 0.0)  # wait for the vehicle
            return
        d_north, d_east = spline.tangent(self.spline_s)
        length = max(0.1, math.hypot(d_north, d_east))
        self.spline_s = min(1.0, self.spline_s + self.speed * dt / length)
        if self.spline_s >= 1.0:
            self.target_ne = spline.end
            self.velocity_ff = (0.0, 0.0)
            self.spline = None
            return
        self.target_ne = spline.point(self.spline_s)
        self.velocity_ff = (d_north / length * self.speed, d_east / length * self.speed)

    def end_circle(self) -> None:
        """No LOITER_TURNS circle or SPLINE_WAYPOINT curve is flown any more."""
        self.circle = None
        self.circling = False
        self.spline = None
        self.velocity_ff = (0.0, 0.0)

    def setpoint(self, mode: FlightMode, nav: NavState, pilot: PilotInput) -> Setpoint:
        """The fast loop's demand: the current mode's setpoint."""
        if self.target_yaw is None:
            self.target_yaw = nav.yaw
        return mode.setpoint(self, nav, pilot)

    # -- pieces ------------------------------------------------------------------------------

    def stick_attitude(self, pilot: PilotInput) -> tuple[float, float, float]:
        """Roll and pitch [rad] from the sticks (up to ANGLE_MAX), and the yaw target."""
        a = self.limits.angle_max
        return (pilot.roll * a, -pilot.pitch * a, self.target_yaw)  # type: ignore[return-value]

    def pilot_yaw(self, pilot: PilotInput) -> float:
        """The yaw stick's rate [rad/s], integrated into the yaw target."""
        rate = pilot.yaw * self.limits.pilot_yaw_rate
        if rate:
            self.advance_yaw(rate)
        return rate

    def advance_yaw(self, rate: float) -> float:
        """Integrate a yaw-rate demand into the yaw target over one fast-loop tick."""
        y = (self.target_yaw or 0.0) + rate * self.fast_dt
        self.target_yaw = math.atan2(math.sin(y), math.cos(y))
        return self.target_yaw

    fast_dt = 0.002  # set by the firmware from SCHED_LOOP_RATE

    def throttle_curve(self, throttle: float) -> float:
        """STABILIZE: stick 0 -> 0 N, 0.5 -> hover, 1 -> maximum (two linear pieces)."""
        lim = self.limits
        if throttle <= 0.5:
            return 2.0 * throttle * lim.hover_thrust
        return lim.hover_thrust + (throttle - 0.5) * 2.0 * (lim.max_thrust - lim.hover_thrust)

    def stick_climb(self, throttle: float) -> float:
        """ALT_HOLD/LOITER: the throttle stick is a climb rate, 10 % dead band around 0.5."""
        dz = 0.05
        lim = self.limits
        if throttle > 0.5 + dz:
            return (throttle - 0.5 - dz) / (0.5 - dz) * lim.speed_up
        if throttle < 0.5 - dz:
            return (throttle - 0.5 + dz) / (0.5 - dz) * lim.speed_down
        return 0.0

    def climb_altitude(self, climb: float, nav: NavState) -> float:
        """The altitude target of a climb-rate demand [m]: moved at ``climb`` [m/s] every
        fast-loop tick and kept within the leash of the altitude, so a centred stick holds
        the altitude (not merely a zero climb rate, which lets it wander with the climb-rate
        estimate) and a vehicle that cannot follow does not wind the target away."""
        lim = self.limits
        target = (self.target_alt if self.target_alt is not None else nav.altitude) + (
            climb * self.fast_dt)
        target = max(nav.altitude - lim.alt_leash_down,
                     min(nav.altitude + lim.alt_leash_up, target))
        self.target_alt = target
        return target

    def hold(self, nav: NavState) -> Setpoint:
        """Fly to / hold the position and altitude targets (GUIDED, and the legs of RTL/AUTO);
        after a DO_CHANGE_SPEED climb or descent speed the altitude demand moves toward the
        target at that speed (``paced_altitude``)."""
        alt = self.target_alt if self.target_alt is not None else nav.altitude
        if self.taking_off and abs(alt - nav.altitude) < 0.1:
            self.taking_off = False
        if self.climb_speed is not None or self.descent_speed is not None:
            paced, climb = self.paced_altitude(alt, nav)
            return Setpoint(*self.lean, self.target_yaw, climb=climb,  # type: ignore[arg-type]
                            altitude=paced)
        return Setpoint(*self.lean, self.target_yaw, altitude=alt)  # type: ignore[arg-type]

    def paced_altitude(self, target: float, nav: NavState) -> tuple[float, float]:
        """The altitude demand [m] moved one fast-loop tick toward ``target`` [m] at the
        climb speed up and the descent speed down (DO_CHANGE_SPEED, else WPNAV_SPEED_UP /
        WPNAV_SPEED_DN), and its rate [m/s] as the climb feed-forward. It starts from the
        altitude, and again whenever the vehicle sits on the ground or the demand was not
        moved on the tick before (another mode or target flew meanwhile)."""
        lim = self.limits
        paced = self.paced_alt
        if paced is None or nav.landed or nav.t_us - self.paced_us > 2e6 * self.fast_dt:
            paced = nav.altitude
        self.paced_us = nav.t_us
        up = (self.climb_speed or lim.speed_up) * self.fast_dt
        down = (self.descent_speed or lim.speed_down) * self.fast_dt
        step = max(-down, min(up, target - paced))
        self.paced_alt = paced + step
        return self.paced_alt, step / self.fast_dt

    def land(self, nav: NavState) -> Setpoint:
        """The landing descent (LAND, and the last legs of RTL and AUTO): LAND_SPEED_HIGH,
        then LAND_SPEED below LAND_ALT_LOW, holding the position target if there is one."""
        lim = self.limits
        speed = lim.land_speed if nav.altitude < lim.land_alt_low else lim.land_speed_high
        roll, pitch = self.lean if nav.position_valid else (0.0, 0.0)
        self.landing = True
        return Setpoint(roll, pitch, self.target_yaw, climb=-speed)  # type: ignore[arg-type]

    def distance_to_target(self, nav: NavState) -> float:
        """Horizontal distance to the position target [m] (0 without one)."""
        if self.target_ne is None:
            return 0.0
        return math.hypot(self.target_ne[0] - nav.north, self.target_ne[1] - nav.east)

    def set_leg_speed(self, speed: float) -> None:
        """The position controller's speed for one leg (the commanded speed stays)."""
        self.pos_ctl.gains = replace(self.pos_ctl.gains, wpnav_speed=speed)

    def arrived(self, nav: NavState) -> bool:
        """Within WPNAV_RADIUS of the position target and 1 m of the altitude target."""
        return (self.distance_to_target(nav) < self.limits.wp_radius
                and abs((self.target_alt or 0.0) - nav.altitude) < 1.0)

    def begin_spline(self, end: tuple[float, float], following: tuple[float, float] | None,
                     nav: NavState) -> None:
        """SPLINE_WAYPOINT: a cubic Hermite curve from the last destination (or here) through
        ``end``, as a Catmull-Rom spline: it leaves along the previous spline leg's end tangent
        (else straight toward ``end``) and passes ``end`` along the line from its start to the
        next NAV item's point ``following`` (else straight on); the target point runs along it
        at the move speed (ArduPilot's spline differs in detail: AC_WPNav's SCurve and spline
        shapes)."""
        start = self.target_ne if self.target_ne is not None else (nav.north, nav.east)
        chord = (end[0] - start[0], end[1] - start[1])
        start_tangent = self.spline_end_tangent or chord
        end_tangent = chord
        if following is not None:
            end_tangent = (0.5 * (following[0] - start[0]), 0.5 * (following[1] - start[1]))
        self.spline = Spline(start, start_tangent, end, end_tangent)
        self.spline_s = 0.0
        self.spline_end_tangent = end_tangent
        self.target_ne = start

    def begin_circle(self, turns: float, radius_param: float, centre: tuple[float, float],
                     nav: NavState) -> None:
        """LOITER_TURNS: ``turns`` turns (param1), radius ``radius_param`` [m] (param3; 0:
        CIRCLE_RADIUS; negative: counter-clockwise), around ``centre``; first fly to the
        nearest point of the circle, as ArduCopter's circle_movetoedge_start. The rate is
        CIRCLE_RATE, slower if the speed around the circle would exceed the move speed."""
        radius = abs(radius_param)
        if not (math.isfinite(radius) and radius > 0.0):
            radius = self.limits.circle_radius
        radius = max(1.0, min(radius, MAX_CIRCLE_RADIUS_M))
        rate = min(abs(self.limits.circle_rate), self.speed / radius)
        if radius_param < 0.0:
            rate = -rate
        turns = min(turns, MAX_TURNS) if turns > 0.0 else 0.0  # NaN: 0 turns
        self.circle = Circle(centre[0], centre[1], radius, rate, turns * 2.0 * math.pi)
        d_north, d_east = nav.north - centre[0], nav.east - centre[1]
        distance = math.hypot(d_north, d_east)
        if distance < 0.1:
            d_north, d_east, distance = math.cos(nav.yaw), math.sin(nav.yaw), 1.0
        self.target_ne = (centre[0] + radius * d_north / distance,
                          centre[1] + radius * d_east / distance)
