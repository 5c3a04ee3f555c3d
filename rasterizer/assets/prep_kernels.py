"""Preparation in compiled code: mip chains, procedural textures and face normals as Numba kernels,
parallel over rows (or faces), each giving the same bytes as its NumPy oracle.

The oracles stay where they were (assets.sampler.build_mips, assets.procedural.PROCEDURAL,
core.transforms.face_normals_numpy) and tests/test_prep_kernels.py compares every kernel with its
oracle bit for bit. Bit-identity holds because each kernel performs the oracle's float64 operations in
the oracle's order (no fastmath, so LLVM neither reorders nor fuses them into FMAs) and only the
per-axis tables (weights, source indices, texel centres, noise lattices) are computed by the very
NumPy code of the oracle. A generator without a kernel (waves, whose sin NumPy may evaluate with
SIMD routines that differ from libm in the last bit) runs its NumPy version.
"""
from __future__ import annotations

import numpy as np
from numba import njit, prange

from rasterizer.assets import procedural
from rasterizer.assets.procedural import PROCEDURAL, _size, _texel_uv, _two_colors
from rasterizer.assets.sampler import build_mips as sampler_build_mips
from rasterizer.assets.sampler import mip_sizes
from rasterizer.core import jit, transforms

F32 = np.float32
OPTS = {"parallel": True, "cache": True, "error_model": "numpy"}

# Below these sizes the NumPy oracle runs instead (same bytes): loading a cached parallel kernel
# costs ~15-70 ms in a fresh process (the first one starts numba's thread pool), more than NumPy
# takes for a small texture or mesh. Measured on the 2-core machine: NumPy needs ~25 ms for a mip
# chain of 2^18 values, a checker of 2^17 texels or the normals of 10^5 faces.
MIN_WORK = {"mips": 1 << 18, "texture": 1 << 17, "faces": 100_000}


def use_kernel(what: str, work: int) -> bool:
    """Whether `work` items of `what` go to the kernel (else to the NumPy oracle)."""
    return work >= MIN_WORK[what]

# ----------------------------------------------------------------------------- mip chains


