"""Closed-loop flight tests of the emulated firmware on the paper's vehicle (issue 3).

The world is the default ``WorldConfig``: the paper's dynamics with every addition (motor lag
and limits, ground, battery, drag, atmosphere, wind, disturbances), the default sensor noise,
no wind, seed 0. Figures are measured on the world's truth (``World.outputs()``, the paper's
frames: NED roll = phi, pitch = -theta, yaw = -psi) unless a test says otherwise; attitude
steps are commanded as a GCS commands them, SET_ATTITUDE_TARGET in GUIDED
(``Firmware.set_attitude_target`` with thrust 0.5, i.e. hold the altitude).

One scripted flight (takeoff, 30 s of ALT_HOLD, roll, pitch and yaw steps) is flown once per
module and its figures are shared by the tests that check them. docs/control.md ("Measured in
closed loop") lists the figures and how they were measured.
"""

from __future__ import annotations

import math
import statistics
from dataclasses import dataclass, field

import pytest

import sitl.physics.wind
from firmware_emul.control.position import PositionController, stopping_distance
from firmware_emul.firmware import Firmware
from firmware_emul.flight import Navigator, NavLimits, NavState, PilotInput
from firmware_emul.hal.board import BoardConfig
from firmware_emul.modes.alt_hold import AltHold
from firmware_emul.modes.loiter import Loiter
from firmware_emul.nav_frame import NavFrame
from firmware_emul.vehicle.modes import Mode
from sitl.frames import euler_to_quat, wrap_pi
from sitl.physics.world import WorldConfig
from sitl.simulation import InProcessSim

DT = 0.002  # one exchange of the in-process sim [s]
G = 9.81


def truth(sim: InProcessSim) -> tuple[float, float, float, float]:
    """True (roll, pitch, yaw) [rad, NED] and altitude [m, up]."""
    o = sim.world.outputs()
    return o[6], -o[7], -o[8], o[2]


def tilt_error_deg(sim: InProcessSim) -> float:
    """Estimated minus true attitude, roll and pitch combined [deg]."""
    est = sim.firmware.ahrs.estimate()
    roll, pitch, _, _ = truth(sim)
    return math.degrees(math.hypot(est.roll - roll, est.pitch - pitch))


def rms(values: list[float]) -> float:
    return math.sqrt(statistics.fmean([v * v for v in values]))


def take_off(sim: InProcessSim, altitude: float = 5.0, climb_s: float = 10.0) -> float:
    """Wait 5 s on the ground (sensors, GPS, alignment), arm in GUIDED, take off, climb for
    ``climb_s``; returns the largest true lean during the climb [deg]."""
    fw = sim.firmware
    sim.run_for(5.0)
    assert fw.set_mode(Mode.GUIDED).result == 0
    outcome = fw.arm()
    assert outcome.result == 0, outcome.reason
    assert fw.takeoff(altitude).result == 0
    worst = 0.0
    for _ in range(round(climb_s / DT)):
        sim.loop.exchange()
        roll, pitch, _, _ = truth(sim)
        worst = max(worst, abs(roll), abs(pitch))
    return math.degrees(worst)


@dataclass
class Step:
    """One attitude step's response [deg, s, %] measured on truth."""

    axis: str
    size_deg: float
    rise_s: float
    overshoot_pct: float
    steady_error_deg: float
    settle_s: float
    estimator_rms_deg: float


