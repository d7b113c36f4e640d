"""Lockstep: the world and a flight controller advanced together in simulated time.

The physics steps at its own dt (1 ms) and exchanges with the controller every
``exchange_period_us`` (2 ms by default: the attitude loop's 500 Hz): it sends the sensor frame
(every IMU sample since the previous exchange, and the slower sensors that came due) and
advances only when the controller has answered with its motor commands. Results therefore do
not depend on machine load or pacing.

The controller is anything with ``handle(frame: SensorFrame) -> ActuatorFrame``: the emulated
firmware in-process, or a transport that carries the frame to a firmware process. `sitl` knows
nothing else of it.
"""

from __future__ import annotations

from typing import Protocol

from sitl.samples import ActuatorFrame, SensorFrame
from sitl.world import World


class Controller(Protocol):
    """What the physics talks to at each exchange."""

    def handle(self, frame: SensorFrame) -> ActuatorFrame: ...


class Lockstep:
    """Step a World and a Controller together.

    Args:
        world: the vehicle's world (with sensors enabled).
        controller: answers each sensor frame with motor commands.
        exchange_period_us: simulated time between exchanges [us]; a multiple of the world's dt.
    """

    def __init__(self, world: World, controller: Controller, exchange_period_us: int = 2000):
        dt_us = round(world.config.dt * 1e6)
        if exchange_period_us <= 0 or exchange_period_us % dt_us:
            raise ValueError(
                f"exchange period {exchange_period_us} us is not a positive multiple of the "
                f"physics step {dt_us} us"
            )
        self.world = world
        self.controller = controller
        self.steps_per_exchange = exchange_period_us // dt_us
        self.commands: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
        self.armed = False
        self.exchanges = 0

    @property
    def t_us(self) -> int:
        """Simulated time [us]."""
        return self.world.t_us

    def exchange(self) -> None:
        """Advance the physics one exchange period with the last commands, then exchange."""
        world = self.world
        commands = self.commands
        for _ in range(self.steps_per_exchange):
            world.step(commands)
        answer = self.controller.handle(world.take_sensor_frame())
        self.commands = answer.motors
        self.armed = answer.armed
        self.exchanges += 1

    def run_until(self, t_us: int) -> None:
        """Exchange until simulated time reaches t_us [us]."""
        while self.world.t_us < t_us:
            self.exchange()

    def run_for(self, seconds: float) -> None:
        """Exchange for a span of simulated time [s]."""
        self.run_until(self.world.t_us + round(seconds * 1e6))
