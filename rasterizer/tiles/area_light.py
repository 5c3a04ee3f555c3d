"""Blinn-Phong under rectangle area lights: the exact clipped polygon integral for the diffuse
term, linearly transformed cosines (Heitz et al. 2016) for the specular one; soft shadows
(their lit shares) in rasterizer.tiles.area_soft.

An area light (rasterizer.scene.lights.AreaLight) is a rectangle of uniform radiance L with corners p_i,
emitting on its normal's side (both with two_sided). At a shading point x with unit normal n
and view direction v, with a_i = p_i - x (counter-clockwise seen from the emitting side):

    diffuse   kd·L·∫_P max(0, n·l) dl = kd·L·|½ Σ_i θ_i (n·ĝ_i)|     (Lambert's formula)
              over the polygon clipped to the horizon n·l >= 0, θ_i = atan2(|a_i×a_j|, a_i·a_j)
              the angle of edge i→j seen from x and ĝ_i = (a_i×a_j)/|a_i×a_j|;
    specular  ks·L·∫_P max(0, n·h)^p dl ≈ ks·L·norm·|(1/2π) Σ_i θ'_i ĝ'_i,z| of the polygon
              M⁻¹·(a_i in the frame t1, t2, n; t1 along v's tangential part), clipped to z >= 0:
              the lobe fitted by a linearly transformed cosine, (M⁻¹, norm) bilinearly
              interpolated in the table of rasterizer.prepare.ltc_fit (θv = angle(n, v), log(1 + p);
              norm in log space). The shininess range of the table is 0..1e4 (higher: 1e4).

Clipping streams over the edges (an edge that crosses the horizon ends at its crossing; the
exit and entry crossings are joined by a horizon edge), so no polygon is stored. A point on the
light's plane, or behind a one-sided light, gets nothing; a zero-area light adds exactly 0
(skipped: its four equal corners, transformed, can differ by an ulp). The
polygon arithmetic is float64: far away (the point-light limit, a 1e-6-area light) the edges
subtend ~1e-6 rad, where float32 cross products lose most digits. Seen from r ≫ √A the diffuse
term tends to that of a point light of intensity L·A·cos θ_l (tests/test_area_light.py).
The float64 twin (rasterizer.prepare.area_lights.area_terms) serves the float64 oracle (reference_shade) and the tests; the
converged Monte Carlo reference is accuracy.area.

Every result depends only on its own sample's inputs, so the image is the same for any thread
count and tile size.
"""
from rasterizer.core import env as _env  # noqa: F401

import math

import numpy as np
from numba import njit

from rasterizer.core import stages as st
from rasterizer.core.jit import INTERNAL
from rasterizer.core.limits import LX_B, LX_G, LX_R, LX_SHADOW, LX_TWO_SIDED, LX_TYPE
from rasterizer.core.stages import F32, F32_1, F32_2, F64_2, I64, I64_1, NONE
from rasterizer.tiles.area_soft import AREA_ROWS, _unit_nv, f64_row, light_frame, soft_pass  # noqa: F401
from rasterizer.prepare.area_lights import LTC, NP_, NT, P_MAX, THETA_MAX  # noqa: F401
from rasterizer.scene.lights import LIGHT_AREA

F = np.float32
FASTMATH = {"contract"}      # why not more: see shade.py
INV_2PI = 1.0 / (2.0 * math.pi)


@njit(fastmath=FASTMATH, **INTERNAL)
def _edge(ax, ay, az, bx, by, bz, nx, ny, nz):
    """θ·(n·ĝ) of edge a→b seen from the origin (0 for a degenerate edge)."""
    cx = ay * bz - az * by
    cy = az * bx - ax * bz
    cz = ax * by - ay * bx
    s = math.sqrt(cx * cx + cy * cy + cz * cz)
    if not s > 0.0:
        return 0.0
    return math.atan2(s, ax * bx + ay * by + az * bz) * (cx * nx + cy * ny + cz * nz) / s


