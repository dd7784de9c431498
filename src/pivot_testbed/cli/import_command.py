"""`pivot import-v1`: a processed PIVOT v1 scene folder -> a scene folder of this package."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.markup import escape

from pivot_testbed.compat.v1_import import import_v1_scene
from pivot_testbed.scene.model import GeodeticOrigin

console = Console()


def parse_origin(text: str) -> GeodeticOrigin:
    """`LAT,LON,HEIGHT` (degrees, degrees, metres above the WGS84 ellipsoid) as a `GeodeticOrigin`."""
    parts = [part.strip() for part in text.split(",")]
    try:
        latitude, longitude, height = (float(part) for part in parts)
    except ValueError:
        raise ValueError(
            f"--origin {text!r}: expected LAT,LON,HEIGHT (degrees, degrees, metres), e.g. 46.5197,6.5668,420"
        ) from None
    try:
        return GeodeticOrigin(latitude_deg=latitude, longitude_deg=longitude, height_m=height)
    except ValueError:
        raise ValueError(f"--origin {text!r}: latitude must be in [-90, 90] and longitude in [-180, 180]") from None


def import_v1(
    v1_scene: Annotated[
        Path,
        typer.Argument(
            metavar="V1_SCENE_DIR",
            help="A processed PIVOT v1 scene folder (scene_data.json, trajectories/, sparse_model.ply, "
            "PYCOLMAP_soft_prior/).",
            show_default=False,
        ),
    ],
    out_scene: Annotated[
        Path, typer.Argument(metavar="OUT_SCENE", help="The scene folder to write.", show_default=False)
    ],
    overwrite: Annotated[bool, typer.Option("--overwrite", help="Replace OUT_SCENE if it exists.")] = False,
    name: Annotated[
        str | None, typer.Option("--name", help="Scene name (default: the v1 folder's name).", show_default=False)
    ] = None,
    origin: Annotated[
        str | None,
        typer.Option(
            "--origin",
            metavar="LAT,LON,HEIGHT",
            help="Geodetic origin of v1's NED world (the GPS position of its reference image; WGS84 degrees, "
            "ellipsoidal metres). v1 does not record it: without it the scene stores a placeholder, flagged "
            "in its provenance.",
            show_default=False,
        ),
    ] = None,
) -> None:
    """Import a processed PIVOT v1 scene: NED world -> ENU, OpenGL camera axes -> OpenCV, statistics recomputed.

    Poses, intrinsics (calibrated and COLMAP), trajectory metadata, v1's statistics and Chamfer numbers
    (beside the recomputed ones) are kept; the images are linked (else copied) under images/, the points
    and the COLMAP model are converted to ENU under sfm/, and the v1 files are kept verbatim under
    pivot_v1/. See docs/import_v1.md.
    """
    result = import_v1_scene(
        v1_scene,
        out_scene,
        name=name,
        origin=None if origin is None else parse_origin(origin),
        overwrite=overwrite,
    )
    scene = result.scene
    frames = sum(len(t.frames) for t in scene.trajectories)
    registered = sum(len(t.registered_frames()) for t in scene.trajectories)
    console.print(
        f"imported {scene.name!r}: {len(scene.trajectories)} trajectories, {frames} frames ({registered} registered) "
        f"-> {escape(str(result.folder))}",
        highlight=False,
    )
    if origin is None:
        console.print(
            "[yellow]origin unknown[/]: v1 does not record it; a placeholder (0, 0, 0) is stored "
            "(give --origin LAT,LON,HEIGHT for geodetic output)",
            highlight=False,
        )
    for warning in result.warnings:
        console.print(f"[yellow]warning[/] {escape(warning)}", highlight=False)
