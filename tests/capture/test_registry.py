"""adapter_for: the shipped adapters are registered under their keys; an unknown key is a clear error."""

from __future__ import annotations

import pytest

from pivot_testbed.capture import adapter_for
from pivot_testbed.capture.dji.adapter import DjiAdapter
from pivot_testbed.capture.generic import GenericAdapter


@pytest.mark.parametrize(
    "device",
    ["dji", "dji_drone_mini_4_pro", "dji_phantom_3", "dji_matrice_300", "dji_zenmuse_h20t", "dji_mini_2"],
)
def test_any_dji_key_has_the_dji_adapter(device: str) -> None:
    adapter = adapter_for(device)
    assert isinstance(adapter, DjiAdapter) and adapter.name == device


def test_generic_has_its_adapter() -> None:
    generic = adapter_for("generic")
    assert isinstance(generic, GenericAdapter) and generic.name == "generic"


@pytest.mark.parametrize("device", ["gopro_hero_12", "dji_", "djimini", "DJI_mini_2"])
def test_an_unknown_device_names_the_known_ones(device: str) -> None:
    with pytest.raises(
        ValueError,
        match=rf"^unknown capture_device '{device}': known devices are dji \(or dji_<aircraft>.*\), generic$",
    ):
        adapter_for(device)
