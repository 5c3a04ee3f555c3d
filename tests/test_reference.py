"""The oracle (rasterizer.oracle.raster) against cases counted by hand."""
import numpy as np
import pytest

from rasterizer.oracle import raster as R
from rasterizer.core.sample_patterns import sample_offsets
from raster_helpers import win_to_clip

F0 = np.array([[0, 1, 2]], dtype=np.int32)
EMPTY = np.finfo(np.float32).max


def covered_set(vis, s=0):
    jj, ii = np.nonzero(vis.tri_id[:, :, s])
    return set(zip(ii.tolist(), jj.tolist()))


# --------------------------------------------------------------------------- basic coverage
def test_generic_triangle_hand_count():
    # corners on pixel corners, hypotenuse x + y = 6.2: no sample centre on any edge
    W = H = 8
    clip = win_to_clip([(1, 1), (5.2, 1), (1, 5.2)], W, H)
    vis = R.visibility(clip, F0, W, H)
    # centres (i+.5, j+.5) with i, j >= 1 and i + j + 1 < 6.2  ->  i + j <= 5
    expected = {(i, j) for i in range(1, 8) for j in range(1, 8) if i + j <= 5}
    assert len(expected) == 10
    assert covered_set(vis) == expected
    assert R.covered_sample_count(clip, F0, W, H).tolist() == [10]
    assert vis.tri_id.shape == (H, W, 1) and vis.tri_id.dtype == np.int32
    assert vis.zkey.dtype == np.float32 and vis.b0.dtype == np.float32 and vis.b1.dtype == np.float32
    empty = vis.tri_id == 0
    assert (vis.zkey[empty] == EMPTY).all()
    assert (vis.b0[empty] == 0).all() and (vis.b1[empty] == 0).all()


def test_small_triangle_between_centres_covers_nothing():
    W = H = 4
    clip = win_to_clip([(1.6, 1.6), (2.4, 1.6), (1.6, 2.4)], W, H)
    assert (R.visibility(clip, F0, W, H).tri_id == 0).all()


def test_full_screen_triangle():
    W, H = 6, 5
    clip = win_to_clip([(-10, -10), (30, -10), (-10, 30)], W, H)
    vis = R.visibility(clip, F0, W, H, spp=4)
    assert (vis.tri_id == 1).all()


# --------------------------------------------------------------------------- fill rule
@pytest.mark.parametrize("winding", [(0, 1, 2), (0, 2, 1), (1, 2, 0), (2, 1, 0)])
def test_edges_through_sample_centres_top_left_rule(winding):
    W = H = 8
    # square [1.5, 5.5]^2 whose corners are sample centres, split along x + y = 7 (centres i+j=6)
    upper = [(1.5, 1.5), (5.5, 1.5), (1.5, 5.5)]   # top + left edges, and the diagonal as right edge
    lower = [(5.5, 1.5), (5.5, 5.5), (1.5, 5.5)]   # right + bottom edges, diagonal as top-left edge
    up = R.visibility(win_to_clip([upper[k] for k in winding], W, H), F0, W, H)
    lo = R.visibility(win_to_clip([lower[k] for k in winding], W, H), F0, W, H)
    # top edge y=1.5 and left edge x=1.5 included, diagonal excluded for the upper one
    exp_up = {(i, j) for i in range(8) for j in range(8) if i >= 1 and j >= 1 and i + j <= 5}
    # right edge x=5.5 and bottom y=5.5 excluded, diagonal included for the lower one
    exp_lo = {(i, j) for i in range(8) for j in range(8) if i <= 4 and j <= 4 and i + j >= 6}
    assert covered_set(up) == exp_up and len(exp_up) == 10
    assert covered_set(lo) == exp_lo and len(exp_lo) == 6
    # together: the square with its top/left border, each centre exactly once
    assert exp_up | exp_lo == {(i, j) for i in range(1, 5) for j in range(1, 5)}


def test_multisample_edge_through_sample_positions():
    # spp=4 offsets (1/256 px): (96,32) (224,96) (32,160) (160,224); a vertical edge at x = 96/256
    W, H = 2, 2
    off = sample_offsets(4)
    assert off.tolist() == [[96, 32], [224, 96], [32, 160], [160, 224]]
    x = 96 / 256
    left_edge = win_to_clip([(x, -10), (x, 30), (20, 10)], W, H)      # region x >= 96/256
    right_edge = win_to_clip([(-20, 10), (x, -10), (x, 30)], W, H)    # region x <  96/256
    vl = R.visibility(left_edge, F0, W, H, spp=4)
    vr = R.visibility(right_edge, F0, W, H, spp=4)
    assert vl.tri_id[0, 0].tolist() == [1, 1, 0, 1]     # the sample on a left edge is included
    assert vr.tri_id[0, 0].tolist() == [0, 0, 1, 0]     # ... and excluded on a right edge
    assert (vl.tri_id[:, 1] == 1).all() and (vr.tri_id[:, 1] == 0).all()


