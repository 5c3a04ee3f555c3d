"""Surface detail through the public API: bump maps, normal maps, displacement, tangent frames.

Perturbed normals are read from a `shader: normal` material, whose colour is (n' + 1)/2 of the
PERTURBED unit normal (the `normal` AOV is interpolated from the vertex normals in frame.aovs.aov_pass
and never sees bump or normal maps).  Colours come from frame.color (linear, 1 spp).  Renders are
tiny (≤ 128×128); expected values are computed here from the height field / map formulas.
"""
import copy
import math
from pathlib import Path

import numpy as np
import pytest

import rasterizer
from rasterizer.assets.meshes import Mesh

try:                                       # optional: only used to fill silhouette holes
    from scipy.ndimage import binary_fill_holes
except ImportError:                        # pragma: no cover - scipy is not a project dependency
    binary_fill_holes = None


# ----------------------------------------------------------------------------- helpers

def _const(rgb, size=8):
    """A procedural texture that is one colour everywhere (a checker with two equal colours)."""
    return {"type": "checker", "size": size, "colors": [list(rgb), list(rgb)]}


def _scene(material, primitive=None, mesh=None, W=64, H=None, camera=None, lights=None, render=None,
           transform=None):
    obj = {"material": material}
    if mesh is not None:
        obj["mesh"] = str(mesh)
    else:
        obj["primitive"] = primitive or {"type": "uv_sphere", "radius": 1, "segments": 24, "rings": 12}
    if transform is not None:
        obj["transform"] = transform
    r = {"width": W, "height": H or W, "color_space": "linear", "background": [0, 0, 0]}
    r.update(render or {})
    d = {"render": r,
         "camera": camera or {"type": "perspective", "eye": [0, 0.5, 4], "target": [0, 0, 0], "fov": 40},
         "objects": [obj]}
    if lights is not None:
        d["lights"] = lights
    return rasterizer.load_scene(d)


LIGHTS = {"ambient": 0.1, "points": [{"position": [3, 4, 5], "intensity": 30}]}


def _normals(frame):
    """Perturbed unit normals back from a `shader: normal` image: n = 2·c − 1."""
    return frame.color.astype(np.float64) * 2.0 - 1.0


def _outside(mask):
    """Background pixels 4-connected to the image border (flood fill, pure NumPy)."""
    bg = ~mask
    out = np.zeros_like(mask)
    out[0], out[-1], out[:, 0], out[:, -1] = bg[0], bg[-1], bg[:, 0], bg[:, -1]
    while True:
        g = out.copy()
        g[1:] |= out[:-1]
        g[:-1] |= out[1:]
        g[:, 1:] |= out[:, :-1]
        g[:, :-1] |= out[:, 1:]
        g &= bg
        if np.array_equal(g, out):
            return out
        out = g


def _holes(mask):
    """Background pixels enclosed by the silhouette (not reachable from the border)."""
    if binary_fill_holes is not None:
        return binary_fill_holes(mask) & ~mask
    return ~mask & ~_outside(mask)


# ----------------------------------------------------------------------------- 1. bump, analytic

L_PLANE = 2.0            # plane size (world units); uv spans [0, 1] across it
WAVES_SCALE = 2          # periods across the plane
AMP = 0.2                # height_scale A (world units per unit height)
TOP = {"type": "orthographic", "eye": [0, 5, 0], "target": [0, 0, 0], "up": [0, 0, -1],
       "height": 0.9 * L_PLANE, "near": 0.1, "far": 10}     # looks down -Y, screen x = +X; no background


def _plane_bump(bump, W=128):
    s = _scene({"shader": "normal", "bump": bump}, {"type": "plane", "size": L_PLANE}, W=W, camera=TOP)
    return rasterizer.render(s, aovs=("uv",))


def _height_field_normal(t, axis, shift=0.0):
    """Unit normal of y = A·h(t), h = 0.5 + 0.5·sin(2π·scale·t), on the plane primitive, where
    t = u = x/L + 1/2 (axis u) or t = v = 1/2 − z/L (axis v, v runs along −Z):
    n ∝ (−dy/dx, 1, −dy/dz) = (−A·h'(u)/L, 1, 0) or (0, 1, +A·h'(v)/L)."""
    k = 2.0 * math.pi * WAVES_SCALE
    slope = AMP * 0.5 * k * np.cos(k * (t + shift)) / L_PLANE
    zero = np.zeros_like(t)
    n = (np.stack([-slope, np.ones_like(t), zero], -1) if axis == "u"
         else np.stack([zero, np.ones_like(t), slope], -1))
    return n / np.linalg.norm(n, axis=-1, keepdims=True)


