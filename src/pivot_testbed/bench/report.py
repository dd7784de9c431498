"""`pivot bench report`: the paper's tables (Markdown, CSV, LaTeX), figures (PNG) and a report.md.

Tables: BM1 seen / unseen averages per scene and method; BM2 per pose condition with deltas against OO; BM3 per
intrinsics with deltas against optimized; each per trajectory; and the Spearman correlation of the Chamfer
distance with each metric. Every delta rests on exactly the frames of its interval (`bench.stats`):
- BM2 / BM3: per metric, the mean of the per-frame differences against the reference over the frames both
  scored (paired by seed, trajectory and frame id: `paired_frames`), with the Student t half-width
  `delta_<metric>_ci95`;
- BM1: unseen minus seen, the difference of the two groups' frame means, with a 95% bootstrap interval
  (`delta_<metric>_ci95_low/high`) that resamples trajectories within each group (2,000 draws, seed 0);
- a row resting on fewer frames than its benchmark's `min_paired_frames` is marked `under-powered`.
report.md states an ordering only where its interval excludes zero, otherwise "not resolved at n = ...".
Figures: the Chamfer-vs-LPIPS scatter per scene and method, the trajectory distance heatmap of each
scene, and qualitative grids (ground truth beside each condition's render of the same frame).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from PIL import Image

from pivot_testbed.bench.evaluate import RENDER_SUFFIX
from pivot_testbed.bench.methods.oracle import OracleMethod
from pivot_testbed.bench.methods.protocol import read_eval_cameras
from pivot_testbed.bench.results import collect, finished_runs, write_table
from pivot_testbed.bench.run_documents import read_run_manifest
from pivot_testbed.bench.spec import DEFAULT_MIN_PAIRED_FRAMES
from pivot_testbed.bench.stats import (
    Interval,
    cluster_bootstrap_difference,
    correlation_clause,
    ordering_clause,
    paired_delta,
    spearman_bootstrap,
)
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
POSE_ORDER = ("OO", "OM", "MO", "MM", "TT", "OO-evalref", "OM-evalref", "MO-evalref", "MM-evalref")
INTRINSICS_ORDER = ("optimized", "calibrated", "true")
"""The paper's row order within each scene and method (values not listed follow, by name)."""
UNDER_POWERED = "under-powered"
POWERED = "ok"


def _in_order(table: pd.DataFrame, column: str, order: tuple[str, ...]) -> pd.DataFrame:
    rank = table[column].map({value: i for i, value in enumerate(order)}).fillna(len(order))
    ordered = table.assign(_rank=rank).sort_values(["scene", "method", "_rank", column], kind="stable")
    return ordered.drop(columns="_rank").reset_index(drop=True)


def _reused(rows: pd.DataFrame) -> pd.Series:
    """`-reused` where a run paired the optimized poses with intrinsics they were not fitted with."""
    if "pose_fit" not in rows.columns:
        return pd.Series("", index=rows.index)
    return pd.Series(np.where(rows["pose_fit"] == "reused", "-reused", ""), index=rows.index)


def bm2_labels(rows: pd.DataFrame) -> pd.Series:
    """BM2's row label: the training pose condition, with `-eval<code>` where the evaluation poses differ
    (`-evalref`: scored at the reference evaluation cameras), so such a run is a row of its own, compared with OO on
    the same held-out frames."""
    evaluated = rows["eval_condition"].fillna(rows["condition"])
    suffix = np.where(evaluated != rows["condition"], "-eval" + evaluated.astype(str), "")
    return rows["condition"].astype(str) + suffix + _reused(rows)


def bm3_labels(rows: pd.DataFrame) -> pd.Series:
    """BM3's row label: the intrinsics source, with `-<poses>` where the poses are not OO's and `-reused` where
    the optimized poses were not refit with the intrinsics."""
    evaluated = rows["eval_condition"].fillna(rows["condition"])
    poses = rows["condition"].astype(str) + np.where(
        evaluated != rows["condition"], "-eval" + evaluated.astype(str), ""
    )
    return rows["intrinsics"].astype(str) + np.where(poses != "OO", "-" + poses, "") + _reused(rows)


PAIRED_BY = ["seed", "trajectory", "frame_id"]


