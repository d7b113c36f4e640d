"""Firmware benchmark: the cost of one firmware tick and the in-process sim's real-time factor.

Run with the project's interpreter, from the repository root:

    .venv/bin/python bench/firmware.py [--seconds S] [--repeats R] [--profile] [--top N]

What it measures, on the paper's vehicle hovering at 5 m in ALT_HOLD (default WorldConfig,
seed 0; each run builds the same hover again: the sim is deterministic, so every run replays
the same sensor frames through the same firmware state):

(a) one firmware tick: ``Firmware.handle(frame)`` on the hover's sensor frames (each frame is
    one 2 ms exchange: two 1 kHz IMU samples and the slower sensors when due), timed call by
    call for ``--seconds`` of simulated hover. The tick includes feeding the chips' register
    models, the drivers' SPI/I2C/UART reads, the estimators, the mode logic, the
    controllers, the mixer and the scheduler;
(b) the rest of one exchange: the physics (two 1 ms ``World.step`` calls and
    ``take_sensor_frame``) and the lockstep around it;
(c) the whole in-process sim (``InProcessSim.run_for``) for ``--seconds`` of hover: its
    real-time factor in wall time, and per second of this process's CPU time;
(d) the budget at 50x real time: one 2 ms exchange has 2000 / 50 = 40 us for physics,
    firmware and link together, and how far (a) + (b) are from it;
(e) with ``--profile``: cProfile (on CPU time) of ``--seconds`` of hover, the time grouped by
    package and the top functions by own time.

(a) and (b) are CPU time of this process (``time.process_time``), so other processes' load
does not count; the best of ``--repeats`` runs is reported (the least disturbed one).
"""

from __future__ import annotations

import argparse
import cProfile
import platform
import pstats
import sys
import time
from dataclasses import dataclass
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parent.parent
if str(REPO_ROOT) not in sys.path:  # run as a script from a checkout: import the tree
    sys.path.insert(0, str(REPO_ROOT))

from firmware_emul.firmware import Firmware  # noqa: E402
from firmware_emul.vehicle.modes import Mode  # noqa: E402
from sitl.samples import SensorFrame  # noqa: E402
from sitl.simulation import InProcessSim  # noqa: E402

CPU_CLOCK = time.process_time  # this process's CPU time: other processes' load does not count
EXCHANGE_US = 2000  # one lockstep exchange [us] (500 Hz)
TARGET_RTF = 50.0  # the real-time factor
GROUPS = (  # (label, path fragment) for the profile summary, first match wins
    ("chips (register models)", "firmware_emul/hal/devices/"),
    ("buses, board, scheduler", "firmware_emul/hal/"),
    ("drivers", "firmware_emul/drivers/"),
    ("estimation", "firmware_emul/estimation/"),
    ("control (loops, mixer)", "firmware_emul/control/"),
    ("flight modes (modes/)", "firmware_emul/modes/"),
    ("navigator (flight.py)", "firmware_emul/flight.py"),
    ("mission executor (mission.py)", "firmware_emul/mission.py"),
    ("vehicle (arming, land detector, failsafes)", "firmware_emul/vehicle/"),
    ("failsafe task (failsafe_events.py)", "firmware_emul/failsafe_events.py"),
    ("firmware.py (tasks)", "firmware_emul/firmware.py"),
    ("sitl.frames (conventions, both sides)", "/sitl/frames.py"),
    ("sitl physics and sensor models", "/sitl/"),
    ("Python built-ins and stdlib", ""),
)


class TimedFirmware:
    """A lockstep controller that times the firmware's ``handle`` calls."""

    def __init__(self, firmware: Firmware) -> None:
        self.firmware = firmware
        self.seconds = 0.0
        self.calls = 0
        self.imu_samples = 0

    def handle(self, frame: SensorFrame):
        t0 = CPU_CLOCK()
        answer = self.firmware.handle(frame)
        self.seconds += CPU_CLOCK() - t0
        self.calls += 1
        self.imu_samples += len(frame.imu)
        return answer


def hovering_sim() -> InProcessSim:
    """The default world, GUIDED takeoff to 5 m, then ALT_HOLD (about 17 s simulated)."""
    sim = InProcessSim()
    fw = sim.firmware
    sim.run_for(5.0)
    for outcome in (fw.set_mode(Mode.GUIDED), fw.arm(), fw.takeoff(5.0)):
        if outcome.result != 0:
            raise RuntimeError(f"could not take off: {outcome.reason}")
    sim.run_for(10.0)
    fw.set_mode(Mode.ALT_HOLD)
    sim.run_for(2.0)
    return sim


@dataclass(frozen=True)
class Run:
    """One timed stretch of hover: real-time factor of the plain sim (simulated seconds per
    wall second, and per second of this process's CPU time), then the firmware's and the
    rest's (physics + lockstep) CPU microseconds per exchange with the timer in."""

    rtf: float
    cpu_rtf: float
    tick_us: float
    physics_us: float
    imu_per_frame: float


