"""Shading of visible samples in blocks: texture sampling, normal/bump maps, normal visualisation,
unlit colour, Blinn-Phong.

The tile loop (rasterizer.tiles.loop) hands each kernel here one block of at most SHADE_BLOCK samples
of one material as (C, SHADE_BLOCK) float32 rows (attribute components, texels, colours) and the
count m; results go to such rows too. Optional inputs (per-sample vertex colour, specular,
object-space normal matrices, 8-bit decode tables, a per-sample uv length, a displaced position)
are None when a material does not use them, so their code is absent from that specialisation; the
tile loop picks the specialisation per block at run time. Lighting is in world space: lights, eye
and positions are world coordinates, normals went through the inverse-transpose model matrix.

Every sample loop is branch-free over flat block rows, so LLVM vectorizes it, and every result
depends on its own sample's inputs only (never on the block it is in or the thread).
"""
from rasterizer.core import env as _env  # noqa: F401

import math

import numpy as np
from numba import njit

F = np.float32
# Only FMA contraction. LLVM vectorizes these loops and picks the vector or the scalar version at
# run time (alias checks on the buffer addresses); with 'afn'/'arcp' (approximate sqrt and
# reciprocal) or 'reassoc' the two versions round differently, so colours changed by an ulp with
# where the buffers happened to lie - not deterministic. 'contract' alone is as fast here (Blinn-
# Phong 0.30 vs 0.31 ms, texture sampling 0.74 vs 0.77 ms, Spot 700^2, 2 threads) and keeps
# every NaN/inf check exact.
FASTMATH = {"contract"}

from typing import NamedTuple  # noqa: E402

from rasterizer.core.jit import INTERNAL  # noqa: E402
from rasterizer.core.limits import (FILTER_BILINEAR, FILTER_NEAREST, FILTER_TRILINEAR, MAX_SLOPE_TAN,
                                    SHADE_BLOCK, TI_COLUMNS, TI_FILTER, TI_LEVEL0, TI_NLEVELS,
                                    TI_WRAP, WRAP_CLAMP, WRAP_MIRROR, WRAP_REPEAT)
from rasterizer.core.stages import F32_2, I64_1, named_of  # noqa: E402


class Surface(NamedTuple):
    """A block's per-sample shading inputs, (C, >= m) rows (the tile loop's interpolation and
    kd steps fill them, rasterizer.tiles.shade_step): what every lit shader reads."""
    pos: np.ndarray           # (3, >= m) float32 world positions
    nrm: np.ndarray           # (3, >= m) float32 world normals (not yet unit)
    f: np.ndarray             # (>= m,) int64 each sample's triangle
    face_normals: np.ndarray  # (F, 3) float32 the triangles' geometric normals
    kd: np.ndarray            # (3, >= m) float32 diffuse colour (base colour for pbr)


SURFACE = named_of(Surface, F32_2, F32_2, I64_1, F32_2, F32_2)


class Heights(NamedTuple):
    """A bump map sampled at (u, v), (u + 1/w, v) and (u, v + 1/h): (3, >= m) rows, row 0 used."""
    h0: np.ndarray
    hu: np.ndarray
    hv: np.ndarray


HEIGHTS = named_of(Heights, F32_2, F32_2, F32_2)


# ---------------------------------------------------------------------------------------------
# texture sampling. UV: v = 0 is the bottom row of the image; texel centres at (i + 0.5) / W.
# data holds every mip level flat (row 0 = top, C channels); levels[l] = (offset, w, h, C).
# ---------------------------------------------------------------------------------------------
@njit(fastmath=FASTMATH, **INTERNAL)
def _wrap_index(i, n, wrap):
    # i is within [-n, 3n) because _reduce() already brought the coordinate into [0, 1] (repeat)
    # or [0, 2] (mirror); clamp accepts anything. Selects, no branches or integer modulo, so
    # the block loops of sample_batch vectorize.
    r = i + n if i < 0 else i
    r = r - n if r >= n else r
    m = -1 - i if i < 0 else i
    m = m - 2 * n if m >= 2 * n else m
    m = 2 * n - 1 - m if m >= n else m
    j = r if wrap == WRAP_REPEAT else (m if wrap == WRAP_MIRROR else i)
    return min(max(j, 0), n - 1)


