"""EWA projection of 3D Gaussians into pinhole cameras, as gsplat 1.5.3's fused CUDA projection does it.

Differentiable (plain autograd, vectorized over cameras x Gaussians) with respect to means, quats, scales,
opacities, viewmats and Ks. Culled pairs (camera, Gaussian) get `radii` 0 and zeros elsewhere; the
quantities that feed divisions are made finite there first, so no NaN reaches a gradient.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

ALPHA_THRESHOLD = 1.0 / 255.0
"""gsplat's smallest alpha that counts (`ALPHA_THRESHOLD`): fainter fragments are skipped."""

RADIUS_SIGMAS = 3.33
"""gsplat's largest half-extent of a Gaussian's box, in standard deviations of the blurred 2D covariance."""


@dataclass(frozen=True)
class Projection:
    """Every camera x Gaussian pair, [C, N, ...]; pairs with `radii` 0 on either axis are not drawn."""

    radii: torch.Tensor  # [C, N, 2] int32 pixels: half-extent of the box along x and y
    means2d: torch.Tensor  # [C, N, 2] pixels (x right, y down; pixel centres at +0.5)
    depths: torch.Tensor  # [C, N] camera z in world units
    conics: torch.Tensor  # [C, N, 3] inverse 2D covariance (xx, xy, yy), pixels^-2
    opacities: torch.Tensor  # [C, N] opacity drawn with (times the compensation in antialiased mode)

    @property
    def visible(self) -> torch.Tensor:
        return (self.radii > 0).all(dim=-1)


def rotation_from_quats(quats: torch.Tensor) -> torch.Tensor:
    """Rotation matrices [N, 3, 3] of quaternions [N, 4] (w, x, y, z), normalized first."""
    w, x, y, z = torch.nn.functional.normalize(quats, p=2, dim=-1).unbind(-1)
    rows = [
        1 - 2 * (y * y + z * z),
        2 * (x * y - w * z),
        2 * (x * z + w * y),
        2 * (x * y + w * z),
        1 - 2 * (x * x + z * z),
        2 * (y * z - w * x),
        2 * (x * z - w * y),
        2 * (y * z + w * x),
        1 - 2 * (x * x + y * y),
    ]
    return torch.stack(rows, dim=-1).reshape((*quats.shape[:-1], 3, 3))


