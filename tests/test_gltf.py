"""glTF files as scenes (rasterizer.gltf, rasterizer.scene.gltf_scene): node hierarchies, several
primitives per mesh, the file's materials (base colour factor x sRGB texture x COLOR_0, samplers,
KHR_texture_transform, TEXCOORD_1, normal maps with scale and file tangents, occlusion, emissive
with KHR_materials_emissive_strength, unlit), cameras (`camera.from_file`, `--camera`, the
framing camera), KHR_lights_punctual, the default rig, doubleSided, and broken files. The test
files are written here (tests/gltf_builder.py); renders are tiny."""
import json
import math
import subprocess
import sys

import numpy as np
import pytest

import rasterizer as rz
from rasterizer.assets.textures import srgb_to_linear
from gltf_builder import QUAD, Gltf, ortho_camera


def _render(path, **kw):
    s = rz.load_scene(str(path), overrides=[f"render.{k}={v}" for k, v in kw.items()])
    return s, rz.render(s).color


def _unlit_quad(tmp_path, material, image=None, sampler=None, prim=None, name="q.glb"):
    g = Gltf()
    if image is not None:
        t = g.texture(g.image(image), sampler)
        material.setdefault("pbrMetallicRoughness", {}).setdefault("baseColorTexture", {})
        material["pbrMetallicRoughness"]["baseColorTexture"].setdefault("index", t)
    material.setdefault("extensions", {})["KHR_materials_unlit"] = {}
    m = g.material(**material)
    g.node(mesh=g.mesh([dict(QUAD, **(prim or {}), material=m)]))
    ortho_camera(g)
    return g.write_glb(tmp_path / name)


RED_GREEN = np.array([[[255, 0, 0], [0, 255, 0]]], np.uint8)     # left red, right green
NEAREST = {"magFilter": 9728, "minFilter": 9728, "wrapS": 33071, "wrapT": 33071}


def test_base_color_factor_times_srgb_texture(tmp_path):
    """baseColorFactor x baseColorTexture (decoded from sRGB), nearest sampler: exact texels."""
    p = _unlit_quad(tmp_path, {"pbrMetallicRoughness": {"baseColorFactor": [0.5, 1, 0.25, 1]}},
                    RED_GREEN, NEAREST)
    s, c = _render(p, width=8, height=8, color_space="linear")
    assert s.objects[0].material.shader == "color" and s.objects[0].material.gltf is not None
    assert s.objects[0].material.texture.filter == "nearest"
    assert s.objects[0].material.texture.wrap == "clamp"
    assert np.allclose(c[4, 1], [0.5, 0, 0], atol=1e-6)
    assert np.allclose(c[4, 6], [0, 1, 0], atol=1e-6)


def test_vertex_colors_times_texture_and_factor(tmp_path):
    """COLOR_0 x baseColorFactor x texel; COLOR_0 alone when there is no texture."""
    cols = [[1, 1, 1], [1, 1, 1], [0.5, 0.5, 0.5], [0.5, 0.5, 0.5]]
    p = _unlit_quad(tmp_path, {"pbrMetallicRoughness": {"baseColorFactor": [1, 0.5, 1, 1]}},
                    np.full((1, 1, 3), 255, np.uint8), NEAREST, prim={"colors": cols})
    _, c = _render(p, width=8, height=8, color_space="linear")
    bottom, top = c[7, 4], c[0, 4]        # bottom vertices colour 1, top 0.5 (interpolated)
    assert np.allclose(bottom / bottom[0], [1, 0.5, 1], atol=1e-5)
    assert top[0] < bottom[0] and np.allclose(top / top[0], [1, 0.5, 1], atol=1e-5)
    p2 = _unlit_quad(tmp_path, {"pbrMetallicRoughness": {"baseColorFactor": [0.5, 1, 1, 1]}},
                     prim={"colors": [[0.2, 0.4, 0.6]] * 4}, name="v.glb")
    _, c2 = _render(p2, width=8, height=8, color_space="linear")
    assert np.allclose(c2[4, 4], [0.1, 0.4, 0.6], atol=1e-6)


