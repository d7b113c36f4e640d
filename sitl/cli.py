"""The `sitl` command.

    sitl [VEHICLE OPTIONS]        one vehicle: physics and firmware processes (sitl.launcher)
    sitl physics [WORLD OPTIONS]  the world alone, waiting for a firmware on the link
    sitl replay MOTORS.csv --out STATES.csv [--dynamics paper|rigid-body] [--without TERM]...
                [--dt S] [--with ground,motors,drag,wind,...]
    sitl demo                     the paper's model flown open loop, printed

Exit status: 0 on success, 2 on bad input (one line on stderr naming the problem); the
vehicle and physics commands document their own (sitl.launcher, sitl.physics.process).
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Sequence

from sitl import argtypes
from sitl.compiled import version_line
from sitl.link.kinds import DEFAULT_LINK, LINK_KINDS, LinkPlace, link_help, link_kind
from sitl.physics.dynamics import TERMS, VARIANTS, make_model
from sitl.physics.params import PAPER
from sitl.physics.replay import (
    PureModelRunner,
    ScheduleError,
    ScheduleRow,
    read_schedule,
    replay,
    write_states,
)


class UsageError(ValueError):
    """A bad command-line value; the message names the flag and the value."""


def _split_names(values: Sequence[str] | None) -> list[str]:
    names: list[str] = []
    for value in values or ():
        names.extend(n.strip() for n in value.split(",") if n.strip())
    return names


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        allow_abbrev=False,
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
    rp.add_argument("--dt", type=argtypes.positive_float, default=0.001, metavar="S",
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

    ph = sub.add_parser("physics", allow_abbrev=False,
                        help="the world alone, waiting for a firmware on the link",
                        description="Run the physics process: bind the link of instance N and "
                        "wait for a firmware (firmware-emul) to connect.")
    add_world_options(ph)
    add_link_options(ph)
    ph.add_argument("--bind", type=argtypes.address, metavar="HOST:PORT",
                    help="UDP link address (default 127.0.0.1:9002 + 10 N)")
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
    try:
        argtypes.output_file(args.out)
    except argparse.ArgumentTypeError as exc:
        raise UsageError(f"--out: {exc}") from None
    rows = read_schedule(args.schedule)
    model = make_model(args.dynamics, PAPER, without)
    if additions:
        from sitl.physics.world import World, WorldConfig, parse_additions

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
    try:
        n = write_states(args.out, replay(runner, rows, args.dt))
    except OSError as exc:
        raise UsageError(f"--out: cannot write {args.out!r}: {exc.strerror or exc}") from None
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


SUBCOMMANDS = ("replay", "demo", "physics")


def add_world_options(p: argparse.ArgumentParser) -> None:
    """The options of the world, shared by `sitl` and `sitl physics`."""
    p.add_argument("--instance", type=argtypes.instance, default=0, metavar="N",
                   help="instance N: ports offset by N (link 9002+10N, MAVLink 5760+10N ...)")
    p.add_argument("--speedup", type=argtypes.speedup, default=1.0, metavar="X|max",
                   help="simulated seconds per wall second (default 1; max: flat out)")
    p.add_argument("--seed", type=argtypes.seed, default=0, help="seed of every random draw")
    p.add_argument("--dynamics", default="rigid-body", choices=list(VARIANTS),
                   help="rigid-body (default: Newton-Euler, errata E1-E3 corrected) or paper "
                   "(eqs 42-51 as printed)")
    p.add_argument("--without", action="append", metavar="TERM",
                   help="switch a model term off (repeatable or comma-separated)")
    p.add_argument("--with", dest="additions", action="append", metavar="NAME",
                   help="additions to the printed model (default: all)")
    p.add_argument("--home", metavar="LAT,LON,ALT,HDG",
                   help="home: degrees, metres MSL, compass heading (default: Poznan, Piotrowo)")
    p.add_argument("--duration", type=argtypes.duration, metavar="SECONDS",
                   help="stop after this much simulated time (exit 0)")
    p.add_argument("--log", metavar="DIR", help="write DIR/truth.csv (and DIR/flight.tlog)")
    p.add_argument("--wind", metavar="SPEED,FROM_DEG[,UP]", help="steady wind [m/s, deg]")
    p.add_argument("--turbulence", metavar="light|moderate|severe|W20",
                   help="Dryden turbulence intensity")
    p.add_argument("--gust", action="append", metavar="START,DURATION,SPEED,FROM_DEG",
                   help="a 1-cosine discrete gust (repeatable)")
    p.add_argument("--impulse", action="append", metavar="START,DUR,FX,FY,FZ,TX,TY,TZ",
                   help="a body-frame force/torque impulse [s, N, N m] (repeatable)")
    p.add_argument("--gps-outage", action="append", metavar="START,DURATION",
                   help="the GPS loses its fix for DURATION s from START s (repeatable)")


def add_link_options(p: argparse.ArgumentParser) -> None:
    """The link options, shared by `sitl` and `sitl physics`."""
    p.add_argument("--link", choices=list(LINK_KINDS), default=DEFAULT_LINK, help=link_help())
    p.add_argument("--pipeline", action="store_true",
                   help="pipelined lockstep: the physics integrates the next interval while "
                   "the firmware computes (each motor command acts one exchange, 2 ms, later)")
    p.add_argument("--link-timeout", type=argtypes.link_timeout, default=300.0, metavar="S",
                   help=argtypes.LINK_TIMEOUT_HELP)


def _gps_outage(text: str) -> tuple[float, float]:
    """START,DURATION [s] of a GPS outage; ValueError naming the text otherwise."""
    parts = text.split(",")
    try:
        start, duration = (float(x) for x in parts)
    except ValueError:
        raise ValueError(f"--gps-outage {text!r}: expected START,DURATION in seconds") from None
    if not (math.isfinite(start) and start >= 0.0 and math.isfinite(duration)
            and duration > 0.0):
        raise ValueError(f"--gps-outage {text!r}: need START >= 0 and DURATION > 0")
    return (start, duration)


def world_config(args: argparse.Namespace):
    """The WorldConfig of parsed world options (UsageError naming a bad value)."""
    from sitl.geodesy import DEFAULT_HOME, parse_home
    from sitl.physics.disturbances import parse_impulse
    from sitl.physics.wind import parse_gust, parse_turbulence, parse_wind
    from sitl.physics.world import ADDITIONS, WorldConfig, parse_additions

    try:
        without = _split_names(args.without)
        for name in without:
            if name not in TERMS[args.dynamics]:
                raise ValueError(f"--without {name!r}: not a term of the {args.dynamics} model; "
                                 f"known: {', '.join(sorted(TERMS[args.dynamics]))}")
        names = _split_names(args.additions)
        return WorldConfig(
            dynamics=args.dynamics, without=frozenset(without),
            additions=parse_additions(names) if names else frozenset(ADDITIONS),
            seed=args.seed,
            home=parse_home(args.home) if args.home else DEFAULT_HOME,
            steady_wind_nwu=parse_wind(args.wind) if args.wind else (0.0, 0.0, 0.0),
            turbulence_w20=parse_turbulence(args.turbulence) if args.turbulence else 0.0,
            gusts=tuple(parse_gust(g) for g in args.gust or ()),
            impulses=tuple(parse_impulse(i) for i in args.impulse or ()),
            gps_outages=tuple(_gps_outage(text) for text in args.gps_outage or ()),
        )
    except ValueError as exc:
        raise UsageError(str(exc)) from None


def _physics(args: argparse.Namespace) -> int:
    import signal

    from sitl.link.codec import LinkError
    from sitl.physics.process import run_physics

    def interrupt(signum, frame):
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, interrupt)
    config = world_config(args)
    place = LinkPlace(args.instance, args.bind, silence_timeout_s=args.link_timeout)
    try:
        link = link_kind(args.link).physics(place)
    except ValueError as exc:
        raise UsageError(f"--bind: {exc}") from None
    except (LinkError, OSError) as exc:
        raise UsageError(f"{exc}; is another physics on instance {args.instance}? "
                         "(--instance N)") from None
    return run_physics(config, link, args.duration, args.log, args.speedup,
                       instance=args.instance, pipelined=args.pipeline)


def build_vehicle_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        allow_abbrev=False,
        prog="sitl",
        description="Start one Hornet SITL vehicle: physics and firmware processes. Other "
        "commands: sitl physics | replay | demo (see `sitl COMMAND --help`).",
    )
    p.add_argument("--version", action="version", version=version_line("sitl"),
                   help="print the version and whether this run is compiled or pure Python")
    add_world_options(p)
    add_link_options(p)
    p.add_argument("--params", metavar="FILE",
                   help="ArduPilot .parm file applied over the stored parameters at every boot")
    p.add_argument("--wipe", action="store_true",
                   help="empty this instance's parameter store (params-instance<N>.parm in the "
                   "working directory): start from the defaults")
    p.add_argument("--out", action="append", default=[], metavar="udp:HOST:PORT",
                   help="extra MAVLink UDP target (repeatable)")
    p.add_argument("--signing-key", metavar="FILE", help="MAVLink 2 signing key file")
    p.add_argument("--dataflash-dir", metavar="DIR",
                   help="the firmware's onboard DataFlash logs (default: ./logs)")
    return p


def check_firmware_inputs(args: argparse.Namespace) -> None:
    """The firmware's parameters as it will boot them (the store unless --wipe, then --params)
    read and checked before anything starts: UsageError with the one line naming the file,
    line and problem. Nothing is written."""
    from pathlib import Path

    from firmware_emul.vehicle.param_defs import default_store
    from firmware_emul.vehicle.param_storage import ParamSources, ParamStorage, store_path
    from firmware_emul.vehicle.params import ParamError

    storage = None if args.wipe else ParamStorage(store_path(args.instance))
    sources = ParamSources(storage, Path(args.params) if args.params else None)
    try:
        sources.apply(default_store())
    except ParamError as exc:
        raise UsageError(str(exc)) from None


def check_instance_free(instance: int, link: str) -> None:
    """UsageError naming what is taken and a free instance when another vehicle (or any
    program) holds instance N's ports."""
    from sitl.launcher import free_instance, instance_in_use

    taken = instance_in_use(instance, link)
    if taken is None:
        return
    other = free_instance(instance + 1, link)
    hint = f"; start this one with --instance {other}" if other is not None else ""
    raise UsageError(f"instance {instance} is in use ({taken}): another vehicle runs on it"
                     + hint)


