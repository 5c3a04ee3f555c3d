"""NumPy texture sampling: mip chains (exact area-weighted box filter, any size) and the reference
sampler, the slow obviously-correct twin of the sampling kernel (nearest, bilinear, trilinear;
repeat, clamp, mirror), used by the float64 oracle, displacement and the tests. NumPy only.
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


def sample_reference(img_or_mips, u, v, filter: str = "bilinear", wrap: str = "repeat", lod=None):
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
    """
    if filter not in FILTERS:
        raise ValueError(f"filter must be one of {FILTERS}, got {filter!r}")
    if wrap not in WRAPS:
        raise ValueError(f"wrap must be one of {WRAPS}, got {wrap!r}")
    if isinstance(img_or_mips, (list, tuple)):
        levels = [_level(x) for x in img_or_mips]
    else:
        levels = [_level(img_or_mips)]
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
