"""Failure injection in flight: ArduPilot's SIM_* parameters and MAV_CMD_INJECT_FAILURE.

The physical settings (motors, wind, push, twist, battery) reach the world through the link
(SimSettings with the ACTUATORS answer); the sensor failures are what the board's chips do
(hal.faults). The flights that take off are marked slow."""

from __future__ import annotations

import math
import os
import threading
from types import SimpleNamespace

import pytest

from firmware_emul.firmware import Firmware
from firmware_emul.hal.board import Board
from firmware_emul.hal.faults import NO_FAULTS, SensorFaults
from firmware_emul.vehicle.modes import Mode
from firmware_emul.vehicle.param_defs import default_store
from firmware_emul.vehicle.sim_params import (
    FAILURE_TYPE_DELAYED,
    FAILURE_TYPE_GARBAGE,
    FAILURE_TYPE_INTERMITTENT,
    FAILURE_TYPE_OFF,
    FAILURE_TYPE_OK,
    FAILURE_TYPE_SLOW,
    FAILURE_TYPE_STUCK,
    FAILURE_TYPE_WRONG,
    FAILURE_UNIT_SENSOR_BARO,
    FAILURE_UNIT_SENSOR_GPS,
    FAILURE_UNIT_SENSOR_GYRO,
    FAILURE_UNIT_SENSOR_MAG,
    FAILURE_UNIT_SYSTEM_BATTERY,
    FAILURE_UNIT_SYSTEM_MOTOR,
    failure_params,
)
from sitl.link.inprocess import InProcessLink
from sitl.link.udp import UdpFirmwareLink, UdpPhysicsLink
from sitl.physics.process import run_physics
from sitl.physics.world import World, WorldConfig
from sitl.samples import (
    SIM_BATTERY,
    SIM_MOTORS,
    SIM_SHOVE,
    SIM_WIND,
    ActuatorFrame,
    BaroSample,
    GpsSample,
    SensorFrame,
    SimSettings,
)
from sitl.simulation import InProcessSim
from tests.rigs import airborne

os.environ.setdefault("MAVLINK20", "1")

NOTHING = SimSettings(0, 0, 0.0, 0.0, 180.0, 0.0, (0.0, 0.0, 0.0), 0, (0.0, 0.0, 0.0), 0, 16.8)


def on_the_ground(params=None) -> InProcessSim:
    """A vehicle that has sat 2 s on the ground: sensors up, GPS fix, origin set."""
    sim = InProcessSim(params=params)
    sim.run_for(2.0)
    sim.firmware.statustexts()
    return sim


# --- the world side: what the physics does with a SimSettings block ------------------------

def test_a_failed_motor_gets_sqrt_of_the_thrust_factor_on_its_command() -> None:
    world = World(WorldConfig(seed=1))
    world.apply_sim_settings(NOTHING._replace(groups=SIM_MOTORS, engine_fail_mask=0b0100,
                                              engine_mul=0.25))
    assert world.engine_factors == (1.0, 1.0, 0.5, 1.0)
    for _ in range(2000):
        world.step((0.5, 0.5, 0.5, 0.5))
    w = world.rotor_speeds
    assert w[2] == pytest.approx(0.5 * w[0], rel=1e-9)  # thrust b w^2: a quarter
    world.apply_sim_settings(NOTHING._replace(groups=SIM_MOTORS, engine_fail_mask=0))
    assert world.engine_factors is None


def test_wind_shove_and_battery_groups_act_and_untouched_groups_stay() -> None:
    world = World(WorldConfig(seed=1, steady_wind_nwu=(0.0, 3.0, 0.0)))
    world.apply_sim_settings(NOTHING._replace(groups=SIM_MOTORS, engine_fail_mask=1))
    assert world.wind.steady_nwu == (0.0, 3.0, 0.0)  # the command line's wind stays
    world.apply_sim_settings(NOTHING._replace(groups=SIM_WIND, wind_speed_mps=5.0,
                                              wind_from_deg=90.0, wind_turbulence_mps=1.0))
    north, west, up = world.wind.steady_nwu
    assert (north, west, up) == pytest.approx((0.0, 5.0, 0.0), abs=1e-12)  # from east: west
    assert world.wind.turbulence is not None
    world.apply_sim_settings(NOTHING._replace(groups=SIM_SHOVE, shove_frd=(2.0, 1.0, -3.0),
                                              shove_ms=500))
    (impulse,) = world.disturbances.impulses
    m = world.config.quad.m
    assert impulse.force_n == pytest.approx((2.0 * m, -1.0 * m, 3.0 * m))  # FRD -> FLU
    assert (impulse.start_s, impulse.duration_s) == (world.time_s, 0.5)
    world.apply_sim_settings(NOTHING._replace(groups=SIM_BATTERY, battery_voltage_v=15.2))
    assert world.battery.voltage_v == pytest.approx(15.2, abs=1e-9)
    assert 0.0 < world.battery.state.remaining_fraction < 1.0


