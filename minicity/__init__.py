"""Shared runtime of the `minicity` command: link, faults, recorder, CLI."""
