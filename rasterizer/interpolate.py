"""Interpolate only the attributes a material uses, for the visible samples only (flat SoA batches).

compact_visible lists the covered samples per material (one per pixel and triangle with
per-pixel shading), tile by tile, skipping tiles that are empty. Input of the other kernels: the
flat visibility buffer and such a list of sample indices. Output: (C, n) float32 arrays, one
row per component, so the shading loops read contiguous rows. Optional attributes are passed as
None and their code is compiled out of that specialisation.
"""
from . import _env  # noqa: F401

import numpy as np
from numba import njit, prange

from .limits import SHADE_BLOCK, SUBPIXEL, SUBPIXEL_F

F = np.float32
FASTMATH = {"contract"}      # why not more: see shade.py
SAMPLE_BLOCK = SHADE_BLOCK


@njit(cache=True, error_model="numpy")
def _first_of_triangle(tri_id, i, spp):
    # True when sample i is the first sample of its pixel covered by its triangle
    t = tri_id[i]
    for j in range(i - i % spp, i):
        if tri_id[j] == t:
            return False
    return True


@njit(parallel=True, cache=True, error_model="numpy")
def compact_visible(tri_id, tri_mat, nmat, color, bg, pixel_spp, spp, tile, tiles_x, width,
                    height, covered, color_clean, out):
    """Counting sort of covered sample indices by material, tile by tile:
    -> (indices int64, offsets (nmat+1)). The same pass writes the background colour into the
    empty samples of `color` (flat RGB). covered[t] (from the raster stage) lets empty tiles skip
    the scan; color_clean[t] = 1 marks tiles whose colour already is all background, which are
    then not touched at all. pixel_spp > 1 selects per-pixel shading (MSAA): only the first
    sample of each triangle in a pixel is listed; resolve_box shares its colour. `out` is the
    caller's reusable index buffer (a fresh 10 MB array per frame costs its page faults every
    frame); the indices returned are a view of it (a new array only if it is too small)."""
    ntiles = covered.shape[0]
    counts = np.zeros((ntiles, nmat), np.int64)
    for t in prange(ntiles):
        if covered[t] == 0:
            continue
        if nmat == 1 and pixel_spp == 1:
            counts[t, 0] = covered[t]         # one material, every covered sample: known
            continue
        px0 = (t % tiles_x) * tile
        py0 = (t // tiles_x) * tile
        px1 = min(px0 + tile, width)
        py1 = min(py0 + tile, height)
        for y in range(py0, py1):
            for i in range((y * width + px0) * spp, (y * width + px1) * spp):
                tt = tri_id[i]
                if tt > 0 and (pixel_spp == 1 or _first_of_triangle(tri_id, i, pixel_spp)):
                    counts[t, tri_mat[tt - 1]] += 1
    starts = np.empty((ntiles, nmat), np.int64)
    offsets = np.zeros(nmat + 1, np.int64)
    total = 0
    for m in range(nmat):
        offsets[m] = total
        for t in range(ntiles):
            starts[t, m] = total
            total += counts[t, m]
    offsets[nmat] = total
    if out.shape[0] < total:
        out = np.empty(total, np.int64)
    for t in prange(ntiles):
        if covered[t] == 0 and color_clean[t]:
            continue
        px0 = (t % tiles_x) * tile
        py0 = (t // tiles_x) * tile
        px1 = min(px0 + tile, width)
        py1 = min(py0 + tile, height)
        cur = starts[t].copy()
        for y in range(py0, py1):
            for i in range((y * width + px0) * spp, (y * width + px1) * spp):
                tt = tri_id[i]
                if tt > 0:
                    if pixel_spp == 1 or _first_of_triangle(tri_id, i, pixel_spp):
                        m = tri_mat[tt - 1]
                        out[cur[m]] = i
                        cur[m] += 1
                else:
                    color[3 * i] = bg[0]
                    color[3 * i + 1] = bg[1]
                    color[3 * i + 2] = bg[2]
        color_clean[t] = 1 if covered[t] == 0 else 0
    return out[:total], offsets


@njit(parallel=True, cache=True, fastmath=FASTMATH, error_model="numpy")
def interpolate(idx, tri_id, vb0, vb1, faces, affine_w, face_nrm, pos, nrm, uv, col, tan, uvlen,
                out_pos, out_nrm, out_uv, out_col, out_tan, out_uvlen):
    """attr(sample) = b0*a[v0] + b1*a[v1] + b2*a[v2] for each requested attribute.

    affine_w: clip w per vertex to turn the perspective-correct weights into screen-space (affine)
    ones, the course's shortcut (accuracy knob); None for perspective-correct.
    A normal that interpolates to (near) zero length is replaced by the triangle's face normal.
    tan (V,4): tangent xyz + handedness (the sign of the provoking vertex is kept); uvlen (V,2):
    |dP/du|, |dP/dv| for physically scaled bump mapping.
    """
    n = idx.shape[0]
    # fixed blocks of samples, not prange's per-thread chunks (see shade.SHADE_BLOCK)
    for blk in prange((n + SAMPLE_BLOCK - 1) // SAMPLE_BLOCK):
        for k in range(blk * SAMPLE_BLOCK, min(n, (blk + 1) * SAMPLE_BLOCK)):
            i = idx[k]
            f = tri_id[i] - 1
            i0 = faces[f, 0]
            i1 = faces[f, 1]
            i2 = faces[f, 2]
            b0 = vb0[i]
            b1 = vb1[i]
            b2 = F(1) - b0 - b1
            if affine_w is not None:
                # screen-space weights are proportional to b_i * w_i
                a0 = b0 * affine_w[i0]
                a1 = b1 * affine_w[i1]
                a2 = b2 * affine_w[i2]
                s = a0 + a1 + a2
                if s > F(0) and a0 >= F(0) and a1 >= F(0) and a2 >= F(0):
                    b0 = a0 / s
                    b1 = a1 / s
                    b2 = a2 / s
            if pos is not None:
                for c in range(3):
                    out_pos[c, k] = b0 * pos[i0, c] + b1 * pos[i1, c] + b2 * pos[i2, c]
            if nrm is not None:
                nx = b0 * nrm[i0, 0] + b1 * nrm[i1, 0] + b2 * nrm[i2, 0]
                ny = b0 * nrm[i0, 1] + b1 * nrm[i1, 1] + b2 * nrm[i2, 1]
                nz = b0 * nrm[i0, 2] + b1 * nrm[i1, 2] + b2 * nrm[i2, 2]
                if nx * nx + ny * ny + nz * nz < F(1e-12):
                    nx = face_nrm[f, 0]
                    ny = face_nrm[f, 1]
                    nz = face_nrm[f, 2]
                out_nrm[0, k] = nx
                out_nrm[1, k] = ny
                out_nrm[2, k] = nz
            if uv is not None:
                for c in range(2):
                    out_uv[c, k] = b0 * uv[i0, c] + b1 * uv[i1, c] + b2 * uv[i2, c]
            if col is not None:
                for c in range(3):
                    out_col[c, k] = b0 * col[i0, c] + b1 * col[i1, c] + b2 * col[i2, c]
            if tan is not None:
                for c in range(3):
                    out_tan[c, k] = b0 * tan[i0, c] + b1 * tan[i1, c] + b2 * tan[i2, c]
                out_tan[3, k] = F(1) if tan[i0, 3] >= F(0) else F(-1)
            if uvlen is not None:
                for c in range(2):
                    out_uvlen[c, k] = b0 * uvlen[i0, c] + b1 * uvlen[i1, c] + b2 * uvlen[i2, c]


@njit(parallel=True, cache=True, error_model="numpy")
def uv_derivatives(idx, tri_id, faces, clip, uv, offs, width, height, out):
    """Analytic screen-space derivatives of the perspective-correct uv at each sample.

    With a_i(px, py) the 2D homogeneous edge functions (affine in NDC px, py) and b_i = a_i / sum(a):
    db_i/dpx = (da_i/dpx - b_i * sum_j da_j/dpx) / sum(a); then d(uv)/dx = sum uv_i db_i/dpx * 2/W and
    d(uv)/dy = sum uv_i db_i/dpy * (-2/H). out rows: du/dx, dv/dx, du/dy, dv/dy (in uv units per pixel).
    """
    S = offs.shape[0]
    for k in prange(idx.shape[0]):
        i = idx[k]
        s = i % S
        p = i // S
        x = p % width
        y = p // width
        sx = (x * SUBPIXEL + offs[s, 0]) / SUBPIXEL_F
        sy = (y * SUBPIXEL + offs[s, 1]) / SUBPIXEL_F
        px = 2.0 * sx / width - 1.0
        py = 1.0 - 2.0 * sy / height
        f = tri_id[i] - 1
        ia = faces[f, 0]
        ib = faces[f, 1]
        ic = faces[f, 2]
        xa, ya, wa = np.float64(clip[ia, 0]), np.float64(clip[ia, 1]), np.float64(clip[ia, 3])
        xb, yb, wb = np.float64(clip[ib, 0]), np.float64(clip[ib, 1]), np.float64(clip[ib, 3])
        xc, yc, wc = np.float64(clip[ic, 0]), np.float64(clip[ic, 1]), np.float64(clip[ic, 3])
        ua, va = xa - px * wa, ya - py * wa
        ub, vb = xb - px * wb, yb - py * wb
        uc, vc = xc - px * wc, yc - py * wc
        a0 = ub * vc - vb * uc
        a1 = uc * va - vc * ua
        a2 = ua * vb - va * ub
        sm = a0 + a1 + a2
        # d/dpx: du_i/dpx = -w_i, dv_i/dpx = 0 ; d/dpy: du_i/dpy = 0, dv_i/dpy = -w_i
        dx0 = -wb * vc + vb * wc
        dx1 = -wc * va + vc * wa
        dx2 = -wa * vb + va * wb
        dy0 = -ub * wc + wb * uc
        dy1 = -uc * wa + wc * ua
        dy2 = -ua * wb + wa * ub
        if sm == 0.0 or not np.isfinite(sm):
            for c in range(4):
                out[c, k] = F(0)
            continue
        b0 = a0 / sm
        b1 = a1 / sm
        b2 = a2 / sm
        sdx = dx0 + dx1 + dx2
        sdy = dy0 + dy1 + dy2
        kx = 2.0 / width / sm
        ky = -2.0 / height / sm
        db0x = (dx0 - b0 * sdx) * kx
        db1x = (dx1 - b1 * sdx) * kx
        db2x = (dx2 - b2 * sdx) * kx
        db0y = (dy0 - b0 * sdy) * ky
        db1y = (dy1 - b1 * sdy) * ky
        db2y = (dy2 - b2 * sdy) * ky
        for c in range(2):
            ta = np.float64(uv[ia, c])
            tb = np.float64(uv[ib, c])
            tc = np.float64(uv[ic, c])
            out[c, k] = F(ta * db0x + tb * db1x + tc * db2x)
            out[2 + c, k] = F(ta * db0y + tb * db1y + tc * db2y)
