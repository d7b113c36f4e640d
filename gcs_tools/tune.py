"""`gcs tune`: search firmware parameters that minimise a cost measured on a scenario.

    gcs tune SCENARIO.toml --param NAME=LOW:HIGH... [--seeds 0:3] [--cost METRIC[*WEIGHT]]...
             [--generations G] [--popsize P] [--seed S]
             [--workers N | --scheduler tcp://HOST:PORT] --out DIR

The optimiser is scipy's ``differential_evolution`` (``updating="deferred"``, no polishing)
with the fleet of `gcs sweep` (gcs_tools.fleet) as its ``workers`` map: each generation's
candidates are flown together, each on every seed, as runs of the sweep (gcs_tools.sweep.
fly_run). The cost of a candidate is the mean over the seeds of

    sum(WEIGHT * METRIC) + FAILED_CHECK_COST * (failed checks) + (ERROR_COST if a step failed)

with the metrics of gcs_tools.metrics (a NaN metric costs NAN_COST). The same scenario, seeds,
bounds and ``--seed`` give the same search and the same result wherever the runs are flown.
The parameters can be those of either controller structure (the paper's PID per Euler angle
or the cascade): they are firmware parameters like any other.

DIR gets ``best.parm`` (the best values, ArduPilot's NAME,VALUE), ``generations.csv`` (the best
cost after each generation and its values), ``report.md`` (the cost before and after, per
generation, and the `gcs fly` command that checks the result) and ``response.png`` (altitude
and track error over time before and after, for the first seed) when matplotlib is installed.
"""

from __future__ import annotations

import argparse
import math
import shlex
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TextIO

from gcs_tools.metrics import METRICS, SERIES_PERIOD_S
from gcs_tools.scenario import Scenario, ScenarioError, load_scenario
from gcs_tools.sweep import (
    RunResult,
    RunSpec,
    SweepError,
    _number_text,
    _write_atomic,
    add_fleet_options,
    check_params,
    fly_run,
    parse_seeds,
)

FAILED_CHECK_COST = 10.0
"""Cost of each failed check of a run."""

ERROR_COST = 100.0
"""Cost of a run in which a step could not be done (a refused command, a timeout)."""

NAN_COST = 100.0
"""Cost of a metric that a run could not measure (NaN), per weighted metric."""


@dataclass(frozen=True)
class Bound:
    """A parameter searched between ``low`` and ``high`` (in the parameter's own units)."""

    name: str
    low: float
    high: float


def parse_bound(text: str) -> Bound:
    """``NAME=LOW:HIGH`` of ``--param``."""
    name, sep, rest = text.partition("=")
    low_text, colon, high_text = rest.partition(":")
    name = name.strip()
    if not sep or not colon or not name:
        raise SweepError(f"--param {text!r}: expected NAME=LOW:HIGH")
    try:
        low, high = float(low_text), float(high_text)
    except ValueError:
        raise SweepError(f"--param {text!r}: LOW and HIGH must be numbers") from None
    if not (math.isfinite(low) and math.isfinite(high)) or low >= high:
        raise SweepError(f"--param {text!r}: needs finite LOW < HIGH")
    check_params([(name, low), (name, high)], "--param")
    return Bound(name, low, high)


def parse_cost(text: str) -> tuple[str, float]:
    """``METRIC`` or ``METRIC*WEIGHT`` of ``--cost``."""
    name, star, weight_text = text.partition("*")
    name = name.strip()
    if name not in METRICS:
        raise SweepError(f"--cost {text!r}: unknown metric {name!r}; known: "
                         f"{', '.join(METRICS)}")
    weight = 1.0
    if star:
        try:
            weight = float(weight_text)
        except ValueError:
            raise SweepError(f"--cost {text!r}: weight {weight_text!r} is not a number") from None
        if not math.isfinite(weight) or weight <= 0.0:
            raise SweepError(f"--cost {text!r}: the weight must be a finite number > 0")
    return name, weight


def run_cost(result: RunResult, cost: Sequence[tuple[str, float]]) -> float:
    """The cost of one run (see the module docstring)."""
    total = FAILED_CHECK_COST * result.failed_checks + (ERROR_COST if result.error else 0.0)
    for name, weight in cost:
        value = result.metrics[name]
        total += NAN_COST if math.isnan(value) else weight * value
    return total


