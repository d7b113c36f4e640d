"""Flight metrics of `gcs sweep` and `gcs tune`: what one flown scenario measured, from the
true state of its in-process vehicle.

A ``FlightRecorder`` is handed to gcs_tools.runner.fly as ``on_exchange``: after every lockstep
exchange (2 ms) it reads the world's true state (position, Euler angles, battery power). It
only reads, so a recorded flight is the same flight as an unrecorded one. After the flight,
``flight_metrics`` turns the recording and the steps' results into the numbers of one row of
``runs.csv``.

The reference the errors are measured against is the sequence of targets the scenario
commanded, taken from its steps as they were accepted ("legs"):

- ``takeoff = ALT``: from where the vehicle was when the command was accepted, straight up to
  ALT above the start point;
- ``goto``: from where the vehicle was when the command was accepted to the goto point;
- a leg ends at the next takeoff or goto, at ``land``, ``rtl``, ``attitude``, ``arm = false``
  or a mode other than GUIDED, or at the end of the flight. A mode change the vehicle makes by
  itself (a failsafe) is not a step, so its flight still counts against the leg.

Frames and units: positions in metres north, east and up of the vehicle's start point (the
world's ``start_position``, where home is set at arming); angles in degrees; times in
simulated seconds; energy in watt hours.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

from gcs_tools.runner import PASS, FlightResult
from gcs_tools.scenario import (
    ArmStep,
    AttitudeStep,
    GotoStep,
    LandStep,
    ModeStep,
    RtlStep,
    TakeoffStep,
)

if TYPE_CHECKING:
    from sitl.simulation import InProcessSim

ALT_REACHED_M = 0.1
"""The altitude error of a leg counts from the first sample within this of the target [m]
(the climb itself is not an error; its overshoot is)."""

SETTLED_M = 0.5
"""A leg has settled once the vehicle stays within this distance of the target [m, 3-D]."""

SERIES_PERIOD_S = 0.1
"""Time between the samples of a run's time series (the percentile bands) [s]."""

METRICS: dict[str, str] = {
    "max_lean_deg": "largest tilt of the body from level over the flight [deg]",
    "alt_error_m": f"largest |altitude - target| once within {ALT_REACHED_M:g} m of the "
                   "target altitude (the error at the leg's end if never), over the legs [m]",
    "track_error_m": "largest horizontal distance from the leg's line, over the legs [m]",
    "overshoot_m": "largest distance past a leg's target along the leg [m]",
    "settle_s": f"longest time from a leg's start until it stays within {SETTLED_M:g} m "
                "of its target [s] (NaN if a leg never settles)",
    "pos_itae": "sum over the legs of the integral of (t - leg start) * |position - target| "
                "dt [m s^2]",
    "land_north_m": "where the flight ended, north of the start point [m]",
    "land_east_m": "where the flight ended, east of the start point [m]",
    "energy_wh": "battery energy used [W h] (NaN without the battery addition)",
    "sim_s": "simulated duration of the flight [s]",
}
"""The metrics of one run, in the column order of runs.csv, with their meaning and unit."""


@dataclass(frozen=True)
class Leg:
    """One commanded target: from ``start`` (where the vehicle was when the command was
    accepted) to ``target`` [m, north/east/up], between ``start_s`` and ``end_s`` [s]."""

    start_s: float
    end_s: float
    start: tuple[float, float, float]
    target: tuple[float, float, float]


