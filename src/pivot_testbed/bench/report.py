"""`pivot bench report`: the paper's tables (Markdown, CSV, LaTeX), figures (PNG) and a report.md.

Tables: BM1 seen / unseen averages per scene and method; BM2 per pose condition with delta PSNR
against OO; BM3 per intrinsics with delta PSNR against optimized; and each per trajectory.
Each delta comes with `delta_psnr_ci95`, the half-width of its 95% confidence interval over the frames:
Student's t on the per-frame differences against the reference, frames paired by seed, trajectory
and frame id (BM2 and BM3 score the same held-out frames under every condition). It says whether a delta
is larger than the frame-to-frame scatter: with BM2's and BM3's few held-out frames it often is not.
Figures: the Chamfer-vs-LPIPS scatter per scene and method, the trajectory distance heatmap of each
scene, and qualitative grids (ground truth beside each condition's render of the same frame).
"""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from PIL import Image
from scipy import stats

from pivot_testbed.bench.evaluate import RENDER_SUFFIX
from pivot_testbed.bench.methods.oracle import OracleMethod
from pivot_testbed.bench.results import MANIFEST_FILE, collect, finished_runs, write_table
from pivot_testbed.distance.scene_matrix import scene_distances
from pivot_testbed.fsutil import atomic_write_text
from pivot_testbed.scene.enums import PoseSource
from pivot_testbed.scene.io import load_scene

METRICS = ["psnr", "ssim", "lpips"]
REPORT_FILE = "report.md"


def markdown_table(table: pd.DataFrame, digits: int = 3) -> str:
    """A GitHub Markdown table of a flat DataFrame (numbers rounded)."""
    header = "| " + " | ".join(str(c) for c in table.columns) + " |"
    rule = "| " + " | ".join("---" for _ in table.columns) + " |"
    rows = []
    for values in table.itertuples(index=False):
        cells = [f"{v:.{digits}f}" if isinstance(v, float) else str(v) for v in values]
        rows.append("| " + " | ".join(cells) + " |")
    return "\n".join([header, rule, *rows])


def _means(rows: pd.DataFrame, by: list[str]) -> pd.DataFrame:
    grouped = rows.groupby(by, sort=False)
    table = grouped[METRICS].mean().reset_index()
    table.insert(len(by), "frames", grouped.size().to_numpy())
    return table


ROLE_ORDER = ("seen", "unseen")
POSE_ORDER = ("OO", "OM", "MO", "MM", "TT")
INTRINSICS_ORDER = ("optimized", "calibrated", "true")
"""The paper's row order within each scene and method (values not listed follow, by name)."""


def _in_order(table: pd.DataFrame, column: str, order: tuple[str, ...]) -> pd.DataFrame:
    rank = table[column].map({value: i for i, value in enumerate(order)}).fillna(len(order))
    ordered = table.assign(_rank=rank).sort_values(["scene", "method", "_rank", column], kind="stable")
    return ordered.drop(columns="_rank").reset_index(drop=True)


def bm1_table(rows: pd.DataFrame) -> pd.DataFrame:
    """Seen vs unseen averages per scene and method (BM1)."""
    return _in_order(_means(rows[rows.benchmark == "BM1"], ["scene", "method", "role"]), "role", ROLE_ORDER)


def _delta_table(
    rows: pd.DataFrame, benchmark: str, column: str, order: tuple[str, ...], reference: str
) -> pd.DataFrame:
    part = rows[rows.benchmark == benchmark]
    table = _in_order(_means(part, ["scene", "method", column]), column, order)
    base = table[table[column] == reference].set_index(["scene", "method"])["psnr"]
    keys = pd.MultiIndex.from_frame(table[["scene", "method"]])
    table["delta_psnr"] = table["psnr"].to_numpy() - base.reindex(keys).to_numpy()
    table["delta_psnr_ci95"] = [
        _paired_ci95(part, column, reference, *key)
        for key in table[["scene", "method", column]].itertuples(index=False)
    ]
    return table


PAIRED_BY = ["seed", "trajectory", "frame_id"]


def _paired_ci95(part: pd.DataFrame, column: str, reference: str, scene: str, method: str, value: str) -> float:
    """Half-width of the 95% interval of the mean PSNR difference of `value` against `reference` over the frames
    both scored (NaN with fewer than two such frames)."""
    mine = part[(part.scene == scene) & (part.method == method)]

    def psnr_of(chosen: str) -> pd.Series:
        return mine[mine[column] == chosen].groupby(PAIRED_BY)["psnr"].mean()

    differences = (psnr_of(value) - psnr_of(reference)).dropna()
    differences = differences[np.isfinite(differences)]
    if len(differences) < 2:
        return float("nan")
    spread = float(differences.std(ddof=1)) / np.sqrt(len(differences))
    return float(stats.t.ppf(0.975, len(differences) - 1) * spread)


