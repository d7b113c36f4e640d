"""In-process simulation: a `sitl` World and the emulated firmware stepped together in
lockstep, no sockets. For tests, scripted headless flights and benchmarks.

This module is the one place where the two sides meet in one process; the firmware itself
still knows the world only through the sensor frames it is handed.
"""

from __future__ import annotations

from firmware_emul.firmware import Firmware
from firmware_emul.hal.board import BoardConfig
from firmware_emul.vehicle.params import ParamStore
from sitl.lockstep import Lockstep
from sitl.world import World, WorldConfig


class InProcessSim:
    """World + firmware in lockstep at the firmware's loop period.

    Args:
        world: the world's configuration (default: every addition, seed 0, on the ground).
        params: the firmware's parameter store (default: defaults).
        board: the firmware board's options (e.g. a chip left off).
    """

    def __init__(self, world: WorldConfig | None = None, params: ParamStore | None = None,
                 board: BoardConfig | None = None) -> None:
        self.world = World(world or WorldConfig())
        self.firmware = Firmware(params, board)
        self.loop = Lockstep(self.world, self.firmware, self.firmware.fast_period_us)

    @property
    def t_us(self) -> int:
        return self.loop.t_us

    def run_for(self, seconds: float) -> None:
        """Advance both sides by a span of simulated time [s]."""
        self.loop.run_for(seconds)

    def run_until(self, condition, timeout_s: float) -> bool:
        """Run until ``condition(sim)`` is true (checked every exchange) or timeout_s [s] of
        simulated time pass; returns whether the condition came true."""
        end = self.t_us + round(timeout_s * 1e6)
        while self.t_us < end:
            self.loop.exchange()
            if condition(self):
                return True
        return False
