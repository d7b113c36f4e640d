"""Mixer: round trip against the paper's forward model (eqs 38/41) and saturation priority."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from firmware_emul.control.airframe import Airframe
from firmware_emul.control.gains import from_ardupilot, to_ardupilot
from firmware_emul.control.mixer import Mixer, MixerGains
from sitl.frames import frd_to_flu
from sitl.physics.params import PAPER

MIXER = Mixer()
W_MAX = 35.0
S_MIN = (0.15 * W_MAX) ** 2
S_MAX = W_MAX**2


def paper_forward_frd(speeds):
    """Eqs (38) and (41) with sitl.physics.params.PAPER, torques turned from BF (FLU) to FRD."""
    s1, s2, s3, s4 = (w * w for w in speeds)
    p = PAPER
    thrust = p.b * (s1 + s2 + s3 + s4)  # eq (38)
    tau_bf = (p.l * p.b * (s4 - s2), p.l * p.b * (s3 - s1), p.d * (s2 + s4 - s1 - s3))  # (41)
    return thrust, frd_to_flu(tau_bf)


def test_airframe_defaults_match_paper():
    af = Airframe()
    assert (af.mass, af.arm_length, af.thrust_coeff, af.drag_coeff) == (
        PAPER.m, PAPER.l, PAPER.b, PAPER.d)
    assert (af.ixx, af.iyy, af.izz) == (PAPER.Ix, PAPER.Iy, PAPER.Iz)


def test_hover_gives_paper_hover_speed():
    out = MIXER.mix(PAPER.m * PAPER.g, 0.0, 0.0, 0.0)
    for w in out.speeds:
        assert w == pytest.approx(PAPER.hover_rotor_speed, rel=1e-12)  # 22.157 rad/s (E4)
    assert out.motors[0] == pytest.approx(22.157 / 35.0, abs=1e-4)
    assert not any(out.limit_rpy) and not out.limit_thrust_up and not out.limit_thrust_down


@settings(max_examples=200, deadline=None)
@given(
    s=st.tuples(*[st.floats(S_MIN + 1.0, S_MAX - 1.0) for _ in range(4)]),
)
def test_round_trip_within_authority(s):
    # demands produced by feasible speeds are within authority: the mixer must invert exactly
    speeds = tuple(math.sqrt(x) for x in s)
    thrust, (tx, ty, tz) = paper_forward_frd(speeds)
    out = MIXER.mix(thrust, tx, ty, tz)
    assert not (out.limit_roll or out.limit_pitch or out.limit_yaw)
    assert not (out.limit_thrust_up or out.limit_thrust_down)
    for w, w_ref in zip(out.speeds, speeds):
        assert w == pytest.approx(w_ref, rel=1e-9, abs=1e-9)
    thrust2, tau2 = paper_forward_frd(out.speeds)
    assert thrust2 == pytest.approx(thrust, rel=1e-9)
    for a, b in zip(tau2, (tx, ty, tz)):
        assert a == pytest.approx(b, abs=1e-9)
    assert MIXER.forward(out.speeds) == pytest.approx((thrust, tx, ty, tz), abs=1e-9)
    assert all(u == pytest.approx(w / W_MAX) for u, w in zip(out.motors, out.speeds))


def test_frd_sign_conventions():
    hover = PAPER.m * PAPER.g
    w1, w2, w3, w4 = MIXER.mix(hover, 0.5, 0.0, 0.0).speeds  # roll right (FRD +x)
    assert w4 > w2 and w1 == pytest.approx(w3)  # left rotor pushes harder
    w1, w2, w3, w4 = MIXER.mix(hover, 0.0, 0.5, 0.0).speeds  # pitch nose up (FRD +y)
    assert w1 > w3 and w2 == pytest.approx(w4)  # front rotor pushes harder
    w1, w2, w3, w4 = MIXER.mix(hover, 0.0, 0.0, 0.3).speeds  # yaw right (FRD +z, down)
    # FRD +z is BF -z: rotors 1, 3 (CCW seen from above) speed up, eq (41)
    assert w1 > w2 and w3 > w4


def test_yaw_reduced_first_roll_pitch_kept():
    hover = PAPER.m * PAPER.g
    out = MIXER.mix(hover, 2.0, -1.5, 5.0)  # huge yaw demand
    thrust, tx, ty, tz = MIXER.forward(out.speeds)
    assert out.limit_yaw and not out.limit_roll and not out.limit_pitch
    assert tx == pytest.approx(2.0, abs=1e-9) and ty == pytest.approx(-1.5, abs=1e-9)
    assert 0.0 < tz < 5.0
    assert thrust == pytest.approx(hover, rel=1e-9)  # room for collective remained
    assert min(out.speeds) == pytest.approx(0.15 * W_MAX) or max(out.speeds) == pytest.approx(
        W_MAX)


def test_collective_shifted_before_roll_pitch():
    out = MIXER.mix(54.0, 1.5, 0.0, 0.0)  # near-max thrust plus a roll torque
    thrust, tx, ty, tz = MIXER.forward(out.speeds)
    assert out.limit_thrust_up and not out.limit_roll and not out.limit_thrust_down
    assert tx == pytest.approx(1.5, abs=1e-9) and tz == pytest.approx(0.0, abs=1e-9)
    assert thrust < 54.0
    assert max(out.speeds) == pytest.approx(W_MAX)
    out = MIXER.mix(0.5, 0.0, 0.8, 0.0)  # below idle thrust with a pitch torque
    thrust, tx, ty, tz = MIXER.forward(out.speeds)
    assert out.limit_thrust_down and not out.limit_pitch
    assert ty == pytest.approx(0.8, abs=1e-9)
    assert min(out.speeds) == pytest.approx(0.15 * W_MAX)


def test_roll_pitch_scaled_last_keeping_direction():
    hover = PAPER.m * PAPER.g
    out = MIXER.mix(hover, 8.0, 4.0, 1.0)  # beyond the span available to roll and pitch
    thrust, tx, ty, tz = MIXER.forward(out.speeds)
    assert out.limit_roll and out.limit_pitch and out.limit_yaw
    assert tz == pytest.approx(0.0, abs=1e-9)
    assert ty / tx == pytest.approx(0.5, rel=1e-9)  # direction kept
    span_torque = PAPER.l * PAPER.b * (S_MAX - S_MIN)  # the most roll torque possible
    assert tx == pytest.approx(span_torque, rel=1e-9)
    for w in out.speeds:
        assert 0.15 * W_MAX - 1e-9 <= w <= W_MAX + 1e-9


def test_commands_always_in_range():
    for thrust in (-10.0, 0.0, 20.0, 80.0):
        for tau in (-9.0, 0.0, 9.0):
            out = MIXER.mix(thrust, tau, -tau, tau)
            assert all(0.15 - 1e-12 <= u <= 1.0 + 1e-12 for u in out.motors)


def test_bad_input_rejected():
    with pytest.raises(ValueError, match="thrust"):
        MIXER.mix(float("nan"), 0.0, 0.0, 0.0)
    with pytest.raises(ValueError, match="tz"):
        MIXER.mix(20.0, 0.0, 0.0, float("inf"))
    with pytest.raises(ValueError, match="MOT_SPIN_MIN"):
        MixerGains(mot_spin_min=1.0)
    with pytest.raises(ValueError, match="mass"):
        Airframe(mass=float("nan"))


def test_ardupilot_names_round_trip():
    gains = from_ardupilot(MixerGains, {"MOT_SPIN_MIN": 0.1, "OTHER_PARAM": 3.0})
    assert gains.mot_spin_min == 0.1 and gains.mot_spin_max == 1.0
    assert to_ardupilot(gains) == {"MOT_SPIN_MIN": 0.1, "MOT_SPIN_MAX": 1.0}
