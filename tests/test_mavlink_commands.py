"""Commands: every COMMAND_LONG / COMMAND_INT gets a COMMAND_ACK addressed to its sender, with
the right result; parameters reach the vehicle converted; setpoint messages are checked."""

from __future__ import annotations

import math

import pytest

from firmware_emul.vehicle_api import CommandOutcome, Result
from tests.mavlink_vehicle_double import Rig

NAN = math.nan


@pytest.fixture
def rig():
    r = Rig()
    r.connect()
    yield r
    r.close()


def _long(rig: Rig, command: int, *params: float, confirmation: int = 0):
    p = list(params) + [0.0] * (7 - len(params))
    rig.gcs.mav.command_long_send(1, 1, command, confirmation, *p)
    return rig.run_until(lambda m: m.get_type() == "COMMAND_ACK" and m.command == command,
                         max_ticks=3)[0]


def _int(rig: Rig, command: int, frame: int, p1: float, p2: float, p3: float, p4: float,
         x: int, y: int, z: float):
    rig.gcs.mav.command_int_send(1, 1, frame, command, 0, 0, p1, p2, p3, p4, x, y, z)
    return rig.run_until(lambda m: m.get_type() == "COMMAND_ACK" and m.command == command,
                         max_ticks=3)[0]


def test_ack_is_addressed_to_the_sender(rig: Rig) -> None:
    ack = _long(rig, 400, 1)
    assert (ack.result, ack.target_system, ack.target_component) == (0, 255, 190)
    rig.gcs.mav.srcSystem, rig.gcs.mav.srcComponent = 42, 7
    ack = _long(rig, 400, 0)
    assert (ack.target_system, ack.target_component) == (42, 7)


@pytest.mark.parametrize(("params", "call", "args"), [
    ((1,), "arm", (False,)),
    ((1, 2989), "arm", (True,)),
    ((0,), "disarm", (False,)),
    ((0, 21196), "disarm", (True,)),
])
def test_arm_disarm(rig: Rig, params, call, args) -> None:
    assert _long(rig, 400, *params).result == 0
    assert rig.vehicle.called(call) == [args]


def test_arm_refused_gives_the_vehicle_result_and_a_statustext(rig: Rig) -> None:
    rig.vehicle.refuse["arm"] = CommandOutcome(Result.FAILED, "PreArm: Battery low")
    assert _long(rig, 400, 1).result == Result.FAILED
    text = rig.run_until(lambda m: m.get_type() == "STATUSTEXT", max_ticks=3)[0]
    assert text.text == "PreArm: Battery low" and text.severity == 2
    assert _long(rig, 400, 5).result == Result.DENIED  # param1 neither 0 nor 1


def test_set_mode_command_and_message(rig: Rig) -> None:
    assert _long(rig, 176, 1, 4).result == 0
    assert _long(rig, 176, 1 | 128, 5).result == 0  # MAVSDK adds the armed flag
    assert rig.vehicle.called("set_mode") == [(4,), (5,)]
    assert _long(rig, 176, 0, 4).result == Result.DENIED  # no custom-mode flag
    assert _long(rig, 176, 1, NAN).result == Result.DENIED
    assert _long(rig, 176, 1, 2.5).result == Result.DENIED
    rig.gcs.mav.set_mode_send(1, 1, 6)
    ack = rig.run_until(lambda m: m.get_type() == "COMMAND_ACK" and m.command == 11,
                        max_ticks=3)[0]
    assert ack.result == 0 and rig.vehicle.called("set_mode")[-1] == (6,)
    rig.vehicle.refuse["set_mode"] = CommandOutcome(Result.FAILED, "Flight mode change failed")
    assert _long(rig, 176, 1, 3).result == Result.FAILED


