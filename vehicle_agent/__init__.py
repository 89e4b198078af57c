"""The car's onboard software and the emulators that stand in for its hardware."""