def fly_step(sim: InProcessSim, axis: str, size_deg: float, seconds: float = 2.5,
             settle_band: float = 0.02) -> Step:
    """Level for 1 s, then a step of ``size_deg`` about ``axis`` (roll, pitch, yaw) from
    the level attitude and the current heading, held for ``seconds``; SET_ATTITUDE_TARGET in
    GUIDED, sent at 10 Hz. Rise time 10 % -> 90 %, overshoot past the step, steady error
    over the last 0.5 s, settling into +-settle_band of the step."""
    fw = sim.firmware
    assert fw.set_mode(Mode.GUIDED).result == 0
    yaw0 = fw.ahrs.estimate().yaw
    level = euler_to_quat(0.0, 0.0, yaw0)
    for k in range(round(1.0 / DT)):
        if k % 50 == 0:
            assert fw.set_attitude_target(level, None, 0.5).result == 0
        sim.loop.exchange()
    index = ("roll", "pitch", "yaw").index(axis)
    start = truth(sim)[index]
    target = [0.0, 0.0, yaw0]
    target[index] += math.radians(size_deg)
    q = euler_to_quat(*target)
    response: list[float] = []
    errors: list[float] = []
    for k in range(round(seconds / DT)):
        if k % 50 == 0:
            assert fw.set_attitude_target(q, None, 0.5).result == 0
        sim.loop.exchange()
        value = truth(sim)[index]
        moved = wrap_pi(value - start) if axis == "yaw" else value
        response.append(math.degrees(moved))
        errors.append(tilt_error_deg(sim))
    t10 = next(i for i, v in enumerate(response) if v >= 0.1 * size_deg)
    t90 = next(i for i, v in enumerate(response) if v >= 0.9 * size_deg)
    outside = [i for i, v in enumerate(response) if abs(v - size_deg) > settle_band * size_deg]
    return Step(
        axis, size_deg, rise_s=(t90 - t10) * DT,
        overshoot_pct=max(0.0, (max(response) - size_deg) / size_deg * 100.0),
        steady_error_deg=abs(statistics.fmean(response[-round(0.5 / DT):]) - size_deg),
        settle_s=(outside[-1] + 1) * DT if outside else 0.0,
        estimator_rms_deg=rms(errors),
    )


@dataclass
class Hover:
    """ALT_HOLD hover figures over the window [m, deg]."""

    seconds: float
    altitude_dev_max: float
    altitude_dev_from_mean_max: float
    baro_drift_max: float
    firmware_altitude_dev_max: float
    lean_max_deg: float
    lean_rms_deg: float
    yaw_dev_max_deg: float
    estimator_rms_deg: float
    estimator_max_deg: float


def fly_hover(sim: InProcessSim, seconds: float) -> Hover:
    """ALT_HOLD, sticks centred (no pilot input), 2 s to settle, then ``seconds`` measured.

    ``altitude_dev_max`` is the true altitude's largest excursion from its value at the
    start of the window (``altitude_dev_from_mean_max``: from its mean over the window). The
    barometer's own drift (the world's pressure-bias random walk,
    0.2 Pa/sqrt(s) by default: about 9 cm 1-sigma over 30 s) moves the altitude the firmware
    holds and no firmware can see it; ``baro_drift_max`` is its largest excursion [m] and
    ``firmware_altitude_dev_max`` the true excursion with that drift taken out (what the
    estimator and controller are responsible for)."""
    fw = sim.firmware
    assert fw.set_mode(Mode.ALT_HOLD).result == 0
    sim.run_for(2.0)
    roll0, pitch0, yaw0, z0 = truth(sim)
    bias0 = sim.world.baro.pressure_bias_pa
    rho_g = sim.world.density * G
    dz, drift, fw_dz, lean, dyaw, errors = [], [], [], [], [], []
    for _ in range(round(seconds / DT)):
        sim.loop.exchange()
        roll, pitch, yaw, z = truth(sim)
        baro_m = (sim.world.baro.pressure_bias_pa - bias0) / rho_g  # climb it asks for
        dz.append(z - z0)
        drift.append(baro_m)
        fw_dz.append(z - z0 - baro_m)
        lean.append(math.degrees(max(abs(roll), abs(pitch))))
        dyaw.append(math.degrees(abs(wrap_pi(yaw - yaw0))))
        errors.append(tilt_error_deg(sim))
    mean_dz = statistics.fmean(dz)
    return Hover(
        seconds, max(map(abs, dz)), max(abs(d - mean_dz) for d in dz), max(map(abs, drift)),
        max(map(abs, fw_dz)), max(lean),
        rms(lean), max(dyaw), rms(errors), max(errors),
    )


