"""What a ground station can send the firmware, hostile or just unusual, and what must then
happen (regressions of a review: each case once crashed, tumbled or misflew the vehicle)."""

from __future__ import annotations

import math

import pytest

from firmware_emul.firmware import Firmware
from firmware_emul.vehicle.modes import Mode
from firmware_emul.vehicle.param_defs import default_store
from firmware_emul.vehicle_api import MissionItem, Result
from sitl.frames import euler_paper_to_ned
from sitl.simulation import InProcessSim
from tests.rigs import airborne


def lean_deg(sim: InProcessSim) -> float:
    o = sim.world.outputs()
    roll, pitch, _ = euler_paper_to_ned(o[6], o[7], o[8])
    return math.degrees(max(abs(roll), abs(pitch)))


def item(seq, command, frame, x=0, y=0, z=0.0, p1=0.0, p2=0.0):
    return MissionItem(seq, frame, command, 0, 1, p1, p2, 0.0, 0.0, x, y, z)


@pytest.mark.slow
def test_a_local_frame_waypoint_is_flown_in_metres():
    sim = airborne()
    fw = sim.firmware
    x0 = sim.world.outputs()[0]
    home = item(0, 16, 0)
    north_10m = item(1, 16, 1, x=10 * 10_000, y=0, z=-5.0)  # MAV_FRAME_LOCAL_NED, x in m*1e4
    assert fw.set_mission(0, [home, north_10m]).ok
    assert fw.mission_start(0).ok
    sim.run_for(12.0)
    x, y, z = sim.world.outputs()[:3]
    assert x - x0 == pytest.approx(10.0, abs=1.5)  # NWU x is north
    assert z == pytest.approx(5.0, abs=0.5)


@pytest.mark.slow
def test_an_item_that_cannot_be_placed_is_skipped_with_a_warning():
    sim = airborne()
    fw = sim.firmware
    items = [item(0, 16, 0), item(1, 16, 5, x=524030000, y=169510000, z=60.0)]  # MSL frame
    fw.frame.home = None  # an altitude above the sea cannot be placed without a home
    assert fw.set_mission(0, items).ok
    assert fw.mission_start(0).ok
    sim.run_for(0.5)
    assert any("item #1 skipped" in t for _, t in fw.statustexts())


def test_a_mission_in_an_unsupported_frame_is_refused():
    fw = Firmware()
    outcome = fw.set_mission(0, [item(0, 16, 0), item(1, 16, 8, x=1, y=1, z=1.0)])
    assert outcome.result == Result.DENIED and "frame 8" in outcome.reason


@pytest.mark.slow
def test_a_huge_yaw_rate_is_limited_and_does_not_tumble_the_vehicle():
    sim = airborne(altitude=8.0)
    fw = sim.firmware
    worst = 0.0
    for _ in range(20):
        assert fw.set_attitude_target(None, (0.0, 0.0, 3.4e38), 0.5).ok
        sim.run_for(0.1)
        worst = max(worst, lean_deg(sim))
    assert worst < 10.0
    assert sim.world.outputs()[2] == pytest.approx(8.0, abs=1.0)


def test_arming_before_the_first_barometer_sample_is_refused_even_forced():
    fw = Firmware()
    outcome = fw.arm(force=True)
    assert outcome.result == Result.TEMPORARILY_REJECTED
    assert outcome.reason == "Arm: waiting for the barometer"
    assert not fw.arming.armed


@pytest.mark.slow
def test_pilot_input_lost_in_stabilize_lands_instead_of_falling():
    sim = airborne(altitude=8.0)
    fw = sim.firmware
    assert fw.set_mode(Mode.STABILIZE).ok
    for _ in range(20):
        fw.manual_control(0.0, 0.0, 0.5, 0.0)
        sim.run_for(0.1)
    sim.run_for(2.0)  # the pilot is gone
    assert fw.modes.mode == Mode.LAND
    assert "Failsafe: pilot input lost; LAND" in [t for _, t in fw.statustexts()]
    assert sim.world.outputs()[2] > 3.0  # descending, not falling


@pytest.mark.slow
def test_an_rc_override_without_throttle_holds_the_altitude():
    sim = airborne(altitude=8.0)
    fw = sim.firmware
    assert fw.set_mode(Mode.ALT_HOLD).ok
    for _ in range(30):
        fw.rc_override((0, 0, 0, 1600, 0, 0, 0, 0))
        sim.run_for(0.1)
    assert sim.world.outputs()[2] == pytest.approx(8.0, abs=0.5)
    fw.rc_override((65535, 65535, 1700, 65535, 0, 0, 0, 0))
    assert fw.rc_channels[2] == 1700 and fw.rc_channels[3] == 1600  # 65535 keeps
    fw.rc_override((0, 0, 0, 0, 0, 0, 0, 0))
    assert fw.rc_channels == (0,) * 8  # 0 releases


def fence_circle(lat: float, lon: float, radius: float) -> list[MissionItem]:
    return [MissionItem(0, 5, 5004, 0, 1, radius, 0.0, 0.0, 0.0, round(lat * 1e7),
                        round(lon * 1e7), 0.0, 1)]  # NAV_FENCE_CIRCLE_EXCLUSION


