"""Fixed sub-pixel sample patterns.

Offsets are in 1/256 pixel units from the pixel's top-left corner (x right, y down), so a sample
lands exactly on the 8-bit fixed-point grid the coverage test uses. 4/8/16 are the D3D standard
patterns (defined on a 1/16 px grid), 64 is a regular 8x8 grid.
"""
import numpy as np

from rasterizer.core.limits import SAMPLE_COUNTS, SUBPIXEL

SUPPORTED_SPP = SAMPLE_COUNTS

_D3D = {
    1: [(0, 0)],
    4: [(-2, -6), (6, -2), (-6, 2), (2, 6)],
    8: [(1, -3), (-1, 3), (5, 1), (-3, -5), (-5, 5), (-7, -1), (3, 7), (7, -7)],
    16: [(1, 1), (-1, -3), (-3, 2), (4, -1), (-5, -2), (2, 5), (5, 3), (3, -5),
         (-2, 6), (0, -7), (-4, -6), (-6, 4), (-8, 0), (7, -4), (6, 7), (-7, -8)],
}


_CACHE: dict = {}


def sample_offsets(spp: int) -> np.ndarray:
    """(S, 2) int64 sample offsets in 1/256 px from the pixel corner. One shared array per count
    (every frame asks several times; do not modify it). Not flagged read-only: numba compiles a
    separate variant for read-only arrays."""
    offs = _CACHE.get(spp)
    if offs is not None:
        return offs
    if spp in _D3D:
        # D3D offsets are in 1/16 px from the pixel centre
        offs = np.array(_D3D[spp], dtype=np.int64) * (SUBPIXEL // 16) + SUBPIXEL // 2
    elif spp == 64:
        k = SUBPIXEL // 16 + (SUBPIXEL // 8) * np.arange(8, dtype=np.int64)
        yy, xx = np.meshgrid(k, k, indexing="ij")
        offs = np.ascontiguousarray(np.stack([xx.ravel(), yy.ravel()], axis=1))
    else:
        raise ValueError(f"samples per pixel must be one of {SUPPORTED_SPP}, got {spp}")
    _CACHE[spp] = offs
    return offs
