"""`gcs sweep`: one scenario flown over many seeds, parameter values and winds (Monte Carlo).

    gcs sweep SCENARIO.toml --seeds 0:100 [--set PARAM=V1,V2,...]... [--wind SPEED,FROM_DEG]...
              [--workers N | --scheduler tcp://HOST:PORT] --out DIR [--rank-by METRIC]

Every run is the flight ``gcs fly SCENARIO.toml --seed S --set PARAM=V --wind W`` flies (the
same gcs_tools.runner.fly on gcs_tools.scenario.with_overrides), with a FlightRecorder reading
the true state for the metrics (gcs_tools.metrics). The runs are the cross product of the
seeds and of each option's values, flown on local processes or a Dask cluster
(gcs_tools.fleet).

DIR holds:

- ``sweep.json``: the scenario and the sha256 of its text and of the files it names. A sweep
  into a DIR made from another version of the scenario is refused.
- ``runs/RUN.json``: each finished run, written when it comes back (atomically). A sweep that
  was stopped, or whose worker died, flies only the runs not there yet.
- ``runs.csv``: one row per run of this sweep, sorted by the varied values then the seed,
  numbers in fixed formats: the same sweep gives the same bytes wherever it was flown.
- ``summary.md`` (also printed): pass rate with a 95 % Wilson interval, each check's pass
  count, percentiles of every metric, the worst runs with the `gcs fly` command that replays
  each. ``bands.png`` (percentile bands of altitude, tilt and track error over time) and
  ``histograms.png`` (one per metric), when matplotlib is installed.

Exit status: 0 every run passed; 1 some run failed, or the fleet could not fly the runs;
2 bad input (one line naming it).
"""

from __future__ import annotations

import argparse
import csv
import hashlib
import io
import itertools
import json
import math
import os
import shlex
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TextIO

from gcs_tools.cli import positive_int
from gcs_tools.metrics import (
    METRICS,
    SERIES_COLUMNS,
    SERIES_PERIOD_S,
    FlightRecorder,
    flight_metrics,
    flight_series,
)
from gcs_tools.runner import ERROR, FAIL, PASS, fly
from gcs_tools.scenario import (
    ExpectStep,
    MissionStep,
    Scenario,
    ScenarioError,
    load_scenario,
    with_overrides,
)

WILSON_Z = 1.959963984540054
"""The normal quantile of a two-sided 95 % interval."""

PERCENTILES = (5, 25, 50, 75, 95)
"""The percentiles of each metric in the summary and of the bands."""


class SweepError(ValueError):
    """Bad input to a sweep or a tuning: the message names the option and the value."""


# --- the grid ------------------------------------------------------------------------------


def parse_seeds(text: str) -> range:
    """``A:B`` -> seeds A to B-1 (Python's range), or ``S`` -> the one seed S."""
    start_text, sep, stop_text = text.partition(":")
    try:
        start = int(start_text)
        stop = int(stop_text) if sep else start + 1
    except ValueError:
        raise SweepError(f"--seeds {text!r}: expected START:STOP (integers) or SEED") from None
    if start < 0:
        raise SweepError(f"--seeds {text!r}: seeds are >= 0")
    if stop <= start:
        raise SweepError(f"--seeds {text!r}: empty range (STOP is excluded: 0:100 is 0..99)")
    return range(start, stop)


def parse_values(text: str) -> tuple[str, tuple[float, ...]]:
    """``NAME=V1,V2,...`` of ``--set`` -> (NAME, values); names are checked by check_params."""
    name, sep, rest = text.partition("=")
    name = name.strip()
    if not sep or not name or not rest.strip():
        raise SweepError(f"--set {text!r}: expected NAME=V1,V2,...")
    values = []
    for item in rest.split(","):
        try:
            value = float(item)
        except ValueError:
            raise SweepError(f"--set {text!r}: {item!r} is not a number") from None
        if not math.isfinite(value):
            raise SweepError(f"--set {text!r}: {item!r} is not a finite number")
        values.append(value)
    return name, tuple(values)


