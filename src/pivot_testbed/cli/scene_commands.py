"""`pivot schema`, `pivot info`: looking at scenes (`pivot distance` is in `distance_command`)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.table import Table

from pivot_testbed import jsonio
from pivot_testbed.scene.io import load_scene, scene_json_schema
from pivot_testbed.scene.summary import scene_summary

console = Console()

SceneArg = Annotated[Path, typer.Argument(help="A processed scene folder (or its scene.json).", show_default=False)]
JsonOpt = Annotated[bool, typer.Option("--json", help="Print JSON for machines instead of tables.")]


def schema() -> None:
    """Print the JSON Schema of scene.json (also published as schemas/scene.schema.json)."""
    typer.echo(jsonio.dumps(scene_json_schema(), "the schema", indent=2))


def info(
    scene_path: SceneArg,
    as_json: JsonOpt = False,
    ground_truth: Annotated[
        Path | None, typer.Option(help="A synthetic capture's ground_truth.json: adds pose accuracy against it.")
    ] = None,
) -> None:
    """Summarise a scene: trajectories, frames per trajectory, registration, the pose and intrinsics sources."""
    scene = load_scene(scene_path)
    summary = scene_summary(scene)
    if ground_truth is not None:
        from pivot_testbed.synth.ground_truth import read_ground_truth
        from pivot_testbed.synth.truth_in_scene import accuracy

        summary["accuracy"] = accuracy(scene, read_ground_truth(ground_truth))
    if as_json:
        typer.echo(jsonio.dumps(summary, f"info --json of {scene_path}", indent=2))
        return
    table = Table(title=f"scene {summary['name']!r}: {summary['frames']} frames", title_justify="left")
    for column in ("trajectory", "motion", "direction", "frames", "registered", "rate", "poses", "intrinsics"):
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
    if "accuracy" in summary:
        accuracy_table = Table(title="pose accuracy against the ground truth (no alignment)", title_justify="left")
        for column in ("poses", "frames", "t median (m)", "t RMSE (m)", "R median (deg)", "R RMSE (deg)"):
            accuracy_table.add_column(column, justify="left" if column == "poses" else "right")
        for source, values in summary["accuracy"].items():
            accuracy_table.add_row(
                source,
                str(values["frames"]),
                *(f"{values[k]:.3f}" for k in ("translation_median_m", "translation_rmse_m")),
                *(f"{values[k]:.3f}" for k in ("rotation_median_deg", "rotation_rmse_deg")),
            )
        console.print(accuracy_table)
    console.print(
        f"registered {summary['registered']}/{summary['frames']} ({summary['registration_rate']:.1%}); "
        f"pose sources: {', '.join(summary['pose_sources'])}; origin "
        f"{summary['origin']['latitude_deg']:.6f}, {summary['origin']['longitude_deg']:.6f}, "
        f"{summary['origin']['height_m']:.1f} m"
    )


def _cell(key: str, value: object) -> str:
    if value is None:
        return "-"
    if key == "registration_rate" and isinstance(value, float):
        return f"{value:.1%}"
    return f"{value:.3f}" if isinstance(value, float) else str(value)
