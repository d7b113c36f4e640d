"""MAVSDK (the ``mavsdk`` wheel: the C++ library with its Python binding) flies the vehicle.

MAVSDK listens with ``udpin`` on the vehicle's API port (14540 + N, where instance N sends its
telemetry for an API client, DESIGN.md section 5) as a ground station and goes through what a
MAVSDK user does: discovery, health, arm, takeoff, hold, offboard attitude (MAVSDK switches to
GUIDED and streams SET_ATTITUDE_TARGET at 20 Hz), a mission uploaded and flown in AUTO, land.
MAVSDK's own command timeouts (0.5 s of wall time, 3 tries) apply to every call.
"""

from __future__ import annotations

import asyncio
import math
import time
from collections.abc import AsyncIterator
from typing import TypeVar

import pytest

from tests.interop.conftest import WAIT_S, RunningVehicle, VehicleStarter, first_that

mavsdk = pytest.importorskip("mavsdk", reason="make setup installs the interop clients")

from mavsdk.asyncio import Autopilot, ComponentType, Configuration, Mavsdk  # noqa: E402
from mavsdk.asyncio.plugins.action import ActionAsync  # noqa: E402
from mavsdk.asyncio.plugins.mission import MissionAsync  # noqa: E402
from mavsdk.asyncio.plugins.offboard import OffboardAsync  # noqa: E402
from mavsdk.asyncio.plugins.telemetry import TelemetryAsync  # noqa: E402
from mavsdk.plugins.mission import MissionItem, MissionPlan  # noqa: E402
from mavsdk.plugins.offboard import Attitude  # noqa: E402
from mavsdk.plugins.telemetry import FlightMode  # noqa: E402

pytestmark = pytest.mark.interop

TAKEOFF_ALT_M = 5.0
OFFBOARD_ROLL_DEG = 10.0
HOVER_THRUST = 0.5
"""SET_ATTITUDE_TARGET thrust that holds altitude (ArduPilot reads it as a climb rate)."""
METRES_PER_DEG_LAT = 111_320.0

T = TypeVar("T")


async def samples_for(stream: AsyncIterator[T], seconds: float) -> list[T]:
    """Every update of a subscription for ``seconds`` of wall time."""
    items: list[T] = []
    deadline = time.monotonic() + seconds
    try:
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                return items
            try:
                items.append(await asyncio.wait_for(stream.__anext__(), left))
            except asyncio.TimeoutError:
                return items
    finally:
        await stream.aclose()


