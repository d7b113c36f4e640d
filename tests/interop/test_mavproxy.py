"""MAVProxy, headless, flies the vehicle over TCP and over UDP (issue 5).

MAVProxy runs as a user runs it, as its own process reading commands on standard input (its
``--non-interactive`` option stops it reading them, so it is not used), with the vehicle's TCP
server as master, or ``udpin`` on a port the vehicle was given with ``--out``. The test reads
only MAVProxy's console: what it says is what a MAVProxy user sees.
"""

from __future__ import annotations

import pytest

from tests.interop.conftest import (
    MavproxyConsole,
    RunningVehicle,
    VehicleStarter,
    arm_when_ready,
    poll_until,
)

pytestmark = pytest.mark.interop

TAKEOFF_ALT_M = 5.0
RELATIVE_ALT = r"GLOBAL_POSITION_INT \{.*relative_alt : (-?\d+)"


def wait_for_alt(console: MavproxyConsole, above_m: float) -> float:
    """Wait until GLOBAL_POSITION_INT.relative_alt is above ``above_m`` [m]; returns it."""
    found = poll_until(console, "status GLOBAL_POSITION_INT", RELATIVE_ALT,
                       lambda m: int(m.group(1)) / 1000.0 > above_m)
    return int(found.group(1)) / 1000.0


def fly_and_check_params(console: MavproxyConsole, vehicle: RunningVehicle) -> None:
    console.wait_for(rf"online system {vehicle.sysid}\b")
    received = console.wait_for(r"Received (\d+) parameters")
    assert int(received.group(1)) > 50

    mark = console.send("param show SYSID_THISMAV")
    console.wait_for(rf"SYSID_THISMAV\s+{vehicle.sysid}\.0", mark)
    mark = console.send("param show FS_GCS_TIMEOUT")
    console.wait_for(r"FS_GCS_TIMEOUT\s+5\.0", mark)
    mark = console.send("param set FS_GCS_TIMEOUT 7")
    # MAVProxy's cache takes the value from the vehicle's PARAM_VALUE answer
    poll_until(console, "param show FS_GCS_TIMEOUT", r"FS_GCS_TIMEOUT\s+(\d+\.\d+)",
               lambda found: found.group(1) == "7.0")
    mark = console.send("param fetch FS_GCS_TIMEOUT")
    console.wait_for(r"FS_GCS_TIMEOUT = 7\.0", mark)
    assert "Failed to set" not in console.text()

    mark = console.send("mode GUIDED")
    console.wait_for(r"DO_SET_MODE: ACCEPTED", mark)
    console.wait_for(r"Mode GUIDED", mark)
    arm_when_ready(console)
    mark = console.send(f"takeoff {TAKEOFF_ALT_M:g}")
    console.wait_for(r"NAV_TAKEOFF: ACCEPTED", mark)
    alt = wait_for_alt(console, TAKEOFF_ALT_M - 0.5)
    assert alt < TAKEOFF_ALT_M + 1.5, f"climbed past the takeoff altitude: {alt} m"

    mark = console.send("mode LAND")
    console.wait_for(r"DO_SET_MODE: ACCEPTED", mark)
    console.wait_for(r"Mode LAND", mark)
    console.wait_for(r"\bDISARMED\b", mark, 60.0)
    mark = console.send("status GLOBAL_POSITION_INT")
    landed_alt_m = int(console.wait_for(RELATIVE_ALT, mark).group(1)) / 1000.0
    assert abs(landed_alt_m) < 0.5
    assert "ERROR" not in console.text()


def test_mavproxy_over_tcp(start_vehicle: VehicleStarter, mavproxy) -> None:
    vehicle = start_vehicle()
    console = mavproxy(f"tcp:127.0.0.1:{vehicle.tcp_port}")
    fly_and_check_params(console, vehicle)


def test_mavproxy_over_udp(start_vehicle: VehicleStarter, mavproxy) -> None:
    vehicle = start_vehicle(outs=1)
    console = mavproxy(f"udpin:127.0.0.1:{vehicle.out_ports[0]}")
    fly_and_check_params(console, vehicle)
