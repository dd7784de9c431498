"""`pivot bench score` with renders that are not 8-bit RGB, and with an output it does not write (issue 21).

A render that can be converted without doubt (16-bit, greyscale, palette) scores exactly as its 8-bit RGB
twin and the conversion is said; anything else, or a file that is no image, is exit 2 naming the file, and
nothing is written. The output's suffix is checked before anything is scored.
"""

from __future__ import annotations

import io
import json
from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np
import pandas as pd
import pytest
from PIL import Image
from typer.testing import CliRunner

from pivot_testbed.bench.evaluate import load_image_rgb
from pivot_testbed.cli.main import app
from pivot_testbed.metrics.inputs import float_rgb

WIDTH, HEIGHT = 48, 40
IDS = ("t/0000", "t/0001")
runner = CliRunner()


def _grey(seed: int) -> np.ndarray:
    """A smooth 8-bit grey test picture (so LPIPS sees structure), (H, W) uint8."""
    y, x = np.mgrid[0:HEIGHT, 0:WIDTH]
    noise = np.random.default_rng(seed).integers(0, 40, size=(HEIGHT, WIDTH))
    return np.clip(100 + 60 * np.sin(x / 5.0 + seed) * np.cos(y / 7.0) + noise, 0, 255).astype(np.uint8)


def _png(pixels: np.ndarray, mode: str | None = None) -> bytes:
    buffer = io.BytesIO()
    (Image.fromarray(pixels, mode) if mode else Image.fromarray(pixels)).save(buffer, format="PNG")
    return buffer.getvalue()


@pytest.fixture
def export(tmp_path: Path) -> Path:
    """An export folder with two evaluation cameras and their captured (8-bit RGB) images."""
    folder = tmp_path / "export"
    cameras = []
    for i, frame_id in enumerate(IDS):
        image = f"images/{frame_id}.png"
        (folder / image).parent.mkdir(parents=True, exist_ok=True)
        (folder / image).write_bytes(_png(np.stack([_grey(i)] * 3, axis=-1)))
        cameras.append(
            {
                "id": frame_id,
                "trajectory": "t",
                "role": "seen" if i == 0 else "unseen",
                "image": image,
                "intrinsics": {
                    "model": "PINHOLE",
                    "params": [40.0, 40.0, 24.0, 20.0],
                    "width": WIDTH,
                    "height": HEIGHT,
                    "source": "calibrated",
                },
                "world_from_cam": np.eye(4).tolist(),
                "transform_matrix": np.diag([1.0, -1.0, -1.0, 1.0]).tolist(),
                "pose_sources": {"translation": "optimized", "rotation": "optimized"},
                "fell_back": False,
                "downscaled": {},
            }
        )
    document = {
        "schema_version": 1,
        "scene": "grey",
        "condition": {"poses": "OO", "intrinsics": "calibrated"},
        "axes": {"world": "normalized", "camera": "opencv"},
        "comparison": "the captured images",
        "cameras": cameras,
    }
    (folder / "eval_cameras.json").write_text(json.dumps(document))
    return folder


def _render_grey(i: int) -> np.ndarray:
    """What the 'method' rendered for camera i: its captured picture, somewhat off (grey, 8-bit)."""
    return np.clip(
        _grey(i).astype(int) + np.random.default_rng(10 + i).integers(-20, 21, (HEIGHT, WIDTH)), 0, 255
    ).astype(np.uint8)


def _write_renders(folder: Path, encode: Callable[[np.ndarray], bytes]) -> Path:
    for i, frame_id in enumerate(IDS):
        path = folder / f"{frame_id}.png"
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(encode(_render_grey(i)))
    return folder


def _sixteen_bit_png(pixels: np.ndarray) -> bytes:
    ok, encoded = cv2.imencode(".png", pixels)
    assert ok
    return encoded.tobytes()


def _rgb(grey: np.ndarray) -> np.ndarray:
    return np.stack([grey] * 3, axis=-1)