@njit(fastmath=FASTMATH, **INTERNAL)
def _reduce(u, wrap):
    # keep coordinates small (and NaN/inf harmless) before they become texel indices; float64,
    # because in float32 u - floor(u) rounds to exactly 1.0 for tiny negative u (wrong texel)
    x = np.float64(u)
    x = 0.0 if (not (x == x) or math.isinf(x)) else x
    rep = x - np.floor(x)
    mir = x - 2.0 * np.floor(x * 0.5)
    return rep if wrap == WRAP_REPEAT else (mir if wrap == WRAP_MIRROR else min(max(x, -1.0), 2.0))


@njit(fastmath=FASTMATH, **INTERNAL)
def _fetch(data, lut, i, c):
    # float32 texels, or 8-bit texels decoded through their exact per-channel table (lut[c, k]):
    # the same values as the float image, a quarter of the memory traffic
    if lut is None:
        return data[i]
    return lut[c, data[i]]


@njit(fastmath=FASTMATH, **INTERNAL)
def _lod(duv, k, w, h):
    # isotropic mip level from the longer screen-space footprint axis, in level-0 texels
    ax = duv[0, k] * F(w)
    ay = duv[1, k] * F(h)
    bx = duv[2, k] * F(w)
    by = duv[3, k] * F(h)
    rho2 = max(ax * ax + ay * ay, bx * bx + by * by)
    if not (rho2 > F(0)) or math.isinf(rho2):
        return F(0)
    return F(0.5) * F(math.log2(rho2))


@njit(_nrt=False, cache=True, fastmath=FASTMATH, error_model="numpy")
def sample_block(data, lut, levels, trow, uv, duv, use_duv, m, out, taps, wts, lev):
    """Texture lookups for uvs uv[:, :m] -> out[:, :m] (RGB) of the texture whose packed row
    (limits.TI_*) is trow: its filter, wrap and mip levels (rows TI_LEVEL0 .. + TI_NLEVELS - 1
    of `levels`). duv (4, >= m): uv derivatives for the mip level, given when
    use_duv (the material computes them); only trilinear reads them (the rule, here alone). lut: None for float32 texels, else the (C, 256) decode table of 8-bit
    texels. taps (4, >= m) int64, wts (3, >= m) float32, lev (>= m) int64: scratch.

    Nearest: texel column floor(u*w) and row floor(v*h) from the bottom. Bilinear: texel
    centres at (i + 0.5) / w, four taps. Trilinear: bilinear in mip levels floor(lod) and the
    next, blended by the fraction (lod < 0 or a single level: level 0). The same results as
    the NumPy reference sampler (textures.sample_reference, tested): tap indices and weights
    first, then one gather + lerp loop per channel (and per mip level for trilinear); every
    loop is branch-free so LLVM vectorizes it. Single-channel textures replicate to RGB."""
    l0, nlev, filt, wrap = trow[TI_LEVEL0], trow[TI_NLEVELS], trow[TI_FILTER], trow[TI_WRAP]
    tri = filt == FILTER_TRILINEAR and nlev > 1
    ch = levels[l0, 3]
    for i in range(m):
        wts[2, i] = F(1)
        lev[i] = 0
    if tri and use_duv:
        for i in range(m):
            lod = min(max(_lod(duv, i, levels[l0, 1], levels[l0, 2]), F(0)), F(nlev - 1))
            li = np.int64(np.floor(lod))
            lev[i] = li
            wts[2, i] = F(1) - (lod - F(li))
    for cc in range(3):
        for i in range(m):
            out[cc, i] = F(0)
    for second in range(2 if tri else 1):
        for i in range(m):
            lv = l0 + min(lev[i] + second, nlev - 1)
            off, w, h = levels[lv, 0], levels[lv, 1], levels[lv, 2]
            ud = _reduce(uv[0, i], wrap)
            vd = _reduce(uv[1, i], wrap)
            if filt == FILTER_NEAREST:
                # texel column floor(u*w) in float64 (as the reference sampler); fx = fy = 0
                x0 = _wrap_index(np.int64(np.floor(ud * w)), w, wrap)
                y0 = h - 1 - _wrap_index(np.int64(np.floor(vd * h)), h, wrap)
                x1, y1 = x0, y0
                wts[0, i] = F(0)
                wts[1, i] = F(0)
            else:
                # texel centres at i + 0.5; rows counted from the bottom (v = 0)
                x = F(ud) * F(w) - F(0.5)
                y = F(vd) * F(h) - F(0.5)
                xf = F(np.floor(x))
                yf = F(np.floor(y))
                wts[0, i] = x - xf
                wts[1, i] = y - yf
                x0 = _wrap_index(np.int64(xf), w, wrap)
                x1 = _wrap_index(np.int64(xf) + 1, w, wrap)
                y0 = h - 1 - _wrap_index(np.int64(yf), h, wrap)
                y1 = h - 1 - _wrap_index(np.int64(yf) + 1, h, wrap)
            taps[0, i] = off + (y0 * w + x0) * ch
            taps[1, i] = off + (y0 * w + x1) * ch
            taps[2, i] = off + (y1 * w + x0) * ch
            taps[3, i] = off + (y1 * w + x1) * ch
        for cc in range(min(ch, 3)):
            for i in range(m):
                t00 = _fetch(data, lut, taps[0, i] + cc, cc)
                t10 = _fetch(data, lut, taps[1, i] + cc, cc)
                t01 = _fetch(data, lut, taps[2, i] + cc, cc)
                t11 = _fetch(data, lut, taps[3, i] + cc, cc)
                top = t00 + (t10 - t00) * wts[0, i]
                bot = t01 + (t11 - t01) * wts[0, i]
                wl = wts[2, i] if second == 0 else F(1) - wts[2, i]
                out[cc, i] += (top + (bot - top) * wts[1, i]) * wl
    for cc in range(ch, 3):               # fewer than 3 channels: the last one repeats
        for i in range(m):
            out[cc, i] = out[ch - 1, i]


