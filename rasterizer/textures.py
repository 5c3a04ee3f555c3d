"""Textures: image loading, sRGB decoding, procedural textures, mip chains and a reference sampler.

Every image this module returns is float32, shape (H, W, C) with C in {1, 3, 4}, C-contiguous,
linear values, **row 0 = top of the image** (as stored in the file).

UV convention (SPEC.md): u to the right, v = 0 at the BOTTOM row, v = 1 at the top.  Internally the
samplers work in "GL space" where t = v and GL row g counts from the bottom; array row = H − 1 − g.

`sample_reference` is the slow, obviously-correct oracle for the fast Numba sampler; its exact
formulas are in its docstring.  Pure NumPy: this module never imports numba.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import RenderError

__all__ = [
    "FILTERS", "WRAPS", "TEXTURE_TYPES", "srgb_to_linear", "linear_to_srgb", "load_image", "to_rgb",
    "checker", "grid", "noise_height", "noise", "bricks_normal", "waves", "luminance", "build_mips",
    "mip_sizes", "sample_reference", "Texture",
]

from .limits import FILTERS, TEXTURE_TYPES, WRAPS  # noqa: E402


# ----------------------------------------------------------------------------- transfer functions

def srgb_to_linear(c) -> np.ndarray:
    """IEC 61966-2-1 sRGB decode, elementwise on values in [0, 1]:
    L = c / 12.92 if c <= 0.04045 else ((c + 0.055) / 1.055) ** 2.4.  Returns float64 (or the input's
    float dtype if it is float32)."""
    c = np.asarray(c)
    if c.dtype != np.float32:
        c = c.astype(np.float64)
    return np.where(c <= 0.04045, c / 12.92, ((np.maximum(c, 0.04045) + 0.055) / 1.055) ** 2.4).astype(c.dtype)


def linear_to_srgb(x) -> np.ndarray:
    """IEC 61966-2-1 sRGB encode (inverse of srgb_to_linear), values clipped to [0, 1] first:
    c = 12.92·L if L <= 0.0031308 else 1.055·L^(1/2.4) − 0.055."""
    x = np.asarray(x)
    if x.dtype != np.float32:
        x = x.astype(np.float64)
    x = np.clip(x, 0.0, 1.0)
    return np.where(x <= 0.0031308, x * 12.92, 1.055 * np.maximum(x, 0.0031308) ** (1.0 / 2.4) - 0.055).astype(x.dtype)


# ----------------------------------------------------------------------------- image files

def _normalise_pixels(arr: np.ndarray, srgb: bool) -> np.ndarray:
    arr = np.asarray(arr)
    if arr.ndim == 4:              # animated / multi-page: first frame
        arr = arr[0]
    if arr.ndim == 2:
        arr = arr[:, :, None]
    if arr.ndim != 3 or arr.shape[2] not in (1, 2, 3, 4) or arr.shape[0] == 0 or arr.shape[1] == 0:
        raise ValueError(f"unsupported image shape {arr.shape}")
    kind = arr.dtype.kind
    if kind == "b":
        out = arr.astype(np.float64)
        integer = True
    elif kind in "ui":
        if arr.dtype.itemsize == 1:
            scale = 255.0
        elif arr.dtype.itemsize == 2 or int(arr.max(initial=0)) <= 65535:
            scale = 65535.0                # 16-bit data (Pillow may hand it over as int32)
        else:
            scale = float(np.iinfo(arr.dtype).max)
        out = np.clip(arr.astype(np.float64) / scale, 0.0, 1.0)
        integer = True
    elif kind == "f":
        out = arr.astype(np.float64)       # float files (EXR/float TIFF) are already linear
        integer = False
    else:
        raise ValueError(f"unsupported pixel type {arr.dtype}")
    if out.shape[2] == 2:                  # grey + alpha -> RGBA
        out = np.concatenate([out[:, :, :1]] * 3 + [out[:, :, 1:]], axis=2)
    if srgb and integer:
        nc = 3 if out.shape[2] == 4 else out.shape[2]
        out[:, :, :nc] = srgb_to_linear(out[:, :, :nc])
    return np.ascontiguousarray(out, dtype=np.float32)


def _read_pixels(path):
    """The pixel array of an image file as imageio.v3.imread gives it. 8-bit grey, RGB and RGBA
    PNG/JPEG/BMP files are read with Pillow directly (the same array: imageio hands these modes
    over unchanged), which spares the ~130 ms of importing imageio in a warm `raster render`."""
    if Path(path).suffix.lower() in (".png", ".jpg", ".jpeg", ".bmp"):
        try:
            from PIL import Image
            with Image.open(path) as im:
                if im.mode in ("L", "RGB", "RGBA") and getattr(im, "n_frames", 1) == 1:
                    return np.array(im)
        except Exception:       # anything unusual: imageio decides (and reports) below
            pass
    import imageio.v3 as iio
    return iio.imread(path)


def load_image8(path, srgb: bool = True):
    """The 8-bit form of an image file, or None when it is not 8-bit RGB(A)/grey:
    (uint8 (H, W, C) C-contiguous, (C, 256) float32 table) such that table[c, raw[..., c]] equals
    load_image(path, srgb)[..., c] exactly (the table is the same conversion applied to 0..255)."""
    try:
        arr = np.asarray(_read_pixels(Path(path)))
    except Exception:
        return None
    if arr.ndim == 4:
        arr = arr[0]
    if arr.ndim == 2:
        arr = arr[:, :, None]
    if arr.dtype != np.uint8 or arr.ndim != 3 or arr.shape[2] not in (1, 3, 4):
        return None
    ramp = np.repeat(np.arange(256, dtype=np.uint8)[None, :, None], arr.shape[2], axis=2)
    table = _normalise_pixels(ramp, srgb)[0].T          # (C, 256), the exact per-channel values
    return np.ascontiguousarray(arr), np.ascontiguousarray(table, dtype=np.float32)


def load_image(path, srgb: bool = True) -> np.ndarray:
    """Read an image with imageio (PNG, JPEG, TIFF, BMP, ...; EXR if an EXR plugin is installed).

    8-bit data is divided by 255, 16-bit by 65535; if `srgb`, colour channels (not alpha) are then
    decoded with `srgb_to_linear`.  Float images are taken as linear and never decoded.  Grey images
    give C = 1, grey+alpha is expanded to RGBA.  Raises RenderError naming the file on failure.
    """
    path = Path(path)
    if not path.is_file():
        raise RenderError("texture file not found", file=path)
    try:
        arr = _read_pixels(path)
    except Exception as exc:
        hint = " (EXR needs an imageio EXR plugin, e.g. imageio[freeimage] or OpenEXR)" \
            if path.suffix.lower() == ".exr" else ""
        raise RenderError(f"cannot read image: {type(exc).__name__}: {exc}{hint}", file=path) from None
    try:
        return _normalise_pixels(arr, srgb)
    except ValueError as exc:
        raise RenderError(str(exc), file=path) from None


def to_rgb(img: np.ndarray) -> np.ndarray:
    """(H,W,C) -> (H,W,3) float32: grey is broadcast, alpha dropped."""
    img = np.asarray(img, dtype=np.float32)
    if img.ndim == 2:
        img = img[:, :, None]
    if img.shape[2] == 1:
        img = np.repeat(img, 3, axis=2)
    return np.ascontiguousarray(img[:, :, :3])


# ----------------------------------------------------------------------------- procedural

def _size(size) -> tuple[int, int]:
    """size -> (W, H): an int or [w, h]."""
    if np.ndim(size) == 0:
        w = h = int(size)
    else:
        w, h = (int(s) for s in size)
    if not (1 <= w <= 16384 and 1 <= h <= 16384):
        raise ValueError(f"texture size must be 1..16384, got {size!r}")
    return w, h


def _texel_uv(w: int, h: int):
    """u, v of texel centres: u = (i + 0.5)/W (columns), v = 1 − (j + 0.5)/H (rows, row 0 = top)."""
    u = (np.arange(w) + 0.5) / w
    v = 1.0 - (np.arange(h) + 0.5) / h
    return u[None, :], v[:, None]


def _two_colors(colors):
    c = np.asarray(colors, dtype=np.float64)
    if c.ndim == 1:              # two grey values
        c = np.repeat(c[:, None], 3, axis=1)
    if c.shape != (2, 3):
        raise ValueError(f"colors must be two RGB colours, got shape {c.shape}")
    return c[0], c[1]


def checker(size=512, scale=8, colors=((0.9, 0.9, 0.9), (0.1, 0.1, 0.1))) -> np.ndarray:
    """Checkerboard: texel (u, v) at its centre gets colors[0] if floor(u·scale) + floor(v·scale) is
    even, else colors[1].  (H, W, 3) float32; with an integer scale it tiles under wrap=repeat."""
    w, h = _size(size)
    a, b = _two_colors(colors)
    u, v = _texel_uv(w, h)
    odd = (np.floor(u * scale) + np.floor(v * scale)) % 2 == 1
    return np.ascontiguousarray(np.where(odd[:, :, None], b, a), dtype=np.float32)


def grid(size=512, scale=8, colors=((0.9, 0.9, 0.9), (0.1, 0.1, 0.1)), line_width=0.05) -> np.ndarray:
    """Grid lines: `scale` cells per side; a texel is colors[1] (line) if its centre lies within
    line_width/2 (fraction of a cell) of a cell border in u or v, else colors[0] (background)."""
    w, h = _size(size)
    a, b = _two_colors(colors)
    u, v = _texel_uv(w, h)
    half = line_width / 2.0

    def near(t):
        f = (t * scale) % 1.0
        return (f < half) | (f > 1.0 - half)

    line = near(u) | near(v)
    return np.ascontiguousarray(np.where(line[:, :, None], b, a), dtype=np.float32)


def noise_height(size=512, scale=8, seed=0, octaves=4) -> np.ndarray:
    """Deterministic tileable value noise in [0, 1], shape (H, W) float32.

    Octave o has an n×n lattice, n = max(1, round(scale·2^o)), of uniform values from
    numpy.random.default_rng([seed, o]); it is sampled at texel centres with periodic smoothstep
    (3t² − 2t³) bilinear interpolation, weighted 0.5^o; the sum is divided by the total weight.
    """
    w, h = _size(size)
    u, v = _texel_uv(w, h)
    total = np.zeros((h, w))
    wsum = 0.0
    for o in range(int(octaves)):
        n = max(1, int(round(scale * 2 ** o)))
        lattice = np.random.default_rng([int(seed), o]).random((n, n))
        x = u[0] * n
        y = (1.0 - v[:, 0]) * n         # lattice row 0 at the top, like the image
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
        top = lattice[y0][:, x0] * (1 - tx) + lattice[y0][:, x1] * tx
        bot = lattice[y1][:, x0] * (1 - tx) + lattice[y1][:, x1] * tx
        amp = 0.5 ** o
        total += amp * (top * (1 - ty)[:, None] + bot * ty[:, None])
        wsum += amp
    return np.ascontiguousarray(total / max(wsum, 1e-300), dtype=np.float32)


def noise(size=512, scale=8, colors=((0.0, 0.0, 0.0), (1.0, 1.0, 1.0)), seed=0, octaves=4) -> np.ndarray:
    """Noise colour texture: lerp(colors[0], colors[1], noise_height(...)), (H, W, 3) float32."""
    a, b = _two_colors(colors)
    t = noise_height(size, scale, seed, octaves).astype(np.float64)[:, :, None]
    return np.ascontiguousarray(a + (b - a) * t, dtype=np.float32)


def bricks_normal(size=512, scale=4, mortar=0.08) -> np.ndarray:
    """Tangent-space normal map of a running-bond brick wall, (H, W, 3) float32, ENCODED as
    rgb = n·0.5 + 0.5 (like a normal-map image; linear data, never sRGB).

    Tangent space: x = +u (right), y = +v (up in the image), z = out of the surface (OpenGL-style
    green; a DirectX-style consumer sets flip_green).  Lengths are in units of the brick height:
    `scale` bricks (2 units wide, 1 tall) across u, 2·scale rows across v, odd rows shifted by half a
    brick (so an integer scale tiles under wrap=repeat).  With d = (distance of the texel centre to
    the nearest brick edge) − mortar/2: d < 0 is the mortar groove floor and d >= mortar the brick
    face, both n = (0, 0, 1); in the bevel 0 <= d < mortar the normal leans 45° away from the brick,
    towards its nearest edge (left edge → (−1, 0, 1)/√2, top edge → (0, 1, 1)/√2, ...).
    """
    w, h = _size(size)
    if not mortar > 0:
        raise ValueError(f"mortar must be > 0, got {mortar!r}")
    u, v = _texel_uv(w, h)
    y = np.broadcast_to(v * (2.0 * scale), (h, w))
    row = np.floor(y)
    fy = y - row
    fx = np.mod(u * (2.0 * scale) + np.mod(row, 2.0), 2.0)
    dist = np.stack([fx, 2.0 - fx, fy, 1.0 - fy])           # left, right, bottom, top edge
    lean = np.array([[-1.0, 0.0], [1.0, 0.0], [0.0, -1.0], [0.0, 1.0]])
    nearest = np.argmin(dist, axis=0)
    d = np.min(dist, axis=0) - 0.5 * mortar
    bevel = (d >= 0) & (d < mortar)
    n = np.zeros((h, w, 3))
    n[:, :, 2] = 1.0
    n[:, :, :2] = np.where(bevel[:, :, None], lean[nearest], 0.0)
    n /= np.linalg.norm(n, axis=2, keepdims=True)
    return np.ascontiguousarray(n * 0.5 + 0.5, dtype=np.float32)


def waves(size=512, scale=8, axis="u") -> np.ndarray:
    """Height field h = 0.5 + 0.5·sin(2π·scale·t) at texel centres, t = u (axis "u": ridges run
    along v) or t = v (axis "v"); (H, W, 1) float32 in [0, 1]; an integer scale tiles."""
    w, h = _size(size)
    if axis not in ("u", "v"):
        raise ValueError(f"axis must be 'u' or 'v', got {axis!r}")
    u, v = _texel_uv(w, h)
    t = np.broadcast_to(u if axis == "u" else v, (h, w))
    return np.ascontiguousarray((0.5 + 0.5 * np.sin(2.0 * np.pi * scale * t))[:, :, None], dtype=np.float32)


def luminance(img) -> np.ndarray:
    """Height from a texture image: (H, W[, C]) -> (H, W) float32.  One channel is taken as is;
    RGB(A) gives the Rec. 709 luminance 0.2126·R + 0.7152·G + 0.0722·B of the (linear) values."""
    img = np.asarray(img)
    if img.ndim == 2:
        img = img[:, :, None]
    if img.shape[2] < 3:
        return np.ascontiguousarray(img[:, :, 0], dtype=np.float32)
    rgb = img[:, :, :3].astype(np.float64)
    return np.ascontiguousarray(rgb @ np.array([0.2126, 0.7152, 0.0722]), dtype=np.float32)


PROCEDURAL = {"checker": checker, "grid": grid, "noise": noise, "bricks_normal": bricks_normal,
              "waves": waves}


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


# ----------------------------------------------------------------------------- Texture object

@dataclass(eq=False)
class Texture:
    """A named texture.  `image()` loads/generates once and caches; `mips()` caches the chain.

    type 'image' reads `path` (RenderError if it is missing/corrupt at that time); procedural types
    call checker/grid/noise/bricks_normal/waves with `params` (size, scale, and colors, line_width /
    seed, octaves / mortar / axis).
    """
    name: str
    type: str = "image"
    path: Path | None = None
    params: dict = field(default_factory=dict)
    srgb: bool = True
    filter: str = "bilinear"
    wrap: str = "repeat"
    _image: np.ndarray | None = field(default=None, repr=False)
    _mips: list | None = field(default=None, repr=False)
    _image8: tuple | None = field(default=None, repr=False)

    def image(self) -> np.ndarray:
        if self._image is None:
            if self.type == "image":
                if self.path is None:
                    raise RenderError(f"texture {self.name!r} has no file")
                self._image = load_image(self.path, self.srgb)
            elif self.type in PROCEDURAL:
                self._image = PROCEDURAL[self.type](**self.params)
            else:
                raise RenderError(f"texture {self.name!r}: unknown type {self.type!r}")
        return self._image

    def image8(self):
        """(uint8 image, (C, 256) decode table) for 8-bit image files, else None (see
        load_image8); lets single-level textures be sampled with a quarter of the memory."""
        if self.type != "image" or self.path is None:
            return None
        if self._image8 is None:
            self._image8 = load_image8(self.path, self.srgb) or ()
        return self._image8 or None

    def mips(self) -> list[np.ndarray]:
        if self._mips is None:
            self._mips = build_mips(self.image())
        return self._mips

    def sample(self, u, v, lod=None):
        """Reference lookup with this texture's filter and wrap (see sample_reference)."""
        src = self.mips() if self.filter == "trilinear" else self.image()
        return sample_reference(src, u, v, self.filter, self.wrap, lod)
