"""SSIM: agreement with scikit-image's Gaussian SSIM, the window, the mask variant and batching."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from numpy.lib.stride_tricks import sliding_window_view
from scipy.ndimage import gaussian_filter1d
from skimage.metrics import structural_similarity

from pivot_testbed.metrics import gaussian_kernel, ssim, ssim_per_frame

SKIMAGE_ARGS = {"channel_axis": -1, "data_range": 1.0, "gaussian_weights": True, "sigma": 1.5}


def _skimage(a: np.ndarray, b: np.ndarray) -> float:
    return float(structural_similarity(a, b, use_sample_covariance=False, **SKIMAGE_ARGS))


def test_kernel_is_scipys_gaussian_filter_kernel() -> None:
    impulse = np.zeros(11)
    impulse[5] = 1.0
    expected = gaussian_filter1d(impulse, sigma=1.5, truncate=3.5, mode="constant")  # skimage's truncate
    np.testing.assert_allclose(gaussian_kernel(11, 1.5, dtype=torch.float64).numpy(), expected, atol=1e-15)


def test_matches_skimage(image_pairs: dict[str, tuple[np.ndarray, np.ndarray]]) -> None:
    for name, (a, b) in image_pairs.items():
        expected = _skimage(a, b)
        assert ssim(a, b) == pytest.approx(expected, abs=1e-10), name  # float64 in, float64 arithmetic
        a32, b32 = a.astype(np.float32), b.astype(np.float32)
        assert ssim(a32, b32) == pytest.approx(expected, abs=1e-4), name
        assert ssim(torch.from_numpy(a32), torch.from_numpy(b32)) == pytest.approx(expected, abs=1e-4), name


def test_identical_images_score_one_and_order_does_not_matter(
    image_pairs: dict[str, tuple[np.ndarray, np.ndarray]],
) -> None:
    a, b = image_pairs["checker-blurred"]
    assert ssim(a, a) == pytest.approx(1.0, abs=1e-12)
    assert ssim(a, b) == pytest.approx(ssim(b, a), abs=1e-12)


def test_mask_keeps_windows_entirely_on_valid_pixels() -> None:
    rng = np.random.default_rng(3)
    target = rng.random((40, 50, 3))
    pred = np.clip(target + rng.normal(0, 0.1, target.shape), 0, 1)
    valid = np.ones((40, 50), dtype=bool)
    valid[5:20, 30:] = False
    _, full_map = structural_similarity(pred, target, use_sample_covariance=False, full=True, **SKIMAGE_ARGS)
    cropped = full_map[5:-5, 5:-5]  # skimage's own mean uses this crop
    inside = sliding_window_view(valid, (11, 11)).all(axis=(-2, -1))
    assert ssim(pred, target, mask=valid) == pytest.approx(float(cropped[inside].mean()), abs=1e-10)
    assert ssim(pred, target, mask=np.ones_like(valid)) == pytest.approx(ssim(pred, target), abs=1e-12)
    assert np.isnan(ssim(pred, target, mask=np.zeros_like(valid)))


def test_per_frame_batch_equals_single_images() -> None:
    rng = np.random.default_rng(4)
    target = rng.random((3, 30, 36, 3)).astype(np.float32)
    pred = np.clip(target + rng.normal(0, 0.2, target.shape), 0, 1).astype(np.float32)
    batch = ssim_per_frame(torch.from_numpy(pred), torch.from_numpy(target), gaussian_kernel())
    singles = [ssim(p, t) for p, t in zip(pred, target, strict=True)]
    assert batch.tolist() == pytest.approx(singles, abs=1e-6)


def test_rejects_images_smaller_than_the_window() -> None:
    with pytest.raises(ValueError, match="at least 11x11"):
        ssim(np.zeros((10, 40, 3)), np.zeros((10, 40, 3)))


@pytest.mark.parametrize(("window", "sigma"), [(10, 1.5), (0, 1.5), (11, 0.0)])
def test_kernel_rejects_bad_windows(window: int, sigma: float) -> None:
    with pytest.raises(ValueError, match="SSIM"):
        gaussian_kernel(window, sigma)
