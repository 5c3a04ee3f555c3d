"""Depth: coplanar ties (lower index wins, independent of threads and tiles), extreme near/far
ratios with two separated surfaces, orthographic keys, interpenetration."""
import numpy as np
import pytest

from rasterizer.core import transforms
from rasterizer.oracle import raster

from ._harness import ArrayCase, check_thread_independence, params, run_array_case, soup, win

W = H = 32
QUAD = np.array([[0, 1, 2], [0, 2, 3]], np.int32)


def quad_view(half, dist):
    """Axis-aligned square of half-size `half` facing the camera at view distance `dist`."""
    return np.array([[-half, -half, -dist], [half, -half, -dist], [half, half, -dist],
                     [-half, half, -dist]], np.float64)


def two_surfaces(near, far, d_back, d_front, proj="perspective"):
    """A big far quad (tris 1, 2) behind a smaller near quad (tris 3, 4), both facing the camera;
    the far one is submitted first so only the depth test can put the near one in front."""
    if proj == "perspective":
        P = transforms.perspective(45, 1.0, near, far)
    else:
        P = transforms.orthographic(2.0, 1.0, near, far)
    back = quad_view(10 * d_back if proj == "perspective" else 10, d_back)
    front = quad_view(0.2 * d_front if proj == "perspective" else 0.5, d_front)
    clip = transforms.to_clip(P, np.concatenate([back, front]))
    return clip, np.concatenate([QUAD, QUAD + 4]).astype(np.int32)


def _nearer_wins(vis, stats, case):
    """Every sample the near quad covers shows the near quad (ids 3, 4); the rest the far one."""
    tri_id = vis[0]
    with np.errstate(all="ignore"):
        front = raster.coverage(case.clip, case.faces[2:], case.width, case.height, case.spp) > 0
    assert front.any() and (~front).any()
    assert np.isin(tri_id[front], [3, 4]).all(), "the farther surface wins where the nearer covers"
    assert np.isin(tri_id[~front], [1, 2]).all()


def _lower_index_wins_on_overlap(vis, stats, case):
    tri_id = vis[0]
    with np.errstate(all="ignore"):
        a = raster.coverage(case.clip, case.faces[:1], case.width, case.height, case.spp) > 0
        b = raster.coverage(case.clip, case.faces[1:], case.width, case.height, case.spp) > 0
    assert (a & b).any(), "the case must overlap"
    assert (tri_id[a] == 1).all(), "triangle 0 must win everywhere it covers (equal depth)"
    assert (tri_id[b & ~a] == 2).all()


def _both_visible(vis, stats, case):
    ids = set(np.unique(vis[0]).tolist())
    assert {1, 2} <= ids, ids


_A = win([[2, 3], [28, 6], [9, 29]], W, H, z=0.25, w=1.5)
_B = win([[5, 1], [31, 20], [1, 25]], W, H, z=0.25, w=1.5)
_tilted_plane = np.array([[-1, -1, -3], [3, -1, -7], [-1, 3, -4]], np.float64)


def _coplanar_tilted():
    """Two different triangles on one tilted plane (perspective): z-fighting must match the
    reference bit for bit."""
    P = transforms.perspective(50, 1.0, 0.1, 100.0)
    p0, p1, p2 = _tilted_plane
    pts = [p0, p1, p2, p0 + 0.3 * (p1 - p0) + 0.1 * (p2 - p0), p1 + 0.5 * (p2 - p1),
           p0 + 0.9 * (p2 - p0) + 0.05 * (p1 - p0)]
    return transforms.to_clip(P, np.array(pts)), soup(2)


CASES = [
    ArrayCase("coplanar_identical_lower_index_wins",
              "two identical triangles: id 1 wins every sample; bitwise identical for 1/2 threads "
              "and tiles 8/16/32/64", np.concatenate([_A, _A]), soup(2), spp=4, winner=1,
              tile_sizes=(8, 16, 32, 64)),
    ArrayCase("coplanar_partial_overlap_lower_index_wins",
              "two different triangles at the same constant depth: triangle 0 wins the overlap",
              np.concatenate([_A, _B]), soup(2), spp=4, extra=_lower_index_wins_on_overlap,
              tile_sizes=(8, 32)),
    ArrayCase("coplanar_partial_overlap_reversed",
              "same pair submitted in the other order: the other one wins the overlap",
              np.concatenate([_B, _A]), soup(2), spp=4, extra=_lower_index_wins_on_overlap),
    ArrayCase("coplanar_tilted_z_fighting",
              "two different triangles on one tilted plane (perspective): z-fighting pattern "
              "= reference bit for bit", *_coplanar_tilted(), spp=4, tile_sizes=(8, 16, 32, 64)),
    ArrayCase("near_far_1e-4_1e4_separated_surfaces",
              "near/far 1e-4/1e4, quads at 1 and 1.001: the nearer one's id wins everywhere it "
              "overlaps", *two_surfaces(1e-4, 1e4, 1.001, 1.0), spp=4, extra=_nearer_wins),
    ArrayCase("near_far_1e-4_1e4_far_away_surfaces",
              "near/far 1e-4/1e4, quads at 5000 and 5010 (0.2% apart): nearer wins",
              *two_surfaces(1e-4, 1e4, 5010.0, 5000.0), spp=4, extra=_nearer_wins),
    ArrayCase("near_far_1e-6_1e6_separated_surfaces",
              "near/far 1e-6/1e6, quads at 10 and 10.01: nearer wins", *two_surfaces(1e-6, 1e6, 10.01, 10.0),
              spp=4, extra=_nearer_wins),
    ArrayCase("near_far_1e-6_1e6_far_away_surfaces",
              "near/far 1e-6/1e6, quads at 1e5 and 1.001e5: nearer wins",
              *two_surfaces(1e-6, 1e6, 1.001e5, 1e5), spp=4, extra=_nearer_wins),
    ArrayCase("orthographic_separated_surfaces",
              "orthographic keys z/w, near/far 1e-4/1e4, quads at 2 and 2.01: nearer wins",
              *two_surfaces(1e-4, 1e4, 2.01, 2.0, "orthographic"), spp=4,
              projection="orthographic", extra=_nearer_wins),
    ArrayCase("interpenetrating_triangles",
              "two triangles crossing in depth: both visible, the split line = reference exactly",
              np.concatenate([win([[2, 2], [30, 4], [10, 30]], W, H, z=[-0.5, 0.5, 0.0]),
                              win([[30, 2], [3, 12], [26, 29]], W, H, z=[0.6, -0.4, 0.1])]),
              soup(2), spp=8, extra=_both_visible, tile_sizes=(8, 32)),
]


@pytest.mark.parametrize("case", params(CASES))
def test_case(case):
    run_array_case(case)


@pytest.mark.parametrize("case", params(CASES))
def test_thread_count_independent(case):
    check_thread_independence(case)
