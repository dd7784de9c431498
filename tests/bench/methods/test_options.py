"""One way from method options to typed settings: every method names a bad option the same way."""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum

import pytest

from pivot_testbed.bench.methods.builtin.dense import DenseOptions
from pivot_testbed.bench.methods.builtin.method import BuiltinSettings
from pivot_testbed.bench.methods.gsplat.settings import Device, GsplatSettings
from pivot_testbed.bench.methods.nerfstudio import CameraOptimizer, NerfstudioMethod
from pivot_testbed.bench.methods.options import settings_from_options


class Colour(StrEnum):
    RED = "red"
    BLUE = "blue"


@dataclass(frozen=True)
class Inner:
    size: int = 1


@dataclass(frozen=True)
class Outer:
    name: str
    inner: Inner = field(default_factory=Inner)
    optional: Inner | None = None
    colour: Colour = Colour.RED
    words: tuple[str, ...] = ()


def test_options_become_typed_settings() -> None:
    settings = settings_from_options(
        Outer, {"inner": {"size": 3}, "optional": None, "colour": "blue", "words": ["a", "b"]}, "demo", {"name": "x"}
    )
    assert settings == Outer("x", Inner(3), None, Colour.BLUE, ("a", "b"))
    assert settings_from_options(Outer, {"optional": Inner(2)}, "demo", {"name": "x"}).optional == Inner(2)


@pytest.mark.parametrize(
    ("options", "message"),
    [
        ({"size": 3}, r"unknown demo options \['size'\]; known: \['colour', 'extra', 'inner', 'optional', 'words'\]"),
        ({"name": "y"}, r"unknown demo options \['name'\]"),  # fixed by the factory, not an option
        ({"inner": {"width": 3}}, r"demo option 'inner': unknown fields \['width'\]; known: \['size'\]"),
        ({"inner": None}, r"demo option 'inner': expected a Inner or a dict of its fields"),
        ({"inner": 3}, r"demo option 'inner': expected a Inner or a dict of its fields"),
        ({"colour": "green"}, r"demo option 'colour': expected one of \['red', 'blue'\], got 'green'"),
    ],
)
def test_a_bad_option_is_named(options: dict[str, object], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        settings_from_options(Outer, options, "demo", {"name": "x"}, also_known=("extra",))


def test_the_methods_take_their_options_through_it() -> None:
    builtin = settings_from_options(BuiltinSettings, {"dense": {"max_width_px": 64}, "environment": None}, "builtin")
    assert builtin == BuiltinSettings(dense=DenseOptions(max_width_px=64), environment=None)
    assert settings_from_options(GsplatSettings, {"device": "cuda"}, "gsplat").device is Device.CUDA
    nerfacto = NerfstudioMethod.from_options("nerfacto", camera_optimizer="SO3xR3", extra_args=["--a", "1"])
    assert nerfacto.config.camera_optimizer is CameraOptimizer.SO3XR3 and nerfacto.config.extra_args == ("--a", "1")
    with pytest.raises(ValueError, match=r"unknown nerfacto options \['iterations'\]; known: \[.*'benchmark'.*'env'"):
        NerfstudioMethod.from_options("nerfacto", iterations=10)
    with pytest.raises(ValueError, match=r"gsplat option 'iterations': expected an integer"):
        settings_from_options(GsplatSettings, {"iterations": 1.5}, "gsplat")
