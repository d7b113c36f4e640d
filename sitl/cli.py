"""The `sitl` command.

    sitl replay MOTORS.csv --out STATES.csv [--dynamics paper|rigid-body] [--without TERM]...
                [--dt S] [--with ground,motors,drag,wind,...]
    sitl demo   (what `make run` shows: the paper's model flown open loop, printed)

Exit status: 0 on success, 2 on bad input (one line on stderr naming the problem).
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Sequence

from sitl.dynamics import TERMS, VARIANTS, make_model
from sitl.params import PAPER
from sitl.replay import (
    PureModelRunner,
    ScheduleError,
    ScheduleRow,
    read_schedule,
    replay,
    write_states,
)


class UsageError(ValueError):
    """A bad command-line value; the message names the flag and the value."""


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (math.isfinite(value) and value > 0.0):
        raise argparse.ArgumentTypeError(f"{text!r} must be a positive number")
    return value


def _split_names(values: Sequence[str] | None) -> list[str]:
    names: list[str] = []
    for value in values or ():
        names.extend(n.strip() for n in value.split(",") if n.strip())
    return names


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="sitl", description="Hornet SITL: the Gardecki et al. quadrotor, simulated."
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    rp = sub.add_parser(
        "replay",
        help="fly the physics open loop on a rotor-speed schedule",
        description="Replay a rotor-speed schedule (t,w1,w2,w3,w4 in s and rad/s) through the "
        "physics open loop and write the states at each input time.",
    )
    rp.add_argument("schedule", metavar="MOTORS.csv")
    rp.add_argument("--out", required=True, metavar="STATES.csv")
    rp.add_argument("--dynamics", default="paper", metavar="|".join(VARIANTS))
    rp.add_argument(
        "--without", action="append", metavar="TERM",
        help="switch a model term off (repeatable or comma-separated): "
        + ", ".join(sorted(set().union(*TERMS.values()))),
    )
    rp.add_argument("--dt", type=_positive_float, default=0.001, metavar="S",
                    help="integration step [s] (default 0.001)")
    rp.add_argument(
        "--with", dest="additions", action="append", metavar="NAME",
        help="add what the paper lacks (repeatable or comma-separated); default: none",
    )
    rp.add_argument("--seed", type=int, default=0, help="seed of every random draw (wind)")
    rp.add_argument("--wind", metavar="SPEED,FROM_DEG[,UP]", help="steady wind (with wind)")
    rp.add_argument("--turbulence", metavar="light|moderate|severe|W20",
                    help="Dryden turbulence intensity (with wind)")

    sub.add_parser("demo", help="fly the paper's model open loop and print the states")
    return parser


def _replay(args: argparse.Namespace) -> int:
    if args.dynamics not in VARIANTS:
        raise UsageError(f"--dynamics {args.dynamics!r}: choose one of {', '.join(VARIANTS)}")
    without = _split_names(args.without)
    known = TERMS[args.dynamics]
    for name in without:
        if name not in known:
            raise UsageError(
                f"--without {name!r}: not a term of the {args.dynamics} model; "
                f"known: {', '.join(sorted(known))}"
            )
    additions = _split_names(args.additions)
    rows = read_schedule(args.schedule)
    model = make_model(args.dynamics, PAPER, without)
    if additions:
        from sitl.world import World, WorldConfig, parse_additions

        try:
            config = WorldConfig.for_replay(
                dynamics=args.dynamics, without=frozenset(without),
                additions=parse_additions(additions), seed=args.seed,
                wind=args.wind, turbulence=args.turbulence,
            )
        except ValueError as exc:
            raise UsageError(str(exc)) from None
        runner = World(config)
    else:
        runner = PureModelRunner(model)
    n = write_states(args.out, replay(runner, rows, args.dt))
    print(f"replayed {n} rows ({rows[-1].t - rows[0].t:g} s) -> {args.out}")
    return 0


def _demo() -> int:
    """Hover, a roll doublet on rotors 2/4 and a climb, open loop, at 1 ms; print the states."""
    w = PAPER.hover_rotor_speed
    schedule = [
        ScheduleRow(0.0, (w, w, w, w)),
        ScheduleRow(1.0, (w, w - 0.3, w, w + 0.3)),
        ScheduleRow(1.2, (w, w + 0.3, w, w - 0.3)),
        ScheduleRow(1.4, (w, w, w, w)),
        ScheduleRow(2.0, (w + 0.5, w + 0.5, w + 0.5, w + 0.5)),
        ScheduleRow(3.0, (w, w, w, w)),
        ScheduleRow(4.0, (w, w, w, w)),
    ]
    print(f"The paper's quadrotor, eqs (42)-(51) as printed, hover speed {w:.3f} rad/s (E4).")
    print("Open loop: hover 1 s, roll doublet on rotors 2/4, then a climb pulse.")
    print(f"{'t [s]':>6} {'z [m]':>8} {'vz_b [m/s]':>11} {'phi [deg]':>10} {'wx [rad/s]':>11}")
    runner = PureModelRunner(make_model("paper"))
    for row in replay(runner, schedule, 0.001):
        t, _x, _y, z, _vx, _vy, vz, phi, _th, _psi, wx, _wy, _wz = row
        print(f"{t:6.2f} {z:8.3f} {vz:11.3f} {math.degrees(phi):10.3f} {wx:11.4f}")
    print("Next: `sitl replay MOTORS.csv --out STATES.csv` flies your own schedule.")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        if args.command == "replay":
            return _replay(args)
        return _demo()
    except (ScheduleError, UsageError) as exc:
        print(f"sitl {args.command}: error: {exc}", file=sys.stderr)
        return 2
