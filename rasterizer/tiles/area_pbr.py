"""`shader: pbr` under rectangle area lights: the exact clipped polygon integral for the Lambert
term, linearly transformed cosines (Heitz et al. 2016) fitted to the GGX lobe for the specular
one, with the soft shadows of rasterizer.tiles.area_light.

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
              integral of the transformed polygon / 2π (area_light.ltc_polygon), as for
              Blinn-Phong. Fresnel: the paper's lobe average fres/norm holds when the light
              covers the whole lobe (S = 1); a light that covers little of it (S → 0, the
              point-light limit) sees Schlick's weight w_c = (1 − v·h_c)^5 of its centre's
              direction instead, so the two are mixed by S (on the accuracy study's softbox
              this cuts a dielectric's specular error about threefold; docs/accuracy.md).

With a soft shadow (AreaShadow) the two terms are scaled by area_light.soft_visibility's lit
shares, the specular one weighted by D·Vis·(n·l) (area_light.ggx_weight). Hard cases as for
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
from rasterizer.core.limits import LX_R, LX_SHADOW, LX_TYPE, PBR_MIN_ROUGHNESS
from rasterizer.core.stages import F32_1, F32_2, F64_2, I64, I64_1, NONE
from rasterizer.prepare.area_lights import LTC_GGX, NR_G, NT_G, R_MIN_G, THETA_MAX_G
from rasterizer.scene.lights import LIGHT_AREA
from rasterizer.tiles.area_light import (clipped_sum, corners_of, facing, ltc_polygon, rect_of,
                                         soft_visibility, view_frame)

F = np.float32
FASTMATH = {"contract"}      # why not more: see shade.py
INV_2PI = 1.0 / (2.0 * math.pi)
INV_PI = 1.0 / math.pi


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
            s = ltc_polygon(q, tx, ty, tz, bx, by, bz, nx, ny, nz, m00, m02, m11, m20) * INV_2PI
            cover = min(max(s, 0.0), 1.0)   # the share of the lobe the light covers
            if soft:
                g = f[k]
                a2 = rough * rough * rough * rough
                vd, vs = soft_visibility(px, py, pz, nx, ny, nz, face_normals[g, 0],
                                         face_normals[g, 1], face_normals[g, 2], vx, vy, vz, 0.0,
                                         a2, True, L, smap, sinfo)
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

