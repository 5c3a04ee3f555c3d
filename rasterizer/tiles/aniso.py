"""Anisotropic texture filtering: the footprint walk GPUs use, from the uv derivatives trilinear uses.

A pixel's footprint in the texture is the parallelogram of the uv Jacobian J (level-0 texels:
columns d(u·W, v·H)/dx and /dy). Trilinear filters it with one isotropic lookup as wide as its
longer side, so a surface seen at a grazing angle blurs along the short side too. This filter
instead takes n = min(ceil(Pmax/Pmin), max_anisotropy) trilinear lookups spaced evenly along the
major axis of the footprint's ellipse (Pmax >= Pmin its singular values, e its major direction),
each at the mip level log2(Pmax/n) of one n-th of the footprint, and averages them with equal
weights; the exact formulas, and the degenerate cases (a zero or non-finite derivative: one tap
at level 0, as trilinear; Pmin = 0: max_anisotropy taps), are in sampler.footprint, the float64
NumPy twin this kernel is tested against (rasterizer.assets.sampler). The footprint arithmetic is float64 (squares of a
1e20-texel footprint overflow float32); taps are float32 bilinear lookups like
rasterizer.tiles.shade.sample_block.

Used only by textures with `filter: anisotropic` (through its own stage, so scenes without one
never compile or load it); every result depends only on its own sample's inputs.
"""
from rasterizer.core import env as _env  # noqa: F401

import math

import numpy as np
from numba import njit

from rasterizer.core import stages as st
from rasterizer.core.jit import INTERNAL
from rasterizer.core.stages import F32_1, F32_2, I64, I64_2
from rasterizer.core.limits import WRAP_CLAMP, WRAP_MIRROR, WRAP_REPEAT
from rasterizer.tiles.shade import _reduce, _wrap_index

F = np.float32
FASTMATH = {"contract"}      # why not more: see shade.py


@njit(fastmath=FASTMATH, **INTERNAL)
def footprint_walk(dudx, dvdx, dudy, dvdy, w, h, max_aniso):
    """-> (n, lod, step_u, step_v): taps, mip level (unclamped) and the footprint's major axis
    in uv (sampler.footprint, float64)."""
    ax = np.float64(dudx) * w
    ay = np.float64(dvdx) * h
    bx = np.float64(dudy) * w
    by = np.float64(dvdy) * h
    A = ax * ax + bx * bx
    B = ax * ay + bx * by
    C = ay * ay + by * by
    if not (math.isfinite(A) and math.isfinite(B) and math.isfinite(C)):
        return 1, 0.0, 0.0, 0.0
    hh = 0.5 * (A - C)
    l1 = 0.5 * (A + C) + math.sqrt(hh * hh + B * B)
    l2 = max(A + C - l1, 0.0)
    pmax = math.sqrt(l1)
    if not pmax > 0.0:
        return 1, 0.0, 0.0, 0.0
    pmin = math.sqrt(l2)
    if B != 0.0:
        ex, ey = l1 - C, B
    elif A >= C:
        ex, ey = 1.0, 0.0
    else:
        ex, ey = 0.0, 1.0
    el = math.sqrt(ex * ex + ey * ey)
    if el > 0.0:
        ex, ey = ex / el, ey / el
    ratio = pmax / pmin if pmin > 0.0 else np.inf
    n = np.int64(min(math.ceil(min(ratio, 1e9)), max_aniso))
    n = max(n, 1)
    return n, math.log2(pmax / n), ex * pmax / w, ey * pmax / h


@njit(fastmath=FASTMATH, inline="always", **INTERNAL)
def _bilinear(data, off, w, h, ch, c, ud, vd, wrap):
    """Channel c of the bilinear lookup at reduced (ud, vd) of the level at `off` (w x h)."""
    x = F(ud) * F(w) - F(0.5)
    y = F(vd) * F(h) - F(0.5)
    xf = F(np.floor(x))
    yf = F(np.floor(y))
    fx = x - xf
    fy = y - yf
    x0 = _wrap_index(np.int64(xf), w, wrap)
    x1 = _wrap_index(np.int64(xf) + 1, w, wrap)
    y0 = h - 1 - _wrap_index(np.int64(yf), h, wrap)
    y1 = h - 1 - _wrap_index(np.int64(yf) + 1, h, wrap)
    t00 = data[off + (y0 * w + x0) * ch + c]
    t10 = data[off + (y0 * w + x1) * ch + c]
    t01 = data[off + (y1 * w + x0) * ch + c]
    t11 = data[off + (y1 * w + x1) * ch + c]
    top = t00 + (t10 - t00) * fx
    bot = t01 + (t11 - t01) * fx
    return top + (bot - top) * fy


