"""MAVProxy's ``log list`` and ``log download`` get the vehicle's onboard log, byte for byte.

The vehicle starts with LOG_DISARMED 1 (a log from boot); after a few seconds MAVProxy sets
LOG_DISARMED 0, so the log stops growing, then lists and downloads it. The file MAVProxy
writes is compared with the vehicle's ``logs/00000001.BIN``.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.interop.conftest import VehicleStarter, poll_until

pytestmark = pytest.mark.interop


def test_mavproxy_log_list_and_download(start_vehicle: VehicleStarter, mavproxy,
                                        tmp_path: Path) -> None:
    onboard = tmp_path / "onboard-logs"
    vehicle = start_vehicle(params={"LOG_DISARMED": 1}, extra=("--dataflash-dir", str(onboard)))
    console = mavproxy(f"tcp:127.0.0.1:{vehicle.tcp_port}")
    console.wait_for(rf"online system {vehicle.sysid}\b")
    console.wait_for(r"Received (\d+) parameters")
    console.send("param set LOG_DISARMED 0")
    poll_until(console, "param show LOG_DISARMED", r"LOG_DISARMED\s+(\d+\.\d+)",
               lambda found: found.group(1) == "0.0")

    mark = console.send("log list")
    listed = console.wait_for(r"Log 1  numLogs 1 lastLog 1 size (\d+)", mark)
    onboard_file = onboard / "00000001.BIN"
    assert int(listed.group(1)) == onboard_file.stat().st_size > 10_000

    mark = console.send("log download 1 downloaded.bin")
    done = console.wait_for(r"Finished downloading downloaded.bin \((\d+) bytes", mark, 60.0)
    print(done.group(0))
    assert (tmp_path / "downloaded.bin").read_bytes() == onboard_file.read_bytes()
    assert int(done.group(1)) == onboard_file.stat().st_size
