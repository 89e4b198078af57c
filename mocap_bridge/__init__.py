"""Poses from a real motion-capture system or emulated from ground truth."""
