"""Hornet flight controller emulator: HAL devices, drivers, estimation, control, vehicle."""