@pytest.mark.parametrize("axis", ["u", "v"])
def test_bump_height_scale_matches_analytic_height_field(axis):
    """The forward difference over one texel, dp/du = A·w·[h(u + 1/w) − h(u)] / |dP/du|, is the
    slope of the height field to O(texel): the error against the analytic normal at the pixel's own
    u is ≈ A/L·h''·Δu/2 (measured max 0.0077 in normal components with 512 texels, tolerance 0.02),
    and it is second order about the half-texel point u + Δu/2 (measured 3.9e-5, tolerance 2e-4)."""
    n_tex = 512
    f = _plane_bump({"texture": {"type": "waves", "size": n_tex, "scale": WAVES_SCALE, "axis": axis},
                     "height_scale": AMP})
    assert (f.aovs["uv"] != 0).any(axis=-1).all()            # the plane covers every pixel
    t = f.aovs["uv"][..., 0 if axis == "u" else 1].astype(np.float64)
    n = _normals(f)
    err = np.abs(n - _height_field_normal(t, axis)).max()
    err_mid = np.abs(n - _height_field_normal(t, axis, shift=0.5 / n_tex)).max()
    assert err < 0.02, err
    assert err_mid < 2e-4, err_mid
    assert err > 10 * err_mid        # the O(texel) term really is the forward-difference offset


def test_bump_height_scale_error_is_first_order_in_texel_size():
    """Halving the texture resolution doubles the forward-difference error (O(texel)), while the
    slope itself stays the world-space one (height_scale is resolution independent)."""
    errs = []
    for n_tex in (256, 512):
        f = _plane_bump({"texture": {"type": "waves", "size": n_tex, "scale": WAVES_SCALE},
                         "height_scale": AMP})
        u = f.aovs["uv"][..., 0].astype(np.float64)
        errs.append(np.abs(_normals(f) - _height_field_normal(u, "u")).max())
    assert errs[1] < 0.02
    assert 1.6 < errs[0] / errs[1] < 2.4, errs


def test_bump_course_form_kh_kn():
    """The course's slopes: dp/du = kh·kn·[h(u + 1/w, v) − h(u, v)], dp/dv likewise, and
    n' = normalize(−dp/du·t − dp/dv·b + n); on the plane t = +X, b = dP/dv = −Z, n = +Y."""
    kh, kn, n_tex = 0.2, 100.0, 512
    tex = {"type": "waves", "size": n_tex, "scale": WAVES_SCALE}
    f = _plane_bump({"texture": tex, "kh": kh, "kn": kn})
    uv = f.aovs["uv"].astype(np.float64).reshape(-1, 2)
    img = rasterizer.assets.textures.waves(n_tex, WAVES_SCALE)[:, :, 0]

    def h(du, dv):
        return rasterizer.assets.textures.sample_reference(img, uv[:, 0] + du, uv[:, 1] + dv)[:, 0]

    h0 = h(0.0, 0.0)
    dpdu = kh * kn * (h(1.0 / n_tex, 0.0) - h0)
    dpdv = kh * kn * (h(0.0, 1.0 / n_tex) - h0)
    want = np.stack([-dpdu, np.ones_like(dpdu), dpdv], axis=1)
    want /= np.linalg.norm(want, axis=1, keepdims=True)
    n = _normals(f).reshape(-1, 3)
    assert np.abs(dpdu).max() > 0.2                      # a real tilt, not a near-identity
    assert np.abs(n - want).max() < 1e-4
    # and its size depends on the texel size: kh·kn·h'(u)/w, to O(texel)
    k = 2.0 * math.pi * WAVES_SCALE
    approx = kh * kn * 0.5 * k * np.cos(k * (uv[:, 0] + 0.5 / n_tex)) / n_tex
    assert np.abs(dpdu - approx).max() < 1e-3


@pytest.mark.parametrize("transform", [{"scale": 4, "rotate": [90, 0, 0]},
                                       {"scale": [4, 1, 4], "rotate": [90, 0, 0]}])
def test_bump_height_scale_is_in_world_units(transform):
    """height_scale is world units: a size-1 plane scaled to 4 and turned to face +Z has the slopes
    of y = A·h(x/4) turned the same way (compared at the half-texel point; measured 7.4e-6)."""
    n_tex = 512
    s = _scene({"shader": "normal", "bump": {"texture": {"type": "waves", "size": n_tex, "scale": WAVES_SCALE},
                                             "height_scale": AMP}},
               {"type": "plane", "size": 1}, W=64, transform=transform,
               camera={"type": "orthographic", "eye": [0, 0, 5], "height": 3.5})
    f = rasterizer.render(s, aovs=("uv",))
    u = f.aovs["uv"][..., 0].astype(np.float64)
    k = 2.0 * math.pi * WAVES_SCALE
    slope = AMP * 0.5 * k * np.cos(k * (u + 0.5 / n_tex)) / 4.0
    want = np.stack([-slope, np.zeros_like(u), np.ones_like(u)], -1)     # R_x(90°) takes +Y to +Z
    want /= np.linalg.norm(want, axis=-1, keepdims=True)
    assert np.abs(_normals(f) - want).max() < 2e-4


# ----------------------------------------------------------------------------- 2./3. identities

SPHERE_VIEW = {"type": "perspective", "eye": [0.3, 0.8, 3.5], "target": [0, 0, 0], "fov": 45}


