"""The `gcs fly` runner: a scenario's steps flown against a vehicle, over MAVLink only.

Two vehicles:

- ``InProcessVehicle``: the runner builds its own vehicle (sitl.simulation.InProcessSim) and
  steps it itself, one lockstep exchange (2 ms of simulated time) per tick. Its MAVLink server
  has one link, a ``MemoryLink``: what the runner sends is read by the server at the next
  exchange and what the server sends is read by the runner after that exchange, with no
  socket and no thread in between. Every command therefore reaches the vehicle at a defined
  simulated time, so the same scenario and seed give the same ``truth.csv`` byte for byte,
  however loaded the machine is. The sim object is used only to advance time, to write
  ``truth.csv`` and to apply ``disturb`` steps (world events); the runner reads the vehicle's
  state only from MAVLink messages.
- ``ConnectedVehicle``: a vehicle already running (``--connect URL``), flown in its own time
  (the time_boot_ms of its messages); not deterministic, since the wall clock decides when a
  command arrives.

Either is the transport of the runner's one gcs_tools.client.Vehicle, with the vehicle's
clock as the client's: commands, parameters and the mission upload are the client's, the
runner only says what a step sends and how its outcome reads.

Times in this module are simulated seconds of the vehicle; units SI, angles in degrees.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Protocol, TextIO

from gcs_tools.client import Vehicle
from gcs_tools.client.core import (
    GCS_COMPONENT_ID,
    GCS_SYSTEM_ID,
    CommandRefused,
    Core,
    DeadlinePassed,
    GcsError,
    MavutilTransport,
    VehicleSilent,
    VehicleTimeout,
)
from gcs_tools.client.dialect import mavlink
from gcs_tools.client.telemetry import LANDED_STATES, Telemetry
from gcs_tools.scenario import (
    SYSTEM_STATUS_NAMES,
    ArmStep,
    AttitudeStep,
    CommandStep,
    DisturbStep,
    ExpectStep,
    FailStep,
    GotoStep,
    HeartbeatStep,
    LandStep,
    MissionStep,
    ModeStep,
    ParamStep,
    RtlStep,
    Scenario,
    ScenarioError,
    Step,
    TakeoffStep,
    VehicleSpec,
    WaitStep,
)
from sitl.geodesy import distance_m

if TYPE_CHECKING:
    from sitl.simulation import InProcessSim

RETRY_S = 1.0
"""A command without an ACCEPTED answer is sent again after this long [s]."""

SETTLE_S = 0.1
"""After a refusal, the runner receives this long for the STATUSTEXT that explains it [s]."""

CONNECT_TIMEOUT_S = 5.0
"""How long the runner waits for the vehicle's first heartbeat [s]."""

CONNECTED_HEARTBEAT_TIMEOUT_S = 10.0
"""How long ``fly(connect=URL)`` waits for a running vehicle's heartbeat [s, wall]."""

#: The streams the runner asks for at the start (message id -> interval [us]): the fields of
#: the checks at a useful resolution, at a cost the firmware does not notice.
STREAM_INTERVALS_US: dict[int, int] = {
    mavlink.MAVLINK_MSG_ID_ATTITUDE: 40_000,  # 25 Hz
    mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 100_000,  # 10 Hz
    mavlink.MAVLINK_MSG_ID_VFR_HUD: 100_000,
    mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 200_000,
    mavlink.MAVLINK_MSG_ID_SYS_STATUS: 500_000,
    mavlink.MAVLINK_MSG_ID_MISSION_CURRENT: 500_000,
}

PASS, FAIL, ERROR, SKIPPED = "pass", "fail", "error", "skipped"


# --- telemetry fields ----------------------------------------------------------------------


_TELEMETRY_ATTRIBUTES = {
    "relative_alt": "relative_alt_m", "alt": "alt_msl_m", "lat": "lat_deg", "lon": "lon_deg",
    "roll": "roll_deg", "pitch": "pitch_deg", "yaw": "yaw_deg", "heading": "heading_deg",
    "groundspeed": "groundspeed_mps", "climb": "climb_mps", "battery_voltage": "battery_v",
    "battery_current": "battery_a", "battery_remaining": "battery_pct",
    "satellites": "satellites", "gps_fix": "gps_fix", "mission_seq": "mission_seq",
    "armed": "armed",
}
_RATE_FIELDS = ("rollspeed", "pitchspeed", "yawspeed")


