"""gcs_tools.client by concern, in simulated time on a scripted vehicle (no sockets): the core's
target choice and heartbeat, COMMAND_ACK handling (refusal, retried refusal, silence), COMMAND_INT
scaling, the parameter echo check, and the mission protocol with its last-sequence check."""

from __future__ import annotations

import math
from collections.abc import Callable

import pytest

from gcs_tools.client import CommandRefused, GcsError, Vehicle, VehicleTimeout
from gcs_tools.client.core import Core
from gcs_tools.client.dialect import mavlink
from gcs_tools.missionfiles import MissionItem

TICK_S = 0.01
Reply = Callable[[object, "ScriptedVehicle"], list]


class _Outbox:
    """The file of the client's packer: the bytes it sent, parsed at the next tick."""

    def __init__(self) -> None:
        self.data = bytearray()

    def write(self, data: bytes) -> None:
        self.data += data


class ScriptedVehicle:
    """A Transport and its clock: every receive is one 10 ms tick; what the client sent is
    parsed and kept in ``sent``, and ``reply(message, self)`` (a function of the test) gives
    the vehicle's answers. A HEARTBEAT of system 1, component 1 (GUIDED, disarmed) comes
    every second from t = 0."""

    def __init__(self, reply: Reply | None = None) -> None:
        self._outbox = _Outbox()
        self.mav = mavlink.MAVLink(self._outbox, srcSystem=255, srcComponent=190)
        self._parser = mavlink.MAVLink(None)
        self._packer = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
        self.reply = reply or (lambda msg, vehicle: [])
        self.sent: list = []
        self.ticks = 0
        self._later: list[tuple[object, int, int]] = []

    def now_s(self) -> float:
        return self.ticks * TICK_S

    def later(self, message, system: int = 1, component: int = 1) -> None:
        """Send ``message`` from (system, component) at the next tick."""
        self._later.append((message, system, component))

    def as_vehicle(self, message, system: int = 1, component: int = 1):
        """``message`` packed by (system, component) and parsed back, as the client gets it."""
        packer = mavlink.MAVLink(None, srcSystem=system, srcComponent=component)
        return self._parser.parse_buffer(message.pack(packer))[0]

    def receive(self, max_wait_s: float) -> list:
        out = [self.as_vehicle(*later) for later in self._later]
        self._later.clear()
        if self.ticks % 100 == 0:
            out.append(self.as_vehicle(mavlink.MAVLink_heartbeat_message(
                mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, 1, 4, 3, 3)))
        self.ticks += 1
        data = bytes(self._outbox.data)
        self._outbox.data.clear()
        for msg in self._parser.parse_buffer(data) or []:
            self.sent.append(msg)
            out += [self.as_vehicle(r) for r in self.reply(msg, self)]
        return out

    def close(self) -> None:
        pass

    def sent_of(self, kind: str) -> list:
        return [m for m in self.sent if m.get_type() == kind]


def client_on(vehicle: ScriptedVehicle) -> Vehicle:
    client = Vehicle(Core(vehicle, vehicle.now_s, retry_s=1.0, settle_s=0.1))
    client.core.connect(2.0)
    return client


def ack(result: int) -> Reply:
    """Answer every command with a COMMAND_ACK of ``result``."""
    def reply(msg, vehicle) -> list:
        if msg.get_type() in ("COMMAND_LONG", "COMMAND_INT"):
            return [mavlink.MAVLink_command_ack_message(msg.command, result)]
        return []
    return reply


# --- core ----------------------------------------------------------------------------------


def test_the_vehicle_is_the_first_autopilot_and_only_its_messages_count():
    vehicle = ScriptedVehicle()
    core = Core(vehicle, vehicle.now_s)
    gcs = mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID,
                                            0, 0, 4, 3)
    camera = mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_CAMERA,
                                               mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 0, 4, 3)
    vehicle.ticks = 1  # the first vehicle heartbeat comes at t = 1 s
    vehicle.later(gcs, system=9)
    vehicle.later(camera, component=100)
    core.tick()
    assert core.target_system is None
    assert core.connect(3.0) == 1 and core.target_system == 1
    assert core.telemetry.heartbeats == 1 and core.telemetry.mode == 4


def test_our_heartbeat_goes_out_once_a_clock_second_while_on():
    vehicle = ScriptedVehicle()
    client = client_on(vehicle)
    client.core.run_for(3.0)
    assert len(vehicle.sent_of("HEARTBEAT")) == 4  # t = 0, 1, 2, 3
    client.core.heartbeat_on = False
    client.core.run_for(3.0)
    assert len(vehicle.sent_of("HEARTBEAT")) == 4


