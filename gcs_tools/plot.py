"""`gcs plot LOG [LOG2] [--paper] -o FILE.png`: pictures of a flight's truth.csv or of the
vehicle's onboard DataFlash log (a ``.BIN``).

One run: the Euler angles (the paper's figs 5-7), the rotor speeds in the pairs 2-4 and 1-3
(figs 8 and 9) and the altitude. Two runs: the comparison of figs 10-12, each Euler angle of
both runs on one axis (e.g. with and without eq (52), "WGE"), and their difference.

truth.csv (sitl.physics.process / gcs fly ``--log``) holds the state in the paper's frames:
Euler angles phi, theta, psi of BF = FLU w.r.t. EF = NWU [rad], z up [m], rotor speeds
[rad/s]. By default the angles are drawn as MAVLink reports them (roll, pitch, yaw of FRD
w.r.t. NED, degrees: pitch = -theta, yaw = -psi, sitl.frames); ``--paper`` draws the paper's
own phi, theta, psi in radians, as its figures do. matplotlib is an optional extra
(``pip install hornet-sitl[plot]``).

A ``.BIN`` (the firmware's onboard log, `gcs log download`, `gcs fly --log DIR`'s
``DIR/logs``) gives what the vehicle knew rather than the truth: the estimated attitude (ATT,
converted to the paper's frames), the estimated altitude above home (CTUN.Alt) and the
commanded rotor speeds (RCOU PWM -> FRAME_WMAX * (PWM - 1000) / 1000, FRAME_WMAX from the
log's PARM), one row per CTUN record (10 Hz).
"""

from __future__ import annotations

import argparse
import csv
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from sitl import argtypes
from sitl.frames import euler_paper_to_ned

if TYPE_CHECKING:
    from matplotlib.figure import Figure

NEEDED = ("t", "z", "phi", "theta", "psi", "w1", "w2", "w3", "w4")


@dataclass(frozen=True)
class TruthLog:
    """The columns of one truth.csv that the plots use: time [s], altitude z [m, up],
    Euler angles of the paper [rad], rotor speeds w1..w4 [rad/s]."""

    label: str
    t: tuple[float, ...]
    z: tuple[float, ...]
    euler: tuple[tuple[float, ...], tuple[float, ...], tuple[float, ...]]
    rotors: tuple[tuple[float, ...], ...]


def read_truth(path: str | Path, label: str | None = None,
               window: tuple[float, float] | None = None) -> TruthLog:
    """Read truth.csv (or a folder holding one), keeping rows with t in ``window`` [s].
    ValueError naming the file, row and problem for anything malformed."""
    p = Path(path)
    if p.is_dir():
        p = p / "truth.csv"
    try:
        handle = open(p, newline="")  # noqa: SIM115 - closed below
    except OSError as exc:
        raise ValueError(f"{p}: cannot read: {exc.strerror}") from None
    with handle:
        reader = csv.reader(handle)
        header = next(reader, None)
        if header is None:
            raise ValueError(f"{p}: empty file")
        missing = [c for c in NEEDED if c not in header]
        if missing:
            raise ValueError(f"{p}: not a truth.csv, missing column(s) {', '.join(missing)}")
        index = [header.index(c) for c in NEEDED]
        columns: list[list[float]] = [[] for _ in NEEDED]
        for number, row in enumerate(reader, start=2):
            try:
                values = [float(row[i]) for i in index]
            except (ValueError, IndexError):
                raise ValueError(f"{p}:{number}: not a row of numbers: {','.join(row)[:60]!r}"
                                 ) from None
            if not all(math.isfinite(v) for v in values):
                raise ValueError(f"{p}:{number}: a value is not finite")
            if window is not None and not window[0] <= values[0] <= window[1]:
                continue
            for column, value in zip(columns, values, strict=True):
                column.append(value)
    if not columns[0]:
        raise ValueError(f"{p}: no rows" + (f" in t = {window[0]:g}..{window[1]:g} s"
                                            if window else ""))
    c = [tuple(col) for col in columns]
    return TruthLog(label or p.parent.name, c[0], c[1], (c[2], c[3], c[4]), tuple(c[5:9]))