def field_value(telemetry: Telemetry, name: str) -> float | bool | str | None:
    """The current value of scenario field ``name`` (gcs_tools.scenario.FIELDS); None until
    the message that carries it came."""
    t = telemetry
    if name == "distance_to_home":
        if t.home is None or t.lat_deg is None or t.lon_deg is None:
            return None
        return distance_m(t.home[0], t.home[1], t.lat_deg, t.lon_deg)
    if name in _RATE_FIELDS:
        return None if t.rates_dps is None else t.rates_dps[_RATE_FIELDS.index(name)]
    if name == "landed":
        return None if t.landed_state is None else t.landed_state == 1
    if name == "landed_state":
        return None if t.landed_state is None else LANDED_STATES.get(
            t.landed_state, str(t.landed_state))
    if name == "mode":
        return t.mode_name
    if name == "system_status":
        return None if t.system_status is None else SYSTEM_STATUS_NAMES.get(
            t.system_status, str(t.system_status))
    return getattr(t, _TELEMETRY_ATTRIBUTES[name])


# --- vehicles ----------------------------------------------------------------------------


class FlightVehicle(Protocol):
    """What the runner flies: a gcs_tools.client.core.Transport (``mav``, ``receive``,
    ``close``) with its clock ``now_s`` [s] and the world events of ``disturb``."""

    mav: object  # a pymavlink MAVLink whose *_send methods reach the vehicle

    @property
    def now_s(self) -> float: ...

    def receive(self, max_wait_s: float) -> list: ...

    def disturb(self, step: DisturbStep) -> None: ...

    def close(self) -> None: ...


class MemoryLink:
    """A MAVLink link of the in-process vehicle's server with the runner as its one peer.

    Server side (the firmware_emul.mavlink.links interface): ``receive``, ``send_to``,
    ``broadcast``, ``closed_peers``, ``close``. Runner side: ``write`` (the file of the
    runner's pymavlink packer) and ``take`` (everything the server sent since the last take).
    """

    name = "memory"
    PEER = "gcs-fly"

    def __init__(self) -> None:
        self._inbox: list[bytes] = []
        self._outbox = bytearray()

    def receive(self, now_us: int) -> list[tuple[str, bytes]]:
        if not self._inbox:
            return []
        data = b"".join(self._inbox)
        self._inbox.clear()
        return [(self.PEER, data)]

    def send_to(self, peer: object, data: bytes) -> None:
        self._outbox += data

    def broadcast(self, data: bytes, now_us: int) -> None:
        self._outbox += data

    def closed_peers(self) -> list[str]:
        return []

    def close(self) -> None:
        self._inbox.clear()

    def write(self, data: bytes) -> None:
        """Bytes from the runner to the vehicle (read at the next server update)."""
        self._inbox.append(bytes(data))

    def take(self) -> bytes:
        """Bytes the vehicle sent since the previous take."""
        data = bytes(self._outbox)
        self._outbox.clear()
        return data


class SpeedupPacer:
    """Holds an in-process run to ``speedup`` simulated seconds per wall second by sleeping
    to absolute deadlines (delays do not accumulate); wall time never changes a result."""

    def __init__(self, speedup: float, clock: Callable[[], float] = time.monotonic,
                 sleep: Callable[[float], None] = time.sleep) -> None:
        if not (math.isfinite(speedup) and speedup > 0.0):
            raise ValueError(f"speedup must be a finite number > 0, got {speedup!r}")
        self.speedup = speedup
        self._clock = clock
        self._sleep = sleep
        self._wall0: float | None = None

    def __call__(self, t_s: float) -> None:
        if self._wall0 is None:
            self._wall0 = self._clock() - t_s / self.speedup
        delay = self._wall0 + t_s / self.speedup - self._clock()
        if delay > 0.0:
            self._sleep(delay)


