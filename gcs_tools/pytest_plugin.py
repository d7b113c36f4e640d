"""pytest plugin (entry point ``pytest11: sitl``): a ``sitl_vehicle`` fixture for flight tests.

    def test_arms(sitl_vehicle):
        m = sitl_vehicle.mav                      # a pymavlink connection (TCP), heartbeat seen
        m.mav.command_long_send(sitl_vehicle.sysid, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)

    def test_guided(sitl_vehicle):
        sitl_vehicle.client.action.set_mode("GUIDED")   # gcs_tools.client on that connection

    @pytest.mark.sitl_vehicle(speedup=5, seed=3, args=["--wind", "3,270"])
    def test_windy(sitl_vehicle): ...

The fixture starts one `sitl` vehicle (physics and firmware processes) on a free instance N
(its TCP port 5760 + 10 N and link port 9002 + 10 N are free), with ``--log`` into a temporary
folder that is also its working directory (so its parameter store, ``params-instance<N>.parm``,
starts empty and goes with the folder; give paths in ``args`` absolute), waits for its READY
line and its first heartbeat, and yields a ``SitlVehicle``: the instance, system id, connection
URLs, the pymavlink connection and the gcs_tools.client Vehicle on it. Afterwards it closes the
connection and stops the vehicle (SIGTERM, then SIGKILL after 10 s). When the test failed the
log folder (``truth.csv``, ``flight.tlog``, ``sitl.out``) is kept and its path is reported;
otherwise it is removed. Marker keywords: ``speedup`` (default 1, or "max"), ``seed``
(default 0), ``args`` (more `sitl` options), ``ready_timeout`` [s] (default 60).

Nothing heavy is imported at plugin load: pymavlink only when the fixture is used.
"""

from __future__ import annotations

import shutil
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest

MARKER = "sitl_vehicle"
FIRST_INSTANCE = 20  #: instances tried: 20..254 (below 20 is left to interactive vehicles)
STOP_TIMEOUT_S = 10.0


@dataclass
class SitlVehicle:
    """A running `sitl` vehicle of the fixture.

    Attributes:
        instance: SITL instance N; sysid: MAVLink system id (1 + N).
        tcp_url: ``tcp:127.0.0.1:<5760 + 10 N>`` (any number of clients).
        udp_url: ``udpin:127.0.0.1:<14540 + N>``, where the vehicle sends (one listener).
        mav: an open pymavlink connection on tcp_url (source system 255, component 190).
        client: a gcs_tools.client.Vehicle on that connection (wall time; the vehicle's
            heartbeat seen).
        log_dir: the vehicle's --log folder.
        process: the `sitl` launcher process.
    """

    instance: int
    sysid: int
    tcp_url: str
    udp_url: str
    log_dir: Path
    process: subprocess.Popen
    mav: Any = field(default=None, repr=False)
    client: Any = field(default=None, repr=False)


def _free(instance: int) -> bool:
    """Whether the TCP port 5760 + 10 N and UDP link port 9002 + 10 N can be bound now."""
    checks = ((socket.SOCK_STREAM, 5760 + 10 * instance), (socket.SOCK_DGRAM, 9002 + 10 * instance))
    for kind, port in checks:
        if port > 65535:
            return False
        with socket.socket(socket.AF_INET, kind) as s:
            try:
                s.bind(("127.0.0.1", port))
            except OSError:
                return False
    return True


def free_instance(start: int = FIRST_INSTANCE) -> int:
    """The first instance from ``start`` whose ports are free (RuntimeError if none is)."""
    for instance in range(start, 255):
        if _free(instance):
            return instance
    raise RuntimeError(f"no free SITL instance in {start}..254")


