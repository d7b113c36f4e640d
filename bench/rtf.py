"""Real-time factor of the full stack: simulated seconds per wall second at --speedup max.

    .venv/bin/python bench/rtf.py [--seconds 30] [--instance 40] [--link udp|shm] [--pipeline]
    .venv/bin/python bench/rtf.py --pacing 1 --seconds 60     (pacing drift at --speedup 1)
    .venv/bin/python bench/rtf.py --compare-links --repeats 3 (every link, piped or not)

Measures, in one run on this machine:
  1. two processes over UDP (`sitl --speedup max`), a GCS connected over TCP that arms, takes
     off to 5 m and receives every stream at 10 Hz; resident memory of both processes;
  2. the same without a GCS (the vehicle idles on the ground, disarmed);
  3. the in-process stack (InProcessSim: no sockets, no MAVLink), flying the same takeoff.
Target (issue): at least 50x real time for (1); under 150 MB resident for both processes.
--link and --pipeline choose the two-process link (`sitl --link shm --pipeline`).
--compare-links instead runs (1) over UDP and shared memory, each without and with the
pipelined lockstep, one after the other in turn, --repeats times, and prints the best of each.
"""

from __future__ import annotations

import argparse
import os
import platform
import subprocess
import sys
import threading
import time
from pathlib import Path

os.environ.setdefault("MAVLINK20", "1")

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from sitl.link.kinds import DEFAULT_LINK, LINK_KINDS  # noqa: E402


