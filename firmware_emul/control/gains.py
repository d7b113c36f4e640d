"""ArduPilot parameter names for the gains dataclasses of the controllers.

Each gains field that has an ArduPilot parameter carries it in its dataclass field metadata:
``{"param": "ATC_RAT_RLL_P", "scale": s}``, where the field holds the SI value
``param_value * s`` (e.g. ANGLE_MAX is in centidegrees in ArduPilot and in radians here).
Fields without metadata are this controller's own tuning (no ArduPilot equivalent).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import Field, field, fields, is_dataclass
from typing import Any, TypeVar

T = TypeVar("T")

CDEG = math.pi / 18000.0
"""Centidegrees to radians."""
DEG = math.pi / 180.0
"""Degrees to radians."""
CM = 0.01
"""Centimetres to metres."""


def ap(default: float, param: str, scale: float = 1.0) -> Any:
    """A dataclass field with default ``default`` (SI) named ``param`` in ArduPilot, whose
    ArduPilot value times ``scale`` is the SI value."""
    return field(default=default, metadata={"param": param, "scale": scale})


def _param_fields(cls: type) -> list[Field]:
    if not is_dataclass(cls):
        raise ValueError(f"{cls!r} is not a gains dataclass")
    return [f for f in fields(cls) if "param" in f.metadata]


def ardupilot_names(cls: type) -> dict[str, str]:
    """ArduPilot parameter name -> field name, for the fields that have one."""
    return {f.metadata["param"]: f.name for f in _param_fields(cls)}


def from_ardupilot(cls: type[T], params: Mapping[str, float], **own: object) -> T:
    """Build ``cls`` from ArduPilot-named values in ArduPilot units (missing names keep their
    defaults); ``own`` sets fields that have no ArduPilot name. Unknown ArduPilot names in
    ``params`` are ignored (the store holds every parameter of the vehicle)."""
    kwargs: dict[str, object] = {}
    for f in _param_fields(cls):
        name = f.metadata["param"]
        if name in params:
            value = float(params[name])
            if not math.isfinite(value):
                raise ValueError(f"parameter {name} must be finite, got {value!r}")
            kwargs[f.name] = value * f.metadata["scale"]
    kwargs.update(own)
    return cls(**kwargs)


def to_ardupilot(gains: object) -> dict[str, float]:
    """ArduPilot name -> value in ArduPilot units, for the fields that have one."""
    return {
        f.metadata["param"]: getattr(gains, f.name) / f.metadata["scale"]
        for f in _param_fields(type(gains))
    }


def check_gains(gains: object, signed: tuple[str, ...] = ()) -> None:
    """ValueError naming the first number field that is NaN or negative (+inf is allowed: it
    means "no limit"); the fields named in ``signed`` may be negative but must be finite."""
    for f in fields(gains):  # type: ignore[arg-type]
        value = getattr(gains, f.name)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            continue
        if f.name in signed:
            if not math.isfinite(value):
                raise ValueError(f"{type(gains).__name__}.{f.name} must be finite, got {value!r}")
        elif math.isnan(value) or value < 0.0:
            raise ValueError(f"{type(gains).__name__}.{f.name} must be >= 0, got {value!r}")
