"""The tile loop's alpha test and transparency pass (alpha_mode mask and blend materials).

Compiled and called only for a scene with a mask or blend material: rasterizer.tiles.loop passes its
`oit` input as None otherwise, so these stages are pruned from the loop (and absent from its
address table). With them, each tile's bin is split (rasterizer.frame.transparency): its opaque entries
first, then mask entries, then blend entries, each part in submission order.

  mask_tile    after the opaque raster: every covered sample of a mask entry that would win the
               depth test (nearer, or as near and an earlier triangle: the opaque rule) has its
               alpha evaluated at the sample itself (opacity times the colour texture's alpha,
               its filter and mip level from the uv derivatives) and is covered only when the
               alpha reaches alpha_cutoff - so MSAA anti-aliases the cut-out edge;
  blend_tile   after the opaque and masked samples are shaded: every sample of a blend entry in
               front of that sample's opaque surface (nearer, or as near and an earlier triangle)
               is a fragment; the fragments are shaded with the material's own shader and every
               light (per sample, or once per pixel and triangle with per-pixel shading), sorted
               per sample by (depth, triangle) and composited front to back over the opaque
               colour: C = sum_i a_i c_i prod_{j<i} (1 - a_j) + prod_i (1 - a_i) C_opaque, in
               float64, rounded once. The tie rule makes the result independent of thread
               count, tile size and submission order. Cheaper methods (render.transparency):
               k_buffer composites the K nearest sorted and merges the rest into one layer
               behind them (alpha 1 - prod(1 - a), colour the alpha-weighted mean); weighted is
               McGuire and Bavoil's blended OIT (their weight function (7), view depth), no sort.

The blend pass takes a band of the tile's rows at a time (method[2] rows, about OIT_BAND_SAMPLES
samples), so a band's fragment lists stay in the core's cache. They live in the worker's scratch
(rasterizer.frame.transparency.FragmentScratch), sized before the frame for the band with the
most blend coverage (the frame is refused when that exceeds the memory budget), so a band never
runs out.
"""
from rasterizer.core import env as _env  # noqa: F401

import numpy as np
from numba import njit

from rasterizer.core import stages as st
from rasterizer.core.jit import INTERNAL
from rasterizer.core.limits import (ALPHA_BLEND, ATTR_UV, MF_CUTOFF, MF_OPACITY, MI_ALPHA_MODE,
                                    MI_ALPHA_TEX, MI_MIPMAPS, OIT_EXACT, OIT_K_BUFFER, OIT_WEIGHTED,
                                    SUBPIXEL, SUBPIXEL_F, TILE_BLOCK, TS_FRAGMENTS)
from rasterizer.tiles.raster import _bary_eval, bary_plane
from typing import NamedTuple

from rasterizer.core.stages import (F32_1, F32_2, F32_3, I32_2, I64, I64_1, I64_2, I64_3,
                                    invoke, named_of)
from rasterizer.front.binning import GEOMETRY, tile_box
from rasterizer.tiles.shade_step import (ATTRIBUTES, F_SHADE_MATERIAL, MATERIALS, R_ALP, R_DUV,
                                         R_RGB, R_UV, R_WTS, S_INTERPOLATE, SCR, SF_RGB, SF_Z,
                                         SI_SLOT, SI_WIN, sample_texture)

F = np.float32



class Transparency(NamedTuple):
    """The frame's transparency input (rasterizer.frame.transparency.frame_input; the shadow
    maps' alpha test uses split, fi and ff). Per-worker arrays have the worker first."""
    split: np.ndarray     # (ntiles, 2) int64: end of each bin's opaque, end of its mask entries
    method: np.ndarray    # (3,) int64: OIT_* code, K (k_buffer), rows per band
    fi: np.ndarray        # (W, FI_ROWS, n) int64 fragment rows
    ff: np.ndarray        # (W, FF_ROWS, n) float32 fragment rows
    cnt: np.ndarray       # (W, tile samples) int64 fragments per sample
    pc: np.ndarray        # (W, 4, tile samples) float32 composited colour + alpha
    ps: np.ndarray        # (W, tile samples) int32 slots of pc (sample k -> k)
    alpha: np.ndarray     # (H, W) float32 per-pixel alpha (NaN where no blend entry)


