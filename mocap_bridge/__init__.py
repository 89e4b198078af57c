"""Poses from a real motion-capture system or emulated from ground truth.

    cli.py           the process (`minicity mocap CONFIG`): a thin shell around the core
    config.py        the config file: bodies, source, camera model, thresholds
    source.py        the source interface and its backends, chosen by configuration:
      emulated.py      truth/<body> → camera.py (pure: clock grid, noise, latency, occlusion)
      system.py        a real system through `motioncapture`, read in reader.py's process
      mixed.py         both at once: physical bodies real, virtual ones emulated
    bridge.py        the core (pure): plausibility.py, then health.py, per observation
    messages.py      an accepted observation as MocapPose and Foxglove pose/transform
    observation.py   what every source yields; yaw ↔ quaternion
    truthgen.py      stand-in ground truth for tests, benchmarks and demos
"""