def sample_batch(data, levels, uv, duv, filt, wrap, out, lut=None):
    """sample_block over a whole batch from Python (tests, tools): uv (2, n) -> out (3, n);
    duv (4, n) uv derivatives for trilinear, or None."""
    n = uv.shape[1]
    uv = np.ascontiguousarray(uv, dtype=F)
    use = duv is not None and duv.shape[1] > 0
    d = np.ascontiguousarray(duv, dtype=F) if use else np.zeros((4, max(n, 1)), F)
    res = np.empty((3, max(n, 1)), F)
    trow = np.zeros(TI_COLUMNS, np.int64)
    trow[TI_LEVEL0], trow[TI_NLEVELS], trow[TI_FILTER], trow[TI_WRAP] = (0, levels.shape[0],
                                                                          int(filt), int(wrap))
    sample_block(data, lut, np.ascontiguousarray(levels, dtype=np.int64), trow, uv, d, use, n, res,
                 np.empty((4, max(n, 1)), np.int64), np.empty((3, max(n, 1)), F),
                 np.empty(max(n, 1), np.int64))
    out[:, :n] = res[:, :n]


# ---------------------------------------------------------------------------------------------
# shaders: results into rgb[:, :m]
# ---------------------------------------------------------------------------------------------
@njit(fastmath=FASTMATH, **INTERNAL)
def shade_normal(m, nrm, rgb):
    """GAMES101 normal shader: (n + 1) / 2 of the unit world-space normal."""
    for k in range(m):
        nx = nrm[0, k]
        ny = nrm[1, k]
        nz = nrm[2, k]
        l2 = nx * nx + ny * ny + nz * nz
        inv = F(1) / F(math.sqrt(l2)) if l2 > F(1e-30) else F(0)
        rgb[0, k] = (nx * inv + F(1)) * F(0.5)
        rgb[1, k] = (ny * inv + F(1)) * F(0.5)
        rgb[2, k] = (nz * inv + F(1)) * F(0.5)


