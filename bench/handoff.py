"""The cost of one hand-off between two processes: a bare UDP round trip on loopback.

    .venv/bin/python bench/handoff.py [--round-trips N] [--repeats R]

Two processes bounce a 120-byte datagram (about a SENSORS frame) back and forth, with no
codec and no work: the floor under every lockstep exchange over UDP. Two ways of waiting:

- blocking: each side sleeps in ``recv`` until the datagram arrives (the kernel puts the
  process to sleep and wakes it again on every hand-off);
- polling: each side polls its non-blocking socket, yielding the core between polls, as the
  link's ends do for their first 0.5 ms of a wait (sitl/link/waiting.py).

Prints microseconds per round trip and the real-time factor that the round trip alone would
allow at the default 500 Hz exchange (two hand-offs per exchange, no physics, no firmware).
Best of ``--repeats``: the machine is shared.
"""

from __future__ import annotations

import argparse
import os
import socket
import time

EXCHANGES_PER_SIM_SECOND = 500  # the default 2 ms lockstep exchange
PAYLOAD = bytes(120)


def _receiver(sock: socket.socket, polling: bool):
    if not polling:
        return sock.recv
    yield_core = os.sched_yield

    def receive(n: int) -> bytes:
        while True:
            try:
                return sock.recv(n)
            except BlockingIOError:
                yield_core()

    return receive


def round_trip_us(n: int, polling: bool) -> float:
    """Wall microseconds per round trip between this process and a forked echo process."""
    here = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    there = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    here.bind(("127.0.0.1", 0))
    there.bind(("127.0.0.1", 0))
    here.setblocking(not polling)
    there.setblocking(not polling)
    here_addr, there_addr = here.getsockname(), there.getsockname()
    pid = os.fork()
    if pid == 0:  # the echo process
        receive = _receiver(there, polling)
        for _ in range(n):
            receive(2048)
            there.sendto(PAYLOAD, here_addr)
        os._exit(0)
    receive = _receiver(here, polling)
    start = time.perf_counter()
    for _ in range(n):
        here.sendto(PAYLOAD, there_addr)
        receive(2048)
    elapsed = time.perf_counter() - start
    os.waitpid(pid, 0)
    here.close()
    there.close()
    return elapsed / n * 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--round-trips", type=int, default=20000)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    print(f"UDP loopback round trip, {args.round_trips} per run, best of {args.repeats} "
          f"(load average {os.getloadavg()[0]:.2f})")
    for label, polling in (("blocking", False), ("polling", True)):
        runs = [round_trip_us(args.round_trips, polling) for _ in range(args.repeats)]
        best = min(runs)
        ceiling = 1e6 / (best * EXCHANGES_PER_SIM_SECOND)
        print(f"  {label:8s}: {best:6.1f} us per round trip (runs: "
              f"{', '.join(f'{r:.1f}' for r in runs)}) -> at most {ceiling:.0f}x real time "
              "with no work at a 500 Hz exchange")


if __name__ == "__main__":
    main()
