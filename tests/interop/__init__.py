"""Interop tests: the vehicle as a user starts it (`sitl`), driven by real MAVLink clients."""
