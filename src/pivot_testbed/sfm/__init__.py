"""COLMAP through pycolmap: database with position priors, a matching plan, incremental mapping, results.

`pivot process` runs them in order in its sfm stage (`process.sfm_stage.run_sfm_stage`); `refit` re-fits
the optimized poses under other intrinsics for the benchmarks.

COLMAP stores `cam_from_world`; everything leaving this package is `world_from_cam` (OpenCV axes) in
the scene's ENU frame, the frame the position priors are given in.
"""
