"""Encode linear colour for 8-bit output: exposure, clamp, sRGB or linear transfer.

encode_srgb8 / encode_linear8 encode a whole flat image (output.encode8); the tile loop encodes
each tile row with the same per-value arithmetic (encode_row), so both give the same bytes.
(The MSAA resolve itself happens per tile in rasterizer.tiles.loop.)"""
from rasterizer.core import env as _env  # noqa: F401

import numpy as np
from numba import njit, prange

from rasterizer.core.jit import INTERNAL
from rasterizer.core.limits import ENCODE_BLOCK

F = np.float32
FASTMATH = {"contract"}      # why not more: see shade.py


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


@njit(fastmath=FASTMATH, **INTERNAL)
def encode_row(color, n, srgb, scale, base, thr, tmp, out):
    """color[:n] (float32) -> out[:n] (uint8), exactly as encode_srgb8 (srgb) / encode_linear8.
    tmp: float32 scratch of >= n values (the clamped values, read back as bit patterns)."""
    if srgb:
        for i in range(n):
            v = color[i] * scale
            tmp[i] = min(v, F(1)) if v > F(0) else F(0)
        bits = tmp.view(np.uint32)
        for i in range(n):
            b = bits[i] >> SRGB8_SHIFT
            out[i] = base[b] + (np.uint8(1) if tmp[i] >= thr[b] else np.uint8(0))
    else:
        for i in range(n):
            c = color[i] * scale
            c = min(max(c, F(0)), F(1)) if c == c else F(0)
            out[i] = np.uint8(c * F(255) + F(0.5))
