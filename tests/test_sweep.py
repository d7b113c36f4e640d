"""`gcs sweep` and `gcs tune` (gcs_tools.sweep, gcs_tools.tune, gcs_tools.fleet,
gcs_tools.metrics): the grid and its bad input, the statistics, the runs.csv bytes on 1 and 2
local workers and on a Dask cluster, resuming, a killed local or Dask worker, a changed
scenario, the summary's replay command, and a deterministic tuning.

The flights are a 1.5 m hop of a few simulated seconds; every flight is in-process and in
lockstep, so no assertion races the vehicle's clock against wall time.
"""

from __future__ import annotations

import math
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from gcs_tools.cli import build_parser
from gcs_tools.metrics import FlightRecorder
from gcs_tools.runner import fly
from gcs_tools.scenario import load_scenario, parse_scenario, with_overrides
from gcs_tools.sweep import (
    RunSpec,
    SweepDir,
    SweepError,
    make_grid,
    parse_seeds,
    percentile,
    wilson_interval,
)
from sitl.physics.wind import parse_wind

HOP = """name = "hop"
[vehicle]
seed = 0
[[step]]
mode = "GUIDED"
[[step]]
arm = true
[[step]]
takeoff = 1.5
[[step]]
expect = "relative_alt"
between = [1.2, 1.8]
within = 6.0
[[step]]
expect = "relative_alt"
between = [1.2, 1.8]
for = 0.5
"""

GCS = [sys.executable, "-m", "gcs_tools"]
BIN = Path(sys.executable).parent


@pytest.fixture()
def hop(tmp_path: Path) -> Path:
    path = tmp_path / "hop.toml"
    path.write_text(HOP, encoding="utf-8")
    return path


def gcs(*args: str, timeout: float = 300.0) -> subprocess.CompletedProcess[str]:
    return subprocess.run([*GCS, *args], capture_output=True, text=True, timeout=timeout)


# --- input ---------------------------------------------------------------------------------


def test_seed_ranges() -> None:
    assert parse_seeds("0:100") == range(0, 100)
    assert parse_seeds("7") == range(7, 8)
    for bad in ("5:5", "3:1", "a:b", "-1:3", ""):
        with pytest.raises(SweepError, match="--seeds"):
            parse_seeds(bad)


def test_grid_is_the_cross_product_seeds_innermost(hop: Path) -> None:
    grid = make_grid("0:2", ["PSC_POSZ_P=1,2"], ["3,90", "0,0"])
    runs = grid.runs(load_scenario(hop))
    assert [(r.params, r.wind, r.seed) for r in runs[:3]] == [
        ((("PSC_POSZ_P", 1.0),), "3,90", 0), ((("PSC_POSZ_P", 1.0),), "3,90", 1),
        ((("PSC_POSZ_P", 1.0),), "0,0", 0)]
    assert len(runs) == 8 and len({r.run_id for r in runs}) == 8


@pytest.mark.parametrize(("args", "message"), [
    (["--seeds", "4:4"], "--seeds '4:4': empty range"),
    (["--seeds", "0:2", "--set", "NO_SUCH_PARAM=1,2"], "--set NO_SUCH_PARAM: unknown parameter"),
    (["--seeds", "0:2", "--set", "PSC_POSZ_P=1,x"], "'x' is not a number"),
    (["--seeds", "0:2", "--set", "PSC_POSZ_P=1e9"], "PSC_POSZ_P"),
    (["--seeds", "0:2", "--wind=-3,90"], "speed -3 m/s is negative"),
])
def test_bad_sweep_input_is_one_line(hop: Path, tmp_path: Path, args: list[str],
                                     message: str) -> None:
    done = gcs("sweep", str(hop), *args, "--out", str(tmp_path / "out"))
    assert done.returncode == 2
    assert done.stderr.count("\n") == 1 and message in done.stderr, done.stderr


@pytest.mark.slow  # waits out DaskFleet's 10 s connect timeout
def test_unreachable_scheduler_is_one_line(hop: Path, tmp_path: Path) -> None:
    port = _free_port()
    done = gcs("sweep", str(hop), "--seeds", "0:1", "--scheduler", f"tcp://127.0.0.1:{port}",
               "--out", str(tmp_path / "out"))
    assert done.returncode == 2, done.stderr
    assert done.stderr.count("\n") == 1
    assert f"cannot reach the Dask scheduler at tcp://127.0.0.1:{port}" in done.stderr


def test_bad_tune_input_is_one_line(hop: Path, tmp_path: Path) -> None:
    for args, message in ((["--param", "PSC_POSZ_P=2:1"], "needs finite LOW < HIGH"),
                          (["--param", "NOPE=0:1"], "--param NOPE: unknown parameter"),
                          (["--param", "PSC_POSZ_P=0.5:2", "--cost", "speed"],
                           "unknown metric 'speed'")):
        done = gcs("tune", str(hop), *args, "--out", str(tmp_path / "t"))
        assert done.returncode == 2 and done.stderr.count("\n") == 1, done.stderr
        assert message in done.stderr


