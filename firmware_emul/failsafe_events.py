"""The failsafe task (10 Hz): asks every monitor whether something failed or recovered (the
GCS link, the battery, the sensor link, the geofence, the pilot's input, the position
estimate) and acts on each event as ArduCopter does: a STATUSTEXT, the onboard log's ERR, a
mode change (LAND, RTL: the mode's own checks skipped) or a forced disarm.

The monitors with parameters are ``vehicle.failsafe``'s and ``vehicle.fence``'s; the two that
depend only on the flight mode (a lost pilot, a lost position) are here.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from firmware_emul.logger.onboard import failsafe_disarm_method
from firmware_emul.vehicle.failsafe import (
    MAV_SEVERITY_CRITICAL,
    FailsafeAction,
    FailsafeEvent,
)
from firmware_emul.vehicle.fence import zones_from_items
from firmware_emul.vehicle_api import ACCEPTED, CommandOutcome, Result

if TYPE_CHECKING:
    from firmware_emul.firmware import Firmware


#: A pilot input (RC override / MANUAL_CONTROL) older than this is dropped [us].
PILOT_INPUT_TIMEOUT_US = 1_000_000


class FailsafeEvents:
    """The failsafe task of one firmware boot (see the module docstring)."""

    def __init__(self, firmware: Firmware) -> None:
        self.fw = firmware
        #: the EKF failsafe has reported this loss of position (once per loss)
        self.position_lost = False

    def check(self) -> None:
        """One run of the task: every monitor, then each event acted on in order."""
        fw = self.fw
        now = fw.now_us
        armed, landed = fw.arming.armed, fw.landed
        pos_ok = fw.position_valid
        mode = fw.modes.mode
        battery_known = fw.battery_t_us is not None
        events = [
            fw.gcs_failsafe.check(now, mode, armed, landed, pos_ok),
            fw.battery_failsafe.check(now, fw.battery_voltage, fw.consumed_mah, armed,
                                      landed, pos_ok) if battery_known else None,
            fw.battery_failsafe.check_empty(fw.battery_voltage, fw.consumed_mah)
            if battery_known else None,
            fw.sensor_failsafe.check(now, fw.last_sensor_us, armed, landed),
            self._fence_check(armed, landed, pos_ok),
            self._pilot_check(armed, landed),
            self._position_check(armed, landed, pos_ok),
        ]
        for event in events:
            if event is not None:
                self._act(event)

    def _fence_check(self, armed: bool, landed: bool, pos_ok: bool) -> FailsafeEvent | None:
        """The geofence: the altitude above home, the distance from home, and the fence
        mission's zones (placed from the EKF origin, which does not move with home)."""
        fw = self.fw
        if fw.fence.zones is None and fw.missions[1] and fw.frame.origin is not None:
            self.place_fence_zones()
        nav = fw.nav_state()
        home_n, home_e = fw.frame.home_ne
        north, east = (nav.north - home_n, nav.east - home_e) if pos_ok else (0.0, 0.0)
        return fw.fence.check(north, east, nav.altitude, armed, landed, pos_ok,
                              (nav.north, nav.east))

    def place_fence_zones(self) -> CommandOutcome:
        """The fence mission's zones on the origin's plane (None until an origin exists)."""
        fw = self.fw
        if fw.frame.origin is None:
            fw.fence.zones = None
            return ACCEPTED
        try:
            fw.fence.zones = zones_from_items(fw.missions[1], fw.frame.to_local)
        except ValueError as exc:
            fw.fence.zones = ()
            return CommandOutcome(Result.DENIED, f"Fence: {exc}")
        return ACCEPTED

    def _position_check(self, armed: bool, landed: bool, pos_ok: bool) -> FailsafeEvent | None:
        """ArduPilot's EKF failsafe: flying in a mode that needs a position without one
        lands (LAND holds level without a position); reported once per loss."""
        needs = self.fw.flight_mode.info.requires_position
        if not (armed and not landed and needs and not pos_ok):
            if pos_ok:
                self.position_lost = False
            return None
        if self.position_lost:
            return None
        self.position_lost = True
        return FailsafeEvent("EKF", True, FailsafeAction.LAND,
                             "EKF failsafe: position lost; LAND", MAV_SEVERITY_CRITICAL)

    def _pilot_check(self, armed: bool, landed: bool) -> FailsafeEvent | None:
        """A pilot who flew a mode with a manual throttle (STABILIZE) and whose input stopped:
        LAND (ArduPilot's radio failsafe), since that mode has no throttle without a pilot."""
        fw = self.fw
        lost = (armed and not landed and fw.flight_mode.manual_throttle
                and fw.pilot_us >= 0 and fw.now_us - fw.pilot_us > PILOT_INPUT_TIMEOUT_US)
        if not lost:
            return None
        return FailsafeEvent("PILOT", True, FailsafeAction.LAND,
                             "Failsafe: pilot input lost; LAND", MAV_SEVERITY_CRITICAL)

    def _act(self, event: FailsafeEvent) -> None:
        fw = self.fw
        if fw.logger is not None:
            fw.logger.failsafe(event.source, event.triggered)
        fw.text(event.severity, event.message)
        if event.action == FailsafeAction.DISARM:
            fw.commands.disarm_with("Disarming: failsafe", force=True,
                                    method=failsafe_disarm_method(event.source))
        elif event.mode is not None:
            fw.commands.change_mode(event.mode, f"{event.source}_FAILSAFE", ignore_checks=True)
