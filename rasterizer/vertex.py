"""Vertex stage kernel: world positions -> clip coordinates (the matrices come from geometry.py)."""
from . import _env  # noqa: F401

import numpy as np
from numba import njit, prange


@njit(parallel=True, cache=True, error_model="numpy")
def to_clip(pos, mvp, out):
    """out[i] = float32(M @ (p_i, 1)) in float64 arithmetic; pos (V,3) float32, mvp (4,4) float64."""
    for i in prange(pos.shape[0]):
        x = np.float64(pos[i, 0])
        y = np.float64(pos[i, 1])
        z = np.float64(pos[i, 2])
        for r in range(4):
            out[i, r] = np.float32(mvp[r, 0] * x + mvp[r, 1] * y + mvp[r, 2] * z + mvp[r, 3])
