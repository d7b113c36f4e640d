"""QGroundControl's initial-connect sequence, step by step, from a pymavlink ground station
(CLIENTS.md, "QGroundControl initial connect"), over UDP as QGC connects (the vehicle is given
an ``--out`` to a free port; 14550 is left to a real QGC).

Each step has QGC's patience, in wall time: a command's ACK within 1 s (QGC re-sends after
about 1 s), the whole parameter list within 10 s.
"""

from __future__ import annotations

import struct

import pytest

from tests.interop.conftest import GroundLink, VehicleStarter, mavutil

pytestmark = pytest.mark.interop

ML = mavutil.mavlink
ACK_TIMEOUT_S = 1.0
PARAM_LIST_TIMEOUT_S = 10.0
REQUIRED_CAPABILITIES = {
    "MAVLINK2": ML.MAV_PROTOCOL_CAPABILITY_MAVLINK2,
    "MISSION_INT": ML.MAV_PROTOCOL_CAPABILITY_MISSION_INT,
    "COMMAND_INT": ML.MAV_PROTOCOL_CAPABILITY_COMMAND_INT,
    "PARAM_FLOAT": ML.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT,
    "SET_ATTITUDE_TARGET": ML.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET,
}
FTP_HEADER = struct.Struct("<HBBBBBBI")
FTP_OPEN_FILE_RO, FTP_NAK, FTP_FILE_NOT_FOUND = 4, 129, 10
PREARM_CHECK_BIT = ML.MAV_SYS_STATUS_PREARM_CHECK

# REQUEST_DATA_STREAM groups and rates [Hz] as QGC's ArduPilot plugin asks for them
DATA_STREAMS = (
    (ML.MAV_DATA_STREAM_RAW_SENSORS, 2), (ML.MAV_DATA_STREAM_EXTENDED_STATUS, 2),
    (ML.MAV_DATA_STREAM_RC_CHANNELS, 2), (ML.MAV_DATA_STREAM_POSITION, 3),
    (ML.MAV_DATA_STREAM_EXTRA1, 10), (ML.MAV_DATA_STREAM_EXTRA2, 10),
    (ML.MAV_DATA_STREAM_EXTRA3, 3),
)


def connect_identity(gcs: GroundLink) -> None:
    hb = gcs.wait("HEARTBEAT", timeout=10.0, what="from the autopilot")
    assert (hb.type, hb.autopilot) == (ML.MAV_TYPE_QUADROTOR, ML.MAV_AUTOPILOT_ARDUPILOTMEGA)
    assert hb.base_mode & ML.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    assert not hb.base_mode & ML.MAV_MODE_FLAG_SAFETY_ARMED
    assert hb.system_status == ML.MAV_STATE_STANDBY
    assert hb.get_header().srcSystem == gcs.target


def autopilot_version(gcs: GroundLink) -> None:
    for command in (ML.MAV_CMD_REQUEST_MESSAGE, ML.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES):
        params = (ML.MAVLINK_MSG_ID_AUTOPILOT_VERSION,) if command == 512 else (1,)
        ack = gcs.command(command, *params, timeout=ACK_TIMEOUT_S)
        assert ack.result == ML.MAV_RESULT_ACCEPTED
        version = gcs.wait("AUTOPILOT_VERSION", timeout=ACK_TIMEOUT_S)
        missing = [n for n, bit in REQUIRED_CAPABILITIES.items()
                   if not version.capabilities & bit]
        assert not missing, f"AUTOPILOT_VERSION lacks capabilities {missing}"
        assert version.flight_sw_version & 0xFF == 255  # FIRMWARE_VERSION_TYPE_OFFICIAL
        assert version.flight_sw_version >> 24 >= 4  # ArduCopter 4.x: QGC's current plugin
        assert version.uid != 0


def optional_messages(gcs: GroundLink) -> None:
    """PROTOCOL_VERSION, AVAILABLE_MODES and the component metadata: answered or refused at
    once, never left to time out."""
    for message_id in (300, 435, 397, 395):
        ack = gcs.command(ML.MAV_CMD_REQUEST_MESSAGE, message_id, timeout=ACK_TIMEOUT_S)
        assert ack.result in (ML.MAV_RESULT_ACCEPTED, ML.MAV_RESULT_UNSUPPORTED), (
            f"REQUEST_MESSAGE {message_id}: result {ack.result}")


def ftp_param_file_refused(gcs: GroundLink) -> None:
    path = b"@PARAM/param.pck"
    request_seq = 7
    payload = FTP_HEADER.pack(request_seq, 0, FTP_OPEN_FILE_RO, len(path), 0, 0, 0, 0) + path
    gcs.mav.file_transfer_protocol_send(0, gcs.target, 1, list(payload.ljust(251, b"\0")))
    reply = gcs.wait("FILE_TRANSFER_PROTOCOL", timeout=ACK_TIMEOUT_S)
    seq, _session, opcode, size, req_opcode = FTP_HEADER.unpack_from(bytes(reply.payload))[:5]
    data0 = bytes(reply.payload)[FTP_HEADER.size]
    assert (opcode, req_opcode, size, data0, seq) == (
        FTP_NAK, FTP_OPEN_FILE_RO, 1, FTP_FILE_NOT_FOUND, request_seq + 1)
    assert (reply.target_system, reply.target_component) == (255, 190)


