"""`pivot schema`, `pivot info`: looking at scenes (`pivot distance` is in `distance_command`)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer

from pivot_testbed import jsonio
from pivot_testbed.cli.scene_tables import JsonOpt, SceneArg, print_scene_summary
from pivot_testbed.scene.io import load_scene, scene_json_schema
from pivot_testbed.scene.model import Scene
from pivot_testbed.scene.summary import scene_summary


def schema() -> None:
    """Print the JSON Schema of scene.json (also published as schemas/scene.schema.json)."""
    typer.echo(jsonio.dumps(scene_json_schema(), "the schema", indent=2))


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
