"""Soft shadows of rectangle area lights (rasterizer.tiles.area_light's soft variants): the lit
shares of the diffuse and specular terms from the light's n x n shadow maps, for a whole block of
samples at once (soft_pass), and the block scratch helpers both modules use.

Every result depends only on its own sample's inputs, so the image is the same for any thread
count and tile size.
"""
from rasterizer.core import env as _env  # noqa: F401

import math

import numpy as np
from numba import njit

from rasterizer.core.jit import INTERNAL
from rasterizer.core.limits import (LX_AREA_MAPS, LX_AX, LX_AZ, LX_BIAS, LX_BX, LX_BZ, LX_DX,
                                    LX_DY, LX_DZ, LX_PX, LX_PY, LX_PZ, LX_SHADOW, LX_SLOPE,
                                    LX_TWO_SIDED, SM_DEPTH, SM_OFFSET, SM_RES, SM_TEXEL_A,
                                    SM_TEXEL_B)
from rasterizer.tiles.shade import bias_ref, pcf_bilinear

F = np.float32
FASTMATH = {"contract"}      # why not more: see shade.py
AREA_ROWS = 48               # float32 rows of the area lights' block scratch (ab)


@njit(fastmath=FASTMATH, inline="always", **INTERNAL)
def light_frame(L):
    """Area light row L's centre c, unit normal n_L and half-axes w, h, float64."""
    return (np.float64(L[LX_PX]), np.float64(L[LX_PY]), np.float64(L[LX_PZ]),
            np.float64(L[LX_DX]), np.float64(L[LX_DY]), np.float64(L[LX_DZ]),
            np.float64(L[LX_AX]), np.float64(L[LX_AX + 1]), np.float64(L[LX_AZ]),
            np.float64(L[LX_BX]), np.float64(L[LX_BX + 1]), np.float64(L[LX_BZ]))


@njit(fastmath=FASTMATH, inline="always", **INTERNAL)
def f64_row(blk, r):
    """Row r of float64s (the float32 rows 2r, 2r + 1) of the (12, >= m) block scratch blk."""
    return blk[2 * r:2 * r + 2].reshape(2 * blk.shape[1]).view(np.float64)


@njit(fastmath=FASTMATH, inline="always", **INTERNAL)
def _unit_nv(k, pos, nrm, ex, ey, ez):
    """Sample k's float64 position, unit normal (whether usable: |n|² > 1e-30) and unit view
    direction (0 at the eye), as shade_area's loop computes them."""
    px, py, pz = np.float64(pos[0, k]), np.float64(pos[1, k]), np.float64(pos[2, k])
    nx, ny, nz = np.float64(nrm[0, k]), np.float64(nrm[1, k]), np.float64(nrm[2, k])
    n2 = nx * nx + ny * ny + nz * nz
    usable = n2 > 1e-30
    ni = 1.0 / math.sqrt(n2 if usable else 1.0)
    vx, vy, vz = ex - px, ey - py, ez - pz
    vl = math.sqrt(vx * vx + vy * vy + vz * vz)
    vok = vl > 1e-30
    vi = 1.0 / (vl if vok else 1.0)
    vi = vi if vok else 0.0
    return (px, py, pz, nx * ni, ny * ni, nz * ni, usable, vx * vi, vy * vi, vz * vi)


_bias_ref = njit(fastmath=FASTMATH, inline="always", **INTERNAL)(bias_ref.py_func)


