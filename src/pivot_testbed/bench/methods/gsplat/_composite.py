"""Front-to-back alpha compositing of projected Gaussians, gsplat's rules, as per-pixel fragment lists.

A fragment is one (pixel, Gaussian) pair inside the Gaussian's box (`radii`); the box holds every pixel
whose alpha can reach gsplat's 1/255, so drawing boxes instead of gsplat's 16x16 tiles changes nothing but
the work. The C images are stacked into one tall image of C * H rows, cut into bands of rows whose
fragment count stays within a budget; each band's fragments are sorted by pixel (stably, the Gaussians
being in depth order already) and composited with cumulative sums of log(1 - alpha) over each pixel's run:

    alpha = min(0.999, opacity * exp(-sigma)), skipped where sigma < 0 or alpha < 1/255;
    T_k = prod_{j<k} (1 - alpha_j); a Gaussian with T_k (1 - alpha_k) <= 1e-4 and all behind it are dropped;
    colour = sum_k alpha_k T_k c_k, render alpha = 1 - T_final.

The backward pass (a hand-written `torch.autograd.Function`) recomputes each band's fragments instead of
storing them, so memory stays at one band's worth whatever the number of Gaussians and cameras.

That is the `torch` backend. The default `compiled` backend (`_CompositeCompiled`) computes the same
outputs and gradients with the loops of `_tiles_kernel` (Numba) over gsplat's tile lists, several times
faster, chiefly because a pixel stops visiting Gaussians at the cut-off.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from pivot_testbed.bench.methods.gsplat._projection import ALPHA_THRESHOLD
from pivot_testbed.bench.methods.gsplat._tiles_kernel import composite_backward, composite_forward

MAX_ALPHA = 0.999
"""gsplat's clamp of a fragment's alpha."""

LOG_MIN_TRANSMITTANCE = math.log(1e-4)
"""gsplat stops a pixel before the fragment that would bring its transmittance to 1e-4 or below."""

TILE_PX = 16
"""Tile side of the compiled backend's lists, as gsplat's (the result does not depend on it; 8 and 4 were no faster)."""

DEFAULT_FRAGMENT_BUDGET = 1 << 20
"""Fragments per band (about 150 bytes each at the peak of the backward pass)."""


@dataclass(frozen=True)
class DrawPlan:
    """The visible pairs in depth order, their pixel boxes in the tall image, and its bands of rows."""

    pair_ids: torch.Tensor  # [V] int64 flat index into C x N, nearest first
    tall_offset_px: torch.Tensor  # [V] row offset of the pair's camera in the tall image (camera * H)
    x0: torch.Tensor  # [V] int64 first column of the box
    x1: torch.Tensor  # [V] one past the last column
    y0: torch.Tensor  # [V] first row, tall image
    y1: torch.Tensor  # [V] one past the last row, tall image
    band_rows: list[tuple[int, int]]  # [first row, one past the last row) of each band
    width: int
    n_pixels: int  # C * H * W


@dataclass(frozen=True)
class _Fragments:
    pixel: torch.Tensor  # [M] int64 pixel of the tall image, sorted
    pair: torch.Tensor  # [M] int64 index into the plan's pairs; within a pixel, nearest first
    segment: torch.Tensor  # [M] int64 index of the pixel's run
    segment_first: torch.Tensor  # [S] first fragment of each run
    segment_last: torch.Tensor  # [S] last fragment of each run


def make_plan(
    visible: torch.Tensor,
    depths: torch.Tensor,
    means2d: torch.Tensor,
    radii: torch.Tensor,
    width: int,
    height: int,
    fragment_budget: int,
) -> DrawPlan:
    """Sort the visible pairs by depth, box them in pixels and cut the tall image into bands."""
    n_cameras, n_gaussians = visible.shape
    with torch.no_grad():
        flat = torch.nonzero(visible.reshape(-1)).squeeze(1)
        order = torch.argsort(depths.reshape(-1)[flat], stable=True)
        pair_ids = flat[order]
        center = means2d.detach().reshape(-1, 2)[pair_ids].double()
        radius = radii.reshape(-1, 2)[pair_ids].double()
        tall_offset = (pair_ids // n_gaussians) * height
        x0 = torch.floor(center[:, 0] - radius[:, 0]).clamp(0, width).long()
        x1 = torch.ceil(center[:, 0] + radius[:, 0]).clamp(0, width).long()
        y0 = torch.floor(center[:, 1] - radius[:, 1]).clamp(0, height).long() + tall_offset
        y1 = torch.ceil(center[:, 1] + radius[:, 1]).clamp(0, height).long() + tall_offset
        n_rows = n_cameras * height
        box_width = x1 - x0
        steps = torch.zeros(n_rows + 1, dtype=torch.int64)
        steps.index_add_(0, y0, box_width).index_add_(0, y1, -box_width)
        row_counts = torch.cumsum(steps, 0)[:n_rows]
        before = torch.cumsum(row_counts, 0) - row_counts
        _, rows_per_band = torch.unique_consecutive(before // max(fragment_budget, 1), return_counts=True)
        ends = torch.cumsum(rows_per_band, 0).tolist()
        band_rows = list(zip([0, *ends[:-1]], ends, strict=True))
    return DrawPlan(pair_ids, tall_offset, x0, x1, y0, y1, band_rows, width, n_rows * width)


def _fragments(plan: DrawPlan, rows: tuple[int, int]) -> _Fragments | None:
    first_row, end_row = rows
    selected = torch.nonzero((plan.y0 < end_row) & (plan.y1 > first_row)).squeeze(1)
    if selected.numel() == 0:
        return None
    row0 = plan.y0[selected].clamp(min=first_row)
    row1 = plan.y1[selected].clamp(max=end_row)
    col0 = plan.x0[selected]
    box_width = plan.x1[selected] - col0
    counts = (row1 - row0) * box_width
    total = int(counts.sum())
    if total == 0:
        return None
    owner = torch.repeat_interleave(torch.arange(selected.numel()), counts, output_size=total)
    offset = torch.arange(total) - (torch.cumsum(counts, 0) - counts)[owner]
    owner_width = box_width[owner]
    row_in_box = torch.div(offset, owner_width, rounding_mode="floor")
    local = (row0[owner] - first_row + row_in_box) * plan.width + col0[owner] + (offset - row_in_box * owner_width)
    key, order = torch.sort(local.to(torch.int32), stable=True)
    pixel = key.long() + first_row * plan.width
    _, segment, run_lengths = torch.unique_consecutive(key, return_inverse=True, return_counts=True)
    segment_last = torch.cumsum(run_lengths, 0) - 1
    return _Fragments(
        pixel=pixel,
        pair=selected[owner[order]],
        segment=segment,
        segment_first=segment_last - run_lengths + 1,
        segment_last=segment_last,
    )


@dataclass(frozen=True)
class _Shading:
    """Per-fragment quantities of the forward pass (recomputed in the backward pass)."""

    dx: torch.Tensor  # mean - pixel centre, pixels
    dy: torch.Tensor
    falloff: torch.Tensor  # exp(-sigma)
    alpha: torch.Tensor  # 0 where skipped
    live: torch.Tensor  # drawn and not clamped: alpha depends on opacity and sigma
    log_transmittance_before: torch.Tensor  # float64
    included: torch.Tensor  # before the pixel's 1e-4 cut-off
    log_one_minus_alpha: torch.Tensor  # float64


def _shade(
    frags: _Fragments, plan: DrawPlan, means2d: torch.Tensor, conics: torch.Tensor, opacities: torch.Tensor
) -> _Shading:
    pair = frags.pair
    column = torch.remainder(frags.pixel, plan.width)
    tall_row = torch.div(frags.pixel, plan.width, rounding_mode="floor")
    mean = means2d[pair]
    dx = mean[:, 0] - (column.to(mean.dtype) + 0.5)
    dy = mean[:, 1] + plan.tall_offset_px[pair].to(mean.dtype) - (tall_row.to(mean.dtype) + 0.5)
    conic = conics[pair]
    sigma = 0.5 * (conic[:, 0] * dx * dx + conic[:, 2] * dy * dy) + conic[:, 1] * dx * dy
    falloff = torch.exp(-sigma)
    raw = opacities[pair] * falloff
    drawn = (sigma >= 0) & (raw >= ALPHA_THRESHOLD)
    alpha = torch.where(drawn, raw.clamp(max=MAX_ALPHA), torch.zeros_like(raw))
    log_one_minus = torch.log1p(-alpha.double())
    running = torch.cumsum(log_one_minus, 0)
    before_run = (running - log_one_minus)[frags.segment_first]
    log_after = running - before_run[frags.segment]
    included = log_after > LOG_MIN_TRANSMITTANCE
    return _Shading(
        dx=dx,
        dy=dy,
        falloff=falloff,
        alpha=alpha,
        live=drawn & included & (raw <= MAX_ALPHA),
        log_transmittance_before=log_after - log_one_minus,
        included=included,
        log_one_minus_alpha=log_one_minus,
    )


class _Composite(torch.autograd.Function):
    """(means2d, conics, opacities, colours) of the plan's pairs -> (colour sum [P, D], alpha [P]).

    The inputs are full [C, N, ...] tensors (so that gradients land where the projection put them and
    `absgrad` can be attached to gsplat's `means2d`); only the plan's pairs are read.
    """

    @staticmethod
    def forward(
        ctx: Any,
        means2d: torch.Tensor,
        conics: torch.Tensor,
        opacities: torch.Tensor,
        colors: torch.Tensor,
        plan: DrawPlan,
        absgrad: bool,
    ) -> tuple[torch.Tensor, torch.Tensor]:
        pair_means, pair_conics, pair_opacities, pair_colors = _gather(plan, means2d, conics, opacities, colors)
        n_channels = colors.shape[-1]
        accumulated = torch.zeros(plan.n_pixels, n_channels, dtype=colors.dtype)
        log_final = torch.zeros(plan.n_pixels, dtype=torch.float64)
        for rows in plan.band_rows:
            frags = _fragments(plan, rows)
            if frags is None:
                continue
            shade = _shade(frags, plan, pair_means, pair_conics, pair_opacities)
            weight = torch.where(
                shade.included, shade.alpha * torch.exp(shade.log_transmittance_before).to(shade.alpha.dtype), 0.0
            )
            accumulated.index_add_(0, frags.pixel, weight[:, None] * pair_colors[frags.pair])
            log_final.index_add_(0, frags.pixel, torch.where(shade.included, shade.log_one_minus_alpha, 0.0))
        final_transmittance = torch.exp(log_final).to(colors.dtype)
        ctx.plan = plan
        ctx.absgrad = absgrad
        ctx.save_for_backward(means2d, conics, opacities, colors, final_transmittance)
        return accumulated, 1.0 - final_transmittance

    @staticmethod
    def backward(ctx: Any, grad_accumulated: torch.Tensor, grad_alpha: torch.Tensor) -> tuple[torch.Tensor | None, ...]:
        means2d, conics, opacities, colors, final_transmittance = ctx.saved_tensors
        plan: DrawPlan = ctx.plan
        pair_means, pair_conics, pair_opacities, pair_colors = _gather(plan, means2d, conics, opacities, colors)
        n_pairs = plan.pair_ids.numel()
        dtype = colors.dtype
        grad_means = torch.zeros(n_pairs, 2, dtype=dtype)
        grad_means_abs = torch.zeros(n_pairs, 2, dtype=dtype) if ctx.absgrad else None
        grad_conics = torch.zeros(n_pairs, 3, dtype=dtype)
        grad_opacities = torch.zeros(n_pairs, dtype=dtype)
        grad_colors = torch.zeros(n_pairs, colors.shape[-1], dtype=dtype)
        grad_accumulated = grad_accumulated.contiguous()
        for rows in plan.band_rows:
            frags = _fragments(plan, rows)
            if frags is None:
                continue
            shade = _shade(frags, plan, pair_means, pair_conics, pair_opacities)
            transmittance_before = torch.exp(shade.log_transmittance_before).to(dtype)
            weight = torch.where(shade.included, shade.alpha * transmittance_before, 0.0)
            pixel_grad = grad_accumulated[frags.pixel]  # [M, D]
            grad_colors.index_add_(0, frags.pair, weight[:, None] * pixel_grad)
            shade_grad = (pair_colors[frags.pair] * pixel_grad).sum(dim=-1)  # dL/d(colour sum) . c_k
            running = torch.cumsum((weight * shade_grad).double(), 0)
            behind = (running[frags.segment_last][frags.segment] - running).to(dtype)  # sum over j > k
            behind = behind - (grad_alpha[frags.pixel] * final_transmittance[frags.pixel])
            grad_alpha_k = transmittance_before * shade_grad - behind / (1.0 - shade.alpha)
            grad_alpha_k = torch.where(shade.live, grad_alpha_k, 0.0)
            grad_sigma = -shade.alpha * grad_alpha_k
            conic = pair_conics[frags.pair]
            dx, dy = shade.dx, shade.dy
            grad_mean_x = grad_sigma * (conic[:, 0] * dx + conic[:, 1] * dy)
            grad_mean = torch.stack([grad_mean_x, grad_sigma * (conic[:, 2] * dy + conic[:, 1] * dx)], dim=-1)
            grad_means.index_add_(0, frags.pair, grad_mean)
            if grad_means_abs is not None:
                grad_means_abs.index_add_(0, frags.pair, grad_mean.abs())
            grad_conics.index_add_(
                0, frags.pair, torch.stack([0.5 * dx * dx, dx * dy, 0.5 * dy * dy], dim=-1) * grad_sigma[:, None]
            )
            grad_opacities.index_add_(0, frags.pair, shade.falloff * grad_alpha_k)
        if grad_means_abs is not None:
            means2d.absgrad = _scatter(plan, grad_means_abs, means2d)
        return (
            _scatter(plan, grad_means, means2d),
            _scatter(plan, grad_conics, conics),
            _scatter(plan, grad_opacities, opacities),
            _scatter(plan, grad_colors, colors),
            None,
            None,
        )


def _gather(
    plan: DrawPlan, means2d: torch.Tensor, conics: torch.Tensor, opacities: torch.Tensor, colors: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    ids = plan.pair_ids
    return (
        means2d.reshape(-1, 2)[ids],
        conics.reshape(-1, 3)[ids],
        opacities.reshape(-1)[ids],
        colors.reshape(-1, colors.shape[-1])[ids],
    )


def _scatter(plan: DrawPlan, pair_values: torch.Tensor, like: torch.Tensor) -> torch.Tensor:
    full = torch.zeros(like.shape[0] * like.shape[1], *pair_values.shape[1:], dtype=like.dtype)
    full[plan.pair_ids] = pair_values
    return full.reshape(like.shape)


@dataclass(frozen=True)
class _Tiles:
    """gsplat's tile lists: for each 16x16 tile of each camera, the pairs whose box touches it, nearest first."""

    tile_start: torch.Tensor  # [n_tiles + 1] int64
    entries: torch.Tensor  # [n_entries] int64 index into the plan's pairs
    entry_boxes: torch.Tensor  # [n_entries, 4] int64 x0, x1, y0, y1 (tall rows) of each entry's pair
    tile_px: int
    tiles_x: int
    tiles_y: int
    height: int


def _make_tiles(plan: DrawPlan, height: int, tile: int = TILE_PX) -> _Tiles:
    tiles_x, tiles_y = -(-plan.width // tile), -(-height // tile)
    n_cameras = plan.n_pixels // (plan.width * height)
    local_y0, local_y1 = plan.y0 - plan.tall_offset_px, plan.y1 - plan.tall_offset_px
    tx0, tx1 = plan.x0 // tile, (plan.x1 - 1) // tile + 1
    ty0, ty1 = local_y0 // tile, (local_y1 - 1) // tile + 1
    counts = (tx1 - tx0) * (ty1 - ty0)
    total = int(counts.sum())
    owner = torch.repeat_interleave(torch.arange(counts.numel()), counts, output_size=total)
    offset = torch.arange(total) - (torch.cumsum(counts, 0) - counts)[owner]
    span = (tx1 - tx0)[owner]
    row = torch.div(offset, span, rounding_mode="floor")
    camera = torch.div(plan.tall_offset_px, height, rounding_mode="floor")
    tile_ids = ((camera[owner] * tiles_y + ty0[owner] + row) * tiles_x + tx0[owner] + (offset - row * span)).int()
    tile_ids, order = torch.sort(tile_ids, stable=True)
    n_tiles = n_cameras * tiles_x * tiles_y
    tile_start = torch.zeros(n_tiles + 1, dtype=torch.int64)
    tile_start[1:] = torch.cumsum(torch.bincount(tile_ids, minlength=n_tiles), 0)
    entries = owner[order].contiguous()
    boxes = torch.stack([plan.x0, plan.x1, plan.y0, plan.y1], dim=-1)[entries].contiguous()
    return _Tiles(tile_start, entries, boxes, tile, tiles_x, tiles_y, height)


class _CompositeCompiled(torch.autograd.Function):
    """`_Composite` computed by the compiled per-pixel loops of `_tiles_kernel` (same inputs and outputs)."""

    @staticmethod
    def forward(
        ctx: Any,
        means2d: torch.Tensor,
        conics: torch.Tensor,
        opacities: torch.Tensor,
        colors: torch.Tensor,
        plan: DrawPlan,
        absgrad: bool,
        height: int,
    ) -> tuple[torch.Tensor, torch.Tensor]:
        tiles = _make_tiles(plan, height)
        gaussians, pair_colors = _kernel_inputs(plan, tiles, means2d, conics, opacities, colors)
        accumulated, transmittance, last = composite_forward(
            tiles.tile_start.numpy(), tiles.entries.numpy(), tiles.entry_boxes.numpy(), gaussians, pair_colors,
            tiles.tile_px, tiles.tiles_x, tiles.tiles_y, plan.width, height,
        )  # fmt: skip
        ctx.plan, ctx.tiles, ctx.absgrad = plan, tiles, absgrad
        ctx.kernel_inputs = (gaussians, pair_colors, transmittance, last)
        ctx.save_for_backward(means2d, conics, opacities, colors)
        dtype = colors.dtype
        return torch.from_numpy(accumulated).to(dtype), torch.from_numpy(1.0 - transmittance).to(dtype)

    @staticmethod
    def backward(ctx: Any, grad_accumulated: torch.Tensor, grad_alpha: torch.Tensor) -> tuple[torch.Tensor | None, ...]:
        means2d, conics, opacities, colors = ctx.saved_tensors
        plan: DrawPlan = ctx.plan
        tiles: _Tiles = ctx.tiles
        gaussians, pair_colors, transmittance, last = ctx.kernel_inputs
        entry_grads = composite_backward(
            tiles.tile_start.numpy(), tiles.entries.numpy(), tiles.entry_boxes.numpy(), gaussians, pair_colors,
            tiles.tile_px, tiles.tiles_x, tiles.tiles_y, plan.width, tiles.height, transmittance, last,
            grad_accumulated.detach().double().contiguous().numpy(), grad_alpha.detach().double().contiguous().numpy(),
        )  # fmt: skip
        pair_grads = torch.zeros(plan.pair_ids.numel(), entry_grads.shape[1], dtype=torch.float64)
        pair_grads.index_add_(0, tiles.entries, torch.from_numpy(entry_grads))
        pair_grads = pair_grads.to(colors.dtype)
        if ctx.absgrad:
            means2d.absgrad = _scatter(plan, pair_grads[:, 6:8].contiguous(), means2d)
        return (
            _scatter(plan, pair_grads[:, 0:2].contiguous(), means2d),
            _scatter(plan, pair_grads[:, 2:5].contiguous(), conics),
            _scatter(plan, pair_grads[:, 5].contiguous(), opacities),
            _scatter(plan, pair_grads[:, 8:].contiguous(), colors),
            None,
            None,
            None,
        )


def _kernel_inputs(
    plan: DrawPlan,
    tiles: _Tiles,
    means2d: torch.Tensor,
    conics: torch.Tensor,
    opacities: torch.Tensor,
    colors: torch.Tensor,
) -> tuple[np.ndarray, np.ndarray]:
    """Per entry (mean x, tall mean y, conic, opacity) [E, 6] and per pair colours [V, D], float64."""
    pair_means, pair_conics, pair_opacities, pair_colors = _gather(plan, means2d, conics, opacities, colors)
    tall_y = pair_means[:, 1:2].double() + plan.tall_offset_px[:, None].double()
    gaussians = torch.cat(
        [pair_means[:, :1].double(), tall_y, pair_conics.double(), pair_opacities[:, None].double()], 1
    )
    entry_gaussians = gaussians.detach()[tiles.entries].contiguous()
    return entry_gaussians.numpy(), pair_colors.detach().double().contiguous().numpy()


BACKENDS = ("compiled", "torch")
"""`compiled`: gsplat's per-pixel loops compiled with Numba (fast); `torch`: vectorized fragment runs."""


def composite(
    means2d: torch.Tensor,
    conics: torch.Tensor,
    opacities: torch.Tensor,
    colors: torch.Tensor,
    plan: DrawPlan,
    absgrad: bool,
    height: int,
    backend: str = "compiled",
) -> tuple[torch.Tensor, torch.Tensor]:
    """Colour sums [C * H * W, D] and alphas [C * H * W] of the plan's pairs (differentiable)."""
    if backend == "compiled":
        accumulated, alpha = _CompositeCompiled.apply(means2d, conics, opacities, colors, plan, absgrad, height)
    else:
        accumulated, alpha = _Composite.apply(means2d, conics, opacities, colors, plan, absgrad)
    return accumulated, alpha
