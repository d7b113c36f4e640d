"""MAVLink benchmark: command latency, stream rates, and what MAVLink costs the real-time factor.

Run with the project's interpreter, from the repository root:

    .venv/bin/python bench/mavlink.py [--commands N] [--rate-seconds S] [--rtf-seconds S]

Every figure comes from the full stack as a user starts it (``sitl``: physics and firmware
processes) on a free SITL instance (60 and up), driven by a pymavlink ground station:

(a) command-to-ACK latency at ``--speedup 1``: N COMMAND_LONG REQUEST_MESSAGE(AUTOPILOT_VERSION)
    round trips, one at a time, over TCP and over UDP; wall time from the send to the
    COMMAND_ACK, p50 / p99 / max; target p99 < 10 ms;
(b) achieved against requested stream rates: SET_MESSAGE_INTERVAL for a set of messages, then
    every message counted over S seconds of simulated time (the vehicle's own clock,
    ATTITUDE.time_boot_ms), at ``--speedup max`` (rates in simulated time do not depend on the
    speed-up); target within 2 %;
(c) the real-time factor (simulated seconds per wall second) of the full stack at
    ``--speedup max`` for S simulated seconds, from READY to exit: with no ground station, and
    with one on UDP (as QGroundControl) that asks for every stream group at 10 Hz
    (REQUEST_DATA_STREAM ALL) and reads every datagram (unparsed, to keep its own CPU use out
    of the figure).

The machine is shared: (c) is the best of ``--repeats`` runs of each case.
"""

from __future__ import annotations

import argparse
import os
import socket
import statistics
import subprocess
import sys
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parent.parent
if str(REPO_ROOT) not in sys.path:  # run as a script from a checkout: import the tree's sitl
    sys.path.insert(0, str(REPO_ROOT))

os.environ["MAVLINK20"] = "1"
from pymavlink import mavutil  # noqa: E402

ML = mavutil.mavlink
INSTANCE_FIRST = 60
INSTANCE_LAST = 120
READY_TIMEOUT_S = 60.0
LATENCY_TARGET_P99_S = 0.010
RATE_TOLERANCE = 0.02
GCS_STREAM_HZ = 10

# (message id, name, requested rate [Hz]) for (b)
REQUESTED_RATES: tuple[tuple[int, str, float], ...] = (
    (ML.MAVLINK_MSG_ID_ATTITUDE, "ATTITUDE", 50.0),
    (ML.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, "GLOBAL_POSITION_INT", 10.0),
    (ML.MAVLINK_MSG_ID_VFR_HUD, "VFR_HUD", 4.0),
    (ML.MAVLINK_MSG_ID_SYS_STATUS, "SYS_STATUS", 2.0),
    (ML.MAVLINK_MSG_ID_BATTERY_STATUS, "BATTERY_STATUS", 1.0),
    (ML.MAVLINK_MSG_ID_HOME_POSITION, "HOME_POSITION", 0.5),
)


@dataclass
class Vehicle:
    """A started ``sitl``: its instance, system id, TCP port, extra UDP out port, process."""

    instance: int
    sysid: int
    tcp_port: int
    out_port: int
    process: subprocess.Popen
    ready_at: float  # time.monotonic() of the READY line


def _free(kind: int, port: int) -> bool:
    with socket.socket(socket.AF_INET, kind) as s:
        try:
            s.bind(("127.0.0.1", port))
        except OSError:
            return False
    return True


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start_vehicle(speedup: str, duration_s: float | None = None) -> Vehicle:
    """``sitl --instance N --speedup X [--duration S] --out udp:127.0.0.1:P`` on a free N."""
    for instance in range(INSTANCE_FIRST, INSTANCE_LAST + 1):
        if not (_free(socket.SOCK_STREAM, 5760 + 10 * instance)
                and _free(socket.SOCK_DGRAM, 9002 + 10 * instance)
                and _free(socket.SOCK_DGRAM, 14540 + instance)):
            continue
        out_port = _free_udp_port()
        argv = [sys.executable, "-m", "sitl", "--instance", str(instance), "--speedup", speedup,
                "--out", f"udp:127.0.0.1:{out_port}"]
        if duration_s is not None:
            argv += ["--duration", str(duration_s)]
        process = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                                   text=True, cwd=REPO_ROOT)
        line = process.stdout.readline()
        ready_at = time.monotonic()
        if not line.startswith("READY "):
            process.wait()
            continue
        fields = dict(item.split("=", 1) for item in line.split()[1:])
        return Vehicle(instance, int(fields["sysid"]), int(fields["tcp"].rsplit(":", 1)[1]),
                       out_port, process, ready_at)
    raise RuntimeError(f"no free SITL instance in {INSTANCE_FIRST}..{INSTANCE_LAST}")


def stop_vehicle(vehicle: Vehicle) -> None:
    if vehicle.process.poll() is None:
        vehicle.process.terminate()
        try:
            vehicle.process.wait(10)
        except subprocess.TimeoutExpired:
            vehicle.process.kill()
            vehicle.process.wait()