@pytest.mark.parametrize("shader", ["normal", "blinn_phong"])
@pytest.mark.parametrize("part", [
    {"bump": {"texture": _const([0.5] * 3), "height_scale": 0.3}},
    {"bump": {"texture": _const([0.3, 0.6, 0.9]), "kh": 0.2, "kn": 40}},
    {"normal_map": {"texture": _const([0.5, 0.5, 1.0])}},
    {"normal_map": {"texture": _const([0.5, 0.5, 1.0]), "strength": 3.0}},
    {"normal_map": {"texture": _const([0.5, 0.5, 1.0])}, "tangent_frame": "per_vertex"},
], ids=["flat-bump-scaled", "flat-bump-course", "normal-map-identity", "identity-strength3",
        "identity-per-vertex"])
def test_identity_maps_leave_the_image_bit_exact(shader, part):
    """A flat height map and the constant tangent-space normal (0.5, 0.5, 1) → m = (0, 0, 1) leave
    every normal, hence every pixel, exactly as without the map (np.array_equal)."""
    mat = {"shader": shader, "color": [0.7, 0.5, 0.3]}
    plain = rasterizer.render(_scene(mat, camera=SPHERE_VIEW, lights=LIGHTS)).color
    detail = rasterizer.render(_scene({**mat, **part}, camera=SPHERE_VIEW, lights=LIGHTS)).color
    assert (plain.sum(axis=-1) > 0).mean() > 0.3
    assert np.array_equal(detail, plain)


@pytest.mark.parametrize("rotate", [0, 30, -50])
def test_object_space_normal_map_constant(rotate):
    """Object-space map rgb (0.5, 1, 0.5) → m = (0, 1, 0) in object space: on the plane facing +Y
    the normal is (0, 1, 0); rotated by θ about X it is the rotated normal (0, cos θ, sin θ)."""
    s = _scene({"shader": "normal", "normal_map": {"texture": _const([0.5, 1.0, 0.5]), "space": "object"}},
               {"type": "plane", "size": 4}, W=32,
               camera={"type": "orthographic", "eye": [0, 5, 0.5], "target": [0, 0, 0], "up": [0, 0, -1],
                       "height": 1.0},
               transform={"rotate": [rotate, 0, 0]})
    f = rasterizer.render(s, aovs=("triangle_id",))
    cov = f.aovs["triangle_id"] > 0
    assert cov.all()
    th = math.radians(rotate)
    want = np.array([0.0, math.cos(th), math.sin(th)])
    assert np.abs(_normals(f)[cov] - want).max() < 1e-6


def test_object_space_normal_map_non_uniform_scale():
    """Object-space normals go through the inverse-transpose: m = (1, 1, 0)/√2 on a plane scaled
    [2, 1, 1] becomes normalize(0.5, 1, 0) in world space."""
    m = np.array([1.0, 1.0, 0.0]) / math.sqrt(2.0)
    s = _scene({"shader": "normal", "normal_map": {"texture": _const(((m + 1) / 2).tolist()), "space": "object"}},
               {"type": "plane", "size": 1}, W=16, transform={"scale": [2, 1, 1]},
               camera={"type": "orthographic", "eye": [0, 5, 0.1], "target": [0, 0, 0], "height": 0.5})
    want = np.array([0.5, 1.0, 0.0]) / math.sqrt(1.25)
    assert np.abs(_normals(rasterizer.render(s)) - want).max() < 1e-5


def test_tangent_normal_map_constant_tilt_on_plane():
    """Tangent-space m = (0.6, 0, 0.8) (rgb 0.8, 0.5, 0.9) tilts the plane's normal towards +u = +X;
    m = (0, 0.6, 0.8) towards +v, which on the plane primitive is −Z."""
    for rgb, want in (([0.8, 0.5, 0.9], [0.6, 0.8, 0.0]), ([0.5, 0.8, 0.9], [0.0, 0.8, -0.6])):
        s = _scene({"shader": "normal", "normal_map": {"texture": _const(rgb)}},
                   {"type": "plane", "size": L_PLANE}, W=32, camera=TOP)
        f = rasterizer.render(s)
        assert np.abs(_normals(f) - np.array(want)).max() < 1e-5, rgb


# ----------------------------------------------------------------------------- 4. displacement

DISP_W = 128
DISP_CAM_H = 3.0         # ortho view height (world units): 1 px = 3/128 units


def _ortho(eye=(0, 0, 5), up=(0, 1, 0), height=DISP_CAM_H):
    return {"type": "orthographic", "eye": list(eye), "target": [0, 0, 0], "up": list(up),
            "height": height, "near": 0.1, "far": 20}


SPHERE64 = {"type": "uv_sphere", "radius": 1, "segments": 64, "rings": 32}