def project(
    means: torch.Tensor,
    quats: torch.Tensor,
    scales: torch.Tensor,
    opacities: torch.Tensor,
    viewmats: torch.Tensor,
    Ks: torch.Tensor,
    width: int,
    height: int,
    *,
    near_plane: float,
    far_plane: float,
    radius_clip: float,
    eps2d: float,
    antialiased: bool,
) -> Projection:
    """Project N Gaussians into C cameras (`viewmats` cam_from_world [C, 4, 4], OpenCV axes; `Ks` [C, 3, 3]).

    gsplat's rules: pairs nearer than `near_plane` or farther than `far_plane` are culled; the camera-space
    x/z and y/z used in the Jacobian are clamped to 1.3x the field of view; `eps2d` is added to the 2D
    covariance's diagonal (the antialiasing `compensation` sqrt(det before / det after) then scales the
    opacity in antialiased mode); the box half-extent is ceil(k * sqrt(var)) per axis with
    k = min(3.33, sqrt(2 ln(255 opacity))), so that the box holds every pixel whose alpha reaches 1/255;
    opacities below 1/255, boxes within `radius_clip` on both axes and boxes off the image are culled.
    """
    means_c = torch.einsum("cij,nj->cni", viewmats[:, :3, :3], means) + viewmats[:, None, :3, 3]
    depths = means_c[..., 2]  # [C, N]
    in_depth = (depths >= near_plane) & (depths <= far_plane)
    z = torch.where(in_depth, depths, torch.ones_like(depths))  # finite everywhere, exact where used

    # Sigma_2d = J R Sigma R^T J^T with Sigma = (Rq S)(Rq S)^T, i.e. T T^T for T = J R Rq S, written out per row
    # of J (its two rows have two non-zero entries each) so that no tiny matrix products are batched.
    rotated = torch.einsum("cij,njk->cnik", viewmats[:, :3, :3], rotation_from_quats(quats) * scales[:, None, :])
    fx, fy = Ks[:, 0, 0, None], Ks[:, 1, 1, None]  # [C, 1]
    cx, cy = Ks[:, 0, 2, None], Ks[:, 1, 2, None]
    tan_fovx, tan_fovy = 0.5 * width / fx, 0.5 * height / fy
    lim_x_pos, lim_x_neg = (width - cx) / fx + 0.3 * tan_fovx, cx / fx + 0.3 * tan_fovx
    lim_y_pos, lim_y_neg = (height - cy) / fy + 0.3 * tan_fovy, cy / fy + 0.3 * tan_fovy
    x, y = means_c[..., 0], means_c[..., 1]
    tx = z * torch.clamp(x / z, min=-lim_x_neg, max=lim_x_pos)
    ty = z * torch.clamp(y / z, min=-lim_y_neg, max=lim_y_pos)
    row_x = (fx / z)[..., None] * rotated[..., 0, :] - (fx * tx / (z * z))[..., None] * rotated[..., 2, :]
    row_y = (fy / z)[..., None] * rotated[..., 1, :] - (fy * ty / (z * z))[..., None] * rotated[..., 2, :]
    means2d = torch.stack([fx * x / z + cx, fy * y / z + cy], dim=-1)

    a, b, c = (row_x * row_x).sum(-1), (row_x * row_y).sum(-1), (row_y * row_y).sum(-1)
    det_orig = a * c - b * b
    a, c = a + eps2d, c + eps2d
    det = a * c - b * b
    valid = in_depth & (det > 0)
    det_safe = torch.where(valid, det, torch.ones_like(det))
    conics = torch.stack([c / det_safe, -b / det_safe, a / det_safe], dim=-1)
    drawn_opacities = opacities[None, :].expand_as(depths)
    if antialiased:
        compensation = torch.sqrt(torch.clamp(det_orig / det_safe, min=0.0))
        drawn_opacities = drawn_opacities * compensation

    with torch.no_grad():
        opacity = drawn_opacities.detach()
        drawn = valid & (opacity >= ALPHA_THRESHOLD)
        log_ratio = torch.log(torch.clamp(opacity, min=ALPHA_THRESHOLD) / ALPHA_THRESHOLD)
        extent = torch.clamp(torch.sqrt(2.0 * log_ratio), max=RADIUS_SIGMAS)
        radius_x = torch.ceil(extent * torch.sqrt(torch.where(drawn, a, torch.ones_like(a)).detach()))
        radius_y = torch.ceil(extent * torch.sqrt(torch.where(drawn, c, torch.ones_like(c)).detach()))
        drawn = drawn & ((radius_x > radius_clip) | (radius_y > radius_clip))
        center = means2d.detach()
        drawn = drawn & (center[..., 0] + radius_x > 0) & (center[..., 0] - radius_x < width)
        drawn = drawn & (center[..., 1] + radius_y > 0) & (center[..., 1] - radius_y < height)
        radii = (torch.stack([radius_x, radius_y], dim=-1) * drawn[..., None]).to(torch.int32)

    keep = drawn[..., None]
    return Projection(
        radii=radii,
        means2d=torch.where(keep, means2d, torch.zeros_like(means2d)),
        depths=torch.where(drawn, depths, torch.zeros_like(depths)),
        conics=torch.where(keep, conics, torch.zeros_like(conics)),
        opacities=drawn_opacities,
    )


def check_finite_cameras(viewmats: torch.Tensor, Ks: torch.Tensor) -> None:
    """A clear error for cameras that cannot be projected into (NaN poses, zero focal lengths)."""
    if not bool(torch.isfinite(viewmats).all()):
        raise ValueError("viewmats: every entry must be finite")
    focal = torch.stack([Ks[:, 0, 0], Ks[:, 1, 1]], dim=-1)
    if not bool(torch.isfinite(Ks).all()) or not bool((focal > 0).all()):
        raise ValueError("Ks: every entry must be finite and fx, fy positive")
