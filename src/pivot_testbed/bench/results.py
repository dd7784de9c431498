"""Tidy results: one row per (run, frame), written as Parquet beside the run's manifest."""

from __future__ import annotations

import io
from pathlib import Path

import pandas as pd

from pivot_testbed.fsutil import atomic_write_bytes

RESULTS_FILE = "results.parquet"
DONE_FILE = "done.json"
MANIFEST_FILE = "manifest.json"
KEY_COLUMNS = ["benchmark", "scene", "method", "condition", "eval_condition", "intrinsics", "seed"]
FRAME_COLUMNS = ["trajectory", "frame_id", "role", "psnr", "ssim", "lpips"]
DISTANCE_COLUMNS = [
    *(f"chamfer_{poses}_{variant}" for poses in ("trajectory", "scored") for variant in ("t", "r", "tr")),
    *(f"nearest_{variant}" for variant in ("t", "r", "tr")),
]
"""Directed pose Chamfer distances to the training poses used: chamfer_trajectory_* = D(the frame's whole
trajectory -> training), as PIVOT v1 defines it; chamfer_scored_* = D(the scored frames of the frame's trajectory
and role -> training); nearest_*: the frame's own term."""
COLUMNS = KEY_COLUMNS + FRAME_COLUMNS + DISTANCE_COLUMNS


def write_table(path: Path, table: pd.DataFrame) -> None:
    buffer = io.BytesIO()
    table.to_parquet(buffer, index=False)
    atomic_write_bytes(path, buffer.getvalue())


def finished_runs(run_root: Path) -> list[Path]:
    """Run folders under `run_root` whose results are complete (their done marker is written last)."""
    return sorted(p.parent for p in run_root.rglob(DONE_FILE) if (p.parent / RESULTS_FILE).is_file())


def collect(run_root: Path) -> pd.DataFrame:
    """All finished runs' rows in one table (partial runs are never included)."""
    runs = finished_runs(run_root)
    if not runs:
        raise ValueError(f"{run_root}: no finished run (no {DONE_FILE} beside a {RESULTS_FILE})")
    tables = [pd.read_parquet(run / RESULTS_FILE) for run in runs]
    table = pd.concat(tables, ignore_index=True)
    missing = [c for c in COLUMNS if c not in table.columns]
    if missing:
        raise ValueError(f"{run_root}: results lack columns {missing}")
    return table.sort_values([*KEY_COLUMNS, "frame_id"], kind="stable").reset_index(drop=True)