def test_the_same_settings_give_the_same_turbulent_trajectory() -> None:
    def fly() -> tuple[float, ...]:
        world = World(WorldConfig(seed=7, dynamics="rigid-body"))
        world.apply_sim_settings(NOTHING._replace(groups=SIM_WIND, wind_speed_mps=4.0,
                                                  wind_turbulence_mps=2.0))
        for _ in range(3000):
            world.step((0.7, 0.7, 0.7, 0.7))
        return world.outputs()

    first = fly()
    assert fly() == first
    assert any(c != 0.0 for c in first)


# --- the firmware side: parameters, the link block, the chips ------------------------------

def test_every_sim_parameter_has_arducopter_name_and_default() -> None:
    store = default_store()
    expected = {"SIM_ENGINE_FAIL": 0, "SIM_ENGINE_MUL": 0.0, "SIM_WIND_SPD": 0.0,
                "SIM_WIND_DIR": 180.0, "SIM_WIND_TURB": 0.0, "SIM_SHOVE_TIME": 0,
                "SIM_TWIST_TIME": 0, "SIM_GPS_DISABLE": 0, "SIM_GPS_GLITCH_X": 0.0,
                "SIM_BARO_DISABLE": 0, "SIM_BARO_DRIFT": 0.0, "SIM_BARO_GLITCH": 0.0,
                "SIM_BARO_FREEZE": 0, "SIM_MAG1_FAIL": 0, "SIM_GYR_FAIL_MSK": 0,
                "SIM_ACC_FAIL_MSK": 0, "SIM_RC_FAIL": 0, "SIM_BATT_VOLTAGE": 16.8,
                # ArduPilot 4.5+ names of the first GPS (libraries/SITL/SIM_GPS.cpp)
                "SIM_GPS1_ENABLE": 1, "SIM_GPS1_GLTCH_X": 0.0, "SIM_GPS1_GLTCH_Y": 0.0,
                "SIM_GPS1_GLTCH_Z": 0.0, "SIM_GPS1_HZ": 5, "SIM_GPS1_BYTELOS": 0.0}
    assert {name: store.get(name) for name in expected} == expected


def test_a_physical_setting_goes_out_once_with_the_next_answer() -> None:
    sim = on_the_ground()
    fw = sim.firmware
    answers = []
    inner = sim.loop.controller  # the firmware's class may be compiled: wrap the controller
    sim.loop.controller = SimpleNamespace(
        handle=lambda frame: answers.append(inner.handle(frame)) or answers[-1])
    fw.params.set("SIM_ENGINE_FAIL", 2)
    fw.params.set("SIM_ENGINE_MUL", 0.3)
    sim.run_for(0.01)
    sent = [a.sim for a in answers if a.sim is not None]
    assert len(sent) == 1
    assert (sent[0].groups, sent[0].engine_fail_mask, sent[0].engine_mul) == (SIM_MOTORS, 2, 0.3)
    assert sim.world.engine_factors == pytest.approx((1.0, math.sqrt(0.3), 1.0, 1.0))
    # a shove component alone sends nothing; its time starts it and is reset when it ends
    answers.clear()
    fw.params.set("SIM_SHOVE_X", 5.0)
    sim.run_for(0.01)
    assert all(a.sim is None for a in answers)
    fw.params.set("SIM_SHOVE_TIME", 300)
    sim.run_for(0.01)
    assert [a.sim.groups for a in answers if a.sim is not None] == [SIM_SHOVE]
    sim.run_for(0.25)
    assert fw.params.get("SIM_SHOVE_TIME") == 300
    sim.run_for(0.2)
    assert fw.params.get("SIM_SHOVE_TIME") == 0  # as ArduPilot: back to 0 when it is over
    assert any(text == "SIM: SIM_SHOVE_TIME 300" for _, text in fw.statustexts())