def test_takeoff_land_rtl(rig: Rig) -> None:
    assert _long(rig, 22, NAN, NAN, NAN, NAN, NAN, NAN, 10.0).result == 0
    assert rig.vehicle.called("takeoff") == [(10.0,)]
    for bad in (NAN, -1.0, 0.0, math.inf, 1e6):
        assert _long(rig, 22, 0, 0, 0, 0, 0, 0, bad).result == Result.DENIED
    assert len(rig.vehicle.called("takeoff")) == 1
    assert _long(rig, 21).result == 0 and rig.vehicle.called("land") == [()]
    assert _long(rig, 20).result == 0 and rig.vehicle.called("return_to_launch") == [()]
    assert _int(rig, 22, 3, 0, 0, 0, 0, 0, 0, 5.0).result == 0
    assert rig.vehicle.called("takeoff")[-1] == (5.0,)


def test_reposition_long_and_int(rig: Rig) -> None:
    # param2 = 1: MAV_DO_REPOSITION_FLAGS_CHANGE_MODE (switch to GUIDED first)
    assert _long(rig, 192, -1, 1, 0, NAN, 52.23, 21.01, 20.0).result == 0
    assert rig.vehicle.called("reposition")[-1] == pytest.approx((52.23, 21.01, 20.0, True))
    assert _int(rig, 192, 6, -1, 1, 0, NAN, 522300000, 210100000, 15.0).result == 0
    assert rig.vehicle.called("reposition")[-1] == pytest.approx((52.23, 21.01, 15.0, True))
    # MSL frame: altitude converted with home (110 m MSL)
    assert _int(rig, 192, 5, -1, 1, 0, NAN, 522300000, 210100000, 130.0).result == 0
    assert rig.vehicle.called("reposition")[-1] == pytest.approx((52.23, 21.01, 20.0, True))
    # no flag (param2 0 or NaN): the vehicle gets change_mode False
    assert _long(rig, 192, -1, 0, 0, NAN, 52.23, 21.01, 20.0).result == 0
    assert _long(rig, 192, -1, NAN, 0, NAN, 52.23, 21.01, 20.0).result == 0
    assert rig.vehicle.called("reposition")[-2:] == [pytest.approx((52.23, 21.01, 20.0))] * 2
    assert _long(rig, 192, -1, 1, 0, 0, 95.0, 21.0, 10.0).result == Result.DENIED
    assert _long(rig, 192, -1, 1, 0, 0, NAN, 21.0, 10.0).result == Result.DENIED
    assert _int(rig, 192, 10, -1, 1, 0, 0, 1, 1, 1.0).result == Result.DENIED  # terrain frame


def test_speed_home_mission_start_reboot(rig: Rig) -> None:
    assert _long(rig, 178, 1, 7.5, -1).result == 0
    assert rig.vehicle.called("change_speed") == [(7.5, 1)]
    assert _long(rig, 178, 1, -1).result == 0 and len(rig.vehicle.called("change_speed")) == 1
    assert _long(rig, 178, 1, NAN).result == Result.DENIED
    assert _long(rig, 178, 2, 1.5).result == 0 and _long(rig, 178, 3, 0.5).result == 0
    assert rig.vehicle.called("change_speed")[1:] == [(1.5, 2), (0.5, 3)]
    assert _long(rig, 178, 4, 1.0).result == Result.DENIED  # SPEED_TYPE_ENUM_END
    assert _long(rig, 179, 1).result == 0
    assert _long(rig, 179, 0, 0, 0, 0, 52.0, 21.0, 100.0).result == 0
    assert rig.vehicle.called("set_home") == [(None, None, None), (52.0, 21.0, 100.0)]
    assert _long(rig, 179, 0, 0, 0, 0, NAN, 21.0, 100.0).result == Result.DENIED
    assert _long(rig, 300, 0, 0).result == 0 and rig.vehicle.called("mission_start") == [(0,)]
    assert _long(rig, 300, -3).result == Result.DENIED
    assert _long(rig, 246, 1).result == 0 and rig.vehicle.called("reboot") == [()]
    for action in (0, 2, NAN):  # ArduPilot: param1 must be 1 or 3
        assert _long(rig, 246, action).result == Result.UNSUPPORTED
    rig.vehicle.arm(False)
    for action in (0, 1, 3):  # armed: FAILED, whatever param1 asks (ArduPilot)
        assert _long(rig, 246, action).result == Result.FAILED
    assert rig.vehicle.called("reboot") == [()]


