"""The fast path (rasterizer.frame.pipeline) against the oracle (rasterizer.oracle.raster), on random scenes.

tri_id and zkey must match exactly, b0/b1 to 1e-5. Scenes are clip-space triangle soups mixing
ordinary triangles, vertices behind the camera (near-plane clipping), vertices far beyond the
guard band, slivers, degenerate triangles, shared vertices (depth ties) and big overlapping
triangles. The fast path must also be bitwise deterministic over thread counts and tile sizes.
"""
import numba
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from rasterizer.frame import pipeline as P
from rasterizer.oracle import raster as R

SPPS = [1, 4, 8, 16]
CULLS = ["none", "back", "front"]
PROJECTIONS = ["perspective", "orthographic"]


def random_scene(seed, n=24):
    """(clip (V,4) float32, faces (F,3) int32) with a bit of everything."""
    rng = np.random.default_rng(seed)
    tris = []

    def vert(w=None, spread=1.3, zspread=1.2):
        if w is None:
            w = rng.uniform(0.3, 4.0) if rng.random() < 0.85 else rng.uniform(-2.0, 0.3)
        x, y = rng.uniform(-spread, spread, 2) * abs(w if w != 0 else 1.0)
        z = rng.uniform(-zspread, zspread) * abs(w if w != 0 else 1.0)
        return [x, y, z, w]

    for _ in range(n):
        kind = rng.choice(["plain", "near", "guard", "sliver", "degenerate", "big"],
                          p=[0.35, 0.2, 0.08, 0.15, 0.1, 0.12])
        if kind == "plain":
            w = rng.uniform(0.5, 3.0)
            tris.append([vert(w * rng.uniform(0.8, 1.25), spread=1.0, zspread=0.95) for _ in range(3)])
        elif kind == "near":      # some vertices behind the camera / the near plane (or beyond far)
            t = [vert(zspread=2.5) for _ in range(3)]
            if rng.random() < 0.5:
                t[0][3] = -abs(t[0][3])
            tris.append(t)
        elif kind == "guard":     # a vertex millions of pixels away: guard-band clipping
            t = [vert(spread=1.0, zspread=0.9) for _ in range(3)]
            t[rng.integers(3)][0] *= rng.choice([-1, 1]) * 10.0 ** rng.uniform(4.5, 7)
            tris.append(t)
        elif kind == "sliver":
            a = np.array(vert(spread=1.0, zspread=0.9))
            b = np.array(vert(a[3], spread=1.0, zspread=0.9))
            c = a + (b - a) * rng.uniform(0, 1) + rng.normal(0, 10.0 ** rng.uniform(-5, -2), 4) * [1, 1, 0, 0]
            tris.append([a, b, c])
        elif kind == "degenerate":
            a = np.array(vert(1.0, spread=1.0, zspread=0.9))
            b = np.array(vert(1.0, spread=1.0, zspread=0.9))
            tris.append([a, b, a if rng.random() < 0.5 else (a + b) / 2])
        else:                     # big overlapping triangles at various depths
            w = rng.uniform(0.5, 3.0)
            z = rng.uniform(-0.9, 0.9, 3) * w
            pts = rng.uniform(-4, 4, (3, 2)) * w
            tris.append([[pts[k, 0], pts[k, 1], z[k], w] for k in range(3)])
    clip = np.asarray(tris, dtype=np.float64).reshape(-1, 4)
    faces = np.arange(len(clip)).reshape(-1, 3)
    # shared vertices: some triangles reuse a neighbour's vertices (ties, shared edges); duplicates
    for f in range(1, len(faces)):
        r = rng.random()
        if r < 0.15:
            faces[f, :2] = faces[f - 1, [1, 0]]
        elif r < 0.2:
            faces[f] = faces[f - 1][rng.permutation(3)]
    return clip.astype(np.float32), faces.astype(np.int32)


def assert_same(fast, ref, label=""):
    bad = fast.tri_id != ref.tri_id
    assert not bad.any(), f"{label} tri_id differs at {int(bad.sum())} samples, first {np.argwhere(bad)[0]}"
    zbad = fast.zkey.view(np.int32) != ref.zkey.view(np.int32)
    assert not zbad.any(), (f"{label} zkey differs at {int(zbad.sum())} samples, first "
                            f"{np.argwhere(zbad)[0]}: {fast.zkey[zbad][0]!r} vs {ref.zkey[zbad][0]!r}")
    for name in ("b0", "b1"):
        a, b = getattr(fast, name), getattr(ref, name)
        err = np.abs(a.astype(np.float64) - b)
        assert np.all(err <= 1e-5), f"{label} {name} max error {err.max()} at {np.argwhere(err > 1e-5)[0]}"


