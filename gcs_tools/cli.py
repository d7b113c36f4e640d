"""`gcs`: the ground tools' command line (see docs/gcs.md).

Every subcommand is added by a `register(subparsers)` function (this file's `register_*` and
the `register` of each module in `SUBCOMMAND_MODULES`): it adds its parser and
`set_defaults(run=...)`, a callable taking the parsed arguments and returning the exit
status. `--connect URL`, `--sysid N` and `--timeout S` are accepted before or after the
subcommand and are always present in the arguments (`args.connect`, `args.sysid`,
`args.timeout`). A command that talks to a vehicle first says which on stderr:
`gcs: vehicle sysid N on URL`.

Exit status: 0 done; 1 no vehicle heartbeat, a timeout or a refusal (the vehicle's reason is
printed); 2 a bad flag or value, or a malformed input file (one line naming it).
"""

from __future__ import annotations

import argparse
import importlib
import math
import struct
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

from gcs_tools.client import DEFAULT_URL, CommandRefused, GcsError, Vehicle, connect
from gcs_tools.client.action import failure_code
from gcs_tools.client.param import ParamValue, check_param_name
from gcs_tools.client.telemetry import GPS_FIX_NAMES, LANDED_STATES, Telemetry, mode_number
from gcs_tools.missionfiles import MissionFileError, read_mission, write_mission
from sitl.compiled import version_line

SUBCOMMAND_MODULES: tuple[str, ...] = ("gcs_tools.fly", "gcs_tools.plot", "gcs_tools.logs",
                                       "gcs_tools.sweep", "gcs_tools.tune")
"""Modules of other subcommands, each with `register(subparsers)` like this file's
`register_*`: `gcs fly`, `gcs plot`, `gcs log`, `gcs sweep`, `gcs tune`."""

SEVERITY_NAMES = ("EMERGENCY", "ALERT", "CRITICAL", "ERROR", "WARNING", "NOTICE", "INFO",
                  "DEBUG")
SYSTEM_STATUS_NAMES = ("UNINIT", "BOOT", "CALIBRATING", "STANDBY", "ACTIVE", "CRITICAL",
                       "EMERGENCY", "POWEROFF", "TERMINATION")


class UsageError(Exception):
    """A bad flag or value, or a malformed input file: exit status 2."""


class OneLineParser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line on stderr (`gcs: error: ...`), exit 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        sys.stderr.write(f"gcs: error: {message}\n")
        raise SystemExit(2)


# --------------------------------------------------------------------------- value types


def finite_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"not a finite number: {text!r}")
    return value


def positive_float(text: str) -> float:
    value = finite_float(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"must be > 0: {text!r}")
    return value


def non_negative_float(text: str) -> float:
    value = finite_float(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0: {text!r}")
    return value


def positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
    if value <= 0:
        raise argparse.ArgumentTypeError(f"must be > 0: {text!r}")
    return value


def bounded_float(low: float, high: float) -> Callable[[str], float]:
    def parse(text: str) -> float:
        value = finite_float(text)
        if not low <= value <= high:
            raise argparse.ArgumentTypeError(f"must be in {low:g}..{high:g}: {text!r}")
        return value
    return parse


def bounded_int(low: int, high: int) -> Callable[[str], int]:
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
        if not low <= value <= high:
            raise argparse.ArgumentTypeError(f"must be in {low}..{high}: {text!r}")
        return value
    return parse


def mode_arg(text: str) -> str:
    try:
        mode_number(text)
    except ValueError as error:
        raise argparse.ArgumentTypeError(str(error)) from None
    return text


NETWORK_SCHEMES = ("udpin", "udpout", "udp", "udpbcast", "tcp", "tcpin")
"""pymavlink URL schemes that take HOST:PORT."""


def url_arg(text: str) -> str:
    """A pymavlink URL: SCHEME:HOST:PORT with a network scheme, or the path of an existing
    serial device or log file (DEVICE[,BAUD] as pymavlink reads it)."""
    scheme, _, rest = text.partition(":")
    if scheme in NETWORK_SCHEMES:
        host, _, port = rest.rpartition(":")
        if not host or not port.isdigit() or not 1 <= int(port) <= 65535:
            raise argparse.ArgumentTypeError(f"expected {scheme}:HOST:PORT with a port in "
                                             f"1..65535, got {text!r}")
        return text
    if not Path(text.split(",", 1)[0]).exists():
        raise argparse.ArgumentTypeError(
            f"not a URL (udpin:HOST:PORT, udpout:, tcp:, ...) nor an existing device: {text!r}")
    return text


def param_name_arg(text: str) -> str:
    try:
        return check_param_name(text)
    except ValueError as error:
        raise argparse.ArgumentTypeError(str(error)) from None


# --------------------------------------------------------------------------- helpers


def common_options() -> argparse.ArgumentParser:
    """A parent parser (`parents=[common_options()]`) giving a subcommand `--connect` and
    `--timeout` after its name too; their default SUPPRESS keeps the top-level value."""
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--connect", type=url_arg, default=argparse.SUPPRESS, metavar="URL",
                        help="pymavlink connection URL")
    common.add_argument("--sysid", type=sysid_arg, default=argparse.SUPPRESS, metavar="N",
                        help="the vehicle's MAVLink system id")
    common.add_argument("--timeout", type=positive_float, default=argparse.SUPPRESS,
                        metavar="S", help="seconds to wait for the heartbeat and each answer")
    return common


