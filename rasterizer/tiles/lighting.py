"""Blinn-Phong under point, directional and spot lights, with shadow-map lookups (PCF + bias).

The tile loop (rasterizer.tiles.loop) shades a block of one material here when the scene has a light
other than an unshadowed point light; a scene of unshadowed point lights keeps the seed's kernel
(shade.shade_blinn_phong) and never compiles or loads this module's stages. Per light j (a row
of the light table, limits.LX_*), for every sample of the block:

    l, E = the unit direction to the light and the light arriving at the surface:
        point        l = (p_L - x)/r,  E = I / r²
        directional  l = -d,           E = irradiance
        spot         l = (p_L - x)/r,  E = I / r² · smoothstep(cos θo, cos θi, -l·d)
    E *= V, the lit share of the shadow-map taps (1 without a shadow map)
    L += kd·E·max(0, n·l) + ks·E·max(0, n·h)^p,  h = normalize(l + v)

The shadow lookup projects the shading point into the light's map (the cube face of its major
axis for a point light) and compares the map's texels with the sample's own depth minus the bias
    b = texel(d) · (bias + slope_bias · (pcf + 1)/2 · tan θ),
texel(d) the map's texel size in world units at depth d, θ the angle between the geometric
normal and l (tan θ capped at limits.MAX_SLOPE_TAN). (pcf + 1)/2 is the filter's reach in texels:
the slope term covers the surface's depth change across the texels the filter reads; the
constant term the map's rasterization and float32 rounding. Projection and bias are float64 (a
1e4-unit scene has float32 positions good to 1e-3), folded once into a float32 reference depth
compared with the float32 map (whose values carry that rounding already). The filters:
    pcf 2      (the default) bilinear-weighted 2x2: the four texels whose centres surround the
               point, weighted as a GPU's comparison-filtered fetch; computed per block in
               vector loops (shadow_block_bilinear);
    pcf 1/3/5  the lit share of the 1, 3x3 or 5x5 texels around the point's texel, per sample
               (shadow_visibility): softer, dearer.

Rows of area lights (LIGHT_AREA) are skipped here: shade_lit adds them afterwards with
rasterizer.tiles.area_light's own stage, called only when the table holds one.

Every result depends only on its own sample's inputs, so the image is the same for any thread
count and tile size; the maps are rendered before the tile loop (rasterizer.frame.shadows).
"""
from rasterizer.core import env as _env  # noqa: F401

import math

import numpy as np
from numba import njit

from rasterizer.core import stages as st
from rasterizer.tiles import area_light
from rasterizer.tiles.area_light import S_AREA, S_AREA_DIFFUSE, S_AREA_DIFFUSE_SOFT, S_AREA_SOFT
from rasterizer.core.jit import INTERNAL
from rasterizer.core.limits import (LX_B, LX_BIAS, LX_COS_INNER, LX_COS_OUTER, LX_DX, LX_DY, LX_DZ, LX_G,
                                    LX_PCF, LX_PX, LX_PY, LX_PZ, LX_R, LX_COLUMNS, LX_SHADOW,
                                    LX_SLOPE, LX_TYPE, MAX_SLOPE_TAN, SM_COLUMNS, SM_DEPTH,
                                    SM_OFFSET, SM_RES, SM_TEXEL_A, SM_TEXEL_B)
from rasterizer.tiles.shade import (SURFACE, add_diffuse, add_specular, bias_ref, half_cos,
                                    spec_pow_block)
from rasterizer.scene.lights import (LIGHT_AREA, LIGHT_DIRECTIONAL, LIGHT_POINT, LIGHT_SPOT,
                                     light_key as _one_key)
from rasterizer.core.stages import F32, F32_1, F32_2, F64_2, NONE
from rasterizer.prepare.pack import LightTables

F = np.float32
FASTMATH = {"contract"}      # why not more: see shade.py


