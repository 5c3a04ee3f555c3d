"""`shader: pbr` under rectangle area lights: the exact clipped polygon integral for the Lambert
term, linearly transformed cosines (Heitz et al. 2016) fitted to the GGX lobe for the specular
one, with the soft shadows (AreaShadow's maps) as Blinn-Phong has them.

With rasterizer.tiles.pbr's notation (c_diff, F0, a = r², D, Vis, Schlick F) and the light's
radiance L, at a shading point x (unit normal n, view v), over the light's solid angle P:

    diffuse   L·(1 − F(v·h_c))·c_diff/π · ∫_P max(0, n·l) dl    (Lambert's formula, exact,
              rasterizer.tiles.area_light.clipped_sum), h_c = normalize(l_c + v) with l_c the
              direction to the light's centre: the (1 − F) of pbr's point-light mix taken once,
              at the centre (exact in the point-light limit; Schlick's F varies little over a
              light except at grazing v·h, where the accuracy study measures it);
    specular  L·∫_P F·D·Vis·(n·l) dl ≈ L·S·(F0·norm + (1 − F0)·(S·fres + (1 − S)·norm·w_c)),
              S = ∫_P D_ltc: the lobe's LTC (M⁻¹, norm = ∫ D·Vis·(n·l), fres =
              ∫ D·Vis·(n·l)·(1 − v·h)^5, the paper's magnitude and Fresnel terms), bilinearly
              interpolated in the table of rasterizer.prepare.ltc_fit_ggx over (θv = angle(n, v),
              perceptual roughness r clamped to [PBR_MIN_ROUGHNESS, 1]); S = the clipped cosine
              integral of the transformed polygon / 2π (ltc_polygon), as for
              Blinn-Phong. Fresnel: the paper's lobe average fres/norm holds when the light
              covers the whole lobe (S = 1); a light that covers little of it (S → 0, the
              point-light limit) sees Schlick's weight w_c = (1 − v·h_c)^5 of its centre's
              direction instead, so the two are mixed by S (on the accuracy study's softbox
              this cuts a dielectric's specular error about threefold; docs/accuracy.md).

With a soft shadow (AreaShadow) the two terms are scaled by soft_visibility's lit shares (the
maps of rasterizer.tiles.area_soft, per sample), the specular one weighted by D·Vis·(n·l)
(ggx_weight). Hard cases as for
Blinn-Phong: a point on the light's plane or behind a one-sided light gets nothing, a zero-area
light adds exactly 0, the polygon arithmetic is float64 (the point-light limit). The float64 twin
is rasterizer.prepare.area_lights.pbr_area_terms (the oracle, reference_shade); the converged
Monte Carlo reference accuracy.area.mc_pbr_terms.

Compiled only when a frame has an area light and a pbr material (rasterizer.tiles.pbr's
shade_pbr_lit calls it after the other lights); every result depends only on its own sample's
inputs (any thread count, any tile size: the same image).
"""
from rasterizer.core import env as _env  # noqa: F401

import math

import numpy as np
from numba import njit

from rasterizer.core import stages as st
from rasterizer.core.jit import INTERNAL
from rasterizer.core.limits import (LX_AREA_MAPS, LX_AX, LX_AZ, LX_BIAS, LX_BX, LX_BZ, LX_DX,
                                    LX_DY, LX_DZ, LX_PX, LX_PY, LX_PZ, LX_R, LX_SHADOW, LX_SLOPE,
                                    LX_TWO_SIDED, LX_TYPE, PBR_MIN_ROUGHNESS, SM_DEPTH,
                                    SM_OFFSET, SM_RES, SM_TEXEL_A, SM_TEXEL_B)
from rasterizer.core.stages import F32_1, F32_2, F64_2, I64, I64_1, NONE
from rasterizer.prepare.area_lights import LTC_GGX, NR_G, NT_G, R_MIN_G, THETA_MAX_G
from rasterizer.scene.lights import LIGHT_AREA
from rasterizer.tiles.area_light import clipped_sum, ltc_polygon, view_frame
from rasterizer.tiles.shade import bias_ref, pcf_bilinear