@dataclass
class Flight:
    takeoff_lean_max_deg: float
    hover: Hover
    steps: dict[str, Step] = field(default_factory=dict)


@pytest.fixture(scope="module")
def flight() -> Flight:
    """The scripted flight of the module docstring (about 60 s simulated)."""
    sim = InProcessSim()
    lean = take_off(sim)
    result = Flight(lean, fly_hover(sim, 30.0))
    for axis, size in (("roll", 15.0), ("pitch", 15.0), ("yaw", 90.0)):
        result.steps[axis] = fly_step(sim, axis, size)
    print(result)
    return result


# --- the requirements ---------------------------------------------------------------


@pytest.mark.slow
def test_alt_hold_hover_holds_attitude_and_altitude(flight: Flight) -> None:
    h = flight.hover
    assert h.seconds == 30.0
    assert h.lean_max_deg <= 0.5, h
    assert h.yaw_dev_max_deg <= 0.5, h
    # the true altitude, barometer drift and all, stays within 0.1 m of where the window began
    assert h.altitude_dev_max <= 0.1, h
    # and the firmware's own part of it (the barometer's drift taken out) is smaller still
    assert h.firmware_altitude_dev_max <= 0.1, h


@pytest.mark.slow
@pytest.mark.parametrize("axis", ["roll", "pitch"])
def test_lean_step_15_deg(flight: Flight, axis: str) -> None:
    step = flight.steps[axis]
    assert step.rise_s <= 0.3, step
    assert step.overshoot_pct <= 10.0, step
    assert step.steady_error_deg <= 0.5, step


@pytest.mark.slow
def test_yaw_step_90_deg_settles_within_2_s(flight: Flight) -> None:
    step = flight.steps["yaw"]
    assert step.settle_s <= 2.0, step
    assert step.steady_error_deg <= 0.5, step


@pytest.mark.slow
def test_estimator_tracks_truth_in_hover_and_steps(flight: Flight) -> None:
    assert flight.hover.estimator_rms_deg <= 1.0, flight.hover
    for step in flight.steps.values():
        assert step.estimator_rms_deg <= 1.0, step


@pytest.mark.slow
def test_estimator_under_moderate_turbulence() -> None:
    moderate = sitl.physics.wind.turbulence_intensity("moderate")
    sim = InProcessSim(WorldConfig(turbulence_w20=moderate))
    take_off(sim)
    hover = fly_hover(sim, 10.0)
    step = fly_step(sim, "roll", 15.0, seconds=2.0)
    print(hover, step)
    assert hover.estimator_rms_deg <= 2.0, hover
    assert step.estimator_rms_deg <= 2.0, step


@pytest.mark.slow
def test_guided_takeoff_to_5_m_and_land_with_auto_disarm() -> None:
    sim = InProcessSim()
    fw = sim.firmware
    lean = take_off(sim, 5.0, climb_s=8.0)
    altitude = truth(sim)[3]
    print(f"takeoff: altitude after 8 s {altitude:.3f} m, largest lean {lean:.2f} deg")
    assert altitude == pytest.approx(5.0, abs=0.25)
    assert lean <= 5.0  # no transient at lift-off or in the climb
    assert not fw.landed and fw.arming.armed
    fw.statustexts()
    assert fw.land().result == 0
    t0 = sim.t_us
    assert sim.run_until(lambda s: not s.firmware.arming.armed, 30.0)
    landed_after = (sim.t_us - t0) * 1e-6
    print(f"land: disarmed {landed_after:.1f} s after LAND")
    assert truth(sim)[3] == pytest.approx(0.0, abs=0.05)
    assert (6, "Disarming: landed") in fw.statustexts()
    assert fw.landed and fw.motors == (0.0, 0.0, 0.0, 0.0)


