"""What `gcs fly` costs: the real-time factor of each example with and without the runner.

For each scenario of examples/ (or those named on the command line) the in-process flight is
run at max speed, timing three parts of the wall time:

- sim: the lockstep exchanges without MAVLink (world steps + firmware), i.e. the vehicle alone;
- server: the firmware's MAVLink server (streams, commands) serving the runner;
- runner: everything else (parsing the vehicle's messages, telemetry, checks, truth.csv).

"RTF without runner" is simulated time / sim time: what the same flight would run at with
nothing reading MAVLink. "runner share" is (server + runner) / total: the cost of flying
through MAVLink instead of not at all. Target: under 20 %.

    .venv/bin/python bench/gcs_fly.py [examples/hover_land.toml ...] [--repeat N]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from gcs_tools.runner import FlightRunner, InProcessVehicle
from gcs_tools.scenario import load_scenario

ROOT = Path(__file__).resolve().parent.parent


def measure(path: Path) -> dict[str, float]:
    """Fly one scenario; return simulated seconds and the wall seconds of each part."""
    scenario = load_scenario(path)
    vehicle = InProcessVehicle(scenario.vehicle)
    sim = vehicle.sim
    server = sim.server
    spent = {"exchange": 0.0, "server": 0.0}
    loop, update = sim.loop, server.update
    clock = time.perf_counter

    class TimedLoop:
        """The lockstep with its exchanges timed (a compiled class's methods cannot be
        replaced on an instance, so the sim is given this in its place)."""

        def __getattr__(self, name: str) -> object:
            return getattr(loop, name)

        def exchange(self) -> None:
            t0 = clock()
            loop.exchange()
            spent["exchange"] += clock() - t0

    class TimedServer:
        """The MAVLink server with its updates timed, in its place the same way."""

        def __getattr__(self, name: str) -> object:
            return getattr(server, name)

        def update(self, now_us: int) -> None:
            t0 = clock()
            update(now_us)
            spent["server"] += clock() - t0

    sim.loop = TimedLoop()  # type: ignore[assignment]
    sim.server = TimedServer()  # type: ignore[assignment]
    wall0 = clock()
    flight = FlightRunner(scenario, vehicle).run()
    total = clock() - wall0
    vehicle.close()
    if not flight.ok:
        raise SystemExit(f"{path.name}: the flight failed; measure a passing one")
    return {"sim_s": flight.sim_s, "total": total, "sim": spent["exchange"] - spent["server"],
            "server": spent["server"], "runner": total - spent["exchange"]}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("scenarios", nargs="*", type=Path,
                        default=sorted((ROOT / "examples").glob("*.toml")))
    parser.add_argument("--repeat", type=int, default=1, help="runs per scenario (best kept)")
    args = parser.parse_args()
    print(f"{'scenario':<22} {'sim s':>6} {'wall s':>7} {'RTF':>6} {'RTF w/o':>8} "
          f"{'server':>7} {'runner':>7} {'share':>6}")
    totals = {"sim_s": 0.0, "total": 0.0, "sim": 0.0, "server": 0.0, "runner": 0.0}
    for path in args.scenarios:
        best = min((measure(path) for _ in range(args.repeat)), key=lambda m: m["total"])
        for key in totals:
            totals[key] += best[key]
        _row(path.stem, best)
    _row("all", totals)
    return 0


def _row(name: str, m: dict[str, float]) -> None:
    share = (m["server"] + m["runner"]) / m["total"]
    print(f"{name:<22} {m['sim_s']:6.1f} {m['total']:7.2f} {m['sim_s'] / m['total']:6.2f} "
          f"{m['sim_s'] / m['sim']:8.2f} {m['server'] / m['total']:7.1%} "
          f"{m['runner'] / m['total']:7.1%} {share:6.1%}")


if __name__ == "__main__":
    raise SystemExit(main())