@njit(fastmath=FASTMATH, inline="always", **INTERNAL)
def _walk_taps(data, levels, l0, nlev, wrap, max_aniso, uv, duv, m, out):
    """sample_aniso_block's loop, inlined once per wrap mode (a constant there, so that
    _wrap_index and _reduce fold to that mode's arithmetic)."""
    ch = levels[l0, 3]
    w0, h0 = levels[l0, 1], levels[l0, 2]
    c1, c2 = min(1, ch - 1), min(2, ch - 1)       # fewer than 3 channels: the last repeats
    for i in range(m):
        n, lod, su, sv = footprint_walk(duv[0, i], duv[1, i], duv[2, i], duv[3, i], w0, h0,
                                        max_aniso)
        lod = min(max(lod, 0.0), np.float64(nlev - 1))
        la = np.int64(np.floor(lod))
        lb = min(la + 1, nlev - 1)
        ta = F(1) - F(lod - la)
        tb = F(1) - ta
        # level b weighs 0 where lod is whole (clamped to 0 above all: a footprint of less than
        # a texel per tap): adding its 0 * (finite texels) changes no bit, so it is skipped
        both = nlev > 1 and tb != F(0)
        offa, wa, ha = levels[l0 + la, 0], levels[l0 + la, 1], levels[l0 + la, 2]
        offb, wb, hb = levels[l0 + lb, 0], levels[l0 + lb, 1], levels[l0 + lb, 2]
        u = np.float64(uv[0, i])
        v = np.float64(uv[1, i])
        r = g = b = F(0)
        for t in range(n):
            s = (t + 0.5) / n - 0.5
            ud = _reduce(u + s * su, wrap)
            vd = _reduce(v + s * sv, wrap)
            r = r + _bilinear(data, offa, wa, ha, ch, 0, ud, vd, wrap) * ta
            g = g + _bilinear(data, offa, wa, ha, ch, c1, ud, vd, wrap) * ta
            b = b + _bilinear(data, offa, wa, ha, ch, c2, ud, vd, wrap) * ta
            if both:
                r = r + _bilinear(data, offb, wb, hb, ch, 0, ud, vd, wrap) * tb
                g = g + _bilinear(data, offb, wb, hb, ch, c1, ud, vd, wrap) * tb
                b = b + _bilinear(data, offb, wb, hb, ch, c2, ud, vd, wrap) * tb
        inv = F(1) / F(n)
        out[0, i] = r * inv
        out[1, i] = g * inv
        out[2, i] = b * inv


@njit(_nrt=False, cache=True, fastmath=FASTMATH, error_model="numpy")
def sample_aniso_block(data, levels, l0, nlev, wrap, max_aniso, uv, duv, m, out):
    """Anisotropic lookups for uvs uv[:, :m] with uv derivatives duv (4, >= m) -> out[:, :m] (RGB);
    mip levels l0 .. l0 + nlev - 1 of `levels` (float32 texels, data). Single-channel textures
    replicate to RGB. One scalar loop (its texel gathers keep LLVM from vectorizing it), with
    the bilinear lookups inlined and the wrap mode a constant in each of three copies."""
    if wrap == WRAP_REPEAT:
        _walk_taps(data, levels, l0, nlev, WRAP_REPEAT, max_aniso, uv, duv, m, out)
    elif wrap == WRAP_MIRROR:
        _walk_taps(data, levels, l0, nlev, WRAP_MIRROR, max_aniso, uv, duv, m, out)
    else:
        _walk_taps(data, levels, l0, nlev, WRAP_CLAMP, max_aniso, uv, duv, m, out)


S_SAMPLE_ANISO = st.declare("aniso.sample_aniso_block", sample_aniso_block,
                            (F32_1, I64_2, I64, I64, I64, I64, F32_2, F32_2, I64, F32_2))


@njit(cache=True, error_model="numpy")
def footprint_batch(duv, w, h, max_aniso, n, lod, su, sv):
    """footprint_walk for every column of duv (4, k) float32 -> n, lod, su, sv (tests, tools)."""
    for i in range(duv.shape[1]):
        n[i], lod[i], su[i], sv[i] = footprint_walk(duv[0, i], duv[1, i], duv[2, i], duv[3, i],
                                                    w, h, max_aniso)


def sample_batch(data, levels, uv, duv, wrap, max_aniso, out):
    """sample_aniso_block over a whole batch from Python (tests, tools): uv (2, n), duv (4, n)
    -> out (3, n)."""
    n = uv.shape[1]
    k = max(n, 1)
    res = np.zeros((3, k), F)
    uv = np.ascontiguousarray(uv, dtype=F) if n else np.zeros((2, 1), F)
    d = np.ascontiguousarray(duv, dtype=F) if n else np.zeros((4, 1), F)
    sample_aniso_block(np.ascontiguousarray(data, dtype=F), np.ascontiguousarray(levels, np.int64),
                       0, levels.shape[0], int(wrap), int(max_aniso), uv, d, n, res)
    out[:, :n] = res[:, :n]