def check_params(assignments: Sequence[tuple[str, float]], option: str = "--set") -> None:
    """SweepError naming an unknown firmware parameter or a value it refuses."""
    from firmware_emul.vehicle.param_defs import default_store
    from firmware_emul.vehicle.params import ParamError

    store = default_store()
    for name, value in assignments:
        if name not in store:
            raise SweepError(f"{option} {name}: unknown parameter")
        try:
            store.definition(name).coerce(value)
        except ParamError as exc:
            raise SweepError(f"{option} {exc}") from None


def check_wind(text: str) -> str:
    from sitl.physics.wind import parse_wind

    try:
        parse_wind(text)
    except ValueError as exc:
        raise SweepError(str(exc)) from None
    return text


@dataclass(frozen=True)
class RunSpec:
    """One run of a sweep: the scenario flown with ``seed``, the firmware ``params`` set over
    the scenario's, and ``wind`` ("SPEED,FROM_DEG", None = the scenario's)."""

    scenario: Scenario
    seed: int
    params: tuple[tuple[str, float], ...] = ()
    wind: str | None = None

    @property
    def run_id(self) -> str:
        """A name for the run's file: a hash of its seed, parameters and wind."""
        text = json.dumps([self.seed, [[n, repr(v)] for n, v in self.params], self.wind])
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    def replay_command(self, scenario_arg: str) -> str:
        """The `gcs fly` command that flies this run again."""
        words = ["gcs", "fly", scenario_arg, "--seed", str(self.seed)]
        for name, value in self.params:
            words += ["--set", f"{name}={_number_text(value)}"]
        if self.wind is not None:
            words += ["--wind", self.wind]
        return shlex.join(words)


@dataclass(frozen=True)
class SweepGrid:
    """The cross product: every combination of the ``--set`` values, each ``--wind`` (or the
    scenario's wind), each seed; in this order, seeds innermost."""

    seeds: range
    params: tuple[tuple[str, tuple[float, ...]], ...] = ()
    winds: tuple[str, ...] = ()

    def runs(self, scenario: Scenario) -> list[RunSpec]:
        names = [name for name, _ in self.params]
        value_sets = itertools.product(*(values for _, values in self.params))
        winds: Sequence[str | None] = self.winds or (None,)
        return [RunSpec(scenario, seed, tuple(zip(names, values)), wind)
                for values, wind, seed in itertools.product(list(value_sets), winds, self.seeds)]


def make_grid(seeds: str, sets: Sequence[str], winds: Sequence[str]) -> SweepGrid:
    """The grid of the command line's texts (SweepError naming a bad one)."""
    params = [parse_values(text) for text in sets]
    names = [name for name, _ in params]
    for name in names:
        if names.count(name) > 1:
            raise SweepError(f"--set {name}: given twice; list its values once (A=1,2,3)")
    check_params([(name, v) for name, values in params for v in values])
    return SweepGrid(parse_seeds(seeds), tuple(params), tuple(check_wind(w) for w in winds))


# --- one run --------------------------------------------------------------------------------


@dataclass(frozen=True)
class RunResult:
    """What one run measured.

    ``checks``: (column name, measured value, outcome) per ``expect`` step; ``metrics``: the
    gcs_tools.metrics.METRICS; ``series``: rows of SERIES_COLUMNS; ``error``: the first step
    error's message ("" if none)."""

    seed: int
    params: tuple[tuple[str, float], ...]
    wind: str | None
    passed: bool
    failed_checks: int
    checks: tuple[tuple[str, float | bool | str | None, str], ...]
    metrics: dict[str, float]
    series: tuple[tuple[float, ...], ...]
    error: str

    def to_json(self) -> dict[str, Any]:
        return {"seed": self.seed, "params": [list(p) for p in self.params], "wind": self.wind,
                "passed": self.passed, "failed_checks": self.failed_checks,
                "checks": [list(c) for c in self.checks], "metrics": self.metrics,
                "series": [list(r) for r in self.series], "error": self.error}

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> RunResult:
        return cls(int(data["seed"]), tuple((str(n), float(v)) for n, v in data["params"]),
                   data["wind"], bool(data["passed"]), int(data["failed_checks"]),
                   tuple((str(c), v, str(o)) for c, v, o in data["checks"]),
                   {k: float(v) for k, v in data["metrics"].items()},
                   tuple(tuple(float(x) for x in r) for r in data["series"]), str(data["error"]))


