"""adapter_for: the shipped adapters are registered under their keys; an unknown key is a clear error."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from pivot_testbed.capture import adapter, adapter_for
from pivot_testbed.capture.dji.adapter import DjiAdapter
from pivot_testbed.capture.generic import GenericAdapter
from pivot_testbed.entry_points import PluginError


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


def test_the_specs_name_the_adapters_keys() -> None:
    from pivot_testbed.capture.dji.adapter import DJI_DEVICE_FAMILY
    from pivot_testbed.capture.generic import GENERIC_DEVICE

    assert {(s.capture_device, s.family) for s in adapter.PROJECT_ADAPTERS} == {
        (DJI_DEVICE_FAMILY, True),
        (GENERIC_DEVICE, False),
    }


def test_looking_up_a_key_imports_no_adapter_but_its_own() -> None:
    code = (
        "import sys; from pivot_testbed.capture.adapter import adapter_for, known_devices; known_devices(); "
        "adapter_for('generic'); print(sorted(m for m in sys.modules if m.startswith('pivot_testbed.capture.')))"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    modules = done.stdout.strip()
    assert "pivot_testbed.capture.generic" in modules and "pivot_testbed.capture.dji" not in modules
    assert "builtin_adapters" not in modules


GOPRO_MODULE = """
from pivot_testbed.capture.adapter import AdapterSpec
from pivot_testbed.capture.generic import GenericAdapter

SPEC = AdapterSpec("gopro", "pivot_gopro:GenericAdapter", family=True)
TAKEN = AdapterSpec("generic", "pivot_gopro:GenericAdapter")
"""


def _install(site: Path, entry: str) -> None:
    (site / "pivot_gopro.py").write_text(GOPRO_MODULE)
    info = site / "pivot_gopro-2.0.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: pivot-gopro\nVersion: 2.0\n")
    (info / "entry_points.txt").write_text(f"[{adapter.ENTRY_POINT_GROUP}]\n{entry}\n")


def test_an_entry_point_adds_a_device(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    _install(tmp_path, "gopro = pivot_gopro:SPEC")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setattr(adapter, "_specs", None)
    found = adapter_for("gopro_hero_12")
    assert type(found).__name__ == "GenericAdapter" and found.name == "gopro_hero_12"
    assert "gopro (or gopro_<aircraft>" in adapter.known_devices()


def test_an_entry_point_cannot_take_a_shipped_key(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    _install(tmp_path, "generic = pivot_gopro:TAKEN")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setattr(adapter, "_specs", None)
    with pytest.raises(
        PluginError,
        match=r"entry point 'generic' = 'pivot_gopro:TAKEN' of distribution pivot-gopro 2.0 \(group "
        r"pivot_testbed.capture_adapters\): capture_device 'generic' is taken",
    ):
        adapter_for("generic")


def test_a_bad_adapter_spec_is_refused() -> None:
    with pytest.raises(PluginError, match=r"factory must be 'package\.module:attribute'"):
        adapter.AdapterSpec("x", "nothing")
    with pytest.raises(PluginError, match="a family's without '_'"):
        adapter.AdapterSpec("dji_m", "a:b", family=True)