@njit(_nrt=False, cache=True, fastmath=FASTMATH, error_model="numpy")
def shade_blinn_phong(m, surf, ka, ks, shininess, ambient, light_pos, light_int, eye, blk, rgb):
    """L = ka*Ia + sum_lights [ kd*(I/r^2)*max(0, n.l) + ks*(I/r^2)*max(0, n.h)^p ]

    surf: the block's Surface (its pos, nrm and kd are read; kd per sample: the material colour,
    a vertex colour and/or texel). ks is None
    when the material has no specular (that term is compiled out). A light exactly at the
    shading point adds nothing; zero-length vectors normalise to zero, so no NaN/inf can reach
    the image. blk (12, >= m): scratch; rgb's rows hold each light's l until the end. The light
    loop is outside the sample loops."""
    pos, nrm, kd = surf.pos, surf.nrm, surf.kd
    nl = light_pos.shape[0]
    pn = np.int64(shininess)
    frac = shininess - F(pn)
    eps = F(1e-30)
    Nx, Ny, Nz, Vx, Vy, Vz = blk[0], blk[1], blk[2], blk[3], blk[4], blk[5]
    R, G, B, Att, Ndh, Spec = blk[6], blk[7], blk[8], blk[9], blk[10], blk[11]
    Lx, Ly, Lz = rgb[0], rgb[1], rgb[2]          # free until the end
    # Every loop reads and writes few rows: LLVM checks at run time that the rows it vectorizes
    # over do not overlap, and gives up (scalar code) beyond 8 such checks per loop.
    for k in range(m):
        nx, ny, nz = nrm[0, k], nrm[1, k], nrm[2, k]
        n2 = nx * nx + ny * ny + nz * nz
        ninv = F(1) / F(math.sqrt(n2)) if n2 > eps else F(0)
        Nx[k], Ny[k], Nz[k] = nx * ninv, ny * ninv, nz * ninv
    for k in range(m):
        vx, vy, vz = eye[0] - pos[0, k], eye[1] - pos[1, k], eye[2] - pos[2, k]
        v2 = vx * vx + vy * vy + vz * vz
        vinv = F(1) / F(math.sqrt(v2)) if v2 > eps else F(0)
        Vx[k], Vy[k], Vz[k] = vx * vinv, vy * vinv, vz * vinv
    for k in range(m):
        R[k], G[k], B[k] = ka[0] * ambient[0], ka[1] * ambient[1], ka[2] * ambient[2]
    for j in range(nl):
        I0, I1, I2 = light_int[j, 0], light_int[j, 1], light_int[j, 2]
        qx, qy, qz = light_pos[j, 0], light_pos[j, 1], light_pos[j, 2]
        for k in range(m):
            lx = qx - pos[0, k]
            ly = qy - pos[1, k]
            lz = qz - pos[2, k]
            r2 = lx * lx + ly * ly + lz * lz
            ok = r2 > eps
            rs = r2 if ok else F(1)
            linv = F(1) / F(math.sqrt(rs))
            Att[k] = F(1) / rs if ok else F(0)
            Lx[k], Ly[k], Lz[k] = lx * linv, ly * linv, lz * linv
        add_diffuse(m, blk, rgb, kd, I0, I1, I2)
        if ks is not None:
            half_cos(m, blk, rgb)
            spec_pow_block(Ndh, Spec, m, pn, frac)
            add_specular(m, blk, ks, I0, I1, I2)
    for k in range(m):
        rgb[0, k] = min(R[k], F(1e37))
        rgb[1, k] = min(G[k], F(1e37))
        rgb[2, k] = min(B[k], F(1e37))


