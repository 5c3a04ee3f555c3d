"""`shader: pbr`: the glTF 2.0 metallic-roughness BRDF (specification, appendix B) under every
light type of rasterizer.lighting, with its shadow-map lookups.

Per sample, with base colour b (kd: factor x texture x vertex colour), metallic m, perceptual
roughness r (clamped to [PBR_MIN_ROUGHNESS, 1], as the Khronos sample viewers do: a = r² = 0
is a delta lobe), occlusion o and emissive e; n, v, l, h unit vectors; E what arrives from the
light (lighting.py: I/r², irradiance, the spot cone, the lit share of the shadow taps):

    c_diff = b·(1 − m)          F0 = 0.04·(1 − m) + b·m        a = r²
    F   = F0 + (1 − F0)·(1 − v·h)^5                                  (Schlick)
    D   = a² / (π·((n·h)²·(a² − 1) + 1)²)                            (GGX / Trowbridge-Reitz)
    Vis = 0.5 / (n·l·√((n·v)²(1 − a²) + a²) + n·v·√((n·l)²(1 − a²) + a²))
                                                            (Smith height-correlated, 0 if 0/0)
    L   = Ia·c_diff·o + e + Σ_lights [(1 − F)·c_diff/π + F·D·Vis]·E·(n·l)

n·l, n·v, n·h, v·h are clamped to [0, 1]. The ambient term is the renderer's one ambient
intensity Ia on the diffuse colour, scaled by occlusion (glTF's occlusion applies to indirect
light only). The 1/π of the Lambert lobe makes a white surface under E = 1 give 1/π, as glTF
viewers (and pyrender) do: a scene lit for Blinn-Phong, which has no 1/π, looks about π times
darker with pbr. The float64 twin is rasterizer.oracle.shade.pbr_terms.

Compiled only when a material uses it: the two stages (with and without shadow maps) are in a
frame's stage table only then (tiles.stages_for), so scenes without pbr compile nothing here.
Shadow maps are looked up as Blinn-Phong looks them up (lighting.shadow_block: the bilinear 2x2
filter for pcf 2, the boxes for 1/3/5). Area lights (rows of type LIGHT_AREA) are skipped here:
shade_pbr_lit adds them afterwards with rasterizer.tiles.area_pbr's own stage (LTC GGX), called
and compiled only when the table holds one.
"""
from rasterizer.core import env as _env  # noqa: F401

import math

import numpy as np
from numba import njit

from rasterizer.core import stages as st
from rasterizer.core.jit import INTERNAL
from rasterizer.core.limits import (LX_COS_INNER, LX_COS_OUTER, LX_DX, LX_DY, LX_DZ, LX_PX,
                                    LX_PY, LX_PZ, LX_R, LX_SHADOW, LX_TYPE, PBR_MIN_ROUGHNESS)
from rasterizer.core.stages import F32_1, F32_2, F64_2, NONE
from rasterizer.scene.lights import LIGHT_AREA, LIGHT_DIRECTIONAL, LIGHT_SPOT
from rasterizer.tiles.area_pbr import S_AREA_PBR, S_AREA_PBR_SOFT, area_flags
from rasterizer.tiles.lighting import shadow_block, unit_nv
from rasterizer.tiles.shade import SURFACE

F = np.float32
FASTMATH = {"contract"}      # why not more: see shade.py
INV_PI = F(1.0 / math.pi)


@njit(fastmath=FASTMATH, **INTERNAL)
def _to_light(L, directional, pos, k):
    """Sample k's unit vector towards light row L (against a directional light's travel), and
    r² (1 for a directional light); the zero vector when the light sits on the sample."""
    if directional:
        return -L[LX_DX], -L[LX_DY], -L[LX_DZ], F(1)
    lx = L[LX_PX] - pos[0, k]
    ly = L[LX_PY] - pos[1, k]
    lz = L[LX_PZ] - pos[2, k]
    r2 = lx * lx + ly * ly + lz * lz
    linv = F(1) / F(math.sqrt(r2)) if r2 > F(1e-30) else F(0)
    return lx * linv, ly * linv, lz * linv, r2