def check_column(step: ExpectStep) -> str:
    """The runs.csv column of a check: ``s<step index>_<field>``."""
    return f"s{step.index}_{step.field}"


def fly_run(run: RunSpec) -> RunResult:
    """Fly one run in this process (what every worker calls)."""
    recorder = FlightRecorder()
    scenario = with_overrides(run.scenario, run.params, run.wind)
    flight = fly(scenario, seed=run.seed, pace=_no_pacing, on_exchange=recorder)
    checks = tuple((check_column(r.step), r.measured, r.outcome)
                   for r in flight.results if isinstance(r.step, ExpectStep))
    errors = [r.message for r in flight.results if r.outcome == ERROR]
    return RunResult(run.seed, run.params, run.wind, flight.ok,
                     sum(outcome == FAIL for _, _, outcome in checks), checks,
                     flight_metrics(flight, recorder), flight_series(flight, recorder),
                     errors[0] if errors else "")


def _no_pacing(t_s: float) -> None:
    """A sweep flies as fast as it can (pacing never changes a result)."""


# --- the sweep folder -----------------------------------------------------------------------


def scenario_digest(scenario: Scenario) -> str:
    """sha256 of the scenario file and of every file it names (parameters, missions)."""
    digest = hashlib.sha256()
    paths = [scenario.path] if scenario.path is not None else []
    if scenario.vehicle.params_file is not None:
        paths.append(scenario.vehicle.params_file)
    paths += [s.path for s in scenario.steps if isinstance(s, MissionStep)]
    for path in paths:
        digest.update(Path(path).read_bytes())
        digest.update(b"\0")
    return digest.hexdigest()


class SweepDir:
    """The folder of a sweep (see the module docstring)."""

    def __init__(self, path: Path, scenario: Scenario) -> None:
        self.path = path
        self.runs_dir = path / "runs"
        digest = scenario_digest(scenario)
        manifest = path / "sweep.json"
        if manifest.exists():
            try:
                old = json.loads(manifest.read_text(encoding="utf-8"))["scenario_sha256"]
            except (OSError, ValueError, KeyError, TypeError):
                raise SweepError(f"{manifest}: not a sweep manifest; use another --out") from None
            if old != digest:
                raise SweepError(f"{path} holds a sweep of another version of the scenario "
                                 f"(sha256 {old[:12]}, now {digest[:12]}); use another --out "
                                 f"or remove it")
        self.runs_dir.mkdir(parents=True, exist_ok=True)
        _write_atomic(manifest, json.dumps({"scenario": str(scenario.path),
                                            "scenario_sha256": digest}, indent=1) + "\n")

    def load(self, run: RunSpec) -> RunResult | None:
        path = self.runs_dir / f"{run.run_id}.json"
        if not path.exists():
            return None
        try:
            return RunResult.from_json(json.loads(path.read_text(encoding="utf-8")))
        except (OSError, ValueError, KeyError, TypeError):
            return None  # a damaged file: fly the run again

    def save(self, run: RunSpec, result: RunResult) -> None:
        _write_atomic(self.runs_dir / f"{run.run_id}.json", json.dumps(result.to_json()))


def _write_atomic(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)


# --- the table ------------------------------------------------------------------------------


def _number_text(value: float) -> str:
    """A parameter value as short text that reads back to the same float."""
    return repr(float(value)).removesuffix(".0") if float(value).is_integer() else repr(value)


def _metric_text(value: float) -> str:
    return "nan" if math.isnan(value) else f"{value:.6f}"


def _measured_text(value: float | bool | str | None) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int | float):
        return _metric_text(float(value))
    return value


def runs_table(grid: SweepGrid, results: Sequence[RunResult]) -> str:
    """runs.csv: a header, then one row per run sorted by the varied values and the seed."""
    param_names = [name for name, _ in grid.params]
    check_names: list[str] = []
    for result in results:
        for column, _, _ in result.checks:
            if column not in check_names:
                check_names.append(column)
    header = ["seed", "passed", "failed_checks", *param_names]
    if grid.winds:
        header.append("wind")
    for column in check_names:
        header += [column, f"{column}_ok"]
    header += [*METRICS, "error"]
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(header)

    def order(r: RunResult) -> tuple[Any, ...]:
        return (tuple(v for _, v in r.params), r.wind or "", r.seed)

    for r in sorted(results, key=order):
        row = [str(r.seed), "1" if r.passed else "0", str(r.failed_checks),
               *(_number_text(v) for _, v in r.params)]
        if grid.winds:
            row.append(r.wind or "")
        by_column = {column: (value, outcome) for column, value, outcome in r.checks}
        for column in check_names:
            value, outcome = by_column.get(column, (None, ""))
            row += [_measured_text(value), "1" if outcome == PASS else "0"]
        row += [_metric_text(r.metrics[name]) for name in METRICS]
        row.append(r.error)
        writer.writerow(row)
    return out.getvalue()