class Objective:
    """The mean cost over ``seeds`` of the scenario flown with a candidate's values.

    ``map(func, candidates)`` is the ``workers`` of differential_evolution: it flies every
    candidate on every seed on the fleet at once and returns the costs in order (``func``,
    scipy's wrapper of this objective, is not called). Calling the objective itself flies one
    candidate in this process.
    """

    def __init__(self, scenario: Scenario, bounds: Sequence[Bound], seeds: Sequence[int],
                 cost: Sequence[tuple[str, float]], fleet: Any) -> None:
        self.scenario = scenario
        self.bounds = list(bounds)
        self.seeds = list(seeds)
        self.cost = list(cost)
        self.fleet = fleet
        self.evaluations = 0

    def values_of(self, x: Sequence[float]) -> tuple[tuple[str, float], ...]:
        """The parameter assignments of a candidate (integer parameters rounded)."""
        from firmware_emul.vehicle.param_defs import default_store

        store = default_store()
        values = []
        for bound, value in zip(self.bounds, x):
            if store.definition(bound.name).kind == "int":
                value = float(round(value))
            values.append((bound.name, float(value)))
        return tuple(values)

    def runs_of(self, values: tuple[tuple[str, float], ...]) -> list[RunSpec]:
        return [RunSpec(self.scenario, seed, values) for seed in self.seeds]

    def costs(self, results: Sequence[RunResult]) -> float:
        return sum(run_cost(r, self.cost) for r in results) / len(results)

    def __call__(self, x: Sequence[float]) -> float:
        self.evaluations += 1
        return self.costs([fly_run(run) for run in self.runs_of(self.values_of(x))])

    def map(self, func: Callable[[Any], float], candidates: Any) -> list[float]:
        candidates = list(candidates)
        runs = [run for x in candidates for run in self.runs_of(self.values_of(x))]
        results = self.fleet.map(fly_run, runs)
        self.evaluations += len(candidates)
        n = len(self.seeds)
        return [self.costs(results[i * n:(i + 1) * n]) for i in range(len(candidates))]


@dataclass(frozen=True)
class TuneResult:
    """What a tuning found: the best values and their cost, the cost of the scenario's own
    values (``before``), and the best cost after each generation."""

    best: tuple[tuple[str, float], ...]
    best_cost: float
    before_cost: float
    generations: tuple[tuple[float, tuple[float, ...]], ...]
    evaluations: int


def tune(objective: Objective, generations: int, popsize: int, seed: int,
         progress: TextIO | None = None) -> TuneResult:
    """differential_evolution over the objective's bounds (see the module docstring)."""
    from scipy.optimize import differential_evolution

    history: list[tuple[float, tuple[float, ...]]] = []

    def after_generation(intermediate_result: Any) -> None:
        values = objective.values_of(intermediate_result.x)
        history.append((float(intermediate_result.fun), tuple(v for _, v in values)))
        if progress is not None:
            text = ", ".join(f"{n}={_number_text(v)}" for n, v in values)
            print(f"tune: generation {len(history)}/{generations}: best cost "
                  f"{intermediate_result.fun:.6f} ({text})", file=progress, flush=True)

    before = objective.costs(objective.fleet.map(fly_run, objective.runs_of(())))
    found = differential_evolution(
        objective, [(b.low, b.high) for b in objective.bounds], maxiter=generations,
        popsize=popsize, seed=seed, workers=objective.map, updating="deferred", polish=False,
        tol=0.0, callback=after_generation)
    best = objective.values_of(found.x)
    return TuneResult(best, float(found.fun), before, tuple(history), objective.evaluations)


def report_text(scenario_arg: str, objective: Objective, result: TuneResult,
                parm_path: Path, seeds_text: str) -> str:
    cost = " + ".join(f"{w:g} * {n}" for n, w in objective.cost)
    lines = [f"# Tuning of {objective.scenario.name} ({scenario_arg})", "",
             f"Cost: mean over seeds {seeds_text} of {cost} + {FAILED_CHECK_COST:g} per failed "
             f"check + {ERROR_COST:g} if a step failed; {result.evaluations} candidates flown.",
             "", "| parameter | low | high | best |", "| --- | --- | --- | --- |"]
    for bound, (_, value) in zip(objective.bounds, result.best):
        lines.append(f"| {bound.name} | {bound.low:g} | {bound.high:g} | "
                     f"{_number_text(value)} |")
    lines += ["", f"Cost with the scenario's own values: {result.before_cost:.6f}; "
              f"with the best: {result.best_cost:.6f}.", "",
              "| generation | best cost |", "| --- | --- |"]
    for i, (value, _) in enumerate(result.generations, start=1):
        lines.append(f"| {i} | {value:.6f} |")
    words = ["gcs", "fly", scenario_arg, "--seed", str(objective.seeds[0])]
    for name, value in result.best:
        words += ["--set", f"{name}={_number_text(value)}"]
    lines += ["", f"Best values: `{parm_path.name}`. Check them:", "",
              f"    {shlex.join(words)}", ""]
    return "\n".join(lines)