def paired_differences(part: pd.DataFrame, column: str, value: str, reference: str) -> pd.DataFrame:
    """Per frame both `value` and `reference` scored (paired by seed, trajectory and frame id), `value` minus
    `reference` in every metric; frames where either has a non-finite metric are left out, so every metric's
    delta rests on the same frames."""

    def scores(chosen: str) -> pd.DataFrame:
        return part[part[column] == chosen].groupby(PAIRED_BY)[METRICS].mean()

    mine, theirs = scores(value), scores(reference)
    common = mine.index.intersection(theirs.index)
    differences = mine.loc[common] - theirs.loc[common]
    finite = np.isfinite(mine.loc[common].to_numpy()).all(axis=1) & np.isfinite(theirs.loc[common].to_numpy()).all(
        axis=1
    )
    return differences[finite]


def _power(frames: int, minimum: int) -> str:
    return POWERED if frames >= minimum else UNDER_POWERED


def _delta_table(
    rows: pd.DataFrame,
    benchmark: str,
    column: str,
    labels: pd.Series,
    order: tuple[str, ...],
    reference: str,
    min_paired_frames: int,
) -> pd.DataFrame:
    """Means per label, and per metric the mean paired difference against `reference` with its Student t
    half-width (`delta_<metric>_ci95`), over exactly the `paired_frames` both scored."""
    selected = rows.benchmark == benchmark
    part = rows[selected].assign(**{column: labels[selected]})
    table = _in_order(_means(part, ["scene", "method", column]), column, order)
    records = []
    for scene, method, value in table[["scene", "method", column]].itertuples(index=False):
        mine = part[(part.scene == scene) & (part.method == method)]
        differences = paired_differences(mine, column, value, reference)
        record: dict[str, object] = {"paired_frames": len(differences)}
        for metric in METRICS:
            delta = paired_delta(differences[metric].to_numpy())
            record[f"delta_{metric}"] = delta.estimate
            record[f"delta_{metric}_ci95"] = 0.0 if value == reference and len(differences) else delta.half_width
        record["power"] = _power(len(differences), min_paired_frames)
        records.append(record)
    return pd.concat([table, pd.DataFrame(records, index=table.index)], axis=1)


def bm1_table(rows: pd.DataFrame, min_paired_frames: int = DEFAULT_MIN_PAIRED_FRAMES) -> pd.DataFrame:
    """Seen vs unseen averages per scene and method (BM1), with the number of frames and trajectories of each
    group. The unseen row carries, per metric, unseen minus seen (the difference of the two groups' frame means)
    and its 95% bootstrap interval resampling trajectories within each group (`cluster_bootstrap_difference`);
    the seen row is the reference (0). Both rows are under-powered when either group has fewer than
    `min_paired_frames` frames or fewer than two trajectories."""
    part = rows[rows.benchmark == "BM1"]
    table = _in_order(_means(part, ["scene", "method", "role"]), "role", ROLE_ORDER)
    trajectories = part.groupby(["scene", "method", "role"])["trajectory"].nunique()
    table.insert(4, "trajectories", [trajectories[tuple(key)] for key in table[["scene", "method", "role"]].to_numpy()])
    records = []
    for scene, method, role in table[["scene", "method", "role"]].itertuples(index=False):
        mine = part[(part.scene == scene) & (part.method == method)]
        seen, unseen = mine[mine.role == "seen"], mine[mine.role == "unseen"]
        groups = (seen.groupby("trajectory"), unseen.groupby("trajectory"))
        enough = all(len(g) >= min_paired_frames and g.trajectory.nunique() >= 2 for g in (seen, unseen))
        record: dict[str, object] = {}
        for metric in METRICS:
            if role == "unseen":
                gap = cluster_bootstrap_difference(
                    [g[metric].to_numpy() for _, g in groups[1]], [g[metric].to_numpy() for _, g in groups[0]]
                )
            else:
                gap = Interval(0.0, 0.0, 0.0, len(seen))
            record |= {f"delta_{metric}": gap.estimate}
            record |= {f"delta_{metric}_ci95_low": gap.low, f"delta_{metric}_ci95_high": gap.high}
        record["power"] = POWERED if enough else UNDER_POWERED
        records.append(record)
    return pd.concat([table, pd.DataFrame(records, index=table.index)], axis=1)