def test_sim_parameters_of_a_parm_file_take_effect_from_the_first_frame(tmp_path) -> None:
    path = tmp_path / "wind.parm"
    path.write_text("SIM_WIND_SPD,6\nSIM_WIND_DIR,0\nSIM_GPS_DISABLE,1\n")
    store = default_store()
    store.load(path)
    sim = InProcessSim(params=store)
    sim.run_for(0.01)
    assert sim.world.wind.steady_nwu[0] == pytest.approx(-6.0)  # from the north: southwards
    assert sim.firmware.board.faults.gps_disabled
    sim.run_for(2.0)
    assert not sim.firmware.health().gps[2]


def test_a_failed_barometer_clears_its_health_bit_refuses_arming_and_recovers() -> None:
    sim = on_the_ground()
    fw = sim.firmware
    assert fw.health().baro == (True, True, True)
    fw.params.set("SIM_BARO_DISABLE", 1)
    sim.run_for(0.5)
    assert fw.health().baro == (True, True, False)
    assert not fw.health().prearm_ok
    assert fw.set_mode(Mode.STABILIZE).ok
    outcome = fw.arm()
    assert not outcome.ok and outcome.reason == "PreArm: Barometer not healthy"
    assert (2, "PreArm: Barometer not healthy") in fw.statustexts()
    assert fw.sensors.baro.health().error_count > 0  # the driver's reads fail: ADC reads 0
    fw.params.set("SIM_BARO_DISABLE", 0)
    sim.run_for(0.5)
    assert fw.health().baro == (True, True, True)
    assert fw.arm().ok


def test_failed_imu_and_compass_clear_their_health_bits_and_refuse_arming() -> None:
    sim = on_the_ground()
    fw = sim.firmware
    fw.params.set("SIM_GYR_FAIL_MSK", 1)
    sim.run_for(0.2)
    health = fw.health()
    assert not health.gyro[2] and not health.accel[2]
    assert fw.arm().reason == "PreArm: Gyros not healthy"
    fw.params.set("SIM_GYR_FAIL_MSK", 0)
    fw.params.set("SIM_MAG1_FAIL", 1)
    sim.run_for(0.5)
    health = fw.health()
    assert health.gyro[2] and not health.mag[2]
    assert "PreArm: Compass not healthy" in fw.arming.failures(fw.prearm_inputs(),
                                                              fw.modes.mode)


def test_gps_glitch_offsets_the_fix_and_gps_disable_stops_it() -> None:
    sim = on_the_ground()
    fw = sim.firmware
    before = fw.sensors.gps.latest()
    fw.params.set_many({"SIM_GPS_GLITCH_X": 0.001, "SIM_GPS_GLITCH_Z": 20.0})
    sim.run_for(0.5)
    after = fw.sensors.gps.latest()
    assert after.lat_deg - before.lat_deg == pytest.approx(0.001, abs=2e-6)
    assert after.alt_msl_m - before.alt_msl_m == pytest.approx(20.0, abs=1.0)
    assert after.fix_type == 3
    fw.params.set("SIM_GPS_DISABLE", 1)
    sim.run_for(1.5)
    assert not fw.health().gps[2]
    assert not fw.position_valid


def test_gps1_names_no_lock_and_glitch_as_ardupilot_45() -> None:
    sim = on_the_ground()
    fw = sim.firmware
    before = fw.sensors.gps.latest()
    fw.params.set_many({"SIM_GPS1_GLTCH_Y": 0.001, "SIM_GPS_GLITCH_Y": 0.0005})
    sim.run_for(0.5)
    after = fw.sensors.gps.latest()
    assert after.lon_deg - before.lon_deg == pytest.approx(0.0015, abs=2e-6)  # the two add
    fw.params.set("SIM_GPS1_ENABLE", 0)
    sim.run_for(1.5)
    fix = fw.sensors.gps.latest()
    assert (fix.fix_type, fix.num_sats) == (0, 3)  # still talking, without a fix
    assert fw.health().gps[2] and not fw.position_valid
    fw.params.set("SIM_GPS1_ENABLE", 1)
    sim.run_for(1.0)
    assert fw.sensors.gps.latest().fix_type == 3 and fw.position_valid


