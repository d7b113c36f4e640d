"""Lockstep: the world and a flight controller advanced together in simulated time.

The physics steps at its own dt (1 ms) and exchanges with the controller every
``exchange_period_us`` (2 ms by default: the attitude loop's 500 Hz): it sends the sensor frame
(every IMU sample since the previous exchange, and the slower sensors that came due) and
advances only when the controller has answered with its motor commands. Results therefore do
not depend on machine load or pacing.

The controller is anything with ``handle(frame: SensorFrame) -> ActuatorFrame``: the emulated
firmware in-process, or a transport that carries the frame to a firmware process. `sitl` knows
nothing else of it. An answer that carries SIM settings (the firmware's physical SIM_*
parameters changed) is applied to the world when its commands are (``World.apply_sim_settings``),
so a motor failure, wind or push takes effect at the same exchange as the commands with it.

Pipelined (``pipelined=True``): sensor frame k is sent, the physics integrates the next
interval with the answer to frame k - 1 while the firmware computes the answer to k, then
collects it. Every motor command therefore acts one exchange period later than in the plain
lockstep (a fixed one-frame actuator delay, as on a real board whose outputs are written at
the next loop), and the two processes run at the same time instead of waiting for each other.
A controller with ``send_frame`` and ``receive_answer`` (the UDP and shared-memory links) is
used through them; one with ``handle`` alone is called at once and its answer held back one
exchange, so an in-process run gives the very trajectory of a two-process one.
"""

from __future__ import annotations

from typing import Protocol

from sitl.physics.world import World
from sitl.samples import ActuatorFrame, SensorFrame


class Controller(Protocol):
    """What the physics talks to at each exchange."""

    def handle(self, frame: SensorFrame) -> ActuatorFrame: ...


class SplitController(Protocol):
    """A controller whose send and receive can be separated (for the pipelined lockstep)."""

    def send_frame(self, frame: SensorFrame) -> None: ...

    def receive_answer(self) -> ActuatorFrame: ...


class Lockstep:
    """Step a World and a Controller together.

    Args:
        world: the vehicle's world (with sensors enabled).
        controller: answers each sensor frame with motor commands.
        exchange_period_us: simulated time between exchanges [us]; a multiple of the world's dt.
        pipelined: integrate each interval with the answer to the frame before the last one
            (one exchange of actuator delay) while the controller computes the next answer.
    """

    def __init__(self, world: World, controller: Controller, exchange_period_us: int = 2000,
                 pipelined: bool = False):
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
        self.pipelined = bool(pipelined)
        # A SplitController (checked by its methods: a Protocol is not runtime-checkable once
        # compiled)
        self._split = pipelined and all(
            callable(getattr(controller, name, None)) for name in ("send_frame", "receive_answer"))
        self._in_flight = False  # pipelined: a frame has been sent and not yet answered
        self._held: ActuatorFrame | None = None  # pipelined over handle(): the answer held

    @property
    def t_us(self) -> int:
        """Simulated time [us]."""
        return self.world.t_us

    def exchange(self) -> None:
        """Advance the physics one exchange period with the last commands, then exchange.

        Pipelined: the commands are those answering the frame before the last; the new frame
        is sent after the answer to the last one is collected, and left in flight."""
        world = self.world
        commands = self.commands
        for _ in range(self.steps_per_exchange):
            world.step(commands)
        frame = world.take_sensor_frame()
        if not self.pipelined:
            answer = self.controller.handle(frame)
            self.commands = answer.motors
            self.armed = answer.armed
            if answer.sim is not None:
                world.apply_sim_settings(answer.sim)
        elif self._split:
            controller: SplitController = self.controller  # type: ignore[assignment]
            if self._in_flight:
                self._use(controller.receive_answer())
            controller.send_frame(frame)
            self._in_flight = True
        else:
            if self._held is not None:
                self._use(self._held)
            self._held = self.controller.handle(frame)
        self.exchanges += 1

    def _use(self, answer: ActuatorFrame) -> None:
        self.commands = answer.motors
        self.armed = answer.armed
        if answer.sim is not None:
            self.world.apply_sim_settings(answer.sim)

    def run_until(self, t_us: int) -> None:
        """Exchange until simulated time reaches t_us [us]."""
        while self.world.t_us < t_us:
            self.exchange()

    def run_for(self, seconds: float) -> None:
        """Exchange for a span of simulated time [s]."""
        self.run_until(self.world.t_us + round(seconds * 1e6))