def test_horizontal_edges_top_included_bottom_excluded():
    W = H = 4
    top = win_to_clip([(-10, 1.5), (20, 1.5), (1.5, 20)], W, H)      # flat top at y = 1.5
    bottom = win_to_clip([(-10, 2.5), (20, 2.5), (1.5, -20)], W, H)  # flat bottom at y = 2.5
    vt = R.visibility(top, F0, W, H)
    vb = R.visibility(bottom, F0, W, H)
    assert vt.tri_id[:, :, 0].any(axis=1).tolist() == [False, True, True, True]
    assert vb.tri_id[:, :, 0].any(axis=1).tolist() == [True, True, False, False]


# --------------------------------------------------------------------------- near plane
# triangle v0=(1,1) v1=(9.2,1) v2=(1,9.2) in a 10x10 window, w = 1; NDC z = -2 puts a vertex behind
# the near plane (z + w = -1), and the near-plane crossing is then exactly at the edge midpoint.
NEAR_W = NEAR_H = 10
NEAR_TRI = [(1, 1), (9.2, 1), (1, 9.2)]


def near_clip(zs):
    return win_to_clip(NEAR_TRI, NEAR_W, NEAR_H, z=np.array(zs, dtype=np.float64))


def test_near_all_in_front_kept_unclipped():
    clip = near_clip([0.0, 0.5, -0.5])
    subs = R.reference_clip(clip, F0, NEAR_W, NEAR_H)
    assert len(subs) == 1 and subs[0][0] == 0
    assert np.array_equal(subs[0][1], clip.astype(np.float64))
    # centres with i, j >= 1 and i + j <= 9: 1 + 2 + ... + 8
    assert R.covered_sample_count(clip, F0, NEAR_W, NEAR_H).tolist() == [36]


def test_near_fully_behind_dropped():
    clip = near_clip([-2.0, -3.0, -1.5])
    assert R.reference_clip(clip, F0, NEAR_W, NEAR_H) == []
    vis = R.visibility(clip, F0, NEAR_W, NEAR_H)
    assert (vis.tri_id == 0).all() and (vis.zkey == EMPTY).all()


def test_near_one_vertex_behind_gives_quad():
    clip = near_clip([-2.0, 0.0, 0.0])
    subs = R.reference_clip(clip, F0, NEAR_W, NEAR_H)
    assert [s[0] for s in subs] == [0, 0]
    c = clip.astype(np.float64)
    p01, p20 = (c[0] + c[1]) / 2, (c[2] + c[0]) / 2
    # Sutherland-Hodgman from v0: [p01, v1, v2, p20], fanned from p01
    assert np.allclose(subs[0][1], [p01, c[1], c[2]], atol=1e-12)
    assert np.allclose(subs[1][1], [p01, c[2], p20], atol=1e-12)
    for _, tri in subs:
        assert (tri[:, 2] + tri[:, 3] >= -1e-12).all()
    # the quad between x + y = 6.1 and x + y = 10.2: centres with i + j in 6..9, i, j >= 1
    vis = R.visibility(clip, F0, NEAR_W, NEAR_H)
    expected = {(i, j) for i in range(1, 10) for j in range(1, 10) if 6 <= i + j <= 9}
    assert len(expected) == 26
    assert covered_set(vis) == expected
    assert R.covered_sample_count(clip, F0, NEAR_W, NEAR_H).tolist() == [26]


def test_near_two_vertices_behind_gives_triangle():
    clip = near_clip([-2.0, -2.0, 0.0])
    subs = R.reference_clip(clip, F0, NEAR_W, NEAR_H)
    assert len(subs) == 1
    c = clip.astype(np.float64)
    assert np.allclose(subs[0][1], [(c[1] + c[2]) / 2, c[2], (c[2] + c[0]) / 2], atol=1e-12)
    # triangle (5.1,5.1) (1,9.2) (1,5.1): i >= 1, j >= 5, i + j <= 9
    vis = R.visibility(clip, F0, NEAR_W, NEAR_H)
    expected = {(i, j) for i in range(1, 10) for j in range(5, 10) if i + j <= 9}
    assert len(expected) == 10
    assert covered_set(vis) == expected


