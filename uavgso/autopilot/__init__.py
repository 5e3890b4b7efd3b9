"""What differs between PX4 and ArduPilot: flight-mode tables, mission profiles, parameter names, and the
MAVLink constants both speak (pure data and small functions; no I/O)."""
