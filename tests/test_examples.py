"""Every scenario in examples/ flies and passes (at max speed, in-process), and the eq (52)
pair differs where it should: the same flight, the roll apart after the pitch+yaw impulse.
Each example is flown once per session (a module fixture); the tests read its results."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import pytest

from gcs_tools.runner import FlightResult, fly
from gcs_tools.scenario import load_scenario

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
SCENARIOS = sorted(EXAMPLES.glob("*.toml"))

pytestmark = pytest.mark.slow  # about 15 s of CPU (all six examples); CI runs them


@pytest.fixture(scope="module")
def flown(tmp_path_factory) -> dict[str, tuple[FlightResult, Path]]:
    cache: dict[str, tuple[FlightResult, Path]] = {}

    def get(stem: str) -> tuple[FlightResult, Path]:
        if stem not in cache:
            log = tmp_path_factory.mktemp(stem)
            cache[stem] = (fly(load_scenario(EXAMPLES / f"{stem}.toml"), log_dir=log), log)
        return cache[stem]

    return get  # type: ignore[return-value]


@pytest.mark.parametrize("path", SCENARIOS, ids=[p.stem for p in SCENARIOS])
def test_example_passes(path, flown):
    flight, log = flown(path.stem)
    failed = [f"step {r.step.index} {r.step.label}: {r.outcome} {r.message}"
              for r in flight.results if r.outcome != "pass"]
    assert not failed, "\n".join(failed)
    assert (log / "truth.csv").stat().st_size > 10_000
    assert (log / "flight.tlog").stat().st_size > 10_000


def roll_deg(path: Path) -> list[tuple[float, float]]:
    with open(path / "truth.csv", newline="") as f:
        return [(float(r["t"]), math.degrees(float(r["phi"]))) for r in csv.DictReader(f)]


def test_eq52_pair_differs_after_the_impulse(flown):
    assert load_scenario(EXAMPLES / "wge_without.toml").vehicle.without == {"euler-coupling-x"}
    assert load_scenario(EXAMPLES / "wge_with.toml").vehicle.without == frozenset()
    a, log_a = flown("wge_with")
    b, log_b = flown("wge_without")
    start = next(r.start_s for r in a.results if r.step.label.startswith("disturb"))
    diffs = [(ta, abs(ra - rb)) for (ta, ra), (_, rb) in zip(roll_deg(log_a), roll_deg(log_b))]
    before = max(d for t, d in diffs if t < start)
    after = max(d for t, d in diffs if t >= start)
    # the term is -wy wz (Iz - Iy): next to nothing while hovering (measured 0.006 deg),
    # tenths of a degree after the impulse (measured 0.24 deg: the closed loop keeps it small)
    assert before < 0.02
    assert 0.1 < after < 5.0 and after > 10 * before