ENCODINGS: dict[str, tuple[Callable[[np.ndarray], bytes], str | None]] = {
    "8bit-rgb": (lambda g: _png(_rgb(g)), None),
    "8bit-rgba": (lambda g: _png(np.dstack([_rgb(g), np.full_like(g, 128)])), None),
    "8bit-grey": (lambda g: _png(g), "8-bit greyscale, grey repeated into R, G and B"),
    "8bit-grey-alpha": (lambda g: _png(np.dstack([g, np.full_like(g, 255)]), "LA"), "8-bit greyscale with alpha"),
    "16bit-grey": (lambda g: _png(g.astype(np.uint16) * 257), "16-bit greyscale, scaled by 1/257"),
    "16bit-rgb": (lambda g: _sixteen_bit_png(_rgb(g).astype(np.uint16) * 257), "16-bit RGB, scaled by 1/257"),
    "16bit-rgba": (
        lambda g: _sixteen_bit_png(np.dstack([_rgb(g), np.full_like(g, 255)]).astype(np.uint16) * 257),
        "16-bit RGBA, scaled by 1/257 to the 8-bit range, alpha ignored",
    ),
    "palette": (lambda g: _palette(g), "palette, colours looked up in the palette"),
}


def _palette(grey: np.ndarray) -> bytes:
    """A palette PNG of the grey picture: index i is the colour (i, i, i)."""
    image = Image.fromarray(grey, "L").copy()
    image = image.convert("P")
    image.putdata(list(grey.reshape(-1)))
    image.putpalette([level for i in range(256) for level in (i, i, i)])
    buffer = io.BytesIO()
    image.save(buffer, format="PNG")
    return buffer.getvalue()


def _score(export: Path, renders: Path, output: Path) -> tuple[int, str]:
    result = runner.invoke(app, ["bench", "score", str(export), str(renders), "-o", str(output)])
    return result.exit_code, result.output


@pytest.fixture
def reference(export: Path, tmp_path: Path) -> pd.DataFrame:
    renders = _write_renders(tmp_path / "reference", ENCODINGS["8bit-rgb"][0])
    status, output = _score(export, renders, tmp_path / "reference.csv")
    assert status == 0, output
    return pd.read_csv(tmp_path / "reference.csv")


@pytest.mark.parametrize("name", sorted(ENCODINGS))
def test_convertible_render_scores_as_its_8bit_rgb_twin(
    name: str, export: Path, reference: pd.DataFrame, tmp_path: Path
) -> None:
    encode, said = ENCODINGS[name]
    renders = _write_renders(tmp_path / name, encode)
    status, output = _score(export, renders, tmp_path / "scores.csv")
    assert status == 0, output
    if said is None:
        assert "converted" not in output
    else:
        assert f"converted: 2 render(s) {said}" in output and "t/0000.png, t/0001.png" in output
    scores = pd.read_csv(tmp_path / "scores.csv")
    if name == "palette":
        assert Image.open(renders / "t/0000.png").mode == "P"
    for column in ("psnr", "ssim", "lpips"):
        np.testing.assert_allclose(scores[column], reference[column], rtol=1e-5, atol=1e-6)


def test_16bit_greyscale_of_identical_content_scores_as_identical(export: Path, tmp_path: Path) -> None:
    """The issue's case: it scored 3.49 dB (16-bit values clipped to 255)."""
    renders = tmp_path / "renders"
    for i, frame_id in enumerate(IDS):
        (renders / "t").mkdir(parents=True, exist_ok=True)
        (renders / f"{frame_id}.png").write_bytes(_png(_grey(i).astype(np.uint16) * 257))
    status, output = _score(export, renders, tmp_path / "scores.csv")
    assert status == 0, output
    scores = pd.read_csv(tmp_path / "scores.csv")
    assert (scores["psnr"] > 80).all() and (scores["lpips"] < 1e-3).all()


def _tiff(pixels: np.ndarray) -> bytes:
    buffer = io.BytesIO()
    Image.fromarray(pixels).save(buffer, format="TIFF")
    return buffer.getvalue()


def _cmyk_jpeg(grey: np.ndarray) -> bytes:
    buffer = io.BytesIO()
    Image.fromarray(_rgb(grey)).convert("CMYK").save(buffer, format="JPEG")
    return buffer.getvalue()


