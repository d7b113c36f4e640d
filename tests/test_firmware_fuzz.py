"""Property: no sequence of VehicleApi calls with any values (NaN, inf, huge, out of range)
crashes the firmware's loop or puts a NaN into its outputs or the flight."""

from __future__ import annotations

import math

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from firmware_emul.vehicle_api import MissionItem
from tests.rigs import airborne

wild = st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                 st.sampled_from([0.0, -1.0, 1.0, 0.5, 1e9, -1e9, 3.4e38]))
small_int = st.integers(min_value=-5, max_value=70000)
mission_item = st.builds(MissionItem, st.integers(0, 5), st.integers(0, 12),
                         st.sampled_from([16, 17, 18, 19, 20, 21, 22, 82, 93, 115, 177, 178,
                                          189, 195, 197, 201, 5001, 5003, 9999]),
                         st.integers(0, 1), st.integers(0, 1), wild, wild, wild, wild,
                         st.integers(-2**31, 2**31 - 1), st.integers(-2**31, 2**31 - 1), wild)

calls = st.one_of(
    st.tuples(st.just("set_mode"), st.tuples(small_int)),
    st.tuples(st.just("takeoff"), st.tuples(wild)),
    st.tuples(st.just("land"), st.tuples()),
    st.tuples(st.just("return_to_launch"), st.tuples()),
    st.tuples(st.just("reposition"), st.tuples(wild, wild, wild, st.booleans())),
    st.tuples(st.just("condition_yaw"), st.tuples(wild, wild, st.integers(-1, 1), st.booleans())),
    st.tuples(st.just("set_roi"), st.tuples(st.one_of(st.none(), wild), wild)),
    st.tuples(st.just("start_landing_sequence"), st.tuples()),
    st.tuples(st.just("set_position_target_ned"), st.tuples(wild, wild, wild, wild)),
    st.tuples(st.just("set_velocity_target_ned"),
              st.tuples(wild, wild, wild, wild, st.booleans())),
    st.tuples(st.just("change_speed"), st.tuples(wild)),
    st.tuples(st.just("set_attitude_target"),
              st.tuples(st.one_of(st.none(), st.tuples(wild, wild, wild, wild)),
                        st.one_of(st.none(), st.tuples(wild, wild, wild)), wild)),
    st.tuples(st.just("manual_control"), st.tuples(wild, wild, wild, wild)),
    st.tuples(st.just("rc_override"), st.tuples(st.tuples(*[small_int] * 8))),
    st.tuples(st.just("set_home"), st.tuples(wild, wild, wild)),
    st.tuples(st.just("set_mission"), st.tuples(st.sampled_from([0, 1, 2]),
                                                st.lists(mission_item, max_size=4))),
    st.tuples(st.just("mission_start"), st.tuples(small_int)),
    st.tuples(st.just("set_mission_current"), st.tuples(small_int)),
    st.tuples(st.just("arm"), st.tuples(st.booleans())),
    st.tuples(st.just("disarm"), st.tuples(st.booleans())),
)


@pytest.mark.slow
@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(calls, min_size=1, max_size=6))
def test_any_commands_leave_the_loop_running_and_the_numbers_finite(sequence):
    sim = airborne()
    fw = sim.firmware
    for name, args in sequence:
        getattr(fw, name)(*args)
        sim.run_for(0.3)
        assert all(math.isfinite(u) and 0.0 <= u <= 1.0 for u in fw.motors), fw.motors
        assert all(math.isfinite(v) for v in sim.world.outputs())
        telemetry = fw.telemetry()
        assert all(math.isfinite(v) for v in (telemetry.roll, telemetry.pitch, telemetry.yaw,
                                              telemetry.relative_alt_m, telemetry.alt_msl_m))
