"""Hornet ground tools: a MAVLink client for scripted and headless CI flights."""
