"""Degenerate and extreme-shape triangles: zero area, slivers, exact ties on sample centres and
tile edges, one-point meshes, 10^5 triangles in one tile, non-finite input.

Image sizes are powers of two so that window coordinates given here survive the float32
clip-space round trip exactly (hand counts are exact).
"""
import numpy as np
import pytest

from rasterizer.oracle import raster

from ._harness import ArrayCase, params, run_array_case, soup, win

W = H = 32


def _degenerate(name, asserts, pts, **kw):
    return ArrayCase(name, asserts, win(pts, W, H), soup(1), covered=0,
                     stats={"culled_zero_area": 1, "rasterized": 0}, **kw)


def _many_in_one_tile(n=100_000, seed=0):
    """n triangles with the same footprint inside tile 0, orthographic depth z from a coarse set
    (many exact ties): the winner is the FIRST index with the minimum depth."""
    rng = np.random.default_rng(seed)
    z = (rng.integers(-400, 400, n) / 512.0).astype(np.float32)
    one = win([[0.3, 0.7], [7.6, 1.2], [2.1, 7.9]], W, H)
    clip = np.repeat(one[None], n, axis=0)
    clip[:, :, 2] = z[:, None]
    return clip.reshape(-1, 4), z


def _check_many(vis, stats, case):
    tri_id = vis[0]
    z = case.clip.reshape(-1, 3, 4)[:, 0, 2]
    expected = int(np.flatnonzero(z == z.min())[0]) + 1
    assert (tri_id > 0).any()
    assert set(np.unique(tri_id[tri_id > 0]).tolist()) == {expected}
    assert (tri_id[:, 8:] == 0).all() and (tri_id[8:, :] == 0).all(), "drawn outside tile 0"
    assert stats["rasterized"] == len(z) and stats["bin_refs"] == len(z)


def _check_first_wins(vis, stats, case):
    assert set(np.unique(vis[0][vis[0] > 0]).tolist()) == {1}


_many_clip, _ = _many_in_one_tile()
_same = np.tile(win([[0.5, 0.25], [7.75, 3.0], [1.0, 7.5]], W, H), (100_000, 1))

# sliver: a 10^4 px long line through sample centres, widened by 1e-6 px at one vertex
_line = np.array([[-4999.5, -4999.5], [5000.5, 5000.5]])
_sliver_diag = np.array([_line[0], _line[1], _line[0] + (_line[1] - _line[0]) * 0.37 + [1e-6, -1e-6]])

# a fan of 360 slivers around (16, 16): one thin triangle per degree, radius 10^4 px (guard band)
_ang = np.radians(np.arange(361))
_rim = 16 + 1e4 * np.stack([np.cos(_ang), np.sin(_ang)], axis=1)
_fan_clip = win(np.concatenate([[[16, 16]], _rim]), W, H)
_fan_faces = np.array([[0, k, k + 1] for k in range(1, 361)], np.int32)

_nan_tris = np.concatenate([
    win([[1, 1], [30, 2], [3, 29]], W, H),                       # 0: good
    np.array([[np.nan, 0, 0, 1], [0.5, -0.5, 0, 1], [0.5, 0.5, 0, 1]], np.float32),
    np.array([[0, 0, 0, np.inf], [0.5, -0.5, 0, 1], [0.5, 0.5, 0, 1]], np.float32),
    np.array([[-np.inf, 0, 0, 1], [0.5, -0.5, 0, 1], [0.5, 0.5, 0, 1]], np.float32),
    np.array([[0, np.inf, 0, 1], [0.5, -0.5, -np.inf, 1], [0.5, 0.5, 0, np.nan]], np.float32),
])