class FlightRecorder:
    """The true state after every exchange of an in-process flight (``on_exchange`` of
    gcs_tools.runner.fly): time [s], north, east, up [m] from the start point, tilt [deg];
    and the battery energy drawn [W h]. ``home`` is the world's home (to place a goto given
    as latitude and longitude)."""

    def __init__(self) -> None:
        self.t_s: list[float] = []
        self.north_m: list[float] = []
        self.east_m: list[float] = []
        self.up_m: list[float] = []
        self.lean_deg: list[float] = []
        self.energy_wh = 0.0
        self.has_battery = False
        self.home: tuple[float, float, float] | None = None
        self._origin: tuple[float, float, float] = (0.0, 0.0, 0.0)
        self._last_t_s = 0.0

    def __call__(self, sim: InProcessSim) -> None:
        world = sim.world
        if self.home is None:
            home = world.config.home
            self.home = (home.lat_deg, home.lon_deg, home.alt_msl_m)
            self._origin = world.config.start_position
        x, y, z, _, _, _, phi, theta = world.outputs()[:8]
        t = sim.t_us / 1e6
        self.t_s.append(t)
        self.north_m.append(x - self._origin[0])
        self.east_m.append(self._origin[1] - y)
        self.up_m.append(z - self._origin[2])
        cos_lean = max(-1.0, min(1.0, math.cos(phi) * math.cos(theta)))
        self.lean_deg.append(math.degrees(math.acos(cos_lean)))
        power = world.power
        if power is not None:
            self.has_battery = True
            self.energy_wh += power.voltage_v * power.current_a * (t - self._last_t_s) / 3600.0
        self._last_t_s = t

    def position_at(self, t_s: float) -> tuple[float, float, float]:
        """The recorded position at the first sample at or after ``t_s`` (the last one if
        the flight ended before)."""
        i = _first_at(self.t_s, t_s)
        return (self.north_m[i], self.east_m[i], self.up_m[i])

    def goto_point(self, step: GotoStep) -> tuple[float, float, float]:
        """A goto step's target [m, north/east/up of the start point]."""
        if step.north_m is not None and step.east_m is not None:
            return (step.north_m, step.east_m, step.alt_m)
        from sitl.geodesy import Home, geodetic_to_nwu

        assert self.home is not None and step.lat_deg is not None and step.lon_deg is not None
        home = Home(*self.home)
        x, y, _ = geodetic_to_nwu(home, step.lat_deg, step.lon_deg, home.alt_msl_m)
        return (x - self._origin[0], self._origin[1] - y, step.alt_m)


def _first_at(times: list[float], t_s: float) -> int:
    """Index of the first time >= t_s (binary search; the last index if none)."""
    lo, hi = 0, len(times)
    while lo < hi:
        mid = (lo + hi) // 2
        if times[mid] < t_s - 1e-9:
            lo = mid + 1
        else:
            hi = mid
    return min(lo, len(times) - 1)


def legs_of(flight: FlightResult, recording: FlightRecorder) -> list[Leg]:
    """The commanded legs of a flight (see the module docstring)."""
    legs: list[Leg] = []
    open_leg: tuple[float, tuple[float, float, float], tuple[float, float, float]] | None = None

    def close(at_s: float) -> None:
        nonlocal open_leg
        if open_leg is not None and at_s > open_leg[0]:
            legs.append(Leg(open_leg[0], at_s, open_leg[1], open_leg[2]))
        open_leg = None

    if not recording.t_s:
        return legs
    for r in flight.results:
        step = r.step
        if isinstance(step, AttitudeStep):
            close(r.start_s)
            continue
        if r.outcome != PASS:
            continue
        if isinstance(step, TakeoffStep | GotoStep):
            close(r.end_s)
            start = recording.position_at(r.end_s)
            if isinstance(step, TakeoffStep):
                target = (start[0], start[1], step.alt_m)
            else:
                target = recording.goto_point(step)
            open_leg = (r.end_s, start, target)
        elif (isinstance(step, LandStep | RtlStep)
              or isinstance(step, ArmStep) and not step.arm
              or isinstance(step, ModeStep) and step.mode != "GUIDED"):
            close(r.end_s)
    close(recording.t_s[-1])
    return legs