F = np.float32
FASTMATH = {"contract"}      # why not more: see shade.py
INV_2PI = 1.0 / (2.0 * math.pi)
INV_PI = 1.0 / math.pi


@njit(fastmath=FASTMATH, **INTERNAL)
def map_lit(x, y, z, cos_t, row, bias0, slope, smap):
    """The bilinear 2x2 lit share of world point (x, y, z) (float64) in the perspective map of
    shadow-table row `row`; 1 outside the map's frustum."""
    cw = row[12] * x + row[13] * y + row[14] * z + row[15]
    if not cw > 0.0:
        return F(1)
    res = np.int64(row[SM_RES])
    resf = np.float64(res)
    u = ((row[0] * x + row[1] * y + row[2] * z + row[3]) / cw * 0.5 + 0.5) * resf
    v = (0.5 - (row[4] * x + row[5] * y + row[6] * z + row[7]) / cw * 0.5) * resf
    if not (u >= 0.0 and u < resf and v >= 0.0 and v < resf):
        return F(1)
    d = row[SM_DEPTH] * x + row[SM_DEPTH + 1] * y + row[SM_DEPTH + 2] * z + row[SM_DEPTH + 3]
    ref = bias_ref(cos_t, d, row[SM_TEXEL_A], row[SM_TEXEL_B], bias0, slope)
    return pcf_bilinear(u, v, res, np.int64(row[SM_OFFSET]), ref, smap)


@njit(fastmath=FASTMATH, **INTERNAL)
def soft_visibility(x, n_, g_, v, a2, L, smap, sinfo):
    """(diffuse, specular) lit shares in [0, 1] of shading point x = (px, py, pz) (float64; n_ its
    unit normal, g_ its geometric normal, v the unit view direction, 3-tuples; a2 shader pbr's
    GGX a²) under area light row L: the n x n maps of L (rendered from the centres y_i of an
    n x n grid of cells of the rectangle, looking along its normal; the back side's n x n follow
    for a two-sided light),
    each looked up with the bilinear 2x2 filter, averaged with the weights of the integrands the
    unshadowed terms integrate,
        w_i = max(0, n·l_i) |n_L·l_i| / r_i²  (diffuse),  D·Vis·(n·l_i) |n_L·l_i| / r_i²
    (specular, ggx_weight), l_i = (y_i - x)/r_i, h_i = normalize(l_i + v): the per-sample twin
    of rasterizer.tiles.area_soft.soft_pass (Blinn-Phong's block version) with GGX weights.
    So the shadowed term is the exact unshadowed one times the share of its integrand the maps
    see lit (a ratio estimator; its error is the accuracy study's). A point no cell reaches
    (every weight 0) takes the share weighted by |n_L·l_i| / r_i² alone."""
    px, py, pz = x
    nx, ny, nz = n_
    gx, gy, gz = g_
    vx, vy, vz = v
    n = np.int64(L[LX_AREA_MAPS])
    cx, cy, cz = np.float64(L[LX_PX]), np.float64(L[LX_PY]), np.float64(L[LX_PZ])
    lnx, lny, lnz = np.float64(L[LX_DX]), np.float64(L[LX_DY]), np.float64(L[LX_DZ])
    wx, wy, wz = np.float64(L[LX_AX]), np.float64(L[LX_AX + 1]), np.float64(L[LX_AZ])
    hx, hy, hz = np.float64(L[LX_BX]), np.float64(L[LX_BX + 1]), np.float64(L[LX_BZ])
    m0 = np.int64(L[LX_SHADOW])
    if (px - cx) * lnx + (py - cy) * lny + (pz - cz) * lnz < 0.0:
        m0 += n * n                         # behind a two-sided light: the back side's maps
    bias0 = np.float64(L[LX_BIAS])
    slope = np.float64(L[LX_SLOPE]) * 1.5    # the bilinear filter's reach, 1.5 texels
    sd = td = s0 = t0 = ss = ts = 0.0
    inv_n = 1.0 / np.float64(n)
    for a in range(n):
        su = (2.0 * a + 1.0) * inv_n - 1.0
        for b in range(n):
            sv = (2.0 * b + 1.0) * inv_n - 1.0
            lx = cx + su * wx + sv * hx - px
            ly = cy + su * wy + sv * hy - py
            lz = cz + su * wz + sv * hz - pz
            r2 = lx * lx + ly * ly + lz * lz
            if not r2 > 1e-300:
                continue
            ri = 1.0 / math.sqrt(r2)
            lx, ly, lz = lx * ri, ly * ri, lz * ri
            g = abs(lx * lnx + ly * lny + lz * lnz) * ri * ri
            ndl = nx * lx + ny * ly + nz * lz
            cos_t = abs(gx * lx + gy * ly + gz * lz)
            vis = np.float64(map_lit(px, py, pz, cos_t, sinfo[m0 + a * n + b], bias0, slope,
                                     smap))
            s0 += g * vis
            t0 += g
            if ndl > 0.0:
                sd += ndl * g * vis
                td += ndl * g
                hx_, hy_, hz_ = lx + vx, ly + vy, lz + vz
                hl = math.sqrt(hx_ * hx_ + hy_ * hy_ + hz_ * hz_)
                ch = (nx * hx_ + ny * hy_ + nz * hz_) / hl if hl > 1e-30 else 0.0
                ws = ggx_weight(ch, ndl, nx * vx + ny * vy + nz * vz, a2) * g
                ss += ws * vis
                ts += ws
    vd = sd / td if td > 0.0 else (s0 / t0 if t0 > 0.0 else 1.0)
    vs = ss / ts if ts > 0.0 else vd
    return F(vd), F(vs)


