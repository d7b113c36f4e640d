"""Failure injection from real clients: MAVSDK's failure plugin (MAV_CMD_INJECT_FAILURE) and
MAVProxy's ``param set SIM_...``, against a vehicle started as a user starts it.

MAVSDK's plugin first reads PX4's SYS_FAILURE_EN; this vehicle, like ArduPilot, has no such
parameter, and MAVSDK then sends the command anyway (its "unknown" state)."""

from __future__ import annotations

import asyncio

import pytest

from tests.interop.conftest import (
    WAIT_S,
    MavproxyConsole,
    RunningVehicle,
    VehicleStarter,
    arm_when_ready,
    first_that,
    poll_until,
)

mavsdk = pytest.importorskip("mavsdk", reason="make setup installs the interop clients")

from mavsdk.asyncio import ComponentType, Configuration, Mavsdk  # noqa: E402
from mavsdk.asyncio.plugins.action import ActionAsync  # noqa: E402
from mavsdk.asyncio.plugins.failure import (  # noqa: E402
    FailureAsync,
    FailureError,
    FailureResult,
    FailureType,
    FailureUnit,
)
from mavsdk.asyncio.plugins.param import ParamAsync  # noqa: E402
from mavsdk.asyncio.plugins.telemetry import TelemetryAsync  # noqa: E402
from mavsdk.plugins.telemetry import FlightMode  # noqa: E402

pytestmark = pytest.mark.interop

BARO_HEALTH_BIT = 0x8  # MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
SYS_STATUS_HEALTH = r"SYS_STATUS \{.*onboard_control_sensors_health : (\d+)"


async def inject_and_fly(vehicle: RunningVehicle) -> None:
    config = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    async with Mavsdk(config) as sdk:
        await sdk.add_any_connection(f"udpin://127.0.0.1:{vehicle.api_port}")
        drone = await sdk.first_autopilot(timeout_s=WAIT_S)
        assert drone is not None, "MAVSDK found no autopilot"
        action, telemetry = ActionAsync(drone), TelemetryAsync(drone)
        failure, param = FailureAsync(drone), ParamAsync(drone)
        await first_that(telemetry.subscribe_health(), lambda h: h.is_armable, "armable")

        # a failed barometer: SYS_STATUS health bit and PreArm, as ArduCopter
        await failure.inject(FailureUnit.SENSOR_BARO, FailureType.OFF, 0)
        assert await param.get_param_int("SIM_BARO_DISABLE") == 1
        await first_that(telemetry.subscribe_health(), lambda h: not h.is_armable,
                         "not armable with the barometer off")
        await failure.inject(FailureUnit.SENSOR_BARO, FailureType.OK, 0)
        await first_that(telemetry.subscribe_health(), lambda h: h.is_armable,
                         "armable again with the barometer back")

        with pytest.raises(FailureError) as refused:
            await failure.inject(FailureUnit.SENSOR_GPS, FailureType.GARBAGE, 0)
        assert refused.value.result == FailureResult.UNSUPPORTED

        # the GPS lost in flight: the EKF failsafe lands (GUIDED needs a position)
        await action.set_takeoff_altitude(4.0)
        await action.arm()
        await action.takeoff()
        await first_that(telemetry.subscribe_position(), lambda p: p.relative_altitude_m > 3.5,
                         "takeoff to 4 m")
        await failure.inject(FailureUnit.SENSOR_GPS, FailureType.OFF, 0)
        await first_that(telemetry.subscribe_flight_mode(), lambda m: m == FlightMode.LAND,
                         "LAND after the GPS failure")
        await first_that(telemetry.subscribe_armed(), lambda armed: not armed,
                         "landed and disarmed", timeout=90.0)
        await failure.inject(FailureUnit.SENSOR_GPS, FailureType.OK, 0)


def test_mavsdk_failure_plugin(start_vehicle: VehicleStarter, tmp_path) -> None:
    vehicle = start_vehicle(extra=("--log", str(tmp_path)))
    asyncio.run(inject_and_fly(vehicle))


def test_mavproxy_param_set_sim_baro_disable(start_vehicle: VehicleStarter, tmp_path) -> None:
    vehicle = start_vehicle()
    console = MavproxyConsole(f"tcp:127.0.0.1:{vehicle.tcp_port}", tmp_path)
    try:
        mavproxy_breaks_and_mends_the_barometer(console, vehicle)
    finally:
        console.close()


def mavproxy_breaks_and_mends_the_barometer(console: MavproxyConsole,
                                            vehicle: RunningVehicle) -> None:
    console.wait_for(rf"online system {vehicle.sysid}\b")
    console.wait_for(r"Received (\d+) parameters")
    mark = console.send("param show SIM_BARO_DISABLE")
    console.wait_for(r"SIM_BARO_DISABLE\s+0\.0", mark)
    poll_until(console, "status SYS_STATUS", SYS_STATUS_HEALTH,
               lambda m: bool(int(m.group(1)) & BARO_HEALTH_BIT))
    console.send("param set SIM_BARO_DISABLE 1")
    poll_until(console, "status SYS_STATUS", SYS_STATUS_HEALTH,
               lambda m: not int(m.group(1)) & BARO_HEALTH_BIT)
    mark = console.send("arm throttle")
    console.wait_for(r"PreArm: Barometer not healthy", mark)
    console.send("param set SIM_BARO_DISABLE 0")
    poll_until(console, "status SYS_STATUS", SYS_STATUS_HEALTH,
               lambda m: bool(int(m.group(1)) & BARO_HEALTH_BIT))
    mark = console.send("mode GUIDED")
    console.wait_for(r"Mode GUIDED", mark)
    arm_when_ready(console)
    assert "Failed to set" not in console.text()
