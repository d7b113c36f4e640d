"""Plus-configuration mixer: thrust and FRD torque demands -> four normalised motor commands.

Rotor order of the paper: 1 front, 2 right, 3 back, 4 left. The paper's forward model, in
its body frame BF = FLU, with s_i = w_i^2:
    T     = b (s1 + s2 + s3 + s4)                         eq (38)
    tau_x = l b (s4 - s2)                                 eq (41)
    tau_y = l b (s3 - s1)
    tau_z = d (s2 + s4 - s1 - s3)
and its inverse, which this mixer computes:
    s1 = T/4b - tau_y/2lb - tau_z/4d       s2 = T/4b - tau_x/2lb + tau_z/4d
    s3 = T/4b + tau_y/2lb - tau_z/4d       s4 = T/4b + tau_x/2lb + tau_z/4d
Torque demands arrive in FRD and are turned to BF with the sitl.frames convention
tau_BF = (tx, -ty, -tz).

Saturation (each s_i must lie in [w_idle^2, w_max^2]) keeps roll and pitch before yaw, and
collective before yaw (yaw gives way first):
  1. if the roll/pitch part alone spans more than the available range, it is scaled down
     to fit, keeping the torque's direction (roll and pitch limited), and yaw is dropped;
  2. the yaw part is reduced to the largest fraction that fits around the demanded
     collective; when no fraction fits there (roll/pitch need the collective moved), to the
     largest fraction whose span still fits (yaw limited);
  3. the collective is shifted into the range that remains (thrust limited up or down).
Speeds are then w_i = sqrt(s_i) and commands u_i = w_i / w_max (the world's motors are linear
in speed).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

from firmware_emul.control.airframe import DEFAULT_AIRFRAME, Airframe
from firmware_emul.control.gains import ap, check_gains

Quad4 = tuple[float, float, float, float]


@dataclass(frozen=True)
class MixerGains:
    """Mixer settings.

    Attributes:
        mot_spin_min: lowest command while flying, as a fraction of max rotor speed (ArduPilot
            MOT_SPIN_MIN; here commands are linear in speed) (default 0.15)
        mot_spin_max: highest command, fraction of max rotor speed (MOT_SPIN_MAX) (default 1.0)
    """

    mot_spin_min: float = ap(0.15, "MOT_SPIN_MIN")
    mot_spin_max: float = ap(1.0, "MOT_SPIN_MAX")

    def __post_init__(self) -> None:
        check_gains(self)
        if not 0.0 <= self.mot_spin_min < self.mot_spin_max <= 1.0:
            raise ValueError(
                f"need 0 <= MOT_SPIN_MIN < MOT_SPIN_MAX <= 1, got {self.mot_spin_min!r}, "
                f"{self.mot_spin_max!r}"
            )


# A named tuple: built every tick, where a frozen dataclass costs about 1-2 us more.
class MixerOutput(NamedTuple):
    """The mixer's result.

    Attributes:
        motors: normalised commands u1..u4 in [0, 1] (paper rotor order)
        speeds: rotor speed targets w1..w4 [rad/s]
        limit_roll, limit_pitch, limit_yaw: the axis' torque was not delivered in full
        limit_thrust_up, limit_thrust_down: the collective was lowered / raised from the
            demand (for the altitude loop's anti-windup)
    """

    motors: Quad4
    speeds: Quad4
    limit_roll: bool
    limit_pitch: bool
    limit_yaw: bool
    limit_thrust_up: bool
    limit_thrust_down: bool

    @property
    def limit_rpy(self) -> tuple[bool, bool, bool]:
        """(roll, pitch, yaw) limit flags, the attitude controller's anti-windup input."""
        return (self.limit_roll, self.limit_pitch, self.limit_yaw)



class Mixer:
    """Inverse of eqs (38) and (41) with prioritised saturation. Stateless: ``mix`` is a pure
    function of its arguments and the constants.

    Args:
        airframe: b, d, l and max rotor speed.
        gains: idle and max command.
    """

    def __init__(self, airframe: Airframe = DEFAULT_AIRFRAME, gains: MixerGains | None = None):
        self.airframe = airframe
        self.gains = gains or MixerGains()
        w_max = airframe.max_rotor_speed
        self._w_max = w_max
        self._s_min = (self.gains.mot_spin_min * w_max) ** 2
        self._s_max = (self.gains.mot_spin_max * w_max) ** 2
        b, d, arm = airframe.thrust_coeff, airframe.drag_coeff, airframe.arm_length
        self._k_thrust = 1.0 / (4.0 * b)
        self._k_torque = 1.0 / (2.0 * arm * b)
        self._k_yaw = 1.0 / (4.0 * d)

    def mix(self, thrust: float, tx: float, ty: float, tz: float) -> MixerOutput:
        """Commands for total thrust ``thrust`` [N] and torque demands (tx, ty, tz) [N m] about
        the FRD body axes (the saturation steps of the module docstring)."""
        if not math.isfinite(thrust + tx + ty + tz):  # a NaN or inf in any of them
            for name, v in (("thrust", thrust), ("tx", tx), ("ty", ty), ("tz", tz)):
                if not math.isfinite(v):
                    raise ValueError(f"mixer input {name} must be finite, got {v!r}")
        # FRD -> BF (FLU), sitl.frames convention
        tau_x, tau_y, tau_z = tx, -ty, -tz
        coll = thrust * self._k_thrust  # T / 4b
        ax = tau_x * self._k_torque  # tau_x / 2lb
        ay = tau_y * self._k_torque  # tau_y / 2lb
        yw = tau_z * self._k_yaw  # tau_z / 4d
        s_min, s_max = self._s_min, self._s_max
        span = s_max - s_min
        limit_roll = limit_pitch = limit_yaw = False

        # 1. roll/pitch parts of s1..s4 are (-ay, -ax, ay, ax); their span 2 max(|ax|, |ay|)
        #    must fit, else both are scaled by one factor (the torque keeps its direction)
        rp_span = 2.0 * max(abs(ax), abs(ay))
        if rp_span > span:
            scale = span / rp_span
            limit_roll = ax != 0.0
            limit_pitch = ay != 0.0
            ax *= scale
            ay *= scale
            limit_yaw = yw != 0.0
            yw = 0.0
        # the inverse of eqs (38) and (41), rotor by rotor: s_i = T/4b + rp_i + ys_i
        rp = [-ay, -ax, ay, ax]  # roll/pitch part: -tau_y/2lb, -tau_x/2lb, +tau_y/2lb, +tau_x/2lb
        ys = [-yw, yw, -yw, yw]  # yaw part: -tau_z/4d for rotors 1 and 3, +tau_z/4d for 2, 4

        # 2. yaw gives way first: the largest fraction k of the yaw part that fits
        k = _yaw_fraction(rp, ys, s_min - coll, s_max - coll, span)
        limit_yaw = limit_yaw or (yw != 0.0 and k < 1.0)
        torque_parts = [rp_i + k * ys_i for rp_i, ys_i in zip(rp, ys)]

        # 3. then the collective is shifted into what remains
        lo = s_min - min(torque_parts)
        hi = s_max - max(torque_parts)
        limit_thrust_up = coll > hi
        limit_thrust_down = coll < lo
        coll = max(lo, min(hi, coll))

        # s_i within [w_idle^2, w_max^2] (against rounding), w_i = sqrt(s_i), u_i = w_i / w_max
        w1, w2, w3, w4 = [math.sqrt(max(s_min, min(s_max, coll + part)))
                          for part in torque_parts]
        w_max = self._w_max
        return MixerOutput(
            (w1 / w_max, w2 / w_max, w3 / w_max, w4 / w_max), (w1, w2, w3, w4), limit_roll,
            limit_pitch, limit_yaw, limit_thrust_up, limit_thrust_down,
        )

    def forward(self, speeds: Quad4) -> Quad4:
        """Thrust [N] and FRD torques [N m] that rotor speeds produce, eqs (38) and (41)
        turned to FRD: the mixer's model of the vehicle, for checks and tests."""
        af = self.airframe
        s1, s2, s3, s4 = [w * w for w in speeds]
        thrust = af.thrust_coeff * (s1 + s2 + s3 + s4)  # eq (38)
        tau_x = af.arm_length * af.thrust_coeff * (s4 - s2)  # eq (41)
        tau_y = af.arm_length * af.thrust_coeff * (s3 - s1)
        tau_z = af.drag_coeff * (s2 + s4 - s1 - s3)
        return (thrust, tau_x, -tau_y, -tau_z)


def _yaw_fraction(rp: list[float], ys: list[float], room_lo: float, room_hi: float,
                  span: float) -> float:
    """The fraction k in [0, 1] of the yaw parts ``ys`` kept (saturation step 2).

    Every rotor must fit, room_lo <= rp_i + k ys_i <= room_hi with room_lo = s_min - T/4b,
    room_hi = s_max - T/4b: each rotor bounds k from below and above, and the top of their
    common interval (at most 1) is taken. When the interval is empty the collective has to
    move anyway, and k is the largest fraction whose span still fits,
    max_i,j (rp_i - rp_j + k (ys_i - ys_j)) <= span (at least 0)."""
    k_lo, k_hi = 0.0, 1.0
    for yi, rpi in zip(ys, rp):
        lo = room_lo - rpi  # need lo <= k yi <= hi
        hi = room_hi - rpi
        if yi > 0.0:
            k_lo = max(k_lo, lo / yi)
            k_hi = min(k_hi, hi / yi)
        elif yi < 0.0:
            k_lo = max(k_lo, hi / yi)
            k_hi = min(k_hi, lo / yi)
        elif not lo <= 0.0 <= hi:
            k_lo, k_hi = 1.0, 0.0
    if k_lo <= k_hi:
        return k_hi
    k = 1.0
    for yi, rpi in zip(ys, rp):
        for yj, rpj in zip(ys, rp):
            dy = yi - yj
            if dy > 0.0:
                k = min(k, (span - (rpi - rpj)) / dy)
    return max(0.0, k)