async def fly(vehicle: RunningVehicle) -> None:
    config = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    async with Mavsdk(config) as sdk:
        await sdk.add_any_connection(f"udpin://127.0.0.1:{vehicle.api_port}")
        drone = await sdk.first_autopilot(timeout_s=WAIT_S)
        assert drone is not None, "MAVSDK found no autopilot"
        assert await drone.get_system_id() == vehicle.sysid
        assert await drone.autopilot_type() == Autopilot.ARDUPILOT
        action, telemetry = ActionAsync(drone), TelemetryAsync(drone)
        offboard, mission = OffboardAsync(drone), MissionAsync(drone)

        await first_that(telemetry.subscribe_health(),
                         lambda h: h.is_global_position_ok and h.is_home_position_ok
                         and h.is_armable, "health: armable with a global position and home")
        home = await first_that(telemetry.subscribe_home(),
                                lambda h: math.isfinite(h.latitude_deg), "home position")

        await action.set_takeoff_altitude(TAKEOFF_ALT_M)
        await action.arm()
        await first_that(telemetry.subscribe_armed(), bool, "armed")
        await action.takeoff()
        await first_that(telemetry.subscribe_position(),
                         lambda p: p.relative_altitude_m > TAKEOFF_ALT_M - 0.5,
                         "takeoff to 5 m")
        assert await telemetry.in_air()

        # GUIDED holds the takeoff altitude (Action.hold() asks ArduCopter for BRAKE, mode 17)
        held = await samples_for(telemetry.subscribe_position(), 1.5)
        assert len(held) >= 3
        alts = [p.relative_altitude_m for p in held]
        assert max(abs(a - TAKEOFF_ALT_M) for a in alts) < 0.6, f"altitude not held: {alts}"

        await offboard.set_attitude(Attitude(0.0, 0.0, 0.0, HOVER_THRUST))
        await offboard.start()
        await first_that(telemetry.subscribe_flight_mode(),
                         lambda m: m == FlightMode.OFFBOARD, "OFFBOARD (GUIDED) flight mode")
        await offboard.set_attitude(Attitude(OFFBOARD_ROLL_DEG, 0.0, 0.0, HOVER_THRUST))
        await first_that(telemetry.subscribe_attitude_euler(),
                         lambda e: abs(e.roll_deg - OFFBOARD_ROLL_DEG) < 1.5,
                         "offboard attitude: roll 10 deg")
        await offboard.set_attitude(Attitude(0.0, 0.0, 0.0, HOVER_THRUST))
        await first_that(telemetry.subscribe_attitude_euler(), lambda e: abs(e.roll_deg) < 1.5,
                         "offboard attitude: level again")
        # Offboard.stop() ends the 20 Hz setpoints, then asks for BRAKE.
        await offboard.stop()
        assert not await offboard.is_active()

        # MAVSDK uploads the plan as it is; ArduPilot keeps item 0 as home and flies from
        # item 1, so the plan starts with a placeholder item here.
        here = await telemetry.position()
        from_home_m = math.hypot(
            (here.latitude_deg - home.latitude_deg) * METRES_PER_DEG_LAT,
            (here.longitude_deg - home.longitude_deg) * METRES_PER_DEG_LAT
            * math.cos(math.radians(home.latitude_deg)))
        assert from_home_m < 2.0, f"drifted {from_home_m:.2f} m from home before the mission"
        north_deg = 8.0 / METRES_PER_DEG_LAT
        plan = MissionPlan([
            MissionItem(here.latitude_deg, here.longitude_deg, TAKEOFF_ALT_M,
                        is_fly_through=True),
            MissionItem(here.latitude_deg + north_deg, here.longitude_deg, TAKEOFF_ALT_M,
                        acceptance_radius_m=1.0, is_fly_through=True),
            MissionItem(here.latitude_deg, here.longitude_deg, TAKEOFF_ALT_M,
                        acceptance_radius_m=1.0, is_fly_through=True),
        ])
        await mission.set_return_to_launch_after_mission(False)
        await mission.upload_mission(plan)
        await mission.start_mission()
        await first_that(telemetry.subscribe_flight_mode(),
                         lambda m: m == FlightMode.MISSION, "MISSION (AUTO) flight mode")
        await first_that(telemetry.subscribe_position(),
                         lambda p: p.latitude_deg > here.latitude_deg + 0.8 * north_deg,
                         "mission: the waypoint 8 m north")
        await first_that(mission.subscribe_mission_progress(),
                         lambda p: p.total == 3 and p.current == 3, "mission: finished")
        # The last item counts as reached within WPNAV_RADIUS (2 m); the vehicle then holds
        # at the point. (A single position read here raced the simulated clock: it showed
        # whatever the vehicle had done in the wall time MAVSDK took to report the progress.)
        await first_that(telemetry.subscribe_position(),
                         lambda p: abs(p.latitude_deg - here.latitude_deg) * METRES_PER_DEG_LAT
                         < 1.5, "mission: back within 1.5 m of its start")

        await action.land()
        await first_that(telemetry.subscribe_armed(), lambda armed: not armed,
                         "landed and disarmed", timeout=60.0)
        final = await telemetry.position()
        assert abs(final.relative_altitude_m) < 0.5


def test_mavsdk_flight(start_vehicle: VehicleStarter, tmp_path) -> None:
    vehicle = start_vehicle(extra=("--log", str(tmp_path)))  # flight.tlog for a failure
    asyncio.run(fly(vehicle))


async def hold_after_takeoff(vehicle: RunningVehicle) -> None:
    config = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    async with Mavsdk(config) as sdk:
        await sdk.add_any_connection(f"udpin://127.0.0.1:{vehicle.api_port}")
        drone = await sdk.first_autopilot(timeout_s=WAIT_S)
        action, telemetry = ActionAsync(drone), TelemetryAsync(drone)
        await first_that(telemetry.subscribe_health(), lambda h: h.is_armable, "armable")
        await action.set_takeoff_altitude(2.0)
        await action.arm()
        await action.takeoff()
        await first_that(telemetry.subscribe_position(), lambda p: p.relative_altitude_m > 1.5,
                         "takeoff to 2 m")
        await action.hold()
        await first_that(telemetry.subscribe_flight_mode(), lambda m: m == FlightMode.HOLD,
                         "HOLD flight mode")


