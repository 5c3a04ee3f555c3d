"""Resolve samples to pixels and encode linear colour for output (flat, vectorisable passes)."""
from . import _env  # noqa: F401

import numpy as np
from numba import njit, prange

F = np.float32
FASTMATH = {"nsz", "arcp", "contract", "afn", "reassoc"}


@njit(cache=True, fastmath=FASTMATH, error_model="numpy")
def _resolve_pixel(samples, spp, inv, p, out, tri_id):
    r = F(0)
    g = F(0)
    b = F(0)
    base = p * spp
    for s in range(spp):
        j = base + s
        if tri_id is not None:
            t = tri_id[j]
            if t > 0:
                for k in range(base, j):
                    if tri_id[k] == t:
                        j = k
                        break
        r += samples[3 * j]
        g += samples[3 * j + 1]
        b += samples[3 * j + 2]
    out[3 * p] = r * inv
    out[3 * p + 1] = g * inv
    out[3 * p + 2] = b * inv


@njit(parallel=True, cache=True, fastmath=FASTMATH, error_model="numpy")
def resolve_box(samples, spp, out, tri_id, tile, tiles_x, width, height, covered, image_clean):
    """Box filter: each pixel is the mean of its spp samples. samples (P*spp*3), out (P*3).
    With tri_id (per-pixel shading), a covered sample takes the colour of the first sample of
    its pixel covered by the same triangle (the one that was shaded). Tile by tile: a tile with
    no coverage whose output already holds the resolved background (image_clean) is skipped."""
    inv = F(1) / F(spp)
    for t in prange(covered.shape[0]):
        if covered[t] == 0 and image_clean[t]:
            continue
        px0 = (t % tiles_x) * tile
        py0 = (t // tiles_x) * tile
        px1 = min(px0 + tile, width)
        py1 = min(py0 + tile, height)
        for y in range(py0, py1):
            for x in range(px0, px1):
                _resolve_pixel(samples, spp, inv, y * width + x, out, tri_id)
        image_clean[t] = 1 if covered[t] == 0 else 0


@njit(parallel=True, cache=True, fastmath=FASTMATH, error_model="numpy")
def encode_linear8(color, scale, out):
    """uint8 = round(clamp(c * scale, 0, 1) * 255). NaN -> 0."""
    for i in prange(color.shape[0]):
        c = color[i] * scale
        c = min(max(c, F(0)), F(1)) if c == c else F(0)
        out[i] = np.uint8(c * F(255) + F(0.5))


@njit(parallel=True, cache=True, fastmath=FASTMATH, error_model="numpy")
def encode_srgb8(color, scale, out):
    """uint8 = round(255 * srgb(clamp(c * scale, 0, 1))), IEC 61966-2-1 transfer. NaN -> 0."""
    for i in prange(color.shape[0]):
        c = color[i] * scale
        c = min(max(c, F(0)), F(1)) if c == c else F(0)
        if c <= F(0.0031308):
            s = c * F(12.92)
        else:
            s = F(1.055) * c ** F(1.0 / 2.4) - F(0.055)
        out[i] = np.uint8(min(max(s, F(0)), F(1)) * F(255) + F(0.5))