def test_near_clip_with_perspective_w():
    # a real perspective triangle crossing the near plane: clipped verts land on z = -w
    clip = np.array([[0.0, 0.0, -3.0, 1.0], [1.0, 0.0, 1.0, 2.0], [0.0, 1.0, 1.5, 2.5]], np.float32)
    subs = R.reference_clip(clip, F0, 16, 16)
    assert len(subs) == 2
    verts = np.concatenate([t for _, t in subs])
    new = [v for v in verts if not any(np.array_equal(v, o) for o in clip.astype(np.float64))]
    assert len(new) >= 2
    for v in new:
        assert abs(v[2] + v[3]) < 1e-12
    vis = R.visibility(clip, F0, 16, 16)
    assert vis.tri_id.any()
    assert (vis.zkey[vis.tri_id > 0] < 0).all()          # -1/w with w > 0


def test_far_plane_and_guard_band_clipping():
    # far: one vertex beyond w - z < 0 is clipped away
    clip = np.array([[-0.5, -0.5, 0.0, 1.0], [0.5, -0.5, 3.0, 1.0], [0.0, 0.5, 0.0, 1.0]], np.float32)
    subs = R.reference_clip(clip, F0, 8, 8)
    assert len(subs) == 2
    for _, t in subs:
        assert (t[:, 3] - t[:, 2] >= -1e-12).all()
    # guard band: a vertex 2^23 px to the right is pulled to |x_win - W/2| <= 2^21 px
    W = H = 8
    clip = win_to_clip([(1, 1), (2.0 ** 23, 2), (1, 7)], W, H)
    subs = R.reference_clip(clip, F0, W, H)
    assert len(subs) == 2
    for _, t in subs:
        xw = (t[:, 0] / t[:, 3] * 0.5 + 0.5) * W
        assert (np.abs(xw - W / 2) <= 2.0 ** 21 * (1 + 1e-12)).all()
    # coverage of the on-screen part is unchanged by the guard-band clip
    assert R.covered_sample_count(clip, F0, W, H)[0] > 0


# --------------------------------------------------------------------------- culling
CCW = [(1, 7), (7, 7), (4, 1)]    # counter-clockwise on screen (y up): front-facing


@pytest.mark.parametrize("cull,front_kept,back_kept", [
    ("none", True, True), ("back", True, False), ("front", False, True)])
def test_cull_modes(cull, front_kept, back_kept):
    W = H = 8
    front = win_to_clip(CCW, W, H)
    back = win_to_clip(CCW[::-1], W, H)
    vf = R.visibility(front, F0, W, H, cull=cull)
    vb = R.visibility(back, F0, W, H, cull=cull)
    assert vf.tri_id.any() == front_kept
    assert vb.tri_id.any() == back_kept
    if front_kept and back_kept:
        assert np.array_equal(vf.tri_id, vb.tri_id)     # winding does not change coverage


def test_bad_arguments():
    clip = win_to_clip(CCW, 8, 8)
    with pytest.raises(ValueError):
        R.visibility(clip, F0, 8, 8, cull="sideways")
    with pytest.raises(ValueError):
        R.visibility(clip, F0, 8, 8, projection="fisheye")


def test_zero_area_culled_exactly():
    W = H = 8
    collinear = win_to_clip([(1, 1), (4, 4), (7, 7)], W, H)
    repeated = win_to_clip([(1, 1), (1, 1), (7, 2)], W, H)
    # distinct in float, but all three snap to Y = 256 (1/512 px apart): area 0 after snapping
    snapped_flat = win_to_clip([(0.2, 1.0), (7.7, 1.0009), (4.1, 0.9991)], W, H)
    for clip in (collinear, repeated, snapped_flat):
        assert R.covered_sample_count(clip, F0, W, H).tolist() == [0]
        assert (R.visibility(clip, F0, W, H, spp=16).tri_id == 0).all()
    # a triangle 1/256 px thin is not culled (exactness, no epsilon)
    thin = win_to_clip([(0, 0.5), (8, 0.5), (0, 0.5 + 1 / 256)], W, H)
    X, Y = R.snap(thin.astype(np.float64), W, H)
    assert (X[1] - X[0]) * (Y[2] - Y[0]) - (Y[1] - Y[0]) * (X[2] - X[0]) != 0
    assert R.covered_sample_count(thin, F0, W, H).tolist() == [8]   # the 8 centres on its top edge


