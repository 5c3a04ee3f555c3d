"""Interpolate only the attributes a material uses, for the visible samples only (flat SoA rows).

The tile loop (rasterizer.tiles.loop) calls the block kernels for one block of one material's samples:
per-sample triangle f and barycentrics b0, b1 in, (C, >= m) float32 rows out, one row per
component, so the shading loops read contiguous rows. `interpolate` does the same over a list of
samples of the frame-wide visibility buffer (AOVs, accuracy studies). Optional attributes are
passed as None and their code is compiled out of that specialisation.
"""
from rasterizer.core import env as _env  # noqa: F401

from typing import NamedTuple

import numpy as np
from numba import njit, prange

from rasterizer.core.jit import INTERNAL
from rasterizer.core.limits import SHADE_BLOCK, SUBPIXEL, SUBPIXEL_F

F = np.float32
FASTMATH = {"contract"}      # why not more: see shade.py
SAMPLE_BLOCK = SHADE_BLOCK


@njit(**INTERNAL)
def vertex_rows(m, f, faces, v):
    """v[0..2, k] <- the vertex indices of triangle f[k] (read once per block, not per attribute)."""
    for k in range(m):
        t = f[k]
        v[0, k] = faces[t, 0]
        v[1, k] = faces[t, 1]
        v[2, k] = faces[t, 2]


@njit(fastmath=FASTMATH, **INTERNAL)
def weights_block(m, v, b0s, b1s, affine_w, w0, w1, w2):
    """Interpolation weights (b0, b1, b2 = 1 - b0 - b1) of samples :m (vertex rows v). affine_w:
    clip w per vertex to turn the perspective-correct weights into screen-space (affine) ones,
    the course's shortcut (accuracy knob); None for perspective-correct."""
    for k in range(m):
        b0 = b0s[k]
        b1 = b1s[k]
        b2 = F(1) - b0 - b1
        if affine_w is not None:
            # screen-space weights are proportional to b_i * w_i
            a0 = b0 * affine_w[v[0, k]]
            a1 = b1 * affine_w[v[1, k]]
            a2 = b2 * affine_w[v[2, k]]
            s = a0 + a1 + a2
            if s > F(0) and a0 >= F(0) and a1 >= F(0) and a2 >= F(0):
                b0 = a0 / s
                b1 = a1 / s
                b2 = a2 / s
        w0[k] = b0
        w1[k] = b1
        w2[k] = b2


@njit(fastmath=FASTMATH, **INTERNAL)
def lerp_block(m, v, w0, w1, w2, attr, out):
    """out[c, k] = b0*a[v0, c] + b1*a[v1, c] + b2*a[v2, c] for every component c of attr (V, C)."""
    for c in range(attr.shape[1]):
        for k in range(m):
            out[c, k] = (w0[k] * attr[v[0, k], c] + w1[k] * attr[v[1, k], c]
                         + w2[k] * attr[v[2, k], c])


@njit(fastmath=FASTMATH, **INTERNAL)
def normal_block(m, f, v, w0, w1, w2, nrm, face_nrm, out):
    """Interpolated normals; one that interpolates to (near) zero length is replaced by the
    triangle's face normal."""
    for k in range(m):
        i0 = v[0, k]
        i1 = v[1, k]
        i2 = v[2, k]
        b0 = w0[k]
        b1 = w1[k]
        b2 = w2[k]
        nx = b0 * nrm[i0, 0] + b1 * nrm[i1, 0] + b2 * nrm[i2, 0]
        ny = b0 * nrm[i0, 1] + b1 * nrm[i1, 1] + b2 * nrm[i2, 1]
        nz = b0 * nrm[i0, 2] + b1 * nrm[i1, 2] + b2 * nrm[i2, 2]
        if nx * nx + ny * ny + nz * nz < F(1e-12):
            t = f[k]
            nx = face_nrm[t, 0]
            ny = face_nrm[t, 1]
            nz = face_nrm[t, 2]
        out[0, k] = nx
        out[1, k] = ny
        out[2, k] = nz


