"""adapter_for: the shipped adapters are registered under their keys; an unknown key is a clear error."""

from __future__ import annotations

import pytest

from pivot_testbed.capture import adapter_for
from pivot_testbed.capture.dji.adapter import DJI_DEVICES, DjiAdapter
from pivot_testbed.capture.generic import GenericAdapter
from pivot_testbed.scene.model import DEFAULT_CAPTURE_DEVICE


def test_every_dji_key_and_generic_have_an_adapter() -> None:
    assert DEFAULT_CAPTURE_DEVICE in DJI_DEVICES
    for device in DJI_DEVICES:
        adapter = adapter_for(device)
        assert isinstance(adapter, DjiAdapter) and adapter.name == device
    generic = adapter_for("generic")
    assert isinstance(generic, GenericAdapter) and generic.name == "generic"


def test_an_unknown_device_names_the_known_ones() -> None:
    with pytest.raises(
        ValueError,
        match=r"^unknown capture_device 'gopro_hero_12': known devices are .*dji_mavic_3.*"
        r"generic",
    ):
        adapter_for("gopro_hero_12")
