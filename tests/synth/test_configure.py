"""`synth.configure.synth_config`: a preset with the values `pivot synth` lets one change."""

from __future__ import annotations

import pytest

from pivot_testbed.synth.configure import synth_config
from pivot_testbed.synth.presets import SynthConfig, get_preset
from pivot_testbed.synth.sensors import NoiseModel, noiseless


def test_left_alone_it_is_the_preset_with_the_default_noise() -> None:
    assert synth_config("demo", 3) == SynthConfig(preset=get_preset("demo"), seed=3, noise=NoiseModel())


def test_given_values_replace_the_preset_s_and_the_noise_model_s() -> None:
    config = synth_config("tiny", 0, width=320, fps=5.0, noise=False, gps_sigma_m=0.25, jpeg_quality=80, workers=1)
    base = get_preset("tiny")
    assert (config.preset.width, config.preset.video_fps, config.preset.size_m) == (320, 5.0, base.size_m)
    assert config.noise.gps_horizontal_sigma_m == 0.25
    assert config.noise.yaw_bias_sigma_deg == noiseless().yaw_bias_sigma_deg
    assert (config.jpeg_quality, config.workers) == (80, 1)


def test_an_unknown_preset_is_an_error_naming_it() -> None:
    with pytest.raises(ValueError, match="'huge'"):
        synth_config("huge")