def read_dataflash(path: str | Path, label: str | None = None,
                   window: tuple[float, float] | None = None) -> TruthLog:
    """The plot's series from an onboard ``.BIN`` (see the module docstring); ValueError
    naming the file and the problem for one that is not a readable log with ATT, CTUN and
    RCOU."""
    from pymavlink import DFReader

    p = Path(path)
    try:
        reader = DFReader.DFReader_binary(str(p), zero_time_base=True)
    except (OSError, ValueError) as exc:
        raise ValueError(f"{p}: cannot read as a DataFlash log: {exc}") from None
    wmax: float | None = None
    att = rcou = None
    rows: list[tuple[float, ...]] = []
    while True:
        try:
            m = reader.recv_match(type=["PARM", "ATT", "RCOU", "CTUN"])
        except Exception as exc:  # noqa: BLE001 - DFReader raises anything on a bad file
            raise ValueError(f"{p}: not a DataFlash log: {exc}") from None
        if m is None:
            break
        kind = m.get_type()
        if kind == "PARM" and m.Name == "FRAME_WMAX":
            wmax = float(m.Value)
        elif kind == "ATT":
            att = m
        elif kind == "RCOU":
            rcou = m
        elif att is not None and rcou is not None and wmax is not None:
            t = m.TimeUS * 1e-6
            if window is not None and not window[0] <= t <= window[1]:
                continue
            psi = -math.radians(att.Yaw)
            rotors = [wmax * max(0, c - 1000) / 1000.0
                      for c in (rcou.C1, rcou.C2, rcou.C3, rcou.C4)]
            rows.append((t, float(m.Alt), math.radians(att.Roll), -math.radians(att.Pitch),
                         math.atan2(math.sin(psi), math.cos(psi)), *rotors))
    if not rows:
        raise ValueError(f"{p}: no ATT, CTUN and RCOU records" + (
            f" in t = {window[0]:g}..{window[1]:g} s" if window else "")
            + ("" if wmax is not None else " (and no PARM FRAME_WMAX)"))
    c = list(zip(*rows, strict=True))
    return TruthLog(label or p.stem, c[0], c[1], (c[2], c[3], c[4]), tuple(c[5:9]))


def read_log(path: str | Path, label: str | None = None,
             window: tuple[float, float] | None = None) -> TruthLog:
    """A ``.BIN`` onboard log, else a truth.csv (or a folder holding one)."""
    if Path(path).suffix.lower() == ".bin":
        return read_dataflash(path, label, window)
    return read_truth(path, label, window)


def angles(log: TruthLog, paper: bool) -> tuple[tuple[str, str], list[list[float]]]:
    """(names, unit) and the three angle series: the paper's phi, theta, psi [rad], or roll,
    pitch, yaw of FRD/NED [deg]."""
    if paper:
        return ("phi, theta, psi", "rad"), [list(a) for a in log.euler]
    series: list[list[float]] = [[], [], []]
    for phi, theta, psi in zip(*log.euler, strict=True):
        for s, v in zip(series, euler_paper_to_ned(phi, theta, psi), strict=True):
            s.append(math.degrees(v))
    return ("roll, pitch, yaw", "deg"), series


def _pyplot():
    try:
        import matplotlib
    except ImportError:
        raise ValueError("gcs plot needs matplotlib: pip install 'hornet-sitl[plot]'") from None
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig: Figure, out: str | Path) -> None:
    """Write the figure to ``out``, creating its missing folders."""
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)


def plot_run(log: TruthLog, out: str | Path, paper: bool = False) -> None:
    """One run: Euler angles (figs 5-7), rotors 2-4 (fig 8), rotors 1-3 (fig 9), altitude."""
    plt = _pyplot()
    (_, unit), series = angles(log, paper)
    labels = ("ϕ", "θ", "ψ") if paper else ("roll", "pitch", "yaw")
    fig, axes = plt.subplots(6, 1, figsize=(9, 14), sharex=True)
    for ax, label, s, fig_no in zip(axes[:3], labels, series, (5, 6, 7), strict=True):
        ax.plot(log.t, s, linewidth=1)
        ax.set_ylabel(f"{label} [{unit}]")
        ax.set_title(f"{log.label}: {label} (fig {fig_no})")
    for ax, pair, fig_no in ((axes[3], (2, 4), 8), (axes[4], (1, 3), 9)):
        for rotor in pair:
            ax.plot(log.t, log.rotors[rotor - 1], label=f"ω{rotor}", linewidth=1)
        ax.set_ylabel("rotor speed [rad/s]")
        ax.set_title(f"rotors {pair[0]} and {pair[1]} (fig {fig_no})")
        ax.legend(loc="upper right")
    axes[5].plot(log.t, log.z, color="k", linewidth=1)
    axes[5].set_ylabel("altitude z [m]")
    axes[5].set_xlabel("t [s]")
    for ax in axes:
        ax.grid(True, alpha=0.3)
    fig.tight_layout()
    _save(fig, out)
    plt.close(fig)


