"""Typed parameter store with ArduPilot names, range checks, change listeners and `.parm` files.

A ``ParamStore`` holds one value per ``ParamDef``. Integers are stored as ``int`` and floats as
``float``; ``as_float`` gives the value MAVLink carries in PARAM_VALUE (ArduPilot C-casts integer
parameters to float). The index order used for PARAM_VALUE.param_index is the names sorted
alphabetically (the order ground stations list them in); it is fixed when the store is built.

`.parm` text format (ArduPilot, Mission Planner, MAVProxy): one parameter per line,
``NAME,VALUE`` or ``NAME VALUE`` (any run of spaces or tabs); ``#`` starts a comment (whole line
or trailing); blank lines are ignored; a name given twice takes the last value.
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

ParamValue = int | float
ParamKind = Literal["float", "int"]
ChangeCallback = Callable[[str, ParamValue], None]

NAME_MAX_LEN = 16
"""MAVLink's param_id is 16 characters."""

_NAME_RE = re.compile(r"^[A-Z][A-Z0-9_]*$")
_INT_TOLERANCE = 1e-6
"""How far from an integer a float may be and still set an integer parameter (MAVLink carries
every value as float32)."""


_FLOAT32_EPS = 2.0**-23
"""Relative spacing of float32 values: a bound sent through MAVLink's float32 (e.g. 0.9 arrives
as 0.899999976) may miss the bound by this much and still means the bound."""


def _snap_to_bounds(value: ParamValue, lo: ParamValue, hi: ParamValue) -> ParamValue:
    """``value``, or the bound it misses by no more than float32 rounding."""
    if value < lo and lo - value <= _FLOAT32_EPS * abs(lo):
        return lo
    if value > hi and value - hi <= _FLOAT32_EPS * abs(hi):
        return hi
    return value


class ParamError(ValueError):
    """A parameter name, value or file line was refused; the message names it and the value
    (one line, however many problems: see ``problems_line``)."""


PROBLEMS_SHOWN = 5
"""A ParamError names at most this many problems, then how many more there are."""


def problems_line(problems: list[str]) -> str:
    """The problems of one file or request as one line: ``first; second; ...; and N more``."""
    shown = "; ".join(problems[:PROBLEMS_SHOWN])
    hidden = len(problems) - PROBLEMS_SHOWN
    return shown + (f"; and {hidden} more" if hidden > 0 else "")


@dataclass(frozen=True)
class ParamDef:
    """Definition of one parameter.

    Attributes:
        name: ArduPilot-style name, upper case, at most 16 characters (MAVLink param_id)
        default: value at start-up, in ``units``
        minimum, maximum: inclusive range of accepted values, in ``units``
        kind: "int" (stored as int) or "float"
        units: unit text for users, e.g. "s", "cm/s", "cdeg", "" for none
        description: one line for users and the docs table
    """

    name: str
    default: ParamValue
    minimum: ParamValue
    maximum: ParamValue
    kind: ParamKind
    units: str
    description: str

    def __post_init__(self) -> None:
        if not (isinstance(self.name, str) and _NAME_RE.match(self.name)):
            raise ValueError(f"parameter name must be upper case A-Z0-9_, got {self.name!r}")
        if len(self.name) > NAME_MAX_LEN:
            raise ValueError(
                f"parameter name {self.name!r} is {len(self.name)} characters, "
                f"MAVLink allows {NAME_MAX_LEN}"
            )
        if self.kind not in ("float", "int"):
            raise ValueError(f"{self.name}: kind must be 'float' or 'int', got {self.kind!r}")
        for label in ("default", "minimum", "maximum"):
            value = getattr(self, label)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ValueError(f"{self.name}: {label} must be a number, got {value!r}")
            if not math.isfinite(value):
                raise ValueError(f"{self.name}: {label} must be finite, got {value!r}")
            if self.kind == "int" and not isinstance(value, int):
                raise ValueError(f"{self.name}: {label} of an int parameter must be int, "
                                 f"got {value!r}")
        if not self.minimum <= self.default <= self.maximum:
            raise ValueError(
                f"{self.name}: default {self.default!r} outside [{self.minimum!r}, "
                f"{self.maximum!r}]"
            )

    def coerce(self, value: object) -> ParamValue:
        """The value as this parameter stores it; ParamError naming the parameter and the value
        when it is not a number, NaN or infinite, not an integer (int kind) or out of range."""
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ParamError(f"{self.name}: value must be a number, got {value!r}")
        if not math.isfinite(value):
            raise ParamError(f"{self.name}: value must be finite, got {value!r}")
        stored: ParamValue
        if self.kind == "int":
            nearest = round(value)
            if abs(value - nearest) > _INT_TOLERANCE * max(1.0, abs(value)):
                raise ParamError(f"{self.name}: integer parameter, got {value!r}")
            stored = int(nearest)
        else:
            stored = float(value)
        stored = _snap_to_bounds(stored, self.minimum, self.maximum)
        if not self.minimum <= stored <= self.maximum:
            raise ParamError(
                f"{self.name}: {value!r} out of range [{self.minimum!r}, {self.maximum!r}]"
            )
        return stored


