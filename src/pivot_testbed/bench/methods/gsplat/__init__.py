"""The `gsplat` method: 3D Gaussian splatting with gsplat's model, on CUDA (gsplat's kernels) and on CPU.

`rasterize_cpu.rasterization` is a PyTorch rasteriser with gsplat's mathematics and calling convention;
this package file imports nothing, so that listing methods stays cheap.
"""
