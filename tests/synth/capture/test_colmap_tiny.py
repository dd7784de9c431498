"""COLMAP reconstructs the tiny capture: >= 95 % of its frames registered, camera centres within 1 % of
the scene size of the truth after a Sim(3) alignment. Exhaustive matching, no pose priors, every COLMAP
step on one thread as in `pivot process`: with two threads the result changes run to run, and one CI run
(with the v1-sized calibration error as the starting intrinsics) ended with one camera 54 m off."""

from __future__ import annotations

import shutil
from pathlib import Path

import av
import numpy as np
import PIL.Image  # noqa: F401  (before pycolmap: importing pycolmap first breaks Pillow's PNG/zlib encoder)
import pycolmap
import pytest

from pivot_testbed.geometry import geodesic_angle_deg, umeyama
from pivot_testbed.synth.ground_truth import GroundTruth

KEEP_MOVED_M = 0.3
KEEP_TURNED_DEG = 10.0


def _kept_by_motion(world_from_cam: list[np.ndarray]) -> list[int]:
    """Indices a 0.3 m / 10 degree motion threshold keeps (the first frame, then any far enough from the last kept)."""
    kept = [0]
    for i in range(1, len(world_from_cam)):
        last = world_from_cam[kept[-1]]
        moved = np.linalg.norm(world_from_cam[i][:3, 3] - last[:3, 3])
        turned = geodesic_angle_deg(last[:3, :3], world_from_cam[i][:3, :3])
        if moved >= KEEP_MOVED_M or turned >= KEEP_TURNED_DEG:
            kept.append(i)
    return kept


def _images(capture: Path, truth: GroundTruth, folder: Path) -> tuple[dict[str, list[str]], dict[str, np.ndarray]]:
    """Write the frames COLMAP sees (kept video frames decoded as PNG, photos as they are); their true poses."""
    names: dict[str, list[str]] = {}
    poses: dict[str, np.ndarray] = {}
    for trajectory in truth.trajectories:
        (folder / trajectory.name).mkdir(parents=True)
        names[trajectory.name] = []
        if trajectory.video is not None:
            kept = _kept_by_motion([f.world_from_cam for f in trajectory.frames])
            assert kept == list(range(len(trajectory.frames))), "the preset's frame rate keeps every frame"
            with av.open(str(capture / trajectory.video["file"])) as container:
                for index, frame in enumerate(container.decode(video=0)):
                    name = f"{trajectory.name}/{index:04d}.png"
                    frame.to_image().save(folder / name)
                    names[trajectory.name].append(name)
                    poses[name] = truth.frame(trajectory.video["file"], index).world_from_cam
        else:
            for photo in trajectory.frames:
                name = f"{trajectory.name}/{Path(photo.file).name}"
                shutil.copyfile(capture / photo.file, folder / name)
                names[trajectory.name].append(name)
                poses[name] = photo.world_from_cam
    return names, poses


@pytest.mark.slow
@pytest.mark.usefixtures("colmap")
def test_colmap_registers_the_tiny_capture(tiny_dir: Path, tiny_truth: GroundTruth, tmp_path: Path) -> None:
    images = tmp_path / "images"
    names, true_poses = _images(tiny_dir, tiny_truth, images)
    database = tmp_path / "database.db"
    extraction = pycolmap.FeatureExtractionOptions()
    extraction.num_threads = 1
    for trajectory in tiny_truth.trajectories:
        # one camera per trajectory, started from its calibration (refined by bundle adjustment)
        reader = pycolmap.ImageReaderOptions()
        reader.camera_model = trajectory.calibrated_intrinsics.model.value
        reader.camera_params = ",".join(repr(p) for p in trajectory.calibrated_intrinsics.params)
        pycolmap.extract_features(
            database, images, image_names=names[trajectory.name], camera_mode=pycolmap.CameraMode.SINGLE,
            reader_options=reader, extraction_options=extraction, device=pycolmap.Device.cpu,
        )  # fmt: skip
    matching = pycolmap.FeatureMatchingOptions()
    matching.num_threads = 1
    pycolmap.match_exhaustive(database, matching_options=matching, device=pycolmap.Device.cpu)
    options = pycolmap.IncrementalPipelineOptions()
    options.num_threads = 1
    options.random_seed = 0
    reconstructions = pycolmap.incremental_mapping(database, images, tmp_path / "sparse", options=options)
    model = max(reconstructions.values(), key=lambda r: r.num_reg_images())

    registered = {image.name: image.cam_from_world().inverse().translation for image in model.images.values()}
    rate = len(registered) / len(true_poses)
    missing = sorted(set(true_poses) - set(registered))
    assert rate >= 0.95, f"registered {len(registered)}/{len(true_poses)}: missing {missing}"
    estimated = np.array(list(registered.values()))
    truth = np.array([true_poses[name][:3, 3] for name in registered])
    alignment = umeyama(estimated, truth, with_scale=True)
    error_m = np.linalg.norm(alignment.apply_points(estimated) - truth, axis=1)
    scene_size_m = tiny_truth.document.world.size_m
    print(
        f"COLMAP tiny: registered {len(registered)}/{len(true_poses)} ({rate:.0%}); centre error after Sim3: "
        f"mean {error_m.mean():.3f} m, max {error_m.max():.3f} m = {error_m.max() / scene_size_m:.2%} of the "
        f"{scene_size_m:g} m scene"
    )
    assert error_m.max() <= 0.01 * scene_size_m
