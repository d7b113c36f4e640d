"""MISSION protocol: upload/download/clear/set current for mission, fence and rally; NO_SPACE;
re-requests for out-of-sequence items and after a timeout; item checks."""

from __future__ import annotations

import math

import pytest

from firmware_emul.mavlink.missions import ITEM_TIMEOUT_US, MAX_ITEMS
from tests.mavlink_vehicle_double import TICK_US, Rig

NAV_WAYPOINT, FENCE_POLYGON_INCLUSION, RALLY_POINT = 16, 5001, 5100
COMMAND = {0: NAV_WAYPOINT, 1: FENCE_POLYGON_INCLUSION, 2: RALLY_POINT}


@pytest.fixture
def rig():
    r = Rig()
    r.connect()
    yield r
    r.close()


def _wait(rig: Rig, kind: str, max_ticks: int = 3):
    return rig.run_until(lambda m: m.get_type() == kind, max_ticks=max_ticks)[0]


def _send_item(rig: Rig, seq: int, mission_type: int, lat: float = 52.23, z: float = 20.0,
               param1: float = 0.0, command: int | None = None, frame: int = 6) -> None:
    rig.gcs.mav.mission_item_int_send(
        1, 1, seq, frame, COMMAND[mission_type] if command is None else command, 0, 1,
        param1, 0, 0, 0, round(lat * 1e7) + seq, 210100000, z, mission_type)


def _upload(rig: Rig, mission_type: int, count: int) -> int:
    rig.gcs.mav.mission_count_send(1, 1, count, mission_type)
    for seq in range(count):
        request = _wait(rig, "MISSION_REQUEST_INT")
        assert (request.seq, request.mission_type) == (seq, mission_type)
        assert (request.target_system, request.target_component) == (255, 190)
        _send_item(rig, seq, mission_type)
    ack = _wait(rig, "MISSION_ACK")
    assert ack.mission_type == mission_type
    return ack.type


@pytest.mark.parametrize("mission_type", [0, 1, 2])
def test_upload_download_clear(rig: Rig, mission_type: int) -> None:
    assert _upload(rig, mission_type, 3) == 0
    stored = rig.vehicle.missions[mission_type]
    assert [i.seq for i in stored] == [0, 1, 2]
    assert stored[1].x == 522300001 and stored[1].command == COMMAND[mission_type]
    rig.gcs.mav.mission_request_list_send(1, 1, mission_type)
    assert _wait(rig, "MISSION_COUNT").count == 3
    rig.gcs.mav.mission_request_int_send(1, 1, 2, mission_type)
    item = _wait(rig, "MISSION_ITEM_INT")
    assert (item.seq, item.x, item.z, item.mission_type) == (2, 522300002, 20.0, mission_type)
    rig.gcs.mav.mission_request_send(1, 1, 1, mission_type)  # float form
    item = _wait(rig, "MISSION_ITEM")
    assert item.x == pytest.approx(52.2300001, abs=1e-6)
    rig.gcs.mav.mission_request_int_send(1, 1, 3, mission_type)
    assert _wait(rig, "MISSION_ACK").type == 13  # INVALID_SEQUENCE
    rig.gcs.mav.mission_clear_all_send(1, 1, mission_type)
    assert _wait(rig, "MISSION_ACK").type == 0
    assert rig.vehicle.missions[mission_type] == []


def test_float_items_and_zero_count(rig: Rig) -> None:
    rig.gcs.mav.mission_count_send(1, 1, 1, 0)
    _wait(rig, "MISSION_REQUEST_INT")
    rig.gcs.mav.mission_item_send(1, 1, 0, 3, NAV_WAYPOINT, 0, 1, 0, 0, 0, 0, 52.5, 21.5, 30.0)
    assert _wait(rig, "MISSION_ACK").type == 0
    assert rig.vehicle.missions[0][0].x == 525000000
    rig.gcs.mav.mission_count_send(1, 1, 0, 0)
    assert _wait(rig, "MISSION_ACK").type == 0 and rig.vehicle.missions[0] == []