@njit(fastmath=FASTMATH, **INTERNAL)
def tangent_block(m, v, w0, w1, w2, tan, out):
    """tan (V,4): tangent xyz interpolated + handedness (the sign of the provoking vertex)."""
    for c in range(3):
        for k in range(m):
            out[c, k] = (w0[k] * tan[v[0, k], c] + w1[k] * tan[v[1, k], c]
                         + w2[k] * tan[v[2, k], c])
    for k in range(m):
        out[3, k] = F(1) if tan[v[0, k], 3] >= F(0) else F(-1)


class VisSamples(NamedTuple):
    """Samples of a frame-wide visibility buffer: their indices into it and its rows."""
    idx: np.ndarray       # (n,) int64 the samples' indices
    tri_id: np.ndarray    # (S,) int32 triangle + 1 per sample (0: none)
    b0: np.ndarray        # (S,) float32 perspective-correct barycentrics b0, b1
    b1: np.ndarray


class AttrRows(NamedTuple):
    """interpolate's outputs, (C, >= n) float32 rows, one per component (only the requested
    attributes' rows are written; the others may be empty placeholders)."""
    pos: np.ndarray       # (3, n)
    nrm: np.ndarray       # (3, n)
    uv: np.ndarray        # (2, n)
    col: np.ndarray       # (3, n)
    tan: np.ndarray       # (4, n) tangent xyz + handedness
    uvlen: np.ndarray     # (2, n)


@njit(parallel=True, cache=True, fastmath=FASTMATH, error_model="numpy")
def interpolate(vis, faces, affine_w, face_nrm, pos, nrm, uv, col, tan, uvlen, out):
    """attr(sample) = b0*a[v0] + b1*a[v1] + b2*a[v2] for each requested attribute (given, not
    None) of the samples vis (VisSamples) -> its rows of out (AttrRows).

    affine_w: clip w per vertex to turn the perspective-correct weights into screen-space (affine)
    ones, the course's shortcut (accuracy knob); None for perspective-correct.
    A normal that interpolates to (near) zero length is replaced by the triangle's face normal.
    tan (V,4): tangent xyz + handedness (the sign of the provoking vertex is kept); uvlen (V,2):
    |dP/du|, |dP/dv| for physically scaled bump mapping.
    """
    idx, tri_id, vb0, vb1 = vis
    out_pos, out_nrm, out_uv, out_col, out_tan, out_uvlen = out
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


@njit(_nrt=False, cache=True, error_model="numpy")
def uv_derivatives_block(m, f, idx, faces, clip, uv, offs, width, height, out):
    """Analytic screen-space derivatives of the perspective-correct uv at samples :m (triangle
    f[k], frame sample index idx[k] = (y * W + x) * S + s).

    With a_i(px, py) the 2D homogeneous edge functions (affine in NDC px, py) and b_i = a_i / sum(a):
    db_i/dpx = (da_i/dpx - b_i * sum_j da_j/dpx) / sum(a); then d(uv)/dx = sum uv_i db_i/dpx * 2/W and
    d(uv)/dy = sum uv_i db_i/dpy * (-2/H). out rows: du/dx, dv/dx, du/dy, dv/dy (in uv units per pixel).
    """
    S = offs.shape[0]
    for k in range(m):
        i = idx[k]
        s = i % S
        p = i // S
        x = p % width
        y = p // width
        sx = (x * SUBPIXEL + offs[s, 0]) / SUBPIXEL_F
        sy = (y * SUBPIXEL + offs[s, 1]) / SUBPIXEL_F
        px = 2.0 * sx / width - 1.0
        py = 1.0 - 2.0 * sy / height
        t = f[k]
        ia = faces[t, 0]
        ib = faces[t, 1]
        ic = faces[t, 2]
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


def uv_derivatives(idx, tri_id, faces, clip, uv, offs, width, height, out):
    """uv_derivatives_block over listed samples of a visibility buffer, from Python (tests)."""
    idx = np.ascontiguousarray(idx, dtype=np.int64)
    f = (np.asarray(tri_id).reshape(-1)[idx] - 1).astype(np.int64)
    n = idx.shape[0]
    res = np.zeros((4, max(n, 1)), F)
    uv_derivatives_block(n, f, idx, np.ascontiguousarray(faces, dtype=np.int32),
                         np.ascontiguousarray(clip, dtype=F), np.ascontiguousarray(uv, dtype=F),
                         offs, width, height, res)
    out[:, :n] = res[:, :n]
