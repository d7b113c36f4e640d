"""Onboard-log benchmark: what the DataFlash logger costs the firmware.

Run with the project's interpreter, from the repository root:

    .venv/bin/python bench/dataflash.py [--calls N] [--repeats R]

On the paper's vehicle hovering at 5 m in GUIDED (default WorldConfig, seed 0, the onboard log
in a temporary folder), it times the logger's own tasks, call by call, on the hover's state:
the 10 Hz task (ATT, RATE, XKF1, RCIN, RCOU, PSCN/E/D, CTUN, BARO, MAG, BAT, POWR with the
default LOG_BITMASK), the 25 Hz task (IMU), and the loop-rate task that ATTITUDE_FAST adds
(ATT, RATE) with and without the PID bit (PIDR/P/Y/A). From these follows the mean cost per
2 ms tick of the default bitmask: (10 Hz task / 50 + 25 Hz task / 20).

CPU time of this process (``time.process_time``), best of ``--repeats`` runs of ``--calls``
calls each.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO_ROOT))

from firmware_emul.logger.onboard import MASK_LOG_ATTITUDE_FAST, MASK_LOG_PID  # noqa: E402
from firmware_emul.vehicle.modes import Mode  # noqa: E402
from sitl.simulation import InProcessSim  # noqa: E402


def best_us(fn: Callable[[], None], calls: int, repeats: int) -> float:
    """The best mean CPU time of one call [us] over ``repeats`` runs of ``calls`` calls."""
    best = float("inf")
    for _ in range(repeats):
        t0 = time.process_time()
        for _ in range(calls):
            fn()
        best = min(best, (time.process_time() - t0) / calls * 1e6)
    return best


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--calls", type=int, default=2000)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as folder:
        sim = InProcessSim(dataflash_dir=Path(folder) / "logs")
        fw = sim.firmware
        sim.run_for(5.0)
        fw.set_mode(Mode.GUIDED)
        fw.arm()
        fw.takeoff(5.0)
        sim.run_for(10.0)
        logger = fw.logger
        assert logger is not None
        ten = best_us(logger._ten_hz, args.calls, args.repeats)
        twentyfive = best_us(logger._twentyfive_hz, args.calls, args.repeats)
        fw.params.set("LOG_BITMASK", MASK_LOG_ATTITUDE_FAST)
        fast = best_us(logger._fast, args.calls, args.repeats)
        fw.params.set("LOG_BITMASK", MASK_LOG_ATTITUDE_FAST | MASK_LOG_PID)
        fast_pid = best_us(logger._fast, args.calls, args.repeats)
        sim.close()
    print(f"10 Hz task, default LOG_BITMASK:   {ten:7.1f} us per call")
    print(f"25 Hz task (IMU):                  {twentyfive:7.1f} us per call")
    print(f"mean per 2 ms tick, default:       {ten / 50 + twentyfive / 20:7.1f} us")
    print(f"ATTITUDE_FAST, every tick:         {fast:7.1f} us per call")
    print(f"ATTITUDE_FAST + PID, every tick:   {fast_pid:7.1f} us per call")
    return 0


if __name__ == "__main__":
    sys.exit(main())