# --- the summary ----------------------------------------------------------------------------


def wilson_interval(passed: int, n: int, z: float = WILSON_Z) -> tuple[float, float]:
    """The Wilson score interval of a pass rate (95 % for the default z)."""
    if n == 0:
        return (0.0, 1.0)
    p = passed / n
    denominator = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denominator
    half = z / denominator * math.sqrt(p * (1.0 - p) / n + z * z / (4 * n * n))
    return (max(0.0, centre - half), min(1.0, centre + half))


def percentile(values: Sequence[float], q: float) -> float:
    """The q-th percentile [0..100] of the finite values (linear interpolation, numpy's
    default), NaN if there are none."""
    finite = sorted(v for v in values if math.isfinite(v))
    if not finite:
        return math.nan
    position = (len(finite) - 1) * q / 100.0
    low = math.floor(position)
    high = min(low + 1, len(finite) - 1)
    return finite[low] + (finite[high] - finite[low]) * (position - low)


def summary_text(scenario_arg: str, scenario: Scenario, runs: Sequence[RunSpec],
                 results: Sequence[RunResult], rank_by: str, worst: int = 5) -> str:
    """summary.md: pass rate, checks, metric percentiles, the worst runs."""
    n = len(results)
    passed = sum(r.passed for r in results)
    low, high = wilson_interval(passed, n)
    lines = [f"# Sweep of {scenario.name} ({scenario_arg})", "",
             f"{n} runs; passed {passed} ({100.0 * passed / max(n, 1):.1f} %, 95 % Wilson "
             f"interval {100.0 * low:.1f} .. {100.0 * high:.1f} %)", ""]
    check_columns: list[str] = []
    for r in results:
        for column, _, _ in r.checks:
            if column not in check_columns:
                check_columns.append(column)
    if check_columns:
        lines += ["| check | passed |", "| --- | --- |"]
        for column in check_columns:
            ok = sum(1 for r in results for c, _, o in r.checks if c == column and o == PASS)
            lines.append(f"| {column} | {ok}/{n} |")
        lines.append("")
    lines += ["| metric | " + " | ".join(f"p{q}" for q in PERCENTILES) + " | max | runs |",
              "| --- |" + " --- |" * (len(PERCENTILES) + 2)]
    for name in METRICS:
        values = [r.metrics[name] for r in results]
        finite = [v for v in values if math.isfinite(v)]
        cells = [f"{percentile(values, q):.3f}" for q in PERCENTILES]
        top = f"{max(finite):.3f}" if finite else "nan"
        lines.append(f"| {name} | " + " | ".join(cells) + f" | {top} | {len(finite)} |")
    lines.append("")
    spec_of = {(s.seed, s.params, s.wind): s for s in runs}

    def badness(r: RunResult) -> tuple[float, ...]:
        value = r.metrics.get(rank_by, math.nan)
        return (0.0 if r.passed else 1.0, float(r.failed_checks),
                value if math.isfinite(value) else -math.inf, -r.seed)

    ranked = sorted(results, key=badness, reverse=True)[:worst]
    lines += [f"Worst {len(ranked)} runs (failed first, then by {rank_by}):", "",
              f"| seed | values | passed | {rank_by} | replay |", "| --- | --- | --- | --- | --- |"]
    for r in ranked:
        values = ", ".join([f"{name}={_number_text(v)}" for name, v in r.params]
                           + ([f"wind={r.wind}"] if r.wind else [])) or "-"
        spec = spec_of[(r.seed, r.params, r.wind)]
        lines.append(f"| {r.seed} | {values} | {'yes' if r.passed else 'no'} | "
                     f"{_metric_text(r.metrics.get(rank_by, math.nan))} | "
                     f"`{spec.replay_command(scenario_arg)}` |")
    return "\n".join(lines) + "\n"


