"""Property tests (hypothesis) for the rasterizer's coverage, depth and clipping rules.

1. Random triangle soups full of degenerate, sliver, sub-pixel, on-sample-centre, guard-band and
   behind-the-camera triangles: the fast path (rasterizer.frame.pipeline) has no NaN/inf in any buffer,
   and tri_id / zkey equal the oracle (rasterizer.oracle.raster) exactly (b0/b1 to 1e-5).
2. Random tilings - fans of random star-shaped polygons and jittered grids, with random winding,
   random vertex rotation and random per-vertex w: every sample strictly inside the polygon is
   covered exactly once, every sample outside never, boundary samples at most once (counted with
   rasterizer.oracle.raster.coverage; the expected inside/outside is exact integer geometry on the
   snapped vertices, independent of the rasterizer).
3. Random perspective cameras (look_at + perspective, random fov/near/far) with triangles
   crossing the near plane and behind the camera: fast path = oracle.
4. Thread count (1 vs 2) and tile size (8/16/32/64): bitwise identical buffers.

The structure (sizes, counts, mix of kinds) is drawn by hypothesis; the coordinates come from a
numpy Generator seeded by a drawn seed, which keeps examples fast (a failing example prints its
seed and parameters; rerun it with @example or `random_soup(seed, ...)`).

Budget: the 'ci' profile (default, 12 examples per test) rasterizes > 10^4 random triangles in
total; RANDOM_TRIANGLES counts them per test and test_zz_random_triangle_budget asserts the sum
when the whole module ran. Nightly: `pytest tests/test_properties.py --hypothesis-profile=deep`.
"""
from __future__ import annotations

import collections

import numba
import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st

from hard_cases._harness import check_buffers
from rasterizer.core import transforms
from rasterizer.frame import pipeline
from rasterizer.oracle import raster
from rasterizer.core.sample_patterns import sample_offsets

RANDOM_TRIANGLES: collections.Counter = collections.Counter()
SIZES = [(32, 32), (64, 64), (48, 24), (17, 33), (40, 7)]


# ----------------------------------------------------------------------------- generators

KINDS = ("plain", "tiny", "sliver", "collinear", "duplicate", "point", "on_grid", "huge",
         "behind", "shared")


def _to_clip(xy, W, H, z, w):
    xy = np.asarray(xy, np.float64).reshape(-1, 2)
    x = xy[:, 0] / W * 2 - 1
    y = 1 - xy[:, 1] / H * 2
    return np.stack([x * w, y * w, z * w, w], axis=1)