@njit(fastmath=FASTMATH, inline="always", **INTERNAL)
def atan2_pos(s, c):
    """atan2(s, c) in [0, π] for s > 0, without a libm call and without branches (selects), so
    that a loop over samples calling it vectorizes: Cephes' atan (reduction to [0, 0.66] or
    around tan(π/4), then t + t·z·P(z)/Q(z), z = t²), relative error ~2e-16; odd in t with
    leading term t, so tiny angles (the point-light limit) keep full relative precision."""
    a = abs(c)
    flip = a < s                          # above π/4: π/2 - atan(a/s)
    x = (a if flip else s) / (s if flip else a)
    big = x > 0.66
    base = 0.7853981633974483 if big else 0.0
    x = (x - 1.0) / (x + 1.0) if big else x
    z = x * x
    p = ((((-8.750608600031904122785e-1 * z - 1.615753718733365076637e1) * z
           - 7.500855792314704667340e1) * z - 1.228866684490136173410e2) * z
         - 6.485021904942025371773e1)
    q = (((((z + 2.485846490142306297962e1) * z + 1.650270098316988542046e2) * z
           + 4.328810604912902668951e2) * z + 4.853903996359136964868e2) * z
         + 1.945506571482613964425e2)
    t = base + (x + x * z * p / q)
    t = 1.5707963267948966 - t if flip else t
    return 3.141592653589793 - t if c < 0.0 else t


@njit(fastmath=FASTMATH, inline="always", **INTERNAL)
def _edge_v(ax, ay, az, bx, by, bz, nx, ny, nz):
    # _edge without branches or calls (atan2_pos), for the vectorized diffuse pass
    cx = ay * bz - az * by
    cy = az * bx - ax * bz
    cz = ax * by - ay * bx
    s2 = cx * cx + cy * cy + cz * cz
    ok = s2 > 0.0
    s = math.sqrt(s2 if ok else 1.0)
    r = atan2_pos(s, ax * bx + ay * by + az * bz) * (cx * nx + cy * ny + cz * nz) / s
    return r if ok else 0.0


@njit(fastmath=FASTMATH, inline="always", **INTERNAL)
def _unclipped(dx, dy, dz, wx, wy, wz, hx, hy, hz, nx, ny, nz):
    """Whether every corner of the quad (relative corners as in shade_area) is above the
    horizon n·a >= 0: the diffuse polygon needs no clipping."""
    # & rather than `and`: short-circuit branches keep LLVM from vectorizing diffuse_pass
    return (((dx - wx - hx) * nx + (dy - wy - hy) * ny + (dz - wz - hz) * nz >= 0.0)
            & ((dx - wx + hx) * nx + (dy - wy + hy) * ny + (dz - wz + hz) * nz >= 0.0)
            & ((dx + wx + hx) * nx + (dy + wy + hy) * ny + (dz + wz + hz) * nz >= 0.0)
            & ((dx + wx - hx) * nx + (dy + wy - hy) * ny + (dz + wz - hz) * nz >= 0.0))


@njit(fastmath=FASTMATH, **INTERNAL)
def diffuse_pass(m, pos, nrm, kd, L, rgb):
    """rgb[:, :m] += the diffuse term of area light row L for the samples that need no
    clipping (in front of the light, a usable normal, every corner above the horizon): the
    same arithmetic as shade_area's (so the same values), as one branch-free loop LLVM
    vectorizes (libm's atan2 per edge was most of the stage's time). shade_area does the
    others (_unclipped tells them apart). -> how many samples it left to shade_area."""
    cx, cy, cz, lnx, lny, lnz, wx, wy, wz, hx, hy, hz = light_frame(L)
    I0, I1, I2 = L[LX_R], L[LX_G], L[LX_B]
    left = 0
    for k in range(m):
        px, py, pz = np.float64(pos[0, k]), np.float64(pos[1, k]), np.float64(pos[2, k])
        dx, dy, dz = cx - px, cy - py, cz - pz
        side = -(dx * lnx + dy * lny + dz * lnz)
        nx, ny, nz = np.float64(nrm[0, k]), np.float64(nrm[1, k]), np.float64(nrm[2, k])
        n2 = nx * nx + ny * ny + nz * nz
        usable = n2 > 1e-30
        ni = 1.0 / math.sqrt(n2 if usable else 1.0)
        nx, ny, nz = nx * ni, ny * ni, nz * ni
        good = (side > 0.0) & usable & _unclipped(dx, dy, dz, wx, wy, wz, hx, hy, hz,
                                                  nx, ny, nz)
        a0x, a0y, a0z = dx - wx - hx, dy - wy - hy, dz - wz - hz
        a1x, a1y, a1z = dx - wx + hx, dy - wy + hy, dz - wz + hz
        a2x, a2y, a2z = dx + wx + hx, dy + wy + hy, dz + wz + hz
        a3x, a3y, a3z = dx + wx - hx, dy + wy - hy, dz + wz - hz
        t = (_edge_v(a0x, a0y, a0z, a1x, a1y, a1z, nx, ny, nz)
             + _edge_v(a1x, a1y, a1z, a2x, a2y, a2z, nx, ny, nz)
             + _edge_v(a2x, a2y, a2z, a3x, a3y, a3z, nx, ny, nz)
             + _edge_v(a3x, a3y, a3z, a0x, a0y, a0z, nx, ny, nz))
        e = F(abs(0.5 * t))
        r0 = min(rgb[0, k] + kd[0, k] * min(I0 * e, F(1e30)), F(1e37))
        r1 = min(rgb[1, k] + kd[1, k] * min(I1 * e, F(1e30)), F(1e37))
        r2 = min(rgb[2, k] + kd[2, k] * min(I2 * e, F(1e30)), F(1e37))
        rgb[0, k] = r0 if good else rgb[0, k]
        rgb[1, k] = r1 if good else rgb[1, k]
        rgb[2, k] = r2 if good else rgb[2, k]
        left += 0 if good else 1
    return left