CASES = [
    _degenerate("zero_area_collinear", "three collinear vertices: nothing drawn, culled_zero_area=1",
                [[2, 2], [10, 10], [20, 20]]),
    _degenerate("zero_area_duplicate_vertex", "two equal vertices: nothing drawn",
                [[3, 4], [3, 4], [25, 17]]),
    _degenerate("zero_area_all_equal", "all three vertices equal: nothing drawn",
                [[7.5, 7.5]] * 3),
    _degenerate("zero_area_after_snap", "vertices 1/1024 px apart snap together: nothing drawn",
                [[5.0, 5.0], [5.0 + 1 / 1024, 5.0], [5.0, 5.0 + 1 / 1024]]),
    _degenerate("sliver_1e-6px_wide_1e4px_long",
                "1e-6 px wide, 10^4 px long horizontal sliver: snaps to zero area, = reference",
                [[1, 5.5], [10001, 5.5], [1, 5.5 + 1e-6]]),
    ArrayCase("sliver_diagonal_1e4px_through_sample_centres",
              "10^4 px diagonal sliver 1e-6 px wide along sample centres: tri_id/zkey = reference",
              win(_sliver_diag, W, H), soup(1)),
    ArrayCase("sliver_one_subpixel_wide_top_edge",
              "1/256 px tall, 10^4 px long, top edge on the sample row: exactly 32 samples (hand count)",
              win([[0, 10.5], [1e4, 10.5], [0, 10.5 + 1 / 256]], W, H), soup(1), covered=32),
    ArrayCase("sliver_one_subpixel_wide_bottom_edge",
              "same sliver mirrored (bottom edge on the sample row): 0 samples (top-left rule)",
              win([[0, 10.5], [1e4, 10.5], [0, 10.5 - 1 / 256]], W, H), soup(1), covered=0),
    ArrayCase("sliver_fan_360_around_centre",
              "360 one-degree slivers 10^4 px long around (16,16): every sample covered exactly once",
              _fan_clip, _fan_faces, spp=4, once="all"),
    ArrayCase("vertices_on_sample_centres",
              "right triangle with vertices on pixel centres: 36 samples (top/left edges in, "
              "hypotenuse out)", win([[0.5, 0.5], [8.5, 0.5], [0.5, 8.5]], W, H), soup(1),
              covered=36),
    ArrayCase("vertices_on_tile_corners_8_16_32",
              "triangle (8,8),(40,8),(8,40) on tile corners: 496 samples, identical for tiles "
              "8/16/32/64", win([[8, 8], [40, 8], [8, 40]], 64, 64), soup(1), width=64, height=64,
              covered=496, tile_sizes=(8, 16, 32, 64)),
    ArrayCase("quad_on_tile_edges_shared_diagonal",
              "square [8,40]^2 as two triangles on tile edges: 1024 samples, each exactly once",
              win([[8, 8], [40, 8], [40, 40], [8, 40]], 64, 64),
              np.array([[0, 1, 2], [0, 2, 3]], np.int32), width=64, height=64, covered=1024,
              once=np.pad(np.ones((32, 32, 1), bool), ((8, 24), (8, 24), (0, 0))),
              tile_sizes=(8, 16, 32, 64)),
    ArrayCase("one_point_mesh",
              "a 10-triangle mesh whose vertices are all one point: nothing drawn",
              win([[12.25, 19.75]] * 4, W, H), np.array([[0, 1, 2], [1, 2, 3]] * 5, np.int32),
              covered=0, stats={"culled_zero_area": 10}),
    ArrayCase("1e5_triangles_one_tile_random_depth",
              "10^5 same-footprint triangles in one tile, tied depths: first index of the minimum "
              "depth wins everywhere", _many_clip, soup(100_000), projection="orthographic",
              spp=4, compare_reference=False, extra=_check_many),
    ArrayCase("1e5_identical_triangles_one_tile",
              "10^5 identical triangles in one tile: triangle 0 wins every sample (equal depth)",
              _same, soup(100_000), spp=4, compare_reference=False, extra=_check_first_wins),
    ArrayCase("nonfinite_vertices_dropped",
              "NaN/inf in x, y, z or w: those triangles are dropped and counted "
              "(triangles_nonfinite=4); the good one is drawn as alone",
              _nan_tris, soup(5), winner=1, stats={"triangles_nonfinite": 4}),
]


@pytest.mark.parametrize("case", params(CASES))
def test_case(case):
    run_array_case(case)


def test_nonfinite_good_triangle_unaffected():
    """The finite triangle of nonfinite_vertices_dropped covers what it covers alone."""
    case = next(c for c in CASES if c.name == "nonfinite_vertices_dropped")
    alone = ArrayCase("alone", "", case.clip[:3], soup(1))
    (t_all, *_), _ = run_array_case(case)
    (t_one, *_), _ = run_array_case(alone)
    assert np.array_equal(t_all, t_one)


def test_reference_drops_nonfinite_like_the_fast_path():
    """Regression (found here, fixed in 1d4c0bf): the oracle drew a triangle with a w=+inf vertex
    (x/w = 0 snaps to the centre) while the fast path drops it as non-finite."""
    clip = np.array([[0, 0, 0, np.inf], [0.5, -0.5, 0, 1], [0.5, 0.5, 0, 1]], np.float32)
    with np.errstate(all="ignore"):
        ref = raster.visibility(clip, [[0, 1, 2]], 32, 32)
    assert (ref.tri_id == 0).all()