def _vehicle(argv: Sequence[str]) -> int:
    from sitl.launcher import run

    parser = build_vehicle_parser()
    args = parser.parse_args(argv)
    world_config(args)  # validate here, so a bad value is one line and exit 2
    check_firmware_inputs(args)
    check_instance_free(args.instance, args.link)
    passthrough = {"--params", "--out", "--signing-key", "--dataflash-dir", "--wipe"}
    physics_args: list[str] = []
    firmware_args = ["--instance", str(args.instance)]
    flags = {"--pipeline", "--wipe"}  # the vehicle options without a value
    it = iter(argv)
    for token in it:  # every other vehicle option takes one value: --name VALUE or --name=VALUE
        key = token.split("=", 1)[0]
        pair = [token] if "=" in token or key in flags else [token, next(it)]
        if key in passthrough:
            firmware_args += pair
        else:
            physics_args += pair
        if key in ("--log", "--link", "--link-timeout"):
            firmware_args += pair
    return run(physics_args, firmware_args)


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] not in SUBCOMMANDS:
        try:
            return _vehicle(argv)
        except UsageError as exc:
            print(f"sitl: error: {exc}", file=sys.stderr)
            return 2
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        if args.command == "replay":
            return _replay(args)
        if args.command == "physics":
            return _physics(args)
        return _demo()
    except (ScheduleError, UsageError) as exc:
        print(f"sitl {args.command}: error: {exc}", file=sys.stderr)
        return 2