def test_gps_freeze_repeats_one_fix_with_new_times() -> None:
    sim = on_the_ground()
    fw = sim.firmware
    fw.params.set("SIM_GPS1_FREEZE", 1)
    fixes = []
    for _ in range(8):
        sim.run_for(0.2)
        fixes.append(fw.sensors.gps.latest())
    assert len({(f.lat_deg, f.lon_deg, f.alt_msl_m, f.vel_ned) for f in fixes[1:]}) == 1
    assert len({f.t_us for f in fixes}) == len(fixes)
    fw.params.set("SIM_GPS1_FREEZE", 0)
    moving = []
    for _ in range(8):
        sim.run_for(0.2)
        moving.append(fw.sensors.gps.latest().alt_msl_m)
    assert len(set(moving)) > 1  # the receiver's noise again


def gps_frames(seconds: float) -> list[SensorFrame]:
    """Frames every 2 ms with a fix every 200 ms (as the physics sends them), north at 1 m/s."""
    frames = []
    for k in range(1, round(seconds / 0.002) + 1):
        t = k * 2000
        fix = (GpsSample(t, 52.0 + t * 1e-11, 17.0, 60.0, (1.0, 0.0, 0.0), 3, 12, 0.5, 0.8, 0.1)
               if t % 200_000 == 0 else None)
        frames.append(SensorFrame(k, t, (), gps=fix))
    return frames


def frames_sent_at(faults: SensorFaults, seconds: float) -> list[int]:
    """The frame times [us] at which the receiver sends a NAV-PVT, with ``faults`` set."""
    board = Board()
    board.set_faults(faults)
    sent = []
    for frame in gps_frames(seconds):
        before = board.ublox.frames_sent
        board.feed(frame)
        board.gps_uart.read()
        if board.ublox.frames_sent > before:
            sent.append(frame.t_us)
    return sent


def test_gps_rate_and_lag_thin_and_delay_the_fixes() -> None:
    assert frames_sent_at(SensorFaults(), 2.0) == [200_000 * k for k in range(1, 11)]
    assert frames_sent_at(SensorFaults(gps_rate_hz=1.0), 3.0) == [200_000, 1_200_000, 2_200_000]
    assert frames_sent_at(SensorFaults(gps_rate_hz=2.0), 1.2) == [200_000, 800_000]
    assert frames_sent_at(SensorFaults(gps_lag_us=500_000), 1.2) == [700_000, 900_000, 1_100_000]


def test_gps_byte_loss_costs_whole_fixes_and_is_seeded() -> None:
    lossy = SensorFaults(gps_byte_loss=0.01)
    counts = []
    for _ in range(2):
        board = Board()
        board.set_faults(lossy)
        received = 0
        for frame in gps_frames(20.0):
            board.feed(frame)
            received += len(board.gps_uart.read())
        counts.append(received)
    assert counts[0] == counts[1]  # the same seed, the same bytes lost
    frame_len = 6 + 92 + 2
    assert 0.98 * 100 * frame_len < counts[0] < 0.999 * 100 * frame_len
    sim = on_the_ground()
    fw = sim.firmware
    fw.params.set("SIM_GPS1_BYTELOS", 1.0)
    received = fw.sensors.gps.health().samples
    sim.run_for(20.0)
    got = fw.sensors.gps.health().samples - received
    assert 15 < got < 70  # of 100 sent: a frame of 100 bytes survives 1 % loss 37 % of times


def test_battery_monitor_off_and_wrong_voltage() -> None:
    sim = on_the_ground()
    fw = sim.firmware
    volts = fw.battery_voltage
    fw.params.set("SIM_BATT_V_OFS", -2.0)
    sim.run_for(0.5)
    assert fw.battery_voltage == pytest.approx(volts - 2.0, abs=0.05)
    assert fw.health().battery[2]
    fw.params.set("SIM_BATT_FAIL", 1)
    sim.run_for(1.5)
    assert not fw.health().battery[2]  # no data: the power monitor is off its bus
    assert fw.sensors.battery.health().error_count > 0
    fw.params.set_many({"SIM_BATT_FAIL": 0, "SIM_BATT_V_OFS": 0.0})
    sim.run_for(1.0)
    assert fw.health().battery[2] and fw.battery_voltage == pytest.approx(volts, abs=0.05)


