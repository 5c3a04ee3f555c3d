"""Huge geometry against an analytic answer: ground planes of half-size 1e4 to 1e7 (two triangles)
seen level at the horizon, obliquely with roll, from just above the ground (the plane crosses the
near plane on screen) and orthographically; every sample's coverage and depth are checked against
the exact ray/plane intersection within the view-depth range [near, far].

The NumPy oracle cannot catch a precision loss the fast path shares with it, so each case here
computes, in float64 from the camera alone, whether the ray through each sample position
(rasterizer.core.sample_patterns) hits the square within [near, far] of view depth (the rasterizer's near/far:
distance along the view axis, not along the ray; rasterizer.scene.camera) and where. Asserted:
the covered samples equal the analytic set except for samples within BAND px of a boundary line
(the far or near line, a plane edge) - those are counted, at most `lines` per column and sample
index, and most of them must still agree; the depth of every covered sample is within the snapping
bound of the analytic depth (relative error <= depth * |grad(1/depth)| / 256 px + 2^-21: vertices
snap to 1/512 px); depth is monotonic down every column of a level view; no NaN anywhere; and
the visibility buffer equals the oracle's run with the same float64 clip coordinates
(raster.visibility(..., exact=clip64(positions, mvp))) bit for bit, and no sample is covered
twice along the diagonal the two triangles share (both clip it: the crossings must agree).
"""
import numpy as np
import pytest

from rasterizer.core import transforms
from rasterizer.assets import meshes
from rasterizer.oracle import raster
from rasterizer.tiles.visibility import zkey_to_depth
from rasterizer.core.sample_patterns import sample_offsets

from ._harness import SceneCase, params, run_scene_case

BAND = 1.0 / 128            # px: samples this close to a boundary line may go either way
SIZES = (1e4, 1e6, 2e6, 1e7)

# name: (camera, width, height, spp, boundary lines crossing the image, what it shows)
SETUPS = {
    "horizon": ({"eye": [0, 1, 0], "target": [0, 1, -10], "fov": 45, "near": 0.1, "far": 50},
                64, 48, 1, 1, "eye 1 above the plane, level, near/far 0.1/50: the far line"),
    "horizon_far1e4": ({"eye": [0, 1, 0], "target": [0, 1, -10], "fov": 45, "near": 0.01,
                        "far": 1e4}, 64, 48, 4, 1,
                       "eye 1 above the plane, level, near/far 0.01/1e4 (issue #17), 4 spp"),
    "oblique": ({"eye": [0, 2, 0], "target": [7, 0.3, -10], "up": [0.3, 1, 0], "fov": 60,
                 "near": 0.05, "far": 200}, 64, 48, 4, 1,
                "eye 2 above, looking down and sideways with roll, far 200, 4 spp"),
    "near_crossing": ({"eye": [0, 0.003, 0], "target": [0.3, -0.6, -1], "fov": 70,
                       "near": 0.01, "far": 100}, 48, 48, 1, 1,
                      "eye 0.003 above, looking down: the near plane cuts the plane on screen"),
    "ortho": ({"type": "orthographic", "eye": [0, 0.5, 0], "target": [0, -3, -10], "height": 4,
               "near": 0.5, "far": 4}, 64, 48, 4, 2,
              "orthographic looking down, near/far 0.5/4: the near and the far line, 4 spp"),
}


def plane_scene(half, setup, shader="color"):
    cam, W, H, spp = SETUPS[setup][:4]
    return {"render": {"width": W, "height": H, "samples": spp, "background": 0},
            "camera": {"up": [0, 1, 0], **cam},
            "materials": {"m": {"shader": shader, "color": [1, 1, 1]}},
            "objects": [{"primitive": {"type": "plane", "size": 2 * half}, "material": "m"}]}


# ----------------------------------------------------------------------------- the exact answer


def _rays(cam, W, H, sx, sy):
    """World ray origins and directions (per unit of view depth) through window points."""
    assert not np.asarray(cam.shift).any() and cam.aspect is None
    V = transforms.look_at(cam.eye, cam.target, cam.up)
    P = transforms.projection(cam, W, H)
    R = V[:3, :3]
    px = 2.0 * sx / W - 1.0
    py = 1.0 - 2.0 * sy / H
    eye = np.asarray(cam.eye, np.float64)
    if cam.type == "orthographic":
        o_v = np.stack([px / P[0, 0], py / P[1, 1], np.zeros_like(px)], axis=-1)
        origin = eye + o_v @ R                       # R^T o_v
        d = np.broadcast_to(-R[2], origin.shape)     # view -Z in world
    else:
        v = np.stack([px / P[0, 0], py / P[1, 1], -np.ones_like(px)], axis=-1)
        origin = np.broadcast_to(eye, v.shape)
        d = v @ R
    return origin, d


