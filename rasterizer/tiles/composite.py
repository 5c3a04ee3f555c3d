"""The blend pass's composite (rasterizer.tiles.oit.blend_tile): a band's shaded fragments over
the opaque colours, and the fragment scratch's row layout the blend pass shares with it.

Two ways, the same numbers. When the method needs no order (weighted) or when every sample's
fragments arrived in (depth key, triangle) order - entries submitted front to back, or one layer
per sample - they are summed straight into per-sample float64 sums in arrival order
(accumulate: while shading, from the shading block, unless with per-pixel shading); a sorted
run composited front to back is exactly that sum, operation for operation, so the bytes are
those of the sorted path. Otherwise the band's fragments are gathered per sample into contiguous
runs (a counting sort that keeps arrival order), each run sorted by (depth key, triangle) -
exact - or its K nearest selected to its front - k_buffer - and composited from there.
"""
from rasterizer.core import env as _env  # noqa: F401

from typing import NamedTuple

import numpy as np
from numba import njit

from rasterizer.core.jit import INTERNAL
from rasterizer.core.limits import OIT_EXACT, OIT_WEIGHTED

# rows of the int64 fragment scratch: fragment sample (band-local; mask_tile: tile-local),
# shading entry (per-pixel shading); shading list frame sample, triangle; per-sample runs
# (_gather) of triangle and shading entry
FI_K, FI_Q, FI_SI, FI_SF, FI_OF, FI_OQ = range(6)
FI_ROWS = 6
# rows of the float32 fragment scratch: fragment depth key (per-pixel shading); shading list b0,
# b1, z; shaded
# colour and alpha (by shading entry); per-sample runs of the depth key
FF_Z, FF_W, FF_C, FF_OZ = 0, 1, 4, 8
FF_ROWS = 9


class Work(NamedTuple):
    """One worker's arrays of the blend pass (rasterizer.tiles.oit.blend_tile builds it from the
    tile scratch and the Transparency input for worker w)."""
    zt: np.ndarray        # float32 tile depth keys of the opaque surfaces
    et: np.ndarray        # int32 their winning bin entries (1-based, 0: none)
    pl: np.ndarray        # float64 barycentric planes per bin entry
    have: np.ndarray      # bool: plane made
    span: np.ndarray      # int64 per-sample row spans (oit._row_spans)
    B: np.ndarray         # float32 shading block scratch
    BI: np.ndarray        # int64 shading block scratch
    fi: np.ndarray        # int64 fragment rows FI_*
    ff: np.ndarray        # float32 fragment rows FF_*
    cnt: np.ndarray       # int64 per-sample run bounds or counts
    acc: np.ndarray       # float64 (band samples, 9) per-sample sums
    wz: np.ndarray        # float64 weighted OIT's a * w of a block of fragments
    pc: np.ndarray        # float32 (4, tile samples) composited colour + alpha
    ps: np.ndarray        # int32 slots of pc


@njit(**INTERNAL)
def _weight_of(d):
    # McGuire and Bavoil 2013, eq. (7): w = clamp(10 / (1e-5 + (|d|/5)^2 + (|d|/200)^6), 1e-2,
    # 3e3) of the view depth d (times alpha, by the caller)
    d = abs(d)
    w = 10.0 / (1e-5 + (d / 5.0) ** 2 + (d / 200.0) ** 6)
    return min(max(w, 1e-2), 3e3)


@njit(**INTERNAL)
def _weights(i0, i1, off, pixel_rate, depth, wk, src, ra):
    """wk.wz[i - i0] <- a * w of fragments i0..i1-1 (alpha src[ra] at the shading entry - off,
    w of the view depth of the depth key), in loops of their own so that they vectorize."""
    fi, ff, wz = wk.fi, wk.ff, wk.wz
    near, far = depth[0], depth[1]
    if pixel_rate:
        for i in range(i0, i1):
            zk = np.float64(ff[FF_Z, i])
            d = (zk * (far - near) + (far + near)) / 2.0 if depth[2] != 0.0 else -1.0 / zk
            wz[i - i0] = np.float64(src[ra, fi[FI_Q, i] - off]) * _weight_of(d)
        return
    z, a = ff[FF_W + 2], src[ra]
    if depth[2] != 0.0:
        for i in range(i0, i1):
            zk = np.float64(z[i])
            wz[i - i0] = np.float64(a[i - off]) * _weight_of(
                (zk * (far - near) + (far + near)) / 2.0)
    else:
        for i in range(i0, i1):
            wz[i - i0] = np.float64(a[i - off]) * _weight_of(-1.0 / np.float64(z[i]))


