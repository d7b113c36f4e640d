"""The compiled hot path: which modules mypyc compiles, the build, and the import of the build.

The Python sources are the reference. ``make build`` (part of ``make run`` and ``make test``)
compiles the modules named in ``HOT_MODULES`` with mypyc into C extensions under
``build/compiled-<python tag>/`` beside the packages, never beside the sources, and writes a
manifest with the SHA-256 of every source it compiled. When ``sitl``, ``firmware_emul`` or
``gcs_tools`` is imported, ``activate()`` puts an import finder in front of the normal ones
that loads those modules from the build, but only if every compiled source is still the one in
the manifest: one edited ``.py`` makes the whole run interpreted until the next build, so stale
code never runs (``--version`` and the READY line say which build runs, and why).
``HORNET_PURE=1`` runs the interpreted sources even when a current build exists.

mypyc compiles the modules as one group: a compiled module calls the functions and classes of
another compiled module directly, in C. That is why a stale group is dropped whole rather than
module by module.

The build itself: ``sitl.compile`` (``python -m sitl.compile``).
"""

from __future__ import annotations

import hashlib
import importlib.abc
import importlib.machinery
import importlib.util
import json
import os
import sys
import sysconfig
from collections.abc import Sequence
from pathlib import Path
from types import ModuleType

#: The project's top folder (the one holding the ``sitl``, ``firmware_emul`` packages).
SOURCE_ROOT = Path(__file__).resolve().parent.parent

#: The modules compiled, as dotted names. The per-exchange and per-tick code of both
#: processes: the world and its models, the link codec, the firmware down to its chips.
HOT_MODULES: tuple[str, ...] = (
    "sitl.frames",
    "sitl.samples",
    "sitl.physics.atmosphere",
    "sitl.physics.battery",
    "sitl.physics.drag",
    "sitl.physics.ground",
    "sitl.physics.motors",
    "sitl.physics.wind",
    "sitl.physics.disturbances",
    "sitl.physics.params",
    "sitl.physics.dynamics.paper",
    "sitl.physics.dynamics.rigid_body",
    "sitl.physics.sensors.noise",
    "sitl.physics.sensors.imu",
    "sitl.physics.sensors.baro",
    "sitl.physics.sensors.gps",
    "sitl.physics.sensors.mag",
    "sitl.physics.sensors.power",
    "sitl.physics.world",
    "sitl.physics.lockstep",
    "sitl.link.codec",
    "sitl.link.resend",
    "sitl.link.session",
    "sitl.link.ends",
    "sitl.geodesy",
    "firmware_emul.hal.bus",
    "firmware_emul.hal.spi",
    "firmware_emul.hal.i2c",
    "firmware_emul.hal.serial",
    "firmware_emul.hal.clock",
    "firmware_emul.hal.scheduler",
    "firmware_emul.hal.board",
    "firmware_emul.hal.faults",
    "firmware_emul.hal.devices.mpu6000",
    "firmware_emul.hal.devices.ms5611",
    "firmware_emul.hal.devices.ina226",
    "firmware_emul.hal.devices.hmc5883l",
    "firmware_emul.hal.devices.ublox",
    "firmware_emul.drivers.frontend",
    "firmware_emul.drivers.imu",
    "firmware_emul.drivers.baro",
    "firmware_emul.drivers.battery",
    "firmware_emul.drivers.compass",
    "firmware_emul.drivers.gps",
    "firmware_emul.drivers.ubx",
    "firmware_emul.drivers.sensors",
    "firmware_emul.estimation.attitude",
    "firmware_emul.estimation.altitude",
    "firmware_emul.estimation.position",
    "firmware_emul.control.airframe",
    "firmware_emul.control.altitude",
    "firmware_emul.control.attitude",
    "firmware_emul.control.gains",
    "firmware_emul.control.mixer",
    "firmware_emul.control.pid",
    "firmware_emul.control.position",
    "firmware_emul.vehicle.arming",
    "firmware_emul.vehicle.failsafe",
    "firmware_emul.vehicle.fence",
    "firmware_emul.vehicle.land_detector",
    "firmware_emul.vehicle.modes",
    "firmware_emul.vehicle.crash_check",
    "firmware_emul.vehicle.radio",
    "firmware_emul.logger.structure",
    "firmware_emul.logger.onboard",
    "firmware_emul.nav_frame",
    "firmware_emul.flight",
    "firmware_emul.modes.base",
    "firmware_emul.modes.stabilize",
    "firmware_emul.modes.alt_hold",
    "firmware_emul.modes.loiter",
    "firmware_emul.modes.guided",
    "firmware_emul.modes.rtl",
    "firmware_emul.modes.land",
    "firmware_emul.modes.brake",
    "firmware_emul.mission",
    "firmware_emul.modes.auto",
    "firmware_emul.modes.registry",
    "firmware_emul.failsafe_events",
    "firmware_emul.telemetry",
    "firmware_emul.commands",
    "firmware_emul.firmware",
    "firmware_emul.mavlink.context",
    "firmware_emul.mavlink.links",
    "firmware_emul.mavlink.heartbeat",
    "firmware_emul.mavlink.streams",
    "firmware_emul.mavlink.server",
)

