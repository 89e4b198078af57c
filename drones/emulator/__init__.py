"""A virtual drone: ArduCopter-like autopilot, body dynamics, its MAVLink end."""