def bm2_table(rows: pd.DataFrame, min_paired_frames: int = DEFAULT_MIN_PAIRED_FRAMES) -> pd.DataFrame:
    """Per pose condition (`bm2_labels`), with deltas against OO on the paired frames (BM2)."""
    return _delta_table(rows, "BM2", "condition", bm2_labels(rows), POSE_ORDER, "OO", min_paired_frames)


def bm3_table(rows: pd.DataFrame, min_paired_frames: int = DEFAULT_MIN_PAIRED_FRAMES) -> pd.DataFrame:
    """Per intrinsics source (`bm3_labels`), with deltas against optimized on the paired frames (BM3)."""
    return _delta_table(rows, "BM3", "intrinsics", bm3_labels(rows), INTRINSICS_ORDER, "optimized", min_paired_frames)


CHAMFER_COLUMNS = [f"chamfer_{part}_{v}" for part in ("trajectory", "scored") for v in ("t", "r", "tr")]
CORRELATION_DISTANCE = "chamfer_trajectory_tr"
"""The distance the report correlates with the metrics: the paper's D(whole evaluation trajectory -> training)."""


def per_trajectory_table(rows: pd.DataFrame) -> pd.DataFrame:
    """Means per trajectory and role of every run kind: `condition` is labelled as in BM2 (`bm2_labels`), so a
    run scored at the reference cameras or with reused poses is a row of its own, not pooled with its sibling."""
    labelled = rows.assign(condition=bm2_labels(rows))
    by = ["benchmark", "scene", "method", "condition", "intrinsics", "trajectory", "role"]
    table = _means(labelled, by)
    chamfer = labelled.groupby(by, sort=False)[CHAMFER_COLUMNS].first().reset_index()
    return table.merge(chamfer, on=by)


def _trajectory_points(data: pd.DataFrame) -> pd.DataFrame:
    """One point per BM1 (trajectory, role): its Chamfer distance and mean metrics over its frames (seeds
    pooled; the distance averaged over seeds, whose held-out draws differ)."""
    per_seed = data.groupby(["trajectory", "role", "seed"])[CORRELATION_DISTANCE].first()
    metrics = data.groupby(["trajectory", "role"])[METRICS].mean()
    return metrics.join(per_seed.groupby(["trajectory", "role"]).mean().rename("chamfer"))


def chamfer_correlation_table(rows: pd.DataFrame) -> pd.DataFrame:
    """Spearman's rho of the Chamfer distance with PSNR / SSIM / LPIPS per scene and method, over BM1's
    trajectories (seen and unseen), with a 95% bootstrap interval resampling those trajectories
    (`spearman_bootstrap`: one point per trajectory, since a trajectory has one distance)."""
    part = rows[rows.benchmark == "BM1"]
    records = []
    for (scene, method), data in part.groupby(["scene", "method"], sort=True):
        points = _trajectory_points(data)
        for metric in METRICS:
            rho = spearman_bootstrap(points["chamfer"].to_numpy(), points[metric].to_numpy())
            records.append(
                {
                    "scene": scene,
                    "method": method,
                    "distance": CORRELATION_DISTANCE,
                    "metric": metric,
                    "trajectories": rho.n,
                    "spearman_rho": rho.estimate,
                    "rho_ci95_low": rho.low,
                    "rho_ci95_high": rho.high,
                }
            )
    return pd.DataFrame(records)