#: ``HORNET_PURE=1`` (or any value but empty and 0) runs the interpreted sources.
PURE_ENV = "HORNET_PURE"


def build_dir(root: Path = SOURCE_ROOT) -> Path:
    """Where the build for this interpreter lives (one folder per Python version and ABI)."""
    suffix = sysconfig.get_config_var("EXT_SUFFIX") or ".so"
    tag = suffix.strip(".").rsplit(".", 1)[0] or sys.implementation.cache_tag
    return root / "build" / f"compiled-{tag}"


def source_path(module: str, root: Path = SOURCE_ROOT) -> Path:
    """The ``.py`` file of a dotted module name below ``root``."""
    return root.joinpath(*module.split(".")).with_suffix(".py")


def source_digests(modules: Sequence[str], root: Path = SOURCE_ROOT) -> dict[str, str]:
    """SHA-256 (hex) of each module's source file."""
    return {m: hashlib.sha256(source_path(m, root).read_bytes()).hexdigest() for m in modules}


def read_manifest(directory: Path) -> dict[str, object] | None:
    """The build's manifest, or None when there is no (readable) build."""
    try:
        manifest = json.loads((directory / "manifest.json").read_text())
    except (OSError, ValueError):
        return None
    return manifest if isinstance(manifest, dict) else None


def stale_sources(manifest: dict[str, object], modules: Sequence[str],
                  root: Path = SOURCE_ROOT) -> list[str]:
    """The modules whose source differs from the one compiled, that were not compiled, or that
    the build compiled but ``modules`` no longer lists (the whole group is then stale)."""
    built = manifest.get("sources")
    built = built if isinstance(built, dict) else {}
    current = source_digests(modules, root)
    dropped = sorted(set(built) - set(modules))
    return [m for m in modules if built.get(m) != current[m]] + dropped


class CompiledFinder(importlib.abc.MetaPathFinder):
    """Finds the compiled modules of one build, by dotted name, before the source finders."""

    def __init__(self, files: dict[str, Path]) -> None:
        self.files = files

    def find_spec(self, fullname: str, path: Sequence[str] | None = None,
                  target: ModuleType | None = None) -> importlib.machinery.ModuleSpec | None:
        file = self.files.get(fullname)
        if file is None:
            return None
        loader = importlib.machinery.ExtensionFileLoader(fullname, str(file))
        return importlib.util.spec_from_file_location(fullname, file, loader=loader)


#: What this process runs: "compiled" or "pure"; and why, when pure.
_state: dict[str, str] = {}


def activate(root: Path = SOURCE_ROOT, modules: Sequence[str] = HOT_MODULES,
             environ: dict[str, str] | None = None) -> str:
    """Load the hot modules from a current build if there is one; return "compiled" or "pure".

    Called once, when the first of the packages is imported (before any hot module is). A
    stale build is never used; ``describe()`` says why the run is pure.
    """
    if _state:
        return _state["build"]
    env = os.environ if environ is None else environ
    build, reason = "pure", ""
    directory = build_dir(root)
    manifest = read_manifest(directory)
    if env.get(PURE_ENV, "") not in ("", "0"):
        reason = f"{PURE_ENV}={env[PURE_ENV]}"
    elif manifest is None:
        reason = "not built (make build)"
    else:
        stale = stale_sources(manifest, modules, root)
        files = manifest.get("files")
        if stale:
            more = f" and {len(stale) - 1} more" if len(stale) > 1 else ""
            reason = (f"the build is older than {stale[0].replace('.', '/')}.py{more}; "
                      "make build compiles it again")
        elif not isinstance(files, dict):
            reason = "the build's manifest lists no files"
        else:
            finder = CompiledFinder({name: directory / rel for name, rel in files.items()})
            sys.meta_path.insert(0, finder)
            build = "compiled"
    _state.update(build=build, reason=reason)
    return build


def build_mode() -> str:
    """"compiled" or "pure": what this process runs (activating on first use)."""
    return _state.get("build") or activate()


def describe() -> str:
    """One phrase for --version: ``compiled`` or ``pure (reason)``."""
    mode = build_mode()
    return mode if mode == "compiled" else f"pure ({_state.get('reason', '')})"


def version_line(program: str) -> str:
    """What ``--version`` prints: ``sitl 0.1.0, compiled`` or ``sitl 0.1.0, pure (why)``."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        number = version("hornet-sitl")
    except PackageNotFoundError:  # run from a checkout that was never installed
        number = "unknown"
    return f"{program} {number}, {describe()}"