def connect(address: str, sysid: int):
    """A pymavlink ground station (255/190) that has heard the vehicle's heartbeat."""
    conn = mavutil.mavlink_connection(address, source_system=255, source_component=190,
                                      autoreconnect=False)
    if conn.wait_heartbeat(timeout=10) is None:
        raise RuntimeError(f"no heartbeat on {address}")
    conn.target_system, conn.target_component = sysid, 1
    return conn


def percentile(values: Sequence[float], q: float) -> float:
    """The q-quantile (0..1) of ``values`` by linear interpolation."""
    ordered = sorted(values)
    position = q * (len(ordered) - 1)
    low = int(position)
    high = min(low + 1, len(ordered) - 1)
    return ordered[low] + (ordered[high] - ordered[low]) * (position - low)


def command_latencies(conn, sysid: int, count: int) -> list[float]:
    """Wall seconds from each COMMAND_LONG REQUEST_MESSAGE(148) to its COMMAND_ACK."""
    latencies: list[float] = []
    for _ in range(count):
        t0 = time.perf_counter()
        conn.mav.command_long_send(sysid, 1, ML.MAV_CMD_REQUEST_MESSAGE, 0,
                                   ML.MAVLINK_MSG_ID_AUTOPILOT_VERSION, 0, 0, 0, 0, 0, 0)
        while True:
            ack = conn.recv_match(type="COMMAND_ACK", blocking=True, timeout=2.0)
            if ack is None:
                raise RuntimeError("a REQUEST_MESSAGE got no COMMAND_ACK within 2 s")
            if ack.command == ML.MAV_CMD_REQUEST_MESSAGE:
                break
        latencies.append(time.perf_counter() - t0)
    return latencies


def bench_latency(count: int) -> dict[str, list[float]]:
    vehicle = start_vehicle("1")
    try:
        results = {}
        for name, address in (("TCP", f"tcp:127.0.0.1:{vehicle.tcp_port}"),
                              ("UDP", f"udpin:127.0.0.1:{vehicle.out_port}")):
            conn = connect(address, vehicle.sysid)
            command_latencies(conn, vehicle.sysid, 10)  # warm-up
            results[name] = command_latencies(conn, vehicle.sysid, count)
            conn.close()
        return results
    finally:
        stop_vehicle(vehicle)


def bench_rates(seconds: float) -> dict[str, tuple[int, float]]:
    """Per message of REQUESTED_RATES, after SET_MESSAGE_INTERVAL on UDP at --speedup max:
    (messages counted, achieved rate [Hz of simulated time]). The rate is (n - 1) intervals
    over the simulated time from the first to the last arrival (a message's own time_boot_ms
    where it has one, else the latest ATTITUDE's), so a slow stream is not off by one message
    in a window."""
    vehicle = start_vehicle("max")
    try:
        conn = connect(f"udpin:127.0.0.1:{vehicle.out_port}", vehicle.sysid)
        for message_id, _name, rate_hz in REQUESTED_RATES:
            conn.mav.command_long_send(vehicle.sysid, 1, ML.MAV_CMD_SET_MESSAGE_INTERVAL, 0,
                                       message_id, 1e6 / rate_hz, 0, 0, 0, 0, 0)
            ack = conn.recv_match(type="COMMAND_ACK", blocking=True, timeout=2.0)
            if ack is None or ack.result != ML.MAV_RESULT_ACCEPTED:
                raise RuntimeError(f"SET_MESSAGE_INTERVAL {message_id}: {ack}")
        # let the new intervals take over for 1 s, then count S seconds of simulated time
        first = conn.recv_match(type="ATTITUDE", blocking=True, timeout=5.0)
        start_ms = first.time_boot_ms + 1000
        end_ms = start_ms + seconds * 1000.0
        now_ms = first.time_boot_ms
        arrivals: dict[str, list[float]] = {name: [] for _id, name, _rate in REQUESTED_RATES}
        while now_ms < end_ms:
            message = conn.recv_match(blocking=True, timeout=5.0)
            if message is None:
                raise RuntimeError("the vehicle went silent while counting")
            name = message.get_type()
            if name == "ATTITUDE":
                now_ms = message.time_boot_ms
            if name in arrivals and start_ms <= now_ms < end_ms:
                arrivals[name].append(getattr(message, "time_boot_ms", now_ms))
        conn.close()
    finally:
        stop_vehicle(vehicle)
    results = {}
    for name, times in arrivals.items():
        span_s = (times[-1] - times[0]) / 1000.0 if len(times) > 1 else 0.0
        results[name] = (len(times), (len(times) - 1) / span_s if span_s > 0 else 0.0)
    return results


