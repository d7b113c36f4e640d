"""`gcs log list|download|erase` against a real vehicle: `sitl` and each `gcs` as
subprocesses on loopback (a free instance from 65, the vehicle's TCP server)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from gcs_tools.pytest_plugin import start_vehicle, stop_vehicle


def gcs(*args: str, url: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "gcs_tools", "--connect", url, *args],
                          capture_output=True, text=True, timeout=120)


@pytest.mark.slow
def test_gcs_log_list_download_erase(tmp_path: Path) -> None:
    params = tmp_path / "log.parm"
    params.write_text("LOG_DISARMED 1\n")  # a log from boot, no flight needed
    vehicle = start_vehicle(tmp_path / "vehicle", speedup=5, args=("--params", str(params)),
                            first_instance=65)
    try:
        url = vehicle.tcp_url
        done = gcs("param", "set", "LOG_DISARMED", "0", url=url)  # the log stops growing
        assert done.returncode == 0, done.stderr
        onboard = tmp_path / "vehicle" / "logs" / "00000001.BIN"

        done = gcs("log", "list", url=url)
        assert done.returncode == 0, done.stderr
        assert done.stdout.split() == ["1", str(onboard.stat().st_size), "bytes"]

        out = tmp_path / "got.bin"
        done = gcs("log", "download", "latest", "-o", str(out), url=url)
        assert done.returncode == 0, done.stderr
        print(done.stdout.strip())
        assert out.read_bytes() == onboard.read_bytes()

        done = gcs("log", "download", "9", url=url)
        assert done.returncode == 1 and "no log 9 on the vehicle (it has 1)" in done.stderr

        done = gcs("log", "erase", url=url)
        assert (done.returncode, done.stdout.strip()) == (0, "logs erased"), done.stderr
        assert not onboard.exists()
        done = gcs("log", "list", url=url)
        assert (done.returncode, done.stdout.strip()) == (0, "no logs"), done.stderr
    finally:
        stop_vehicle(vehicle)


@pytest.mark.parametrize("bad", ["x", "0", "70000"])
def test_gcs_log_download_bad_id_is_a_usage_error(bad: str) -> None:
    done = gcs("log", "download", bad, url="tcp:127.0.0.1:1")
    assert done.returncode == 2 and bad in done.stderr