@njit(fastmath=FASTMATH, **INTERNAL)
def soft_unclipped_pass(m, pos, nrm, kd, ks, L, blk, ab, rgb):
    """shade_area's soft-shadowed terms of area light row L for the samples whose diffuse
    polygon needs no clipping (diffuse_pass's) and whose specular term, if any, specular_pass
    stored (row 5 of blk = 1): the diffuse term times soft_pass's diffuse share, then the
    specular one times its specular share, in shade_area's order and arithmetic, as one branch-
    free loop (diffuse_pass's edges). shade_area's loop does the others (soft_done tells them
    apart)."""
    cx, cy, cz, lnx, lny, lnz, wx, wy, wz, hx, hy, hz = light_frame(L)
    I0, I1, I2 = L[LX_R], L[LX_G], L[LX_B]
    SPEC, FLAG, VD, VS = f64_row(blk, 0), f64_row(blk, 5), f64_row(ab, 7), f64_row(ab, 8)
    for k in range(m):
        px, py, pz = np.float64(pos[0, k]), np.float64(pos[1, k]), np.float64(pos[2, k])
        dx, dy, dz = cx - px, cy - py, cz - pz
        side = -(dx * lnx + dy * lny + dz * lnz)
        nx, ny, nz = np.float64(nrm[0, k]), np.float64(nrm[1, k]), np.float64(nrm[2, k])
        n2 = nx * nx + ny * ny + nz * nz
        usable = n2 > 1e-30
        ni = 1.0 / math.sqrt(n2 if usable else 1.0)
        nx, ny, nz = nx * ni, ny * ni, nz * ni
        good = (side > 0.0) & usable & _unclipped(dx, dy, dz, wx, wy, wz, hx, hy, hz,
                                                  nx, ny, nz)
        a0x, a0y, a0z = dx - wx - hx, dy - wy - hy, dz - wz - hz
        a1x, a1y, a1z = dx - wx + hx, dy - wy + hy, dz - wz + hz
        a2x, a2y, a2z = dx + wx + hx, dy + wy + hy, dz + wz + hz
        a3x, a3y, a3z = dx + wx - hx, dy + wy - hy, dz + wz - hz
        t = (_edge_v(a0x, a0y, a0z, a1x, a1y, a1z, nx, ny, nz)
             + _edge_v(a1x, a1y, a1z, a2x, a2y, a2z, nx, ny, nz)
             + _edge_v(a2x, a2y, a2z, a3x, a3y, a3z, nx, ny, nz)
             + _edge_v(a3x, a3y, a3z, a0x, a0y, a0z, nx, ny, nz))
        e = F(abs(0.5 * t)) * F(VD[k])
        r0 = min(rgb[0, k] + kd[0, k] * min(I0 * e, F(1e30)), F(1e37))
        r1 = min(rgb[1, k] + kd[1, k] * min(I1 * e, F(1e30)), F(1e37))
        r2 = min(rgb[2, k] + kd[2, k] * min(I2 * e, F(1e30)), F(1e37))
        if ks is not None:
            s = F(SPEC[k]) * F(VS[k])
            r0 = min(r0 + ks[0] * min(I0 * s, F(1e30)), F(1e37))
            r1 = min(r1 + ks[1] * min(I1 * s, F(1e30)), F(1e37))
            r2 = min(r2 + ks[2] * min(I2 * s, F(1e30)), F(1e37))
            good = good & (FLAG[k] == 1.0)
        rgb[0, k] = r0 if good else rgb[0, k]
        rgb[1, k] = r1 if good else rgb[1, k]
        rgb[2, k] = r2 if good else rgb[2, k]