def fast_visibility(*args, **kw):
    vis = P.visibility(*args, **kw)
    return type(vis)(vis.tri_id.copy(), vis.zkey.copy(), vis.b0.copy(), vis.b1.copy())


sizes = st.tuples(st.integers(1, 48), st.integers(1, 40))


@pytest.mark.parametrize("projection", PROJECTIONS)
@pytest.mark.parametrize("cull", CULLS)
@pytest.mark.parametrize("spp", SPPS)
@given(seed=st.integers(0, 2 ** 32 - 1), size=sizes, n=st.integers(1, 24))
def test_fast_path_matches_reference(spp, cull, projection, seed, size, n):
    W, H = size
    clip, faces = random_scene(seed, n)
    ref = R.visibility(clip, faces, W, H, spp=spp, cull=cull, projection=projection)
    fast = fast_visibility(clip, faces, W, H, spp=spp, cull=cull, projection=projection)
    assert_same(fast, ref, f"seed={seed} W={W} H={H} n={n}")


@pytest.mark.parametrize("seed", range(4))
def test_fixed_scenes_larger_image(seed):
    # odd-sized image spanning several tiles, many triangles, every option once
    W, H = 97, 61
    clip, faces = random_scene(1000 + seed, 60)
    spp = SPPS[seed]
    cull = CULLS[seed % 3]
    proj = PROJECTIONS[seed % 2]
    ref = R.visibility(clip, faces, W, H, spp=spp, cull=cull, projection=proj)
    fast = fast_visibility(clip, faces, W, H, spp=spp, cull=cull, projection=proj)
    assert (ref.tri_id > 0).mean() > 0.2      # the scene really covers something
    assert_same(fast, ref, f"seed={1000 + seed}")


def test_empty_and_all_culled_scenes():
    clip = np.zeros((0, 4), np.float32)
    faces = np.zeros((0, 3), np.int32)
    for impl in (R.visibility, fast_visibility):
        vis = impl(clip, faces, 5, 3, spp=4)
        assert vis.tri_id.shape == (3, 5, 4) and not vis.tri_id.any()
    clip, faces = random_scene(5, 10)
    behind = clip.copy()
    behind[:, 2] = -2 * np.abs(behind[:, 3]) - 1      # all behind the near plane
    assert_same(fast_visibility(behind, faces, 9, 7), R.visibility(behind, faces, 9, 7))


def _bitwise_equal(a, b):
    return all(np.array_equal(getattr(a, f).view(np.int32), getattr(b, f).view(np.int32))
               for f in ("tri_id", "zkey", "b0", "b1"))


@pytest.fixture
def restore_threads():
    n = numba.get_num_threads()
    yield
    numba.set_num_threads(n)


@pytest.mark.parametrize("seed", [11, 12])
def test_fast_path_deterministic_over_threads_and_tiles(seed, restore_threads):
    W, H = 83, 57
    clip, faces = random_scene(seed, 80)
    outs = []
    for threads in sorted({1, min(2, numba.config.NUMBA_NUM_THREADS)}):
        numba.set_num_threads(threads)
        for tile in (8, 16, 32, 64):
            outs.append(((threads, tile), fast_visibility(clip, faces, W, H, spp=4, tile_size=tile)))
    base_key, base = outs[0]
    for key, vis in outs[1:]:
        assert _bitwise_equal(base, vis), f"{key} differs from {base_key}"
    assert_same(base, R.visibility(clip, faces, W, H, spp=4))


_W0_SCRIPT = """
import numpy as np
from rasterizer.frame import pipeline as P; from rasterizer.oracle import raster as R
clip = np.array([[0.1, 0.1, 0.0, 1.0], [-0.1, -0.1, 0.0, -1.0], [0.5, -0.2, 0.0, 1.0]] * 8, np.float32)
clip[3:, 2] += np.repeat(np.arange(1, 8), 3).astype(np.float32) * 1e-3 * clip[3:, 3]
faces = np.arange(24, dtype=np.int32).reshape(-1, 3)
fast = P.visibility(clip, faces, 16, 16)
ref = R.visibility(clip, faces, 16, 16)
assert np.array_equal(fast.tri_id, ref.tri_id) and np.array_equal(fast.zkey, ref.zkey)
print("OK")
"""


