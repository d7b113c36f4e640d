"""`gcs log list|download|erase`: the vehicle's onboard DataFlash logs over MAVLink.

    gcs log list                      # id, size and name of every log, oldest first
    gcs log download ID [-o FILE]     # log ID (``latest`` = the newest) to FILE
    gcs log erase                     # delete every log on the vehicle

The vehicle answers only while disarmed (as ArduPilot). A download asks again for every piece
lost on the way, so the file is the vehicle's, byte for byte.
"""

from __future__ import annotations

import argparse

from gcs_tools.cli import common_options, open_vehicle, progress_printer
from gcs_tools.client import GcsError


def _log_id(text: str) -> int | str:
    if text == "latest":
        return text
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a log id (1, 2, ... or latest)"
                                         ) from None
    if not 1 <= value <= 0xFFFF:
        raise argparse.ArgumentTypeError(f"log id {value} is not in 1..65535")
    return value


def register(subparsers) -> argparse.ArgumentParser:
    """Add the ``log`` subcommand to the `gcs` parser's subparsers."""
    common = common_options()
    p = subparsers.add_parser("log", parents=[common], help="onboard logs (list, download, "
                              "erase)")
    sub = p.add_subparsers(dest="log_command", required=True, metavar="COMMAND")
    sub.add_parser("list", parents=[common], help="list the onboard logs")
    q = sub.add_parser("download", parents=[common], help="download one log")
    q.add_argument("id", type=_log_id, metavar="ID", help="log id from `gcs log list`, or latest")
    q.add_argument("-o", "--output", metavar="FILE",
                   help="where to write it (default: log_ID.bin)")
    sub.add_parser("erase", parents=[common], help="delete every onboard log")
    p.set_defaults(run=run_log)
    return p


def run_log(args: argparse.Namespace) -> int:
    vehicle = open_vehicle(args)
    try:
        if args.log_command == "list":
            entries = vehicle.logs.list()
            if not entries:
                print("no logs")
            for entry in entries:
                print(f"{entry.id:5d} {entry.size:10d} bytes")
        elif args.log_command == "download":
            log_id = args.id
            if log_id == "latest":
                entries = vehicle.logs.list()
                if not entries:
                    raise GcsError("no logs on the vehicle")
                log_id = entries[-1].id
            data = vehicle.logs.download(log_id, progress=progress_printer("log bytes"))
            path = args.output or f"log_{log_id}.bin"
            try:
                with open(path, "wb") as handle:
                    handle.write(data)
            except OSError as exc:
                raise GcsError(f"{path}: cannot write: {exc.strerror}") from None
            print(f"downloaded log {log_id}: {len(data)} bytes to {path}")
        else:
            vehicle.logs.erase()
            print("logs erased")
    finally:
        vehicle.close()
    return 0
