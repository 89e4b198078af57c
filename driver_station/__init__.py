"""A human drives one car: input devices and a live top-down view."""
