"""LPIPS v0.1 (Zhang et al. 2018) in plain PyTorch: AlexNet or VGG16 features, learned linear heads.

No torchvision (it cannot be imported beside the CPU torch here, see ENVIRONMENT.md): the backbones are
rebuilt layer for layer in torchvision's ``features`` layout and filled with the weights of
:mod:`pivot_testbed.metrics.weights`. The distance follows the official ``lpips`` package: scaling layer
(shift ``[-.030, -.088, -.188]``, scale ``[.458, .448, .450]``) on inputs in [-1, 1], five feature taps
(after the ReLUs), each unit-normalized over channels, squared difference, 1x1 linear head, spatial
mean, summed over the taps. 0 means identical; typical values lie in [0, 1].
"""

from __future__ import annotations

from typing import Final

import torch
from torch import nn

from pivot_testbed.metrics.batching import sub_batches
from pivot_testbed.metrics.weights import BACKBONE_CONVS, LpipsNet, LpipsWeights

SHIFT: Final = (-0.030, -0.088, -0.188)
SCALE: Final = (0.458, 0.448, 0.450)
MIN_IMAGE_SIZE: Final[dict[str, int]] = {"alex": 31, "vgg": 16}
"""Smallest height / width each backbone accepts (AlexNet: stride-4 conv and two 3x3/2 max pools;
VGG16: four 2x2/2 max pools)."""

# Per backbone convolution: (stride, padding, max pool (kernel, stride) before it or None, tapped).
_ALEX_PLAN: Final = (
    (4, 2, None, True),
    (1, 2, (3, 2), True),
    (1, 1, (3, 2), True),
    (1, 1, None, True),
    (1, 1, None, True),
)
_VGG_TAPS: Final = frozenset({1, 3, 6, 9, 12})
_VGG_POOLED: Final = frozenset({2, 4, 7, 10})
_VGG_PLAN: Final = tuple((1, 1, (2, 2) if i in _VGG_POOLED else None, i in _VGG_TAPS) for i in range(13))
_PLANS: Final = {"alex": _ALEX_PLAN, "vgg": _VGG_PLAN}


def _backbone_stages(net: LpipsNet, weights: LpipsWeights) -> nn.ModuleList:
    """The backbone cut into five stages, each ending at a tapped ReLU."""
    stages: list[nn.Sequential] = []
    layers: list[nn.Module] = []
    for i, ((c_out, c_in, k), (stride, padding, pool, tapped)) in enumerate(
        zip(BACKBONE_CONVS[net], _PLANS[net], strict=True)
    ):
        if pool is not None:
            layers.append(nn.MaxPool2d(kernel_size=pool[0], stride=pool[1]))
        conv = nn.Conv2d(c_in, c_out, k, stride=stride, padding=padding)
        conv.load_state_dict({name: torch.from_numpy(weights.arrays[f"conv{i}.{name}"]) for name in ("weight", "bias")})
        layers += [conv, nn.ReLU(inplace=True)]
        if tapped:
            stages.append(nn.Sequential(*layers))
            layers = []
    return nn.ModuleList(stages)


def _inverse_norms(features: torch.Tensor, eps: float = 1e-10) -> torch.Tensor:
    """``1 / (||f|| + eps)`` of each feature vector (over channels, dim 1), ``(N, 1, H, W)``.

    Multiplying by it is the official ``normalize_tensor`` (``f / (||f|| + eps)``) without
    materializing the normalized features.
    """
    return torch.linalg.vector_norm(features, dim=1, keepdim=True).add_(eps).reciprocal_()


class Lpips(nn.Module):
    """LPIPS v0.1 distance between two ``(N, 3, H, W)`` image batches, as an ``(N,)`` tensor.

    The module is frozen (eval mode, no gradients). The two halves of a pair go through the backbone as
    one batch, in channels-last memory (what oneDNN convolutions on CPU are fastest with; an NHWC image
    permuted to NCHW already is channels-last). ``weights_sha256`` is the hash of the weights file it
    was built from.
    """

    gain: torch.Tensor
    offset: torch.Tensor

    def __init__(self, weights: LpipsWeights) -> None:
        super().__init__()
        self.net: LpipsNet = weights.net
        self.weights_sha256 = weights.source_sha256
        self.stages = _backbone_stages(weights.net, weights)
        # The 1x1 heads as (C,) vectors: the spatial mean of w . d equals w . (spatial mean of d).
        self.heads = nn.ParameterList(
            nn.Parameter(torch.from_numpy(weights.arrays[f"lin{j}.weight"].reshape(-1).copy()))
            for j in range(len(self.stages))
        )
        # The scaling layer (x - shift) / scale as x * gain + offset.
        self.register_buffer("gain", 1.0 / torch.tensor(SCALE).view(1, 3, 1, 1))
        self.register_buffer("offset", -torch.tensor(SHIFT).view(1, 3, 1, 1) / torch.tensor(SCALE).view(1, 3, 1, 1))
        self.requires_grad_(False)
        self.eval()

    def _pair_activation_bytes(self, height: int, width: int) -> int:
        """Bytes of the first (and largest) feature map of one image pair at ``height`` x ``width``."""
        (c_out, _, k), (stride, padding, _, _) = BACKBONE_CONVS[self.net][0], _PLANS[self.net][0]
        h, w = ((size + 2 * padding - k) // stride + 1 for size in (height, width))
        return 2 * c_out * h * w * self.gain.element_size()

    def forward(self, x0: torch.Tensor, x1: torch.Tensor, data_range: float | None = None) -> torch.Tensor:
        """Distances of ``x0[i]`` to ``x1[i]``. With ``data_range=None`` the inputs are in [-1, 1] (the
        official convention); with a number R they are in [0, R] and are mapped to [-1, 1] first
        (nerfstudio's ``normalize=True`` for R = 1). Frames go through in sub-batches
        (:func:`~pivot_testbed.metrics.batching.sub_batches`, sized by the first feature map)."""
        gain, offset = self.gain, self.offset
        if data_range is not None:  # [0, R] -> [-1, 1] folded into the scaling layer
            gain, offset = gain * (2.0 / data_range), offset - gain
        distance = torch.empty(x0.shape[0], dtype=gain.dtype, device=gain.device)
        pair_bytes = self._pair_activation_bytes(x0.shape[2], x0.shape[3])
        for part in sub_batches(x0.shape[0], pair_bytes, gain.device):
            distance[part] = self._distance(x0[part], x1[part], gain, offset)
        return distance

    def _distance(self, x0: torch.Tensor, x1: torch.Tensor, gain: torch.Tensor, offset: torch.Tensor) -> torch.Tensor:
        n = x0.shape[0]
        h = torch.empty((2 * n, *x0.shape[1:]), dtype=gain.dtype, device=gain.device, memory_format=torch.channels_last)
        torch.addcmul(offset, x0, gain, out=h[:n])
        torch.addcmul(offset, x1, gain, out=h[n:])
        distance = torch.zeros(n, dtype=h.dtype, device=h.device)
        for stage, head in zip(self.stages, self.heads, strict=True):
            h = stage(h)
            inverse = _inverse_norms(h)
            difference = h[:n] * inverse[:n]
            difference.addcmul_(h[n:], inverse[n:], value=-1)
            distance += difference.square_().mean(dim=(2, 3)) @ head
        return distance