def test_fast_path_survives_clipped_vertex_at_clip_origin():
    # bug found by this suite: a clipped vertex at (0,0,0,0) made setup divide by w = 0 inside a
    # prange (SystemError, sometimes a segfault). Run in a subprocess so a regression cannot kill
    # the test session.
    import os
    import subprocess
    import sys
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(filter(None, [root, os.environ.get("PYTHONPATH")])))
    r = subprocess.run([sys.executable, "-c", _W0_SCRIPT], capture_output=True, text=True, timeout=120,
                       env=env)
    assert r.returncode == 0 and "OK" in r.stdout, (r.returncode, r.stderr[-500:])


def test_reused_buffers_give_the_same_result_as_fresh_ones():
    """Frame buffers are reused across frames and tiles that stay empty are not cleared again:
    rendering soup A, then soup B (and B at another tile size) into the same buffers must equal
    rendering B into fresh buffers, bit for bit."""
    rng = np.random.default_rng(7)
    W, H = 96, 64

    def soup(n, spread):
        c = np.concatenate([rng.uniform(-spread, spread, (n * 3, 2)), rng.uniform(-0.5, 0.5, (n * 3, 1)),
                            np.ones((n * 3, 1))], axis=1).astype(np.float32)
        return c, np.arange(n * 3, dtype=np.int32).reshape(-1, 3)

    a, fa = soup(40, 1.0)            # covers most tiles
    b, fb = soup(3, 0.3)             # covers a few tiles in the middle
    for spp in (1, 4):
        bufs = P.VisibilityBuffers(W, H, spp)
        P.visibility(a, fa, W, H, spp, buffers=bufs)
        for tile in (32, 16, 32):
            got = P.visibility(b, fb, W, H, spp, tile_size=tile, buffers=bufs)
            want = P.visibility(b, fb, W, H, spp, tile_size=tile)
            for k in ("tri_id", "zkey", "b0", "b1"):
                assert np.array_equal(getattr(got, k), getattr(want, k)), (spp, tile, k)


def test_renderer_reuse_across_cameras_matches_a_fresh_renderer():
    import copy
    import rasterizer
    scene = rasterizer.load_scene({
        "render": {"width": 80, "height": 60, "samples": 4, "shading": "pixel",
                   "background": [0.2, 0.1, 0.05]},
        "camera": {"eye": [0, 0, 4]},
        "lights": {"ambient": 0.2, "points": [{"position": [2, 3, 4], "intensity": 20}]},
        "objects": [{"primitive": {"type": "uv_sphere", "segments": 24, "rings": 12},
                     "material": {"shader": "blinn_phong",
                                  "color": {"type": "checker", "size": 32, "filter": "trilinear"}}}]})
    far = copy.deepcopy(scene.camera)
    far.eye = np.array([3.0, 1.0, 9.0])
    R = rasterizer.Renderer(scene)
    R.render()
    reused = R.render(camera=far).color.copy()
    fresh = rasterizer.Renderer(scene).render(camera=far).color
    assert np.array_equal(reused, fresh)


def _tile_order_numpy(bin_off, clean):
    # the order's definition in NumPy (loop.tile_order's kernel must give it exactly)
    work = np.diff(bin_off)
    cost = work + 8 * (work > 0)
    order = np.argsort(-cost, kind="stable")
    if clean:
        done = work == 0
        for flags in clean:
            done &= flags.view(np.bool_)
        order = order[~done[order]]
    acc = np.cumsum(cost)
    half = int(np.searchsorted(acc, acc[-1] / 2)) if acc.size else 0
    upper = order <= half
    return np.concatenate((order[upper], order[~upper][::-1])).astype(np.int64)