@njit(fastmath=FASTMATH, **INTERNAL)
def _ltc_prepass(m, pos, nrm, eye, j0, j1, wp, blk):
    """The scalar part of specular_pass: each sample's fit-table entry (acos, exp, the table's
    gathers) -> float64 rows 0-4 of blk (m00, m02, m11, m20, norm)."""
    M00, M02, M11, M20, NRM = (f64_row(blk, 0), f64_row(blk, 1), f64_row(blk, 2),
                               f64_row(blk, 3), f64_row(blk, 4))
    ex, ey, ez = eye[0], eye[1], eye[2]
    for k in range(m):
        _, _, _, nx, ny, nz, usable, vx, vy, vz = _unit_nv(k, pos, nrm, ex, ey, ez)
        cv = vx * nx + vy * ny + vz * nz
        if usable and cv == cv:
            M00[k], M02[k], M11[k], M20[k], NRM[k] = ltc_lookup(cv, j0, j1, wp)
        else:                               # specular_pass leaves these to shade_area
            M00[k] = M02[k] = M11[k] = M20[k] = NRM[k] = 0.0


@njit(fastmath=FASTMATH, inline="always", **INTERNAL)
def _up(x, y, z):
    # clipped_sum's horizon test n·a >= 0 for n = (0, 0, 1), written as it evaluates there
    return x * 0.0 + y * 0.0 + z * 1.0 >= 0.0


