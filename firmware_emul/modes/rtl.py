"""RTL: climb, return home, loiter, land (or hold at RTL_ALT_FINAL); also the legs of AUTO's
NAV_RETURN_TO_LAUNCH."""

from __future__ import annotations

from typing import ClassVar

from firmware_emul.flight import (
    Navigator,
    NavState,
    PilotInput,
    Setpoint,
    auto_yaw_default,
)
from firmware_emul.modes.base import FlightMode
from firmware_emul.vehicle.modes import Mode


def rtl_step(nav: Navigator, state: NavState) -> Setpoint:
    """One tick of RTL as ArduCopter's: climb to RTL_ALT (or stay higher), return at
    RTL_SPEED, loiter RTL_LOIT_TIME above home, then land (or, with RTL_ALT_FINAL, descend to
    it and hold). The stage is ``nav.rtl_stage``: climb, return, loiter, land or final."""
    lim = nav.limits
    if nav.rtl_stage == "climb":
        nav.target_alt = max(lim.rtl_alt, state.altitude)
        if state.altitude >= nav.target_alt - 0.5:
            nav.rtl_stage = "return"
            nav.target_ne = nav.frame.home_ne
            nav.set_leg_speed(lim.rtl_speed)
    elif nav.rtl_stage == "return":
        nav.target_ne = nav.frame.home_ne
        if nav.distance_to_target(state) < lim.wp_radius:
            nav.rtl_stage = "loiter"
            nav.loiter_until_us = state.t_us + round(lim.rtl_loiter_s * 1e6)
            nav.set_leg_speed(nav.speed)
    elif nav.rtl_stage == "loiter" and state.t_us >= (nav.loiter_until_us or 0):
        nav.rtl_stage = "land" if lim.rtl_alt_final <= 0.0 else "final"
        nav.target_alt = lim.rtl_alt_final
    if nav.rtl_stage == "land":
        return nav.land(state)
    return nav.hold(state)


class Rtl(FlightMode):
    """RTL (ArduCopter ModeRTL); the heading follows WP_YAW_BEHAVIOR's RTL rule."""

    number: ClassVar[Mode] = Mode.RTL
    auto_heading: ClassVar[bool] = True

    def enter(self, nav: Navigator, state: NavState) -> None:
        nav.rtl_stage = "climb"
        nav.auto_yaw = auto_yaw_default(nav.limits.wp_yaw_behavior, rtl=True)

    def setpoint(self, nav: Navigator, state: NavState, pilot: PilotInput) -> Setpoint:
        return rtl_step(nav, state)