def test_texture_transform_and_texcoord1(tmp_path):
    """KHR_texture_transform (offset 0.5: the halves swap) and texCoord 1 (a mirrored UV set)."""
    tt = {"index": 0, "extensions": {"KHR_texture_transform": {"offset": [0.5, 0]}}}
    p = _unlit_quad(tmp_path, {"pbrMetallicRoughness": {"baseColorTexture": tt}}, RED_GREEN,
                    {"magFilter": 9728, "minFilter": 9728})                 # wrap: repeat
    _, c = _render(p, width=8, height=8, color_space="linear")
    assert np.allclose(c[4, 1], [0, 1, 0]) and np.allclose(c[4, 6], [1, 0, 0])
    uv1 = [[1, 1], [0, 1], [0, 0], [1, 0]]
    p = _unlit_quad(tmp_path, {"pbrMetallicRoughness": {"baseColorTexture": {"index": 0,
                                                                             "texCoord": 1}}},
                    RED_GREEN, NEAREST, prim={"uv1": uv1}, name="uv1.glb")
    _, c = _render(p, width=8, height=8, color_space="linear")
    assert np.allclose(c[4, 1], [0, 1, 0]) and np.allclose(c[4, 6], [1, 0, 0])


def test_hierarchy_and_primitives(tmp_path):
    """A parent's TRS times a child's matrix places the child's two primitives (each with its own
    material); a mesh used by two nodes is two objects."""
    g = Gltf()
    red = g.material(name="red", pbrMetallicRoughness={"baseColorFactor": [1, 0, 0, 1]})
    blue = g.material(name="blue", pbrMetallicRoughness={"baseColorFactor": [0, 0, 1, 1]})
    tri = dict(positions=[[0, 0, 0], [1, 0, 0], [0, 1, 0]], faces=[[0, 1, 2]])
    mesh = g.mesh([dict(tri, material=red),
                   dict(positions=[[0, 0, 1], [1, 0, 1], [0, 1, 1]], faces=[[0, 1, 2]],
                        material=blue)])
    child = g.node(root=False, mesh=mesh, name="child",
                   matrix=[1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 5, 1])    # translate z 5
    q = [0, 0, math.sin(math.pi / 4), math.cos(math.pi / 4)]                    # 90° about Z
    g.node(children=[child], translation=[10, 0, 0], rotation=q, scale=[2, 2, 2], name="parent")
    g.node(mesh=mesh, name="other")
    s = rz.load_scene(str(g.write_glb(tmp_path / "h.glb")))
    names = [o.name for o in s.objects]
    assert names == ["h/child.0", "h/child.1", "h/other.0", "h/other.1"]
    assert [o.material.name for o in s.objects] == ["red", "blue", "red", "blue"]
    p = np.array([1.0, 0, 0, 1])
    assert np.allclose(s.objects[0].model @ p, [10, 2, 10, 1])     # R(x) = y, x2, + (10, 0, 10)
    assert np.allclose(s.objects[2].model, np.eye(4))
    assert s.objects[0].material.shader == "pbr"
    assert np.allclose(s.objects[1].material.color, [0, 0, 1])