@njit(fastmath=FASTMATH, **INTERNAL)
def ggx_weight(ndh, ndl, ndv, a2):
    """D·Vis·(n·l) of shader pbr (rasterizer.tiles.pbr; float64, F = 1): the soft shadow's
    specular weight of a light cell under the GGX lobe."""
    ndh = min(max(ndh, 0.0), 1.0)
    ndl = min(max(ndl, 0.0), 1.0)
    ndv = min(max(ndv, 0.0), 1.0)
    dd = ndh * ndh * (a2 - 1.0) + 1.0
    den = (ndl * math.sqrt(ndv * ndv * (1.0 - a2) + a2)
           + ndv * math.sqrt(ndl * ndl * (1.0 - a2) + a2))
    if not den > 0.0:
        return 0.0
    return a2 / (math.pi * dd * dd) * 0.5 / den * ndl


@njit(fastmath=FASTMATH, **INTERNAL)
def corners_of(dx, dy, dz, wx, wy, wz, hx, hy, hz):
    """The quad's corners relative to the shading point (d: the centre's), in the order
    0, 3, 2, 1 of AreaLight.corners (see the sign test), as clipped_sum's 12-tuple."""
    return (dx - wx - hx, dy - wy - hy, dz - wz - hz,
            dx - wx + hx, dy - wy + hy, dz - wz + hz,
            dx + wx + hx, dy + wy + hy, dz + wz + hz,
            dx + wx - hx, dy + wy - hy, dz + wz - hz)


@njit(fastmath=FASTMATH, **INTERNAL)
def rect_of(L):
    """Area light row L in float64: its centre c, normal n_L, half edges w and h (12 values),
    whether it is two-sided, and whether its area is > 0."""
    wx, wy, wz = np.float64(L[LX_AX]), np.float64(L[LX_AX + 1]), np.float64(L[LX_AZ])
    hx, hy, hz = np.float64(L[LX_BX]), np.float64(L[LX_BX + 1]), np.float64(L[LX_BZ])
    ax_ = wy * hz - wz * hy
    ay_ = wz * hx - wx * hz
    az_ = wx * hy - wy * hx
    return (np.float64(L[LX_PX]), np.float64(L[LX_PY]), np.float64(L[LX_PZ]),
            np.float64(L[LX_DX]), np.float64(L[LX_DY]), np.float64(L[LX_DZ]),
            wx, wy, wz, hx, hy, hz, L[LX_TWO_SIDED] != F(0),
            ax_ * ax_ + ay_ * ay_ + az_ * az_ > 0.0)


