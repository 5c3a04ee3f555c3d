"""Preparation in compiled code: mip chains, procedural textures and face normals as Numba kernels,
parallel over rows (or faces), each giving the same bytes as its NumPy oracle. A mip chain is
built straight into the flat packed array the sampling kernels read (pack_levels' layout), in one
kernel call, and a procedural texture's generator writes its level 0 there.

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
    """Whether `work` items of `what` go to the kernel (else to the NumPy oracle). Not during a
    cold start (jit.cold_start: the kernel cache was empty and the helper process runs):
    compiling these kernels would take ~7 s of CPU, NumPy takes a few hundred ms for the
    default scene's textures, and the prepared assets are kept in the asset cache anyway."""
    return work >= MIN_WORK[what] and not jit.cold_start()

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


@njit(cache=True, error_model="numpy")
def _row_sum(src, k, x, ch, idx, wgt, r, fl):
    """The oracle's row pass at output row k, column x: row k itself when the height does not
    shrink (fl[5] false), else the sum over taps t of src[idx[r + k, t], x, ch] * wgt[r + k, t]
    (fl[:4] the taps used, fl[4] even: two taps without the leading 0.0)."""
    if not fl[5]:
        return np.float64(src[k, x, ch])
    i = r + k
    if fl[4]:
        return np.float64(src[idx[i, 0], x, ch]) * wgt[i, 0] + np.float64(src[idx[i, 1], x, ch]) * wgt[i, 1]
    acc = 0.0
    for t in range(4):
        if fl[t]:
            acc = acc + np.float64(src[idx[i, t], x, ch]) * wgt[i, t]
    return acc


@njit(cache=True, error_model="numpy")
def _texel(src, k, q, ch, idx, wgt, r, c, fr, fc):
    """One texel of the next level: the oracle's column pass over its row-pass values."""
    if not fc[5]:
        return _row_sum(src, k, q, ch, idx, wgt, r, fr)
    j = c + q
    if fc[4]:
        return (_row_sum(src, k, idx[j, 0], ch, idx, wgt, r, fr) * wgt[j, 0]
                + _row_sum(src, k, idx[j, 1], ch, idx, wgt, r, fr) * wgt[j, 1])
    acc = 0.0
    for t in range(4):
        if fc[t]:
            acc = acc + _row_sum(src, k, idx[j, t], ch, idx, wgt, r, fr) * wgt[j, t]
    return acc


@njit(cache=True, error_model="numpy")
def _halved(src, k, q, ch):
    """_texel where both axes halve (even sizes): the oracle's 2-tap averages, rows first."""
    y = 2 * k
    x = 2 * q
    r0 = np.float64(src[y, x, ch]) * 0.5 + np.float64(src[y + 1, x, ch]) * 0.5
    r1 = np.float64(src[y, x + 1, ch]) * 0.5 + np.float64(src[y + 1, x + 1, ch]) * 0.5
    return r0 * 0.5 + r1 * 0.5


@njit(**OPTS)
def _mip_chain(data, dims, offs, idx, wgt, toff, flags, s0, s1):
    """Levels 1.. of the packed chain `data` (level 0 already at offs[0]): per output texel the
    oracle's row pass then column pass in float64, fused; each level kept in float64 (s0, s1 in
    turn) as the next one's source and rounded to float32 into data. dims (L, 3) h, w, c;
    toff (L, 2) where level l's row / column taps start in idx, wgt; flags (L, 2, 6) per axis:
    taps used, even, shrinks."""
    c = dims[0, 2]
    base = data[offs[0]:offs[0] + dims[0, 0] * dims[0, 1] * c].reshape((dims[0, 0], dims[0, 1], c))
    for lv in range(1, dims.shape[0]):
        ph = dims[lv - 1, 0]
        pw = dims[lv - 1, 1]
        mh = dims[lv, 0]
        mw = dims[lv, 1]
        dst = (s0 if lv % 2 == 1 else s1)[:mh * mw * c].reshape((mh, mw, c))
        n_prev = ph * pw * c if lv > 1 else 0
        prev = (s1 if lv % 2 == 1 else s0)[:n_prev].reshape((ph if lv > 1 else 0, pw if lv > 1 else 0, c))
        r = toff[lv, 0]
        cc = toff[lv, 1]
        fr = flags[lv, 0]
        fc = flags[lv, 1]
        off = offs[lv]
        if fr[4] and fr[5] and fc[4] and fc[5]:      # both axes halve: 2 x 2 taps
            for k in prange(mh):
                for q in range(mw):
                    for ch in range(c):
                        v = _halved(base, k, q, ch) if lv == 1 else _halved(prev, k, q, ch)
                        dst[k, q, ch] = v
                        data[off + (k * mw + q) * c + ch] = v
        else:
            for k in prange(mh):
                for q in range(mw):
                    for ch in range(c):
                        if lv == 1:
                            v = _texel(base, k, q, ch, idx, wgt, r, cc, fr, fc)
                        else:
                            v = _texel(prev, k, q, ch, idx, wgt, r, cc, fr, fc)
                        dst[k, q, ch] = v
                        data[off + (k * mw + q) * c + ch] = v


