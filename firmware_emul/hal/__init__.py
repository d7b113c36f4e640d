"""Hardware abstraction of the emulated flight controller: simulated clock and scheduler,
SPI / I2C / UART buses, and register-level chip models (``devices``)."""