def _drain(sock: socket.socket, stop: threading.Event, received: list[int]) -> None:
    """Read every datagram (one MAVLink frame each) without parsing it, so the ground
    station's own CPU use stays small beside the vehicle's on a 2-core machine."""
    sock.settimeout(0.2)
    while not stop.is_set():
        try:
            sock.recv(65535)
        except TimeoutError:
            continue
        except OSError:
            return
        received[0] += 1


def run_rtf(seconds: float, with_gcs: bool) -> tuple[float, int]:
    """(real-time factor, messages the GCS received) of one run of ``seconds`` simulated."""
    vehicle = start_vehicle("max", duration_s=seconds)
    stop = threading.Event()
    received = [0]
    reader = None
    conn = None
    try:
        if with_gcs:
            conn = connect(f"udpin:127.0.0.1:{vehicle.out_port}", vehicle.sysid)
            conn.mav.request_data_stream_send(vehicle.sysid, 1, ML.MAV_DATA_STREAM_ALL,
                                              GCS_STREAM_HZ, 1)
            reader = threading.Thread(target=_drain, args=(conn.port, stop, received),
                                      daemon=True)
            reader.start()
        vehicle.process.wait(seconds * 10 + 60)
        wall = time.monotonic() - vehicle.ready_at
    finally:
        stop.set()
        if reader is not None:
            reader.join(2.0)
        if conn is not None:
            conn.close()
        stop_vehicle(vehicle)
    return seconds / wall, received[0]


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--commands", type=int, default=200,
                        help="round trips per transport for (a) (default 200)")
    parser.add_argument("--rate-seconds", type=float, default=20.0,
                        help="simulated seconds counted for (b) (default 20)")
    parser.add_argument("--rtf-seconds", type=float, default=30.0,
                        help="simulated seconds of each run of (c) (default 30)")
    parser.add_argument("--repeats", type=int, default=3,
                        help="runs of each case of (c); the best is kept (default 3)")
    args = parser.parse_args(argv)
    for name, value in (("--commands", args.commands), ("--repeats", args.repeats)):
        if value < 1:
            parser.error(f"{name} must be at least 1, got {value}")
    for name, value in (("--rate-seconds", args.rate_seconds),
                        ("--rtf-seconds", args.rtf_seconds)):
        if not value > 0:
            parser.error(f"{name} must be positive, got {value}")

    print(f"load average before: {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    ok = True
    print(f"\n(a) command-to-ACK latency at --speedup 1, {args.commands} REQUEST_MESSAGE round "
          "trips [ms wall]")
    print("| link | p50 | p99 | max | target p99 | verdict |")
    print("| --- | ---: | ---: | ---: | ---: | --- |")
    for name, values in bench_latency(args.commands).items():
        p99 = percentile(values, 0.99)
        good = p99 < LATENCY_TARGET_P99_S
        ok &= good
        print(f"| {name} | {1e3 * statistics.median(values):.2f} | {1e3 * p99:.2f} | "
              f"{1e3 * max(values):.2f} | {1e3 * LATENCY_TARGET_P99_S:.0f} | "
              f"{'ok' if good else 'MISSED'} |")

    rates = bench_rates(args.rate_seconds)
    print(f"\n(b) stream rates over {args.rate_seconds:g} s of simulated time "
          "(SET_MESSAGE_INTERVAL, UDP)")
    print("| message | requested [Hz] | messages | achieved [Hz] | error | verdict |")
    print("| --- | ---: | ---: | ---: | ---: | --- |")
    for _message_id, name, rate_hz in REQUESTED_RATES:
        count, achieved = rates[name]
        error = achieved / rate_hz - 1.0
        good = abs(error) <= RATE_TOLERANCE
        ok &= good
        print(f"| {name} | {rate_hz:g} | {count} | {achieved:.3f} | {100 * error:+.2f} % | "
              f"{'ok' if good else 'MISSED'} |")

    print(f"\n(c) real-time factor at --speedup max, {args.rtf_seconds:g} s simulated, best of "
          f"{args.repeats}")
    print("| case | real-time factor | GCS messages/s (simulated) |")
    print("| --- | ---: | ---: |")
    best: dict[bool, tuple[float, int]] = {}
    for with_gcs in (False, True):
        for _ in range(args.repeats):
            rtf, received = run_rtf(args.rtf_seconds, with_gcs)
            if with_gcs not in best or rtf > best[with_gcs][0]:
                best[with_gcs] = (rtf, received)
    for with_gcs, label in ((False, "no ground station"),
                            (True, f"GCS on UDP, all streams at {GCS_STREAM_HZ} Hz")):
        rtf, received = best[with_gcs]
        rate = f"{received / args.rtf_seconds:.0f}" if with_gcs else "-"
        print(f"| {label} | {rtf:.2f} | {rate} |")
    cost = 1.0 - best[True][0] / best[False][0]
    print(f"\nMAVLink to a GCS at {GCS_STREAM_HZ} Hz costs {100 * cost:.1f} % of the real-time "
          "factor")
    print(f"load average after: {os.getloadavg()[0]:.2f}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