@pytest.mark.parametrize("h,scale,midlevel,subdivisions", [
    (0.5, 0.4, 0.0, 1),      # outwards: radius 1.2
    (0.5, 0.4, 0.25, 0),     # radius 1.1
    (0.5, 0.4, 1.0, 1),      # inwards: radius 0.8
])
def test_constant_displacement_is_a_bigger_sphere(h, scale, midlevel, subdivisions):
    """Geometry displacement by a constant height moves every vertex by scale·(h − midlevel) along
    its (radial) normal: the silhouette is that of a sphere of radius 1 + scale·(h − midlevel)
    (radius from the covered area and from the centre row within 1 px; IoU with an undisplaced
    sphere of that radius > 0.99).  Measured: radius off by ≤ 0.2 px, IoU ≥ 0.9989, normals within
    0.0094 of the analytic sphere's."""
    r_want = 1.0 + scale * (h - midlevel)
    mat = {"shader": "normal", "displacement": {"texture": _const([h] * 3), "scale": scale,
                                                "midlevel": midlevel, "subdivisions": subdivisions}}
    f = rasterizer.render(_scene(mat, SPHERE64, W=DISP_W, camera=_ortho()), aovs=("triangle_id",))
    m = f.aovs["triangle_id"] > 0
    r_px = r_want * DISP_W / DISP_CAM_H
    assert abs(math.sqrt(m.sum() / math.pi) - r_px) < 1.0
    assert abs(m[DISP_W // 2].sum() / 2.0 - r_px) < 1.0
    assert f.stats["tessellated_triangles"] == 2 * 64 * 31 * 4 ** subdivisions
    big = dict(SPHERE64, radius=r_want)
    g = rasterizer.render(_scene({"shader": "normal"}, big, W=DISP_W, camera=_ortho()),
                          aovs=("triangle_id",))
    m2 = g.aovs["triangle_id"] > 0
    assert (m & m2).sum() / (m | m2).sum() > 0.99
    # the recomputed normals of the displaced mesh are (near) radial like the analytic sphere's
    both = m & m2
    assert np.abs(f.color[both] - g.color[both]).max() < 0.02


def test_displacement_scale_is_in_world_units_on_scaled_objects():
    """Bug found by this test (fixed: the renderer now displaces in world space). A unit sphere scaled by 2 and displaced by scale 0.4 at constant height 0.5 should have world
    radius 2 + 0.4·0.5 = 2.2 (Displacement: "scale·(h − midlevel) world units"); it gets 2·1.2 = 2.4."""
    W, cam_h = 128, 6.0
    mat = {"shader": "normal", "displacement": {"texture": _const([0.5] * 3), "scale": 0.4, "subdivisions": 0}}
    s = _scene(mat, SPHERE64, W=W, transform={"scale": 2}, camera=_ortho(eye=(0, 0, 8), height=cam_h))
    m = rasterizer.render(s, aovs=("triangle_id",)).aovs["triangle_id"] > 0
    r_world = math.sqrt(m.sum() / math.pi) * cam_h / W
    assert abs(r_world - 2.2) < 1.0 * cam_h / W, r_world      # within 1 px


CRACK_VIEWS = [((0, 0, -5), (0, 1, 0)),      # the uv seam (u = 0 / 1 at −Z)
               ((0, 5, 0), (0, 0, -1)),      # north pole fan
               ((0, -5, 0), (0, 0, 1)),      # south pole fan
               ((3, 2, -3), (0, 1, 0)),
               ((-4, -1, 2), (0, 1, 0))]


def _renderer_views(scene, views):
    R = rasterizer.Renderer(scene, aovs=("triangle_id",))
    for eye, up in views:
        cam = copy.copy(scene.camera)
        cam.eye = np.array(eye, float)
        cam.up = np.array(up, float)
        yield eye, R.render(camera=cam)


def test_displaced_closed_mesh_is_crack_free():
    """A uv_sphere displaced by a noise height map (subdivisions 2, cull back so that a crack would
    show the background instead of the inside) has no background pixel inside its silhouette from
    any of several views, including straight at the uv seam and the poles."""
    mat = {"shader": "normal", "displacement": {"texture": {"type": "noise", "size": 128, "scale": 4, "seed": 3},
                                                "scale": 0.3, "midlevel": 0.5, "subdivisions": 2}}
    prim = {"type": "uv_sphere", "radius": 1, "segments": 16, "rings": 8}
    s = _scene(mat, prim, W=96, camera=_ortho(height=3.2), render={"cull": "back"})
    for eye, f in _renderer_views(s, CRACK_VIEWS):
        m = f.aovs["triangle_id"] > 0
        assert m.sum() > 1500, eye
        assert not _holes(m).any(), (eye, int(_holes(m).sum()))
    assert f.stats["tessellated_triangles"] == 2 * 16 * 7 * 16


def test_crack_detector_control():
    """The hole check does find a missing triangle (so the crack test above can fail)."""
    s = _scene({"shader": "normal"}, {"type": "uv_sphere", "radius": 1, "segments": 16, "rings": 8},
               W=96, camera=_ortho(height=3.2), render={"cull": "back"})
    m0 = s.objects[0].mesh
    keep = np.arange(m0.triangle_count) != 100
    s.objects[0].mesh = Mesh(m0.positions, m0.faces[keep], m0.normals, m0.uvs, None, m0.name)
    (_, f), = _renderer_views(s, [((-5, 0, 0), (0, 1, 0))])
    assert _holes(f.aovs["triangle_id"] > 0).sum() > 10


# ----------------------------------------------------------------------------- 5. tessellation

def test_tessellation_level_triangle_count_and_shading_mode():
    """Uniform subdivision level L gives F·4^L triangles (frame.stats, also what is rasterised);
    mode: shading keeps the mesh (no tessellation, same coverage) but changes the image."""
    prim = {"type": "uv_sphere", "radius": 1, "segments": 16, "rings": 8}
    F = 2 * 16 * 7
    noise = {"type": "noise", "size": 128, "scale": 4, "seed": 1}
    for level in range(4):
        mat = {"shader": "normal", "displacement": {"texture": noise, "scale": 0.2, "subdivisions": level}}
        st = rasterizer.render(_scene(mat, prim, W=32)).stats
        assert st["tessellated_triangles"] == F * 4 ** level
        assert st["triangles_in"] == F * 4 ** level
    for shader in ("normal", "blinn_phong"):
        plain = rasterizer.render(_scene({"shader": shader}, prim, lights=LIGHTS), aovs=("triangle_id",))
        mat = {"shader": shader, "displacement": {"texture": noise, "scale": 0.2, "subdivisions": 3,
                                                  "mode": "shading"}}
        sh = rasterizer.render(_scene(mat, prim, lights=LIGHTS), aovs=("triangle_id",))
        assert sh.stats["tessellated_triangles"] == 0
        assert sh.stats["triangles_in"] == plain.stats["triangles_in"] == F
        assert np.array_equal(sh.aovs["triangle_id"], plain.aovs["triangle_id"])
        assert np.isfinite(sh.color).all()
        assert np.abs(sh.color - plain.color).max() > 0.05, shader


# ----------------------------------------------------------------------------- 6. degenerate UVs

# a 3×3 vertex grid in z = 0 (facing +Z) with the centre raised: 8 triangles
_GRID = [(x, y, 0.3 if (x, y) == (0, 0) else 0.0) for y in (-1, 0, 1) for x in (-1, 0, 1)]
_GRID_F = [f for j in range(2) for i in range(2)
           for a in [j * 3 + i] for f in ((a, a + 1, a + 4), (a, a + 4, a + 3))]
DEGENERATE_UVS = {
    "all-equal": [(0.3, 0.3)] * 9,
    "collinear": [(0.25 * (x + 1) + 0.25 * (y + 1),) * 2 for x, y, _ in _GRID],
    "mirrored": [(1.0 - abs(x), 0.5 * (y + 1)) for x, y, _ in _GRID],
}


def _write_obj(path, positions, uvs, faces, normal=None):
    lines = [f"v {x} {y} {z}" for x, y, z in positions] + [f"vt {u} {v}" for u, v in uvs]
    if normal is not None:
        lines.append("vn {} {} {}".format(*normal))
        lines += ["f " + " ".join(f"{k + 1}/{k + 1}/1" for k in f) for f in faces]
    else:
        lines += ["f " + " ".join(f"{k + 1}/{k + 1}" for k in f) for f in faces]
    path.write_text("\n".join(lines) + "\n")
    return path


DETAIL_MATERIALS = {
    "normal-map": {"shader": "blinn_phong", "normal_map": {"texture": {"type": "bricks_normal", "size": 64}}},
    "bump-scaled": {"shader": "blinn_phong",
                    "bump": {"texture": {"type": "waves", "size": 64, "scale": 2}, "height_scale": 0.1}},
    "bump-course": {"shader": "normal", "bump": {"texture": {"type": "noise", "size": 64}, "kh": 0.2, "kn": 10}},
    "disp-shading": {"shader": "blinn_phong",
                     "displacement": {"texture": {"type": "noise", "size": 64}, "scale": 0.2, "mode": "shading"}},
    "disp-geometry": {"shader": "normal",
                      "displacement": {"texture": {"type": "noise", "size": 64}, "scale": 0.2, "subdivisions": 1}},
}


@pytest.mark.parametrize("uvcase", list(DEGENERATE_UVS))
def test_degenerate_uv_meshes_render_finite(tmp_path, uvcase):
    obj = _write_obj(tmp_path / f"{uvcase}.obj", _GRID, DEGENERATE_UVS[uvcase], _GRID_F)
    for mname, mat in DETAIL_MATERIALS.items():
        for frame_kind in ("per_pixel", "per_vertex"):
            for precision in ("float32", "float64"):
                s = _scene({**mat, "tangent_frame": frame_kind}, mesh=obj, W=32,
                           camera={"eye": [0.3, 0.2, 4], "fov": 45}, lights=LIGHTS,
                           render={"precision": precision})
                f = rasterizer.render(s)
                what = (uvcase, mname, frame_kind, precision)
                assert np.isfinite(f.color).all(), what
                assert (f.color.sum(axis=-1) > 0).sum() > 200, what
                st = f.stats
                if mname == "disp-geometry":
                    continue                       # the normal shader here needs no tangents
                if uvcase in ("all-equal", "collinear"):
                    assert st["tangent_degenerate_triangles"] == len(_GRID_F), what
                    assert st["tangent_fallback_vertices"] == 9, what
                else:
                    assert st["tangent_degenerate_triangles"] == 0, what


def test_all_equal_uvs_report_tangent_fallback(tmp_path):
    obj = _write_obj(tmp_path / "equal.obj", _GRID, DEGENERATE_UVS["all-equal"], _GRID_F)
    s = _scene(DETAIL_MATERIALS["normal-map"], mesh=obj, W=16, camera={"eye": [0, 0, 4]})
    assert rasterizer.render(s).stats["tangent_fallback_vertices"] > 0


def test_mirrored_uv_halves_use_the_handedness(tmp_path):
    """A flat 5×3 grid whose right half has u mirrored (u = 1 − |x|, shared vertices on the mirror
    line x = 0).  In triangles that do not touch the mirror line, a constant tangent-space tilt along
    +v is +Y on both halves (the handedness flips the rebuilt bitangent back), and a tilt along +u
    follows the mirrored tangent: +X on the left, −X on the right."""
    xs = (-1.0, -0.5, 0.0, 0.5, 1.0)
    pos = [(x, y, 0.0) for y in (-1.0, 0.0, 1.0) for x in xs]
    faces = [f for j in range(2) for i in range(4)
             for a in [j * 5 + i] for f in ((a, a + 1, a + 6), (a, a + 6, a + 5))]
    uvs = [(1.0 - abs(x), 0.5 * (y + 1.0)) for x, y, _ in pos]
    obj = _write_obj(tmp_path / "mirror.obj", pos, uvs, faces, normal=(0, 0, 1))
    W = 64
    cam = {"type": "orthographic", "eye": [0, 0, 4], "height": 2.0}
    cols = np.arange(W)
    x_px = (cols + 0.5) / W * 2.0 - 1.0           # ortho height 2, square: x spans [−1, 1]
    left = x_px < -0.55
    right = x_px > 0.55
    for rgb, want_l, want_r in (([0.5, 0.8, 0.9], [0, 0.6, 0.8], [0, 0.6, 0.8]),
                                ([0.8, 0.5, 0.9], [0.6, 0, 0.8], [-0.6, 0, 0.8])):
        for precision in ("float32", "float64"):
            s = _scene({"shader": "normal", "normal_map": {"texture": _const(rgb)}}, mesh=obj, W=W,
                       camera=cam, render={"precision": precision})
            f = rasterizer.render(s)
            n = _normals(f)
            assert np.isfinite(n).all()
            assert np.abs(n[:, left] - np.array(want_l)).max() < 1e-5, (rgb, precision)
            assert np.abs(n[:, right] - np.array(want_r)).max() < 1e-5, (rgb, precision)


# ----------------------------------------------------------------------------- 7. frames, precision

GENTLE_NM = {"texture": {"type": "noise", "size": 256, "scale": 6,
                         "colors": [[0.35, 0.4, 0.9], [0.65, 0.6, 1.0]]}}


def test_per_vertex_and_per_pixel_frames_differ_slightly():
    """per_pixel squares the interpolated tangent up against the interpolated normal, per_vertex
    only normalises it: on a normal-mapped sphere both are finite and close, but not identical."""
    out = {}
    for kind in ("per_pixel", "per_vertex"):
        f = rasterizer.render(_scene({"shader": "normal", "normal_map": GENTLE_NM, "tangent_frame": kind},
                                     W=96, camera=SPHERE_VIEW))
        assert np.isfinite(f.color).all()
        out[kind] = _normals(f)
    d = np.abs(out["per_pixel"] - out["per_vertex"]).max(axis=-1)
    assert d.max() > 5e-5                     # they do differ ...
    assert d.max() < 0.05                     # ... slightly (measured max 3.4e-4, 28 % of pixels)
    assert (d > 1e-6).mean() > 0.05


PRECISION_MATERIALS = {
    "bump-scaled": {"bump": {"texture": {"type": "waves", "size": 256, "scale": 6}, "height_scale": 0.02}},
    "bump-course": {"bump": {"texture": {"type": "noise", "size": 256, "scale": 6}, "kh": 0.2, "kn": 10}},
    "normal-map": {"normal_map": {"texture": {"type": "bricks_normal", "size": 256, "scale": 4}}},
    "normal-map-trilinear": {"normal_map": {"texture": {"type": "bricks_normal", "size": 256, "scale": 4,
                                                        "filter": "trilinear"}}},
    "normal-map-gentle": {"normal_map": {**GENTLE_NM, "strength": 0.7, "flip_green": True}},
    "normal-map-object": {"normal_map": {"texture": {"type": "noise", "size": 64}, "space": "object"}},
    "disp-shading": {"displacement": {"texture": {"type": "noise", "size": 256, "scale": 6}, "scale": 0.05,
                                      "midlevel": 0.5, "mode": "shading"}},
}


@pytest.mark.parametrize("shader", ["normal", "blinn_phong"])
@pytest.mark.parametrize("name", list(PRECISION_MATERIALS))
def test_float64_reference_agrees_with_float32_kernels(name, shader):
    """render.precision: float64 shades with the NumPy twin (reference_shade.py); it agrees with the
    Numba kernels within 1e-4 (measured max 2.6e-5, Blinn-Phong with the bricks normal map; the
    normal shader agrees to 7e-6).  (normal-map-trilinear currently samples level 0 in both paths,
    see test_normal_map_trilinear_filter_is_used_without_a_colour_texture.)"""
    for kind in ("per_pixel", "per_vertex"):
        mat = {"shader": shader, "color": [0.7, 0.5, 0.3], **PRECISION_MATERIALS[name], "tangent_frame": kind}
        a = rasterizer.render(_scene(mat, W=96, camera=SPHERE_VIEW, lights=LIGHTS)).color
        b = rasterizer.render(_scene(mat, W=96, camera=SPHERE_VIEW, lights=LIGHTS,
                                     render={"precision": "float64"})).color
        assert np.isfinite(b).all()
        assert (a.sum(axis=-1) > 0).mean() > 0.3
        assert np.abs(a - b).max() < 1e-4, (kind, float(np.abs(a - b).max()))


def test_mixed_detail_materials_repeat_renders_identical():
    """Several objects with different surface-detail materials in one scene: a Renderer renders the
    same image twice (normals and shading points are perturbed in per-frame buffers only)."""
    objs = []
    for i, name in enumerate(["bump-scaled", "normal-map", "disp-shading", "bump-course"]):
        objs.append({"primitive": {"type": "uv_sphere", "radius": 0.45, "segments": 16, "rings": 8},
                     "transform": {"translate": [-1.5 + i, 0, 0]},
                     "material": {"shader": "blinn_phong", **PRECISION_MATERIALS[name]}})
    s = rasterizer.load_scene({"render": {"width": 96, "height": 48, "color_space": "linear"},
                               "camera": {"eye": [0, 0.5, 4], "fov": 40}, "lights": LIGHTS, "objects": objs})
    R = rasterizer.Renderer(s)
    a = R.render().color.copy()
    b = R.render().color
    assert np.isfinite(a).all()
    assert np.array_equal(a, b)


def test_normal_map_trilinear_filter_is_used_without_a_colour_texture():
    """Bug found by this test (fixed: uv derivatives are computed for any trilinear map). The normal map's own filter decides its mip selection: a trilinear bricks map on a minified
    sphere shades the same with a constant white colour as with a white trilinear colour texture
    (kd = 1 either way), and differs from the bilinear map."""
    nm = {"texture": {"type": "bricks_normal", "size": 256, "scale": 8, "filter": "trilinear"}}
    cam = {"type": "perspective", "eye": [0, 0.5, 6], "fov": 40}
    white_tex = {"type": "checker", "size": 64, "filter": "trilinear", "colors": [[1, 1, 1], [1, 1, 1]]}

    def render(material):
        return rasterizer.render(_scene({"shader": "blinn_phong", **material}, W=64, camera=cam,
                                        lights=LIGHTS)).color

    with_tex = render({"normal_map": nm, "color": white_tex})
    no_tex = render({"normal_map": nm, "color": [1, 1, 1]})
    bilinear = render({"normal_map": {"texture": dict(nm["texture"], filter="bilinear")}, "color": [1, 1, 1]})
    assert np.abs(with_tex - bilinear).max() > 0.05        # mip-mapping does matter here
    assert np.abs(no_tex - with_tex).max() < 1e-5          # fails: no_tex equals `bilinear` exactly


# ----------------------------------------------------------------------------- 8. GAMES101 scenes

GAMES101 = Path(__file__).resolve().parents[1] / "scenes" / "games101"


@pytest.mark.parametrize("name,tessellated", [("bump", 0), ("displacement", 5856 * 4 ** 3)])
def test_games101_surface_detail_scenes(assets_dir, name, tessellated):
    small = ["render.width=175", "render.height=175"]
    s = rasterizer.load_scene(GAMES101 / f"{name}.yaml", overrides=small, assets=[assets_dir])
    f = rasterizer.render(s)
    assert f.color.shape == (175, 175, 3)
    assert np.isfinite(f.color).all()
    assert (f.color.sum(axis=-1) > 0).mean() > 0.05
    assert f.stats["tessellated_triangles"] == tessellated
    assert f.stats["triangles_in"] == (tessellated or 5856)
    # the detail is visible: without it the image differs
    key = "bump" if name == "bump" else "displacement"
    plain = rasterizer.render(rasterizer.load_scene(GAMES101 / f"{name}.yaml", assets=[assets_dir],
                                                    overrides=small + [f"materials.spot.{key}=null"]))
    assert np.abs(plain.color - f.color).max() > 0.05


# ----------------------------------------------------------------------------- 9. height filters

HEIGHT = {"type": "noise", "size": 128, "scale": 12, "seed": 5}
FAR_VIEW = {"type": "perspective", "eye": [0, 0.5, 9], "target": [0, 0, 0], "fov": 40}   # minified


def _height_material(filt, part="bump"):
    tex = dict(HEIGHT, filter=filt)
    if part == "bump":
        return {"shader": "normal", "bump": {"texture": tex, "kh": 0.2, "kn": 20}}
    return {"shader": "blinn_phong", "color": [0.7, 0.5, 0.3],
            "displacement": {"texture": tex, "scale": 0.05, "midlevel": 0.5, "mode": "shading"}}


@pytest.mark.parametrize("part", ["bump", "disp-shading"])
@pytest.mark.parametrize("filt", ["nearest", "bilinear", "trilinear"])
def test_height_map_filter_kernel_matches_float64_oracle(filt, part):
    """Bump and shading-mode displacement sample the height map with its own filter (trilinear:
    the mip level from the uv derivatives, the same level for the taps at uv, uv + du, uv + dv);
    the float64 oracle follows the same rule."""
    mat = _height_material(filt, part)
    a = rasterizer.render(_scene(mat, W=48, camera=FAR_VIEW, lights=LIGHTS)).color
    b = rasterizer.render(_scene(mat, W=48, camera=FAR_VIEW, lights=LIGHTS,
                                 render={"precision": "float64"})).color
    assert (a.sum(axis=-1) > 0).mean() > 0.05
    assert np.abs(a - b).max() < 1e-4, float(np.abs(a - b).max())


@pytest.mark.parametrize("part", ["bump", "disp-shading"])
def test_height_map_filters_give_different_images(part):
    imgs = {f: rasterizer.render(_scene(_height_material(f, part), W=48, camera=FAR_VIEW,
                                        lights=LIGHTS)).color
            for f in ("nearest", "bilinear", "trilinear")}
    assert np.abs(imgs["nearest"] - imgs["bilinear"]).max() > 0.02
    assert np.abs(imgs["trilinear"] - imgs["bilinear"]).max() > 0.02
    # trilinear on a minified map: the prefiltered heights bend the normals less
    dev = {f: np.abs(np.diff(v, axis=1)).mean() for f, v in imgs.items()}
    assert dev["trilinear"] < dev["bilinear"]


def test_geometry_displacement_honours_nearest_and_refuses_trilinear():
    def scene(filt):
        tex = dict(HEIGHT, size=32, filter=filt)
        return _scene({"shader": "normal", "displacement": {"texture": tex, "scale": 0.1,
                                                            "subdivisions": 1}}, W=48)
    near, bil = (rasterizer.render(scene(f)).color for f in ("nearest", "bilinear"))
    assert np.abs(near - bil).max() > 0.02
    with pytest.raises(rasterizer.SceneError, match=r"objects\[0\]\.material\.displacement\."
                       r"texture\.filter: trilinear needs screen-space uv derivatives"):
        scene("trilinear")
    with pytest.raises(rasterizer.SceneError, match=r"textures\.h\.filter: trilinear"):
        rasterizer.load_scene({"textures": {"h": dict(HEIGHT, filter="trilinear")},
                               "objects": [{"primitive": {"type": "uv_sphere"},
                                            "material": {"displacement": {"texture": "h"}}}]})
    with pytest.raises(rasterizer.SceneError, match=r"Displacement\(texture\.filter\)"):
        rasterizer.Displacement(rasterizer.Texture(np.zeros((4, 4, 1), np.float32),
                                                   filter="trilinear"))
    s = scene("bilinear")                      # changed in Python after loading: refused too
    s.objects[0].material.displacement.texture.filter = "trilinear"
    with pytest.raises(rasterizer.SceneError, match="trilinear needs screen-space"):
        rasterizer.render(s)
    # shading mode has screen derivatives: accepted
    rasterizer.Displacement(rasterizer.Texture(np.zeros((4, 4, 1), np.float32), filter="trilinear"),
                            mode="shading")


def test_trilinear_height_map_leaves_a_bilinear_colour_texture_alone():
    """A trilinear bump turns on the uv derivatives, not the colour texture's mip chain: the
    bilinear colour texture is sampled (and packed) as before, and the stages say so."""
    from rasterizer.prepare.effects import derive
    from rasterizer.prepare.prepared import prepare
    mat = {"color": dict(HEIGHT, size=16), "bump": {"texture": dict(HEIGHT, filter="trilinear")}}
    s = _scene(mat, W=16)
    eff = derive(s)
    assert eff.mipmaps and eff.texture_uses == {"color": ["bilinear"], "height": ["trilinear"]}
    assert "texture[bilinear]" in eff.stages() and "uv_derivatives[mip levels]" in eff.stages()
    plan = prepare(s).plans[0]
    assert plan.texture.levels.shape[0] == 1 and plan.bump.height.levels.shape[0] > 1
