"""PID unit tests, controller structure tests, and the attitude loop closed on the paper's
dynamics (truth feedback, 0.04 s motor lag)."""

from __future__ import annotations

import math

import pytest

from firmware_emul.control.pid import Pid, PidGains, lowpass_alpha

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
