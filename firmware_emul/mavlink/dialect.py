"""The one place pymavlink is imported: ArduPilot's dialect, MAVLink 2.

pymavlink's ``mavutil`` reads the environment variable MAVLINK20 when it is imported; it is set
here (before any pymavlink import of this package) so every MAVLink object speaks version 2.
"""

from __future__ import annotations

import os

os.environ["MAVLINK20"] = "1"

from pymavlink.dialects.v20 import ardupilotmega as mavlink2  # noqa: E402

OUR_COMPONENT = 1
"""MAV_COMP_ID_AUTOPILOT1: the component id of every message this vehicle sends."""

MAVLink = mavlink2.MAVLink
MAVLinkMessage = mavlink2.MAVLink_message


def new_mavlink(sysid: int) -> mavlink2.MAVLink:
    """A MAVLink object for one link or one peer: packs as (sysid, component 1), parses MAVLink
    1 and 2 frames, and returns bad data as BAD_DATA messages instead of raising."""
    mav = mavlink2.MAVLink(None, srcSystem=sysid, srcComponent=OUR_COMPONENT)
    mav.robust_parsing = True
    return mav


__all__ = ["MAVLink", "MAVLinkMessage", "OUR_COMPONENT", "mavlink2", "new_mavlink"]
