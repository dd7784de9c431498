"""Synthetic captures: a procedural world flown by a simulated DJI Mini 4 Pro, written as real device files.

Entry: `capture.write_capture(configure.synth_config("demo", seed=0), OUT)` (what `pivot synth` does).

- `world`, `textures`, `render`: the procedural world and its CPU ray-casting renderer.
- `trajectories`: the PIVOT v1 catalogue and a generator per trajectory type, sized to the world.
- `sensors`: true and calibrated intrinsics per lens; the measurement noise model and the device's
  readings (GPS, barometer, gimbal and aircraft attitude).
- `formats`: writers of DJI photos (EXIF + XMP), SRT telemetry and flight-log CSV.
- `presets`: the `tiny`, `demo` and `full` captures and `SynthConfig`; `configure`: one with values changed.
- `capture`: planning a capture and writing its folder (`write_capture`); `pivot synth` calls it.
- `ground_truth`: the layout of `ground_truth.json` and its reader (`read_ground_truth`).

The submodules are imported on their own (reading a ground truth does not load the renderer).
"""