@njit(fastmath=FASTMATH, **INTERNAL)
def specular_pass(m, pos, nrm, eye, ks, L, j0, j1, wp, add, blk, rgb):
    """The LTC specular term of area light row L for the samples whose transformed polygon
    needs no clipping (in front of the light, a usable normal, every corner at z >= 0): the
    arithmetic of shade_area's loop in one branch-free loop LLVM vectorizes (the tangent
    frame's fallback and the degenerate edges as selects, atan2_pos for libm's atan2), after
    a scalar pre-pass for the fit table. Float64 row 5 of blk <- 2 where it added the term to
    rgb (add, and diffuse_pass did the sample's diffuse term: the same order of additions as
    shade_area), 1 where it only stored the term, float32, in float64 row 0 (the shadowed
    variant scales it, and shade_area adds it after a diffuse term of its own), else 0."""
    _ltc_prepass(m, pos, nrm, eye, j0, j1, wp, blk)
    M00, M02, M11, M20, NRM, FLAG = (f64_row(blk, 0), f64_row(blk, 1), f64_row(blk, 2),
                                     f64_row(blk, 3), f64_row(blk, 4), f64_row(blk, 5))
    cx, cy, cz, lnx, lny, lnz, wx, wy, wz, hx, hy, hz = light_frame(L)
    two = L[LX_TWO_SIDED] != F(0)
    I0, I1, I2 = L[LX_R], L[LX_G], L[LX_B]
    ks0, ks1, ks2 = ks[0], ks[1], ks[2]
    ex, ey, ez = eye[0], eye[1], eye[2]     # (read in the loop, they would keep it scalar)
    for k in range(m):
        px, py, pz, nx, ny, nz, usable, vx, vy, vz = _unit_nv(k, pos, nrm, ex, ey, ez)
        dx, dy, dz = cx - px, cy - py, cz - pz
        side = -(dx * lnx + dy * lny + dz * lnz)
        front = (side > 0.0) | (two & (side < 0.0))
        dgood = (side > 0.0) & usable & _unclipped(dx, dy, dz, wx, wy, wz, hx, hy, hz,
                                                   nx, ny, nz)
        cv = vx * nx + vy * ny + vz * nz
        tx, ty, tz = vx - cv * nx, vy - cv * ny, vz - cv * nz
        t2 = tx * tx + ty * ty + tz * tz
        sg = 1.0 if nz >= 0.0 else -1.0       # the tangent when v is along n (shade_area's)
        a = -1.0 / (sg + nz)
        fx, fy, fz = 1.0 + sg * nx * nx * a, sg * nx * ny * a, -sg * nx
        along = not t2 > 1e-24
        tx, ty, tz = (fx if along else tx), (fy if along else ty), (fz if along else tz)
        t2 = fx * fx + fy * fy + fz * fz if along else t2
        ti = 1.0 / math.sqrt(t2)
        tx, ty, tz = tx * ti, ty * ti, tz * ti
        bx, by, bz = ny * tz - nz * ty, nz * tx - nx * tz, nx * ty - ny * tx
        m00, m02, m11, m20 = M00[k], M02[k], M11[k], M20[k]
        a0x, a0y, a0z = dx - wx - hx, dy - wy - hy, dz - wz - hz
        a1x, a1y, a1z = dx - wx + hx, dy - wy + hy, dz - wz + hz
        a2x, a2y, a2z = dx + wx + hx, dy + wy + hy, dz + wz + hz
        a3x, a3y, a3z = dx + wx - hx, dy + wy - hy, dz + wz - hz
        l0x, l0y, l0z = (a0x * tx + a0y * ty + a0z * tz, a0x * bx + a0y * by + a0z * bz,
                         a0x * nx + a0y * ny + a0z * nz)
        l1x, l1y, l1z = (a1x * tx + a1y * ty + a1z * tz, a1x * bx + a1y * by + a1z * bz,
                         a1x * nx + a1y * ny + a1z * nz)
        l2x, l2y, l2z = (a2x * tx + a2y * ty + a2z * tz, a2x * bx + a2y * by + a2z * bz,
                         a2x * nx + a2y * ny + a2z * nz)
        l3x, l3y, l3z = (a3x * tx + a3y * ty + a3z * tz, a3x * bx + a3y * by + a3z * bz,
                         a3x * nx + a3y * ny + a3z * nz)
        w0x, w0y, w0z = m00 * l0x + m02 * l0z, m11 * l0y, m20 * l0x + l0z
        w1x, w1y, w1z = m00 * l1x + m02 * l1z, m11 * l1y, m20 * l1x + l1z
        w2x, w2y, w2z = m00 * l2x + m02 * l2z, m11 * l2y, m20 * l2x + l2z
        w3x, w3y, w3z = m00 * l3x + m02 * l3z, m11 * l3y, m20 * l3x + l3z
        good = (front & usable & (cv == cv) & _up(w0x, w0y, w0z) & _up(w1x, w1y, w1z)
                & _up(w2x, w2y, w2z) & _up(w3x, w3y, w3z))
        t = (_edge_v(w0x, w0y, w0z, w1x, w1y, w1z, 0.0, 0.0, 1.0)
             + _edge_v(w1x, w1y, w1z, w2x, w2y, w2z, 0.0, 0.0, 1.0)
             + _edge_v(w2x, w2y, w2z, w3x, w3y, w3z, 0.0, 0.0, 1.0)
             + _edge_v(w3x, w3y, w3z, w0x, w0y, w0z, 0.0, 0.0, 1.0))
        sp = F(NRM[k] * abs(t) * INV_2PI)
        put = good & add & dgood
        r0 = min(rgb[0, k] + ks0 * min(I0 * sp, F(1e30)), F(1e37))
        r1 = min(rgb[1, k] + ks1 * min(I1 * sp, F(1e30)), F(1e37))
        r2 = min(rgb[2, k] + ks2 * min(I2 * sp, F(1e30)), F(1e37))
        rgb[0, k] = r0 if put else rgb[0, k]
        rgb[1, k] = r1 if put else rgb[1, k]
        rgb[2, k] = r2 if put else rgb[2, k]
        M00[k] = np.float64(sp)
        FLAG[k] = 2.0 if put else (1.0 if good else 0.0)


@njit(fastmath=FASTMATH, **INTERNAL)
def _corner(i, q):
    # corner i of the quad q = (x0, y0, z0, ..., x3, y3, z3)
    return q[3 * i], q[3 * i + 1], q[3 * i + 2]


