"""`pivot export`: a processed scene -> nerfstudio or COLMAP input under one condition."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.markup import escape
from rich.table import Table

from pivot_testbed.export import (
    NERFSTUDIO_FLAGS,
    ExportCondition,
    ExportFormat,
    ExportOptions,
    ExportResult,
    Holdout,
    MixedModels,
    Roles,
    export_scene,
    load_normalization,
)
from pivot_testbed.scene.enums import IntrinsicsSource, UnregisteredPolicy

console = Console()


def _names(text: str | None, option: str) -> tuple[str, ...] | None:
    if text is None:
        return None
    names = tuple(name.strip() for name in text.split(",") if name.strip())
    if not names:
        raise ValueError(f"{option}: give trajectory names separated by commas")
    return names


def _holdout(fraction: float | None, every: int | None) -> Holdout:
    if fraction is not None and every is not None:
        raise ValueError("--holdout and --every are alternatives: give one of them")
    if every is not None:
        return Holdout(fraction=None, every=every)
    return Holdout(fraction=0.1 if fraction is None else fraction)


def _print(result: ExportResult) -> None:
    manifest = result.manifest
    condition = manifest["condition"]
    console.print(f"condition {escape(condition['code'])}, unregistered frames: {condition['unregistered']}")
    console.print(escape(result.plan.roles.describe()), highlight=False)
    split = manifest["split"]
    console.print(
        f"holdout {split['holdout']}, seed {split['seed']}, max frames {split['max_frames']}", highlight=False
    )
    table = Table(title="frames per trajectory", title_justify="left")
    columns = ("train", "seen", "unseen", "dropped", "skipped", "fallback")
    table.add_column("trajectory")
    table.add_column("role")
    for column in ("frames", *columns):
        table.add_column(column, justify="right")
    for name, counts in manifest["counts"].items():
        table.add_row(name, counts["role"], str(counts["frames"]), *(str(counts[c]) for c in columns))
    totals = manifest["totals"]
    table.add_row("total", "", str(totals["frames"]), *(str(totals[c]) for c in columns))
    console.print(table)
    if totals["seen"] + totals["unseen"] == 0:
        console.print("[yellow]warning:[/] no evaluation frame: nothing will be scored")
    n = result.normalization
    console.print(
        f"normalization ({result.normalization_origin}; reference {n.reference_condition}, "
        f"{n.reference_frames} frames): centre {[round(c, 3) for c in n.centre_m]} m, scale {n.scale:.6g} per m",
        highlight=False,
    )
    if result.camera_models is not None:
        console.print(f"camera_model {result.camera_models.file_camera_model}", highlight=False)
        console.print("train with the dataparser's own normalization off:\n  " + " \\\n  ".join(NERFSTUDIO_FLAGS))
    console.print(f"wrote {escape(str(result.out))}")


def export(
    scene_path: Annotated[
        Path, typer.Argument(help="A processed scene folder (or its scene.json).", show_default=False)
    ],
    out: Annotated[Path, typer.Argument(help="The export folder to create.", show_default=False)],
    poses: Annotated[
        str,
        typer.Option(help="Pose condition, translation then rotation: OO, OM, MO, MM (TT.. where true poses exist)."),
    ],
    intrinsics: Annotated[IntrinsicsSource, typer.Option(help="Intrinsics source of every camera.")],
    export_format: Annotated[
        ExportFormat, typer.Option("--format", help="What the method reads.")
    ] = ExportFormat.NERFSTUDIO,
    eval_poses: Annotated[
        str | None, typer.Option(help="Pose condition of the evaluation frames (default: the same as --poses).")
    ] = None,
    train: Annotated[
        str | None,
        typer.Option(
            help="Training trajectories, comma-separated (default: inward orbits + low fwd/left/right traversals)."
        ),
    ] = None,
    evaluate: Annotated[
        str | None, typer.Option("--eval", help="Evaluation trajectories, comma-separated (default: all others).")
    ] = None,
    holdout: Annotated[
        float | None,
        typer.Option(help="Share of each training trajectory held out for seen evaluation (default 0.1)."),
    ] = None,
    every: Annotated[int | None, typer.Option(help="Instead of --holdout: hold out every n-th usable frame.")] = None,
    seed: Annotated[int, typer.Option(help="Seed of the held-out draw.", min=0)] = 0,
    max_frames: Annotated[
        int | None, typer.Option(help="At most this many frames per trajectory, evenly spaced.")
    ] = None,
    unregistered: Annotated[
        UnregisteredPolicy, typer.Option(help="Frames lacking a pose source: drop, or take the measured pose.")
    ] = UnregisteredPolicy.DROP,
    mixed_models: Annotated[
        MixedModels, typer.Option(help="nerfstudio: what to do when perspective and fisheye cameras mix.")
    ] = MixedModels.ERROR,
    downscale: Annotated[
        list[int] | None, typer.Option(help="Also write images_<n>/ (repeatable, e.g. --downscale 2 --downscale 4).")
    ] = None,
    normalization: Annotated[
        Path | None, typer.Option(help="Reuse the normalization of an earlier export (its folder or manifest.json).")
    ] = None,
    overwrite: Annotated[bool, typer.Option(help="Replace OUT if it exists.")] = False,
) -> None:
    """Export a scene under one condition for nerfstudio or a COLMAP-reading trainer (gsplat, 3DGS)."""
    options = ExportOptions(
        format=export_format,
        condition=ExportCondition.parse(poses, intrinsics.value, eval_poses, unregistered.value),
        roles=Roles(
            train=_names(train, "--train"),
            eval=_names(evaluate, "--eval"),
            holdout=_holdout(holdout, every),
            seed=seed,
            max_frames=max_frames,
        ),
        mixed_models=mixed_models,
        downscales=tuple(downscale or ()),
    )
    given = None if normalization is None else load_normalization(normalization)
    _print(export_scene(scene_path, out, options, normalization=given, overwrite=overwrite))