OIT = named_of(Transparency, I64_2, I64_1, I64_3, F32_3, I64_2, F32_3, I32_2, F32_2)
# rows of the int64 fragment scratch: fragment sample (tile-local), triangle, shading entry;
# shading list sample index (frame), triangle; sorted copies; entry -> sorted position; order
FI_K, FI_F, FI_Q, FI_SI, FI_SF, FI_SSI, FI_SSF, FI_ORD, FI_PERM = range(9)
FI_ROWS = 9
# rows of the float32 fragment scratch: fragment depth; shading list b0, b1, z; sorted copies;
# shaded colour and alpha (sorted positions)
FF_Z, FF_W, FF_SW, FF_C = 0, 1, 4, 7
FF_ROWS = 11


@njit(**INTERNAL)
def cover(edges, zplane, e, x, y, ox, oy):
    """-> (inside, depth key) of entry e at pixel (x, y), sample offset (ox, oy): the exact
    raster's integer edge test and its depth key, the same IEEE operations in the same order
    (tiles.raster.depth_run), so the key compares bit for bit with the opaque depth buffer's."""
    SX = x * SUBPIXEL + ox
    SY = y * SUBPIXEL + oy
    w0 = edges[e, 0] * SX + edges[e, 1] * SY + edges[e, 2]
    w1 = edges[e, 3] * SX + edges[e, 4] * SY + edges[e, 5]
    w2 = edges[e, 6] * SX + edges[e, 7] * SY + edges[e, 8]
    inside = (w0 | w1 | w2) >= 0
    dx = np.float64(SX - np.int64(zplane[e, 3])) / SUBPIXEL_F
    dy = np.float64(SY - np.int64(zplane[e, 4])) / SUBPIXEL_F
    z = np.float32((zplane[e, 0] + zplane[e, 1] * dx) + zplane[e, 2] * dy)
    return inside, z


@njit(**INTERNAL)
def in_front(z, f, k, zt, et, j0, bin_items, orig):
    """Whether depth key z of triangle f wins tile sample k over its current winner: nearer, or
    as near and an earlier triangle (the opaque raster's tie rule, in any submission order)."""
    if z < zt[k]:
        return True
    if z == zt[k] and et[k] > 0:
        return f < orig[bin_items[j0 + et[k] - 1]]
    return False


@njit(**INTERNAL)
def alpha_block(tab, mt, m, f, idx, b0, b1, geo, attrs, mats, B, BI):
    """Alpha of samples :m of material mt -> B[R_ALP, :m]: opacity times the colour texture's
    alpha (its filter; trilinear in the level of the sample's uv derivatives)."""
    mat_i, mat_f = mats.mat_i, mats.mat_f
    op = mat_f[mt, MF_OPACITY]
    alp = B[R_ALP:R_ALP + 3]
    at = mat_i[mt, MI_ALPHA_TEX]
    if at < 0:
        for k in range(m):
            alp[0, k] = op
        return
    mip = mat_i[mt, MI_MIPMAPS] != 0
    invoke(tab, S_INTERPOLATE, (m, np.int64(ATTR_UV), mip, f, idx, b0, b1, geo, attrs, B, BI))
    sample_texture(tab, at, mats, B[R_UV:R_UV + 2], B[R_DUV:R_DUV + 4],
                   mip, m, alp, BI,
                   B[R_WTS:R_WTS + 3])
    for k in range(m):
        alp[0, k] = alp[0, k] * op


@njit(**INTERNAL)
def _mask_commit(tab, mt, m, jl, geo, attrs, mats, fi, ff, zt, et, B, BI):
    # the gathered candidates :m of one entry: covered where alpha >= cutoff
    alpha_block(tab, mt, m, fi[FI_SF][:m], fi[FI_SI][:m], ff[FF_W][:m], ff[FF_W + 1][:m], geo,
                attrs, mats, B, BI)
    cut = mats.mat_f[mt, MF_CUTOFF]
    for q in range(m):
        if B[R_ALP, q] >= cut:
            k = fi[FI_K, q]
            zt[k] = ff[FF_Z, q]
            et[k] = np.int32(jl)


