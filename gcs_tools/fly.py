"""`gcs fly SCENARIO.toml...`: headless CI flights (see docs/gcs.md, "gcs fly").

    gcs fly SCENARIO.toml [SCENARIO.toml...] [--junit FILE] [--log DIR] [--seed N]
            [--set NAME=VALUE]... [--wind SPEED,FROM_DEG] [--speedup X|max] [--connect URL]
            [--quiet]

Each scenario is flown on its own in-process vehicle (deterministic: gcs_tools.runner), or with
``--connect URL`` on a vehicle already running (wall time, not deterministic). A summary
table is printed per scenario. Exit status: 0 every check passed; 1 a check failed, a step
failed or timed out; 2 a scenario that cannot be flown (one line naming the file and value).
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import TextIO

from gcs_tools.client import DEFAULT_URL, GcsError
from gcs_tools.junit import write_junit
from gcs_tools.runner import PASS, FlightResult, fly
from gcs_tools.scenario import Scenario, ScenarioError, load_scenario, with_overrides
from sitl import argtypes


def summary_table(flight: FlightResult) -> str:
    """The text table of a flight: one row per step (result, simulated time, what was
    measured), then the totals."""
    rows = [("#", "result", "t [s]", "step", "detail")]
    for r in flight.results:
        rows.append((str(r.step.index), r.outcome.upper(), f"{r.end_s:.2f}", r.step.label,
                     r.message))
    widths = [max(len(row[i]) for row in rows) for i in range(4)]
    lines = [f"== {flight.scenario.name} =="]
    for row in rows:
        lines.append("  ".join(cell.ljust(w) for cell, w in zip(row[:4], widths, strict=False))
                     + ("  " + row[4] if row[4] else ""))
    checks = [r for r in flight.results if r.is_check]
    passed = sum(r.outcome == PASS for r in checks)
    rtf = flight.sim_s / flight.wall_s if flight.wall_s > 0 else math.inf
    verdict = "PASSED" if flight.ok else "FAILED"
    lines.append(f"{verdict}: {passed}/{len(checks)} checks passed, "
                 f"{flight.count('error')} step error(s); {flight.sim_s:.1f} s simulated in "
                 f"{flight.wall_s:.1f} s ({rtf:.1f}x real time)")
    return "\n".join(lines)


def param_assignment(text: str) -> tuple[str, float]:
    """``NAME=VALUE`` of ``--set``: a parameter name (checked against the vehicle's table when
    the vehicle is built) and a finite number."""
    name, sep, value_text = text.partition("=")
    name = name.strip()
    if not sep or not name:
        raise argparse.ArgumentTypeError(f"expected NAME=VALUE, got {text!r}")
    try:
        value = float(value_text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{name}: not a number: {value_text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{name}: not a finite number: {value_text!r}")
    return name, value


def wind_text(text: str) -> str:
    """``SPEED,FROM_DEG[,VERTICAL]`` of ``--wind`` (sitl.physics.wind.parse_wind), kept as text."""
    from sitl.physics.wind import parse_wind

    try:
        parse_wind(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return text


def register(subparsers) -> argparse.ArgumentParser:
    """Add the ``fly`` subcommand to the `gcs` parser's subparsers."""
    p = subparsers.add_parser(
        "fly", help="fly scenario files headless and check them (CI)",
        description="Fly each SCENARIO.toml on its own in-process vehicle (deterministic: the "
        "same scenario and seed give the same truth.csv) or, with --connect, on a running "
        "vehicle; print a summary, write JUnit XML; exit 1 if any check failed.")
    p.add_argument("scenarios", nargs="+", metavar="SCENARIO.toml")
    p.add_argument("--junit", type=argtypes.output_file, metavar="FILE",
                   help="write JUnit XML (one testcase per check; the path is checked first)")
    p.add_argument("--log", metavar="DIR", help="keep truth.csv and flight.tlog in DIR "
                   "(DIR/<scenario> when flying several)")
    p.add_argument("--seed", type=argtypes.seed, help="override [vehicle] seed")
    p.add_argument("--set", dest="set_params", type=param_assignment, action="append",
                   default=[], metavar="NAME=VALUE",
                   help="set a firmware parameter over [vehicle] params (repeatable)")
    p.add_argument("--wind", type=wind_text, metavar="SPEED,FROM_DEG",
                   help="override [vehicle] wind (m/s, deg it comes from)")
    p.add_argument("--speedup", type=argtypes.speedup, default=argparse.SUPPRESS, metavar="X|max",
                   help="override [vehicle] speedup (simulated s per wall s)")
    p.add_argument("--connect", dest="fly_connect", metavar="URL",
                   help="fly a vehicle already running (wall time, not deterministic)")
    p.add_argument("--quiet", action="store_true", help="no line per step while flying")
    p.set_defaults(run=run_fly)
    return p


def _log_dir(base: str | None, scenario: Scenario, several: bool) -> Path | None:
    if base is None:
        return None
    if not several:
        return Path(base)
    stem = scenario.path.stem if scenario.path is not None else scenario.name
    return Path(base) / stem


def run_fly(args: argparse.Namespace, out: TextIO | None = None) -> int:
    """The `gcs fly` command on parsed arguments; returns the exit status."""
    out = out or sys.stdout
    connect = getattr(args, "fly_connect", None)
    top_connect = getattr(args, "connect", None)
    if connect is None and top_connect not in (None, DEFAULT_URL):
        connect = top_connect
    try:
        scenarios = [load_scenario(path) for path in args.scenarios]
    except ScenarioError as exc:
        print(f"gcs fly: {exc}", file=sys.stderr)
        return 2
    several = len(scenarios) > 1
    flights: list[FlightResult] = []
    status = 0
    for scenario in scenarios:
        if hasattr(args, "speedup"):
            scenario = _with_speedup(scenario, args.speedup)
        scenario = with_overrides(scenario, tuple(getattr(args, "set_params", [])),
                                  getattr(args, "wind", None))
        print(f"gcs fly: {scenario.name}"
              + (f" ({scenario.path})" if scenario.path else ""), file=out, flush=True)
        try:
            flight = fly(scenario, connect=connect,
                         log_dir=_log_dir(args.log, scenario, several),
                         progress=None if args.quiet else out, seed=args.seed)
        except ScenarioError as exc:
            print(f"gcs fly: {exc}", file=sys.stderr)
            return 2
        except GcsError as exc:
            print(f"gcs fly: {scenario.name}: {exc}", file=sys.stderr)
            status = 1
            continue
        flights.append(flight)
        print(summary_table(flight), file=out, flush=True)
        if not flight.ok:
            status = 1
    if args.junit:
        try:
            write_junit(args.junit, flights)
        except OSError as exc:
            print(f"gcs fly: cannot write {args.junit}: {exc.strerror or exc}", file=sys.stderr)
            return 1
    return status


def _with_speedup(scenario: Scenario, speedup: float | None) -> Scenario:
    from dataclasses import replace

    return replace(scenario, vehicle=replace(scenario.vehicle, speedup=speedup))


def main(argv: Sequence[str] | None = None) -> int:
    """`gcs fly` on its own (``python -m gcs_tools.fly``)."""
    parser = argparse.ArgumentParser(prog="gcs")
    register(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(["fly", *(sys.argv[1:] if argv is None else argv)])
    return args.run(args)


if __name__ == "__main__":
    sys.exit(main())
