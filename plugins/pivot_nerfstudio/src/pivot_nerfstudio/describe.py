"""Print, as JSON, the cameras nerfstudio builds for an export, to check them against the export itself.

    python -m pivot_nerfstudio.describe EXPORT --out CAMERAS.json [--downscale-factor N] [--dataparser NAME]

The dataparser is taken the way `ns-train` takes it: by name from nerfstudio's registry, which holds its
own parsers and, through plugin discovery (the `nerfstudio.dataparser_configs` entry point), `pivot-data`
(the default); then set up and asked for its `train`, `val` and `test` outputs. Nerfstudio's stock
`nerfstudio-data` is set up as a user keeping our normalization would run it (`--orientation-method none
--center-method none --auto-scale-poses False --load-3D-points True`).

For each split: image files, camera-to-world (3x4, OpenGL axes), fx, fy, cx, cy, width, height, camera
type names and distortion `[k1, k2, k3, k4, p1, p2]`; plus the dataparser transform and scale and the
number of initial points. `eval_cameras` holds the cameras the renderer builds from
`eval_cameras.json` (full resolution), in the same form.
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from nerfstudio.cameras.cameras import Cameras, CameraType
from nerfstudio.configs.dataparser_configs import all_dataparsers

from pivot_nerfstudio.cameras import to_cameras
from pivot_nerfstudio.render import read_eval_cameras

ENTRY_POINT = "pivot-data"
STOCK = "nerfstudio-data"


def cameras_document(cameras: Cameras) -> dict[str, Any]:
    """The fields of a `Cameras` batch as plain lists."""
    return {
        "camera_to_worlds": cameras.camera_to_worlds.tolist(),
        "fx": cameras.fx[:, 0].tolist(),
        "fy": cameras.fy[:, 0].tolist(),
        "cx": cameras.cx[:, 0].tolist(),
        "cy": cameras.cy[:, 0].tolist(),
        "width": cameras.width[:, 0].tolist(),
        "height": cameras.height[:, 0].tolist(),
        "camera_type": [CameraType(int(t)).name for t in cameras.camera_type[:, 0]],
        "distortion_params": cameras.distortion_params.tolist() if cameras.distortion_params is not None else None,
    }


def describe(export: Path, downscale_factor: int = 1, dataparser: str = ENTRY_POINT) -> dict[str, Any]:
    if dataparser not in all_dataparsers:
        raise RuntimeError(f"nerfstudio does not see the {dataparser!r} dataparser: is pivot-nerfstudio installed?")
    config = all_dataparsers[dataparser]
    config.data = export
    config.downscale_factor = downscale_factor
    if dataparser == STOCK:
        config.orientation_method, config.center_method, config.auto_scale_poses = "none", "none", False
        config.load_3D_points = True
    parser = config.setup()
    document: dict[str, Any] = {"splits": {}}
    for split in ("train", "val", "test"):
        outputs = parser.get_dataparser_outputs(split=split)
        document["splits"][split] = {
            "image_filenames": [str(Path(f).relative_to(export)) for f in outputs.image_filenames],
            "cameras": cameras_document(outputs.cameras),
            "dataparser_transform": outputs.dataparser_transform.tolist(),
            "dataparser_scale": outputs.dataparser_scale,
            "points": len(outputs.metadata.get("points3D_xyz", [])),
        }
    eval_cameras = read_eval_cameras(export)
    document["eval_cameras"] = {
        "ids": [camera_id for camera_id, _ in eval_cameras],
        "cameras": cameras_document(to_cameras([record for _, record in eval_cameras])),
    }
    return document


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m pivot_nerfstudio.describe", description=__doc__.split("\n")[0])
    parser.add_argument("export", type=Path, help="a pivot export folder (nerfstudio format)")
    parser.add_argument("--out", type=Path, required=True, help="where to write the JSON document")
    parser.add_argument("--downscale-factor", type=int, default=1, help="the dataparser's downscale_factor")
    parser.add_argument("--dataparser", default=ENTRY_POINT, help=f"registered name ({ENTRY_POINT}, {STOCK}, ...)")
    args = parser.parse_args(argv)
    document = describe(args.export.resolve(), args.downscale_factor, args.dataparser)
    args.out.write_text(json.dumps(document), encoding="utf-8")


if __name__ == "__main__":
    main()
