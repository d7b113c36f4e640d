"""Physics benchmark: single-vehicle steps per second of the paper model against RotorPy.

Run with the project's interpreter, from the repository root:

    .venv/bin/python bench/physics.py [--seconds S] [--flight-seconds T] [--skip-rotorpy]

What it measures, all at a 1 ms step (dt = 0.001 s), one vehicle, one core:

(a) in-process: ``make_model(variant).step(state, rotor_speeds, 0.001)`` in a loop at the hover
    rotor speed ``PAPER.hover_rotor_speed``, for the ``paper`` and ``rigid-body`` variants;
(b) RotorPy: ``rotorpy.vehicles.multirotor.Multirotor.step(state, control, 0.001)`` on the
    Crazyflie parameters at its hover motor speed, default settings (scipy ``solve_ivp`` RK45,
    aerodynamics on), run by ``bench/.venv/bin/python`` in a subprocess so that RotorPy never
    enters the project environment (``bash bench/setup_rotorpy.sh`` creates bench/.venv);
(c) whole process: ``sitl replay MOTORS.csv --out STATES.csv`` on a 300 s rotor-speed schedule
    (one row per 10 ms, a small deterministic manoeuvre around hover, integrated at 1 ms), timed
    as a whole process from spawn to exit, start-up included: steps/s = flight steps / wall s;
(d) a table of the figures and the ratios against the target: the whole-process rate must be
    at least 50 times RotorPy's step rate.

Rates (a) and (b) are the best of ``--repeats`` timed runs of ``--seconds`` each (the machine is
shared, so the best run is the one least disturbed by other processes); (c) is the best of
``--replay-repeats`` whole processes (default 3).
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parent.parent
if str(REPO_ROOT) not in sys.path:  # run as a script from a checkout: import the tree's sitl
    sys.path.insert(0, str(REPO_ROOT))

from sitl.physics.dynamics import make_model  # noqa: E402
from sitl.physics.params import PAPER, QuadParams  # noqa: E402

DT_S = 0.001  # physics step [s]
TARGET_RATIO = 50.0  # whole-process steps/s over RotorPy steps/s (the figure)
ROTORPY_PYTHON = REPO_ROOT / "bench" / ".venv" / "bin" / "python"
SETUP_HINT = "bash bench/setup_rotorpy.sh"

# Run by bench/.venv/bin/python: times RotorPy's Multirotor.step at hover and prints one JSON
# line. argv: seconds per run, repeats, t_step [s].
ROTORPY_SCRIPT = r"""
import json, sys, time
from importlib.metadata import version
import numpy as np
from rotorpy.vehicles.crazyflie_params import quad_params
from rotorpy.vehicles.multirotor import Multirotor

seconds, repeats, t_step = float(sys.argv[1]), int(sys.argv[2]), float(sys.argv[3])
vehicle = Multirotor(quad_params)  # defaults: cmd_motor_speeds, aero on, solve_ivp RK45
hover = float(np.sqrt(quad_params["mass"] * vehicle.g / (4.0 * quad_params["k_eta"])))
control = {"cmd_motor_speeds": np.full(4, hover)}

def fresh_state():
    # RotorPy's default state (rotor speeds 1788.53 rad/s, its own hover figure), 10 m up.
    state = {key: np.array(value, dtype=float) for key, value in vehicle.initial_state.items()}
    state["x"] = np.array([0.0, 0.0, 10.0])
    return state

# Warm-up, counting right-hand-side evaluations per step (RK45: 8 when it takes one step).
evaluations = 0
s_dot_fn = vehicle._s_dot_fn
def counting_s_dot_fn(t, s, cmd):
    global evaluations
    evaluations += 1
    return s_dot_fn(t, s, cmd)
vehicle._s_dot_fn = counting_s_dot_fn
state = fresh_state()
for _ in range(200):
    state = vehicle.step(state, control, t_step)
evaluations_per_step = evaluations / 200
vehicle._s_dot_fn = s_dot_fn
best_steps, best_wall = 0, float("inf")
for _ in range(repeats):
    state, steps = fresh_state(), 0
    start = time.perf_counter()
    while True:
        for _ in range(100):
            state = vehicle.step(state, control, t_step)
        steps += 100
        wall = time.perf_counter() - start
        if wall >= seconds:
            break
    if steps / wall > best_steps / best_wall:
        best_steps, best_wall = steps, wall