def ordering_lines(tables: dict[str, pd.DataFrame]) -> list[str]:
    """One bullet per compared row of the BM1-BM3 tables and per correlation: an ordering (or a sign) is claimed
    only where its 95% interval excludes zero, otherwise "not resolved at n = ..."."""
    lines = []
    specs = (("bm1", "role", "seen"), ("bm2", "condition", "OO"), ("bm3", "intrinsics", "optimized"))
    for name, column, reference in specs:
        table = tables.get(name)
        if table is None or table.empty:
            continue
        for row in table[table[column] != reference].to_dict("records"):
            groups = ""
            if name == "bm1":
                mine = table[(table.scene == row["scene"]) & (table.method == row["method"])]
                seen = mine[mine[column] == reference]
                n, unit_name = int(row["frames"] + seen["frames"].sum()), "frames"
                groups = (
                    f" ({int(seen['frames'].sum())} seen frames in {int(seen['trajectories'].sum())} trajectories, "
                    f"{int(row['frames'])} unseen in {int(row['trajectories'])})"
                )
            else:
                n, unit_name = int(row["paired_frames"]), "paired frames"
            clauses = []
            for metric in METRICS:
                if name == "bm1":
                    low, high = row[f"delta_{metric}_ci95_low"], row[f"delta_{metric}_ci95_high"]
                else:
                    half = row[f"delta_{metric}_ci95"]
                    low, high = row[f"delta_{metric}"] - half, row[f"delta_{metric}"] + half
                interval = Interval(row[f"delta_{metric}"], low, high, n)
                clauses.append(ordering_clause(metric, str(row[column]), reference, interval, unit_name))
            flag = f" [{UNDER_POWERED}]" if row["power"] == UNDER_POWERED else ""
            lines.append(
                f"- {name.upper()} {row['scene']} / {row['method']}{groups}{flag}: " + "; ".join(clauses) + "."
            )
    correlations = tables.get("correlation")
    if correlations is not None:
        for row in correlations.to_dict("records"):
            interval = Interval(row["spearman_rho"], row["rho_ci95_low"], row["rho_ci95_high"], row["trajectories"])
            clause = correlation_clause(row["metric"], row["distance"], interval)
            lines.append(f"- BM1 {row['scene']} / {row['method']}: {clause}.")
    return lines


def _write_tables(out: Path, name: str, table: pd.DataFrame) -> str:
    table.to_csv(out / f"{name}.csv", index=False)
    atomic_write_text(out / f"{name}.tex", table.to_latex(index=False, float_format="%.3f"))
    markdown = markdown_table(table)
    atomic_write_text(out / f"{name}.md", markdown + "\n")
    return markdown


def scatter_figure(rows: pd.DataFrame, path: Path) -> None:
    """Chamfer distance (tr, the whole trajectory) of each evaluation trajectory vs its LPIPS, seen and unseen
    apart (BM1)."""
    part = rows[rows.benchmark == "BM1"]
    groups = list(part.groupby(["scene", "method"]))
    fig, axes = plt.subplots(1, max(1, len(groups)), figsize=(5 * max(1, len(groups)), 4), squeeze=False)
    for ax, ((scene, method), data) in zip(axes[0], groups, strict=False):
        per = data.groupby(["trajectory", "role"]).agg(chamfer=(CORRELATION_DISTANCE, "first"), lpips=("lpips", "mean"))
        for role, colour in (("seen", "tab:blue"), ("unseen", "tab:red")):
            points = per.xs(role, level="role") if role in per.index.get_level_values("role") else None
            if points is None:
                continue
            ax.scatter(points["chamfer"], points["lpips"], c=colour, label=role)
            for name, point in points.iterrows():
                ax.annotate(str(name), (point["chamfer"], point["lpips"]), fontsize=7, alpha=0.7)
        ax.set_xlabel("directed pose Chamfer distance D(whole eval trajectory -> train), tr")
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
    labelled = bm2_labels if column == "condition" else bm3_labels
    selected = rows.benchmark == benchmark
    part = rows[selected].assign(**{column: labelled(rows)[selected]})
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
        key = read_run_manifest(run).run
        if key.benchmark == benchmark and key.scene == scene and key.seed == part.seed.iloc[0]:
            record = key.model_dump(exclude_unset=True)  # as the run wrote it (older runs have no label)
            runs[(key.method, str(labelled(pd.DataFrame([record])).iloc[0]))] = run
    order = {value: i for i, value in enumerate(POSE_ORDER if column == "condition" else INTRINSICS_ORDER)}
    methods = sorted({m for m, _ in runs})
    labels = sorted({c for _, c in runs}, key=lambda label: (order.get(label, len(order)), label))
    first = runs[(methods[0], labels[0])]
    truth_image = next(c for c in read_eval_cameras(first / "export") if c.id == frame_id).image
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
    "Deltas rest on exactly the frames of their intervals. BM2 / BM3: `delta_<metric>` is the mean of the "
    "per-frame differences against the reference over the `paired_frames` both scored (paired by seed, trajectory "
    "and frame id), `delta_<metric>_ci95` the half-width of its 95% interval (Student's t); a row's means "
    "(`psnr`, ...) are over all its `frames`. BM1: `delta_<metric>` is unseen minus seen (the gap seen minus "
    "unseen is its negative), with a 95% bootstrap interval `delta_<metric>_ci95_low` / `_high` that resamples "
    "trajectories within each group (frames of one trajectory are correlated; 2,000 draws, seed 0). A row with "
    "fewer frames than its benchmark's `min_paired_frames` (BM1: in either group, or under two trajectories in "
    "either) is marked `under-powered`."
)

