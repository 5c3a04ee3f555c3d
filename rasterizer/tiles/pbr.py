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
Area lights (rows of type LIGHT_AREA) do not light pbr materials: they are skipped.
"""
from rasterizer.core import env as _env  # noqa: F401

import math

import numpy as np
from numba import njit

from rasterizer.core import stages as st
from rasterizer.core.jit import INTERNAL
from rasterizer.core.limits import (LX_B, LX_COS_INNER, LX_COS_OUTER, LX_DX, LX_DY, LX_DZ, LX_G, LX_PX,
                                    LX_PY, LX_PZ, LX_R, LX_SHADOW, LX_TYPE, PBR_MIN_ROUGHNESS)
from rasterizer.core.stages import F32_1, F32_2, F64_2, I64_1, NONE
from rasterizer.scene.lights import LIGHT_AREA, LIGHT_DIRECTIONAL, LIGHT_SPOT
from rasterizer.tiles.lighting import shadow_visibility

F = np.float32
FASTMATH = {"contract"}      # why not more: see shade.py
INV_PI = F(1.0 / math.pi)


@njit(_nrt=False, cache=True, fastmath=FASTMATH, error_model="numpy")
def shade_pbr(m, pos, nrm, f, face_normals, kd, mra, em, ambient, lights, eye, smap, sinfo, blk,
              rgb):
    """L (module docstring) for samples :m -> rgb. kd (3, >= m) base colour; mra rows
    metallic, roughness, occlusion; em (3, >= m) emissive; smap/sinfo None: no light has a
    shadow map (the lookup is compiled out). blk (12, >= m) scratch."""
    nl = lights.shape[0]
    eps = F(1e-30)
    Nx, Ny, Nz, Vx, Vy, Vz = blk[0], blk[1], blk[2], blk[3], blk[4], blk[5]
    R, G, B, Sh = blk[6], blk[7], blk[8], blk[9]
    for k in range(m):
        nx, ny, nz = nrm[0, k], nrm[1, k], nrm[2, k]
        n2 = nx * nx + ny * ny + nz * nz
        ninv = F(1) / F(math.sqrt(n2)) if n2 > eps else F(0)
        Nx[k], Ny[k], Nz[k] = nx * ninv, ny * ninv, nz * ninv
        vx, vy, vz = eye[0] - pos[0, k], eye[1] - pos[1, k], eye[2] - pos[2, k]
        v2 = vx * vx + vy * vy + vz * vz
        vinv = F(1) / F(math.sqrt(v2)) if v2 > eps else F(0)
        Vx[k], Vy[k], Vz[k] = vx * vinv, vy * vinv, vz * vinv
        d = F(1) - mra[0, k]
        o = mra[2, k]
        R[k] = ambient[0] * kd[0, k] * d * o + em[0, k]
        G[k] = ambient[1] * kd[1, k] * d * o + em[1, k]
        B[k] = ambient[2] * kd[2, k] * d * o + em[2, k]
    for j in range(nl):
        L = lights[j]
        typ = L[LX_TYPE]
        if typ == LIGHT_AREA:                # area lights do not light pbr materials (yet)
            continue
        I0, I1, I2 = L[LX_R], L[LX_G], L[LX_B]
        px, py, pz = L[LX_PX], L[LX_PY], L[LX_PZ]
        dx, dy, dz = L[LX_DX], L[LX_DY], L[LX_DZ]
        directional = typ == LIGHT_DIRECTIONAL
        spot = typ == LIGHT_SPOT
        co, ci = L[LX_COS_OUTER], L[LX_COS_INNER]
        cone_inv = F(1) / (ci - co) if ci > co else F(0)
        shadowed = False
        if smap is not None:
            shadowed = L[LX_SHADOW] >= F(0)
        for k in range(m):
            if directional:
                lx, ly, lz = -dx, -dy, -dz
                att = F(1)
            else:
                lx = px - pos[0, k]
                ly = py - pos[1, k]
                lz = pz - pos[2, k]
                r2 = lx * lx + ly * ly + lz * lz
                ok = r2 > eps
                rs = r2 if ok else F(1)
                linv = F(1) / F(math.sqrt(rs))
                att = F(1) / rs if ok else F(0)
                lx, ly, lz = lx * linv, ly * linv, lz * linv
                if spot:
                    cd = -(lx * dx + ly * dy + lz * dz)
                    t = min(max((cd - co) * cone_inv, F(0)), F(1)) if ci > co else (
                        F(1) if cd >= co else F(0))
                    att *= t * t * (F(3) - F(2) * t)
            Sh[k] = att
            if shadowed:
                g = f[k]
                cos_t = abs(face_normals[g, 0] * lx + face_normals[g, 1] * ly
                            + face_normals[g, 2] * lz)
                Sh[k] = att * shadow_visibility(np.float64(pos[0, k]), np.float64(pos[1, k]),
                                                np.float64(pos[2, k]), cos_t, L, smap, sinfo)
        for k in range(m):
            if directional:
                lx, ly, lz = -dx, -dy, -dz
            else:
                lx = px - pos[0, k]
                ly = py - pos[1, k]
                lz = pz - pos[2, k]
                r2 = lx * lx + ly * ly + lz * lz
                linv = F(1) / F(math.sqrt(r2)) if r2 > eps else F(0)
                lx, ly, lz = lx * linv, ly * linv, lz * linv
            nx, ny, nz = Nx[k], Ny[k], Nz[k]
            vx, vy, vz = Vx[k], Vy[k], Vz[k]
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
            e = Sh[k] * ndl
            for c in range(3):
                base = kd[c, k]
                f0 = F(0.04) * (F(1) - met) + base * met
                fr = f0 + (F(1) - f0) * fw
                lobe = (F(1) - fr) * base * (F(1) - met) * INV_PI + fr * spec
                ic = I0 if c == 0 else (I1 if c == 1 else I2)
                val = lobe * min(ic * e, F(1e30))
                if c == 0:
                    R[k] += val
                elif c == 1:
                    G[k] += val
                else:
                    B[k] += val
    for k in range(m):
        rgb[0, k] = min(R[k], F(1e37))
        rgb[1, k] = min(G[k], F(1e37))
        rgb[2, k] = min(B[k], F(1e37))


_HEAD = (st.I64, F32_2, F32_2, I64_1, F32_2, F32_2, F32_2, F32_2, F32_1, F32_2, F32_1)
S_PBR = st.declare("pbr.shade_pbr", shade_pbr, _HEAD + (NONE, NONE, F32_2, F32_2))
S_PBR_SHADOWS = st.declare("pbr.shade_pbr/shadows", shade_pbr,
                           _HEAD + (F32_1, F64_2, F32_2, F32_2))


@njit(**INTERNAL)
def shade_pbr_lit(tab, m, pos, nrm, f, face_normals, kd, mra, em, ambient, lights, eye, smap,
                  sinfo, blk, rgb):
    """The tile loop's call: the variant of shade_pbr for this frame (shadow maps or not)."""
    if smap.shape[0] > 0:
        st.invoke(tab, S_PBR_SHADOWS, (m, pos, nrm, f, face_normals, kd, mra, em, ambient,
                                       lights, eye, smap, sinfo, blk, rgb))
    else:
        st.invoke(tab, S_PBR, (m, pos, nrm, f, face_normals, kd, mra, em, ambient, lights, eye,
                               None, None, blk, rgb))


def slots_for(shadows) -> list:
    """The pbr stage a frame with pbr materials calls."""
    return [S_PBR_SHADOWS if shadows else S_PBR]
