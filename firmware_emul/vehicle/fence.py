"""Geofence, as ArduCopter's AC_Fence: a maximum altitude, a circle around home, and the
inclusion/exclusion polygons and circles of the fence mission (mission_type 1).

Parameters: FENCE_ENABLE (0/1), FENCE_TYPE (bitmask: 1 maximum altitude, 2 circle around home,
4 polygons and circles of the fence mission), FENCE_ACTION (0 report only, 1 RTL or LAND, 2
LAND; 3-5, ArduPilot's SmartRTL and brake variants, act as 1 or 2 here), FENCE_ALT_MAX [m],
FENCE_RADIUS [m], FENCE_MARGIN [m] (a breach clears only this far inside the fence).

Positions are north/east metres from home; altitude is metres above home.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from firmware_emul.vehicle.failsafe import (
    MAV_SEVERITY_CRITICAL,
    MAV_SEVERITY_INFO,
    FailsafeAction,
    FailsafeEvent,
    resolve_action,
)
from firmware_emul.vehicle.params import ParamStore

FENCE_TYPE_ALT_MAX = 1
FENCE_TYPE_CIRCLE = 2
FENCE_TYPE_POLYGON = 4

# MAV_CMD numbers of fence mission items.
NAV_FENCE_POLYGON_VERTEX_INCLUSION = 5001
NAV_FENCE_POLYGON_VERTEX_EXCLUSION = 5002
NAV_FENCE_CIRCLE_INCLUSION = 5003
NAV_FENCE_CIRCLE_EXCLUSION = 5004
FENCE_COMMANDS = (NAV_FENCE_POLYGON_VERTEX_INCLUSION, NAV_FENCE_POLYGON_VERTEX_EXCLUSION,
                  NAV_FENCE_CIRCLE_INCLUSION, NAV_FENCE_CIRCLE_EXCLUSION)

Point = tuple[float, float]


@dataclass(frozen=True)
class FenceZone:
    """One zone of the fence mission: a polygon (vertices north/east [m]) or a circle
    (centre, radius [m]); ``inclusion`` zones must contain the vehicle, exclusion zones not."""

    inclusion: bool
    vertices: tuple[Point, ...] = ()
    centre: Point | None = None
    radius: float = 0.0

    def contains(self, p: Point) -> bool:
        if self.centre is not None:
            return math.hypot(p[0] - self.centre[0], p[1] - self.centre[1]) <= self.radius
        return point_in_polygon(p, self.vertices)


def point_in_polygon(p: Point, vertices: tuple[Point, ...]) -> bool:
    """Even-odd rule: is p inside the polygon (at least 3 vertices)?"""
    inside = False
    n = len(vertices)
    x, y = p
    for i in range(n):
        x1, y1 = vertices[i]
        x2, y2 = vertices[(i + 1) % n]
        if (y1 > y) != (y2 > y):
            cross = x1 + (y - y1) * (x2 - x1) / (y2 - y1)
            if x < cross:
                inside = not inside
    return inside


def zones_from_items(items, to_ne) -> tuple[FenceZone, ...]:
    """Fence zones from fence mission items (MissionItem: command, param1 = vertex count or
    radius, x/y in 1e7 deg); ``to_ne(lat_deg, lon_deg) -> (north, east)`` places them.

    Consecutive vertex items of one kind form one polygon of param1 vertices. Raises
    ValueError naming the item for a polygon with fewer than 3 vertices or a bad radius."""
    zones: list[FenceZone] = []
    i = 0
    items = list(items)
    while i < len(items):
        item = items[i]
        point = to_ne(item.x * 1e-7, item.y * 1e-7)
        if item.command in (NAV_FENCE_CIRCLE_INCLUSION, NAV_FENCE_CIRCLE_EXCLUSION):
            if not (math.isfinite(item.param1) and item.param1 > 0.0):
                raise ValueError(f"fence item {item.seq}: circle radius {item.param1!r}")
            zones.append(FenceZone(item.command == NAV_FENCE_CIRCLE_INCLUSION, centre=point,
                                   radius=item.param1))
            i += 1
        elif item.command in (NAV_FENCE_POLYGON_VERTEX_INCLUSION,
                              NAV_FENCE_POLYGON_VERTEX_EXCLUSION):
            count = int(item.param1) if math.isfinite(item.param1) else 0
            group = items[i:i + count]
            if count < 3 or len(group) < count or any(g.command != item.command for g in group):
                raise ValueError(f"fence item {item.seq}: a polygon needs {max(count, 3)} "
                                 f"vertices of the same kind")
            zones.append(FenceZone(item.command == NAV_FENCE_POLYGON_VERTEX_INCLUSION,
                                   vertices=tuple(to_ne(g.x * 1e-7, g.y * 1e-7) for g in group)))
            i += count
        else:
            i += 1  # return point and other non-zone items
    return tuple(zones)


@dataclass(frozen=True)
class FenceConfig:
    """The FENCE_* parameters (see the module docstring)."""

    enable: int = 0
    types: int = FENCE_TYPE_ALT_MAX | FENCE_TYPE_CIRCLE
    action: int = 1
    alt_max: float = 100.0
    radius: float = 300.0
    margin: float = 2.0

    @classmethod
    def from_params(cls, params: ParamStore) -> FenceConfig:
        return cls(int(params.get("FENCE_ENABLE")), int(params.get("FENCE_TYPE")),
                   int(params.get("FENCE_ACTION")), params.as_float("FENCE_ALT_MAX"),
                   params.as_float("FENCE_RADIUS"), params.as_float("FENCE_MARGIN"))


class Fence:
    """The breach monitor: ``check`` returns a FailsafeEvent when a breach starts (action
    RTL or LAND) and when the vehicle is back inside by the margin."""

    def __init__(self, config: FenceConfig | None = None) -> None:
        self.config = config or FenceConfig()
        #: The fence mission's zones, north/east of the EKF origin [m]; None while they
        #: cannot be placed yet (no origin).
        self.zones: tuple[FenceZone, ...] | None = ()
        self.breaches: tuple[str, ...] = ()

    @property
    def active(self) -> bool:
        return bool(self.breaches)

    def breached(self, north: float, east: float, altitude: float, margin: float = 0.0,
                 zone_point: Point | None = None) -> tuple[str, ...]:
        """Names of the fences the point is outside of (``margin`` [m] inside them counts as
        outside, for clearing with hysteresis). north/east are from home; ``zone_point`` is
        the same point in the zones' frame (default: north/east)."""
        c = self.config
        out = []
        if c.types & FENCE_TYPE_ALT_MAX and altitude > c.alt_max - margin:
            out.append("altitude")
        if c.types & FENCE_TYPE_CIRCLE and math.hypot(north, east) > c.radius - margin:
            out.append("circle")
        if c.types & FENCE_TYPE_POLYGON and self.zones:
            p = zone_point if zone_point is not None else (north, east)
            inclusions = [z for z in self.zones if z.inclusion]
            if inclusions and not any(z.contains(p) for z in inclusions):
                out.append("polygon")
            elif any(z.contains(p) for z in self.zones if not z.inclusion):
                out.append("exclusion zone")
        return tuple(out)

    def check(self, north: float, east: float, altitude: float, armed: bool, landed: bool,
              position_ok: bool, zone_point: Point | None = None) -> FailsafeEvent | None:
        """The breach state change at this position (north/east of home [m], altitude above
        home [m]; ``zone_point`` in the zones' frame), if any. Only armed and flying vehicles
        breach."""
        c = self.config
        if not c.enable or not armed or landed:
            if self.breaches:
                self.breaches = ()
                return FailsafeEvent("FENCE", False, FailsafeAction.NONE,
                                     "Fence breach cleared", MAV_SEVERITY_INFO)
            return None
        if self.breaches:
            if not self.breached(north, east, altitude, c.margin, zone_point):
                self.breaches = ()
                return FailsafeEvent("FENCE", False, FailsafeAction.NONE,
                                     "Fence breach cleared", MAV_SEVERITY_INFO)
            return None
        now = self.breached(north, east, altitude, 0.0, zone_point)
        if not now:
            return None
        self.breaches = now
        wanted = {0: FailsafeAction.NONE, 2: FailsafeAction.LAND,
                  4: FailsafeAction.LAND}.get(c.action, FailsafeAction.RTL)
        action = resolve_action(wanted, armed, landed, position_ok)
        what = {FailsafeAction.NONE: "report only", FailsafeAction.LAND: "LAND",
                FailsafeAction.RTL: "RTL", FailsafeAction.DISARM: "disarm"}[action]
        return FailsafeEvent("FENCE", True, action,
                             f"Fence breached: {', '.join(now)}; {what}", MAV_SEVERITY_CRITICAL)
