"""Drones: what the emulator and the aerial agent share (frames, flight modes, MAVLink over
UDP) and the client the mainframe commands them with. The emulator (`drones.emulator`) stands
in for a real autopilot; the agent (`drones.agent`) flies either and imports nothing of it."""
