"""The PIVOT testbed's nerfstudio plugin; runs inside the nerfstudio environment (`make nerfstudio-env`).

- `dataparser`: the `pivot-data` dataparser (entry point `nerfstudio.dataparser_configs`), which reads a
  `pivot export` folder as written: per-frame camera models and intrinsics, the export's normalization,
  its train / evaluation lists and its sparse points.
- `cameras`: nerfstudio `Cameras` from `eval_cameras.json`.
- `render`: `python -m pivot_nerfstudio.render`, renders every evaluation camera from a trained model.
- `describe`: `python -m pivot_nerfstudio.describe`, the cameras the dataparser builds, as JSON (for tests).
- `shims`: import-time fixes for torchvision beside the CPU torch and for AlexNet weights offline.

Importing this package imports nothing heavy (the shims' `.pth` imports it at interpreter start).
"""