@njit(**INTERNAL)
def _gather(nloc, n, pixel_rate, fi, ff, cnt):
    """Counting sort of the band's n fragments by band sample into per-sample runs
    cnt[k]:cnt[k + 1] of rows FF_OZ, FI_OF, FI_OQ (depth key, triangle, shading entry), each
    run in arrival (submission) order."""
    for k in range(nloc + 1):
        cnt[k] = 0
    for i in range(n):
        cnt[fi[FI_K, i] + 1] += 1
    for k in range(nloc):
        cnt[k + 1] += cnt[k]
    for i in range(n):
        k = fi[FI_K, i]
        p = cnt[k]
        cnt[k] = p + 1
        q = fi[FI_Q, i] if pixel_rate else i
        ff[FF_OZ, p] = ff[FF_Z, i] if pixel_rate else ff[FF_W + 2, i]
        fi[FI_OF, p] = fi[FI_SF, q]
        fi[FI_OQ, p] = q
    for k in range(nloc, 0, -1):
        cnt[k] = cnt[k - 1]
    cnt[0] = 0


@njit(**INTERNAL)
def _move(fi, ff, a, b):
    # run position b <- position a
    ff[FF_OZ, b] = ff[FF_OZ, a]
    fi[FI_OF, b] = fi[FI_OF, a]
    fi[FI_OQ, b] = fi[FI_OQ, a]


@njit(**INTERNAL)
def _sort_run(i0, i1, fi, ff):
    """Insertion sort of the run i0:i1 by (depth key, triangle): stable."""
    oz, of, oq = ff[FF_OZ], fi[FI_OF], fi[FI_OQ]
    for a in range(i0 + 1, i1):
        z, f, q = oz[a], of[a], oq[a]
        b = a
        while b > i0:
            if oz[b - 1] < z or (oz[b - 1] == z and of[b - 1] < f):
                break
            _move(fi, ff, b - 1, b)
            b -= 1
        oz[b], of[b], oq[b] = z, f, q


@njit(**INTERNAL)
def _select_k(i0, i1, K, fi, ff):
    """The K nearest of the run i0:i1 by (depth key, triangle) to its front, in order
    (selection: the unselected rest stays in arrival order)."""
    oz, of, oq = ff[FF_OZ], fi[FI_OF], fi[FI_OQ]
    for a in range(i0, min(i1, i0 + K)):
        best = a
        for b in range(a + 1, i1):
            if oz[b] < oz[best] or (oz[b] == oz[best] and of[b] < of[best]):
                best = b
        if best != a:
            z, f, q = oz[best], of[best], oq[best]
            for b in range(best, a, -1):
                _move(fi, ff, b - 1, b)
            oz[a], of[a], oq[a] = z, f, q


@njit(**INTERNAL)
def _in_order(i0, lim, i1, fi, ff):
    """(r, g, b, T) of the run composited front to back over its first lim - i0 fragments, the
    rest (k_buffer: lim < i1) merged into one layer behind them."""
    r, g, b_, T = 0.0, 0.0, 0.0, 1.0
    for i in range(i0, lim):
        p = fi[FI_OQ, i]
        a = np.float64(ff[FF_C + 3, p])
        r += T * a * ff[FF_C, p]
        g += T * a * ff[FF_C + 1, p]
        b_ += T * a * ff[FF_C + 2, p]
        T *= 1.0 - a
    if lim < i1:
        tr, sr, sg, sb, sa = 1.0, 0.0, 0.0, 0.0, 0.0
        for i in range(lim, i1):
            p = fi[FI_OQ, i]
            a = np.float64(ff[FF_C + 3, p])
            sr += a * ff[FF_C, p]
            sg += a * ff[FF_C + 1, p]
            sb += a * ff[FF_C + 2, p]
            sa += a
            tr *= 1.0 - a
        r, g, b_, T = _merge(r, g, b_, T, sr, sg, sb, sa, tr)
    return r, g, b_, T


@njit(**INTERNAL)
def _merge(r, g, b_, T, sr, sg, sb, sa, tr):
    # k_buffer: the fragments behind the K nearest (sums of a c and a, product of 1 - a) as one
    # layer of alpha 1 - tr and their alpha-weighted mean colour
    if sa > 0.0:
        wgt = T * (1.0 - tr) / sa
        r += wgt * sr
        g += wgt * sg
        b_ += wgt * sb
    return r, g, b_, T * tr


@njit(**INTERNAL)
def start_sums(nloc, code, acc, cnt):
    # accumulate's sums of band samples :nloc before the first fragment, those it reads (exact
    # never merges a rest, weighted counts no arrivals)
    used = 5 if code == OIT_WEIGHTED else 4 if code == OIT_EXACT else 9
    for k in range(nloc):
        for c in range(used):
            acc[k, c] = 0.0
        acc[k, 4 if code == OIT_WEIGHTED else 3] = 1.0
        if used == 9:
            acc[k, 8] = 1.0
        cnt[k] = 0


