"""The server's idle updates: an update with nothing due and nothing received returns at once,
and every way work appears between two updates (bytes handed in, a parameter changed, a text
of the vehicle's) still gets it done at the next update."""

from __future__ import annotations

import socket

from pymavlink.dialects.v20 import ardupilotmega

from firmware_emul.mavlink.dialect import new_mavlink
from firmware_emul.mavlink.links import LinkPoller, UdpOutLink
from firmware_emul.mavlink.streams import DEFAULT_RATES_HZ
from tests.mavlink_vehicle_double import TICK_US, Rig

FASTEST_DEFAULT_US = round(1e6 / max(DEFAULT_RATES_HZ.values()))
"""The shortest default stream interval [us] (ATTITUDE at 10 Hz: 100 ms)."""


def _first_update(rig: Rig) -> None:
    """The update at t = 0 (every stream and the HEARTBEAT due), then the clock one tick on."""
    rig.step()
    assert rig.server.alarm.due_us == FASTEST_DEFAULT_US


def test_updates_before_the_next_due_time_build_and_send_nothing() -> None:
    rig = Rig()
    try:
        _first_update(rig)
        builds, sent = rig.vehicle.telemetry_builds, rig.server.sent_count
        rig.step(FASTEST_DEFAULT_US // TICK_US - 1)  # every tick up to the due one
        assert rig.now_us == FASTEST_DEFAULT_US
        assert (rig.vehicle.telemetry_builds, rig.server.sent_count) == (builds, sent)
        rig.step()  # the due tick
        assert rig.vehicle.telemetry_builds == builds + 1 and rig.server.sent_count > sent
    finally:
        rig.close()


def test_a_text_of_the_vehicle_goes_out_at_the_idle_update_it_appears_before() -> None:
    rig = Rig()
    try:
        _first_update(rig)
        rig.clear()
        rig.vehicle.texts.append((4, "Battery low"))
        sent = rig.server.sent_count
        rig.step()
        assert rig.server.sent_count == sent + 1
        texts = [m.text for m in rig.drain() if m.get_type() == "STATUSTEXT"]
        assert texts == ["Battery low"]
    finally:
        rig.close()


def test_bytes_handed_in_between_updates_get_their_work_done_at_the_next() -> None:
    rig = Rig()
    try:
        _first_update(rig)
        client = new_mavlink(255)
        request = client.param_request_list_encode(1, 1).pack(client)
        rig.server.receive_bytes(0, ("127.0.0.1", 1), bytes(request))  # the list is pending
        sent = rig.server.sent_count
        rig.step()  # an idle tick for the streams: the parameter list is due at once
        assert rig.server.sent_count > sent
    finally:
        rig.close()


def test_a_stream_rate_parameter_set_between_updates_takes_effect_at_the_next() -> None:
    rig = Rig()
    try:
        _first_update(rig)
        rig.clear()
        rig.params.set("SR0_RAW_SENS", 10)  # RAW_IMU from off to 10 Hz, outside an update
        rig.step()
        assert "RAW_IMU" in {m.get_type() for m in rig.drain()}
    finally:
        rig.close()


class MemoryLink:
    """An in-process link: no socket, so the poller reads it at every poll."""

    name = "memory"

    def __init__(self) -> None:
        self.inbox: list[bytes] = []
        self.reads = 0

    def receive(self, now_us: int) -> list[tuple[object, bytes]]:
        self.reads += 1
        data, self.inbox = self.inbox, []
        return [("peer", d) for d in data]

    def closed_peers(self) -> list[object]:
        return []

    def close(self) -> None:
        pass


def test_the_poller_reads_the_links_with_something_and_every_in_process_link() -> None:
    quiet, busy = UdpOutLink(("127.0.0.1", 9)), UdpOutLink(("127.0.0.1", 9))
    memory = MemoryLink()
    poller = LinkPoller((quiet, busy, memory))
    sender = ardupilotmega.MAVLink(None, srcSystem=255)
    try:
        assert poller.poll(0) == [] and memory.reads == 1
        frame = bytes(sender.heartbeat_encode(6, 8, 0, 0, 0).pack(sender))
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as peer:
            peer.sendto(frame, busy.local_address)
            inputs = []
            for _ in range(1000):  # the datagram is on loopback: it arrives within a few polls
                inputs = poller.poll(0)
                if inputs:
                    break
            assert [(i.link, [data for _, data in i.received]) for i in inputs] == [(1, [frame])]
        memory.inbox.append(b"abc")
        assert [(i.link, i.received) for i in poller.poll(0)] == [(2, [("peer", b"abc")])]
    finally:
        poller.close()
        quiet.close()
        busy.close()
