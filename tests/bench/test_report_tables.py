"""The report's delta tables: deltas against the reference condition and their paired confidence intervals."""

from __future__ import annotations

import math

import pandas as pd
import pytest

from pivot_testbed.bench.report import bm2_table, bm3_table


def _rows(benchmark: str, column: str, psnr_by_value: dict[str, list[float]], seed: int = 0) -> pd.DataFrame:
    """One row per frame: frame i of every condition is the same held-out frame."""
    records = []
    for value, psnrs in psnr_by_value.items():
        for i, psnr in enumerate(psnrs):
            record = {"benchmark": benchmark, "scene": "s", "method": "m", "seed": seed, "trajectory": "orbit"}
            record |= {"condition": "OO", "intrinsics": "optimized", "role": "seen"}
            record |= {column: value, "frame_id": i, "psnr": psnr, "ssim": 0.5, "lpips": 0.5}
            records.append(record)
    return pd.DataFrame(records)


def test_bm3_delta_and_its_paired_interval() -> None:
    rows = _rows("BM3", "intrinsics", {"optimized": [20.0, 25.0, 30.0], "calibrated": [19.0, 23.0, 27.0]})
    table = bm3_table(rows).set_index("intrinsics")
    assert table.loc["calibrated", "delta_psnr"] == pytest.approx(-2.0)
    # differences -1, -2, -3: sd 1, three frames, t(0.975, 2) = 4.3027
    assert table.loc["calibrated", "delta_psnr_ci95"] == pytest.approx(4.302653 / math.sqrt(3), rel=1e-6)
    assert table.loc["optimized", "delta_psnr_ci95"] == 0.0


def test_the_interval_pairs_frames_not_rows() -> None:
    """A constant offset is certain however much the frames differ from one another; shuffling rows changes
    nothing, and frames the reference lacks are left out."""
    rows = _rows("BM2", "condition", {"OO": [10.0, 30.0, 20.0, 40.0], "MM": [9.0, 29.0, 19.0, 39.0]})
    rows = rows.sample(frac=1.0, random_state=0)
    extra = _rows("BM2", "condition", {"MM": [0.0] * 5}).iloc[[4]]  # frame 4: MM only
    table = bm2_table(pd.concat([rows, extra])).set_index("condition")
    assert table.loc["MM", "delta_psnr_ci95"] == pytest.approx(0.0, abs=1e-12)


def test_seeds_pair_apart_and_one_frame_has_no_interval() -> None:
    rows = pd.concat(
        [
            _rows("BM2", "condition", {"OO": [20.0], "MM": [18.0]}, seed=0),
            _rows("BM2", "condition", {"OO": [21.0], "MM": [18.0]}, seed=1),
        ]
    )
    table = bm2_table(rows).set_index("condition")
    assert table.loc["MM", "delta_psnr"] == pytest.approx(-2.5)
    assert table.loc["MM", "delta_psnr_ci95"] == pytest.approx(
        12.706205 * math.sqrt(0.5) / math.sqrt(2), rel=1e-6
    )  # sd of -2, -3
    alone = bm2_table(_rows("BM2", "condition", {"OO": [20.0], "MM": [18.0]})).set_index("condition")
    assert math.isnan(alone.loc["MM", "delta_psnr_ci95"])
