"""The physics process: one World in lockstep with a firmware over a link, paced or flat out.

``run_physics`` is what ``sitl physics`` calls: handshake with the firmware (HELLO with the run
parameters), then exchange sensor frames for motor commands until the simulated duration is
reached or the firmware stops, writing the true state to ``truth.csv``. Pacing uses wall-clock
time only to sleep between exchanges; the trajectory is the same at any speedup.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import TextIO

from sitl.link.codec import Hello, LinkError, PeerBye, PeerSilent
from sitl.link.ends import PhysicsLink
from sitl.link.stopping import stop_requests_held
from sitl.physics.lockstep import Lockstep
from sitl.physics.replay import OUTPUT_COLUMNS
from sitl.physics.world import World, WorldConfig

#: Columns of truth.csv: those of `sitl replay` (position EF/NWU [m], velocity BF/FLU [m/s],
#: Euler angles [rad], body rates BF [rad/s]) plus the rotor speeds w1..w4 [rad/s].
TRUTH_COLUMNS = (*OUTPUT_COLUMNS, "w1", "w2", "w3", "w4")
TRUTH_PERIOD_US = 10_000  #: simulated time between truth.csv rows [us]
DEFAULT_EXCHANGE_PERIOD_US = 2000  #: simulated time between sensor frames [us] (500 Hz)
#: How far [s, wall] the paced physics may fall behind its deadlines and still catch up; a
#: longer lag (a pause, a stopped process) is not made up by running flat out: pacing
#: goes on from where the flight is.
MAX_PACING_LAG_S = 0.1

EXIT_OK = 0  #: the duration was reached
EXIT_REFUSED = 3  #: the handshake failed (firmware refused the run, or another version)
EXIT_PEER_BYE = 4  #: the firmware stopped with a BYE
EXIT_PEER_SILENT = 5  #: the firmware stayed silent for the link timeout
EXIT_INTERRUPTED = 130  #: Ctrl-C (KeyboardInterrupt)


def hello_for(config: WorldConfig, exchange_period_us: int = DEFAULT_EXCHANGE_PERIOD_US,
              instance: int = 0, sysid: int | None = None) -> Hello:
    """The HELLO that describes a run of this world configuration (sysid default 1 + N)."""
    home = config.home
    return Hello(instance=instance, seed=config.seed, dt_us=round(config.dt * 1e6),
                 exchange_period_us=exchange_period_us, home_lat_deg=home.lat_deg,
                 home_lon_deg=home.lon_deg, home_alt_msl_m=home.alt_msl_m,
                 home_heading_deg=home.heading_deg,
                 sysid=1 + instance if sysid is None else sysid)


def truth_row(world: World) -> str:
    """One truth.csv line (TRUTH_COLUMNS) of the world now, shortest round-trip float text."""
    return ",".join(map(repr, (world.t_us / 1e6, *world.outputs(), *world.rotor_speeds))) + "\n"


def run_physics(config: WorldConfig, link: PhysicsLink, duration_s: float | None = None,
                log_dir: str | Path | None = None, speedup: float | None = None, *,
                exchange_period_us: int = DEFAULT_EXCHANGE_PERIOD_US, instance: int = 0,
                sysid: int | None = None, pipelined: bool = False, err: TextIO | None = None,
                clock: Callable[[], float] = time.monotonic,
                sleep: Callable[[float], None] = time.sleep) -> int:
    """Run the physics main loop; return the process exit code.

    Args:
        config: the world (its seed, home and dt go into the HELLO).
        link: the physics end of a link over any transport (sitl.link.ends.PhysicsLink:
            UDP, shared memory, in-process); it is closed (BYE sent) on every way out.
        duration_s: simulated time to run [s]; None runs until the firmware stops.
        log_dir: directory for ``truth.csv`` (created if missing); None writes nothing.
            One row every TRUTH_PERIOD_US of simulated time (10 ms) from t = 0, shortest
            round-trip float text, so the same seed gives a byte-identical file.
        speedup: simulated seconds per wall second (1.0 real time); None runs flat out.
            Pacing holds absolute deadlines (start + t_sim / speedup), sleeping only between
            exchanges, so short delays do not accumulate; after a lag of more than
            MAX_PACING_LAG_S (a paused process) the deadlines start again from the present.
        exchange_period_us, instance, sysid: the rest of the HELLO.
        pipelined: the pipelined lockstep (sitl.physics.lockstep: each motor command acts one
            exchange later, while the firmware computes the next one); the same seed gives
            the same truth.csv over every link, in-process included, with the same setting.
        err: where the reason of a non-zero exit is written (default stderr).
        clock, sleep: wall-clock source and sleep for the pacing (tests replace them).

    Returns EXIT_OK when the duration is reached, EXIT_REFUSED, EXIT_PEER_BYE or
    EXIT_PEER_SILENT (with a message naming the firmware), EXIT_INTERRUPTED on Ctrl-C.
    """
    if duration_s is not None and not (math.isfinite(duration_s) and duration_s >= 0.0):
        raise ValueError(f"duration_s must be finite and >= 0, got {duration_s!r}")
    if speedup is not None and not (math.isfinite(speedup) and speedup > 0.0):
        raise ValueError(f"speedup must be finite and > 0 (or None for max), got {speedup!r}")
    if not config.sensors:
        raise ValueError("run_physics needs a WorldConfig with sensors=True")
    out = sys.stderr if err is None else err
    world = World(config)
    lockstep = Lockstep(world, link, exchange_period_us, pipelined)
    hello = hello_for(config, exchange_period_us, instance, sysid)
    truth: TextIO | None = None
    if log_dir is not None:
        Path(log_dir).mkdir(parents=True, exist_ok=True)
        truth = open(Path(log_dir) / "truth.csv", "w", newline="")
    bye_reason = "physics stopped"
    firmware = "no firmware connected yet"
    try:
        try:
            firmware = f"firmware {link.connect(hello)!r}"
        except LinkError as error:
            print(f"physics: handshake failed: {error}", file=out)
            bye_reason = "handshake failed"
            return EXIT_REFUSED
        end_us = None if duration_s is None else round(duration_s * 1e6)
        next_row_us = 0
        if truth is not None:
            truth.write(",".join(TRUTH_COLUMNS) + "\n")
            truth.write(truth_row(world))
            next_row_us = TRUTH_PERIOD_US
        wall0 = clock()
        t0_us = world.t_us
        try:
            while end_us is None or world.t_us < end_us:
                lockstep.exchange()
                if truth is not None and world.t_us >= next_row_us:
                    truth.write(truth_row(world))
                    while next_row_us <= world.t_us:
                        next_row_us += TRUTH_PERIOD_US
                if speedup is not None:
                    delay = wall0 + (world.t_us - t0_us) * 1e-6 / speedup - clock()
                    if delay > 0.0:
                        sleep(delay)
                    elif delay < -MAX_PACING_LAG_S:
                        wall0 -= delay
        except PeerSilent as error:
            print(f"physics: {error}; stopping at t = {world.t_us / 1e6} s", file=out)
            bye_reason = "firmware silent"
            return EXIT_PEER_SILENT
        except PeerBye as error:
            print(f"physics: {error}; stopping at t = {world.t_us / 1e6} s", file=out)
            bye_reason = "firmware said bye"
            return EXIT_PEER_BYE
        bye_reason = f"duration {duration_s} s reached"
        return EXIT_OK
    except KeyboardInterrupt:
        print(f"physics: interrupted at t = {world.t_us / 1e6} s ({firmware})", file=out)
        bye_reason = "physics interrupted"
        return EXIT_INTERRUPTED
    finally:
        if truth is not None:
            truth.close()
        with stop_requests_held():
            link.close(bye_reason)