def write_response_plot(path: Path, before: RunResult, after: RunResult) -> Path | None:
    """response.png: altitude and track error over time, before and after."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return None
    fig, axes = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    for result, label in ((before, "before"), (after, "after")):
        t = [i * SERIES_PERIOD_S for i in range(len(result.series))]
        axes[0].plot(t, [r[1] for r in result.series], label=label)
        axes[1].plot(t, [r[3] for r in result.series], label=label)
    axes[0].set_ylabel("altitude above start [m]")
    axes[1].set_ylabel("track error [m]")
    axes[1].set_xlabel("simulated time [s]")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(loc="best", fontsize=8)
    fig.suptitle(f"seed {before.seed}: before and after tuning")
    fig.tight_layout()
    out = path / "response.png"
    fig.savefig(out, dpi=90)
    plt.close(fig)
    return out


def register(subparsers) -> argparse.ArgumentParser:
    """Add the ``tune`` subcommand to the `gcs` parser's subparsers."""
    p = subparsers.add_parser(
        "tune", help="search firmware parameters minimising a cost on a scenario",
        description="Differential evolution over --param bounds; the cost is the mean over "
        "--seeds of the weighted --cost metrics plus penalties for failed checks; the runs "
        "fly on local processes or a Dask cluster. Writes DIR/best.parm and a report.")
    p.add_argument("scenario", metavar="SCENARIO.toml")
    p.add_argument("--param", dest="tune_params", action="append", required=True,
                   metavar="NAME=LOW:HIGH", help="a parameter and its bounds (repeatable)")
    p.add_argument("--seeds", default="0:3", metavar="A:B",
                   help="the seeds each candidate is flown on (default 0:3)")
    p.add_argument("--cost", dest="tune_cost", action="append", metavar="METRIC[*WEIGHT]",
                   help="a weighted metric of the cost (repeatable; default pos_itae)")
    p.add_argument("--generations", type=int, default=10, metavar="G",
                   help="differential evolution generations (default 10)")
    p.add_argument("--popsize", type=int, default=5, metavar="P",
                   help="population per parameter (scipy's popsize, default 5)")
    p.add_argument("--seed", dest="tune_seed", type=int, default=0, metavar="S",
                   help="seed of the optimiser's own draws (default 0)")
    add_fleet_options(p)
    p.add_argument("--out", required=True, metavar="DIR", help="where the results go")
    p.set_defaults(run=run_tune)
    return p


def run_tune(args: argparse.Namespace, out: TextIO | None = None) -> int:
    """The `gcs tune` command on parsed arguments; returns the exit status."""
    from gcs_tools.fleet import FleetError, open_fleet

    out = out or sys.stdout
    try:
        scenario = load_scenario(args.scenario)
        bounds = [parse_bound(text) for text in args.tune_params]
        names = [b.name for b in bounds]
        for name in names:
            if names.count(name) > 1:
                raise SweepError(f"--param {name}: given twice")
        seeds = parse_seeds(args.seeds)
        cost = [parse_cost(text) for text in (args.tune_cost or ["pos_itae"])]
        if args.generations < 1 or args.popsize < 1:
            raise SweepError("--generations and --popsize must be >= 1")
    except (ScenarioError, SweepError) as exc:
        print(f"gcs tune: {exc}", file=sys.stderr)
        return 2
    try:
        fleet = open_fleet(args.workers, args.scheduler)
    except FleetError as exc:
        print(f"gcs tune: {exc}", file=sys.stderr)
        return 2
    folder = Path(args.out)
    folder.mkdir(parents=True, exist_ok=True)
    objective = Objective(scenario, bounds, seeds, cost, fleet)
    print(f"gcs tune: {scenario.name}: {len(bounds)} parameter(s), {len(seeds)} seed(s) per "
          f"candidate, on {fleet.description}", file=out, flush=True)
    try:
        result = tune(objective, args.generations, args.popsize, args.tune_seed, out)
        first = objective.seeds[0]
        before_run, after_run = fleet.map(fly_run, [RunSpec(scenario, first),
                                                    RunSpec(scenario, first, result.best)])
    except FleetError as exc:
        print(f"gcs tune: {exc}", file=sys.stderr)
        return 1
    finally:
        fleet.close()
    parm = folder / "best.parm"
    _write_atomic(parm, "".join(f"{n},{_number_text(v)}\n" for n, v in result.best))
    header = "generation,best_cost," + ",".join(b.name for b in bounds) + "\n"
    _write_atomic(folder / "generations.csv", header + "".join(
        f"{i},{c:.6f}," + ",".join(_number_text(v) for v in values) + "\n"
        for i, (c, values) in enumerate(result.generations, start=1)))
    report = report_text(args.scenario, objective, result, parm, args.seeds)
    _write_atomic(folder / "report.md", report)
    write_response_plot(folder, before_run, after_run)
    print(report, file=out, end="")
    return 0
