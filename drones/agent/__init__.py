"""A drone's aerial agent: Zenoh commands ↔ MAVLink, for a real autopilot or the emulator."""
