"""The report's tables: deltas on exactly the frames of their intervals, BM1's trajectory bootstrap, the
under-powered mark, the Chamfer-metric Spearman correlation and the sentences that claim an ordering."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from pivot_testbed.bench.report import (
    CHAMFER_COLUMNS,
    UNDER_POWERED,
    bm1_table,
    bm2_table,
    bm3_table,
    chamfer_correlation_table,
    ordering_lines,
    per_trajectory_table,
)
from pivot_testbed.bench.spec import parse_spec


def _record(benchmark: str, **values: object) -> dict[str, object]:
    record: dict[str, object] = {"benchmark": benchmark, "scene": "s", "method": "m", "seed": 0}
    record |= {"trajectory": "orbit", "condition": "OO", "eval_condition": "OO", "intrinsics": "optimized"}
    record |= {"role": "seen", "ssim": 0.5, "lpips": 0.5, "chamfer_trajectory_tr": 0.0, "chamfer_scored_tr": 0.0}
    return record | values


def _rows(benchmark: str, column: str, psnr_by_value: dict[str, list[float]], seed: int = 0) -> pd.DataFrame:
    """One row per frame: frame i of every condition is the same held-out frame."""
    records = []
    for value, psnrs in psnr_by_value.items():
        for i, psnr in enumerate(psnrs):
            values = {column: value, "frame_id": i, "psnr": psnr, "seed": seed}
            if column == "condition":
                values["eval_condition"] = value
            records.append(_record(benchmark, **values))
    return pd.DataFrame(records)


def test_bm3_delta_and_its_paired_interval() -> None:
    rows = _rows("BM3", "intrinsics", {"optimized": [20.0, 25.0, 30.0], "calibrated": [19.0, 23.0, 27.0]})
    table = bm3_table(rows).set_index("intrinsics")
    assert table.loc["calibrated", "delta_psnr"] == pytest.approx(-2.0)
    # differences -1, -2, -3: sd 1, three frames, t(0.975, 2) = 4.3027
    assert table.loc["calibrated", "delta_psnr_ci95"] == pytest.approx(4.302653 / math.sqrt(3), rel=1e-6)
    assert table.loc["optimized", "delta_psnr_ci95"] == 0.0
    assert table.loc["calibrated", "delta_ssim"] == 0.0 and table.loc["calibrated", "paired_frames"] == 3


def test_an_extra_frame_changes_neither_the_delta_nor_its_interval() -> None:
    """MM scored one frame OO did not (e.g. `unregistered = drop` left it out of OO): the delta is the mean of
    the paired differences, on the same frames as its interval, whatever that frame scored."""
    paired = _rows("BM2", "condition", {"OO": [20.0, 24.0, 22.0, 30.0], "MM": [18.0, 21.0, 21.0, 26.0]})
    tables = []
    for extra_psnr in (5.0, 45.0):
        extra = pd.DataFrame([_record("BM2", condition="MM", eval_condition="MM", frame_id=4, psnr=extra_psnr)])
        tables.append(bm2_table(pd.concat([paired, extra], ignore_index=True)).set_index("condition"))
    low, high = tables
    assert low.loc["MM", "frames"] == 5 and low.loc["MM", "paired_frames"] == 4
    assert low.loc["MM", "delta_psnr"] == pytest.approx(-2.5)  # differences -2, -3, -1, -4
    assert high.loc["MM", "delta_psnr"] == pytest.approx(-2.5)
    assert low.loc["MM", "delta_psnr_ci95"] == pytest.approx(high.loc["MM", "delta_psnr_ci95"])
    assert low.loc["MM", "delta_psnr_ci95"] == pytest.approx(3.182446 * np.std([-2, -3, -1, -4], ddof=1) / 2)
    assert low.loc["MM", "psnr"] != pytest.approx(high.loc["MM", "psnr"])  # the means are over all frames


def test_the_interval_pairs_frames_not_rows() -> None:
    """A constant offset is certain however much the frames differ from one another; shuffling rows changes
    nothing, and frames the reference lacks are left out."""
    rows = _rows("BM2", "condition", {"OO": [10.0, 30.0, 20.0, 40.0], "MM": [9.0, 29.0, 19.0, 39.0]})
    rows = rows.sample(frac=1.0, random_state=0)
    extra = _rows("BM2", "condition", {"MM": [0.0] * 5}).iloc[[4]]  # frame 4: MM only
    table = bm2_table(pd.concat([rows, extra])).set_index("condition")
    assert table.loc["MM", "delta_psnr_ci95"] == pytest.approx(0.0, abs=1e-12)
    assert table.loc["MM", "delta_psnr"] == pytest.approx(-1.0)


def test_a_condition_scored_at_reference_poses_is_a_row_of_its_own() -> None:
    rows = _rows("BM2", "condition", {"OO": [20.0, 22.0], "MM": [15.0, 16.0]})
    at_reference = rows[rows.condition == "MM"].assign(eval_condition="OO", psnr=[19.0, 21.0])
    table = bm2_table(pd.concat([rows, at_reference], ignore_index=True)).set_index("condition")
    assert table.loc["MM", "delta_psnr"] == pytest.approx(-5.5)
    assert table.loc["MM-evalOO", "delta_psnr"] == pytest.approx(-1.0)
    assert table.loc["MM-evalOO", "paired_frames"] == 2
    chamfer = {name: 0.0 for name in CHAMFER_COLUMNS}
    trajectories = per_trajectory_table(pd.concat([rows, at_reference], ignore_index=True).assign(**chamfer))
    by_condition = trajectories.set_index("condition")
    assert by_condition.loc["MM", "frames"] == 2 and by_condition.loc["MM-evalOO", "frames"] == 2  # not pooled
    assert by_condition.loc["MM-evalOO", "psnr"] == pytest.approx(20.0)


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


SPEC = """
name = "few"
[benchmarks.BM2]
train = ["orbit_*"]
min_paired_frames = {minimum}
conditions = [{{ poses = "OO" }}, {{ poses = "MM" }}]
"""


def test_a_bm2_with_fewer_paired_frames_than_its_minimum_is_under_powered() -> None:
    rng = np.random.default_rng(0)
    reference = rng.normal(20.0, 2.0, 12)
    rows = _rows("BM2", "condition", {"OO": list(reference), "MM": list(reference - 1.0 + rng.normal(0, 0.3, 12))})
    marks = {}
    for minimum in (12, 13):
        spec = parse_spec(SPEC.format(minimum=minimum), "few.toml")
        table = bm2_table(rows, spec.benchmarks["BM2"].min_paired_frames).set_index("condition")
        marks[minimum] = table["power"].to_dict()
    assert marks[12] == {"OO": "ok", "MM": "ok"}
    assert marks[13] == {"OO": UNDER_POWERED, "MM": UNDER_POWERED}
    assert (
        parse_spec(SPEC.replace("min_paired_frames = {minimum}\n", "").format(), "x")
        .benchmarks["BM2"]
        .min_paired_frames
        == 30
    )
    with pytest.raises(ValueError, match="min_paired_frames"):
        parse_spec(SPEC.format(minimum=1), "one.toml")


def _bm1_rows(seen: dict[str, list[float]], unseen: dict[str, list[float]]) -> pd.DataFrame:
    records = []
    for role, groups in (("seen", seen), ("unseen", unseen)):
        for trajectory, psnrs in groups.items():
            for i, psnr in enumerate(psnrs):
                records.append(
                    _record("BM1", role=role, trajectory=trajectory, frame_id=f"{trajectory}/{i}", psnr=psnr)
                )
    return pd.DataFrame(records)


def _trajectories(prefix: str, means: list[float], frames: int, rng: np.random.Generator) -> dict[str, list[float]]:
    return {f"{prefix}{i}": list(mean + rng.normal(0.0, 0.5, frames)) for i, mean in enumerate(means)}


def test_bm1_gap_has_a_trajectory_bootstrap_interval() -> None:
    rng = np.random.default_rng(1)
    clear = _bm1_rows(
        _trajectories("s", [20, 20.5, 19.5, 20.2], 10, rng), _trajectories("u", [17, 16.5, 17.5], 12, rng)
    )
    table = bm1_table(clear).set_index("role")
    assert table.loc["seen", "trajectories"] == 4 and table.loc["unseen", "trajectories"] == 3
    assert table.loc["seen", "frames"] == 40 and table.loc["unseen", "frames"] == 36
    gap = table.loc["unseen"]
    assert gap["delta_psnr"] == pytest.approx(table.loc["unseen", "psnr"] - table.loc["seen", "psnr"])
    assert gap["delta_psnr_ci95_low"] < gap["delta_psnr"] < gap["delta_psnr_ci95_high"] < 0.0  # excludes zero
    assert (table["power"] == "ok").all()
    lines = ordering_lines({"bm1": bm1_table(clear)})
    assert "unseen worse than seen in PSNR" in lines[0] and "4 trajectories" in lines[0]


def test_bm1_interval_resamples_trajectories_not_frames() -> None:
    """Trajectories that differ among themselves (19 to 21 dB) but not by group: many frames per trajectory
    do not make the gap certain, as a frame bootstrap would."""
    rng = np.random.default_rng(2)
    mixed = _bm1_rows(_trajectories("s", [19, 21, 20.3], 40, rng), _trajectories("u", [21, 19, 19.8], 40, rng))
    gap = bm1_table(mixed, min_paired_frames=30).set_index("role").loc["unseen"]
    assert gap["delta_psnr_ci95_low"] < 0.0 < gap["delta_psnr_ci95_high"]
    assert gap["delta_psnr_ci95_high"] - gap["delta_psnr_ci95_low"] > 1.0
    line = ordering_lines({"bm1": bm1_table(mixed)})[0]
    assert "unseen vs seen in PSNR: not resolved at n = 240 frames" in line
    few = bm1_table(_bm1_rows({"s0": [20.0] * 40}, {"u0": [18.0] * 20, "u1": [17.0] * 20}))
    assert (few["power"] == UNDER_POWERED).all()  # one seen trajectory
    assert math.isnan(few.set_index("role").loc["unseen", "delta_psnr_ci95_low"])


def _correlation_rows(chamfer: list[float], psnr: list[float]) -> pd.DataFrame:
    records = []
    for i, (distance, value) in enumerate(zip(chamfer, psnr, strict=True)):
        for frame in range(3):  # three frames per trajectory, one distance
            records.append(
                _record(
                    "BM1",
                    role="unseen",
                    trajectory=f"t{i}",
                    frame_id=f"t{i}/{frame}",
                    psnr=value + 0.01 * frame,
                    lpips=0.1 + distance,
                    chamfer_trajectory_tr=distance,
                )
            )
    return pd.DataFrame(records)


def test_spearman_of_chamfer_and_metrics_with_its_interval() -> None:
    distances = [0.1, 0.3, 0.2, 0.5, 0.4, 0.8, 0.6, 0.7]
    monotone = chamfer_correlation_table(_correlation_rows(distances, [30.0 - 10 * d for d in distances]))
    table = monotone.set_index("metric")
    assert table.loc["psnr", "spearman_rho"] == pytest.approx(-1.0)
    assert table.loc["lpips", "spearman_rho"] == pytest.approx(1.0)
    assert table.loc["psnr", "trajectories"] == 8
    assert table.loc["psnr", "rho_ci95_high"] < 0.0 < table.loc["lpips", "rho_ci95_low"]
    assert math.isnan(table.loc["ssim", "spearman_rho"])  # SSIM constant: no rank correlation
    lines = ordering_lines({"correlation": monotone})
    assert any("PSNR falls with chamfer_trajectory_tr" in line for line in lines)
    rng = np.random.default_rng(0)
    unrelated = chamfer_correlation_table(
        _correlation_rows(distances, list(rng.permutation([20, 22, 21, 25, 19, 24, 23, 18])))
    )
    psnr = unrelated.set_index("metric").loc["psnr"]
    assert psnr["rho_ci95_low"] < 0.0 < psnr["rho_ci95_high"]
    assert any(
        "chamfer_trajectory_tr vs PSNR: not resolved at n = 8 trajectories" in line
        for line in ordering_lines({"correlation": unrelated})
    )