def _track_distance(p: tuple[float, float, float], leg: Leg) -> tuple[float, float]:
    """(horizontal distance from the leg's line segment, 3-D distance past its target along
    the leg) of position p [m]."""
    sx, sy, sz = leg.start
    tx, ty, tz = leg.target
    dx, dy = tx - sx, ty - sy
    length2 = dx * dx + dy * dy
    s = 0.0 if length2 == 0.0 else max(0.0, min(1.0, ((p[0] - sx) * dx + (p[1] - sy) * dy)
                                                / length2))
    track = math.hypot(p[0] - (sx + s * dx), p[1] - (sy + s * dy))
    lx, ly, lz = tx - sx, ty - sy, tz - sz
    length = math.sqrt(lx * lx + ly * ly + lz * lz)
    past = 0.0
    if length > 0.0:
        past = max(0.0, ((p[0] - tx) * lx + (p[1] - ty) * ly + (p[2] - tz) * lz) / length)
    return track, past


def flight_metrics(flight: FlightResult, recording: FlightRecorder) -> dict[str, float]:
    """The METRICS of a flight (NaN where the flight has nothing to measure: no leg, no
    battery)."""
    rec = recording
    legs = legs_of(flight, rec)
    alt_error = track_error = overshoot = settle = itae = math.nan
    if legs:
        alt_error = track_error = overshoot = settle = itae = 0.0
    for leg in legs:
        i0, i1 = _first_at(rec.t_s, leg.start_s), _first_at(rec.t_s, leg.end_s)
        reached = False
        settled_at = leg.start_s
        previous_t = leg.start_s
        for i in range(i0, i1 + 1):
            t = rec.t_s[i]
            p = (rec.north_m[i], rec.east_m[i], rec.up_m[i])
            e_alt = abs(p[2] - leg.target[2])
            reached = reached or e_alt <= ALT_REACHED_M
            if reached:
                alt_error = max(alt_error, e_alt)
            track, past = _track_distance(p, leg)
            track_error = max(track_error, track)
            overshoot = max(overshoot, past)
            distance = math.dist(p, leg.target)
            if distance > SETTLED_M:
                settled_at = math.inf if i == i1 else t
            itae += (t - leg.start_s) * distance * (t - previous_t)
            previous_t = t
        if not reached:
            alt_error = max(alt_error, e_alt)  # never got there: the error it ended with
        settle = max(settle, settled_at - leg.start_s)
    if legs and math.isinf(settle):
        settle = math.nan
    return {
        "max_lean_deg": max(rec.lean_deg, default=math.nan),
        "alt_error_m": alt_error,
        "track_error_m": track_error,
        "overshoot_m": overshoot,
        "settle_s": settle,
        "pos_itae": itae,
        "land_north_m": rec.north_m[-1] if rec.north_m else math.nan,
        "land_east_m": rec.east_m[-1] if rec.east_m else math.nan,
        "energy_wh": rec.energy_wh if rec.has_battery else math.nan,
        "sim_s": flight.sim_s,
    }


SERIES_COLUMNS = ("t_s", "alt_m", "lean_deg", "track_m")
"""The time series of a run (the percentile bands): time [s], altitude above the start point
[m], tilt [deg], horizontal distance from the current leg's line [m] (NaN outside legs)."""


def flight_series(flight: FlightResult, recording: FlightRecorder
                  ) -> tuple[tuple[float, ...], ...]:
    """One row per SERIES_PERIOD_S of simulated time, the columns SERIES_COLUMNS."""
    rec = recording
    legs = legs_of(flight, rec)
    rows: list[tuple[float, ...]] = []
    if not rec.t_s:
        return ()
    step = 0
    leg_index = 0
    while True:
        t = round(step * SERIES_PERIOD_S, 6)
        if t > rec.t_s[-1] + 1e-9:
            break
        i = _first_at(rec.t_s, t)
        p = (rec.north_m[i], rec.east_m[i], rec.up_m[i])
        while leg_index < len(legs) and legs[leg_index].end_s < t:
            leg_index += 1
        track = math.nan
        if leg_index < len(legs) and legs[leg_index].start_s <= t:
            track = _track_distance(p, legs[leg_index])[0]
        rows.append((t, p[2], rec.lean_deg[i], track))
        step += 1
    return tuple(rows)