def chain_layout(h: int, w: int, c: int):
    """(dims (L, 3) int64 h, w, c per level, offsets (L,) int64, total texels) of the packed
    chain of an (h, w, c) image: levels one after another, as pack_levels lays them out."""
    sizes = mip_sizes(w, h)
    dims = np.array([(lh, lw, c) for lw, lh in sizes], np.int64).reshape(-1, 3)
    n = dims[:, 0] * dims[:, 1] * c
    offs = np.concatenate([[0], np.cumsum(n)[:-1]]).astype(np.int64)
    return dims, offs, int(n.sum())


def _fill_chain(data, h, w, c):
    """data holds level 0 of an (h, w, c) image at its start: write the other levels (the
    kernel, or the oracle for small images); -> the (L, 4) level table."""
    dims, offs, _ = chain_layout(h, w, c)
    table = np.stack([offs, dims[:, 1], dims[:, 0], dims[:, 2]], axis=1)
    if len(dims) == 1:
        return table
    if not use_kernel("mips", h * w * c):
        for lv, img in enumerate(sampler_build_mips(data[:h * w * c].reshape(h, w, c))):
            data[offs[lv]:offs[lv] + img.size] = img.ravel()
        return table
    idx, wgt, toff = [np.zeros((0, 4), np.int64)], [np.zeros((0, 4))], np.zeros((len(dims), 2), np.int64)
    flags = np.zeros((len(dims), 2, 6), np.bool_)
    rows = 0
    for lv in range(1, len(dims)):
        for axis in (0, 1):
            n = int(dims[lv - 1, axis])
            toff[lv, axis] = rows
            if n == 1:
                continue
            i, wt, used, even = _axis_taps(n)
            flags[lv, axis, :4], flags[lv, axis, 4], flags[lv, axis, 5] = used, even, True
            idx.append(i)
            wgt.append(wt)
            rows += i.shape[0]
    s0 = np.empty(int(dims[1].prod()), np.float64)
    s1 = np.empty(int(dims[2].prod()) if len(dims) > 2 else 0, np.float64)
    jit.call("prep_mip_chain", _mip_chain, data, dims, offs, np.concatenate(idx),
             np.concatenate(wgt), toff, flags, s0, s1)
    return table


def _empty(count, dtype):
    return np.empty(count, dtype)


def packed_mips(img: np.ndarray, alloc=None):
    """(data, table) of img's whole mip chain packed flat (pack_levels of sampler.build_mips:
    the same bytes), built by the kernel; data from alloc(count, dtype) when given (the asset
    cache's write-through entry, asset_cache.fetch_into)."""
    img = np.asarray(img)
    if img.ndim == 2:
        img = img[:, :, None]
    h, w, c = img.shape
    data = (alloc or _empty)(chain_layout(h, w, c)[2], F32)
    data[:h * w * c].reshape(h, w, c)[...] = img
    return data, _fill_chain(data, h, w, c)


def build_mips(img: np.ndarray) -> list[np.ndarray]:
    """sampler.build_mips in kernels: the same levels, bit for bit (level 0 the image itself
    when it is contiguous float32, as there; the others views of one packed array)."""
    img = np.asarray(img)
    if not use_kernel("mips", img.size):
        return sampler_build_mips(img)
    data, table = packed_mips(img)
    levels = [data[o:o + w * h * c].reshape(h, w, c) for o, w, h, c in table]
    levels[0] = np.ascontiguousarray(img[:, :, None] if img.ndim == 2 else img, dtype=F32)
    return levels


def packed_procedural(kind: str, params: dict, alloc=None):
    """(data, table) of procedural texture `kind`'s packed mip chain: its generator kernel writes
    level 0 straight into the packed array (a generator without one: its image, then packed);
    data from alloc(count, dtype) when given, as in packed_mips."""
    fn = FAST.get(kind)
    if fn is None:
        return packed_mips(PROCEDURAL[kind](**params), alloc)
    made = []

    def level0(h, w, c):
        made.append(((alloc or _empty)(chain_layout(h, w, c)[2], F32), h, w, c))
        return made[0][0][:h * w * c].reshape(h, w, c)
    fn(**params, alloc=level0)
    data, h, w, c = made[0]
    return data, _fill_chain(data, h, w, c)


