"""Streams: default rates, REQUEST_DATA_STREAM groups and SRn_* parameters,
SET_MESSAGE_INTERVAL rates within 2 % over 10 s of simulated time, message contents."""

from __future__ import annotations

from collections import Counter
from dataclasses import replace

import pytest

from firmware_emul.mavlink.streams import BUILDERS, DEFAULT_RATES_HZ, MESSAGE_IDS
from tests.mavlink_vehicle_double import Rig

SIM_SECONDS = 10
TICKS = SIM_SECONDS * 500


@pytest.fixture
def rig():
    r = Rig()
    r.connect()
    yield r
    r.close()


def _rates(rig: Rig) -> dict[str, float]:
    rig.clear()
    rig.run(TICKS)
    counts = Counter(m.get_type() for m in rig.received)
    return {name: n / SIM_SECONDS for name, n in counts.items()}


def _assert_rate(measured: float, wanted: float) -> None:
    assert abs(measured - wanted) <= 0.02 * wanted, (measured, wanted)


def test_default_rates(rig: Rig) -> None:
    rates = _rates(rig)
    for name, hz in DEFAULT_RATES_HZ.items():
        _assert_rate(rates[name], hz)
    assert "RAW_IMU" not in rates and "SERVO_OUTPUT_RAW" not in rates


def test_set_message_interval_rates_within_two_percent(rig: Rig) -> None:
    wanted = {"ATTITUDE": 50.0, "RAW_IMU": 25.0, "SERVO_OUTPUT_RAW": 3.0, "SIMSTATE": 7.0}
    for name, hz in wanted.items():
        rig.gcs.mav.command_long_send(1, 1, 511, 0, MESSAGE_IDS[name], round(1e6 / hz),
                                      0, 0, 0, 0, 0)
    rig.step(3)
    rates = _rates(rig)
    for name, hz in wanted.items():
        _assert_rate(rates[name], hz)


def test_request_data_stream_groups_and_params(rig: Rig) -> None:
    rig.gcs.mav.request_data_stream_send(1, 1, 0, 4, 1)  # ALL at 4 Hz
    rig.step(3)
    assert rig.params.get("SR0_EXTRA1") == 4 and rig.params.get("SR0_POSITION") == 4
    rates = _rates(rig)
    for name in ("ATTITUDE", "SYS_STATUS", "GLOBAL_POSITION_INT", "VFR_HUD", "RAW_IMU",
                 "RC_CHANNELS", "SERVO_OUTPUT_RAW", "BATTERY_STATUS", "SIMSTATE"):
        _assert_rate(rates[name], 4.0)
    _assert_rate(rates["EXTENDED_SYS_STATE"], 1.0)  # not in a group: its default
    rig.gcs.mav.request_data_stream_send(1, 1, 10, 0, 0)  # stop EXTRA1
    rig.step(3)
    rates = _rates(rig)
    assert "ATTITUDE" not in rates and rig.params.get("SR0_EXTRA1") == 0
    rig.params.set("SR0_EXTRA1", 20)  # a PARAM_SET of SR0_* changes the stream too
    rates = _rates(rig)
    _assert_rate(rates["ATTITUDE"], 20.0)


def test_message_interval_overrides_group_and_zero_restores(rig: Rig) -> None:
    rig.gcs.mav.request_data_stream_send(1, 1, 10, 2, 1)
    rig.gcs.mav.command_long_send(1, 1, 511, 0, 30, 40_000, 0, 0, 0, 0, 0)
    rig.step(3)
    _assert_rate(_rates(rig)["ATTITUDE"], 25.0)
    rig.gcs.mav.command_long_send(1, 1, 511, 0, 30, 0, 0, 0, 0, 0, 0)
    rig.step(3)
    _assert_rate(_rates(rig)["ATTITUDE"], 2.0)


