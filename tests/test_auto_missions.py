"""Missions and heading as ArduCopter flies them (issue 14), flown in-process on the
rigid-body dynamics: the heading toward the next waypoint (WP_YAW_BEHAVIOR), DO_JUMP repeat
counts, LOITER_TIME and NAV_DELAY durations, CONDITION_YAW (mission item and command),
DO_SET_ROI, DO_CHANGE_SPEED, LOITER_TURNS, RTL at the end, DO_REPOSITION's change-mode flag,
the flight-mode switch and AUTO_OPTIONS arming.

Positions in the missions are MAV_FRAME_LOCAL_NED items (x, y in metres * 1e4 from the EKF
origin, z down); headings are measured on the world's truth (NED yaw = -psi of the paper's
NWU frame), positions on truth too (NWU x north, -y east).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import pytest

from firmware_emul.flight import AutoYaw
from firmware_emul.mission import (
    CONDITION_YAW,
    DO_CHANGE_SPEED,
    DO_JUMP,
    DO_LAND_START,
    DO_SET_ROI_LOCATION,
    DO_SET_ROI_NONE,
    NAV_DELAY,
    NAV_LAND,
    NAV_LOITER_TIME,
    NAV_LOITER_TURNS,
    NAV_LOITER_UNLIM,
    NAV_RETURN_TO_LAUNCH,
    NAV_SPLINE_WAYPOINT,
    NAV_TAKEOFF,
    NAV_WAYPOINT,
)
from firmware_emul.vehicle.modes import Mode
from firmware_emul.vehicle_api import MissionItem, Result
from sitl.frames import wrap_pi
from sitl.simulation import InProcessSim
from tests.rigs import airborne, parameters

MAV_FRAME_LOCAL_NED = 1
DT = 0.1  # sampling step of the checks [s of simulated time]


def vehicle(params: dict[str, float] | None = None) -> InProcessSim:
    """A vehicle on the ground, the given parameters set."""
    return InProcessSim(params=parameters(params))


def item(seq: int, command: int, north: float = 0.0, east: float = 0.0, alt: float = 5.0,
         p1: float = 0.0, p2: float = 0.0, p3: float = 0.0, p4: float = 0.0) -> MissionItem:
    """A mission item in MAV_FRAME_LOCAL_NED: north, east [m from the origin], alt [m up]."""
    return MissionItem(seq, MAV_FRAME_LOCAL_NED, command, 0, 1, p1, p2, p3, p4,
                       round(north * 1e4), round(east * 1e4), -alt)


def here(sim: InProcessSim) -> tuple[float, float]:
    nav = sim.firmware.nav_state()
    return nav.north, nav.east


def heading_deg(sim: InProcessSim) -> float:
    """True heading [deg, 0..360, clockwise from north]."""
    return math.degrees(-sim.world.outputs()[8]) % 360.0


def angle_between_deg(a: float, b: float) -> float:
    return abs(math.degrees(wrap_pi(math.radians(a - b))))


def fly(sim: InProcessSim, seconds: float, each: Callable[[InProcessSim], None]) -> None:
    """Fly ``seconds`` of simulated time, calling ``each`` every DT."""
    for _ in range(round(seconds / DT)):
        sim.run_for(DT)
        each(sim)


def start(sim: InProcessSim, items: list[MissionItem]) -> None:
    fw = sim.firmware
    assert fw.set_mission(0, items).ok
    assert fw.mission_start(0).ok


@pytest.mark.slow
def test_the_heading_turns_toward_the_next_waypoint_by_default() -> None:
    sim = airborne()
    n0, e0 = here(sim)
    assert sim.firmware.params.get("WP_YAW_BEHAVIOR") == 2  # ArduCopter's default
    start(sim, [item(0, NAV_WAYPOINT), item(1, NAV_WAYPOINT, n0, e0 + 30.0),
                item(2, NAV_WAYPOINT, n0 - 20.0, e0 + 30.0)])
    legs: dict[int, list[float]] = {1: [], 2: []}

    def sample(s: InProcessSim) -> None:
        index = s.firmware.mission_executor.index
        north, east = s.world.outputs()[0], -s.world.outputs()[1]
        target = (n0, e0 + 30.0) if index == 1 else (n0 - 20.0, e0 + 30.0)
        if index in legs and math.hypot(target[0] - north, target[1] - east) > 8.0:
            legs[index].append(heading_deg(s))

    fly(sim, 30.0, sample)
    # after the turn (60 deg/s, ATC_SLEW_YAW): east on the first leg, south on the second
    assert legs[1] and legs[2]
    assert max(angle_between_deg(h, 90.0) for h in legs[1][20:]) < 5.0
    assert max(angle_between_deg(h, 180.0) for h in legs[2][20:]) < 5.0


@pytest.mark.slow
def test_wp_yaw_behavior_0_keeps_the_heading() -> None:
    sim = airborne({"WP_YAW_BEHAVIOR": 0})
    n0, e0 = here(sim)
    h0 = heading_deg(sim)
    start(sim, [item(0, NAV_WAYPOINT), item(1, NAV_WAYPOINT, n0, e0 + 20.0)])
    worst = [0.0]
    fly(sim, 12.0, lambda s: worst.__setitem__(0, max(worst[0],
                                                       angle_between_deg(heading_deg(s), h0))))
    assert worst[0] < 3.0
    assert sim.world.outputs()[1] == pytest.approx(-(e0 + 20.0), abs=2.5)  # got there


@pytest.mark.slow
def test_do_jump_repeats_its_count_then_goes_on() -> None:
    sim = airborne()
    n0, e0 = here(sim)
    # 1 -> 2 -> jump to 1 twice -> 4: items 1 and 2 fly three times each
    start(sim, [item(0, NAV_WAYPOINT), item(1, NAV_WAYPOINT, n0 + 5.0, e0),
                item(2, NAV_WAYPOINT, n0 + 5.0, e0 + 5.0), item(3, DO_JUMP, p1=1, p2=2),
                item(4, NAV_WAYPOINT, n0, e0)])
    visited = [sim.firmware.mission_executor.index]

    def sample(s: InProcessSim) -> None:
        if s.firmware.mission_executor.index != visited[-1]:
            visited.append(s.firmware.mission_executor.index)

    fly(sim, 60.0, sample)
    assert visited == [1, 2, 1, 2, 1, 2, 4, 5]  # 5: past the end, the mission is done
    assert sim.firmware.mission_executor.done


@pytest.mark.slow
def test_do_jump_minus_one_repeats_forever() -> None:
    sim = airborne()
    n0, e0 = here(sim)
    start(sim, [item(0, NAV_WAYPOINT), item(1, NAV_WAYPOINT, n0 + 5.0, e0),
                item(2, NAV_WAYPOINT, n0, e0), item(3, DO_JUMP, p1=1, p2=-1),
                item(4, NAV_LAND)])
    visits = [0]
    last = [1]

    def sample(s: InProcessSim) -> None:
        index = s.firmware.mission_executor.index
        if index != last[0]:
            visits[0] += index == 1
            last[0] = index

    fly(sim, 60.0, sample)
    assert visits[0] >= 5
    assert sim.firmware.mission_executor.index in (1, 2)  # never reaches the LAND


@pytest.mark.slow
def test_loiter_time_holds_for_its_seconds_after_arriving() -> None:
    sim = airborne()
    n0, e0 = here(sim)
    start(sim, [item(0, NAV_WAYPOINT), item(1, NAV_LOITER_TIME, n0 + 8.0, e0, p1=4.0),
                item(2, NAV_LOITER_UNLIM, n0, e0)])
    fw = sim.firmware
    assert sim.run_until(lambda s: fw.nav.loiter_until_us is not None, 20.0)
    arrived_us = sim.t_us
    assert sim.run_until(lambda s: fw.mission_executor.index == 2, 10.0)
    assert (sim.t_us - arrived_us) / 1e6 == pytest.approx(4.0, abs=0.01)
    o = sim.world.outputs()
    assert math.hypot(o[0] - (n0 + 8.0), -o[1] - e0) < 2.5  # it waited at the point


@pytest.mark.slow
def test_nav_delay_holds_in_place_for_its_seconds() -> None:
    sim = airborne()
    n0, e0 = here(sim)
    start(sim, [item(0, NAV_WAYPOINT), item(1, NAV_DELAY, p1=3.0),
                item(2, NAV_WAYPOINT, n0 + 10.0, e0)])
    fw = sim.firmware
    t0 = sim.t_us
    assert sim.run_until(lambda s: fw.mission_executor.index == 2, 10.0)
    assert (sim.t_us - t0) / 1e6 == pytest.approx(3.0, abs=0.01)
    assert math.hypot(*(a - b for a, b in zip(here(sim), (n0, e0), strict=True))) < 1.0


@pytest.mark.slow
def test_condition_yaw_in_a_mission_turns_to_the_heading() -> None:
    sim = airborne()
    n0, e0 = here(sim)
    start(sim, [item(0, NAV_WAYPOINT), item(1, NAV_LOITER_UNLIM, n0, e0),
                item(2, CONDITION_YAW, p1=135.0, p2=45.0, p3=1.0, p4=0.0)])
    sim.run_for(1.0)
    h1 = heading_deg(sim)
    sim.run_for(1.0)
    turned = (heading_deg(sim) - h1) % 360.0  # clockwise (p3 = 1), at 45 deg/s
    assert turned == pytest.approx(45.0, abs=5.0)
    sim.run_for(4.0)
    assert angle_between_deg(heading_deg(sim), 135.0) < 3.0
    assert sim.firmware.nav.fixed_yaw_reached(sim.firmware.ahrs.estimate().yaw)


@pytest.mark.slow
def test_condition_yaw_holds_back_the_do_commands_after_it_until_turned() -> None:
    sim = airborne()
    n0, e0 = here(sim)
    h0 = heading_deg(sim)
    behind = math.radians(h0 + 180.0)
    roi = (n0 + 20.0 * math.cos(behind), e0 + 20.0 * math.sin(behind))
    # 90 deg clockwise at 30 deg/s (3 s), then an ROI behind the vehicle
    start(sim, [item(0, NAV_WAYPOINT), item(1, NAV_LOITER_UNLIM, n0, e0),
                item(2, CONDITION_YAW, p1=90.0, p2=30.0, p3=1.0, p4=1.0),
                item(3, DO_SET_ROI_LOCATION, *roi)])
    sim.run_for(2.0)
    fw = sim.firmware
    assert fw.nav.auto_yaw == AutoYaw.FIXED and fw.nav.roi_ne is None  # the ROI waits
    assert angle_between_deg(heading_deg(sim), h0 + 60.0) < 8.0
    sim.run_for(6.0)  # turned, then the ROI ran and the nose turned to it
    assert fw.nav.auto_yaw == AutoYaw.ROI
    assert angle_between_deg(heading_deg(sim), h0 + 180.0) < 3.0


@pytest.mark.slow
def test_condition_yaw_command_absolute_and_relative_and_refusals() -> None:
    sim = airborne()
    fw = sim.firmware
    h0 = heading_deg(sim)
    assert angle_between_deg(h0, 90.0) > 60.0
    assert fw.condition_yaw(90.0, 30.0, 0, False).ok
    sim.run_for(1.0)
    assert angle_between_deg(heading_deg(sim), h0) == pytest.approx(30.0, abs=8.0)  # 30 deg/s
    sim.run_for(4.0)
    assert angle_between_deg(heading_deg(sim), 90.0) < 3.0
    assert fw.condition_yaw(45.0, 0.0, -1, True).ok  # 45 deg counter-clockwise
    sim.run_for(3.0)
    assert angle_between_deg(heading_deg(sim), 45.0) < 3.0
    assert fw.condition_yaw(400.0, 0.0, 0, False).result == Result.DENIED
    assert fw.condition_yaw(math.nan, 0.0, 0, False).result == Result.DENIED
    assert fw.set_mode(Mode.LOITER).ok
    outcome = fw.condition_yaw(10.0, 0.0, 0, False)
    assert outcome.result == Result.FAILED and "GUIDED or AUTO" in outcome.reason


@pytest.mark.slow
def test_roi_turns_the_nose_to_the_point_and_roi_none_gives_it_back() -> None:
    sim = airborne()
    n0, e0 = here(sim)
    # The DO commands after a NAV command run when it starts (as AP_Mission): the ROI
    # during the leg to item 1, no ROI (the heading faces the waypoint) on the leg to item 3.
    start(sim, [item(0, NAV_WAYPOINT), item(1, NAV_WAYPOINT, n0 + 25.0, e0),
                item(2, DO_SET_ROI_LOCATION, n0, e0 + 30.0),
                item(3, NAV_WAYPOINT, n0 + 25.0, e0 + 30.0), item(4, DO_SET_ROI_NONE)])

    def bearing_to_roi(s: InProcessSim) -> float:
        north, east = s.world.outputs()[0], -s.world.outputs()[1]
        return math.degrees(math.atan2(e0 + 30.0 - east, n0 - north)) % 360.0

    to_roi: list[float] = []
    to_waypoint: list[float] = []

    def sample(s: InProcessSim) -> None:
        index = s.firmware.mission_executor.index
        if index == 1:
            to_roi.append(angle_between_deg(heading_deg(s), bearing_to_roi(s)))
        elif index == 3 and -s.world.outputs()[1] < e0 + 22.0:
            to_waypoint.append(angle_between_deg(heading_deg(s), 90.0))

    fly(sim, 30.0, sample)
    assert len(to_roi) > 40 and max(to_roi[20:]) < 8.0  # faces the ROI while flying north
    assert len(to_waypoint) > 40 and max(to_waypoint[30:]) < 5.0  # faces the waypoint east


@pytest.mark.slow
def test_do_change_speed_in_a_mission_and_as_a_command() -> None:
    sim = airborne()
    n0, e0 = here(sim)
    start(sim, [item(0, NAV_WAYPOINT), item(1, NAV_WAYPOINT, n0 + 100.0, e0),
                item(2, DO_CHANGE_SPEED, p1=1.0, p2=2.0, p3=-1.0)])
    fw = sim.firmware
    sim.run_for(12.0)
    speeds: list[float] = []
    fly(sim, 5.0, lambda s: speeds.append(s.firmware.telemetry().groundspeed))
    assert sum(speeds) / len(speeds) == pytest.approx(2.0, abs=0.25)
    assert fw.change_speed(4.0).ok  # MAV_CMD_DO_CHANGE_SPEED in flight
    sim.run_for(4.0)
    speeds.clear()
    fly(sim, 3.0, lambda s: speeds.append(s.firmware.telemetry().groundspeed))
    assert sum(speeds) / len(speeds) == pytest.approx(4.0, abs=0.4)


def climb_rate(sim: InProcessSim, seconds: float) -> float:
    """The mean climb rate [m/s, truth] over the next ``seconds``."""
    z0 = sim.world.outputs()[2]
    sim.run_for(seconds)
    return (sim.world.outputs()[2] - z0) / seconds


@pytest.mark.slow
def test_do_change_speed_climb_and_descent_speeds_pace_the_altitude() -> None:
    sim = airborne()
    n0, e0 = here(sim)
    # climb 1 m/s (type 2), descend 0.5 m/s (type 3): 5 -> 15 m, then down to 10 m
    start(sim, [item(0, NAV_WAYPOINT), item(1, NAV_WAYPOINT, n0, e0, alt=5.0),
                item(2, DO_CHANGE_SPEED, p1=2.0, p2=1.0, p3=-1.0),
                item(3, DO_CHANGE_SPEED, p1=3.0, p2=0.5, p3=-1.0),
                item(4, NAV_WAYPOINT, n0, e0, alt=15.0),
                item(5, NAV_WAYPOINT, n0, e0, alt=10.0)])
    fw = sim.firmware
    sim.run_for(2.0)
    assert fw.nav.climb_speed == 1.0 and fw.nav.descent_speed == 0.5
    assert climb_rate(sim, 4.0) == pytest.approx(1.0, abs=0.1)  # PILOT_SPEED_UP is 2.5
    assert sim.run_until(lambda s: s.firmware.mission_executor.index == 5, 15.0)
    sim.run_for(2.0)
    assert climb_rate(sim, 4.0) == pytest.approx(-0.5, abs=0.1)
    assert fw.change_speed(2.0, 2).ok and fw.nav.climb_speed == 2.0  # as a command
    assert fw.change_speed(0.8, 3).ok and fw.nav.descent_speed == 0.8
    assert fw.change_speed(1.0, 7).result == Result.DENIED


@pytest.mark.slow
def test_loiter_turns_circles_its_turns_around_the_point() -> None:
    sim = airborne()
    n0, e0 = here(sim)
    centre = (n0 + 12.0, e0)
    start(sim, [item(0, NAV_WAYPOINT), item(1, NAV_LOITER_TURNS, *centre, p1=1.0, p3=6.0),
                item(2, NAV_LOITER_UNLIM, n0, e0)])
    fw = sim.firmware
    assert sim.run_until(lambda s: fw.nav.circling, 20.0)
    t0 = sim.t_us
    radii: list[float] = []

    def sample(s: InProcessSim) -> None:
        if s.firmware.mission_executor.index == 1:
            o = s.world.outputs()
            radii.append(math.hypot(o[0] - centre[0], -o[1] - centre[1]))

    fly(sim, 30.0, sample)
    assert fw.mission_executor.index == 2
    # one turn of 6 m at CIRCLE_RATE 20 deg/s: 18 s
    assert len(radii) * DT == pytest.approx(18.0, abs=1.0)
    assert (sim.t_us - t0) > 18e6
    assert 4.5 < min(radii[20:]) and max(radii[20:]) < 7.5


@pytest.mark.slow
def test_spline_waypoints_are_passed_through_without_stopping() -> None:
    sim = airborne()
    n0, e0 = here(sim)
    points = [(n0 + 20.0, e0), (n0 + 20.0, e0 + 20.0), (n0, e0 + 20.0)]
    start(sim, [item(0, NAV_WAYPOINT)]
          + [item(i + 1, NAV_SPLINE_WAYPOINT, *p) for i, p in enumerate(points)]
          + [item(4, NAV_WAYPOINT, n0, e0)])
    closest = [math.inf] * 3
    corner_speeds: list[float] = []

    def sample(s: InProcessSim) -> None:
        north, east = s.world.outputs()[0], -s.world.outputs()[1]
        for i, (pn, pe) in enumerate(points):
            closest[i] = min(closest[i], math.hypot(north - pn, east - pe))
        if s.firmware.mission_executor.index in (2, 3):  # the legs through the two corners
            corner_speeds.append(s.firmware.telemetry().groundspeed)

    fly(sim, 40.0, sample)
    assert sim.firmware.mission_executor.done
    assert max(closest) < 1.5  # through each point
    assert min(corner_speeds) > 3.0  # round the 90 deg corners at speed, no stop


@pytest.mark.slow
def test_return_to_launch_at_the_end_lands_at_home() -> None:
    sim = airborne()
    n0, e0 = here(sim)
    start(sim, [item(0, NAV_WAYPOINT), item(1, NAV_WAYPOINT, n0 + 10.0, e0 + 5.0),
                item(2, NAV_RETURN_TO_LAUNCH)])
    fw = sim.firmware
    assert sim.run_until(lambda s: not fw.arming.armed, 120.0)
    o = sim.world.outputs()
    assert math.hypot(o[0] - n0, -o[1] - e0) < 1.5 and o[2] < 0.3


@pytest.mark.slow
def test_do_land_start_command_flies_the_landing_sequence() -> None:
    sim = airborne()
    n0, e0 = here(sim)
    assert sim.firmware.set_mission(0, [
        item(0, NAV_WAYPOINT), item(1, NAV_WAYPOINT, n0 + 30.0, e0),
        item(2, DO_LAND_START), item(3, NAV_WAYPOINT, n0, e0 + 6.0),
        item(4, NAV_LAND, n0, e0 + 6.0)]).ok
    fw = sim.firmware
    assert fw.set_mode(Mode.LOITER).ok
    assert fw.start_landing_sequence().ok
    assert fw.modes.mode == Mode.AUTO and fw.mission_executor.index == 3
    assert sim.run_until(lambda s: not fw.arming.armed, 60.0)
    o = sim.world.outputs()
    assert math.hypot(o[0] - n0, -o[1] - (e0 + 6.0)) < 1.5
    fw.set_mission(0, [item(0, NAV_WAYPOINT), item(1, NAV_WAYPOINT, n0, e0)])
    assert fw.start_landing_sequence().result == Result.FAILED


@pytest.mark.slow
def test_reposition_with_the_change_mode_flag_switches_loiter_to_guided() -> None:
    sim = airborne()
    fw = sim.firmware
    assert fw.set_mode(Mode.LOITER).ok
    t = fw.telemetry()
    lat, lon = t.lat_deg + 15.0 / 111_250.0, t.lon_deg
    refused = fw.reposition(lat, lon, 6.0)
    assert refused.result == Result.DENIED and fw.modes.mode == Mode.LOITER
    assert fw.reposition(lat, lon, 6.0, change_mode=True).ok
    assert fw.modes.mode == Mode.GUIDED
    north0 = sim.world.outputs()[0]
    sim.run_for(15.0)
    assert sim.world.outputs()[0] - north0 == pytest.approx(15.0, abs=1.5)
    assert sim.world.outputs()[2] == pytest.approx(6.0, abs=0.5)


@pytest.mark.slow
def test_the_mode_switch_selects_fltmode_after_its_debounce() -> None:
    sim = airborne({"FLTMODE5": int(Mode.ALT_HOLD), "FLTMODE6": int(Mode.LAND)})
    fw = sim.firmware
    assert fw.modes.mode == Mode.GUIDED
    fw.rc_override((0, 0, 0, 0, 1700, 0, 0, 0))  # 1621..1749 us: position 5 (FLTMODE5)
    sim.run_for(0.15)
    assert fw.modes.mode == Mode.GUIDED  # not yet: 200 ms debounce
    sim.run_for(0.3)
    assert fw.modes.mode == Mode.ALT_HOLD and fw.modes.reason == "RC_COMMAND"
    assert fw.set_mode(Mode.GUIDED).ok  # a GCS may change it; the switch has not moved
    sim.run_for(1.0)
    assert fw.modes.mode == Mode.GUIDED
    fw.rc_override((0, 0, 0, 0, 1900, 0, 0, 0))  # position 6
    sim.run_for(0.5)
    assert fw.modes.mode == Mode.LAND


def test_auto_options_bit_0_allows_arming_in_auto() -> None:
    for options, armable in ((0, False), (1, True)):
        sim = vehicle({"AUTO_OPTIONS": options})
        fw = sim.firmware
        sim.run_for(6.0)
        assert fw.set_mission(0, [item(0, NAV_WAYPOINT), item(1, 22, alt=3.0)]).ok
        assert fw.set_mode(Mode.AUTO).ok
        outcome = fw.arm()
        assert outcome.ok == armable, outcome.reason
        if not armable:
            assert outcome.reason == "Arm: Mode not armable"


THROTTLE_DOWN = (1500, 1500, 1000, 1500, 0, 0, 0, 0)  # RC override: sticks centred, throttle low
YAW_RIGHT = (1500, 1500, 1500, 1900, 0, 0, 0, 0)  # throttle mid, yaw stick right
CENTRED = (1500, 1500, 1500, 1500, 0, 0, 0, 0)


def hold_sticks(sim: InProcessSim, channels: tuple[int, ...], seconds: float) -> float:
    """Fly ``seconds`` renewing the RC override ``channels`` every DT; the highest altitude
    reached [m, truth]."""
    highest = [sim.world.outputs()[2]]

    def renew(s: InProcessSim) -> None:
        s.firmware.rc_override(channels)
        highest[0] = max(highest[0], s.world.outputs()[2])

    renew(sim)
    fly(sim, seconds, renew)
    return highest[0]


@pytest.mark.slow
def test_auto_options_bit_1_lets_a_takeoff_start_without_raising_the_throttle() -> None:
    for options, climbs in ((1, False), (3, True)):
        sim = vehicle({"AUTO_OPTIONS": options})
        fw = sim.firmware
        sim.run_for(6.0)
        assert fw.set_mission(0, [item(0, NAV_WAYPOINT), item(1, NAV_TAKEOFF, alt=3.0)]).ok
        assert fw.set_mode(Mode.AUTO).ok
        fw.rc_override(THROTTLE_DOWN)
        assert fw.arm().ok
        highest = hold_sticks(sim, THROTTLE_DOWN, 5.0)
        if climbs:
            assert highest > 2.5
        else:  # idles on the ground until the pilot raises the throttle, as ArduCopter
            assert highest < 0.2 and fw.motors == (fw.spin_arm,) * 4
            assert hold_sticks(sim, CENTRED, 5.0) > 2.5
            assert hold_sticks(sim, THROTTLE_DOWN, 1.0) > 2.5  # raised once is enough


@pytest.mark.slow
def test_the_pilots_yaw_turns_auto_unless_auto_options_bit_2() -> None:
    for options, turns in ((0, True), (4, False)):
        sim = airborne({"AUTO_OPTIONS": options})
        n0, e0 = here(sim)
        start(sim, [item(0, NAV_WAYPOINT), item(1, NAV_LOITER_UNLIM, n0, e0)])
        sim.run_for(1.0)
        h0 = heading_deg(sim)
        hold_sticks(sim, YAW_RIGHT, 1.0)
        hold_sticks(sim, CENTRED, 0.5)
        turned = (heading_deg(sim) - h0) % 360.0
        if turns:  # clockwise at up to ATC_RATE_Y_MAX, then held where the stick left it
            assert 20.0 < turned < 200.0
            hold_sticks(sim, CENTRED, 3.0)
            assert angle_between_deg(heading_deg(sim), h0 + turned) < 5.0
        else:
            assert angle_between_deg(turned, 0.0) < 3.0


def armed_on_the_ground(params: dict[str, float] | None = None) -> InProcessSim:
    """A vehicle armed in GUIDED on the ground, its STATUSTEXTs so far dropped."""
    sim = vehicle(params)
    fw = sim.firmware
    assert sim.run_until(lambda s: fw.set_mode(Mode.GUIDED).ok, 20.0)
    assert sim.run_until(lambda s: fw.arm().ok, 20.0)
    fw.statustexts()
    return sim


def test_auto_from_the_ground_needs_a_takeoff_first() -> None:
    sim = armed_on_the_ground()
    fw = sim.firmware
    assert fw.set_mission(0, [item(0, NAV_WAYPOINT), item(1, NAV_WAYPOINT, 10.0, 0.0)]).ok
    outcome = fw.set_mode(Mode.AUTO)
    assert outcome.result == Result.FAILED
    assert outcome.reason == "Mode change to AUTO failed: init failed"
    assert (2, "Auto: Missing Takeoff Cmd") in fw.statustexts()  # MAV_SEVERITY_CRITICAL
    assert fw.modes.mode == Mode.GUIDED
    # NAV_DELAY before the takeoff is skipped by the check (AP_Mission starts_with_takeoff_cmd)
    assert fw.set_mission(0, [item(0, NAV_WAYPOINT), item(1, NAV_DELAY, p1=1.0),
                              item(2, NAV_TAKEOFF, alt=3.0)]).ok
    assert fw.set_mode(Mode.AUTO).ok


@pytest.mark.slow
def test_a_takeoff_item_behind_a_delay_flies_and_the_air_needs_none() -> None:
    sim = armed_on_the_ground()
    fw = sim.firmware
    assert fw.set_mission(0, [item(0, NAV_WAYPOINT), item(1, NAV_DELAY, p1=2.0),
                              item(2, NAV_TAKEOFF, alt=3.0)]).ok
    assert fw.set_mode(Mode.AUTO).ok
    sim.run_for(1.5)
    assert sim.world.outputs()[2] < 0.1 and fw.motors == (fw.spin_arm,) * 4  # delay: idle
    assert sim.run_until(lambda s: s.world.outputs()[2] > 2.7, 15.0)
    flying = airborne()
    assert flying.firmware.set_mission(0, [item(0, NAV_WAYPOINT), item(1, NAV_WAYPOINT)]).ok
    assert flying.firmware.set_mode(Mode.AUTO).ok


@pytest.mark.slow
def test_armed_in_auto_a_first_waypoint_idles_on_the_ground() -> None:
    sim = vehicle({"AUTO_OPTIONS": 1})
    fw = sim.firmware
    sim.run_for(6.0)
    assert fw.set_mission(0, [item(0, NAV_WAYPOINT), item(1, NAV_WAYPOINT, 10.0, 0.0)]).ok
    assert fw.set_mode(Mode.AUTO).ok
    assert fw.arm().ok  # ArduCopter arms; its AUTO then keeps the motors at idle
    sim.run_for(3.0)
    assert sim.world.outputs()[2] < 0.1 and fw.motors == (fw.spin_arm,) * 4


def test_a_do_jump_to_a_missing_item_is_refused() -> None:
    sim = vehicle()
    outcome = sim.firmware.set_mission(0, [item(0, NAV_WAYPOINT), item(1, DO_JUMP, p1=5, p2=1)])
    assert outcome.result == Result.DENIED and "DO_JUMP at #1" in outcome.reason
    outcome = sim.firmware.set_mission(0, [item(0, NAV_WAYPOINT), item(1, DO_JUMP, p1=0)])
    assert outcome.result == Result.DENIED