@pytest.mark.parametrize("count", [65535, MAX_ITEMS + 1])
def test_no_space(rig: Rig, count: int) -> None:
    rig.gcs.mav.mission_count_send(1, 1, count, 0)
    assert _wait(rig, "MISSION_ACK").type == 4
    assert not rig.vehicle.called("set_mission")


def test_out_of_sequence_item_is_rerequested(rig: Rig) -> None:
    rig.gcs.mav.mission_count_send(1, 1, 2, 0)
    _wait(rig, "MISSION_REQUEST_INT")
    _send_item(rig, 1, 0)
    assert _wait(rig, "MISSION_REQUEST_INT").seq == 0
    _send_item(rig, 0, 0)
    assert _wait(rig, "MISSION_REQUEST_INT").seq == 1
    _send_item(rig, 1, 0)
    assert _wait(rig, "MISSION_ACK").type == 0
    assert rig.server.stats["mission_item_out_of_sequence"] == 1


def test_missing_item_is_rerequested_after_timeout_then_cancelled(rig: Rig) -> None:
    rig.gcs.mav.mission_count_send(1, 1, 2, 0)
    first = _wait(rig, "MISSION_REQUEST_INT")
    t0 = rig.now_us
    again = _wait(rig, "MISSION_REQUEST_INT", max_ticks=ITEM_TIMEOUT_US // TICK_US + 2)
    assert again.seq == first.seq == 0
    assert ITEM_TIMEOUT_US - 2 * TICK_US <= rig.now_us - t0 <= ITEM_TIMEOUT_US + 2 * TICK_US
    ack = _wait(rig, "MISSION_ACK", max_ticks=6 * ITEM_TIMEOUT_US // TICK_US)
    assert ack.type == 15  # OPERATION_CANCELLED
    assert rig.server.stats["mission_item_retry"] == 5


@pytest.mark.parametrize(("kwargs", "result"), [
    ({"z": math.nan}, 12), ({"param1": math.inf}, 6), ({"param1": math.nan}, 6),
    ({"lat": 95.0}, 10), ({"command": 60000}, 3), ({"frame": 99}, 2),
])
def test_bad_items_refused_with_the_right_error(rig: Rig, kwargs, result: int) -> None:
    rig.gcs.mav.mission_count_send(1, 1, 1, 0)
    _wait(rig, "MISSION_REQUEST_INT")
    _send_item(rig, 0, 0, **kwargs)
    assert _wait(rig, "MISSION_ACK").type == result
    assert not rig.vehicle.called("set_mission") and not rig.vehicle.non_finite


def test_unknown_mission_type_and_busy_upload(rig: Rig) -> None:
    rig.gcs.mav.mission_request_list_send(1, 1, 7)
    assert _wait(rig, "MISSION_ACK").type == 3
    rig.gcs.mav.mission_count_send(1, 1, 2, 0)
    _wait(rig, "MISSION_REQUEST_INT")
    rig.gcs.mav.srcSystem = 200
    rig.gcs.mav.mission_count_send(1, 1, 2, 0)
    assert _wait(rig, "MISSION_ACK").type == 14  # DENIED: another upload in progress


def test_set_current_and_progress_messages(rig: Rig) -> None:
    _upload(rig, 0, 3)
    rig.gcs.mav.mission_set_current_send(1, 1, 1)
    current = rig.run_until(lambda m: m.get_type() == "MISSION_CURRENT" and m.seq == 1)[0]
    assert current.total == 3
    reached = _wait(rig, "MISSION_ITEM_REACHED", max_ticks=600)
    assert reached.seq == 0
    rig.gcs.mav.command_long_send(1, 1, 224, 0, 2, 0, 0, 0, 0, 0, 0)
    ack = rig.run_until(lambda m: m.get_type() == "COMMAND_ACK" and m.command == 224)[0]
    assert ack.result == 0 and rig.vehicle.called("set_mission_current")[-1] == (2,)
    rig.gcs.mav.command_long_send(1, 1, 224, 0, 9, 0, 0, 0, 0, 0, 0)
    ack = rig.run_until(lambda m: m.get_type() == "COMMAND_ACK" and m.command == 224)[0]
    assert ack.result == 2  # DENIED: no item 9


def test_clear_all_types(rig: Rig) -> None:
    for mission_type in (0, 1, 2):
        _upload(rig, mission_type, 1)
    rig.gcs.mav.mission_clear_all_send(1, 1, 255)
    assert _wait(rig, "MISSION_ACK").type == 0
    assert rig.vehicle.missions == {0: [], 1: [], 2: []}


def _upload_items(rig: Rig, items: list[tuple]) -> int:
    """Upload mission items given as (frame, command, p1, p2, p3, p4, x, y, z); the ACK type."""
    rig.gcs.mav.mission_count_send(1, 1, len(items), 0)
    for seq, (frame, command, p1, p2, p3, p4, x, y, z) in enumerate(items):
        request = _wait(rig, "MISSION_REQUEST_INT")
        assert request.seq == seq
        rig.gcs.mav.mission_item_int_send(1, 1, seq, frame, command, 0, 1, p1, p2, p3, p4, x, y,
                                          z, 0)
    return _wait(rig, "MISSION_ACK").type


NAN = math.nan
HOME = (0, 16, 0, 0, 0, 0, 522300000, 210100000, 0.0)


def test_mavsdk_items_with_nan_in_unused_params_are_accepted_and_stored_as_0(rig: Rig) -> None:
    # As MAVSDK 4 builds them: a waypoint with NaN yaw, the speed item of speed_m_s (z NaN),
    # a NAV_DELAY, and set_return_to_launch_after_mission's RTL (param1-4 NaN)
    items = [HOME,
             (6, 16, 0.5, 1.0, 0.0, NAN, 522310000, 210110000, 10.0),
             (2, 178, 1.0, 3.0, -1.0, 0.0, 0, 0, NAN),
             (2, 93, 2.0, -1.0, -1.0, -1.0, 0, 0, 0.0),
             (2, 20, NAN, NAN, NAN, NAN, 0, 0, 0.0)]
    assert _upload_items(rig, items) == 0
    stored = rig.vehicle.called("set_mission")[-1][1]
    assert [i.command for i in stored] == [16, 16, 178, 93, 20]
    assert (stored[1].param1, stored[1].param4) == (0.5, 0.0)
    assert (stored[2].param2, stored[2].z) == (3.0, 0.0)
    assert all(v == 0.0 for v in (stored[4].param1, stored[4].param2, stored[4].param3,
                                  stored[4].param4))
    assert not rig.vehicle.non_finite


@pytest.mark.parametrize(("item", "result"), [
    ((2, 177, 1.0, NAN, 0, 0, 0, 0, 0.0), 2),  # DO_JUMP repeat count: INVALID_PARAM2
    ((2, 177, NAN, 1.0, 0, 0, 0, 0, 0.0), 1),  # DO_JUMP target: INVALID_PARAM1
    ((2, 115, NAN, 0, 0, 0, 0, 0, 0.0), 1),  # CONDITION_YAW angle
    ((2, 178, 1.0, NAN, 0, 0, 0, 0, 0.0), 2),  # DO_CHANGE_SPEED speed
    ((6, 18, 1.0, 0, NAN, 0, 522300000, 210100000, 5.0), 3),  # LOITER_TURNS radius
    ((6, 17, 0, 0, 0, 0, 522300000, 210100000, NAN), 7),  # a location without altitude
    ((2, 20, math.inf, 0, 0, 0, 0, 0, 0.0), 1),  # infinity is never "unset"
    ((2, 178, 1.0, 2.0, 0, 0, 0, 0, math.inf), 7),
])
def test_nan_in_a_param_the_command_reads_is_refused(rig: Rig, item: tuple, result: int) -> None:
    codes = {1: 6, 2: 7, 3: 8, 4: 9, 7: 12}  # MAV_MISSION_INVALID_PARAM1..4, _PARAM7
    assert _upload_items(rig, [HOME, item]) == codes[result]
    assert not rig.vehicle.called("set_mission") and not rig.vehicle.non_finite