@njit(fastmath=FASTMATH, **INTERNAL)
def clipped_sum(q, nx, ny, nz):
    """Σ θ_i (n·ĝ_i) over the edges of quad q (a 12-tuple, corners relative to the shading
    point) clipped to n·a >= 0 (streamed: see the module docstring)."""
    total = 0.0
    has_exit = False
    has_entry = False
    xx = xy = xz = ex = ey = ez = 0.0
    for i in range(4):
        ax, ay, az = _corner(i, q)
        bx, by, bz = _corner((i + 1) % 4, q)
        ha = ax * nx + ay * ny + az * nz
        hb = bx * nx + by * ny + bz * nz
        if ha >= 0.0 and hb >= 0.0:
            total += _edge(ax, ay, az, bx, by, bz, nx, ny, nz)
        elif ha >= 0.0:
            t = ha / (ha - hb)
            xx, xy, xz = ax + t * (bx - ax), ay + t * (by - ay), az + t * (bz - az)
            total += _edge(ax, ay, az, xx, xy, xz, nx, ny, nz)
            has_exit = True
        elif hb >= 0.0:
            t = ha / (ha - hb)
            ex, ey, ez = ax + t * (bx - ax), ay + t * (by - ay), az + t * (bz - az)
            total += _edge(ex, ey, ez, bx, by, bz, nx, ny, nz)
            has_entry = True
    if has_exit and has_entry:
        total += _edge(xx, xy, xz, ex, ey, ez, nx, ny, nz)
    return total


@njit(fastmath=FASTMATH, **INTERNAL)
def view_frame(nx, ny, nz, vx, vy, vz):
    """(n·v, t, b): the LTC's frame at unit normal n, unit view v (t along v's tangential
    part; any tangent when v is along n)."""
    cv = vx * nx + vy * ny + vz * nz
    tx, ty, tz = vx - cv * nx, vy - cv * ny, vz - cv * nz
    t2 = tx * tx + ty * ty + tz * tz
    if not t2 > 1e-24:
        # view along the normal: any tangent (Duff et al. 2017 basis)
        sg = 1.0 if nz >= 0.0 else -1.0
        a = -1.0 / (sg + nz)
        tx, ty, tz = 1.0 + sg * nx * nx * a, sg * nx * ny * a, -sg * nx
        t2 = tx * tx + ty * ty + tz * tz
    ti = 1.0 / math.sqrt(t2)
    tx, ty, tz = tx * ti, ty * ti, tz * ti
    bx, by, bz = ny * tz - nz * ty, nz * tx - nx * tz, nx * ty - ny * tx
    return cv, tx, ty, tz, bx, by, bz


@njit(fastmath=FASTMATH, **INTERNAL)
def ltc_polygon(q, tx, ty, tz, bx, by, bz, nx, ny, nz, m00, m02, m11, m20):
    """|Σ θ'_i ĝ'_i,z| of quad q (corners relative to the shading point) in the frame t, b, n,
    transformed by M⁻¹ = [[m00, 0, m02], [0, m11, 0], [m20, 0, 1]] and clipped to z >= 0:
    2π × the LTC's integral over the polygon."""
    w = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    for i in range(4):
        ax, ay, az = _corner(i, q)
        lx = ax * tx + ay * ty + az * tz
        ly = ax * bx + ay * by + az * bz
        lz = ax * nx + ay * ny + az * nz
        w = _put(w, i, m00 * lx + m02 * lz, m11 * ly, m20 * lx + lz)
    return abs(clipped_sum(w, 0.0, 0.0, 1.0))


@njit(fastmath=FASTMATH, **INTERNAL)
def ltc_lookup(cos_v, j0, j1, wp):
    """(m00, m02, m11, m20, norm) at view angle acos(cos_v), between shininess rows j0, j1."""
    th = math.acos(min(max(cos_v, 0.0), 1.0))
    x = min(th / THETA_MAX, 1.0) * (NT - 1)
    i0 = min(np.int64(x), NT - 2)
    wt = x - i0
    out0 = out1 = out2 = out3 = out4 = 0.0
    for c in range(5):
        a = (1.0 - wp) * LTC[i0, j0, c] + wp * LTC[i0, j1, c]
        b = (1.0 - wp) * LTC[i0 + 1, j0, c] + wp * LTC[i0 + 1, j1, c]
        val = (1.0 - wt) * a + wt * b
        if c == 0:
            out0 = val
        elif c == 1:
            out1 = val
        elif c == 2:
            out2 = val
        elif c == 3:
            out3 = val
        else:
            out4 = math.exp(val)
    return out0, out1, out2, out3, out4


