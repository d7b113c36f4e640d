"""GPS: the Gps frontend and the u-blox backend (UBX over a UART).

The backend reads every byte the UART has, parses UBX frames (checksum checked, resync after
garbage) and turns each NAV-PVT into a ``GpsSample``: WGS-84 latitude / longitude [deg],
altitude above mean sea level [m], velocity NED [m/s], fix type (0 none, 2 2D, 3 3D: a fix
without gnssFixOK, dead reckoning only or time only reads 0; GNSS + dead reckoning reads 3),
satellites, accuracies [m, m, m/s]. The receiver is detected by its data: the probe succeeds
once a valid UBX frame has arrived, and the frontend keeps probing until then.
"""

from __future__ import annotations

from dataclasses import dataclass

from firmware_emul.drivers.frontend import (
    PROBE_OK,
    ProbeResult,
    SensorBackend,
    SensorFrontend,
)
from firmware_emul.drivers.ubx import CLASS_NAV, ID_NAV_PVT, UbxMessage, UbxParser, decode_nav_pvt
from firmware_emul.hal.serial import Uart
from sitl.samples import GpsSample


@dataclass(frozen=True)
class UbloxSettings:
    """u-blox driver settings: the UART polling period [us] (default 20000: 50 Hz)."""

    period_us: int = 20_000


class UbloxBackend(SensorBackend[GpsSample]):
    """u-blox receiver on a ``Uart`` (see module docstring)."""

    detect_at_runtime = True

    def __init__(self, uart: Uart, settings: UbloxSettings | None = None) -> None:
        settings = settings or UbloxSettings()
        super().__init__(uart, settings.period_us)
        self.uart = uart
        self.parser = UbxParser()
        self._detected = False
        self._queued: list[UbxMessage] = []

    def probe(self) -> ProbeResult:
        if not self._detected:
            self._queued.extend(self.parser.feed(self.uart.read()))
            self._detected = bool(self._queued)
        if not self._detected:
            return ProbeResult(False, f"GPS: no UBX frame received on {self.uart.location}")
        return PROBE_OK

    def update(self) -> list[GpsSample]:
        messages = self._queued + self.parser.feed(self.uart.read())
        self._queued = []
        now = self.now_us()
        out = []
        for msg in messages:
            if msg.msg_class != CLASS_NAV or msg.msg_id != ID_NAV_PVT:
                continue
            try:
                pvt = decode_nav_pvt(msg.payload)
            except ValueError:
                continue
            fix = pvt.fix_type if pvt.gnss_fix_ok and pvt.fix_type in (2, 3) else 0
            if pvt.gnss_fix_ok and pvt.fix_type == 4:
                fix = 3
            out.append(GpsSample(now, pvt.lat_deg, pvt.lon_deg, pvt.h_msl_m, pvt.vel_ned, fix,
                                 pvt.num_sv, pvt.h_acc_m, pvt.v_acc_m, pvt.s_acc_mps))
        return out


class Gps(SensorFrontend[GpsSample]):
    """The GPS frontend: the latest fix and every fix since the last read."""

    def __init__(self, backend: SensorBackend[GpsSample], stale_after_us: int = 1_000_000
                 ) -> None:
        super().__init__("GPS", backend, stale_after_us)
