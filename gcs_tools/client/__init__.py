"""The one MAVLink client of the ground tools, organised by concern as MAVSDK's plugins are.

    from gcs_tools.client import connect

    vehicle = connect("udpin:127.0.0.1:14550", timeout_s=10.0)
    vehicle.action.set_mode("GUIDED"); vehicle.action.arm(); vehicle.action.takeoff(5.0)
    vehicle.telemetry.relative_alt_m
    vehicle.param.set("ANGLE_MAX", 3000); vehicle.mission.upload(items)

- ``core`` (gcs_tools.client.core): the transport and the clock it is given, the vehicle's
  ids, our heartbeat, the receive loop and its waits;
- ``telemetry``: the latest state, fed by the core with every message of the vehicle;
- ``action``: commands with COMMAND_ACK handling, arm, disarm, mode, takeoff, land, RTL,
  goto, attitude targets, failure injection;
- ``param``, ``mission``, ``logs``: parameters, the mission protocol, onboard logs.

`connect` opens a pymavlink URL in wall time (the `gcs` commands, the pytest fixture);
`gcs fly` builds a `Vehicle` on its in-process vehicle in simulated time
(gcs_tools.runner). It knows the vehicle only through MAVLink, with ArduPilot Copter
conventions, so it works against any ArduPilot-style copter.
"""

from __future__ import annotations

import time

from gcs_tools.client.action import Action
from gcs_tools.client.core import (
    DEFAULT_URL,
    CommandRefused,
    Core,
    GcsError,
    MavutilTransport,
    NoHeartbeat,
    VehicleTimeout,
)
from gcs_tools.client.logs import Logs
from gcs_tools.client.mission import Mission
from gcs_tools.client.param import Param

__all__ = ["DEFAULT_URL", "CommandRefused", "GcsError", "NoHeartbeat", "Vehicle",
           "VehicleTimeout", "connect"]


class Vehicle:
    """One vehicle: the ``core`` and a plugin per concern on it (see the module docstring)."""

    def __init__(self, core: Core) -> None:
        self.core = core
        self.telemetry = core.telemetry
        self.action = Action(core)
        self.param = Param(core)
        self.mission = Mission(core)
        self.logs = Logs(core)

    @property
    def target_system(self) -> int | None:
        return self.core.target_system

    def close(self) -> None:
        self.core.close()


def connect(url: str = DEFAULT_URL, timeout_s: float = 10.0, sysid: int | None = None,
            answer_timeout_s: float = 3.0, retry_s: float = 1.0) -> Vehicle:
    """Open a pymavlink connection (``url`` as mavutil takes it: udpin:HOST:PORT,
    udpout:HOST:PORT, tcp:HOST:PORT, a serial device...) and wait up to ``timeout_s`` [s]
    for the heartbeat of a vehicle's autopilot (system ``sysid`` when given); ``timeout_s``
    is then the default wait for a state. Raises NoHeartbeat, or GcsError for a bad URL."""
    transport = MavutilTransport.open(url)
    vehicle = Vehicle(Core(transport, time.monotonic, sysid=sysid, timeout_s=timeout_s,
                           answer_timeout_s=answer_timeout_s, retry_s=retry_s))
    vehicle.core.heartbeat_on = False  # as a GCS does: speak once the vehicle is heard
    try:
        vehicle.core.connect(timeout_s, url)
    except BaseException:
        vehicle.close()
        raise
    vehicle.core.heartbeat_on = True
    return vehicle
