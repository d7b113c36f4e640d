"""In-process simulation: a `sitl` World and the emulated firmware stepped together in
lockstep, no link sockets. For tests, scripted headless flights and benchmarks.

With ``mavlink_links`` the firmware also serves MAVLink on real sockets, updated after every
exchange at the firmware's simulated time: a client that sends on loopback between two
``run_*`` calls has its message handled at a defined simulated time, so a scripted flight is
deterministic (this is how `gcs fly` steps its vehicle).

This module is the one place where the two sides meet in one process; the firmware itself
still knows the world only through the sensor frames it is handed.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

from firmware_emul.firmware import Firmware
from firmware_emul.hal.board import BoardConfig
from firmware_emul.logger.storage import LogStorage
from firmware_emul.mavlink.server import MavlinkServer
from firmware_emul.mavlink.tlog import TlogWriter
from firmware_emul.vehicle.params import ParamStore
from sitl.physics.lockstep import Lockstep
from sitl.physics.world import World, WorldConfig
from sitl.samples import ActuatorFrame, SensorFrame


class InProcessSim:
    """World + firmware in lockstep at the firmware's loop period.

    Args:
        world: the world's configuration (default: every addition, seed 0, on the ground).
        params: the firmware's parameter store (default: defaults).
        board: the firmware board's options (e.g. a chip left off).
        mavlink_links: MAVLink links (firmware_emul.mavlink.links) to serve, or None.
        log_dir: where flight.tlog goes when MAVLink is served.
        dataflash_dir: the firmware's onboard log directory (``NNNNNNNN.BIN``,
            ``LASTLOG.TXT``); None: no onboard log.
    """

    def __init__(self, world: WorldConfig | None = None, params: ParamStore | None = None,
                 board: BoardConfig | None = None, mavlink_links: Sequence | None = None,
                 log_dir: str | Path | None = None,
                 dataflash_dir: str | Path | None = None) -> None:
        self.world = World(world or WorldConfig())
        logs = LogStorage(dataflash_dir) if dataflash_dir is not None else None
        self.firmware = Firmware(params, board, logs=logs)
        self.firmware.set_sim_seed(self.world.config.seed)
        self.server: MavlinkServer | None = None
        if mavlink_links is not None:
            tlog = TlogWriter(log_dir) if log_dir is not None else None
            self.server = MavlinkServer(self.firmware, self.firmware.params, mavlink_links,
                                        self.firmware.sysid, tlog=tlog,
                                        logs=self.firmware.logger)
        self.loop = Lockstep(self.world, self, self.firmware.fast_period_us)

    def handle(self, frame: SensorFrame) -> ActuatorFrame:
        """The firmware's answer to a frame, then MAVLink served at the firmware's time."""
        answer = self.firmware.handle(frame)
        if self.server is not None:
            self.server.update(self.firmware.now_us)
        return answer

    @property
    def t_us(self) -> int:
        return self.loop.t_us

    def run_for(self, seconds: float) -> None:
        """Advance both sides by a span of simulated time [s]."""
        self.loop.run_for(seconds)

    def run_until(self, condition: Callable[[InProcessSim], bool], timeout_s: float) -> bool:
        """Run until ``condition(sim)`` is true (checked every exchange) or timeout_s [s] of
        simulated time pass; returns whether the condition came true."""
        end = self.t_us + round(timeout_s * 1e6)
        while self.t_us < end:
            self.loop.exchange()
            if condition(self):
                return True
        return False

    def close(self) -> None:
        """Close the MAVLink links and the logs."""
        if self.server is not None:
            self.server.close()
        self.firmware.close()
