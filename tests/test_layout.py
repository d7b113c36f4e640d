"""The packages' dependency direction (README, Layout): the world and the firmware each use only
the shared modules below them, never each other nor the wiring above them."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent

WIRING = ("sitl.cli", "sitl.launcher", "sitl.simulation", "sitl.__main__")
SHARED = ("sitl.link", "sitl.samples", "sitl.frames", "sitl.geodesy", "sitl.compiled",
          "sitl.compile", "sitl.argtypes")

#: For each layer, the module prefixes its modules may not import.
FORBIDDEN = {
    "sitl.physics": ("firmware_emul", "gcs_tools", *WIRING),
    "firmware_emul": ("sitl.physics", "gcs_tools", *WIRING),
    "shared": ("sitl.physics", "firmware_emul", "gcs_tools", *WIRING),
}


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def layer_of(name: str) -> str | None:
    if name.startswith("sitl.physics"):
        return "sitl.physics"
    if name == "firmware_emul" or name.startswith("firmware_emul."):
        return "firmware_emul"
    if any(name == shared or name.startswith(shared + ".") for shared in SHARED):
        return "shared"
    return None


def imported_modules(path: Path) -> set[str]:
    """Every module an ``import`` or ``from ... import`` in the file names (top level or in a
    function), with ``from PACKAGE import NAME`` also counted as ``PACKAGE.NAME``."""
    names: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module)
            names.update(f"{node.module}.{alias.name}" for alias in node.names)
    return names


def layered_sources() -> list[Path]:
    paths = sorted((ROOT / "sitl").rglob("*.py")) + sorted((ROOT / "firmware_emul").rglob("*.py"))
    return [path for path in paths if layer_of(module_name(path))]


@pytest.mark.parametrize("path", layered_sources(), ids=lambda path: module_name(path))
def test_imports_go_one_way(path):
    layer = layer_of(module_name(path))
    bad = sorted(
        name for name in imported_modules(path)
        if any(name == prefix or name.startswith(prefix + ".") for prefix in FORBIDDEN[layer])
    )
    assert not bad, f"{module_name(path)} ({layer}) imports {bad}"


def test_the_check_sees_a_wrong_import(tmp_path):
    wrong = tmp_path / "wrong.py"
    wrong.write_text("def f():\n    from sitl.physics.world import World\n")
    assert "sitl.physics.world" in imported_modules(wrong)