@njit(fastmath=FASTMATH, **INTERNAL)
def _sample_frames(m, pos, nrm, eye, L, ab):
    """soft_pass's per-sample inputs that no cell changes (_unit_nv's unit normal and view
    direction, whether the sample is behind the light) -> ab's float64 rows 16-22 (one branch-
    free loop, so that each cell's loop does not repeat their square roots and divisions)."""
    NX, NY, NZ, VX, VY, VZ, BH = (f64_row(ab, 16), f64_row(ab, 17), f64_row(ab, 18),
                                  f64_row(ab, 19), f64_row(ab, 20), f64_row(ab, 21),
                                  f64_row(ab, 22))
    cx, cy, cz, lnx, lny, lnz = light_frame(L)[:6]
    ex, ey, ez = eye[0], eye[1], eye[2]
    for k in range(m):
        px, py, pz, nx, ny, nz, _, vx, vy, vz = _unit_nv(k, pos, nrm, ex, ey, ez)
        NX[k], NY[k], NZ[k], VX[k], VY[k], VZ[k] = nx, ny, nz, vx, vy, vz
        BH[k] = 1.0 if (px - cx) * lnx + (py - cy) * lny + (pz - cz) * lnz < 0.0 else 0.0


@njit(fastmath=FASTMATH, **INTERNAL)
def _cell_geometry(m, pos, L, row, su, sv, back, spec, bias0, slope, ab):
    """Cell (su, sv) of soft_pass, the branch-free part (LLVM vectorizes it): per sample the
    direction to the cell's centre, its weights and the map lookup's texel position and
    reference depth -> ab's float64 rows U, V, REF, IN (0: no weight, 1: outside the map, so
    lit; 2: look up), G, NDL, CH; only samples on side `back` (the back side's maps) count."""
    U, V, REF, IN, G, NDL, CH = (f64_row(ab, 0), f64_row(ab, 1), f64_row(ab, 2), f64_row(ab, 3),
                                 f64_row(ab, 4), f64_row(ab, 5), f64_row(ab, 6))
    GX, GY, GZ = f64_row(ab, 13), f64_row(ab, 14), f64_row(ab, 15)
    NX, NY, NZ, VX, VY, VZ, BH = (f64_row(ab, 16), f64_row(ab, 17), f64_row(ab, 18),
                                  f64_row(ab, 19), f64_row(ab, 20), f64_row(ab, 21),
                                  f64_row(ab, 22))
    cx, cy, cz, lnx, lny, lnz, wx, wy, wz, hx, hy, hz = light_frame(L)
    q0, q1, q2, q3, q4, q5, q6, q7 = row[0], row[1], row[2], row[3], row[4], row[5], row[6], row[7]
    q12, q13, q14, q15 = row[12], row[13], row[14], row[15]
    d0, d1, d2, d3 = row[SM_DEPTH], row[SM_DEPTH + 1], row[SM_DEPTH + 2], row[SM_DEPTH + 3]
    ta, tb = row[SM_TEXEL_A], row[SM_TEXEL_B]
    resf = np.float64(np.int64(row[SM_RES]))
    yx, yy, yz = cx + su * wx + sv * hx, cy + su * wy + sv * hy, cz + su * wz + sv * hz
    bk = 1.0 if back else 0.0
    for k in range(m):
        px, py, pz = np.float64(pos[0, k]), np.float64(pos[1, k]), np.float64(pos[2, k])
        nx, ny, nz, vx, vy, vz = NX[k], NY[k], NZ[k], VX[k], VY[k], VZ[k]
        lx = yx - px
        ly = yy - py
        lz = yz - pz
        r2 = lx * lx + ly * ly + lz * lz
        ok = (r2 > 1e-300) & (BH[k] == bk)
        ri = 1.0 / math.sqrt(r2 if ok else 1.0)
        lx, ly, lz = lx * ri, ly * ri, lz * ri
        G[k] = abs(lx * lnx + ly * lny + lz * lnz) * ri * ri
        NDL[k] = nx * lx + ny * ly + nz * lz
        cos_t = abs(GX[k] * lx + GY[k] * ly + GZ[k] * lz)
        cw = q12 * px + q13 * py + q14 * pz + q15
        u = ((q0 * px + q1 * py + q2 * pz + q3) / cw * 0.5 + 0.5) * resf
        v = (0.5 - (q4 * px + q5 * py + q6 * pz + q7) / cw * 0.5) * resf
        inside = (cw > 0.0) & (u >= 0.0) & (u < resf) & (v >= 0.0) & (v < resf)
        U[k], V[k] = u, v
        REF[k] = _bias_ref(cos_t, d0 * px + d1 * py + d2 * pz + d3, ta, tb, bias0, slope)
        IN[k] = (2.0 if inside else 1.0) if ok else 0.0
        if spec:
            hx_, hy_, hz_ = lx + vx, ly + vy, lz + vz
            hl = math.sqrt(hx_ * hx_ + hy_ * hy_ + hz_ * hz_)
            hok = hl > 1e-30
            ch = (nx * hx_ + ny * hy_ + nz * hz_) / (hl if hok else 1.0)
            CH[k] = ch if hok else 0.0


