"""RTL as ArduCopter: climb to RTL_ALT, return at RTL_SPEED, loiter RTL_LOIT_TIME above home,
then land, or hold at RTL_ALT_FINAL."""

from __future__ import annotations

import pytest

from firmware_emul.vehicle.modes import Mode
from firmware_emul.vehicle.param_defs import default_store
from tests.rigs import airborne


def fly_away_and_rtl(**params: float):
    store = default_store()
    for name, value in params.items():
        store.set(name, value)
    sim = airborne(store, altitude=4.0)
    fw = sim.firmware
    north, east = fw.nav_state().north, fw.nav_state().east
    assert fw.set_position_target_ned(north + 8.0, east, -4.0).ok
    sim.run_for(8.0)
    assert fw.return_to_launch().ok
    return sim, fw


@pytest.mark.slow
def test_rtl_climbs_returns_loiters_then_lands():
    sim, fw = fly_away_and_rtl(RTL_ALT=600, RTL_LOIT_TIME=3000, LAND_SPEED=100)
    assert sim.run_until(lambda s: fw.nav.rtl_stage == "loiter", 30.0)
    t_loiter = sim.t_us
    assert sim.world.outputs()[2] == pytest.approx(6.0, abs=0.6)  # RTL_ALT
    assert abs(sim.world.outputs()[0]) < 2.5  # above home
    assert sim.run_until(lambda s: fw.nav.rtl_stage == "land", 10.0)
    assert (sim.t_us - t_loiter) / 1e6 == pytest.approx(3.0, abs=0.1)  # RTL_LOIT_TIME
    assert sim.run_until(lambda s: not fw.arming.armed, 30.0)
    assert fw.modes.mode == Mode.RTL


@pytest.mark.slow
def test_rtl_alt_final_holds_instead_of_landing():
    sim, fw = fly_away_and_rtl(RTL_ALT=500, RTL_LOIT_TIME=0, RTL_ALT_FINAL=200)
    assert sim.run_until(lambda s: fw.nav.rtl_stage == "final", 30.0)
    sim.run_for(8.0)
    assert sim.world.outputs()[2] == pytest.approx(2.0, abs=0.3)
    assert fw.arming.armed and not fw.landed
