"""Training the Gaussians on the export's training images, as gsplat's `simple_trainer` does, and rendering them.

One training image per step, in an order drawn from the seed (a new permutation each epoch); the loss is
L1 + D-SSIM against the captured image (downscaled by the settings' integer factor), rendered through the
camera's own model (`cameras`: pinhole raster, warp to the distortion). Adam per parameter with
simple_trainer's learning rates (means scaled by the scene scale and decayed exponentially to 1%);
densification and pruning by gsplat's own `DefaultStrategy` (plain PyTorch, so it runs on CPU tensors too)
with a Gaussian budget, its schedule scaled from simple_trainer's 30,000 iterations to `iterations`; one
more SH degree every `sh_degree_interval` steps. A learned constant background colour fills what no Gaussian
covers. With `refine_cameras`, a per-image SE(3) correction (axis-angle and translation, applied in the
camera frame) and a per-camera log focal scale are optimized beside the Gaussians (nerfstudio's camera
optimizer, plus the focal); the evaluation cameras are never corrected.

A non-finite loss stops training with `TrainingDivergedError` naming the iteration and the last finite
loss; nothing is written before training ends, so the run folder holds no half-trained model.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch
from numpy.typing import NDArray
from PIL import Image

from pivot_testbed.bench.methods.builtin.training_views import TrainingView
from pivot_testbed.bench.methods.gsplat.cameras import PinholeView, pinhole_view, warp, warp_grid
from pivot_testbed.bench.methods.gsplat.loss import photometric_loss
from pivot_testbed.bench.methods.gsplat.model import TrainedGaussians, initial_parameters, initial_points
from pivot_testbed.bench.methods.gsplat.rasterize import rasterize
from pivot_testbed.bench.methods.gsplat.settings import GsplatSettings
from pivot_testbed.export.images import downscaled_intrinsics
from pivot_testbed.scene.model import Intrinsics

SIMPLE_TRAINER_STEPS = 30_000
"""The length of gsplat's `simple_trainer` schedule, which the densification schedule is scaled from."""
LOSS_LOG_EVERY = 25
"""`train.json` keeps the loss of every this many iterations."""
PROGRESS_EVERY = 100
"""Iterations between progress lines (logger `pivot_testbed.gsplat`, level INFO)."""
log = logging.getLogger("pivot_testbed.gsplat")


class TrainingDivergedError(ValueError):
    """The loss became NaN or infinite; the message names the iteration and the last finite loss.

    A ValueError: what makes it diverge is almost always an option (a learning rate), so the CLI prints it as
    a one-line user error."""


@dataclass(frozen=True)
class TrainingImage:
    """One training view as the optimizer sees it."""

    name: str
    camera_key: int
    """Index of its intrinsics among the distinct training intrinsics (one focal scale each)."""
    cam_from_world: torch.Tensor
    """(4, 4), OpenCV axes."""
    target: torch.Tensor
    """(H, W, 3) in [0, 1] at the training resolution."""
    valid: torch.Tensor
    """(H, W, 1) bool: pixels the pinhole holds."""


@dataclass
class TrainingResult:
    gaussians: TrainedGaussians
    summary: dict[str, Any] = field(default_factory=dict)


@contextmanager
def torch_threads(count: int) -> Iterator[None]:
    """Torch's intra-op CPU threads set to `count` inside the block, restored after it."""
    before = torch.get_num_threads()
    torch.set_num_threads(count)
    try:
        yield
    finally:
        torch.set_num_threads(before)


def downscale_image(image: NDArray[np.uint8], factor: int) -> NDArray[np.uint8]:
    """`factor` x `factor` box average after cutting the remainder at the right and bottom (`pivot export`'s)."""
    if factor == 1:
        return image
    height, width = image.shape[0] // factor, image.shape[1] // factor
    if width == 0 or height == 0:
        raise ValueError(
            f"gsplat option 'downscale': {factor} leaves nothing of a {image.shape[1]}x{image.shape[0]} image"
        )
    reduced = Image.fromarray(image[: height * factor, : width * factor]).reduce(factor)
    return np.asarray(reduced)


def scene_scale(camera_centres: NDArray[np.float64]) -> float:
    """simple_trainer's scene scale: 1.1 x the largest distance of a training camera from their mean."""
    spread = np.linalg.norm(camera_centres - camera_centres.mean(axis=0), axis=1).max()
    return float(1.1 * max(spread, 1e-6))


