"""A `firmware-emul` process whose flight is scripted at fixed frames, so that it flies the
same way every time without a GCS (a GCS's commands arrive at wall-clock moments):

    python -m tests.scripted_firmware [firmware-emul options]

It is the real firmware process (firmware_emul.process.run_firmware: the link, the MAVLink
server, the main loop) told to switch to GUIDED, arm and take off to TAKEOFF_ALT_M at frame
TAKEOFF_FRAME, before the firmware handles that frame; it prints one line on stdout then.
"""

from __future__ import annotations

import sys

from firmware_emul.cli import build_parser, options_from
from firmware_emul.firmware import Firmware
from firmware_emul.process import run_firmware
from firmware_emul.vehicle.modes import Mode
from sitl.samples import SensorFrame

TAKEOFF_FRAME = 1500  #: 3 s of simulated time at the 2 ms exchange
TAKEOFF_ALT_M = 3.0


def take_off_at_frame(firmware: Firmware, frame: SensorFrame) -> None:
    """GUIDED, arm and take off when ``frame`` is TAKEOFF_FRAME."""
    if frame.frame == TAKEOFF_FRAME:
        done = (firmware.set_mode(Mode.GUIDED).ok and firmware.arm().ok
                and firmware.takeoff(TAKEOFF_ALT_M).ok)
        print(f"scripted: GUIDED, arm, takeoff {TAKEOFF_ALT_M} m at frame {frame.frame}: "
              f"{'done' if done else 'REFUSED'}", flush=True)


if __name__ == "__main__":
    sys.exit(run_firmware(options_from(build_parser().parse_args()),
                          on_frame=take_off_at_frame))