@njit(fastmath=FASTMATH, **INTERNAL)
def cube_face(vx, vy, vz):
    """The cube-map face of direction v (light -> point): 2 * major axis + (component < 0);
    ties go to the lower axis, as in shadows.cube_faces."""
    ax, ay, az = abs(vx), abs(vy), abs(vz)
    if ax >= ay and ax >= az:
        return 0 if vx >= 0 else 1
    if ay >= az:
        return 2 if vy >= 0 else 3
    return 4 if vz >= 0 else 5


@njit(fastmath=FASTMATH, **INTERNAL)
def shadow_visibility(x, y, z, cos_t, light, smap, sinfo):
    """Lit share in [0, 1] of the shadow taps of world point (x, y, z) (float64) under light row
    `light`; cos_t = |n_geometric · l|. A point outside its map's frustum is lit (a spot's cone
    and a fitted directional map cover every point that light reaches)."""
    m = np.int64(light[LX_SHADOW])
    if light[LX_TYPE] == LIGHT_POINT:
        m += cube_face(x - light[LX_PX], y - light[LX_PY], z - light[LX_PZ])
    row = sinfo[m]
    cw = row[12] * x + row[13] * y + row[14] * z + row[15]
    if not cw > 0.0:
        return F(1)
    cx = (row[0] * x + row[1] * y + row[2] * z + row[3]) / cw
    cy = (row[4] * x + row[5] * y + row[6] * z + row[7]) / cw
    d = row[SM_DEPTH] * x + row[SM_DEPTH + 1] * y + row[SM_DEPTH + 2] * z + row[SM_DEPTH + 3]
    res = np.int64(row[SM_RES])
    # texel coordinates as the rasterizer's pixels: x right, row 0 at the top (geometry.viewport)
    u = (cx * 0.5 + 0.5) * res
    v = (0.5 - cy * 0.5) * res
    if not (u >= 0.0 and u < res and v >= 0.0 and v < res):
        return F(1)
    c = min(max(np.float64(cos_t), 0.0), 1.0)
    s = math.sqrt(max(1.0 - c * c, 0.0))
    tan_t = s / c if s < MAX_SLOPE_TAN * c else MAX_SLOPE_TAN
    pcf = np.int64(light[LX_PCF])
    texel = row[SM_TEXEL_A] + row[SM_TEXEL_B] * d
    # the filter's reach in texels, (pcf + 1)/2: r + 1 for a (2r+1)^2 box, 1.5 for the bilinear
    # 2x2 (its taps lie within one texel of the point in x and in y)
    reach = 0.5 * np.float64(pcf + 1)
    bias = texel * (np.float64(light[LX_BIAS]) + np.float64(light[LX_SLOPE]) * reach * tan_t)
    # the bias folded into the reference depth once, then float32 compares against the map
    ref = F(d - bias)
    off = np.int64(row[SM_OFFSET])
    return pcf_box(np.int64(u), np.int64(v), pcf // 2, res, off, ref, smap)


@njit(fastmath=FASTMATH, **INTERNAL)
def pcf_box(i0, j0, r, res, off, ref, smap):
    """The lit share of the (2r+1)^2 texels around texel (i0, j0) (clamped to the map's edge)."""
    lit = 0
    for dj in range(-r, r + 1):
        jj = min(max(j0 + dj, 0), res - 1)
        base = off + jj * res
        for di in range(-r, r + 1):
            ii = min(max(i0 + di, 0), res - 1)
            if ref <= smap[base + ii]:
                lit += 1
    n = (2 * r + 1) * (2 * r + 1)
    return F(lit) / F(n)


@njit(fastmath=FASTMATH, **INTERNAL)
def shadow_block_bilinear(m, pos, f, face_normals, L, smap, sinfo, U, V, T, out):
    """out[k] <- the lit share of samples 0..m-1 of a block under light row L with the bilinear
    2x2 filter (L[LX_PCF] == 2), in passes over the block so that the arithmetic runs in vector
    loops: (1) cos_t per sample (the face normal gathered; l as shade_lights computes it) into
    out; (2) branch-free, vectorized: the projection into the map (a point light's cube face by
    selects from the major axis, see _cube_uvd), the bias folded into the float32 reference
    depth, u and v (float32 texel coordinates, -1 outside the map) into U and V, the reference
    into out, the face's first texel into T; (3) the taps' index and weights (_tap_index,
    vectorized); (4) the four taps (scalar gathers: Zen 2's vector gathers are slower) and
    their bilinear weights (_tap_blend). U, V, T: float32 scratch rows of >= m (T holds int32s)."""
    m0 = np.int64(L[LX_SHADOW])
    point = L[LX_TYPE] == LIGHT_POINT
    px, py, pz = L[LX_PX], L[LX_PY], L[LX_PZ]
    face_cos(m, pos, f, face_normals, L, out)
    row = sinfo[m0]
    res = np.int64(row[SM_RES])              # every face of a cube has the same size
    resf = np.float64(res)
    bias0 = np.float64(L[LX_BIAS])
    slope = np.float64(L[LX_SLOPE]) * 1.5    # the filter's reach, (pcf + 1)/2 = 1.5 texels
    ta, tb = row[SM_TEXEL_A], row[SM_TEXEL_B]
    # texel index within the light's maps: < 6 * MAX_SHADOW_RESOLUTION^2 < 2^31
    I = T.view(np.int32)
    if point:
        qx, qy, qz = np.float64(px), np.float64(py), np.float64(pz)
        # a cube face's projection is its view's signed axis permutation and the shared
        # perspective: P00 and P11 are face 0's (+X: view x = z, view y = y) vp[0, 2], vp[1, 1]
        p00, p11 = row[2], row[5]
        face_size = np.int32(res * res)      # the faces lie one after another (frame.shadows)
        for k in range(m):
            xv, yv, d, face = _cube_uvd(np.float64(pos[0, k]) - qx, np.float64(pos[1, k]) - qy,
                                        np.float64(pos[2, k]) - qz)
            dv = d if d > 0.0 else 1.0
            u = (p00 * xv / dv * 0.5 + 0.5) * resf
            v = (0.5 - p11 * yv / dv * 0.5) * resf
            ok = d > 0.0 and u >= 0.0 and u < resf and v >= 0.0 and v < resf
            out[k] = bias_ref(out[k], d, ta, tb, bias0, slope)
            U[k] = F(u) if ok else F(-1)
            V[k] = F(v)
            I[k] = face * face_size
    else:
        r0, r1, r2, r3 = row[0], row[1], row[2], row[3]
        r4, r5, r6, r7 = row[4], row[5], row[6], row[7]
        w0, w1, w2, w3 = row[12], row[13], row[14], row[15]
        d0, d1, d2, d3 = row[SM_DEPTH], row[SM_DEPTH + 1], row[SM_DEPTH + 2], row[SM_DEPTH + 3]
        for k in range(m):
            x = np.float64(pos[0, k])
            y = np.float64(pos[1, k])
            z = np.float64(pos[2, k])
            cw = w0 * x + w1 * y + w2 * z + w3
            cwv = cw if cw > 0.0 else 1.0
            u = ((r0 * x + r1 * y + r2 * z + r3) / cwv * 0.5 + 0.5) * resf
            v = (0.5 - (r4 * x + r5 * y + r6 * z + r7) / cwv * 0.5) * resf
            d = d0 * x + d1 * y + d2 * z + d3
            ok = cw > 0.0 and u >= 0.0 and u < resf and v >= 0.0 and v < resf
            out[k] = bias_ref(out[k], d, ta, tb, bias0, slope)
            U[k] = F(u) if ok else F(-1)
            V[k] = F(v)
            I[k] = np.int32(0)
    _tap_index(m, res, U, V, I)
    _tap_blend(m, res, np.int64(row[SM_OFFSET]), I, U, V, smap, out)


@njit(fastmath=FASTMATH, **INTERNAL)
def _tap_index(m, res, U, V, I):
    """I[k] += the top-left tap's texel (j0 * res + i0), U[k] <- fx (-1 outside the map),
    V[k] <- fy, for shade.pcf_bilinear's taps and weights of (U, V) in float32 and int32 (exact:
    u - 0.5 and its floor and fraction are exact in float32 for u >= 0.5, and below that the
    clamped taps coincide). A tap past the edge clamps to it: there the pair's weight becomes 0
    (i0 = -1 -> 0) or 1 (i0 = res - 1 -> res - 2), which gives the clamped texel's 0/1 exactly, so
    the other taps are always I + 1, I + res, I + res + 1."""
    hi = np.int32(res - 2)
    r32 = np.int32(res)
    for k in range(m):
        u = U[k]
        ok = u >= F(0)
        s = (u if ok else F(0.5)) - F(0.5)
        t = (V[k] if ok else F(0.5)) - F(0.5)
        sf = np.floor(s)
        tf = np.floor(t)
        i0 = np.int32(sf)
        j0 = np.int32(tf)
        fx = F(0) if i0 < np.int32(0) else (F(1) if i0 > hi else s - sf)
        fy = F(0) if j0 < np.int32(0) else (F(1) if j0 > hi else t - tf)
        I[k] = I[k] + min(max(j0, np.int32(0)), hi) * r32 + min(max(i0, np.int32(0)), hi)
        U[k] = fx if ok else F(-1)
        V[k] = fy


@njit(fastmath=FASTMATH, **INTERNAL)
def _tap_blend(m, res, off, I, U, V, smap, out):
    """out[k] <- the bilinear 2x2 lit share of reference depth out[k] at _tap_index's taps
    (off: the light's first map; 1 where U[k] < 0, outside the map)."""
    for k in range(m):
        i = off + np.int64(I[k])
        ref = out[k]
        c00 = F(1) if ref <= smap[i] else F(0)
        c10 = F(1) if ref <= smap[i + 1] else F(0)
        c01 = F(1) if ref <= smap[i + res] else F(0)
        c11 = F(1) if ref <= smap[i + res + 1] else F(0)
        fx = U[k]
        fy = V[k]
        top = c00 + fx * (c10 - c00)
        bottom = c01 + fx * (c11 - c01)
        out[k] = top + fy * (bottom - top) if fx >= F(0) else F(1)


@njit(fastmath=FASTMATH, **INTERNAL)
def shadow_block(m, pos, f, face_normals, L, smap, sinfo, U, V, T, out):
    """out[k] <- the lit share of samples 0..m-1 of a block under light row L's shadow map with
    its filter: the bilinear 2x2 (pcf 2) in block passes (shadow_block_bilinear), the boxes per
    sample (shadow_visibility). Every shader's lookup (Blinn-Phong, pbr). U, V, T: float32
    scratch rows of >= m."""
    if L[LX_PCF] == F(2):
        shadow_block_bilinear(m, pos, f, face_normals, L, smap, sinfo, U, V, T, out)
        return
    face_cos(m, pos, f, face_normals, L, out)
    for k in range(m):
        out[k] = shadow_visibility(np.float64(pos[0, k]), np.float64(pos[1, k]),
                                   np.float64(pos[2, k]), out[k], L, smap, sinfo)


@njit(fastmath=FASTMATH, **INTERNAL)
def face_cos(m, pos, f, face_normals, L, out):
    """out[k] <- |cos| of the angle between sample k's face normal and the direction to light
    row L (l as shade_lights computes it): what the slope bias of a shadow lookup scales with."""
    directional = L[LX_TYPE] == LIGHT_DIRECTIONAL
    px, py, pz = L[LX_PX], L[LX_PY], L[LX_PZ]
    dx, dy, dz = L[LX_DX], L[LX_DY], L[LX_DZ]
    eps = F(1e-30)
    for k in range(m):
        if directional:
            lx, ly, lz = -dx, -dy, -dz
        else:
            lx, ly, lz = px - pos[0, k], py - pos[1, k], pz - pos[2, k]
            r2 = lx * lx + ly * ly + lz * lz
            linv = F(1) / F(math.sqrt(r2)) if r2 > eps else F(0)
            lx, ly, lz = lx * linv, ly * linv, lz * linv
        g = f[k]
        out[k] = abs(face_normals[g, 0] * lx + face_normals[g, 1] * ly + face_normals[g, 2] * lz)


@njit(fastmath=FASTMATH, **INTERNAL)
def _cube_uvd(vx, vy, vz):
    """(view x, view y, depth, face) of light -> point vector v on its cube face (cube_face's
    choice and ties; the faces' views as rasterizer.frame.shadows.CUBE_FACES makes them), by
    selects only."""
    ax, ay, az = abs(vx), abs(vy), abs(vz)
    on_x = ax >= ay and ax >= az
    on_y = not on_x and ay >= az
    # +X: (z, y, x)  -X: (-z, y, -x)  +Y: (x, z, y)  -Y: (-x, z, -y)  +Z: (-x, y, z)  -Z: (x, y, -z)
    xv = (vz if vx >= 0.0 else -vz) if on_x else ((vx if vy >= 0.0 else -vx) if on_y
                                                  else (-vx if vz >= 0.0 else vx))
    yv = vz if on_y else vy
    d = ax if on_x else (ay if on_y else az)
    neg = np.int32(1) if (vx < 0.0 if on_x else (vy < 0.0 if on_y else vz < 0.0)) else np.int32(0)
    face = (np.int32(0) if on_x else (np.int32(2) if on_y else np.int32(4))) + neg
    return xv, yv, d, face


@njit(fastmath=FASTMATH, **INTERNAL)
def unit_nv(m, pos, nrm, eye, blk):
    """blk rows 0-2 <- the unit normals of samples :m, rows 3-5 <- their unit directions to the
    eye (zero vectors stay zero). Every shader's first step (Blinn-Phong, pbr)."""
    eps = F(1e-30)
    # two loops: each vectorizes (few rows to check for overlap, see shade.shade_blinn_phong)
    for k in range(m):
        nx, ny, nz = nrm[0, k], nrm[1, k], nrm[2, k]
        n2 = nx * nx + ny * ny + nz * nz
        ninv = F(1) / F(math.sqrt(n2)) if n2 > eps else F(0)
        blk[0, k], blk[1, k], blk[2, k] = nx * ninv, ny * ninv, nz * ninv
    for k in range(m):
        vx, vy, vz = eye[0] - pos[0, k], eye[1] - pos[1, k], eye[2] - pos[2, k]
        v2 = vx * vx + vy * vy + vz * vz
        vinv = F(1) / F(math.sqrt(v2)) if v2 > eps else F(0)
        blk[3, k], blk[4, k], blk[5, k] = vx * vinv, vy * vinv, vz * vinv


@njit(fastmath=FASTMATH, **INTERNAL)
def _start_block(m, pos, nrm, ka, ambient, eye, blk):
    """blk rows N (unit normals), V (unit directions to the eye) and RGB = ka * Ia."""
    unit_nv(m, pos, nrm, eye, blk)
    for k in range(m):
        blk[6, k] = ka[0] * ambient[0]
        blk[7, k] = ka[1] * ambient[1]
        blk[8, k] = ka[2] * ambient[2]


@njit(_nrt=False, cache=True, fastmath=FASTMATH, error_model="numpy")
def shade_lights(m, surf, ka, ks, shininess, ambient, lights, eye, smap, sinfo, blk, rgb):
    """L = ka*Ia + sum_lights [ kd*E*max(0, n.l) + ks*E*max(0, n.h)^p ] (see the module
    docstring for l and E per light type, and the shadow factor).

    surf: the block's shade.Surface; each sample's triangle f (its geometric normal
    face_normals[f] sets the slope bias).
    ks None: no specular term (compiled out). smap/sinfo None: no light has a shadow map, the
    lookup is compiled out. blk (12, >= m) scratch; rows as shade.shade_blinn_phong, Spec
    holding the shadow factor until Att takes it; rgb's rows hold l (and the lookup's scratch)
    until the end."""
    pos, nrm, f, face_normals, kd = surf
    nl = lights.shape[0]
    pn = np.int64(shininess)
    frac = shininess - F(pn)
    eps = F(1e-30)
    R, G, B, Att, Ndh, Spec = blk[6], blk[7], blk[8], blk[9], blk[10], blk[11]
    Lx, Ly, Lz = rgb[0], rgb[1], rgb[2]      # free until the end (the lookup's T is rgb[0])
    _start_block(m, pos, nrm, ka, ambient, eye, blk)
    for j in range(nl):
        L = lights[j]
        typ = L[LX_TYPE]
        if typ == LIGHT_AREA:               # rasterizer.tiles.area_light's stage adds these
            continue
        I0, I1, I2 = L[LX_R], L[LX_G], L[LX_B]
        px, py, pz = L[LX_PX], L[LX_PY], L[LX_PZ]
        dx, dy, dz = L[LX_DX], L[LX_DY], L[LX_DZ]
        directional = typ == LIGHT_DIRECTIONAL
        spot = typ == LIGHT_SPOT
        co, ci = L[LX_COS_OUTER], L[LX_COS_INNER]
        # smoothstep over cos: 0 at the outer cone, 1 inside the inner one (a hard edge when equal)
        cone_inv = F(1) / (ci - co) if ci > co else F(0)
        shadowed = False
        if smap is not None:
            shadowed = L[LX_SHADOW] >= F(0)
        if shadowed:
            # Att, Ndh and rgb are free until the loops below write them
            shadow_block(m, pos, f, face_normals, L, smap, sinfo, Att, Ndh, rgb[0], Spec)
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
            Att[k] = att
            Lx[k], Ly[k], Lz[k] = lx, ly, lz
        if shadowed:
            for k in range(m):
                Att[k] *= Spec[k]
        add_diffuse(m, blk, rgb, kd, I0, I1, I2)
        if ks is not None:
            half_cos(m, blk, rgb)
            spec_pow_block(Ndh, Spec, m, pn, frac)
            add_specular(m, blk, ks, I0, I1, I2)
    for k in range(m):
        rgb[0, k] = min(R[k], F(1e37))
        rgb[1, k] = min(G[k], F(1e37))
        rgb[2, k] = min(B[k], F(1e37))


# the stage variants: specular or not x shadow maps or not
_HEAD = (st.I64, SURFACE, F32_1)
_MID = (F32, F32_1, F32_2, F32_1)
S_LIGHTS = st.declare("lighting.shade_lights", shade_lights,
                      _HEAD + (F32_1,) + _MID + (NONE, NONE, F32_2, F32_2))
S_LIGHTS_DIFFUSE = st.declare("lighting.shade_lights/diffuse", shade_lights,
                              _HEAD + (NONE,) + _MID + (NONE, NONE, F32_2, F32_2))
S_LIGHTS_SHADOWS = st.declare("lighting.shade_lights/shadows", shade_lights,
                              _HEAD + (F32_1,) + _MID + (F32_1, F64_2, F32_2, F32_2))
S_LIGHTS_DIFFUSE_SHADOWS = st.declare("lighting.shade_lights/diffuse+shadows", shade_lights,
                                      _HEAD + (NONE,) + _MID + (F32_1, F64_2, F32_2, F32_2))


@njit(**INTERNAL)
def shade_lit(tab, specular, m, surf, ka, ks, shin, ambient, mats, blk, ab, rgb):
    """The tile loop's call: the variant of shade_lights for this block (specular or not, shadow
    maps present or not; the light table, eye and maps from mats, the frame's
    prepare.pack.Materials), then the area lights' stage when the table holds one (ab: its
    (AREA_ROWS, >= m) scratch)."""
    lights, eye, smap, sinfo = mats.lights, mats.eye, mats.shadow_maps, mats.map_table
    pos, nrm, f, face_normals, kd = surf
    if smap.shape[0] > 0:
        if specular:
            st.invoke(tab, S_LIGHTS_SHADOWS, (m, surf, ka, ks, shin, ambient, lights, eye, smap,
                                              sinfo, blk, rgb))
        else:
            st.invoke(tab, S_LIGHTS_DIFFUSE_SHADOWS, (m, surf, ka, None, shin, ambient, lights,
                                                      eye, smap, sinfo, blk, rgb))
    elif specular:
        st.invoke(tab, S_LIGHTS, (m, surf, ka, ks, shin, ambient, lights, eye, None, None, blk,
                                  rgb))
    else:
        st.invoke(tab, S_LIGHTS_DIFFUSE, (m, surf, ka, None, shin, ambient, lights, eye, None,
                                          None, blk, rgb))
    areas = False
    soft = False
    for j in range(lights.shape[0]):
        areas |= lights[j, LX_TYPE] == LIGHT_AREA
        soft |= lights[j, LX_TYPE] == LIGHT_AREA and lights[j, LX_SHADOW] >= F(0)
    if areas and soft and smap.shape[0] > 0:
        if specular:
            st.invoke(tab, S_AREA_SOFT, (m, pos, nrm, f, face_normals, kd, ks, shin, lights, eye,
                                         smap, sinfo, blk, ab, rgb))
        else:
            st.invoke(tab, S_AREA_DIFFUSE_SOFT, (m, pos, nrm, f, face_normals, kd, None, shin,
                                                 lights, eye, smap, sinfo, blk, ab, rgb))
    elif areas:
        if specular:
            st.invoke(tab, S_AREA, (m, pos, nrm, None, None, kd, ks, shin, lights, eye, None,
                                    None, blk, ab, rgb))
        else:
            st.invoke(tab, S_AREA_DIFFUSE, (m, pos, nrm, None, None, kd, None, shin, lights, eye,
                                            None, None, blk, ab, rgb))


# the light table and shadow maps of a scene of unshadowed point lights (the seed's kernel runs)
NO_LIGHTS = LightTables(np.zeros((0, LX_COLUMNS), np.float32), np.zeros(0, np.float32),
                        np.zeros((0, SM_COLUMNS), np.float64))


def stages_for(specular_flags, lights, smap) -> list:
    """The lighting stage slots a frame calls: none for a scene of unshadowed point lights
    (empty light table), else one per specular flag of its Blinn-Phong materials."""
    if lights.shape[0] == 0:
        return []
    return slots_for(specular_flags, smap.shape[0] > 0, area_light.has_area(lights),
                     area_light.has_soft(lights) and smap.shape[0] > 0)


def slots_for(specular_flags, shadows, areas=False, soft=False) -> list:
    """The lighting stage slots for these specular flags, with or without the shadow lookup
    (and the area-light stage's when there are area lights; soft: its soft-shadow variants)."""
    out = set(area_light.slots(specular_flags, soft) if areas else ())
    for spec in specular_flags:
        if shadows:
            out.add(S_LIGHTS_SHADOWS if spec else S_LIGHTS_DIFFUSE_SHADOWS)
        else:
            out.add(S_LIGHTS if spec else S_LIGHTS_DIFFUSE)
    return sorted(out)


# ---------------------------------------------------------------------------------------------
# Python side: the light table of a scene's lights
# ---------------------------------------------------------------------------------------------
def needs_table(lights, pbr=False) -> bool:
    """Whether a scene's lights need this module's light table: any light of a type that is not
    `table_free` (directional, spot, area), or a shadow; with a pbr material
    (rasterizer.tiles.pbr reads every light from it) any light."""
    return any(not l.table_free or l.shadow is not None or pbr for l in lights.all())


def light_key(lights) -> tuple:
    """Every number the lights' table and shadow maps are made from (equal keys: same maps)."""
    return tuple(_one_key(l) for l in lights.all())


def light_table(lights, first_map) -> np.ndarray:
    """(L, LX_COLUMNS) float32: one row per light of lights.all() (its type's pack()); first_map[i]
    is the first shadow map (row of the shadow table) of light i, or -1."""
    rows = lights.all()
    t = np.zeros((len(rows), LX_COLUMNS), np.float64)
    t[:, LX_SHADOW] = -1
    for i, l in enumerate(rows):
        l.pack(t[i])
        if l.shadow is not None:
            t[i, LX_SHADOW] = first_map[i]
            t[i, LX_PCF] = l.shadow.pcf
            t[i, LX_BIAS] = l.shadow.bias
            t[i, LX_SLOPE] = l.shadow.slope_bias
    with np.errstate(over="ignore"):     # intensities beyond float32 become inf (capped per sample)
        return np.ascontiguousarray(t, dtype=np.float32)
