"""The flight modes, one class per ArduCopter mode this vehicle flies (``base.FlightMode``
says what a mode carries; ``registry.flight_modes`` builds them)."""