print(json.dumps({
    "steps": best_steps, "wall_s": best_wall, "rotorpy": version("rotorpy"),
    "python": sys.version.split()[0], "integrator": vehicle.integrator_kwargs,
    "aero": vehicle.aero, "hover_rad_s": hover, "evaluations_per_step": evaluations_per_step,
}))
"""


@dataclass(frozen=True)
class StepRate:
    """A measured rate: ``steps`` physics steps of 1 ms in ``wall_s`` seconds of wall time."""

    label: str
    steps: int
    wall_s: float

    @property
    def steps_per_s(self) -> float:
        """Physics steps per wall-clock second."""
        return self.steps / self.wall_s

    @property
    def realtime_factor(self) -> float:
        """Simulated seconds per wall-clock second at dt = 1 ms."""
        return self.steps * DT_S / self.wall_s


def rest_to_rest_wave(t_s: float, period_s: float) -> tuple[float, float]:
    """A periodic wave that starts at rest: (value, second time derivative [1/s^2]).

    value(t) = (-5 cos wt + 8 cos 2wt - 3 cos 3wt) / 16, w = 2 pi / period_s: it is 0 at t = 0
    with zero first and second derivatives, peaks at 1 at half period (minimum -0.514) and has
    zero mean, so a plan built on it neither jolts the vehicle at the start nor drifts off when
    the schedule holds or interpolates it between rows.
    """
    w = 2.0 * math.pi / period_s
    c1, c2, c3 = math.cos(w * t_s), math.cos(2.0 * w * t_s), math.cos(3.0 * w * t_s)
    value = (-5.0 * c1 + 8.0 * c2 - 3.0 * c3) / 16.0
    second = w * w * (5.0 * c1 - 32.0 * c2 + 27.0 * c3) / 16.0
    return value, second


@dataclass(frozen=True)
class HoverManoeuvre:
    """A small open-loop manoeuvre around hover: a heave and a yaw swing, no tilt.

    Height and yaw each follow ``amplitude * rest_to_rest_wave(t, period)``; the rotor speeds are
    the feed-forward of that plan through the paper model's eq (45) (thrust b w^2) and eq (41)'s
    reaction torque d (w2^2 + w4^2 - w1^2 - w3^2). Rotors 1 and 3 keep one speed and rotors 2
    and 4 another, so there is no roll or pitch torque and the vehicle stays on its vertical
    axis. Roll and pitch are left alone on purpose: open loop, the printed model's gyroscopic
    terms (eq 51, erratum E1) couple them into a mode that grows as exp(Iw S t / sqrt(Ix Iy)),
    about exp(0.24 t) at hover, so any tilt excitation flies the paper vehicle away within a
    300 s flight.

    Attributes:
        heave_amplitude_m: peak height change above the start [m] (default 0.1)
        heave_period_s: period of the height plan [s] (default 5)
        yaw_amplitude_rad: peak yaw change [rad] (default 0.3, about 17 deg)
        yaw_period_s: period of the yaw plan [s] (default 13)
    """

    heave_amplitude_m: float = 0.1
    heave_period_s: float = 5.0
    yaw_amplitude_rad: float = 0.3
    yaw_period_s: float = 13.0

    def rotor_speeds(self, t_s: float, params: QuadParams = PAPER) -> tuple[float, ...]:
        """Rotor speeds (w1, w2, w3, w4) [rad/s] of the plan at time t_s [s]."""
        p = params
        hover_sq = p.hover_rotor_speed**2  # w_h^2 [rad^2/s^2]
        _, heave_acc = rest_to_rest_wave(t_s, self.heave_period_s)
        _, yaw_acc = rest_to_rest_wave(t_s, self.yaw_period_s)
        collective = 1.0 + self.heave_amplitude_m * heave_acc / p.g  # eq (45), in hover thrusts
        # eq (41): d w_h^2 * 4 u = Iz psi'' with rotor pairs at (collective -+ u) w_h^2
        u_yaw = p.Iz * self.yaw_amplitude_rad * yaw_acc / (4.0 * p.d * hover_sq)
        w13 = math.sqrt(hover_sq * (collective - u_yaw))  # rotors 1, 3 (counter-clockwise)
        w24 = math.sqrt(hover_sq * (collective + u_yaw))  # rotors 2, 4 (clockwise)
        return (w13, w24, w13, w24)

    def rows(
        self, flight_s: float, row_dt_s: float, params: QuadParams = PAPER
    ) -> Iterator[tuple[float, ...]]:
        """(t, w1, w2, w3, w4) rows every row_dt_s [s] from 0 to flight_s [s] inclusive."""
        if not (math.isfinite(flight_s) and flight_s > 0.0):
            raise ValueError(f"flight duration must be a positive number of seconds: {flight_s}")
        if not (math.isfinite(row_dt_s) and 0.0 < row_dt_s <= flight_s):
            raise ValueError(f"schedule row interval must be in (0, {flight_s}] s: {row_dt_s}")
        n_rows = round(flight_s / row_dt_s)
        for i in range(n_rows + 1):
            t = i * row_dt_s
            yield (t, *self.rotor_speeds(t, params))


def write_schedule(
    path: Path,
    flight_s: float,
    row_dt_s: float = 0.01,
    manoeuvre: HoverManoeuvre = HoverManoeuvre(),
    params: QuadParams = PAPER,
) -> int:
    """Write the rotor-speed schedule CSV (header t,w1,w2,w3,w4; s and rad/s); rows written."""
    count = 0
    with path.open("w", newline="") as out:
        out.write("t,w1,w2,w3,w4\n")
        for t, w1, w2, w3, w4 in manoeuvre.rows(flight_s, row_dt_s, params):
            out.write(f"{t:.3f},{w1:.9f},{w2:.9f},{w3:.9f},{w4:.9f}\n")
            count += 1
    return count


def time_model_steps(variant: str, seconds: float, repeats: int = 3) -> StepRate:
    """Best of ``repeats`` runs of at least ``seconds`` of ``make_model(variant).step`` at hover.

    The vehicle starts at rest 10 m up and the four rotors turn at PAPER.hover_rotor_speed.
    """
    _check_duration(seconds, "--seconds")
    model = make_model(variant)
    hover = PAPER.hover_rotor_speed
    rotor_speeds = (hover, hover, hover, hover)
    step = model.step
    state = model.initial_state(position=(0.0, 0.0, 10.0))
    for _ in range(1000):  # warm-up
        state = step(state, rotor_speeds, DT_S)
    best = StepRate(variant, 0, math.inf)
    for _ in range(repeats):
        state = model.initial_state(position=(0.0, 0.0, 10.0))
        steps = 0
        start = time.perf_counter()
        while True:
            for _ in range(1000):
                state = step(state, rotor_speeds, DT_S)
            steps += 1000
            wall = time.perf_counter() - start
            if wall >= seconds:
                break
        if steps / wall > best.steps_per_s:
            best = StepRate(variant, steps, wall)
    if not all(math.isfinite(x) for x in state):
        raise ValueError(f"{variant} model state went non-finite at hover: {state}")
    return best


@dataclass(frozen=True)
class RotorPyResult:
    """RotorPy's measured step rate and the settings it ran with (from the subprocess)."""

    rate: StepRate
    version: str
    python: str
    integrator: str
    aero: bool
    hover_rad_s: float
    evaluations_per_step: float