def _axis_taps(n: int):
    """(index (m, 4) int64, weight (m, 4) float64, taps used (4,) bool, even) of
    sampler._downsample_axis from n samples: the same integer overlaps and float64 weights."""
    m = max(1, n // 2)
    idx = np.zeros((m, 4), np.int64)
    wgt = np.zeros((m, 4), np.float64)
    used = np.zeros(4, np.bool_)
    if n == 2 * m:
        k = np.arange(m, dtype=np.int64)
        idx[:, 0], idx[:, 1] = 2 * k, 2 * k + 1
        wgt[:, :2] = 0.5
        used[:2] = True
        return idx, wgt, used, True
    k = np.arange(m, dtype=np.int64)
    start = (k * n) // m
    lo, hi = k * n, (k + 1) * n
    for t in range(4):
        i = start + t
        ov = np.minimum((i + 1) * m, hi) - np.maximum(i * m, lo)
        w = np.clip(ov, 0, None).astype(np.float64) / n
        idx[:, t] = np.minimum(i, n - 1)
        wgt[:, t] = w
        used[t] = bool(w.any())
    return idx, wgt, used, False


@njit(**OPTS)
def _down_rows(src, idx, wgt, used, even, dst):
    """dst[k] = the oracle's sum over taps t of src[idx[k, t]] * wgt[k, t] (axis 0)."""
    m = dst.shape[0]
    w = dst.shape[1]
    c = dst.shape[2]
    for k in prange(m):
        for x in range(w):
            for ch in range(c):
                if even:
                    acc = src[idx[k, 0], x, ch] * wgt[k, 0] + src[idx[k, 1], x, ch] * wgt[k, 1]
                else:
                    acc = 0.0
                    for t in range(4):
                        if used[t]:
                            acc = acc + src[idx[k, t], x, ch] * wgt[k, t]
                dst[k, x, ch] = acc


@njit(**OPTS)
def _down_cols(src, idx, wgt, used, even, dst):
    """dst[:, k] = the oracle's sum over taps t of src[:, idx[k, t]] * wgt[k, t] (axis 1)."""
    h = dst.shape[0]
    m = dst.shape[1]
    c = dst.shape[2]
    for y in prange(h):
        for k in range(m):
            for ch in range(c):
                if even:
                    acc = src[y, idx[k, 0], ch] * wgt[k, 0] + src[y, idx[k, 1], ch] * wgt[k, 1]
                else:
                    acc = 0.0
                    for t in range(4):
                        if used[t]:
                            acc = acc + src[y, idx[k, t], ch] * wgt[k, t]
                dst[y, k, ch] = acc


def build_mips(img: np.ndarray) -> list[np.ndarray]:
    """sampler.build_mips in kernels: the same levels, bit for bit."""
    img = np.asarray(img)
    if not use_kernel("mips", img.size):
        return sampler_build_mips(img)
    if img.ndim == 2:
        img = img[:, :, None]
    base = np.ascontiguousarray(img, dtype=F32)
    levels = [base]
    cur = base.astype(np.float64)
    for _ in mip_sizes(base.shape[1], base.shape[0])[1:]:
        h, w, c = cur.shape
        if h > 1:
            idx, wgt, used, even = _axis_taps(h)
            nxt = np.empty((idx.shape[0], w, c), np.float64)
            jit.call("prep_mip_rows", _down_rows, cur, idx, wgt, used, even, nxt)
            cur = nxt
        if w > 1:
            idx, wgt, used, even = _axis_taps(w)
            nxt = np.empty((cur.shape[0], idx.shape[0], c), np.float64)
            jit.call("prep_mip_cols", _down_cols, cur, idx, wgt, used, even, nxt)
            cur = nxt
        levels.append(cur.astype(F32))
    return levels

# ----------------------------------------------------------------------------- procedural


@njit(**OPTS)
def _pick2(first, a, b, out):
    """out[j, i] = b where first[j] != second[i] (the two parities / line masks), else a."""
    h = out.shape[0]
    w = out.shape[1]
    for j in prange(h):
        for i in range(w):
            pick = b if first[0, j] != first[1, i] else a
            for ch in range(out.shape[2]):
                out[j, i, ch] = pick[ch]


@njit(**OPTS)
def _pick_or(row, col, a, b, out):
    """out[j, i] = b where row[j] or col[i], else a."""
    h = out.shape[0]
    w = out.shape[1]
    for j in prange(h):
        for i in range(w):
            pick = b if (row[j] or col[i]) else a
            for ch in range(out.shape[2]):
                out[j, i, ch] = pick[ch]


def checker(size=512, scale=8, colors=((0.9, 0.9, 0.9), (0.1, 0.1, 0.1))) -> np.ndarray:
    """procedural.checker in a kernel."""
    w, h = _size(size)
    if not use_kernel("texture", w * h):
        return procedural.checker(size, scale, colors)
    a, b = _two_colors(colors)
    u, v = _texel_uv(w, h)
    n = max(w, h)
    par = np.zeros((2, n), np.bool_)
    par[0, :h] = np.floor(v[:, 0] * scale) % 2 == 1
    par[1, :w] = np.floor(u[0] * scale) % 2 == 1
    out = np.empty((h, w, 3), F32)
    jit.call("prep_pick2", _pick2, par, a.astype(F32), b.astype(F32), out)
    return out


def grid(size=512, scale=8, colors=((0.9, 0.9, 0.9), (0.1, 0.1, 0.1)), line_width=0.05) -> np.ndarray:
    """procedural.grid in a kernel."""
    w, h = _size(size)
    if not use_kernel("texture", w * h):
        return procedural.grid(size, scale, colors, line_width)
    a, b = _two_colors(colors)
    u, v = _texel_uv(w, h)
    half = line_width / 2.0

    def near(t):
        f = (t * scale) % 1.0
        return (f < half) | (f > 1.0 - half)

    out = np.empty((h, w, 3), F32)
    jit.call("prep_pick_or", _pick_or, np.ascontiguousarray(near(v[:, 0])),
             np.ascontiguousarray(near(u[0])), a.astype(F32), b.astype(F32), out)
    return out


@njit(**OPTS)
def _noise_octave(lattice, x0, x1, tx, y0, y1, ty, amp, total):
    """total += amp * bilinear(lattice) at the texel centres, as procedural.noise_height does."""
    h = total.shape[0]
    w = total.shape[1]
    for j in prange(h):
        for i in range(w):
            top = lattice[y0[j], x0[i]] * (1 - tx[i]) + lattice[y0[j], x1[i]] * tx[i]
            bot = lattice[y1[j], x0[i]] * (1 - tx[i]) + lattice[y1[j], x1[i]] * tx[i]
            total[j, i] += amp * (top * (1 - ty[j]) + bot * ty[j])


def noise_height(size=512, scale=8, seed=0, octaves=4) -> np.ndarray:
    """procedural.noise_height with the per-texel work in a kernel (same lattices, same order)."""
    w, h = _size(size)
    if not use_kernel("texture", w * h):
        return procedural.noise_height(size, scale, seed, octaves)
    u, v = _texel_uv(w, h)
    total = np.zeros((h, w))
    wsum = 0.0
    for o in range(int(octaves)):
        n = max(1, int(round(scale * 2 ** o)))
        lattice = np.random.default_rng([int(seed), o]).random((n, n))
        x = u[0] * n
        y = (1.0 - v[:, 0]) * n
        x0 = np.floor(x).astype(np.int64)
        y0 = np.floor(y).astype(np.int64)
        tx = x - x0
        ty = y - y0
        tx = tx * tx * (3 - 2 * tx)
        ty = ty * ty * (3 - 2 * ty)
        x0 %= n
        y0 %= n
        x1 = (x0 + 1) % n
        y1 = (y0 + 1) % n
        amp = 0.5 ** o
        jit.call("prep_noise_octave", _noise_octave, lattice, x0, x1, tx, y0, y1, ty, amp, total)
        wsum += amp
    return np.ascontiguousarray(total / max(wsum, 1e-300), dtype=F32)


@njit(**OPTS)
def _lerp_colors(t, a, d, out):
    """out = float32(a + d * float64(t)) per channel (d = b - a)."""
    h = out.shape[0]
    w = out.shape[1]
    for j in prange(h):
        for i in range(w):
            tt = np.float64(t[j, i])
            for ch in range(3):
                out[j, i, ch] = a[ch] + d[ch] * tt


def noise(size=512, scale=8, colors=((0.0, 0.0, 0.0), (1.0, 1.0, 1.0)), seed=0, octaves=4) -> np.ndarray:
    """procedural.noise in kernels."""
    a, b = _two_colors(colors)
    if not use_kernel("texture", int(np.prod(_size(size)))):
        return procedural.noise(size, scale, colors, seed, octaves)
    t = noise_height(size, scale, seed, octaves)
    out = np.empty(t.shape + (3,), F32)
    jit.call("prep_lerp_colors", _lerp_colors, t, a, b - a, out)
    return out


@njit(**OPTS)
def _bricks(u, v, scale2, mortar, out):
    """procedural.bricks_normal per texel: the nearest edge (first of left, right, bottom, top on
    ties), the bevel test, the leaning normal normalised, encoded n * 0.5 + 0.5."""
    h = out.shape[0]
    w = out.shape[1]
    for j in prange(h):
        y = v[j] * scale2
        row = np.floor(y)
        fy = y - row
        shift = row % 2.0
        for i in range(w):
            fx = (u[i] * scale2 + shift) % 2.0
            best = fx
            k = 0
            if 2.0 - fx < best:
                best = 2.0 - fx
                k = 1
            if fy < best:
                best = fy
                k = 2
            if 1.0 - fy < best:
                best = 1.0 - fy
                k = 3
            d = best - 0.5 * mortar
            lx = 0.0
            ly = 0.0
            if d >= 0 and d < mortar:
                if k == 0:
                    lx = -1.0
                elif k == 1:
                    lx = 1.0
                elif k == 2:
                    ly = -1.0
                else:
                    ly = 1.0
            ln = np.sqrt(lx * lx + ly * ly + 1.0)
            out[j, i, 0] = (lx / ln) * 0.5 + 0.5
            out[j, i, 1] = (ly / ln) * 0.5 + 0.5
            out[j, i, 2] = (1.0 / ln) * 0.5 + 0.5


def bricks_normal(size=512, scale=4, mortar=0.08) -> np.ndarray:
    """procedural.bricks_normal in a kernel."""
    w, h = _size(size)
    if not use_kernel("texture", w * h):
        return procedural.bricks_normal(size, scale, mortar)
    if not mortar > 0:
        raise ValueError(f"mortar must be > 0, got {mortar!r}")
    u, v = _texel_uv(w, h)
    out = np.empty((h, w, 3), F32)
    jit.call("prep_bricks", _bricks, np.ascontiguousarray(u[0]), np.ascontiguousarray(v[:, 0]),
             float(2.0 * scale), float(mortar), out)
    return out


FAST = {"checker": checker, "grid": grid, "noise": noise, "bricks_normal": bricks_normal}


def generate(kind: str, params: dict) -> np.ndarray:
    """The procedural texture `kind` with `params`: its kernel version, else its NumPy one."""
    return FAST.get(kind, PROCEDURAL[kind])(**params)

# ----------------------------------------------------------------------------- face normals


@njit(**OPTS)
def _face_normals(p, faces, out):
    """core.transforms.face_normals_numpy per face: float64 edges, cross product, length (x² + y²) + z²,
    divided (zero for a degenerate face), rounded to float32."""
    for f in prange(faces.shape[0]):
        a = faces[f, 0]
        b = faces[f, 1]
        c = faces[f, 2]
        ax = np.float64(p[a, 0])
        ay = np.float64(p[a, 1])
        az = np.float64(p[a, 2])
        e1x = np.float64(p[b, 0]) - ax
        e1y = np.float64(p[b, 1]) - ay
        e1z = np.float64(p[b, 2]) - az
        e2x = np.float64(p[c, 0]) - ax
        e2y = np.float64(p[c, 1]) - ay
        e2z = np.float64(p[c, 2]) - az
        nx = e1y * e2z - e1z * e2y
        ny = e1z * e2x - e1x * e2z
        nz = e1x * e2y - e1y * e2x
        ln = np.sqrt(nx * nx + ny * ny + nz * nz)
        if ln > 0:
            out[f, 0] = nx / ln
            out[f, 1] = ny / ln
            out[f, 2] = nz / ln
        else:
            out[f, 0] = 0.0
            out[f, 1] = 0.0
            out[f, 2] = 0.0


def face_normals(positions, faces) -> np.ndarray:
    """core.transforms.face_normals_numpy in a kernel: unit face normals (F, 3) float32."""
    f = np.ascontiguousarray(faces)
    if not use_kernel("faces", f.shape[0]):
        return transforms.face_normals_numpy(positions, faces)
    p = np.ascontiguousarray(positions)
    out = np.empty((f.shape[0], 3), F32)
    if f.shape[0]:
        jit.call("prep_face_normals", _face_normals, p, f, out)
    return out
