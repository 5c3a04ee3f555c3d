"""Step 2 of the tile loop (rasterizer.tiles.loop): the list of samples to shade.

From the raster step's winners (tile-local et, zt) to the list the shading step reads: per
listed sample its frame sample index, triangle and perspective-correct barycentrics (b0, b1) and
depth key, and per tile sample its list entry (slot, -1 for the background). At one sample per
pixel (no visibility buffer, no per-pixel shading) a row goes in runs of pixels with one winner
whose barycentrics are one LLVM vector operation (raster.bary_run), bit for bit the per-sample
formula (raster._bary_eval) that the other cases use.
"""
from rasterizer.core import env as _env  # noqa: F401

import numpy as np
from numba import njit

from rasterizer.core.jit import INTERNAL
from rasterizer.core.limits import SUBPIXEL, SUBPIXEL_F
from rasterizer.front.binning import tile_box
from rasterizer.tiles.raster import LANES, _bary_eval, bary_plane, bary_run
from rasterizer.tiles.shade_step import SF_W, SF_Z, SI_SLOT, SI_WIN, SL_IDX, SL_RES, SL_TRI


@njit(**INTERNAL)
def list_samples(t, w, geo, scr, vis):
    """Tile t's winners (worker w's et, zt) -> the list of samples to shade: L_i frame sample
    (y * W + x) * S + s, L_f triangle, L_w rows b0, b1, zkey; slot[local sample] = its entry
    (shared per pixel and triangle with per-pixel shading) or -1 (background). Planes are made
    once per bin entry that won a sample (pl, have; raster.bary_plane). vis: None, or the
    frame's visibility buffers, written for every sample of the tile (b0/b1 at the sample).
    res[:3] <- (covered samples, clamped barycentrics, list length)."""
    if vis is None and not geo.pixel_rate and geo.offs.shape[0] == 1:
        _list_runs(t, w, geo, scr)
        return
    px0, py0, px1, py1 = tile_box(geo, t)
    j0, sf, si, sl = geo.bin_off[t], scr.floats[w], scr.ints[w], scr.lists[w]
    zt, et, slot, L_w = sf[SF_Z], si[SI_WIN], si[SI_SLOT], sf[SF_W:SF_W + 3]
    L_i, L_f, res, pl, have = sl[SL_IDX], sl[SL_TRI], sl[SL_RES], scr.planes[w], scr.have[w]
    offs, width, bin_items, orig = geo.offs, geo.width, geo.bin_items, geo.orig
    pixel_rate, S, tw = geo.pixel_rate, offs.shape[0], px1 - px0
    n = covered = clamped = 0
    for y in range(py0, py1):
        for x in range(px0, px1):
            lp = ((y - py0) * tw + (x - px0)) * S
            pix = (y * width + x) * S
            for s in range(S):
                j = et[lp + s] - 1
                if vis is not None:
                    vis.zkey[pix + s] = zt[lp + s]
                if j < 0:
                    slot[lp + s] = -1
                    if vis is not None:
                        vis.tri_id[pix + s] = 0
                        vis.b0[pix + s] = 0.0
                        vis.b1[pix + s] = 0.0
                    continue
                f = np.int64(orig[bin_items[j0 + j]])
                covered += 1
                if not have[j]:
                    bary_plane(geo.clip, geo.faces, f, geo.clipped, width, geo.height, pl, j)
                    have[j] = True
                sx = (x * SUBPIXEL + offs[s, 0]) / SUBPIXEL_F
                sy = (y * SUBPIXEL + offs[s, 1]) / SUBPIXEL_F
                b0 = 0.0
                b1 = 0.0
                c = 0
                if vis is not None or not pixel_rate:
                    b0, b1, c = _bary_eval(pl, j, sx, sy)
                if vis is not None:
                    vis.tri_id[pix + s] = f + 1
                    vis.b0[pix + s] = np.float32(b0)
                    vis.b1[pix + s] = np.float32(b1)
                if not pixel_rate:
                    clamped += c
                    q = n
                    n += 1
                else:
                    # one shaded sample per pixel and triangle: the first one it covers
                    q = -1
                    for k in range(s):
                        qk = slot[lp + k]
                        if qk >= 0 and L_f[qk] == f:
                            q = qk
                            break
                    if q >= 0:
                        slot[lp + s] = q
                        continue
                    q = n
                    n += 1
                    # at the pixel centre when it lies inside (a fully covered pixel is shaded
                    # exactly there), else at this covered sample, like centroid sampling
                    b0, b1, c = _bary_eval(pl, j, x + 0.5, y + 0.5)
                    if c:
                        b0, b1, c = _bary_eval(pl, j, sx, sy)
                        clamped += c
                L_i[q] = pix + s
                L_f[q] = f
                L_w[0, q] = np.float32(b0)
                L_w[1, q] = np.float32(b1)
                L_w[2, q] = zt[lp + s]
                slot[lp + s] = q
    res[0] = covered
    res[1] = clamped
    res[2] = n


@njit(**INTERNAL)
def _list_runs(t, w, geo, scr):
    """list_samples at one sample per pixel without the visibility buffer or per-pixel shading:
    each row in runs of up to LANES pixels with one winner, whose barycentrics are one vector
    operation (raster.bary_run; _bary_eval per sample for a run with a clamped or degenerate
    one). The same list and counts, bit for bit."""
    px0, py0, px1, py1 = tile_box(geo, t)
    j0, sf, si, sl = geo.bin_off[t], scr.floats[w], scr.ints[w], scr.lists[w]
    zt, et, slot, L_w = sf[SF_Z], si[SI_WIN], si[SI_SLOT], sf[SF_W:SF_W + 3]
    L_i, L_f, res, pl, have = sl[SL_IDX], sl[SL_TRI], sl[SL_RES], scr.planes[w], scr.have[w]
    w0, w1, ox, oy = L_w[0], L_w[1], geo.offs[0, 0], geo.offs[0, 1]
    width, bin_items, orig = geo.width, geo.bin_items, geo.orig
    tw = px1 - px0
    n = 0
    clamped = 0
    for y in range(py0, py1):
        sy = (y * SUBPIXEL + oy) / SUBPIXEL_F
        lrow = (y - py0) * tw - px0
        x = px0
        while x < px1:
            lp = lrow + x
            e0 = et[lp]
            if e0 == 0:
                slot[lp] = -1
                x += 1
                continue
            m = 1
            lim = min(LANES, px1 - x)
            while m < lim and et[lp + m] == e0:
                m += 1
            j = e0 - 1
            f = np.int64(orig[bin_items[j0 + j]])
            if not have[j]:
                bary_plane(geo.clip, geo.faces, f, geo.clipped, width, geo.height, pl, j)
                have[j] = True
            # sample (x + i, y)'s sx is this sx + i exactly (multiples of 1/256, far below 2^52)
            if bary_run(w0, w1, n, pl, j, (x * SUBPIXEL + ox) / SUBPIXEL_F, sy, m):
                for i in range(m):
                    b0, b1, c = _bary_eval(pl, j, ((x + i) * SUBPIXEL + ox) / SUBPIXEL_F, sy)
                    clamped += c
                    w0[n + i] = np.float32(b0)
                    w1[n + i] = np.float32(b1)
            pix = y * width + x
            for i in range(m):
                L_i[n + i] = pix + i
                L_f[n + i] = f
                L_w[2, n + i] = zt[lp + i]
                slot[lp + i] = n + i
            n += m
            x += m
    res[0] = n
    res[1] = clamped
    res[2] = n
