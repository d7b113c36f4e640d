"""The world: the dynamics composed with everything a simulator needs beyond the paper.

One ``World`` is one vehicle in its environment. Per physics step (1 ms by default) it runs, in
this order: motors (command -> rotor speed), the environment (atmosphere density, wind, drag,
scheduled disturbances), the dynamics (RK4, `sitl.physics.dynamics`), ground contact, the
battery, and the sensor models (IMU every step; barometer, power meter, GPS and magnetometer at
their rates).
Every addition is switchable (``WorldConfig.additions``); with none, the world is the pure
printed model. Every random draw comes from one generator seeded by ``WorldConfig.seed``.

Frames: the state is in the paper's frames (BF = FLU, EF = NWU); sensor samples are FRD/NED.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from sitl.frames import euler_paper_to_ned, nwu_to_ned, rates_paper_to_frd
from sitl.geodesy import DEFAULT_HOME, Home, nwu_to_geodetic
from sitl.physics.atmosphere import MAX_ALT_M, MIN_ALT_M, RHO0_KGM3, density_ratio, isa
from sitl.physics.battery import Battery, BatteryParams, PowerState
from sitl.physics.disturbances import DisturbanceSchedule, Impulse
from sitl.physics.drag import BodyDrag, DragParams
from sitl.physics.dynamics import make_model
from sitl.physics.ground import GroundContact, GroundParams
from sitl.physics.motors import MotorParams, Motors
from sitl.physics.params import PAPER, QuadParams
from sitl.physics.sensors import (
    BaroModel,
    BaroParams,
    GaussianStream,
    GpsModel,
    GpsParams,
    ImuModel,
    ImuParams,
    MagModel,
    MagParams,
    PowerMeterModel,
    PowerMeterParams,
)
from sitl.physics.wind import (
    DiscreteGust,
    DrydenTurbulence,
    WindField,
    parse_turbulence,
    parse_wind,
    steady_wind,
)
from sitl.samples import (
    SIM_BATTERY,
    SIM_MOTORS,
    SIM_SHOVE,
    SIM_TWIST,
    SIM_WIND,
    ImuSample,
    SensorFrame,
    SimSettings,
    TruthSample,
)

Vec3 = tuple[float, float, float]
ZERO3: Vec3 = (0.0, 0.0, 0.0)

#: Simulated time between two truth samples in the sensor frames (SIMSTATE) [us]: 10 Hz.
TRUTH_PERIOD_US = 100_000

#: What the world adds to the printed model, each switchable by name.
ADDITIONS: dict[str, str] = {
    "motors": "first-order motor lag and speed limits (sitl/physics/motors.py)",
    "ground": "ground contact at z = 0 with friction (sitl/physics/ground.py)",
    "battery": "LiPo pack voltage and current (sitl/physics/battery.py)",
    "drag": "body drag from the air-relative velocity (sitl/physics/drag.py)",
    "atmosphere": "ISA density scales thrust and drag (sitl/physics/atmosphere.py)",
    "wind": "steady wind, Dryden turbulence, gusts (sitl/physics/wind.py)",
    "disturbances": "scheduled force/torque impulses (sitl/physics/disturbances.py)",
}


def parse_additions(names: Iterable[str]) -> frozenset[str]:
    """Validate addition names (``all`` means every one); ValueError naming an unknown one."""
    chosen: set[str] = set()
    for name in names:
        if name == "all":
            chosen.update(ADDITIONS)
        elif name in ADDITIONS:
            chosen.add(name)
        else:
            raise ValueError(
                f"--with {name!r}: unknown addition; known: all, {', '.join(ADDITIONS)}"
            )
    return frozenset(chosen)


@dataclass(frozen=True)
class WorldConfig:
    """Everything that defines a run of the world (same config and seed: same trajectory).

    Attributes:
        dynamics: ``paper`` or ``rigid-body``.
        without: paper terms switched off (sitl.physics.dynamics.TERMS).
        additions: names of ADDITIONS enabled.
        sensors: whether the sensor models run (the firmware needs them; replay does not).
        dt: physics step [s].
        seed: seed of the one random generator of the world.
        quad, motors, battery, drag, ground, imu, baro, power, gps, mag: model parameters.
        home: geodetic origin of EF and the initial heading.
        steady_wind_nwu: steady wind [m/s, NWU]; turbulence_w20: Dryden intensity [m/s] (0 off);
        gusts: discrete gusts; impulses: scheduled disturbances.
        gps_outages: (start [s], duration [s]) windows in which the GPS receiver has no fix
            (it keeps reporting, fix type 0 and no satellites, as a receiver that lost the sky).
        start_position: initial position [m, NWU] (the vehicle starts at rest).
    """

    dynamics: str = "rigid-body"
    without: frozenset[str] = frozenset()
    additions: frozenset[str] = frozenset(ADDITIONS)
    sensors: bool = True
    dt: float = 0.001
    seed: int = 0
    quad: QuadParams = PAPER
    motors: MotorParams = field(default_factory=MotorParams)
    battery: BatteryParams = field(default_factory=BatteryParams)
    drag: DragParams = field(default_factory=DragParams)
    ground: GroundParams = field(default_factory=GroundParams)
    imu: ImuParams = field(default_factory=ImuParams)
    baro: BaroParams = field(default_factory=BaroParams)
    power: PowerMeterParams = field(default_factory=PowerMeterParams)
    gps: GpsParams = field(default_factory=GpsParams)
    mag: MagParams = field(default_factory=MagParams)
    home: Home = DEFAULT_HOME
    steady_wind_nwu: Vec3 = ZERO3
    turbulence_w20: float = 0.0
    gusts: tuple[DiscreteGust, ...] = ()
    impulses: tuple[Impulse, ...] = ()
    gps_outages: tuple[tuple[float, float], ...] = ()
    start_position: Vec3 = ZERO3

    @classmethod
    def for_replay(
        cls,
        dynamics: str,
        without: frozenset[str],
        additions: frozenset[str],
        seed: int = 0,
        wind: str | None = None,
        turbulence: str | None = None,
    ) -> WorldConfig:
        """The configuration of ``sitl replay --with ...``: no sensors, start at the origin
        (ground contact then holds it on the ground until thrust exceeds weight)."""
        return cls(
            dynamics=dynamics, without=without, additions=additions, sensors=False, seed=seed,
            steady_wind_nwu=parse_wind(wind) if wind else ZERO3,
            turbulence_w20=parse_turbulence(turbulence) if turbulence else 0.0,
        )


class World:
    """One vehicle in its environment, stepped at a fixed dt (see the module docstring)."""

    def __init__(self, config: WorldConfig = WorldConfig()) -> None:
        self.config = c = config
        self.model = make_model(c.dynamics, c.quad, c.without)
        # One seed, independent streams: turbulence on or off leaves the sensor noise alone,
        # and SIM_WIND_TURB set in flight draws from a third stream of its own.
        turbulence_seed, sensor_seed, sim_turbulence_seed = (
            np.random.SeedSequence(c.seed).spawn(3))
        self._sim_turbulence_rng = np.random.default_rng(sim_turbulence_seed)
        # SIM_ENGINE_FAIL / SIM_ENGINE_MUL: the factor on each motor's command (None: no
        # motor failed, the usual case, which costs the step one test).
        self.engine_factors: tuple[float, float, float, float] | None = None
        on = c.additions
        self.motors = Motors(c.motors, enabled="motors" in on)
        self.ground = GroundContact(c.ground) if "ground" in on else None
        self.battery = Battery(c.battery, c.quad) if "battery" in on else None
        self.drag = BodyDrag(c.drag) if "drag" in on else None
        self.atmosphere = "atmosphere" in on
        self.wind = None
        if "wind" in on:
            turbulence = None
            if c.turbulence_w20:
                turbulence = DrydenTurbulence(
                    c.turbulence_w20, np.random.default_rng(turbulence_seed), c.dt
                )
            self.wind = WindField(c.steady_wind_nwu, turbulence, c.gusts)
        self.disturbances = DisturbanceSchedule(c.impulses) if "disturbances" in on else None
        psi0 = -math.radians(c.home.heading_deg)  # compass heading (cw from N) -> NWU yaw
        self.state = self.model.initial_state(position=c.start_position, euler=(0.0, 0.0, psi0))
        self.pose = self.model.pose(self.state)
        self.step_count = 0
        self.time_s = 0.0
        self.on_ground = self.ground is not None and c.start_position[2] <= 0.0
        self.normal_force_n = c.quad.m * c.quad.g if self.on_ground else 0.0
        self.rotor_speeds: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
        self.air_nwu: Vec3 = ZERO3
        # b and d hold at ISA sea-level density; the atmosphere scales them with altitude.
        self.density = RHO0_KGM3 * density_ratio(c.home.alt_msl_m) if self.atmosphere else RHO0_KGM3
        # Constants of the frozen configuration, hoisted for the per-step code.
        self._full_voltage_v = c.battery.full_voltage_v
        self._home_alt_msl_m = c.home.alt_msl_m
        self._specific_force_b: Vec3 = (0.0, 0.0, self.normal_force_n / c.quad.m)
        start_air = isa(self._altitude_msl(c.start_position[2]))
        self._air_temperature_c = start_air.temperature_k - 273.15
        self._imu_fifo: list[ImuSample] = []
        self._frame = 0
        self.gps_outages: tuple[tuple[float, float], ...] = tuple(c.gps_outages)
        self._pending: dict[str, Any] = {}  # sensor name -> its newest sample
        self._due_us = {"baro": 0, "power": 0, "gps": 0, "mag": 0, "truth": 0}
        self._next_due_us = 0  # the earliest of _due_us: no slower sensor is due before it
        if c.sensors:
            noise = GaussianStream(np.random.default_rng(sensor_seed))
            self.imu = ImuModel(c.imu, noise)
            self.baro = BaroModel(c.baro, noise)
            self.power_meter = PowerMeterModel(c.power, noise)
            self.gps = GpsModel(c.gps, noise, c.home)
            self.mag = MagModel(c.mag, noise)

    # -- time -----------------------------------------------------------------------------

    @property
    def t_us(self) -> int:
        """Simulated time [us] of the fixed-dt steps taken so far."""
        return round(self.step_count * self.config.dt * 1e6)

    @property
    def power(self) -> PowerState | None:
        """The battery pack after the last step (None without the battery addition)."""
        return self.battery.state if self.battery is not None else None

    # -- stepping -------------------------------------------------------------------------

    def step(self, commands: tuple[float, float, float, float]) -> None:
        """Advance one dt with the firmware's normalised motor commands u1..u4 in [0, 1]."""
        c = self.config
        dt = c.dt
        battery = self.battery
        ratio = 1.0 if battery is None else battery.voltage_v / self._full_voltage_v
        factors = self.engine_factors
        if factors is not None:
            commands = (commands[0] * factors[0], commands[1] * factors[1],
                        commands[2] * factors[2], commands[3] * factors[3])
        self._advance(self.motors.step(commands, dt, ratio), dt)
        if c.sensors:
            self._sample_sensors()

    def step_rotor_speeds(self, speeds: tuple[float, float, float, float], dt: float) -> None:
        """Advance by dt [s] with rotor speeds [rad/s] (replay). With motors enabled they are
        the motors' targets; otherwise the rotors spin at them at once (the printed model)."""
        if self.motors.enabled:
            cmd = self.motors.command_for_speed
            speeds = self.motors.step((cmd(speeds[0]), cmd(speeds[1]), cmd(speeds[2]),
                                       cmd(speeds[3])), dt)
        self._advance(speeds, dt)

    def _advance(self, speeds: tuple[float, float, float, float], dt: float) -> None:
        c = self.config
        quad = c.quad
        state = self.state
        t = self.time_s
        thrust_scale = 1.0
        if self.atmosphere:
            alt = self._home_alt_msl_m + state[2]  # _altitude_msl, inline for speed
            thrust_scale = density_ratio(
                MIN_ALT_M if alt < MIN_ALT_M else (MAX_ALT_M if alt > MAX_ALT_M else alt))
            self.density = RHO0_KGM3 * thrust_scale
        force = ZERO3
        torque = ZERO3
        if self.drag is not None or self.wind is not None:
            force, torque = self._aerodynamics(t)
        if self.disturbances is not None:
            (fx, fy, fz), (tx, ty, tz) = self.disturbances.at(t)
            force = (force[0] + fx, force[1] + fy, force[2] + fz)
            torque = (torque[0] + tx, torque[1] + ty, torque[2] + tz)
        self.state = new = self.model.step(state, speeds, dt, force, torque, thrust_scale)
        self.normal_force_n = 0.0
        if self.ground is not None and (self.on_ground or new[2] <= 0.0):
            thrust = quad.b * thrust_scale * (
                speeds[0] ** 2 + speeds[1] ** 2 + speeds[2] ** 2 + speeds[3] ** 2
            )
            p, v, euler, omega = self.model.pose(new)
            contact = self.ground.resolve(p, v, euler, omega, thrust, quad.m, quad.g, dt)
            self.on_ground = contact.on_ground
            self.normal_force_n = contact.normal_force_n
            self.state = new = self.model.from_pose(contact.p_ef, contact.v_ef, contact.euler,
                                                    contact.omega_b)
        self.pose = pose = self.model.pose(new)
        if self.battery is not None:
            self.battery.draw(speeds, self.density, dt)
        self.rotor_speeds = speeds
        if c.sensors:
            # What an accelerometer measures [m/s^2, BF]: the body's inertial acceleration
            # minus gravity, a_b - g_b with a_b = dv/dt + Omega x v; dv/dt over the step is
            # the RK4 average (and includes the ground's constraint). For the rigid-body
            # variant this is (thrust + forces)/m; for the printed model it also carries the
            # terms of eqs (43)-(44) that its kinematics turn into motion (E3), so the IMU
            # agrees with the trajectory the GPS sees.
            _, _, (phi, th, _), (wx, wy, wz) = pose
            vx, vy, vz = new[3], new[4], new[5]
            sf, cf, st, ct = math.sin(phi), math.cos(phi), math.sin(th), math.cos(th)
            g = quad.g
            inv_dt = 1.0 / dt
            self._specific_force_b = (
                (vx - state[3]) * inv_dt + wy * vz - wz * vy - g * st,
                (vy - state[4]) * inv_dt + wz * vx - wx * vz + g * sf * ct,
                (vz - state[5]) * inv_dt + wx * vy - wy * vx + g * cf * ct,
            )
        self.step_count += 1
        self.time_s += dt

    def _aerodynamics(self, t: float) -> tuple[Vec3, Vec3]:
        """Drag force and torque in BF from the air-relative velocity (wind included), at
        the pose the step starts from."""
        p, v_ef, euler, omega = self.pose
        air = ZERO3
        wind = self.wind
        if wind is not None:
            airspeed = 0.0
            if wind.turbulence is not None:  # the only reader of the airspeed: else skipped
                last = self.air_nwu
                airspeed = math.sqrt((v_ef[0] - last[0]) ** 2 + (v_ef[1] - last[1]) ** 2
                                     + (v_ef[2] - last[2]) ** 2)
            z = p[2]
            air = wind.step(t, 0.0 if z < 0.0 else z, airspeed)  # max(z, 0.0), inline
        self.air_nwu = air
        drag = self.drag
        if drag is None:
            return ZERO3, ZERO3
        phi, th, psi = euler
        sf, cf = math.sin(phi), math.cos(phi)
        st, ct = math.sin(th), math.cos(th)
        sp, cp = math.sin(psi), math.cos(psi)
        sfst, cfst = sf * st, cf * st
        rx, ry, rz = v_ef[0] - air[0], v_ef[1] - air[1], v_ef[2] - air[2]
        v_air_b = (  # R_B^S (eq 5) times the air-relative velocity in EF
            ct * cp * rx + ct * sp * ry - st * rz,
            (sfst * cp - cf * sp) * rx + (sfst * sp + cf * cp) * ry + sf * ct * rz,
            (cfst * cp + sf * sp) * rx + (cfst * sp - sf * cp) * ry + cf * ct * rz,
        )
        return drag.force_body(v_air_b, self.density), drag.torque_body(omega)

    def _altitude_msl(self, z: float) -> float:
        """Altitude above mean sea level [m] of a height z above home, kept inside the ISA
        table (the world never raises for a vehicle that climbs out of it)."""
        alt = self._home_alt_msl_m + z
        return MIN_ALT_M if alt < MIN_ALT_M else (MAX_ALT_M if alt > MAX_ALT_M else alt)

    # -- sensors --------------------------------------------------------------------------

    def _sample_sensors(self) -> None:
        """Sample the IMU every step, and each slower sensor when its period has come due;
        samples wait in the FIFO / pending slots until take_sensor_frame()."""
        t_us = round(self.step_count * self.config.dt * 1e6)  # self.t_us, inline for speed
        # Most steps have no slower sensor due: one test against the earliest due time.
        slow = t_us >= self._next_due_us
        due = self._due_us
        if slow and t_us >= due["baro"]:
            due["baro"] += self.baro.period_us
            air = isa(self._altitude_msl(self.pose[0][2]))
            self._air_temperature_c = air.temperature_k - 273.15
            self._pending["baro"] = self.baro.sample(t_us, air.pressure_pa,
                                                     self._air_temperature_c)
        self._imu_fifo.append(self.imu.sample(t_us, self._specific_force_b, self.pose[3],
                                              self._air_temperature_c))
        if slow:
            self._sample_slow_sensors(t_us)
            self._next_due_us = min(due.values())

    def _sample_slow_sensors(self, t_us: int) -> None:
        """The power meter, GPS, magnetometer and truth samples due at t_us (after the IMU's
        draws, in this order: the noise stream's order)."""
        c = self.config
        p, v_ef, euler, omega = self.pose
        due = self._due_us
        if t_us >= due["power"]:
            due["power"] += self.power_meter.period_us
            power = self.power
            volts, amps = (power.voltage_v, power.current_a) if power else (
                c.battery.full_voltage_v, 0.0)
            self._pending["power"] = self.power_meter.sample(t_us, volts, amps)
        if t_us >= due["gps"]:
            due["gps"] += self.gps.period_us
            fix = self.gps.sample(t_us, p, v_ef)
            if self._gps_out(t_us):
                fix = fix._replace(fix_type=0, num_sats=0, h_acc_m=99.0, v_acc_m=99.0,
                                   s_acc_mps=9.9)
            self._pending["gps"] = fix
        if t_us >= due["mag"]:
            due["mag"] += self.mag.period_us
            self._pending["mag"] = self.mag.sample(t_us, euler)
        if t_us >= due["truth"]:
            due["truth"] += TRUTH_PERIOD_US
            self._pending["truth"] = self._truth_sample(t_us, p, v_ef, euler, omega)

    def _truth_sample(self, t_us: int, p: Vec3, v_ef: Vec3, euler: Vec3, omega: Vec3
                      ) -> TruthSample:
        """The true state in MAVLink's frames, for SIMSTATE (no flight code reads it)."""
        lat, lon, alt = nwu_to_geodetic(self.config.home, p)
        roll, pitch, yaw = euler_paper_to_ned(*euler)
        return TruthSample(t_us, roll, pitch, yaw, rates_paper_to_frd(*omega), lat, lon, alt,
                           nwu_to_ned(v_ef))

    def _gps_out(self, t_us: int) -> bool:
        """Whether the GPS has no fix at t_us (a configured outage window)."""
        return any(round(start * 1e6) <= t_us < round((start + duration) * 1e6)
                   for start, duration in self.gps_outages)

    def add_gps_outage(self, start_s: float, duration_s: float) -> None:
        """Schedule a GPS outage (times in simulated seconds)."""
        if not (math.isfinite(start_s) and math.isfinite(duration_s) and duration_s > 0.0):
            raise ValueError(f"GPS outage start {start_s!r} s, duration {duration_s!r} s: "
                             f"need finite numbers and a positive duration")
        self.gps_outages = (*self.gps_outages, (start_s, duration_s))

    def take_sensor_frame(self) -> SensorFrame:
        """Everything measured since the previous frame: every IMU sample (oldest first) and
        the newest sample of each slower sensor that came due."""
        fifo = self._imu_fifo
        imu = tuple(fifo)
        fifo.clear()
        t_us = round(self.step_count * self.config.dt * 1e6)  # self.t_us, inline for speed
        self._frame = number = self._frame + 1
        pending = self._pending
        if not pending:  # most frames: no slower sensor came due
            return SensorFrame(number, t_us, imu)
        return SensorFrame(
            number, t_us, imu,
            pending.pop("baro", None), pending.pop("power", None),
            pending.pop("gps", None), pending.pop("mag", None), pending.pop("truth", None),
        )

    # -- events scheduled while running ------------------------------------------------------

    def add_impulse(self, impulse: Impulse) -> None:
        """Schedule a body-frame force/torque impulse (times in the world's simulated seconds);
        switches the disturbances on if the configuration had them off."""
        old = self.disturbances.impulses if self.disturbances is not None else ()
        self.disturbances = DisturbanceSchedule((*old, impulse))

    def add_gust(self, gust: DiscreteGust) -> None:
        """Schedule a discrete gust (times in simulated seconds); switches the wind on (with
        the configured steady wind and no turbulence) if the configuration had it off."""
        if self.wind is None:
            self.wind = WindField(self.config.steady_wind_nwu, None, (gust,))
        else:
            self.wind = WindField(self.wind.steady_nwu, self.wind.turbulence,
                                  (*self.wind.gusts, gust))
        if self.drag is None:
            self.drag = BodyDrag(self.config.drag)

    def apply_sim_settings(self, sim: SimSettings) -> None:
        """Apply the groups of SIM_* settings that ``sim`` says changed (ArduPilot's
        libraries/SITL meanings), from the world's current simulated time:

        - motors: the failed motors' thrust is multiplied by SIM_ENGINE_MUL; the motors are
          linear in speed and thrust goes with speed squared, so their command is scaled by
          sqrt(SIM_ENGINE_MUL);
        - wind: the steady wind becomes SIM_WIND_SPD from SIM_WIND_DIR, with Dryden
          turbulence of intensity SIM_WIND_TURB (drawn from the world's third random
          stream); scheduled gusts stay;
        - shove / twist: a body-frame push of SIM_SHOVE_* m/s^2 (force = mass x it) or twist of
          SIM_TWIST_* rad/s^2 (torque = inertia x it) for SIM_*_TIME ms, starting now;
        - battery: the pack is recharged to the state of charge whose resting voltage is
          SIM_BATT_VOLTAGE (without the battery addition: nothing).
        """
        groups = sim.groups
        if groups & SIM_MOTORS:
            if sim.engine_fail_mask & 0x0F:
                scale = math.sqrt(sim.engine_mul)
                mask = sim.engine_fail_mask
                self.engine_factors = (scale if mask & 1 else 1.0, scale if mask & 2 else 1.0,
                                       scale if mask & 4 else 1.0, scale if mask & 8 else 1.0)
            else:
                self.engine_factors = None
        if groups & SIM_WIND:
            steady = steady_wind(sim.wind_speed_mps, sim.wind_from_deg)
            turbulence = None
            if sim.wind_turbulence_mps > 0.0:
                turbulence = DrydenTurbulence(sim.wind_turbulence_mps, self._sim_turbulence_rng,
                                              self.config.dt)
            gusts = self.wind.gusts if self.wind is not None else ()
            self.wind = WindField(steady, turbulence, gusts)
            if self.drag is None:
                self.drag = BodyDrag(self.config.drag)
        quad = self.config.quad
        if groups & SIM_SHOVE and sim.shove_ms > 0:
            ax, ay, az = sim.shove_frd
            m = quad.m  # FRD -> FLU: (x, -y, -z)
            self.add_impulse(Impulse(self.time_s, sim.shove_ms * 1e-3,
                                     force_n=(m * ax, -m * ay, -m * az)))
        if groups & SIM_TWIST and sim.twist_ms > 0:
            px, py, pz = sim.twist_frd
            self.add_impulse(Impulse(self.time_s, sim.twist_ms * 1e-3,
                                     torque_nm=(quad.Ix * px, -quad.Iy * py, -quad.Iz * pz)))
        if groups & SIM_BATTERY and self.battery is not None:
            self.battery.reset(self.battery.charge_for_voltage(sim.battery_voltage_v))

    # -- views ----------------------------------------------------------------------------

    def outputs(self) -> tuple[float, ...]:
        """(x, y, z, vx, vy, vz, phi, theta, psi, wx, wy, wz) in the paper's frames."""
        return self.model.outputs(self.state)
