"""Arrays the renderer hands to its kernels (rasterizer.core.arrays.owned)."""
import numpy as np


def owned(a, dtype=None) -> np.ndarray:
    """`a` as an array the renderer may hand to its kernels: C-contiguous, writable, of `dtype`
    (default: its own), copied only when it is not already so. Every array the Python API takes
    (meshes, textures) passes through here, so a read-only (a PIL image's, a memory-mapped
    file's, np.frombuffer's), non-contiguous or differently typed array never reaches numba."""
    out = np.ascontiguousarray(a, dtype=dtype)
    if not out.flags.writeable:
        out = out.copy()
    return out
