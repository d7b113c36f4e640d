"""The core of the MAVLink client: one vehicle, its target ids, our heartbeat, the receive loop.

A `Core` knows two things it is given: a transport (`Transport`: a pymavlink packer whose
``*_send`` methods reach the vehicle, and ``receive(max_wait_s)``, the messages that came) and
a clock (seconds, any origin). Everything else of the client (telemetry, action, param,
mission, logs) waits only through the core, so the same code runs

- on a pymavlink connection in wall time (`MavutilTransport`, the clock `time.monotonic`):
  the `gcs` commands and the pytest fixture;
- on `gcs fly`'s in-process vehicle in simulated time, where ``receive`` steps the vehicle
  one lockstep exchange and the clock is the simulation's (gcs_tools.runner).

The vehicle is the first autopilot whose HEARTBEAT the core hears (component 1, autopilot not
INVALID, type not GCS; system ``sysid`` when given). Only that component's messages reach the
telemetry and the waits. Our GCS heartbeat (system 255, MAV_TYPE_GCS) goes out once a clock
second while ``heartbeat_on``. Units: seconds of the injected clock.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any, Protocol

from gcs_tools.client.dialect import mavlink, mavutil
from gcs_tools.client.telemetry import Telemetry

DEFAULT_URL = "udpin:127.0.0.1:14550"
"""Where a vehicle sends to a ground station by default (QGroundControl's port)."""

GCS_SYSTEM_ID = 255
"""Our MAVLink system id: ArduPilot's default SYSID_MYGCS."""
GCS_COMPONENT_ID = mavlink.MAV_COMP_ID_MISSIONPLANNER  # 190

HEARTBEAT_PERIOD_S = 1.0
"""Our GCS heartbeat period [s of the clock]."""


class GcsError(Exception):
    """Base of the errors of this client; the message is meant for the user."""


class NoHeartbeat(GcsError):
    """No heartbeat from a vehicle's autopilot within the timeout."""


class VehicleTimeout(GcsError):
    """The vehicle did not answer, or a state was not reached, in time."""


class VehicleSilent(GcsError):
    """Nothing came from the vehicle for the transport's ``silence_s``."""


class DeadlinePassed(GcsError):
    """The core's ``deadline_s`` passed (a `gcs fly` scenario's overall time limit)."""


class CommandRefused(GcsError):
    """The vehicle refused: `result` is the result name, `texts` the STATUSTEXTs with it."""

    def __init__(self, what: str, result: str, texts: tuple[str, ...] | list[str] = ()) -> None:
        self.what = what
        self.result = result
        self.texts = tuple(texts)
        reason = f": {'; '.join(self.texts)}" if self.texts else ""
        super().__init__(f"{what} refused: {result}{reason}")


class Transport(Protocol):
    """Bytes to one vehicle and the messages that come back.

    ``mav``: a pymavlink MAVLink packer (source 255/190) whose ``*_send`` methods reach the
    vehicle. ``receive(max_wait_s)``: the parsed messages that came (BAD_DATA left out),
    waiting at most ``max_wait_s`` [s] for the first; a lockstep transport advances its
    vehicle one exchange instead and ignores the wait.
    """

    mav: Any

    def receive(self, max_wait_s: float) -> list: ...

    def close(self) -> None: ...


class MavutilTransport:
    """A pymavlink connection (``master``) as a Transport.

    ``silence_s``: when nothing came for this long [s, wall], ``receive`` raises
    VehicleSilent (None: wait for ever; the caller's timeouts decide).
    """

    def __init__(self, master: mavutil.mavfile, silence_s: float | None = None) -> None:
        self.master = master
        self.mav = master.mav
        self.silence_s = silence_s
        self._last_heard = time.monotonic()

    @classmethod
    def open(cls, url: str, silence_s: float | None = None) -> MavutilTransport:
        """Open ``url`` as mavutil takes it (udpin:HOST:PORT, udpout:HOST:PORT,
        tcp:HOST:PORT, a serial device...); GcsError for a URL that cannot be opened."""
        try:
            master = mavutil.mavlink_connection(url, source_system=GCS_SYSTEM_ID,
                                                source_component=GCS_COMPONENT_ID,
                                                dialect="ardupilotmega", autoreconnect=False)
        except Exception as error:  # pymavlink raises what the transport raises
            raise GcsError(f"cannot open {url!r}: {error}") from None
        return cls(master, silence_s)

    def receive(self, max_wait_s: float) -> list:
        messages = []
        msg = self.master.recv_match(blocking=True, timeout=max(0.0, max_wait_s))
        while msg is not None:
            if msg.get_type() != "BAD_DATA":
                messages.append(msg)
            msg = self.master.recv_match(blocking=False)
        now = time.monotonic()
        if messages:
            self._last_heard = now
        elif self.silence_s is not None and now - self._last_heard > self.silence_s:
            raise VehicleSilent(f"the vehicle has been silent for {self.silence_s:g} s")
        return messages

    def close(self) -> None:
        if self.master.logfile is not None:
            self.master.logfile.close()
        self.master.close()


class Core:
    """One vehicle on a transport, in the time of a clock (see the module docstring).

    Args:
        transport: where messages go and come from.
        clock: the current time [s]; waits and heartbeats count in it.
        sysid: accept only this system id as the vehicle (None: the first autopilot heard).
        timeout_s: default wait for a state (armed, a mode, an altitude) [s].
        answer_timeout_s: default time a command or request is retried without an answer [s].
        retry_s: a request without an answer is sent again after this long [s].
        settle_s: how long to go on receiving after a refusal, for the STATUSTEXT that
            explains it [s].
    """

    def __init__(self, transport: Transport, clock: Callable[[], float] = time.monotonic,
                 sysid: int | None = None, timeout_s: float = 10.0,
                 answer_timeout_s: float = 3.0, retry_s: float = 1.0,
                 settle_s: float = 0.3) -> None:
        self.transport = transport
        self.mav = transport.mav
        self.clock = clock
        self.sysid = sysid
        self.timeout_s = timeout_s
        self.answer_timeout_s = answer_timeout_s
        self.retry_s = retry_s
        self.settle_s = settle_s
        self.telemetry = Telemetry()
        self.target_system: int | None = None
        self.target_component = mavlink.MAV_COMP_ID_AUTOPILOT1
        self.heartbeat_on = True
        self.deadline_s = math.inf
        self.started_s = clock()
        self._next_heartbeat_s = -math.inf

    @property
    def now_s(self) -> float:
        return self.clock()

    @property
    def boot_ms(self) -> int:
        """Our time_boot_ms: clock milliseconds since this core was made, as uint32."""
        return int((self.clock() - self.started_s) * 1000) & 0xFFFFFFFF

    def close(self) -> None:
        self.transport.close()

    def send_heartbeat_now(self) -> None:
        """Send our heartbeat at the next tick (after a ``heartbeat_on`` change)."""
        self._next_heartbeat_s = self.clock()

    def _is_vehicle_heartbeat(self, msg) -> bool:
        return (msg.get_type() == "HEARTBEAT"
                and msg.get_srcComponent() == mavlink.MAV_COMP_ID_AUTOPILOT1
                and msg.autopilot != mavlink.MAV_AUTOPILOT_INVALID
                and msg.type != mavlink.MAV_TYPE_GCS
                and (self.sysid is None or msg.get_srcSystem() == self.sysid))

    def tick(self, max_wait_s: float = math.inf) -> list:
        """Send our heartbeat when due, receive once (waiting at most ``max_wait_s``, and
        never past the next heartbeat), and return the vehicle's messages of this tick (each
        has updated the telemetry). DeadlinePassed after ``deadline_s``."""
        now = self.clock()
        if self.heartbeat_on and now >= self._next_heartbeat_s:
            self.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID,
                                    0, 0, mavlink.MAV_STATE_ACTIVE)
            self._next_heartbeat_s = now + HEARTBEAT_PERIOD_S
        wait = max_wait_s
        if self.heartbeat_on:
            wait = min(wait, self._next_heartbeat_s - now)
        messages = self.transport.receive(max(0.0, wait))
        now = self.clock()
        received = []
        for msg in messages:
            if self.target_system is None:
                if not self._is_vehicle_heartbeat(msg):
                    continue
                self.target_system = msg.get_srcSystem()
            if (msg.get_srcSystem() == self.target_system
                    and msg.get_srcComponent() == self.target_component):
                self.telemetry.update(msg, now)
                received.append(msg)
        if now > self.deadline_s:
            raise DeadlinePassed(f"deadline {self.deadline_s:g} s passed")
        return received

    def connect(self, timeout_s: float, what: str = "") -> int:
        """Tick until the vehicle's heartbeat (the target system, returned); NoHeartbeat
        naming ``what`` (where we listen) after ``timeout_s``."""
        end = self.clock() + timeout_s
        while self.target_system is None:
            if self.clock() >= end:
                who = "a vehicle" if self.sysid is None else f"system {self.sysid}"
                where = f" on {what}" if what else ""
                raise NoHeartbeat(f"no heartbeat from {who}{where} within {timeout_s:g} s")
            self.tick(end - self.clock())
        return self.target_system

    def wait_for(self, predicate: Callable[[Any], bool], seconds: float):
        """Tick until a message of the vehicle matches (returned) or ``seconds`` pass (None).
        Only messages of the ticks after the call count: an answer to something sent just
        before cannot have come earlier."""
        end = self.clock() + seconds
        while self.clock() < end - 1e-9:
            for msg in self.tick(end - self.clock()):
                if predicate(msg):
                    return msg
        return None

    def wait_until(self, condition: Callable[[Telemetry], bool], seconds: float,
                   what: str) -> None:
        """Tick until ``condition(telemetry)`` holds; VehicleTimeout naming ``what`` after
        ``seconds``."""
        if condition(self.telemetry):
            return
        if self.wait_for(lambda _msg: condition(self.telemetry), seconds) is None:
            raise VehicleTimeout(f"timed out after {seconds:g} s waiting for {what}")

    def run_for(self, seconds: float) -> None:
        """Tick (receive and aggregate) for ``seconds``."""
        end = self.clock() + seconds
        while self.clock() < end - 1e-9:
            self.tick(end - self.clock())

    def texts_since(self, since_s: float) -> list[str]:
        """The warnings and errors the vehicle sent since ``since_s`` (Telemetry.texts_since)."""
        return self.telemetry.texts_since(since_s)


def is_message(msg, kinds: str | tuple[str, ...], mission_type: int | None = None) -> bool:
    """Whether ``msg`` is of type ``kinds`` (one or a tuple) and, when given, of
    ``mission_type`` (MISSION_* messages; absent means 0, MAVLink 1)."""
    wanted = (kinds,) if isinstance(kinds, str) else kinds
    if msg.get_type() not in wanted:
        return False
    return mission_type is None or getattr(msg, "mission_type", 0) == mission_type


def check_finite(**values: float) -> None:
    """ValueError naming the first value that is not a finite number."""
    for name, value in values.items():
        if not isinstance(value, int | float) or not math.isfinite(value):
            raise ValueError(f"{name} must be a finite number, got {value!r}")
