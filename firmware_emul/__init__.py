"""Hornet flight controller emulator: HAL devices, drivers, estimation, control, vehicle."""

import sitl  # noqa: F401  (activates the compiled hot path before any of it is imported)