@njit(**INTERNAL)
def mask_tile(tab, t, w, geo, attrs, mats, scr, oit):
    """The alpha test of tile t's mask entries (oit.split[t, 0] .. oit.split[t, 1] - 1, in
    submission order) into worker w's depth buffer and winners, after the opaque entries (see
    the module docstring)."""
    px0, py0, px1, py1 = tile_box(geo, t)
    j0, ja, jb = geo.bin_off[t], oit.split[t, 0], oit.split[t, 1]
    zt, et = scr.floats[w][SF_Z], scr.ints[w][SI_WIN]
    pl, have, fi, ff = scr.planes[w], scr.have[w], oit.fi[w], oit.ff[w]
    B, BI = scr.block[w], scr.iblock[w]
    bin_items, orig, edges, bbox, zplane = geo.bin_items, geo.orig, geo.edges, geo.bbox, geo.zplane
    offs, width = geo.offs, geo.width
    tri_mat = attrs.tri_mat
    S = offs.shape[0]
    tw = px1 - px0
    for j in range(ja, jb):
        e = bin_items[j]
        f = np.int64(orig[e])
        mt = np.int64(tri_mat[f])
        jr = j - j0
        x0 = max(np.int64(bbox[e, 0]), px0)
        y0 = max(np.int64(bbox[e, 1]), py0)
        x1 = min(np.int64(bbox[e, 2]), px1 - 1)
        y1 = min(np.int64(bbox[e, 3]), py1 - 1)
        m = 0
        for y in range(y0, y1 + 1):
            for x in range(x0, x1 + 1):
                lp = ((y - py0) * tw + (x - px0)) * S
                for s in range(S):
                    inside, z = cover(edges, zplane, e, x, y, offs[s, 0], offs[s, 1])
                    if not inside or not in_front(z, f, lp + s, zt, et, j0, bin_items, orig):
                        continue
                    if not have[jr]:
                        bary_plane(geo.clip, geo.faces, f, geo.clipped, width, geo.height, pl,
                                   jr)
                        have[jr] = True
                    b0, b1, c = _bary_eval(pl, jr, (x * SUBPIXEL + offs[s, 0]) / SUBPIXEL_F,
                                           (y * SUBPIXEL + offs[s, 1]) / SUBPIXEL_F)
                    fi[FI_K, m] = lp + s
                    fi[FI_SI, m] = (y * width + x) * S + s
                    fi[FI_SF, m] = f
                    ff[FF_W, m] = np.float32(b0)
                    ff[FF_W + 1, m] = np.float32(b1)
                    ff[FF_Z, m] = z
                    m += 1
                    if m == TILE_BLOCK:
                        _mask_commit(tab, mt, m, jr + 1, geo, attrs, mats, fi, ff, zt, et, B, BI)
                        m = 0
        if m > 0:
            _mask_commit(tab, mt, m, jr + 1, geo, attrs, mats, fi, ff, zt, et, B, BI)


@njit(**INTERNAL)
def _fragments(px0, py0, px1, by0, by1, j0, jb, j1, pixel_rate, geo, zt, et, pl, have, fi, ff):
    """The blend fragments of the tile's rows by0..by1-1 (a band; tile origin px0, py0) in
    front of the opaque surfaces (fi/ff rows FI_K: the band-local sample, FI_F, FI_Q, FF_Z) and
    their shading list (FI_SI, FI_SF, FF_W..): one entry per fragment, or with per-pixel shading
    one per pixel and triangle (at the pixel centre when inside, else at its first visible
    sample). -> (fragments, shading entries)."""
    bin_items, orig, edges, bbox, zplane = geo.bin_items, geo.orig, geo.edges, geo.bbox, geo.zplane
    offs, width = geo.offs, geo.width
    S = offs.shape[0]
    tw = px1 - px0
    base = (by0 - py0) * tw * S
    cap = fi.shape[1]
    n = 0
    nq = 0
    for j in range(jb, j1):
        e = bin_items[j]
        f = np.int64(orig[e])
        jr = j - j0
        x0 = max(np.int64(bbox[e, 0]), px0)
        y0 = max(np.int64(bbox[e, 1]), by0)
        x1 = min(np.int64(bbox[e, 2]), px1 - 1)
        y1 = min(np.int64(bbox[e, 3]), by1 - 1)
        for y in range(y0, y1 + 1):
            for x in range(x0, x1 + 1):
                lp = ((y - py0) * tw + (x - px0)) * S
                qp = -1
                for s in range(S):
                    inside, z = cover(edges, zplane, e, x, y, offs[s, 0], offs[s, 1])
                    if not inside or not in_front(z, f, lp + s, zt, et, j0, bin_items, orig):
                        continue
                    if n >= cap:            # never: the scratch holds the tile's bound
                        return n, nq
                    if not have[jr]:
                        bary_plane(geo.clip, geo.faces, f, geo.clipped, width, geo.height, pl,
                                   jr)
                        have[jr] = True
                    if qp < 0 or not pixel_rate:
                        qp = nq
                        nq += 1
                        sx = (x * SUBPIXEL + offs[s, 0]) / SUBPIXEL_F
                        sy = (y * SUBPIXEL + offs[s, 1]) / SUBPIXEL_F
                        if pixel_rate:
                            b0, b1, c = _bary_eval(pl, jr, x + 0.5, y + 0.5)
                            if c:
                                b0, b1, c = _bary_eval(pl, jr, sx, sy)
                        else:
                            b0, b1, c = _bary_eval(pl, jr, sx, sy)
                        fi[FI_SI, qp] = (y * width + x) * S + s
                        fi[FI_SF, qp] = f
                        ff[FF_W, qp] = np.float32(b0)
                        ff[FF_W + 1, qp] = np.float32(b1)
                        ff[FF_W + 2, qp] = z
                    fi[FI_K, n] = lp + s - base
                    fi[FI_F, n] = f
                    fi[FI_Q, n] = qp
                    ff[FF_Z, n] = z
                    n += 1
    return n, nq