def analytic(cam, W, H, half, sx, sy):
    """-> (covered, depth) at window points (sx, sy): the ray hits the square |x|, |z| <= half
    of the plane y = 0 at view depth t in [near, far] (depth = t there, NaN where no hit)."""
    o, d = _rays(cam, W, H, sx, sy)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = -o[..., 1] / d[..., 1]
    hx = o[..., 0] + t * d[..., 0]
    hz = o[..., 2] + t * d[..., 2]
    hit = np.isfinite(t) & (t > 0)
    cov = hit & (t >= cam.near) & (t <= cam.far) & (np.abs(hx) <= half) & (np.abs(hz) <= half)
    return cov, np.where(hit, t, np.nan)


def depth_key(cam, t):
    """The renderer's depth key of view depth t: -1/t, or NDC z for orthographic."""
    if cam.type == "orthographic":
        return (2.0 * t - cam.far - cam.near) / (cam.far - cam.near)
    return -1.0 / t


def sample_points(W, H, spp):
    off = sample_offsets(spp) / 256.0
    sx = np.arange(W)[None, :, None] + off[None, None, :, 0]
    sy = np.arange(H)[:, None, None] + off[None, None, :, 1]
    return np.broadcast_arrays(sx, sy)


def measure(frame, sc, half):
    """Everything the check asserts, as numbers (also used for the report of issue #17)."""
    cam, r = sc.camera, sc.render
    W, H = r.width, r.height
    sx, sy = sample_points(W, H, r.samples)
    want, t = analytic(cam, W, H, half, sx, sy)
    band = np.zeros_like(want)
    for dx, dy in ((1, 0), (-1, 0), (0, 1), (0, -1), (1, 1), (1, -1), (-1, 1), (-1, -1)):
        band |= analytic(cam, W, H, half, sx + dx * BAND, sy + dy * BAND)[0] != want
    vis = frame.visibility
    got = vis.tri_id > 0
    out = {"covered": int(got.sum()), "analytic": int(want.sum()), "band": int(band.sum()),
           "band_disagree": int((band & (got != want)).sum()),
           "wrong": int(((got != want) & ~band).sum()),
           "band_per_column_max": int(band.sum(axis=0).max()) if band.size else 0}
    # depth of the covered samples: K = depth key, affine in window coordinates for a plane
    ok = got & ~band & np.isfinite(t)
    tt = t[ok]
    k = depth_key(cam, tt)
    kx = depth_key(cam, analytic(cam, W, H, half, sx + 1.0, sy)[1][ok]) - k
    ky = depth_key(cam, analytic(cam, W, H, half, sx, sy + 1.0)[1][ok]) - k
    dr = zkey_to_depth(vis.zkey[ok], cam)
    rel = np.abs(dr - tt) / tt
    # snapping moves a vertex by <= 1/512 px per axis: |dK| <= |grad K|_1 / 512 (2x margin)
    dk = (np.abs(kx) + np.abs(ky)) / 256.0 + 4 * 2.0 ** -24 * np.abs(k)
    bound = dk * (tt * tt if cam.type != "orthographic" else (cam.far - cam.near) / 2) / tt + 2e-7
    out["depth_rel_max"] = float(rel.max()) if rel.size else 0.0
    out["depth_rel_median"] = float(np.median(rel)) if rel.size else 0.0
    out["depth_over_bound"] = int((rel > bound).sum())
    # the position AOV at each pixel's nearest sample against the exact hit point
    S = r.samples
    s_near = np.argmin(vis.zkey.reshape(H, W, S), axis=2)[..., None]
    o, d = _rays(cam, W, H, np.take_along_axis(sx, s_near, 2)[..., 0],
                 np.take_along_axis(sy, s_near, 2)[..., 0])
    with np.errstate(divide="ignore", invalid="ignore"):
        hp = o - (o[..., 1] / d[..., 1])[..., None] * d
    px = (frame.aovs["triangle_id"] > 0) & np.isfinite(hp).all(axis=-1)
    err = np.abs(frame.aovs["position"] - hp)[px]
    out["position_err_max"] = float(err.max()) if err.size else 0.0
    return out


