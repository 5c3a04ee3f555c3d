"""Generate rasterizer/data/assets/spot/hmap.jpg: a stand-in for the GAMES101 course's Spot
height map, whose licence is not stated (so it is not shipped).

The course's hmap.jpg is an 800x800 colour image of small cobblestones encoded like a normal map
(mean RGB about 127, 127, 213); the course reads the height as the norm of the RGB colour and
raster as its luminance. This script makes an image of the same kind from scratch: a jittered
grid of 40x40 cells (Voronoi, seeded, tileable), each stone's height a rounded bevel towards its
border, and the colour the tangent-space normal of that height field, rgb = (n + 1)/2.

    python scripts/make_spot_hmap.py [OUT]        # default: the packaged file

Deterministic: the same pixels on every run (tests/test_newuser.py checks the shipped JPEG
against them).
"""
import sys
from pathlib import Path

import numpy as np

SIZE = 800
CELLS = 40
SEED = 101
STRENGTH = 3.0            # slope scale of the encoded normals
OUT = Path(__file__).resolve().parents[1] / "rasterizer" / "data" / "assets" / "spot" / "hmap.jpg"


def heights(size=SIZE, cells=CELLS, seed=SEED) -> np.ndarray:
    """(size, size) float64 heights in [0, 1]: rounded stones on a tileable jittered grid (each
    pixel's nearest and second-nearest cell point among the 5x5 cells around it)."""
    rng = np.random.default_rng(seed)
    jitter = 0.15 + 0.7 * rng.random((cells, cells, 2))           # point of cell (j, i) in cells
    u = (np.arange(size) + 0.5) / size * cells                     # pixel centres in cell units
    X, Y = np.meshgrid(u, u)
    ci, cj = np.floor(X).astype(int), np.floor(Y).astype(int)
    d1 = np.full(X.shape, np.inf)
    d2 = np.full(X.shape, np.inf)
    for dj in range(-2, 3):
        for di in range(-2, 3):
            i, j = ci + di, cj + dj
            p = jitter[j % cells, i % cells]                       # periodic: the map tiles
            d = np.hypot(i + p[..., 0] - X, j + p[..., 1] - Y)
            closer = d < d1
            d2 = np.where(closer, d1, np.minimum(d2, d))
            d1 = np.where(closer, d, d1)
    edge = d2 - d1                                  # 0 on a border, ~0.5 in a stone's middle
    h = np.clip(edge / 0.25, 0.0, 1.0)
    return np.sin(h * np.pi / 2) ** 0.7             # rounded bevel, flat-topped


def normal_rgb(h: np.ndarray, strength=STRENGTH) -> np.ndarray:
    """(H, W, 3) uint8: the tangent-space normal of the height field, rgb = (n + 1)/2 (v up)."""
    n = h.shape[0]
    dx = (np.roll(h, -1, axis=1) - np.roll(h, 1, axis=1)) * 0.5 * strength * n / CELLS / 4
    dy = (np.roll(h, 1, axis=0) - np.roll(h, -1, axis=0)) * 0.5 * strength * n / CELLS / 4
    nrm = np.stack([-dx, -dy, np.ones_like(h)], axis=2)
    nrm /= np.linalg.norm(nrm, axis=2, keepdims=True)
    return np.round((nrm * 0.5 + 0.5) * 255).astype(np.uint8)


def image() -> np.ndarray:
    return normal_rgb(heights())


def main(argv):
    from PIL import Image
    out = Path(argv[0]) if argv else OUT
    out.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(image()).save(out, format="JPEG", quality=90, subsampling=0)
    print(out)


if __name__ == "__main__":
    main(sys.argv[1:])
