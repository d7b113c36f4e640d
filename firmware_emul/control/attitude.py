"""Attitude control: roll, pitch, yaw targets [rad, NED] -> torque demands [N m, FRD].

Two structures, selected by ``AttitudeGains.structure``:

``"cascade"`` (ArduPilot style, the default)
    Euler-rate target = ATC_ANG_*_P * (angle target - angle)   (yaw error wrapped to (-pi, pi],
    plus the yaw-rate feed-forward of the target), turned into body rates with the paper's
    P_B^S (eqs 12-13, the same 3-2-1 formulas in FRD/NED), each limited by ATC_RATE_*_MAX;
    then per body axis a rate PID (ATC_RAT_*) gives an angular acceleration [rad/s^2] and the
    torque is the inertia times it: tau = I * alpha (inertia feed-forward).

``"paper"`` (the paper's validation set-up, section 8)
    one PID per Euler angle (derivative on the measured angle), its output an angular
    acceleration [rad/s^2] times the axis' inertia.

Units of the gains: the rate PID maps rad/s of rate error to rad/s^2 (P [1/s], I [1/s^2],
D [-], IMAX [rad/s^2]); ArduPilot's rate PIDs output a normalised actuator instead, so the
names are ArduPilot's but the numbers are not interchangeable. The angle P is [1/s] as in
ArduPilot. ATC_RATE_*_MAX are deg/s in ArduPilot, rad/s here; 0 means "no limit" as there.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple, Protocol

from firmware_emul.control.airframe import DEFAULT_AIRFRAME, Airframe
from firmware_emul.control.gains import DEG, ap, check_gains
from firmware_emul.control.pid import Pid, PidGains
from sitl.frames import mat_vec, p_b_s, wrap_pi

Vec3 = tuple[float, float, float]
STRUCTURES = ("cascade", "paper")


class AttitudeState(Protocol):
    """What the controller reads from the attitude estimate (FRD/NED, rad and rad/s)."""

    @property
    def roll(self) -> float: ...

    @property
    def pitch(self) -> float: ...

    @property
    def yaw(self) -> float: ...

    @property
    def rates(self) -> Vec3: ...


# A named tuple: built every tick, where a frozen dataclass costs about 1-2 us more.
class AttitudeTarget(NamedTuple):
    """Attitude setpoint: roll, pitch, yaw [rad] (MAVLink's, FRD relative to NED) and a yaw
    rate feed-forward [rad/s] (a pilot's yaw stick; the caller also advances ``yaw``)."""

    roll: float
    pitch: float
    yaw: float
    yaw_rate: float = 0.0


# A named tuple: built every tick, where a frozen dataclass costs about 1-2 us more.
class TorqueDemand(NamedTuple):
    """The attitude loop's output: torques about the FRD body axes [N m] and the body-rate
    target it pursued (p, q, r) [rad/s] (the angle loop's output; in the paper structure,
    the rates the angle PIDs would reach: zero)."""

    tx: float
    ty: float
    tz: float
    rate_target: Vec3


@dataclass(frozen=True)
class AttitudeGains:
    """Attitude-loop tuning for the paper's vehicle with a 0.04 s motor lag (SI units; the
    ArduPilot name of each field is its upper-cased name; see the module docstring).

    structure: "cascade" or "paper".
    atc_ang_*_p: angle error [rad] -> rate target [rad/s], [1/s].
    atc_rate_*_max: body-rate target limit [rad/s] (ArduPilot deg/s), 0 = none.
    atc_rat_*_{p,i,d,imax,fltd}: rate PIDs, rad/s -> rad/s^2; FLTD in Hz.
    pap_*_{p,i,d,imax,fltd}: the paper structure's angle PIDs, rad -> rad/s^2 (no ArduPilot
    name).
    """

    structure: str = "cascade"
    atc_ang_rll_p: float = ap(7.0, "ATC_ANG_RLL_P")
    atc_ang_pit_p: float = ap(7.0, "ATC_ANG_PIT_P")
    atc_ang_yaw_p: float = ap(4.0, "ATC_ANG_YAW_P")
    atc_rate_r_max: float = ap(360.0 * DEG, "ATC_RATE_R_MAX", DEG)
    atc_rate_p_max: float = ap(360.0 * DEG, "ATC_RATE_P_MAX", DEG)
    atc_rate_y_max: float = ap(120.0 * DEG, "ATC_RATE_Y_MAX", DEG)
    atc_rat_rll_p: float = ap(25.0, "ATC_RAT_RLL_P")
    atc_rat_rll_i: float = ap(10.0, "ATC_RAT_RLL_I")
    atc_rat_rll_d: float = ap(0.4, "ATC_RAT_RLL_D")
    atc_rat_rll_imax: float = ap(20.0, "ATC_RAT_RLL_IMAX")
    atc_rat_rll_fltd: float = ap(20.0, "ATC_RAT_RLL_FLTD")
    atc_rat_pit_p: float = ap(25.0, "ATC_RAT_PIT_P")
    atc_rat_pit_i: float = ap(10.0, "ATC_RAT_PIT_I")
    atc_rat_pit_d: float = ap(0.4, "ATC_RAT_PIT_D")
    atc_rat_pit_imax: float = ap(20.0, "ATC_RAT_PIT_IMAX")
    atc_rat_pit_fltd: float = ap(20.0, "ATC_RAT_PIT_FLTD")
    atc_rat_yaw_p: float = ap(10.0, "ATC_RAT_YAW_P")
    atc_rat_yaw_i: float = ap(2.0, "ATC_RAT_YAW_I")
    atc_rat_yaw_d: float = ap(0.0, "ATC_RAT_YAW_D")
    atc_rat_yaw_imax: float = ap(10.0, "ATC_RAT_YAW_IMAX")
    atc_rat_yaw_fltd: float = ap(0.0, "ATC_RAT_YAW_FLTD")
    pap_rll_p: float = 80.0
    pap_rll_i: float = 2.0
    pap_rll_d: float = 16.0
    pap_rll_imax: float = 20.0
    pap_rll_fltd: float = 25.0
    pap_pit_p: float = 80.0
    pap_pit_i: float = 2.0
    pap_pit_d: float = 16.0
    pap_pit_imax: float = 20.0
    pap_pit_fltd: float = 25.0
    pap_yaw_p: float = 16.0
    pap_yaw_i: float = 0.2
    pap_yaw_d: float = 8.0
    pap_yaw_imax: float = 10.0
    pap_yaw_fltd: float = 10.0

    def __post_init__(self) -> None:
        if self.structure not in STRUCTURES:
            raise ValueError(
                f"attitude structure must be one of {STRUCTURES}, got {self.structure!r}"
            )
        check_gains(self)

    def pid(self, prefix: str) -> PidGains:
        """The PidGains of one loop, e.g. ``pid("atc_rat_rll")`` or ``pid("pap_yaw")``."""
        return PidGains(
            p=getattr(self, prefix + "_p"),
            i=getattr(self, prefix + "_i"),
            d=getattr(self, prefix + "_d"),
            imax=getattr(self, prefix + "_imax"),
            fltd=getattr(self, prefix + "_fltd"),
        )


class AttitudeController:
    """Attitude loop; call ``update`` at the loop rate (default 500 Hz).

    Args:
        gains: AttitudeGains (structure and gains).
        airframe: the inertias that turn angular accelerations into torques.
    """

    def __init__(
        self, gains: AttitudeGains | None = None, airframe: Airframe = DEFAULT_AIRFRAME
    ) -> None:
        self.gains = gains or AttitudeGains()
        self.airframe = airframe
        g = self.gains
        self._rate_pids = (Pid(g.pid("atc_rat_rll")), Pid(g.pid("atc_rat_pit")),
                           Pid(g.pid("atc_rat_yaw")))
        self._angle_pids = (Pid(g.pid("pap_rll")), Pid(g.pid("pap_pit")),
                            Pid(g.pid("pap_yaw"), angle_wrap=True))

    def reset(self) -> None:
        """Clear integrators and filters (on arming, mode change, landing)."""
        for pid in self._rate_pids + self._angle_pids:
            pid.reset()

    @property
    def active_pids(self) -> tuple[Pid, Pid, Pid]:
        """The PIDs in use (roll, pitch, yaw): the cascade's rate PIDs, or the paper
        structure's angle PIDs (for the onboard log)."""
        return self._angle_pids if self.gains.structure == "paper" else self._rate_pids

    def update(
        self,
        target: AttitudeTarget,
        state: AttitudeState,
        dt: float,
        limit: tuple[bool, bool, bool] = (False, False, False),
    ) -> TorqueDemand:
        """Torques that drive ``state`` to ``target`` over one step of dt [s]. ``limit`` is
        the mixer's (roll, pitch, yaw) saturation flags of the previous step."""
        if not math.isfinite(target.roll + target.pitch + target.yaw + target.yaw_rate):
            for name in ("roll", "pitch", "yaw", "yaw_rate"):
                v = getattr(target, name)
                if not math.isfinite(v):
                    raise ValueError(f"attitude target {name} must be finite, got {v!r}")
        if self.gains.structure == "paper":
            return self._update_paper(target, state, dt, limit)
        g = self.gains
        roll, pitch = state.roll, state.pitch
        e_roll = target.roll - roll
        e_pitch = target.pitch - pitch
        e_yaw = wrap_pi(target.yaw - state.yaw)
        d_roll = g.atc_ang_rll_p * e_roll  # Euler-rate targets [rad/s]
        d_pitch = g.atc_ang_pit_p * e_pitch
        d_yaw = g.atc_ang_yaw_p * e_yaw + target.yaw_rate
        # body-rate targets Omega = P_B^S dTheta/dt, eq (13), each limited to ATC_RATE_*_MAX
        p, q, r = mat_vec(p_b_s(roll, pitch), (d_roll, d_pitch, d_yaw))
        rate_target = (_limit(p, g.atc_rate_r_max), _limit(q, g.atc_rate_p_max),
                       _limit(r, g.atc_rate_y_max))
        return self.update_rates(rate_target, state.rates, dt, limit)

    def update_rates(
        self,
        rate_target: Vec3,
        rates: Vec3,
        dt: float,
        limit: tuple[bool, bool, bool] = (False, False, False),
    ) -> TorqueDemand:
        """The rate loop alone (ACRO, or the cascade's inner loop): body-rate target and
        measured rates (p, q, r) [rad/s, FRD] -> torques [N m, FRD]."""
        t0, t1, t2 = rate_target
        m0, m1, m2 = rates
        if not math.isfinite((t0 + t1 + t2) + (m0 + m1 + m2)):  # a NaN or inf in any
            raise ValueError(f"rates must be finite: target={rate_target!r}, "
                             f"measured={rates!r}")
        af = self.airframe
        pr, pp, py = self._rate_pids
        lx, ly, lz = limit
        alpha_x = pr.update(t0, m0, dt, lx)
        alpha_y = pp.update(t1, m1, dt, ly)
        alpha_z = py.update(t2, m2, dt, lz)
        return TorqueDemand(af.ixx * alpha_x, af.iyy * alpha_y, af.izz * alpha_z,
                            (t0, t1, t2))

    def _update_paper(
        self, target: AttitudeTarget, state: AttitudeState, dt: float,
        limit: tuple[bool, bool, bool],
    ) -> TorqueDemand:
        af = self.airframe
        pr, pp, py = self._angle_pids
        alpha_x = pr.update(target.roll, state.roll, dt, limit[0])
        alpha_y = pp.update(target.pitch, state.pitch, dt, limit[1])
        alpha_z = py.update(target.yaw, state.yaw, dt, limit[2])
        return TorqueDemand(af.ixx * alpha_x, af.iyy * alpha_y, af.izz * alpha_z,
                            (0.0, 0.0, 0.0))


def _limit(rate: float, rate_max: float) -> float:
    """``rate`` limited to +-``rate_max`` (an ATC_RATE_*_MAX); a limit of 0 is no limit."""
    return max(-rate_max, min(rate_max, rate)) if rate_max > 0.0 else rate