def rss_mb(pid: int) -> float:
    """Resident set size of a process [MB] (0 if it is gone)."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return 0.0


def children(pid: int) -> list[int]:
    out = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                stat = (entry / "stat").read_text()
            except OSError:
                continue
            if int(stat.rsplit(")", 1)[1].split()[1]) == pid:
                out.append(int(entry.name))
    return out


def gcs(tcp_port: int, stop: threading.Event, counts: dict) -> None:
    """A GCS: connect, request every stream at 10 Hz, arm, take off, then read everything."""
    from pymavlink import mavutil

    m = mavutil.mavlink_connection(f"tcp:127.0.0.1:{tcp_port}", source_system=255,
                                   source_component=190)
    m.wait_heartbeat(timeout=10)
    m.mav.request_data_stream_send(m.target_system, 1, mavutil.mavlink.MAV_DATA_STREAM_ALL, 10, 1)
    commands = [(176, (1, 4, 0, 0, 0, 0, 0)), (400, (1, 0, 0, 0, 0, 0, 0)),
                (22, (0, 0, 0, 0, 0, 0, 5))]
    for command, params in commands:
        for _ in range(20):
            m.mav.command_long_send(m.target_system, 1, command, 0, *params)
            ack = m.recv_match(type="COMMAND_ACK", blocking=True, timeout=1)
            if ack is not None and ack.command == command and ack.result == 0:
                break
    while not stop.is_set():
        msg = m.recv_match(blocking=True, timeout=0.2)
        if msg is not None:
            counts[msg.get_type()] = counts.get(msg.get_type(), 0) + 1
    m.close()


def full_stack(seconds: float, instance: int, with_gcs: bool, speedup: str = "max",
               link: str = "udp", pipeline: bool = False) -> dict:
    cmd = [str(ROOT / ".venv/bin/sitl"), "--speedup", speedup, "--duration", str(seconds),
           "--instance", str(instance), "--link", link, *(["--pipeline"] if pipeline else [])]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    ready = proc.stdout.readline()
    t_ready = time.perf_counter()
    if not ready.startswith("READY"):
        raise SystemExit(f"bench: no READY line from {' '.join(cmd)}")
    stop = threading.Event()
    counts: dict = {}
    thread = None
    if with_gcs:
        thread = threading.Thread(target=gcs, args=(5760 + 10 * instance, stop, counts),
                                  daemon=True)
        thread.start()
    peak = 0.0
    kids = children(proc.pid)
    while proc.poll() is None:
        peak = max(peak, sum(rss_mb(k) for k in kids))
        time.sleep(0.05)
    wall = time.perf_counter() - t_ready
    stop.set()
    if thread is not None:
        thread.join(5)
    return {"wall_s": wall, "rtf": seconds / wall, "rss_mb": peak,
            "messages": sum(counts.values()), "exit": proc.returncode}


def in_process(seconds: float) -> dict:
    from firmware_emul.vehicle.modes import Mode
    from sitl.simulation import InProcessSim

    sim = InProcessSim()
    fw = sim.firmware
    t0 = time.perf_counter()
    sim.run_for(3.0)
    fw.set_mode(Mode.GUIDED)
    fw.arm()
    fw.takeoff(5.0)
    sim.run_for(seconds - 3.0)
    wall = time.perf_counter() - t0
    return {"wall_s": wall, "rtf": seconds / wall, "altitude_m": sim.world.outputs()[2]}


LINK_VARIANTS = tuple((link, piped) for piped in (False, True) for link in LINK_KINDS)


def compare_links(seconds: float, instance: int, repeats: int) -> int:
    """The full stack with a flying GCS over every link variant, in turn; best of repeats."""
    print(f"machine: {os.cpu_count()} cores, {platform.python_implementation()} "
          f"{platform.python_version()}, load average {os.getloadavg()[0]:.2f}")
    results: dict[tuple[str, bool], list[dict]] = {v: [] for v in LINK_VARIANTS}
    for round_ in range(repeats):
        for link, pipeline in LINK_VARIANTS:
            r = full_stack(seconds, instance, True, link=link, pipeline=pipeline)
            if r["exit"] != 0:
                raise SystemExit(f"bench: sitl --link {link} exited with {r['exit']}")
            results[(link, pipeline)].append(r)
            print(f"  round {round_ + 1}: {link} {'piped' if pipeline else 'plain'}: "
                  f"{r['rtf']:.1f}x ({r['messages']} GCS messages)", flush=True)
    print(f"{'link':<22} {'best x real time':>17} {'us per exchange':>16} {'all runs':>24}")
    for (link, pipeline), runs in results.items():
        best = max(r["rtf"] for r in runs)
        per_exchange = 2000.0 / best  # 2 ms of simulated time per exchange
        spread = ", ".join(f"{r['rtf']:.1f}" for r in runs)
        print(f"{link + (' pipelined' if pipeline else ''):<22} {best:17.1f} "
              f"{per_exchange:16.0f} {spread:>24}")
    return 0


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--seconds", type=float, default=30.0, help="simulated seconds per run")
    p.add_argument("--instance", type=int, default=40, help="instance number of the vehicle")
    p.add_argument("--pacing", type=float, metavar="SPEEDUP",
                   help="instead: measure the pacing drift of --seconds at this speedup")
    p.add_argument("--link", choices=list(LINK_KINDS), default=DEFAULT_LINK,
                   help="the two-process link (default udp)")
    p.add_argument("--pipeline", action="store_true", help="the pipelined lockstep")
    p.add_argument("--compare-links", action="store_true",
                   help="instead: UDP and shm, plain and pipelined, alternated, best of --repeats")
    p.add_argument("--repeats", type=int, default=3, help="runs of each for --compare-links")
    args = p.parse_args(argv)
    if args.compare_links:
        return compare_links(args.seconds, args.instance, args.repeats)
    if args.pacing:
        r = full_stack(args.seconds, args.instance, False, str(args.pacing))
        expected = args.seconds / args.pacing
        print(f"--speedup {args.pacing:g} for {args.seconds:g} s simulated: {r['wall_s']:.3f} s "
              f"wall from READY to exit, expected {expected:.3f} s: drift "
              f"{100.0 * (r['wall_s'] / expected - 1.0):+.2f} %")
        return 0
    print(f"machine: {os.cpu_count()} cores, {platform.python_implementation()} "
          f"{platform.python_version()}, {platform.machine()}")
    rows = []
    how = args.link.upper() + (" piped" if args.pipeline else "")
    r = full_stack(args.seconds, args.instance, True, link=args.link, pipeline=args.pipeline)
    rows.append((f"two processes, {how} link, GCS at 10 Hz, flying", r))
    r2 = full_stack(args.seconds, args.instance + 1, False, link=args.link,
                    pipeline=args.pipeline)
    rows.append((f"two processes, {how} link, no GCS, idle", r2))
    r3 = in_process(args.seconds)
    rows.append(("in-process (no sockets, no MAVLink), flying", r3))
    print(f"{'run':<50} {'wall [s]':>9} {'x real time':>12} {'RSS [MB]':>9}")
    for name, row in rows:
        rss = f"{row['rss_mb']:.0f}" if "rss_mb" in row else "-"
        print(f"{name:<50} {row['wall_s']:9.2f} {row['rtf']:12.1f} {rss:>9}")
    print(f"GCS received {r['messages']} messages; target: >= 50x real time, < 150 MB")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
