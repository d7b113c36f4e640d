"""PID unit tests, controller structure tests, and the attitude loop closed on the paper's
dynamics (truth feedback, 0.04 s motor lag)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import pytest

from firmware_emul.control.altitude import AltitudeController, AltitudeGains
from firmware_emul.control.attitude import AttitudeController, AttitudeGains, AttitudeTarget
from firmware_emul.control.gains import ardupilot_names, from_ardupilot, to_ardupilot
from firmware_emul.control.mixer import Mixer
from firmware_emul.control.pid import Pid, PidGains, lowpass_alpha
from firmware_emul.control.position import (
    PositionController,
    PositionGains,
    ShapedTarget,
    sqrt_controller,
    stopping_distance,
)
from sitl.frames import euler_paper_to_ned, rates_paper_to_frd
from sitl.physics.dynamics import make_model

DT = 0.002


def test_pid_proportional():
    pid = Pid(PidGains(p=2.0))
    assert pid.update(1.5, 0.5, DT) == pytest.approx(2.0)
    assert pid.p_term == pytest.approx(2.0) and pid.integrator == 0.0


def test_pid_integrator_and_imax():
    pid = Pid(PidGains(i=10.0, imax=0.5))
    out = [pid.update(1.0, 0.0, DT) for _ in range(10)]
    assert out[0] == pytest.approx(10.0 * 1.0 * DT)
    assert out[9] == pytest.approx(10 * 10.0 * DT)
    for _ in range(100):
        pid.update(1.0, 0.0, DT)
    assert pid.integrator == pytest.approx(0.5)  # clamped at IMAX
    pid.reset()
    assert pid.integrator == 0.0


def test_pid_integrator_frozen_when_limited_but_may_shrink():
    pid = Pid(PidGains(i=10.0))
    pid.update(1.0, 0.0, DT)
    held = pid.integrator
    pid.update(1.0, 0.0, DT, limit=True)
    assert pid.integrator == held  # growth blocked
    pid.update(-1.0, 0.0, DT, limit=True)
    assert pid.integrator == pytest.approx(held - 10.0 * DT)  # unwinding allowed


def test_pid_derivative_on_measurement_has_no_kick():
    pid = Pid(PidGains(d=0.1))
    pid.update(0.0, 0.0, DT)
    assert pid.update(5.0, 0.0, DT) == 0.0  # target step: no derivative kick
    assert pid.update(5.0, 0.01, DT) == pytest.approx(-0.1 * 0.01 / DT)


def test_pid_derivative_on_error():
    pid = Pid(PidGains(d=0.1, d_on_measurement=False))
    pid.update(0.0, 0.0, DT)
    assert pid.update(1.0, 0.0, DT) == pytest.approx(0.1 * 1.0 / DT)


def test_pid_derivative_filter_is_first_order_lowpass():
    f_c = 20.0
    pid = Pid(PidGains(d=1.0, fltd=f_c))
    pid.update(0.0, 0.0, DT)
    a = lowpass_alpha(f_c, DT)
    assert a == pytest.approx(DT / (DT + 1.0 / (2 * math.pi * f_c)))
    # measurement ramp at -1 unit/s: raw derivative +1; filtered output approaches it
    outs = [pid.update(0.0, -(k + 1) * DT, DT) for k in range(200)]
    assert outs[0] == pytest.approx(a)
    assert outs[1] == pytest.approx(a + a * (1 - a))
    assert outs[-1] == pytest.approx(1.0, rel=1e-6)


def test_pid_error_filter_and_output_limit():
    pid = Pid(PidGains(p=1.0, flte=10.0, out_max=0.3))
    assert pid.update(1.0, 0.0, DT) == pytest.approx(0.3)  # first sample: unfiltered, limited
    pid = Pid(PidGains(p=1.0, flte=10.0))
    pid.update(0.0, 0.0, DT)
    assert pid.update(1.0, 0.0, DT) == pytest.approx(lowpass_alpha(10.0, DT))


def test_pid_angle_wrap():
    pid = Pid(PidGains(p=1.0, d=0.01), angle_wrap=True)
    pid.update(math.pi - 0.01, -math.pi + 0.01, DT)
    assert pid.p_term == pytest.approx(-0.02)
    pid.update(math.pi - 0.01, math.pi - 0.005, DT)  # measurement crossed +-pi: small change
    assert abs(pid.d_term) < 0.01 * 0.02 / DT


def test_pid_deterministic():
    def run():
        pid = Pid(PidGains(p=1.2, i=0.7, d=0.05, fltd=15.0, flte=30.0, imax=0.2))
        return [pid.update(math.sin(0.01 * k), math.cos(0.013 * k), DT) for k in range(500)]

    assert run() == run()


def test_pid_bad_input():
    with pytest.raises(ValueError, match="target"):
        Pid(PidGains(p=1.0)).update(float("nan"), 0.0, DT)
    with pytest.raises(ValueError, match="dt"):
        Pid(PidGains(p=1.0)).update(0.0, 0.0, 0.0)
    with pytest.raises(ValueError, match="PidGains.p"):
        PidGains(p=-1.0)
    with pytest.raises(ValueError, match="imax"):
        PidGains(imax=float("nan"))


# --- attitude controller -------------------------------------------------------------------

@dataclass
class Truth:
    """The attitude state record the controller reads, filled from the true state."""

    roll: float = 0.0
    pitch: float = 0.0
    yaw: float = 0.0
    rates: tuple[float, float, float] = (0.0, 0.0, 0.0)


def test_cascade_signs_and_rate_limit():
    ctl = AttitudeController()
    out = ctl.update(AttitudeTarget(0.2, -0.1, 0.0), Truth(), DT)
    assert out.tx > 0.0 and out.ty < 0.0 and out.tz == 0.0
    assert out.rate_target[0] == pytest.approx(7.0 * 0.2)
    out = AttitudeController().update(AttitudeTarget(0.0, 0.0, 3.0), Truth(), DT)
    assert out.rate_target[2] == pytest.approx(math.radians(120.0))  # ATC_RATE_Y_MAX


def test_yaw_error_wrapped():
    ctl = AttitudeController()
    out = ctl.update(AttitudeTarget(0.0, 0.0, math.radians(179.0)),
                     Truth(yaw=math.radians(-179.0)), DT)
    assert out.rate_target[2] == pytest.approx(4.0 * math.radians(-2.0))
    assert out.tz < 0.0


def test_paper_structure_angle_pids():
    ctl = AttitudeController(AttitudeGains(structure="paper"))
    out = ctl.update(AttitudeTarget(0.1, 0.0, 0.0), Truth(), DT)
    assert out.tx == pytest.approx(0.025 * (80.0 * 0.1 + 2.0 * 0.1 * DT))


def test_attitude_gains_ardupilot_names():
    names = ardupilot_names(AttitudeGains)
    assert names["ATC_RAT_RLL_FLTD"] == "atc_rat_rll_fltd"
    assert names["ATC_ANG_YAW_P"] == "atc_ang_yaw_p"
    gains = from_ardupilot(AttitudeGains, {"ATC_RATE_Y_MAX": 90.0, "ATC_RAT_PIT_P": 20.0})
    assert gains.atc_rate_y_max == pytest.approx(math.radians(90.0))
    assert gains.atc_rat_pit_p == 20.0
    assert to_ardupilot(gains)["ATC_RATE_Y_MAX"] == pytest.approx(90.0)
    with pytest.raises(ValueError, match="structure"):
        AttitudeGains(structure="lqr")
    with pytest.raises(ValueError, match="roll"):
        AttitudeController().update(AttitudeTarget(float("nan"), 0.0, 0.0), Truth(), DT)


def fly_step(gains, target, seconds, motor_tau=0.04):
    """The attitude loop at 500 Hz on the paper dynamics at 1 kHz, truth feedback, a
    first-order motor lag, thrust m g / (cos roll cos pitch). Returns [(t, roll, pitch, yaw)]."""
    model = make_model("paper")
    state = model.initial_state(position=(0.0, 0.0, 10.0), euler=(0.0, 0.0, 0.0))
    ctl, mixer = AttitudeController(gains), Mixer()
    hover = math.sqrt(2.3 * 9.81 / (4 * 0.01149))
    speeds = [hover] * 4
    speed_cmd = list(speeds)
    lag = 1.0 - math.exp(-0.001 / motor_tau)  # exact first-order lag over 1 ms
    limit = (False, False, False)
    truth = Truth()
    trace = []
    for k in range(int(round(seconds * 1000))):
        if k % 2 == 0:
            o = model.outputs(state)
            truth.roll, truth.pitch, truth.yaw = euler_paper_to_ned(o[6], o[7], o[8])
            truth.rates = rates_paper_to_frd(o[9], o[10], o[11])
            torque = ctl.update(target, truth, DT, limit)
            thrust = 2.3 * 9.81 / max(0.5, math.cos(truth.roll) * math.cos(truth.pitch))
            mixed = mixer.mix(thrust, torque.tx, torque.ty, torque.tz)
            limit = mixed.limit_rpy
            speed_cmd = [u * 35.0 for u in mixed.motors]
            trace.append((k * 0.001, truth.roll, truth.pitch, truth.yaw))
        speeds = [w + lag * (c - w) for w, c in zip(speeds, speed_cmd)]
        state = model.step(state, tuple(speeds), 0.001)
    return trace


def step_figures(trace, axis, step):
    """Rise time 10-90 % [s], overshoot [%], steady error over the last 0.5 s [deg], settling
    time into a 2 % band [s], and the largest excursion of the other two angles [deg]."""
    ts = [row[0] for row in trace]
    ys = [row[1 + axis] for row in trace]
    t10 = next(t for t, y in zip(ts, ys) if y >= 0.1 * step)
    t90 = next(t for t, y in zip(ts, ys) if y >= 0.9 * step)
    overshoot = 100.0 * (max(ys) - step) / step
    steady = max(abs(y - step) for t, y in zip(ts, ys) if t >= ts[-1] - 0.5)
    settle = max((t for t, y in zip(ts, ys) if abs(y - step) > 0.02 * step), default=0.0)
    cross = max(abs(row[1 + a]) for row in trace for a in range(3) if a != axis)
    return t90 - t10, overshoot, math.degrees(steady), settle, math.degrees(cross)


@pytest.mark.parametrize("structure", ["cascade", "paper"])
@pytest.mark.parametrize("axis", [0, 1])
def test_closed_loop_15deg_roll_pitch_step(structure, axis):
    step = math.radians(15.0)
    angles = [0.0, 0.0, 0.0]
    angles[axis] = step
    trace = fly_step(AttitudeGains(structure=structure), AttitudeTarget(*angles), 3.0)
    rise, overshoot, steady, settle, cross = step_figures(trace, axis, step)
    print(f"{structure} axis {axis}: rise {rise:.3f} s, overshoot {overshoot:.2f} %, "
          f"steady {steady:.3f} deg, settle {settle:.3f} s, cross-axis {cross:.3f} deg")
    assert rise <= 0.3
    assert overshoot <= 10.0
    assert steady <= 0.5
    assert cross <= 1.0


@pytest.mark.parametrize("structure", ["cascade", "paper"])
def test_closed_loop_90deg_yaw_step(structure):
    step = math.radians(90.0)
    trace = fly_step(AttitudeGains(structure=structure), AttitudeTarget(0.0, 0.0, step), 3.0)
    rise, overshoot, steady, settle, cross = step_figures(trace, 2, step)
    print(f"{structure} yaw: rise {rise:.3f} s, overshoot {overshoot:.2f} %, "
          f"steady {steady:.3f} deg, settle {settle:.3f} s, cross-axis {cross:.3f} deg")
    assert settle <= 2.0
    assert overshoot <= 10.0
    assert steady <= 1.0
    assert cross <= 1.0


# --- altitude and position controllers ----------------------------------------------------


def test_altitude_hover_feed_forward_and_tilt_compensation():
    ctl = AltitudeController()
    out = ctl.update(10.0, 10.0, 0.0, 0.0, 0.0, 0.0, 0.02)
    assert out.thrust == pytest.approx(2.3 * 9.81)
    out = AltitudeController().update(10.0, 10.0, 0.0, 0.0, math.radians(30.0), 0.0, 0.02)
    assert out.thrust == pytest.approx(2.3 * 9.81 / math.cos(math.radians(30.0)))
    out = AltitudeController().update(10.0, 10.0, 0.0, 0.0, math.radians(80.0), 0.0, 0.02)
    assert out.thrust == pytest.approx(2.3 * 9.81 / 0.5)  # boost limited
    out = AltitudeController().update(100.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.02)
    assert out.climb_target == pytest.approx(2.5)  # PILOT_SPEED_UP
    assert out.accel_target == pytest.approx(2.5)  # PILOT_ACCEL_Z


def test_altitude_closed_loop_with_mass_error():
    # point mass 2.6 kg (the controller assumes 2.3 kg), thrust through a 0.04 s lag, 50 Hz
    ctl = AltitudeController()
    dt, mass, h, v, thrust, lag = 0.02, 2.6, 0.0, 0.0, 2.3 * 9.81, 1.0 - math.exp(-0.02 / 0.08)
    accel, peak_climb = 0.0, 0.0
    for _ in range(int(20.0 / dt)):
        demand = ctl.update(10.0, h, v, accel, 0.0, 0.0, dt)
        thrust += lag * (demand.thrust - thrust)  # thrust ~ w^2: twice the speed lag's rate
        accel = thrust / mass - 9.81
        v += accel * dt
        h += v * dt
        peak_climb = max(peak_climb, v)
    assert h == pytest.approx(10.0, abs=0.05)
    assert abs(v) < 0.02
    assert peak_climb <= 2.5 + 0.1
    climb = AltitudeController().update_climb(-5.0, 0.0, 0.0, 0.0, 0.0, dt)
    assert climb.climb_target == pytest.approx(-2.5)  # PILOT_SPEED_DN (0 = PILOT_SPEED_UP)


def test_altitude_climb_feed_forward():
    # on target, the feed-forward alone sets the climb target; the error adds PSC_POSZ_P e
    out = AltitudeController().update(10.0, 10.0, 0.0, 0.0, 0.0, 0.0, 0.02, climb_ff=0.8)
    assert out.climb_target == pytest.approx(0.8)
    out = AltitudeController().update(10.2, 10.0, 0.0, 0.0, 0.0, 0.0, 0.02, climb_ff=-0.5)
    assert out.climb_target == pytest.approx(-0.3)
    with pytest.raises(ValueError, match="feed-forward"):
        AltitudeController().update(10.0, 10.0, 0.0, 0.0, 0.0, 0.0, 0.02, climb_ff=math.nan)


def test_position_lean_signs_with_yaw():
    ctl = PositionController()
    out = ctl.update((10.0, 0.0), (0.0, 0.0), (0.0, 0.0), 0.0, 0.02)  # target north, facing N
    assert out.pitch < 0.0 and out.roll == pytest.approx(0.0)  # nose down
    out = PositionController().update((0.0, 10.0), (0.0, 0.0), (0.0, 0.0), 0.0, 0.02)
    assert out.roll > 0.0 and out.pitch == pytest.approx(0.0)  # east is right: roll right
    out = PositionController().update((0.0, 10.0), (0.0, 0.0), (0.0, 0.0), math.pi / 2, 0.02)
    assert out.pitch < 0.0 and abs(out.roll) < 1e-12  # facing east: east is forward
    out = PositionController().update((1000.0, 0.0), (0.0, 0.0), (-20.0, 0.0), 0.0, 0.02)
    assert out.limited and out.pitch == pytest.approx(-math.radians(30.0))  # ANGLE_MAX
    assert out.velocity_target == pytest.approx((5.0, 0.0))  # WPNAV_SPEED


def test_position_closed_loop_point_mass():
    # lean angles act at once: a_fwd = -g tan(pitch), a_right = g tan(roll) / cos(pitch)
    ctl = PositionController()
    dt, yaw = 0.02, math.radians(30.0)
    p, v, top_speed = [0.0, 0.0], [0.0, 0.0], 0.0
    for _ in range(int(30.0 / dt)):
        out = ctl.update((20.0, -15.0), tuple(p), tuple(v), yaw, dt)
        a_fwd = -9.81 * math.tan(out.pitch)
        a_right = 9.81 * math.tan(out.roll) / math.cos(out.pitch)
        a_n = a_fwd * math.cos(yaw) - a_right * math.sin(yaw)
        a_e = a_fwd * math.sin(yaw) + a_right * math.cos(yaw)
        v = [v[0] + a_n * dt, v[1] + a_e * dt]
        p = [p[0] + v[0] * dt, p[1] + v[1] * dt]
        top_speed = max(top_speed, math.hypot(*v))
    assert p == pytest.approx([20.0, -15.0], abs=0.05)
    assert top_speed <= 5.0 * 1.1, top_speed
    with pytest.raises(ValueError, match="ANGLE_MAX"):
        PositionGains(angle_max=2.0)
    with pytest.raises(ValueError, match="finite"):
        ctl.update((float("nan"), 0.0), (0.0, 0.0), (0.0, 0.0), 0.0, dt)
    assert AltitudeGains().pilot_speed_up == pytest.approx(2.5)


def test_sqrt_controller_is_linear_near_and_a_braking_curve_far():
    p, accel = 1.0, 2.5
    joint = accel / (p * p)
    assert sqrt_controller(0.5, p, accel) == pytest.approx(0.5)
    assert sqrt_controller(joint, p, accel) == pytest.approx(joint * p)
    assert sqrt_controller(joint + 1e-6, p, accel) == pytest.approx(joint * p, rel=1e-5)
    assert sqrt_controller(20.0, p, accel) == pytest.approx(math.sqrt(2.0 * 2.5 * 18.75))
    assert sqrt_controller(3.0, p, 0.0) == pytest.approx(3.0)  # no limit: P alone


def test_shaped_target_reaches_a_20_m_point_within_its_limits():
    gains, dt = PositionGains(), 0.02
    target = ShapedTarget()
    target.reset((0.0, 0.0), (0.0, 0.0))
    farthest = top_speed = top_accel = top_jerk = 0.0
    previous = target.accel
    at_10_s = (0.0, 0.0)
    for i in range(int(15.0 / dt)):
        target.step((20.0, 0.0), gains, dt)
        farthest = max(farthest, target.position[0])
        top_speed = max(top_speed, math.hypot(*target.velocity))
        top_accel = max(top_accel, math.hypot(*target.accel))
        top_jerk = max(top_jerk, math.dist(target.accel, previous) / dt)
        previous = target.accel
        if i == int(10.0 / dt) - 1:
            at_10_s = target.position
        assert target.position[1] == 0.0  # along the leg only
    assert farthest <= 20.0 + 1e-9  # never past the point
    assert top_speed <= gains.wpnav_speed + 1e-9 and top_speed > 0.9 * gains.wpnav_speed
    assert top_accel <= gains.wpnav_accel + 1e-9
    assert top_jerk <= gains.psc_jerk_xy + 1e-6
    assert at_10_s[0] == pytest.approx(20.0, abs=0.1)
    assert target.position == (20.0, 0.0) and target.velocity == (0.0, 0.0)


def test_shaped_target_brakes_to_its_stopping_point():
    gains, dt = PositionGains(), 0.02
    target = ShapedTarget()
    target.reset((0.0, 0.0), (0.0, 5.0))  # 5 m/s east
    stop = stopping_distance(5.0, gains)
    assert stop == pytest.approx(25.0 / 5.0 + 5.0 * 0.5)  # v^2 / 2a + v a / j
    farthest = 0.0
    for _ in range(int(15.0 / dt)):
        target.step((0.0, stop), gains, dt)
        farthest = max(farthest, target.position[1])
    assert farthest <= stop + 0.01
    assert target.position[1] == pytest.approx(stop, abs=0.01)


def test_position_loop_flies_the_shaped_target_without_passing_the_point():
    # a point mass whose acceleration follows the lean angles' with a 0.15 s lag (the
    # attitude loop): the fed-forward target's velocity and acceleration carry it to 20 m
    # north without passing the point; a target step without the shaping passes it.
    dt, lag = 0.02, 0.15

    def fly(shaped: bool) -> tuple[float, float]:
        ctl, target = PositionController(), ShapedTarget()
        target.reset((0.0, 0.0), (0.0, 0.0))
        p, v, a, farthest = [0.0, 0.0], [0.0, 0.0], [0.0, 0.0], 0.0
        for _ in range(int(15.0 / dt)):
            if shaped:
                target.step((20.0, 0.0), ctl.gains, dt)
                out = ctl.update(target.position, tuple(p), tuple(v), 0.0, dt,
                                 target.velocity, target.accel)
            else:
                out = ctl.update((20.0, 0.0), tuple(p), tuple(v), 0.0, dt)
            a_n, a_e = -9.81 * math.tan(out.pitch), 9.81 * math.tan(out.roll) / math.cos(
                out.pitch)
            a = [a[0] + (a_n - a[0]) * dt / lag, a[1] + (a_e - a[1]) * dt / lag]
            v = [v[0] + a[0] * dt, v[1] + a[1] * dt]
            p = [p[0] + v[0] * dt, p[1] + v[1] * dt]
            farthest = max(farthest, p[0])
        return farthest - 20.0, math.hypot(p[0] - 20.0, p[1])

    past, end = fly(shaped=True)
    assert past < 0.1 and end < 0.05, (past, end)
    past_unshaped, _ = fly(shaped=False)
    assert past_unshaped > 0.3, past_unshaped
