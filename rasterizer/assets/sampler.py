"""NumPy texture sampling: mip chains (exact area-weighted box filter, any size) and the reference
sampler, the slow obviously-correct twin of the sampling kernels (nearest, bilinear, trilinear,
anisotropic; repeat, clamp, mirror), used by the float64 oracle, displacement and the tests;
and the flat packed layout of a chain. NumPy only.
"""
from __future__ import annotations

import numpy as np

from rasterizer.core.limits import FILTERS, WRAPS

# ----------------------------------------------------------------------------- mip maps

def mip_sizes(width: int, height: int) -> list[tuple[int, int]]:
    """[(W0, H0), (W1, H1), ...] down to (1, 1); W_{k+1} = max(1, floor(W_k / 2)), same for H."""
    out = [(int(width), int(height))]
    while out[-1] != (1, 1):
        w, h = out[-1]
        out.append((max(1, w // 2), max(1, h // 2)))
    return out


def _downsample_axis(a: np.ndarray, axis: int) -> np.ndarray:
    """Area-weighted box filter from n to m = max(1, floor(n/2)) samples along `axis`.

    Output k covers source interval [k·n/m, (k+1)·n/m); source texel i contributes
    |[i, i+1) ∩ that interval| / (n/m).  Computed in exact integers (units of 1/m): even n gives the
    2-tap average, odd n a 3-tap filter (e.g. n=5: (1, 1, 0.5)/2.5 and (0.5, 1, 1)/2.5).
    """
    n = a.shape[axis]
    m = max(1, n // 2)
    if m == n:
        return a
    if n == 2 * m:
        # even n: the 2-tap average, as the general loop computes it (0 + x/2 + y/2, exact
        # same float64 operations) from two strided slices instead of gathers
        even = [slice(None)] * a.ndim
        odd = [slice(None)] * a.ndim
        even[axis] = slice(0, n, 2)
        odd[axis] = slice(1, n, 2)
        return a[tuple(even)] * 0.5 + a[tuple(odd)] * 0.5
    k = np.arange(m, dtype=np.int64)
    start = (k * n) // m
    lo, hi = k * n, (k + 1) * n
    out = 0.0
    for t in range(4):                      # n/m <= 3, so at most 4 source texels overlap
        i = start + t
        ov = np.minimum((i + 1) * m, hi) - np.maximum(i * m, lo)
        wgt = np.clip(ov, 0, None).astype(np.float64) / n
        if not wgt.any():
            continue
        shape = [1] * a.ndim
        shape[axis] = m
        out = out + np.take(a, np.minimum(i, n - 1), axis=axis) * wgt.reshape(shape)
    return out


def build_mips(img: np.ndarray) -> list[np.ndarray]:
    """Mip chain [level0 = img, ..., 1×1] for any size (non-powers of two included).

    Level sizes follow `mip_sizes`; each level is the previous one box-filtered with exact area
    weights per axis (`_downsample_axis`), accumulated in float64.  Levels are float32 (H, W, C),
    C-contiguous.  Pure function; `Texture.mips()` caches the result per texture object.
    """
    img = np.asarray(img)
    if img.ndim == 2:
        img = img[:, :, None]
    base = np.ascontiguousarray(img, dtype=np.float32)
    levels = [base]
    cur = base.astype(np.float64)
    for _ in mip_sizes(base.shape[1], base.shape[0])[1:]:
        cur = _downsample_axis(_downsample_axis(cur, 0), 1)
        levels.append(np.ascontiguousarray(cur, dtype=np.float32))
    return levels


def pack_levels(levels):
    """A mip chain as the sampling kernels read it: (all levels' texels, flat float32, one
    level after another; (levels, 4) int64 rows (offset, w, h, channels))."""
    table = np.zeros((len(levels), 4), np.int64)
    parts, off = [], 0
    for i, img in enumerate(levels):
        img = np.ascontiguousarray(img, dtype=np.float32)
        if img.ndim == 2:
            img = img[:, :, None]
        h, w, c = img.shape
        table[i] = (off, w, h, c)
        parts.append(img.ravel())
        off += img.size
    return np.concatenate(parts), table



# ----------------------------------------------------------------------------- reference sampler

def _safe(t) -> np.ndarray:
    t = np.asarray(t, dtype=np.float64)
    return np.where(np.isfinite(t), t, 0.0)


def _reduce(t: np.ndarray, wrap: str) -> np.ndarray:
    """Bring a texture coordinate into a small range without changing the sampled result."""
    if wrap == "repeat":
        return t - np.floor(t)                  # [0, 1]
    if wrap == "mirror":
        return t - 2.0 * np.floor(t * 0.5)      # [0, 2]
    return np.clip(t, -1.0, 2.0)                # clamp: anything outside already hits the edge


def _wrap_index(i: np.ndarray, n: int, wrap: str) -> np.ndarray:
    if wrap == "repeat":
        return np.mod(i, n)
    if wrap == "mirror":
        m = np.mod(i, 2 * n)
        return np.where(m < n, m, 2 * n - 1 - m)
    return np.clip(i, 0, n - 1)


def _level(img) -> np.ndarray:
    img = np.asarray(img)
    return img[:, :, None] if img.ndim == 2 else img


def _nearest(img, u, v, wrap):
    h, w = img.shape[:2]
    col = _wrap_index(np.floor(u * w).astype(np.int64), w, wrap)
    g = _wrap_index(np.floor(v * h).astype(np.int64), h, wrap)
    return img[h - 1 - g, col].astype(np.float64)


def _bilinear(img, u, v, wrap):
    h, w = img.shape[:2]
    x = u * w - 0.5
    y = v * h - 0.5
    x0 = np.floor(x)
    y0 = np.floor(y)
    fx = (x - x0)[..., None]
    fy = (y - y0)[..., None]
    x0 = x0.astype(np.int64)
    y0 = y0.astype(np.int64)
    c0, c1 = _wrap_index(x0, w, wrap), _wrap_index(x0 + 1, w, wrap)
    r0, r1 = h - 1 - _wrap_index(y0, h, wrap), h - 1 - _wrap_index(y0 + 1, h, wrap)
    t = img.astype(np.float64)
    return ((1 - fx) * (1 - fy) * t[r0, c0] + fx * (1 - fy) * t[r0, c1]
            + (1 - fx) * fy * t[r1, c0] + fx * fy * t[r1, c1])


def footprint(duv, width: int, height: int, max_anisotropy: int):
    """The anisotropic filter's walk along a pixel's footprint, float64 (the kernel's twin:
    rasterizer.tiles.aniso.footprint_walk).

    duv = (du/dx, dv/dx, du/dy, dv/dy) arrays (uv units per pixel). In level-0 texels the
    footprint is the parallelogram of J = [[du/dx·W, du/dy·W], [dv/dx·H, dv/dy·H]]; its ellipse
    has semi-axes the singular values Pmax >= Pmin of J and major direction e (unit, texels),
    from the eigen-decomposition of J·Jᵀ = [[A, B], [B, C]]:
        Pmax² = (A + C)/2 + sqrt(((A − C)/2)² + B²),  Pmin² = A + C − Pmax²,
        e ∝ (Pmax² − C, B)  (e = x or y when B = 0).
    n = min(ceil(Pmax / Pmin), max_anisotropy) taps (Pmin = 0: max_anisotropy), each a trilinear
    lookup at level lod = log2(Pmax / n) and at uv + s_t·(e_x·Pmax/W, e_y·Pmax/H),
    s_t = (t + 0.5)/n − 0.5, t = 0..n−1, averaged with equal weights.
    Degenerate footprints: any non-finite derivative, or Pmax = 0, give n = 1 and lod 0 (what
    trilinear does with such derivatives); lod is clamped to the chain by the sampler.
    -> (n int64, lod, step_u, step_v) with step = e·Pmax/(W, H) the whole footprint in uv."""
    d = [np.asarray(x, np.float64) for x in duv]
    ax, ay = d[0] * width, d[1] * height
    bx, by = d[2] * width, d[3] * height
    fin = np.isfinite(ax) & np.isfinite(ay) & np.isfinite(bx) & np.isfinite(by)
    ax, ay, bx, by = (np.where(fin, x, 0.0) for x in (ax, ay, bx, by))
    A = ax * ax + bx * bx
    B = ax * ay + bx * by
    C = ay * ay + by * by
    fin &= np.isfinite(A) & np.isfinite(B) & np.isfinite(C)
    A, B, C = (np.where(fin, x, 0.0) for x in (A, B, C))
    h = 0.5 * (A - C)
    root = np.sqrt(h * h + B * B)
    l1 = 0.5 * (A + C) + root
    l2 = np.maximum(A + C - l1, 0.0)
    pmax, pmin = np.sqrt(l1), np.sqrt(l2)
    ex = np.where(B != 0, l1 - C, np.where(A >= C, 1.0, 0.0))
    ey = np.where(B != 0, B, np.where(A >= C, 0.0, 1.0))
    el = np.hypot(ex, ey)
    el = np.where(el > 0, el, 1.0)
    ex, ey = ex / el, ey / el
    ok = fin & (pmax > 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(pmin > 0, pmax / np.where(pmin > 0, pmin, 1.0), np.inf)
    n = np.where(ok, np.minimum(np.ceil(np.minimum(ratio, 1e9)), max_anisotropy), 1)
    n = np.maximum(n, 1).astype(np.int64)
    with np.errstate(divide="ignore"):
        lod = np.where(ok, np.log2(np.where(ok, pmax / n, 1.0)), 0.0)
    su = np.where(ok, ex * pmax / width, 0.0)
    sv = np.where(ok, ey * pmax / height, 0.0)
    return n, lod, su, sv


def sample_anisotropic(img_or_mips, u, v, duv, wrap: str = "repeat",
                       max_anisotropy: int = 16) -> np.ndarray:
    """The anisotropic filter (footprint walk, see `footprint`) in float64: the mean of n
    trilinear lookups along the footprint's major axis. u, v, duv[i]: same-shape arrays."""
    levels = img_or_mips if isinstance(img_or_mips, (list, tuple)) else build_mips(img_or_mips)
    levels = [_level(x) for x in levels]
    u = _safe(u)
    v = _safe(v)
    h0, w0 = levels[0].shape[:2]
    n, lod, su, sv = footprint(duv, w0, h0, max_anisotropy)
    out = np.zeros(np.shape(u) + (levels[0].shape[2],))
    for t in range(int(n.max(initial=1))):
        use = t < n
        s = np.where(use, (t + 0.5) / n - 0.5, 0.0)
        tap = sample_reference(levels, u + s * su, v + s * sv, "trilinear", wrap, lod)
        out += np.where(use[..., None], tap, 0.0)
    return out / n[..., None]


def sample_reference(img_or_mips, u, v, filter: str = "bilinear", wrap: str = "repeat", lod=None,
                     duv=None, max_anisotropy: int = 16):
    """Slow, obviously-correct texture lookup; returns float64 of shape broadcast(u, v[, lod]) + (C,).

    img_or_mips: one (H, W[, C]) array (mips are built when needed) or a list from `build_mips`.

    1. Sanitise: any NaN/±inf in u, v (or lod) is replaced by 0.
    2. Reduce (never changes the result, only keeps numbers small):
       repeat u' = u − floor(u);  mirror u' = u − 2·floor(u/2);  clamp u' = clip(u, −1, 2).  Same for v.
    3. Index wrapping of an integer texel index i on an axis of n texels:
       repeat i mod n;  clamp clip(i, 0, n−1);  mirror m = i mod 2n, m if m < n else 2n − 1 − m.
    4. Rows: g is a "GL row" counted from the bottom; the array row is H − 1 − g (row 0 = top).
    nearest:  col = wrap(floor(u'·W)),  g = wrap(floor(v'·H)).
              So u = 1.0 with repeat → column 0 (like u = 0), with clamp/mirror → column W − 1;
              v = 0 → bottom row, v = 1.0 with repeat → bottom row, with clamp/mirror → top row.
    bilinear: x = u'·W − 0.5, y = v'·H − 0.5 (texel centres at i + 0.5);  x0 = floor(x), fx = x − x0,
              y0 = floor(y), fy = y − y0;  taps columns wrap(x0), wrap(x0+1), GL rows wrap(y0), wrap(y0+1);
              result = (1−fx)(1−fy)·T00 + fx(1−fy)·T10 + (1−fx)fy·T01 + fx·fy·T11.
    trilinear: L levels, lod' = clip(lod, 0, L−1) (None → 0), l0 = floor(lod'), l1 = min(l0+1, L−1),
              t = lod' − l0;  result = (1−t)·bilinear(level l0) + t·bilinear(level l1).
    nearest and bilinear always read level 0 (lod is ignored).
    anisotropic: `sample_anisotropic` from the uv derivatives duv (lod is ignored; duv None:
              zero derivatives, i.e. one level-0 tap).
    """
    if filter not in FILTERS:
        raise ValueError(f"filter must be one of {FILTERS}, got {filter!r}")
    if wrap not in WRAPS:
        raise ValueError(f"wrap must be one of {WRAPS}, got {wrap!r}")
    if isinstance(img_or_mips, (list, tuple)):
        levels = [_level(x) for x in img_or_mips]
    else:
        levels = [_level(img_or_mips)]
    if filter == "anisotropic":
        u, v = np.broadcast_arrays(_safe(u), _safe(v))
        d = [np.broadcast_to(np.asarray(0.0 if duv is None else x, np.float64), u.shape)
             for x in (duv if duv is not None else (0, 0, 0, 0))]
        return sample_anisotropic(levels if len(levels) > 1 else levels[0], u, v, d, wrap,
                                  max_anisotropy)
    u = _reduce(_safe(u), wrap)
    v = _reduce(_safe(v), wrap)
    if filter == "nearest":
        u, v = np.broadcast_arrays(u, v)
        return _nearest(levels[0], u, v, wrap)
    if filter == "bilinear":
        u, v = np.broadcast_arrays(u, v)
        return _bilinear(levels[0], u, v, wrap)
    if len(levels) == 1:
        levels = build_mips(levels[0])
    lod = _safe(0.0 if lod is None else lod)
    u, v, lod = np.broadcast_arrays(u, v, lod)
    lod = np.clip(lod, 0.0, len(levels) - 1)
    l0 = np.floor(lod).astype(np.int64)
    l1 = np.minimum(l0 + 1, len(levels) - 1)
    t = (lod - l0)[..., None]
    a = np.zeros(u.shape + (levels[0].shape[2],))
    b = np.zeros_like(a)
    for lv in np.unique(np.concatenate([l0.ravel(), l1.ravel()])):
        s = _bilinear(levels[lv], u, v, wrap)
        a = np.where((l0 == lv)[..., None], s, a)
        b = np.where((l1 == lv)[..., None], s, b)
    return (1 - t) * a + t * b
