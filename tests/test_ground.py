"""Tests of sitl.physics.ground: resting, lift-off, sliding, bouncing, levelling, yaw friction.

The "dynamics" here is a point mass (semi-implicit Euler) with thrust along the body z axis,
enough to exercise the constraint the way the world composer uses it: a free step, then
``resolve``.
"""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sitl.physics.ground import Contact, GroundContact, GroundParams
from sitl.physics.params import PAPER

M = PAPER.m
G = PAPER.g
DT = 0.001
WEIGHT = M * G


def free_step(c: Contact, thrust_n: float, dt: float = DT,
              horizontal_force_n: tuple[float, float] = (0.0, 0.0),
              yaw_accel: float = 0.0) -> tuple:
    """One point-mass step: thrust along body z (level-attitude approximation plus tilt)."""
    phi, theta, psi = c.euler
    # Body z axis in NWU for the 3-2-1 angles (third column of R_S^B).
    zx = math.cos(phi) * math.sin(theta) * math.cos(psi) + math.sin(phi) * math.sin(psi)
    zy = math.cos(phi) * math.sin(theta) * math.sin(psi) - math.sin(phi) * math.cos(psi)
    zz = math.cos(phi) * math.cos(theta)
    ax = thrust_n * zx / M + horizontal_force_n[0] / M
    ay = thrust_n * zy / M + horizontal_force_n[1] / M
    az = thrust_n * zz / M - G
    v = (c.v_ef[0] + ax * dt, c.v_ef[1] + ay * dt, c.v_ef[2] + az * dt)
    p = (c.p_ef[0] + v[0] * dt, c.p_ef[1] + v[1] * dt, c.p_ef[2] + v[2] * dt)
    wx, wy, wz = c.omega_b
    euler = (phi + wx * dt, theta + wy * dt, psi + wz * dt)
    return p, v, euler, (wx, wy, wz + yaw_accel * dt)


def run(ground: GroundContact, c: Contact, thrust_n: float, steps: int, **kw) -> list[Contact]:
    out = []
    for _ in range(steps):
        p, v, e, w = free_step(c, thrust_n, **kw)
        c = ground.resolve(p, v, e, w, thrust_n, M, G, DT)
        out.append(c)
    return out


def at(z: float = 0.0, v: tuple = (0.0, 0.0, 0.0), euler: tuple = (0.0, 0.0, 0.0),
       omega: tuple = (0.0, 0.0, 0.0)) -> Contact:
    return Contact((0.0, 0.0, z), v, euler, omega, z == 0.0, 0.0)


def test_airborne_passes_through_unchanged() -> None:
    ground = GroundContact(GroundParams(), PAPER)
    p, v, e, w = (1.0, 2.0, 0.5), (0.3, -0.2, -1.0), (0.1, -0.2, 0.3), (0.4, 0.5, 0.6)
    c = ground.resolve(p, v, e, w, 10.0, M, G, DT)
    assert (c.p_ef, c.v_ef, c.euler, c.omega_b) == (p, v, e, w)
    assert not c.on_ground and c.normal_force_n == 0.0
    rising = ground.resolve((0.0, 0.0, 0.0), (0.0, 0.0, 0.5), e, w, 0.0, M, G, DT)
    assert rising.v_ef == (0.0, 0.0, 0.5) and not rising.on_ground


def test_resting_100_s_is_exactly_still() -> None:
    ground = GroundContact(GroundParams(), PAPER)
    c = at()
    thrust = 0.3 * WEIGHT  # idling rotors
    for _ in range(100_000):
        p, v, e, w = free_step(c, thrust)
        c = ground.resolve(p, v, e, w, thrust, M, G, DT)
        assert c.p_ef[2] == 0.0
    assert c.p_ef == (0.0, 0.0, 0.0)
    assert c.v_ef == (0.0, 0.0, 0.0)
    assert c.on_ground
    assert c.normal_force_n == pytest.approx(0.7 * WEIGHT, rel=1e-12)


def test_lift_off_when_thrust_exceeds_weight() -> None:
    ground = GroundContact(GroundParams(), PAPER)
    c = at()
    history = []
    for k in range(2000):
        thrust = 1.3 * WEIGHT * k / 1000.0  # ramp through the weight at k = 769
        p, v, e, w = free_step(c, thrust)
        c = ground.resolve(p, v, e, w, thrust, M, G, DT)
        history.append((thrust, c))
    for thrust, c in history:
        if thrust < WEIGHT:
            assert c.on_ground and c.p_ef[2] == 0.0 and c.v_ef[2] == 0.0
            assert c.normal_force_n == pytest.approx(WEIGHT - thrust, abs=1e-9)
    first_off = next(k for k, (_, c) in enumerate(history) if not c.on_ground)
    assert history[first_off][0] > WEIGHT
    assert history[first_off - 1][0] <= WEIGHT + 1.3 * WEIGHT / 1000.0
    assert all(not c.on_ground and c.p_ef[2] > 0.0 for _, c in history[first_off:])
    assert history[-1][1].p_ef[2] > 0.1


