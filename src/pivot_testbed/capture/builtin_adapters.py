"""Registers the device adapters shipped with the package (imported by `adapter_for`).

- `DjiAdapter` under each key of `DJI_DEVICES` (``dji_drone_mini_4_pro``, the default ``capture_device``,
  ``dji_drone_mini_3_pro``, ``dji_drone_air_3``, ``dji_mavic_3``, ``dji_phantom_4_pro``, ``dji_phantom_3``):
  the DJI formats are read alike, so a key names the aircraft in the metadata without changing the reader.
- `GenericAdapter` under ``generic`` (images plus ``poses.csv``).
"""

from __future__ import annotations

from functools import partial

from pivot_testbed.capture.adapter import register_adapter
from pivot_testbed.capture.dji.adapter import DJI_DEVICES, DjiAdapter
from pivot_testbed.capture.generic import GENERIC_DEVICE, GenericAdapter

for _device in DJI_DEVICES:
    register_adapter(_device, partial(DjiAdapter, _device))
register_adapter(GENERIC_DEVICE, partial(GenericAdapter, GENERIC_DEVICE))
