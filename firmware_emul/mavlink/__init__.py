"""The MAVLink side of the flight controller: links (UDP/TCP), the server and its capability
modules (heartbeat and identity, streams, commands, parameters, missions, FTP, signing), and the
telemetry log. See docs/mavlink.md."""
