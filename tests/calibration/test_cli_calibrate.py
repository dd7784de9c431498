"""`pivot calibrate` through typer: writes a v1 file, prints the report, user errors are one line + exit 2."""

from __future__ import annotations

from pathlib import Path

import pytest
import typer
from typer.testing import CliRunner

from pivot_testbed.cli.calibrate import calibrate
from pivot_testbed.compat.v1_calibration import read_v1_calibration
from pivot_testbed.scene.enums import CameraModel

from .calib_cases import CHARUCO, PINHOLE, Images, write_images

app = typer.Typer()
app.command("calibrate")(calibrate)


@app.callback()
def _main() -> None:
    """The `pivot` stand-in: a group, so `calibrate` is a subcommand as in the real app."""


runner = CliRunner()


@pytest.fixture(scope="module")
def board_folder(tmp_path_factory: pytest.TempPathFactory, pinhole_images: Images) -> Path:
    folder = tmp_path_factory.mktemp("cli_views")
    write_images(folder, pinhole_images[:9])
    return folder


def test_chessboard_folder(board_folder: Path, tmp_path: Path) -> None:
    out = tmp_path / "images_camera_4_3_calibration.json"
    args = ["calibrate", str(board_folder), "--board", "9x6", "--square", "0.03", "--output", str(out)]
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    for text in ("Views", "view_000.png", "view_008.png", "used", "reprojection RMS", f"wrote {out}"):
        assert text in result.output
    intrinsics = read_v1_calibration(out)
    assert intrinsics.model is CameraModel.OPENCV
    assert abs(intrinsics.fx / PINHOLE.fx - 1) < 0.005 and abs(intrinsics.cx - 0.5 - PINHOLE.cx) < 1.0


def test_charuco_option(charuco_images: Images, tmp_path: Path) -> None:
    folder = tmp_path / "charuco"
    write_images(folder, charuco_images[:9])
    spec = f"{CHARUCO.dictionary}:{CHARUCO.squares_x}x{CHARUCO.squares_y}:{CHARUCO.square_m}:{CHARUCO.marker_m}"
    out = tmp_path / "c.json"
    result = runner.invoke(app, ["calibrate", str(folder), "--charuco", spec, "--k3", "-o", str(out)])
    assert result.exit_code == 0, result.output
    assert read_v1_calibration(out).model is CameraModel.FULL_OPENCV


@pytest.mark.parametrize(
    ("options", "message"),
    [
        ([], "no board given: use --board COLSxROWS --square METRES"),
        (["--board", "9x6"], "--board needs --square METRES"),
        (["--board", "9by6", "--square", "0.03"], "chessboard size '9by6' is not of the form COLSxROWS"),
        (["--board", "9x6", "--square", "0.03", "--charuco", "DICT_4X4_50:5x7:0.04:0.03"], "not both"),
        (["--charuco", "DICT_4X4_50:5x7"], "is not of the form DICT:SQUARESXxSQUARESY:SQUARE_M:MARKER_M"),
        (["--board", "9x6", "--square", "0.03", "--model", "fisheye", "--k3"], "k3 applies to the opencv model"),
        (["--board", "9x6", "--square", "0.03", "--min-views", "12"], "found a usable board in 9 of 9 views"),
    ],
)
def test_user_errors_are_one_line(board_folder: Path, tmp_path: Path, options: list[str], message: str) -> None:
    out = tmp_path / "out.json"
    result = runner.invoke(app, ["calibrate", str(board_folder), "-o", str(out), *options])
    assert result.exit_code == 2
    assert result.stderr.strip().splitlines() == [f"error: {result.stderr.strip()[7:]}"]
    assert message in result.stderr
    assert "Traceback" not in result.output
    assert not out.exists()


def test_missing_input(tmp_path: Path) -> None:
    result = runner.invoke(app, ["calibrate", str(tmp_path / "nope"), "--board", "9x6", "--square", "0.03", "-o", "x"])
    assert result.exit_code == 2
    assert "does not exist" in result.stderr and len(result.stderr.strip().splitlines()) == 1


def test_help_documents_the_board_options() -> None:
    result = runner.invoke(app, ["calibrate", "--help"], env={"COLUMNS": "200"})
    assert result.exit_code == 0
    for text in ("--board", "COLSxROWS", "--square", "METRES", "--charuco", "DICT:SXxSY:SQUARE_M:MARKER_M", "--stride"):
        assert text in result.output
