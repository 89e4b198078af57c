"""`minicity session …`: tools for recorded driving sessions."""

from __future__ import annotations

COMMANDS: dict[str, tuple[str, str]] = {
    "report": ("driver_station.report", "print a session's summary and plot it next to the file"),
}