MIXED, LIT, DARK = 0, 1, 2


@njit(fastmath=FASTMATH, **INTERNAL)
def _cell_class(m, row, smap, ab):
    """Whether every lookup of a cell (the samples with IN = 2) is lit (LIT: each of its 2x2
    taps passes, so pcf_bilinear returns exactly 1), dark (DARK: exactly 0) or either (MIXED),
    from the texels that any of them reads: the taps lie in the rectangle of the samples'
    extreme texel positions (floor and clamp are monotone), and the reference depths compare
    against the rectangle's texels as a tap compares them (float32, ref <= texel). A
    rectangle larger than the taps themselves is not scanned (MIXED)."""
    U, V, REF, IN = f64_row(ab, 0), f64_row(ab, 1), f64_row(ab, 2), f64_row(ab, 3)
    umin = vmin = np.inf
    umax = vmax = -np.inf
    rmin = F(np.inf)
    rmax = F(-np.inf)
    count = 0
    for k in range(m):
        if IN[k] == 2.0:
            u, v, r = U[k], V[k], F(REF[k])
            if not r == r:
                return MIXED
            umin, umax, vmin, vmax = min(umin, u), max(umax, u), min(vmin, v), max(vmax, v)
            rmin, rmax = min(rmin, r), max(rmax, r)
            count += 1
    if count == 0:
        return LIT                          # no lookups at all
    res, off = np.int64(row[SM_RES]), np.int64(row[SM_OFFSET])
    i0 = min(max(np.int64(math.floor(umin - 0.5)), 0), res - 1)
    i1 = min(max(np.int64(math.floor(umax - 0.5)) + 1, 0), res - 1)
    j0 = min(max(np.int64(math.floor(vmin - 0.5)), 0), res - 1)
    j1 = min(max(np.int64(math.floor(vmax - 0.5)) + 1, 0), res - 1)
    if (i1 - i0 + 1) * (j1 - j0 + 1) > 4 * count:
        return MIXED
    lit = dark = True
    for j in range(j0, j1 + 1):
        base = off + j * res
        for i in range(i0, i1 + 1):
            t = smap[base + i]
            lit &= rmax <= t
            dark &= rmin > t
        if not (lit or dark):
            return MIXED
    return LIT if lit else DARK


@njit(fastmath=FASTMATH, **INTERNAL)
def _cell_taps(m, row, p, spec, smap, cls, ab):
    """Cell of soft_pass, the scalar part: the map's 2x2 taps (gathers) and the specular
    weight's pow, summed into ab's float64 rows S0, T0, SD, TD, SS, TS."""
    U, V, REF, IN, G, NDL, CH = (f64_row(ab, 0), f64_row(ab, 1), f64_row(ab, 2), f64_row(ab, 3),
                                 f64_row(ab, 4), f64_row(ab, 5), f64_row(ab, 6))
    S0, T0, SD, TD, SS, TS = (f64_row(ab, 7), f64_row(ab, 8), f64_row(ab, 9), f64_row(ab, 10),
                              f64_row(ab, 11), f64_row(ab, 12))
    res, off = np.int64(row[SM_RES]), np.int64(row[SM_OFFSET])
    for k in range(m):
        if IN[k] == 0.0:
            continue
        vis = 1.0
        if IN[k] == 2.0:
            if cls == MIXED:
                vis = np.float64(pcf_bilinear(U[k], V[k], res, off, F(REF[k]), smap))
            else:
                vis = 1.0 if cls == LIT else 0.0
        g = G[k]
        ndl = NDL[k]
        S0[k] += g * vis
        T0[k] += g
        if ndl > 0.0:
            SD[k] += ndl * g * vis
            TD[k] += ndl * g
            if spec:
                ws = math.pow(max(CH[k], 0.0), p) * g
                SS[k] += ws * vis
                TS[k] += ws


