"""Crash check, after ArduCopter's crash_check.cpp: a vehicle that sits far from its attitude
target without accelerating has hit something and is disarmed.

While armed, not landed, in a mode other than ACRO (ArduCopter also exempts FLIP, which this
vehicle does not fly) and with FS_CRASH_CHECK = 1, the vehicle counts as crashed once, for
``trigger_time_us`` without a break (CRASH_CHECK_TRIGGER_SEC: 2 s),
    attitude error:  the angle between the target and the actual thrust axis is above
                     ``angle_error_max`` (CRASH_CHECK_ANGLE_DEVIATION_DEG: 30 deg; ArduPilot's
                     get_att_error_angle_deg, which leaves the yaw error out), and
    not accelerating: the earth-frame acceleration (gravity removed), low-pass filtered at
                     ``accel_cutoff_hz`` (LAND_DETECTOR_ACCEL_LPF_CUTOFF: 1 Hz), has a
                     magnitude below ``accel_max`` (CRASH_CHECK_ACCEL_MAX: 3 m/s^2), so a
                     vehicle still falling or tumbling through the air is not yet "crashed".
The caller then disarms (``Arming.disarm(in_flight=True, force=True)``) with the returned text,
ArduCopter's "Crash: Disarming: AngErr=..>30, Accel=..<3.0" (MAV_SEVERITY_EMERGENCY).

Time is simulated time in integer microseconds; ``update`` is called at a steady rate (the
firmware's 50 Hz land-detector task); the timer counts time, not calls.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from firmware_emul.vehicle.modes import Mode
from firmware_emul.vehicle.params import ParamStore

MAV_SEVERITY_EMERGENCY = 0


@dataclass(frozen=True)
class CrashCheckConfig:
    """Crash check settings.

    Attributes:
        enable: FS_CRASH_CHECK (0 off, 1 disarm on a crash) (default 1, as ArduCopter)
        angle_error_max: attitude error above which the vehicle may have crashed [rad]
            (30 deg)
        trigger_time_us: how long both conditions must hold [us] (2 s)
        accel_max: filtered acceleration magnitude below which the vehicle is at rest
            [m/s^2] (3.0)
        accel_cutoff_hz: cut-off of the acceleration's first-order low-pass filter [Hz] (1.0)
    """

    enable: int = 1
    angle_error_max: float = math.radians(30.0)
    trigger_time_us: int = 2_000_000
    accel_max: float = 3.0
    accel_cutoff_hz: float = 1.0

    def __post_init__(self) -> None:
        if isinstance(self.enable, bool) or self.enable not in (0, 1):
            raise ValueError(f"FS_CRASH_CHECK must be 0 or 1, got {self.enable!r}")
        if (isinstance(self.trigger_time_us, bool) or not isinstance(self.trigger_time_us, int)
                or self.trigger_time_us < 0):
            raise ValueError(f"CrashCheckConfig.trigger_time_us must be an int >= 0 us, "
                             f"got {self.trigger_time_us!r}")
        for name in ("angle_error_max", "accel_max", "accel_cutoff_hz"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"CrashCheckConfig.{name} must be finite and > 0, "
                                 f"got {value!r}")

    @classmethod
    def from_params(cls, params: ParamStore) -> CrashCheckConfig:
        """Defaults with FS_CRASH_CHECK from the parameter store."""
        return cls(enable=int(params.get("FS_CRASH_CHECK")))


def thrust_angle_error(target_roll: float, target_pitch: float, roll: float,
                       pitch: float) -> float:
    """The angle between the thrust axes of two attitudes with the same yaw [rad] (roll and
    pitch Euler angles [rad], NED/FRD): ArduPilot's thrust error angle."""
    # body z axis in the heading frame: (-sin(pitch) cos(roll)... ) up to a common sign
    tx = math.sin(target_pitch) * math.cos(target_roll)
    ty = -math.sin(target_roll)
    tz = math.cos(target_pitch) * math.cos(target_roll)
    ax = math.sin(pitch) * math.cos(roll)
    ay = -math.sin(roll)
    az = math.cos(pitch) * math.cos(roll)
    dot = tx * ax + ty * ay + tz * az
    return math.acos(max(-1.0, min(1.0, dot)))


class CrashCheck:
    """The crash detector (see the module docstring).

    Args:
        config: the settings (``set_config`` replaces them when FS_CRASH_CHECK changes)
    """

    __slots__ = ("_config", "_accel", "_last_us", "_since_us")

    def __init__(self, config: CrashCheckConfig | None = None) -> None:
        self._config = config if config is not None else CrashCheckConfig()
        self._accel = (0.0, 0.0, 0.0)
        self._last_us: int | None = None
        self._since_us: int | None = None

    @property
    def filtered_accel(self) -> float:
        """Magnitude of the filtered earth-frame acceleration [m/s^2]."""
        x, y, z = self._accel
        return math.sqrt(x * x + y * y + z * z)

    def set_config(self, config: CrashCheckConfig) -> None:
        """Use new settings from the next update on."""
        self._config = config

    def update(self, now_us: int, armed: bool, landed: bool, mode: Mode, angle_error: float,
               accel_ned: tuple[float, float, float]) -> str | None:
        """Advance to ``now_us``; the STATUSTEXT of a crash when the caller must disarm now,
        else None.

        Args:
            now_us: simulated time [us], never decreasing
            armed, landed: the vehicle's state (land_complete)
            mode: the flight mode
            angle_error: the thrust-axis attitude error [rad] (``thrust_angle_error``)
            accel_ned: acceleration, gravity removed [m/s^2, NED]
        """
        c = self._config
        dt = 0.0 if self._last_us is None else (now_us - self._last_us) * 1e-6
        self._last_us = now_us
        if dt > 0.0:
            alpha = dt / (dt + 1.0 / (2.0 * math.pi * c.accel_cutoff_hz))
            fx, fy, fz = self._accel
            ax, ay, az = accel_ned
            self._accel = (fx + alpha * (ax - fx), fy + alpha * (ay - fy), fz + alpha * (az - fz))
        accel = self.filtered_accel
        if (not armed or landed or c.enable == 0 or mode == Mode.ACRO or accel >= c.accel_max
                or not angle_error > c.angle_error_max):
            self._since_us = None
            return None
        if self._since_us is None:
            self._since_us = now_us
        if now_us - self._since_us < c.trigger_time_us:
            return None
        self._since_us = None
        return (f"Crash: Disarming: AngErr={math.degrees(angle_error):.0f}>"
                f"{math.degrees(c.angle_error_max):.0f}, Accel={accel:.1f}<{c.accel_max:.1f}")
