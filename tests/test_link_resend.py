"""The re-send timeout learnt from the round trips (RFC 6298 over the lockstep exchanges) and
the one report of sustained loss; a lossy UDP run still gives the in-process trajectory."""

from __future__ import annotations

import logging
import re
import socket

import pytest

from sitl.link import codec
from sitl.link.resend import (
    INITIAL_RESEND_S,
    LOSS_WINDOW,
    MAX_BACKOFF_S,
    MAX_RESEND_S,
    MIN_RESEND_S,
    LossReport,
    ResendTimer,
)
from tests.link_rig import LOOPBACK, CountingFirmware, in_process_trajectory, udp_run


def test_the_timeout_follows_the_round_trips_within_its_bounds() -> None:
    timer = ResendTimer()
    assert timer.timeout_s == INITIAL_RESEND_S and timer.srtt_s is None
    timer.measured(0.004)  # first: srtt = rtt, rttvar = rtt / 2, timeout = srtt + 4 rttvar
    assert timer.srtt_s == 0.004 and timer.rttvar_s == 0.002
    assert timer.timeout_s == pytest.approx(0.012)
    timer.measured(0.002)  # rttvar += (|0.004 - 0.002| - 0.002) / 4; srtt += (0.002 - 0.004) / 8
    assert timer.rttvar_s == pytest.approx(0.002)
    assert timer.srtt_s == pytest.approx(0.00375)
    assert timer.timeout_s == pytest.approx(0.01175)
    for _ in range(200):  # a fast, steady link: the lower bound
        timer.measured(50e-6)
    assert timer.srtt_s == pytest.approx(50e-6, rel=1e-3)
    assert timer.timeout_s == MIN_RESEND_S
    for _ in range(200):  # a very slow firmware: the upper bound
        timer.measured(1.0)
    assert timer.timeout_s == MAX_RESEND_S


def test_each_resend_of_a_frame_doubles_the_wait_up_to_half_a_second() -> None:
    timer = ResendTimer()
    waits = [timer.timeout_s]
    for _ in range(8):
        waits.append(timer.backoff(waits[-1]))
    assert waits[:4] == [0.02, 0.04, 0.08, 0.16]
    assert waits[-1] == MAX_BACKOFF_S and max(waits) == MAX_BACKOFF_S


def test_loss_is_reported_once_per_run_when_a_window_reaches_one_percent() -> None:
    report = LossReport()
    rates = [report.exchange(resent=(i % 200 == 0)) for i in range(LOSS_WINDOW)]  # 0.5 %
    assert rates == [None] * LOSS_WINDOW
    rates = [report.exchange(resent=(i % 10 == 0)) for i in range(LOSS_WINDOW)]  # 10 %
    assert rates[:-1] == [None] * (LOSS_WINDOW - 1) and rates[-1] == pytest.approx(0.1)
    rates = [report.exchange(resent=True) for i in range(2 * LOSS_WINDOW)]
    assert rates == [None] * (2 * LOSS_WINDOW)  # said once


def test_early_resends_answered_late_are_not_loss() -> None:
    report = LossReport()
    for i in range(LOSS_WINDOW - 1):  # a slow firmware: every tenth frame re-sent too early,
        resent = i % 10 == 0  # and the copy answered late from the firmware's cache
        if resent:
            report.late_answer()
        assert report.exchange(resent) is None
    assert report.exchange(False) is None and not report.reported


class TenthSensorFrameLost:
    """A UDP socket (the firmware's) that loses the first copy of every SENSORS frame whose
    number ends in 0: 10 % loss, the same frames every run."""

    def __init__(self) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(LOOPBACK)
        self.lost: set[int] = set()

    def recvfrom(self, n: int):
        while True:
            data, addr = self.sock.recvfrom(n)
            header = codec.decode_header(data)
            if (header.msg_type == codec.SENSORS and header.frame % 10 == 0
                    and header.frame not in self.lost):
                self.lost.add(header.frame)
                continue
            return data, addr

    def __getattr__(self, name: str):
        return getattr(self.sock, name)


def test_ten_percent_loss_is_reported_once_and_changes_nothing(
        caplog: pytest.LogCaptureFixture) -> None:
    lossy = TenthSensorFrameLost()
    firmware = CountingFirmware()
    with caplog.at_level(logging.WARNING, logger="sitl.link"):
        rows, physics, _, _ = udp_run(2.5, firmware, firmware_sock=lossy)
    assert len(lossy.lost) == 125
    assert physics.stats.resends >= 125
    assert firmware.handled == list(range(1, 1251))
    assert rows == in_process_trajectory(2.5)
    reports = [r.getMessage() for r in caplog.records if "sustained loss" in r.getMessage()]
    assert len(reports) == 1, reports
    # 100 of the window's 1000 frames were lost; on a busy machine an early re-send (or a
    # second copy of a lost frame sent before its answer came) moves the estimate a little
    found = re.match(r"physics link: sustained loss: (\d+\.\d) % of the last 1000 exchanges "
                     r"with firmware 'test-firmware' at 127\.0\.0\.1:\d+ lost a datagram",
                     reports[0])
    assert found and 5.0 <= float(found.group(1)) <= 20.0, reports[0]
    assert physics.resend_timer.srtt_s is not None  # learnt from the answered exchanges
