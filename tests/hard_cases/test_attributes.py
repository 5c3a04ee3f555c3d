"""Vertex attributes and textures: NaN/inf mesh data, zero-length and non-unit normals, degenerate
UVs under normal and bump maps, UVs on/outside [0, 1] and in every wrap mode, 1x1 and
non-power-of-two textures. Meshes and images are tiny files written into tmp_path."""
import imageio.v3 as iio
import numpy as np
import pytest

import rasterizer
from rasterizer.core.errors import RenderError, SceneError
from rasterizer.assets.mesh_files import load_mesh

from ._harness import SceneCase, base_scene, params, run_scene_case

TRI = "v -1 -1 0\nv 1 -1 0\nv 0 1 0\n"
QUAD = "v -1 -1 0\nv 1 -1 0\nv 1 1 0\nv -1 1 0\n"
TEX2 = np.array([[[255, 0, 0], [0, 255, 0]], [[0, 0, 255], [255, 255, 0]]], np.uint8)


def obj(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(text)
    return str(p)


def png(tmp_path, name, pixels):
    p = tmp_path / name
    iio.imwrite(p, np.asarray(pixels, np.uint8))
    return str(p)


def quad_uv(u0, u1, v0=None, v1=None):
    v0 = u0 if v0 is None else v0
    v1 = u1 if v1 is None else v1
    return (QUAD + f"vt {u0} {v0}\nvt {u1} {v0}\nvt {u1} {v1}\nvt {u0} {v1}\n"
            "f 1/1 2/2 3/3\nf 1/1 3/3 4/4\n")


def mesh_scene(path, material="m", **kw):
    return base_scene(objects=[{"mesh": path, "material": material}], **kw)


def textured(tmp_path, mesh_text, tex, wrap="repeat", filt="nearest", shader="color"):
    mpath = obj(tmp_path, "m.obj", mesh_text)
    return mesh_scene(mpath, materials={"m": {"shader": shader, "color": {
        "type": "image", "file": tex, "srgb": False, "filter": filt, "wrap": wrap}}})


def texel_colours_only(pixels):
    """check(): with nearest filtering every covered pixel shows one of `pixels`' texels."""
    allowed = {tuple(c) for c in (np.asarray(pixels, np.float32).reshape(-1, 3) / np.float32(255))}

    def check(frame, sc):
        hit = frame.aovs["triangle_id"] > 0
        assert hit.any()
        got = {tuple(c) for c in frame.color[hit].astype(np.float32)}
        assert got <= allowed, f"colours not in the texture: {sorted(got - allowed)[:3]}"
    return check


def within_texel_range(pixels):
    lo = np.asarray(pixels, np.float32).reshape(-1, 3).min(axis=0) / 255 - 1e-6
    hi = np.asarray(pixels, np.float32).reshape(-1, 3).max(axis=0) / 255 + 1e-6

    def check(frame, sc):
        hit = frame.aovs["triangle_id"] > 0
        assert hit.any()
        c = frame.color[hit]
        assert (c >= lo).all() and (c <= hi).all()
    return check


def uniform_colour(rgb, tol=1e-6):
    def check(frame, sc):
        hit = frame.aovs["triangle_id"] > 0
        assert hit.any()
        np.testing.assert_allclose(frame.color[hit], np.broadcast_to(rgb, frame.color[hit].shape),
                                   atol=tol, rtol=0)
    return check


def tangent_degenerate(frame, sc):
    assert frame.stats["tangent_degenerate_triangles"] >= 1


AOVS_UV = ("depth", "triangle_id", "normal", "uv", "position")
NM = {"texture": {"type": "bricks_normal", "size": 32}, "strength": 2.0}
BUMP = {"texture": {"type": "noise", "size": 32, "scale": 4}, "kh": 0.5, "kn": 0.5}
_wraps = ("repeat", "clamp", "mirror")

CASES = [
    SceneCase("mesh_nan_position_rejected", "OBJ with a NaN vertex: SceneError naming the file",
              lambda t: mesh_scene(obj(t, "nan_pos.obj", "v nan 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")),
              error=SceneError, message=("nan_pos.obj", "NaN or infinite", "objects[0].mesh")),
    SceneCase("mesh_inf_position_rejected", "OBJ with an inf vertex: SceneError naming the file",
              lambda t: mesh_scene(obj(t, "inf_pos.obj", "v 0 0 0\nv inf 0 0\nv 0 1 0\nf 1 2 3\n")),
              error=SceneError, message=("inf_pos.obj", "NaN or infinite", "vertex 1")),
    SceneCase("mesh_nan_uv_rejected", "OBJ with a NaN texture coordinate: SceneError naming the file",
              lambda t: mesh_scene(obj(t, "nan_uv.obj", TRI + "vt nan 0\nvt 1 0\nvt 0 1\n"
                                       "f 1/1 2/2 3/3\n")),
              error=SceneError, message=("nan_uv.obj", "uvs contain NaN")),
    SceneCase("uv_aov_without_any_uvs",
              "AOV uv on a scene whose only mesh has no UVs: RenderError 'no mesh in the scene has UVs'",
              lambda t: mesh_scene(obj(t, "no_uv.obj", TRI + "f 1 2 3\n")),
              aovs=("uv",), error=RenderError, message=("uv", "no mesh in the scene has UVs")),
    SceneCase("zero_length_normals_render_finite",
              "OBJ normals (0,0,0): Blinn-Phong colour and normal AOV finite",
              lambda t: mesh_scene(obj(t, "zn.obj", TRI + "vn 0 0 0\nf 1//1 2//1 3//1\n")),
              aovs=AOVS_UV[:3] + ("position",), covered_min=1),
    SceneCase("non_unit_normals_render_finite",
              "OBJ normals of length 5: finite; shading equals the unit-normal mesh (test below)",
              lambda t: mesh_scene(obj(t, "n5.obj", TRI + "vn 0 0 5\nf 1//1 2//1 3//1\n")),
              covered_min=1),
    SceneCase("degenerate_uvs_all_equal_normal_map",
              "all UVs equal + tangent-space normal map: finite, tangent_degenerate_triangles >= 1",
              lambda t: mesh_scene(obj(t, "uv_same.obj", TRI + "vt 0.5 0.5\nf 1/1 2/1 3/1\n"),
                                   materials={"m": {"normal_map": NM}}),
              aovs=AOVS_UV, covered_min=1, check=tangent_degenerate),
    SceneCase("degenerate_uvs_collinear_normal_map_per_vertex",
              "collinear UVs + normal map, per-vertex tangent frame: finite",
              lambda t: mesh_scene(obj(t, "uv_col.obj", TRI + "vt 0 0\nvt 0.5 0.5\nvt 1 1\n"
                                       "f 1/1 2/2 3/3\n"),
                                   materials={"m": {"normal_map": NM, "tangent_frame": "per_vertex"}}),
              aovs=AOVS_UV, covered_min=1, check=tangent_degenerate),
    SceneCase("degenerate_uvs_all_equal_bump",
              "all UVs equal + bump map (course kh/kn): finite",
              lambda t: mesh_scene(obj(t, "uv_same_b.obj", TRI + "vt 0.25 0.75\nf 1/1 2/1 3/1\n"),
                                   materials={"m": {"bump": BUMP}}), aovs=AOVS_UV, covered_min=1),
    SceneCase("degenerate_uvs_collinear_bump_height_scale",
              "collinear UVs + bump with height_scale (uv-length scaled slopes): finite",
              lambda t: mesh_scene(obj(t, "uv_col_b.obj", TRI + "vt 0 0\nvt 0.5 0.5\nvt 1 1\n"
                                       "f 1/1 2/2 3/3\n"),
                                   materials={"m": {"bump": {"texture": BUMP["texture"],
                                                             "height_scale": 0.05}}}),
              aovs=AOVS_UV, covered_min=1),
    SceneCase("degenerate_uvs_zero_area_triangle_normal_map",
              "zero-area triangle (collinear positions) next to a good one, normal map: finite",
              lambda t: mesh_scene(obj(t, "zero_tri.obj", QUAD + "v 0 0 0\nv 0.5 0.5 0\n"
                                       "vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n"
                                       "f 1/1 2/2 3/3\nf 1/1 3/3 4/4\nf 1/1 5/1 6/3\n"),
                                   materials={"m": {"normal_map": NM}}), aovs=AOVS_UV, covered_min=1),
] + [
    SceneCase(f"uv_exactly_0_and_1_{w}",
              f"UVs exactly 0 and 1, nearest, wrap {w}: every pixel shows a texel colour",
              (lambda w: lambda t: textured(t, quad_uv(0, 1), png(t, "t2.png", TEX2), wrap=w))(w),
              aovs=AOVS_UV, check=texel_colours_only(TEX2)) for w in _wraps
] + [
    SceneCase(f"uv_outside_0_1_{w}",
              f"UVs in [-3.5, 7.25], nearest, wrap {w}: every pixel shows a texel colour",
              (lambda w: lambda t: textured(t, quad_uv(-3.5, 7.25), png(t, "t2.png", TEX2), wrap=w))(w),
              aovs=AOVS_UV, check=texel_colours_only(TEX2)) for w in _wraps
] + [
    SceneCase("uv_huge_1e30_bilinear",
              "UVs of +-1e30 (float32 floor is useless there), bilinear repeat: within the texel range",
              lambda t: textured(t, quad_uv(-1e30, 1e30), png(t, "t2.png", TEX2), filt="bilinear"),
              aovs=AOVS_UV, check=within_texel_range(TEX2)),
    SceneCase("texture_1x1",
              "1x1 PNG (linear), bilinear: every covered pixel is exactly that texel",
              lambda t: textured(t, quad_uv(-2, 3), png(t, "one.png", [[[200, 100, 50]]]),
                                 filt="bilinear"),
              aovs=AOVS_UV, check=uniform_colour(np.array([200, 100, 50], np.float32) / 255)),
    SceneCase("texture_1x1_trilinear",
              "1x1 PNG, trilinear (a one-level mip chain): exactly that texel",
              lambda t: textured(t, quad_uv(0, 1), png(t, "one.png", [[[10, 250, 128]]]),
                                 filt="trilinear", wrap="mirror"),
              aovs=AOVS_UV, check=uniform_colour(np.array([10, 250, 128], np.float32) / 255)),
    SceneCase("texture_non_power_of_two_3x5_trilinear",
              "3x5 PNG with trilinear mip-mapping, minified: within the texel range",
              lambda t: textured(t, quad_uv(0, 9), png(t, "npot.png",
                                                       np.arange(45).reshape(5, 3, 3) * 5),
                                 filt="trilinear"),
              aovs=AOVS_UV, check=within_texel_range(np.arange(45) * 5)),
    SceneCase("procedural_texture_1x1_and_3x5",
              "procedural checker 1x1 and grid 3x5 (trilinear), Blinn-Phong: finite",
              lambda t: base_scene(
                  objects=[{"primitive": {"type": "plane", "size": 2}, "transform":
                            {"rotate": [90, 0, 0], "translate": [-0.6, 0, 0]}, "material":
                            {"color": {"type": "checker", "size": [1, 1], "filter": "trilinear"}}},
                           {"primitive": {"type": "plane", "size": 2}, "transform":
                            {"rotate": [90, 0, 0], "translate": [0.6, 0, 0.01]}, "material":
                            {"color": {"type": "grid", "size": [3, 5], "filter": "trilinear"}}}]),
              aovs=AOVS_UV, covered_min=1),
]


@pytest.mark.parametrize("case", params(CASES))
def test_case(case, tmp_path):
    run_scene_case(case, tmp_path)


def test_non_unit_normals_shade_like_unit_normals(tmp_path):
    """Normals of length 5 from a file give the same picture as the unit ones."""
    frames = []
    for name, n in (("n1.obj", "0 0 1"), ("n5.obj", "0 0 5")):
        sc = rasterizer.load_scene(mesh_scene(obj(tmp_path, name, TRI + f"vn {n}\nf 1//1 2//1 3//1\n")))
        frames.append(rasterizer.render(sc, aovs=("normal",)))
    np.testing.assert_allclose(frames[0].color, frames[1].color, atol=1e-6, rtol=0)
    np.testing.assert_allclose(frames[0].aovs["normal"], frames[1].aovs["normal"], atol=1e-6)


@pytest.mark.parametrize("vn", ["0 0 5", "0 0 0"])
def test_loaded_mesh_normals_are_unit(tmp_path, vn):
    """Regression (found here, fixed in 1d4c0bf): load_mesh kept zero-length and non-unit file
    normals in Mesh.normals, which the Mesh contract (unit per-vertex normals) forbids."""
    m = load_mesh(obj(tmp_path, "n.obj", TRI + f"vn {vn}\nf 1//1 2//1 3//1\n"))
    np.testing.assert_allclose(np.linalg.norm(m.normals, axis=1), 1.0, atol=1e-6)