def time_rotorpy_steps(
    seconds: float, repeats: int = 3, python: Path = ROTORPY_PYTHON
) -> RotorPyResult:
    """Best of ``repeats`` runs of RotorPy's Multirotor.step at hover, in a subprocess of
    ``python`` (bench/.venv), t_step = 1 ms."""
    _check_duration(seconds, "--seconds")
    if not python.exists():
        raise FileNotFoundError(f"{python} is missing: run `{SETUP_HINT}` first")
    completed = subprocess.run(
        [str(python), "-c", ROTORPY_SCRIPT, repr(seconds), str(repeats), repr(DT_S)],
        capture_output=True,
        text=True,
        check=False,
    )
    if completed.returncode != 0:
        raise RuntimeError(f"the RotorPy benchmark failed:\n{completed.stderr.strip()}")
    report = json.loads(completed.stdout.strip().splitlines()[-1])
    return RotorPyResult(
        rate=StepRate("rotorpy", int(report["steps"]), float(report["wall_s"])),
        version=report["rotorpy"],
        python=report["python"],
        integrator=json.dumps(report["integrator"]),
        aero=bool(report["aero"]),
        hover_rad_s=float(report["hover_rad_s"]),
        evaluations_per_step=float(report["evaluations_per_step"]),
    )


def sitl_command() -> list[str]:
    """The ``sitl`` console script beside this interpreter, else ``python -m sitl``."""
    script = Path(sys.executable).parent / "sitl"
    if script.exists():
        return [str(script)]
    found = shutil.which("sitl")
    return [found] if found else [sys.executable, "-m", "sitl"]


@dataclass(frozen=True)
class ReplayResult:
    """A timed ``sitl replay`` process and where the flight went."""

    rate: StepRate
    command: tuple[str, ...]
    walls_s: tuple[float, ...]
    schedule_rows: int
    state_rows: int
    max_horizontal_m: float | None
    z_range_m: tuple[float, float] | None


