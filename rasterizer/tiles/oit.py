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
runs out. Per band: the fragments, entry by entry (a row's covered pixels from exact integer
spans, no edge test per sample), then their shading list shaded in its own order in runs of one
material, then the composite (rasterizer.tiles.composite: per-sample sums in arrival order when
that order is no matter or already sorted, else per-sample runs sorted or selected).
"""
from rasterizer.core import env as _env  # noqa: F401

import numpy as np
from numba import njit

from rasterizer.core import stages as st
from rasterizer.core.jit import INTERNAL
from rasterizer.core.limits import (ALPHA_BLEND, ATTR_UV, MF_CUTOFF, MF_OPACITY, MI_ALPHA_MODE,
                                    MI_ALPHA_TEX, MI_MIPMAPS, OIT_WEIGHTED,
                                    SUBPIXEL, SUBPIXEL_F, TILE_BLOCK, TS_FRAGMENTS)
from rasterizer.tiles.composite import (FF_C, FF_W, FF_Z, FI_K, FI_Q, FI_SF, FI_SI, Work,
                                        accumulate, composite, start_sums)
from rasterizer.tiles.raster import _bary_eval, bary_of, bary_plane
from typing import NamedTuple

from rasterizer.core.stages import (F32_1, F32_2, F32_3, F64_2, F64_3, I32_2, I64, I64_1, I64_2,
                                    I64_3, invoke, named_of)
from rasterizer.front.binning import GEOMETRY, tile_box
from rasterizer.tiles.shade_step import (ATTRIBUTES, BlockSamples, F_SHADE_MATERIAL, MATERIALS,
                                         R_ALP, R_DUV, R_RGB, R_UV, R_WTS, S_INTERPOLATE, SCR,
                                         SF_RGB, SF_Z, SI_SLOT, SI_WIN, sample_texture)

F = np.float32



class Transparency(NamedTuple):
    """The frame's transparency input (rasterizer.frame.transparency.frame_input; the shadow
    maps' alpha test uses split, fi and ff). Per-worker arrays have the worker first."""
    split: np.ndarray     # (ntiles, 2) int64: end of each bin's opaque, end of its mask entries
    method: np.ndarray    # (3,) int64: OIT_* code, K (k_buffer), rows per band
    fi: np.ndarray        # (W, FI_ROWS, n) int64 fragment rows
    ff: np.ndarray        # (W, FF_ROWS, n) float32 fragment rows
    cnt: np.ndarray       # (W, tile samples + 1) int64 per-sample run bounds or counts
    acc: np.ndarray       # (W, band samples, 9) float64 per-sample sums (blend_tile)
    wz: np.ndarray        # (W, TILE_BLOCK) float64 weighted OIT's a * w of a block
    pc: np.ndarray        # (W, 4, tile samples) float32 composited colour + alpha
    ps: np.ndarray        # (W, tile samples) int32 slots of pc (sample k -> k)
    alpha: np.ndarray     # (H, W) float32 per-pixel alpha (NaN where no blend entry)


OIT = named_of(Transparency, I64_2, I64_1, I64_3, F32_3, I64_2, F64_3, F64_2, F32_3, I32_2,
               F32_2)


class Band(NamedTuple):
    """The rows by0..by1-1 of tile (px0, py0) .. (px1, ...) that blend_tile takes at once: bin
    entries from j0, band-local samples from tile sample base, tw pixels a row."""
    px0: int
    py0: int
    px1: int
    by0: int
    by1: int
    j0: int
    base: int
    tw: int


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
def _mask_commit(tab, mt, m, jl, geo, attrs, mats, fi, ff, win, B, BI):
    # the gathered candidates :m of one entry: covered where alpha >= cutoff (win: the depth
    # keys and winners)
    zt, et = win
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
                        _mask_commit(tab, mt, m, jr + 1, geo, attrs, mats, fi, ff, (zt, et), B,
                                     BI)
                        m = 0
        if m > 0:
            _mask_commit(tab, mt, m, jr + 1, geo, attrs, mats, fi, ff, (zt, et), B, BI)