def sysid_arg(text: str) -> int:
    """A MAVLink system id, 1..255."""
    value = positive_int(text)
    if value > 255:
        raise argparse.ArgumentTypeError(f"a MAVLink system id is 1..255: {text!r}")
    return value


def open_vehicle(args: argparse.Namespace) -> Vehicle:
    """Connect as `--connect` / `--sysid` / `--timeout` say (NoHeartbeat when no vehicle, or
    not the one asked for, answers) and say on stderr which vehicle it is."""
    vehicle = connect(args.connect, timeout_s=args.timeout, sysid=args.sysid)
    print(f"gcs: vehicle sysid {vehicle.target_system} on {args.connect}", file=sys.stderr,
          flush=True)
    return vehicle


def progress_printer(label: str, stream=None) -> Callable[[int, int], None]:
    """A progress callback writing `label done/total` to stderr: in place on a terminal,
    otherwise a line at every tenth and at the end."""
    out = stream if stream is not None else sys.stderr
    tty = out.isatty()
    shown = [-1]

    def progress(done: int, total: int) -> None:
        if tty:
            out.write(f"\r{label} {done}/{total}")
            if done >= total:
                out.write("\n")
        else:
            tenth = 10 if total <= 0 else (10 * done) // total
            if tenth == shown[0] and done < total:
                return
            shown[0] = tenth
            out.write(f"{label} {done}/{total}\n")
        out.flush()
    return progress


def float32_text(value: float) -> str:
    """The shortest decimal text that reads back to the same float32 (PARAM_VALUE's type)."""
    try:
        packed = struct.pack("<f", value)
    except OverflowError:
        return repr(value)
    for digits in range(6, 10):
        text = f"{value:.{digits}g}"
        if struct.pack("<f", float(text)) == packed:
            return text
    return repr(value)


def value_text(param: ParamValue) -> str:
    return str(param.value) if isinstance(param.value, int) else float32_text(param.value)