def test_baro_glitch_drift_and_freeze_are_what_the_pressure_reads() -> None:
    faults = SensorFaults(baro_glitch_m=10.0, baro_drift_mps=0.5, baro_drift_start_us=1_000_000)
    sample = BaroSample(3_000_000, 100_000.0, 15.0)
    dh = 10.0 + 0.5 * 2.0
    expected = 100_000.0 * math.exp(-9.80665 * dh / (287.05287 * 288.15))
    assert faults.baro_sample(sample).pressure_pa == pytest.approx(expected, rel=1e-12)
    assert NO_FAULTS.baro_sample(sample) is sample
    fix = GpsSample(0, 52.0, 16.0, 80.0, (0.0, 0.0, 0.0), 3, 10, 1.0, 1.0, 0.1)
    assert SensorFaults(gps_glitch=(0.0, 0.01, -5.0)).gps_sample(fix)[1:4] == (52.0, 16.01,
                                                                               75.0)
    sim = on_the_ground()
    fw = sim.firmware
    alt0 = fw.altitude.estimate().altitude
    fw.params.set("SIM_BARO_GLITCH", 15.0)
    sim.run_for(10.0)  # the altitude filter overshoots a step, then settles on it
    assert fw.altitude.estimate().altitude - alt0 == pytest.approx(15.0, abs=1.0)
    fw.params.set("SIM_BARO_FREEZE", 1)
    read = fw.sensors.baro.latest().pressure_pa
    sim.run_for(1.0)
    assert fw.sensors.baro.latest().pressure_pa == pytest.approx(read, abs=0.05)  # ADC LSB
    assert fw.health().baro[2]  # a frozen chip still answers: healthy, and wrong


def baro_readings(seed: int, rnd_m: float) -> list[float]:
    """Pressures [Pa] the barometer driver reads over 2 s after SIM_BARO_RND = rnd_m."""
    sim = InProcessSim(WorldConfig(seed=seed))
    sim.run_for(1.0)
    sim.firmware.params.set("SIM_BARO_RND", rnd_m)
    readings = []
    for _ in range(100):  # the fast loop takes every sample: sample the newest at 50 Hz
        sim.run_for(0.02)
        readings.append(sim.firmware.sensors.baro.latest().pressure_pa)
    return readings


def spread(values: list[float]) -> float:
    mean = sum(values) / len(values)
    return math.sqrt(sum((v - mean) ** 2 for v in values) / len(values))


def test_baro_noise_is_seeded_and_as_large_as_asked_and_mag_offset_adds() -> None:
    quiet, noisy = baro_readings(3, 0.0), baro_readings(3, 5.0)
    assert len(noisy) > 50
    # uniform in +-5 m: 5 / sqrt(3) = 2.9 m of altitude, about 34 Pa at 12 Pa/m
    assert 25.0 < spread(noisy) < 45.0 and spread(quiet) < 5.0
    assert baro_readings(3, 5.0) == noisy  # the same seed, the same noise
    assert baro_readings(4, 5.0) != noisy
    sim = on_the_ground()
    fw = sim.firmware
    before = fw.sensors.compass.latest().field_gauss
    fw.params.set_many({"SIM_MAG1_OFS_X": 100.0, "SIM_MAG1_OFS_Z": -50.0})
    sim.run_for(0.5)
    after = fw.sensors.compass.latest().field_gauss
    assert after[0] - before[0] == pytest.approx(0.1, abs=0.01)  # mGauss -> gauss
    assert after[2] - before[2] == pytest.approx(-0.05, abs=0.01)
    assert fw.health().mag[2]


def test_rc_fail_drops_the_pilot_input() -> None:
    sim = on_the_ground()
    fw = sim.firmware
    fw.params.set("SIM_RC_FAIL", 1)
    fw.rc_override((1500, 1500, 1800, 1500, 0, 0, 0, 0))
    assert fw.rc_channels == (0,) * 8
    fw.params.set("SIM_RC_FAIL", 0)
    fw.rc_override((1500, 1500, 1800, 1500, 0, 0, 0, 0))
    assert fw.rc_channels[2] == 1800