@pytest.mark.slow
def test_the_fence_mission_survives_a_reboot_and_does_not_move_with_home():
    store = default_store()
    store.set("FENCE_ENABLE", 1)
    store.set("FENCE_TYPE", 4)
    sim = airborne(store)
    fw = sim.firmware
    lat, lon = fw.telemetry().lat_deg, fw.telemetry().lon_deg
    assert fw.set_mission(1, fence_circle(lat, lon, 30.0)).ok
    sim.run_for(0.3)
    assert fw.fence.active  # inside an exclusion zone
    fw.set_home(lat + 0.001, lon, fw.frame.home[2])  # home 110 m north: the zone stays put
    fw.fence.breaches = ()
    sim.run_for(0.3)
    assert fw.fence.active


def test_reboot_keeps_the_fence_zones():
    store = default_store()
    sim = InProcessSim(params=store)
    fw = sim.firmware
    sim.run_for(3.0)
    lat, lon = fw.telemetry().lat_deg, fw.telemetry().lon_deg
    assert fw.set_mission(1, fence_circle(lat, lon, 30.0)).ok
    assert fw.fence.zones
    assert fw.reboot().ok
    assert fw.mission(1)
    sim.run_for(3.0)
    assert fw.fence.zones  # placed again once the new origin exists


@pytest.mark.slow
def test_moving_home_changes_the_relative_altitude_not_the_altitude_above_the_sea():
    sim = airborne(altitude=6.0)
    fw = sim.firmware
    before = fw.telemetry()
    assert fw.set_home(before.lat_deg, before.lon_deg, fw.frame.home[2] + 50.0).ok
    after = fw.telemetry()
    assert after.alt_msl_m == pytest.approx(before.alt_msl_m, abs=0.2)
    assert after.relative_alt_m == pytest.approx(before.relative_alt_m - 50.0, abs=0.2)


@pytest.mark.slow
def test_a_parameter_write_keeps_the_commanded_speed():
    sim = airborne()
    fw = sim.firmware
    assert fw.change_speed(2.0).ok
    fw.params.set("FENCE_ENABLE", 1)
    fw.params.set("PSC_POSXY_P", 1.1)  # a controller parameter: rebuilt, speed kept
    assert fw.nav.speed == 2.0 and fw.nav.pos_ctl.gains.wpnav_speed == 2.0


@pytest.mark.slow
def test_when_attitude_targets_stop_the_vehicle_holds_level_where_it_is():
    sim = airborne(altitude=8.0)
    fw = sim.firmware
    q = (math.cos(math.radians(-5)), 0.0, math.sin(math.radians(-5)), 0.0)  # 10 deg nose down
    for _ in range(30):
        assert fw.set_attitude_target(q, None, 0.5).ok
        sim.run_for(0.1)
    x_stop = sim.world.outputs()[0]
    assert fw.nav.lean == (0.0, 0.0)  # the position loop rests under attitude targets
    sim.run_for(8.0)  # the targets time out after 3 s: brake, then hold where it is
    assert lean_deg(sim) < 3.0
    assert sim.world.outputs()[0] > x_stop  # braked ahead, no flight back to the old place


@pytest.mark.slow
def test_auto_starts_a_finished_mission_again():
    sim = airborne()
    fw = sim.firmware
    lat, lon = fw.telemetry().lat_deg, fw.telemetry().lon_deg
    mission = [item(0, 16, 0), item(1, 16, 6, round(lat * 1e7), round(lon * 1e7), 5.0)]
    assert fw.set_mission(0, mission).ok
    assert fw.mission_start(0).ok
    assert sim.run_until(lambda s: fw.mission_executor.done, 20.0)
    assert fw.set_mode(Mode.LOITER).ok
    assert fw.set_mode(Mode.AUTO).ok
    assert not fw.mission_executor.done and fw.mission_executor.index == 1


def test_a_position_target_on_the_ground_waits_for_a_takeoff():
    sim = InProcessSim()
    fw = sim.firmware
    assert sim.run_until(lambda s: fw.set_mode(Mode.GUIDED).ok, 20.0)
    assert sim.run_until(lambda s: fw.arm().ok, 20.0)
    outcome = fw.set_position_target_ned(0.0, 0.0, -10.0)
    assert outcome.result == Result.TEMPORARILY_REJECTED and "take off first" in outcome.reason
    sim.run_for(2.0)
    assert sim.world.outputs()[2] < 0.05  # still on the ground


@pytest.mark.slow
def test_a_gps_outage_in_guided_lands_and_reports_it():
    sim = airborne(altitude=6.0)
    fw = sim.firmware
    sim.world.add_gps_outage(sim.t_us * 1e-6 + 0.5, 60.0)
    assert sim.run_until(lambda s: fw.modes.mode == Mode.LAND, 5.0)
    texts = [t for _, t in fw.statustexts()]
    assert "EKF failsafe: position lost; LAND" in texts
    assert fw.telemetry().system_status == 5  # CRITICAL
    assert sim.run_until(lambda s: not fw.arming.armed, 40.0)  # landed level, disarmed
    assert lean_deg(sim) < 1.0


@pytest.mark.parametrize("call", ["set_position_target_ned", "set_velocity_target_ned"])
@pytest.mark.parametrize(("value", "reason"), [(1.7e308, "value beyond 1e+06"),
                                             (-2e6, "value beyond 1e+06"),
                                             (math.nan, "non-finite value")])
def test_a_target_beyond_any_place_is_refused_before_it_reaches_the_controllers(call, value,
                                                                               reason):
    """The fuzz test's 1.79e308 m overflowed the position controller: the VehicleApi refuses
    what the MAVLink layer already drops (magnitudes over 1e6), whatever the mode."""
    outcome = getattr(Firmware(), call)(value, 0.0, -5.0)
    assert outcome.result == Result.DENIED and outcome.reason.endswith(reason)