def world_config_of(spec: VehicleSpec):
    """The sitl WorldConfig of a ``[vehicle]`` table (parsed by gcs_tools.scenario)."""
    from sitl.physics.world import ADDITIONS, WorldConfig

    return WorldConfig(
        dynamics=spec.dynamics, without=spec.without,
        additions=frozenset(ADDITIONS) if spec.additions is None else spec.additions,
        seed=spec.seed, home=spec.home, steady_wind_nwu=spec.steady_wind_nwu,
        turbulence_w20=spec.turbulence_w20_mps, gusts=spec.gusts, impulses=spec.impulses,
    )


def param_store_of(spec: VehicleSpec):
    """The firmware's parameters: defaults, then ``params_file``, then ``params``
    (ScenarioError naming a refused one)."""
    from firmware_emul.vehicle.param_defs import default_store
    from firmware_emul.vehicle.params import ParamError

    store = default_store()
    try:
        if spec.params_file is not None:
            store.load(spec.params_file)
        store.set_many(dict(spec.params))
    except ParamError as exc:
        raise ScenarioError(f"[vehicle] params: {exc}") from None
    return store


class InProcessVehicle:
    """The runner's own vehicle, stepped in lockstep (see the module docstring).

    Args:
        spec: the scenario's ``[vehicle]`` table.
        log_dir: where ``truth.csv`` (sitl.physics.process's columns and row format, every
            10 ms), ``flight.tlog`` and the firmware's onboard DataFlash logs
            (``logs/NNNNNNNN.BIN``) go; None writes nothing.
        pace: called with the simulated time [s] after every exchange (a SpeedupPacer, or
            None for as fast as possible).
        on_exchange: called with the InProcessSim after every exchange (e.g. the flight
            metrics of `gcs sweep`, gcs_tools.metrics.FlightRecorder); it must only read.
    """

    def __init__(self, spec: VehicleSpec, log_dir: str | Path | None = None,
                 pace: Callable[[float], None] | None = None,
                 on_exchange: Callable[[InProcessSim], None] | None = None) -> None:
        from firmware_emul.mavlink.dialect import mavlink2
        from sitl.physics.process import TRUTH_COLUMNS, TRUTH_PERIOD_US, truth_row
        from sitl.simulation import InProcessSim

        self.link = MemoryLink()
        self.sim = InProcessSim(world=world_config_of(spec), params=param_store_of(spec),
                                mavlink_links=[self.link], log_dir=log_dir,
                                dataflash_dir=Path(log_dir) / "logs" if log_dir else None)
        self.mav = mavlink2.MAVLink(self.link, srcSystem=GCS_SYSTEM_ID,
                                    srcComponent=GCS_COMPONENT_ID)
        self._parser = mavlink2.MAVLink(None, srcSystem=GCS_SYSTEM_ID,
                                        srcComponent=GCS_COMPONENT_ID)
        self._parser.robust_parsing = True
        self._pace = pace
        self._on_exchange = on_exchange
        self._truth: TextIO | None = None
        self.truth_row = truth_row
        self._truth_period_us = TRUTH_PERIOD_US
        self._next_row_us = 0
        if log_dir is not None:
            Path(log_dir).mkdir(parents=True, exist_ok=True)
            self._truth = open(Path(log_dir) / "truth.csv", "w", newline="")  # noqa: SIM115
            self._truth.write(",".join(TRUTH_COLUMNS) + "\n")
            self._truth.write(truth_row(self.sim.world))
            self._next_row_us = TRUTH_PERIOD_US

    @property
    def now_s(self) -> float:
        return self.sim.t_us / 1e6

    def receive(self, max_wait_s: float = 0.0) -> list:
        """One lockstep exchange (whatever ``max_wait_s``: waiting is stepping); the messages
        the vehicle sent during it."""
        sim = self.sim
        sim.loop.exchange()
        t_us = sim.t_us
        if self._truth is not None and t_us >= self._next_row_us:
            self._truth.write(self.truth_row(sim.world))
            while self._next_row_us <= t_us:
                self._next_row_us += self._truth_period_us
        if self._on_exchange is not None:
            self._on_exchange(sim)
        if self._pace is not None:
            self._pace(t_us / 1e6)
        data = self.link.take()
        if not data:
            return []
        return [m for m in self._parser.parse_buffer(data) or [] if m.get_type() != "BAD_DATA"]

    def disturb(self, step: DisturbStep) -> None:
        """Start the step's impulse or gust now, in the world (a world event, not MAVLink;
        sitl.physics.world.World.add_impulse / add_gust switch the addition on if it was off)."""
        from sitl.physics.disturbances import Impulse
        from sitl.physics.wind import DiscreteGust, steady_wind

        world = self.sim.world
        start = world.time_s
        if step.gust_speed_mps is None:
            world.add_impulse(Impulse(start, step.duration_s, step.force_n, step.torque_nm))
        else:
            world.add_gust(DiscreteGust(start, step.duration_s, steady_wind(
                step.gust_speed_mps, step.gust_from_deg, step.gust_vertical_mps)))

    def close(self) -> None:
        if self._truth is not None:
            self._truth.close()
            self._truth = None
        self.sim.close()


