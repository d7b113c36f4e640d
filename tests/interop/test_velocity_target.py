"""A pymavlink script flies GUIDED velocity targets on the full stack, as
dronekit-style "send_ned_velocity" scripts do: SET_POSITION_TARGET_LOCAL_NED with only the
velocities, re-sent at 10 Hz of simulated time (paced by GLOBAL_POSITION_INT), then silence.
Measured from the vehicle's GLOBAL_POSITION_INT (simulated time), so the figures do not depend
on the speed-up."""

from __future__ import annotations

import math

import pytest

from tests.interop.conftest import GroundLink, VehicleStarter, mavutil, setup_hover

pytestmark = pytest.mark.interop

ML = mavutil.mavlink
VELOCITY_ONLY = 0b1101_1100_0111  # positions, accelerations, yaw and yaw rate ignored
SPEED_MPS = 2.0


def fly_north(gcs: GroundLink, seconds: float) -> list[tuple[float, float, float]]:
    """Send the velocity target for ``seconds`` of simulated time; (t [s], vn, ve [m/s]) of
    every GLOBAL_POSITION_INT meanwhile."""
    samples = []
    end_ms = None
    while True:
        pos = gcs.wait("GLOBAL_POSITION_INT", timeout=5.0)
        end_ms = pos.time_boot_ms + seconds * 1000.0 if end_ms is None else end_ms
        samples.append((pos.time_boot_ms / 1000.0, pos.vx / 100.0, pos.vy / 100.0))
        if pos.time_boot_ms >= end_ms:
            return samples
        gcs.mav.set_position_target_local_ned_send(pos.time_boot_ms, gcs.target, 1,
                                                   ML.MAV_FRAME_LOCAL_NED, VELOCITY_ONLY,
                                                   0, 0, 0, SPEED_MPS, 0, 0, 0, 0, 0, 0, 0)


def test_a_script_flies_a_velocity_then_the_vehicle_stops(start_vehicle: VehicleStarter,
                                                          ground_link) -> None:
    vehicle = start_vehicle()
    gcs = ground_link(f"tcp:127.0.0.1:{vehicle.tcp_port}", vehicle.sysid)
    setup_hover(gcs)
    samples = fly_north(gcs, 8.0)
    last = [s for s in samples if s[0] >= samples[-1][0] - 3.0]
    vn = sum(s[1] for s in last) / len(last)
    ve = sum(s[2] for s in last) / len(last)
    print(f"\nvelocity target {SPEED_MPS} m/s north: mean over the last 3 s {vn:.2f} m/s north, "
          f"{ve:.2f} m/s east")
    assert vn == pytest.approx(SPEED_MPS, abs=0.3)
    assert abs(ve) < 0.4
    # silence: 3 s after the last target the vehicle stops, overshoots a little and settles
    t_last = samples[-1][0]
    after = []
    while not after or after[-1][0] < t_last + 14.0:
        pos = gcs.wait("GLOBAL_POSITION_INT", timeout=5.0)
        after.append((pos.time_boot_ms / 1000.0, math.hypot(pos.vx, pos.vy) / 100.0))
    moving_on = [v for t, v in after if t < t_last + 2.5]
    settled = [v for t, v in after if t >= t_last + 12.0]
    print(f"after the last target: {min(moving_on):.2f} m/s or more for 2.5 s, at most "
          f"{max(settled):.2f} m/s 12-14 s later")
    assert min(moving_on) > 0.5 * SPEED_MPS  # the target stays in force for 3 s
    assert max(settled) < 0.35