def test_yaml_object_takes_file_materials_or_its_own(tmp_path):
    """objects: [{mesh: x.glb}] uses the file's materials and says so in raster info; a material
    given in the scene overrides them; a file without materials keeps the normal shader."""
    g = Gltf()
    m = g.material(name="paint", pbrMetallicRoughness={"baseColorFactor": [0.8, 0.2, 0.2, 1],
                                                       "metallicFactor": 0.25,
                                                       "roughnessFactor": 0.75})
    g.node(mesh=g.mesh([dict(QUAD, material=m)]))
    g.write_glb(tmp_path / "m.glb")
    (tmp_path / "a.yaml").write_text("lights: {points: [{position: [0, 0, 5], intensity: 5}]}\n"
                                     "objects:\n  - mesh: m.glb\n")
    s = rz.load_scene(str(tmp_path / "a.yaml"))
    mat = s.objects[0].material
    assert (mat.shader, mat.metallic, mat.roughness) == ("pbr", 0.25, 0.75)
    assert not getattr(s.lights, "default_rig", False)         # the scene has a light
    out = subprocess.run([sys.executable, "-m", "cli.main", "info", str(tmp_path / "a.yaml")],
                         capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert "material paint (pbr, from the file: the object names no material)" in out.stdout
    assert "paint: pbr, base color [0.8, 0.2, 0.2], metallic 0.25, roughness 0.75" in out.stdout
    (tmp_path / "b.yaml").write_text("objects:\n  - mesh: m.glb\n    material: {color: 0.5}\n")
    s = rz.load_scene(str(tmp_path / "b.yaml"))
    assert s.objects[0].material.shader == "blinn_phong" and s.objects[0].material.gltf is None
    g = Gltf()
    g.node(mesh=g.mesh([QUAD]))
    g.write_glb(tmp_path / "plain.glb")
    (tmp_path / "c.yaml").write_text("objects:\n  - mesh: plain.glb\n")
    assert rz.load_scene(str(tmp_path / "c.yaml")).objects[0].material.shader == "normal"


def _lit_quad(tmp_path, material, images=(), lights=True, tangents=None, name="lit.glb"):
    """A pbr quad facing +Z, a directional light straight at it (irradiance pi), ambient 0,
    the orthographic camera in front: a white diffuse texel shows 0.97 (appendix B)."""
    g = Gltf()
    for img in images:
        g.texture(g.image(img), NEAREST)
    m = g.material(**material)
    g.node(mesh=g.mesh([dict(QUAD, material=m, tangents=tangents)]))
    if lights:
        li = g.light(type="directional", intensity=math.pi)
        g.node(extensions={"KHR_lights_punctual": {"light": li}}, translation=[0, 0, 3])
    ortho_camera(g)
    return g.write_glb(tmp_path / name)


def test_pbr_appendix_b_values(tmp_path):
    """Head-on, n = v = l, E = pi: dielectric roughness 1 gives (0.96 + 0.04·0.25)·base; metal
    base·D·Vis·pi with D = 1/(pi·a²), Vis = 1/4 (roughness 0.5: a = 0.25)."""
    # 9 x 9: the centre pixel sees the quad's centre, where v (towards the eye) is exactly +Z
    p = _lit_quad(tmp_path, {"pbrMetallicRoughness": {"baseColorFactor": [1, 0.5, 0.25, 1],
                                                      "metallicFactor": 0,
                                                      "roughnessFactor": 1}})
    _, c = _render(p, width=9, height=9, color_space="linear")
    assert np.allclose(c[4, 4], 0.96 * np.array([1, 0.5, 0.25]) + 0.01, atol=2e-5)
    p = _lit_quad(tmp_path, {"pbrMetallicRoughness": {"baseColorFactor": [1, 0.5, 0.25, 1],
                                                      "metallicFactor": 1,
                                                      "roughnessFactor": 0.5}}, name="m.glb")
    _, c = _render(p, width=9, height=9, color_space="linear")
    assert np.allclose(c[4, 4], np.array([1, 0.5, 0.25]) / 0.0625 * 0.25, rtol=1e-4)


def test_pbr_maps_emissive_occlusion(tmp_path):
    """metallicRoughnessTexture (B metal, G rough), occlusion (R, strength) on the ambient term
    only, emissiveFactor x emissiveTexture x KHR_materials_emissive_strength."""
    mr = np.array([[[0, 255, 0]]], np.uint8)            # metallic 0, roughness 1 (x factors)
    ao = np.array([[[128, 0, 0]]], np.uint8)
    em = np.array([[[255, 128, 0]]], np.uint8)
    mat = {"pbrMetallicRoughness": {"metallicFactor": 1, "roughnessFactor": 1,
                                    "metallicRoughnessTexture": {"index": 0}},
           "occlusionTexture": {"index": 1, "strength": 0.5},
           "emissiveTexture": {"index": 2}, "emissiveFactor": [0.5, 1, 1],
           "extensions": {"KHR_materials_emissive_strength": {"emissiveStrength": 2}}}
    p = _lit_quad(tmp_path, mat, [mr, ao, em])
    s, c = _render(p, width=8, height=8, color_space="linear")
    m = s.objects[0].material
    assert m.occlusion_strength == 0.5 and np.allclose(m.emissive, [1, 2, 2])
    emit = np.array([1, 2 * srgb_to_linear(128 / 255), 0])
    assert np.allclose(c[4, 4], 0.97 + emit, rtol=1e-4)
    s.lights.directional.clear()                 # ambient only: Ia·base·(1 + 0.5·(ao − 1))
    s.lights.ambient = np.full(3, 0.5)
    c = rz.render(s).color
    occ = 1 + 0.5 * (128 / 255 - 1)
    assert np.allclose(c[4, 4], 0.5 * occ + emit, rtol=1e-4)


def test_normal_texture_scale_and_file_tangents(tmp_path):
    """A normal map tilted towards +u: the lit value drops; scale 0 is the flat normal; the
    file's TANGENT (-u here, a mirrored frame) tilts it the other way round."""
    tilt = np.array([[[218, 128, 218]]], np.uint8)        # n ≈ (0.71, 0, 0.71) in tangent space
    light = {"pbrMetallicRoughness": {"metallicFactor": 0, "roughnessFactor": 1}}

    def value(scale, tangents=None, name="n.glb"):
        p = _lit_quad(tmp_path, dict(light, normalTexture={"index": 0, "scale": scale}), [tilt],
                      tangents=tangents, name=name)
        return _render(p, width=8, height=8, color_space="linear")[1][4, 4]
    flat = value(0.0)
    tilted = value(1.0, name="t.glb")
    assert np.allclose(flat, 0.97, rtol=1e-4) and tilted[0] < 0.8 * flat[0]
    s = rz.load_scene(str(_lit_quad(tmp_path, dict(light, normalTexture={"index": 0}), [tilt],
                                    tangents=[[-1, 0, 0, 1]] * 4, name="f.glb")))
    assert np.allclose(s.objects[0].mesh.file_tangents[:, 0], -1)
    # the light comes from +Z: tilting towards +u or -u darkens alike; aim it from +x instead
    s.lights.directional[0].direction = np.array([-1.0, 0.0, -1.0])
    s2 = rz.load_scene(str(tmp_path / "t.glb"))
    s2.lights.directional[0].direction = np.array([-1.0, 0.0, -1.0])
    a, b = rz.render(s).color[4, 4], rz.render(s2).color[4, 4]
    assert b[0] > 1.3 * a[0]                   # +u tilt faces the light, the file's -u does not


def test_cameras_from_file(tmp_path):
    """camera.from_file by name and by index, placed by the node (and the object's transform);
    --camera on the command line; unknown names and indices are errors naming the key."""
    g = Gltf()
    g.node(mesh=g.mesh([QUAD]))
    c = g.camera(type="perspective", name="persp",
                 perspective={"yfov": 0.5, "znear": 0.5, "zfar": 30, "aspectRatio": 2.0})
    g.node(camera=c, translation=[0, 0, 8])
    ortho_camera(g, name="side", z=6)
    g.write_glb(tmp_path / "c.glb")
    s = rz.load_scene(str(tmp_path / "c.glb"))             # the file's first camera
    assert s.camera.type == "perspective" and np.allclose(s.camera.eye, [0, 0, 8])
    assert math.isclose(s.camera.fov, math.degrees(0.5)) and s.render.width == 960
    (tmp_path / "s.yaml").write_text("camera: {from_file: side}\nobjects:\n  - mesh: c.glb\n"
                                     "    transform: {translate: [1, 0, 0]}\n")
    s = rz.load_scene(str(tmp_path / "s.yaml"))
    assert s.camera.type == "orthographic" and np.allclose(s.camera.eye, [1, 0, 6])
    assert s.camera.height == 2.0
    s = rz.load_scene(str(tmp_path / "s.yaml"), overrides=["camera.from_file=0"])
    assert s.camera.type == "perspective" and np.allclose(s.camera.eye, [1, 0, 8])
    with pytest.raises(rz.SceneError, match=r"camera\.from_file: no camera named 'sid'.*side"):
        rz.load_scene(str(tmp_path / "s.yaml"), overrides=["camera.from_file=sid"])
    with pytest.raises(rz.SceneError, match=r"camera index 2 out of range: .* 2 camera"):
        rz.load_scene(str(tmp_path / "s.yaml"), overrides=["camera.from_file=2"])
    out = subprocess.run([sys.executable, "-m", "cli.main", "render", str(tmp_path / "c.glb"),
                          "--camera", "side", "--width", "8", "--height", "8", "-o",
                          str(tmp_path / "side.png")], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    bad = subprocess.run([sys.executable, "-m", "cli.main", "info", str(tmp_path / "c.glb"),
                          "--camera", "7"], capture_output=True, text=True)
    assert bad.returncode == 2 and "camera index 7 out of range" in bad.stderr
    assert "Traceback" not in bad.stderr


def test_framing_camera_and_default_rig(tmp_path):
    """A file with no camera and no light: a camera framing its bounds (the whole quad in view)
    and the documented default rig (two directional lights, ambient 0.1)."""
    g = Gltf()
    m = g.material(pbrMetallicRoughness={"metallicFactor": 0})
    g.node(mesh=g.mesh([dict(QUAD, material=m)]), translation=[5, 2, -3], scale=[3, 3, 3])
    p = g.write_glb(tmp_path / "bare.glb")
    s, c = _render(p, width=32, height=24)
    assert getattr(s.lights, "default_rig", False) and len(s.lights.directional) == 2
    assert np.allclose(s.lights.ambient, 0.1)
    assert np.allclose(s.camera.target, [5, 2, -3])
    covered = (c.sum(axis=2) > 0)
    assert covered.any() and not covered[0].any() and not covered[-1].any()
    assert not covered[:, 0].any() and not covered[:, -1].any()   # framed: nothing cut off


def test_lights_punctual(tmp_path):
    """point / spot / directional lights map onto the light types in glTF's units, placed by
    their nodes: I = intensity·color (cd), E = intensity·color (lux), cone angles in degrees
    (outer capped at 89°)."""
    g = Gltf()
    g.node(mesh=g.mesh([QUAD]))
    pt = g.light(type="point", intensity=10, color=[1, 0.5, 0.25])
    sp = g.light(type="spot", intensity=4, spot={"innerConeAngle": 0.2, "outerConeAngle": 1.6})
    dr = g.light(type="directional", intensity=2)
    g.node(extensions={"KHR_lights_punctual": {"light": pt}}, translation=[1, 2, 3])
    down = [-math.sin(math.pi / 4), 0, 0, math.cos(math.pi / 4)]        # -Z turned to -Y
    g.node(extensions={"KHR_lights_punctual": {"light": sp}}, translation=[0, 4, 0],
           rotation=down)
    g.node(extensions={"KHR_lights_punctual": {"light": dr}}, rotation=down)
    s = rz.load_scene(str(g.write_glb(tmp_path / "l.glb")))
    (p,), (d,), (o,) = s.lights.points, s.lights.directional, s.lights.spots
    assert np.allclose(p.position, [1, 2, 3]) and np.allclose(p.intensity, [10, 5, 2.5])
    assert np.allclose(d.direction, [0, -1, 0], atol=1e-9) and np.allclose(d.irradiance, 2)
    assert np.allclose(o.position, [0, 4, 0]) and np.allclose(o.direction, [0, -1, 0], atol=1e-9)
    assert math.isclose(o.inner_angle, math.degrees(0.2)) and o.outer_angle == 89.0
    assert not getattr(s.lights, "default_rig", False)


def test_double_sided_culling(tmp_path):
    """doubleSided maps onto the material's double_sided (per-material culling, rendered in
    tests/test_double_sided.py); render.cull stays the scene's own."""
    for ds, cull in ((False, "none"), (True, "none")):
        g = Gltf()
        m = g.material(doubleSided=ds)
        g.node(mesh=g.mesh([dict(QUAD, material=m)]))
        s = rz.load_scene(str(g.write_glb(tmp_path / f"d{ds}.glb")))
        assert s.render.cull == cull
        assert s.objects[0].material.gltf["double_sided"] is ds
        assert s.objects[0].material.double_sided is ds


def test_alpha_mode_kept(tmp_path):
    g = Gltf()
    m = g.material(alphaMode="MASK", alphaCutoff=0.3,
                   pbrMetallicRoughness={"baseColorFactor": [1, 1, 1, 0.4]})
    g.node(mesh=g.mesh([dict(QUAD, material=m)]))
    s = rz.load_scene(str(g.write_glb(tmp_path / "a.glb")))
    gl = s.objects[0].material.gltf
    assert (gl["alpha_mode"], gl["alpha_cutoff"], gl["alpha"]) == ("MASK", 0.3, 0.4)


@pytest.mark.parametrize("case, message", [
    ("missing_buffer", r'file "gone\.bin" named by the mesh was not found'),
    ("accessor_past_view", r"accessors\[0\]: 4 x VEC3 float32 from byte 0 .* needs 48 bytes, "
                           r"its bufferView has 24"),
    ("texture_index", r"baseColorTexture\.index: textures index 3 out of range \(the file has 0 "
                      r"textures\)"),
    ("vertex_index", r"meshes\[0\]\.primitives\[0\]\.indices: vertex index 9 out of range "
                     r"\(4 vertices\)"),
    ("bad_json", r"not glTF JSON"),
])
def test_broken_files(tmp_path, case, message):
    """Each broken file: one SceneError naming the file and the JSON path; the CLI exits 2."""
    g = Gltf()
    g.node(mesh=g.mesh([QUAD]))
    path = tmp_path / "broken.gltf"
    if case == "missing_buffer":
        g.write_gltf(path, bin_name="gone.bin")
        (tmp_path / "gone.bin").unlink()
    else:
        g.write_gltf(path)
        doc = json.loads(path.read_text())
        if case == "accessor_past_view":
            doc["bufferViews"][doc["accessors"][0]["bufferView"]]["byteLength"] = 24
        elif case == "texture_index":
            doc["materials"] = [{"pbrMetallicRoughness": {"baseColorTexture": {"index": 3}}}]
            doc["meshes"][0]["primitives"][0]["material"] = 0
        elif case == "vertex_index":
            idx = doc["meshes"][0]["primitives"][0]["indices"]
            view = doc["bufferViews"][doc["accessors"][idx]["bufferView"]]
            data = bytearray((tmp_path / "broken.bin").read_bytes())
            struct_off = view["byteOffset"]
            data[struct_off:struct_off + 4] = (9).to_bytes(4, "little")
            (tmp_path / "broken.bin").write_bytes(bytes(data))
        path.write_text("{not json" if case == "bad_json" else json.dumps(doc))
    with pytest.raises(rz.SceneError, match=message) as e:
        rz.load_scene(str(path))
    assert "broken.gltf" in str(e.value)
    out = subprocess.run([sys.executable, "-m", "cli.main", "render", str(path), "-o",
                          str(tmp_path / "x.png")], capture_output=True, text=True)
    assert out.returncode == 2 and "Traceback" not in out.stderr
    assert not (tmp_path / "x.png").exists()


def test_alpha_modes_map_onto_the_transparency_keys(tmp_path):
    """alphaMode BLEND -> alpha_mode blend with baseColorFactor's alpha as opacity (composited
    over the background); MASK -> alpha_mode mask with alphaCutoff (a factor alpha under the
    cutoff leaves the quad uncovered); OPAQUE stays opaque."""
    red = {"pbrMetallicRoughness": {"baseColorFactor": [1, 0, 0, 0.25]}}
    p = _unlit_quad(tmp_path, dict(red, alphaMode="BLEND"), name="b.glb")
    s, c = _render(p, width=8, height=8, color_space="linear", background="[0,0,1]")
    m = s.objects[0].material
    assert (m.alpha_mode, m.opacity) == ("blend", 0.25)
    assert np.allclose(c[4, 4], [0.25, 0, 0.75], atol=1e-6)
    p = _unlit_quad(tmp_path, dict(red, alphaMode="MASK", alphaCutoff=0.5), name="m.glb")
    s, c = _render(p, width=8, height=8, color_space="linear", background="[0,0,1]")
    assert (s.objects[0].material.alpha_mode, s.objects[0].material.alpha_cutoff) == ("mask", 0.5)
    assert np.allclose(c[4, 4], [0, 0, 1], atol=1e-6)
    p = _unlit_quad(tmp_path, dict(red), name="o.glb")
    s, c = _render(p, width=8, height=8, color_space="linear", background="[0,0,1]")
    assert s.objects[0].material.alpha_mode == "opaque" and np.allclose(c[4, 4], [1, 0, 0])
