"""A 20 m GUIDED leg at 5 m altitude, flown in-process on each dynamics variant: how far past
the point it ends [m], how far off the track it strays [m] and how far from the point it is
15 s after the command [m] (issue 11's position-loop goal: 0.3 m, 0.3 m, 0.5 m).

    .venv/bin/python bench/position_leg.py [--seed S] [--set NAME=VALUE]...
"""

from __future__ import annotations

import argparse
import math

from gcs_tools.metrics import FlightRecorder, legs_of
from gcs_tools.runner import fly
from gcs_tools.scenario import parse_scenario, with_overrides
from sitl.simulation import InProcessSim

LEG_M = 20.0
ALT_M = 5.0
SETTLE_AFTER_S = 15.0

SCENARIO = f"""
name = "position_leg"
[vehicle]
seed = 0
speedup = "max"
dynamics = "{{dynamics}}"
[[step]]
mode = "GUIDED"
[[step]]
arm = true
[[step]]
takeoff = {ALT_M}
[[step]]
wait = 10.0
[[step]]
goto = {{{{ north = {LEG_M}, east = 0.0, alt = {ALT_M} }}}}
[[step]]
wait = 20.0
"""


class EstimateRecorder(FlightRecorder):
    """A FlightRecorder that also keeps the firmware's position estimate (north, east) [m,
    from the EKF origin] and its position target at every exchange."""

    def __init__(self) -> None:
        super().__init__()
        self.estimate_ne: list[tuple[float, float]] = []
        self.target_ne: tuple[float, float] | None = None

    def __call__(self, sim: InProcessSim) -> None:
        super().__call__(sim)
        nav = sim.firmware.nav_state()
        self.estimate_ne.append((nav.north, nav.east))
        self.target_ne = sim.firmware.nav.target_ne


def figures(times: list[float], points: list[tuple[float, float]], start_s: float,
            start: tuple[float, float], target: tuple[float, float]
            ) -> tuple[float, float, float, float]:
    """(past the point [m], off the track [m], when it was farthest off [s after the command],
    distance from the point SETTLE_AFTER_S after the command [m]) of the points (north, east)
    [m] at ``times`` [s] on the leg from ``start`` to ``target`` commanded at ``start_s``."""
    (sn, se), (tn, te) = start, target
    dn, de = tn - sn, te - se
    length = math.hypot(dn, de)
    past = off = off_at = 0.0
    at_settle = math.nan
    for t, (n, e) in zip(times, points, strict=True):
        if t < start_s:
            continue
        past = max(past, ((n - sn) * dn + (e - se) * de) / length - length)
        across = abs((n - sn) * de - (e - se) * dn) / length
        if across > off:
            off, off_at = across, t - start_s
        if math.isnan(at_settle) and t >= start_s + SETTLE_AFTER_S:
            at_settle = math.hypot(n - tn, e - te)
    return past, off, off_at, at_settle


def leg_figures(dynamics: str, seed: int, params: tuple[tuple[str, float], ...]
                ) -> dict[str, tuple[float, float, float, float]]:
    """The ``figures`` of the goto leg, of the true position ("truth", the leg from where the
    vehicle was to the goto point) and of the firmware's estimate ("estimate", the leg from
    where it believed it was to its position target)."""
    scenario = with_overrides(parse_scenario(SCENARIO.format(dynamics=dynamics)), params)
    rec = EstimateRecorder()
    flight = fly(scenario, seed=seed, pace=lambda t_s: None, on_exchange=rec)
    leg = legs_of(flight, rec)[-1]
    i0 = next(i for i, t in enumerate(rec.t_s) if t >= leg.start_s)
    truth = list(zip(rec.north_m, rec.east_m, strict=True))
    assert rec.target_ne is not None
    return {"truth": figures(rec.t_s, truth, leg.start_s, leg.start[:2], leg.target[:2]),
            "estimate": figures(rec.t_s, rec.estimate_ne, leg.start_s, rec.estimate_ne[i0],
                                rec.target_ne)}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE")
    p.add_argument("--dynamics", action="append", default=[])
    args = p.parse_args()
    params = tuple((k, float(v)) for k, v in (s.split("=", 1) for s in args.set))
    for dynamics in args.dynamics or ["rigid-body", "paper"]:
        for kind, (past, off, off_at, at_settle) in leg_figures(dynamics, args.seed,
                                                                params).items():
            print(f"{dynamics:10s} {kind:8s} past {past:.2f} m, off track {off:.2f} m "
                  f"(at {off_at:.1f} s), {at_settle:.2f} m from the point "
                  f"{SETTLE_AFTER_S:g} s after the command")


if __name__ == "__main__":
    main()
