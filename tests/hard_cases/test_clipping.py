"""Clipping: the x/y guard band (vertices 10^7 px away), the near and far planes, vertices behind
the camera or at the camera position, and w at or around 0."""
import numpy as np
import pytest

from rasterizer.core import transforms

from ._harness import ArrayCase, params, run_array_case, soup, win

W = H = 32
N = 32
EYE = np.array([0.0, 0.0, 0.0])
VIEW = transforms.look_at(EYE, [0, 0, -1], [0, 1, 0])
PROJ = transforms.perspective(60, 1.0, 0.1, 100.0)


def cam(points):
    """View-space points (camera at the origin looking down -Z) -> float32 clip vertices."""
    return transforms.to_clip(PROJ @ VIEW, np.asarray(points, dtype=np.float64))


def _rows_and_columns_contiguous(vis, stats, case):
    """The covered set of a convex union has no holes: one run per row and per column."""
    hit = (vis[0] > 0).any(axis=2)
    assert hit.any()
    for a in (hit, hit.T):
        for line in a:
            idx = np.flatnonzero(line)
            if idx.size:
                assert idx[-1] - idx[0] + 1 == idx.size, "crack: covered run with a hole"


def _zkey_is_minus_inverse_w(vis, stats, case):
    tri_id, zkey = vis[0], vis[1]
    assert (zkey[tri_id > 0] == np.float32(-1.0)).all()


