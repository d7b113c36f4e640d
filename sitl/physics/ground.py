"""Ground contact as a velocity-level constraint (no stiff spring).

The ground is the plane z = 0 of the earth frame EF = NWU (z up). The world composer
integrates the free dynamics for one step and then calls ``GroundContact.resolve``, which
projects the state back onto the constraint:

- Airborne (z > 0, or z = 0 and moving up): the state passes through unchanged.
- Contact (z < 0, or z = 0 and not moving up): z is set to 0 (never below).
  - Vertical velocity: an impact faster than ``min_bounce_speed_mps`` reflects with the
    restitution, vz <- -e vz (a bounce: the vehicle leaves the ground); a slower one stops,
    vz <- 0 (the vehicle rests). Each bounce is e times slower than the impact before it, so a
    landing stops bouncing after finitely many bounces.
  - Support force: N = max(0, m g - T cos(phi) cos(theta)), the weight the thrust does not
    carry. When thrust carries the weight (N = 0) nothing holds the vehicle down.
  - Levelling: while resting with N > 0 the landing gear carries weight and holds the airframe
    level: roll and pitch are set to 0 and the body rates wx, wy to 0 (yaw is kept).
  - Coulomb friction: the friction impulse is at most mu times the normal impulse J, the
    larger of the support impulse N dt and the impact impulse m (vz_after - vz_before). The
    horizontal speed falls by mu J / m and stops exactly at zero, never reverses (so static
    friction holds a vehicle against horizontal forces below mu N). While static friction
    holds, the horizontal position is also held where it was at the previous step (the free
    step moved it by the pre-friction velocity; without the hold it would creep).
  - Yaw friction: the gear feet at ``yaw_friction_radius_m`` from the centre give a Coulomb
    yaw torque mu N r; the yaw rate falls by mu J r / Iz and stops exactly at zero; while it
    holds, the heading psi is held as the position is.

The hold is the only state a ``GroundContact`` keeps (``reset`` forgets it); it is applied
only when the new position is within one step's possible creep of the held one, so moving
the vehicle by hand is never undone.

``normal_force_n`` (N while resting, 0 when airborne or bouncing) is what the accelerometer
adds to the thrust when it reads the specific force.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from sitl.physics.params import QuadParams

Vec3 = tuple[float, float, float]

_CREEP_SLACK_M = 1e-9
_CREEP_SLACK_RAD = 1e-9
"""Rounding slack of the static-friction hold: how far beyond one step's possible creep
the position [m] or yaw [rad] may be and still count as held."""


@dataclass(frozen=True)
class GroundParams:
    """Ground and landing-gear parameters.

    Attributes:
        friction_coefficient: Coulomb friction coefficient mu of the gear on the ground [-];
            default 0.6 (rubber feet on grass or concrete).
        restitution: coefficient of restitution e of a bounce [-], in [0, 1); default 0.2.
        min_bounce_speed_mps: impacts slower than this stop instead of bouncing [m/s];
            default 0.3.
        yaw_friction_radius_m: distance of the gear's contact points from the vehicle's yaw
            axis [m]; the yaw friction torque is mu N r. Default 0.15.
    """

    friction_coefficient: float = 0.6
    restitution: float = 0.2
    min_bounce_speed_mps: float = 0.3
    yaw_friction_radius_m: float = 0.15

    def __post_init__(self) -> None:
        for name in ("friction_coefficient", "min_bounce_speed_mps", "yaw_friction_radius_m"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"{name} must be finite and >= 0, got {value!r}")
        if not (math.isfinite(self.restitution) and 0.0 <= self.restitution < 1.0):
            raise ValueError(f"restitution must be in [0, 1), got {self.restitution!r}")


@dataclass(frozen=True, slots=True)
class Contact:
    """The state after contact resolution.

    Attributes:
        p_ef: position [m, EF = NWU]; p_ef[2] >= 0 whenever the input was in contact.
        v_ef: velocity [m/s, EF = NWU].
        euler: (phi, theta, psi) [rad], the paper's 3-2-1 Euler angles.
        omega_b: body rates (wx, wy, wz) [rad/s, BF = FLU].
        on_ground: True when the vehicle rests on the ground after this step.
        normal_force_n: support force of the ground, along EF +z [N].
    """

    p_ef: Vec3
    v_ef: Vec3
    euler: Vec3
    omega_b: Vec3
    on_ground: bool
    normal_force_n: float


class GroundContact:
    """Resolves ground contact once per physics step (see the module docstring for the rules).

    Args:
        params: ground and gear parameters.
        quad: the vehicle; its yaw inertia Iz turns the yaw friction torque into a yaw-rate
            change.
    """

    def __init__(self, params: GroundParams | None = None, quad: QuadParams | None = None) -> None:
        self.params = params if params is not None else GroundParams()
        self.quad = quad if quad is not None else QuadParams()
        if not (math.isfinite(self.quad.Iz) and self.quad.Iz > 0.0):
            raise ValueError(f"quad.Iz must be finite and > 0, got {self.quad.Iz!r}")
        self._yaw_lever = self.params.yaw_friction_radius_m / self.quad.Iz
        self._anchor_xy: tuple[float, float] | None = None
        self._anchor_psi: float | None = None

    def reset(self) -> None:
        """Forget where static friction holds the vehicle (call after moving it by hand)."""
        self._anchor_xy = self._anchor_psi = None

    def resolve(
        self,
        p_ef: Vec3,
        v_ef: Vec3,
        euler: Vec3,
        omega_b: Vec3,
        thrust_n: float,
        mass_kg: float,
        g: float,
        dt: float,
    ) -> Contact:
        """Project the state after a free step of dt [s] onto the ground constraint.

        Args:
            p_ef: position [m, NWU]. v_ef: velocity [m/s, NWU].
            euler: (phi, theta, psi) [rad]. omega_b: (wx, wy, wz) [rad/s, FLU].
            thrust_n: total rotor thrust along BF +z [N]. mass_kg: vehicle mass [kg].
            g: gravitational acceleration [m/s^2]. dt: the step just taken [s].
        """
        try:
            z = p_ef[2]
            vz = v_ef[2]
        except (IndexError, TypeError) as exc:
            raise ValueError(f"p_ef and v_ef must be 3-vectors, got {p_ef!r}, {v_ef!r}") from exc
        if z > 0.0 or (z == 0.0 and vz > 0.0):
            self._anchor_xy = self._anchor_psi = None
            return Contact(p_ef, v_ef, euler, omega_b, False, 0.0)
        try:
            x, y, _ = p_ef
            vx, vy, _ = v_ef
            phi, theta, psi = euler
            wx, wy, wz = omega_b
        except (ValueError, TypeError) as exc:
            raise ValueError(
                f"p_ef, v_ef, euler and omega_b must be 3-vectors, got "
                f"{p_ef!r}, {v_ef!r}, {euler!r}, {omega_b!r}"
            ) from exc
        total = x + y + z + vx + vy + vz + phi + theta + psi + wx + wy + wz + thrust_n
        # Every term is finite when the sum is (one test for the common case).
        if not (math.isfinite(total) and 0.0 < mass_kg < math.inf and 0.0 < g < math.inf
                and 0.0 < dt < math.inf):
            self._check(p_ef, v_ef, euler, omega_b, thrust_n, mass_kg, g, dt)
        params = self.params
        if vz > 0.0:
            # Below the plane but already rising: restore the position only.
            self._anchor_xy = self._anchor_psi = None
            return Contact((x, y, 0.0), v_ef, euler, omega_b, False, 0.0)

        thrust_vertical = thrust_n * math.cos(phi) * math.cos(theta)
        normal = mass_kg * g - thrust_vertical
        if normal < 0.0:
            normal = 0.0
        if -vz > params.min_bounce_speed_mps:
            vz_after = -params.restitution * vz
            resting = False
        else:
            vz_after = 0.0
            resting = True
        # Normal impulse per unit mass [m/s]: the support's N dt or the impact's, the larger.
        impulse = normal * dt / mass_kg if resting else 0.0
        impact = vz_after - vz
        if impact > impulse:
            impulse = impact
        friction_dv = params.friction_coefficient * impulse

        # Static friction also holds the position: the integrator moved the vehicle by at
        # most (friction_dv dt) with the pre-friction velocity; undo that creep.
        speed = math.hypot(vx, vy)
        if speed <= friction_dv:
            vx = vy = 0.0
            anchor = self._anchor_xy
            if anchor is not None and math.hypot(x - anchor[0], y - anchor[1]) <= (
                friction_dv * dt + _CREEP_SLACK_M
            ):
                x, y = anchor
            self._anchor_xy = (x, y)
        else:
            scale = 1.0 - friction_dv / speed
            vx *= scale
            vy *= scale
            self._anchor_xy = None
        yaw_dw = friction_dv * mass_kg * self._yaw_lever
        if -yaw_dw <= wz <= yaw_dw:
            wz = 0.0
            anchor_psi = self._anchor_psi
            if anchor_psi is not None and abs(psi - anchor_psi) <= yaw_dw * dt + _CREEP_SLACK_RAD:
                psi = anchor_psi
            self._anchor_psi = psi
        else:
            wz -= yaw_dw if wz > 0.0 else -yaw_dw
            self._anchor_psi = None

        if resting and normal > 0.0:
            phi = theta = 0.0
            wx = wy = 0.0
        return Contact(
            (x, y, 0.0),
            (vx, vy, vz_after),
            (phi, theta, psi),
            (wx, wy, wz),
            resting,
            normal if resting else 0.0,
        )

    @staticmethod
    def _check(
        p_ef: Vec3,
        v_ef: Vec3,
        euler: Vec3,
        omega_b: Vec3,
        thrust_n: float,
        mass_kg: float,
        g: float,
        dt: float,
    ) -> None:
        for name, value in (("p_ef", p_ef), ("v_ef", v_ef), ("euler", euler),
                            ("omega_b", omega_b)):
            if len(value) != 3 or not all(math.isfinite(c) for c in value):
                raise ValueError(f"{name} must be 3 finite floats, got {tuple(value)!r}")
        if not math.isfinite(thrust_n):
            raise ValueError(f"thrust_n must be finite, got {thrust_n!r}")
        for name, scalar in (("mass_kg", mass_kg), ("g", g), ("dt", dt)):
            if not (math.isfinite(scalar) and scalar > 0.0):
                raise ValueError(f"{name} must be finite and > 0, got {scalar!r}")
        # Every input is finite; only a sum that overflowed brought us here. Nothing to reject.
