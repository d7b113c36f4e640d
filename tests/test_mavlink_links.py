"""Links: --out parsing, instance defaults, UDP answers every peer, TCP serves several clients
and survives disconnects, and the tlog is readable by pymavlink."""

from __future__ import annotations

import socket
import time

import pytest
from pymavlink import mavutil

from firmware_emul.mavlink.links import InstanceEndpoints, TcpServerLink, parse_out
from firmware_emul.mavlink.tlog import TLOG_EPOCH_US
from tests.mavlink_vehicle_double import Rig


def test_parse_out() -> None:
    assert parse_out("udp:127.0.0.1:14551") == ("127.0.0.1", 14551)
    assert parse_out(" UDP:gcs.local:5 ") == ("gcs.local", 5)
    for bad, text in (("tcp:1.2.3.4:5", "udp:HOST:PORT"), ("udp:1.2.3.4", "udp:HOST:PORT"),
                      ("udp::14550", "empty host"), ("udp:h:x", "not a number"),
                      ("udp:h:0", "outside 1..65535"), ("udp:h:70000", "outside")):
        with pytest.raises(ValueError, match=text):
            parse_out(bad)


def test_instance_defaults() -> None:
    e = InstanceEndpoints.for_instance(2)
    assert e.sysid == 3 and e.tcp_bind == ("127.0.0.1", 5780)
    assert e.udp_targets == (("127.0.0.1", 14550), ("127.0.0.1", 14542))
    with pytest.raises(ValueError, match="instance"):
        InstanceEndpoints.for_instance(-1)


def test_udp_answers_another_peer_on_the_same_socket() -> None:
    rig = Rig()
    try:
        rig.connect()
        other = mavutil.mavlink_connection(f"udpout:127.0.0.1:{rig.link.local_address[1]}",
                                           source_system=254, dialect="ardupilotmega")
        other.mav.command_long_send(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)
        got = []
        for _ in range(20):
            rig.step()
            got += rig.drain(other)
            if any(m.get_type() == "COMMAND_ACK" for m in got):
                break
        ack = next(m for m in got if m.get_type() == "COMMAND_ACK")
        assert ack.target_system == 254
        assert not any(m.get_type() == "COMMAND_ACK" for m in rig.drain())  # only the sender
        rig.run(600)  # telemetry now reaches the new peer too
        assert any(m.get_type() == "HEARTBEAT" for m in rig.drain(other))
        other.close()
    finally:
        rig.close()


def _tcp_client(port: int):
    conn = mavutil.mavlink_connection(f"tcp:127.0.0.1:{port}", source_system=255,
                                      dialect="ardupilotmega", autoreconnect=False)
    return conn


def test_tcp_several_clients_and_disconnect() -> None:
    tcp = TcpServerLink(("127.0.0.1", 0))
    rig = Rig(extra_links=(tcp,))
    port = tcp.local_address[1]
    try:
        first, second = _tcp_client(port), _tcp_client(port)
        beats = {id(first): 0, id(second): 0}
        for _ in range(600):
            rig.step()
            for conn in (first, second):
                beats[id(conn)] += sum(m.get_type() == "HEARTBEAT" for m in rig.drain(conn))
        assert tcp.peer_count == 2 and min(beats.values()) >= 1
        first.close()
        second.mav.command_long_send(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)
        acks = []
        for _ in range(50):
            rig.step()
            acks += [m for m in rig.drain(second) if m.get_type() == "COMMAND_ACK"]
            time.sleep(0.0005)
        assert len(acks) == 1 and tcp.peer_count == 1
        assert rig.server.stats["peer_closed"] == 1
        raw = socket.create_connection(("127.0.0.1", port))
        raw.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, b"\x01\x00\x00\x00\x00\x00\x00\x00")
        rig.step(3)
        raw.close()  # a reset, not a clean close
        rig.step(3)
        assert tcp.peer_count == 1
        second.close()
    finally:
        rig.close()


def test_tlog_readable_by_pymavlink(tmp_path) -> None:
    rig = Rig(tlog_dir=str(tmp_path))
    try:
        rig.connect()
        rig.gcs.mav.command_long_send(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)
        rig.run(500)
    finally:
        rig.close()
    log = mavutil.mavlink_connection(str(tmp_path / "flight.tlog"), dialect="ardupilotmega")
    kinds, stamps = [], []
    while (m := log.recv_match()) is not None:
        kinds.append((m.get_type(), m.get_srcSystem()))
        stamps.append(m._timestamp)
    assert ("COMMAND_LONG", 255) in kinds and ("COMMAND_ACK", 1) in kinds
    assert ("HEARTBEAT", 1) in kinds and ("ATTITUDE", 1) in kinds
    assert stamps == sorted(stamps)
    assert TLOG_EPOCH_US / 1e6 <= stamps[0] and stamps[-1] <= TLOG_EPOCH_US / 1e6 + 2.0


def test_a_taken_tcp_port_is_one_line_naming_it() -> None:
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as holder:
        holder.bind(("127.0.0.1", 0))
        holder.listen()
        port = holder.getsockname()[1]
        with pytest.raises(OSError) as err:
            TcpServerLink(("127.0.0.1", port))
    assert str(err.value) == (f"cannot listen on TCP 127.0.0.1:{port}: Address already in use "
                              "(another vehicle on this instance?)")
