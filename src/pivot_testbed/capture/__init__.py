"""capture: a raw capture folder's files -> frames with timestamps and the device's raw readings.

`adapter_for(capture_device)` gives the device adapter registered for a trajectory's ``capture_device``
(DJI photo / video trajectories, or ``generic`` images with a pose CSV); `video` probes, samples and
decodes video frames; `dji` holds the readers of DJI's metadata formats.
"""

from pivot_testbed.capture.adapter import (
    AdapterOptions,
    AdapterSpec,
    CapturedFrame,
    DeviceAdapter,
    TrajectoryFiles,
    adapter_for,
    register_adapter,
)

__all__ = [
    "AdapterOptions",
    "AdapterSpec",
    "CapturedFrame",
    "DeviceAdapter",
    "TrajectoryFiles",
    "adapter_for",
    "register_adapter",
]
