"""RC inputs as ArduCopter reads them: RCn_MIN/MAX/TRIM/DZ/REVERSED scaling and the
six-position, debounced flight-mode switch (FLTMODE_CH, FLTMODE1..6)."""

from __future__ import annotations

import pytest

from firmware_emul.firmware import Firmware
from firmware_emul.vehicle.param_defs import default_store
from firmware_emul.vehicle.radio import (
    MODE_SWITCH_DEBOUNCE_US,
    ModeSwitch,
    RcChannelConfig,
    mode_switch_position,
    stick,
    throttle,
)

ROLL = RcChannelConfig(1100, 1900, 1500, 20)


@pytest.mark.parametrize(("pwm", "value"), [
    (1500, 0.0), (1519, 0.0), (1481, 0.0),  # inside the dead zone
    (1900, 1.0), (2100, 1.0), (1100, -1.0), (900, -1.0),  # the ends, and beyond them
    (1710, 0.5), (1290, -0.5),  # linear from the edge of the dead zone
])
def test_a_stick_is_zero_in_its_dead_zone_and_linear_to_the_ends(pwm: int, value: float) -> None:
    assert stick(pwm, ROLL) == pytest.approx(value)


def test_a_trimmed_reversed_stick() -> None:
    cfg = RcChannelConfig(1000, 2000, 1600, 0, reversed=True)
    assert stick(1600, cfg) == 0.0
    assert stick(2000, cfg) == -1.0 and stick(1300, cfg) == pytest.approx(0.5)


def test_the_throttle_starts_above_its_dead_zone() -> None:
    cfg = RcChannelConfig(1100, 1900, 1500, 30)
    assert throttle(1100, cfg) == 0.0 and throttle(1130, cfg) == 0.0
    assert throttle(1900, cfg) == 1.0 and throttle(1515, cfg) == pytest.approx(0.5)
    assert throttle(1900, RcChannelConfig(1100, 1900, 1500, 30, reversed=True)) == 0.0


@pytest.mark.parametrize(("pwm", "position"), [
    (0, None), (900, None), (2200, None), (1000, 0), (1230, 0), (1231, 1), (1360, 1),
    (1361, 2), (1490, 2), (1491, 3), (1620, 3), (1621, 4), (1749, 4), (1750, 5), (2000, 5),
])
def test_mode_switch_positions(pwm: int, position: int | None) -> None:
    assert mode_switch_position(pwm) == position


def test_the_mode_switch_reports_a_position_once_it_has_held() -> None:
    switch = ModeSwitch()
    assert switch.update(1800, 0) is None
    assert switch.update(1800, MODE_SWITCH_DEBOUNCE_US - 1) is None
    assert switch.update(1800, MODE_SWITCH_DEBOUNCE_US) == 5
    assert switch.update(1800, 10 * MODE_SWITCH_DEBOUNCE_US) is None  # no change, no report
    assert switch.update(1300, 11 * MODE_SWITCH_DEBOUNCE_US) is None
    assert switch.update(1100, 11 * MODE_SWITCH_DEBOUNCE_US + 1000) is None  # moved on: restart
    assert switch.update(1100, 12 * MODE_SWITCH_DEBOUNCE_US) is None
    assert switch.update(1100, 12 * MODE_SWITCH_DEBOUNCE_US + 1000) == 0
    assert switch.update(0, 13 * MODE_SWITCH_DEBOUNCE_US) is None  # no signal: nothing


def test_rc_override_sticks_use_the_rc_parameters() -> None:
    store = default_store()
    store.set("RC1_TRIM", 1550)
    store.set("RC4_REVERSED", 1)
    fw = Firmware(store)
    fw.rc_override((1550, 1500, 1900, 1710, 0, 0, 0, 0))
    assert fw.pilot.roll == 0.0 and fw.pilot.pitch == 0.0 and fw.pilot.throttle == 1.0
    assert fw.pilot.yaw == pytest.approx(-0.5)
