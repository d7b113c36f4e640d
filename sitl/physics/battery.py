"""Battery and power: a LiPo pack feeding four rotors and the avionics.

Electrical model (per physics step, SI units):

- Mechanical power of rotor i from momentum theory (ideal induced power in hover):
  P_i = T_i^1.5 / sqrt(2 rho A), with T_i = b w_i^2 (eq 38) and A = pi r^2, so
  P_i = b^1.5 |w_i|^3 / sqrt(2 rho A).
- Electrical power drawn by the drives: P = sum(P_i) / (figure_of_merit * drive_efficiency).
- Pack: open-circuit voltage E(soc) = cells * cell OCV (table, linearly interpolated) in
  series with the internal resistance R. Terminal voltage V = E - R (I_rot + I_av), where
  I_av is the constant avionics current and I_rot the drive current with V I_rot = P:
  R I_rot^2 - E' I_rot + P = 0 with E' = E - R I_av, whose physical (lower) root is
  I_rot = 2 P / (E' + sqrt(E'^2 - 4 R P)).
- Brown-out: if E'^2 < 4 R P the pack cannot deliver P. It then delivers its maximum power,
  I_rot = E' / (2 R) at V = E' / 2, and ``PowerState.browned_out`` is True. The sagging
  voltage, fed to ``Motors.step(voltage_ratio=V / V_full)``, lowers the rotor speed the
  commands reach, which is how the shortfall reaches the flight.
- Coulomb counting: consumed_ah += I dt / 3600; remaining = 1 - consumed / capacity, clamped
  to [0, 1]. An exhausted pack keeps its empty open-circuit voltage (the table's first row);
  consumed_ah keeps counting so it stays the integral of the current.
"""

from __future__ import annotations

import math
from bisect import bisect_right
from dataclasses import dataclass

from sitl.physics.params import QuadParams

LIPO_CELL_OCV: tuple[tuple[float, float], ...] = (
    (0.00, 3.30),
    (0.05, 3.50),
    (0.10, 3.63),
    (0.15, 3.69),
    (0.20, 3.73),
    (0.30, 3.78),
    (0.40, 3.82),
    (0.50, 3.86),
    (0.60, 3.92),
    (0.70, 3.98),
    (0.80, 4.05),
    (0.90, 4.12),
    (1.00, 4.20),
)
"""Open-circuit voltage of one LiPo cell [V] against state of charge [fraction], at rest and
room temperature: a typical curve of a hobby LiPo (4.20 V full, a flat middle near 3.8 V, a
steep knee below 10 % charge, 3.30 V empty)."""


@dataclass(frozen=True)
class BatteryParams:
    """Parameters of the pack and of the power train. Defaults: a 4S 5.0 Ah LiPo on the paper's
    2.3 kg vehicle with 12-inch propellers.

    Attributes:
        cells: LiPo cells in series [-]; default 4 (16.8 V full).
        capacity_ah: usable capacity [A h]; default 5.0.
        internal_resistance_ohm: resistance of the whole pack and wiring [ohm]; default 0.025.
        avionics_current_a: constant draw of flight controller, receiver, telemetry [A];
            default 0.5.
        rotor_radius_m: propeller radius [m] for the rotor disc area A = pi r^2; default 0.15
            (12-inch props; adjacent rotors of the paper's l = 0.2825 m arms are 0.40 m apart).
        figure_of_merit: ideal induced power / actual rotor shaft power [-]; default 0.65.
        drive_efficiency: shaft power / electrical power of motor and ESC [-]; default 0.80.
        cell_ocv_table: (state of charge, cell open-circuit voltage [V]) rows, both strictly
            increasing, charge from 0 to 1; default ``LIPO_CELL_OCV``.
    """

    cells: int = 4
    capacity_ah: float = 5.0
    internal_resistance_ohm: float = 0.025
    avionics_current_a: float = 0.5
    rotor_radius_m: float = 0.15
    figure_of_merit: float = 0.65
    drive_efficiency: float = 0.80
    cell_ocv_table: tuple[tuple[float, float], ...] = LIPO_CELL_OCV

    def __post_init__(self) -> None:
        if isinstance(self.cells, bool) or not isinstance(self.cells, int) or self.cells < 1:
            raise ValueError(f"cells must be an integer >= 1, got {self.cells!r}")
        _require(self.capacity_ah, "capacity_ah", positive=True)
        _require(self.internal_resistance_ohm, "internal_resistance_ohm", positive=False)
        _require(self.avionics_current_a, "avionics_current_a", positive=False)
        _require(self.rotor_radius_m, "rotor_radius_m", positive=True)
        for name in ("figure_of_merit", "drive_efficiency"):
            value = getattr(self, name)
            if not (math.isfinite(value) and 0.0 < value <= 1.0):
                raise ValueError(f"{name} must be in (0, 1], got {value!r}")
        table = self.cell_ocv_table
        if len(table) < 2:
            raise ValueError(f"cell_ocv_table needs at least 2 rows, got {table!r}")
        if table[0][0] != 0.0 or table[-1][0] != 1.0:
            raise ValueError(f"cell_ocv_table must span charge 0 to 1, got {table!r}")
        for (s0, v0), (s1, v1) in zip(table, table[1:]):
            if not (s1 > s0 and v1 > v0 and math.isfinite(v0) and math.isfinite(v1) and v0 > 0):
                raise ValueError(
                    f"cell_ocv_table rows must increase in charge and voltage: "
                    f"({s0}, {v0}) then ({s1}, {v1})"
                )

    @property
    def full_voltage_v(self) -> float:
        """Open-circuit voltage of the full pack [V] (16.8 for 4S)."""
        return self.cells * self.cell_ocv_table[-1][1]