CORRELATION_NOTE = (
    f"`{CORRELATION_DISTANCE}`: the paper's D(whole evaluation trajectory -> training poses), t+r variant; "
    "`chamfer_scored_*` (per trajectory table) is D(the scored frames -> training poses). Spearman's rho over BM1's "
    "trajectories, one point per (trajectory, role), with a 95% bootstrap interval resampling those points."
)


def _min_paired_frames(run_root: Path) -> dict[str, int]:
    """Each benchmark's `min_paired_frames`, as its runs' manifests recorded their spec."""
    out: dict[str, int] = {}
    for run in finished_runs(run_root):
        manifest = read_run_manifest(run)
        out[manifest.run.benchmark] = int(manifest.spec.get("min_paired_frames", DEFAULT_MIN_PAIRED_FRAMES))
    return out


def write_report(run_root: Path) -> Path:
    """Collect the finished runs and write tables, figures and report.md under `run_root/report/`."""
    rows = collect(run_root)
    write_table(run_root / "results.parquet", rows)
    out = run_root / "report"
    out.mkdir(exist_ok=True)
    minimum = _min_paired_frames(run_root)
    sections = ["# PIVOT benchmark report", "", f"{len(rows)} evaluated frames from `{run_root}`.", ""]
    if (rows.method == OracleMethod.name).any():
        sections += [ORACLE_NOTE, ""]
    if rows.benchmark.isin(["BM1", "BM2", "BM3"]).any():
        sections += [DELTA_NOTE, ""]
    stats_tables = {
        "bm1": bm1_table(rows, minimum.get("BM1", DEFAULT_MIN_PAIRED_FRAMES)),
        "bm2": bm2_table(rows, minimum.get("BM2", DEFAULT_MIN_PAIRED_FRAMES)),
        "bm3": bm3_table(rows, minimum.get("BM3", DEFAULT_MIN_PAIRED_FRAMES)),
        "correlation": chamfer_correlation_table(rows),
    }
    tables = {
        "bm1_seen_unseen": ("BM1: seen vs unseen trajectories (delta: unseen minus seen)", stats_tables["bm1"]),
        "bm2_poses": ("BM2: pose sources (deltas vs OO)", stats_tables["bm2"]),
        "bm3_intrinsics": ("BM3: intrinsics (deltas vs optimized)", stats_tables["bm3"]),
        "bm1_chamfer_correlation": ("BM1: Chamfer distance vs the metrics (Spearman)", stats_tables["correlation"]),
        "per_trajectory": ("Per trajectory", per_trajectory_table(rows)),
    }
    for name, (title, table) in tables.items():
        if table.empty:
            continue
        notes = [CORRELATION_NOTE, ""] if name == "bm1_chamfer_correlation" else []
        sections += [f"## {title}", "", *notes, _write_tables(out, name, table), "", f"(`report/{name}.csv`, `.tex`)"]
        sections += [""]
    orderings = ordering_lines(stats_tables)
    if orderings:
        sections += ["## Orderings (95% intervals)", "", *orderings, ""]
    figures = ["## Figures", ""]
    if (rows.benchmark == "BM1").any():
        scatter_figure(rows, out / "bm1_chamfer_vs_lpips.png")
        figures += ["![Chamfer vs LPIPS](report/bm1_chamfer_vs_lpips.png)", ""]
    for scene_path in sorted({read_run_manifest(r).scene.path for r in finished_runs(run_root)}):
        name = Path(scene_path).name
        if heatmap_figure(Path(scene_path), out / f"distances_{name}.png"):
            figures += [f"![trajectory distances of {name}](report/distances_{name}.png)", ""]
    for benchmark, column in (("BM2", "condition"), ("BM3", "intrinsics")):
        if qualitative_grid(run_root, rows, benchmark, column, out / f"{benchmark.lower()}_qualitative.png"):
            figures += [f"![{benchmark} renders](report/{benchmark.lower()}_qualitative.png)", ""]
    path = run_root / REPORT_FILE
    atomic_write_text(path, "\n".join(sections + figures))
    return path