def bm2_table(rows: pd.DataFrame) -> pd.DataFrame:
    """Per pose condition, with delta PSNR against OO (BM2)."""
    return _delta_table(rows, "BM2", "condition", POSE_ORDER, "OO")


def bm3_table(rows: pd.DataFrame) -> pd.DataFrame:
    """Per intrinsics source, with delta PSNR against optimized (BM3)."""
    return _delta_table(rows, "BM3", "intrinsics", INTRINSICS_ORDER, "optimized")


def per_trajectory_table(rows: pd.DataFrame) -> pd.DataFrame:
    by = ["benchmark", "scene", "method", "condition", "intrinsics", "trajectory", "role"]
    table = _means(rows, by)
    chamfer = rows.groupby(by, sort=False)[["chamfer_t", "chamfer_r", "chamfer_tr"]].first().reset_index()
    return table.merge(chamfer, on=by)


def _write_tables(out: Path, name: str, table: pd.DataFrame) -> str:
    table.to_csv(out / f"{name}.csv", index=False)
    atomic_write_text(out / f"{name}.tex", table.to_latex(index=False, float_format="%.3f"))
    markdown = markdown_table(table)
    atomic_write_text(out / f"{name}.md", markdown + "\n")
    return markdown


def scatter_figure(rows: pd.DataFrame, path: Path) -> None:
    """Chamfer distance (tr) of each evaluation trajectory vs its LPIPS, seen and unseen apart (BM1)."""
    part = rows[rows.benchmark == "BM1"]
    groups = list(part.groupby(["scene", "method"]))
    fig, axes = plt.subplots(1, max(1, len(groups)), figsize=(5 * max(1, len(groups)), 4), squeeze=False)
    for ax, ((scene, method), data) in zip(axes[0], groups, strict=False):
        per = data.groupby(["trajectory", "role"]).agg(chamfer=("chamfer_tr", "first"), lpips=("lpips", "mean"))
        for role, colour in (("seen", "tab:blue"), ("unseen", "tab:red")):
            points = per.xs(role, level="role") if role in per.index.get_level_values("role") else None
            if points is None:
                continue
            ax.scatter(points["chamfer"], points["lpips"], c=colour, label=role)
            for name, point in points.iterrows():
                ax.annotate(str(name), (point["chamfer"], point["lpips"]), fontsize=7, alpha=0.7)
        ax.set_xlabel("directed pose Chamfer distance D(eval -> train), tr")
        ax.set_ylabel("LPIPS (mean per trajectory)")
        ax.set_title(f"{scene} / {method}")
        ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def heatmap_figure(scene_dir: Path, path: Path) -> bool:
    """The scene's stored t / r / tr matrices of optimized poses (this package's, not PIVOT v1's recorded ones);
    a scene storing none gets them computed as `pivot distance` does. False when there is nothing to draw
    (no registered frame)."""
    scene = load_scene(scene_dir)
    ours = [d for d in scene.distances if d.computed_by == "pivot_testbed"] or scene.distances
    matrices = [d for d in ours if d.pose_source.value == "optimized"] or ours
    if not matrices:
        try:
            matrices = scene_distances(scene, source=PoseSource.OPTIMIZED).to_records()
        except ValueError:
            return False
    fig, axes = plt.subplots(1, len(matrices), figsize=(5.5 * len(matrices), 5), squeeze=False)
    for ax, record in zip(axes[0], matrices, strict=True):
        image = ax.imshow(np.array(record.values), cmap="viridis")
        ax.set_xticks(range(len(record.columns)), record.columns, rotation=90, fontsize=7)
        ax.set_yticks(range(len(record.rows)), record.rows, fontsize=7)
        ax.set_title(f"D(row -> column), d_{record.variant}, {record.pose_source.value}")
        fig.colorbar(image, ax=ax, shrink=0.7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return True


def qualitative_grid(run_root: Path, rows: pd.DataFrame, benchmark: str, column: str, path: Path) -> bool:
    """Ground truth beside each condition's render of one frame every condition evaluated: a row per method,
    for the first scene (by name) and its lowest seed."""
    part = rows[rows.benchmark == benchmark]
    if part.empty:
        return False
    scene = sorted(part.scene.unique())[0]
    part = part[(part.scene == scene) & (part.seed == part[part.scene == scene].seed.min())]
    per_frame = part.groupby("frame_id")[[column, "method"]].nunique()
    everywhere = (per_frame[column] == part[column].nunique()) & (per_frame["method"] == part.method.nunique())
    common = per_frame[everywhere].index
    if common.empty:
        return False
    frame_id = sorted(common)[len(common) // 2]
    runs: dict[tuple[str, str], Path] = {}
    for run in finished_runs(run_root):
        record = json.loads((run / MANIFEST_FILE).read_text())["run"]
        if record["benchmark"] == benchmark and record["scene"] == scene and record["seed"] == part.seed.iloc[0]:
            runs[(record["method"], record["condition"] if column == "condition" else record["intrinsics"])] = run
    order = {value: i for i, value in enumerate(POSE_ORDER if column == "condition" else INTRINSICS_ORDER)}
    methods = sorted({m for m, _ in runs})
    labels = sorted({c for _, c in runs}, key=lambda label: (order.get(label, len(order)), label))
    first = runs[(methods[0], labels[0])]
    cameras = json.loads((first / "export" / "eval_cameras.json").read_text())["cameras"]
    truth_image = next(c for c in cameras if c["id"] == frame_id)["image"]
    truth = Image.open(first / "export" / truth_image).convert("RGB")
    fig, axes = plt.subplots(
        len(methods), len(labels) + 1, figsize=(3.6 * (len(labels) + 1), 2.6 * len(methods)), squeeze=False
    )
    for row, method in zip(axes, methods, strict=True):
        row[0].imshow(truth)
        row[0].set_title("ground truth", fontsize=9)
        for ax, label in zip(row[1:], labels, strict=True):
            rendered = runs.get((method, label))
            if rendered is not None:
                ax.imshow(Image.open(rendered / "renders" / f"{frame_id}{RENDER_SUFFIX}").convert("RGB"))
            ax.set_title(f"{method}: {label}", fontsize=9)
        for ax in row:
            ax.axis("off")
    fig.suptitle(f"{benchmark} on {scene}: {frame_id}", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return True


ORACLE_NOTE = (
    f"The `{OracleMethod.name}` rows are not a reconstruction: the synthetic scene's true world, ray-traced through "
    "each condition's evaluation cameras. Their deltas are what the condition's camera errors cost when "
    "nothing adapts to them; a trained method absorbs part of that near its training views."
)


DELTA_NOTE = (
    "`delta_psnr_ci95`: half-width of the delta's 95% confidence interval, Student's t over the per-frame "
    "differences against the reference (frames paired by seed, trajectory and frame id); a delta inside it "
    "is within the frames' scatter."
)


def write_report(run_root: Path) -> Path:
    """Collect the finished runs and write tables, figures and report.md under `run_root/report/`."""
    rows = collect(run_root)
    write_table(run_root / "results.parquet", rows)
    out = run_root / "report"
    out.mkdir(exist_ok=True)
    sections = ["# PIVOT benchmark report", "", f"{len(rows)} evaluated frames from `{run_root}`.", ""]
    if (rows.method == OracleMethod.name).any():
        sections += [ORACLE_NOTE, ""]
    if rows.benchmark.isin(["BM2", "BM3"]).any():
        sections += [DELTA_NOTE, ""]
    tables = {
        "bm1_seen_unseen": ("BM1: seen vs unseen trajectories", bm1_table(rows)),
        "bm2_poses": ("BM2: pose sources (delta PSNR vs OO)", bm2_table(rows)),
        "bm3_intrinsics": ("BM3: intrinsics (delta PSNR vs optimized)", bm3_table(rows)),
        "per_trajectory": ("Per trajectory", per_trajectory_table(rows)),
    }
    for name, (title, table) in tables.items():
        if table.empty:
            continue
        sections += [f"## {title}", "", _write_tables(out, name, table), "", f"(`report/{name}.csv`, `.tex`)", ""]
    figures = ["## Figures", ""]
    if (rows.benchmark == "BM1").any():
        scatter_figure(rows, out / "bm1_chamfer_vs_lpips.png")
        figures += ["![Chamfer vs LPIPS](report/bm1_chamfer_vs_lpips.png)", ""]
    for scene_path in sorted(
        {json.loads((r / MANIFEST_FILE).read_text())["scene"]["path"] for r in finished_runs(run_root)}
    ):
        name = Path(scene_path).name
        if heatmap_figure(Path(scene_path), out / f"distances_{name}.png"):
            figures += [f"![trajectory distances of {name}](report/distances_{name}.png)", ""]
    for benchmark, column in (("BM2", "condition"), ("BM3", "intrinsics")):
        if qualitative_grid(run_root, rows, benchmark, column, out / f"{benchmark.lower()}_qualitative.png"):
            figures += [f"![{benchmark} renders](report/{benchmark.lower()}_qualitative.png)", ""]
    path = run_root / REPORT_FILE
    atomic_write_text(path, "\n".join(sections + figures))
    return path