def test_injected_failures_map_onto_the_sim_parameters() -> None:
    store = default_store()
    current = store.values()
    assert failure_params(FAILURE_UNIT_SENSOR_GPS, FAILURE_TYPE_OFF, 0, current) == {
        "SIM_GPS_DISABLE": 1}
    assert failure_params(FAILURE_UNIT_SENSOR_BARO, FAILURE_TYPE_STUCK, 1, current) == {
        "SIM_BARO_FREEZE": 1}
    assert failure_params(FAILURE_UNIT_SYSTEM_MOTOR, FAILURE_TYPE_OFF, 3, current) == {
        "SIM_ENGINE_FAIL": 4, "SIM_ENGINE_MUL": 0.0}
    assert failure_params(FAILURE_UNIT_SYSTEM_MOTOR, FAILURE_TYPE_OK, 0,
                          {**current, "SIM_ENGINE_FAIL": 5}) == {"SIM_ENGINE_FAIL": 0}
    made = {(unit, kind): failure_params(unit, kind, 0, current) for unit, kind in (
        (FAILURE_UNIT_SENSOR_GPS, FAILURE_TYPE_STUCK),
        (FAILURE_UNIT_SENSOR_GPS, FAILURE_TYPE_WRONG),
        (FAILURE_UNIT_SENSOR_GPS, FAILURE_TYPE_SLOW),
        (FAILURE_UNIT_SENSOR_GPS, FAILURE_TYPE_DELAYED),
        (FAILURE_UNIT_SENSOR_GPS, FAILURE_TYPE_INTERMITTENT),
        (FAILURE_UNIT_SENSOR_BARO, FAILURE_TYPE_WRONG),
        (FAILURE_UNIT_SENSOR_BARO, FAILURE_TYPE_GARBAGE),
        (FAILURE_UNIT_SENSOR_MAG, FAILURE_TYPE_WRONG),
        (FAILURE_UNIT_SYSTEM_BATTERY, FAILURE_TYPE_OFF),
        (FAILURE_UNIT_SYSTEM_BATTERY, FAILURE_TYPE_WRONG))}
    assert list(made.values()) == [
        {"SIM_GPS1_FREEZE": 1}, {"SIM_GPS1_GLTCH_X": 0.0003}, {"SIM_GPS1_HZ": 1},
        {"SIM_GPS1_LAG_MS": 500}, {"SIM_GPS1_BYTELOS": 1.0}, {"SIM_BARO_GLITCH": 5.0},
        {"SIM_BARO_RND": 20.0}, {"SIM_MAG1_OFS_X": 200.0}, {"SIM_BATT_FAIL": 1},
        {"SIM_BATT_V_OFS": -2.0}]
    for unsupported in ((FAILURE_UNIT_SENSOR_GPS, FAILURE_TYPE_GARBAGE, 0),
                        (FAILURE_UNIT_SENSOR_GPS, FAILURE_TYPE_OFF, 2),  # one GPS only
                        (FAILURE_UNIT_SYSTEM_MOTOR, FAILURE_TYPE_OFF, 5),
                        (FAILURE_UNIT_SYSTEM_BATTERY, FAILURE_TYPE_STUCK, 0),
                        (FAILURE_UNIT_SENSOR_GYRO, FAILURE_TYPE_WRONG, 0),
                        (77, FAILURE_TYPE_OK, 0)):
        assert failure_params(*unsupported, current) is None
    for values in made.values():
        store.set_many(values)  # every value of the table is in its parameter's range
    # OK clears the unit: its first parameters always (a GCS sees the same PARAM_VALUEs as
    # before the newer ones existed), a newer one only when it is set
    assert failure_params(FAILURE_UNIT_SENSOR_GPS, FAILURE_TYPE_OK, 0, default_store().values()
                          ) == {"SIM_GPS_DISABLE": 0, "SIM_GPS_GLITCH_X": 0.0,
                                "SIM_GPS_GLITCH_Y": 0.0, "SIM_GPS_GLITCH_Z": 0.0}
    cleared = failure_params(FAILURE_UNIT_SENSOR_GPS, FAILURE_TYPE_OK, 0, store.values())
    assert cleared is not None and cleared["SIM_GPS1_FREEZE"] == 0 and cleared["SIM_GPS1_HZ"] == 5
    for unit in (FAILURE_UNIT_SENSOR_GPS, FAILURE_UNIT_SENSOR_BARO, FAILURE_UNIT_SENSOR_MAG,
                 FAILURE_UNIT_SYSTEM_BATTERY):
        store.set_many(failure_params(unit, FAILURE_TYPE_OK, 0, store.values()))
    assert store.values() == default_store().values()


# --- MAVLink: PARAM_SET and MAV_CMD_INJECT_FAILURE on a real socket ------------------------

@pytest.fixture
def served():
    from pymavlink import mavutil

    from firmware_emul.mavlink.links import UdpOutLink

    gcs = mavutil.mavlink_connection("udpin:127.0.0.1:0", source_system=255,
                                     source_component=190, dialect="ardupilotmega")
    link = UdpOutLink(target=("127.0.0.1", gcs.port.getsockname()[1]))
    sim = InProcessSim(mavlink_links=[link])
    sim.run_for(2.0)
    _wait(sim, gcs, lambda m: m.get_type() == "HEARTBEAT")  # the client learns the address
    yield sim, gcs
    sim.close()
    gcs.close()


