"""The emulated flight controller: board, drivers, estimators, flight modes, controllers,
mixer, arming and failsafes, run by the board's scheduler in simulated time.

The firmware knows the world only through its chips: each sensor frame from the physics is
fed to the register-level chip models (``hal.board``), the drivers read them over their buses
at their own rates, and the tasks below run at theirs:

| task | rate | what |
| --- | --- | --- |
| drivers | their device rates | IMU FIFO (500 Hz), baro, compass, GPS, battery monitor |
| fast_loop | SCHED_LOOP_RATE (500 Hz) | estimators, setpoint, attitude/altitude loops, mixer |
| position | 50 Hz | horizontal position controller (lean angles) |
| land_detector | 50 Hz | landed state, auto-disarm and the crash check |
| failsafes | 10 Hz | GCS, battery, sensor-link, fence, pilot and position monitors |
| rc_input | 10 Hz | the flight-mode switch (FLTMODE_CH) |

``Firmware`` boots the board, binds the parameters to every part and runs the tasks; it
composes the parts that each own one concern:

| module | what |
| --- | --- |
| ``modes`` | one class per flight mode: its rules, setpoint, lean angles, ground idle, entry |
| ``flight`` | the navigator: the targets the modes share, and the pieces they are built of |
| ``mission`` | AUTO's mission executor (item sequencing) |
| ``nav_frame`` | the EKF origin and home, lat/lon <-> local NED |
| ``commands`` | the VehicleApi commands (arming, modes, GUIDED targets, missions, reboot) |
| ``failsafe_events`` | the failsafe task: monitors asked, events acted on |
| ``telemetry`` | the Telemetry snapshot, sensor health and the pre-arm inputs |

``Firmware`` implements ``vehicle_api.VehicleApi`` for the MAVLink layer (each call answered
by its concern's module) and ``handle(SensorFrame) -> ActuatorFrame`` for the physics link.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

from firmware_emul.commands import VehicleCommands
from firmware_emul.control.airframe import Airframe
from firmware_emul.control.altitude import AltitudeController, AltitudeGains, ThrustDemand
from firmware_emul.control.attitude import (
    AttitudeController,
    AttitudeGains,
    AttitudeTarget,
    TorqueDemand,
)
from firmware_emul.control.gains import from_ardupilot
from firmware_emul.control.mixer import Mixer, MixerGains
from firmware_emul.control.position import PositionController, PositionGains
from firmware_emul.drivers.sensors import build_default_sensors
from firmware_emul.estimation.altitude import AltitudeFilter
from firmware_emul.estimation.attitude import AttitudeFilterGains, MahonyFilter
from firmware_emul.estimation.position import PositionFilter
from firmware_emul.failsafe_events import PILOT_INPUT_TIMEOUT_US, FailsafeEvents
from firmware_emul.flight import Navigator, NavLimits, NavState, PilotInput, Setpoint
from firmware_emul.hal.board import Board, BoardConfig
from firmware_emul.hal.faults import fault_noise, fault_noise_seed
from firmware_emul.logger.onboard import (
    ARM_METHOD_CRASH,
    ARM_METHOD_DISARMDELAY,
    ARM_METHOD_LANDED,
    EV_LAND_COMPLETE,
    EV_NOT_LANDED,
    OnboardLogger,
)
from firmware_emul.logger.storage import LogStorage
from firmware_emul.mission import MissionExecutor
from firmware_emul.modes.registry import flight_modes
from firmware_emul.nav_frame import NavFrame
from firmware_emul.telemetry import build_telemetry, prearm_inputs, sensor_health
from firmware_emul.vehicle.arming import Arming, ArmingConfig, PrearmInputs
from firmware_emul.vehicle.crash_check import (
    MAV_SEVERITY_EMERGENCY,
    CrashCheck,
    CrashCheckConfig,
    thrust_angle_error,
)
from firmware_emul.vehicle.failsafe import (
    BatteryFailsafe,
    BatteryFailsafeConfig,
    GcsFailsafe,
    GcsFailsafeConfig,
    SensorFailsafeConfig,
    SensorLinkFailsafe,
)
from firmware_emul.vehicle.fence import Fence, FenceConfig
from firmware_emul.vehicle.land_detector import LandDetector, LandDetectorConfig
from firmware_emul.vehicle.modes import ModeManager
from firmware_emul.vehicle.param_defs import default_store
from firmware_emul.vehicle.param_storage import ParamSources
from firmware_emul.vehicle.params import ParamStore, ParamValue
from firmware_emul.vehicle.radio import ModeSwitch, RcChannelConfig
from firmware_emul.vehicle.sim_params import (
    PULSE_TIME_PARAMS,
    SENSOR_PARAMS,
    groups_set_at_boot,
    physical_group,
    sensor_faults,
    sim_settings,
)
from firmware_emul.vehicle_api import CommandOutcome, MissionItem, SensorHealth, Telemetry
from sitl.samples import ActuatorFrame, MagSample, SensorFrame, TruthSample

MAV_SEVERITY_CRITICAL = 2
MAV_SEVERITY_WARNING = 4
MAV_SEVERITY_INFO = 6

#: Parameters only the MAVLink layer reads (stream rates): changing one rebuilds nothing here.
MAVLINK_ONLY_PREFIXES = ("SR0_", "SR1_", "SR2_")
#: Parameters only the onboard logger reads: changing one rebuilds nothing here.
LOGGER_ONLY_PREFIXES = ("LOG_",)

#: ArduPilot's SITL parameters (vehicle.sim_params): they change the simulation, not the
#: flight code.
SIM_PREFIX = "SIM_"
#: Parameters of the airframe, controllers and mixer: changing one rebuilds them.
CONTROLLER_PREFIXES = ("ATC_", "PAP_", "PSC_", "FRAME_", "MOT_SPIN_MIN", "MOT_SPIN_MAX",
                       "PILOT_SPEED", "PILOT_ACCEL", "ANGLE_MAX", "WPNAV_SPEED")

#: A landing that stops descending for this long [s] has touched down; the thrust is then
#: spooled down from hover to nothing within TOUCHDOWN_SPOOL_S [s].
TOUCHDOWN_S = 0.3
TOUCHDOWN_SPOOL_S = 0.5

#: What the mode logic reads without a pilot, in a mode without a manual throttle: centred
#: sticks, mid throttle (immutable, so one record serves every tick).
NO_PILOT = PilotInput(throttle=0.5)


def _paper_gain_overrides(values: Mapping[str, float]) -> dict[str, float]:
    """PAP_* parameters (the paper structure's angle PIDs, no ArduPilot name) as fields."""
    out: dict[str, float] = {}
    for axis in ("RLL", "PIT", "YAW"):
        for term in ("P", "I", "D", "IMAX", "FLTD"):
            name = f"PAP_{axis}_{term}"
            if name in values:
                out[f"pap_{axis.lower()}_{term.lower()}"] = float(values[name])
    return out


def _leash(speed: float, posz_p: float) -> float:
    """The altitude error [m] at which PSC_POSZ_P [1/s] asks for ``speed`` [m/s] (infinite
    for a zero gain)."""
    return speed / posz_p if posz_p > 0.0 else math.inf


class Firmware:
    """The flight controller (see the module docstring).

    Args:
        params: the parameter store (default: every parameter at its default).
        board: board build options (e.g. a chip left off, to see a failed probe).
        sysid: MAVLink system id (overrides SYSID_THISMAV when given).
        logs: the onboard DataFlash log directory (None: no onboard log).
        param_sources: where a reboot reloads the parameters from (the defaults, the
            instance's store, ``--params``), as ArduPilot reloads its storage; None keeps the
            values in memory across a reboot.
    """

    def __init__(self, params: ParamStore | None = None, board: BoardConfig | None = None,
                 sysid: int | None = None, logs: LogStorage | None = None,
                 param_sources: ParamSources | None = None) -> None:
        self.params = params if params is not None else default_store()
        self.param_sources = param_sources
        if sysid is not None:
            self.params.set("SYSID_THISMAV", sysid)
        self.board_config = board or BoardConfig()
        self.params.on_change("", self._param_changed)
        self.logger = (OnboardLogger(logs, self.params, self._logging_failed)
                       if logs is not None else None)
        self._fault_noise = fault_noise(0)  # reseeded by set_sim_seed
        #: the stored missions by MAV_MISSION_TYPE (0 mission, 1 fence, 2 rally); they
        #: outlive a reboot
        self.missions: dict[int, list[MissionItem]] = {0: [], 1: [], 2: []}
        self.commands = VehicleCommands(self)
        self.boot()
        # SIM_* parameters: the groups of physical settings still to send to the physics
        # (those a .parm file set before the start go with the first answer; the physics
        # keeps them across a reboot), and when a push or twist ends [us] (its time
        # parameter is then set back to 0)
        self._sim_groups_pending = groups_set_at_boot(self.params)
        self._pulse_end_us: dict[str, int] = {
            name: int(self.params.get(name)) * 1000 for name in PULSE_TIME_PARAMS
            if self.params.get(name) > 0}

    # -- boot and parameters -----------------------------------------------------------------

    @property
    def sysid(self) -> int:
        return int(self.params.get("SYSID_THISMAV"))

    def boot(self, start_us: int = 0) -> None:
        """Power-on (and a reboot, at ``start_us``): build the board, probe the sensors,
        initialise every module."""
        self.board = Board(self.board_config, start_us=start_us, noise=self._fault_noise)
        self.sensors = build_default_sensors(self.board)
        self.probe_results = self.sensors.probe_all()
        self.sensors.start()
        self.ahrs = MahonyFilter(self._ahrs_gains())
        self.altitude = AltitudeFilter()
        self.position = PositionFilter()
        self.modes = ModeManager()
        self.arming = Arming()
        self.land_detector = LandDetector()
        self.crash_check = CrashCheck()
        self.gcs_failsafe = GcsFailsafe()
        self.battery_failsafe = BatteryFailsafe()
        self.sensor_failsafe = SensorLinkFailsafe()
        self.fence = Fence()
        self.frame = NavFrame()
        self.fast_period_us = round(1e6 / self.params.as_float("SCHED_LOOP_RATE"))
        self._nav: Navigator | None = None  # built with the controllers
        self._apply_params()
        self.mission_executor = MissionExecutor(self.nav, self.frame)
        self.mission_executor.item_started = self._mission_item_started
        self.flight_modes = flight_modes(self.mission_executor)
        self.flight_mode = self.flight_modes[self.modes.mode]
        self.failsafes = FailsafeEvents(self)
        self._texts: list[tuple[int, str]] = []
        self.motors: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
        self.limits = (False, False, False)
        self.thrust_limited = False
        self.thrust_demand = 0.0
        # the last tick's demands (the onboard log reads them)
        self.setpoint = Setpoint(0.0, 0.0, 0.0)
        self.thrust_target = ThrustDemand(0.0, 0.0, 0.0)
        self.torque = TorqueDemand(0.0, 0.0, 0.0, (0.0, 0.0, 0.0))
        #: the roll and pitch the attitude loop was last asked for (None: resting, no target)
        self.attitude_loop_target: AttitudeTarget | None = None
        self._touchdown_s = 0.0
        self.last_sensor_us: int | None = None
        self.stale_frames = 0
        self.truth: TruthSample | None = None
        self.battery_voltage = 0.0
        self.battery_current = 0.0
        self.consumed_mah = 0.0
        self.battery_t_us: int | None = None  # of the last power sample
        self.pilot = PilotInput()
        self.pilot_us = -PILOT_INPUT_TIMEOUT_US  # when the pilot's input came
        self.rc_channels: tuple[int, ...] = (0,) * 8
        self.mode_switch = ModeSwitch()
        self.landed = True
        #: the land detector saw a touchdown since arming (AUTO then idles on the ground)
        self.touched_down = False
        # SIM_* parameters of the board's sensors (the board is new) and of the RC input
        self._baro_drift_start_us = start_us
        self.rc_failed = bool(self.params.get("SIM_RC_FAIL"))
        self.board.set_faults(sensor_faults(self.params, self._baro_drift_start_us))
        s = self.board.scheduler
        s.add_task("fast_loop", self.fast_period_us, self._fast_loop)
        s.add_task("position", 20_000, self._position_loop)
        s.add_task("land_detector", 20_000, self._land_detector)
        s.add_task("failsafes", 100_000, self._failsafes)
        s.add_task("rc_input", 100_000, self._rc_input)
        for name, result in self.probe_results.items():
            if not result.ok and name != "GPS":  # the GPS is found by its data, later
                self.text(MAV_SEVERITY_CRITICAL, f"{name}: probe failed: {result.reason}")
        if self.logger is not None:
            self.logger.boot(self)

    def _logging_failed(self, text: str) -> None:
        self.text(MAV_SEVERITY_CRITICAL, text)

    def close(self) -> None:
        """The firmware stops: the onboard log reaches its file."""
        if self.logger is not None:
            self.logger.close()

    def _ahrs_gains(self) -> AttitudeFilterGains:
        p = self.params
        return AttitudeFilterGains(
            ahrs_rp_p=p.as_float("AHRS_RP_P"), ahrs_yaw_p=p.as_float("AHRS_YAW_P"),
            compass_dec=p.as_float("COMPASS_DEC"), compass_use=bool(p.get("COMPASS_USE")),
        )

    def _param_values(self) -> dict:
        """The parameter values, with ArduPilot's "0 = use the other one" conventions
        resolved."""
        v = self.params.values()
        if not v["PILOT_SPEED_DN"]:
            v["PILOT_SPEED_DN"] = v["PILOT_SPEED_UP"]
        if not v["LAND_SPEED_HIGH"]:
            v["LAND_SPEED_HIGH"] = v["WPNAV_SPEED_DN"]
        return v

    def _apply_params(self) -> None:
        """Build every gains and config record from the parameter store (at boot)."""
        self._build_controllers()
        self._apply_configs()

    def _build_controllers(self) -> None:
        """The airframe, controllers and mixer from their parameters (their integrators and
        filters start afresh)."""
        p = self.params
        v = self._param_values()
        self.airframe = Airframe(
            mass=p.as_float("FRAME_MASS"), arm_length=p.as_float("FRAME_ARM_LEN"),
            ixx=p.as_float("FRAME_IXX"), iyy=p.as_float("FRAME_IYY"),
            izz=p.as_float("FRAME_IZZ"), thrust_coeff=p.as_float("FRAME_THRUST_K"),
            drag_coeff=p.as_float("FRAME_DRAG_K"), max_rotor_speed=p.as_float("FRAME_WMAX"),
        )
        structure = "paper" if int(p.get("ATC_STRUCT")) == 1 else "cascade"
        self.attitude_ctl = AttitudeController(
            from_ardupilot(AttitudeGains, v, structure=structure, **_paper_gain_overrides(v)),
            self.airframe,
        )
        self.altitude_ctl = AltitudeController(from_ardupilot(AltitudeGains, v), self.airframe)
        self.position_ctl = PositionController(from_ardupilot(PositionGains, v))
        self.mixer = Mixer(self.airframe, from_ardupilot(MixerGains, v))

    def _apply_configs(self) -> None:
        """Everything else that parameters set: limits, arming, land detector, failsafes,
        fence, estimator gains. Keeps the controllers' state."""
        p = self.params
        v = self._param_values()
        self.spin_arm = p.as_float("MOT_SPIN_ARM")
        # roll, pitch, throttle, yaw on channels 1-4 (ArduPilot's RCMAP defaults)
        self.rc_config = tuple(RcChannelConfig.from_params(p, n) for n in range(1, 5))
        self.compass_offsets = tuple(p.as_float(f"COMPASS_OFS_{a}") * 1e-3 for a in "XYZ")
        self.ahrs.gains = self._ahrs_gains()
        self.arming.set_config(ArmingConfig.from_params(p))
        self.land_detector.set_config(LandDetectorConfig.from_params(p))
        self.crash_check.set_config(CrashCheckConfig.from_params(p))
        self.gcs_failsafe.set_config(GcsFailsafeConfig.from_params(p))
        self.battery_failsafe.set_config(BatteryFailsafeConfig.from_params(p))
        self.sensor_failsafe.set_config(SensorFailsafeConfig.from_params(p))
        self.fence.config = FenceConfig.from_params(p)
        self.yaw_rate_max = math.radians(p.as_float("ATC_RATE_Y_MAX") or 90.0)
        limits = NavLimits(
            angle_max=p.as_float("ANGLE_MAX") * math.pi / 18000.0,
            wpnav_speed=p.as_float("WPNAV_SPEED") / 100.0,
            speed_up=p.as_float("WPNAV_SPEED_UP") / 100.0,
            speed_down=p.as_float("WPNAV_SPEED_DN") / 100.0,
            wp_radius=p.as_float("WPNAV_RADIUS") / 100.0,
            rtl_alt=p.as_float("RTL_ALT") / 100.0,
            land_speed=p.as_float("LAND_SPEED") / 100.0,
            land_speed_high=float(v["LAND_SPEED_HIGH"]) / 100.0,
            land_alt_low=p.as_float("LAND_ALT_LOW") / 100.0,
            pilot_yaw_rate=self.yaw_rate_max,
            alt_leash_up=_leash(float(v["PILOT_SPEED_UP"]) / 100.0, p.as_float("PSC_POSZ_P")),
            alt_leash_down=_leash(float(v["PILOT_SPEED_DN"]) / 100.0, p.as_float("PSC_POSZ_P")),
            hover_thrust=self.airframe.hover_thrust,
            max_thrust=self.airframe.max_thrust,
            rtl_speed=(p.as_float("RTL_SPEED") or p.as_float("WPNAV_SPEED")) / 100.0,
            rtl_alt_final=p.as_float("RTL_ALT_FINAL") / 100.0,
            rtl_loiter_s=p.as_float("RTL_LOIT_TIME") / 1000.0,
            wp_yaw_behavior=int(p.get("WP_YAW_BEHAVIOR")),
            yaw_slew=math.radians(p.as_float("ATC_SLEW_YAW") / 100.0),
            circle_radius=p.as_float("CIRCLE_RADIUS") / 100.0,
            circle_rate=math.radians(p.as_float("CIRCLE_RATE")),
            auto_options=int(p.get("AUTO_OPTIONS")),
        )
        if self._nav is None:
            self._nav = Navigator(self.position_ctl, limits, self.frame)
        else:
            speed = self._nav.speed  # a DO_CHANGE_SPEED outlives a rebuild
            self._nav.pos_ctl, self._nav.limits = self.position_ctl, limits
            self._nav.set_speed(speed)
        self._nav.fast_dt = self.fast_period_us * 1e-6

    @property
    def nav(self) -> Navigator:
        """The navigator of the position modes (built at boot with the controllers)."""
        assert self._nav is not None, "the controllers are built at boot"
        return self._nav

    def _param_changed(self, name: str, value: object) -> None:
        """A parameter changed: rebuild what depends on it at once. The controllers are
        rebuilt (their integrators start afresh) only for their own gains and limits; the
        stream rates (SRn_*) belong to the MAVLink layer; SCHED_LOOP_RATE takes effect at the
        next boot, as on a real board."""
        if name.startswith(MAVLINK_ONLY_PREFIXES) or name.startswith(LOGGER_ONLY_PREFIXES):
            return
        if name.startswith(SIM_PREFIX):
            self._sim_param_changed(name, self.params.get(name))
            return
        if name.startswith(CONTROLLER_PREFIXES):
            self._build_controllers()
        self._apply_configs()
        if name == "WPNAV_SPEED":
            self.nav.set_speed(self.nav.limits.wpnav_speed)

    def _sim_param_changed(self, name: str, value: ParamValue) -> None:
        """A SIM_* parameter changed: a physical one is sent to the physics with the next
        answer, a sensor one makes the board's chips fail or recover now."""
        group = physical_group(name, value)
        if group:
            self._sim_groups_pending |= group
            if name in PULSE_TIME_PARAMS:
                self._pulse_end_us[name] = self.now_us + int(value) * 1000
        if name in SENSOR_PARAMS:
            if name == "SIM_BARO_DRIFT":
                self._baro_drift_start_us = self.now_us
            self.board.set_faults(sensor_faults(self.params, self._baro_drift_start_us))
        if name == "SIM_RC_FAIL":
            self.rc_failed = bool(value)
        if value != self.params.definition(name).default:
            self.text(MAV_SEVERITY_INFO, f"SIM: {name} {value}")

    def set_sim_seed(self, seed: int) -> None:
        """Seed the random draws of the SIM_* sensor failures with the run's seed (the HELLO's,
        or the in-process world's): the same seed, the same noise."""
        self._fault_noise.seed(fault_noise_seed(seed))

    def _end_pulses(self) -> None:
        """A push or twist that is over: its time parameter back to 0 (as ArduPilot)."""
        now = self.now_us
        for name, end_us in list(self._pulse_end_us.items()):
            if now >= end_us:
                del self._pulse_end_us[name]
                self.params.set(name, 0)

    # -- the physics link ---------------------------------------------------------------------

    def handle(self, frame: SensorFrame) -> ActuatorFrame:
        """One exchange: feed the chips, run every task due by the frame's time, answer with
        the motor commands."""
        if frame.t_us <= self.now_us:
            # A frame from before the firmware's clock: only after an in-process caller ran
            # the clock on with idle() (the firmware process never does: its clock is the
            # physics' frames). Answered with the current outputs, never fed (the chips' and
            # tasks' time cannot go back).
            self.stale_frames += 1
            return ActuatorFrame(frame.frame, self.motors, self.arming.armed)
        self.last_sensor_us = frame.t_us
        if frame.truth is not None:
            self.truth = frame.truth
        self.board.step(frame)
        if self._sim_groups_pending:
            sim = sim_settings(self.params, self._sim_groups_pending)
            self._sim_groups_pending = 0
            return ActuatorFrame(frame.frame, self.motors, self.arming.armed, sim)
        return ActuatorFrame(frame.frame, self.motors, self.arming.armed)

    def idle(self, now_us: int) -> None:
        """Advance the firmware's own clock with no sensor frame (in-process callers: a test,
        a harness without a physics): the tasks run on stale data and the sensor-link
        failsafe can act. The firmware process never calls it: its clock is the frames."""
        if now_us > self.board.clock.now_us():
            self.board.scheduler.run_until(now_us)

    @property
    def now_us(self) -> int:
        return self.board.clock.now_us()

    # -- tasks --------------------------------------------------------------------------------

    def _fast_loop(self) -> None:
        s = self.sensors
        mag = s.compass.read()
        if mag:
            m, (ox, oy, oz) = mag[-1], self.compass_offsets
            f = m.field_gauss
            self.ahrs.update_mag(MagSample(m.t_us, (f[0] + ox, f[1] + oy, f[2] + oz)))
        ahrs, altitude, position = self.ahrs, self.altitude, self.position
        # bound methods hoisted: this loop runs at every IMU sample (no origin can be set
        # inside it: that happens at a GPS fix, below)
        update_imu, update_alt = ahrs.update_imu, altitude.update_accel
        update_pos = position.update_accel if self.frame.origin is not None else None
        for sample in s.imu.read():
            update_imu(sample)
            an, ae, ad = ahrs.accel_ned
            t_us = sample.t_us
            update_alt(t_us, -ad)
            if update_pos is not None:
                update_pos(t_us, an, ae)
        for pressure in s.baro.read():
            self.altitude.update_baro(pressure)
        for fix in s.gps.read():
            self._gps_fix(fix)
        for power in s.battery.read():
            self._battery_sample(power)
        att = self.ahrs.estimate()
        alt_est = self.altitude.estimate()  # read once: nothing below feeds the filter
        nav = self.nav_state(att, alt_est)
        if not self.arming.armed:
            self.motors = (0.0, 0.0, 0.0, 0.0)
            self.attitude_ctl.reset()
            self.altitude_ctl.reset()
            self.attitude_loop_target = None
            return
        if self.landed and self._throttle_zero(nav):
            self.attitude_loop_target = None
            self.motors = (self.spin_arm,) * 4
            self.attitude_ctl.reset()
            self.altitude_ctl.reset()
            self.thrust_demand = 0.0
            self.nav.target_yaw = att.yaw
            if self.flight_mode.climb_rate_demand or self.nav.attitude_target is not None:
                # a climb-rate demand starts from where the vehicle sits
                self.nav.target_alt = nav.altitude
            self.flight_mode.idle(self.nav, nav)
            return
        sp = self.nav.setpoint(self.flight_mode, nav, self._pilot_input())
        if self.nav.warnings:
            for text in self.nav.warnings:
                self.text(MAV_SEVERITY_WARNING, text)
            self.nav.warnings.clear()
        dt = self.fast_period_us * 1e-6
        accel_up = -att.accel_ned[2]
        self.setpoint = sp
        if sp.thrust is not None:
            thrust = sp.thrust
        else:
            if sp.altitude is not None:
                demand = self.altitude_ctl.update(sp.altitude, alt_est.altitude,
                                                  alt_est.climb_rate, accel_up, att.roll,
                                                  att.pitch, dt, self.thrust_limited,
                                                  sp.climb or 0.0)
            else:
                demand = self.altitude_ctl.update_climb(sp.climb or 0.0, alt_est.climb_rate,
                                                        accel_up, att.roll, att.pitch, dt,
                                                        self.thrust_limited)
            self.thrust_target = demand
            thrust = demand.thrust
        if self._touching_down(sp, alt_est.climb_rate, dt):
            # Descending on command but no longer moving: the ground. Spool the thrust down
            # (within TOUCHDOWN_SPOOL_S) so the land detector sees a low throttle, and let the
            # attitude loop rest: the legs hold the airframe, integrators would only wind up.
            hover = self.airframe.hover_thrust
            thrust = min(thrust, max(0.0, self.thrust_demand - hover * dt / TOUCHDOWN_SPOOL_S))
            self.attitude_ctl.reset()
            target = AttitudeTarget(att.roll, att.pitch, att.yaw)
        else:
            target = AttitudeTarget(sp.roll, sp.pitch, sp.yaw, sp.yaw_rate)
        self.attitude_loop_target = target
        torque = self.attitude_ctl.update(target, att, dt, self.limits)
        self.torque = torque
        out = self.mixer.mix(thrust, torque.tx, torque.ty, torque.tz)
        self.limits = out.limit_rpy
        self.thrust_limited = out.limit_thrust_up or out.limit_thrust_down
        self.thrust_demand = thrust
        self.motors = out.motors

    def _touching_down(self, sp, climb_rate: float, dt: float) -> bool:
        """A landing that has stopped descending for TOUCHDOWN_S: on the ground."""
        landing = self.flight_mode.info.is_landing or self.nav.landing
        if landing and sp.climb is not None and sp.climb < 0.0 and abs(climb_rate) < 0.15:
            self._touchdown_s += dt
        else:
            self._touchdown_s = 0.0
        return self._touchdown_s >= TOUCHDOWN_S

    def _position_loop(self) -> None:
        if not self.arming.armed:
            return
        nav = self.nav_state(self.ahrs.estimate())
        self.nav.update_position(self.flight_mode, nav, self._pilot_input(), 0.02)

    def _land_detector(self) -> None:
        now = self.now_us
        att = self.ahrs.estimate()
        climb = self.altitude.estimate().climb_rate
        rate = math.sqrt(sum(r * r for r in att.rates))
        hover = self.airframe.hover_thrust
        status = self.land_detector.update(
            now, self.arming.armed, self.thrust_demand / hover if hover else 0.0,
            self.thrust_limited and self.thrust_demand < hover, climb, rate,
            self.flight_mode.info.is_landing or self.nav.landing,
            self._throttle_zero(self.nav_state(att)),
        )
        was_landed = self.landed
        self.landed = status.landed
        if self.logger is not None and self.landed != was_landed and self.arming.armed:
            self.logger.event(EV_LAND_COMPLETE if self.landed else EV_NOT_LANDED)
        if status.disarm and self.arming.armed:
            self.commands.disarm_with(f"Disarming: {status.disarm_reason}",
                                      method=ARM_METHOD_LANDED if status.disarm_reason == "landed"
                                      else ARM_METHOD_DISARMDELAY)
        elif self.landed and not was_landed:
            self.touched_down = True
            self.text(MAV_SEVERITY_INFO, "Landed")
        target = self.attitude_loop_target
        error = 0.0 if target is None else thrust_angle_error(target.roll, target.pitch,
                                                              att.roll, att.pitch)
        crash = self.crash_check.update(now, self.arming.armed, self.landed, self.modes.mode,
                                        error, att.accel_ned)
        if crash is not None:
            self.text(MAV_SEVERITY_EMERGENCY, crash)
            self.commands.disarm_with("Disarming: crash", force=True, method=ARM_METHOD_CRASH)

    def _failsafes(self) -> None:
        if self._pulse_end_us:
            self._end_pulses()
        self.failsafes.check()

    # -- estimates ----------------------------------------------------------------------------

    def _gps_fix(self, fix) -> None:
        if self.logger is not None:
            self.logger.gps_fix(fix)
        if fix.fix_type < 3:
            return
        if self.frame.origin is None:
            self.frame.set_origin(fix.lat_deg, fix.lon_deg, fix.alt_msl_m)
            self.position.set_origin(fix.lat_deg, fix.lon_deg)
            if self.frame.home is None:
                self.set_home_here(fix, baro_zero=True)
            self.text(MAV_SEVERITY_INFO, "EKF3 IMU0 origin set")
        self.position.update_gps(fix)
        if self.position.usable(fix):
            self.ahrs.update_gps_velocity(fix.t_us, fix.vel_ned)

    def set_home_here(self, fix=None, baro_zero: bool = False) -> None:
        """Home at the vehicle's position; ``baro_zero`` when the baro altitude is zero here
        (the first fix on the ground, arming), so home is also where altitudes start."""
        fix = fix or self.sensors.gps.latest()
        if fix is None or fix.fix_type < 3:
            return
        alt_up = self.altitude.estimate().altitude if self.altitude.estimate().valid else 0.0
        self.frame.set_home(fix.lat_deg, fix.lon_deg, fix.alt_msl_m - alt_up, baro_zero)

    def _battery_sample(self, power) -> None:
        if self.battery_t_us is not None:
            dt_h = (power.t_us - self.battery_t_us) / 3.6e9
            self.consumed_mah += power.current_a * dt_h * 1000.0
        self.battery_t_us = power.t_us
        self.battery_voltage = power.voltage_v
        self.battery_current = power.current_a

    @property
    def position_valid(self) -> bool:
        return self.frame.origin is not None and self.position.estimate().valid

    @property
    def origin(self) -> tuple[float, float, float] | None:
        """The EKF origin (the navigation frame's; the onboard log reads it here)."""
        return self.frame.origin

    def nav_state(self, att=None, alt=None) -> NavState:
        """The estimates in the form the mode logic reads (``att`` and ``alt``: the attitude
        and altitude estimates when the caller has them already)."""
        att = att or self.ahrs.estimate()
        pos = self.position.estimate()
        if alt is None:
            alt = self.altitude.estimate()
        valid = self.frame.origin is not None and pos.valid
        return NavState(self.now_us, att.roll, att.pitch, att.yaw,
                        pos.north if valid else 0.0, pos.east if valid else 0.0,
                        pos.v_north if valid else 0.0, pos.v_east if valid else 0.0,
                        alt.altitude, alt.climb_rate, valid, self.landed)

    # -- pilot input ---------------------------------------------------------------------------

    def _pilot_input(self) -> PilotInput:
        if self.now_us - self.pilot_us > PILOT_INPUT_TIMEOUT_US:
            # No pilot: centred sticks; mid throttle (hold altitude) in the climb-rate modes,
            # the last throttle in a mode with a manual throttle (the pilot-loss failsafe
            # lands it).
            if self.flight_mode.manual_throttle:
                return PilotInput(throttle=self.pilot.throttle)
            return NO_PILOT
        return self.pilot

    def _throttle_zero(self, nav: NavState) -> bool:
        """Landed and nothing asks to climb (the mode says what that is): the motors idle at
        MOT_SPIN_ARM."""
        pilot = self.pilot if self.now_us - self.pilot_us <= PILOT_INPUT_TIMEOUT_US else None
        return self.flight_mode.throttle_zero(self.nav, nav, pilot, self.touched_down)

    def _rc_input(self) -> None:
        """The flight-mode switch: a new position of channel FLTMODE_CH selects FLTMODEn."""
        channel = int(self.params.get("FLTMODE_CH"))
        if not 1 <= channel <= len(self.rc_channels):
            return
        position = self.mode_switch.update(self.rc_channels[channel - 1], self.now_us)
        if position is not None:
            self.commands.change_mode(int(self.params.get(f"FLTMODE{position + 1}")),
                                      "RC_COMMAND")

    # -- messages -------------------------------------------------------------------------------

    def text(self, severity: int, text: str) -> None:
        """A STATUSTEXT for the GCS (and the onboard log's MSG)."""
        self._texts.append((severity, text))
        if self.logger is not None:
            self.logger.message(text)

    def _mission_item_started(self, item: MissionItem) -> None:
        if self.logger is not None:
            self.logger.command_started(item, len(self.missions[0]))

    # -- VehicleApi: each call answered by its concern's module -------------------------------

    def statustexts(self) -> list[tuple[int, str]]:
        texts, self._texts = self._texts, []
        return texts

    def telemetry(self) -> Telemetry:
        return build_telemetry(self)

    def health(self) -> SensorHealth:
        return sensor_health(self)

    def prearm_inputs(self) -> PrearmInputs:
        return prearm_inputs(self)

    def arm(self, force: bool = False) -> CommandOutcome:
        return self.commands.arm(force)

    def disarm(self, force: bool = False) -> CommandOutcome:
        return self.commands.disarm(force)

    def set_mode(self, custom_mode: int) -> CommandOutcome:
        return self.commands.set_mode(custom_mode)

    def takeoff(self, altitude_m: float) -> CommandOutcome:
        return self.commands.takeoff(altitude_m)

    def land(self) -> CommandOutcome:
        return self.commands.land()

    def return_to_launch(self) -> CommandOutcome:
        return self.commands.return_to_launch()

    def reposition(self, lat_deg: float, lon_deg: float, relative_alt_m: float,
                   change_mode: bool = False) -> CommandOutcome:
        return self.commands.reposition(lat_deg, lon_deg, relative_alt_m, change_mode)

    def set_position_target_ned(self, north_m: float, east_m: float, down_m: float,
                                yaw_rad: float | None = None) -> CommandOutcome:
        return self.commands.set_position_target_ned(north_m, east_m, down_m, yaw_rad)

    def set_velocity_target_ned(self, v_north: float, v_east: float, v_down: float,
                                yaw_rad: float | None = None,
                                body: bool = False) -> CommandOutcome:
        return self.commands.set_velocity_target_ned(v_north, v_east, v_down, yaw_rad, body)

    def set_attitude_target(self, quaternion, body_rates, thrust: float) -> CommandOutcome:
        return self.commands.set_attitude_target(quaternion, body_rates, thrust)

    def condition_yaw(self, angle_deg: float, rate_dps: float, direction: int,
                      relative: bool) -> CommandOutcome:
        return self.commands.condition_yaw(angle_deg, rate_dps, direction, relative)

    def set_roi(self, lat_deg: float | None, lon_deg: float | None) -> CommandOutcome:
        return self.commands.set_roi(lat_deg, lon_deg)

    def change_speed(self, speed_mps: float, speed_type: int = 1) -> CommandOutcome:
        return self.commands.change_speed(speed_mps, speed_type)

    def manual_control(self, x: float, y: float, z: float, r: float) -> None:
        self.commands.manual_control(x, y, z, r)

    def rc_override(self, channels: tuple[int, ...]) -> None:
        self.commands.rc_override(channels)

    def set_home(self, lat_deg, lon_deg, alt_msl_m) -> CommandOutcome:
        return self.commands.set_home(lat_deg, lon_deg, alt_msl_m)

    def mission_start(self, first: int = 0) -> CommandOutcome:
        return self.commands.mission_start(first)

    def start_landing_sequence(self) -> CommandOutcome:
        return self.commands.start_landing_sequence()

    def set_mission(self, mission_type: int, items: list[MissionItem]) -> CommandOutcome:
        return self.commands.set_mission(mission_type, items)

    def mission(self, mission_type: int) -> list[MissionItem]:
        return self.commands.mission(mission_type)

    def set_mission_current(self, seq: int) -> CommandOutcome:
        return self.commands.set_mission_current(seq)

    def gcs_heartbeat(self, sysid: int, t_us: int) -> None:
        self.commands.gcs_heartbeat(sysid, t_us)

    def reboot(self) -> CommandOutcome:
        return self.commands.reboot()
