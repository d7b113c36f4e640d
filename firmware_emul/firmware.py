"""The emulated flight controller: board, drivers, estimators, mode logic, controllers, mixer,
arming and failsafes, run by the board's scheduler in simulated time.

The firmware knows the world only through its chips: each sensor frame from the physics is
fed to the register-level chip models (``hal.board``), the drivers read them over their buses
at their own rates, and the tasks below run at theirs:

| task | rate | what |
| --- | --- | --- |
| drivers | their device rates | IMU FIFO (500 Hz), baro, compass, GPS, battery monitor |
| fast_loop | SCHED_LOOP_RATE (500 Hz) | estimators, setpoint, attitude/altitude loops, mixer |
| position | 50 Hz | horizontal position controller (lean angles) |
| land_detector | 50 Hz | landed state, auto-disarm and the crash check |
| failsafes | 10 Hz | GCS, battery and sensor-link monitors |
| rc_input | 10 Hz | the flight-mode switch (FLTMODE_CH) |

``Firmware`` implements ``vehicle_api.VehicleApi`` for the MAVLink layer and
``handle(SensorFrame) -> ActuatorFrame`` for the physics link.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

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
from firmware_emul.estimation.position import PositionFilter, local_tangent_plane
from firmware_emul.flight import (
    AUTO_COMMANDS,
    DO_JUMP,
    DO_LAND_START,
    FLOWN_FRAMES,
    Navigator,
    NavLimits,
    NavState,
    PilotInput,
    Setpoint,
)
from firmware_emul.hal.board import Board, BoardConfig
from firmware_emul.hal.faults import fault_noise, fault_noise_seed
from firmware_emul.logger.onboard import (
    ARM_METHOD_CRASH,
    ARM_METHOD_DISARMDELAY,
    ARM_METHOD_LANDED,
    ARM_METHOD_MAVLINK,
    ERR_FLIGHT_MODE,
    EV_LAND_COMPLETE,
    EV_NOT_LANDED,
    OnboardLogger,
    failsafe_disarm_method,
)
from firmware_emul.logger.storage import LogStorage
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
    FailsafeAction,
    FailsafeEvent,
    GcsFailsafe,
    GcsFailsafeConfig,
    SensorFailsafeConfig,
    SensorLinkFailsafe,
)
from firmware_emul.vehicle.fence import Fence, FenceConfig, zones_from_items
from firmware_emul.vehicle.land_detector import LandDetector, LandDetectorConfig, landed_state
from firmware_emul.vehicle.modes import Mode, ModeManager, mode_info, system_status
from firmware_emul.vehicle.param_defs import default_store
from firmware_emul.vehicle.param_storage import ParamSources
from firmware_emul.vehicle.params import ParamError, ParamStore, ParamValue
from firmware_emul.vehicle.radio import ModeSwitch, RcChannelConfig, stick, throttle
from firmware_emul.vehicle.sim_params import (
    PULSE_TIME_PARAMS,
    SENSOR_PARAMS,
    groups_set_at_boot,
    physical_group,
    sensor_faults,
    sim_settings,
)
from firmware_emul.vehicle_api import (
    ACCEPTED,
    CommandOutcome,
    MissionItem,
    Result,
    SensorHealth,
    Telemetry,
)
from sitl.frames import quat_to_euler
from sitl.samples import ActuatorFrame, MagSample, SensorFrame, TruthSample

MAV_SEVERITY_CRITICAL = 2
MAV_SEVERITY_WARNING = 4
MAV_SEVERITY_NOTICE = 5
MAV_SEVERITY_INFO = 6

#: Modes whose vertical demand is a climb rate (their altitude target follows the vehicle
#: while it sits on the ground).
CLIMB_RATE_MODES = (Mode.STABILIZE, Mode.ALT_HOLD, Mode.LOITER, Mode.GUIDED_NOGPS)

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

#: A pilot input (RC override / MANUAL_CONTROL) older than this is dropped [us].
PILOT_INPUT_TIMEOUT_US = 1_000_000
#: What the mode logic reads without a pilot outside STABILIZE: centred sticks, mid throttle
#: (immutable, so one record serves every tick).
NO_PILOT = PilotInput(throttle=0.5)

EKF_FLAGS_ATTITUDE = 1 | 2 | 4  # attitude, horizontal and vertical velocity
EKF_FLAGS_POSITION = 8 | 16 | 32 | 128 | 256  # pos horiz rel/abs, vert abs, const pos, pred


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
        self._boot()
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

    def _boot(self, start_us: int = 0) -> None:
        """Power-on: build the board, probe the sensors, initialise every module."""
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
        self.fast_period_us = round(1e6 / self.params.as_float("SCHED_LOOP_RATE"))
        self._nav: Navigator | None = None  # built with the controllers
        self._apply_params()
        self.nav.item_started = self._mission_item_started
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
        self._position_lost = False
        self.last_sensor_us: int | None = None
        self.stale_frames = 0
        self.truth: TruthSample | None = None
        self.home: tuple[float, float, float] | None = None
        self.zero_msl = 0.0  # altitude above the sea where the baro altitude is 0 [m]
        self.origin: tuple[float, float, float] | None = None
        self.battery_voltage = 0.0
        self.battery_current = 0.0
        self.consumed_mah = 0.0
        self._battery_t_us: int | None = None
        self.pilot = PilotInput()
        self._pilot_us = -PILOT_INPUT_TIMEOUT_US
        self.rc_channels: tuple[int, ...] = (0,) * 8
        self.mode_switch = ModeSwitch()
        self.landed = True
        #: the land detector saw a touchdown since arming (AUTO then idles on the ground)
        self.touched_down = False
        self.missions: dict[int, list[MissionItem]] = {0: [], 1: [], 2: []}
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
                self._text(MAV_SEVERITY_CRITICAL, f"{name}: probe failed: {result.reason}")
        if self.logger is not None:
            self.logger.boot(self)

    def _logging_failed(self, text: str) -> None:
        self._text(MAV_SEVERITY_CRITICAL, text)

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
        )
        if self._nav is None:
            self._nav = Navigator(self.position_ctl, limits)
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
            self._text(MAV_SEVERITY_INFO, f"SIM: {name} {value}")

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
        update_pos = position.update_accel if self.origin is not None else None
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
            if self.modes.mode in CLIMB_RATE_MODES or self.nav.attitude_target is not None:
                # a climb-rate demand starts from where the vehicle sits
                self.nav.target_alt = nav.altitude
            return
        sp = self.nav.setpoint(self.modes.mode, nav, self._pilot_input())
        if self.nav.warnings:
            for text in self.nav.warnings:
                self._text(MAV_SEVERITY_WARNING, text)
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
        landing = mode_info(self.modes.mode).is_landing or self.nav.landing
        if landing and sp.climb is not None and sp.climb < 0.0 and abs(climb_rate) < 0.15:
            self._touchdown_s += dt
        else:
            self._touchdown_s = 0.0
        return self._touchdown_s >= TOUCHDOWN_S

    def _position_loop(self) -> None:
        if not self.arming.armed:
            return
        nav = self.nav_state(self.ahrs.estimate())
        self.nav.update_position(self.modes.mode, nav, self._pilot_input(), 0.02)

    def _land_detector(self) -> None:
        now = self.now_us
        att = self.ahrs.estimate()
        climb = self.altitude.estimate().climb_rate
        rate = math.sqrt(sum(r * r for r in att.rates))
        hover = self.airframe.hover_thrust
        status = self.land_detector.update(
            now, self.arming.armed, self.thrust_demand / hover if hover else 0.0,
            self.thrust_limited and self.thrust_demand < hover, climb, rate,
            mode_info(self.modes.mode).is_landing or self.nav.landing,
            self._throttle_zero(self.nav_state(att)),
        )
        was_landed = self.landed
        self.landed = status.landed
        if self.logger is not None and self.landed != was_landed and self.arming.armed:
            self.logger.event(EV_LAND_COMPLETE if self.landed else EV_NOT_LANDED)
        if status.disarm and self.arming.armed:
            self._disarm(f"Disarming: {status.disarm_reason}",
                         method=ARM_METHOD_LANDED if status.disarm_reason == "landed"
                         else ARM_METHOD_DISARMDELAY)
        elif self.landed and not was_landed:
            self.touched_down = True
            self._text(MAV_SEVERITY_INFO, "Landed")
        target = self.attitude_loop_target
        error = 0.0 if target is None else thrust_angle_error(target.roll, target.pitch,
                                                              att.roll, att.pitch)
        crash = self.crash_check.update(now, self.arming.armed, self.landed, self.modes.mode,
                                        error, att.accel_ned)
        if crash is not None:
            self._text(MAV_SEVERITY_EMERGENCY, crash)
            self._disarm("Disarming: crash", force=True, method=ARM_METHOD_CRASH)

    def _failsafes(self) -> None:
        if self._pulse_end_us:
            self._end_pulses()
        now = self.now_us
        armed, landed = self.arming.armed, self.landed
        pos_ok = self.position_valid
        mode = self.modes.mode
        events = [
            self.gcs_failsafe.check(now, mode, armed, landed, pos_ok),
            self.battery_failsafe.check(now, self.battery_voltage, self.consumed_mah, armed,
                                        landed, pos_ok) if self._battery_t_us is not None else None,
            self.battery_failsafe.check_empty(self.battery_voltage, self.consumed_mah)
            if self._battery_t_us is not None else None,
            self.sensor_failsafe.check(now, self.last_sensor_us, armed, landed),
            self._fence_check(armed, landed, pos_ok),
            self._pilot_check(armed, landed),
            self._position_check(armed, landed, pos_ok),
        ]
        for event in events:
            if event is not None:
                self._failsafe_event(event)

    def _fence_check(self, armed: bool, landed: bool, pos_ok: bool) -> FailsafeEvent | None:
        """The geofence: the altitude above home, the distance from home, and the fence
        mission's zones (placed from the EKF origin, which does not move with home)."""
        if self.fence.zones is None and self.missions[1] and self.origin is not None:
            self._place_fence_zones()
        nav = self.nav_state()
        home_n, home_e = self.nav.home_ne
        north, east = (nav.north - home_n, nav.east - home_e) if pos_ok else (0.0, 0.0)
        return self.fence.check(north, east, nav.altitude, armed, landed, pos_ok,
                                (nav.north, nav.east))

    def _place_fence_zones(self) -> CommandOutcome:
        """The fence mission's zones on the origin's plane (None until an origin exists)."""
        if self.origin is None:
            self.fence.zones = None
            return ACCEPTED
        lat0, lon0 = self.origin[0], self.origin[1]
        try:
            self.fence.zones = zones_from_items(
                self.missions[1], lambda lat, lon: local_tangent_plane(lat, lon, lat0, lon0))
        except ValueError as exc:
            self.fence.zones = ()
            return CommandOutcome(Result.DENIED, f"Fence: {exc}")
        return ACCEPTED

    def _position_check(self, armed: bool, landed: bool, pos_ok: bool) -> FailsafeEvent | None:
        """ArduPilot's EKF failsafe: flying in a mode that needs a position without one
        lands (LAND holds level without a position); reported once per loss."""
        needs = mode_info(self.modes.mode).requires_position
        if not (armed and not landed and needs and not pos_ok):
            if pos_ok:
                self._position_lost = False
            return None
        if self._position_lost:
            return None
        self._position_lost = True
        return FailsafeEvent("EKF", True, FailsafeAction.LAND,
                             "EKF failsafe: position lost; LAND", MAV_SEVERITY_CRITICAL)

    def _pilot_check(self, armed: bool, landed: bool) -> FailsafeEvent | None:
        """A pilot who flew in STABILIZE and whose input stopped: LAND (ArduPilot's radio
        failsafe), since STABILIZE has no throttle without a pilot."""
        lost = (armed and not landed and self.modes.mode == Mode.STABILIZE
                and self._pilot_us >= 0 and self.now_us - self._pilot_us > PILOT_INPUT_TIMEOUT_US)
        if not lost:
            return None
        return FailsafeEvent("PILOT", True, FailsafeAction.LAND,
                             "Failsafe: pilot input lost; LAND", MAV_SEVERITY_CRITICAL)

    def _failsafe_event(self, event: FailsafeEvent) -> None:
        if self.logger is not None:
            self.logger.failsafe(event.source, event.triggered)
        self._text(event.severity, event.message)
        if event.action == FailsafeAction.DISARM:
            self._disarm("Disarming: failsafe", force=True,
                         method=failsafe_disarm_method(event.source))
        elif event.mode is not None:
            self._change_mode(event.mode, f"{event.source}_FAILSAFE", ignore_checks=True)

    # -- estimates ----------------------------------------------------------------------------

    def _gps_fix(self, fix) -> None:
        if self.logger is not None:
            self.logger.gps_fix(fix)
        if fix.fix_type < 3:
            return
        if self.origin is None:
            self.origin = (fix.lat_deg, fix.lon_deg, fix.alt_msl_m)
            self.position.set_origin(fix.lat_deg, fix.lon_deg)
            self.nav.origin_latlon = (fix.lat_deg, fix.lon_deg)
            if self.home is None:
                self._set_home_here(fix, baro_zero=True)
            else:  # a home set before the first fix: place it now
                self.nav.home_ne = local_tangent_plane(self.home[0], self.home[1],
                                                       fix.lat_deg, fix.lon_deg)
            self._text(MAV_SEVERITY_INFO, "EKF3 IMU0 origin set")
        self.position.update_gps(fix)
        if self.position.usable(fix):
            self.ahrs.update_gps_velocity(fix.t_us, fix.vel_ned)

    def _set_home_here(self, fix=None, baro_zero: bool = False) -> None:
        """Home at the vehicle's position; ``baro_zero`` when the baro altitude is zero here
        (the first fix on the ground, arming), so home is also where altitudes start."""
        fix = fix or self.sensors.gps.latest()
        if fix is None or fix.fix_type < 3:
            return
        alt_up = self.altitude.estimate().altitude if self.altitude.estimate().valid else 0.0
        self.home = (fix.lat_deg, fix.lon_deg, fix.alt_msl_m - alt_up)
        if baro_zero:
            self.zero_msl = self.home[2]
        self.nav.home_msl = self.home[2]
        if self.origin is not None:
            self.nav.home_ne = local_tangent_plane(fix.lat_deg, fix.lon_deg, self.origin[0],
                                                   self.origin[1])

    def _battery_sample(self, power) -> None:
        if self._battery_t_us is not None:
            dt_h = (power.t_us - self._battery_t_us) / 3.6e9
            self.consumed_mah += power.current_a * dt_h * 1000.0
        self._battery_t_us = power.t_us
        self.battery_voltage = power.voltage_v
        self.battery_current = power.current_a

    @property
    def position_valid(self) -> bool:
        return self.origin is not None and self.position.estimate().valid

    def nav_state(self, att=None, alt=None) -> NavState:
        """The estimates in the form the mode logic reads (``att`` and ``alt``: the attitude
        and altitude estimates when the caller has them already)."""
        att = att or self.ahrs.estimate()
        pos = self.position.estimate()
        if alt is None:
            alt = self.altitude.estimate()
        valid = self.origin is not None and pos.valid
        return NavState(self.now_us, att.roll, att.pitch, att.yaw,
                        pos.north if valid else 0.0, pos.east if valid else 0.0,
                        pos.v_north if valid else 0.0, pos.v_east if valid else 0.0,
                        alt.altitude, alt.climb_rate, valid, self.landed)

    # -- pilot input ---------------------------------------------------------------------------

    def _pilot_input(self) -> PilotInput:
        if self.now_us - self._pilot_us > PILOT_INPUT_TIMEOUT_US:
            # No pilot: centred sticks; mid throttle (hold altitude) in the climb-rate modes,
            # the last throttle in STABILIZE (the pilot-loss failsafe lands it).
            if self.modes.mode == Mode.STABILIZE:
                return PilotInput(throttle=self.pilot.throttle)
            return NO_PILOT
        return self.pilot

    def _throttle_zero(self, nav: NavState) -> bool:
        """Landed and nothing asks to climb: the motors idle at MOT_SPIN_ARM."""
        mode = self.modes.mode
        if mode in (Mode.STABILIZE, Mode.ALT_HOLD, Mode.LOITER):
            pilot = self._pilot_input()
            return self.now_us - self._pilot_us > PILOT_INPUT_TIMEOUT_US or pilot.throttle < 0.05
        if mode in (Mode.GUIDED, Mode.GUIDED_NOGPS):
            if self.nav.attitude_target is not None:
                return self.nav.attitude_target[4] <= 0.0
            return not self.nav.taking_off and (self.nav.target_alt or 0.0) <= nav.altitude + 0.2
        if mode == Mode.AUTO:
            # ArduCopter's AUTO idles on the ground once landed (make_safe_ground_handling)
            # unless a takeoff item is flying; ours also flies a first waypoint from the ground
            # (ArduCopter needs a takeoff item), so only a touchdown after arming idles it.
            item = self.nav.current_item
            return (item is None or self.nav.mission_done
                    or (self.touched_down and not self.nav.taking_off))
        return True

    # -- VehicleApi: commands ------------------------------------------------------------------

    def _text(self, severity: int, text: str) -> None:
        self._texts.append((severity, text))
        if self.logger is not None:
            self.logger.message(text)

    def _mission_item_started(self, item: MissionItem) -> None:
        if self.logger is not None:
            self.logger.command_started(item, len(self.missions[0]))

    def statustexts(self) -> list[tuple[int, str]]:
        texts, self._texts = self._texts, []
        return texts

    def prearm_inputs(self) -> PrearmInputs:
        health = {s.name: s.health() for s in self.sensors.all()}
        att = self.ahrs.estimate()
        imu = self.sensors.imu.latest()
        accel = math.sqrt(sum(a * a for a in imu.accel)) if imu else 0.0
        fix = self.sensors.gps.latest()
        return PrearmInputs(
            gyro_healthy=health["IMU"].healthy, accel_healthy=health["IMU"].healthy,
            baro_healthy=health["Baro"].healthy, compass_healthy=health["Compass"].healthy,
            gps_healthy=health["GPS"].healthy, gps_fix_type=fix.fix_type if fix else 0,
            ahrs_converged=att.converged, position_valid=self.position_valid,
            roll=att.roll, pitch=att.pitch, gyro_p=att.rates[0], gyro_q=att.rates[1],
            gyro_r=att.rates[2], accel_magnitude=accel, battery_voltage=self.battery_voltage,
        )

    def arm(self, force: bool = False) -> CommandOutcome:
        if self.arming.armed:
            return ACCEPTED
        inputs = self.prearm_inputs()
        if self.altitude.reference_pa is None and not self.arming.failures(
                inputs, self.modes.mode, force):
            # Not even forced: without a first pressure there is no altitude to hold.
            reason = "Arm: waiting for the barometer"
            self._text(MAV_SEVERITY_CRITICAL, reason)
            return CommandOutcome(Result.TEMPORARILY_REJECTED, reason)
        ok, reasons = self.arming.arm(inputs, self.modes.mode, self.now_us, force)
        if not ok:
            for reason in reasons:
                self._text(MAV_SEVERITY_CRITICAL, reason)
            return CommandOutcome(Result.FAILED, reasons[0])
        self.altitude.rezero()
        self._set_home_here(baro_zero=True)
        self.landed = True
        self.touched_down = False
        self.nav.enter(self.modes.mode, self.nav_state())
        if self.logger is not None:
            self.logger.armed(force)
        self._text(MAV_SEVERITY_INFO, "Arming motors")
        return ACCEPTED

    def _disarm(self, text: str, force: bool = False,
                method: int = ARM_METHOD_MAVLINK) -> CommandOutcome:
        ok, reason = self.arming.disarm(not self.landed, force)
        if not ok:
            self._text(MAV_SEVERITY_CRITICAL, reason)
            return CommandOutcome(Result.FAILED, reason)
        self.motors = (0.0, 0.0, 0.0, 0.0)
        self.landed = True
        self._text(MAV_SEVERITY_INFO, text)
        if self.logger is not None:
            self.logger.disarmed(force, method)
        return ACCEPTED

    def disarm(self, force: bool = False) -> CommandOutcome:
        if not self.arming.armed:
            return ACCEPTED
        return self._disarm("Disarming motors", force)

    def _change_mode(self, mode: int, reason: str, ignore_checks: bool = False) -> CommandOutcome:
        previous = self.modes.mode
        ok, refusal = self.modes.request(mode, reason, self.position_valid, self.now_us,
                                         ignore_checks)
        if not ok:
            if self.logger is not None:
                self.logger.error(ERR_FLIGHT_MODE, int(mode) & 0xFF)
            self._text(MAV_SEVERITY_WARNING, refusal)
            return CommandOutcome(Result.FAILED, refusal)
        if self.modes.mode != previous and self.logger is not None:
            self.logger.mode_changed(int(self.modes.mode), reason)
        if self.modes.mode != previous or mode == Mode.AUTO:
            if self.modes.mode == Mode.AUTO:
                self.nav.mission = list(self.missions[0])
            self.nav.enter(self.modes.mode, self.nav_state())
        return ACCEPTED

    def set_mode(self, custom_mode: int) -> CommandOutcome:
        return self._change_mode(custom_mode, "GCS_COMMAND")

    def takeoff(self, altitude_m: float) -> CommandOutcome:
        if not math.isfinite(altitude_m) or altitude_m <= 0.0 or altitude_m > 1000.0:
            return CommandOutcome(Result.DENIED, f"Takeoff: bad altitude {altitude_m!r}")
        if self.modes.mode not in (Mode.GUIDED, Mode.GUIDED_NOGPS):
            return CommandOutcome(Result.FAILED, "Takeoff: mode must be GUIDED")
        if not self.arming.armed:
            return CommandOutcome(Result.FAILED, "Takeoff: not armed")
        if not self.landed:
            return CommandOutcome(Result.FAILED, "Takeoff: already flying")
        self.nav.takeoff(altitude_m, self.nav_state())
        return ACCEPTED

    def land(self) -> CommandOutcome:
        return self._change_mode(Mode.LAND, "GCS_COMMAND")

    def return_to_launch(self) -> CommandOutcome:
        return self._change_mode(Mode.RTL, "GCS_COMMAND")

    def _guided_only(self, what: str) -> CommandOutcome | None:
        if self.modes.mode != Mode.GUIDED:
            return CommandOutcome(Result.FAILED, f"{what}: mode must be GUIDED")
        if not self.position_valid:
            return CommandOutcome(Result.FAILED, f"{what}: no position estimate")
        if self.landed and not self.nav.taking_off:
            # As ArduCopter: on the ground a position target waits for a NAV_TAKEOFF.
            return CommandOutcome(Result.TEMPORARILY_REJECTED, f"{what}: take off first")
        return None

    def reposition(self, lat_deg: float, lon_deg: float, relative_alt_m: float,
                   change_mode: bool = False) -> CommandOutcome:
        for v in (lat_deg, lon_deg, relative_alt_m):
            if not math.isfinite(v):
                return CommandOutcome(Result.DENIED, "Reposition: non-finite target")
        if not (-90.0 <= lat_deg <= 90.0 and -180.0 <= lon_deg <= 180.0):
            return CommandOutcome(Result.DENIED, "Reposition: latitude/longitude out of range")
        if change_mode and self.modes.mode != Mode.GUIDED:
            # MAV_DO_REPOSITION_FLAGS_CHANGE_MODE, as ArduCopter: check that the target can be
            # flown in GUIDED, then switch to GUIDED and go there.
            if not self.position_valid:
                return CommandOutcome(Result.FAILED, "Reposition: no position estimate")
            if self.landed:
                return CommandOutcome(Result.TEMPORARILY_REJECTED, "Reposition: take off first")
            changed = self._change_mode(Mode.GUIDED, "GCS_COMMAND")
            if not changed.ok:
                return changed
        elif self.modes.mode != Mode.GUIDED:
            return CommandOutcome(Result.DENIED, "Reposition: mode must be GUIDED (or the "
                                  "change-mode flag set)")
        refusal = self._guided_only("Reposition")
        if refusal:
            return refusal
        assert self.origin is not None  # a valid position has an origin
        north, east = local_tangent_plane(lat_deg, lon_deg, self.origin[0], self.origin[1])
        self.nav.go_to(north, east, relative_alt_m, None)
        return ACCEPTED

    def set_position_target_ned(self, north_m: float, east_m: float, down_m: float,
                                yaw_rad: float | None = None) -> CommandOutcome:
        values = (north_m, east_m, down_m) + ((yaw_rad,) if yaw_rad is not None else ())
        if not all(math.isfinite(v) for v in values):
            return CommandOutcome(Result.DENIED, "Position target: non-finite value")
        refusal = self._guided_only("Position target")
        if refusal:
            return refusal
        # Altitude targets are relative to home; the local frame's origin is the EKF origin.
        self.nav.go_to(north_m, east_m, -down_m, yaw_rad)
        return ACCEPTED

    def set_velocity_target_ned(self, v_north: float, v_east: float, v_down: float,
                                yaw_rad: float | None = None,
                                body: bool = False) -> CommandOutcome:
        values = (v_north, v_east, v_down) + ((yaw_rad,) if yaw_rad is not None else ())
        if not all(math.isfinite(v) for v in values):
            return CommandOutcome(Result.DENIED, "Velocity target: non-finite value")
        refusal = self._guided_only("Velocity target")
        if refusal:
            return refusal
        if body:  # forward, right, down along the heading (MAV_FRAME_BODY_NED)
            yaw = self.ahrs.estimate().yaw
            c, s = math.cos(yaw), math.sin(yaw)
            v_north, v_east = c * v_north - s * v_east, s * v_north + c * v_east
        self.nav.set_velocity(v_north, v_east, v_down, yaw_rad, self.now_us)
        return ACCEPTED

    def condition_yaw(self, angle_deg: float, rate_dps: float, direction: int,
                      relative: bool) -> CommandOutcome:
        if not (math.isfinite(angle_deg) and 0.0 <= angle_deg <= 360.0):
            return CommandOutcome(Result.DENIED, f"Yaw: angle must be in 0..360 deg, got "
                                  f"{angle_deg!r}")
        if not math.isfinite(rate_dps):
            return CommandOutcome(Result.DENIED, f"Yaw: bad rate {rate_dps!r}")
        if self.modes.mode not in (Mode.GUIDED, Mode.AUTO):
            return CommandOutcome(Result.FAILED, "Yaw: mode must be GUIDED or AUTO")
        if not self.arming.armed or self.landed:
            return CommandOutcome(Result.FAILED, "Yaw: not flying")
        self.nav.set_fixed_yaw(angle_deg, rate_dps, direction, relative,
                               self.ahrs.estimate().yaw)
        return ACCEPTED

    def set_roi(self, lat_deg: float | None, lon_deg: float | None) -> CommandOutcome:
        if lat_deg is None or lon_deg is None:
            self.nav.set_roi(None)
            return ACCEPTED
        if not (math.isfinite(lat_deg) and math.isfinite(lon_deg) and abs(lat_deg) <= 90.0
                and abs(lon_deg) <= 180.0):
            return CommandOutcome(Result.DENIED, f"ROI: bad location {lat_deg!r}, {lon_deg!r}")
        if self.modes.mode not in (Mode.GUIDED, Mode.AUTO):
            return CommandOutcome(Result.FAILED, "ROI: mode must be GUIDED or AUTO")
        if self.origin is None:
            return CommandOutcome(Result.FAILED, "ROI: no position origin yet")
        self.nav.set_roi(local_tangent_plane(lat_deg, lon_deg, self.origin[0], self.origin[1]))
        return ACCEPTED

    def change_speed(self, speed_mps: float) -> CommandOutcome:
        if not math.isfinite(speed_mps) or speed_mps <= 0.0 or speed_mps > 50.0:
            return CommandOutcome(Result.DENIED, f"Change speed: bad speed {speed_mps!r}")
        self.nav.set_speed(speed_mps)
        return ACCEPTED

    def set_attitude_target(self, quaternion, body_rates, thrust: float) -> CommandOutcome:
        if self.modes.mode not in (Mode.GUIDED, Mode.GUIDED_NOGPS):
            return CommandOutcome(Result.FAILED, "Attitude target: mode must be GUIDED")
        if not math.isfinite(thrust) or not 0.0 <= thrust <= 1.0:
            return CommandOutcome(Result.DENIED, f"Attitude target: bad thrust {thrust!r}")
        yaw_rate = None
        if quaternion is not None:
            w, x, y, z = quaternion
            norm = math.sqrt(w * w + x * x + y * y + z * z)
            if not math.isfinite(norm) or abs(norm - 1.0) > 1e-3:
                return CommandOutcome(Result.DENIED, "Attitude target: quaternion not unit")
            roll, pitch, yaw = quat_to_euler((w, x, y, z))  # NED from the FRD -> NED quaternion
        else:
            att = self.ahrs.estimate()
            roll, pitch, yaw = att.roll, att.pitch, att.yaw
        if body_rates is not None:
            if not all(math.isfinite(r) for r in body_rates):
                return CommandOutcome(Result.DENIED, "Attitude target: non-finite rates")
            if quaternion is None:
                yaw_rate = max(-self.yaw_rate_max, min(self.yaw_rate_max, body_rates[2]))
        lim = self.nav.limits
        # ArduPilot reads thrust as a climb rate: 0.5 holds altitude.
        climb = (thrust - 0.5) * 2.0 * (lim.speed_up if thrust >= 0.5 else lim.speed_down)
        angle_max = lim.angle_max
        roll = max(-angle_max, min(angle_max, roll))
        pitch = max(-angle_max, min(angle_max, pitch))
        self.nav.set_attitude(roll, pitch, yaw, yaw_rate, climb, self.now_us)
        return ACCEPTED

    def manual_control(self, x: float, y: float, z: float, r: float) -> None:
        if self.rc_failed or not all(math.isfinite(v) for v in (x, y, z, r)):
            return  # SIM_RC_FAIL: the receiver gives no pulses
        clamp = lambda v, lo, hi: max(lo, min(hi, v))  # noqa: E731
        self.pilot = PilotInput(clamp(y, -1.0, 1.0), clamp(x, -1.0, 1.0), clamp(r, -1.0, 1.0),
                                clamp(z, 0.0, 1.0))
        self._pilot_us = self.now_us

    def rc_override(self, channels: tuple[int, ...]) -> None:
        if self.rc_failed:
            return  # SIM_RC_FAIL: the receiver gives no pulses
        chans = list(self.rc_channels)
        for i, pwm in enumerate(channels[:8]):
            if pwm == 0:
                chans[i] = 0  # released
            elif pwm != 65535 and 800 <= pwm <= 2200:  # 65535: leave as it is
                chans[i] = int(pwm)
        self.rc_channels = tuple(chans)
        roll_cfg, pitch_cfg, throttle_cfg, yaw_cfg = self.rc_config
        roll = stick(chans[0], roll_cfg) if chans[0] else 0.0
        pitch = stick(chans[1], pitch_cfg) if chans[1] else 0.0
        yaw = stick(chans[3], yaw_cfg) if chans[3] else 0.0
        # A released throttle is a centred stick (hold altitude), never "throttle 0".
        thr = throttle(chans[2], throttle_cfg) if chans[2] else 0.5
        # Pitch stick up (high PWM) is nose up: MANUAL_CONTROL x is forward.
        self.manual_control(-pitch, roll, thr, yaw)

    def _rc_input(self) -> None:
        """The flight-mode switch: a new position of channel FLTMODE_CH selects FLTMODEn."""
        channel = int(self.params.get("FLTMODE_CH"))
        if not 1 <= channel <= len(self.rc_channels):
            return
        position = self.mode_switch.update(self.rc_channels[channel - 1], self.now_us)
        if position is not None:
            self._change_mode(int(self.params.get(f"FLTMODE{position + 1}")), "RC_COMMAND")

    def set_home(self, lat_deg, lon_deg, alt_msl_m) -> CommandOutcome:
        if lat_deg is None:
            self._set_home_here()
            return ACCEPTED if self.home else CommandOutcome(Result.FAILED, "No GPS fix")
        for v in (lat_deg, lon_deg, alt_msl_m):
            if v is None or not math.isfinite(v):
                return CommandOutcome(Result.DENIED, "Set home: non-finite value")
        if not (-90.0 <= lat_deg <= 90.0 and -180.0 <= lon_deg <= 180.0):
            return CommandOutcome(Result.DENIED, "Set home: latitude/longitude out of range")
        self.home = (lat_deg, lon_deg, alt_msl_m)
        self.nav.home_msl = alt_msl_m
        if self.origin is not None:
            self.nav.home_ne = local_tangent_plane(lat_deg, lon_deg, self.origin[0],
                                                   self.origin[1])
        return ACCEPTED

    def mission_start(self, first: int = 0) -> CommandOutcome:
        if not self.missions[0]:
            return CommandOutcome(Result.FAILED, "Mission: no mission loaded")
        if first < 0 or first >= len(self.missions[0]):
            return CommandOutcome(Result.DENIED, f"Mission: no item {first}")
        self.nav.mission_index = first
        return self._change_mode(Mode.AUTO, "MISSION_START")

    def start_landing_sequence(self) -> CommandOutcome:
        for index, item in enumerate(self.missions[0]):
            if index > 0 and item.command == DO_LAND_START:
                self.nav.mission_index = index
                self.nav.mission_done = False
                # ArduCopter flies this in its AUTO_RTL mode (27); this vehicle flies it in AUTO.
                return self._change_mode(Mode.AUTO, "GCS_COMMAND")
        return CommandOutcome(Result.FAILED, "Mission: no DO_LAND_START item")

    def set_mission(self, mission_type: int, items: list[MissionItem]) -> CommandOutcome:
        if mission_type not in self.missions:
            return CommandOutcome(Result.DENIED, f"Mission type {mission_type} unknown")
        if mission_type == 0:
            for item in items:
                if item.seq > 0 and item.command in AUTO_COMMANDS and (
                        item.frame not in FLOWN_FRAMES):
                    return CommandOutcome(Result.DENIED,
                                          f"Mission: frame {item.frame} at #{item.seq} not "
                                          f"supported")
                if item.seq > 0 and item.command == DO_JUMP and not (
                        1 <= item.param1 < len(items) and item.param1 == int(item.param1)):
                    # As ArduPilot's upload check: a jump to item 0 or past the end.
                    return CommandOutcome(Result.DENIED,
                                          f"Mission: DO_JUMP at #{item.seq} to a missing item "
                                          f"{item.param1:g}")
                if item.seq > 0 and item.command not in AUTO_COMMANDS:
                    self._text(MAV_SEVERITY_WARNING,
                               f"Mission: command {item.command} at #{item.seq} not supported")
        previous = self.missions[mission_type]
        self.missions[mission_type] = list(items)
        if mission_type == 1:
            outcome = self._place_fence_zones()
            if not outcome.ok:
                self.missions[1] = previous
                self._place_fence_zones()
                return outcome
        if mission_type == 0:
            self.nav.mission = list(items)
            self.nav.mission_index = 0
            if self.modes.mode == Mode.AUTO:
                self.nav.start_mission(0, self.nav_state())
        return ACCEPTED

    def mission(self, mission_type: int) -> list[MissionItem]:
        return list(self.missions.get(mission_type, []))

    def set_mission_current(self, seq: int) -> CommandOutcome:
        if not 0 <= seq < len(self.missions[0]):
            return CommandOutcome(Result.DENIED, f"Mission: no item {seq}")
        if self.modes.mode == Mode.AUTO:
            self.nav.start_mission(seq, self.nav_state())
        else:
            self.nav.mission_index = seq
        return ACCEPTED

    def gcs_heartbeat(self, sysid: int, t_us: int) -> None:
        self.gcs_failsafe.heartbeat(sysid, max(0, min(t_us, self.now_us)))

    def reboot(self) -> CommandOutcome:
        if self.arming.armed:
            return CommandOutcome(Result.DENIED, "Reboot: disarm first")
        if self.param_sources is not None:
            sysid = self.sysid  # the instance's, kept as a restarted process would set it
            try:
                self.param_sources.apply(self.params)
            except ParamError as exc:
                return CommandOutcome(Result.FAILED, f"Reboot: {exc}")
            self.params.set("SYSID_THISMAV", sysid)
        missions = self.missions
        self._boot(start_us=self.now_us)
        self.missions = missions
        self.nav.mission = list(missions[0])
        if missions[1]:
            self.fence.zones = None  # placed again once the new origin exists
        self._text(MAV_SEVERITY_INFO, "Rebooted")
        return ACCEPTED

    # -- VehicleApi: telemetry -----------------------------------------------------------------

    def health(self) -> SensorHealth:
        h = {s.name: s.health() for s in self.sensors.all()}

        def trio(name: str) -> tuple[bool, bool, bool]:
            probe = h[name].probe
            present = probe is not None and probe.ok or name == "GPS"
            return (present, present, h[name].healthy)

        imu = trio("IMU")
        converged = self.ahrs.estimate().converged
        prearm = not self.arming.failures(self.prearm_inputs(), self.modes.mode)
        return SensorHealth(
            gyro=imu, accel=imu, mag=trio("Compass"), baro=trio("Baro"), gps=trio("GPS"),
            battery=trio("Battery"), ahrs=(True, True, converged),
            motors=(True, self.arming.armed, True), prearm_ok=prearm,
        )

    def telemetry(self) -> Telemetry:
        att = self.ahrs.estimate()
        nav = self.nav_state(att)
        alt = self.altitude.estimate()
        fix = self.sensors.gps.latest()
        origin = self.origin
        home = self.home
        lat = lon = 0.0
        # The baro is zeroed at the altitude of the first home; a home moved later (DO_SET_HOME)
        # changes the relative altitude, not the altitude above the sea.
        alt_msl = self.zero_msl + alt.altitude
        relative_alt = alt_msl - home[2] if home else alt.altitude
        if origin is not None and nav.position_valid:
            lat, lon = _offset_latlon(origin[0], origin[1], nav.north, nav.east)
        target = self.nav.target_ne
        wp_dist = math.hypot(target[0] - nav.north, target[1] - nav.east) if target else 0.0
        bearing = (math.degrees(math.atan2(target[1] - nav.east, target[0] - nav.north)) % 360.0
                   if target else 0.0)
        capacity = self.params.as_float("BATT_CAPACITY")
        remaining = (-1 if capacity <= 0 else
                     max(0, min(100, round(100.0 * (1.0 - self.consumed_mah / capacity)))))
        mode = self.modes.mode
        failsafe = (self.gcs_failsafe.active or self.battery_failsafe.active
                    or self.sensor_failsafe.active or self.fence.active or self._position_lost)
        landing = mode_info(mode).is_landing or self.nav.landing
        flags = EKF_FLAGS_ATTITUDE if att.converged else 0
        if nav.position_valid:
            flags |= EKF_FLAGS_POSITION
        pos = self.position.estimate()
        groundspeed = math.hypot(nav.v_north, nav.v_east)
        return Telemetry(
            t_us=self.now_us, armed=self.arming.armed, custom_mode=int(mode),
            system_status=system_status(True, self.landed, failsafe),
            landed_state=landed_state(self.landed, landing and self.arming.armed,
                                      self.nav.taking_off),
            roll=att.roll, pitch=att.pitch, yaw=att.yaw, rollspeed=att.rates[0],
            pitchspeed=att.rates[1], yawspeed=att.rates[2], quaternion=att.q,
            attitude_valid=att.converged,
            lat_deg=lat, lon_deg=lon, alt_msl_m=alt_msl, relative_alt_m=relative_alt,
            position_ned=(nav.north, nav.east, -alt.altitude),
            velocity_ned=(nav.v_north, nav.v_east, -alt.climb_rate),
            position_valid=nav.position_valid, heading_deg=math.degrees(att.yaw) % 360.0,
            groundspeed=groundspeed, climb_rate=alt.climb_rate,
            throttle_pct=round(100.0 * sum(self.motors) / 4.0),
            battery_voltage_v=self.battery_voltage, battery_current_a=self.battery_current,
            battery_consumed_mah=self.consumed_mah, battery_remaining_pct=remaining,
            health=self.health(), motors=self.motors, home=home, origin=origin,
            imu=self.sensors.imu.latest(), mag=self.sensors.compass.latest(),
            baro=self.sensors.baro.latest(), gps=fix,
            mission_current=self.nav.mission_index,
            wp_distance_m=wp_dist, nav_bearing_deg=bearing, target_bearing_deg=bearing,
            alt_error_m=(self.nav.target_alt or alt.altitude) - alt.altitude,
            rc_channels=self.rc_channels, ekf_flags=flags,
            estimator_variances=(pos.vel_std, pos.pos_std, 0.1, 0.05, 0.0),
            truth=self.truth, fence_enabled=bool(self.fence.config.enable),
            fence_breached=self.fence.active, mission_count=len(self.missions[0]),
            vibration=self.sensors.imu.vibration.levels(),
            accel_clipping=self.sensors.imu.vibration.clipping,
        )


def _offset_latlon(lat0: float, lon0: float, north: float, east: float) -> tuple[float, float]:
    """The point north/east [m] of (lat0, lon0) [deg] on the local tangent plane (inverse of
    estimation.position.local_tangent_plane, by two Newton steps)."""
    lat, lon = lat0, lon0
    for _ in range(2):
        n, e = local_tangent_plane(lat, lon, lat0, lon0)
        k_lat = 1.0 / 111_132.954  # deg per metre, refined by the Newton step below
        k_lon = k_lat / max(1e-6, math.cos(math.radians(lat0)))
        lat += (north - n) * k_lat
        lon += (east - e) * k_lon
    return lat, lon