@njit(**INTERNAL)
def _shade_fragments(tab, nq, geo, attrs, mats, fi, ff, moff, B, BI, counts):
    """Shade the shading list (sorted by material, TILE_BLOCK at a time) -> ff rows FF_C..FF_C+3
    (colour, alpha) at sorted positions; fi[FI_ORD, q] = entry q's sorted position."""
    tri_mat = attrs.tri_mat
    mat_i, mat_f = mats.mat_i, mats.mat_f
    nmat = moff.shape[0] - 1
    for mt in range(nmat + 1):
        moff[mt] = 0
    for q in range(nq):
        moff[tri_mat[fi[FI_SF, q]] + 1] += 1
    for mt in range(nmat):
        moff[mt + 1] += moff[mt]
    for q in range(nq):
        mt = tri_mat[fi[FI_SF, q]]
        p = moff[mt]
        moff[mt] = p + 1
        fi[FI_ORD, q] = p
        fi[FI_SSI, p] = fi[FI_SI, q]
        fi[FI_SSF, p] = fi[FI_SF, q]
        for r in range(3):
            ff[FF_SW + r, p] = ff[FF_W + r, q]
    for mt in range(nmat, 0, -1):
        moff[mt] = moff[mt - 1]
    moff[0] = 0
    for mt in range(nmat):
        op = mat_f[mt, MF_OPACITY]
        tex_alpha = mat_i[mt, MI_ALPHA_TEX] >= 0 and mat_i[mt, MI_ALPHA_MODE] == ALPHA_BLEND
        for q0 in range(moff[mt], moff[mt + 1], TILE_BLOCK):
            m = min(TILE_BLOCK, moff[mt + 1] - q0)
            q1 = q0 + m
            invoke(tab, F_SHADE_MATERIAL, (tab, mt, m, fi[FI_SSF][q0:q1], fi[FI_SSI][q0:q1],
                                           ff[FF_SW][q0:q1], ff[FF_SW + 1][q0:q1],
                                           ff[FF_SW + 2][q0:q1], geo, attrs, mats, B, BI, counts,
                                           None, np.int64(0)))
            for c in range(3):
                for k in range(m):
                    ff[FF_C + c, q0 + k] = B[R_RGB + c, k]
            for k in range(m):
                ff[FF_C + 3, q0 + k] = op * B[R_ALP, k] if tex_alpha else op


@njit(**INTERNAL)
def _weight(z, depth):
    # McGuire and Bavoil 2013, eq. (7): w = clamp(10 / (1e-5 + (|d|/5)^2 + (|d|/200)^6), 1e-2,
    # 3e3) of the view depth d (times alpha, by the caller)
    zk = np.float64(z)
    d = (zk * (depth[1] - depth[0]) + (depth[1] + depth[0])) / 2.0 if depth[2] != 0.0 \
        else -1.0 / zk
    d = abs(d)
    w = 10.0 / (1e-5 + (d / 5.0) ** 2 + (d / 200.0) ** 6)
    return min(max(w, 1e-2), 3e3)


