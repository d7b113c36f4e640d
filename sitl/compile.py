"""Compile the hot path with mypyc: ``python -m sitl.compile`` (what ``make build`` runs).

Builds the modules of ``sitl.compiled.HOT_MODULES`` into ``sitl.compiled.build_dir()`` when any
of their sources changed since the last build (``--force`` always), and writes the manifest that
``sitl.compiled.activate`` checks before it loads a compiled module. ``--status`` prints what a
run would load now.
"""

from __future__ import annotations

import json
import os
import shutil
import sys
import sysconfig
from collections.abc import Sequence
from pathlib import Path

from sitl.compiled import (
    HOT_MODULES,
    SOURCE_ROOT,
    build_dir,
    describe,
    read_manifest,
    source_digests,
    source_path,
    stale_sources,
)


def build(root: Path = SOURCE_ROOT, modules: Sequence[str] = HOT_MODULES,
          force: bool = False, jobs: int = 2) -> int:
    """Compile ``modules`` with mypyc into ``build_dir(root)``; 0 when built or up to date.

    Returns 1 on a type or compile error (the message says which), 0 with one line when no C
    compiler or no mypyc is available (the interpreted sources then run).
    """
    directory = build_dir(root)
    manifest = read_manifest(directory)
    if not force and manifest is not None and not stale_sources(manifest, modules, root):
        print(f"hornet: compiled build up to date ({len(modules)} modules)")
        return 0
    try:
        from mypyc.build import mypycify
        from setuptools import Distribution
        from setuptools.command.build_ext import build_ext
    except ImportError as exc:
        print(f"hornet: no mypyc ({exc.name}): the interpreted sources run (pure Python)")
        return 0
    if not _have_c_compiler():
        print("hornet: no C compiler found: the interpreted sources run (pure Python)")
        return 0
    digests = source_digests(modules, root)
    paths = [str(source_path(m, root).relative_to(root)) for m in modules]
    work = root / "build" / "mypyc-work"
    cwd = Path.cwd()
    os.chdir(root)
    try:
        try:
            extensions = mypycify(paths, opt_level="3", multi_file=True,
                                  target_dir=str(work / "c"))
        except SystemExit as exc:  # mypyc exits on a type error, after printing it
            print("hornet: the compiled modules do not type-check (above)", file=sys.stderr)
            return int(exc.code or 1)
        dist = Distribution({"name": "hornet-compiled", "ext_modules": extensions})
        command = build_ext(dist)
        command.build_lib = str(directory)
        command.build_temp = str(work / "obj")
        command.parallel = jobs
        command.ensure_finalized()
        shutil.rmtree(directory, ignore_errors=True)  # no module of an older build is left
        directory.mkdir(parents=True)
        command.run()
        files = {ext.name: Path(command.get_ext_filename(ext.name)) for ext in extensions}
    finally:
        os.chdir(cwd)
    missing = [name for name, rel in files.items() if not (directory / rel).is_file()]
    if missing:
        print(f"hornet: the build did not produce {missing[0]}", file=sys.stderr)
        return 1
    import mypy.version

    (directory / "manifest.json").write_text(json.dumps({
        "python": sys.version, "mypy": mypy.version.__version__,
        "sources": digests, "files": {name: str(rel) for name, rel in files.items()},
    }, indent=1, sort_keys=True))
    print(f"hornet: compiled {len(modules)} modules into {directory.relative_to(root)}")
    return 0


def _have_c_compiler() -> bool:
    """True when the C compiler that builds extensions for this Python can be run."""
    compiler = (sysconfig.get_config_var("CC") or "cc").split()[0]
    return shutil.which(os.environ.get("CC", compiler).split()[0]) is not None


def main(argv: Sequence[str] | None = None) -> int:
    import argparse

    parser = argparse.ArgumentParser(prog="python -m sitl.compile",
                                     description="Build or inspect the compiled hot path.")
    parser.add_argument("--force", action="store_true", help="rebuild even if up to date")
    parser.add_argument("--status", action="store_true",
                        help="print what a run loads now (compiled or pure) and build nothing")
    args = parser.parse_args(argv)
    if args.status:
        print(describe())
        return 0
    return build(force=args.force)


if __name__ == "__main__":
    sys.exit(main())
