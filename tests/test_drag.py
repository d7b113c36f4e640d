"""Body drag: direction, density scaling, terminal velocity, damping, bad input."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sitl.physics.atmosphere import isa
from sitl.physics.drag import BodyDrag, DragParams

component = st.floats(-50.0, 50.0)


@settings(max_examples=150, deadline=None)
@given(st.tuples(component, component, component), st.floats(0.3, 1.4))
def test_drag_opposes_motion_and_scales_with_density(v: tuple, rho: float) -> None:
    drag = BodyDrag()
    f = drag.force_body(v, rho)
    assert sum(fi * vi for fi, vi in zip(f, v, strict=True)) <= 0.0
    for fi, vi in zip(f, v, strict=True):
        assert fi * vi <= 0.0  # each component opposes its own velocity component
    f2 = drag.force_body(v, 2.0 * rho)
    assert f2 == pytest.approx(tuple(2.0 * fi for fi in f), rel=1e-12)


def test_drag_values() -> None:
    drag = BodyDrag()
    # 10 m/s forward at 1.225 kg/m^3: 0.5 * 1.225 * 0.04 * 100 = 2.45 N backwards
    assert drag.force_body((10.0, 0.0, 0.0), 1.225) == pytest.approx((-2.45, 0.0, 0.0))
    # descending at 5 m/s: 0.5 * 1.225 * 0.08 * 25 = 1.225 N up
    assert drag.force_body((0.0, 0.0, -5.0), 1.225) == pytest.approx((0.0, 0.0, 1.225))
    # quadratic: doubling the speed quadruples the force; |v| is the full speed
    f = drag.force_body((3.0, 4.0, 0.0), 1.0)
    assert f == pytest.approx((-0.5 * 0.04 * 5 * 3, -0.5 * 0.04 * 5 * 4, 0.0))
    assert drag.force_body((0.0, 0.0, 0.0), 1.225) == (0.0, 0.0, 0.0)


def test_terminal_velocity_of_falling_body() -> None:
    """2.3 kg falling flat (z down) reaches sqrt(2 m g / (rho CdA_z)) = 21.46 m/s."""
    m, g = 2.3, 9.81
    rho = isa(0.0).density_kgm3
    drag = BodyDrag()
    vz, dt = 0.0, 0.001
    for _ in range(30_000):  # 30 s, about 14 time constants v_t / g
        vz += dt * (-g + drag.force_body((0.0, 0.0, vz), rho)[2] / m)
    expected = math.sqrt(2.0 * m * g / (rho * 0.08))
    assert expected == pytest.approx(21.46, abs=0.01)
    assert -vz == pytest.approx(expected, rel=1e-3)


def test_terminal_velocity_thinner_air_is_faster() -> None:
    params = DragParams(cd_area_m2=(0.04, 0.04, 0.1))
    drag = BodyDrag(params)
    rho = isa(3000.0).density_kgm3
    v_t = math.sqrt(2.0 * 2.3 * 9.81 / (rho * 0.1))
    # at terminal velocity drag balances weight
    assert drag.force_body((0.0, 0.0, -v_t), rho)[2] == pytest.approx(2.3 * 9.81, rel=1e-12)
    assert v_t > math.sqrt(2.0 * 2.3 * 9.81 / (isa(0.0).density_kgm3 * 0.1))


def test_rotational_damping() -> None:
    drag = BodyDrag()
    assert drag.torque_body((1.0, -2.0, 3.0)) == pytest.approx((-0.003, 0.006, -0.015))
    custom = BodyDrag(DragParams(rotational_damping_nms=(0.0, 0.0, 0.0)))
    assert custom.torque_body((1.0, 1.0, 1.0)) == (-0.0, -0.0, -0.0)


def test_bad_input(refused) -> None:
    drag = BodyDrag()
    with pytest.raises(ValueError, match="air velocity"):
        drag.force_body((1.0, math.nan, 0.0), 1.2)
    with pytest.raises(ValueError, match="air density -1"):
        drag.force_body((1.0, 0.0, 0.0), -1.0)
    with pytest.raises(ValueError, match="air density nan"):
        drag.force_body((1.0, 0.0, 0.0), math.nan)
    with pytest.raises(ValueError, match="body rates"):
        drag.torque_body((math.inf, 0.0, 0.0))
    with pytest.raises(ValueError, match="cd_area_m2"):
        DragParams(cd_area_m2=(0.04, -0.1, 0.08))
    with refused("rotational_damping_nms"):
        DragParams(rotational_damping_nms=(0.1, 0.1))  # type: ignore[arg-type]