@njit(**INTERNAL)
def _bucket(nloc, n, fi, cnt):
    """Counting sort of the band's n fragments by tile sample -> fi[FI_PERM], sample k's run
    cnt[k]:cnt[k + 1] (stable: generation = submission order)."""
    for k in range(nloc + 1):
        cnt[k] = 0
    for i in range(n):
        cnt[fi[FI_K, i] + 1] += 1
    for k in range(nloc):
        cnt[k + 1] += cnt[k]
    for i in range(n):
        k = fi[FI_K, i]
        fi[FI_PERM, cnt[k]] = i
        cnt[k] += 1
    for k in range(nloc, 0, -1):
        cnt[k] = cnt[k - 1]
    cnt[0] = 0


@njit(**INTERNAL)
def _sort_run(i0, i1, fi, ff):
    """Insertion sort of fi[FI_PERM, i0:i1] by (depth key, triangle): stable, and linear when
    the fragments arrive in depth order (front-to-back submission)."""
    for a in range(i0 + 1, i1):
        t = fi[FI_PERM, a]
        zt_, ft = ff[FF_Z, t], fi[FI_F, t]
        b = a
        while b > i0:
            u = fi[FI_PERM, b - 1]
            if ff[FF_Z, u] < zt_ or (ff[FF_Z, u] == zt_ and fi[FI_F, u] < ft):
                break
            fi[FI_PERM, b] = u
            b -= 1
        fi[FI_PERM, b] = t


@njit(**INTERNAL)
def _select_k(i0, i1, K, fi, ff):
    """The K nearest of fi[FI_PERM, i0:i1] by (depth key, triangle) to its front, in order
    (selection: the unselected rest stays in arrival order)."""
    for a in range(i0, min(i1, i0 + K)):
        best = a
        for b in range(a + 1, i1):
            ib = fi[FI_PERM, b]
            ix = fi[FI_PERM, best]
            if ff[FF_Z, ib] < ff[FF_Z, ix] or (ff[FF_Z, ib] == ff[FF_Z, ix] and
                                               fi[FI_F, ib] < fi[FI_F, ix]):
                best = b
        if best != a:
            t = fi[FI_PERM, best]
            for b in range(best, a, -1):
                fi[FI_PERM, b] = fi[FI_PERM, b - 1]
            fi[FI_PERM, a] = t


@njit(**INTERNAL)
def _weighted(i0, i1, depth, fi, ff):
    """(r, g, b, T) of the run by weighted blended OIT: Σ w·a·c scaled to cover 1 − T."""
    r = 0.0
    g = 0.0
    b_ = 0.0
    T = 1.0
    sw = 0.0
    for i in range(i0, i1):
        p = fi[FI_ORD, fi[FI_Q, fi[FI_PERM, i]]]
        a = np.float64(ff[FF_C + 3, p])
        wa = a * _weight(ff[FF_Z, fi[FI_PERM, i]], depth)
        r += wa * ff[FF_C, p]
        g += wa * ff[FF_C + 1, p]
        b_ += wa * ff[FF_C + 2, p]
        sw += wa
        T *= 1.0 - a
    if sw > 0.0:
        cov = (1.0 - T) / sw
        r *= cov
        g *= cov
        b_ *= cov
    return r, g, b_, T


@njit(**INTERNAL)
def _in_order(i0, lim, i1, fi, ff):
    """(r, g, b, T) of the run composited front to back over its first lim - i0 fragments, the
    rest (k_buffer: lim < i1) merged into one layer behind them."""
    r = 0.0
    g = 0.0
    b_ = 0.0
    T = 1.0
    for i in range(i0, lim):
        p = fi[FI_ORD, fi[FI_Q, fi[FI_PERM, i]]]
        a = np.float64(ff[FF_C + 3, p])
        r += T * a * ff[FF_C, p]
        g += T * a * ff[FF_C + 1, p]
        b_ += T * a * ff[FF_C + 2, p]
        T *= 1.0 - a
    if lim < i1:
        tr = 1.0
        sr = 0.0
        sg = 0.0
        sb = 0.0
        sa = 0.0
        for i in range(lim, i1):
            p = fi[FI_ORD, fi[FI_Q, fi[FI_PERM, i]]]
            a = np.float64(ff[FF_C + 3, p])
            sr += a * ff[FF_C, p]
            sg += a * ff[FF_C + 1, p]
            sb += a * ff[FF_C + 2, p]
            sa += a
            tr *= 1.0 - a
        if sa > 0.0:
            wgt = T * (1.0 - tr) / sa
            r += wgt * sr
            g += wgt * sg
            b_ += wgt * sb
        T *= tr
    return r, g, b_, T