def random_soup(seed, n, W, H, weights=None, ortho=False):
    """(clip (V,4) float32, faces (F,3) int32, kinds list) mixing every kind in KINDS."""
    rng = np.random.default_rng(seed)
    p = np.ones(len(KINDS)) if weights is None else np.asarray(weights, float)
    p = p / p.sum()
    verts, faces, kinds = [], [], []

    def add(xy, z=None, w=None):
        k = len(xy)
        z = rng.uniform(-0.95, 0.95, k) if z is None else np.broadcast_to(z, (k,))
        w = (np.ones(k) if ortho else rng.uniform(0.3, 3.0, k)) if w is None else np.broadcast_to(w, (k,))
        base = sum(len(v) for v in verts)
        verts.append(_to_clip(xy, W, H, z, w))
        return [base + i for i in range(k)]

    def pt(margin=0.2):
        return rng.uniform([-margin * W, -margin * H], [(1 + margin) * W, (1 + margin) * H])

    for _ in range(n):
        kind = KINDS[rng.choice(len(KINDS), p=p)]
        if kind == "shared" and not faces:
            kind = "plain"
        if kind == "plain":
            f = add(np.array([pt(), pt(), pt()]))
        elif kind == "tiny":
            c = pt(0)
            f = add(c + rng.uniform(-1, 1, (3, 2)) * 10.0 ** rng.uniform(-2.5, 0))
        elif kind == "sliver":
            a = pt(0)
            d = rng.normal(size=2)
            d /= np.linalg.norm(d)
            length = 10.0 ** rng.uniform(1, 4)
            b = a + d * length
            c = a + d * length * rng.uniform() + np.array([-d[1], d[0]]) * 10.0 ** rng.uniform(-6, -1)
            f = add(np.array([a, b, c]) - d * length * rng.uniform(0, 0.5))
        elif kind == "collinear":
            a, b = pt(), pt()
            t = rng.choice([0.25, 0.5, 0.75, 2.0, -1.0, rng.uniform()])
            f = add(np.array([a, b, a + t * (b - a)]))
        elif kind == "duplicate":
            a, b = pt(), pt()
            f = add(np.array([a, b, a])[rng.permutation(3)])
        elif kind == "point":
            f = add(np.repeat(pt()[None], 3, axis=0))
        elif kind == "on_grid":   # pixel centres, pixel corners, tile edges, 1/16 px sample grid
            step = rng.choice([0.5, 1.0, 8.0, 1 / 16])
            f = add(np.round(np.array([pt(0.05), pt(0.05), pt(0.05)]) / step) * step,
                    w=1.0 if rng.random() < 0.7 else None)
        elif kind == "huge":      # beyond the guard band (2^21 px): clipped in x/y
            q = np.array([pt(), pt(), pt()])
            q[rng.integers(3)] += rng.choice([-1, 1], 2) * 10.0 ** rng.uniform(5, 7.5)
            if rng.random() < 0.3:
                q[rng.integers(3)] += rng.choice([-1, 1], 2) * 10.0 ** rng.uniform(5, 7.5)
            f = add(q)
        elif kind == "behind":    # some vertices behind the camera (w < 0) or beyond near/far
            w = rng.uniform(0.3, 3.0, 3)
            k = rng.integers(1, 3)
            w[rng.choice(3, k, replace=False)] *= -rng.uniform(0.01, 1, k)
            z = rng.uniform(-1.5, 1.5, 3)
            f = add(np.array([pt(), pt(), pt()]), z=z, w=w)
        else:                     # "shared": reuse an edge of an earlier triangle (ties on edges)
            g = faces[rng.integers(len(faces))]
            i = rng.integers(3)
            new = add(np.array([pt()]))
            f = [g[i], g[(i + 1) % 3], new[0]] if rng.random() < 0.5 else [g[(i + 1) % 3], g[i], new[0]]
        faces.append(list(f))
        kinds.append(kind)
    clip = np.concatenate(verts).astype(np.float32)
    return clip, np.array(faces, np.int32).reshape(-1, 3), kinds


def fast_copy(clip, faces, W, H, spp, cull="none", projection="perspective", tile_size=32):
    stats = {}
    v = pipeline.visibility(clip, faces, W, H, spp, cull, projection, tile_size=tile_size,
                            stats=stats)
    return (v.tri_id.copy(), v.zkey.copy(), v.b0.copy(), v.b1.copy()), stats


def assert_matches_reference(clip, faces, W, H, spp, cull="none", projection="perspective"):
    (tri_id, zkey, b0, b1), stats = fast_copy(clip, faces, W, H, spp, cull, projection)
    check_buffers(tri_id, zkey, b0, b1)
    with np.errstate(all="ignore"):
        ref = raster.visibility(clip, faces, W, H, spp, cull, projection)
    bad = ref.tri_id != tri_id
    assert not bad.any(), (f"tri_id differs at {int(bad.sum())} samples, first "
                           f"{np.argwhere(bad)[0].tolist()}: fast {tri_id[bad][0]}, "
                           f"ref {ref.tri_id[bad][0]}")
    assert np.array_equal(zkey.view(np.uint32), ref.zkey.view(np.uint32)), "zkey differs"
    np.testing.assert_allclose(b0, ref.b0, atol=1e-5, rtol=0)
    np.testing.assert_allclose(b1, ref.b1, atol=1e-5, rtol=0)
    return stats


# ----------------------------------------------------------------------------- 1. soups

@given(seed=st.integers(0, 2 ** 32 - 1), n=st.integers(250, 500), size=st.sampled_from(SIZES),
       spp=st.sampled_from([1, 4, 16]), cull=st.sampled_from(["none", "back", "front"]),
       projection=st.sampled_from(["perspective", "orthographic"]),
       weights=st.lists(st.floats(0.05, 1.0), min_size=len(KINDS), max_size=len(KINDS)))