def test_message_interval_commands(rig: Rig) -> None:
    assert _long(rig, 511, 33, 100_000).result == 0
    assert _long(rig, 510, 33).result == 0
    reply = rig.run_until(lambda m: m.get_type() == "MESSAGE_INTERVAL", max_ticks=3)[0]
    assert (reply.message_id, reply.interval_us) == (33, 100_000)
    assert _long(rig, 511, 33, -1).result == 0
    _long(rig, 510, 33)
    reply = rig.run_until(lambda m: m.get_type() == "MESSAGE_INTERVAL", max_ticks=3)[0]
    assert reply.interval_us == -1
    _long(rig, 510, 9999)
    reply = rig.run_until(lambda m: m.get_type() == "MESSAGE_INTERVAL", max_ticks=3)[0]
    assert reply.interval_us == 0  # not available
    assert _long(rig, 511, 9999, 100_000).result == Result.DENIED
    assert _long(rig, 511, 33, -7).result == Result.DENIED
    assert _long(rig, 511, NAN, 1000).result == Result.DENIED


def test_request_message_and_capabilities(rig: Rig) -> None:
    assert _long(rig, 512, 242).result == 0
    home = rig.run_until(lambda m: m.get_type() == "HOME_POSITION", max_ticks=3)[0]
    assert home.latitude == 522297000 and home.altitude == 110000
    assert _long(rig, 512, 435).result == Result.UNSUPPORTED
    assert _long(rig, 520, 1).result == 0
    rig.run_until(lambda m: m.get_type() == "AUTOPILOT_VERSION", max_ticks=3)
    assert _long(rig, 519).result == Result.UNSUPPORTED  # PROTOCOL_VERSION: not in the dialect


def test_unknown_command_unsupported(rig: Rig) -> None:
    for command in (31000, 183, 0, 65535):
        assert _long(rig, command).result == Result.UNSUPPORTED
    assert rig.server.stats["command_unsupported"] == 4


def test_duplicate_command_is_answered_not_rerun(rig: Rig) -> None:
    assert _long(rig, 400, 1, confirmation=0).result == 0
    assert _long(rig, 400, 1, confirmation=1).result == 0
    assert _long(rig, 400, 1, confirmation=2).result == 0
    assert len(rig.vehicle.called("arm")) == 1
    assert rig.server.stats["command_duplicate"] == 2


def _settle(rig: Rig) -> None:
    rig.step(2)


def test_set_attitude_target(rig: Rig) -> None:
    mav = rig.gcs.mav
    q = (math.cos(0.1), math.sin(0.1), 0.0, 0.0)
    mav.set_attitude_target_send(0, 1, 1, 7, q, 0, 0, 0, 0.6)
    _settle(rig)
    quaternion, rates, thrust = rig.vehicle.called("set_attitude_target")[-1]
    assert quaternion == pytest.approx(q, abs=1e-6) and rates is None
    assert thrust == pytest.approx(0.6)
    mav.set_attitude_target_send(0, 1, 1, 128 | 64 | 4, (1, 0, 0, 0), 0.1, -0.2, 0.0, 0)
    _settle(rig)
    quaternion, rates, thrust = rig.vehicle.called("set_attitude_target")[-1]
    assert quaternion is None and rates == pytest.approx((0.1, -0.2, 0.0)) and thrust == 0.5
    calls = len(rig.vehicle.called("set_attitude_target"))
    for bad_q, bad_thrust in (((0.5, 0, 0, 0), 0.5), ((NAN, 0, 0, 0), 0.5),
                              ((1, 0, 0, 0), NAN), ((1, 0, 0, 0), 1.5)):
        mav.set_attitude_target_send(0, 1, 1, 7, bad_q, 0, 0, 0, bad_thrust)
    _settle(rig)
    assert len(rig.vehicle.called("set_attitude_target")) == calls
    assert rig.server.stats["attitude_target_bad_quaternion"] == 2
    assert rig.server.stats["attitude_target_bad_thrust"] == 2