@njit(**INTERNAL)
def _composite(k0, nloc, n, method, depth, slot, lc, bg, fi, ff, cnt, pc, ps):
    """Sort the band's n fragments per sample (tile samples k0..k0+nloc-1) and composite them
    over the opaque colours (slot -> lc, or bg) -> pc, ps (see blend_tile)."""
    _bucket(nloc, n, fi, cnt)
    code = method[0]
    K = method[1]
    for k in range(nloc):
        i0 = cnt[k]
        i1 = cnt[k + 1]
        if code == OIT_EXACT:
            _sort_run(i0, i1, fi, ff)
        elif code == OIT_K_BUFFER:
            _select_k(i0, i1, K, fi, ff)
        q = slot[k0 + k]
        if q >= 0:
            o0, o1, o2 = np.float64(lc[0, q]), np.float64(lc[1, q]), np.float64(lc[2, q])
        else:
            o0, o1, o2 = np.float64(bg[0]), np.float64(bg[1]), np.float64(bg[2])
        if code == OIT_WEIGHTED:
            r, g, b_, T = _weighted(i0, i1, depth, fi, ff)
        else:
            r, g, b_, T = _in_order(i0, i1 if code != OIT_K_BUFFER else min(i1, i0 + K), i1,
                                    fi, ff)
        pc[0, k0 + k] = np.float32(r + T * o0)
        pc[1, k0 + k] = np.float32(g + T * o1)
        pc[2, k0 + k] = np.float32(b_ + T * o2)
        pc[3, k0 + k] = np.float32(1.0) if q >= 0 else np.float32(1.0 - T)
        ps[k0 + k] = np.int32(k0 + k)


@njit(**INTERNAL)
def blend_tile(tab, t, w, geo, attrs, mats, bg, scr, oit, counts):
    """Tile t's transparency pass on worker w (see the module docstring): fragments of its
    blend entries (oit.split[t, 1] to the bin's end), shaded, sorted and composited over the
    opaque colours (the list colours by slot, bg where no opaque sample) -> pc[:3, k] per tile
    sample k (pc, ps: oit's of worker w; ps[k] = k, for tiles.resolve_tile), pc[3, k] its alpha
    (1 where opaque, else 1 - prod(1 - a)), oit.alpha the per-pixel mean of that alpha."""
    px0, py0, px1, py1 = tile_box(geo, t)
    j0, jb, j1 = geo.bin_off[t], oit.split[t, 1], geo.bin_off[t + 1]
    sf, si = scr.floats[w], scr.ints[w]
    zt, et, slot, lc = sf[SF_Z], si[SI_WIN], si[SI_SLOT], sf[SF_RGB:SF_RGB + 3]
    pl, have, moff, B, BI = scr.planes[w], scr.have[w], scr.moff[w], scr.block[w], scr.iblock[w]
    method, fi, ff, cnt = oit.method, oit.fi[w], oit.ff[w], oit.cnt[w]
    pc, ps, apx = oit.pc[w], oit.ps[w], oit.alpha
    S = geo.offs.shape[0]
    tw = px1 - px0
    band = method[2]
    for by0 in range(py0, py1, band):
        by1 = min(by0 + band, py1)
        n, nq = _fragments(px0, py0, px1, by0, by1, j0, jb, j1, geo.pixel_rate, geo, zt, et, pl,
                           have, fi, ff)
        counts[TS_FRAGMENTS] += n
        _shade_fragments(tab, nq, geo, attrs, mats, fi, ff, moff, B, BI, counts)
        _composite((by0 - py0) * tw * S, (by1 - by0) * tw * S, n, method, mats.depth, slot, lc,
                   bg, fi, ff, cnt, pc, ps)
    inv = 1.0 / S
    for y in range(py0, py1):
        for x in range(px0, px1):
            lp = ((y - py0) * tw + (x - px0)) * S
            acc = 0.0
            for s in range(S):
                acc += pc[3, lp + s]
            apx[y, x] = np.float32(acc * inv)


S_MASK = st.declare("oit.mask_tile", mask_tile,
                    (I64_1, I64, I64, GEOMETRY, ATTRIBUTES, MATERIALS, SCR, OIT))
S_BLEND = st.declare("oit.blend_tile", blend_tile,
                     (I64_1, I64, I64, GEOMETRY, ATTRIBUTES, MATERIALS, F32_1, SCR, OIT, I64_1))