@njit(fastmath=FASTMATH, **INTERNAL)
def soft_pass(m, pos, nrm, f, face_normals, eye, p, spec, L, smap, sinfo, ab):
    """The (diffuse, specular) lit shares in [0, 1] of samples :m under area light row L ->
    float32 values in ab's float64 rows 7 and 8 (ab: (AREA_ROWS, >= m) float32 scratch; f: each
    sample's triangle, face_normals[f] its geometric normal; p the shininess). The n x n maps
    of L (rendered from the centres y_i of an n x n grid of cells of the rectangle, looking
    along its normal; the back side's n x n follow for a two-sided light, used by the points
    behind it) are each looked up with the bilinear 2x2 filter and averaged with the weights of
    the integrands the unshadowed terms integrate,
        w_i = max(0, n·l_i) |n_L·l_i| / r_i²  (diffuse),  max(0, n·h_i)^p [n·l_i > 0] |n_L·l_i| / r_i²
    (specular; without spec: the diffuse share), l_i = (y_i - x)/r_i, h_i = normalize(l_i + v).
    So the shadowed term is the exact unshadowed one times the share of its integrand the maps
    see lit (a ratio estimator; its error is the accuracy study's). A point no cell reaches
    (every weight 0) takes the share weighted by |n_L·l_i| / r_i² alone. Cell by cell over the
    block: a vectorized loop for the geometry, a scalar one for the taps, whose gathers are
    skipped where _cell_class finds every lookup of the cell lit or every one dark (the 2x2
    filter's exact 1 or 0); each sample sums its cells in the order a per-sample loop would."""
    S0, T0, SD, TD, SS, TS = (f64_row(ab, 7), f64_row(ab, 8), f64_row(ab, 9), f64_row(ab, 10),
                              f64_row(ab, 11), f64_row(ab, 12))
    GX, GY, GZ = f64_row(ab, 13), f64_row(ab, 14), f64_row(ab, 15)
    for k in range(m):
        g = f[k]
        GX[k], GY[k], GZ[k] = face_normals[g, 0], face_normals[g, 1], face_normals[g, 2]
        S0[k] = T0[k] = SD[k] = TD[k] = SS[k] = TS[k] = 0.0
    _sample_frames(m, pos, nrm, eye, L, ab)
    n = np.int64(L[LX_AREA_MAPS])
    bias0 = np.float64(L[LX_BIAS])
    slope = np.float64(L[LX_SLOPE]) * 1.5    # the bilinear filter's reach, 1.5 texels
    inv_n = 1.0 / np.float64(n)
    for side in range(2 if L[LX_TWO_SIDED] != F(0) else 1):
        m0 = np.int64(L[LX_SHADOW]) + side * n * n
        for a in range(n):
            su = (2.0 * a + 1.0) * inv_n - 1.0
            for b in range(n):
                sv = (2.0 * b + 1.0) * inv_n - 1.0
                row = sinfo[m0 + a * n + b]
                _cell_geometry(m, pos, L, row, su, sv, side == 1, spec, bias0, slope, ab)
                _cell_taps(m, row, p, spec, smap, _cell_class(m, row, smap, ab), ab)
    for k in range(m):
        sd, td, s0, t0, ss, ts = SD[k], TD[k], S0[k], T0[k], SS[k], TS[k]
        vd = sd / td if td > 0.0 else (s0 / t0 if t0 > 0.0 else 1.0)
        vs = ss / ts if ts > 0.0 else vd
        S0[k] = np.float64(F(vd))
        T0[k] = np.float64(F(vs))