@njit(fastmath=FASTMATH, **INTERNAL)
def facing(k, pos, nrm, cx, cy, cz, lnx, lny, lnz, two):
    """Sample k against the light of centre c, normal n_L: (lit, x, d = c − x, (x − c)·n_L,
    unit n) in float64; lit is False on the light's plane, behind a one-sided light or for a
    zero normal (the other values then unset)."""
    px, py, pz = np.float64(pos[0, k]), np.float64(pos[1, k]), np.float64(pos[2, k])
    dx, dy, dz = cx - px, cy - py, cz - pz
    side = -(dx * lnx + dy * lny + dz * lnz)
    nx, ny, nz = np.float64(nrm[0, k]), np.float64(nrm[1, k]), np.float64(nrm[2, k])
    n2 = nx * nx + ny * ny + nz * nz
    if not (side > 0.0 or (two and side < 0.0)) or not n2 > 1e-30:
        return False, px, py, pz, dx, dy, dz, side, nx, ny, nz
    ni = 1.0 / math.sqrt(n2)
    return True, px, py, pz, dx, dy, dz, side, nx * ni, ny * ni, nz * ni


@njit(fastmath=FASTMATH, **INTERNAL)
def area_flags(lights):
    """(any area light, any with a soft shadow) in a light table."""
    areas = False
    soft = False
    for j in range(lights.shape[0]):
        areas |= lights[j, LX_TYPE] == LIGHT_AREA
        soft |= lights[j, LX_TYPE] == LIGHT_AREA and lights[j, LX_SHADOW] >= F(0)
    return areas, soft


@njit(fastmath=FASTMATH, **INTERNAL)
def _bilerp(c, i0, j0, wt, wr):
    # column c of the table between rows i0, i0 + 1 (weight wt) and j0, j0 + 1 (weight wr)
    a = (1.0 - wr) * LTC_GGX[i0, j0, c] + wr * LTC_GGX[i0, j0 + 1, c]
    b = (1.0 - wr) * LTC_GGX[i0 + 1, j0, c] + wr * LTC_GGX[i0 + 1, j0 + 1, c]
    return (1.0 - wt) * a + wt * b


@njit(fastmath=FASTMATH, **INTERNAL)
def ggx_lookup(cos_v, rough):
    """(m00, m02, m11, m20, norm, fres) at view angle acos(cos_v) and perceptual roughness
    rough (in [R_MIN_G, 1]): bilinear in the table, the first three divided by a = rough²."""
    th = math.acos(min(max(cos_v, 0.0), 1.0))
    x = min(th / THETA_MAX_G, 1.0) * (NT_G - 1)
    i0 = min(np.int64(x), NT_G - 2)
    wt = x - i0
    y = min(max((rough - R_MIN_G) / (1.0 - R_MIN_G), 0.0), 1.0) * (NR_G - 1)
    j0 = min(np.int64(y), NR_G - 2)
    wr = y - j0
    ia = 1.0 / (rough * rough)
    return (_bilerp(0, i0, j0, wt, wr) * ia, _bilerp(1, i0, j0, wt, wr) * ia,
            _bilerp(2, i0, j0, wt, wr) * ia, _bilerp(3, i0, j0, wt, wr),
            _bilerp(4, i0, j0, wt, wr), _bilerp(5, i0, j0, wt, wr))


