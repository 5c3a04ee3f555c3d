"""Perspective-correct interpolation: uv from b0/b1 equals the analytic ray/plane uv (1e-5).

A textured quad (a parallelogram, uv affine on it) is tilted in front of the camera and projected
with an OpenGL perspective matrix. For every covered sample the uv interpolated from the visibility
buffer's barycentrics is compared with the uv of the point where the sample's view ray meets the
quad's plane. Screen-space (affine) interpolation is shown to be off by a clear margin.
"""
import math

import numpy as np
import pytest

from rasterizer.frame import pipeline as P
from rasterizer.oracle import raster as R
from rasterizer.core.sample_patterns import sample_offsets

W, H = 64, 48
FOV = 60.0
NEAR, FAR = 0.5, 50.0
UV = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], np.float64)
FACES = np.array([[0, 1, 2], [0, 2, 3]], np.int32)


def perspective_matrix(fov_deg, aspect, near, far):
    f = 1.0 / math.tan(math.radians(fov_deg) / 2)
    return np.array([[f / aspect, 0, 0, 0],
                     [0, f, 0, 0],
                     [0, 0, -(far + near) / (far - near), -2 * far * near / (far - near)],
                     [0, 0, -1, 0]])


def tilted_quad(yaw_deg, pitch_deg, centre=(0.2, -0.1, -3.0), size=(3.2, 2.4)):
    """Corners o, o+e1, o+e1+e2, o+e2 of a quad rotated by yaw (about y) then pitch (about x)."""
    cy, sy = math.cos(math.radians(yaw_deg)), math.sin(math.radians(yaw_deg))
    cp, sp = math.cos(math.radians(pitch_deg)), math.sin(math.radians(pitch_deg))
    rot = np.array([[1, 0, 0], [0, cp, -sp], [0, sp, cp]]) @ np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    e1 = rot @ [size[0], 0, 0]
    e2 = rot @ [0, size[1], 0]
    o = np.asarray(centre, np.float64) - (e1 + e2) / 2
    return o, e1, e2, np.array([o, o + e1, o + e1 + e2, o + e2])


def sample_ndc(vis, spp):
    jj, ii, ss = np.nonzero(vis.tri_id)
    off = sample_offsets(spp)
    sx = (ii * 256 + off[ss, 0]) / 256
    sy = (jj * 256 + off[ss, 1]) / 256
    return (jj, ii, ss), 2 * sx / W - 1, 1 - 2 * sy / H


def analytic_uv(px, py, o, e1, e2, proj):
    # view ray through NDC (px, py): direction (px / P00, py / P11, -1) from the eye at the origin
    d = np.stack([px / proj[0, 0], py / proj[1, 1], -np.ones_like(px)], axis=1)
    n = np.cross(e1, e2)
    t = (o @ n) / (d @ n)
    q = d * t[:, None] - o
    # e1 and e2 are orthogonal: project onto them
    return np.stack([q @ e1 / (e1 @ e1), q @ e2 / (e2 @ e2)], axis=1)


def interpolated_uv(vis, idx):
    f = vis.tri_id[idx] - 1
    b0 = vis.b0[idx].astype(np.float64)
    b1 = vis.b1[idx].astype(np.float64)
    tri_uv = UV[FACES[f]]                                   # (n, 3, 2)
    return b0[:, None] * tri_uv[:, 0] + b1[:, None] * tri_uv[:, 1] + (1 - b0 - b1)[:, None] * tri_uv[:, 2]


def affine_uv(clip, px, py, vis, idx):
    """Screen-space (non perspective-correct) interpolation, for contrast."""
    ndc = clip[:, :2].astype(np.float64) / clip[:, 3:4]
    f = vis.tri_id[idx] - 1
    a, b, c = (ndc[FACES[f][:, k]] for k in range(3))
    p = np.stack([px, py], axis=1)

    def cross(u, v):
        return u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]
    area = cross(b - a, c - a)
    l1 = cross(p - a, c - a) / area
    l2 = cross(b - a, p - a) / area
    tri_uv = UV[FACES[f]]
    return (1 - l1 - l2)[:, None] * tri_uv[:, 0] + l1[:, None] * tri_uv[:, 1] + l2[:, None] * tri_uv[:, 2]


@pytest.mark.parametrize("impl", ["reference", "fast"])
@pytest.mark.parametrize("spp", [1, 4])
@pytest.mark.parametrize("yaw,pitch", [(55.0, 0.0), (-40.0, 35.0)])
def test_perspective_correct_uv_matches_ray_plane_intersection(impl, spp, yaw, pitch):
    proj = perspective_matrix(FOV, W / H, NEAR, FAR)
    o, e1, e2, corners = tilted_quad(yaw, pitch)
    clip = (np.c_[corners, np.ones(4)] @ proj.T).astype(np.float32)
    rasterize = R.visibility if impl == "reference" else P.visibility
    vis = rasterize(clip, FACES, W, H, spp=spp)
    idx, px, py = sample_ndc(vis, spp)
    assert len(px) > 0.2 * W * H * spp                       # the quad fills a good part of the view

    exact = analytic_uv(px, py, o, e1, e2, proj)
    got = interpolated_uv(vis, idx)
    # Samples within a hair (1e-3 in uv, ~1/20 px) of a quad edge or of the diagonal may be covered
    # by the *snapped* triangle while outside the exact one; there the barycentric clamp (rule 7)
    # legitimately departs from the extrapolated value. They are few; all others must be exact.
    margin = 1e-3
    interior = ((exact > margin) & (exact < 1 - margin)).all(axis=1) & (np.abs(exact[:, 0] - exact[:, 1]) > margin)
    assert interior.mean() > 0.95
    err = np.abs(got - exact)[interior].max()
    assert err < 1e-5, f"perspective-correct uv off by {err}"
    # near the edges the clamp keeps uv within [0, 1] and still close to exact
    assert (got >= -1e-6).all() and (got <= 1 + 1e-6).all()
    assert np.abs(got - exact).max() < 1e-4

    # affine screen-space interpolation is visibly wrong on a tilted quad
    affine = affine_uv(clip, px, py, vis, idx)
    assert np.abs(affine - exact).max() > 0.02
    assert np.abs(affine - exact).max() > 1000 * err
