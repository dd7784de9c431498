"""PSNR: the formula, the mask variant, batching and agreement with scikit-image."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from skimage.metrics import peak_signal_noise_ratio

from pivot_testbed.metrics import psnr, psnr_per_frame


def _reference(a: np.ndarray, b: np.ndarray) -> float:
    return float(10 * np.log10(1.0 / np.mean((a.astype(np.float64) - b.astype(np.float64)) ** 2)))


def test_constant_offset_gives_the_formula_value() -> None:
    a = np.full((8, 8, 3), 0.5)
    assert psnr(a, a + 0.1) == pytest.approx(20.0, abs=1e-9)  # MSE 0.01 -> 10 log10(1 / 0.01)


def test_matches_numpy_and_skimage(image_pairs: dict[str, tuple[np.ndarray, np.ndarray]]) -> None:
    for name, (a, b) in image_pairs.items():
        if name == "identical":
            continue
        expected = _reference(a, b)
        assert psnr(a, b) == pytest.approx(expected, abs=1e-9), name
        assert psnr(a.astype(np.float32), b.astype(np.float32)) == pytest.approx(expected, abs=1e-4), name
        assert psnr(torch.from_numpy(a), torch.from_numpy(b)) == pytest.approx(expected, abs=1e-9), name
        assert peak_signal_noise_ratio(a, b, data_range=1.0) == pytest.approx(expected, abs=1e-9), name


def test_identical_images_give_infinity() -> None:
    a = np.random.default_rng(0).random((16, 16, 3))
    assert psnr(a, a) == math.inf


def test_mask_excludes_unrendered_pixels() -> None:
    rng = np.random.default_rng(1)
    target = rng.random((20, 30, 3))
    pred = np.clip(target + rng.normal(0, 0.05, target.shape), 0, 1)
    pred[:, :10] = 0.0  # not rendered: black
    valid = np.ones((20, 30), dtype=bool)
    valid[:, :10] = False
    expected = _reference(pred[valid], target[valid])
    assert psnr(pred, target, mask=valid) == pytest.approx(expected, abs=1e-9)
    assert psnr(pred, target) < expected  # by default the black band counts
    assert psnr(pred, target, mask=np.ones_like(valid)) == pytest.approx(psnr(pred, target), abs=1e-12)
    assert math.isnan(psnr(pred, target, mask=np.zeros_like(valid)))


def test_per_frame_batch_equals_single_images() -> None:
    rng = np.random.default_rng(2)
    target = rng.random((4, 24, 24, 3)).astype(np.float32)
    pred = np.clip(target + rng.normal(0, 0.1, target.shape), 0, 1).astype(np.float32)
    batch = psnr_per_frame(torch.from_numpy(pred), torch.from_numpy(target))
    assert batch.dtype == torch.float64
    assert batch.tolist() == pytest.approx([psnr(p, t) for p, t in zip(pred, target, strict=True)], abs=1e-6)


def test_single_image_api_rejects_batches() -> None:
    with pytest.raises(ValueError, match=r"one image shaped \(H, W, 3\)"):
        psnr(np.zeros((2, 8, 8, 3)), np.zeros((2, 8, 8, 3)))
