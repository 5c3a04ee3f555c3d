"""Coverage + depth of one tile (called by the tile loop, rasterizer.tiles) and barycentric planes.

For every binned entry of the tile, raster_tile walks the entry's bbox inside the tile, evaluates
the three int64 edge equations per sample (incrementally along the row) and depth-tests covered
samples with a strict `<`, so on equal depth the earlier (lower index) triangle keeps the sample.
Depth and the winner's bin position live in tile-local buffers (tile-major: ((y - py0) * tw +
x - px0) * S + s). Perspective-correct barycentrics of a winner come from its unclipped triangle
(_bary_plane, _bary_eval), evaluated by the tile loop for the samples it shades.
"""
from . import _env  # noqa: F401

import numpy as np
from numba import njit

from .jit import INTERNAL
from .limits import SUBPIXEL, SUBPIXEL_F

ZMAX = np.float32(np.finfo(np.float32).max)


@njit(**INTERNAL)
def _bary_plane(clip, faces, f, width, height, pl, r):
    # 2D homogeneous edge functions of the original triangle: with u_i = x_i - px*w_i and
    # v_i = y_i - py*w_i at the NDC sample position (px, py), a0 = u1*v2 - v1*u2 (and cyclic) is
    # affine in (px, py); b_i = a_i / sum(a) is already perspective-correct (no 1/w divide).
    # pl[r] <- a_i = pl[r,3i] + pl[r,3i+1]*sx + pl[r,3i+2]*sy in pixel coordinates.
    # float32 inputs make every product below exact in float64; each coefficient rounds once.
    ax = 2.0 / width
    ay = -2.0 / height
    i0 = faces[f, 0]
    i1 = faces[f, 1]
    i2 = faces[f, 2]
    x0 = np.float64(clip[i0, 0])
    y0 = np.float64(clip[i0, 1])
    w0 = np.float64(clip[i0, 3])
    x1 = np.float64(clip[i1, 0])
    y1 = np.float64(clip[i1, 1])
    w1 = np.float64(clip[i1, 3])
    x2 = np.float64(clip[i2, 0])
    y2 = np.float64(clip[i2, 1])
    w2 = np.float64(clip[i2, 3])
    # constants as np.int64: a bare 0/3/6 would compile one Literal[int] variant per value
    _plane_row(pl, r, np.int64(0), x1, y1, w1, x2, y2, w2, ax, ay)
    _plane_row(pl, r, np.int64(3), x2, y2, w2, x0, y0, w0, ax, ay)
    _plane_row(pl, r, np.int64(6), x0, y0, w0, x1, y1, w1, ax, ay)


@njit(**INTERNAL)
def _plane_row(pl, r, c, xj, yj, wj, xk, yk, wk, ax, ay):
    K = xj * yk - yj * xk
    P = yj * wk - wj * yk              # d a / d px
    Q = wj * xk - xj * wk              # d a / d py
    pl[r, c] = K - P + Q               # px = ax*sx - 1, py = ay*sy + 1
    pl[r, c + 1] = P * ax
    pl[r, c + 2] = Q * ay


@njit(**INTERNAL)
def _bary_eval(pl, r, sx, sy):
    """-> (b0, b1, clamped) of plane row r at pixel-space sample (sx, sy)."""
    a0 = pl[r, 0] + pl[r, 1] * sx + pl[r, 2] * sy
    a1 = pl[r, 3] + pl[r, 4] * sx + pl[r, 5] * sy
    a2 = pl[r, 6] + pl[r, 7] * sx + pl[r, 8] * sy
    s = a0 + a1 + a2
    clamped = 0
    if s != 0.0 and np.isfinite(s):
        inv = 1.0 / s
        b0 = a0 * inv
        b1 = a1 * inv
        b2 = a2 * inv
    else:
        b0 = 1.0 / 3.0
        b1 = 1.0 / 3.0
        b2 = 1.0 / 3.0
        clamped = 1
    # last defence: samples of the snapped triangle may sit a fraction of a sub-pixel outside the
    # exact one; clamp and renormalise (counted, tests check it stays rare)
    if b0 < 0.0 or b1 < 0.0 or b2 < 0.0 or b0 > 1.0 or b1 > 1.0 or b2 > 1.0:
        clamped = 1
        b0 = min(max(b0, 0.0), 1.0)
        b1 = min(max(b1, 0.0), 1.0)
        b2 = min(max(b2, 0.0), 1.0)
        t = b0 + b1 + b2
        b0 /= t
        b1 /= t
    return b0, b1, clamped


@njit(**INTERNAL)
def _inside_float(fv, e, px, py):
    inside = True
    for k in range(3):
        k2 = (k + 1) % 3
        ax = fv[e, 2 * k]
        ay = fv[e, 2 * k + 1]
        bx = fv[e, 2 * k2]
        by = fv[e, 2 * k2 + 1]
        if (bx - ax) * (py - ay) - (by - ay) * (px - ax) < np.float32(0):
            inside = False
    return inside