def test_telemetry_built_at_most_once_per_update(rig: Rig) -> None:
    rig.gcs.mav.request_data_stream_send(1, 1, 0, 50, 1)
    rig.step(3)
    builds = rig.vehicle.telemetry_builds
    rig.run(1000)
    # 2 s of every group at 50 Hz (plus defaults and heartbeats on the same ticks): one
    # snapshot per tick with something due, i.e. 100 (+ a few unaligned default ones)
    assert 100 <= rig.vehicle.telemetry_builds - builds <= 110


def test_sys_status_and_units(rig: Rig) -> None:
    state = rig.vehicle.state
    health = replace(state.health, gps=(True, True, False), prearm_ok=False)
    rig.vehicle.state = replace(state, health=health, battery_voltage_v=15.2,
                                battery_current_a=12.34, battery_remaining_pct=80,
                                velocity_ned=(1.0, -2.0, 0.5), relative_alt_m=12.5,
                                motors=(0.5, 0.25, 1.0, 0.0))
    for message_id in (1, 33, 36, 147):
        rig.gcs.mav.command_long_send(1, 1, 512, 0, message_id, 0, 0, 0, 0, 0, 0)
    got = {}
    for _ in range(5):
        rig.step()
        for m in rig.drain():
            got.setdefault(m.get_type(), m)
    sys_status = got["SYS_STATUS"]
    assert sys_status.voltage_battery == 15200 and sys_status.current_battery == 1234
    assert sys_status.battery_remaining == 80
    assert sys_status.onboard_control_sensors_present & 0x10000000
    assert not sys_status.onboard_control_sensors_health & 0x10000000
    assert sys_status.onboard_control_sensors_present & 32
    assert not sys_status.onboard_control_sensors_health & 32
    position = got["GLOBAL_POSITION_INT"]
    assert (position.vx, position.vy, position.vz) == (100, -200, 50)
    assert position.relative_alt == 12500 and position.lat == 522297000
    assert position.hdg == 8600
    servo = got["SERVO_OUTPUT_RAW"]
    assert (servo.servo1_raw, servo.servo2_raw, servo.servo3_raw, servo.servo4_raw) == (
        1500, 1250, 2000, 1000)
    assert got["BATTERY_STATUS"].voltages[0] == 15200


def test_every_builder_survives_nan_telemetry(rig: Rig) -> None:
    nan = float("nan")
    rig.vehicle.state = replace(
        rig.vehicle.state, roll=nan, lat_deg=nan, alt_msl_m=float("inf"), heading_deg=nan,
        velocity_ned=(nan, nan, nan), battery_voltage_v=nan, battery_current_a=nan,
        wp_distance_m=nan, nav_bearing_deg=nan, throttle_pct=0, home=None, origin=None,
        gps=None, imu=None, baro=None, truth=None)
    for name in BUILDERS:
        rig.server.streams.build(name)
    assert not [k for k in rig.server.stats if k.startswith("build_error")]


