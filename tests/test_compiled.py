"""The compiled hot path: the same bytes as the interpreted sources, and never stale.

`make test` runs the suite on the compiled build (``make build``); these tests check what the
build promises: a flight gives the same ``truth.csv`` and ``flight.tlog`` compiled and pure,
an edited source runs interpreted until it is compiled again, and ``HORNET_PURE=1`` forces the
interpreted sources. Where no build exists (no C compiler) the comparisons are skipped.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from sitl import compiled
from sitl.compile import build

ROOT = compiled.SOURCE_ROOT
PACKAGES = ("sitl", "firmware_emul", "gcs_tools")
needs_build = pytest.mark.skipif(compiled.build_mode() != "compiled",
                                 reason=f"no current compiled build: {compiled.describe()}")


def run(args: list[str], *, pure: bool, cwd: Path = ROOT,
        pythonpath: Path | None = None) -> subprocess.CompletedProcess[str]:
    env = {k: v for k, v in os.environ.items() if k != compiled.PURE_ENV}
    if pure:
        env[compiled.PURE_ENV] = "1"
    if pythonpath is not None:
        env["PYTHONPATH"] = str(pythonpath)
    return subprocess.run([sys.executable, *args], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=600, check=False)


@needs_build
@pytest.mark.slow
def test_a_flight_is_the_same_bytes_compiled_and_pure(tmp_path: Path) -> None:
    scenario = str(ROOT / "examples" / "hover_land.toml")
    logs = {}
    for mode in ("compiled", "pure"):
        out = tmp_path / mode
        result = run(["-m", "gcs_tools", "fly", scenario, "--log", str(out)],
                     pure=mode == "pure")
        assert result.returncode == 0, result.stdout + result.stderr
        logs[mode] = out
    for name in ("truth.csv", "flight.tlog"):
        compiled_bytes = (logs["compiled"] / name).read_bytes()
        assert len(compiled_bytes) > 10_000, name
        assert compiled_bytes == (logs["pure"] / name).read_bytes(), name


@needs_build
def test_version_says_which_build_runs() -> None:
    assert run(["-m", "sitl", "--version"], pure=False).stdout.strip().endswith(", compiled")
    pure = run(["-m", "sitl", "--version"], pure=True).stdout.strip()
    assert pure.endswith(f", pure ({compiled.PURE_ENV}=1)"), pure


def copy_tree_with_build(dest: Path) -> None:
    """A copy of the packages and of the current build, as a checkout that was built."""
    for package in PACKAGES:
        shutil.copytree(ROOT / package, dest / package,
                        ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copytree(compiled.build_dir(ROOT), compiled.build_dir(dest))


PROBE = ("import sitl.compiled as c, sitl.physics.world as w; "
         "print(c.build_mode(), getattr(w, 'EDITED', False), w.__file__)")


@needs_build
def test_an_edited_source_runs_interpreted_until_it_is_compiled_again(tmp_path: Path) -> None:
    copy_tree_with_build(tmp_path)
    before = run(["-c", PROBE], pure=False, cwd=tmp_path, pythonpath=tmp_path)
    mode, edited, file = before.stdout.split()
    assert (mode, edited) == ("compiled", "False"), before.stderr
    assert Path(file).is_relative_to(compiled.build_dir(tmp_path))

    world = tmp_path / "sitl" / "physics" / "world.py"
    world.write_text(world.read_text() + "\nEDITED = True\n")
    after = run(["-c", PROBE], pure=False, cwd=tmp_path, pythonpath=tmp_path)
    mode, edited, file = after.stdout.split()
    assert (mode, edited, Path(file)) == ("pure", "True", world)
    assert after.stderr == ""  # the outputs of the commands stay as they are
    version = run(["-m", "sitl", "--version"], pure=False, cwd=tmp_path, pythonpath=tmp_path)
    assert "pure (the build is older than sitl/physics/world.py;" in version.stdout


def test_pure_env_runs_the_sources_even_with_a_build() -> None:
    result = run(["-c", PROBE], pure=True)
    mode, _, file = result.stdout.split()
    assert mode == "pure" and file == str(ROOT / "sitl" / "physics" / "world.py")


def test_the_build_skips_when_every_source_is_unchanged(tmp_path: Path,
                                                      capsys: pytest.CaptureFixture[str]) -> None:
    module = "sitl.frames"
    (tmp_path / "sitl").mkdir()
    shutil.copy(ROOT / "sitl" / "frames.py", tmp_path / "sitl" / "frames.py")
    directory = compiled.build_dir(tmp_path)
    directory.mkdir(parents=True)
    digests = compiled.source_digests([module], tmp_path)
    (directory / "manifest.json").write_text(
        f'{{"sources": {{"{module}": "{digests[module]}"}}, "files": {{}}}}')
    assert build(tmp_path, [module]) == 0
    assert "up to date" in capsys.readouterr().out
    assert compiled.stale_sources(compiled.read_manifest(directory) or {}, [module],
                                  tmp_path) == []
    (tmp_path / "sitl" / "frames.py").write_text("# edited\n")
    assert compiled.stale_sources(compiled.read_manifest(directory) or {}, [module],
                                  tmp_path) == [module]


def test_compiled_modules_never_sit_beside_the_sources() -> None:
    beside = [p for package in PACKAGES for p in (ROOT / package).rglob("*")
              if p.suffix in (".so", ".pyd")]
    assert beside == []
    assert not compiled.build_dir(ROOT).is_relative_to(ROOT / "sitl")


def test_without_a_c_compiler_the_build_says_so_and_the_sources_run(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "sitl").mkdir()
    shutil.copy(ROOT / "sitl" / "frames.py", tmp_path / "sitl" / "frames.py")
    monkeypatch.setenv("CC", str(tmp_path / "no-such-cc"))
    assert build(tmp_path, ["sitl.frames"], force=True) == 0
    out = capsys.readouterr().out.strip().splitlines()
    assert out == ["hornet: no C compiler found: the interpreted sources run (pure Python)"]
    assert compiled.read_manifest(compiled.build_dir(tmp_path)) is None


def test_a_module_dropped_from_the_list_makes_the_build_stale(tmp_path: Path) -> None:
    (tmp_path / "sitl" / "physics").mkdir(parents=True)
    for name in ("frames", "physics/params"):
        shutil.copy(ROOT / "sitl" / f"{name}.py", tmp_path / "sitl" / f"{name}.py")
    both = ["sitl.frames", "sitl.physics.params"]
    manifest = {"sources": compiled.source_digests(both, tmp_path), "files": {}}
    assert compiled.stale_sources(manifest, both, tmp_path) == []
    assert compiled.stale_sources(manifest, ["sitl.frames"], tmp_path) == ["sitl.physics.params"]
