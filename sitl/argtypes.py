"""Command-line value types shared by `sitl`, `sitl physics` and `firmware-emul`: each turns a
flag's text into a value or raises argparse.ArgumentTypeError naming the text, so a bad flag
is one line of error and exit status 2."""

from __future__ import annotations

import argparse
import math
import os


def _number(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        return math.nan


def positive_float(text: str) -> float:
    """A finite number > 0."""
    value = _number(text)
    if not (math.isfinite(value) and value > 0.0):
        raise argparse.ArgumentTypeError(f"{text!r} must be a positive number")
    return value


def duration(text: str) -> float:
    """A positive number of seconds."""
    value = _number(text)
    if not (math.isfinite(value) and value > 0.0):
        raise argparse.ArgumentTypeError(f"{text!r} is not a positive number of seconds")
    return value


def link_timeout(text: str) -> float | None:
    """A number of seconds >= 0; 0 means no timeout (None: wait for ever)."""
    value = _number(text)
    if not (math.isfinite(value) and value >= 0.0):
        raise argparse.ArgumentTypeError(f"{text!r} is not a number of seconds >= 0 "
                                         "(0: wait for ever)")
    return None if value == 0.0 else value


LINK_TIMEOUT_HELP = ("give up when the other process is silent this long [s wall] (default "
                     "300; 0: wait for ever); a paused process only pauses the flight")


def speedup(text: str) -> float | None:
    """A positive number, or ``max`` (None: as fast as the machine allows)."""
    if text == "max":
        return None
    value = _number(text)
    if not (math.isfinite(value) and value > 0.0):
        raise argparse.ArgumentTypeError(f"{text!r} is not a positive number or 'max'")
    return value


def _integer(text: str) -> int | None:
    try:
        return int(text)
    except ValueError:
        return None


def instance(text: str) -> int:
    """A SITL instance number N in 0..254 (its ports are offset by N)."""
    n = _integer(text)
    if n is None or not 0 <= n <= 254:
        raise argparse.ArgumentTypeError(f"{text!r} is not an instance number in 0..254")
    return n


def seed(text: str) -> int:
    """A random seed: an integer >= 0."""
    n = _integer(text)
    if n is None or n < 0:
        raise argparse.ArgumentTypeError(f"{text!r} is not a seed (an integer >= 0)")
    return n


def address(text: str) -> tuple[str, int]:
    """HOST:PORT with a port in 1..65535."""
    host, _, port = text.rpartition(":")
    number = _integer(port)
    if not host or number is None or not 1 <= number <= 65535:
        raise argparse.ArgumentTypeError(f"{text!r} is not HOST:PORT with a port in 1..65535")
    return host, number


def output_file(text: str) -> str:
    """The path of a file to write, checked before any work starts: it is not a folder, and
    it can be written (an existing file) or created (the nearest existing folder above it is
    writable; the tool creates the folders missing in between). Nothing is created here."""
    if not text:
        raise argparse.ArgumentTypeError("an output file name is needed, got ''")
    path = os.path.abspath(text)
    folder = os.path.dirname(path)
    while not os.path.exists(folder):
        folder = os.path.dirname(folder)
    if os.path.isdir(path):
        problem = "it is a folder"
    elif os.path.exists(path):
        problem = None if os.access(path, os.W_OK) else "the file is not writable"
    elif not os.path.isdir(folder):
        problem = f"{folder!r} is not a folder"
    elif not os.access(folder, os.W_OK | os.X_OK):
        problem = f"folder {folder!r} is not writable"
    else:
        problem = None
    if problem is None:
        return text
    raise argparse.ArgumentTypeError(f"cannot write {text!r}: {problem}")