def write_plots(path: Path, results: Sequence[RunResult]) -> list[Path]:
    """bands.png and histograms.png in ``path`` (nothing without matplotlib); the files."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        import numpy as np
    except ImportError:
        return []
    written = []
    length = max((len(r.series) for r in results), default=0)
    if length:
        table = np.full((len(results), length, len(SERIES_COLUMNS)), np.nan)
        for i, r in enumerate(results):
            if r.series:
                table[i, :len(r.series)] = np.asarray(r.series)
        t = np.arange(length) * SERIES_PERIOD_S
        fig, axes = plt.subplots(3, 1, figsize=(9, 9), sharex=True)
        for ax, column, label in zip(axes, (1, 2, 3), ("altitude above start [m]",
                                                        "tilt [deg]", "track error [m]")):
            data = table[:, :, column]
            with np.errstate(all="ignore"):
                import warnings

                with warnings.catch_warnings():
                    warnings.simplefilter("ignore", RuntimeWarning)
                    bands = np.nanpercentile(data, PERCENTILES, axis=0)
            ax.fill_between(t, bands[0], bands[4], alpha=0.25, label="p5 .. p95")
            ax.fill_between(t, bands[1], bands[3], alpha=0.45, label="p25 .. p75")
            ax.plot(t, bands[2], lw=1.2, label="median")
            ax.set_ylabel(label)
            ax.grid(alpha=0.3)
        axes[0].legend(loc="best", fontsize=8)
        axes[-1].set_xlabel("simulated time [s]")
        fig.suptitle(f"{len(results)} runs: percentile bands")
        fig.tight_layout()
        fig.savefig(path / "bands.png", dpi=90)
        plt.close(fig)
        written.append(path / "bands.png")
    names = [n for n in METRICS if any(math.isfinite(r.metrics[n]) for r in results)]
    if names:
        cols = 3
        rows = (len(names) + cols - 1) // cols
        fig, axes = plt.subplots(rows, cols, figsize=(10, 2.6 * rows), squeeze=False)
        for ax, name in zip(axes.flat, names):
            values = [r.metrics[name] for r in results if math.isfinite(r.metrics[name])]
            ax.hist(values, bins=min(30, max(5, len(values) // 3)))
            ax.set_title(name, fontsize=9)
        for ax in list(axes.flat)[len(names):]:
            ax.axis("off")
        fig.tight_layout()
        fig.savefig(path / "histograms.png", dpi=90)
        plt.close(fig)
        written.append(path / "histograms.png")
    return written


# --- flying ---------------------------------------------------------------------------------


class Progress:
    """``sweep: 12/100 runs, 1 failed, 4.1 s/run, ETA 6m01s`` on ``stream``: in place on a
    terminal, else a line at every tenth and at the end. The rate counts the runs flown now
    (wall time; it only informs)."""

    def __init__(self, total: int, resumed: int, stream: TextIO) -> None:
        self.total = total
        self.done = resumed
        self.failed = 0
        self._flown = 0
        self._wall0 = time.monotonic()
        self._stream = stream
        self._tty = stream.isatty()
        self._shown = -1

    def update(self, passed: bool) -> None:
        self.done += 1
        self._flown += 1
        self.failed += 0 if passed else 1
        elapsed = time.monotonic() - self._wall0
        per_run = elapsed / self._flown
        left = per_run * (self.total - self.done)
        text = (f"sweep: {self.done}/{self.total} runs, {self.failed} failed, "
                f"{per_run:.1f} s/run, ETA {int(left // 60)}m{int(left % 60):02d}s")
        if self._tty:
            self._stream.write("\r" + text + ("\n" if self.done >= self.total else ""))
        else:
            tenth = (10 * self.done) // max(self.total, 1)
            if tenth == self._shown and self.done < self.total:
                return
            self._shown = tenth
            self._stream.write(text + "\n")
        self._stream.flush()


def fly_all(runs: Sequence[RunSpec], folder: SweepDir, fleet: Any,
            progress_stream: TextIO) -> list[RunResult]:
    """Every run's result: those in ``folder`` as they are, the others flown on ``fleet`` and
    saved as each comes back."""
    results: dict[int, RunResult] = {}
    todo: list[int] = []
    for i, run in enumerate(runs):
        old = folder.load(run)
        if old is None:
            todo.append(i)
        else:
            results[i] = old
    if results:
        print(f"sweep: {len(results)} of {len(runs)} runs already in {folder.path}",
              file=progress_stream)
    progress = Progress(len(runs), len(results), progress_stream)
    for k, result in fleet.as_completed(fly_run, [runs[i] for i in todo]):
        index = todo[k]
        folder.save(runs[index], result)
        results[index] = result
        progress.update(result.passed)
    return [results[i] for i in range(len(runs))]


def add_fleet_options(p: argparse.ArgumentParser) -> None:
    """``--workers N`` / ``--scheduler tcp://HOST:PORT`` (one of them)."""
    group = p.add_mutually_exclusive_group()
    group.add_argument("--workers", type=positive_int, metavar="N",
                       help="local worker processes (default: the number of cores)")
    group.add_argument("--scheduler", metavar="tcp://HOST:PORT",
                       help="fly on the Dask cluster of this scheduler")


