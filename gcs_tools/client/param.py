"""Param: the vehicle's parameters (PARAM_REQUEST_READ / PARAM_SET / PARAM_REQUEST_LIST and
the PARAM_VALUE answers), with ArduPilot's conventions: integer types carried C-cast in the
float, a PARAM_SET answered by the stored value's PARAM_VALUE.

Requests are sent again every ``retry_s`` of the core's clock without an answer, for
``timeout_s`` at most (default the core's ``answer_timeout_s``).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from gcs_tools.client.core import CommandRefused, Core, VehicleTimeout, check_finite

ProgressCallback = Callable[[int, int], None]
"""progress(done, total): items, parameters or bytes transferred so far out of total."""

INTEGER_PARAM_TYPES = frozenset({1, 2, 3, 4, 5, 6, 7, 8})
"""MAV_PARAM_TYPE UINT8 .. INT64."""


@dataclass(frozen=True)
class ParamValue:
    """One parameter as PARAM_VALUE carries it: value (an int for the integer MAV_PARAM_TYPEs,
    which ArduPilot sends C-cast to float), MAV_PARAM_TYPE, index."""

    name: str
    value: float | int
    param_type: int
    index: int

    @classmethod
    def of(cls, msg) -> ParamValue:
        """The ParamValue of a PARAM_VALUE message."""
        value: float | int = float(msg.param_value)
        if msg.param_type in INTEGER_PARAM_TYPES and math.isfinite(value):
            value = int(value)
        return cls(param_name(msg), value, msg.param_type, msg.param_index)


def param_name(msg) -> str:
    """The parameter name of a PARAM_VALUE (param_id without its NUL padding)."""
    name = msg.param_id if isinstance(msg.param_id, str) else msg.param_id.decode()
    return name.rstrip("\0")


def check_param_name(name: str) -> str:
    """A parameter name as MAVLink carries it: 1..16 printable ASCII characters, no spaces."""
    if not 1 <= len(name) <= 16 or not all(33 <= ord(c) < 127 for c in name):
        raise ValueError(f"bad parameter name {name!r}: 1..16 printable characters, no spaces")
    return name


class Param:
    """Parameters of the vehicle of ``core`` (see the module docstring)."""

    def __init__(self, core: Core) -> None:
        self.core = core

    def _echo_of(self, name: str) -> Callable[[object], bool]:
        return lambda m: m.get_type() == "PARAM_VALUE" and param_name(m) == name

    def _read(self, name: str, end_s: float):
        """PARAM_REQUEST_READ every retry_s until the PARAM_VALUE of ``name`` or ``end_s``."""
        core = self.core
        answer = None
        while answer is None and core.now_s < end_s:
            core.mav.param_request_read_send(core.target_system, core.target_component,
                                             name.encode(), -1)
            answer = core.wait_for(self._echo_of(name), min(core.retry_s, end_s - core.now_s))
        return answer

    def get(self, name: str, timeout_s: float | None = None) -> ParamValue:
        """One parameter by name; VehicleTimeout when the vehicle does not answer (it has no
        such parameter)."""
        check_param_name(name)
        timeout = self.core.answer_timeout_s if timeout_s is None else timeout_s
        answer = self._read(name, self.core.now_s + timeout)
        if answer is None:
            raise VehicleTimeout(f"no parameter {name} on the vehicle (no PARAM_VALUE within "
                                 f"{timeout:g} s)")
        return ParamValue.of(answer)

    def set(self, name: str, value: float, param_type: int | None = None,
            timeout_s: float | None = None) -> ParamValue:
        """PARAM_SET and wait for the echoed PARAM_VALUE; ``param_type`` (MAV_PARAM_TYPE) read
        from the vehicle first when None, both within ``timeout_s``. A value the vehicle did
        not store (the echo differs) raises CommandRefused ("kept X") with the vehicle's
        STATUSTEXTs; VehicleTimeout without an answer; ValueError for a fractional value of
        an integer parameter."""
        check_param_name(name)
        check_finite(value=value)
        core = self.core
        timeout = core.answer_timeout_s if timeout_s is None else timeout_s
        start = core.now_s
        end = start + timeout
        if param_type is None:
            current = self._read(name, end)
            if current is None:
                raise VehicleTimeout(f"no parameter {name} on the vehicle (no PARAM_VALUE "
                                     f"within {timeout:g} s)")
            param_type = current.param_type
        if param_type in INTEGER_PARAM_TYPES and not float(value).is_integer():
            raise ValueError(f"{name} is an integer parameter, got {value!r}")
        answer = None
        while answer is None and core.now_s < end:
            core.mav.param_set_send(core.target_system, core.target_component, name.encode(),
                                    value, param_type)
            answer = core.wait_for(self._echo_of(name), min(core.retry_s, end - core.now_s))
        if answer is None:
            raise VehicleTimeout(f"no PARAM_VALUE echo for {name} within {timeout:g} s")
        if not math.isclose(answer.param_value, value, rel_tol=1e-6, abs_tol=1e-6):
            core.run_for(core.settle_s)
            raise CommandRefused(f"set {name} {value:g}", f"kept {answer.param_value:g}",
                                 core.texts_since(start))
        return ParamValue.of(answer)

    def list(self, progress: ProgressCallback | None = None, gap_timeout_s: float = 0.5,
             retries: int = 3) -> dict[str, ParamValue]:
        """All parameters (PARAM_REQUEST_LIST), in index order. When nothing new comes for
        ``gap_timeout_s``, the missing indexes are re-requested (PARAM_REQUEST_READ, up to 20
        at a time), ``retries`` rounds without progress at most; ``progress(received,
        total)`` after each new one."""
        core = self.core
        by_index: dict[int, ParamValue] = {}
        total: int | None = None
        core.mav.param_request_list_send(core.target_system, core.target_component)
        idle_rounds = 0
        while total is None or len(by_index) < total:
            msg = core.wait_for(lambda m: m.get_type() == "PARAM_VALUE", gap_timeout_s)
            if msg is None:
                idle_rounds += 1
                if idle_rounds > retries:
                    got = "nothing" if total is None else f"{len(by_index)} of {total}"
                    raise VehicleTimeout(f"parameter download stalled: got {got}")
                if total is None:
                    core.mav.param_request_list_send(core.target_system, core.target_component)
                else:
                    missing = [i for i in range(total) if i not in by_index][:20]
                    for index in missing:
                        core.mav.param_request_read_send(core.target_system,
                                                         core.target_component, b"", index)
                continue
            value = ParamValue.of(msg)
            total = msg.param_count if total is None else total
            if 0 <= value.index < total and value.index not in by_index:
                by_index[value.index] = value
                idle_rounds = 0
                if progress is not None:
                    progress(len(by_index), total)
        return {v.name: v for _, v in sorted(by_index.items())}