CASES = [
    ArrayCase("guard_band_1e7px_all_vertices",
              "vertices 10^7 px off screen in every direction: all samples covered exactly once, "
              "triangles_clipped=1", win([[-1e7, 16], [16, -1e7], [1e7, 1e7]], W, H), soup(1),
              once="all", stats={"triangles_clipped": 1}),
    ArrayCase("guard_band_1e7px_one_vertex",
              "one vertex 10^7 px to the right, two on screen: coverage = reference, clipped",
              win([[3, 5], [1e7, 14.5], [6, 27]], W, H), soup(1), stats={"triangles_clipped": 1}),
    ArrayCase("guard_band_1e7px_64spp",
              "screen-covering 10^7 px triangle at 64 spp: all 65536 samples covered exactly once",
              win([[-1e7, -1e7], [1e7, 0], [0, 1e7]], W, H), soup(1), spp=64, once="all",
              covered=W * H * 64, stats_min={"triangles_clipped": 1}),
    ArrayCase("huge_quad_shared_diagonal",
              "two 10^7 px triangles sharing a diagonal through the screen: each sample exactly once",
              win([[-1e7, -1e7], [1e7, -1e7], [1e7, 1e7], [-1e7, 1e7]], W, H),
              np.array([[0, 1, 2], [0, 2, 3]], np.int32), spp=4, once="all",
              stats={"triangles_clipped": 2}),
    ArrayCase("huge_inside_guard_band_many_screens",
              "a 2x10^6 px triangle (inside the guard band, not clipped): all samples exactly once",
              win([[-1e6, -1e6], [1e6, -1e6], [0, 1e6]], W, H), soup(1), spp=16, once="all",
              stats={"triangles_clipped": 0}),
    ArrayCase("all_vertices_behind_camera",
              "every vertex behind the camera (view z > 0): nothing drawn, triangles_outside=1",
              cam([[-1, -1, 2], [1, -1, 2], [0, 1, 3]]), soup(1), covered=0,
              stats={"triangles_outside": 1, "rasterized": 0}),
    ArrayCase("one_vertex_behind_camera",
              "one vertex behind the camera: near-clipped, coverage = reference",
              cam([[-1, -1, -2], [1, -1, -2], [0, 1, 1.5]]), soup(1), stats={"triangles_clipped": 1},
              stats_min={"rasterized": 1}),
    ArrayCase("two_vertices_behind_camera",
              "two vertices behind the camera: near-clipped, coverage = reference",
              cam([[-1, -1, 1], [1, -1, 3], [0, 0.3, -2]]), soup(1), stats={"triangles_clipped": 1},
              stats_min={"rasterized": 1}),
    ArrayCase("quad_crossing_near_plane_no_crack",
              "floor quad from behind the camera to far away: clipped, no double hits, no holes",
              cam([[-5, -1, 2], [5, -1, 2], [5, -1, -60], [-5, -1, -60]]),
              np.array([[0, 1, 2], [0, 2, 3]], np.int32), spp=4,
              stats={"triangles_clipped": 2}, extra=_rows_and_columns_contiguous),
    ArrayCase("vertex_at_camera_position",
              "one vertex exactly at the eye (clip w = 0): near-clipped; the plane through the eye "
              "is seen edge-on, so nothing is drawn; = reference, finite",
              cam([[0, 0, 0], [1, -1, -2], [-1, -1, -2]]), soup(1), covered=0,
              stats={"triangles_clipped": 1}),
    ArrayCase("all_vertices_at_camera_position",
              "all three vertices at the eye: nothing drawn",
              cam([[0, 0, 0]] * 3), soup(1), covered=0),
    ArrayCase("triangle_exactly_on_near_plane",
              "all vertices on the near plane (z = -w): kept (d = 0 is inside), zkey = -1/w",
              np.array([[-0.5, -0.5, -1, 1], [0.5, -0.5, -1, 1], [0, 0.5, -1, 1]], np.float32),
              soup(1), stats={"triangles_clipped": 0}, stats_min={"rasterized": 1},
              extra=_zkey_is_minus_inverse_w),
    ArrayCase("triangle_exactly_on_far_plane",
              "all vertices on the far plane (z = w): kept, = reference",
              np.array([[-0.5, -0.5, 1, 1], [0.5, -0.5, 1, 1], [0, 0.5, 1, 1]], np.float32),
              soup(1), stats={"triangles_clipped": 0}, stats_min={"rasterized": 1}),
    ArrayCase("triangle_beyond_far_plane",
              "all vertices beyond far: nothing drawn, triangles_outside=1",
              np.array([[-0.5, -0.5, 1.01, 1], [0.5, -0.5, 1.5, 1], [0, 0.5, 2, 1]], np.float32),
              soup(1), covered=0, stats={"triangles_outside": 1}),
    ArrayCase("touches_near_plane_rest_behind",
              "one vertex on the near plane, two behind: clips to a point, nothing drawn",
              np.array([[0, 0, -1, 1], [0.5, -0.5, -3, 1], [0, 0.5, -3, 1]], np.float32), soup(1),
              covered=0),
    ArrayCase("w_plus_1e-30",
              "vertex (0,0,0,1e-30): inside all planes, snaps to the centre, = reference, finite",
              np.array([[0, 0, 0, 1e-30], [0.5, -0.5, 0, 1], [0.5, 0.5, 0, 1]], np.float32),
              soup(1), stats_min={"rasterized": 1}),
    ArrayCase("w_minus_1e-30",
              "vertex (0,0,0,-1e-30): near-clipped, = reference, finite",
              np.array([[0, 0, 0, -1e-30], [0.5, -0.5, 0, 1], [0.5, 0.5, 0, 1]], np.float32),
              soup(1), stats={"triangles_clipped": 1}),
    ArrayCase("w_zero",
              "vertex (0,0,0,0) (on every plane): dropped sub-triangle, = reference, finite",
              np.array([[0, 0, 0, 0], [0.5, -0.5, 0, 1], [0.5, 0.5, 0, 1]], np.float32),
              soup(1), covered=0),
    ArrayCase("w_subnormal_depth_minus_inf",
              "w = 1e-45 (subnormal): -1/w overflows float32 to -inf; two such tris: lower index "
              "wins, = reference", np.tile(np.array([[0, 0, 0, 1e-45], [0.5, -0.5, 0, 1],
                                                     [0.5, 0.5, 0, 1]], np.float32), (2, 1)),
              soup(2), stats_min={"rasterized": 1}),
    ArrayCase("clipped_by_near_far_and_guard_band",
              "one triangle crossing near, far and the guard band: <= 7 fan sub-triangles, "
              "= reference", np.array([[-3e5, -1e5, -5, 0.5], [3e5, 2e4, 7, 2], [1e3, 4e5, 0.3, -1]],
                                      np.float32), soup(1), spp=4,
              stats={"triangles_clipped": 1}),
]


@pytest.mark.parametrize("case", params(CASES))
def test_case(case):
    run_array_case(case)
