"""What each flight mode asks of the controllers: the setpoint of one control tick.

The mode logic reads the estimates and the pilot's or the GCS's inputs and returns a
``Setpoint``: an attitude target (roll, pitch, yaw in NED) and a vertical demand (a collective
thrust, a climb rate, or an altitude). Horizontal position and velocity targets become lean
angles through the position controller here, at the position-loop rate; the firmware's fast
loop turns the setpoint into torques, thrust and motor commands.

Positions are local NED relative to the EKF origin (the first GPS fix), altitudes are up,
relative to home (the barometer is zeroed at arming), all in SI units.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import NamedTuple

from firmware_emul.control.position import LeanTarget, PositionController
from firmware_emul.estimation.position import local_tangent_plane
from firmware_emul.vehicle.modes import Mode
from firmware_emul.vehicle_api import MissionItem

# MAV_CMD numbers the AUTO mode flies.
NAV_WAYPOINT = 16
NAV_LOITER_TIME = 19
NAV_RETURN_TO_LAUNCH = 20
NAV_LAND = 21
NAV_TAKEOFF = 22
DO_CHANGE_SPEED = 178
AUTO_COMMANDS = (NAV_WAYPOINT, NAV_LOITER_TIME, NAV_RETURN_TO_LAUNCH, NAV_LAND, NAV_TAKEOFF,
                 DO_CHANGE_SPEED)

# MAV_FRAME numbers of mission items, and how MISSION_ITEM_INT scales local x, y.
MAV_FRAME_MISSION = 2
MAV_FRAME_LOCAL_ENU = 4
LOCAL_NED_FRAMES = frozenset({1, 7})  # LOCAL_NED, LOCAL_OFFSET_NED (from the origin here)
GLOBAL_FRAMES = frozenset({0, 3, 5, 6, 10, 11})
MSL_FRAMES = frozenset({0, 5})  # altitude above mean sea level; the others: above home
FLOWN_FRAMES = GLOBAL_FRAMES | LOCAL_NED_FRAMES | {MAV_FRAME_LOCAL_ENU, MAV_FRAME_MISSION}
LOCAL_SCALE = 1e4  # MISSION_ITEM_INT: local x, y are metres * 1e4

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
    PSC_POSZ_P), hover thrust and maximum thrust [N]."""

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


NO_LEAN = LeanTarget(0.0, 0.0, (0.0, 0.0), (0.0, 0.0), False)
"""The position loop at rest: level, no velocity or acceleration target."""