@njit(fastmath=FASTMATH, **INTERNAL)
def add_diffuse(m, blk, lrows, kd, I0, I1, I2):
    """blk's R, G, B += kd * min(I * att, 1e30) * max(0, n.l) of one light of intensity (I0, I1,
    I2): n and att from blk's rows (as shade_blinn_phong), l from lrows (3, >= m); Spec
    scratch. The cap keeps enormous intensities finite (inf * 0 would be NaN). One loop per
    channel (see shade_blinn_phong)."""
    Nx, Ny, Nz, R, G, B, Att, Ndl = blk[0], blk[1], blk[2], blk[6], blk[7], blk[8], blk[9], blk[11]
    Lx, Ly, Lz = lrows[0], lrows[1], lrows[2]
    for k in range(m):
        Ndl[k] = max(F(0), Nx[k] * Lx[k] + Ny[k] * Ly[k] + Nz[k] * Lz[k])
    kr, kg, kb = kd[0], kd[1], kd[2]
    for k in range(m):
        R[k] += kr[k] * min(I0 * Att[k], F(1e30)) * Ndl[k]
    for k in range(m):
        G[k] += kg[k] * min(I1 * Att[k], F(1e30)) * Ndl[k]
    for k in range(m):
        B[k] += kb[k] * min(I2 * Att[k], F(1e30)) * Ndl[k]


@njit(fastmath=FASTMATH, **INTERNAL)
def half_cos(m, blk, lrows):
    """blk's Ndh <- max(0, n.h), h = normalize(l + v) (zero-length h: 0); n, v from blk, l from
    lrows."""
    Nx, Ny, Nz, Vx, Vy, Vz, Ndh = blk[0], blk[1], blk[2], blk[3], blk[4], blk[5], blk[10]
    Lx, Ly, Lz = lrows[0], lrows[1], lrows[2]
    eps = F(1e-30)
    for k in range(m):
        hx, hy, hz = Lx[k] + Vx[k], Ly[k] + Vy[k], Lz[k] + Vz[k]
        h2 = hx * hx + hy * hy + hz * hz
        hinv = F(1) / F(math.sqrt(h2)) if h2 > eps else F(0)
        Ndh[k] = max(F(0), (Nx[k] * hx + Ny[k] * hy + Nz[k] * hz) * hinv)


@njit(fastmath=FASTMATH, **INTERNAL)
def add_specular(m, blk, ks, I0, I1, I2):
    """blk's R, G, B += ks * min(I * att, 1e30) * spec of one light (att, spec: blk's rows)."""
    R, G, B, Att, Spec = blk[6], blk[7], blk[8], blk[9], blk[11]
    s0, s1, s2 = ks[0], ks[1], ks[2]
    for k in range(m):
        R[k] += s0 * min(I0 * Att[k], F(1e30)) * Spec[k]
    for k in range(m):
        G[k] += s1 * min(I1 * Att[k], F(1e30)) * Spec[k]
    for k in range(m):
        B[k] += s2 * min(I2 * Att[k], F(1e30)) * Spec[k]


@njit(fastmath=FASTMATH, **INTERNAL)
def spec_pow_block(x, out, m, pn, frac):
    """out[i] = x[i]**(pn + frac) for x in [0, 1], all samples at once: binary exponentiation
    (log2(p) multiplies, the bit loop outside the sample loop so the latter vectorizes), powf
    only for a fractional rest. Each squaring doubles the rounding error, so the relative error
    is about p * 2^-24 (tests bound it; 1e-5 at p = 150). Squares below 2^-60 flush to 0 (far
    below anything visible), so no denormal arithmetic is hit. x is overwritten."""
    for i in range(m):
        out[i] = F(1)
    if frac > F(0):
        for i in range(m):
            out[i] = F(math.pow(x[i], frac))
    e = pn
    while e > 0:
        if e & 1:
            for i in range(m):
                out[i] *= x[i]
        e >>= 1
        if e > 0:
            for i in range(m):
                b2 = x[i] * x[i]
                x[i] = b2 if b2 >= F(8.6736174e-19) else F(0)


