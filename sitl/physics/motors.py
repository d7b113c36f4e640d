"""Motors: normalised commands -> rotor speeds, with first-order lag and saturation.

Rotor order is the paper's 1..4: 1 front (+x), 2 right (-y), 3 back (-x), 4 left (+y) in the
body frame BF = FLU. Rotors 1 and 3 spin counter-clockwise seen from above (angular velocity
+z in FLU), rotors 2 and 4 clockwise (-z): the spin that makes eq (41)'s yaw torque
d (w2^2 + w4^2 - w1^2 - w3^2). Rotor speeds here are magnitudes [rad/s], always >= 0; the
direction of each rotor is ``SPIN_DIRECTION[i]``.

Command -> speed mapping (linear in speed):

    w_target = clamp(u, 0, 1) * max_speed_radps * min(voltage_ratio, 1)

so the paper's vehicle hovers at u = 22.157 / 35 = 0.633 on a full pack. The rotor follows
the target with a first-order lag of time constant tau, discretised exactly for the step:

    w <- w + alpha (w_target - w),   alpha = 1 - exp(-dt / tau)

With ``enabled=False`` the rotor speed equals the target at once (the pure printed model,
which takes rotor speeds as inputs).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

SPIN_DIRECTION: tuple[int, int, int, int] = (+1, -1, +1, -1)
"""Sign of each rotor's angular velocity along BF +z (FLU up): +1 counter-clockwise seen from
above (rotors 1 and 3), -1 clockwise (rotors 2 and 4)."""


@dataclass(frozen=True)
class MotorParams:
    """Parameters of the four identical motor-propeller units.

    Attributes:
        max_speed_radps: rotor speed at full command u = 1 on a full battery [rad/s];
            default 35.0 (thrust/weight 2.5 on the paper's vehicle: (35 / 22.157)^2).
        time_constant_s: first-order lag time constant of the rotor speed [s]; default 0.04.
    """

    max_speed_radps: float = 35.0
    time_constant_s: float = 0.04

    def __post_init__(self) -> None:
        if not (math.isfinite(self.max_speed_radps) and self.max_speed_radps > 0.0):
            raise ValueError(
                f"max_speed_radps must be finite and > 0, got {self.max_speed_radps!r}"
            )
        if not (math.isfinite(self.time_constant_s) and self.time_constant_s > 0.0):
            raise ValueError(
                f"time_constant_s must be finite and > 0, got {self.time_constant_s!r}"
            )


def _check_voltage_ratio(voltage_ratio: float) -> float:
    """The usable fraction of max speed: voltage_ratio clamped to at most 1."""
    if not (math.isfinite(voltage_ratio) and voltage_ratio >= 0.0):
        raise ValueError(f"voltage_ratio must be finite and >= 0, got {voltage_ratio!r}")
    return min(1.0, voltage_ratio)


class Motors:
    """The four motors of the vehicle.

    ``step`` is called once per physics step with the firmware's normalised commands.
    A NaN or infinite command is treated as 0 (motor stopped) and counted in
    ``bad_commands``; finite commands are clamped to [0, 1].
    """

    def __init__(self, params: MotorParams | None = None, enabled: bool = True) -> None:
        self.params = params if params is not None else MotorParams()
        self.enabled = enabled
        self.bad_commands = 0
        self._w1 = self._w2 = self._w3 = self._w4 = 0.0
        self._dt = -1.0
        self._alpha = 0.0

    @property
    def speeds(self) -> tuple[float, float, float, float]:
        """Current rotor speeds w1..w4 [rad/s], magnitudes (>= 0)."""
        return (self._w1, self._w2, self._w3, self._w4)

    def reset(self) -> None:
        """Stop all rotors and clear the bad-command counter."""
        self._w1 = self._w2 = self._w3 = self._w4 = 0.0
        self.bad_commands = 0

    def command_for_speed(self, speed_radps: float, voltage_ratio: float = 1.0) -> float:
        """The command u in [0, 1] whose target speed is ``speed_radps`` [rad/s] (the
        inverse of the mapping; speeds beyond the reachable range give 0 or 1)."""
        if not math.isfinite(speed_radps):
            raise ValueError(f"speed_radps must be finite, got {speed_radps!r}")
        ratio = _check_voltage_ratio(voltage_ratio)
        if ratio == 0.0:
            return 0.0 if speed_radps <= 0.0 else 1.0
        u = speed_radps / (self.params.max_speed_radps * ratio)
        return 0.0 if u < 0.0 else (1.0 if u > 1.0 else u)

    def _set_dt(self, dt: float) -> None:
        if not (math.isfinite(dt) and dt > 0.0):
            raise ValueError(f"dt must be finite and > 0 s, got {dt!r}")
        self._alpha = 1.0 - math.exp(-dt / self.params.time_constant_s)
        self._dt = dt

    def _target(self, u: float, w_max: float) -> float:
        if u != u or u == math.inf or u == -math.inf:
            self.bad_commands += 1
            return 0.0
        if u <= 0.0:
            return 0.0
        if u >= 1.0:
            return w_max
        return u * w_max

    def step(
        self,
        commands: tuple[float, float, float, float],
        dt: float,
        voltage_ratio: float = 1.0,
    ) -> tuple[float, float, float, float]:
        """Advance the rotors by dt [s] towards the speeds the commands ask for.

        Args:
            commands: normalised motor commands u1..u4 (rotor order 1..4).
            dt: step length [s], > 0.
            voltage_ratio: battery terminal voltage / full-pack voltage; scales the speed a
                full command reaches (a brushless motor's no-load speed is proportional to its
                supply voltage). Values above 1 are treated as 1.

        Returns:
            rotor speeds w1..w4 [rad/s], in [0, max_speed_radps].
        """
        if dt != self._dt:
            self._set_dt(dt)
        # Written for speed (every physics step): _check_voltage_ratio's test inline (it is
        # called only to raise), and commands inside (0, 1) mapped here, the rest (<= 0,
        # >= 1, NaN, infinities) by _target.
        ratio = voltage_ratio
        if not 0.0 <= ratio < math.inf:
            _check_voltage_ratio(ratio)
        w_max = self.params.max_speed_radps * (min(1.0, ratio))
        u1, u2, u3, u4 = commands[0], commands[1], commands[2], commands[3]
        t1 = u1 * w_max if 0.0 < u1 < 1.0 else self._target(u1, w_max)
        t2 = u2 * w_max if 0.0 < u2 < 1.0 else self._target(u2, w_max)
        t3 = u3 * w_max if 0.0 < u3 < 1.0 else self._target(u3, w_max)
        t4 = u4 * w_max if 0.0 < u4 < 1.0 else self._target(u4, w_max)
        if self.enabled:
            a = self._alpha
            w1, w2, w3, w4 = self._w1, self._w2, self._w3, self._w4
            w1 = w1 + a * (t1 - w1)
            w2 = w2 + a * (t2 - w2)
            w3 = w3 + a * (t3 - w3)
            w4 = w4 + a * (t4 - w4)
            top = self.params.max_speed_radps
            # The lag is a convex combination of values in [0, top]; the clamp guards rounding.
            w1 = 0.0 if w1 < 0.0 else (top if w1 > top else w1)
            w2 = 0.0 if w2 < 0.0 else (top if w2 > top else w2)
            w3 = 0.0 if w3 < 0.0 else (top if w3 > top else w3)
            w4 = 0.0 if w4 < 0.0 else (top if w4 > top else w4)
        else:
            w1, w2, w3, w4 = t1, t2, t3, t4
        self._w1, self._w2, self._w3, self._w4 = w1, w2, w3, w4
        return (w1, w2, w3, w4)
