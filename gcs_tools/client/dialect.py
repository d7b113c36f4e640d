"""pymavlink, speaking MAVLink 2: ``mavutil`` and ``mavlink`` (its default dialect module:
message classes, enums and constants) for the whole client; connections open with the
ardupilotmega dialect (gcs_tools.client.core.MavutilTransport)."""

from __future__ import annotations

import os

os.environ["MAVLINK20"] = "1"  # pymavlink reads it at import: speak MAVLink 2

from pymavlink import mavutil  # noqa: E402

mavlink = mavutil.mavlink
