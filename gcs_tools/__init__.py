"""Hornet ground tools: a MAVLink client for scripted and headless CI flights."""

import sitl  # noqa: F401  (activates the compiled hot path before any of it is imported)