def _axis_angle_matrix(rotation: torch.Tensor) -> torch.Tensor:
    """Rodrigues' rotation (3, 3) of an axis-angle vector (3,), differentiable at zero."""
    theta2 = (rotation * rotation).sum()
    theta = torch.sqrt(theta2 + 1e-24)
    zero = torch.zeros((), dtype=rotation.dtype, device=rotation.device)
    skew = torch.stack(
        [zero, -rotation[2], rotation[1], rotation[2], zero, -rotation[0], -rotation[1], rotation[0], zero]
    ).view(3, 3)
    small = theta2 < 1e-8
    a = torch.where(small, 1.0 - theta2 / 6.0, torch.sin(theta) / theta)
    b = torch.where(small, 0.5 - theta2 / 24.0, (1.0 - torch.cos(theta)) / (theta2 + 1e-24))
    eye = torch.eye(3, dtype=rotation.dtype, device=rotation.device)
    return eye + a * skew + b * (skew @ skew)


def corrected_pose(cam_from_world: torch.Tensor, delta: torch.Tensor) -> torch.Tensor:
    """`cam_from_world` moved by the 6-vector `delta` (axis-angle, translation) in the camera frame."""
    correction = torch.eye(4, dtype=cam_from_world.dtype, device=cam_from_world.device)
    correction = torch.cat(
        [torch.cat([_axis_angle_matrix(delta[:3]), delta[3:].unsqueeze(1)], dim=1), correction[3:]], dim=0
    )
    return correction @ cam_from_world


def _budget_strategy(settings: GsplatSettings) -> Any:
    """gsplat's DefaultStrategy with the budget (`max_gaussians`), its schedule scaled to `iterations`."""
    from gsplat.strategy import DefaultStrategy

    @dataclass
    class BudgetStrategy(DefaultStrategy):
        """DefaultStrategy whose growth stops at `max_gaussians`: only the highest-gradient candidates grow."""

        max_gaussians: int = 1_000_000

        @torch.no_grad()
        def _grow_gs(self, params: Any, optimizers: Any, state: dict[str, Any], step: int) -> tuple[int, int]:
            count, grad2d = state["count"], state["grad2d"]
            average = grad2d / count.clamp_min(1)
            candidates = torch.where(average > self.grow_grad2d)[0]
            allowed = max(0, self.max_gaussians - len(params["means"]))  # each grown Gaussian adds one
            if len(candidates) > allowed:
                ranked = candidates[torch.argsort(average[candidates], descending=True, stable=True)]
                grad2d[ranked[allowed:]] = 0.0
            return super()._grow_gs(params, optimizers, state, step)

    scale = settings.iterations / SIMPLE_TRAINER_STEPS
    refine_start = max(2 * settings.refine_every, round(500 * scale))
    return BudgetStrategy(
        grow_grad2d=settings.grow_grad2d,
        refine_start_iter=refine_start,
        refine_stop_iter=max(refine_start + 1, round(15_000 * scale)),
        reset_every=max(settings.refine_every, round(3_000 * scale)),
        refine_every=settings.refine_every,
        max_gaussians=settings.max_gaussians,
    )


def _check_device(settings: GsplatSettings) -> torch.device:
    if settings.device == "cuda" and not torch.cuda.is_available():
        raise ValueError("gsplat option 'device': 'cuda' was asked for but this torch sees no CUDA device")
    return torch.device(settings.device.value)


def _training_images(
    views: Sequence[TrainingView], settings: GsplatSettings, device: torch.device
) -> tuple[list[TrainingImage], list[PinholeView]]:
    keys: dict[tuple[Any, ...], int] = {}
    pinholes: list[PinholeView] = []
    images = []
    for view in views:
        intrinsics: Intrinsics = downscaled_intrinsics(view.intrinsics, settings.downscale)
        key = (intrinsics.model, intrinsics.width, intrinsics.height, tuple(intrinsics.params))
        if key not in keys:
            keys[key] = len(pinholes)
            pinholes.append(pinhole_view(intrinsics))
        pixels = downscale_image(view.image, settings.downscale)
        pinhole = pinholes[keys[key]]
        images.append(
            TrainingImage(
                name=view.name,
                camera_key=keys[key],
                cam_from_world=torch.as_tensor(np.linalg.inv(view.world_from_cam), dtype=torch.float32, device=device),
                target=torch.tensor(pixels, device=device).float() / 255.0,
                valid=torch.as_tensor(pinhole.valid, device=device).unsqueeze(-1),
            )
        )
    return images, pinholes