class ConnectedVehicle:
    """A vehicle already running, reached by a pymavlink URL (``tcp:127.0.0.1:5760``,
    ``udpin:127.0.0.1:14550`` ...). Its clock ``now_s`` is the newest time_boot_ms [s] of
    system ``sysid`` (every system's until it is set); with ``log_dir`` the messages
    received are logged to ``flight.tlog`` (wall-clock stamps). A silence of SILENCE_S
    [s, wall] raises VehicleSilent.
    """

    SILENCE_S = 5.0
    POLL_S = 0.005  #: the longest one receive waits [s, wall]

    def __init__(self, url: str, log_dir: str | Path | None = None) -> None:
        self.transport = MavutilTransport.open(url, silence_s=self.SILENCE_S)
        self.mav = self.transport.mav
        self.sysid: int | None = None
        if log_dir is not None:
            Path(log_dir).mkdir(parents=True, exist_ok=True)
            self.transport.master.setup_logfile(str(Path(log_dir) / "flight.tlog"), mode="wb")
        self._now_s = 0.0

    @property
    def now_s(self) -> float:
        return self._now_s

    def receive(self, max_wait_s: float) -> list:
        messages = self.transport.receive(min(max_wait_s, self.POLL_S))
        for msg in messages:
            boot_ms = getattr(msg, "time_boot_ms", None)
            if boot_ms is not None and self.sysid in (None, msg.get_srcSystem()):
                self._now_s = max(self._now_s, boot_ms / 1000.0)
        return messages

    def disturb(self, step: DisturbStep) -> None:
        raise ScenarioError(f"step {step.index} (disturb) needs the vehicle gcs fly starts "
                            f"itself, not --connect")

    def close(self) -> None:
        self.transport.close()


# --- results -----------------------------------------------------------------------------


@dataclass(frozen=True)
class StepResult:
    """How one step went: outcome (pass, fail, error, skipped), simulated start and end [s],
    and what was measured or went wrong.

    ``measured`` is a check's value (None for other steps and before the field's message
    came): the value when it was tested; with ``within`` alone the value that satisfied it, or
    the closest one; with ``for`` the worst value of the window (for ``between``, the one
    nearest to or farthest outside an edge of the band; otherwise the first one that was not
    equal, else the last).
    """

    step: Step
    outcome: str
    start_s: float
    end_s: float
    message: str
    measured: float | bool | str | None = None

    @property
    def is_check(self) -> bool:
        return isinstance(self.step, ExpectStep)


@dataclass(frozen=True)
class FlightResult:
    """A flown scenario: every step's result, simulated and wall duration [s]."""

    scenario: Scenario
    results: tuple[StepResult, ...]
    sim_s: float
    wall_s: float

    @property
    def ok(self) -> bool:
        return all(r.outcome == PASS for r in self.results)

    def count(self, outcome: str) -> int:
        return sum(r.outcome == outcome for r in self.results)


class _StepFailed(Exception):
    """A command step that could not be done (its message says why)."""


# --- the runner --------------------------------------------------------------------------


def _fmt(value: object) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return f"{value:.3f}"
    return str(value)


