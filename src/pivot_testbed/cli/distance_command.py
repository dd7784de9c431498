"""`pivot distance`: the trajectory-by-trajectory pose Chamfer matrices of a scene."""

from __future__ import annotations

from typing import Annotated, Any

import typer
from rich.table import Table

from pivot_testbed import jsonio
from pivot_testbed.cli.scene_commands import JsonOpt, SceneArg, console
from pivot_testbed.distance import SceneDistances, Variant, scene_distances
from pivot_testbed.scene.enums import PoseSource
from pivot_testbed.scene.io import load_scene


def _distance_document(result: SceneDistances, variants: list[Variant]) -> dict[str, Any]:
    return {
        "pose_source": result.pose_source.value,
        "params": result.params.as_dict(),
        "trajectories": result.trajectories,
        "skipped": result.skipped,
        "matrices": {v.value: result.matrices[v].tolist() for v in variants},
        "definition": "values[i][j] = D(trajectories[i] -> trajectories[j]), directed pose Chamfer distance",
    }


def distance(
    scene_path: SceneArg,
    source: Annotated[PoseSource, typer.Option(help="Pose source of both sets.")] = PoseSource.OPTIMIZED,
    variant: Annotated[
        list[Variant] | None, typer.Option(help="Distance variant(s): t, r or tr (default: all three).")
    ] = None,
    k: Annotated[int, typer.Option(help="Nearest neighbours averaged per evaluated pose.", min=1)] = 1,
    scale_t: Annotated[
        float | None, typer.Option(help="Translation scale s_t in metres (default: the scene's AABB diagonal).")
    ] = None,
    scale_r: Annotated[float, typer.Option(help="Rotation scale s_r in degrees.")] = 180.0,
    as_json: JsonOpt = False,
) -> None:
    """Print the trajectory-by-trajectory directed pose Chamfer matrix D(row -> column)."""
    result = scene_distances(load_scene(scene_path), source=source, k=k, scale_t_m=scale_t, scale_r_deg=scale_r)
    variants = variant or list(Variant)
    if as_json:
        typer.echo(jsonio.dumps(_distance_document(result, variants), f"distance --json of {scene_path}", indent=2))
        return
    p = result.params
    for v in variants:
        table = Table(
            title=(
                f"D(row -> column), d_{v.value}, {result.pose_source.value} poses, k={p.k}, "
                f"s_t={p.scale_t_m:.2f} m, s_r={p.scale_r_deg:g} deg, w=({p.weight_t:g}, {p.weight_r:g})"
            ),
            title_justify="left",
        )
        table.add_column("evaluated \\ reference")
        for name in result.trajectories:
            table.add_column(name, justify="right")
        for name, row in zip(result.trajectories, result.matrices[v], strict=True):
            table.add_row(name, *(f"{value:.4f}" for value in row))
        console.print(table)
    for name, reason in result.skipped.items():
        console.print(f"[yellow]skipped[/] {name}: {reason}")