BAD_RENDERS: dict[str, tuple[Callable[[np.ndarray], bytes], str]] = {
    "text-file": (lambda g: b"this is not an image\n", "not a readable image"),
    "empty-file": (lambda g: b"", "not a readable image"),
    "html-file": (lambda g: b"<html><body>404</body></html>", "not a readable image"),
    "truncated-png": (lambda g: _png(_rgb(g))[: len(_png(_rgb(g))) // 2], "cannot decode the image"),
    "png-header-only": (lambda g: _png(_rgb(g))[:33], "not a readable image"),
    "one-bit": (lambda g: _png(g > 128), "1-bit black and white (Pillow mode 1)"),
    "32-bit-integer-tiff": (lambda g: _tiff(g.astype(np.int32)), "32-bit integer (Pillow mode I)"),
    "32-bit-float-tiff": (lambda g: _tiff(g.astype(np.float32) / 255), "32-bit float (Pillow mode F)"),
    "cmyk-jpeg": (_cmyk_jpeg, "CMYK (Pillow mode CMYK)"),
    "wrong-size": (lambda g: _png(_rgb(g)[:20]), "render is 48x20, camera t/0000 is 48x40"),
}


@pytest.mark.parametrize("name", sorted(BAD_RENDERS))
def test_bad_render_is_an_error_naming_the_file(name: str, export: Path, tmp_path: Path) -> None:
    encode, message = BAD_RENDERS[name]
    renders = _write_renders(tmp_path / "renders", lambda g: _png(_rgb(g)))
    (renders / "t/0000.png").write_bytes(encode(_render_grey(0)))
    output = tmp_path / "scores.csv"
    status, text = _score(export, renders, output)
    assert status == 2, text
    assert "t/0000.png" in text and message in " ".join(text.split()), text
    assert "Traceback" not in text and not output.exists()


BAD_OUTPUTS = {
    "xlsx": ("table.xlsx", "expected a .csv or .parquet file (the formats written), got '.xlsx'"),
    "json": ("table.json", "got '.json'"),
    "txt": ("table.txt", "got '.txt'"),
    "no-suffix": ("table", "got 'no suffix'"),
    "parquet-backup": ("table.parquet.bak", "got '.bak'"),
    "folder": ("existing.csv", "is a folder"),
}


@pytest.mark.parametrize("name", sorted(BAD_OUTPUTS))
def test_output_suffix_is_checked_before_scoring(name: str, export: Path, tmp_path: Path) -> None:
    """Checked first: the renders folder does not even exist, and the error is about --output."""
    file_name, message = BAD_OUTPUTS[name]
    output = tmp_path / file_name
    if name == "folder":
        output.mkdir()
    status, text = _score(export, tmp_path / "no-renders", output)
    assert status == 2, text
    assert f"--output {output}" in " ".join(text.split()) and message in " ".join(text.split()), text
    assert name == "folder" or not output.exists()


@pytest.mark.parametrize("suffix", [".CSV", ".Parquet"])
def test_output_suffix_case_does_not_matter(suffix: str, export: Path, tmp_path: Path) -> None:
    renders = _write_renders(tmp_path / "renders", lambda g: _png(_rgb(g)))
    status, text = _score(export, renders, tmp_path / f"scores{suffix}")
    assert status == 0, text
    read = pd.read_csv if suffix.lower() == ".csv" else pd.read_parquet
    assert len(read(tmp_path / f"scores{suffix}")) == 2


@pytest.mark.parametrize(
    ("pixels", "message"),
    [
        (np.zeros((4, 4, 3), dtype=np.int32), "expected 8- or 16-bit integer pixels, got int32"),
        (np.zeros((4, 4, 3), dtype=np.float32), "got float32"),
        (np.zeros((4, 4, 5), dtype=np.uint8), "with 1 to 4 channels, got (4, 4, 5)"),
        (np.zeros((2, 4, 4, 3), dtype=np.uint8), "got (2, 4, 4, 3)"),
    ],
    ids=["int32", "float32", "five-channels", "batch"],
)
def test_float_rgb_refuses(pixels: np.ndarray, message: str) -> None:
    with pytest.raises(ValueError, match=message.replace("(", r"\(").replace(")", r"\)")):
        float_rgb(pixels)


def test_float_rgb_scales_by_the_integer_range() -> None:
    rgb, note = float_rgb(np.array([[0, 257, 65535]], dtype=np.uint16))
    assert note == "16-bit, scaled by 1/257 to the 8-bit range; grey repeated into R, G and B"
    np.testing.assert_allclose(rgb[0, :, 0], [0.0, 1 / 255, 1.0], rtol=1e-6)
    assert float_rgb(np.zeros((2, 2, 3), dtype=np.uint8))[1] is None


def test_ground_truth_16bit_png_is_read_to_scale(tmp_path: Path) -> None:
    path = tmp_path / "gt.png"
    path.write_bytes(_png(np.full((4, 4), 51400, dtype=np.uint16)))
    np.testing.assert_allclose(load_image_rgb(path), 51400 / 65535, rtol=1e-6)