def test_random_soups_match_reference(seed, n, size, spp, cull, projection, weights):
    W, H = size
    clip, faces, _ = random_soup(seed, n, W, H, weights, ortho=projection == "orthographic")
    stats = assert_matches_reference(clip, faces, W, H, spp, cull, projection)
    assert stats["triangles_in"] == n
    RANDOM_TRIANGLES["soups"] += n


# ----------------------------------------------------------------------------- 2. tilings

def snapped(clip, W, H):
    X, Y = raster.snap(clip.astype(np.float64), W, H)
    return np.stack([X, Y], axis=1)


def polygon_classes(poly, W, H, spp):
    """Exact integer geometry on (n,2) int64 fixed-point vertices of a simple polygon:
    -> inside, on_boundary (H, W, S) bool arrays for every sample."""
    off = sample_offsets(spp)
    SX = np.arange(W)[None, :, None] * 256 + off[None, None, :, 0]
    SY = np.arange(H)[:, None, None] * 256 + off[None, None, :, 1]
    SX, SY = np.broadcast_arrays(SX, SY)
    inside = np.zeros(SX.shape, bool)
    on = np.zeros(SX.shape, bool)
    n = len(poly)
    for i in range(n):
        (aX, aY), (bX, bY) = poly[i], poly[(i + 1) % n]
        cross = (bX - aX) * (SY - aY) - (bY - aY) * (SX - aX)
        on |= ((cross == 0) & (SX >= min(aX, bX)) & (SX <= max(aX, bX))
               & (SY >= min(aY, bY)) & (SY <= max(aY, bY)))
        if aY == bY:
            continue
        straddle = (aY > SY) != (bY > SY)
        # SX < x-intersection  <=>  (SX - aX) * (bY - aY) < (SY - aY) * (bX - aX)   (sign of dY)
        lhs = (SX - aX) * (bY - aY)
        rhs = (SY - aY) * (bX - aX)
        left = lhs < rhs if bY > aY else lhs > rhs
        inside ^= straddle & left
    return inside & ~on, on


def star_polygon(rng, W, H):
    """(centre (2,), rim (k,2)) fixed-point star-shaped polygon around the centre."""
    k = int(rng.integers(3, 64))
    ang = np.sort(rng.uniform(0, 2 * np.pi, k))
    gaps = np.diff(np.concatenate([ang, [ang[0] + 2 * np.pi]]))
    if gaps.max() >= np.pi * 0.95:          # keep the centre strictly inside the polygon
        ang = (np.arange(k) + rng.uniform(0.1, 0.9, k)) * 2 * np.pi / k
    c = rng.uniform([0.2 * W, 0.2 * H], [0.8 * W, 0.8 * H])
    r = rng.uniform(0.15, 0.9, k) * max(W, H) * rng.choice([0.5, 1.0, 3.0])
    rim = c + np.stack([np.cos(ang), -np.sin(ang)], axis=1) * r[:, None]
    return np.rint(c * 256).astype(np.int64), np.rint(rim * 256).astype(np.int64)


def jittered_grid(rng, W, H):
    """(vertices (V,2) fixed point, quads (Q,4) vertex ids CCW-ish, boundary ring ids)."""
    nx, ny = (int(v) for v in rng.integers(1, 15, 2))
    cell = rng.uniform(2.0, 0.35 * max(W, H))
    x0, y0 = rng.uniform(-0.3 * W, 0.6 * W), rng.uniform(-0.3 * H, 0.6 * H)
    gx, gy = np.meshgrid(np.arange(nx + 1), np.arange(ny + 1), indexing="xy")
    jit = rng.uniform(-0.2, 0.2, (ny + 1, nx + 1, 2))
    xy = np.stack([x0 + (gx + jit[..., 0]) * cell, y0 + (gy + jit[..., 1]) * cell], axis=-1)
    V = np.rint(xy.reshape(-1, 2) * 256).astype(np.int64)
    vid = np.arange((ny + 1) * (nx + 1)).reshape(ny + 1, nx + 1)
    quads = np.stack([vid[:-1, :-1], vid[:-1, 1:], vid[1:, 1:], vid[1:, :-1]], axis=-1).reshape(-1, 4)
    ring = np.concatenate([vid[0, :], vid[1:, -1], vid[-1, -2::-1], vid[-2:0:-1, 0]])
    return V, quads, ring