# --- action --------------------------------------------------------------------------------


def test_a_refused_command_raises_with_the_result_and_the_vehicles_reason():
    def reply(msg, vehicle) -> list:
        if msg.get_type() != "COMMAND_LONG":
            return []
        vehicle.later(mavlink.MAVLink_statustext_message(
            mavlink.MAV_SEVERITY_CRITICAL, b"PreArm: Gyros inconsistent", 0, 0))
        return [mavlink.MAVLink_command_ack_message(msg.command, mavlink.MAV_RESULT_FAILED)]

    vehicle = ScriptedVehicle(reply)
    client = client_on(vehicle)
    with pytest.raises(CommandRefused) as refused:
        client.action.arm(wait=False)
    assert refused.value.result == "FAILED"
    assert refused.value.texts == ("PreArm: Gyros inconsistent",)
    assert str(refused.value) == "arm refused: FAILED: PreArm: Gyros inconsistent"
    assert len(vehicle.sent_of("COMMAND_LONG")) == 1  # a refusal is not resent


def test_a_refused_command_is_resent_each_second_when_asked_until_accepted():
    answers = [mavlink.MAV_RESULT_TEMPORARILY_REJECTED, mavlink.MAV_RESULT_FAILED,
               mavlink.MAV_RESULT_ACCEPTED]

    def reply(msg, vehicle) -> list:
        if msg.get_type() != "COMMAND_LONG":
            return []
        return [mavlink.MAVLink_command_ack_message(msg.command, answers.pop(0))]

    vehicle = ScriptedVehicle(reply)
    client = client_on(vehicle)
    start = vehicle.now_s()
    client.action.arm(wait=False, retry_refused=True, timeout_s=10.0)
    sends = vehicle.sent_of("COMMAND_LONG")
    assert [m.confirmation for m in sends] == [0, 0, 0]  # answered: no retransmission
    assert vehicle.now_s() - start == pytest.approx(2.0, abs=0.05)


def test_silence_resends_with_a_rising_confirmation_then_times_out():
    vehicle = ScriptedVehicle()
    client = client_on(vehicle)
    with pytest.raises(VehicleTimeout, match="no COMMAND_ACK for mode GUIDED within 3 s"):
        client.action.set_mode("GUIDED", wait=False)
    assert [m.confirmation for m in vehicle.sent_of("COMMAND_LONG")] == [0, 1, 2]


def test_in_progress_keeps_waiting_for_the_final_ack():
    def reply(msg, vehicle) -> list:
        if msg.get_type() != "COMMAND_LONG":
            return []
        vehicle.later(mavlink.MAVLink_command_ack_message(msg.command,
                                                                 mavlink.MAV_RESULT_ACCEPTED))
        return [mavlink.MAVLink_command_ack_message(msg.command, mavlink.MAV_RESULT_IN_PROGRESS)]

    vehicle = ScriptedVehicle(reply)
    client_on(vehicle).action.takeoff(5.0, within=None)
    assert len(vehicle.sent_of("COMMAND_LONG")) == 1


def test_goto_sends_command_int_with_1e7_degree_integers():
    vehicle = ScriptedVehicle(ack(mavlink.MAV_RESULT_ACCEPTED))
    client_on(vehicle).action.goto(52.40312345678, -16.95119, 7.5, within=None)
    [sent] = vehicle.sent_of("COMMAND_INT")
    assert (sent.command, sent.frame) == (mavlink.MAV_CMD_DO_REPOSITION,
                                          mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT)
    assert (sent.x, sent.y, sent.z) == (524031235, -169511900, 7.5)


# --- param ---------------------------------------------------------------------------------


def param_value(name: str, value: float, param_type: int = 9):
    return mavlink.MAVLink_param_value_message(name.encode(), value, param_type, 100, 7)


def test_a_param_the_vehicle_did_not_store_is_refused_with_the_kept_value():
    def reply(msg, vehicle) -> list:
        if msg.get_type() in ("PARAM_REQUEST_READ", "PARAM_SET"):
            if msg.get_type() == "PARAM_SET":
                vehicle.later(mavlink.MAVLink_statustext_message(
                    mavlink.MAV_SEVERITY_WARNING, b"ANGLE_MAX out of range", 0, 0))
            return [param_value("ANGLE_MAX", 3000.0, 4)]
        return []

    vehicle = ScriptedVehicle(reply)
    client = client_on(vehicle)
    with pytest.raises(CommandRefused) as refused:
        client.param.set("ANGLE_MAX", 99999)
    assert str(refused.value) == "set ANGLE_MAX 99999 refused: kept 3000: ANGLE_MAX out of range"
    with pytest.raises(ValueError, match="integer parameter"):
        client.param.set("ANGLE_MAX", 1.5)
    assert client.param.get("ANGLE_MAX").value == 3000


