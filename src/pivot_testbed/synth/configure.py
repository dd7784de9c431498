"""A synthetic capture's settings from a preset and the few values `pivot synth` lets one change."""

from __future__ import annotations

from dataclasses import replace
from typing import TypeVar

from pivot_testbed.synth.presets import PresetName, SynthConfig, default_workers, get_preset
from pivot_testbed.synth.sensors import NoiseModel, noiseless

T = TypeVar("T")


def _given(value: T | None, default: T) -> T:
    return default if value is None else value


def synth_config(
    preset: PresetName | str = PresetName.DEMO,
    seed: int = 0,
    *,
    width: int | None = None,
    size_m: float | None = None,
    fps: float | None = None,
    gps_sigma_m: float | None = None,
    gps_vertical_sigma_m: float | None = None,
    yaw_sigma_deg: float | None = None,
    noise: bool = True,
    jpeg_quality: int = 92,
    workers: int | None = None,
) -> SynthConfig:
    """The preset with the values given in place of its own (None keeps the preset's or the noise model's).

    `width` is the image width in pixels (heights keep each aspect ratio), `size_m` the diameter of the
    world's scene, `fps` the video frame rate; the sigmas set the GPS drift (horizontal per axis and
    vertical, metres) and the compass yaw bias per flight (degrees). `noise=False` writes the true values.
    """
    base = get_preset(PresetName(preset).value)
    chosen = replace(
        base,
        width=_given(width, base.width),
        size_m=_given(size_m, base.size_m),
        video_fps=_given(fps, base.video_fps),
    )
    model = NoiseModel() if noise else noiseless()
    model = replace(
        model,
        gps_horizontal_sigma_m=_given(gps_sigma_m, model.gps_horizontal_sigma_m),
        gps_vertical_sigma_m=_given(gps_vertical_sigma_m, model.gps_vertical_sigma_m),
        yaw_bias_sigma_deg=_given(yaw_sigma_deg, model.yaw_bias_sigma_deg),
    )
    return SynthConfig(
        preset=chosen,
        seed=seed,
        noise=model,
        jpeg_quality=jpeg_quality,
        workers=_given(workers, default_workers()),
    )