# ---------------------------------------------------------------------------------------------
# surface detail: normal maps and bump maps perturb the interpolated normals in place
# ---------------------------------------------------------------------------------------------
@njit(fastmath=FASTMATH, **INTERNAL)
def _frame(nx, ny, nz, tx, ty, tz, per_pixel):
    """Unit n and t (t squared up against n per pixel, or just normalised per vertex)."""
    n2 = nx * nx + ny * ny + nz * nz
    ninv = F(1) / F(math.sqrt(n2)) if n2 > F(1e-30) else F(0)
    nx *= ninv
    ny *= ninv
    nz *= ninv
    if per_pixel:
        d = nx * tx + ny * ty + nz * tz
        tx -= d * nx
        ty -= d * ny
        tz -= d * nz
    t2 = tx * tx + ty * ty + tz * tz
    if not (t2 > F(1e-12)):
        # no usable tangent: Duff et al. 2017 orthonormal basis around n
        sgn = F(1) if nz >= F(0) else F(-1)
        a = F(-1) / (sgn + nz)
        bb = nx * ny * a
        tx = F(1) + sgn * nx * nx * a
        ty = sgn * bb
        tz = -sgn * nx
        t2 = tx * tx + ty * ty + tz * tz
    tinv = F(1) / F(math.sqrt(t2))
    return nx, ny, nz, tx * tinv, ty * tinv, tz * tinv


@njit(fastmath=FASTMATH, **INTERNAL)
def _tbn(mx, my, mz, nx, ny, nz, tx, ty, tz, w):
    """p = TBN . m with b = w * (n x t): tangent-space vector m to world space; -> (p, |p|^2)."""
    bx = w * (ny * tz - nz * ty)
    by = w * (nz * tx - nx * tz)
    bz = w * (nx * ty - ny * tx)
    px = mx * tx + my * bx + mz * nx
    py = mx * ty + my * by + mz * ny
    pz = mx * tz + my * bz + mz * nz
    return px, py, pz, px * px + py * py + pz * pz


@njit(fastmath=FASTMATH, **INTERNAL)
def apply_normal_map(m, nrm, tan, texel, strength, flip_green, per_pixel, obj_nmat, obj):
    """n' = normalize(TBN . m) with m = 2*rgb - 1 (tangent space), or the object-space normal
    m taken to world space by the object's normal matrix when obj_nmat is given (obj: each
    sample's object index). texel (3, >= m): the map sampled at each sample (sample_block).
    The map is linear data; strength scales m.xy; flip_green converts the DirectX convention.
    nrm is updated in place."""
    for k in range(m):
        r = texel[0, k]
        g = texel[1, k]
        b = texel[2, k]
        mx = F(2) * r - F(1)
        my = F(2) * g - F(1)
        mz = F(2) * b - F(1)
        if flip_green:
            my = -my
        if obj_nmat is not None:
            o = obj[k]
            ox = obj_nmat[o, 0, 0] * mx + obj_nmat[o, 0, 1] * my + obj_nmat[o, 0, 2] * mz
            oy = obj_nmat[o, 1, 0] * mx + obj_nmat[o, 1, 1] * my + obj_nmat[o, 1, 2] * mz
            oz = obj_nmat[o, 2, 0] * mx + obj_nmat[o, 2, 1] * my + obj_nmat[o, 2, 2] * mz
            o2 = ox * ox + oy * oy + oz * oz
            if o2 > F(1e-30):
                oinv = F(1) / F(math.sqrt(o2))
                nrm[0, k] = ox * oinv
                nrm[1, k] = oy * oinv
                nrm[2, k] = oz * oinv
            continue
        mx *= strength
        my *= strength
        if mx == F(0) and my == F(0) and mz > F(0):
            continue          # the identity perturbation leaves the normal bit-exact
        nx, ny, nz, tx, ty, tz = _frame(nrm[0, k], nrm[1, k], nrm[2, k], tan[0, k], tan[1, k],
                                        tan[2, k], per_pixel)
        px, py, pz, p2 = _tbn(mx, my, mz, nx, ny, nz, tx, ty, tz, tan[3, k])
        if p2 > F(1e-30):
            pinv = F(1) / F(math.sqrt(p2))
            nrm[0, k] = px * pinv
            nrm[1, k] = py * pinv
            nrm[2, k] = pz * pinv


