"""Sub-batching on CPU: slices cover every frame, and results do not depend on how frames are grouped."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from pivot_testbed.metrics import ImageMetrics, batching
from pivot_testbed.metrics.batching import CPU_TEMPORARY_BUDGET, sub_batches


def test_slices_cover_the_frames_in_order_within_the_budget() -> None:
    cpu = torch.device("cpu")
    parts = sub_batches(10, CPU_TEMPORARY_BUDGET // 4, cpu)
    assert parts == [slice(0, 4), slice(4, 8), slice(8, 10)]
    assert sub_batches(3, 10 * CPU_TEMPORARY_BUDGET, cpu) == [slice(0, 1), slice(1, 2), slice(2, 3)]
    assert sub_batches(0, 1, cpu) == []
    assert sub_batches(10, 10 * CPU_TEMPORARY_BUDGET, torch.device("meta")) == [slice(0, 10)]


def test_results_do_not_depend_on_the_budget(monkeypatch: pytest.MonkeyPatch) -> None:
    rng = np.random.default_rng(6)
    target = rng.random((5, 40, 48, 3)).astype(np.float32)
    pred = np.clip(target + rng.normal(0, 0.1, target.shape), 0, 1).astype(np.float32)
    valid = np.ones((5, 40, 48), dtype=bool)
    valid[:, 25:, 30:] = False
    whole = ImageMetrics().compute(pred, target, mask=valid)
    monkeypatch.setattr(batching, "CPU_TEMPORARY_BUDGET", 1)  # one frame per call everywhere
    single = ImageMetrics().compute(pred, target, mask=valid)
    for a, b in zip(whole, single, strict=True):
        assert a.as_dict() == pytest.approx(b.as_dict(), abs=1e-6)
