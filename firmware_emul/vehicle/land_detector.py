"""Land detector and auto-disarm decision, after ArduCopter's land_detector.cpp and
auto_disarm_check().

Landed ("land_complete") while disarmed; while armed, the vehicle counts as landed once all of
    throttle low:    the motors sit at their lower limit, or the collective thrust demand is
                     below ``throttle_fraction_max`` of the hover thrust
    climb rate small: |v_z| < ``climb_rate_max`` (ArduCopter: 1 m/s)
    rotation small:  |body rate| < ``rotation_rate_max`` (ours: 20 deg/s)
have held for ``trigger_time_us`` (ArduCopter LAND_DETECTOR_TRIGGER_SEC: 1 s); "maybe landed"
after ``maybe_time_us`` (LAND_DETECTOR_MAYBE_TRIGGER_SEC: 0.2 s), which the landing controllers
use to relax their horizontal hold. Once landed, the vehicle takes off again when the thrust
demand exceeds ``takeoff_fraction`` of hover (ArduCopter's get_non_takeoff_throttle: half the
hover throttle).

Auto-disarm (the caller applies it with ``Arming.disarm(in_flight=False)``):
  - in a landing mode (LAND, RTL, SMART_RTL), ``landing_disarm_delay_us`` after landing
    (default 0: at once, as ArduCopter's land_run disarms on touchdown);
  - in any mode, DISARM_DELAY seconds after landing while the throttle is at zero
    (``throttle_zero``: no pilot climb demand); DISARM_DELAY = 0 disables this one.

Time is simulated time in integer microseconds; call ``update`` at a steady rate (any rate:
the timers count time, not calls).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from firmware_emul.vehicle.params import ParamStore

# MAVLink MAV_LANDED_STATE (EXTENDED_SYS_STATE.landed_state)
MAV_LANDED_STATE_UNDEFINED = 0
MAV_LANDED_STATE_ON_GROUND = 1
MAV_LANDED_STATE_IN_AIR = 2
MAV_LANDED_STATE_TAKEOFF = 3
MAV_LANDED_STATE_LANDING = 4


@dataclass(frozen=True)
class LandDetectorConfig:
    """Land detector settings.

    Attributes:
        trigger_time_us: conditions held this long -> landed [us] (1 000 000)
        maybe_time_us: conditions held this long -> maybe landed [us] (200 000)
        climb_rate_max: largest |vertical speed| of a landed vehicle [m/s] (1.0)
        rotation_rate_max: largest body-rate magnitude of a landed vehicle [rad/s] (20 deg/s)
        throttle_fraction_max: thrust demand / hover thrust below which the throttle is low
            [-] (0.25)
        takeoff_fraction: thrust demand / hover thrust above which a landed vehicle takes off
            [-] (0.5)
        disarm_delay_us: DISARM_DELAY [us]; 0 = no auto-disarm outside landing modes
            (10 000 000)
        landing_disarm_delay_us: delay of the disarm after landing in a landing mode [us] (0)
    """

    trigger_time_us: int = 1_000_000
    maybe_time_us: int = 200_000
    climb_rate_max: float = 1.0
    rotation_rate_max: float = math.radians(20.0)
    throttle_fraction_max: float = 0.25
    takeoff_fraction: float = 0.5
    disarm_delay_us: int = 10_000_000
    landing_disarm_delay_us: int = 0

    def __post_init__(self) -> None:
        for name in ("trigger_time_us", "maybe_time_us", "disarm_delay_us",
                     "landing_disarm_delay_us"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                raise ValueError(f"LandDetectorConfig.{name} must be an int >= 0 us, "
                                 f"got {value!r}")
        for name in ("climb_rate_max", "rotation_rate_max", "throttle_fraction_max",
                     "takeoff_fraction"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"LandDetectorConfig.{name} must be finite and > 0, "
                                 f"got {value!r}")
        if self.maybe_time_us > self.trigger_time_us:
            raise ValueError(f"maybe_time_us ({self.maybe_time_us}) must not exceed "
                             f"trigger_time_us ({self.trigger_time_us})")

    @classmethod
    def from_params(cls, params: ParamStore) -> LandDetectorConfig:
        """Defaults with DISARM_DELAY [s] from the parameter store."""
        return cls(disarm_delay_us=int(params.get("DISARM_DELAY")) * 1_000_000)


@dataclass(frozen=True, slots=True)
class LandStatus:
    """The detector's output after one update.

    Attributes:
        landed: ArduCopter's land_complete
        maybe_landed: land_complete_maybe
        disarm: the caller should disarm now (auto-disarm)
        disarm_reason: "landed" (landing mode), "disarm delay" (DISARM_DELAY), or ""
    """

    landed: bool
    maybe_landed: bool
    disarm: bool
    disarm_reason: str


class LandDetector:
    """Landed / maybe-landed state and the auto-disarm timers.

    Args:
        config: the settings (``set_config`` replaces them, e.g. when DISARM_DELAY changes).
    """

    __slots__ = ("_config", "_landed", "_conditions_since_us", "_disarm_since_us",
                 "_last_us")

    def __init__(self, config: LandDetectorConfig | None = None) -> None:
        self._config = config if config is not None else LandDetectorConfig()
        self._landed = True
        self._conditions_since_us: int | None = None
        self._disarm_since_us: int | None = None
        self._last_us: int | None = None

    @property
    def landed(self) -> bool:
        """The latest land_complete."""
        return self._landed

    def set_config(self, config: LandDetectorConfig) -> None:
        """Use new settings from the next update on."""
        self._config = config

    def update(self, now_us: int, armed: bool, thrust_fraction: float,
               motors_at_lower_limit: bool, climb_rate: float, rotation_rate: float,
               landing_mode: bool, throttle_zero: bool) -> LandStatus:
        """Advance the detector to ``now_us``.

        Args:
            now_us: simulated time [us], never decreasing
            armed: the motors are armed
            thrust_fraction: collective thrust demand / hover thrust [-]
            motors_at_lower_limit: the mixer held the collective up at spin-min
            climb_rate: vertical speed [m/s] (either sign convention: only |v_z| is used)
            rotation_rate: body-rate magnitude [rad/s]
            landing_mode: the current mode is a landing mode (LAND, RTL, SMART_RTL)
            throttle_zero: the pilot asks for no climb (no RC counts as zero)
        """
        if isinstance(now_us, bool) or not isinstance(now_us, int) or now_us < 0:
            raise ValueError(f"time must be an int >= 0 us, got {now_us!r}")
        if self._last_us is not None and now_us < self._last_us:
            raise ValueError(f"time went backwards: {now_us} us after {self._last_us} us")
        if not (math.isfinite(thrust_fraction) and math.isfinite(climb_rate)
                and math.isfinite(rotation_rate)):
            raise ValueError(
                f"land detector inputs must be finite: thrust_fraction={thrust_fraction!r}, "
                f"climb_rate={climb_rate!r}, rotation_rate={rotation_rate!r}"
            )
        self._last_us = now_us
        c = self._config

        if not armed:
            self._landed = True
            self._conditions_since_us = None
            self._disarm_since_us = None
            return LandStatus(True, True, False, "")

        held_us = 0
        if self._landed:
            if thrust_fraction > c.takeoff_fraction:
                self._landed = False
            self._conditions_since_us = None
        else:
            throttle_low = motors_at_lower_limit or thrust_fraction < c.throttle_fraction_max
            if (throttle_low and abs(climb_rate) < c.climb_rate_max
                    and abs(rotation_rate) < c.rotation_rate_max):
                if self._conditions_since_us is None:
                    self._conditions_since_us = now_us
                held_us = now_us - self._conditions_since_us
                if held_us >= c.trigger_time_us:
                    self._landed = True
            else:
                self._conditions_since_us = None
        maybe = self._landed or (
            self._conditions_since_us is not None and held_us >= c.maybe_time_us
        )

        reason = ""
        if self._landed and (landing_mode or throttle_zero):
            if self._disarm_since_us is None:
                self._disarm_since_us = now_us
            waited = now_us - self._disarm_since_us
            if landing_mode and waited >= c.landing_disarm_delay_us:
                reason = "landed"
            elif throttle_zero and c.disarm_delay_us > 0 and waited >= c.disarm_delay_us:
                reason = "disarm delay"
        else:
            self._disarm_since_us = None
        return LandStatus(self._landed, maybe, bool(reason), reason)


def landed_state(landed: bool, landing: bool, taking_off: bool) -> int:
    """EXTENDED_SYS_STATE.landed_state as ArduCopter's: ON_GROUND when landed, else LANDING in
    a landing phase, TAKEOFF in a takeoff phase, IN_AIR otherwise."""
    if landed:
        return MAV_LANDED_STATE_ON_GROUND
    if landing:
        return MAV_LANDED_STATE_LANDING
    if taking_off:
        return MAV_LANDED_STATE_TAKEOFF
    return MAV_LANDED_STATE_IN_AIR