def parse_parm_text(text: str, source: str = "<text>") -> list[tuple[int, str, float]]:
    """(line number, name, value) of each parameter line of a `.parm` text, in file order,
    without checking names or ranges.

    Raises ParamError naming the malformed lines as ``source:line: problem: 'text'``.
    """
    pairs: list[tuple[int, str, float]] = []
    errors: list[str] = []
    for number, raw in enumerate(text.splitlines(), start=1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        fields = [f for f in re.split(r"[,\s]+", line) if f]
        if len(fields) != 2:
            errors.append(f"{source}:{number}: expected NAME,VALUE or NAME VALUE: {raw.strip()!r}")
            continue
        name, text_value = fields
        try:
            value = float(text_value)
        except ValueError:
            errors.append(f"{source}:{number}: {name}: value is not a number: {text_value!r}")
            continue
        pairs.append((number, name, value))
    if errors:
        raise ParamError(problems_line(errors))
    return pairs


def format_value(value: ParamValue) -> str:
    """The text of a value in a `.parm` file: ints as integers, floats as the shortest text that
    reads back to the same float."""
    return str(value) if isinstance(value, int) else repr(float(value))


class ParamStore:
    """The vehicle's parameters: get/set by name with range checks, index order for MAVLink,
    change listeners and `.parm` load/save.

    Args:
        defs: the parameter definitions; names must be unique.
    """

    def __init__(self, defs: Iterable[ParamDef]) -> None:
        by_name: dict[str, ParamDef] = {}
        for d in defs:
            if d.name in by_name:
                raise ValueError(f"parameter {d.name} is defined twice")
            by_name[d.name] = d
        self._defs = by_name
        self._names: tuple[str, ...] = tuple(sorted(by_name))
        self._index = {name: i for i, name in enumerate(self._names)}
        self._values: dict[str, ParamValue] = {n: d.default for n, d in by_name.items()}
        self._listeners: list[tuple[str, ChangeCallback]] = []

    # --- lookup -------------------------------------------------------------------------
    @property
    def count(self) -> int:
        """Number of parameters (MAVLink PARAM_VALUE.param_count)."""
        return len(self._names)

    @property
    def names(self) -> tuple[str, ...]:
        """Every name in index order (sorted)."""
        return self._names

    def __contains__(self, name: object) -> bool:
        return name in self._defs

    def __iter__(self) -> Iterator[str]:
        return iter(self._names)

    def definition(self, name: str) -> ParamDef:
        """The ParamDef of ``name``; ParamError for an unknown name."""
        try:
            return self._defs[name]
        except KeyError:
            raise ParamError(f"unknown parameter {name!r}") from None

    def index_of(self, name: str) -> int:
        """PARAM_VALUE.param_index of ``name``; ParamError for an unknown name."""
        self.definition(name)
        return self._index[name]

    def name_at(self, index: int) -> str:
        """The name at ``index`` (0..count-1); ParamError outside that range."""
        if isinstance(index, bool) or not isinstance(index, int) or not (
            0 <= index < len(self._names)
        ):
            raise ParamError(f"parameter index {index!r} outside [0, {len(self._names) - 1}]")
        return self._names[index]

    def get(self, name: str) -> ParamValue:
        """Current value (int for int parameters); ParamError for an unknown name."""
        self.definition(name)
        return self._values[name]

    def as_float(self, name: str) -> float:
        """Current value as the float MAVLink's PARAM_VALUE carries."""
        return float(self.get(name))

    def values(self) -> dict[str, ParamValue]:
        """A copy of every current value, by name (e.g. for ``from_ardupilot``)."""
        return dict(self._values)

    # --- change -------------------------------------------------------------------------
    def set(self, name: str, value: object) -> ParamValue:
        """Set ``name`` to ``value`` and return the stored value. ParamError (value unchanged)
        for an unknown name, a non-number, NaN/inf, a non-integer for an int parameter or a
        value out of range. Listeners run when the stored value changes."""
        stored = self.definition(name).coerce(value)
        self._apply({name: stored})
        return stored

    def set_many(self, values: Mapping[str, object]) -> None:
        """Set several parameters at once: every value is checked first and nothing is applied
        if any is refused (ParamError naming the problems, on one line)."""
        checked: dict[str, ParamValue] = {}
        errors: list[str] = []
        for name, value in values.items():
            try:
                checked[name] = self.definition(name).coerce(value)
            except ParamError as exc:
                errors.append(str(exc))
        if errors:
            raise ParamError(problems_line(errors))
        self._apply(checked)

    def reset_defaults(self) -> None:
        """Every parameter back to its default (listeners run for those that change)."""
        self._apply({n: d.default for n, d in self._defs.items()})

    def on_change(self, prefix_or_name: str, callback: ChangeCallback) -> Callable[[], None]:
        """Call ``callback(name, new_value)`` after any parameter whose name starts with
        ``prefix_or_name`` changes (a full name matches itself). Returns a function that removes
        the listener. ParamError if no parameter matches (a typo would never fire)."""
        if not any(n.startswith(prefix_or_name) for n in self._names):
            raise ParamError(f"no parameter matches {prefix_or_name!r}")
        entry = (prefix_or_name, callback)
        self._listeners.append(entry)

        def remove() -> None:
            if entry in self._listeners:
                self._listeners.remove(entry)

        return remove

    def _apply(self, checked: Mapping[str, ParamValue]) -> None:
        changed = [(n, v) for n, v in checked.items() if self._values[n] != v]
        self._values.update(checked)
        for name, value in changed:
            for prefix, callback in tuple(self._listeners):
                if name.startswith(prefix):
                    callback(name, value)

    # --- files --------------------------------------------------------------------------
    def load(self, path: str | os.PathLike[str], ignore_unknown: bool = False) -> list[str]:
        """Apply a `.parm` file. Every line is checked first; on any error (malformed line,
        unknown name unless ``ignore_unknown``, value out of range) a ParamError names the
        problems as ``file:line: ...`` and nothing is applied. Returns the unknown names that
        were skipped (empty unless ``ignore_unknown``)."""
        checked, skipped = self.read_file(path, ignore_unknown)
        self._apply(checked)
        return skipped

    def read_file(self, path: str | os.PathLike[str], ignore_unknown: bool = False
                  ) -> tuple[dict[str, ParamValue], list[str]]:
        """The values of a `.parm` file as this store would hold them (last line of a name
        wins), and the unknown names skipped; nothing is applied. ParamError as ``load``."""
        source = str(path)
        try:
            text = Path(path).read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as exc:
            raise ParamError(f"{source}: cannot read parameter file: {exc}") from exc
        checked: dict[str, ParamValue] = {}
        skipped: list[str] = []
        errors: list[str] = []
        for number, name, value in parse_parm_text(text, source):
            if name not in self._defs:
                if ignore_unknown:
                    skipped.append(name)
                else:
                    errors.append(f"{source}:{number}: unknown parameter {name!r} "
                                  f"(value {value!r})")
                continue
            try:
                checked[name] = self._defs[name].coerce(value)
            except ParamError as exc:
                errors.append(f"{source}:{number}: {exc}")
        if errors:
            raise ParamError(problems_line(errors))
        return checked, skipped

    def save(self, path: str | os.PathLike[str]) -> None:
        """Write every parameter as ``NAME,VALUE`` in index order (atomically: see
        ``write_parm_file``)."""
        write_parm_file(path, {n: self._values[n] for n in self._names},
                        ["Hornet SITL parameters (NAME,VALUE)"])


def write_parm_file(path: str | os.PathLike[str], values: Mapping[str, ParamValue],
                    header: Iterable[str] = ()) -> None:
    """Write ``values`` as a `.parm` file, one ``NAME,VALUE`` line each in the mapping's order
    after the ``header`` lines as ``#`` comments. Written to ``PATH.tmp``, flushed to the disk
    and renamed over ``path``, so a reader (or a crash) never leaves half a file behind."""
    lines = [f"# {line}" for line in header]
    lines += [f"{name},{format_value(value)}" for name, value in values.items()]
    target = Path(path)
    temporary = target.with_name(target.name + ".tmp")
    with open(temporary, "w", encoding="utf-8") as handle:
        handle.write("\n".join(lines) + "\n")
        handle.flush()
        os.fsync(handle.fileno())
    os.replace(temporary, target)
