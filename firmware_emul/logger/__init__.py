"""The onboard DataFlash log: ArduPilot's binary format, numbered files, what is logged when."""
