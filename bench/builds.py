"""Whole processes on the compiled build against the interpreted sources, in the same run.

    .venv/bin/python bench/builds.py [--repeats 3] [SCENARIO.toml ...]

For each scenario (default examples/square_mission.toml) it runs the whole ``gcs fly SCENARIO``
process, start-up included, alternately with the compiled hot path and with ``HORNET_PURE=1``,
``--repeats`` times each, and prints simulated seconds per wall second (the fastest run of
each, then every run). The simulated time is the one ``gcs fly`` reports. Run ``make build``
first: a stale or missing build makes both columns pure (the script says so).
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SIMULATED = re.compile(r"([\d.]+) s simulated")


def fly(scenario: Path, pure: bool) -> tuple[float, float, str]:
    """(simulated s, wall s, build) of one whole `gcs fly` process."""
    env = {k: v for k, v in os.environ.items() if k != "HORNET_PURE"}
    if pure:
        env["HORNET_PURE"] = "1"
    build = subprocess.run([sys.executable, "-m", "sitl", "--version"], env=env, cwd=ROOT,
                           capture_output=True, text=True, check=True).stdout.split(", ")[-1]
    start = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "gcs_tools", "fly", str(scenario)], env=env,
                          cwd=ROOT, capture_output=True, text=True, check=False)
    wall = time.perf_counter() - start
    found = SIMULATED.search(done.stdout)
    if done.returncode != 0 or found is None:
        raise SystemExit(f"gcs fly {scenario} failed ({done.returncode}):\n{done.stdout}"
                         f"{done.stderr}")
    return float(found.group(1)), wall, build.strip()


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("scenarios", nargs="*", type=Path,
                   default=[ROOT / "examples" / "square_mission.toml"])
    p.add_argument("--repeats", type=int, default=3, help="runs of each build (default 3)")
    args = p.parse_args()
    print(f"load average {os.getloadavg()[0]:.1f}; each figure: simulated s / wall s of the "
          "whole process")
    for scenario in args.scenarios:
        runs: dict[str, list[float]] = {"compiled": [], "pure": []}
        builds = set()
        for _ in range(args.repeats):
            for name in runs:
                sim, wall, build = fly(scenario, pure=name == "pure")
                builds.add((name, build))
                runs[name].append(sim / wall)
        for name, rtf in runs.items():
            print(f"gcs fly {scenario.name:24} {name:8} {max(rtf):6.1f}x  "
                  f"(runs: {', '.join(f'{r:.1f}' for r in rtf)})")
        for name, build in sorted(builds):
            if not build.startswith(name):
                print(f"  note: the {name} runs ran {build}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
