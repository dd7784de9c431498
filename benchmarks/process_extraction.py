"""`pivot process`'s feature extraction on every core against one thread, in one run, and that both agree.

The database of a processed scene is built twice from its images (`sfm.database.build_database`, the
scene's calibrated cameras and measured position priors, as `pivot process` does): with one extraction
thread (the baseline: what the package did before it wrote the images into the database first) and with
every core. The script checks that the two databases hold the same images under the same ids, the same
frames and byte-identical keypoints and descriptors, and prints the wall-clock and CPU seconds of each and
their ratio.

    .venv/bin/python benchmarks/process_extraction.py SCENE [--max-num-features 1500] [--max-image-size 1600]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np
import pycolmap

from pivot_testbed.process.frames_stage import IMAGES_DIR
from pivot_testbed.process.sfm_stage import sfm_inputs
from pivot_testbed.scene.io import load_scene
from pivot_testbed.sfm.database import build_database


def _contents(path: Path) -> dict[int, tuple[str, int, int, bytes, bytes]]:
    database = pycolmap.Database.open(str(path))
    try:
        return {
            image.image_id: (
                image.name,
                image.camera_id,
                image.frame_id,
                np.ascontiguousarray(database.read_keypoints(image.image_id)).tobytes(),
                np.ascontiguousarray(database.read_descriptors(image.image_id).data).tobytes(),
            )
            for image in database.read_all_images()
        }
    finally:
        database.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scene", type=Path)
    parser.add_argument("--max-num-features", type=int, default=1500)
    parser.add_argument("--max-image-size", type=int, default=1600)
    args = parser.parse_args()
    scene = load_scene(args.scene)
    cameras, images = sfm_inputs(scene)
    timings = {}
    with tempfile.TemporaryDirectory() as work:
        for threads in (1, -1):
            path = Path(work) / f"threads{threads}.db"
            wall, cpu = time.perf_counter(), time.process_time()
            build_database(
                path, args.scene / IMAGES_DIR, cameras, images, args.max_image_size, args.max_num_features, threads
            )
            timings[threads] = (time.perf_counter() - wall, time.process_time() - cpu)
            print(f"threads {threads:>2}: {timings[threads][0]:6.1f} s wall, {timings[threads][1]:6.1f} CPU-s")
        one, every = _contents(Path(work) / "threads1.db"), _contents(Path(work) / "threads-1.db")
    if one != every:
        differ = sorted(i for i in one.keys() | every.keys() if one.get(i) != every.get(i))
        raise SystemExit(f"the databases differ at {len(differ)} image ids, e.g. {differ[:5]}")
    print(f"{len(one)} images: same ids, frames, keypoints and descriptors")
    print(f"every core / one thread: {timings[1][0] / timings[-1][0]:.2f}x faster (wall)")


if __name__ == "__main__":
    main()
