"""A vehicle flown through a lossy link: how much real time a lost datagram costs.

    .venv/bin/python bench/link_loss.py [--loss 0.1] [--duration 20] [--speedup 1]
                                        [--instance 41] [--seed 1]

Starts `sitl physics` on the instance's link port, a UDP proxy in this process that loses
each datagram with probability ``--loss`` in each direction (SENSORS to the firmware and
ACTUATORS back; handshake datagrams too; a seeded random draw per datagram), and
`firmware-emul --physics PROXY` (no MAVLink links). Prints the proxy's counts, the wall time
of the run and the speed it reached against the one asked for, and what the physics said.
The physics' truth.csv is kept in a temporary folder and its sha256 printed, so two runs
with other losses can be compared: the flight is the same whatever is lost.

The proxy shares the machine with the two processes: a figure from a loaded machine is a
figure of that load.
"""

from __future__ import annotations

import argparse
import hashlib
import random
import select
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

Address = tuple[str, int]


class LossyProxy:
    """A UDP proxy between the firmware and the physics that loses datagrams at random.

    Args:
        physics: the physics link address.
        loss: probability that a datagram is lost, each direction [0, 1).
        seed: seed of the loss draws.
    """

    def __init__(self, physics: Address, loss: float, seed: int) -> None:
        self.physics = physics
        self.loss = loss
        self.random = random.Random(seed)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.firmware: Address | None = None
        self.forwarded = 0
        self.lost = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    @property
    def address(self) -> Address:
        host, port = self.sock.getsockname()[:2]
        return (host, port)

    def start(self) -> None:
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(2.0)
        self.sock.close()

    def _run(self) -> None:
        while not self._stop.is_set():
            ready, _, _ = select.select((self.sock,), (), (), 0.1)
            if not ready:
                continue
            try:
                data, addr = self.sock.recvfrom(65536)
            except ConnectionError:  # an ICMP error of an earlier send
                continue
            source = (addr[0], addr[1])
            if source == self.physics:
                target = self.firmware
            else:
                self.firmware = source
                target = self.physics
            if target is None:
                continue
            if self.random.random() < self.loss:
                self.lost += 1
                continue
            self.sock.sendto(data, target)
            self.forwarded += 1


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--loss", type=float, default=0.1, help="loss per direction (0.1)")
    parser.add_argument("--duration", type=float, default=20.0, help="simulated s (20)")
    parser.add_argument("--speedup", default="1", help="X or max (1)")
    parser.add_argument("--instance", type=int, default=41, help="SITL instance (41)")
    parser.add_argument("--seed", type=int, default=1, help="seed of the loss draws (1)")
    args = parser.parse_args()
    physics_addr = ("127.0.0.1", 9002 + 10 * args.instance)
    log_dir = Path(tempfile.mkdtemp(prefix="hornet-link-loss-"))
    proxy = LossyProxy(physics_addr, args.loss, args.seed)
    proxy.start()
    physics = subprocess.Popen(
        [sys.executable, "-m", "sitl", "physics", "--instance", str(args.instance),
         "--speedup", args.speedup, "--duration", str(args.duration), "--log", str(log_dir)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(0.5)  # the physics binds its port
    started = time.monotonic()
    firmware = subprocess.Popen(
        [sys.executable, "-m", "firmware_emul", "--instance", str(args.instance),
         "--physics", f"{proxy.address[0]}:{proxy.address[1]}", "--no-default-links"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        _, p_err = physics.communicate(timeout=60 + 20 * args.duration)
        wall = time.monotonic() - started
        try:
            firmware.communicate(timeout=5)
        except subprocess.TimeoutExpired:  # the physics' BYE was lost on the way
            firmware.terminate()
            firmware.communicate(timeout=10)
    finally:
        for process in (physics, firmware):
            if process.poll() is None:
                process.kill()
                process.wait()
        proxy.stop()
    total = proxy.forwarded + proxy.lost
    print(f"loss {100 * args.loss:.1f} % each way: {proxy.lost} of {total} datagrams lost "
          f"({100 * proxy.lost / max(total, 1):.1f} %)")
    asked = "max" if args.speedup == "max" else f"{float(args.speedup):g}x"
    print(f"{args.duration:g} s simulated in {wall:.2f} s wall (start-up included): "
          f"{args.duration / wall:.2f}x real time, asked {asked}; physics exit "
          f"{physics.returncode}")
    truth = log_dir / "truth.csv"
    if truth.exists():
        print(f"truth.csv sha256 {hashlib.sha256(truth.read_bytes()).hexdigest()}")
    for line in p_err.splitlines():
        print(f"[physics] {line}")
    return 0 if physics.returncode == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
