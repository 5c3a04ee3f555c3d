"""Resolve samples to pixels and encode linear colour for output (flat, vectorisable passes)."""
from . import _env  # noqa: F401

import numpy as np
from numba import njit, prange

from .limits import ENCODE_BLOCK

F = np.float32
FASTMATH = {"contract"}      # why not more: see shade.py


@njit(cache=True, fastmath=FASTMATH, error_model="numpy")
def _resolve_pixel(samples, spp, inv, p, out, tri_id):
    # float64 sums: in order (no reassociation), exact to well under a float32 ulp up to 64 spp
    r = 0.0
    g = 0.0
    b = 0.0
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
    out[3 * p] = F(r * inv)
    out[3 * p + 1] = F(g * inv)
    out[3 * p + 2] = F(b * inv)


@njit(parallel=True, cache=True, fastmath=FASTMATH, error_model="numpy")
def resolve_box(samples, spp, out, tri_id, tile, tiles_x, width, height, covered, image_clean):
    """Box filter: each pixel is the mean of its spp samples. samples (P*spp*3), out (P*3).
    With tri_id (per-pixel shading), a covered sample takes the colour of the first sample of
    its pixel covered by the same triangle (the one that was shaded). Tile by tile: a tile with
    no coverage whose output already holds the resolved background (image_clean) is skipped."""
    inv = 1.0 / spp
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


def _srgb8_tables():
    """Exact 8-bit sRGB encode as two lookups. T[k-1] = the smallest float32 linear value whose
    code is >= k (k = 1..255): where 255 * srgb(L) crosses k - 0.5, from the exact (float64)
    inverse transfer, rounded up to float32 - so `L >= T[k-1]` decides as the real curve does.
    Bins: the float32 bit pattern >> 15 (256 bins per octave of [0, 1]); at most one threshold
    falls inside a bin (thresholds are >= 0.9 % apart, bins 0.4 % wide), so
    code = base[bin] + (L >= thr[bin])."""
    s = (np.arange(1, 256, dtype=np.float64) - 0.5) / 255.0
    lin = np.where(s <= 0.04045, s / 12.92, ((s + 0.055) / 1.055) ** 2.4)
    t = lin.astype(np.float32)
    low = t.astype(np.float64) < lin
    t[low] = np.nextafter(t[low], np.float32(np.inf))
    nbins = (0x3F800000 >> SRGB8_SHIFT) + 1
    start = (np.arange(nbins, dtype=np.uint32) << SRGB8_SHIFT).view(np.float32)
    base = np.searchsorted(t, start, side="right").astype(np.uint8)
    thr = np.where(base < 255, t[np.minimum(base, 254)], np.float32(np.inf)).astype(np.float32)
    return t, base, thr


SRGB8_SHIFT = 15
SRGB8_THRESHOLDS, SRGB8_BASE, SRGB8_THR = _srgb8_tables()


@njit(parallel=True, cache=True, fastmath=FASTMATH, error_model="numpy")
def encode_srgb8(color, scale, out, base, thr):
    """uint8 = round(255 * srgb(clamp(c * scale, 0, 1))), IEC 61966-2-1 transfer, NaN -> 0:
    two table lookups per value (base, thr from _srgb8_tables) instead of a powf - ~6x faster
    and correctly rounded against the exact curve. Per block: clamp into a scratch row, read it
    back as uint32 bit patterns."""
    n = color.shape[0]
    for blk in prange((n + ENCODE_BLOCK - 1) // ENCODE_BLOCK):
        i0 = blk * ENCODE_BLOCK
        m = min(ENCODE_BLOCK, n - i0)
        c = np.empty(ENCODE_BLOCK, F)
        for i in range(m):
            v = color[i0 + i] * scale
            # NaN and -0.0 become +0.0 (a -0.0 bit pattern would index past the table)
            c[i] = min(v, F(1)) if v > F(0) else F(0)
        bits = c.view(np.uint32)
        for i in range(m):
            b = bits[i] >> SRGB8_SHIFT
            out[i0 + i] = base[b] + (np.uint8(1) if c[i] >= thr[b] else np.uint8(0))