def _require(value: float, name: str, positive: bool) -> None:
    ok = math.isfinite(value) and (value > 0.0 if positive else value >= 0.0)
    if not ok:
        bound = "> 0" if positive else ">= 0"
        raise ValueError(f"{name} must be finite and {bound}, got {value!r}")


@dataclass(frozen=True, slots=True)
class PowerState:
    """The pack as the power meter sees it.

    Attributes:
        voltage_v: terminal voltage [V].
        current_a: current drawn from the pack [A], >= 0.
        consumed_ah: charge drawn since full (or since the initial charge) [A h].
        remaining_fraction: state of charge [0..1].
        browned_out: True when the last step asked for more power than the pack can give.
    """

    voltage_v: float
    current_a: float
    consumed_ah: float
    remaining_fraction: float
    browned_out: bool = False


class Battery:
    """A LiPo pack driving the vehicle's four rotors (see the module docstring for the model).

    Args:
        params: pack and power-train parameters.
        quad: the vehicle (its thrust coefficient b converts rotor speed to thrust).
        remaining_fraction: initial state of charge [0..1]; default 1 (full).
    """

    def __init__(
        self,
        params: BatteryParams | None = None,
        quad: QuadParams | None = None,
        remaining_fraction: float = 1.0,
    ) -> None:
        self.params = params if params is not None else BatteryParams()
        self.quad = quad if quad is not None else QuadParams()
        p = self.params
        self._soc_points = tuple(s for s, _ in p.cell_ocv_table)
        self._pack_volts = tuple(p.cells * v for _, v in p.cell_ocv_table)
        disc_area = math.pi * p.rotor_radius_m * p.rotor_radius_m
        # P_elec = k / sqrt(rho) * sum |w_i|^3 with k = b^1.5 / (sqrt(2 A) FoM eta).
        self._power_coeff = self.quad.b**1.5 / (
            math.sqrt(2.0 * disc_area) * p.figure_of_merit * p.drive_efficiency
        )
        self._density = -1.0
        self._power_per_w3 = 0.0
        self.reset(remaining_fraction)

    def reset(self, remaining_fraction: float = 1.0) -> None:
        """Set the state of charge [0..1] and zero the consumed charge and current."""
        if not (math.isfinite(remaining_fraction) and 0.0 <= remaining_fraction <= 1.0):
            raise ValueError(f"remaining_fraction must be in [0, 1], got {remaining_fraction!r}")
        self._initial_fraction = remaining_fraction
        # The pack's state as floats; the PowerState record is built when asked for (the
        # world's per-step draw() needs none).
        self._voltage_v = self.open_circuit_voltage(remaining_fraction)
        self._current_a = 0.0
        self._consumed_ah = 0.0
        self._remaining_fraction = remaining_fraction
        self._browned_out = False
        self._state: PowerState | None = None

    @property
    def state(self) -> PowerState:
        """The pack after the last step (at rest, open-circuit, before the first)."""
        state = self._state
        if state is None:  # built once per step at most, dropped by the next draw()
            state = self._state = PowerState(self._voltage_v, self._current_a,
                                             self._consumed_ah, self._remaining_fraction,
                                             self._browned_out)
        return state

    @property
    def voltage_v(self) -> float:
        """Terminal voltage after the last step [V] (``state.voltage_v``)."""
        return self._voltage_v

    def open_circuit_voltage(self, remaining_fraction: float) -> float:
        """Pack open-circuit voltage [V] at a state of charge [0..1] (table, interpolated;
        charges outside [0, 1] read as the nearest end)."""
        soc = remaining_fraction
        if soc != soc:
            raise ValueError(f"remaining_fraction must not be NaN, got {remaining_fraction!r}")
        if soc < 0.0:
            soc = 0.0
        elif soc > 1.0:
            soc = 1.0
        points = self._soc_points
        i = bisect_right(points, soc)
        if i >= len(points):
            return self._pack_volts[-1]
        s0, s1 = points[i - 1], points[i]
        v0, v1 = self._pack_volts[i - 1], self._pack_volts[i]
        return v0 + (v1 - v0) * (soc - s0) / (s1 - s0)

    def charge_for_voltage(self, voltage_v: float) -> float:
        """The state of charge [0..1] whose open-circuit voltage is ``voltage_v`` [V] (the
        inverse of open_circuit_voltage; voltages beyond the table read as its ends)."""
        if not math.isfinite(voltage_v):
            raise ValueError(f"battery voltage must be finite, got {voltage_v!r}")
        volts = self._pack_volts
        points = self._soc_points
        if voltage_v <= volts[0]:
            return points[0]
        if voltage_v >= volts[-1]:
            return points[-1]
        i = bisect_right(volts, voltage_v)
        v0, v1 = volts[i - 1], volts[i]
        s0, s1 = points[i - 1], points[i]
        return s0 + (s1 - s0) * (voltage_v - v0) / (v1 - v0)

    def electrical_power_w(self, rotor_speeds: tuple[float, ...], density_kgm3: float) -> float:
        """Electrical power the four drives draw at these rotor speeds [W] (no avionics)."""
        if density_kgm3 != self._density:
            if not (math.isfinite(density_kgm3) and density_kgm3 > 0.0):
                raise ValueError(f"density_kgm3 must be finite and > 0, got {density_kgm3!r}")
            self._power_per_w3 = self._power_coeff / math.sqrt(density_kgm3)
            self._density = density_kgm3
        w1, w2, w3, w4 = (abs(rotor_speeds[0]), abs(rotor_speeds[1]), abs(rotor_speeds[2]),
                          abs(rotor_speeds[3]))
        cubes = w1 * w1 * w1 + w2 * w2 * w2 + w3 * w3 * w3 + w4 * w4 * w4
        if not cubes < math.inf:  # a sum of cubes >= 0: false for inf and NaN
            raise ValueError(f"rotor_speeds must be finite, got {tuple(rotor_speeds)!r}")
        return self._power_per_w3 * cubes

    def step(
        self, rotor_speeds: tuple[float, float, float, float], density_kgm3: float, dt: float
    ) -> PowerState:
        """Draw power for dt [s] at these rotor speeds [rad/s] and air density [kg/m^3]."""
        self.draw(rotor_speeds, density_kgm3, dt)
        return self.state

    def draw(
        self, rotor_speeds: tuple[float, float, float, float], density_kgm3: float, dt: float
    ) -> float:
        """``step`` without building the PowerState record (the world's call every physics
        step): draw power for dt [s] and return the terminal voltage [V] after it."""
        if not 0.0 < dt < math.inf:  # false for NaN too
            raise ValueError(f"dt must be finite and > 0 s, got {dt!r}")
        power = self.electrical_power_w(rotor_speeds, density_kgm3)
        emf = self.open_circuit_voltage(self._remaining_fraction)  # in [0, 1] by construction
        p = self.params
        resistance = p.internal_resistance_ohm
        avionics = p.avionics_current_a
        emf_av = emf - resistance * avionics
        disc = emf_av * emf_av - 4.0 * resistance * power
        browned_out = disc < 0.0 or emf_av <= 0.0
        if browned_out:
            drive_current = emf_av / (2.0 * resistance) if emf_av > 0.0 else 0.0
        else:
            drive_current = 2.0 * power / (emf_av + math.sqrt(disc))
        current = drive_current + avionics
        voltage = emf - resistance * current
        if voltage < 0.0:
            voltage = 0.0
        consumed = self._consumed_ah + current * dt / 3600.0
        remaining = self._initial_fraction - consumed / p.capacity_ah
        if remaining < 0.0:
            remaining = 0.0
        self._voltage_v = voltage
        self._current_a = current
        self._consumed_ah = consumed
        self._remaining_fraction = remaining
        self._browned_out = browned_out
        self._state = None
        return voltage