@njit(fastmath=FASTMATH, **INTERNAL)
def apply_bump(m, nrm, tan, hts, uvlen, c1, c2, per_pixel, pos, disp, mid):
    """Seed section 5: dp/du = c1*[h(u+1/w,v) - h(u,v)], dp/dv = c2*[h(u,v+1/h) - h(u,v)],
    n' = normalize(TBN . (-dp/du, -dp/dv, 1)). hts: the Heights, the height map sampled
    (bilinear, by sample_block) at (u, v), (u + 1/w, v) and (u, v + 1/h). With uvlen
    (|dP/du|, |dP/dv| per sample) c1, c2 are height_scale * texels and the slope is a true
    world-space one. With pos given, the shading point also moves by disp * (h - mid) * n (the
    course's shading-only 'displacement'). nrm (and pos) are updated in place."""
    h0s, hus, hvs = hts.h0, hts.hu, hts.hv
    for k in range(m):
        h0 = h0s[0, k]
        hu = hus[0, k]
        hv = hvs[0, k]
        cu = c1
        cv = c2
        if uvlen is not None:
            lu = uvlen[0, k]
            lv = uvlen[1, k]
            cu = c1 / lu if lu > F(1e-30) else F(0)
            cv = c2 / lv if lv > F(1e-30) else F(0)
        dpdu = cu * (hu - h0)
        dpdv = cv * (hv - h0)
        nx, ny, nz, tx, ty, tz = _frame(nrm[0, k], nrm[1, k], nrm[2, k], tan[0, k], tan[1, k],
                                        tan[2, k], per_pixel)
        if pos is not None:
            dh = disp * (h0 - mid)
            pos[0, k] += dh * nx
            pos[1, k] += dh * ny
            pos[2, k] += dh * nz
        if dpdu == F(0) and dpdv == F(0):
            continue          # flat height: the normal stays bit-exact
        px, py, pz, p2 = _tbn(-dpdu, -dpdv, F(1), nx, ny, nz, tx, ty, tz, tan[3, k])
        pinv = F(1) / F(math.sqrt(p2)) if p2 > F(1e-30) else F(0)
        nrm[0, k] = px * pinv
        nrm[1, k] = py * pinv
        nrm[2, k] = pz * pinv


# ---------------------------------------------------------------------------------------------
# shadow-map taps shared by rasterizer.tiles.lighting and rasterizer.tiles.area_light
# ---------------------------------------------------------------------------------------------
@njit(fastmath=FASTMATH, **INTERNAL)
def pcf_bilinear(u, v, res, off, ref, smap):
    """The bilinear-weighted 2x2 filter (what one comparison-filtered fetch of a GPU's shadow
    sampler returns): the four texels whose centres surround (u, v), each tap's 0/1 weighted by
    the bilinear weights of (u, v) between those centres; taps past the map's edge clamp to it."""
    s = u - 0.5
    t = v - 0.5
    i0 = np.int64(math.floor(s))
    j0 = np.int64(math.floor(t))
    fx = F(s - np.float64(i0))
    fy = F(t - np.float64(j0))
    ia = min(max(i0, 0), res - 1)
    ib = min(max(i0 + 1, 0), res - 1)
    ra = off + min(max(j0, 0), res - 1) * res
    rb = off + min(max(j0 + 1, 0), res - 1) * res
    c00 = F(1) if ref <= smap[ra + ia] else F(0)
    c10 = F(1) if ref <= smap[ra + ib] else F(0)
    c01 = F(1) if ref <= smap[rb + ia] else F(0)
    c11 = F(1) if ref <= smap[rb + ib] else F(0)
    top = c00 + fx * (c10 - c00)
    bottom = c01 + fx * (c11 - c01)
    return top + fy * (bottom - top)


@njit(fastmath=FASTMATH, **INTERNAL)
def bias_ref(cos_t, d, ta, tb, bias0, slope):
    """The float32 reference depth d - texel(d) * (bias + slope * tan θ) (see
    rasterizer.tiles.lighting)."""
    c = min(max(np.float64(cos_t), 0.0), 1.0)
    sn = math.sqrt(max(1.0 - c * c, 0.0))
    tan_t = sn / c if sn < MAX_SLOPE_TAN * c else MAX_SLOPE_TAN
    return F(d - (ta + tb * d) * (bias0 + slope * tan_t))