@njit(**INTERNAL)
def _row_spans(e, edges, x0, nx, SY, offs, span):
    """span[0, s], span[1, s] <- the pixels [lo, hi) of the row's x0 .. x0+nx-1 (row SY in
    sub-pixels) whose sample s is inside entry e: exact integer bounds of the int64 edge values
    cover() tests (an edge function is affine along the row, r + i*d >= 0). -> the least lo and
    greatest hi of the non-empty spans."""
    a = nx
    b = 0
    for s in range(offs.shape[0]):
        SX = x0 * SUBPIXEL + offs[s, 0]
        SYs = SY + offs[s, 1]
        lo = 0
        hi = nx
        for k in range(3):
            d = edges[e, 3 * k] * SUBPIXEL
            r = edges[e, 3 * k] * SX + edges[e, 3 * k + 1] * SYs + edges[e, 3 * k + 2]
            if d > 0:
                lo = max(lo, -(r // d))
            elif d < 0:
                hi = min(hi, r // (-d) + 1)
            elif r < 0:
                hi = 0
        span[0, s] = lo
        span[1, s] = hi
        if lo < hi:
            a = min(a, lo)
            b = max(b, hi)
    return a, b


@njit(**INTERNAL)
def _fragments(band, jb, j1, track, geo, wk):
    """The blend fragments of the band's rows (its bin entries jb..j1-1) in front
    of the opaque surfaces, entry by entry in row, pixel, sample order (a row's covered pixels
    from _row_spans, cover()'s depth key): FI_K (band-local sample) and the shading list
    (FI_SI, FI_SF, FF_W..): one entry per fragment, or with per-pixel shading one per pixel and
    triangle (at the pixel centre when inside, else at its first visible sample; FI_Q, FF_Z:
    the fragment's entry and depth key). With track, _arrived's record. -> (fragments,
    shading entries, whether every sample's fragments arrived in (depth key, triangle) order)."""
    bin_items, orig, edges, bbox, zplane = geo.bin_items, geo.orig, geo.edges, geo.bbox, geo.zplane
    offs, width, pixel_rate = geo.offs, geo.width, geo.pixel_rate
    px0, py0, px1, by0, by1, j0, base, tw = band
    zt, et, pl, have, span, fi, ff = wk.zt, wk.et, wk.pl, wk.have, wk.span, wk.fi, wk.ff
    lz, lf = wk.pc[0][base:], wk.ps[base:]
    S = offs.shape[0]
    cap = fi.shape[1]
    n = 0
    nq = 0
    ordered = True
    for j in range(jb, j1):
        e = bin_items[j]
        f = np.int64(orig[e])
        jr = j - j0
        x0 = max(np.int64(bbox[e, 0]), px0)
        y0 = max(np.int64(bbox[e, 1]), by0)
        x1 = min(np.int64(bbox[e, 2]), px1 - 1)
        y1 = min(np.int64(bbox[e, 3]), by1 - 1)
        k0, dzdx, dzdy = zplane[e, 0], zplane[e, 1], zplane[e, 2]
        X0, Y0 = np.int64(zplane[e, 3]), np.int64(zplane[e, 4])
        for y in range(y0, y1 + 1):
            a, b = _row_spans(e, edges, x0, x1 - x0 + 1, y * SUBPIXEL, offs, span)
            if S == 1 and not pixel_rate:
                if a < b:
                    n, ordered = _row_one(e, f, jr, x0 + a, x0 + b, y, n, ordered, track,
                                          band, geo, wk)
                    nq = n
                continue
            for i in range(a, b):
                x = x0 + i
                lp = ((y - py0) * tw + (x - px0)) * S
                qp = -1
                for s in range(S):
                    if i < span[0, s] or i >= span[1, s]:
                        continue
                    SX = x * SUBPIXEL + offs[s, 0]
                    SY = y * SUBPIXEL + offs[s, 1]
                    dx = np.float64(SX - X0) / SUBPIXEL_F
                    dy = np.float64(SY - Y0) / SUBPIXEL_F
                    z = np.float32((k0 + dzdx * dx) + dzdy * dy)
                    if not in_front(z, f, lp + s, zt, et, j0, bin_items, orig):
                        continue
                    if n >= cap:            # never: the scratch holds the tile's bound
                        return n, nq, ordered
                    if not have[jr]:
                        bary_plane(geo.clip, geo.faces, f, geo.clipped, width, geo.height, pl,
                                   jr)
                        have[jr] = True
                    if qp < 0 or not pixel_rate:
                        qp = nq
                        nq += 1
                        sx = SX / SUBPIXEL_F
                        sy = SY / SUBPIXEL_F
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
                    k = lp + s - base
                    fi[FI_K, n] = k
                    if pixel_rate:
                        fi[FI_Q, n] = qp
                        ff[FF_Z, n] = z
                    if track:
                        ordered = _arrived(lz, lf, k, z, f, ordered)
                    n += 1
    return n, nq, ordered


@njit(**INTERNAL)
def _arrived(lz, lf, k, z, f, ordered):
    """Record band sample k's fragment (depth key z, triangle f) as its last one in lz[k], lf[k]
    (the band's own part of the composite's outputs pc[0] and ps, free until the composite
    writes them: -inf and -1 before the first) -> ordered and whether it arrived behind the
    last one."""
    if not (lz[k] < z or (lz[k] == z and lf[k] < f)):
        ordered = False
    lz[k] = z
    lf[k] = np.int32(f)
    return ordered


@njit(**INTERNAL)
def _row_one(e, f, jr, xa, xb, y, n, ordered, track, band, geo, wk):
    """_fragments' work for pixels xa .. xb-1 of row y (inside entry e, triangle f, band-local
    entry jr; n fragments so far, track and ordered: _arrived's) at one sample per pixel
    and per-sample shading, in loops that vectorize: every pixel is first written as a
    fragment, then those not in front of the opaque surface are dropped in place (in_front's
    rule; a pass only when some depth key is not strictly nearer). The row's constants are
    hoisted: a pixel's dx and sample x are the first pixel's plus its index (multiples of
    1/SUBPIXEL_F: the sums are exact, the float64s cover() and _bary_eval compute). -> (n,
    ordered)."""
    px0, py0, j0, base, tw = band.px0, band.py0, band.j0, band.base, band.tw
    zt, et, pl, have, fi, ff = wk.zt, wk.et, wk.pl, wk.have, wk.fi, wk.ff
    zplane, offs = geo.zplane, geo.offs
    SX = xa * SUBPIXEL + offs[0, 0]
    SY = y * SUBPIXEL + offs[0, 1]
    k0, dzdx = zplane[e, 0], zplane[e, 1]
    dx = np.float64(SX - np.int64(zplane[e, 3])) / SUBPIXEL_F
    zy = zplane[e, 2] * (np.float64(SY - np.int64(zplane[e, 4])) / SUBPIXEL_F)
    if not have[jr]:
        bary_plane(geo.clip, geo.faces, f, geo.clipped, geo.width, geo.height, pl, jr)
        have[jr] = True
    sx = SX / SUBPIXEL_F
    sy = SY / SUBPIXEL_F
    p0, p1, p3, p4, p6, p7 = pl[jr, 0], pl[jr, 1], pl[jr, 3], pl[jr, 4], pl[jr, 6], pl[jr, 7]
    c0, c1, c2 = pl[jr, 2] * sy, pl[jr, 5] * sy, pl[jr, 8] * sy
    lp = (y - py0) * tw + (xa - px0)
    pix = y * geo.width + xa
    m = min(xb - xa, fi.shape[1] - n)  # never less: the scratch holds the tile's bound
    zs, w0, w1 = ff[FF_W + 2][n:n + m], ff[FF_W][n:n + m], ff[FF_W + 1][n:n + m]
    for i in range(m):
        d = np.float64(i)
        b0, b1, c = bary_of((p0 + p1 * (sx + d)) + c0, (p3 + p4 * (sx + d)) + c1,
                            (p6 + p7 * (sx + d)) + c2)
        zs[i] = np.float32((k0 + dzdx * (dx + d)) + zy)
        w0[i] = np.float32(b0)
        w1[i] = np.float32(b1)
    si, sf, sk = fi[FI_SI][n:n + m], fi[FI_SF][n:n + m], fi[FI_K][n:n + m]
    for i in range(m):
        si[i] = pix + i
        sf[i] = f
        sk[i] = lp - base + i
    zr = zt[lp:lp + m]
    nearer = 0
    for i in range(m):
        nearer += 1 if zs[i] < zr[i] else 0
    kept = m
    if nearer < m:
        kept = 0
        for i in range(m):
            if in_front(zs[i], f, lp + i, zt, et, j0, geo.bin_items, geo.orig):
                zs[kept], w0[kept], w1[kept] = zs[i], w0[i], w1[i]
                si[kept], sk[kept] = si[i], sk[i]
                kept += 1
    if track and kept == m:             # samples lp - base.. in a row: a loop that vectorizes
        lz, lf = wk.pc[0][lp:lp + m], wk.ps[lp:lp + m]
        f32 = np.int32(f)
        late = 0
        for i in range(m):
            z = zs[i]
            late += 0 if (lz[i] < z) | ((lz[i] == z) & (lf[i] < f32)) else 1
            lz[i] = z
            lf[i] = f32
        ordered = ordered and late == 0
    elif track:
        lz, lf = wk.pc[0][base:], wk.ps[base:]
        for i in range(kept):
            ordered = _arrived(lz, lf, sk[i], zs[i], f, ordered)
    return n + kept, ordered


@njit(**INTERNAL)
def _shade_list(tab, nq, geo, attrs, mats, counts, sums, method, wk):
    """Shade the shading list in its own order, in runs of one material (an entry's fragments
    are contiguous) of up to TILE_BLOCK -> each entry's colour and alpha: summed straight from
    the block (sums: accumulate, when entry q is fragment q), else into ff rows FF_C..FF_C+3."""
    fi, ff, B, BI = wk.fi, wk.ff, wk.B, wk.BI
    tri_mat = attrs.tri_mat
    mat_i, mat_f = mats.mat_i, mats.mat_f
    q0 = 0
    while q0 < nq:
        mt = np.int64(tri_mat[fi[FI_SF, q0]])
        lim = min(nq, q0 + TILE_BLOCK)
        q1 = q0 + 1
        fp = fi[FI_SF, q0]
        while q1 < lim:                 # the material looked up where the triangle changes
            fq = fi[FI_SF, q1]
            if fq != fp:
                if tri_mat[fq] != mt:
                    break
                fp = fq
            q1 += 1
        m = q1 - q0
        smp = BlockSamples(fi[FI_SF][q0:q1], fi[FI_SI][q0:q1], ff[FF_W][q0:q1],
                           ff[FF_W + 1][q0:q1], ff[FF_W + 2][q0:q1])
        invoke(tab, F_SHADE_MATERIAL, (tab, mt, m, smp, geo, attrs, mats, B, BI, counts, None,
                                       np.int64(0)))
        op = mat_f[mt, MF_OPACITY]
        if mat_i[mt, MI_ALPHA_TEX] >= 0 and mat_i[mt, MI_ALPHA_MODE] == ALPHA_BLEND:
            for k in range(m):
                B[R_ALP, k] = op * B[R_ALP, k]
        else:
            for k in range(m):
                B[R_ALP, k] = op
        if sums:
            accumulate(q0, q1, q0, method, mats.depth, False, wk, B, R_RGB, R_ALP)
        else:
            for c in range(3):
                for k in range(m):
                    ff[FF_C + c, q0 + k] = B[R_RGB + c, k]
            for k in range(m):
                ff[FF_C + 3, q0 + k] = B[R_ALP, k]
        q0 = q1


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
    method, apx, acc, pc = oit.method, oit.alpha, oit.acc[w], oit.pc[w]
    wk = Work(zt, et, scr.planes[w], scr.have[w], scr.lanes[w], scr.block[w], scr.iblock[w],
              oit.fi[w], oit.ff[w], oit.cnt[w], acc, oit.wz[w], pc, oit.ps[w])
    S = geo.offs.shape[0]
    tw = px1 - px0
    rows = method[2]
    track = method[0] != OIT_WEIGHTED          # weighted needs no arrival order
    for by0 in range(py0, py1, rows):
        by1 = min(by0 + rows, py1)
        nloc = (by1 - by0) * tw * S
        base = (by0 - py0) * tw * S
        if track:                               # _arrived's record
            for k in range(base, base + nloc):
                pc[0, k] = -np.inf
                wk.ps[k] = -1
        n, nq, ordered = _fragments(Band(px0, py0, px1, by0, by1, j0, base, tw), jb, j1, track,
                                    geo, wk)
        counts[TS_FRAGMENTS] += n
        direct = not track or ordered
        if direct:
            start_sums(nloc, method[0], acc, wk.cnt)
        _shade_list(tab, nq, geo, attrs, mats, counts, direct and not geo.pixel_rate, method, wk)
        composite(base, nloc, n, ordered, method, mats.depth, geo.pixel_rate, slot, lc, bg, wk)
    inv = 1.0 / S
    for y in range(py0, py1):
        for x in range(px0, px1):
            lp = ((y - py0) * tw + (x - px0)) * S
            a = 0.0
            for s in range(S):
                a += pc[3, lp + s]
            apx[y, x] = np.float32(a * inv)


S_MASK = st.declare("oit.mask_tile", mask_tile,
                    (I64_1, I64, I64, GEOMETRY, ATTRIBUTES, MATERIALS, SCR, OIT))
S_BLEND = st.declare("oit.blend_tile", blend_tile,
                     (I64_1, I64, I64, GEOMETRY, ATTRIBUTES, MATERIALS, F32_1, SCR, OIT, I64_1))