def test_failed_imu_probe_blocks_arming_with_its_reason() -> None:
    fw = Firmware(board=BoardConfig(omit=frozenset({"mpu6000"})))
    probe = [text for _, text in fw.statustexts() if "probe failed" in text]
    assert probe and probe[0].startswith("IMU: probe failed")
    fw.idle(3_000_000)
    outcome = fw.arm()
    assert outcome.result != 0 and not fw.arming.armed
    texts = [text for _, text in fw.statustexts()]
    assert outcome.reason == "PreArm: Gyros not healthy", outcome
    assert "PreArm: Accels not healthy" in texts
    # the same through the in-process sim: the vehicle stays disarmed
    sim = InProcessSim(board=BoardConfig(omit=frozenset({"mpu6000"})))
    sim.run_for(3.0)
    assert sim.firmware.arm().result != 0 and not sim.loop.armed


# --- the mode logic the requirements rest on --------------------------------------------------


def _limits() -> NavLimits:
    return NavLimits(angle_max=math.radians(30.0), wpnav_speed=5.0, speed_up=2.5,
                     speed_down=1.5, wp_radius=2.0, rtl_alt=15.0, land_speed=0.5,
                     land_speed_high=1.5, land_alt_low=10.0, pilot_yaw_rate=math.pi / 2,
                     alt_leash_up=2.5, alt_leash_down=1.5, hover_thrust=22.563,
                     max_thrust=56.3, rtl_speed=5.0, rtl_alt_final=0.0, rtl_loiter_s=5.0)


def _nav(altitude: float) -> NavState:
    return NavState(0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, altitude, 0.0, False, False)


def test_alt_hold_centred_stick_holds_the_altitude_target() -> None:
    nav, alt_hold = Navigator(PositionController(), _limits(), NavFrame()), AltHold()
    nav.enter(alt_hold, _nav(5.0))
    for altitude in (5.0, 4.9, 5.08):  # the vehicle wanders: the target stays
        sp = nav.setpoint(alt_hold, _nav(altitude), PilotInput(throttle=0.5))
        assert sp.altitude == pytest.approx(5.0) and sp.climb == 0.0
    # full stick: the target climbs at PILOT_SPEED_UP, leashed to 2.5 m above the vehicle
    for _ in range(2000):
        sp = nav.setpoint(alt_hold, _nav(5.0), PilotInput(throttle=1.0))
    assert sp.climb == pytest.approx(2.5)
    assert sp.altitude == pytest.approx(7.5)


def _moving(north: float, v_north: float, t_us: int) -> NavState:
    return NavState(t_us, 0.0, 0.0, 0.0, north, 0.0, v_north, 0.0, 5.0, 0.0, True, False)


def test_loiter_holds_the_stopping_point_and_the_shaped_target_starts_from_the_vehicle() -> None:
    nav, loiter = Navigator(PositionController(), _limits(), NavFrame()), Loiter()
    forward = PilotInput(pitch=-1.0, throttle=0.5)
    nav.update_position(loiter, _moving(10.0, 5.0, 0), forward, 0.02)
    stop = stopping_distance(5.0, nav.pos_ctl.gains)
    assert nav.target_ne == pytest.approx((10.0 + stop, 0.0))  # where it can stop
    # sticks centred: the shaped target starts where the vehicle is, at its velocity, and
    # brakes toward the held point without passing it
    nav.update_position(loiter, _moving(10.1, 5.0, 20_000), PilotInput(throttle=0.5), 0.02)
    assert nav.shaped.position[0] == pytest.approx(10.1 + 5.0 * 0.02, abs=1e-3)
    assert nav.shaped.velocity[0] == pytest.approx(5.0, abs=0.01)
    farthest = 0.0
    for i in range(2, 800):
        nav.update_position(loiter, _moving(10.1, 5.0, 20_000 * i), PilotInput(throttle=0.5),
                            0.02)
        farthest = max(farthest, nav.shaped.position[0])
    assert farthest <= 10.0 + stop + 0.01
    assert nav.shaped.position[0] == pytest.approx(10.0 + stop, abs=0.02)