def time_replay(
    flight_s: float, work_dir: Path, repeats: int = 3, dynamics: str = "paper"
) -> ReplayResult:
    """Time ``sitl replay MOTORS.csv --out STATES.csv --dynamics D`` on a flight_s [s] schedule
    (HoverManoeuvre, one row per 10 ms) as a whole process, spawn to exit; the best of
    ``repeats`` runs counts. Steps = flight_s / 1 ms (the replay's default --dt)."""
    _check_duration(flight_s, "--flight-seconds")
    motors = work_dir / "motors.csv"
    states = work_dir / "states.csv"
    rows = write_schedule(motors, flight_s)
    command = (
        *sitl_command(), "replay", str(motors), "--out", str(states), "--dynamics", dynamics
    )
    steps = round(flight_s / DT_S)
    best = StepRate(f"sitl replay ({dynamics})", steps, math.inf)
    walls: list[float] = []
    for _ in range(repeats):
        start = time.perf_counter()
        completed = subprocess.run(command, capture_output=True, text=True, check=False)
        wall = time.perf_counter() - start
        if completed.returncode != 0:
            raise RuntimeError(
                f"`{' '.join(command)}` exited {completed.returncode}:\n"
                f"{completed.stderr.strip()}"
            )
        walls.append(wall)
        if wall < best.wall_s:
            best = StepRate(best.label, steps, wall)
    state_rows, max_horizontal, z_range = _flight_summary(states)
    return ReplayResult(best, command, tuple(walls), rows, state_rows, max_horizontal, z_range)


def _flight_summary(states: Path) -> tuple[int, float | None, tuple[float, float] | None]:
    """Rows of STATES.csv, largest horizontal distance from the start [m] and the z range [m]
    (None when the file has no x, y, z columns)."""
    with states.open(newline="") as f:
        reader = csv.DictReader(f)
        fields = reader.fieldnames or []
        have_position = all(name in fields for name in ("x", "y", "z"))
        rows = 0
        x0 = y0 = None
        max_horizontal = 0.0
        z_low, z_high = math.inf, -math.inf
        for row in reader:
            rows += 1
            if not have_position:
                continue
            x, y, z = float(row["x"]), float(row["y"]), float(row["z"])
            if x0 is None or y0 is None:
                x0, y0 = x, y
            max_horizontal = max(max_horizontal, math.hypot(x - x0, y - y0))
            z_low, z_high = min(z_low, z), max(z_high, z)
    if not have_position or rows == 0:
        return rows, None, None
    return rows, max_horizontal, (z_low, z_high)


def _relative(path: str) -> str:
    """path relative to the repository root where it lies inside it."""
    try:
        return str(Path(path).relative_to(REPO_ROOT))
    except ValueError:
        return path


def _check_duration(seconds: float, name: str) -> None:
    if not (math.isfinite(seconds) and seconds > 0.0):
        raise ValueError(f"{name} must be a positive number of seconds: {seconds}")


def machine_description() -> str:
    """One line: CPU count, CPU model, Python implementation and version, OS."""
    cpu = platform.processor() or "unknown CPU"
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return (
        f"{os.cpu_count()} cores ({cpu}), {platform.python_implementation()} "
        f"{platform.python_version()}, {platform.system()} {platform.release()}"
    )


