"""Sensor drivers: SI frontends (what the firmware reads) and per-chip backends that talk to
their chip only through the HAL device interface."""
