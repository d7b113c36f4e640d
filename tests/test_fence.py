"""Geofence: altitude, circle, polygons and circles of the fence mission, actions, hysteresis."""

from __future__ import annotations

import pytest

from firmware_emul.vehicle.failsafe import FailsafeAction
from firmware_emul.vehicle.fence import (
    FENCE_TYPE_POLYGON,
    NAV_FENCE_CIRCLE_EXCLUSION,
    NAV_FENCE_POLYGON_VERTEX_INCLUSION,
    Fence,
    FenceConfig,
    point_in_polygon,
    zones_from_items,
)
from firmware_emul.vehicle.param_defs import default_store
from firmware_emul.vehicle_api import MissionItem

ON = FenceConfig(enable=1, alt_max=50.0, radius=100.0, margin=2.0)


def test_altitude_and_circle_breach_then_clear_with_margin():
    fence = Fence(ON)
    assert fence.check(0, 0, 49.0, True, False, True) is None
    event = fence.check(0, 0, 50.5, True, False, True)
    assert event.triggered and event.action == FailsafeAction.RTL
    assert event.message == "Fence breached: altitude; RTL"
    assert fence.check(0, 0, 49.0, True, False, True) is None  # inside the margin: still on
    cleared = fence.check(0, 0, 47.0, True, False, True)
    assert cleared is not None and not cleared.triggered
    event = fence.check(80.0, 70.0, 10.0, True, False, True)  # 106 m from home
    assert "circle" in event.message


def test_actions_and_when_nothing_happens():
    land = Fence(FenceConfig(enable=1, action=2, alt_max=50.0))
    assert land.check(0, 0, 60.0, True, False, True).action == FailsafeAction.LAND
    no_position = Fence(ON)
    assert no_position.check(0, 0, 60.0, True, False, False).action == FailsafeAction.LAND
    report = Fence(FenceConfig(enable=1, action=0, alt_max=50.0))
    assert report.check(0, 0, 60.0, True, False, True).action == FailsafeAction.NONE
    assert Fence(FenceConfig(enable=0)).check(0, 0, 999.0, True, False, True) is None
    assert Fence(ON).check(0, 0, 999.0, False, True, True) is None  # disarmed
    assert Fence(ON).check(0, 0, 999.0, True, True, True) is None  # landed


def test_point_in_polygon():
    square = ((0.0, 0.0), (10.0, 0.0), (10.0, 10.0), (0.0, 10.0))
    assert point_in_polygon((5.0, 5.0), square)
    assert not point_in_polygon((15.0, 5.0), square)
    assert not point_in_polygon((-0.1, 5.0), square)


def item(seq, command, p1, north, east):
    # 1e7 "degrees" that the test's to_ne maps straight to metres
    return MissionItem(seq, 0, command, 0, 1, p1, 0.0, 0.0, 0.0, round(north * 1e7),
                       round(east * 1e7), 0.0, 1)


def to_ne(lat, lon):
    return (lat, lon)


def test_fence_mission_zones():
    items = [item(i, NAV_FENCE_POLYGON_VERTEX_INCLUSION, 4, n, e)
             for i, (n, e) in enumerate(((-50, -50), (50, -50), (50, 50), (-50, 50)))]
    items.append(item(4, NAV_FENCE_CIRCLE_EXCLUSION, 5.0, 20.0, 20.0))
    fence = Fence(FenceConfig(enable=1, types=FENCE_TYPE_POLYGON))
    fence.zones = zones_from_items(items, to_ne)
    assert len(fence.zones) == 2
    assert fence.breached(0, 0, 10) == ()
    assert fence.breached(60, 0, 10) == ("polygon",)
    assert fence.breached(21, 21, 10) == ("exclusion zone",)
    with pytest.raises(ValueError, match="fence item 0: a polygon needs 3 vertices"):
        zones_from_items([item(0, NAV_FENCE_POLYGON_VERTEX_INCLUSION, 2, 0, 0),
                          item(1, NAV_FENCE_POLYGON_VERTEX_INCLUSION, 2, 1, 1)],
                         to_ne)


def test_config_from_the_parameter_store():
    store = default_store()
    store.set("FENCE_ENABLE", 1)
    store.set("FENCE_ALT_MAX", 40)
    config = FenceConfig.from_params(store)
    assert config.enable == 1 and config.alt_max == 40.0 and config.types == 3


@pytest.mark.slow
def test_a_breach_in_flight_switches_to_rtl_and_reports_it():
    from firmware_emul.vehicle.modes import Mode
    from sitl.simulation import InProcessSim

    store = default_store()
    store.set("FENCE_ENABLE", 1)
    store.set("FENCE_ALT_MAX", 12)
    store.set("RTL_ALT", 500)
    sim = InProcessSim(params=store)
    fw = sim.firmware
    sim.run_until(lambda s: fw.set_mode(Mode.GUIDED).ok, 20.0)
    sim.run_until(lambda s: fw.arm().ok, 20.0)
    assert fw.takeoff(20.0).ok
    assert sim.run_until(lambda s: fw.modes.mode == Mode.RTL, 30.0)
    texts = [t for _, t in fw.statustexts()]
    assert "Fence breached: altitude; RTL" in texts
    telemetry = fw.telemetry()
    assert telemetry.fence_enabled and telemetry.fence_breached
    assert telemetry.system_status == 5  # CRITICAL while breached
    assert 11.0 < telemetry.relative_alt_m < 14.0