def plot_comparison(a: TruthLog, b: TruthLog, out: str | Path, paper: bool = False) -> None:
    """Two runs: each Euler angle of both (figs 10-12) and their difference a - b."""
    plt = _pyplot()
    (_, unit), sa = angles(a, paper)
    _, sb = angles(b, paper)
    n = min(len(a.t), len(b.t))
    labels = ("ϕ", "θ", "ψ") if paper else ("roll", "pitch", "yaw")
    fig, axes = plt.subplots(3, 2, figsize=(12, 9), sharex=True,
                             gridspec_kw={"width_ratios": (3, 2)})
    for row, (label, xa, xb, fig_no) in enumerate(zip(labels, sa, sb, (10, 11, 12),
                                                      strict=True)):
        ax = axes[row][0]
        ax.plot(a.t, xa, label=a.label, linewidth=1)
        ax.plot(b.t, xb, label=b.label, linewidth=1, linestyle="--")
        ax.set_ylabel(f"{label} [{unit}]")
        ax.set_title(f"{label}: {a.label} and {b.label} (fig {fig_no})")
        ax.legend(loc="upper right")
        diff = [xa[i] - xb[i] for i in range(n)]
        axes[row][1].plot(a.t[:n], diff, color="C3", linewidth=1)
        peak = max((abs(d) for d in diff), default=0.0)
        axes[row][1].set_title(f"{a.label} - {b.label} (peak {peak:.3g} {unit})")
        for axis in axes[row]:
            axis.grid(True, alpha=0.3)
    axes[2][0].set_xlabel("t [s]")
    axes[2][1].set_xlabel("t [s]")
    fig.tight_layout()
    _save(fig, out)
    plt.close(fig)


def _window(text: str) -> tuple[float, float]:
    try:
        lo, hi = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not T0,T1 (two numbers, s)") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise argparse.ArgumentTypeError(f"{text!r}: need finite T0 < T1")
    return lo, hi


def register(subparsers) -> argparse.ArgumentParser:
    """Add the ``plot`` subcommand to the `gcs` parser's subparsers."""
    p = subparsers.add_parser(
        "plot", help="plot a flight's truth.csv or onboard .BIN (two runs: their comparison)",
        description="Plot LOG_DIR/truth.csv or an onboard log FILE.BIN: Euler angles, rotor "
        "pairs 2-4 and 1-3, altitude (the paper's figs 5-9); with two logs the comparison of "
        "figs 10-12.")
    p.add_argument("logs", nargs="+", metavar="LOG", help="one or two run folders, truth.csv "
                   "files or onboard .BIN logs")
    p.add_argument("-o", "--output", type=argtypes.output_file, required=True,
                   metavar="FILE.png")
    p.add_argument("--paper", action="store_true",
                   help="the paper's frames and units (phi, theta, psi of FLU/NWU in rad)")
    p.add_argument("--window", type=_window, metavar="T0,T1", help="only t in [T0, T1] [s]")
    p.add_argument("--labels", metavar="A[,B]", help="legend names (default: folder names)")
    p.set_defaults(run=run_plot)
    return p


def run_plot(args: argparse.Namespace) -> int:
    """`gcs plot` on parsed arguments; ValueError (exit 1 in `gcs`) for a bad log."""
    if len(args.logs) > 2:
        raise ValueError(f"gcs plot takes one or two LOG_DIRs, got {len(args.logs)}")
    labels: Sequence[str | None] = [None] * len(args.logs)
    if args.labels:
        labels = args.labels.split(",")
        if len(labels) != len(args.logs):
            raise ValueError(f"--labels {args.labels!r}: one name per LOG_DIR")
    logs = [read_log(path, label, args.window)
            for path, label in zip(args.logs, labels, strict=True)]
    try:
        if len(logs) == 1:
            plot_run(logs[0], args.output, args.paper)
        else:
            plot_comparison(logs[0], logs[1], args.output, args.paper)
    except OSError as exc:
        raise ValueError(f"cannot write {args.output}: {exc.strerror or exc}") from None
    print(f"gcs plot: wrote {args.output}")
    return 0
