"""Real spherical harmonics up to degree 3 in gsplat's basis order and sign convention (the 3DGS one).

The colour of a Gaussian seen along the unit direction d (from the camera centre to the Gaussian) is
sum_k basis_k(d) * coeffs[k]; gsplat then adds 0.5 and clamps at 0 (done by the caller).
"""

from __future__ import annotations

import torch

MAX_SH_DEGREE = 3

_C0 = 0.28209479177387814  # 1 / (2 sqrt(pi))
_C1 = 0.4886025119029199  # sqrt(3 / (4 pi))
_C2 = (1.0925484305920792, 0.31539156525252005, 0.5462742152960396)
_C3 = (0.5900435899266435, 2.890611442640554, 0.4570457994644658, 0.3731763325901154, 1.445305721320277)


def sh_basis(degree: int, dirs: torch.Tensor) -> torch.Tensor:
    """The (degree + 1)^2 basis functions at the unit directions `dirs` [..., 3] -> [..., (degree + 1)^2]."""
    if not 0 <= degree <= MAX_SH_DEGREE:
        raise ValueError(f"sh_degree must be 0..{MAX_SH_DEGREE}, got {degree}")
    x, y, z = dirs.unbind(-1)
    bands = [torch.full_like(x, _C0)]
    if degree >= 1:
        bands += [-_C1 * y, _C1 * z, -_C1 * x]
    if degree >= 2:
        xx, yy, zz = x * x, y * y, z * z
        bands += [
            _C2[0] * x * y,
            -_C2[0] * y * z,
            _C2[1] * (3.0 * zz - 1.0),
            -_C2[0] * x * z,
            _C2[2] * (xx - yy),
        ]
    if degree >= 3:
        bands += [
            -_C3[0] * y * (3.0 * xx - yy),
            _C3[1] * x * y * z,
            -_C3[2] * y * (5.0 * zz - 1.0),
            _C3[3] * z * (5.0 * zz - 3.0),
            -_C3[2] * x * (5.0 * zz - 1.0),
            _C3[4] * z * (xx - yy),
            -_C3[0] * x * (xx - 3.0 * yy),
        ]
    return torch.stack(bands, dim=-1)


def sh_colors(degree: int, dirs: torch.Tensor, coeffs: torch.Tensor) -> torch.Tensor:
    """Colours [..., 3] of SH coefficients `coeffs` [..., K, 3] seen along `dirs` [..., 3] (any length).

    Only the first (degree + 1)^2 coefficients are used, as gsplat does when a model grows its degree
    during training while K stays fixed.
    """
    n_bases = (degree + 1) ** 2
    if coeffs.shape[-2] < n_bases:
        raise ValueError(f"sh_degree {degree} needs {n_bases} SH coefficients per colour, got {coeffs.shape[-2]}")
    unit = torch.nn.functional.normalize(dirs, p=2, dim=-1)
    basis = sh_basis(degree, unit)
    return (basis[..., None] * coeffs[..., :n_bases, :]).sum(dim=-2)