class FlightRunner:
    """Fly ``scenario`` against ``vehicle``; ``run()`` returns the FlightResult.

    The runner talks to the vehicle through one gcs_tools.client.Vehicle (``client``) on the
    vehicle as transport, in the vehicle's time. ``progress``: where a line per finished
    step goes (None: nowhere).
    """

    def __init__(self, scenario: Scenario, vehicle: FlightVehicle,
                 progress: TextIO | None = None) -> None:
        self.scenario = scenario
        self.vehicle = vehicle
        self.client = Vehicle(Core(vehicle, lambda: vehicle.now_s, retry_s=RETRY_S,
                                   settle_s=SETTLE_S))
        self.core = self.client.core
        self.telemetry = self.client.telemetry
        self._progress = progress

    @property
    def now_s(self) -> float:
        return self.vehicle.now_s

    # -- the flight ----------------------------------------------------------------------

    def run(self) -> FlightResult:
        wall0 = time.monotonic()
        start_s = self.now_s
        self.core.deadline_s = start_s + self.scenario.timeout_s
        results: list[StepResult] = []
        stopped: str | None = None
        try:
            self._connect()
        except DeadlinePassed:
            stopped = "not started: scenario timeout"
        except (_StepFailed, GcsError) as exc:
            stopped = f"not started: {exc}"
        for step in self.scenario.steps:
            if stopped is not None:
                results.append(StepResult(step, SKIPPED, self.now_s, self.now_s, stopped))
                continue
            t0 = self.now_s
            measured: float | bool | str | None = None
            try:
                outcome, message, measured = self._do(step)
            except DeadlinePassed:
                outcome = ERROR
                message = f"scenario timeout: {self.scenario.timeout_s:g} s reached"
                stopped = "skipped after the scenario timeout"
            except VehicleSilent as exc:
                outcome, message = ERROR, str(exc)
                stopped = f"skipped: {exc}"
            except (_StepFailed, GcsError) as exc:
                outcome, message = ERROR, str(exc)
                stopped = f"skipped after step {step.index} failed"
            result = StepResult(step, outcome, t0, self.now_s, message, measured)
            results.append(result)
            if self._progress is not None:
                print(f"  [{self.now_s:8.3f} s] {outcome.upper():5} {step.label}"
                      + (f": {message}" if message else ""), file=self._progress, flush=True)
        return FlightResult(self.scenario, tuple(results), self.now_s - start_s,
                            time.monotonic() - wall0)

    def _connect(self) -> None:
        """Wait for the vehicle's heartbeat, then ask for the streams the checks read."""
        self.core.connect(CONNECT_TIMEOUT_S)
        for message_id, interval_us in STREAM_INTERVALS_US.items():
            self._command(f"SET_MESSAGE_INTERVAL {message_id}", CONNECT_TIMEOUT_S,
                          lambda t, m=message_id, i=interval_us:
                          self.client.action.set_message_interval(m, i, timeout_s=t,
                                                                  retry_refused=True))

    def _do(self, step: Step) -> tuple[str, str, float | bool | str | None]:
        """Run one step: (outcome, message, the measured value of a check or None)."""
        if isinstance(step, ExpectStep):
            return self._expect(step)
        if isinstance(step, WaitStep):
            self.core.run_for(step.seconds)
            return PASS, "", None
        if isinstance(step, AttitudeStep):
            sends = self.client.action.attitude(
                step.roll_deg, step.pitch_deg, step.yaw_deg, step.thrust, step.seconds,
                rate_hz=AttitudeStep.RATE_HZ, check_mode=False)
            return PASS, f"{sends} SET_ATTITUDE_TARGET at {AttitudeStep.RATE_HZ:g} Hz", None
        if isinstance(step, DisturbStep):
            self.vehicle.disturb(step)
            return PASS, f"started at t = {self.now_s:.3f} s", None
        if isinstance(step, HeartbeatStep):
            self.core.heartbeat_on = step.on
            self.core.send_heartbeat_now()
            return PASS, "", None
        if isinstance(step, CommandStep):
            return PASS, self._command_step(step), None
        raise ScenarioError(f"step {step.index}: no way to run {type(step).__name__}")

    # -- commands ------------------------------------------------------------------------

    def _command(self, what: str, timeout_s: float, send: Callable[[float], None]) -> str:
        """``send(timeout_s)``: a command of gcs_tools.client.action sent until the vehicle
        accepts it; _StepFailed naming the last refusal and the vehicle's reasons."""
        start = self.now_s
        try:
            send(timeout_s)
        except CommandRefused as exc:
            last, texts = exc.result, list(exc.texts)
        except VehicleTimeout:
            last, texts = "no COMMAND_ACK", self.telemetry.texts_since(start)
        else:
            return f"accepted at t = {self.now_s:.3f} s"
        reason = f" ({'; '.join(texts[-3:])})" if texts else ""
        raise _StepFailed(f"{what}: {last} after {timeout_s:g} s{reason}")

    def _command_step(self, step: CommandStep) -> str:
        t = step.timeout_s
        action = self.client.action
        if isinstance(step, ModeStep):
            return self._command(f"mode {step.mode}", t, lambda t: action.set_mode(
                step.number, timeout_s=t, wait=False, retry_refused=True))
        if isinstance(step, ArmStep):
            if step.arm:
                return self._command("arm", t, lambda t: action.arm(
                    timeout_s=t, wait=False, retry_refused=True))
            return self._command("disarm", t, lambda t: action.disarm(
                timeout_s=t, wait=False, retry_refused=True))
        if isinstance(step, TakeoffStep):
            return self._command(f"takeoff to {step.alt_m:g} m", t, lambda t: action.takeoff(
                step.alt_m, within=None, timeout_s=t, retry_refused=True))
        if isinstance(step, LandStep):
            return self._command("land", t, lambda t: action.land(
                within=None, timeout_s=t, retry_refused=True))
        if isinstance(step, RtlStep):
            return self._command("RTL", t, lambda t: action.rtl(
                timeout_s=t, wait=False, retry_refused=True))
        if isinstance(step, GotoStep):
            lat, lon = self._goto_point(step)
            return self._command(f"goto {lat:.7f} {lon:.7f} {step.alt_m:g} m", t,
                                 lambda t: action.goto(lat, lon, step.alt_m, within=None,
                                                       timeout_s=t, retry_refused=True))
        if isinstance(step, ParamStep):
            return "; ".join(self._param_set(name, value, t) for name, value in step.values)
        if isinstance(step, FailStep):
            return self._command(
                f"fail {step.unit} {step.failure_type}", t, lambda t: action.inject_failure(
                    step.unit, step.failure_type, step.instance, timeout_s=t, retry_refused=True))
        if isinstance(step, MissionStep):
            self.client.mission.upload(step.items, timeout_s=t)
            return f"{len(step.items)} items uploaded ({step.path.name})"
        raise ScenarioError(f"step {step.index}: no way to run {type(step).__name__}")

    def _goto_point(self, step: GotoStep) -> tuple[float, float]:
        if step.lat_deg is not None and step.lon_deg is not None:
            return step.lat_deg, step.lon_deg
        from sitl.geodesy import Home, nwu_to_geodetic

        if self.telemetry.home is None:
            self.core.wait_for(lambda m: m.get_type() == "HOME_POSITION", step.timeout_s)
        if self.telemetry.home is None:
            raise _StepFailed(f"goto: no HOME_POSITION within {step.timeout_s:g} s")
        lat0, lon0, alt0 = self.telemetry.home
        lat, lon, _ = nwu_to_geodetic(Home(lat0, lon0, alt0), (step.north_m, -step.east_m, 0.0))
        return lat, lon

    def _param_set(self, name: str, value: float, timeout_s: float) -> str:
        try:
            answer = self.client.param.set(name, value, timeout_s=timeout_s)
        except CommandRefused as exc:
            reason = f" ({'; '.join(exc.texts[-2:])})" if exc.texts else ""
            raise _StepFailed(f"param {name} = {value:g} refused, {exc.result}{reason}"
                              ) from None
        except (VehicleTimeout, ValueError) as exc:
            raise _StepFailed(f"param {name}: {exc}") from None
        return f"{name} = {answer.value:g}"

    # -- checks --------------------------------------------------------------------------

    def _expect(self, step: ExpectStep) -> tuple[str, str, float | bool | str | None]:
        def satisfied(value: object) -> bool:
            if value is None:
                return False
            if step.between is not None:
                return step.between[0] <= value <= step.between[1]  # type: ignore[operator]
            return value == step.equals

        want = (f"in [{_fmt(step.between[0])}, {_fmt(step.between[1])}]"
                if step.between is not None else f"== {_fmt(step.equals)}")
        field = step.field
        value = field_value(self.telemetry, field)
        if step.within_s is not None:
            end = self.now_s + step.within_s
            closest = value
            while not satisfied(value):
                if self.now_s >= end:
                    return FAIL, (f"{field} not {want} within {step.within_s:g} s: last "
                                  f"{_fmt(value)}" + self._closest_text(step, closest)), \
                        closest if step.between is not None else value
                self.core.tick()
                value = field_value(self.telemetry, field)
                closest = self._closer(step, closest, value)
        if step.hold_s is None:
            if satisfied(value):
                return PASS, f"{field} = {_fmt(value)} at t = {self.now_s:.3f} s", value
            return FAIL, f"{field} = {_fmt(value)}, not {want}, at t = {self.now_s:.3f} s", value
        start = self.now_s
        end = start + step.hold_s
        first_bad: tuple[float, object] | None = None
        low = high = value if isinstance(value, float | int) and value is not None \
            and not isinstance(value, bool) else None
        while True:
            if not satisfied(value) and first_bad is None:
                first_bad = (self.now_s, value)
            if low is not None and isinstance(value, float | int):
                low, high = min(low, value), max(high, value)
            if self.now_s >= end - 1e-9:
                break
            self.core.tick()
            value = field_value(self.telemetry, field)
        span = f" (range {_fmt(low)} .. {_fmt(high)})" if low is not None else ""
        worst: float | bool | str | None = value if first_bad is None else first_bad[1]
        if step.between is not None and low is not None and high is not None:
            lo, hi = step.between
            worst = low if min(low - lo, hi - low) <= min(high - lo, hi - high) else high
        if first_bad is None:
            return PASS, f"{field} {want} for {step.hold_s:g} s{span}", worst
        return FAIL, (f"{field} = {_fmt(first_bad[1])} at t = {first_bad[0]:.3f} s, not {want} "
                      f"(held {first_bad[0] - start:.3f} of {step.hold_s:g} s){span}"), worst

    @staticmethod
    def _closer(step: ExpectStep, best: object, value: object) -> object:
        if step.between is None or value is None or isinstance(value, bool | str):
            return value if best is None else best
        if best is None:
            return value
        lo, hi = step.between

        def gap(v: float) -> float:
            return max(lo - v, v - hi, 0.0)

        return value if gap(value) < gap(best) else best  # type: ignore[arg-type]

    @staticmethod
    def _closest_text(step: ExpectStep, closest: object) -> str:
        if step.between is None or closest is None or isinstance(closest, bool | str):
            return ""
        return f", closest {_fmt(closest)}"


