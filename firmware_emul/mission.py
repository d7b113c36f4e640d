"""AUTO's mission executor: which item of the mission flies, and when the next one starts.

The executor walks the mission as ArduPilot's AP_Mission does: NAV commands move the vehicle
and end when their condition is met; the DO and CONDITION commands after a NAV command run when
it starts; DO_JUMP is followed when the next NAV command is looked for. It sets the navigator's
targets for each leg (``flight.Navigator``) and returns AUTO's setpoint of each tick.

Positions are local NED from the EKF origin, altitudes above home (``nav_frame.NavFrame``).
"""

from __future__ import annotations

import math
from collections.abc import Callable

from firmware_emul.flight import (
    MAX_HOLD_S,
    WP_YAW_NONE,
    AutoYaw,
    Navigator,
    NavState,
    Setpoint,
    auto_yaw_default,
)
from firmware_emul.modes.base import THROTTLE_ZERO
from firmware_emul.modes.rtl import rtl_step
from firmware_emul.nav_frame import NavFrame
from firmware_emul.vehicle_api import MissionItem

# MAV_CMD numbers the AUTO mode flies.
NAV_WAYPOINT = 16
NAV_LOITER_UNLIM = 17
NAV_LOITER_TURNS = 18
NAV_LOITER_TIME = 19
NAV_RETURN_TO_LAUNCH = 20
NAV_LAND = 21
NAV_TAKEOFF = 22
NAV_SPLINE_WAYPOINT = 82
NAV_DELAY = 93
CONDITION_YAW = 115
DO_JUMP = 177
DO_CHANGE_SPEED = 178
DO_LAND_START = 189
DO_SET_ROI_LOCATION = 195
DO_SET_ROI_NONE = 197
DO_SET_ROI = 201
NAV_COMMANDS = frozenset({NAV_WAYPOINT, NAV_LOITER_UNLIM, NAV_LOITER_TURNS, NAV_LOITER_TIME,
                          NAV_RETURN_TO_LAUNCH, NAV_LAND, NAV_TAKEOFF, NAV_SPLINE_WAYPOINT,
                          NAV_DELAY})
#: NAV commands that fly to the item's location (x, y, z).
LOCATION_COMMANDS = frozenset({NAV_WAYPOINT, NAV_LOITER_UNLIM, NAV_LOITER_TURNS, NAV_LOITER_TIME,
                               NAV_LAND, NAV_TAKEOFF, NAV_SPLINE_WAYPOINT})
#: NAV commands that fly to their location like a waypoint and end there (after a hold time).
WAYPOINT_COMMANDS = frozenset({NAV_WAYPOINT, NAV_SPLINE_WAYPOINT, NAV_LOITER_TIME})
DO_COMMANDS = frozenset({CONDITION_YAW, DO_CHANGE_SPEED, DO_LAND_START, DO_SET_ROI_LOCATION,
                         DO_SET_ROI_NONE, DO_SET_ROI})
AUTO_COMMANDS = NAV_COMMANDS | DO_COMMANDS | {DO_JUMP}

#: AUTO_OPTIONS bit 1 (ArduCopter AllowTakeOffWithoutRaisingThrottle): a mission's takeoff
#: from the ground starts without the pilot raising the throttle (bit 0, allow arming, is
#: ``vehicle.arming``'s).
AUTO_OPTIONS_TAKEOFF_WITHOUT_THROTTLE = 2
#: AUTO_OPTIONS bit 2 (ArduCopter IgnorePilotYaw): the pilot's yaw stick does not turn the
#: vehicle in AUTO (it still does during a landing, as ArduCopter's use_pilot_yaw).
AUTO_OPTIONS_IGNORE_PILOT_YAW = 4

#: DO_CHANGE_SPEED param1 (MAVLink SPEED_TYPE): air and ground speed are both a copter's
#: horizontal move speed; climb and descent speed pace its altitude changes.
SPEED_TYPE_AIRSPEED = 0
SPEED_TYPE_GROUNDSPEED = 1
SPEED_TYPE_CLIMB = 2
SPEED_TYPE_DESCENT = 3

#: How many NAV commands (and DO_JUMPs) the takeoff check looks through (AP_Mission: 16).
TAKEOFF_LOOK_AHEAD = 16

