"""The `firmware-emul` command: the flight controller alone, connecting to a physics.

    firmware-emul [--instance N] [--link udp|shm] [--physics HOST:PORT] [--params FILE] [--wipe]
                  [--out udp:HOST:PORT]... [--log DIR] [--dataflash-dir DIR]
                  [--signing-key FILE] [--no-default-links] [--connect-timeout S]
                  [--link-timeout S]

The parameters stay in params-instance<N>.parm in the working directory (loaded at boot,
written on every PARAM_SET; --wipe starts from the defaults).
Prints `READY sysid=<n> udp=<host:port,...> tcp=<host:port>` once MAVLink is up.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from firmware_emul.mavlink.links import parse_out
from firmware_emul.process import FirmwareOptions, run_firmware
from firmware_emul.vehicle.param_storage import store_path
from firmware_emul.vehicle.params import ParamError
from sitl import argtypes
from sitl.compiled import version_line
from sitl.link.kinds import DEFAULT_LINK, LINK_KINDS, link_help


def _out(text: str) -> tuple[str, int]:
    try:
        return parse_out(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="firmware-emul", allow_abbrev=False,
                                description="Hornet flight controller emulator (one process).")
    p.add_argument("--version", action="version", version=version_line("firmware-emul"),
                   help="print the version and whether this run is compiled or pure Python")
    p.add_argument("--instance", type=argtypes.instance, default=0, help="SITL instance N (ports)")
    p.add_argument("--physics", type=argtypes.address, metavar="HOST:PORT",
                   help="physics link address (default 127.0.0.1:9002 + 10 N)")
    p.add_argument("--link", choices=list(LINK_KINDS), default=DEFAULT_LINK, help=link_help())
    p.add_argument("--params", metavar="FILE",
                   help="ArduPilot .parm file applied over the stored parameters at boot")
    p.add_argument("--wipe", action="store_true",
                   help="empty the parameter store (params-instance<N>.parm): start from the "
                   "defaults")
    p.add_argument("--out", type=_out, action="append", default=[], metavar="udp:HOST:PORT",
                   help="extra MAVLink UDP target (repeatable)")
    p.add_argument("--host", default="127.0.0.1",
                   help="address of the default MAVLink links (default loopback)")
    p.add_argument("--no-default-links", action="store_true",
                   help="no UDP 14550/14540+N and TCP 5760+10N links (only --out)")
    p.add_argument("--log", metavar="DIR", help="write DIR/flight.tlog")
    p.add_argument("--dataflash-dir", default="logs", metavar="DIR",
                   help="onboard DataFlash logs NNNNNNNN.BIN and LASTLOG.TXT (default: logs "
                   "in the working directory, as ArduPilot SITL)")
    p.add_argument("--signing-key", metavar="FILE", help="MAVLink 2 signing key file")
    p.add_argument("--connect-timeout", type=float, default=30.0, metavar="S",
                   help="wait this long for a physics [s] (default 30)")
    p.add_argument("--link-timeout", type=argtypes.link_timeout, default=300.0, metavar="S",
                   help=argtypes.LINK_TIMEOUT_HELP)
    return p


def options_from(args: argparse.Namespace) -> FirmwareOptions:
    """The FirmwareOptions of parsed command-line arguments."""
    return FirmwareOptions(
        instance=args.instance, physics=args.physics, link=args.link, params_file=args.params,
        param_store=store_path(args.instance), wipe=args.wipe,
        outs=tuple(args.out), host=args.host, default_links=not args.no_default_links,
        log_dir=args.log, dataflash_dir=args.dataflash_dir, signing_key_file=args.signing_key,
        connect_timeout_s=args.connect_timeout, link_timeout_s=args.link_timeout,
    )


def main(argv: Sequence[str] | None = None) -> int:
    options = options_from(build_parser().parse_args(argv))
    try:
        return run_firmware(options)
    except (ParamError, ValueError, OSError) as exc:
        print(f"firmware-emul: error: {exc}", file=sys.stderr)
        return 2
