"""COLMAP through pycolmap: database with position priors, a matching plan, incremental mapping, results.

COLMAP stores `cam_from_world`; everything leaving this package is `world_from_cam` (OpenCV axes) in
the scene's ENU frame, the frame the position priors are given in.
"""