def render_view(
    params: Mapping[str, torch.Tensor],
    background_rgb: torch.Tensor,
    cam_from_world: torch.Tensor,
    pinhole: PinholeView,
    grid: torch.Tensor | None,
    sh_degree: int,
    activated: bool = False,
) -> tuple[torch.Tensor, dict[str, Any]]:
    """The (H, W, 3) image of one camera, and the rasteriser's meta; `activated`: `params` hold linear scales,
    normalized quats and opacities in [0, 1] (a `TrainedGaussians`), else gsplat's raw parameters."""
    if activated:
        scales, opacities, sh = params["scales"], params["opacities"], params["sh"]
    else:
        scales, opacities = torch.exp(params["scales"]), torch.sigmoid(params["opacities"])
        sh = torch.cat([params["sh0"], params["shN"]], dim=1)
    K = torch.as_tensor(pinhole.pinhole_matrix, dtype=torch.float32, device=cam_from_world.device)
    colours, alphas, meta = rasterize(
        params["means"],
        params["quats"],
        scales,
        opacities,
        sh,
        cam_from_world.unsqueeze(0),
        K.unsqueeze(0),
        pinhole.pinhole_width,
        pinhole.pinhole_height,
        sh_degree=sh_degree,
    )
    image = colours[0] + (1.0 - alphas[0]) * background_rgb
    return warp(image, grid), meta