# --- mission -------------------------------------------------------------------------------


ITEMS = [MissionItem(0, 16, 0, 1, 0.0, 0.0, 0.0, 0.0, 52.403, 16.951, 60.0),
         MissionItem(3, 22, 0, 1, 0.0, 0.0, 0.0, math.nan, 0.0, 0.0, 5.0),
         MissionItem(3, 16, 0, 1, 0.0, 0.0, 0.0, 0.0, 52.4031, 16.9512, 5.0),
         MissionItem(3, 21, 0, 1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)]


def mission_vehicle(last_request: int, lose_request: int | None = None) -> ScriptedVehicle:
    """A vehicle that requests items 0..last_request in turn (the request for
    ``lose_request`` is lost once), then ACKs ACCEPTED."""
    lost: list[int] = []

    def reply(msg, vehicle) -> list:
        kind = msg.get_type()
        seq = 0 if kind == "MISSION_COUNT" else msg.seq + 1 if kind == "MISSION_ITEM_INT" \
            else None
        if seq is None:
            return []
        if seq > last_request:
            return [mavlink.MAVLink_mission_ack_message(255, 190, mavlink.MAV_MISSION_ACCEPTED,
                                                        0)]
        if seq == lose_request and not lost:
            lost.append(seq)
            return []
        return [mavlink.MAVLink_mission_request_int_message(255, 190, seq, 0)]

    return ScriptedVehicle(reply)


def test_mission_upload_sends_each_requested_item_and_resends_after_silence():
    vehicle = mission_vehicle(last_request=3, lose_request=2)
    progress: list[tuple[int, int]] = []
    client_on(vehicle).mission.upload(ITEMS, progress=lambda done, n: progress.append((done, n)))
    sent = vehicle.sent_of("MISSION_ITEM_INT")
    assert [m.seq for m in sent] == [0, 1, 1, 2, 3]  # item 1 again: the request for 2 was lost
    assert (sent[0].x, sent[0].y) == (524030000, 169510000)  # global frame: 1e7 deg
    assert progress == [(1, 4), (2, 4), (3, 4), (4, 4)]


def test_mission_upload_accepted_before_the_last_item_is_an_error():
    vehicle = mission_vehicle(last_request=1)
    with pytest.raises(GcsError, match="accepted the mission after item 1 of 4"):
        client_on(vehicle).mission.upload(ITEMS)


def test_mission_upload_refused_names_the_result_and_the_item():
    def reply(msg, vehicle) -> list:
        if msg.get_type() == "MISSION_COUNT":
            return [mavlink.MAVLink_mission_ack_message(255, 190, mavlink.MAV_MISSION_NO_SPACE, 0)]
        return []

    with pytest.raises(CommandRefused, match="mission upload refused: NO_SPACE"):
        client_on(ScriptedVehicle(reply)).mission.upload(ITEMS)


def test_mission_upload_gives_up_after_the_timeout_without_a_request():
    vehicle = ScriptedVehicle()
    with pytest.raises(VehicleTimeout, match="stalled after item -1 of 4"):
        client_on(vehicle).mission.upload(ITEMS, timeout_s=3.0)
    assert len(vehicle.sent_of("MISSION_COUNT")) == 3  # the count, and twice again


def test_mission_download_reads_each_item_back_in_degrees():
    def reply(msg, vehicle) -> list:
        if msg.get_type() == "MISSION_REQUEST_LIST":
            return [mavlink.MAVLink_mission_count_message(255, 190, 2, 0)]
        if msg.get_type() == "MISSION_REQUEST_INT":
            item = ITEMS[msg.seq]
            return [mavlink.MAVLink_mission_item_int_message(
                255, 190, msg.seq, item.frame, item.command, 0, 1, 0, 0, 0, 0,
                round(item.x * 1e7), round(item.y * 1e7), item.z, 0)]
        return []

    vehicle = ScriptedVehicle(reply)
    client = client_on(vehicle)
    items = client.mission.download()
    client.core.tick()  # the vehicle reads the final MISSION_ACK
    assert [(i.command, i.x, i.z) for i in items] == [(16, 52.403, 60.0), (22, 0.0, 5.0)]
    assert [m.type for m in vehicle.sent_of("MISSION_ACK")] == [mavlink.MAV_MISSION_ACCEPTED]