@njit(_nrt=False, cache=True, fastmath=FASTMATH, error_model="numpy")
def shade_area_pbr(m, pos, nrm, f, face_normals, kd, mra, lights, eye, smap, sinfo, rgb):
    """rgb[:, :m] += the area lights' (rows of type LIGHT_AREA) pbr terms (module docstring):
    kd (3, >= m) base colour, mra rows metallic, roughness. smap/sinfo None: no soft shadows
    (compiled out; f, face_normals None too), else a row with LX_SHADOW >= 0 has its terms
    scaled by soft_visibility (f: each sample's triangle, face_normals[f] its geometric normal)."""
    ex, ey, ez = np.float64(eye[0]), np.float64(eye[1]), np.float64(eye[2])
    for j in range(lights.shape[0]):
        L = lights[j]
        if L[LX_TYPE] != LIGHT_AREA:
            continue
        cx, cy, cz, lnx, lny, lnz, wx, wy, wz, hx, hy, hz, two, nonzero = rect_of(L)
        if not nonzero:
            continue                        # zero area: exactly nothing
        soft = False
        if smap is not None:
            soft = L[LX_SHADOW] >= F(0)
        for k in range(m):
            lit, px, py, pz, dx, dy, dz, _, nx, ny, nz = facing(k, pos, nrm, cx, cy, cz, lnx, lny,
                                                                lnz, two)
            if not lit:
                continue
            vx, vy, vz = ex - px, ey - py, ez - pz
            vl = math.sqrt(vx * vx + vy * vy + vz * vz)
            vi = 1.0 / vl if vl > 1e-30 else 0.0
            vx, vy, vz = vx * vi, vy * vi, vz * vi
            q = corners_of(dx, dy, dz, wx, wy, wz, hx, hy, hz)
            e = abs(0.5 * clipped_sum(q, nx, ny, nz))
            rough = min(max(np.float64(mra[1, k]), PBR_MIN_ROUGHNESS), 1.0)
            cv, tx, ty, tz, bx, by, bz = view_frame(nx, ny, nz, vx, vy, vz)
            m00, m02, m11, m20, norm, fres = ggx_lookup(cv, rough)
            s = ltc_polygon(q, (tx, ty, tz, bx, by, bz, nx, ny, nz),
                            (m00, m02, m11, m20)) * INV_2PI
            cover = min(max(s, 0.0), 1.0)   # the share of the lobe the light covers
            if soft:
                g = f[k]
                a2 = rough * rough * rough * rough
                vd, vs = soft_visibility((px, py, pz), (nx, ny, nz),
                                         (face_normals[g, 0], face_normals[g, 1],
                                          face_normals[g, 2]), (vx, vy, vz), a2, L, smap, sinfo)
                e *= np.float64(vd)
                s *= np.float64(vs)
            # Schlick's F of the diffuse mix, at the direction of the light's centre
            dl = math.sqrt(dx * dx + dy * dy + dz * dz)
            di = 1.0 / dl if dl > 1e-300 else 0.0
            hcx, hcy, hcz = dx * di + vx, dy * di + vy, dz * di + vz
            hl = math.sqrt(hcx * hcx + hcy * hcy + hcz * hcz)
            vdh = min(max((vx * hcx + vy * hcy + vz * hcz) / hl, 0.0), 1.0) if hl > 1e-30 else 0.0
            xw = 1.0 - vdh
            fw = xw * xw * xw * xw * xw
            met = np.float64(mra[0, k])
            for c in range(3):
                base = np.float64(kd[c, k])
                f0 = 0.04 * (1.0 - met) + base * met
                dif = (1.0 - (f0 + (1.0 - f0) * fw)) * base * (1.0 - met) * INV_PI * e
                spc = (f0 * norm + (1.0 - f0) * (cover * fres + (1.0 - cover) * norm * fw)) * s
                add = min(L[LX_R + c] * F(dif + spc), F(1e30))
                rgb[c, k] = min(rgb[c, k] + add, F(1e37))


_HEAD = (I64, F32_2, F32_2)
_MID = (F32_2, F32_2, F32_2, F32_1)
S_AREA_PBR = st.declare("area_pbr.shade_area_pbr", shade_area_pbr,
                        _HEAD + (NONE, NONE) + _MID + (NONE, NONE, F32_2))
S_AREA_PBR_SOFT = st.declare("area_pbr.shade_area_pbr/soft", shade_area_pbr,
                             _HEAD + (I64_1, F32_2) + _MID + (F32_1, F64_2, F32_2))