def timed_run(seconds: float) -> Run:
    """A fresh hovering sim (the same trajectory every time: the sim is deterministic),
    ``seconds`` of plain ``run_for`` timed as a whole, then ``seconds`` more with the
    firmware's calls timed."""
    sim = hovering_sim()
    t0, c0 = time.perf_counter(), CPU_CLOCK()
    sim.run_for(seconds)
    rtf = seconds / (time.perf_counter() - t0)
    cpu_rtf = seconds / (CPU_CLOCK() - c0)
    timer = TimedFirmware(sim.firmware)
    sim.loop.controller = timer
    t0 = CPU_CLOCK()
    sim.run_for(seconds)
    total = CPU_CLOCK() - t0
    sim.loop.controller = sim.firmware
    if not sim.firmware.arming.armed:
        raise RuntimeError("the vehicle disarmed during the benchmark")
    n = timer.calls
    return Run(rtf, cpu_rtf, timer.seconds / n * 1e6, (total - timer.seconds) / n * 1e6,
               timer.imu_samples / n)


def profile_stack(seconds: float, top: int) -> None:
    """cProfile of ``seconds`` of hover (physics and firmware): time per package and the top
    functions by own time."""
    sim = hovering_sim()
    n = round(seconds * 1e6 / EXCHANGE_US)
    profiler = cProfile.Profile(CPU_CLOCK)
    profiler.enable()
    sim.run_for(seconds)
    profiler.disable()
    stats = pstats.Stats(profiler)
    table = stats.stats  # type: ignore[attr-defined]
    total = sum(v[2] for v in table.values())  # own time of every function [s]
    groups = {label: 0.0 for label, _ in GROUPS}
    for (path, _line, _name), (_cc, _nc, tottime, _ct, _callers) in table.items():
        path = path.replace("\\", "/")
        for label, fragment in GROUPS:
            if fragment in path:
                groups[label] += tottime
                break
    print(f"\n(e) cProfile of {seconds:g} s of hover, {n} exchanges (the profiler inflates "
          f"every call; the shares are what counts)")
    print("| part | us per exchange (profiled) | share |")
    print("| --- | --- | --- |")
    for label, spent in sorted(groups.items(), key=lambda kv: -kv[1]):
        print(f"| {label} | {spent / n * 1e6:.1f} | {spent / total * 100:.0f} % |")
    print(f"\ntop {top} functions by own time:")
    print("| function | calls per exchange | own us per exchange |")
    print("| --- | --- | --- |")
    rows = sorted(table.items(), key=lambda kv: -kv[1][2])[:top]
    for (path, line, name), (_cc, ncalls, tottime, _ct, _callers) in rows:
        short = "/".join(Path(path).parts[-2:]) if path.startswith("/") else path
        print(f"| {short}:{line} {name} | {ncalls / n:.1f} | {tottime / n * 1e6:.1f} |")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=10.0,
                        help="simulated seconds of each timed stretch (default 10)")
    parser.add_argument("--repeats", type=int, default=3, help="timed runs, best counts")
    parser.add_argument("--profile", action="store_true", help="cProfile the tick loop")
    parser.add_argument("--top", type=int, default=15, help="functions listed by --profile")
    args = parser.parse_args(argv)
    if args.repeats < 1 or not args.seconds > 0.0:
        parser.error("--repeats must be >= 1 and --seconds > 0")

    print(f"Python {platform.python_version()} on {platform.machine()}, "
          f"{platform.processor() or 'unknown CPU'}")
    runs = [timed_run(args.seconds) for _ in range(args.repeats)]
    tick = min(r.tick_us for r in runs)
    phys = min(r.physics_us for r in runs)
    best_rtf = max(r.rtf for r in runs)
    best_cpu_rtf = max(r.cpu_rtf for r in runs)
    budget = EXCHANGE_US / TARGET_RTF
    print(f"(a) firmware tick (Firmware.handle, {runs[0].imu_per_frame:.0f} IMU samples per "
          f"frame): {tick:.1f} us best of {args.repeats} "
          f"(runs: {', '.join(f'{r.tick_us:.1f}' for r in runs)})")
    print(f"(b) physics + lockstep per exchange (2 steps + sensor frame): {phys:.1f} us best "
          f"(runs: {', '.join(f'{r.physics_us:.1f}' for r in runs)})")
    print(f"(c) in-process sim, {args.seconds:g} s of hover: {best_rtf:.1f}x real time best "
          f"(runs: {', '.join(f'{r.rtf:.1f}' for r in runs)}), "
          f"{EXCHANGE_US / best_rtf:.0f} us per exchange; per CPU second {best_cpu_rtf:.1f}x "
          f"(runs: {', '.join(f'{r.cpu_rtf:.1f}' for r in runs)})")
    print(f"(d) at {TARGET_RTF:g}x a {EXCHANGE_US} us exchange leaves {budget:.0f} us for "
          f"physics + firmware + link; (a) + (b) = {tick + phys:.0f} us, "
          f"{(tick + phys) / budget:.1f}x the budget (firmware alone {tick / budget:.1f}x); "
          f"this stack's ceiling on this machine is {EXCHANGE_US / (tick + phys):.0f}x "
          f"real time")
    if args.profile:
        profile_stack(args.seconds, args.top)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