def randomise(faces, rng):
    """Random winding (swap two vertices) and random rotation of each triangle's vertex order."""
    faces = faces.copy()
    flip = rng.random(len(faces)) < 0.5
    faces[flip] = faces[flip][:, [0, 2, 1]]
    rot = rng.integers(0, 3, len(faces))
    return np.stack([np.roll(f, r) for f, r in zip(faces, rot)]).astype(np.int32)


def fixed_to_clip(V, W, H, w, z):
    xy = V.astype(np.float64) / 256
    return _to_clip(xy, W, H, z, w).astype(np.float32)


def check_tiling(V, faces, poly_ids, W, H, spp, rng):
    """Render the tiling with random per-vertex w and z; check exactly-once coverage."""
    w = rng.uniform(0.25, 4.0, len(V)) if rng.random() < 0.7 else np.ones(len(V))
    z = rng.uniform(-0.9, 0.9, len(V))
    clip = fixed_to_clip(V, W, H, w, z)
    S = snapped(clip, W, H)
    assume(np.array_equal(S, V))                 # the float32 round trip kept every vertex
    inside, on = polygon_classes(V[poly_ids], W, H, spp)
    with np.errstate(all="ignore"):
        cov = raster.coverage(clip, faces, W, H, spp)
    cracks = inside & (cov == 0)
    doubles = cov > 1
    assert not cracks.any(), f"{int(cracks.sum())} interior samples not covered (crack)"
    assert not doubles.any(), f"{int(doubles.sum())} samples covered twice"
    assert not (~inside & ~on & (cov > 0)).any(), "samples outside the polygon covered"
    (tri_id, zkey, b0, b1), _ = fast_copy(clip, faces, W, H, spp)
    check_buffers(tri_id, zkey, b0, b1)
    assert np.array_equal(tri_id > 0, cov > 0), "fast path coverage differs from the oracle"
    with np.errstate(all="ignore"):
        ref = raster.visibility(clip, faces, W, H, spp)
    assert np.array_equal(tri_id, ref.tri_id)
    return len(faces)


@given(seed=st.integers(0, 2 ** 32 - 1), size=st.sampled_from([(32, 32), (64, 64), (64, 32)]),
       spp=st.sampled_from([1, 4, 16]), splits=st.integers(0, 3))
def test_star_polygon_fans_cover_interior_exactly_once(seed, size, spp, splits):
    W, H = size
    rng = np.random.default_rng(seed)
    c, rim = star_polygon(rng, W, H)
    # optionally split rim edges at exact midpoints (more, thinner fan triangles; no T-junctions)
    for _ in range(splits):
        mid = (rim + np.roll(rim, -1, axis=0)) // 2
        rim = np.stack([rim, mid], axis=1).reshape(-1, 2)
        keep = np.ones(len(rim), bool)
        keep[1:] = np.any(rim[1:] != rim[:-1], axis=1)
        rim = rim[keep]
    V = np.concatenate([c[None], rim])
    k = len(rim)
    faces = np.array([[0, 1 + i, 1 + (i + 1) % k] for i in range(k)], np.int32)
    # a star-shaped polygon seen from c: every fan triangle must be non-degenerate and CCW
    e1, e2 = V[faces[:, 1]] - c, V[faces[:, 2]] - c
    assume((e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0] < 0).all())
    n = check_tiling(V, randomise(faces, rng), np.arange(1, k + 1), W, H, spp, rng)
    RANDOM_TRIANGLES["star_fans"] += n


@given(seed=st.integers(0, 2 ** 32 - 1), size=st.sampled_from([(32, 32), (64, 64), (48, 64)]),
       spp=st.sampled_from([1, 4, 8]))