def fly(scenario: Scenario, connect: str | None = None, log_dir: str | Path | None = None,
        progress: TextIO | None = None, pace: Callable[[float], None] | None = None,
        seed: int | None = None,
        on_exchange: Callable[[InProcessSim], None] | None = None) -> FlightResult:
    """Fly one scenario: on its own in-process vehicle (``connect`` None; ``pace`` default
    from ``[vehicle] speedup``; ``seed`` overrides ``[vehicle] seed``; ``on_exchange`` sees
    the sim after every exchange) or on the vehicle at URL ``connect``. ``log_dir`` keeps
    truth.csv (in-process only) and flight.tlog."""
    vehicle: FlightVehicle
    if connect is None:
        spec = scenario.vehicle if seed is None else replace(scenario.vehicle, seed=seed)
        if pace is None and spec.speedup is not None:
            pace = SpeedupPacer(spec.speedup)
        vehicle = InProcessVehicle(spec, log_dir, pace, on_exchange)
    else:
        for step in scenario.steps:
            if isinstance(step, DisturbStep):
                vehicle_error = (f"step {step.index} (disturb) needs the vehicle gcs fly starts "
                                 f"itself; --connect cannot push a running world")
                raise ScenarioError(vehicle_error)
        vehicle = ConnectedVehicle(connect, log_dir)
    try:
        runner = FlightRunner(scenario, vehicle, progress)
        if isinstance(vehicle, ConnectedVehicle):
            vehicle.sysid = runner.core.connect(CONNECTED_HEARTBEAT_TIMEOUT_S, connect)
        return runner.run()
    finally:
        vehicle.close()