class Navigator:
    """The flight-mode logic (see the module docstring). One per vehicle."""

    def __init__(self, position_controller: PositionController, limits: NavLimits) -> None:
        self.pos_ctl = position_controller
        self.limits = limits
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
        self.home_ne = (0.0, 0.0)
        self.speed = self.limits.wpnav_speed
        self.lean = (0.0, 0.0)
        self.lean_target = NO_LEAN  # the position loop's last output (for the onboard log)
        self.mission: list[MissionItem] = []
        self.mission_index = 0
        self.mission_done = False
        self.home_msl: float | None = None
        self.warnings: list[str] = []
        self.rtl_stage = ""
        self.loiter_until_us: int | None = None
        self.landing = False
        self.taking_off = False
        self.origin_latlon: tuple[float, float] | None = None
        #: called with each mission item the vehicle starts (the onboard log's CMD)
        self.item_started: Callable[[MissionItem], None] | None = None

    # -- targets given by commands -----------------------------------------------------------

    def enter(self, mode: Mode, nav: NavState) -> None:
        """Initialise a mode's targets from where the vehicle is."""
        self.target_ne = (nav.north, nav.east) if nav.position_valid else None
        self.target_alt = nav.altitude
        self.target_yaw = nav.yaw
        self.attitude_target = None
        self.velocity_target = None
        self.landing = mode == Mode.LAND
        self.taking_off = False
        self.rtl_stage = "climb" if mode == Mode.RTL else ""
        self.loiter_until_us = None
        self.pos_ctl.reset()
        if mode == Mode.AUTO:
            # Resume at the current item; a finished (or emptied) mission starts again.
            if self.mission_done or self.current_item is None:
                self.mission_index = 0
            self.start_mission(self.mission_index, nav)

    def takeoff(self, altitude: float, nav: NavState) -> None:
        """Climb to ``altitude`` [m above home] holding the current horizontal position."""
        self.target_ne = (nav.north, nav.east) if nav.position_valid else None
        self.target_alt = altitude
        self.target_yaw = nav.yaw
        self.attitude_target = None
        self.velocity_target = None
        self.taking_off = True

    def go_to(self, north: float, east: float, altitude: float, yaw: float | None) -> None:
        """GUIDED position target [m NED from origin, m above home]."""
        self.target_ne = (north, east)
        self.target_alt = altitude
        if yaw is not None:
            self.target_yaw = yaw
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
        climb = max(-lim.speed_down, min(lim.speed_up, -v_down))
        self.velocity_target = (v_north, v_east, climb)
        self.velocity_target_us = now_us
        if yaw is not None:
            self.target_yaw = yaw
        self.attitude_target = None
        self.taking_off = False

    def set_speed(self, speed: float) -> None:
        """DO_CHANGE_SPEED: horizontal speed of position moves [m/s], within (0, 50]."""
        self.speed = max(0.1, min(speed, 50.0))
        self.pos_ctl.gains = replace(self.pos_ctl.gains, wpnav_speed=self.speed)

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

    def update_position(self, mode: Mode, nav: NavState, pilot: PilotInput, dt: float) -> None:
        """Position loop (50 Hz): lean angles for the modes that hold or track a position.
        While attitude targets fly the vehicle the loop rests (no integrator wind-up)."""
        if not nav.position_valid or self.attitude_target_active(nav.t_us):
            self.lean = (0.0, 0.0)
            self.lean_target = NO_LEAN
            self.pos_ctl.reset()
            return
        pos = (nav.north, nav.east)
        vel = (nav.v_north, nav.v_east)
        if self.target_ne is None:
            self.target_ne = pos
        if mode == Mode.LOITER and (pilot.roll or pilot.pitch):
            # Sticks fly a velocity; the held position follows the vehicle.
            c, s = math.cos(nav.yaw), math.sin(nav.yaw)
            fwd, right = -pilot.pitch * self.speed, pilot.roll * self.speed
            lean = self.pos_ctl.update_velocity((c * fwd - s * right, s * fwd + c * right), vel,
                                                nav.yaw, dt)
            self.target_ne = pos
        elif mode == Mode.GUIDED and self.velocity_target_active(nav.t_us):
            # A velocity target flies the velocity loop, as the sticks do in LOITER; the held
            # position follows the vehicle, so it stops where it is when the target ends.
            v_north, v_east, _ = self.velocity_target  # type: ignore[misc]
            lean = self.pos_ctl.update_velocity((v_north, v_east), vel, nav.yaw, dt)
            self.target_ne = pos
        else:
            lean = self.pos_ctl.update(self.target_ne, pos, vel, nav.yaw, dt)
        self.lean = (lean.roll, lean.pitch)
        self.lean_target = lean

    def setpoint(self, mode: Mode, nav: NavState, pilot: PilotInput) -> Setpoint:
        """The fast loop's demand for the current mode."""
        if self.target_yaw is None:
            self.target_yaw = nav.yaw
        if mode == Mode.STABILIZE:
            return Setpoint(*self._stick_attitude(pilot), self._pilot_yaw(pilot),
                            thrust=self._throttle_curve(pilot.throttle))
        if mode == Mode.ALT_HOLD:
            climb = self._stick_climb(pilot.throttle)
            return Setpoint(*self._stick_attitude(pilot), self._pilot_yaw(pilot), climb=climb,
                            altitude=self._climb_altitude(climb, nav))
        if mode == Mode.LOITER:
            climb = self._stick_climb(pilot.throttle)
            return Setpoint(*self.lean, self.target_yaw, self._pilot_yaw(pilot), climb=climb,
                            altitude=self._climb_altitude(climb, nav))
        if mode in (Mode.GUIDED, Mode.GUIDED_NOGPS):
            att = self.attitude_target
            if att is not None and not self.attitude_target_active(nav.t_us):
                # The attitude targets stopped: hold level where the vehicle is now.
                self.attitude_target = None
                self.target_ne = (nav.north, nav.east) if nav.position_valid else None
                self.target_alt = nav.altitude
                att = None
            if att is not None:
                roll, pitch, yaw, yaw_rate, climb = att
                altitude = self._climb_altitude(climb, nav)
                if yaw_rate is not None:
                    return Setpoint(roll, pitch, self._advance_yaw(yaw_rate), yaw_rate,
                                    climb=climb, altitude=altitude)
                self.target_yaw = yaw
                return Setpoint(roll, pitch, yaw, climb=climb, altitude=altitude)
            if mode == Mode.GUIDED_NOGPS:
                return self._hold(nav)._replace(roll=0.0, pitch=0.0)
            if self.velocity_target is not None:
                if self.velocity_target_active(nav.t_us):
                    climb = self.velocity_target[2]
                    return Setpoint(*self.lean, self.target_yaw, climb=climb,
                                    altitude=self._climb_altitude(climb, nav))
                # The velocity targets stopped: stop and hold where the vehicle is now.
                self.velocity_target = None
                self.target_ne = (nav.north, nav.east) if nav.position_valid else None
                self.target_alt = nav.altitude
            return self._hold(nav)
        if mode == Mode.BRAKE:
            # Stop where the mode was entered and hold there (position and altitude).
            return self._hold(nav)
        if mode == Mode.LAND:
            return self._land(nav)
        if mode == Mode.RTL:
            return self._rtl(nav)
        if mode == Mode.AUTO:
            return self._auto(nav)
        return Setpoint(0.0, 0.0, self.target_yaw, climb=0.0)

    # -- pieces ------------------------------------------------------------------------------

    def _stick_attitude(self, pilot: PilotInput) -> tuple[float, float, float]:
        a = self.limits.angle_max
        return (pilot.roll * a, -pilot.pitch * a, self.target_yaw)  # type: ignore[return-value]

    def _pilot_yaw(self, pilot: PilotInput) -> float:
        rate = pilot.yaw * self.limits.pilot_yaw_rate
        if rate:
            self._advance_yaw(rate)
        return rate

    def _advance_yaw(self, rate: float) -> float:
        """Integrate a yaw-rate demand into the yaw target over one fast-loop tick."""
        y = (self.target_yaw or 0.0) + rate * self.fast_dt
        self.target_yaw = math.atan2(math.sin(y), math.cos(y))
        return self.target_yaw

    fast_dt = 0.002  # set by the firmware from SCHED_LOOP_RATE

    def _throttle_curve(self, throttle: float) -> float:
        """STABILIZE: stick 0 -> 0 N, 0.5 -> hover, 1 -> maximum (two linear pieces)."""
        lim = self.limits
        if throttle <= 0.5:
            return 2.0 * throttle * lim.hover_thrust
        return lim.hover_thrust + (throttle - 0.5) * 2.0 * (lim.max_thrust - lim.hover_thrust)

    def _stick_climb(self, throttle: float) -> float:
        """ALT_HOLD/LOITER: the throttle stick is a climb rate, 10 % dead band around 0.5."""
        dz = 0.05
        lim = self.limits
        if throttle > 0.5 + dz:
            return (throttle - 0.5 - dz) / (0.5 - dz) * lim.speed_up
        if throttle < 0.5 - dz:
            return (throttle - 0.5 + dz) / (0.5 - dz) * lim.speed_down
        return 0.0

    def _climb_altitude(self, climb: float, nav: NavState) -> float:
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

    def _hold(self, nav: NavState) -> Setpoint:
        """Fly to / hold the position and altitude targets (GUIDED, and the legs of RTL/AUTO)."""
        alt = self.target_alt if self.target_alt is not None else nav.altitude
        if self.taking_off and abs(alt - nav.altitude) < 0.1:
            self.taking_off = False
        return Setpoint(*self.lean, self.target_yaw, altitude=alt)  # type: ignore[arg-type]

    def _land(self, nav: NavState) -> Setpoint:
        lim = self.limits
        speed = lim.land_speed if nav.altitude < lim.land_alt_low else lim.land_speed_high
        roll, pitch = self.lean if nav.position_valid else (0.0, 0.0)
        self.landing = True
        return Setpoint(roll, pitch, self.target_yaw, climb=-speed)  # type: ignore[arg-type]

    def _distance_to_target(self, nav: NavState) -> float:
        if self.target_ne is None:
            return 0.0
        return math.hypot(self.target_ne[0] - nav.north, self.target_ne[1] - nav.east)

    def _rtl(self, nav: NavState) -> Setpoint:
        """RTL as ArduCopter: climb to RTL_ALT (or stay higher), return at RTL_SPEED, loiter
        RTL_LOIT_TIME above home, then land (or, with RTL_ALT_FINAL, descend to it and hold)."""
        lim = self.limits
        if self.rtl_stage == "climb":
            self.target_alt = max(lim.rtl_alt, nav.altitude)
            if nav.altitude >= self.target_alt - 0.5:
                self.rtl_stage = "return"
                self.target_ne = self.home_ne
                self._set_leg_speed(lim.rtl_speed)
        elif self.rtl_stage == "return":
            self.target_ne = self.home_ne
            if self._distance_to_target(nav) < lim.wp_radius:
                self.rtl_stage = "loiter"
                self.loiter_until_us = nav.t_us + round(lim.rtl_loiter_s * 1e6)
                self._set_leg_speed(self.speed)
        elif self.rtl_stage == "loiter" and nav.t_us >= (self.loiter_until_us or 0):
            self.rtl_stage = "land" if lim.rtl_alt_final <= 0.0 else "final"
            self.target_alt = lim.rtl_alt_final
        if self.rtl_stage == "land":
            return self._land(nav)
        return self._hold(nav)

    def _set_leg_speed(self, speed: float) -> None:
        """The position controller's speed for one leg (the commanded speed stays)."""
        self.pos_ctl.gains = replace(self.pos_ctl.gains, wpnav_speed=speed)

    # -- AUTO --------------------------------------------------------------------------------

    @property
    def current_item(self) -> MissionItem | None:
        if 0 <= self.mission_index < len(self.mission):
            return self.mission[self.mission_index]
        return None

    def start_mission(self, index: int, nav: NavState) -> None:
        """Begin (or restart) the mission at item ``index``."""
        self.mission_index = index
        self.mission_done = False
        self._start_item(nav)

    def _item_target(self, item: MissionItem, nav: NavState) -> tuple[tuple[float, float], float]:
        """Where a NAV item goes: north/east from the EKF origin [m] and the altitude above
        home [m], by the item's MAV_FRAME. x = y = 0 (or a frame without a position) means
        here; z = 0 in a relative frame means the current altitude. ValueError for a frame
        this vehicle does not fly or a position it cannot place."""
        frame = item.frame
        if frame in LOCAL_NED_FRAMES:
            ne = (item.x / LOCAL_SCALE, item.y / LOCAL_SCALE)
            alt = -item.z
        elif frame == MAV_FRAME_LOCAL_ENU:
            ne = (item.y / LOCAL_SCALE, item.x / LOCAL_SCALE)
            alt = item.z
        elif frame in GLOBAL_FRAMES or frame == MAV_FRAME_MISSION:
            if (item.x == 0 and item.y == 0) or frame == MAV_FRAME_MISSION:
                ne = (nav.north, nav.east)
            elif self.origin_latlon is None:
                raise ValueError("no position origin yet")
            else:
                ne = local_tangent_plane(item.x * 1e-7, item.y * 1e-7, *self.origin_latlon)
            if frame in MSL_FRAMES:
                if self.home_msl is None:
                    raise ValueError("an altitude above sea level before home is set")
                alt = item.z - self.home_msl
            else:
                alt = item.z if item.z > 0.0 else nav.altitude
        else:
            raise ValueError(f"frame {frame} is not flown")
        if not (math.isfinite(ne[0]) and math.isfinite(ne[1]) and math.isfinite(alt)):
            raise ValueError("a target that is not finite")
        return ne, alt

    def _start_item(self, nav: NavState) -> None:
        """Set the targets of the current item; skip the home item 0, run DO commands, skip
        (with a warning) an item that cannot be flown."""
        while True:
            item = self.current_item
            if item is None:
                self.mission_done = True
                return
            if self.mission_index == 0:
                self.mission_index += 1  # item 0 is home, as ArduPilot stores it
                continue
            if item.command == DO_CHANGE_SPEED:
                if item.param2 > 0.0:
                    self.set_speed(item.param2)
                if self.item_started is not None:
                    self.item_started(item)
                self.mission_index += 1
                continue
            if item.command in (NAV_WAYPOINT, NAV_LOITER_TIME, NAV_LAND, NAV_TAKEOFF):
                try:
                    target, alt = self._item_target(item, nav)
                except ValueError as exc:
                    self.warnings.append(f"Mission: item #{item.seq} skipped: {exc}")
                    self.mission_index += 1
                    continue
            break
        if self.item_started is not None:
            self.item_started(item)
        self.loiter_until_us = None
        self.landing = False
        if item.command == NAV_TAKEOFF:
            self.taking_off = True
            self.target_ne = (nav.north, nav.east)
            self.target_alt = alt
        elif item.command in (NAV_WAYPOINT, NAV_LOITER_TIME, NAV_LAND):
            self.target_ne = target
            if item.command != NAV_LAND:
                self.target_alt = alt
        elif item.command == NAV_RETURN_TO_LAUNCH:
            self.rtl_stage = "climb"

    def _advance(self, nav: NavState) -> None:
        self.mission_index += 1
        self._start_item(nav)

    def _auto(self, nav: NavState) -> Setpoint:
        item = self.current_item
        if item is None or self.mission_done:
            self.mission_done = True
            return self._hold(nav)
        lim = self.limits
        cmd = item.command
        if cmd == NAV_TAKEOFF:
            if nav.altitude >= (self.target_alt or 0.0) - 0.3:
                self.taking_off = False
                self._advance(nav)
            return self._hold(nav)
        if cmd in (NAV_WAYPOINT, NAV_LOITER_TIME):
            arrived = (self._distance_to_target(nav) < lim.wp_radius
                       and abs((self.target_alt or 0.0) - nav.altitude) < 1.0)
            if arrived:
                hold_s = item.param1 if item.param1 > 0.0 else 0.0
                if self.loiter_until_us is None:
                    self.loiter_until_us = nav.t_us + round(hold_s * 1e6)
                if nav.t_us >= self.loiter_until_us:
                    self._advance(nav)
            return self._hold(nav)
        if cmd == NAV_LAND:
            if self._distance_to_target(nav) > lim.wp_radius and not self.landing:
                return self._hold(nav)
            sp = self._land(nav)
            if nav.landed:
                self._advance(nav)
            return sp
        if cmd == NAV_RETURN_TO_LAUNCH:
            sp = self._rtl(nav)
            if nav.landed and self.rtl_stage == "land":
                self._advance(nav)
            return sp
        self._advance(nav)
        return self._hold(nav)