@pytest.mark.parametrize("mu", [0.3, 0.6])
def test_sliding_stops_at_coulomb_distance(mu: float) -> None:
    ground = GroundContact(GroundParams(friction_coefficient=mu), PAPER)
    c = at(v=(2.0 * math.cos(0.5), 2.0 * math.sin(0.5), 0.0))
    speeds = []
    for _ in range(2000):
        p, v, e, w = free_step(c, 0.0)
        c = ground.resolve(p, v, e, w, 0.0, M, G, DT)
        speeds.append(math.hypot(c.v_ef[0], c.v_ef[1]))
    expected = 2.0**2 / (2.0 * mu * G)  # 0.340 m at mu = 0.6
    distance = math.hypot(c.p_ef[0], c.p_ef[1])
    assert distance == pytest.approx(expected, rel=0.01)
    assert c.v_ef == (0.0, 0.0, 0.0)
    assert speeds == sorted(speeds, reverse=True)  # never speeds up or reverses
    stop_step = speeds.index(0.0) + 1
    assert stop_step * DT == pytest.approx(2.0 / (mu * G), abs=2 * DT)
    # direction kept while sliding
    assert math.atan2(c.p_ef[1], c.p_ef[0]) == pytest.approx(0.5, abs=1e-12)


def test_static_friction_holds_against_small_horizontal_force() -> None:
    ground = GroundContact(GroundParams(), PAPER)
    push = 0.5 * 0.6 * WEIGHT  # half of what friction can hold
    out = run(ground, at(), 0.0, 3000, horizontal_force_n=(push, 0.0))
    # The first resolve has no held position yet: one step of creep, a dt^2 = 2.9 um.
    assert out[0].p_ef[0] == pytest.approx(push / M * DT * DT)
    assert all(c.p_ef == out[0].p_ef and c.v_ef == (0.0, 0.0, 0.0) for c in out)
    # Moving the vehicle by hand is not undone by the hold.
    moved = ground.resolve((5.0, 0.0, -1e-5), (0.0, 0.0, -0.01), (0.0, 0.0, 0.0),
                           (0.0, 0.0, 0.0), 0.0, M, G, DT)
    assert moved.p_ef == (5.0, 0.0, 0.0)
    strong = run(ground, at(), 0.0, 1000, horizontal_force_n=(2.0 * 0.6 * WEIGHT, 0.0))
    # net force mu m g after friction: a = mu g
    assert strong[-1].v_ef[0] == pytest.approx(0.6 * G * 1.0, rel=0.01)


def test_drop_from_1m_stops_bouncing_and_never_goes_below_ground() -> None:
    ground = GroundContact(GroundParams(), PAPER)
    c = at(z=1.0)
    zs = []
    bounces = 0
    for _ in range(3000):
        p, v, e, w = free_step(c, 0.0)
        vz_in = v[2]
        c = ground.resolve(p, v, e, w, 0.0, M, G, DT)
        zs.append(c.p_ef[2])
        if vz_in < 0.0 and c.v_ef[2] > 0.0:
            bounces += 1
    assert min(zs) >= 0.0
    assert bounces == 2  # 4.43 m/s -> 0.89 m/s -> 0.18 m/s (< 0.3: stops)
    assert c.on_ground and c.p_ef[2] == 0.0 and c.v_ef == (0.0, 0.0, 0.0)
    settled = next(k for k in range(len(zs)) if all(z == 0.0 for z in zs[k:]))
    assert settled * DT < 1.0  # 0.45 s fall + 0.18 s + 0.04 s of bounces


def test_bounce_reflects_with_restitution() -> None:
    ground = GroundContact(GroundParams(restitution=0.5), PAPER)
    c = ground.resolve((0.0, 0.0, -0.002), (1.0, 0.0, -2.0), (0.0, 0.0, 0.0),
                       (0.0, 0.0, 0.0), 0.0, M, G, DT)
    assert c.p_ef[2] == 0.0
    assert c.v_ef[2] == pytest.approx(1.0)
    assert not c.on_ground and c.normal_force_n == 0.0
    # the impact impulse (3 m/s) brings friction of mu * 3 = 1.8 m/s: horizontal 1 m/s stops
    assert c.v_ef[0] == 0.0


def test_tilted_landing_is_levelled_and_roll_pitch_rates_zeroed() -> None:
    ground = GroundContact(GroundParams(), PAPER)
    c = ground.resolve((0.0, 0.0, -1e-4), (0.0, 0.0, -0.1), (0.2, -0.1, 1.0),
                       (0.5, -0.4, 0.0), 0.5 * WEIGHT, M, G, DT)
    assert c.on_ground
    assert c.euler == (0.0, 0.0, 1.0)
    assert c.omega_b[:2] == (0.0, 0.0)
    expected_n = WEIGHT - 0.5 * WEIGHT * math.cos(0.2) * math.cos(-0.1)
    assert c.normal_force_n == pytest.approx(expected_n)


