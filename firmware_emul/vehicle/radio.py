"""The radio (RC) inputs as ArduCopter reads them: stick channels scaled by their RCn_MIN,
RCn_MAX, RCn_TRIM, RCn_DZ and RCn_REVERSED, and the six-position flight-mode switch on
FLTMODE_CH (FLTMODE1..6), debounced.

Sources (ArduPilot 4.x, RC_Channel.cpp): ``pwm_to_angle_dz_trim`` (a stick: zero within the dead
zone around the trim, then linear to +-1 at the ends), ``pwm_to_range_dz`` (the throttle: zero
up to the dead zone above the minimum, then linear to 1 at the maximum), ``read_mode_switch``
(positions at 1231, 1361, 1491, 1621 and 1750 us; a PWM at or below 900 us or at or above
2200 us is no signal) and ``debounce_completed`` (a new position counts once it has held for
200 ms). PWM values are microseconds; times are microseconds of simulated time.
"""

from __future__ import annotations

from dataclasses import dataclass

from firmware_emul.vehicle.params import ParamStore

MODE_SWITCH_EDGES_US = (1231, 1361, 1491, 1621, 1750)
"""Upper PWM edges [us] of the mode-switch positions 0..4 (position 5 above the last)."""
MODE_SWITCH_DEBOUNCE_US = 200_000
"""A new mode-switch position counts once it has held this long [us] (SWITCH_DEBOUNCE_TIME_MS)."""
NO_SIGNAL_LOW_US, NO_SIGNAL_HIGH_US = 900, 2200
"""A channel at or below / at or above these [us] carries no switch position."""


@dataclass(frozen=True, slots=True)
class RcChannelConfig:
    """One channel's calibration: PWM range and trim [us], dead zone [us], reversed."""

    minimum: int = 1100
    maximum: int = 1900
    trim: int = 1500
    dead_zone: int = 0
    reversed: bool = False

    @classmethod
    def from_params(cls, params: ParamStore, channel: int) -> RcChannelConfig:
        """RC<channel>_MIN, _MAX, _TRIM, _DZ and _REVERSED."""
        prefix = f"RC{channel}_"
        return cls(int(params.get(prefix + "MIN")), int(params.get(prefix + "MAX")),
                   int(params.get(prefix + "TRIM")), int(params.get(prefix + "DZ")),
                   bool(params.get(prefix + "REVERSED")))


def stick(pwm: int, config: RcChannelConfig) -> float:
    """A roll, pitch or yaw stick in [-1, 1]: 0 within ``dead_zone`` of the trim, then
    linear to +-1 at the range's ends (ArduPilot pwm_to_angle_dz_trim)."""
    r_in = max(config.minimum, min(config.maximum, pwm))
    high = config.trim + config.dead_zone
    low = config.trim - config.dead_zone
    if r_in > high and config.maximum != high:
        value = (r_in - high) / (config.maximum - high)
    elif r_in < low and low != config.minimum:
        value = (r_in - low) / (low - config.minimum)
    else:
        value = 0.0
    return -value if config.reversed else value


def throttle(pwm: int, config: RcChannelConfig) -> float:
    """The throttle stick in [0, 1]: 0 up to ``dead_zone`` above the minimum, then linear to
    1 at the maximum (ArduPilot pwm_to_range_dz)."""
    r_in = max(config.minimum, min(config.maximum, pwm))
    if config.reversed:
        r_in = config.maximum - (r_in - config.minimum)
    low = config.minimum + config.dead_zone
    if r_in > low:
        return (r_in - low) / (config.maximum - low)
    return 0.0


def mode_switch_position(pwm: int) -> int | None:
    """The position 0..5 of a mode switch at ``pwm`` [us]; None for no signal."""
    if pwm <= NO_SIGNAL_LOW_US or pwm >= NO_SIGNAL_HIGH_US:
        return None
    for position, edge in enumerate(MODE_SWITCH_EDGES_US):
        if pwm < edge:
            return position
    return len(MODE_SWITCH_EDGES_US)


class ModeSwitch:
    """The flight-mode switch: reports a position once it has held MODE_SWITCH_DEBOUNCE_US
    and differs from the last one reported (the first position after boot counts, so a
    switch already set selects its mode, as in ArduCopter)."""

    def __init__(self) -> None:
        self.position: int | None = None  # the last position reported
        self._pending: int | None = None
        self._pending_since_us = 0

    def update(self, pwm: int, now_us: int) -> int | None:
        """The switch channel's PWM now; the new position when the switch has moved to one
        (FLTMODE<position + 1> is then selected), else None."""
        position = mode_switch_position(pwm)
        if position is None or position == self.position:
            self._pending = position
            return None
        if position != self._pending:
            self._pending = position
            self._pending_since_us = now_us
            return None
        if now_us - self._pending_since_us < MODE_SWITCH_DEBOUNCE_US:
            return None
        self.position = position
        return position