@njit(**INTERNAL)
def accumulate(i0, i1, off, method, depth, pixel_rate, wk, src, rc, ra):
    """Fragments i0..i1-1 straight into per-sample sums wk.acc, in arrival order (no per-sample
    runs); a fragment's colour and alpha are src rows rc..rc+2 and ra at its shading entry - off.
    Weighted: acc[k] = Σ w·a·c (3), Σ w·a, Π (1 − a). Exact and k_buffer, when every sample's
    fragments arrived in (depth key, triangle) order (its run is then sorted as is, and its K
    nearest are its first K: _in_order's operations in its order): acc[k] = r, g, b, T front
    to back over the first K (cnt[k]: arrivals), then Σ a·c (3), Σ a, Π (1 − a) of the rest."""
    fi, acc, cnt, wz = wk.fi, wk.acc, wk.cnt, wk.wz
    code = method[0]
    if code == OIT_WEIGHTED:
        for c0 in range(i0, i1, wz.shape[0]):
            c1 = min(i1, c0 + wz.shape[0])
            _weights(c0, c1, off, pixel_rate, depth, wk, src, ra)
            for i in range(c0, c1):
                k = fi[FI_K, i]
                p = (fi[FI_Q, i] if pixel_rate else i) - off
                wa = wz[i - c0]
                acc[k, 0] += wa * src[rc, p]
                acc[k, 1] += wa * src[rc + 1, p]
                acc[k, 2] += wa * src[rc + 2, p]
                acc[k, 3] += wa
                acc[k, 4] *= 1.0 - np.float64(src[ra, p])
        return
    K = method[1] if code != OIT_EXACT else i1 + 1
    for i in range(i0, i1):
        k = fi[FI_K, i]
        p = (fi[FI_Q, i] if pixel_rate else i) - off
        a = np.float64(src[ra, p])
        cr, cg, cb = src[rc, p], src[rc + 1, p], src[rc + 2, p]
        if cnt[k] < K:
            T = acc[k, 3]
            acc[k, 0] += T * a * cr
            acc[k, 1] += T * a * cg
            acc[k, 2] += T * a * cb
            acc[k, 3] = T * (1.0 - a)
            cnt[k] += 1
        else:
            acc[k, 4] += a * cr
            acc[k, 5] += a * cg
            acc[k, 6] += a * cb
            acc[k, 7] += a
            acc[k, 8] *= 1.0 - a
            cnt[k] += 1


@njit(**INTERNAL)
def _summed(k, code, K, acc, cnt):
    """(r, g, b, T) of band sample k from accumulate's sums (weighted: Σ w·a·c scaled to
    cover 1 − T)."""
    r, g, b_ = acc[k, 0], acc[k, 1], acc[k, 2]
    if code == OIT_WEIGHTED:
        sw, T = acc[k, 3], acc[k, 4]
        if sw > 0.0:
            cov = (1.0 - T) / sw
            r *= cov
            g *= cov
            b_ *= cov
        return r, g, b_, T
    T = acc[k, 3]
    if cnt[k] > K:
        return _merge(r, g, b_, T, acc[k, 4], acc[k, 5], acc[k, 6], acc[k, 7], acc[k, 8])
    return r, g, b_, T


@njit(**INTERNAL)
def composite(k0, nloc, n, ordered, method, depth, pixel_rate, slot, lc, bg, wk):
    """Composite the band's n fragments (tile samples k0..k0+nloc-1) over the opaque colours
    (slot -> lc, or bg) -> wk.pc, wk.ps (see blend_tile): from per-sample sums when the method
    needs no order (weighted) or the fragments arrived in order (accumulate; summed while shading, unless
    with per-pixel shading), else per sample run (_gather), sorted (exact) or its K nearest
    selected (k_buffer)."""
    fi, ff, cnt, acc, pc, ps = wk.fi, wk.ff, wk.cnt, wk.acc, wk.pc, wk.ps
    code = method[0]
    K = method[1] if code != OIT_EXACT else n + 1
    direct = code == OIT_WEIGHTED or ordered
    if direct and pixel_rate:
        accumulate(0, n, 0, method, depth, True, wk, ff, FF_C, FF_C + 3)
    elif not direct:
        _gather(nloc, n, pixel_rate, fi, ff, cnt)
    for k in range(nloc):
        if direct:
            r, g, b_, T = _summed(k, code, K, acc, cnt)
        else:
            i0 = cnt[k]
            i1 = cnt[k + 1]
            if code == OIT_EXACT:
                _sort_run(i0, i1, fi, ff)
            else:
                _select_k(i0, i1, K, fi, ff)
            r, g, b_, T = _in_order(i0, min(i1, i0 + K), i1, fi, ff)
        q = slot[k0 + k]
        if q >= 0:
            o0, o1, o2 = np.float64(lc[0, q]), np.float64(lc[1, q]), np.float64(lc[2, q])
        else:
            o0, o1, o2 = np.float64(bg[0]), np.float64(bg[1]), np.float64(bg[2])
        pc[0, k0 + k] = np.float32(r + T * o0)
        pc[1, k0 + k] = np.float32(g + T * o1)
        pc[2, k0 + k] = np.float32(b_ + T * o2)
        pc[3, k0 + k] = np.float32(1.0) if q >= 0 else np.float32(1.0 - T)
        ps[k0 + k] = np.int32(k0 + k)