def _out(alloc, h, w, c):
    return np.empty((h, w, c), F32) if alloc is None else alloc(h, w, c)


def _into(alloc, img):
    """img (from a NumPy generator) as the caller's allocation asks."""
    if alloc is None:
        return img
    out = alloc(*img.shape)
    out[...] = img
    return out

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


def checker(size=512, scale=8, colors=((0.9, 0.9, 0.9), (0.1, 0.1, 0.1)), alloc=None) -> np.ndarray:
    """procedural.checker in a kernel (written where alloc(h, w, c) says, when given)."""
    w, h = _size(size)
    if not use_kernel("texture", w * h):
        return _into(alloc, procedural.checker(size, scale, colors))
    a, b = _two_colors(colors)
    u, v = _texel_uv(w, h)
    n = max(w, h)
    par = np.zeros((2, n), np.bool_)
    par[0, :h] = np.floor(v[:, 0] * scale) % 2 == 1
    par[1, :w] = np.floor(u[0] * scale) % 2 == 1
    out = _out(alloc, h, w, 3)
    jit.call("prep_pick2", _pick2, par, a.astype(F32), b.astype(F32), out)
    return out


def grid(size=512, scale=8, colors=((0.9, 0.9, 0.9), (0.1, 0.1, 0.1)), line_width=0.05,
         alloc=None) -> np.ndarray:
    """procedural.grid in a kernel."""
    w, h = _size(size)
    if not use_kernel("texture", w * h):
        return _into(alloc, procedural.grid(size, scale, colors, line_width))
    a, b = _two_colors(colors)
    u, v = _texel_uv(w, h)
    half = line_width / 2.0

    def near(t):
        f = (t * scale) % 1.0
        return (f < half) | (f > 1.0 - half)

    out = _out(alloc, h, w, 3)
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


def noise(size=512, scale=8, colors=((0.0, 0.0, 0.0), (1.0, 1.0, 1.0)), seed=0, octaves=4,
          alloc=None) -> np.ndarray:
    """procedural.noise in kernels."""
    a, b = _two_colors(colors)
    if not use_kernel("texture", int(np.prod(_size(size)))):
        return _into(alloc, procedural.noise(size, scale, colors, seed, octaves))
    t = noise_height(size, scale, seed, octaves)
    out = _out(alloc, t.shape[0], t.shape[1], 3)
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


def bricks_normal(size=512, scale=4, mortar=0.08, alloc=None) -> np.ndarray:
    """procedural.bricks_normal in a kernel."""
    w, h = _size(size)
    if not use_kernel("texture", w * h):
        return _into(alloc, procedural.bricks_normal(size, scale, mortar))
    if not mortar > 0:
        raise ValueError(f"mortar must be > 0, got {mortar!r}")
    u, v = _texel_uv(w, h)
    out = _out(alloc, h, w, 3)
    jit.call("prep_bricks", _bricks, np.ascontiguousarray(u[0]), np.ascontiguousarray(v[:, 0]),
             float(2.0 * scale), float(mortar), out)
    return out


def leaf(size=256, scale=1, colors=((0.05, 0.3, 0.02), (0.3, 0.6, 0.1)), alloc=None) -> np.ndarray:
    """procedural.leaf with the terms that depend on one axis only (the outline's half width on
    the row, the midrib on the column) evaluated once per row or column and broadcast: the same
    elementwise operations on the same values (no kernel: sin, exp and ** stay NumPy's)."""
    w, h = _size(size)
    a, b = _two_colors(colors)
    u, v = _texel_uv(w, h)
    x = 2.0 * ((u * scale) % 1.0) - 1.0                    # (1, w)
    y = 2.0 * ((v * scale) % 1.0) - 1.0                    # (h, 1)
    half = 0.8 * np.sin(np.pi * np.clip((y + 1.0) / 2.0, 0.0, 1.0)) ** 0.7
    inside = (np.abs(x) < half) & (np.abs(y) < 0.95)
    vein = np.exp(-(x / 0.04) ** 2) + 0.6 * np.exp(-((((y - np.abs(x)) * 6.0) % 1.0 - 0.5) / 0.06)
                                                    ** 2)
    t = np.clip(1.0 - vein, 0.0, 1.0)[:, :, None]
    out = _out(alloc, h, w, 4)
    out[:, :, :3] = a + (b - a) * t
    out[:, :, 3] = inside
    return out


FAST = {"checker": checker, "grid": grid, "noise": noise, "bricks_normal": bricks_normal,
        "leaf": leaf}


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