def train_gaussians(
    views: Sequence[TrainingView],
    points_xyz: NDArray[np.float64],
    points_rgb: NDArray[np.uint8],
    settings: GsplatSettings,
    seed: int,
) -> TrainingResult:
    """Train the Gaussians on `views` from the points (see the module docstring)."""
    if not views:
        raise ValueError("gsplat: the export has no training image")
    device = _check_device(settings)
    start = time.perf_counter()
    torch.manual_seed(seed)
    generator = torch.Generator().manual_seed(seed)
    images, pinholes = _training_images(views, settings, device)
    centres = np.array([view.world_from_cam[:3, 3] for view in views])
    scale = scene_scale(centres)
    xyz, colours = initial_points(points_xyz, points_rgb, centres, settings.max_gaussians, seed)
    initial = initial_parameters(xyz, colours, settings.sh_degree, settings.initial_opacity)
    params = {name: torch.nn.Parameter(value.to(device)) for name, value in initial.items()}
    learning_rates = {
        "means": settings.means_lr * scale,
        "scales": settings.scales_lr,
        "quats": settings.quats_lr,
        "opacities": settings.opacities_lr,
        "sh0": settings.sh0_lr,
        "shN": settings.shn_lr,
    }
    optimizers = {
        name: torch.optim.Adam([{"params": params[name], "lr": lr, "name": name}], eps=1e-15)
        for name, lr in learning_rates.items()
    }
    means_schedule = torch.optim.lr_scheduler.ExponentialLR(
        optimizers["means"], gamma=0.01 ** (1.0 / settings.iterations)
    )
    background_logit = torch.nn.Parameter(torch.zeros(3, device=device))
    extra: list[torch.nn.Parameter] = [background_logit]
    extra_lrs = [settings.background_lr]
    pose_deltas = focal_logs = None
    if settings.refine_cameras:
        pose_deltas = torch.nn.Parameter(torch.zeros(len(images), 6, device=device))
        focal_logs = torch.nn.Parameter(torch.zeros(len(pinholes), device=device))
        extra += [pose_deltas, focal_logs]
        extra_lrs += [settings.camera_lr, settings.camera_lr]
    extra_optimizer = torch.optim.Adam([{"params": [p], "lr": lr} for p, lr in zip(extra, extra_lrs, strict=True)])
    strategy = _budget_strategy(settings) if settings.densify else None
    state = strategy.initialize_state(scene_scale=scale) if strategy is not None else {}
    if strategy is not None:
        strategy.check_sanity(params, optimizers)
    fixed_grids = [warp_grid(p, None, device) for p in pinholes]

    losses: list[tuple[int, float]] = []
    last_finite: tuple[int, float] | None = None
    order = torch.randperm(len(images), generator=generator)
    for step in range(settings.iterations):
        position = step % len(images)
        if step > 0 and position == 0:
            order = torch.randperm(len(images), generator=generator)
        index = int(order[position])
        image = images[index]
        pinhole = pinholes[image.camera_key]
        cam_from_world, grid = image.cam_from_world, fixed_grids[image.camera_key]
        if pose_deltas is not None and focal_logs is not None:
            cam_from_world = corrected_pose(cam_from_world, pose_deltas[index])
            grid = warp_grid(pinhole, torch.exp(focal_logs[image.camera_key]), device)
        degree = min(step // settings.sh_degree_interval, settings.sh_degree)
        rendered, meta = render_view(params, torch.sigmoid(background_logit), cam_from_world, pinhole, grid, degree)
        if strategy is not None:
            strategy.step_pre_backward(params, optimizers, state, step, meta)
        rendered = torch.where(image.valid, rendered, image.target)
        loss = photometric_loss(rendered, image.target, settings.ssim_lambda)
        value = float(loss.detach())
        if not math.isfinite(value):
            last = (
                "none (the first loss)"
                if last_finite is None
                else f"{last_finite[1]:.6g} at iteration {last_finite[0]}"
            )
            raise TrainingDivergedError(
                f"gsplat: the loss became {value} at iteration {step} (image {image.name}); last finite loss: {last}. "
                "Lower the learning rates or check the export's poses"
            )
        last_finite = (step, value)
        if step % LOSS_LOG_EVERY == 0 or step == settings.iterations - 1:
            losses.append((step, value))
        if step % PROGRESS_EVERY == 0:
            elapsed = time.perf_counter() - start
            log.info(
                "iteration %d/%d: loss %.4f, %d Gaussians, %.0f s",
                step,
                settings.iterations,
                value,
                len(params["means"]),
                elapsed,
            )
        loss.backward()
        for optimizer in optimizers.values():
            optimizer.step()
            optimizer.zero_grad(set_to_none=True)
        extra_optimizer.step()
        extra_optimizer.zero_grad(set_to_none=True)
        means_schedule.step()
        if strategy is not None:
            strategy.step_post_backward(params, optimizers, state, step, meta, packed=False)

    seconds = time.perf_counter() - start
    gaussians = TrainedGaussians.from_parameters(params, torch.sigmoid(background_logit), settings.sh_degree)
    summary: dict[str, Any] = {
        "seed": seed,
        "device": str(device),
        "training_images": len(images),
        "training_size": [[p.width, p.height] for p in pinholes],
        "pinhole_size": [[p.pinhole_width, p.pinhole_height] for p in pinholes],
        "scene_scale": scale,
        "initial_gaussians": len(xyz),
        "gaussians": len(gaussians),
        "iterations": settings.iterations,
        "train_s": seconds,
        "iterations_per_s": settings.iterations / seconds if seconds > 0 else None,
        "loss": losses,
        "background_rgb": gaussians.background_rgb.tolist(),
    }
    if strategy is not None:
        summary["densification"] = {
            "refine_start_iter": strategy.refine_start_iter,
            "refine_stop_iter": strategy.refine_stop_iter,
            "refine_every": strategy.refine_every,
            "reset_every": strategy.reset_every,
        }
    if pose_deltas is not None and focal_logs is not None:
        deltas = pose_deltas.detach().cpu()
        summary["camera_refinement"] = {
            "rotation_deg": {
                img.name: math.degrees(float(d[:3].norm())) for img, d in zip(images, deltas, strict=True)
            },
            "translation": {img.name: float(d[3:].norm()) for img, d in zip(images, deltas, strict=True)},
            "focal_scale": [float(torch.exp(f)) for f in focal_logs.detach().cpu()],
        }
    return TrainingResult(gaussians, summary)


@torch.no_grad()
def render_image(
    gaussians: TrainedGaussians, intrinsics: Intrinsics, world_from_cam: NDArray[np.float64], device: torch.device
) -> NDArray[np.uint8]:
    """The 8-bit (H, W, 3) image of one evaluation camera, at its intrinsics (distortion included) and size."""
    pinhole = pinhole_view(intrinsics)
    grid = warp_grid(pinhole, None, device)
    params = {
        "means": gaussians.means,
        "quats": gaussians.quats,
        "scales": gaussians.scales,
        "opacities": gaussians.opacities,
        "sh": gaussians.sh,
    }
    cam_from_world = torch.as_tensor(np.linalg.inv(world_from_cam), dtype=torch.float32, device=device)
    image, _ = render_view(params, gaussians.background_rgb, cam_from_world, pinhole, grid, gaussians.sh_degree, True)
    valid = torch.as_tensor(pinhole.valid, device=device).unsqueeze(-1)
    image = torch.where(valid, image, gaussians.background_rgb)
    return np.asarray((image.clamp(0.0, 1.0) * 255.0 + 0.5).to(torch.uint8).cpu().numpy())