def test_a_changed_scenario_is_detected(hop: Path, tmp_path: Path) -> None:
    SweepDir(tmp_path / "out", load_scenario(hop))
    SweepDir(tmp_path / "out", load_scenario(hop))  # the same scenario resumes
    hop.write_text(HOP.replace("takeoff = 1.5", "takeoff = 1.6"), encoding="utf-8")
    with pytest.raises(SweepError, match="another version of the scenario"):
        SweepDir(tmp_path / "out", load_scenario(hop))


# --- statistics ----------------------------------------------------------------------------


def test_wilson_interval() -> None:
    # The Wilson score interval worked by hand, z = 1.96: 0 of 10 -> [0, 0.2775];
    # 97 of 100 -> centre 0.95263, half-width 0.03713 -> [0.9155, 0.9898].
    low, high = wilson_interval(0, 10)
    assert low == 0.0 and high == pytest.approx(0.2775, abs=1e-4)
    low, high = wilson_interval(97, 100)
    assert (low, high) == (pytest.approx(0.9155, abs=1e-4), pytest.approx(0.9898, abs=1e-4))
    assert wilson_interval(5, 5)[1] == 1.0


def test_percentile_matches_numpy_and_skips_nan() -> None:
    values = [3.0, 1.0, math.nan, 4.0, 1.5, 9.0, 2.6]
    finite = [v for v in values if math.isfinite(v)]
    for q in (0, 5, 25, 50, 75, 95, 100):
        assert percentile(values, q) == pytest.approx(float(np.percentile(finite, q)))
    assert math.isnan(percentile([math.nan], 50))


# --- flights -------------------------------------------------------------------------------


@pytest.mark.slow
def test_the_recorder_does_not_change_the_flight(hop: Path, tmp_path: Path) -> None:
    """A sweep run is the flight of `gcs fly --seed S --set ... --wind ...`: the same fly()
    on the same with_overrides(); the recorder reads only (same truth.csv bytes)."""
    scenario = with_overrides(load_scenario(hop), (("PSC_POSZ_P", 1.5),), "2,90")
    fly(scenario, seed=3, log_dir=tmp_path / "plain")
    recorder = FlightRecorder()
    fly(scenario, seed=3, log_dir=tmp_path / "recorded", on_exchange=recorder)
    plain = (tmp_path / "plain" / "truth.csv").read_bytes()
    assert plain == (tmp_path / "recorded" / "truth.csv").read_bytes()
    assert len(recorder.t_s) > 1000
    spec = RunSpec(load_scenario(hop), 3, (("PSC_POSZ_P", 1.5),), "2,90")
    args = build_parser().parse_args(spec.replay_command(str(hop)).split()[1:])
    assert (args.seed, args.set_params, args.wind) == (3, [("PSC_POSZ_P", 1.5)], "2,90")


def _sweep(hop: Path, out: Path, *fleet: str) -> subprocess.CompletedProcess[str]:
    return gcs("sweep", str(hop), "--seeds", "0:3", "--set", "PSC_POSZ_P=1,1.5", *fleet,
               "--out", str(out))


@pytest.fixture()
def reference(hop: Path, tmp_path: Path) -> bytes:
    """runs.csv of the 6-run sweep on one local worker."""
    done = _sweep(hop, tmp_path / "one", "--workers", "1")
    assert done.returncode in (0, 1), done.stderr
    return (tmp_path / "one" / "runs.csv").read_bytes()


