"""Shared inputs of the metrics tests: seeded random and structured image pairs, the LPIPS fixtures."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from PIL import Image


def _structured(h: int, w: int) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Deterministic image pairs with structure: gradients, edges, texture, blur, shifts, tone changes."""
    y, x = np.mgrid[0:h, 0:w] / max(h, w)
    smooth = np.stack([0.5 + 0.4 * np.sin(9 * x + 2 * y), 0.5 + 0.3 * np.cos(7 * y), 0.2 + 0.6 * x], axis=-1)
    checker = np.repeat((((np.arange(h)[:, None] // 6) + (np.arange(w)[None, :] // 6)) % 2)[..., None], 3, -1)
    checker = 0.1 + 0.8 * checker
    blurred = (checker + np.roll(checker, 1, 0) + np.roll(checker, 1, 1) + np.roll(checker, (1, 1), (0, 1))) / 4
    black_band = smooth.copy()
    black_band[:, : w // 4] = 0.0  # a method that left a band unrendered
    return {
        "smooth-darker": (smooth, np.clip(smooth * 0.9, 0, 1)),
        "smooth-shifted": (smooth, np.roll(smooth, 2, axis=1)),
        "checker-blurred": (checker, blurred),
        "checker-inverted": (checker, 1.0 - checker),
        "smooth-black-band": (smooth, black_band),
        "constant-vs-constant": (np.full((h, w, 3), 0.3), np.full((h, w, 3), 0.6)),
        "identical": (smooth, smooth.copy()),
    }


@pytest.fixture(scope="session")
def image_pairs() -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Named float64 (H, W, 3) pairs in [0, 1]: seeded random ones of several sizes and noise levels,
    and structured ones."""
    rng = np.random.default_rng(20261213)
    pairs: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    for h, w, noise in ((32, 32, 0.02), (48, 71, 0.1), (64, 40, 0.3), (11, 11, 0.2)):
        a = rng.random((h, w, 3))
        pairs[f"random-{h}x{w}-noise{noise}"] = (a, np.clip(a + rng.normal(0, noise, a.shape), 0, 1))
    pairs["random-independent"] = (rng.random((40, 56, 3)), rng.random((40, 56, 3)))
    pairs.update(_structured(45, 60))
    return pairs


@pytest.fixture(scope="session")
def lpips_images(fixtures_dir: Path) -> dict[str, np.ndarray]:
    """The official LPIPS example images (ref, p0, p1) as float32 (64, 64, 3) arrays in [0, 1]."""
    folder = fixtures_dir / "lpips"
    return {
        name: np.asarray(Image.open(folder / f"ex_{name}.png").convert("RGB"), dtype=np.float32) / 255.0
        for name in ("ref", "p0", "p1")
    }