def test_jittered_grids_cover_interior_exactly_once(seed, size, spp):
    W, H = size
    rng = np.random.default_rng(seed)
    V, quads, ring = jittered_grid(rng, W, H)
    diag = rng.random(len(quads)) < 0.5          # random diagonal per quad
    a, b, c, d = quads.T
    t1 = np.where(diag[:, None], np.stack([a, b, c], 1), np.stack([a, b, d], 1))
    t2 = np.where(diag[:, None], np.stack([a, c, d], 1), np.stack([b, c, d], 1))
    faces = np.concatenate([t1, t2]).astype(np.int32)
    faces = faces[rng.permutation(len(faces))]
    n = check_tiling(V, randomise(faces, rng), ring, W, H, spp, rng)
    RANDOM_TRIANGLES["jittered_grids"] += n


# ----------------------------------------------------------------------------- 3. clipping

@given(seed=st.integers(0, 2 ** 32 - 1), n=st.integers(150, 300), size=st.sampled_from(SIZES),
       spp=st.sampled_from([1, 4]), fov=st.floats(10, 170), near=st.floats(1e-3, 1.0),
       ratio=st.sampled_from([10.0, 1e3, 1e5]), cull=st.sampled_from(["none", "back"]))
def test_random_cameras_clipping_matches_reference(seed, n, size, spp, fov, near, ratio, cull):
    W, H = size
    rng = np.random.default_rng(seed)
    eye = rng.uniform(-5, 5, 3)
    fwd = rng.normal(size=3)
    up = rng.normal(size=3)
    assume(np.linalg.norm(np.cross(fwd, up)) > 1e-3 * np.linalg.norm(fwd) * np.linalg.norm(up))
    view = transforms.look_at(eye, eye + fwd, up)
    proj = transforms.perspective(fov, W / H, near, near * ratio)
    # triangles around the eye: centres within a few near-distances to a few units, some huge
    centres = eye + rng.normal(size=(n, 3)) * rng.choice([near * 3, 1.0, 4.0], (n, 1))
    spread = rng.choice([near, 0.5, 3.0, 50.0], (n, 1, 1))
    pts = centres[:, None, :] + rng.normal(size=(n, 3, 3)) * spread
    clip = transforms.to_clip(proj @ view, pts.reshape(-1, 3))
    faces = np.arange(3 * n, dtype=np.int32).reshape(n, 3)
    stats = assert_matches_reference(clip, faces, W, H, spp, cull)
    assert stats["triangles_clipped"] > 0, "the configuration must exercise the clipper"
    RANDOM_TRIANGLES["clipping"] += n


# ----------------------------------------------------------------------------- 4. threads, tiles

@given(seed=st.integers(0, 2 ** 32 - 1), n=st.integers(400, 800), size=st.sampled_from(SIZES),
       spp=st.sampled_from([1, 4, 8]), cull=st.sampled_from(["none", "back"]))
def test_thread_count_and_tile_size_independent(seed, n, size, spp, cull):
    W, H = size
    clip, faces, _ = random_soup(seed, n, W, H)
    before = numba.get_num_threads()
    outs = {}
    try:
        for threads in (1, 2):
            numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
            for tile in (8, 16, 32, 64):
                bufs, _ = fast_copy(clip, faces, W, H, spp, cull, tile_size=tile)
                outs[threads, tile] = [b.view(np.uint32) if b.dtype == np.float32 else b
                                       for b in bufs]
    finally:
        numba.set_num_threads(before)
    first = outs[1, 32]
    check_buffers(*[b.view(np.float32) if i else b for i, b in enumerate(first)])
    for key, bufs in outs.items():
        for name, a, b in zip(("tri_id", "zkey", "b0", "b1"), first, bufs):
            assert np.array_equal(a, b), f"{name} differs for threads/tile {key}"
    RANDOM_TRIANGLES["threads_tiles"] += n


# ----------------------------------------------------------------------------- budget

PROPERTY_TESTS = ("soups", "star_fans", "jittered_grids", "clipping", "threads_tiles")


def test_zz_random_triangle_budget():
    """The CI profile must rasterize >= 10^4 random triangles over the module (runs last)."""
    if any(k not in RANDOM_TRIANGLES for k in PROPERTY_TESTS):
        pytest.skip("only meaningful when every property test in this module ran")
    total = sum(RANDOM_TRIANGLES.values())
    print(f"random triangles this run: {total} {dict(RANDOM_TRIANGLES)}")
    assert total >= 10_000, dict(RANDOM_TRIANGLES)