def test_mavsdk_hold_brake(start_vehicle: VehicleStarter) -> None:
    asyncio.run(hold_after_takeoff(start_vehicle()))


async def mission_with_speed_and_rtl(vehicle: RunningVehicle) -> None:
    """A MAVSDK mission whose items have NaN "unset" parameters: a waypoint with speed_m_s
    (MAVSDK adds DO_CHANGE_SPEED with a NaN z) and set_return_to_launch_after_mission (an RTL
    item with NaN param1-4), flown in AUTO to the landing at home."""
    config = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    async with Mavsdk(config) as sdk:
        await sdk.add_any_connection(f"udpin://127.0.0.1:{vehicle.api_port}")
        drone = await sdk.first_autopilot(timeout_s=WAIT_S)
        assert drone is not None, "MAVSDK found no autopilot"
        action, telemetry, mission = ActionAsync(drone), TelemetryAsync(drone), MissionAsync(drone)
        await first_that(telemetry.subscribe_health(), lambda h: h.is_armable, "armable")
        home = await first_that(telemetry.subscribe_home(),
                                lambda h: math.isfinite(h.latitude_deg), "home position")
        await action.set_takeoff_altitude(TAKEOFF_ALT_M)
        await action.arm()
        await action.takeoff()
        await first_that(telemetry.subscribe_position(),
                         lambda p: p.relative_altitude_m > TAKEOFF_ALT_M - 0.5, "takeoff")
        here = await telemetry.position()
        north_deg = 25.0 / METRES_PER_DEG_LAT
        # item 0 is home on ArduPilot (not flown): a placeholder, as in test_mavsdk_flight
        plan = MissionPlan([
            MissionItem(here.latitude_deg, here.longitude_deg, TAKEOFF_ALT_M,
                        is_fly_through=True),
            MissionItem(here.latitude_deg + north_deg, here.longitude_deg, TAKEOFF_ALT_M,
                        speed_m_s=2.0, acceptance_radius_m=1.0, is_fly_through=True),
        ])
        await mission.set_return_to_launch_after_mission(True)
        await mission.upload_mission(plan)  # raises MissionError on a refused item
        await mission.start_mission()
        await first_that(telemetry.subscribe_flight_mode(),
                         lambda m: m == FlightMode.MISSION, "MISSION (AUTO) flight mode")
        # on the leg north, at the mission's 2 m/s (WPNAV_SPEED is 5 m/s)
        await first_that(telemetry.subscribe_position(),
                         lambda p: p.latitude_deg > here.latitude_deg + 0.3 * north_deg,
                         "mission: 7 m north")
        speeds = [math.hypot(v.north_m_s, v.east_m_s) for v in
                  await samples_for(telemetry.subscribe_velocity_ned(), 1.0)]
        assert speeds and max(speeds) < 2.5, f"not at the mission's 2 m/s: {speeds}"
        await first_that(telemetry.subscribe_position(),
                         lambda p: p.latitude_deg > here.latitude_deg + 0.9 * north_deg,
                         "mission: the waypoint 25 m north")
        # then the RTL item: back home and landed (the vehicle disarms itself)
        await first_that(telemetry.subscribe_armed(), lambda armed: not armed,
                         "RTL: landed and disarmed", timeout=120.0)
        final = await telemetry.position()
        from_home_m = math.hypot(
            (final.latitude_deg - home.latitude_deg) * METRES_PER_DEG_LAT,
            (final.longitude_deg - home.longitude_deg) * METRES_PER_DEG_LAT
            * math.cos(math.radians(home.latitude_deg)))
        assert from_home_m < 2.0, f"landed {from_home_m:.2f} m from home"


def test_mavsdk_mission_with_speed_and_return_to_launch(start_vehicle: VehicleStarter,
                                                        tmp_path) -> None:
    vehicle = start_vehicle(extra=("--dynamics", "rigid-body", "--log", str(tmp_path)))
    asyncio.run(mission_with_speed_and_rtl(vehicle))