# --------------------------------------------------------------------------- depth and barycentrics
def test_depth_test_nearest_wins_and_ties_go_to_lower_index():
    W = H = 4
    big = [(-10, -10), (30, -10), (-10, 30)]
    faces = np.array([[0, 1, 2], [3, 4, 5], [6, 7, 8]], np.int32)
    clip = np.concatenate([win_to_clip(big, W, H, z=0.5), win_to_clip(big, W, H, z=0.2),
                           win_to_clip(big, W, H, z=0.2)])
    vis = R.visibility(clip, faces, W, H, projection="orthographic")
    assert (vis.tri_id == 2).all()                       # nearer; equal depth -> lower index
    assert np.allclose(vis.zkey, 0.2)
    # perspective key -1/w: larger w is farther
    clip = np.concatenate([win_to_clip(big, W, H, w=1.0), win_to_clip(big, W, H, w=4.0)])
    vis = R.visibility(clip, faces[:2], W, H)
    assert (vis.tri_id == 1).all() and (vis.zkey == np.float32(-1.0)).all()
    vis = R.visibility(clip, faces[1::-1], W, H)     # swap submission order: still w=1 wins
    assert (vis.tri_id == 2).all()


def test_depth_plane_interpolates_key():
    W = H = 8
    clip = win_to_clip([(0, 0), (8, 0), (0, 8)], W, H, z=np.array([0.0, 0.8, -0.8]))
    vis = R.visibility(clip, F0, W, H, projection="orthographic")
    jj, ii = np.nonzero(vis.tri_id[:, :, 0])
    x, y = ii + 0.5, jj + 0.5
    expected = 0.0 + 0.8 * x / 8 - 0.8 * y / 8
    assert np.allclose(vis.zkey[jj, ii, 0], expected, atol=1e-6)


def test_barycentrics_reproduce_sample_position():
    W, H = 12, 10
    clip = np.array([[-0.9, -0.8, 0.1, 1.0], [2.4, -0.6, 0.5, 3.0], [0.1, 1.2, 0.9, 1.5]], np.float32)
    vis = R.visibility(clip, F0, W, H, spp=4)
    jj, ii, ss = np.nonzero(vis.tri_id)
    assert len(jj) > 20
    off = sample_offsets(4)
    px = 2 * ((ii * 256 + off[ss, 0]) / 256) / W - 1
    py = 1 - 2 * ((jj * 256 + off[ss, 1]) / 256) / H
    b = np.stack([vis.b0[jj, ii, ss], vis.b1[jj, ii, ss]], 1).astype(np.float64)
    b = np.c_[b, 1 - b.sum(1)]
    p = b @ clip.astype(np.float64)                     # perspective-correct: interpolate clip coords
    assert np.allclose(p[:, 0] / p[:, 3], px, atol=1e-5)
    assert np.allclose(p[:, 1] / p[:, 3], py, atol=1e-5)
    assert (b >= -1e-7).all() and (b <= 1 + 1e-7).all()


def test_barycentrics_refer_to_original_vertex_order():
    # swapping vertices (or clipping) must not change which weight belongs to which vertex
    W = H = 8
    pts = [(1, 1), (7, 1.5), (2, 7)]
    clip = win_to_clip(pts, W, H, w=np.array([1.0, 2.0, 4.0]))
    v = R.visibility(clip, F0, W, H)
    v_rev = R.visibility(clip, np.array([[0, 2, 1]], np.int32), W, H)
    m = v.tri_id > 0
    assert np.array_equal(m, v_rev.tri_id > 0)
    assert np.allclose(v.b0[m], v_rev.b0[m], atol=1e-6)                 # vertex 0 in both
    assert np.allclose(1 - v.b0[m] - v.b1[m], v_rev.b1[m], atol=1e-6)   # vertex 2 ↔ slot 1


def test_clipped_vertex_at_clip_origin_is_dropped():
    # edge v0 -> v1 runs through the clip-space origin, so the near-plane crossing is (0,0,0,0):
    # it passes every plane but has no screen position (x/w = 0/0). The spec is silent; the
    # oracle drops the sub-triangles that use it and rasterizes the rest.
    clip = np.array([[0.1, 0.1, 0.0, 1.0], [-0.1, -0.1, 0.0, -1.0], [0.5, -0.2, 0.0, 1.0]], np.float32)
    subs = R.reference_clip(clip, F0, 16, 16)
    assert any((t == 0).all(axis=1).any() for _, t in subs)
    assert sum(R.snap(t, 16, 16) is None for _, t in subs) == 2
    with np.errstate(all="raise"):
        vis = R.visibility(clip, F0, 16, 16)
    assert vis.tri_id.shape == (16, 16, 1)