@njit(**INTERNAL)
def raster_tile(px0, py0, px1, py1, j0, j1, bin_items, edges, bbox, zplane, offs, fverts, zt, et,
                so):
    """Coverage and depth of bin entries j0..j1-1 (bin_items) over the pixels [px0, px1) x
    [py0, py1): zt <- nearest depth key per tile sample (ZMAX where empty), et <- bin position
    j - j0 + 1 of its winner (0 where empty). fverts is None for the exact int64 path; (E,6)
    float32 window coordinates select the accuracy-ladder variant with float32 edge functions
    and no tie rule (cracks/double hits). so: (3, >= S) int64 scratch. At one sample per pixel
    with exact coverage, each row is walked as one span (the general per-sample loop is skipped)."""
    S = offs.shape[0]
    tw = px1 - px0
    n_local = tw * (py1 - py0) * S
    for i in range(n_local):
        zt[i] = ZMAX
        et[i] = 0
    span = S == 1 and fverts is None
    for j in range(j0, j1):
        e = bin_items[j]
        jl = np.int32(j - j0 + 1)       # et holds the bin position: planes are per entry
        A0 = edges[e, 0]
        B0 = edges[e, 1]
        C0 = edges[e, 2]
        A1 = edges[e, 3]
        B1 = edges[e, 4]
        C1 = edges[e, 5]
        A2 = edges[e, 6]
        B2 = edges[e, 7]
        C2 = edges[e, 8]
        for s in range(S):
            so[0, s] = A0 * offs[s, 0] + B0 * offs[s, 1]
            so[1, s] = A1 * offs[s, 0] + B1 * offs[s, 1]
            so[2, s] = A2 * offs[s, 0] + B2 * offs[s, 1]
        k0 = zplane[e, 0]
        dzdx = zplane[e, 1]
        dzdy = zplane[e, 2]
        X0 = np.int64(zplane[e, 3])
        Y0 = np.int64(zplane[e, 4])
        x0 = max(np.int64(bbox[e, 0]), px0)
        y0 = max(np.int64(bbox[e, 1]), py0)
        x1 = min(np.int64(bbox[e, 2]), px1 - 1)
        y1 = min(np.int64(bbox[e, 3]), py1 - 1)
        if span:
            # one sample per pixel: the covered part of a row is one span (convexity), so the
            # walk stops at the first outside pixel after the span
            ox = offs[0, 0]
            oy = offs[0, 1]
            for y in range(y0, y1 + 1):
                SY = y * SUBPIXEL + oy
                SX = x0 * SUBPIXEL + ox
                r0 = A0 * SX + B0 * SY + C0
                r1 = A1 * SX + B1 * SY + C1
                r2 = A2 * SX + B2 * SY + C2
                lp = (y - py0) * tw - px0
                dy = np.float64(SY - Y0) / SUBPIXEL_F
                entered = False
                for x in range(x0, x1 + 1):
                    if (r0 | r1 | r2) >= 0:
                        entered = True
                        dx = np.float64(x * SUBPIXEL + ox - X0) / SUBPIXEL_F
                        z = np.float32(k0 + dzdx * dx + dzdy * dy)
                        if z < zt[lp + x]:
                            zt[lp + x] = z
                            et[lp + x] = jl
                    elif entered:
                        break
                    r0 += A0 * SUBPIXEL
                    r1 += A1 * SUBPIXEL
                    r2 += A2 * SUBPIXEL
        else:
            for y in range(y0, y1 + 1):
                SYb = y * SUBPIXEL
                r0 = A0 * (x0 * SUBPIXEL) + B0 * SYb + C0
                r1 = A1 * (x0 * SUBPIXEL) + B1 * SYb + C1
                r2 = A2 * (x0 * SUBPIXEL) + B2 * SYb + C2
                row = ((y - py0) * tw - px0) * S
                for x in range(x0, x1 + 1):
                    pix = row + x * S
                    for s in range(S):
                        w0 = r0 + so[0, s]
                        w1 = r1 + so[1, s]
                        w2 = r2 + so[2, s]
                        if fverts is None:
                            inside = (w0 | w1 | w2) >= 0
                        else:
                            inside = _inside_float(fverts, e, np.float32(x + offs[s, 0] / SUBPIXEL_F),
                                                   np.float32(y + offs[s, 1] / SUBPIXEL_F))
                        if inside:
                            dx = np.float64(x * SUBPIXEL + offs[s, 0] - X0) / SUBPIXEL_F
                            dy = np.float64(SYb + offs[s, 1] - Y0) / SUBPIXEL_F
                            z = np.float32(k0 + dzdx * dx + dzdy * dy)
                            if z < zt[pix + s]:
                                zt[pix + s] = z
                                et[pix + s] = jl
                    r0 += A0 * SUBPIXEL
                    r1 += A1 * SUBPIXEL
                    r2 += A2 * SUBPIXEL
