"""The world composer: additions on and off, sensor scheduling, determinism, lockstep."""

from __future__ import annotations

import math

import pytest

from sitl.physics.dynamics import make_model
from sitl.physics.lockstep import Lockstep
from sitl.physics.params import PAPER
from sitl.physics.world import ADDITIONS, World, WorldConfig, parse_additions
from sitl.samples import ActuatorFrame

HOVER_U = PAPER.hover_rotor_speed / 35.0


def test_without_additions_the_world_is_the_printed_model():
    world = World(WorldConfig(dynamics="paper", additions=frozenset(), sensors=False))
    model = make_model("paper")
    s = model.initial_state()
    w = (22.0, 22.5, 22.2, 22.4)
    u = tuple(x / 35.0 for x in w)
    for _ in range(500):
        world.step(u)
        s = model.step(s, tuple(x * 35.0 for x in u), 0.001)
    assert world.outputs() == s


def test_resting_on_the_ground_reads_gravity_and_stays_put():
    world = World(WorldConfig(seed=3))
    frames = []
    for i in range(3000):
        world.step((0.1, 0.1, 0.1, 0.1))
        if i % 2:
            frames.append(world.take_sensor_frame())
    assert world.outputs()[:6] == (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    assert world.on_ground
    accel_z = [s.accel[2] for f in frames[-500:] for s in f.imu]
    mean = sum(accel_z) / len(accel_z)
    assert mean == pytest.approx(-PAPER.g, abs=0.1)  # FRD: support force reads -g on z


def test_takes_off_when_thrust_exceeds_weight_and_climbs():
    world = World(WorldConfig(seed=1))
    for _ in range(2000):
        world.step((0.75, 0.75, 0.75, 0.75))
    z = world.outputs()[2]
    assert not world.on_ground
    assert z > 1.0


def test_sensor_frames_carry_every_imu_sample_and_slow_sensors_at_their_rates():
    world = World(WorldConfig(seed=2))
    counts = {"imu": 0, "baro": 0, "power": 0, "gps": 0, "mag": 0}
    last_t = -1
    for _ in range(1000):  # 2 s of 2 ms exchanges
        world.step((0.0,) * 4)
        world.step((0.0,) * 4)
        frame = world.take_sensor_frame()
        assert len(frame.imu) == 2
        assert frame.imu[0].t_us > last_t
        last_t = frame.imu[-1].t_us
        assert frame.t_us == last_t
        for name in ("baro", "power", "gps", "mag"):
            counts[name] += getattr(frame, name) is not None
        counts["imu"] += len(frame.imu)
    assert counts["imu"] == 2000
    assert counts["baro"] == pytest.approx(2.0 * world.baro.rate_hz, abs=1)
    assert counts["mag"] == pytest.approx(2.0 * world.mag.rate_hz, abs=1)
    assert counts["gps"] == pytest.approx(2.0 * world.gps.rate_hz, abs=1)
    assert counts["power"] == pytest.approx(2.0 * world.power_meter.rate_hz, abs=1)


def run(config, n=1500, u=(0.7, 0.69, 0.7, 0.71)):
    world = World(config)
    frames = []
    for i in range(n):
        world.step(u)
        if i % 2:
            frames.append(world.take_sensor_frame())
    return world.outputs(), frames


def test_same_seed_same_everything_and_other_seed_other_noise():
    a = run(WorldConfig(seed=7, turbulence_w20=5.0))
    b = run(WorldConfig(seed=7, turbulence_w20=5.0))
    c = run(WorldConfig(seed=8, turbulence_w20=5.0))
    assert a == b
    assert a[1] != c[1]


def test_turbulence_does_not_change_the_sensor_noise_stream():
    calm = run(WorldConfig(seed=7), n=20)[1]
    gusty = run(WorldConfig(seed=7, turbulence_w20=10.0), n=20)[1]
    # Before the turbulence has moved the vehicle, the gyro noise is the same draw.
    assert calm[0].imu[0].gyro == gusty[0].imu[0].gyro


def test_wind_pushes_the_vehicle_downwind_through_drag():
    from sitl.physics.wind import steady_wind

    # rigid-body: the printed model's rotor Coriolis force (E3) would turn lateral speed into x.
    config = WorldConfig(dynamics="rigid-body", seed=1, sensors=False,
                         steady_wind_nwu=steady_wind(5.0, 270.0), start_position=(0.0, 0.0, 10.0))
    world = World(config)
    for _ in range(2000):
        world.step((HOVER_U,) * 4)
    x, y = world.outputs()[:2]
    assert y < -0.3  # wind from the west blows towards the east: NWU y negative
    assert abs(x) < 0.1 * abs(y)


def test_disturbance_impulse_rolls_the_vehicle():
    from sitl.physics.disturbances import Impulse

    config = WorldConfig(sensors=False, additions=frozenset({"disturbances"}),
                         impulses=(Impulse(0.1, 0.05, torque_nm=(0.2, 0.0, 0.0)),))
    world = World(config)
    for _ in range(300):
        world.step((HOVER_U,) * 4)
    phi = world.outputs()[6]
    assert phi == pytest.approx(0.5 * 0.2 / PAPER.Ix * 0.05**2 + 0.2 / PAPER.Ix * 0.05 * 0.15,
                                rel=0.05)


def test_atmosphere_scales_thrust_with_density():
    high = WorldConfig(sensors=False, additions=frozenset({"atmosphere"}),
                       start_position=(0.0, 0.0, 0.0),
                       home=WorldConfig().home.__class__(52.4, 16.95, 2000.0, 0.0))
    world = World(high)
    for _ in range(1000):
        world.step((HOVER_U,) * 4)
    assert world.outputs()[2] < -0.5  # thin air: hover speed no longer carries the weight


def test_parse_additions():
    assert parse_additions(["all"]) == frozenset(ADDITIONS)
    assert parse_additions(["ground", "motors"]) == {"ground", "motors"}
    with pytest.raises(ValueError, match="--with 'sails': unknown addition"):
        parse_additions(["sails"])


class HoverController:
    """Answers every frame with the hover command; records what it saw."""

    def __init__(self):
        self.frames = []

    def handle(self, frame):
        self.frames.append(frame)
        return ActuatorFrame(frame.frame, (HOVER_U,) * 4, True)


def test_lockstep_exchanges_at_its_period():
    world = World(WorldConfig(sensors=True, start_position=(0.0, 0.0, 5.0),
                              additions=frozenset({"motors"})))
    ctl = HoverController()
    loop = Lockstep(world, ctl, exchange_period_us=2000)
    loop.run_for(1.0)
    assert loop.t_us == 1_000_000
    assert loop.exchanges == 500
    assert [f.frame for f in ctl.frames] == list(range(1, 501))
    assert all(len(f.imu) == 2 for f in ctl.frames)
    assert math.isfinite(world.outputs()[2])
    with pytest.raises(ValueError, match="not a positive multiple"):
        Lockstep(world, ctl, exchange_period_us=2500)


def test_impulses_and_gusts_added_while_running():
    from sitl.physics.disturbances import Impulse
    from sitl.physics.wind import DiscreteGust

    world = World(WorldConfig(sensors=False, additions=frozenset({"motors"}),
                              start_position=(0.0, 0.0, 10.0)))
    for _ in range(100):
        world.step((HOVER_U,) * 4)
    world.add_impulse(Impulse(0.2, 0.05, torque_nm=(0.2, 0.0, 0.0)))
    world.add_gust(DiscreteGust(0.2, 1.0, (0.0, -8.0, 0.0)))
    for _ in range(400):
        world.step((HOVER_U,) * 4)
    phi, y = world.outputs()[6], world.outputs()[1]
    assert phi > 0.01
    assert y < 0.0


def test_a_gps_outage_reports_no_fix_for_its_window():
    world = World(WorldConfig(seed=1, gps_outages=((0.4, 0.6),)))
    fixes = []
    for _ in range(1500):
        world.step((0.0,) * 4)
        frame = world.take_sensor_frame()
        if frame.gps is not None:
            fixes.append((frame.gps.t_us, frame.gps.fix_type, frame.gps.num_sats))
    assert all(f == 3 for t, f, _ in fixes if t < 400_000 or t >= 1_000_000)
    assert all(f == 0 and n == 0 for t, f, n in fixes if 400_000 <= t < 1_000_000)
    assert any(400_000 <= t < 1_000_000 for t, _, _ in fixes)
    with pytest.raises(ValueError, match="GPS outage"):
        world.add_gps_outage(1.0, 0.0)