@njit(fastmath=FASTMATH, **INTERNAL)
def _setup(m, pos, nrm, kd, mra, em, ambient, eye, blk):
    """blk rows 0-5 <- unit n and v of samples :m; rows 6-8 <- Ia·c_diff·o + e."""
    unit_nv(m, pos, nrm, eye, blk)
    for k in range(m):
        d = F(1) - mra[0, k]
        o = mra[2, k]
        for c in range(3):
            blk[6 + c, k] = ambient[c] * kd[c, k] * d * o + em[c, k]


@njit(fastmath=FASTMATH, **INTERNAL)
def _arrival(m, pos, L, shadowed, Sh):
    """Sh[:m] <- what arrives from light row L over its intensity: 1 (directional) or 1/r², the
    spot cone's smoothstep, times the lit share of the shadow taps already in Sh (shadowed)."""
    directional = L[LX_TYPE] == LIGHT_DIRECTIONAL
    spot = L[LX_TYPE] == LIGHT_SPOT
    co, ci = L[LX_COS_OUTER], L[LX_COS_INNER]
    cone_inv = F(1) / (ci - co) if ci > co else F(0)
    for k in range(m):
        lx, ly, lz, r2 = _to_light(L, directional, pos, k)
        att = F(1) if directional else (F(1) / r2 if r2 > F(1e-30) else F(0))
        if spot:
            cd = -(lx * L[LX_DX] + ly * L[LX_DY] + lz * L[LX_DZ])
            t = min(max((cd - co) * cone_inv, F(0)), F(1)) if ci > co else (
                F(1) if cd >= co else F(0))
            att *= t * t * (F(3) - F(2) * t)
        Sh[k] = att * Sh[k] if shadowed else att


@njit(fastmath=FASTMATH, **INTERNAL)
def _add_light(m, pos, L, kd, mra, blk):
    """blk rows 6-8 += [(1 − F)·c_diff/π + F·D·Vis]·E·(n·l) of light row L, E = I·blk[9]."""
    directional = L[LX_TYPE] == LIGHT_DIRECTIONAL
    eps = F(1e-30)
    for k in range(m):
        lx, ly, lz, _ = _to_light(L, directional, pos, k)
        nx, ny, nz = blk[0, k], blk[1, k], blk[2, k]
        vx, vy, vz = blk[3, k], blk[4, k], blk[5, k]
        ndl = min(max(nx * lx + ny * ly + nz * lz, F(0)), F(1))
        ndv = min(max(nx * vx + ny * vy + nz * vz, F(0)), F(1))
        hx, hy, hz = lx + vx, ly + vy, lz + vz
        h2 = hx * hx + hy * hy + hz * hz
        hinv = F(1) / F(math.sqrt(h2)) if h2 > eps else F(0)
        ndh = min(max((nx * hx + ny * hy + nz * hz) * hinv, F(0)), F(1))
        vdh = min(max((vx * hx + vy * hy + vz * hz) * hinv, F(0)), F(1))
        met = mra[0, k]
        rough = min(max(mra[1, k], F(PBR_MIN_ROUGHNESS)), F(1))
        a = rough * rough
        a2 = a * a
        dd = ndh * ndh * (a2 - F(1)) + F(1)
        D = a2 * INV_PI / (dd * dd)
        gv = ndl * F(math.sqrt(ndv * ndv * (F(1) - a2) + a2))
        gl = ndv * F(math.sqrt(ndl * ndl * (F(1) - a2) + a2))
        den = gv + gl
        vis = F(0.5) / den if den > F(0) else F(0)
        x = F(1) - vdh
        x2 = x * x
        fw = x2 * x2 * x                      # (1 - v·h)^5
        spec = D * vis
        e = blk[9, k] * ndl
        for c in range(3):
            base = kd[c, k]
            f0 = F(0.04) * (F(1) - met) + base * met
            fr = f0 + (F(1) - f0) * fw
            lobe = (F(1) - fr) * base * (F(1) - met) * INV_PI + fr * spec
            blk[6 + c, k] += lobe * min(L[LX_R + c] * e, F(1e30))