def _wait(sim: InProcessSim, gcs, predicate, seconds: float = 2.0):
    for _ in range(round(seconds / 0.02)):
        sim.run_for(0.02)
        while (m := gcs.recv_match(blocking=False)) is not None:
            if predicate(m):
                return m
    raise AssertionError("no matching message")


def _sys_status(sim: InProcessSim, gcs):
    """A SYS_STATUS sent now (the older ones waiting at the client are dropped)."""
    while gcs.recv_match(blocking=False) is not None:
        pass
    gcs.mav.command_long_send(1, 1, 512, 0, 1, 0, 0, 0, 0, 0, 0)  # REQUEST_MESSAGE SYS_STATUS
    return _wait(sim, gcs, lambda m: m.get_type() == "SYS_STATUS")


def test_inject_failure_over_mavlink_acks_sets_params_and_clears_the_health_bit(served):
    sim, gcs = served
    baro_bit = 8  # MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
    assert _sys_status(sim, gcs).onboard_control_sensors_health & baro_bit
    gcs.mav.command_long_send(1, 1, 420, 0, FAILURE_UNIT_SENSOR_BARO, FAILURE_TYPE_OFF, 0,
                              0, 0, 0, 0)
    ack = _wait(sim, gcs, lambda m: m.get_type() == "COMMAND_ACK")
    assert (ack.command, ack.result) == (420, 0)
    value = _wait(sim, gcs, lambda m: m.get_type() == "PARAM_VALUE")
    assert (value.param_id, value.param_value) == ("SIM_BARO_DISABLE", 1.0)
    sim.run_for(0.5)
    status = _sys_status(sim, gcs)
    assert status.onboard_control_sensors_present & baro_bit
    assert not status.onboard_control_sensors_health & baro_bit
    gcs.mav.command_long_send(1, 1, 420, 0, FAILURE_UNIT_SENSOR_BARO, FAILURE_TYPE_OK, 0,
                              0, 0, 0, 0)
    assert _wait(sim, gcs, lambda m: m.get_type() == "COMMAND_ACK").result == 0
    sim.run_for(0.5)
    assert _sys_status(sim, gcs).onboard_control_sensors_health & baro_bit
    # a failure this vehicle cannot make, and parameters that are not integers
    gcs.mav.command_long_send(1, 1, 420, 0, FAILURE_UNIT_SENSOR_GPS, FAILURE_TYPE_GARBAGE, 0,
                              0, 0, 0, 0)
    assert _wait(sim, gcs, lambda m: m.get_type() == "COMMAND_ACK").result == 3  # UNSUPPORTED
    gcs.mav.command_long_send(1, 1, 420, 0, 3.5, float("nan"), 0, 0, 0, 0, 0)
    assert _wait(sim, gcs, lambda m: m.get_type() == "COMMAND_ACK").result == 2  # DENIED


def test_param_set_of_a_sim_parameter_takes_effect_at_once(served):
    sim, gcs = served
    gcs.mav.param_set_send(1, 1, b"SIM_WIND_SPD", 7.0, 9)
    value = _wait(sim, gcs, lambda m: m.get_type() == "PARAM_VALUE")
    assert (value.param_id, value.param_value) == ("SIM_WIND_SPD", 7.0)
    sim.run_for(0.01)
    assert sim.world.wind.steady_nwu[0] == pytest.approx(7.0)  # SIM_WIND_DIR 180: northwards
    gcs.mav.param_set_send(1, 1, b"SIM_ENGINE_MUL", 2.0, 9)  # range 0..1: refused
    text = _wait(sim, gcs, lambda m: m.get_type() == "STATUSTEXT" and "ENGINE" in m.text)
    assert "out of range" in text.text and sim.firmware.params.get("SIM_ENGINE_MUL") == 0.0


# --- flights ---------------------------------------------------------------------------------

@pytest.mark.slow
def test_a_failed_motor_makes_the_hovering_vehicle_fall() -> None:
    sim = airborne(altitude=10.0)
    sim.firmware.params.set_many({"SIM_ENGINE_FAIL": 1, "SIM_ENGINE_MUL": 0.0})
    sim.run_for(0.5)
    assert sim.world.rotor_speeds[0] < 0.01  # spun down by the motor lag
    # Three rotors still lift the vehicle, but two of them turn the same way: the yaw
    # torque cannot be balanced, the vehicle spins up, tumbles and falls.
    assert sim.run_until(lambda s: abs(s.world.outputs()[11]) > 10.0, 3.0)  # yaw rate rad/s
    assert sim.run_until(lambda s: s.world.outputs()[2] < 2.0, 10.0)