#: A DO_JUMP repeat count of -1 repeats forever (ArduPilot AP_MISSION_JUMP_REPEAT_FOREVER).
JUMP_REPEAT_FOREVER = -1

# MAV_FRAME numbers of mission items, and how MISSION_ITEM_INT scales local x, y.
MAV_FRAME_MISSION = 2
MAV_FRAME_LOCAL_ENU = 4
LOCAL_NED_FRAMES = frozenset({1, 7})  # LOCAL_NED, LOCAL_OFFSET_NED (from the origin here)
GLOBAL_FRAMES = frozenset({0, 3, 5, 6, 10, 11})
MSL_FRAMES = frozenset({0, 5})  # altitude above mean sea level; the others: above home
FLOWN_FRAMES = GLOBAL_FRAMES | LOCAL_NED_FRAMES | {MAV_FRAME_LOCAL_ENU, MAV_FRAME_MISSION}
LOCAL_SCALE = 1e4  # MISSION_ITEM_INT: local x, y are metres * 1e4


class MissionExecutor:
    """The mission AUTO flies and where in it the vehicle is (see the module docstring).

    Args:
        nav: the navigator whose targets the legs set.
        frame: the navigation frame the items' locations are placed on.
    """

    def __init__(self, nav: Navigator, frame: NavFrame) -> None:
        self.nav = nav
        self.frame = frame
        self.items: list[MissionItem] = []
        self.index = 0
        self.done = False
        self.jump_counts: dict[int, int] = {}  # DO_JUMP seq -> jumps made
        self.do_end = 0  # the item after the DO commands of the current NAV command
        #: the DO command that runs once a CONDITION_YAW has reached its heading (AP_Mission
        #: holds the DO commands after a condition until it verifies); None: none waits
        self.do_after_yaw: int | None = None
        #: ArduCopter's auto_armed: the pilot has raised the throttle (or there is no pilot,
        #: or AUTO_OPTIONS bit 1) since AUTO was entered, so a takeoff from the ground may start
        self.throttle_raised = False
        #: called with each mission item the vehicle starts (the onboard log's CMD)
        self.item_started: Callable[[MissionItem], None] | None = None

    @property
    def current_item(self) -> MissionItem | None:
        if 0 <= self.index < len(self.items):
            return self.items[self.index]
        return None

    def resume(self, state: NavState) -> None:
        """AUTO entered: resume at the current item; a finished (or emptied) mission starts
        again."""
        self.throttle_raised = False
        if self.done or self.current_item is None:
            self.index = 0
        self.start(self.index, state)

    def starts_with_takeoff(self, mission: list[MissionItem]) -> bool:
        """The next NAV command AUTO would fly of ``mission`` (the stored one, about to be
        flown) is a TAKEOFF, NAV_DELAYs before it skipped and DO_JUMPs followed, at most 16
        NAV commands looked at (AP_Mission's starts_with_takeoff_cmd, from the current item,
        or the first one if the mission is done)."""
        index = 0 if self.done or not 0 <= self.index < len(mission) else self.index
        index = max(index, 1)
        jumps = dict(self.jump_counts)
        looked = 0
        while index < len(mission) and looked < TAKEOFF_LOOK_AHEAD:
            item = mission[index]
            if item.command == DO_JUMP:
                target, repeat = item.param1, item.param2
                done = jumps.get(item.seq, 0)
                if (math.isfinite(target) and target == int(target)
                        and 1 <= target < len(mission)
                        and (repeat <= JUMP_REPEAT_FOREVER or done < repeat)):
                    jumps[item.seq] = done + 1
                    index = int(target)
                    looked += 1
                    continue
            elif item.command in NAV_COMMANDS:
                if item.command != NAV_DELAY:
                    return item.command == NAV_TAKEOFF
                looked += 1
            index += 1
        return False

    def waits_for_throttle(self, pilot_throttle: float | None) -> bool:
        """A takeoff item waits on the ground for the pilot to raise the throttle, as
        ArduCopter's AUTO until auto_armed: ``pilot_throttle`` [0, 1] is the pilot's throttle,
        None without a pilot (this vehicle flies without a radio, so no pilot asks for
        nothing). Once raised (or with AUTO_OPTIONS bit 1) the takeoff goes on."""
        if not self.throttle_raised and (
                pilot_throttle is None or pilot_throttle >= THROTTLE_ZERO
                or self.nav.limits.auto_options & AUTO_OPTIONS_TAKEOFF_WITHOUT_THROTTLE):
            self.throttle_raised = True
        item = self.current_item
        return not self.throttle_raised and item is not None and item.command == NAV_TAKEOFF

    def uses_pilot_yaw(self) -> bool:
        """The pilot's yaw stick turns the vehicle (ArduCopter ModeAuto::use_pilot_yaw):
        unless AUTO_OPTIONS bit 2, and always while landing."""
        item = self.current_item
        return (not self.nav.limits.auto_options & AUTO_OPTIONS_IGNORE_PILOT_YAW
                or (item is not None and item.command == NAV_LAND))

    def start(self, index: int, state: NavState) -> None:
        """Begin (or restart) the mission at item ``index``; from the first item (0 or 1) the
        DO_JUMP counts start again, as ArduPilot's mission start resets them."""
        self.index = index
        self.done = False
        if index <= 1:
            self.jump_counts = {}
        self._start_item(state)

    def item_target(self, item: MissionItem,
                    state: NavState) -> tuple[tuple[float, float], float]:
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
                ne = (state.north, state.east)
            elif self.frame.origin is None:
                raise ValueError("no position origin yet")
            else:
                ne = self.frame.to_local(item.x * 1e-7, item.y * 1e-7)
            if frame in MSL_FRAMES:
                home_msl = self.frame.home_msl
                if home_msl is None:
                    raise ValueError("an altitude above sea level before home is set")
                alt = item.z - home_msl
            else:
                alt = item.z if item.z > 0.0 else state.altitude
        else:
            raise ValueError(f"frame {frame} is not flown")
        if not (math.isfinite(ne[0]) and math.isfinite(ne[1]) and math.isfinite(alt)):
            raise ValueError("a target that is not finite")
        return ne, alt

    def _start_item(self, state: NavState) -> None:
        """Start the NAV command at the current item or the first one after it: item 0 (home,
        as ArduPilot stores it) is skipped, DO commands met on the way run, DO_JUMP is
        followed, an item that cannot be flown is skipped with a warning. Then the DO commands
        that follow the NAV command (up to the next NAV command or DO_JUMP) run at once, as
        AP_Mission runs them while the NAV command flies."""
        nav = self.nav
        nav.end_circle()
        nav.loiter_until_us = None
        nav.landing = False
        self.do_after_yaw = None  # a new NAV command stops a DO command still running
        mission = self.items
        visited = 0
        while True:
            item = self.current_item
            if item is None:
                self.done = True
                return
            if self.index == 0:
                self.index = 1
                continue
            visited += 1
            if visited > 2 * len(mission):
                nav.warnings.append("Mission: no navigation command to fly (a DO_JUMP loop)")
                self.index = len(mission)
                self.done = True
                return
            command = item.command
            if command == DO_JUMP:
                self._jump(item)
                continue
            if command in NAV_COMMANDS:
                problem = self._begin_nav(item, state)
                if not problem:
                    break
                nav.warnings.append(f"Mission: item #{item.seq} skipped: {problem}")
            else:
                self._run_do(item, state)
            self.index += 1
        if self.item_started is not None:
            self.item_started(item)
        self.do_end = self._run_do_commands(self.index + 1, state)

    def _run_do_commands(self, first: int, state: NavState) -> int:
        """Run the DO commands from item ``first`` up to the next NAV command or DO_JUMP, as
        AP_Mission runs them while a NAV command flies; a CONDITION_YAW holds back the ones
        after it until its heading is reached (``do_after_yaw``). Returns the item after
        the last DO command of the run."""
        mission = self.items
        end = first
        self.do_after_yaw = None
        while end < len(mission) and mission[end].command not in NAV_COMMANDS and (
                mission[end].command != DO_JUMP):
            self._run_do(mission[end], state)
            end += 1
            if mission[end - 1].command == CONDITION_YAW and self.nav.auto_yaw == AutoYaw.FIXED:
                self.do_after_yaw = end
                break
        while end < len(mission) and mission[end].command not in NAV_COMMANDS and (
                mission[end].command != DO_JUMP):
            end += 1
        return end

    def _verify_yaw(self, state: NavState) -> None:
        """A CONDITION_YAW holds back the DO commands after it: it keeps the heading mode
        FIXED (the legs of a waypoint would take it back) until the heading is within 2 deg
        of its target, then the DO commands after it run (ArduCopter's verify_yaw)."""
        first = self.do_after_yaw
        if first is None:
            return
        nav = self.nav
        nav.auto_yaw = AutoYaw.FIXED
        if nav.fixed_yaw_reached(state.yaw):
            self._run_do_commands(first, state)

    def _begin_nav(self, item: MissionItem, state: NavState) -> str:
        """Set the targets of a NAV command; the reason it cannot be flown, or ""."""
        nav = self.nav
        command = item.command
        target, alt = (state.north, state.east), state.altitude
        if command in LOCATION_COMMANDS:
            try:
                target, alt = self.item_target(item, state)
            except ValueError as exc:
                return str(exc)
        if command == NAV_DELAY and not item.param1 >= 0.0:
            return "a delay until a time of day is not supported"
        if command == NAV_DELAY and not item.param1 <= MAX_HOLD_S:
            return f"a delay longer than {MAX_HOLD_S:g} s"
        if nav.auto_yaw not in (AutoYaw.ROI, AutoYaw.FIXED) or (
                nav.auto_yaw == AutoYaw.FIXED and nav.limits.wp_yaw_behavior != WP_YAW_NONE):
            nav.auto_yaw = auto_yaw_default(nav.limits.wp_yaw_behavior,
                                            rtl=command == NAV_RETURN_TO_LAUNCH)
        if command == NAV_TAKEOFF:
            nav.taking_off = True
            nav.target_ne = (state.north, state.east)
            nav.target_alt = alt
            if nav.auto_yaw != AutoYaw.ROI:
                nav.auto_yaw = AutoYaw.HOLD
        elif command == NAV_RETURN_TO_LAUNCH:
            nav.rtl_stage = "climb"
        elif command == NAV_DELAY:
            nav.target_ne, nav.target_alt = target, alt
            nav.loiter_until_us = state.t_us + round(item.param1 * 1e6)  # checked finite above
        elif command == NAV_LOITER_TURNS:
            nav.begin_circle(item.param1, item.param3, target, state)
            nav.target_alt = alt
        elif command == NAV_SPLINE_WAYPOINT:
            nav.begin_spline(target, self._next_location(state), state)
            nav.target_alt = alt
        else:
            nav.target_ne = target
            if command != NAV_LAND:
                nav.target_alt = alt
        if command != NAV_SPLINE_WAYPOINT:
            nav.spline_end_tangent = None
        return ""

    def _next_location(self, state: NavState) -> tuple[float, float] | None:
        """The point of the next NAV item after the current one, if it flies to one (DO items
        skipped; None at a DO_JUMP, the end, or an item that cannot be placed)."""
        for item in self.items[self.index + 1:]:
            if item.command == DO_JUMP:
                return None
            if item.command in NAV_COMMANDS:
                if item.command not in LOCATION_COMMANDS or item.command == NAV_TAKEOFF:
                    return None
                try:
                    return self.item_target(item, state)[0]
                except ValueError:
                    return None
        return None

    def _jump(self, item: MissionItem) -> None:
        """DO_JUMP: param1 the item to jump to, param2 how many times (-1 forever); the jumps
        made are counted per DO_JUMP item, and once they are used up the mission goes on."""
        target, repeat = item.param1, item.param2
        if not (math.isfinite(target) and target == int(target)
                and 1 <= target < len(self.items)):
            self.nav.warnings.append(
                f"Mission: DO_JUMP #{item.seq} to a missing item {target:g}")
            self.index += 1
            return
        done = self.jump_counts.get(item.seq, 0)
        if repeat <= JUMP_REPEAT_FOREVER or done < repeat:
            self.jump_counts[item.seq] = done + 1
            self.index = int(target)
        else:
            self.index += 1

    def _run_do(self, item: MissionItem, state: NavState) -> None:
        """Run one DO or CONDITION command (the others are ignored; set_mission warned)."""
        nav = self.nav
        if self.item_started is not None:
            self.item_started(item)
        command = item.command
        if command == DO_CHANGE_SPEED:
            # param1 the SPEED_TYPE, param2 [m/s], -1 = no change
            if item.param1 in (SPEED_TYPE_AIRSPEED, SPEED_TYPE_GROUNDSPEED) and item.param2 > 0.0:
                nav.set_speed(item.param2)
            elif item.param1 in (SPEED_TYPE_CLIMB, SPEED_TYPE_DESCENT) and item.param2 > 0.0:
                nav.set_vertical_speed(item.param2, climb=item.param1 == SPEED_TYPE_CLIMB)
        elif command == CONDITION_YAW:
            angle, rate = item.param1, item.param2
            if not (0.0 <= angle <= 360.0 and math.isfinite(rate)):
                nav.warnings.append(f"Mission: CONDITION_YAW #{item.seq} skipped: angle "
                                    f"{angle:g} not in 0..360 deg or rate {rate:g}")
                return
            direction = -1 if item.param3 < 0.0 else 1 if item.param3 > 0.0 else 0
            nav.set_fixed_yaw(angle, rate, direction, item.param4 > 0.0, state.yaw)
        elif command == DO_SET_ROI_NONE or (command == DO_SET_ROI and item.param1 == 0.0):
            nav.set_roi(None)
        elif command in (DO_SET_ROI_LOCATION, DO_SET_ROI):
            if item.x == 0 and item.y == 0:
                nav.set_roi(None)  # a zero location switches the ROI off, as ArduPilot
                return
            try:
                roi, _ = self.item_target(item, state)
            except ValueError as exc:
                nav.warnings.append(f"Mission: item #{item.seq} skipped: {exc}")
                return
            nav.set_roi(roi)

    def _advance(self, state: NavState) -> None:
        """The current NAV command is done: go on after its DO commands."""
        self.index = max(self.index + 1, self.do_end)
        self._start_item(state)

    def step(self, state: NavState) -> Setpoint:
        """AUTO's setpoint of one fast-loop tick: fly the current NAV command, and start the
        next one when its condition is met."""
        nav = self.nav
        item = self.current_item
        if item is None or self.done:
            self.done = True
            return nav.hold(state)
        self._verify_yaw(state)
        cmd = item.command
        if cmd == NAV_TAKEOFF:
            if state.altitude >= (nav.target_alt or 0.0) - 0.3:
                nav.taking_off = False
                self._advance(state)
            return nav.hold(state)
        if cmd in WAYPOINT_COMMANDS:
            if nav.spline is None and nav.arrived(state):
                hold_s = min(item.param1, MAX_HOLD_S) if item.param1 > 0.0 else 0.0
                if nav.loiter_until_us is None:
                    nav.loiter_until_us = state.t_us + round(hold_s * 1e6)
                if state.t_us >= nav.loiter_until_us:
                    self._advance(state)
            return nav.hold(state)
        if cmd == NAV_LOITER_UNLIM:
            return nav.hold(state)  # until the mode or the current item changes
        if cmd == NAV_DELAY:
            if state.t_us >= (nav.loiter_until_us or 0):
                self._advance(state)
            return nav.hold(state)
        if cmd == NAV_LOITER_TURNS:
            circle = nav.circle
            if circle is None:
                self._advance(state)
            elif not nav.circling:
                if nav.arrived(state):
                    nav.circling = True
                    nav.circle_angle = math.atan2(state.east - circle.east,
                                                  state.north - circle.north)
                    nav.circle_flown = 0.0
                    if nav.auto_yaw != AutoYaw.ROI:
                        nav.auto_yaw = AutoYaw.CIRCLE
            elif nav.circle_flown >= circle.angle_to_fly:
                self._advance(state)
            return nav.hold(state)
        if cmd == NAV_LAND:
            if nav.distance_to_target(state) > nav.limits.wp_radius and not nav.landing:
                return nav.hold(state)
            sp = nav.land(state)
            if state.landed:
                self._advance(state)
            return sp
        if cmd == NAV_RETURN_TO_LAUNCH:
            sp = rtl_step(nav, state)
            if state.landed and nav.rtl_stage == "land":
                self._advance(state)
            return sp
        self._advance(state)
        return nav.hold(state)
