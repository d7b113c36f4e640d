"""`sitl replay`: the physics open loop on a rotor-speed schedule (model validation against
logged flights, as the paper's summary proposes).

Input CSV: a header ``t,w1,w2,w3,w4`` then rows of time [s] and rotor speeds [rad/s], held
(zero-order hold) from one row's time to the next. Output CSV: header
``t,x,y,z,vx,vy,vz,phi,theta,psi,wx,wy,wz`` and one row at each input time: position in EF (NWU,
m), velocity in BF (FLU, m/s), Euler angles [rad], body rates [rad/s], the paper's frames. The
vehicle starts at rest at the origin, level, at the first row's time.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

INPUT_COLUMNS = ("t", "w1", "w2", "w3", "w4")
OUTPUT_COLUMNS = ("t", "x", "y", "z", "vx", "vy", "vz", "phi", "theta", "psi", "wx", "wy", "wz")


class ScheduleError(ValueError):
    """A rotor-speed schedule that cannot be replayed; the message names the row."""


@dataclass(frozen=True)
class ScheduleRow:
    """One row of the schedule: time [s] and the four rotor speeds [rad/s]."""

    t: float
    speeds: tuple[float, float, float, float]


def read_schedule(path: str | Path) -> list[ScheduleRow]:
    """Read and validate a rotor-speed schedule CSV.

    Raises ScheduleError with ``FILE:LINE: problem`` for a missing or wrong header, a row with
    the wrong number of columns, a non-numeric or non-finite value, a time that does not
    increase, or a negative rotor speed.
    """
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise ScheduleError(f"{path}: cannot read: {exc.strerror}") from None
    lines = text.splitlines()
    if not lines or not lines[0].strip():
        raise ScheduleError(f"{path}:1: empty file; expected the header {','.join(INPUT_COLUMNS)}")
    header = tuple(c.strip() for c in lines[0].split(","))
    if header != INPUT_COLUMNS:
        missing = [c for c in INPUT_COLUMNS if c not in header]
        why = f"missing column(s) {', '.join(missing)}" if missing else "columns out of order"
        raise ScheduleError(
            f"{path}:1: header {','.join(header)!r}: {why}; expected {','.join(INPUT_COLUMNS)}"
        )
    rows: list[ScheduleRow] = []
    for lineno, line in enumerate(lines[1:], start=2):
        if not line.strip():
            continue
        cells = line.split(",")
        if len(cells) != len(INPUT_COLUMNS):
            raise ScheduleError(
                f"{path}:{lineno}: {len(cells)} columns, expected {len(INPUT_COLUMNS)}"
            )
        values = []
        for name, cell in zip(INPUT_COLUMNS, cells):
            try:
                value = float(cell)
            except ValueError:
                raise ScheduleError(
                    f"{path}:{lineno}: column {name}: {cell.strip()!r} is not a number"
                ) from None
            if not math.isfinite(value):
                raise ScheduleError(f"{path}:{lineno}: column {name}: {value} is not finite")
            values.append(value)
        t, speeds = values[0], tuple(values[1:])
        if rows and t <= rows[-1].t:
            raise ScheduleError(
                f"{path}:{lineno}: time {t} does not increase (previous row: {rows[-1].t})"
            )
        for name, w in zip(INPUT_COLUMNS[1:], speeds):
            if w < 0.0:
                raise ScheduleError(f"{path}:{lineno}: column {name}: negative rotor speed {w}")
        rows.append(ScheduleRow(t, speeds))  # type: ignore[arg-type]
    if not rows:
        raise ScheduleError(f"{path}:2: no data rows after the header")
    return rows


def replay(world, rows: list[ScheduleRow], dt: float) -> Iterator[tuple[float, ...]]:
    """Fly the world open loop on the schedule; yield an output row at each input time.

    `world` needs ``step_rotor_speeds(speeds, dt)`` and ``outputs()`` (a
    sitl.physics.world.World, or a bare model wrapped by PureModelRunner). Between two rows the
    interval is covered by steps of dt and one shorter last step where the interval is not a
    multiple of dt.
    """
    step = world.step_rotor_speeds  # looked up once: the inner loop is the replay's hot loop
    for i, row in enumerate(rows):
        yield (row.t, *world.outputs())
        if i + 1 == len(rows):
            break
        interval = rows[i + 1].t - row.t
        n_full = int(interval / dt + 1e-9)
        rest = interval - n_full * dt
        speeds = row.speeds
        for _ in range(n_full):
            step(speeds, dt)
        if rest > 1e-12 * max(1.0, interval):
            step(speeds, rest)


class PureModelRunner:
    """The printed model alone (no ground, motors, drag or wind): the default of replay."""

    def __init__(self, model) -> None:
        self.model = model
        self.state = model.initial_state()

    def step_rotor_speeds(self, speeds: tuple[float, float, float, float], dt: float) -> None:
        self.state = self.model.step(self.state, speeds, dt)

    def outputs(self) -> tuple[float, ...]:
        return self.model.outputs(self.state)


def write_states(path: str | Path, rows: Iterator[tuple[float, ...]]) -> int:
    """Write output rows as CSV with shortest round-trip float text (creating the missing
    folders of ``path``); return the row count."""
    n = 0
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="") as out:
        out.write(",".join(OUTPUT_COLUMNS) + "\n")
        for row in rows:
            out.write(",".join(map(repr, row)) + "\n")
            n += 1
    return n
