"""Checking and converting metric inputs: float RGB images in [0, data_range], numpy or torch.

An image is ``(H, W, 3)``, a batch ``(N, H, W, 3)``; both may be numpy arrays or torch tensors of any
floating dtype. Integer images (e.g. uint8 straight from a PNG) are refused rather than rescaled, so a
forgotten ``/ 255`` cannot go unnoticed. Checks raise ``ValueError`` naming what was expected.
"""

from __future__ import annotations

from typing import TypeAlias

import numpy as np
import torch

ImageArray: TypeAlias = np.ndarray | torch.Tensor
"""One image (H, W, 3) or a batch (N, H, W, 3), float, values in [0, data_range]."""
MaskArray: TypeAlias = np.ndarray | torch.Tensor
"""A boolean valid-pixel mask, (H, W) for every frame or (N, H, W) per frame; True = pixel counts."""


def _as_tensor(x: np.ndarray | torch.Tensor) -> torch.Tensor:
    """A torch view of ``x`` where possible (numpy arrays that are read-only are copied)."""
    if isinstance(x, torch.Tensor):
        return x
    return torch.from_numpy(x if x.flags.writeable else x.copy())


def check_images(x: object, name: str, data_range: float) -> torch.Tensor:
    """``x`` as a float tensor of the same shape (a view, no copy where possible), after checking it.

    Raises ``ValueError`` unless ``x`` is a numpy array or torch tensor of a floating dtype, shaped
    ``(H, W, 3)`` or ``(N, H, W, 3)``, with every value finite and in ``[0, data_range]``.
    """
    if not isinstance(x, np.ndarray | torch.Tensor):
        raise ValueError(f"{name} must be a numpy array or torch tensor, got {type(x).__name__}")
    floating = x.is_floating_point() if isinstance(x, torch.Tensor) else x.dtype.kind == "f"
    if not floating:
        raise ValueError(
            f"{name} must have a floating dtype with values in [0, {data_range}], got {x.dtype} "
            "(convert integer images first, e.g. uint8 / 255)"
        )
    if x.ndim not in (3, 4) or x.shape[-1] != 3:
        raise ValueError(f"{name} must be shaped (H, W, 3) or (N, H, W, 3), got {tuple(x.shape)}")
    tensor = _as_tensor(x)
    if tensor.numel():
        low, high = torch.aminmax(tensor)
        if not bool((low >= 0) & (high <= data_range)):  # False for NaN as well
            raise ValueError(
                f"{name} values must be finite and in [0, {data_range}], got min {float(low)} and max {float(high)}"
            )
    return tensor


def check_pair(pred: object, target: object, data_range: float) -> tuple[torch.Tensor, torch.Tensor]:
    """Both images checked by :func:`check_images` and of the same shape, as ``(N, H, W, 3)`` tensors."""
    pred_t = check_images(pred, "pred", data_range)
    target_t = check_images(target, "target", data_range)
    if pred_t.shape != target_t.shape:
        raise ValueError(
            f"pred and target must have the same shape, got {tuple(pred_t.shape)} and {tuple(target_t.shape)}"
        )
    if pred_t.ndim == 3:
        return pred_t.unsqueeze(0), target_t.unsqueeze(0)
    if pred_t.shape[0] == 0:
        raise ValueError("pred and target must hold at least one image")
    return pred_t, target_t


def check_single(pred: object, target: object, data_range: float) -> tuple[torch.Tensor, torch.Tensor]:
    """Like :func:`check_pair`, for one ``(H, W, 3)`` image each (returned as a batch of one)."""
    for name, x in (("pred", pred), ("target", target)):
        if isinstance(x, np.ndarray | torch.Tensor) and x.ndim != 3:
            raise ValueError(f"{name} must be one image shaped (H, W, 3), got {tuple(x.shape)}")
    return check_pair(pred, target, data_range)


def check_mask(mask: object, shape: torch.Size) -> torch.Tensor:
    """``mask`` as an ``(N, H, W)`` bool tensor for images of ``shape`` ``(N, H, W, 3)``.

    Raises ``ValueError`` unless ``mask`` is a boolean numpy array or torch tensor shaped ``(H, W)``
    (shared by every frame) or ``(N, H, W)``.
    """
    n, h, w = shape[0], shape[1], shape[2]
    if not isinstance(mask, np.ndarray | torch.Tensor):
        raise ValueError(f"mask must be a numpy array or torch tensor, got {type(mask).__name__}")
    tensor = _as_tensor(mask)
    if tensor.dtype != torch.bool:
        raise ValueError(f"mask must be boolean (True = valid pixel), got dtype {mask.dtype}")
    if tuple(tensor.shape) == (h, w):
        return tensor.expand(n, h, w)
    if tuple(tensor.shape) == (n, h, w):
        return tensor
    raise ValueError(f"mask must be shaped ({h}, {w}) or ({n}, {h}, {w}), got {tuple(tensor.shape)}")


def float_rgb(pixels: np.ndarray) -> tuple[np.ndarray, str | None]:
    """Integer image pixels as float32 RGB in [0, 1], and what was converted (None: 8-bit RGB as it was).

    Accepted: uint8 or uint16, shaped (H, W) (grey), (H, W, 1), (H, W, 2) (grey and alpha), (H, W, 3) (RGB)
    or (H, W, 4) (RGBA); alpha is dropped, not composited. The scaling is the integer range's: uint8 / 255,
    uint16 / 65535 (= / 257 onto the 8-bit range, no rounding), so a 16-bit copy of an 8-bit image scores
    as that image. Grey is repeated into the three channels. Anything else is a ValueError naming it.
    """
    if pixels.dtype not in (np.uint8, np.uint16):
        raise ValueError(f"expected 8- or 16-bit integer pixels, got {pixels.dtype}")
    grey = pixels.ndim == 2 or (pixels.ndim == 3 and pixels.shape[2] in (1, 2))
    if pixels.ndim == 2:
        pixels = pixels[:, :, None]
    if pixels.ndim != 3 or pixels.shape[2] not in (1, 2, 3, 4):
        raise ValueError(f"expected (H, W), or (H, W, C) with 1 to 4 channels, got {pixels.shape}")
    colour = pixels[:, :, :1].repeat(3, axis=2) if grey else pixels[:, :, :3]
    scale = 255.0 if pixels.dtype == np.uint8 else 65535.0
    rgb = colour.astype(np.float32) / np.float32(scale)
    bits = 8 if pixels.dtype == np.uint8 else 16
    notes = [] if bits == 8 else ["16-bit, scaled by 1/257 to the 8-bit range"]
    if grey:
        notes.append("grey repeated into R, G and B")
    return rgb, "; ".join(notes) or None
