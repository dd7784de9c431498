"""Shared hypothesis strategies and settings for the geometry tests (reproducible: derandomized)."""

from __future__ import annotations

import numpy as np
from hypothesis import settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from pivot_testbed.geometry import make_pose

SETTINGS = settings(max_examples=60, deadline=None, derandomize=True)

seeds = st.integers(min_value=0, max_value=2**32 - 1)
rotations = seeds.map(lambda seed: Rotation.random(rng=np.random.default_rng(seed)))
"""Uniformly random scipy rotations."""

coordinates = st.floats(min_value=-1000.0, max_value=1000.0, allow_nan=False, allow_infinity=False)
vectors = st.tuples(coordinates, coordinates, coordinates).map(np.array)
"""(3,) translations in metres."""

poses = st.tuples(rotations, vectors).map(lambda rt: make_pose(rt[0].as_matrix(), rt[1]))
"""Random rigid (4, 4) transforms."""

pose_batches = st.lists(poses, min_size=1, max_size=8).map(np.stack)
"""(N, 4, 4) stacks of random rigid transforms."""

yaws = st.floats(min_value=-180.0, max_value=180.0, exclude_max=True)
pitches = st.floats(min_value=-89.0, max_value=89.0)
"""Pitches away from gimbal lock (|pitch| <= 89 degrees)."""
rolls = st.floats(min_value=-180.0, max_value=180.0, exclude_max=True)