@pytest.mark.parametrize("seed", range(6))
def test_tile_order_is_every_tile_once_dearest_first_from_both_ends(seed):
    """The workers' tile list: each tile that needs visiting exactly once (empty bins clean in
    every written output left out), the upper part dearest first at the front, the lower part
    dearest last at the back, ties in row-major order - the NumPy definition, bit for bit."""
    from rasterizer.tiles import loop
    rng = np.random.default_rng(seed)
    n = [0, 1, 7, 121, 510, 4096][seed]
    lens = rng.integers(0, 4, n) * rng.integers(0, 50, n)       # many empty bins and ties
    bin_off = np.concatenate(([0], np.cumsum(lens))).astype(np.int64)
    for k in range(4):
        clean = tuple(rng.integers(0, 2, n).astype(np.int8) for _ in range(k))
        got = loop.tile_order(bin_off, clean)
        assert got.dtype == np.int64
        assert np.array_equal(got, _tile_order_numpy(bin_off, clean)), (n, k)
    assert sorted(loop.tile_order(bin_off)) == list(range(n))


def test_parallel_binning_keeps_submission_order_on_many_triangles():
    """>= PARALLEL_MIN_FACES triangles are set up and binned in parallel chunks: every bin must
    still list its triangles in submission order, and the image must equal the reference (ids,
    depth) for 1 and 2 threads."""
    from rasterizer.core.limits import PARALLEL_MIN_FACES
    rng = np.random.default_rng(11)
    n, W, H = PARALLEL_MIN_FACES + 3000, 128, 96
    centre = rng.uniform(-1, 1, (n, 1, 2))
    xy = centre + rng.normal(0, 0.03, (n, 3, 2))
    z = rng.uniform(-0.9, 0.9, (n, 1, 1)).repeat(3, axis=1)
    clip = np.concatenate([xy, z, np.ones((n, 3, 1))], axis=2).reshape(-1, 4).astype(np.float32)
    faces = np.arange(3 * n, dtype=np.int32).reshape(-1, 3)
    ref = R.visibility(clip, faces, W, H)
    bins = []
    for threads in (1, 2):
        numba.set_num_threads(threads)
        try:
            st = {}
            buf = P.VisibilityBuffers(W, H, 1)
            got = P.visibility(clip, faces, W, H, stats=st, buffers=buf)
            bins.append(tuple(a.copy() for a in buf.bins))
        finally:
            numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
        assert np.array_equal(got.tri_id, ref.tri_id) and np.array_equal(got.zkey, ref.zkey)
        assert st["setup_entries"] >= PARALLEL_MIN_FACES
    # the bins themselves: the same for 1 and 2 threads, ascending entry ids within every tile
    assert all(np.array_equal(a, b) for a, b in zip(*bins))
    off, items = bins[1]
    assert len(items) == st["bin_refs"]
    for t in range(len(off) - 1):
        seg = items[off[t]:off[t + 1]]
        assert np.all(np.diff(seg) > 0)


@pytest.mark.parametrize("spp,coverage", [(1, "fixed8"), (4, "fixed4"), (1, "float")])
def test_serial_front_end_gives_the_general_front_ends_bins(monkeypatch, spp, coverage):
    """A small mesh's front end runs as one serial call (binning.front_serial): its entries,
    bins and statistics must be those of the general path (vertex, setup + count, prefix, fill
    kernels), and so must the visibility."""
    rng = np.random.default_rng(5)
    n, W, H = 900, 150, 110
    centre = rng.uniform(-1, 1, (n, 1, 2))
    xy = centre + rng.normal(0, 0.08, (n, 3, 2))
    z = rng.uniform(-0.9, 0.9, (n, 3, 1))
    clip = np.concatenate([xy, z, np.ones((n, 3, 1))], axis=2).reshape(-1, 4).astype(np.float32)
    faces = np.arange(3 * n, dtype=np.int32).reshape(-1, 3)
    runs = []
    for serial in (True, False):
        monkeypatch.setattr(P, "serial_front", lambda nf, nv, s=serial: s)
        st = {}
        buf = P.VisibilityBuffers(W, H, spp)
        got = P.visibility(clip, faces, W, H, spp=spp, coverage=coverage, stats=st, buffers=buf)
        runs.append(([a.copy() for a in buf.bins], got, st))
    (b1, v1, s1), (b2, v2, s2) = runs
    assert all(np.array_equal(a, b) for a, b in zip(b1, b2)) and len(b1[1]) > n
    for k in ("tri_id", "zkey", "b0", "b1"):
        assert np.array_equal(getattr(v1, k), getattr(v2, k))
    keys = ("setup_entries", "rasterized", "culled_no_sample", "culled_zero_area", "bin_refs")
    assert {k: s1[k] for k in keys} == {k: s2[k] for k in keys}