def test_position_targets(rig: Rig) -> None:
    mav = rig.gcs.mav
    mask_position_only = 0b0000_1111_1111_1000
    mav.set_position_target_local_ned_send(0, 1, 1, 1, mask_position_only, 10, -5, -20,
                                           0, 0, 0, 0, 0, 0, 0, 0)
    mav.set_position_target_local_ned_send(0, 1, 1, 1, mask_position_only & ~0x400, 1, 2, -3,
                                           0, 0, 0, 0, 0, 0, 0.7, 0)
    mav.set_position_target_global_int_send(0, 1, 1, 6, mask_position_only, 522300000,
                                            210100000, 12.0, 0, 0, 0, 0, 0, 0, 0, 0)
    mav.set_position_target_local_ned_send(0, 1, 1, 1, mask_position_only, NAN, 0, 0,
                                           0, 0, 0, 0, 0, 0, 0, 0)
    mav.set_position_target_global_int_send(0, 1, 1, 6, mask_position_only, 950000000,
                                            0, 12.0, 0, 0, 0, 0, 0, 0, 0, 0)
    mav.set_position_target_local_ned_send(0, 1, 1, 1, 0b0000_1111_1111_1111, 1, 2, 3,
                                           1, 1, 0, 0, 0, 0, 0, 0)  # everything ignored
    _settle(rig)
    assert rig.vehicle.called("set_position_target_ned") == [(10.0, -5.0, -20.0, None),
                                                             (1.0, 2.0, -3.0, pytest.approx(0.7))]
    assert rig.vehicle.called("reposition") == [pytest.approx((52.23, 21.01, 12.0))]
    assert rig.server.stats["position_target_out_of_range"] == 2
    assert rig.server.stats["position_target_unsupported_mask"] == 1


def test_velocity_targets(rig: Rig) -> None:
    """Every position ignored and the velocities given: a velocity target, in the local
    frames (north/east/down), the heading frames BODY_NED and BODY_OFFSET_NED (forward,
    right, down) and the global ones (north/east/down)."""
    mav = rig.gcs.mav
    velocity_only = 0b0000_1001_1100_0111  # positions, accelerations, yaw rate ignored
    no_yaw = velocity_only | 0x400
    mav.set_position_target_local_ned_send(0, 1, 1, 1, no_yaw, 0, 0, 0, 1, -2, 0.5,
                                           0, 0, 0, 0, 0)
    mav.set_position_target_local_ned_send(0, 1, 1, 8, velocity_only, 0, 0, 0, 2, 0, 0,
                                           0, 0, 0, 1.5, 0)
    mav.set_position_target_global_int_send(0, 1, 1, 6, no_yaw, 0, 0, 0, 0, 3, -1,
                                            0, 0, 0, 0, 0)
    mav.set_position_target_local_ned_send(0, 1, 1, 1, no_yaw, 0, 0, 0, NAN, 0, 0,
                                           0, 0, 0, 0, 0)
    mav.set_position_target_local_ned_send(0, 1, 1, 12, no_yaw, 0, 0, 0, 1, 0, 0,
                                           0, 0, 0, 0, 0)  # BODY_FRD: not flown
    _settle(rig)
    assert rig.vehicle.called("set_velocity_target_ned") == [
        (1.0, -2.0, 0.5, None, False),
        (2.0, 0.0, 0.0, pytest.approx(1.5), True),
        (0.0, 3.0, -1.0, None, False),
    ]
    assert rig.vehicle.called("set_position_target_ned") == []
    assert rig.server.stats["position_target_out_of_range"] == 1
    assert rig.server.stats["position_target_unsupported_frame"] == 1