@pytest.mark.slow
def test_gps_lost_in_loiter_lands_by_the_ekf_failsafe() -> None:
    sim = airborne(altitude=5.0)
    fw = sim.firmware
    assert fw.set_mode(Mode.LOITER).ok
    sim.run_for(1.0)
    fw.params.set("SIM_GPS_DISABLE", 1)
    assert sim.run_until(lambda s: fw.modes.mode == Mode.LAND, 5.0)
    assert any("EKF failsafe" in text for _, text in fw.statustexts())
    assert sim.run_until(lambda s: not fw.arming.armed, 30.0)  # landed and disarmed
    assert sim.world.outputs()[2] < 0.2


@pytest.mark.slow
def test_a_shove_pushes_the_vehicle_and_loiter_brings_it_back() -> None:
    sim = airborne(altitude=5.0)
    fw = sim.firmware
    assert fw.set_mode(Mode.LOITER).ok
    sim.run_for(2.0)
    x0 = sim.world.outputs()[0]
    fw.params.set_many({"SIM_SHOVE_X": 10.0, "SIM_SHOVE_TIME": 500})
    sim.run_for(1.0)
    pushed = sim.world.outputs()[0] - x0
    assert pushed > 0.5  # forward (the vehicle faces north) by the 5 m/s it was given
    sim.run_for(10.0)
    assert abs(sim.world.outputs()[0] - x0) < pushed
    assert fw.params.get("SIM_SHOVE_TIME") == 0



class WindyFirmware:
    """The real firmware, commanded at fixed frames: GUIDED, arm and take off to 2 m at frame
    1500 (3 s); at frame 2250 (4.5 s) wind with turbulence and a sideways shove by SIM_*
    (unless ``calm``)."""

    def __init__(self, calm: bool = False) -> None:
        self.firmware = Firmware()
        self.calm = calm

    def handle(self, frame: SensorFrame) -> ActuatorFrame:
        fw = self.firmware
        if frame.frame == 1500:
            assert fw.set_mode(Mode.GUIDED).ok and fw.arm().ok and fw.takeoff(2.0).ok
        if frame.frame == 2250 and not self.calm:
            fw.params.set_many({"SIM_WIND_SPD": 6.0, "SIM_WIND_DIR": 90.0, "SIM_WIND_TURB": 1.5,
                                "SIM_SHOVE_Y": 4.0})
            fw.params.set("SIM_SHOVE_TIME", 300)
        return fw.handle(frame)


@pytest.mark.slow
def test_sim_settings_give_byte_identical_truth_in_process_and_over_udp(tmp_path) -> None:
    windy = WindyFirmware()
    assert run_physics(WorldConfig(seed=12), InProcessLink(windy), 6.0, tmp_path / "inproc") == 0
    physics = UdpPhysicsLink(("127.0.0.1", 0))
    firmware_link = UdpFirmwareLink(physics.address)
    errors: list[BaseException] = []

    def serve() -> None:
        try:
            firmware_link.connect(10.0)
            firmware_link.serve(WindyFirmware().handle, 5.0)
        except BaseException as exc:  # noqa: BLE001 - the test must see it
            errors.append(exc)

    thread = threading.Thread(target=serve, daemon=True)
    thread.start()
    assert run_physics(WorldConfig(seed=12), physics, 6.0, tmp_path / "udp", None) == 0
    thread.join(10)
    firmware_link.close()
    assert not errors
    reference = (tmp_path / "inproc" / "truth.csv").read_bytes()
    assert (tmp_path / "udp" / "truth.csv").read_bytes() == reference
    calm = tmp_path / "calm"
    run_physics(WorldConfig(seed=12), InProcessLink(WindyFirmware(calm=True)), 6.0, calm)
    calm_rows = (calm / "truth.csv").read_text().splitlines()
    rows = reference.decode().splitlines()
    assert calm_rows[:451] == rows[:451]  # the same flight up to 4.5 s...
    assert calm_rows[460] != rows[460]  # ...then the wind and the push move it
    assert float(rows[-1].split(",")[3]) > 1.0  # it took off
