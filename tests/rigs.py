"""Rigs that several test modules share (a helper module, not a test module: it holds no
tests, and test modules import it instead of importing each other).

- ``parameters`` and ``airborne``: an in-process vehicle hovering in GUIDED.
- ``launcher_children`` and ``wait_gone``: the processes of a `sitl` launcher, found in /proc.
"""

from __future__ import annotations

import time
from collections.abc import Iterable, Mapping
from pathlib import Path

from firmware_emul.vehicle.modes import Mode
from firmware_emul.vehicle.param_defs import default_store
from firmware_emul.vehicle.params import ParamStore
from sitl.physics.world import WorldConfig
from sitl.simulation import InProcessSim

GONE_TIMEOUT_S = 30.0
"""Wall seconds a stopped process may take to disappear (a loaded 2-core machine)."""


def parameters(values: Mapping[str, float] | None = None) -> ParamStore:
    """The default parameter store with ``values`` (name -> value) set."""
    store = default_store()
    for name, value in (values or {}).items():
        store.set(name, value)
    return store


def airborne(params: ParamStore | Mapping[str, float] | None = None, altitude: float = 5.0,
             world: WorldConfig | None = None) -> InProcessSim:
    """A vehicle hovering in GUIDED at ``altitude`` [m above home], 2 s of simulated time after
    it reached ``altitude`` - 0.3 m, its STATUSTEXTs so far read and dropped.

    ``params``: a ParamStore, or values to set on the default store; ``world``: the world's
    configuration (default ``WorldConfig()``). Everything runs on simulated time: the result
    does not depend on the machine's speed.
    """
    store = params if isinstance(params, ParamStore) or params is None else parameters(params)
    sim = InProcessSim(world, params=store)
    fw = sim.firmware
    assert sim.run_until(lambda s: fw.set_mode(Mode.GUIDED).ok, 20.0)
    assert sim.run_until(lambda s: fw.arm().ok, 20.0)
    assert fw.takeoff(altitude).ok
    assert sim.run_until(lambda s: s.world.outputs()[2] > altitude - 0.3, 20.0)
    sim.run_for(2.0)
    fw.statustexts()
    return sim


def launcher_children(launcher: int) -> dict[str, int]:
    """The children of the `sitl` launcher with process id ``launcher``, by role: "physics"
    (`-m sitl physics`) and "firmware" (`-m firmware_emul`), read from /proc."""
    found: dict[str, int] = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
            cmd = (entry / "cmdline").read_bytes().split(b"\0")
        except OSError:
            continue  # it ended while we looked
        if int(stat.rsplit(")", 1)[1].split()[1]) != launcher:
            continue
        if b"physics" in cmd:
            found["physics"] = int(entry.name)
        elif b"firmware_emul" in cmd:
            found["firmware"] = int(entry.name)
    return found


def running(pid: int) -> bool:
    """Whether process ``pid`` exists and is not a zombie (a zombie has an empty cmdline)."""
    try:
        return bool(Path(f"/proc/{pid}/cmdline").read_bytes())
    except OSError:
        return False


def wait_gone(pids: Iterable[int], timeout: float = GONE_TIMEOUT_S) -> list[int]:
    """Wait until none of ``pids`` runs, at most ``timeout`` wall seconds; return those that
    still run (empty when all ended). The deadline only bounds a hang: a slow machine waits
    longer, never fails sooner."""
    waiting = list(pids)
    deadline = time.monotonic() + timeout
    while True:
        waiting = [pid for pid in waiting if running(pid)]
        if not waiting or time.monotonic() > deadline:
            return waiting
        time.sleep(0.05)