def test_no_levelling_when_thrust_carries_the_weight() -> None:
    ground = GroundContact(GroundParams(), PAPER)
    c = ground.resolve((0.0, 0.0, -1e-4), (0.0, 0.0, -0.1), (0.2, -0.1, 1.0),
                       (0.5, -0.4, 0.0), 2.0 * WEIGHT, M, G, DT)
    assert c.euler == (0.2, -0.1, 1.0) and c.omega_b == (0.5, -0.4, 0.0)
    assert c.normal_force_n == 0.0 and c.p_ef[2] == 0.0 and c.v_ef[2] == 0.0


def test_yaw_rate_damped_to_exactly_zero() -> None:
    params = GroundParams()
    ground = GroundContact(params, PAPER)
    out = run(ground, at(omega=(0.0, 0.0, 2.0)), 0.0, 500)
    yaw_decel = 0.6 * WEIGHT * params.yaw_friction_radius_m / PAPER.Iz  # 42.7 rad/s^2
    stop = next(k for k, c in enumerate(out) if c.omega_b[2] == 0.0) + 1
    assert stop * DT == pytest.approx(2.0 / yaw_decel, abs=2 * DT)
    assert all(c.omega_b[2] == 0.0 for c in out[stop:])
    # a yaw torque below the friction limit does not turn a resting vehicle
    held = run(ground, at(), 0.0, 500, yaw_accel=0.5 * yaw_decel)
    assert all(c.omega_b[2] == 0.0 and c.euler[2] == held[0].euler[2] for c in held)
    assert abs(held[0].euler[2]) <= 0.5 * yaw_decel * DT * DT  # one step of creep at most


@settings(max_examples=200, deadline=None)
@given(
    z=st.floats(min_value=-0.05, max_value=0.05),
    v=st.tuples(st.floats(-5, 5), st.floats(-5, 5), st.floats(-5, 5)),
    euler=st.tuples(st.floats(-1, 1), st.floats(-1, 1), st.floats(-3, 3)),
    omega=st.tuples(st.floats(-5, 5), st.floats(-5, 5), st.floats(-5, 5)),
    thrust=st.floats(0.0, 60.0),
)
def test_invariants(z: float, v: tuple, euler: tuple, omega: tuple, thrust: float) -> None:
    ground = GroundContact(GroundParams(), PAPER)
    c = ground.resolve((0.0, 0.0, z), v, euler, omega, thrust, M, G, DT)
    assert c.p_ef[2] >= 0.0
    assert c.normal_force_n >= 0.0
    # friction never speeds up or reverses horizontal motion or yaw
    assert math.hypot(*c.v_ef[:2]) <= math.hypot(*v[:2]) + 1e-12
    assert c.v_ef[0] * v[0] >= 0.0 and c.v_ef[1] * v[1] >= 0.0
    assert c.omega_b[2] * omega[2] >= 0.0 and abs(c.omega_b[2]) <= abs(omega[2])
    if z <= 0.0:
        assert c.v_ef[2] >= 0.0  # never moves into the ground
    if c.on_ground:
        assert c.p_ef[2] == 0.0 and c.v_ef[2] == 0.0


@pytest.mark.parametrize(
    ("args", "word"),
    [
        (((0.0, 0.0, math.nan), (0.0, 0.0, 0.0)), "p_ef"),
        (((math.inf, 0.0, -1.0), (0.0, 0.0, 0.0)), "p_ef"),
        (((0.0, 0.0, -1.0), (0.0, math.nan, 0.0)), "v_ef"),
        (((0.0, 0.0), (0.0, 0.0, 0.0)), "3-vectors"),
        (((0.0, 0.0, -1.0), (0.0, 0.0, 0.0, 0.0)), "3-vectors"),
    ],
)
def test_bad_state_raises(args: tuple, word: str, refused) -> None:
    ground = GroundContact(GroundParams(), PAPER)
    with refused(word):
        ground.resolve(*args, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.0, M, G, DT)


@pytest.mark.parametrize(
    ("thrust", "mass", "g", "dt", "word"),
    [
        (math.nan, M, G, DT, "thrust_n"),
        (0.0, 0.0, G, DT, "mass_kg"),
        (0.0, M, -G, DT, "g"),
        (0.0, M, G, 0.0, "dt"),
    ],
)
def test_bad_scalars_raise(thrust: float, mass: float, g: float, dt: float, word: str) -> None:
    ground = GroundContact(GroundParams(), PAPER)
    with pytest.raises(ValueError, match=word):
        ground.resolve((0.0, 0.0, -0.001), (0.0, 0.0, -0.01), (0.0, 0.0, 0.0),
                       (0.0, 0.0, 0.0), thrust, mass, g, dt)


def test_bad_params_raise() -> None:
    with pytest.raises(ValueError, match="restitution"):
        GroundParams(restitution=1.0)
    with pytest.raises(ValueError, match="friction_coefficient"):
        GroundParams(friction_coefficient=-0.1)
    with pytest.raises(ValueError, match="min_bounce_speed_mps"):
        GroundParams(min_bounce_speed_mps=math.nan)