def register(subparsers) -> argparse.ArgumentParser:
    """Add the ``sweep`` subcommand to the `gcs` parser's subparsers."""
    p = subparsers.add_parser(
        "sweep", help="fly a scenario over seeds, parameter values and winds (Monte Carlo)",
        description="Fly SCENARIO.toml for the cross product of the seeds and the values, on "
        "local processes or a Dask cluster; write DIR/runs.csv, DIR/summary.md and plots. "
        "A stopped sweep resumes: runs already in DIR are not flown again.")
    p.add_argument("scenario", metavar="SCENARIO.toml")
    p.add_argument("--seeds", required=True, metavar="A:B", help="seeds A to B-1 (or one seed)")
    p.add_argument("--set", dest="sweep_sets", action="append", default=[],
                   metavar="PARAM=V1,V2,...", help="firmware parameter values (repeatable)")
    p.add_argument("--wind", dest="sweep_winds", action="append", default=[],
                   metavar="SPEED,FROM_DEG", help="a steady wind [m/s, deg] (repeatable)")
    add_fleet_options(p)
    p.add_argument("--out", required=True, metavar="DIR", help="the sweep's folder")
    p.add_argument("--rank-by", default="track_error_m", choices=list(METRICS),
                   metavar="METRIC", help="order of the worst runs after the failed ones "
                   "(default track_error_m)")
    p.set_defaults(run=run_sweep)
    return p


def run_sweep(args: argparse.Namespace, out: TextIO | None = None) -> int:
    """The `gcs sweep` command on parsed arguments; returns the exit status."""
    from gcs_tools.fleet import FleetError, open_fleet

    out = out or sys.stdout
    try:
        scenario = load_scenario(args.scenario)
        grid = make_grid(args.seeds, args.sweep_sets, args.sweep_winds)
        folder = SweepDir(Path(args.out), scenario)
    except (ScenarioError, SweepError) as exc:
        print(f"gcs sweep: {exc}", file=sys.stderr)
        return 2
    runs = grid.runs(scenario)
    try:
        fleet = open_fleet(args.workers, args.scheduler)
    except FleetError as exc:
        print(f"gcs sweep: {exc}", file=sys.stderr)
        return 2
    print(f"gcs sweep: {scenario.name}: {len(runs)} runs on {fleet.description}",
          file=out, flush=True)
    try:
        results = fly_all(runs, folder, fleet, sys.stderr)
    except FleetError as exc:
        print(f"gcs sweep: {exc}; the runs done are kept in {folder.path}", file=sys.stderr)
        return 1
    finally:
        fleet.close()
    _write_atomic(folder.path / "runs.csv", runs_table(grid, results))
    summary = summary_text(args.scenario, scenario, runs, results, args.rank_by)
    _write_atomic(folder.path / "summary.md", summary)
    plots = write_plots(folder.path, results)
    print(summary, file=out, end="")
    print(f"wrote {folder.path / 'runs.csv'}, {folder.path / 'summary.md'}"
          + "".join(f", {p}" for p in plots), file=out, flush=True)
    return 0 if all(r.passed for r in results) else 1
