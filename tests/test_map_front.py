"""The shadow maps' front ends in one pass (rasterizer.front.maps.front_pass) against the
pipeline's own front end run once per map: every map's bins list the same triangles, with the
same edge equations, boxes and depth planes, in the same order per tile, and the same counts -
for cube faces around a light inside the mesh (triangles behind the light, crossing its near
plane and the guard band: the clipper runs) and an orthographic map, at tile sizes 16 and 64, on
one and two workers."""
import numpy as np
import pytest

from rasterizer.core import transforms
from rasterizer.frame import pipeline
from rasterizer.frame.shadows import CUBE_FACES, _ortho
from rasterizer.front import maps


def _mesh(seed=3, n=900):
    """Random triangles around the origin (the light), a few of them huge: they cross the near
    plane, reach behind the light and past the guard band."""
    rng = np.random.default_rng(seed)
    centre = rng.uniform(-3, 3, (n, 1, 3))
    size = np.where(rng.uniform(size=(n, 1, 1)) < 0.05, 1e4, 0.4)
    pos = (centre + size * rng.normal(size=(n, 3, 3))).reshape(-1, 3).astype(np.float32)
    faces = np.arange(3 * n, dtype=np.int32).reshape(n, 3)
    return pos, faces


def _views(res):
    proj = transforms.perspective(95.0, 1.0, 1e-3, 100.0)
    out = [(proj @ transforms.look_at(np.zeros(3), np.array(a, float), np.array(u, float)), res,
            False) for a, u in CUBE_FACES]
    view = transforms.look_at(np.array([0.0, 20.0, 0.0]), np.zeros(3), np.array([0.0, 0, 1]))
    return out + [(_ortho(-6, 6, -6, 6, 1, 40) @ view, res // 2, True)]


def _reference(pos, faces, vp, res, ortho, tile):
    st, tm = {}, {}
    b = pipeline.front_end(np.empty((pos.shape[0], 4), np.float32), faces, res, res, 1, "none",
                           "orthographic" if ortho else "perspective", tile,
                           pipeline.VisibilityBuffers(1, 1, 1), "fixed8", st, tm,
                           positions=pos, mvp=np.ascontiguousarray(vp), workers=1)
    items = b.bin_items[:int(b.bin_off[-1])]
    return ([items[b.bin_off[t]:b.bin_off[t + 1]] for t in range(b.tiles_x * b.tiles_y)],
            b.edges.copy(), b.bbox.copy(), b.zplane.copy(), b.orig.copy(), st)


@pytest.mark.parametrize("tile,workers", [(64, 2), (16, 1)])
def test_one_pass_gives_each_map_the_bins_of_its_own_front_end(tile, workers):
    pos, faces = _mesh()
    views = _views(128)
    fr, ent, bin_off, items, t0 = maps.front_pass(pos, faces, views, tile, workers, {})
    clipped = 0
    for k, (vp, res, ortho) in enumerate(views):
        bins, edges, bbox, zplane, orig, st = _reference(pos, faces, vp, res, ortho, tile)
        assert t0[k + 1] - t0[k] == len(bins)
        for t, ref in enumerate(bins):
            g = t0[k] + t
            got = items[bin_off[g]:bin_off[g + 1]]
            assert len(got) == len(ref), (k, t)
            assert (got >= fr.mi[k, maps.MI_ENTRY0]).all()
            assert np.array_equal(ent.edges[got], edges[ref])
            assert np.array_equal(ent.bbox[got], bbox[ref])
            assert np.array_equal(ent.zplane[got].view(np.int64), zplane[ref].view(np.int64))
            assert np.array_equal(ent.orig[got], orig[ref])
        assert fr.mo[k, maps.MO_CLIPPED] == st["triangles_clipped"]
        assert fr.mo[k, maps.MO_REJECTED] == st["triangles_outside"]
        assert fr.mo[k, maps.MO_ENTRIES] == st["setup_entries"]
        assert fr.est[k, 0] == st["rasterized"]
        clipped += st["triangles_clipped"]
    assert clipped > 0 and int(bin_off[-1]) > 0          # the clipper ran, bins are not empty


def test_an_empty_mesh_gives_empty_bins():
    pos, faces = np.zeros((0, 3), np.float32), np.zeros((0, 3), np.int32)
    fr, ent, bin_off, items, t0 = maps.front_pass(pos, faces, _views(64), 64, 2, {})
    assert bin_off.shape[0] == t0[-1] + 1 and int(bin_off[-1]) == 0
    assert (fr.mo == 0).all()
