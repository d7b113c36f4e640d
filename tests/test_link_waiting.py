"""How a link end waits: poll first only when the last wait was short (sitl/link/waiting.py),
over UDP with and without polling."""

from __future__ import annotations

import math
import threading

import pytest

from sitl.link.udp import UdpFirmwareLink, UdpPhysicsLink
from sitl.link.waiting import DEFAULT_SPIN_S, SpinPolicy
from sitl.samples import ActuatorFrame, ImuSample, SensorFrame

LOOPBACK = ("127.0.0.1", 0)


def test_a_wait_polls_first_only_after_a_wait_within_the_window() -> None:
    policy = SpinPolicy(0.001)
    assert policy.spin_end(10.0) == pytest.approx(10.001)  # nothing known yet: poll
    policy.waited(0.0004)
    assert policy.spin_end(20.0) == pytest.approx(20.001)
    policy.waited(0.002)  # a paced peer: the wait outlasted the window
    assert policy.spin_end(30.0) == 30.0  # sleep at once
    policy.waited(0.001)  # exactly the window still counts as short
    assert policy.spin_end(40.0) == pytest.approx(40.001)


def test_a_zero_window_never_polls() -> None:
    policy = SpinPolicy(0.0)
    policy.waited(0.0)
    assert policy.spin_end(5.0) == 5.0


@pytest.mark.parametrize("bad", [-0.001, math.nan, math.inf, "0.5", None])
def test_a_bad_window_is_refused_naming_the_value(bad) -> None:
    with pytest.raises(ValueError, match="spin_s"):
        SpinPolicy(bad)
    with pytest.raises(ValueError, match="spin_s"):
        UdpPhysicsLink(LOOPBACK, spin_s=bad)


def test_the_default_window_is_half_a_millisecond() -> None:
    assert DEFAULT_SPIN_S == 0.0005


def _frame(n: int) -> SensorFrame:
    imu = (ImuSample(n * 2000, (0.0, 0.0, 0.01 * n), (0.0, 0.0, -9.81), 25.0),)
    return SensorFrame(n, n * 2000, imu, None, None, None, None, None)


@pytest.mark.parametrize("spin_s", [0.0, DEFAULT_SPIN_S])
def test_lockstep_over_udp_polling_or_sleeping_gives_the_same_answers(spin_s: float) -> None:
    """Polling changes how an end waits, never what arrives: 200 frames answered in order,
    nothing lost or dropped, whether the ends poll or sleep at once. (A busy machine may
    delay an answer past the learnt re-send timeout: such a copy is only early, and the
    firmware counts it as late instead of handling it.)"""
    from sitl.link.codec import Hello

    physics = UdpPhysicsLink(LOOPBACK, spin_s=spin_s)
    firmware = UdpFirmwareLink(physics.address, spin_s=spin_s)
    hello = Hello(0, 1, 1000, 2000, 52.4, 16.95, 60.0, 0.0, 1)
    done: list[str] = []

    def serve() -> None:
        firmware.connect(timeout_s=5.0)
        done.append(firmware.serve(
            lambda f: ActuatorFrame(f.frame, (f.imu[0].gyro[2],) * 4, True), timeout_s=5.0))

    thread = threading.Thread(target=serve)
    thread.start()
    try:
        physics.connect(hello, timeout_s=5.0)
        answers = [physics.handle(_frame(n)) for n in range(1, 201)]
    finally:
        physics.close()
        thread.join(timeout=10.0)
        firmware.close()
    assert [a.frame for a in answers] == list(range(1, 201))
    assert [a.motors[0] for a in answers] == [0.01 * n for n in range(1, 201)]
    assert physics.stats.dropped == {} and firmware.stats.dropped == {}
    assert firmware.stats.late == physics.stats.resends  # every copy arrived, none handled
    assert done and "bye" in done[0]