@pytest.mark.slow
def test_two_workers_same_table_resume_and_summary(hop: Path, tmp_path: Path,
                                                   reference: bytes) -> None:
    done = _sweep(hop, tmp_path / "two", "--workers", "2")
    assert done.returncode in (0, 1), done.stderr
    out = tmp_path / "two"
    assert (out / "runs.csv").read_bytes() == reference
    rows = reference.decode().splitlines()
    assert len(rows) == 7
    assert rows[0].startswith("seed,passed,failed_checks,PSC_POSZ_P,s4_relative_alt,")
    assert [row.split(",")[:4:3] for row in rows[1:]] == [
        ["0", "1"], ["1", "1"], ["2", "1"], ["0", "1.5"], ["1", "1.5"], ["2", "1.5"]]
    summary = (out / "summary.md").read_text()
    assert "6 runs; passed" in summary and "Wilson interval" in summary
    assert f"`gcs fly {hop} --seed " in summary and "--set PSC_POSZ_P=" in summary
    assert summary in done.stdout
    for png in ("bands.png", "histograms.png"):
        assert (out / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "sweep: 6/6 runs" in done.stderr and "ETA" in done.stderr
    again = _sweep(hop, out, "--workers", "2")
    assert "6 of 6 runs already in" in again.stderr and "sweep: 1/6" not in again.stderr
    assert (out / "runs.csv").read_bytes() == reference


def _children(pid: int) -> list[int]:
    import psutil

    return [p.pid for p in psutil.Process(pid).children(recursive=True)
            if "resource_tracker" not in " ".join(p.cmdline())]


def _wait_for_first_run(out: Path, process: subprocess.Popen[str]) -> None:
    deadline = time.monotonic() + 120.0
    while not (out / "runs").exists() or not any((out / "runs").glob("*.json")):
        assert process.poll() is None, process.communicate()
        assert time.monotonic() < deadline, "no run finished"
        time.sleep(0.05)


@pytest.mark.slow
def test_a_killed_local_worker_loses_nothing(hop: Path, tmp_path: Path,
                                             reference: bytes) -> None:
    out = tmp_path / "killed"
    process = subprocess.Popen([*GCS, "sweep", str(hop), "--seeds", "0:3", "--set",
                                "PSC_POSZ_P=1,1.5", "--workers", "2", "--out", str(out)],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        _wait_for_first_run(out, process)
        workers = _children(process.pid)
        assert len(workers) == 2, workers
        os.kill(workers[0], signal.SIGKILL)
        _, stderr = process.communicate(timeout=300)
    finally:
        if process.poll() is None:
            process.kill()
    assert process.returncode in (0, 1), stderr
    assert "a local worker died; flying its runs again" in stderr
    assert (out / "runs.csv").read_bytes() == reference


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.slow
def test_dask_cluster_same_table_and_a_killed_worker(hop: Path, tmp_path: Path,
                                                     reference: bytes) -> None:
    """A real `dask scheduler` and two `dask worker` processes on 127.0.0.1; one worker is
    killed after the first run came back: the table is complete and the same bytes."""
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    started: list[subprocess.Popen[bytes]] = []
    try:
        started.append(subprocess.Popen(
            [str(BIN / "dask"), "scheduler", "--host", "127.0.0.1", "--port", str(port),
             "--no-dashboard"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        for _ in range(2):
            started.append(subprocess.Popen(
                [str(BIN / "dask"), "worker", address, "--nthreads", "1", "--no-nanny",
                 "--no-dashboard", "--host", "127.0.0.1"],
                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=tmp_path))
        from distributed import Client

        with Client(address, timeout=60) as client:
            client.wait_for_workers(2, timeout=120)
        out = tmp_path / "dask"
        sweep = subprocess.Popen([*GCS, "sweep", str(hop), "--seeds", "0:3", "--set",
                                  "PSC_POSZ_P=1,1.5", "--scheduler", address, "--out",
                                  str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                 text=True)
        try:
            _wait_for_first_run(out, sweep)
            started[1].send_signal(signal.SIGKILL)
            _, stderr = sweep.communicate(timeout=300)
        finally:
            if sweep.poll() is None:
                sweep.kill()
        assert sweep.returncode in (0, 1), stderr
        assert (out / "runs.csv").read_bytes() == reference
    finally:
        for process in reversed(started):
            if process.poll() is None:
                process.terminate()
        for process in started:
            try:
                process.wait(timeout=20)
            except subprocess.TimeoutExpired:
                process.kill()


@pytest.mark.slow
def test_tune_is_deterministic_and_writes_its_files(hop: Path, tmp_path: Path) -> None:
    outputs = []
    for name, workers in (("a", "2"), ("b", "1")):
        done = gcs("tune", str(hop), "--param", "PSC_POSZ_P=0.5:2", "--seeds", "0:1",
                   "--cost", "alt_error_m", "--cost", "pos_itae*0.1", "--generations", "1",
                   "--popsize", "2", "--workers", workers, "--out", str(tmp_path / name))
        assert done.returncode == 0, done.stderr
        outputs.append(tmp_path / name)
    a, b = outputs
    for file in ("best.parm", "generations.csv"):
        assert (a / file).read_bytes() == (b / file).read_bytes()
    best = (a / "best.parm").read_text().strip()
    name, value = best.split(",")
    assert name == "PSC_POSZ_P" and 0.5 <= float(value) <= 2.0
    report = (a / "report.md").read_text()
    assert "Cost with the scenario's own values" in report
    assert f"gcs fly {hop} --seed 0 --set PSC_POSZ_P={value}" in report
    assert (a / "response.png").read_bytes()[:4] == b"\x89PNG"


def test_scenario_overrides() -> None:
    scenario = parse_scenario('[vehicle]\nwind = "1,0"\nparams = { PSC_POSZ_P = 1.2 }\n'
                              '[[step]]\nwait = 1\n')
    changed = with_overrides(scenario, (("PSC_POSZ_P", 2.0), ("PSC_VELZ_P", 3.0)), "4,180")
    assert changed.vehicle.steady_wind_nwu == parse_wind("4,180")
    assert dict(changed.vehicle.params) == {"PSC_POSZ_P": 2.0, "PSC_VELZ_P": 3.0}
    assert with_overrides(scenario) == scenario