def _stop(process: subprocess.Popen) -> None:
    if process.poll() is not None:
        return
    process.send_signal(signal.SIGTERM)
    try:
        process.wait(STOP_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        process.kill()
        process.wait()


def start_vehicle(log_dir: Path, speedup: float | str = 1, seed: int = 0,
                  args: tuple[str, ...] | list[str] = (), ready_timeout: float = 60.0,
                  first_instance: int = FIRST_INSTANCE) -> SitlVehicle:
    """Start a `sitl` vehicle on a free instance and connect to it (see the module docstring).
    RuntimeError naming the reason (and the end of its output) when it does not come up."""
    log_dir.mkdir(parents=True, exist_ok=True)
    out_path = log_dir / "sitl.out"
    instance = free_instance(first_instance)
    argv = [sys.executable, "-m", "sitl", "--instance", str(instance), "--speedup", str(speedup),
            "--seed", str(seed), "--log", str(log_dir),
            "--dataflash-dir", str(log_dir / "logs"), *args]
    with open(out_path, "w") as out:
        process = subprocess.Popen(argv, stdout=out, stderr=subprocess.STDOUT,
                                   stdin=subprocess.DEVNULL, cwd=log_dir)
    deadline = time.monotonic() + ready_timeout
    while True:
        text = out_path.read_text(errors="replace")
        if "READY " in text:
            break
        if process.poll() is not None or time.monotonic() > deadline:
            _stop(process)
            why = (f"exited with status {process.returncode}" if process.returncode
                   else f"printed no READY within {ready_timeout:g} s")
            raise RuntimeError(f"sitl instance {instance} {why}: {text[-500:]}")
        time.sleep(0.05)
    vehicle = SitlVehicle(instance, 1 + instance, f"tcp:127.0.0.1:{5760 + 10 * instance}",
                          f"udpin:127.0.0.1:{14540 + instance}", log_dir, process)
    try:
        from gcs_tools.client import NoHeartbeat, connect

        try:
            vehicle.client = connect(vehicle.tcp_url, timeout_s=ready_timeout,
                                     sysid=vehicle.sysid)
        except NoHeartbeat as exc:
            raise RuntimeError(str(exc)) from None
        vehicle.mav = vehicle.client.core.transport.master
    except BaseException:
        stop_vehicle(vehicle)
        raise
    return vehicle


def stop_vehicle(vehicle: SitlVehicle) -> None:
    """Close the connection and stop the vehicle's processes."""
    if vehicle.client is not None:
        vehicle.client.close()
        vehicle.client = vehicle.mav = None
    _stop(vehicle.process)


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line(
        "markers", f"{MARKER}(speedup=1, seed=0, args=(), ready_timeout=60): options of the "
        "sitl_vehicle fixture's vehicle")


@pytest.hookimpl(hookwrapper=True, tryfirst=True)
def pytest_runtest_makereport(item: pytest.Item, call: pytest.CallInfo) -> Iterator[None]:
    outcome = yield
    report = outcome.get_result()
    setattr(item, f"_sitl_report_{report.when}", report)


@pytest.fixture
def sitl_vehicle(request: pytest.FixtureRequest,
                 tmp_path_factory: pytest.TempPathFactory) -> Iterator[SitlVehicle]:
    """A running `sitl` vehicle on a free instance (see gcs_tools.pytest_plugin)."""
    marker = request.node.get_closest_marker(MARKER)
    options = dict(marker.kwargs) if marker else {}
    unknown = set(options) - {"speedup", "seed", "args", "ready_timeout"}
    if unknown:
        raise ValueError(f"@pytest.mark.{MARKER}: unknown option(s) {', '.join(sorted(unknown))}")
    log_dir = tmp_path_factory.mktemp("sitl_vehicle")
    vehicle = start_vehicle(log_dir, **options)
    try:
        yield vehicle
    finally:
        stop_vehicle(vehicle)
        reports = [getattr(request.node, f"_sitl_report_{when}", None)
                   for when in ("setup", "call")]
        if any(r is not None and r.failed for r in reports):
            request.node.add_report_section("teardown", "sitl_vehicle",
                                            f"vehicle logs kept in {log_dir}")
            sys.stderr.write(f"\nsitl_vehicle: logs of the failed test kept in {log_dir}\n")
        else:
            shutil.rmtree(log_dir, ignore_errors=True)