@njit(fastmath=FASTMATH, **INTERNAL)
def shininess_row(p):
    """(j0, j1, weight) of shininess p in the table (log(1 + p) axis, clamped to 0..P_MAX)."""
    s = math.log1p(min(max(np.float64(p), 0.0), P_MAX)) / math.log1p(P_MAX) * (NP_ - 1)
    j0 = min(np.int64(s), NP_ - 2)
    return j0, j0 + 1, s - j0


@njit(_nrt=False, cache=True, fastmath=FASTMATH, error_model="numpy")
def shade_area(m, pos, nrm, f, face_normals, kd, ks, shininess, lights, eye, smap, sinfo, blk,
               ab, rgb):
    """rgb[:, :m] += the area lights' (rows of type LIGHT_AREA) diffuse and, unless ks is None
    (compiled out), specular terms; see the module docstring. smap/sinfo None: no soft shadows
    (compiled out; f, face_normals None too), else a row with LX_SHADOW >= 0 has its terms
    scaled by soft_pass's shares (f: each sample's triangle, face_normals[f] its geometric
    normal). blk (12, >= m) and ab (AREA_ROWS, >= m) float32: scratch (specular_pass's,
    soft_pass's)."""
    j0, j1, wp = shininess_row(shininess)
    pw = np.float64(shininess)
    for j in range(lights.shape[0]):
        L = lights[j]
        if L[LX_TYPE] != LIGHT_AREA:
            continue
        cx, cy, cz, lnx, lny, lnz, wx, wy, wz, hx, hy, hz = light_frame(L)
        two = L[LX_TWO_SIDED] != F(0)
        I0, I1, I2 = L[LX_R], L[LX_G], L[LX_B]
        ax_ = wy * hz - wz * hy
        ay_ = wz * hx - wx * hz
        az_ = wx * hy - wy * hx
        if not ax_ * ax_ + ay_ * ay_ + az_ * az_ > 0.0:
            continue                        # zero area: exactly nothing (no rounding residue)
        soft = False
        if smap is not None:
            soft = L[LX_SHADOW] >= F(0)
        if not soft:
            if diffuse_pass(m, pos, nrm, kd, L, rgb) == 0 and ks is None:
                continue                    # every sample done
        if ks is not None:
            specular_pass(m, pos, nrm, eye, ks, L, j0, j1, wp, not soft, blk, rgb)
        if soft:
            soft_pass(m, pos, nrm, f, face_normals, eye, pw, ks is not None, L, smap, sinfo, ab)
            soft_unclipped_pass(m, pos, nrm, kd, ks, L, blk, ab, rgb)
        SPEC, FLAG, VD, VS = f64_row(blk, 0), f64_row(blk, 5), f64_row(ab, 7), f64_row(ab, 8)
        for k in range(m):
            px, py, pz = np.float64(pos[0, k]), np.float64(pos[1, k]), np.float64(pos[2, k])
            dx, dy, dz = cx - px, cy - py, cz - pz
            side = -(dx * lnx + dy * lny + dz * lnz)          # (x - c)·n_L
            if not (side > 0.0 or (two and side < 0.0)):
                continue
            nx, ny, nz = np.float64(nrm[0, k]), np.float64(nrm[1, k]), np.float64(nrm[2, k])
            n2 = nx * nx + ny * ny + nz * nz
            if not n2 > 1e-30:
                continue
            ni = 1.0 / math.sqrt(n2)
            nx, ny, nz = nx * ni, ny * ni, nz * ni
            # corners in the order 0, 3, 2, 1 of AreaLight.corners (see the sign test)
            q = (dx - wx - hx, dy - wy - hy, dz - wz - hz,
                 dx - wx + hx, dy - wy + hy, dz - wz + hz,
                 dx + wx + hx, dy + wy + hy, dz + wz + hz,
                 dx + wx - hx, dy + wy - hy, dz + wz - hz)
            done = side > 0.0 and _unclipped(dx, dy, dz, wx, wy, wz, hx, hy, hz,
                                             nx, ny, nz)   # diffuse_pass's
            sflag = FLAG[k] if ks is not None else 0.0          # specular_pass's
            if done and (ks is None or sflag == (1.0 if soft else 2.0)):
                continue                    # soft: done by soft_unclipped_pass
            done = done and not soft
            e = F(0) if done else F(abs(0.5 * clipped_sum(q, nx, ny, nz)))
            vs = F(1)
            if soft:
                vs = F(VS[k])
                e *= F(VD[k])
            if not done:
                rgb[0, k] = min(rgb[0, k] + kd[0, k] * min(I0 * e, F(1e30)), F(1e37))
                rgb[1, k] = min(rgb[1, k] + kd[1, k] * min(I1 * e, F(1e30)), F(1e37))
                rgb[2, k] = min(rgb[2, k] + kd[2, k] * min(I2 * e, F(1e30)), F(1e37))
            if ks is not None and sflag == 1.0:
                s = F(SPEC[k]) * vs
                rgb[0, k] = min(rgb[0, k] + ks[0] * min(I0 * s, F(1e30)), F(1e37))
                rgb[1, k] = min(rgb[1, k] + ks[1] * min(I1 * s, F(1e30)), F(1e37))
                rgb[2, k] = min(rgb[2, k] + ks[2] * min(I2 * s, F(1e30)), F(1e37))
            elif ks is not None:
                vx, vy, vz = eye[0] - px, eye[1] - py, eye[2] - pz
                vl = math.sqrt(vx * vx + vy * vy + vz * vz)
                vi = 1.0 / vl if vl > 1e-30 else 0.0
                vx, vy, vz = vx * vi, vy * vi, vz * vi
                cv, tx, ty, tz, bx, by, bz = view_frame(nx, ny, nz, vx, vy, vz)
                m00, m02, m11, m20, norm = ltc_lookup(cv, j0, j1, wp)
                s = F(norm * ltc_polygon(q, tx, ty, tz, bx, by, bz, nx, ny, nz, m00, m02, m11,
                                         m20) * INV_2PI) * vs
                rgb[0, k] = min(rgb[0, k] + ks[0] * min(I0 * s, F(1e30)), F(1e37))
                rgb[1, k] = min(rgb[1, k] + ks[1] * min(I1 * s, F(1e30)), F(1e37))
                rgb[2, k] = min(rgb[2, k] + ks[2] * min(I2 * s, F(1e30)), F(1e37))


