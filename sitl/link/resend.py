"""When the physics re-sends a sensor frame over a lossy link, and when it says the link loses.

A lost datagram (the SENSORS frame or the ACTUATORS answer) costs the lockstep the time until
the frame is re-sent. That time is learnt from the link itself, as TCP learns its
retransmission timeout (RFC 6298): a smoothed round trip ``srtt`` and its mean deviation
``rttvar`` from every exchange answered without a re-send (Karn's rule: the round trip of a
re-sent frame is ambiguous, so it is not measured), and a re-send after
``srtt + 4 rttvar``, bounded to [MIN_RESEND_S, MAX_RESEND_S]. Each further re-send of the same
frame doubles the wait, up to MAX_BACKOFF_S, so a paused peer is not flooded and is reached
again within half a second of waking. The round trip includes the firmware's computation,
so a slow firmware raises the timeout instead of being re-sent to.

Wall-clock time decides only when a frame is re-sent, never what the firmware answers: the
firmware answers a frame it has answered already from its cache.
"""

from __future__ import annotations

INITIAL_RESEND_S = 0.02  #: re-send timeout before any round trip is measured [s, wall]
MIN_RESEND_S = 0.001  #: lower bound of the learnt re-send timeout [s, wall]
MAX_RESEND_S = 0.2  #: upper bound of the learnt re-send timeout [s, wall]
MAX_BACKOFF_S = 0.5  #: upper bound of a doubled re-send timeout [s, wall]
RTT_GAIN = 0.125  #: RFC 6298 alpha: weight of a new round trip in srtt
RTTVAR_GAIN = 0.25  #: RFC 6298 beta: weight of a new deviation in rttvar
RTTVAR_FACTOR = 4.0  #: RFC 6298 K: deviations of margin in the timeout

LOSS_WINDOW = 1000  #: exchanges per loss measurement (2 s of flight at 500 Hz)
LOSS_REPORT_RATE = 0.01  #: share of exchanges re-sent in one window that is reported


class ResendTimer:
    """The re-send timeout of one link end, learnt from its round trips (RFC 6298).

    Args:
        initial_s: the timeout until the first round trip is measured [s, wall].
    """

    def __init__(self, initial_s: float = INITIAL_RESEND_S) -> None:
        self.srtt_s: float | None = None  #: smoothed round trip [s, wall]; None: none yet
        self.rttvar_s = 0.0  #: mean deviation of the round trip [s, wall]
        self.timeout_s = initial_s  #: the wait before the first re-send of a frame [s, wall]

    def measured(self, rtt_s: float) -> None:
        """Record the round trip [s, wall] of an exchange answered without a re-send."""
        srtt = self.srtt_s
        if srtt is None:
            srtt = rtt_s
            self.rttvar_s = 0.5 * rtt_s
        else:
            self.rttvar_s += RTTVAR_GAIN * (abs(srtt - rtt_s) - self.rttvar_s)
            srtt += RTT_GAIN * (rtt_s - srtt)
        self.srtt_s = srtt
        timeout = srtt + RTTVAR_FACTOR * self.rttvar_s
        self.timeout_s = min(max(timeout, MIN_RESEND_S), MAX_RESEND_S)

    def backoff(self, wait_s: float) -> float:
        """The wait [s, wall] before the next re-send of a frame, after waiting ``wait_s``."""
        return min(2.0 * wait_s, MAX_BACKOFF_S)


class LossReport:
    """Estimates the share of exchanges that lost a datagram, per window of LOSS_WINDOW
    exchanges, and says once when a window's share reaches LOSS_REPORT_RATE (sustained loss,
    not a pause: a paused peer costs one re-sent exchange however long it sleeps).

    An exchange that needed a re-send lost its frame or its answer, unless the re-send was
    only early (the firmware was slow): then the firmware answers the copy too, from its
    cache, and that answer arrives late. So the lost exchanges of a window are those re-sent
    less the late answers seen in it."""

    def __init__(self) -> None:
        self.window = LOSS_WINDOW  #: exchanges per measurement
        self.exchanges = 0  #: exchanges in the current window
        self.resent = 0  #: of them, those whose frame was re-sent
        self.late = 0  #: late answers (to copies sent too early) in the current window
        self.reported = False  #: the one report has been given

    def late_answer(self) -> None:
        """Count an answer that came after its frame had been answered."""
        self.late += 1

    def exchange(self, resent: bool) -> float | None:
        """Count one exchange; return the window's share of lost exchanges when it is the
        first window to reach the report rate, else None."""
        self.exchanges += 1
        if resent:
            self.resent += 1
        if self.exchanges < self.window:
            return None
        rate = max(0, self.resent - self.late) / self.exchanges
        self.exchanges = self.resent = self.late = 0
        if self.reported or rate < LOSS_REPORT_RATE:
            return None
        self.reported = True
        return rate