def exact_check(half, setup):
    lines = SETUPS[setup][4]

    def check(frame, sc):
        m = measure(frame, sc, half)
        W, S = sc.render.width, sc.render.samples
        assert m["analytic"] > 0 and m["covered"] > 0
        assert m["wrong"] == 0, f"{m['wrong']} samples away from a boundary differ: {m}"
        assert m["band_per_column_max"] <= lines, m   # per column and sample index
        assert m["band"] <= lines * W * S and m["band_disagree"] <= m["band"], m
        assert m["depth_over_bound"] == 0, f"depth beyond the snapping bound: {m}"
        vis = frame.visibility
        z = vis.zkey
        if sc.camera.type != "orthographic" and sc.camera.eye[1] == sc.camera.target[1]:
            # level view: depth only decreases down a column (for each sample of the pattern)
            d = np.where(vis.tri_id > 0, zkey_to_depth(z, sc.camera), np.inf)
            with np.errstate(invalid="ignore"):
                dd = np.diff(d, axis=0)
            assert not (dd[np.isfinite(dd)] > 0).any(), "depth not monotonic down a column"
        dep = frame.aovs["depth"]
        hit = frame.aovs["triangle_id"] > 0
        assert np.isfinite(dep).all() and (dep[hit] >= sc.camera.near * (1 - 1e-6)).all()
        assert (dep[hit] <= sc.camera.far * (1 + 1e-6)).all()
        # the oracle with the same float64 clip coordinates: bit for bit
        plane = meshes.plane(2 * half)
        pos = np.asarray(plane.positions, np.float32)
        view, proj, _ = transforms.camera_matrices(sc.camera, sc.render.width, sc.render.height)
        mvp = proj @ view
        ex = raster.clip64(pos, mvp)
        ref = raster.visibility(ex.astype(np.float32), plane.faces, sc.render.width,
                                   sc.render.height, S, "none", sc.camera.type, exact=ex)
        assert np.array_equal(ref.tri_id, vis.tri_id), "tri_id != oracle (float64 clip)"
        assert np.array_equal(ref.zkey.view(np.uint32), vis.zkey.view(np.uint32)), "zkey != oracle"
        # the two triangles share the diagonal, clipped from both sides: no sample twice
        cov = raster.coverage(ex.astype(np.float32), plane.faces, sc.render.width,
                                 sc.render.height, S, exact=ex)
        assert cov.max() <= 1, f"{int((cov > 1).sum())} double hits along the shared diagonal"
        np.testing.assert_allclose(vis.b0, ref.b0, atol=1e-6, rtol=0)
        np.testing.assert_allclose(vis.b1, ref.b1, atol=1e-6, rtol=0)
        # the position AOV: float64 barycentrics of the unclipped triangle, stored as float32,
        # times float32 positions: within a few float32 steps of the triangle's size
        assert m["position_err_max"] <= 2.0 ** -20 * half, m
    return check


CASES = []
for _setup, (_cam, _W, _H, _spp, _lines, _what) in SETUPS.items():
    for _half in SIZES:
        _size = f"{_half:.0e}".replace("+0", "")
        CASES.append(SceneCase(
            f"plane_{_size}_{_setup}",
            f"half-size {_size}, {_what}: samples = ray/plane test off a {BAND * 128:g}/128 px "
            f"band (<= {_lines}/column), depth within the snapping bound, position AOV within "
            f"2^-20 of the size, = float64 oracle",
            plane_scene(_half, _setup, "depth" if _setup == "oblique" else "color"),
            aovs=("depth", "triangle_id", "position"), check=exact_check(_half, _setup)))


# the range: float64 crossings are good to ~|vertex| * 2^-52 in clip space, so the exact answer
# holds far beyond float32 (at 1e16 a level view at near 0.1 loses its rows; seen from 0.003
# above at near 0.01 the depth goes beyond the bound from 1e12 on)
CASES.append(SceneCase(
    "plane_1e14_horizon", "half-size 1e14, eye 1 above, level, near/far 0.1/50: still = the "
    "ray/plane test, depth within the snapping bound, = float64 oracle",
    plane_scene(1e14, "horizon"), aovs=("depth", "triangle_id", "position"),
    check=exact_check(1e14, "horizon")))


@pytest.mark.parametrize("case", params(CASES))
def test_case(case, tmp_path):
    run_scene_case(case, tmp_path)