def format_report(
    in_process: Sequence[StepRate],
    rotorpy: RotorPyResult | None,
    replay: ReplayResult | None,
) -> str:
    """The table of figures and ratios against the 50x target."""
    lines = [
        f"machine: {machine_description()}",
        f"step: dt = {DT_S * 1000:g} ms, one vehicle, hover rotor speed "
        f"{PAPER.hover_rotor_speed:.3f} rad/s (paper vehicle)",
    ]
    if rotorpy is not None:
        lines.append(
            f"RotorPy {rotorpy.version} (Python {rotorpy.python}): Multirotor.step, Crazyflie "
            f"params, hover {rotorpy.hover_rad_s:.1f} rad/s, integrator {rotorpy.integrator}, "
            f"aero={rotorpy.aero}, {rotorpy.evaluations_per_step:g} derivative evaluations "
            "per step"
        )
    if replay is not None:
        program = replay.command[0] if len(replay.command) == 7 else " ".join(replay.command[:3])
        lines.append(
            f"replay: `{_relative(program)} replay MOTORS.csv --out STATES.csv "
            f"{' '.join(replay.command[-2:])}`, {replay.schedule_rows} schedule rows, "
            f"{replay.state_rows} state rows; wall s of each run: "
            + ", ".join(f"{w:.2f}" for w in replay.walls_s)
        )
        if replay.max_horizontal_m is not None and replay.z_range_m is not None:
            lines.append(
                f"replay flight: max horizontal distance from start "
                f"{replay.max_horizontal_m:.2f} m, z in [{replay.z_range_m[0]:.2f}, "
                f"{replay.z_range_m[1]:.2f}] m"
            )
    lines.append("")
    header = f"{'figure':<42} {'steps/s':>10} {'x real time':>11} {'/ RotorPy':>10} {'target':>8}"
    lines += [header, "-" * len(header)]
    base = rotorpy.rate.steps_per_s if rotorpy is not None else None

    def row(label: str, rate: StepRate, judged: bool) -> str:
        ratio = f"{rate.steps_per_s / base:9.1f}x" if base else f"{'-':>10}"
        verdict = ""
        if judged and base:
            verdict = "met" if rate.steps_per_s >= TARGET_RATIO * base else "MISSED"
        return (
            f"{label:<42} {rate.steps_per_s:>10.0f} {rate.realtime_factor:>10.1f}x "
            f"{ratio} {verdict:>8}"
        )

    for rate in in_process:
        lines.append(row(f"(a) in-process {rate.label} step", rate, False))
    if rotorpy is not None:
        lines.append(row("(b) RotorPy Multirotor.step", rotorpy.rate, False))
    if replay is not None:
        lines.append(
            row(f"(c) whole {replay.rate.label}, {replay.rate.steps * DT_S:g} s", replay.rate, True)
        )
    lines.append("")
    if base is None:
        lines.append(
            f"RotorPy not measured: no ratios. Set it up with `{SETUP_HINT}` "
            "(creates bench/.venv), then run this again."
        )
    elif replay is not None:
        need = TARGET_RATIO * base
        got = replay.rate.steps_per_s
        verdict = "met" if got >= need else "MISSED"
        lines.append(
            f"target: whole-process >= {TARGET_RATIO:g} x RotorPy = {need:.0f} steps/s "
            f"(a {replay.rate.steps * DT_S:g} s flight in <= {replay.rate.steps / need:.1f} s "
            f"wall); measured {got:.0f} steps/s = {got / base:.1f}x: {verdict}"
        )
    return "\n".join(lines)


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not (math.isfinite(value) and value > 0.0):
        raise argparse.ArgumentTypeError(f"must be a positive number: {text!r}")
    return value


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1: {text!r}")
    return value


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=_positive_float, default=2.0,
                        help="wall seconds of each timed run of (a) and (b) (default 2)")
    parser.add_argument("--repeats", type=_positive_int, default=3,
                        help="timed runs of (a) and (b); the best counts (default 3)")
    parser.add_argument("--flight-seconds", type=_positive_float, default=300.0,
                        help="simulated seconds of the replayed flight (c) (default 300)")
    parser.add_argument("--replay-repeats", type=_positive_int, default=3,
                        help="runs of the whole replay process; the best counts (default 3)")
    parser.add_argument("--replay-dynamics", default="paper", choices=("paper", "rigid-body"),
                        help="dynamics variant of the replay (c) (default paper)")
    parser.add_argument("--skip-rotorpy", action="store_true",
                        help="do not measure RotorPy (b): for when bench/.venv is missing")
    parser.add_argument("--skip-replay", action="store_true",
                        help="do not time the whole `sitl replay` process (c)")
    parser.add_argument("--rotorpy-python", type=Path, default=ROTORPY_PYTHON,
                        help=f"interpreter that has rotorpy (default {ROTORPY_PYTHON})")
    args = parser.parse_args(argv)

    if not args.skip_rotorpy and not args.rotorpy_python.exists():
        print(f"error: {args.rotorpy_python} is missing. Set RotorPy up with `{SETUP_HINT}`, "
              "or pass --skip-rotorpy to measure the paper model alone.", file=sys.stderr)
        return 2
    in_process = [time_model_steps(v, args.seconds, args.repeats) for v in ("paper", "rigid-body")]
    rotorpy = None
    if not args.skip_rotorpy:
        rotorpy = time_rotorpy_steps(args.seconds, args.repeats, args.rotorpy_python)
    replay = None
    if not args.skip_replay:
        with tempfile.TemporaryDirectory(prefix="hornet-bench-") as tmp:
            replay = time_replay(
                args.flight_seconds, Path(tmp), args.replay_repeats, args.replay_dynamics
            )
    print(format_report(in_process, rotorpy, replay))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