def parameter_list(gcs: GroundLink) -> dict[str, float]:
    gcs.mav.param_request_list_send(gcs.target, 1)
    first = gcs.wait("PARAM_VALUE", timeout=ACK_TIMEOUT_S, what="(first of the list)")
    count = first.param_count
    assert count > 50
    values = {first.param_index: first}
    while len(values) < count:
        pv = gcs.wait("PARAM_VALUE", timeout=PARAM_LIST_TIMEOUT_S,
                      what=f"(have {len(values)} of {count})")
        assert pv.param_count == count, "param_count changed during the list"
        assert 0 <= pv.param_index < count
        values[pv.param_index] = pv
    assert sorted(values) == list(range(count))
    names = [v.param_id for v in values.values()]
    assert len(set(names)) == count, "a name appears at two indices"
    by_name = {v.param_id: v.param_value for v in values.values()}
    assert by_name["SYSID_THISMAV"] == gcs.target
    # QGC re-requests a gap by index, and reads a single one by name
    gcs.mav.param_request_read_send(gcs.target, 1, b"", count - 1)
    last = gcs.wait("PARAM_VALUE", lambda p: p.param_index == count - 1, ACK_TIMEOUT_S)
    assert last.param_id == values[count - 1].param_id
    gcs.mav.param_request_read_send(gcs.target, 1, b"SYSID_MYGCS", -1)
    mygcs = gcs.wait("PARAM_VALUE", lambda p: p.param_id == "SYSID_MYGCS", ACK_TIMEOUT_S)
    assert mygcs.param_value == 255.0
    return by_name


def mission_lists(gcs: GroundLink) -> None:
    for mission_type in (ML.MAV_MISSION_TYPE_MISSION, ML.MAV_MISSION_TYPE_FENCE,
                         ML.MAV_MISSION_TYPE_RALLY):
        gcs.mav.mission_request_list_send(gcs.target, 1, mission_type)
        count = gcs.wait("MISSION_COUNT", lambda m, t=mission_type: m.mission_type == t,
                         ACK_TIMEOUT_S, f"of mission_type {mission_type}")
        assert count.count == 0  # a fresh vehicle: no mission, fence or rally points stored
        assert (count.target_system, count.target_component) == (255, 190)
        gcs.mav.mission_ack_send(gcs.target, 1, ML.MAV_MISSION_ACCEPTED, mission_type)


def streams(gcs: GroundLink) -> None:
    for stream_id, rate_hz in DATA_STREAMS:
        gcs.mav.request_data_stream_send(gcs.target, 1, stream_id, rate_hz, 1)
    for message_id in (ML.MAVLINK_MSG_ID_HOME_POSITION, ML.MAVLINK_MSG_ID_EXTENDED_SYS_STATE):
        ack = gcs.command(ML.MAV_CMD_SET_MESSAGE_INTERVAL, message_id, 1_000_000,
                          timeout=ACK_TIMEOUT_S)
        assert ack.result == ML.MAV_RESULT_ACCEPTED


def display_messages(gcs: GroundLink) -> None:
    """What QGC's instruments show; each must arrive (a few simulated seconds at most)."""
    gcs.wait("ATTITUDE", timeout=5.0)
    gcs.wait("VFR_HUD", timeout=5.0)
    gcs.wait("GLOBAL_POSITION_INT", lambda m: (m.lat, m.lon) != (0, 0), 5.0, "with a position")
    gcs.wait("GPS_RAW_INT", lambda m: m.fix_type >= 3, 10.0, "with a 3D fix")
    status = gcs.wait("SYS_STATUS", lambda m: m.voltage_battery > 0, 5.0)
    assert 0 <= status.battery_remaining <= 100
    battery = gcs.wait("BATTERY_STATUS", timeout=5.0)
    assert battery.voltages[0] > 10_000  # mV: a charged 4S pack
    gcs.wait("HOME_POSITION", timeout=5.0)
    landed = gcs.wait("EXTENDED_SYS_STATE", timeout=5.0)
    assert landed.landed_state == ML.MAV_LANDED_STATE_ON_GROUND
    gcs.wait("SYS_STATUS", lambda m: m.onboard_control_sensors_health & PREARM_CHECK_BIT, 20.0,
             "saying 'ready to fly' (PREARM_CHECK healthy)")


def test_qgc_initial_connect(start_vehicle: VehicleStarter, ground_link) -> None:
    vehicle = start_vehicle(outs=1)
    gcs = ground_link(f"udpin:127.0.0.1:{vehicle.out_ports[0]}", vehicle.sysid)
    connect_identity(gcs)
    autopilot_version(gcs)
    optional_messages(gcs)
    ftp_param_file_refused(gcs)
    parameter_list(gcs)
    mission_lists(gcs)
    streams(gcs)
    display_messages(gcs)
