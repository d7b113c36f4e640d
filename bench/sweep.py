"""What `gcs sweep` gains from more workers: one sweep on 1 and on 2 local workers, and on a
local Dask cluster (a real `dask scheduler` and two `dask worker --nthreads 1` on 127.0.0.1).

Each fleet flies the same sweep into its own fresh folder; the script prints the wall time of
the flights (the fleet's start-up included, the summary and plots not), the speed-up over one
worker, and checks that every fleet wrote the same runs.csv bytes. Run it on an idle machine:
a second worker needs a free core.

    .venv/bin/python bench/sweep.py [--scenario examples/hover_land.toml] [--seeds 0:4]
                                    [--skip-dask]

The issue's figure is ``--seeds 0:100`` (about 330 s of CPU per fleet for hover_land).
"""

from __future__ import annotations

import argparse
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from gcs_tools.fleet import DaskFleet, Fleet, LocalFleet
from gcs_tools.scenario import load_scenario
from gcs_tools.sweep import SweepDir, fly_all, make_grid, runs_table

ROOT = Path(__file__).resolve().parent.parent
BIN = Path(sys.executable).parent


def timed_sweep(scenario_path: Path, seeds: str, fleet: Fleet, out: Path) -> tuple[float, str]:
    """Wall seconds of flying the sweep on ``fleet`` into ``out``, and its runs.csv text."""
    scenario = load_scenario(scenario_path)
    grid = make_grid(seeds, [], [])
    folder = SweepDir(out, scenario)
    wall0 = time.perf_counter()
    try:
        results = fly_all(grid.runs(scenario), folder, fleet, sys.stderr)
    finally:
        fleet.close()
    return time.perf_counter() - wall0, runs_table(grid, results)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def dask_cluster(workers: int) -> tuple[str, list[subprocess.Popen[bytes]]]:
    """A `dask scheduler` and ``workers`` `dask worker` processes on 127.0.0.1."""
    from distributed import Client

    address = f"tcp://127.0.0.1:{_free_port()}"
    port = address.rsplit(":", 1)[1]
    processes = [subprocess.Popen([str(BIN / "dask"), "scheduler", "--host", "127.0.0.1",
                                   "--port", port, "--no-dashboard"],
                                  stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    for _ in range(workers):
        processes.append(subprocess.Popen(
            [str(BIN / "dask"), "worker", address, "--nthreads", "1", "--no-nanny",
             "--no-dashboard", "--host", "127.0.0.1"],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
    with Client(address, timeout=60) as client:
        client.wait_for_workers(workers, timeout=120)
    return address, processes


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", type=Path, default=ROOT / "examples" / "hover_land.toml")
    parser.add_argument("--seeds", default="0:4", help="the sweep's seeds (default 0:4)")
    parser.add_argument("--skip-dask", action="store_true", help="local workers only")
    args = parser.parse_args()
    rows: list[tuple[str, float, str]] = []
    with tempfile.TemporaryDirectory() as tmp:
        for workers in (1, 2):
            wall, table = timed_sweep(args.scenario, args.seeds, LocalFleet(workers),
                                      Path(tmp) / f"local{workers}")
            rows.append((f"{workers} local worker(s)", wall, table))
        if not args.skip_dask:
            address, processes = dask_cluster(2)
            try:
                wall, table = timed_sweep(args.scenario, args.seeds, DaskFleet(address),
                                          Path(tmp) / "dask")
                rows.append(("Dask, 2 workers", wall, table))
            finally:
                for process in reversed(processes):
                    process.terminate()
                for process in processes:
                    try:
                        process.wait(timeout=10)
                    except subprocess.TimeoutExpired:  # a worker still closing gracefully
                        process.kill()
                        process.wait()
    runs = rows[0][2].count("\n") - 1
    print(f"{args.scenario.name}, seeds {args.seeds} ({runs} runs):")
    print("| fleet | wall [s] | per run [s] | speed-up over 1 worker |")
    print("| --- | --- | --- | --- |")
    for name, wall, _ in rows:
        print(f"| {name} | {wall:.1f} | {wall / runs:.2f} | {rows[0][1] / wall:.2f}x |")
    same = all(table == rows[0][2] for _, _, table in rows)
    print("runs.csv: the same bytes on every fleet" if same else "runs.csv DIFFERS")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