def parse_parm(text: str, source: str) -> list[tuple[str, float, int]]:
    """(name, value, line number) of a `.parm` text: `NAME,VALUE` or `NAME VALUE` per line,
    `#` comments, blank lines skipped. `UsageError` listing every malformed line."""
    entries: list[tuple[str, float, int]] = []
    problems: list[str] = []
    for number, raw in enumerate(text.splitlines(), start=1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        fields = line.replace(",", " ").split()
        if len(fields) != 2:
            problems.append(f"{source}:{number}: expected NAME,VALUE: {raw.strip()!r}")
            continue
        name, value_field = fields
        try:
            check_param_name(name)
        except ValueError as error:
            problems.append(f"{source}:{number}: {error}")
            continue
        try:
            value = float(value_field)
        except ValueError:
            value = math.nan
        if not math.isfinite(value):
            problems.append(f"{source}:{number}: {name}: not a finite number: {value_field!r}")
            continue
        entries.append((name, value, number))
    if problems:
        raise UsageError("\n".join(problems))
    return entries


# --------------------------------------------------------------------------- watch


def _num(value: float | None, fmt: str, unit: str = "") -> str:
    return "-" if value is None else f"{value:{fmt}}{unit}"


def render_watch(t: Telemetry, sysid: int) -> list[str]:
    """The lines of the `gcs watch` screen for telemetry `t`."""
    armed = "-" if t.armed is None else ("ARMED" if t.armed else "disarmed")
    status = "-" if t.system_status is None or t.system_status >= len(SYSTEM_STATUS_NAMES) \
        else SYSTEM_STATUS_NAMES[t.system_status]
    fix = "-" if t.gps_fix is None else GPS_FIX_NAMES.get(t.gps_fix, str(t.gps_fix))
    landed = "-" if t.landed_state is None else LANDED_STATES.get(t.landed_state, "?")
    home = "-" if t.home is None else f"{t.home[0]:.7f} {t.home[1]:.7f} {t.home[2]:.1f} m"
    text = "-"
    if t.last_text is not None:
        severity = SEVERITY_NAMES[t.last_text.severity] if t.last_text.severity < 8 else "?"
        text = f"[{severity}] {t.last_text.text}"
    return [
        f"system {sysid}  mode {t.mode_name or '-'}  {armed}  status {status}",
        f"attitude  roll {_num(t.roll_deg, '6.1f')}  pitch {_num(t.pitch_deg, '6.1f')}  "
        f"yaw {_num(t.yaw_deg, '5.1f')} deg",
        f"altitude  {_num(t.relative_alt_m, '.2f', ' m')} above home  "
        f"{_num(t.alt_msl_m, '.2f', ' m')} MSL  climb {_num(t.climb_mps, '.2f', ' m/s')}",
        f"speed     {_num(t.groundspeed_mps, '.2f', ' m/s')} ground  heading "
        f"{_num(t.heading_deg, '.0f', ' deg')}",
        f"battery   {_num(t.battery_v, '.2f', ' V')}  {_num(t.battery_a, '.1f', ' A')}  "
        f"{_num(t.battery_pct, 'd', ' %')}",
        f"GPS       {fix}  {_num(t.satellites, 'd', ' sats')}  "
        f"{_num(t.lat_deg, '.7f')} {_num(t.lon_deg, '.7f')}",
        f"landed    {landed}  home {home}",
        f"message   {text}",
    ]


def render_watch_plain(t: Telemetry) -> str:
    """One line of `gcs watch --plain`."""
    armed = "-" if t.armed is None else ("yes" if t.armed else "no")
    fix = "-" if t.gps_fix is None else GPS_FIX_NAMES.get(t.gps_fix, str(t.gps_fix))
    text = "-" if t.last_text is None else t.last_text.text
    return (f"mode={t.mode_name or '-'} armed={armed} roll={_num(t.roll_deg, '.1f')} "
            f"pitch={_num(t.pitch_deg, '.1f')} yaw={_num(t.yaw_deg, '.1f')} "
            f"alt={_num(t.relative_alt_m, '.2f')} gs={_num(t.groundspeed_mps, '.2f')} "
            f"batt={_num(t.battery_v, '.2f')}V/{_num(t.battery_pct, 'd')}% "
            f"gps={fix}/{_num(t.satellites, 'd')} text={text!r}")


def run_watch(args: argparse.Namespace) -> int:
    vehicle = open_vehicle(args)
    refreshes = 0
    try:
        while args.count is None or refreshes < args.count:
            vehicle.core.run_for(args.interval)
            if args.plain:
                print(render_watch_plain(vehicle.telemetry), flush=True)
            else:
                lines = render_watch(vehicle.telemetry, vehicle.target_system)
                sys.stdout.write("\x1b[H\x1b[2J" + "\n".join(lines) + "\n")
                sys.stdout.flush()
            refreshes += 1
    except KeyboardInterrupt:
        return 0
    finally:
        vehicle.close()
    return 0


def register_watch(subparsers) -> None:
    common = common_options()
    p = subparsers.add_parser("watch", parents=[common], help="live telemetry view")
    p.add_argument("--plain", action="store_true", help="one plain line per refresh")
    p.add_argument("--count", type=positive_int, help="stop after N refreshes")
    p.add_argument("--interval", type=positive_float, default=0.5,
                   help="seconds between refreshes (default 0.5)")
    p.set_defaults(run=run_watch)


# --------------------------------------------------------------------------- actions


def _action(do: Callable[[Vehicle, argparse.Namespace], str]) -> Callable[[argparse.Namespace],
                                                                          int]:
    """A run callable: connect, `do(vehicle, args)`, print what it returns, exit 0."""
    def run(args: argparse.Namespace) -> int:
        vehicle = open_vehicle(args)
        try:
            print(do(vehicle, args), flush=True)
        finally:
            vehicle.close()
        return 0
    return run


def _arm(v: Vehicle, a: argparse.Namespace) -> str:
    if a.retry_for > 0:  # refusals (pre-arm checks not passed yet) retried every second
        v.action.arm(force=a.force, retry_refused=True,
                     timeout_s=max(a.retry_for, v.core.answer_timeout_s))
    else:
        v.action.arm(force=a.force)
    return "armed"


def _disarm(v: Vehicle, a: argparse.Namespace) -> str:
    v.action.disarm(force=a.force)
    return "disarmed"


def _mode(v: Vehicle, a: argparse.Namespace) -> str:
    v.action.set_mode(a.name)
    return f"mode {v.telemetry.mode_name}"


def _takeoff(v: Vehicle, a: argparse.Namespace) -> str:
    v.action.takeoff(a.altitude, tolerance_m=a.tolerance, within=a.within)
    return f"took off: {v.telemetry.relative_alt_m:.2f} m above home"


def _land(v: Vehicle, a: argparse.Namespace) -> str:
    v.action.land(within=a.within)
    return "landed and disarmed"


def _rtl(v: Vehicle, a: argparse.Namespace) -> str:
    v.action.rtl()
    return "mode RTL"


def _goto(v: Vehicle, a: argparse.Namespace) -> str:
    v.action.goto(a.lat, a.lon, a.alt, radius_m=a.radius,
                  within=None if a.no_wait else a.within)
    if a.no_wait:
        return "goto accepted"
    t = v.telemetry
    return f"arrived: {t.lat_deg:.7f} {t.lon_deg:.7f} {t.relative_alt_m:.2f} m"


def _attitude(v: Vehicle, a: argparse.Namespace) -> str:
    v.action.attitude(a.roll, a.pitch, a.yaw, a.thrust, a.duration)
    t = v.telemetry
    return (f"attitude held {a.duration:g} s; now roll {t.roll_deg:.1f} pitch "
            f"{t.pitch_deg:.1f} yaw {t.yaw_deg:.1f} deg, {_num(t.relative_alt_m, '.2f')} m")


def _fail(v: Vehicle, a: argparse.Namespace) -> str:
    v.action.inject_failure(a.unit, a.type, a.instance)
    what = f"{a.unit.upper()}" + (f" {a.instance}" if a.instance else "")
    return f"{what}: failure cleared" if a.type.upper() == "OK" else (
        f"{what}: failure {a.type.upper()} injected")


def failure_arg(kind: str) -> Callable[[str], str]:
    def parse(text: str) -> str:
        try:
            failure_code(kind, text)
        except ValueError as error:
            raise argparse.ArgumentTypeError(str(error)) from None
        return text
    return parse


def register_actions(subparsers) -> None:
    common = common_options()
    p = subparsers.add_parser("arm", parents=[common], help="arm the motors")
    p.add_argument("--force", action="store_true", help="skip pre-arm checks (2989)")
    p.add_argument("--retry-for", type=non_negative_float, default=0.0, metavar="SECONDS",
                   help="retry a refused arm every second for this long (default 0)")
    p.set_defaults(run=_action(_arm))

    p = subparsers.add_parser("disarm", parents=[common], help="disarm the motors")
    p.add_argument("--force", action="store_true", help="disarm even in flight (21196)")
    p.set_defaults(run=_action(_disarm))

    p = subparsers.add_parser("mode", parents=[common], help="change the flight mode")
    p.add_argument("name", type=mode_arg, help="ArduCopter mode name (GUIDED, LOITER...)")
    p.set_defaults(run=_action(_mode))

    p = subparsers.add_parser("takeoff", parents=[common], help="take off (GUIDED, armed)")
    p.add_argument("altitude", type=bounded_float(0.1, 10000.0), metavar="ALT",
                   help="metres above home")
    p.add_argument("--tolerance", type=positive_float, default=0.5, metavar="M",
                   help="done within this many metres of ALT (default 0.5)")
    p.add_argument("--within", type=positive_float, default=60.0, metavar="SECONDS",
                   help="give up after this long (default 60)")
    p.set_defaults(run=_action(_takeoff))

    p = subparsers.add_parser("land", parents=[common], help="land here, wait for disarm")
    p.add_argument("--within", type=positive_float, default=120.0, metavar="SECONDS",
                   help="give up after this long (default 120)")
    p.set_defaults(run=_action(_land))

    p = subparsers.add_parser("rtl", parents=[common], help="return to launch")
    p.set_defaults(run=_action(_rtl))

    p = subparsers.add_parser("goto", parents=[common], help="fly to a point (DO_REPOSITION)")
    p.add_argument("lat", type=bounded_float(-90.0, 90.0), metavar="LAT", help="degrees")
    p.add_argument("lon", type=bounded_float(-180.0, 180.0), metavar="LON", help="degrees")
    p.add_argument("alt", type=finite_float, metavar="ALT", help="metres above home")
    p.add_argument("--radius", type=positive_float, default=1.0, metavar="M",
                   help="arrived within this horizontal distance (default 1)")
    p.add_argument("--within", type=positive_float, default=120.0, metavar="SECONDS",
                   help="give up after this long (default 120)")
    p.add_argument("--no-wait", action="store_true", help="return after the ACK")
    p.set_defaults(run=_action(_goto))

    p = subparsers.add_parser("fail", parents=[common],
                              help="inject or clear a failure (MAV_CMD_INJECT_FAILURE)")
    p.add_argument("unit", type=failure_arg("unit"), metavar="UNIT",
                   help="GPS, BARO, MAG, GYRO, ACCEL, MOTOR, RC_SIGNAL, ...")
    p.add_argument("type", type=failure_arg("type"), metavar="TYPE",
                   help="OFF, STUCK, ... or OK to clear")
    p.add_argument("--instance", type=bounded_int(0, 255), default=0, metavar="N",
                   help="which one: 0 all (default), 1 the first (a motor: 1..4)")
    p.set_defaults(run=_action(_fail))

    p = subparsers.add_parser("attitude", parents=[common],
                              help="hold an attitude (SET_ATTITUDE_TARGET at 20 Hz)")
    p.add_argument("--roll", type=bounded_float(-90.0, 90.0), default=0.0, help="degrees")
    p.add_argument("--pitch", type=bounded_float(-90.0, 90.0), default=0.0, help="degrees")
    p.add_argument("--yaw", type=finite_float, default=None,
                   help="degrees from north (default: the current heading)")
    p.add_argument("--thrust", type=bounded_float(0.0, 1.0), default=0.5,
                   help="0..1, 0.5 holds altitude (default 0.5)")
    p.add_argument("--for", dest="duration", type=positive_float, required=True,
                   metavar="SECONDS", help="how long to send it")
    p.set_defaults(run=_action(_attitude))


# --------------------------------------------------------------------------- param


def run_param(args: argparse.Namespace) -> int:
    entries = None
    if args.param_command == "load":
        try:
            text = Path(args.file).read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as error:
            raise UsageError(f"{args.file}: cannot read: {error}") from None
        entries = parse_parm(text, args.file)
    vehicle = open_vehicle(args)
    try:
        if args.param_command == "get":
            param = vehicle.param.get(args.name)
            print(f"{param.name} {value_text(param)}")
        elif args.param_command == "set":
            param = vehicle.param.set(args.name, args.value)
            print(f"{param.name} {value_text(param)}")
        elif args.param_command == "list":
            params = vehicle.param.list(progress_printer("parameters"))
            prefix = (args.filter or "").upper()
            for name, param in params.items():
                if name.upper().startswith(prefix):
                    print(f"{name:<16} {value_text(param)}")
        elif args.param_command == "save":
            params = vehicle.param.list(progress_printer("parameters"))
            lines = [f"{name},{value_text(p)}" for name, p in params.items()]
            try:
                Path(args.file).write_text("\n".join(lines) + "\n", encoding="utf-8")
            except OSError as error:
                raise UsageError(f"{args.file}: cannot write: {error}") from None
            print(f"saved {len(params)} parameters to {args.file}")
        else:
            return _param_load(vehicle, entries or [], args.file)
    finally:
        vehicle.close()
    return 0


def _param_load(vehicle: Vehicle, entries: Sequence[tuple[str, float, int]], source: str
                ) -> int:
    """Set each parameter of the file whose value differs; report refusals (exit 1)."""
    params = vehicle.param.list(progress_printer("parameters"))
    changed = unchanged = 0
    refused: list[str] = []
    for name, value, line in entries:
        current = params.get(name)
        if current is None:
            refused.append(f"{source}:{line}: {name}: no such parameter on the vehicle")
            continue
        if math.isclose(float(current.value), value, rel_tol=1e-6, abs_tol=1e-7):
            unchanged += 1
            continue
        try:
            vehicle.param.set(name, value, current.param_type)
            changed += 1
        except (CommandRefused, ValueError) as error:
            refused.append(f"{source}:{line}: {error}")
    for text in refused:
        print(f"gcs: {text}", file=sys.stderr)
    print(f"loaded {source}: {changed} set, {unchanged} unchanged, {len(refused)} refused")
    return 1 if refused else 0


def register_param(subparsers) -> None:
    common = common_options()
    p = subparsers.add_parser("param", parents=[common], help="vehicle parameters")
    sub = p.add_subparsers(dest="param_command", required=True, metavar="COMMAND")
    q = sub.add_parser("list", parents=[common], help="print every parameter")
    q.add_argument("--filter", metavar="PREFIX", help="only names starting with PREFIX")
    q = sub.add_parser("get", parents=[common], help="print one parameter")
    q.add_argument("name", type=param_name_arg, metavar="NAME")
    q = sub.add_parser("set", parents=[common], help="set one parameter")
    q.add_argument("name", type=param_name_arg, metavar="NAME")
    q.add_argument("value", type=finite_float, metavar="VALUE")
    q = sub.add_parser("save", parents=[common], help="write all to a .parm file")
    q.add_argument("file", metavar="FILE")
    q = sub.add_parser("load", parents=[common], help="set each of a .parm file")
    q.add_argument("file", metavar="FILE")
    p.set_defaults(run=run_param)


# --------------------------------------------------------------------------- mission


def run_mission(args: argparse.Namespace) -> int:
    items = None
    if args.mission_command == "upload":
        try:
            items = read_mission(args.file)
        except MissionFileError as error:
            raise UsageError(str(error)) from None
    vehicle = open_vehicle(args)
    try:
        if args.mission_command == "upload":
            vehicle.mission.upload(items or [], progress=progress_printer("mission items"))
            print(f"uploaded {len(items or [])} items from {args.file}")
        elif args.mission_command == "download":
            items = vehicle.mission.download(progress=progress_printer("mission items"))
            try:
                kind = write_mission(args.file, items)
            except MissionFileError as error:
                raise GcsError(str(error)) from None
            print(f"downloaded {len(items)} items to {args.file} ({kind})")
        else:
            vehicle.mission.clear()
            print("mission cleared")
    finally:
        vehicle.close()
    return 0


def register_mission(subparsers) -> None:
    common = common_options()
    p = subparsers.add_parser("mission", parents=[common], help="vehicle mission")
    sub = p.add_subparsers(dest="mission_command", required=True, metavar="COMMAND")
    q = sub.add_parser("upload", parents=[common], help="upload a .plan or QGC WPL 110 file")
    q.add_argument("file", metavar="FILE")
    q = sub.add_parser("download", parents=[common],
                       help="download to FILE (.plan, else QGC WPL 110)")
    q.add_argument("file", metavar="FILE")
    sub.add_parser("clear", parents=[common], help="clear the mission")
    p.set_defaults(run=run_mission)


# --------------------------------------------------------------------------- main


def build_parser() -> argparse.ArgumentParser:
    """The `gcs` parser with every subcommand registered."""
    parser = OneLineParser(prog="gcs", description="Ground tools for an ArduPilot-style "
                           "copter over MAVLink (see docs/gcs.md).")
    parser.add_argument("--version", action="version", version=version_line("gcs"),
                        help="print the version and whether this run is compiled or pure Python")
    parser.add_argument("--connect", type=url_arg, default=DEFAULT_URL, metavar="URL",
                        help=f"pymavlink connection URL (default {DEFAULT_URL})")
    parser.add_argument("--sysid", type=sysid_arg, default=None, metavar="N",
                        help="talk to the vehicle with this MAVLink system id (1 + its "
                        "instance) when several send to the same port (default: the first "
                        "heard)")
    parser.add_argument("--timeout", type=positive_float, default=10.0, metavar="S",
                        help="seconds to wait for the vehicle's heartbeat and for each "
                             "answer (default 10)")
    subparsers = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for register in (register_watch, register_actions, register_param, register_mission):
        register(subparsers)
    for module_name in SUBCOMMAND_MODULES:
        importlib.import_module(module_name).register(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.run(args)
    except UsageError as error:
        print(f"gcs: {error}", file=sys.stderr)
        return 2
    except (GcsError, ValueError) as error:
        print(f"gcs: {error}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
