"""Tests of sitl.physics.battery: calibration, sag, Coulomb counting, brown-out, bad input."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sitl.physics.battery import LIPO_CELL_OCV, Battery, BatteryParams
from sitl.physics.params import PAPER

RHO0 = 1.225  # ISA sea-level density [kg/m^3]
DT = 0.001
HOVER = (PAPER.hover_rotor_speed,) * 4


def test_full_pack_at_rest_is_16v8() -> None:
    battery = Battery(BatteryParams(), PAPER)
    assert battery.state.voltage_v == pytest.approx(16.8, abs=1e-12)
    assert battery.state.current_a == 0.0
    assert battery.state.remaining_fraction == 1.0
    no_avionics = Battery(BatteryParams(avionics_current_a=0.0), PAPER)
    state = no_avionics.step((0.0, 0.0, 0.0, 0.0), RHO0, DT)
    assert state.voltage_v == pytest.approx(16.8, abs=1e-12)
    assert state.current_a == 0.0


def test_idle_draws_avionics_current_only() -> None:
    state = Battery(BatteryParams(), PAPER).step((0.0, 0.0, 0.0, 0.0), RHO0, DT)
    assert state.current_a == pytest.approx(0.5)
    assert state.voltage_v == pytest.approx(16.8 - 0.5 * 0.025)


def test_hover_current_of_paper_vehicle_at_sea_level() -> None:
    state = Battery(BatteryParams(), PAPER).step(HOVER, RHO0, DT)
    assert 12.0 <= state.current_a <= 25.0
    # by hand: T = m g / 4 = 5.641 N, P_i = T^1.5 / sqrt(2 rho pi r^2) = 32.19 W,
    # P = 4 P_i / (0.65 * 0.80) = 247.6 W; I^2 R - E' I + P = 0 -> 15.09 A + 0.5 A avionics
    assert state.current_a == pytest.approx(15.59, abs=0.01)
    assert state.voltage_v * (state.current_a - 0.5) == pytest.approx(247.635, abs=0.01)


def test_power_matches_momentum_theory() -> None:
    battery = Battery(BatteryParams(), PAPER)
    thrust = PAPER.b * HOVER[0] ** 2
    ideal = thrust**1.5 / math.sqrt(2.0 * RHO0 * math.pi * 0.15**2)
    expected = 4.0 * ideal / (0.65 * 0.80)
    assert battery.electrical_power_w(HOVER, RHO0) == pytest.approx(expected, rel=1e-12)
    # thinner air needs more induced power: P ~ rho^-1/2
    assert battery.electrical_power_w(HOVER, RHO0 / 4.0) == pytest.approx(2.0 * expected)


def test_voltage_sags_with_current() -> None:
    voltages = []
    currents = []
    for u in (0.0, 0.3, 0.6, 0.8, 1.0):
        state = Battery(BatteryParams(), PAPER).step((35.0 * u,) * 4, RHO0, DT)
        voltages.append(state.voltage_v)
        currents.append(state.current_a)
    assert currents == sorted(currents)
    assert voltages == sorted(voltages, reverse=True)
    # V = E - I R exactly
    for v, i in zip(voltages, currents, strict=True):
        assert v == pytest.approx(16.8 - 0.025 * i, abs=1e-9)


def test_consumed_charge_is_integral_of_current() -> None:
    battery = Battery(BatteryParams(), PAPER)
    integral_as = 0.0
    for k in range(5000):
        u = 0.3 + 0.6 * (k % 200) / 200.0  # a sawtooth throttle
        state = battery.step((35.0 * u, 30.0 * u, 35.0 * u, 20.0 * u), RHO0, DT)
        integral_as += state.current_a * DT
    assert state.consumed_ah == pytest.approx(integral_as / 3600.0, rel=1e-12)
    assert state.remaining_fraction == pytest.approx(1.0 - state.consumed_ah / 5.0, rel=1e-12)
    assert 0.01 < state.consumed_ah < 0.1  # 5 s at 15..65 A


def test_hover_drains_pack_in_plausible_time_and_remaining_reaches_zero() -> None:
    # 0.5 s steps: the open-circuit voltage changes slowly, the Coulomb count is exact.
    battery = Battery(BatteryParams(), PAPER)
    t = 0.0
    while battery.state.remaining_fraction > 0.0:
        battery.step(HOVER, RHO0, 0.5)
        t += 0.5
        assert t < 3600.0
    assert 15.0 * 60.0 < t < 22.0 * 60.0  # 5 Ah at 15.6..21 A
    assert battery.state.consumed_ah == pytest.approx(5.0, abs=0.01)
    state = battery.step(HOVER, RHO0, 0.5)
    assert state.remaining_fraction == 0.0
    assert state.consumed_ah > 5.0  # the count goes on: still the integral of current
    assert state.voltage_v == pytest.approx(4 * 3.30 - 0.025 * state.current_a)


def test_initial_charge_and_reset() -> None:
    battery = Battery(BatteryParams(), PAPER, remaining_fraction=0.5)
    assert battery.state.voltage_v == pytest.approx(4 * 3.86)
    battery.step(HOVER, RHO0, 1.0)
    assert battery.state.remaining_fraction < 0.5
    battery.reset()
    assert battery.state.remaining_fraction == 1.0
    assert battery.state.consumed_ah == 0.0


def test_open_circuit_voltage_table_points_and_knee() -> None:
    battery = Battery(BatteryParams(), PAPER)
    for soc, cell_v in LIPO_CELL_OCV:
        assert battery.open_circuit_voltage(soc) == pytest.approx(4 * cell_v)
    assert battery.open_circuit_voltage(0.025) == pytest.approx(4 * 3.40)
    # the knee: the slope over the bottom 5 % of charge is 8x the slope of the flat middle
    knee = (battery.open_circuit_voltage(0.05) - battery.open_circuit_voltage(0.0)) / 0.05
    middle = (battery.open_circuit_voltage(0.7) - battery.open_circuit_voltage(0.3)) / 0.4
    assert knee == pytest.approx(16.0)
    assert middle == pytest.approx(2.0)


@settings(max_examples=200, deadline=None)
@given(a=st.floats(min_value=0.0, max_value=1.0), b=st.floats(min_value=0.0, max_value=1.0))
def test_voltage_monotone_in_state_of_charge(a: float, b: float) -> None:
    battery = Battery(BatteryParams(), PAPER)
    lo, hi = min(a, b), max(a, b)
    assert battery.open_circuit_voltage(lo) <= battery.open_circuit_voltage(hi)
    if hi - lo > 1e-9:
        assert battery.open_circuit_voltage(lo) < battery.open_circuit_voltage(hi)


def test_brownout_delivers_maximum_power() -> None:
    weak = BatteryParams(internal_resistance_ohm=1.0)  # max power E^2 / 4R = 70 W < demand
    state = Battery(weak, PAPER).step(HOVER, RHO0, DT)
    assert state.browned_out
    emf_av = 16.8 - 1.0 * 0.5
    assert state.current_a == pytest.approx(emf_av / 2.0 + 0.5)
    assert state.voltage_v == pytest.approx(emf_av / 2.0)
    assert math.isfinite(state.voltage_v) and state.voltage_v > 0.0
    healthy = Battery(BatteryParams(), PAPER).step(HOVER, RHO0, DT)
    assert not healthy.browned_out


def test_zero_resistance_pack() -> None:
    state = Battery(BatteryParams(internal_resistance_ohm=0.0), PAPER).step(HOVER, RHO0, DT)
    assert state.voltage_v == pytest.approx(16.8)
    assert state.current_a == pytest.approx(247.635 / 16.8 + 0.5, abs=1e-3)


@pytest.mark.parametrize(
    ("speeds", "rho", "dt", "word"),
    [
        ((math.nan, 0.0, 0.0, 0.0), RHO0, DT, "rotor_speeds"),
        ((0.0, math.inf, 0.0, 0.0), RHO0, DT, "rotor_speeds"),
        (HOVER, 0.0, DT, "density"),
        (HOVER, math.nan, DT, "density"),
        (HOVER, RHO0, 0.0, "dt"),
        (HOVER, RHO0, math.nan, "dt"),
    ],
)
def test_bad_step_input_raises(speeds: tuple, rho: float, dt: float, word: str) -> None:
    battery = Battery(BatteryParams(), PAPER)
    with pytest.raises(ValueError, match=word):
        battery.step(speeds, rho, dt)
    assert battery.state.consumed_ah == 0.0


@pytest.mark.parametrize(
    ("kwargs", "word"),
    [
        ({"cells": 0}, "cells"),
        ({"cells": 4.0}, "cells"),
        ({"capacity_ah": 0.0}, "capacity_ah"),
        ({"internal_resistance_ohm": -0.1}, "internal_resistance_ohm"),
        ({"figure_of_merit": 1.2}, "figure_of_merit"),
        ({"drive_efficiency": math.nan}, "drive_efficiency"),
        ({"rotor_radius_m": 0.0}, "rotor_radius_m"),
        ({"cell_ocv_table": ((0.0, 3.3), (0.5, 3.2), (1.0, 4.2))}, "cell_ocv_table"),
        ({"cell_ocv_table": ((0.1, 3.3), (1.0, 4.2))}, "cell_ocv_table"),
    ],
)
def test_bad_params_raise(kwargs: dict, word: str, refused) -> None:
    with refused(word):
        BatteryParams(**kwargs)


def test_bad_initial_charge_raises() -> None:
    with pytest.raises(ValueError, match="remaining_fraction"):
        Battery(BatteryParams(), PAPER, remaining_fraction=1.5)
    with pytest.raises(ValueError, match="remaining_fraction"):
        Battery(BatteryParams(), PAPER).open_circuit_voltage(math.nan)


def test_draw_is_step_without_the_record():
    stepped, drawn = Battery(), Battery()
    for k in range(200):
        speeds = (20.0 + 0.01 * k, 21.0, 22.0 - 0.02 * k, 23.0)
        state = stepped.step(speeds, RHO0, DT)
        volts = drawn.draw(speeds, RHO0, DT)
        assert volts == state.voltage_v == drawn.voltage_v
        assert drawn.state == state
    assert drawn.state is drawn.state  # one record per step, built when asked for
    before = drawn.state
    drawn.draw(HOVER, RHO0, DT)
    assert drawn.state != before and drawn.state.consumed_ah > before.consumed_ah


@settings(max_examples=100, deadline=None)
@given(soc=st.floats(0.0, 1.0), speeds=st.tuples(*[st.floats(-1500.0, 1500.0)] * 4),
       rho=st.floats(0.3, 1.5))
def test_draw_uses_the_published_power_and_open_circuit_voltage(soc, speeds, rho) -> None:
    """draw() writes electrical_power_w and open_circuit_voltage out inline for speed: with no
    internal resistance its voltage is the open-circuit voltage and its drive current carries
    exactly the published power, so the inline copies cannot drift from the functions."""
    params = BatteryParams(internal_resistance_ohm=0.0)
    battery = Battery(params, PAPER, remaining_fraction=soc)
    emf = battery.open_circuit_voltage(soc)
    power = battery.electrical_power_w(speeds, rho)
    volts = battery.draw(speeds, rho, DT)
    assert volts == emf
    drive_current = battery.state.current_a - params.avionics_current_a
    assert drive_current * emf == pytest.approx(power, rel=1e-12, abs=1e-9)
