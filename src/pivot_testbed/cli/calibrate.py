"""`pivot calibrate`: calibrate a camera from chessboard or ChArUco views, write a PIVOT v1 calibration file.

The command is a thin layer over `pivot_testbed.calibration.calibrate` and
`pivot_testbed.compat.v1_calibration.write_v1_calibration`; the file it writes is read by `pivot process`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.table import Table

from pivot_testbed.calibration import (
    BoardSpec,
    CalibrationModel,
    CalibrationResult,
    CharucoSpec,
    ChessboardSpec,
    ViewStatus,
)
from pivot_testbed.calibration import calibrate as run_calibration
from pivot_testbed.calibration.pipeline import DEFAULT_BLUR_THRESHOLD, DEFAULT_MIN_VIEWS, DEFAULT_STRIDE
from pivot_testbed.cli.errors import UserError
from pivot_testbed.compat.v1_calibration import write_v1_calibration


def calibrate(
    source: Annotated[
        Path,
        typer.Argument(metavar="INPUT", help="A folder of board images (read in name order) or a video file."),
    ],
    output: Annotated[
        Path,
        typer.Option(
            "--output",
            "-o",
            metavar="FILE",
            help="Calibration file to write (PIVOT v1 JSON, e.g. video_camera_16_9_calibration.json).",
        ),
    ],
    board: Annotated[
        str | None,
        typer.Option(
            "--board", metavar="COLSxROWS", help="Chessboard inner corners (where four squares meet), e.g. 9x6."
        ),
    ] = None,
    square: Annotated[
        float | None, typer.Option("--square", metavar="METRES", help="Chessboard square side, metres.")
    ] = None,
    charuco: Annotated[
        str | None,
        typer.Option(
            "--charuco",
            metavar="DICT:SXxSY:SQUARE_M:MARKER_M",
            help="A ChArUco board instead of --board/--square: OpenCV ArUco dictionary, squares along x and y, "
            "square and marker sides in metres, e.g. DICT_5X5_100:10x7:0.028:0.021.",
        ),
    ] = None,
    charuco_legacy: Annotated[
        bool,
        typer.Option(
            "--charuco-legacy", help="The ChArUco board uses the pre-OpenCV-4.6 (calib.io) layout (even row counts)."
        ),
    ] = False,
    model: Annotated[
        CalibrationModel,
        typer.Option(
            "--model",
            help="opencv: pinhole with k1 k2 p1 p2 (COLMAP OPENCV); fisheye: k1 k2 k3 k4 (COLMAP OPENCV_FISHEYE).",
        ),
    ] = CalibrationModel.OPENCV,
    k3: Annotated[
        bool, typer.Option("--k3", help="Also fit k3 (opencv model only; read back as COLMAP FULL_OPENCV).")
    ] = False,
    stride: Annotated[int, typer.Option("--stride", min=1, help="Video input: use every N-th frame.")] = DEFAULT_STRIDE,
    blur_threshold: Annotated[
        float,
        typer.Option(
            "--blur-threshold",
            min=0.0,
            help="Video input: skip frames whose variance of the Laplacian (grey levels^2) is below this.",
        ),
    ] = DEFAULT_BLUR_THRESHOLD,
    min_views: Annotated[
        int, typer.Option("--min-views", min=3, help="Fewest usable views (after outlier rejection) to accept.")
    ] = DEFAULT_MIN_VIEWS,
) -> None:
    """Calibrate a camera from chessboard or ChArUco views and write a PIVOT v1 calibration file.

    Give the board either as --board COLSxROWS --square METRES (a chessboard) or as --charuco. Views whose
    reprojection RMS is an outlier are rejected and the camera refitted. The principal point in FILE follows
    OpenCV (top-left pixel centre at 0, 0), like every v1 calibration.
    """
    console = Console()
    try:
        spec = _board_spec(board, square, charuco, charuco_legacy)
        result = run_calibration(
            source, spec, model, k3=k3, stride=stride, blur_threshold=blur_threshold, min_views=min_views
        )
        _print_result(console, result)
        write_v1_calibration(output, result.intrinsics)
    except (*UserError, OSError) as error:
        Console(stderr=True, highlight=False).print(f"error: {error}", markup=False, soft_wrap=True)
        raise typer.Exit(2) from error
    console.print(f"wrote {output}", markup=False, soft_wrap=True)


def _board_spec(board: str | None, square: float | None, charuco: str | None, legacy: bool) -> BoardSpec:
    """The board the options describe; ValueError when they describe none or two."""
    if charuco is not None:
        if board is not None or square is not None:
            raise ValueError("give either --board and --square (a chessboard) or --charuco, not both")
        return CharucoSpec.parse(charuco, legacy_pattern=legacy)
    if board is None:
        raise ValueError(
            "no board given: use --board COLSxROWS --square METRES, or --charuco DICT:SXxSY:SQUARE_M:MARKER_M"
        )
    if square is None:
        raise ValueError("--board needs --square METRES (the side of one square)")
    return ChessboardSpec.parse(board, square)


def _print_result(console: Console, result: CalibrationResult) -> None:
    video = any(view.sharpness is not None for view in result.views)
    table = Table(title="Views")
    for column in ("#", "view", "status", "corners", "RMS px") + (("sharpness",) if video else ()):
        table.add_column(column, justify="left" if column in ("view", "status") else "right")
    for view in result.views:
        row = [
            str(view.index),
            view.name,
            view.status.value,
            str(view.corners) if view.corners else "",
            "" if view.rms_px is None else f"{view.rms_px:.3f}",
        ]
        if video:
            row.append("" if view.sharpness is None else f"{view.sharpness:.0f}")
        style = {ViewStatus.REJECTED: "red", ViewStatus.USED: None}.get(view.status, "dim")
        table.add_row(*row, style=style)
    console.print(table)
    rejected = result.rejected_views
    if rejected:
        listed = ", ".join(f"{v.name} ({v.rms_px:.2f} px, round {v.rejection_round})" for v in rejected)
        console.print(f"rejected as outliers: {listed}", markup=False, soft_wrap=True)
    for warning in result.warnings:
        console.print(f"warning: {warning}", style="yellow", markup=False, soft_wrap=True)
    intrinsics = result.intrinsics
    summary = Table(title="Calibration", show_header=False)
    summary.add_column(justify="left")
    summary.add_column(justify="right")
    summary.add_row("model", f"{intrinsics.model.value} ({result.model.value})")
    summary.add_row("image size", f"{intrinsics.width} x {intrinsics.height} px")
    summary.add_row("fx, fy", f"{intrinsics.fx:.3f}, {intrinsics.fy:.3f} px")
    summary.add_row("cx, cy (COLMAP: top-left pixel centre 0.5)", f"{intrinsics.cx:.3f}, {intrinsics.cy:.3f} px")
    for name, value in intrinsics.distortion.items():
        summary.add_row(name, f"{value:.6g}")
    summary.add_row("views used", f"{len(result.used_views)} of {len(result.views)}")
    summary.add_row("reprojection RMS", f"{result.rms_px:.3f} px")
    console.print(summary)
