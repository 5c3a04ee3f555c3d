"""Procedural textures: checker, grid, value noise, a brick normal map, waves.

Each generator returns a float32 (H, W, C) image (row 0 = top) for texel centres; its keyword
defaults are the scene defaults (textures.PROCEDURAL_DEFAULTS reads them). Pure NumPy.
"""
from __future__ import annotations

import numpy as np

from rasterizer.core.limits import MAX_SIZE

__all__ = ["checker", "grid", "noise_height", "noise", "bricks_normal", "waves", "PROCEDURAL"]


def _size(size) -> tuple[int, int]:
    """size -> (W, H): an int or [w, h]."""
    if np.ndim(size) == 0:
        w = h = int(size)
    else:
        w, h = (int(s) for s in size)
    if not (1 <= w <= MAX_SIZE and 1 <= h <= MAX_SIZE):
        raise ValueError(f"texture size must be 1..{MAX_SIZE}, got {size!r}")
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
    # floor(u·s) + floor(v·s) is odd exactly when the two floors differ in parity: one parity per
    # column and per row, then their outer XOR (the same texels as the 2D sum, ~20x faster)
    odd = (np.floor(u * scale) % 2 == 1) != (np.floor(v * scale) % 2 == 1)
    out = np.empty((h, w, 3), np.float32)
    out[...] = a.astype(np.float32)
    out[odd] = b.astype(np.float32)
    return out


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


PROCEDURAL = {"checker": checker, "grid": grid, "noise": noise, "bricks_normal": bricks_normal,
              "waves": waves}


