"""Attitude tracking through MAVLink: a 15 deg roll step by SET_ATTITUDE_TARGET in GUIDED at
5 m, measured from the vehicle's ATTITUDE messages on simulated time (ATTITUDE.time_boot_ms),
so the figures do not depend on the speed-up or on the machine's load.

The ground station sends the setpoint every SETPOINT_PERIOD_MS of simulated time (paced by the
ATTITUDE it receives), with thrust 0.5 (ArduPilot's "hold altitude" climb-rate reading) and the
vehicle's own yaw. Requirements: 10-90 % rise time <= 0.5 s, overshoot <= 20 %, steady error
(mean over the last second of the step) <= 1 deg.
"""

from __future__ import annotations

import math

import pytest

from sitl.frames import euler_to_quat
from tests.interop.conftest import GroundLink, VehicleStarter, mavutil, setup_hover

pytestmark = pytest.mark.interop

ML = mavutil.mavlink
STEP_DEG = 15.0
TAKEOFF_ALT_M = 5.0
ATTITUDE_INTERVAL_US = 20_000  # ATTITUDE at 50 Hz of simulated time
SETPOINT_PERIOD_MS = 50  # SET_ATTITUDE_TARGET at 20 Hz of simulated time, as MAVSDK sends it
LEVEL_S = 1.0
STEP_S = 2.5
STEADY_S = 1.0
TYPE_MASK_IGNORE_RATES = 0b111


def fly_roll(gcs: GroundLink, roll_deg: float, yaw: float, seconds: float
             ) -> list[tuple[float, float]]:
    """Hold a roll setpoint for ``seconds`` of simulated time; the (t [s], roll [deg]) of
    every ATTITUDE received meanwhile (the first sample is the one the step starts at)."""
    q = euler_to_quat(math.radians(roll_deg), 0.0, yaw)
    samples: list[tuple[float, float]] = []
    next_send_ms = -1
    end_ms = None
    while True:
        att = gcs.wait("ATTITUDE", timeout=5.0)
        if end_ms is None:
            end_ms = att.time_boot_ms + seconds * 1000.0
        samples.append((att.time_boot_ms / 1000.0, math.degrees(att.roll)))
        if att.time_boot_ms >= end_ms:
            return samples
        if att.time_boot_ms >= next_send_ms:
            gcs.mav.set_attitude_target_send(att.time_boot_ms, gcs.target, 1,
                                             TYPE_MASK_IGNORE_RATES, q, 0.0, 0.0, 0.0, 0.5)
            next_send_ms = att.time_boot_ms + SETPOINT_PERIOD_MS


def crossing_time(samples: list[tuple[float, float]], level: float) -> float:
    """First time the roll reaches ``level`` [deg], interpolated between samples [s]."""
    for (t0, r0), (t1, r1) in zip(samples, samples[1:]):
        if r0 < level <= r1:
            return t0 + (t1 - t0) * (level - r0) / (r1 - r0)
    pytest.fail(f"roll never reached {level:.2f} deg; max {max(r for _, r in samples):.2f}")


def test_roll_step_15_deg(start_vehicle: VehicleStarter, ground_link) -> None:
    vehicle = start_vehicle()
    gcs = ground_link(f"tcp:127.0.0.1:{vehicle.tcp_port}", vehicle.sysid)
    setup_hover(gcs, TAKEOFF_ALT_M, ATTITUDE_INTERVAL_US)
    yaw = gcs.wait("ATTITUDE").yaw
    level = fly_roll(gcs, 0.0, yaw, LEVEL_S)
    step = fly_roll(gcs, STEP_DEG, yaw, STEP_S)
    fly_roll(gcs, 0.0, yaw, 0.5)

    base = sum(r for _, r in level[len(level) // 2:]) / len(level[len(level) // 2:])
    assert abs(base) < 1.0, f"not level before the step: {base:.2f} deg"
    t_step = step[0][0]
    t10 = crossing_time(step, 0.1 * STEP_DEG)
    t90 = crossing_time(step, 0.9 * STEP_DEG)
    rise_s = t90 - t10
    overshoot = (max(r for _, r in step) - STEP_DEG) / STEP_DEG
    steady = [r for t, r in step if t >= step[-1][0] - STEADY_S]
    steady_error_deg = abs(sum(steady) / len(steady) - STEP_DEG)
    worst_steady_deg = max(abs(r - STEP_DEG) for r in steady)
    print(f"\nroll step {STEP_DEG} deg: delay to 10 % {t10 - t_step:.3f} s, rise 10-90 % "
          f"{rise_s:.3f} s, to 90 % {t90 - t_step:.3f} s, overshoot {100 * overshoot:.1f} %, "
          f"steady error {steady_error_deg:.2f} deg (worst {worst_steady_deg:.2f} deg) over "
          f"{len(steady)} samples")
    assert len(step) >= 0.8 * STEP_S * 1e6 / ATTITUDE_INTERVAL_US, "ATTITUDE samples missing"
    assert rise_s <= 0.5
    assert overshoot <= 0.20
    assert steady_error_deg <= 1.0