def test_rates_are_per_link() -> None:
    from pymavlink import mavutil

    from firmware_emul.mavlink.links import UdpOutLink
    second = mavutil.mavlink_connection("udpin:127.0.0.1:0", dialect="ardupilotmega")
    link = UdpOutLink(target=("127.0.0.1", second.port.getsockname()[1]))
    rig = Rig(extra_links=(link,))
    try:
        rig.connect()
        rig.gcs.mav.command_long_send(1, 1, 511, 0, 30, 20_000, 0, 0, 0, 0, 0)
        rig.step(3)
        got: Counter[str] = Counter()
        for _ in range(TICKS // 10):
            rig.step(10)
            rig.drain()
            got.update(m.get_type() for m in rig.drain(second))
        _assert_rate(got["ATTITUDE"] / SIM_SECONDS, 10.0)  # the other link keeps its default
    finally:
        rig.close()
        second.close()


def test_geofence_bits_follow_the_fence(rig: Rig) -> None:
    geofence = 0x100000
    rig.run(600)
    status = [m for m in rig.received if m.get_type() == "SYS_STATUS"][-1]
    assert status.onboard_control_sensors_health & geofence  # no fence: healthy, as ArduPilot
    assert not status.onboard_control_sensors_present & geofence
    rig.vehicle.state = replace(rig.vehicle.state, fence_enabled=True, fence_breached=True)
    rig.clear()
    rig.run(600)
    status = [m for m in rig.received if m.get_type() == "SYS_STATUS"][-1]
    assert status.onboard_control_sensors_present & geofence
    assert not status.onboard_control_sensors_health & geofence


def test_the_same_statustext_twice_in_one_tick_is_sent_once(rig: Rig) -> None:
    rig.clear()
    rig.server.clock.now_us = rig.now_us
    rig.server.outbox.statustext(4, "Mode change to BRAKE failed: not implemented")
    rig.server.outbox.statustext(2, "Mode change to BRAKE failed: not implemented")
    rig.server.outbox.statustext(4, "another text")
    rig.drain()
    texts = [m.text for m in rig.received if m.get_type() == "STATUSTEXT"]
    assert texts == ["Mode change to BRAKE failed: not implemented", "another text"]
    assert rig.server.stats["statustext_duplicate"] == 1


def test_mission_current_reports_the_total_and_the_state(rig: Rig) -> None:
    rig.vehicle.state = replace(rig.vehicle.state, mission_count=5, mission_current=2,
                                custom_mode=3)
    rig.clear()
    rig.run(600)
    current = [m for m in rig.received if m.get_type() == "MISSION_CURRENT"][-1]
    assert (current.seq, current.total, current.mission_state) == (2, 5, 3)
    rig.vehicle.state = replace(rig.vehicle.state, mission_current=5)
    rig.clear()
    rig.run(600)
    current = [m for m in rig.received if m.get_type() == "MISSION_CURRENT"][-1]
    assert (current.seq, current.total, current.mission_state) == (4, 5, 5)


def test_vibration_on_request_and_in_extra3(rig: Rig) -> None:
    rig.vehicle.state = replace(rig.vehicle.state, vibration=(0.5, 1.25, float("nan")),
                                accel_clipping=7)
    rig.gcs.mav.command_long_send(1, 1, 512, 0, 241, 0, 0, 0, 0, 0, 0)  # REQUEST_MESSAGE
    got = rig.run_until(lambda m: m.get_type() == "VIBRATION", max_ticks=3)[0]
    assert (got.vibration_x, got.vibration_y, got.vibration_z) == (0.5, 1.25, 0.0)
    assert (got.clipping_0, got.clipping_1, got.clipping_2) == (7, 0, 0)
    assert "VIBRATION" not in _rates(rig)  # off by default, as ArduPilot
    rig.gcs.mav.request_data_stream_send(1, 1, 12, 2, 1)  # EXTRA3 at 2 Hz
    rig.step(3)
    _assert_rate(_rates(rig)["VIBRATION"], 2.0)


@pytest.mark.parametrize(("message_id", "reason"), [
    (116, "SCALED_IMU2: this board has one IMU"),
    (129, "SCALED_IMU3: this board has one IMU"),
    (137, "SCALED_PRESSURE2: this board has one barometer"),
])
def test_messages_of_absent_sensors_are_refused_with_a_reason(rig: Rig, message_id: int,
                                                              reason: str) -> None:
    for command in (512, 511):  # REQUEST_MESSAGE, SET_MESSAGE_INTERVAL
        rig.gcs.mav.command_long_send(1, 1, command, 0, message_id, 100_000, 0, 0, 0, 0, 0)
        ack = rig.run_until(lambda m, c=command: m.get_type() == "COMMAND_ACK" and m.command == c,
                            max_ticks=3)[0]
        assert ack.result == 4  # FAILED
        text = rig.run_until(lambda m: m.get_type() == "STATUSTEXT", max_ticks=3)[0]
        assert text.text == reason
