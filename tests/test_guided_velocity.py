"""GUIDED velocity targets (SET_POSITION_TARGET_* with only velocities), as ArduCopter flies
them: the vehicle holds the commanded velocity while the commands keep coming, stops and
holds position 3 s after the last one, and refuses them outside GUIDED or on the ground."""

from __future__ import annotations

import math

import pytest

from firmware_emul.vehicle.modes import Mode
from firmware_emul.vehicle_api import Result
from sitl.simulation import InProcessSim
from tests.rigs import airborne


def north_east_up(sim: InProcessSim) -> tuple[float, float, float]:
    """True position [m]: north, east, up (the world's frame is north-west-up)."""
    x, y, z = sim.world.outputs()[:3]
    return x, -y, z


def fly_velocity(sim: InProcessSim, velocity: tuple[float, float, float], seconds: float,
                 body: bool = False) -> None:
    """Send the velocity target at 10 Hz for ``seconds``, as a GCS script does."""
    for _ in range(round(seconds * 10)):
        assert sim.firmware.set_velocity_target_ned(*velocity, body=body).ok
        sim.run_for(0.1)


def mean_velocity(sim: InProcessSim, velocity, seconds: float, body: bool = False):
    """Fly the velocity target for ``seconds`` and return the true mean velocity [m/s,
    north, east, up] over that time."""
    n0, e0, u0 = north_east_up(sim)
    fly_velocity(sim, velocity, seconds, body)
    n1, e1, u1 = north_east_up(sim)
    return (n1 - n0) / seconds, (e1 - e0) / seconds, (u1 - u0) / seconds


@pytest.mark.slow
def test_a_velocity_target_is_flown_then_the_vehicle_stops_and_holds() -> None:
    sim = airborne(altitude=5.0)
    fly_velocity(sim, (1.5, 0.0, 0.0), 5.0)  # accelerate
    vn, ve, vu = mean_velocity(sim, (1.5, 0.0, 0.0), 3.0)
    # the paper model's rotor Coriolis force (eq 44) pushes sideways at speed; the velocity
    # loop's integrator takes it out over a few seconds (docs/mavlink.md)
    assert vn == pytest.approx(1.5, abs=0.2)
    assert abs(ve) < 0.3 and abs(vu) < 0.1
    assert north_east_up(sim)[2] == pytest.approx(5.0, abs=0.3)  # altitude held
    # No more commands: 3 s later the vehicle stops and holds where it is then.
    sim.run_for(2.8)  # 2.9 s since the last command (sent 0.1 s before fly_velocity returned)
    assert sim.firmware.nav.velocity_target is not None  # still in force
    sim.run_for(0.2)
    assert sim.firmware.nav.velocity_target is None
    n0, e0, _ = north_east_up(sim)
    track = []
    for _ in range(40):  # 8 s after the stop
        sim.run_for(0.2)
        track.append(north_east_up(sim))
    # it brakes from 1.5 m/s, overshoots, and settles around the point where the target ended
    assert max(math.hypot(n - n0, e - e0) for n, e, _ in track) < 1.5
    (n1, e1, _), (n2, e2, u2) = track[-11], track[-1]
    assert math.hypot(n2 - n1, e2 - e1) / 2.0 < 0.3  # nearly still over the last 2 s
    assert u2 == pytest.approx(5.0, abs=0.3)


@pytest.mark.slow
def test_a_heading_frame_velocity_goes_along_the_heading_and_a_down_velocity_climbs() -> None:
    sim = airborne(altitude=5.0)
    fw = sim.firmware
    assert fw.set_velocity_target_ned(0.0, 0.0, 0.0, yaw_rad=math.pi / 2).ok  # face east
    sim.run_for(3.0)
    fly_velocity(sim, (1.0, 0.0, -0.5), 5.0, body=True)  # forward, climbing
    vn, ve, vu = mean_velocity(sim, (1.0, 0.0, -0.5), 3.0, body=True)
    assert ve == pytest.approx(1.0, abs=0.2)
    assert abs(vn) < 0.3
    assert vu == pytest.approx(0.5, abs=0.1)


@pytest.mark.slow
def test_the_horizontal_speed_is_limited_to_wpnav_speed() -> None:
    sim = airborne(altitude=5.0)
    fw = sim.firmware
    limit = fw.nav.speed  # WPNAV_SPEED [m/s]
    fly_velocity(sim, (30.0, 0.0, 0.0), 6.0)
    vn, _, _ = mean_velocity(sim, (30.0, 0.0, 0.0), 3.0)
    assert vn == pytest.approx(limit, rel=0.1)  # not the 30 m/s asked for


@pytest.mark.slow
def test_velocity_targets_are_refused_outside_guided_on_the_ground_and_when_not_finite():
    sim = InProcessSim()
    fw = sim.firmware
    assert sim.run_until(lambda s: fw.set_mode(Mode.GUIDED).ok, 20.0)
    landed = fw.set_velocity_target_ned(1.0, 0.0, 0.0)
    assert landed.result == Result.TEMPORARILY_REJECTED and "take off" in landed.reason
    sim = airborne(altitude=3.0)
    fw = sim.firmware
    nan = fw.set_velocity_target_ned(math.nan, 0.0, 0.0)
    assert nan.result == Result.DENIED and "non-finite" in nan.reason
    assert fw.set_mode(Mode.LOITER).ok
    loiter = fw.set_velocity_target_ned(1.0, 0.0, 0.0)
    assert loiter.result == Result.FAILED and "GUIDED" in loiter.reason