@njit(_nrt=False, cache=True, fastmath=FASTMATH, error_model="numpy")
def shade_pbr(m, surf, mra, em, ambient, lights, eye, smap, sinfo, blk, rgb):
    """L (module docstring) for samples :m -> rgb. surf: the block's shade.Surface (its kd the
    base colour); mra rows
    metallic, roughness, occlusion; em (3, >= m) emissive; smap/sinfo None: no light has a
    shadow map (the lookup is compiled out). blk (12, >= m) scratch: unit n, v (rows 0-5), the
    sum (6-8), what arrives (9), the shadow lookup's (10, 11; and rgb row 0 until the end)."""
    pos, nrm, f, face_normals, kd = surf
    _setup(m, pos, nrm, kd, mra, em, ambient, eye, blk)
    for j in range(lights.shape[0]):
        L = lights[j]
        if L[LX_TYPE] == LIGHT_AREA:         # shade_pbr_lit adds these (tiles.area_pbr)
            continue
        shadowed = False
        if smap is not None:
            shadowed = L[LX_SHADOW] >= F(0)
        if shadowed:
            shadow_block(m, pos, f, face_normals, L, smap, sinfo, blk[10], blk[11], rgb[0],
                         blk[9])
        _arrival(m, pos, L, shadowed, blk[9])
        _add_light(m, pos, L, kd, mra, blk)
    for c in range(3):
        for k in range(m):
            rgb[c, k] = min(blk[6 + c, k], F(1e37))


_HEAD = (st.I64, SURFACE, F32_2, F32_2, F32_1, F32_2, F32_1)
S_PBR = st.declare("pbr.shade_pbr", shade_pbr, _HEAD + (NONE, NONE, F32_2, F32_2))
S_PBR_SHADOWS = st.declare("pbr.shade_pbr/shadows", shade_pbr,
                           _HEAD + (F32_1, F64_2, F32_2, F32_2))


@njit(**INTERNAL)
def shade_pbr_lit(tab, m, surf, mra, em, ambient, mats, blk, rgb):
    """The tile loop's call: the variant of shade_pbr for this frame (shadow maps or not; the
    light table, eye and maps from mats, the frame's prepare.pack.Materials), then the area
    lights' stage (tiles.area_pbr; its soft-shadow variant) when the table holds one."""
    lights, eye, smap, sinfo = mats.lights, mats.eye, mats.shadow_maps, mats.map_table
    pos, nrm, f, face_normals, kd = surf
    if smap.shape[0] > 0:
        st.invoke(tab, S_PBR_SHADOWS, (m, surf, mra, em, ambient, lights, eye, smap, sinfo, blk,
                                       rgb))
    else:
        st.invoke(tab, S_PBR, (m, surf, mra, em, ambient, lights, eye, None, None, blk, rgb))
    areas, soft = area_flags(lights)
    if areas and soft and smap.shape[0] > 0:
        st.invoke(tab, S_AREA_PBR_SOFT, (m, pos, nrm, f, face_normals, kd, mra, lights, eye, smap,
                                         sinfo, rgb))
    elif areas:
        st.invoke(tab, S_AREA_PBR, (m, pos, nrm, None, None, kd, mra, lights, eye, None, None,
                                    rgb))


def slots_for(shadows, areas=False, soft=False) -> list:
    """The pbr stages a frame with pbr materials calls (areas: it has area lights; soft: one
    of them has a soft shadow)."""
    out = [S_PBR_SHADOWS if shadows else S_PBR]
    if areas:
        out.append(S_AREA_PBR_SOFT if soft and shadows else S_AREA_PBR)
    return sorted(out)