@njit(fastmath=FASTMATH, **INTERNAL)
def _put(w, i, x, y, z):
    # the 12-tuple w with corner i replaced (tuples are immutable; numba unrolls this)
    if i == 0:
        return (x, y, z) + w[3:]
    if i == 1:
        return w[:3] + (x, y, z) + w[6:]
    if i == 2:
        return w[:6] + (x, y, z) + w[9:]
    return w[:9] + (x, y, z)


_ARGS = (I64, F32_2, F32_2)
_SOFT = (I64_1, F32_2)
_TAIL = (F32, F32_2, F32_1)
_MAPS = (F32_1, F64_2, F32_2, F32_2, F32_2)
_HARD = (NONE, NONE, F32_2, F32_2, F32_2)
S_AREA = st.declare("area_light.shade_area", shade_area,
                    _ARGS + (NONE, NONE, F32_2, F32_1) + _TAIL + _HARD)
S_AREA_DIFFUSE = st.declare("area_light.shade_area/diffuse", shade_area,
                            _ARGS + (NONE, NONE, F32_2, NONE) + _TAIL + _HARD)
S_AREA_SOFT = st.declare("area_light.shade_area/soft", shade_area,
                         _ARGS + _SOFT + (F32_2, F32_1) + _TAIL + _MAPS)
S_AREA_DIFFUSE_SOFT = st.declare("area_light.shade_area/diffuse+soft", shade_area,
                                 _ARGS + _SOFT + (F32_2, NONE) + _TAIL + _MAPS)


def slots(specular_flags, soft=False) -> list:
    """The area-light stage slots for these specular flags (soft: the soft-shadow variants)."""
    if soft:
        return sorted({S_AREA_SOFT if s else S_AREA_DIFFUSE_SOFT for s in specular_flags})
    return sorted({S_AREA if s else S_AREA_DIFFUSE for s in specular_flags})


def has_area(lights) -> bool:
    """Whether a light table (rows of limits.LX_*) holds an area light."""
    return bool(lights.shape[0]) and bool((lights[:, LX_TYPE] == LIGHT_AREA).any())


def has_soft(lights) -> bool:
    """Whether a light table holds an area light with a soft shadow (LX_SHADOW >= 0)."""
    return bool(lights.shape[0]) and bool(((lights[:, LX_TYPE] == LIGHT_AREA)
                                           & (lights[:, LX_SHADOW] >= 0)).any())
