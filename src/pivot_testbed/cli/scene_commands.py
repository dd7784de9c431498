"""`pivot schema`, `pivot info`: the documents' schemas, looking at scenes (`pivot distance`: `distance_command`)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer
from rich.console import Console
from rich.table import Table

from pivot_testbed import jsonio
from pivot_testbed.scene.io import load_scene
from pivot_testbed.scene.model import Scene
from pivot_testbed.scene.summary import scene_summary
from pivot_testbed.schemas import DOCUMENTS, json_schema

console = Console()

SceneArg = Annotated[Path, typer.Argument(help="A processed scene folder (or its scene.json).", show_default=False)]
JsonOpt = Annotated[bool, typer.Option("--json", help="Print JSON for machines instead of tables.")]


def schema(
    document: Annotated[
        str,
        typer.Option(
            help=f"Which document: {', '.join(DOCUMENTS)} (each published as schemas/<name>.schema.json).",
        ),
    ] = "scene",
) -> None:
    """Print the JSON Schema of scene.json, or of another document (also published in schemas/)."""
    typer.echo(jsonio.dumps(json_schema(document), "the schema", indent=2))


def info(
    scene_path: SceneArg,
    as_json: JsonOpt = False,
    ground_truth: Annotated[
        Path | None,
        typer.Option(
            help="True cameras to score the poses against: a synthetic capture (folder or ground_truth.json), a "
            "poses CSV in the generic adapter's columns, or a COLMAP model folder (images matched by name). "
            "Reports unaligned, Sim3-aligned and relative errors."
        ),
    ] = None,
) -> None:
    """Summarise a scene: trajectories, frames per trajectory, registration, the pose and intrinsics sources."""
    scene = load_scene(scene_path)
    summary = scene_summary(scene)
    if ground_truth is not None:
        summary["accuracy"], summary["ground_truth"] = _accuracy(scene, ground_truth)
    if as_json:
        typer.echo(jsonio.dumps(summary, f"info --json of {scene_path}", indent=2))
        return
    print_scene_summary(scene, summary)


def print_scene_summary(scene: Scene, summary: dict[str, Any] | None = None) -> None:
    """The tables of `pivot info` (what `pivot process` ends with): `summary` is `scene_summary(scene)`, plus
    the accuracy against a ground truth where `pivot info --ground-truth` added it."""
    summary = scene_summary(scene) if summary is None else summary
    table = Table(title=f"scene {summary['name']!r}: {summary['frames']} frames", title_justify="left")
    headers = (
        "trajectory",
        "motion",
        "direction",
        "frames",
        "registered",
        "rate",
        "poses",
        "intrinsics",
        "calibration",
    )
    for column in headers:
        table.add_column(column, justify="right" if column in {"frames", "registered", "rate"} else "left")
    for row in summary["trajectories"]:
        table.add_row(
            row["name"],
            row["motion_type"],
            row["camera_direction"],
            str(row["frames"]),
            str(row["registered"]),
            f"{row['registration_rate']:.0%}",
            ",".join(row["pose_sources"]),
            ",".join(row["intrinsics_sources"]),
            row["calibration_file"] or row["calibration_source"] or "-",
        )
    console.print(table)
    stats = summary["stats"]
    if stats is not None:
        scene_table = Table(title="scene statistics (PIVOT v1 scene table)", title_justify="left")
        columns = {
            "frames": "frames",
            "registered": "registered",
            "registration_rate": "%",
            "sparse_points": "sparse points",
            "aabb_diagonal_m": "AABB diagonal (m)",
            "mean_reprojection_error_px": "mean reproj. error (px)",
            "mean_track_length": "mean track length",
        }
        for label in columns.values():
            scene_table.add_column(label, justify="right")
        scene_table.add_row(*(_cell(key, stats.get(key)) for key in columns))
        console.print(scene_table)
    _print_error_medians(summary)
    if len(scene.sfm_models) > 1:
        frames_in = {index: sum(1 for f in scene.frames() if f.sfm_model == index) for index in scene.sfm_models}
        placed = "; ".join(
            f"{path}: {frames_in[index]} frames of "
            + ", ".join(t["name"] for t in summary["trajectories"] if index in t["sfm_models"])
            for index, path in scene.sfm_models.items()
        )
        console.print(f"SfM models kept, each placed by its own priors: {placed}", highlight=False)
    health = (stats or {}).get("registration_health")
    if health is not None:
        below = [f"{name} {rate:.0%}" for name, rate in health["trajectories_below"].items()]
        if below or health["scene_rate"] < health["min_scene_rate"]:
            console.print(
                f"[yellow]registration check:[/] under {health['min_trajectory_rate']:.0%} per trajectory: "
                f"{', '.join(below) or 'none'}; scene {health['scene_rate']:.1%} (threshold "
                f"{health['min_scene_rate']:.0%})",
                highlight=False,
            )
    if "accuracy" in summary:
        accuracy_table = Table(
            title=f"pose accuracy against the ground truth ({summary['ground_truth']['kind']}; medians)",
            title_justify="left",
        )
        for column in (
            "poses",
            "frames",
            "t (m)",
            "t RMSE (m)",
            "R (deg)",
            "tilt (deg)",
            "heading (deg)",
            "Sim3: t (m)",
            "Sim3: R (deg)",
            "relative: t (m)",
            "relative: R (deg)",
        ):
            accuracy_table.add_column(column, justify="left" if column == "poses" else "right")
        for source, values in summary["accuracy"].items():
            after, relative = values.get("after_sim3") or {}, values.get("relative") or {}
            accuracy_table.add_row(
                source,
                str(values["frames"]),
                *(
                    _cell(k, values.get(k))
                    for k in (
                        "translation_median_m",
                        "translation_rmse_m",
                        "rotation_median_deg",
                        "tilt_median_deg",
                        "heading_median_deg",
                    )
                ),
                *(_cell(k, after.get(k)) for k in ("translation_median_m", "rotation_median_deg")),
                *(_cell(k, relative.get(k)) for k in ("translation_median_m", "rotation_median_deg")),
            )
        console.print(accuracy_table)
        if summary["ground_truth"]["kind"] == "colmap_model":
            console.print(
                "unaligned errors hold only if the true model is in the scene's ENU world; Sim3 and relative always"
            )
    console.print(
        f"registered {summary['registered']}/{summary['frames']} ({summary['registration_rate']:.1%}); "
        f"pose sources: {', '.join(summary['pose_sources'])}; origin "
        f"{summary['origin']['latitude_deg']:.6f}, {summary['origin']['longitude_deg']:.6f}, "
        f"{summary['origin']['height_m']:.1f} m"
    )


def _accuracy(scene: Scene, path: Path) -> tuple[dict[str, Any], dict[str, Any]]:
    """Accuracy against `path` (a synthetic capture's truth, a poses CSV, a COLMAP model), and what it was."""
    from pivot_testbed.synth.outside_truth import accuracy_against, read_outside_truth

    if path.name == "ground_truth.json" or (path / "ground_truth.json").is_file():
        from pivot_testbed.synth.ground_truth import read_ground_truth
        from pivot_testbed.synth.truth_in_scene import accuracy

        return accuracy(scene, read_ground_truth(path)), {"kind": "synthetic", "path": str(path)}
    if not path.exists():
        raise ValueError(f"--ground-truth {path}: not found")
    truth, kind = read_outside_truth(path, scene)
    frames = sum(1 for _ in scene.frames())
    return accuracy_against(scene, truth), {
        "kind": kind,
        "path": str(path),
        "matched_frames": len(truth),
        "frames": frames,
    }


ERROR_COLUMNS = {
    "translation_m": "t (m)",
    "rotation_deg": "R (deg)",
    "tilt_deg": "tilt (deg)",
    "heading_deg": "heading (deg)",
    "yaw_deg": "yaw (deg)",
    "pitch_deg": "pitch (deg)",
    "roll_deg": "roll (deg)",
}
"""Columns of the error-median table: tilt and heading hold at nadir, where yaw and roll do not."""


def _print_error_medians(summary: dict[str, Any]) -> None:
    rows = [(t["name"], t["error_medians"]) for t in summary["trajectories"]]
    rows = [(name, medians) for name, medians in rows if medians is not None]
    if not rows:
        return
    table = Table(
        title="measured vs optimized pose errors (medians of absolute values; yaw and roll are singular at nadir)",
        title_justify="left",
    )
    table.add_column("trajectory")
    table.add_column("frames", justify="right")
    for label in ERROR_COLUMNS.values():
        table.add_column(label, justify="right")
    for name, medians in [*rows, ("all", summary["error_medians"])]:
        table.add_row(name, str(medians["frames"]), *(_cell(key, medians.get(key)) for key in ERROR_COLUMNS))
    console.print(table)


def _cell(key: str, value: object) -> str:
    if value is None:
        return "-"
    if key == "registration_rate" and isinstance(value, float):
        return f"{value:.1%}"
    return f"{value:.3f}" if isinstance(value, float) else str(value)