def test_manual_control_and_rc_override(rig: Rig) -> None:
    mav = rig.gcs.mav
    mav.manual_control_send(1, 500, -1000, 250, 1000, 0)
    mav.manual_control_send(1, 1001, 0, 0, 0, 0)
    mav.manual_control_send(1, 0, 0, -5, 0, 0)
    mav.manual_control_send(9, 0, 0, 0, 0, 0)
    mav.rc_channels_override_send(1, 1, 1500, 1600, 1000, 0, 65535, 0, 0, 0)
    mav.rc_channels_override_send(1, 1, 1500, 5, 1000, 0, 0, 0, 0, 0)
    _settle(rig)
    assert rig.vehicle.called("manual_control") == [(0.5, -1.0, 0.25, 1.0)]
    assert rig.server.stats["manual_control_out_of_range"] == 2
    assert rig.server.stats["wrong_target"] == 1
    assert rig.vehicle.called("rc_override") == [((1500, 1600, 1000, 0, 65535, 0, 0, 0),)]
    assert rig.server.stats["rc_override_out_of_range"] == 1


def test_a_mavlink1_frame_is_accepted_and_answered(rig: Rig) -> None:
    from pymavlink.dialects.v10 import ardupilotmega as mavlink1

    packer = mavlink1.MAVLink(None, srcSystem=255, srcComponent=190)
    frame = mavlink1.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0).pack(packer)
    assert frame[0] == 0xFE  # a MAVLink 1 start byte
    rig.gcs.write(frame)
    ack = rig.run_until(lambda m: m.get_type() == "COMMAND_ACK" and m.command == 400,
                        max_ticks=3)[0]
    assert (ack.result, ack.target_system, ack.target_component) == (0, 255, 190)


def test_condition_yaw_as_a_command(rig: Rig) -> None:
    # p1 heading, p2 rate, p3 direction, p4 relative (as ArduCopter reads them)
    assert _long(rig, 115, 90.0, 20.0, 1.0, 0.0).result == 0
    assert _long(rig, 115, 30.0, NAN, NAN, 1.0).result == 0  # NaN rate and direction: defaults
    assert _long(rig, 115, 45.0, 0.0, -1.0, 1.0).result == 0
    assert rig.vehicle.called("condition_yaw") == [(90.0, 20.0, 1, False), (30.0, 0.0, 0, True),
                                                   (45.0, 0.0, -1, True)]
    for params in ((361.0,), (NAN,), (-5.0,), (90.0, -1.0), (90.0, 0.0, 0.0, 2.0)):
        assert _long(rig, 115, *params).result == Result.DENIED
    assert len(rig.vehicle.called("condition_yaw")) == 3
    rig.vehicle.refuse["condition_yaw"] = CommandOutcome(Result.FAILED,
                                                         "Yaw: mode must be GUIDED or AUTO")
    assert _long(rig, 115, 10.0).result == Result.FAILED
    text = rig.run_until(lambda m: m.get_type() == "STATUSTEXT" and m.text.startswith("Yaw: m"),
                         max_ticks=3)[0]
    assert text.text == "Yaw: mode must be GUIDED or AUTO"


def test_roi_commands(rig: Rig) -> None:
    assert _long(rig, 195, 0, 0, 0, 0, 52.23, 21.01, 30.0).result == 0  # DO_SET_ROI_LOCATION
    assert _int(rig, 201, 6, 3, 0, 0, 0, 522400000, 210200000, 0.0).result == 0  # DO_SET_ROI
    assert _long(rig, 197).result == 0  # DO_SET_ROI_NONE
    assert _long(rig, 195, 0, 0, 0, 0, 0.0, 0.0, 0.0).result == 0  # zero location: ROI off
    assert rig.vehicle.called("set_roi") == [pytest.approx((52.23, 21.01)),
                                             pytest.approx((52.24, 21.02)), (None, None),
                                             (None, None)]
    assert _long(rig, 195, 0, 0, 0, 0, 95.0, 21.0, 0.0).result == Result.DENIED
    assert _long(rig, 195, 0, 0, 0, 0, NAN, 21.0, 0.0).result == Result.DENIED
    assert len(rig.vehicle.called("set_roi")) == 4


def test_do_land_start_command(rig: Rig) -> None:
    assert _long(rig, 189).result == 0
    assert rig.vehicle.called("start_landing_sequence") == [()]
