"""Scene loading: schema validation with exact file:line:key messages, overrides, asset search."""
import json
import os
import textwrap
from pathlib import Path

import numpy as np
import pytest
import trimesh

from rasterizer.core.errors import SceneError
from rasterizer.assets.meshes import cube
from rasterizer.scene import DEFAULT_SCENE, load_scene, model_matrix, scene_summary
from raster_helpers import gltf_one_buffer

REPO = Path(__file__).resolve().parents[1]
SCENES = REPO / "scenes"

MINI = """\
render:
  width: 64
  height: 48
objects:
  - primitive: {type: cube}
"""


UV_FIX = (': give the mesh UVs (OBJ "vt" lines, a glTF TEXCOORD_0, Mesh(uvs=...)) or a material '
          'without textures (color: an RGB)')


def write(tmp_path, text, name="scene.yaml"):
    p = tmp_path / name
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(textwrap.dedent(text))
    return p


def error_of(source, **kw):
    with pytest.raises(SceneError) as info:
        load_scene(source, **kw)
    return info.value


# ----------------------------------------------------------------------------- scenes shipped

def test_default_scene():
    s = load_scene()
    assert s.path == DEFAULT_SCENE
    r = s.render
    assert (r.width, r.height, r.samples, r.color_space) == (960, 540, 4, "srgb")
    assert s.camera.type == "perspective" and len(s.lights.points) >= 2
    names = [o.name for o in s.objects]
    assert {"ground", "sphere", "torus", "box"} <= set(names)
    ground = s.objects[names.index("ground")]
    assert ground.material.color_source == "texture" and ground.material.texture.type == "checker"
    box = s.objects[names.index("box")]
    assert box.material.texture.type == "grid"
    assert s.objects[names.index("sphere")].material.shader == "blinn_phong"
    for o in s.objects:
        assert o.source.startswith("primitive:")       # no external assets
        assert o.model.shape == (4, 4)


@pytest.mark.parametrize("name", ["normals", "checker_plane", "textured_sphere", "lights"])
def test_example_scenes_load(name):
    s = load_scene(SCENES / f"{name}.yaml")
    assert s.objects


def test_example_scene_details():
    assert {o.material.shader for o in load_scene(SCENES / "normals.yaml").objects} == {"normal"}
    cp = load_scene(SCENES / "checker_plane.yaml")
    assert cp.objects[0].material.texture.filter == "trilinear"
    L = load_scene(SCENES / "lights.yaml").lights
    lights = L.all()
    assert len(lights) >= 3 and L.points and L.spots and L.shadowed()
    assert len({tuple(getattr(p, "intensity", getattr(p, "irradiance", None)))
                for p in lights}) >= 3


@pytest.mark.parametrize("name", ["normal", "phong", "texture"])
def test_games101_scenes(assets_dir, name):
    s = load_scene(SCENES / "games101" / f"{name}.yaml", assets=[assets_dir])
    r, c = s.render, s.camera
    assert (r.width, r.height, r.samples, r.color_space) == (700, 700, 1, "linear")
    np.testing.assert_array_equal(c.eye, [0, 0, 10])
    np.testing.assert_array_equal(c.target, [0, 0, 0])
    np.testing.assert_array_equal(c.up, [0, 1, 0])
    assert (c.fov, c.near, c.far) == (45, 0.1, 50)
    (obj,) = s.objects
    assert obj.mesh.triangle_count == 5856
    a = np.radians(140)
    ry = np.array([[np.cos(a), 0, np.sin(a), 0], [0, 1, 0, 0], [-np.sin(a), 0, np.cos(a), 0], [0, 0, 0, 1]])
    np.testing.assert_allclose(obj.model, ry @ np.diag([2.5, 2.5, 2.5, 1]), atol=1e-12)
    m = obj.material
    if name == "normal":
        assert m.shader == "normal"
        return
    assert m.shader == "blinn_phong"
    np.testing.assert_allclose(m.ka, 0.005)
    np.testing.assert_allclose(m.ks, 0.7937)
    assert m.shininess == 150
    np.testing.assert_allclose(s.lights.ambient, 20)
    np.testing.assert_array_equal([p.position for p in s.lights.points], [[20, 20, 30], [-20, 20, 10]])
    np.testing.assert_array_equal([p.intensity for p in s.lights.points], [[500] * 3] * 2)
    if name == "phong":
        np.testing.assert_allclose(m.color, np.array([148, 121, 92]) / 255)
    else:
        t = m.texture
        assert (t.type, t.srgb, t.filter, t.wrap) == ("image", False, "bilinear", "clamp")
        assert t.path == assets_dir / "spot" / "spot_texture.png"


# ----------------------------------------------------------------------------- model matrix

def test_model_matrix_order():
    # R = Rz·Ry·Rx: X applied first. Rx(90): y -> z; Ry(90): z -> x.
    m = model_matrix([0, 0, 0], [90, 90, 0], 1)
    np.testing.assert_allclose(m[:3, :3] @ [0, 1, 0], [1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(m[:3, :3] @ [1, 0, 0], [0, 0, -1], atol=1e-12)
    # T·R·S: scale first, translate last
    m = model_matrix([1, 2, 3], [0, 0, 90], [2, 1, 1])
    np.testing.assert_allclose(m @ [1, 0, 0, 1], [1, 4, 3, 1], atol=1e-12)


def test_transform_from_yaml(tmp_path):
    p = write(tmp_path, """\
        objects:
          - primitive: {type: cube}
            transform: {translate: [1, 2, 3], rotate: [10, 20, 30], scale: [1, 2, 3]}
        """)
    np.testing.assert_allclose(load_scene(p).objects[0].model,
                               model_matrix([1, 2, 3], [10, 20, 30], [1, 2, 3]))


# ----------------------------------------------------------------------------- exact error messages

@pytest.mark.parametrize("text, where, message", [
    ("render:\n  width: 0\nobjects: []\n", "2: render.width", "expected an integer 1..16384, got 0"),
    ("render:\n  width: 64.5\nobjects: []\n", "2: render.width", "expected an integer 1..16384, got 64.5"),
    ("render:\n  samples: 3\nobjects: []\n", "2: render.samples",
     "expected one of 1, 4, 8, 16, 64, got 3"),
    ("render:\n  color_space: sRGB\nobjects: []\n", "2: render.color_space",
     'expected one of srgb, linear, got "sRGB" (did you mean "srgb"?)'),
    ("render:\n  background: [1, -1, 0]\nobjects: []\n", "2: render.background",
     "expected a number >= 0 or a list of 3 numbers >= 0 (RGB), got [1, -1, 0]"),
    ("camera:\n  fvo: 30\nobjects: []\n", "2: camera.fvo",
     'unknown key "fvo" (did you mean "fov"?); allowed: type, eye, target, up, fov, height, near, far, shift, aspect, from_file'),
    ("camera:\n  fov: 180\nobjects: []\n", "2: camera.fov", "expected a number > 0 and < 180, got 180"),
    ("camera:\n  near: 1\n  far: 0.5\nobjects: []\n", "3: camera.far",
     "expected far > near, got near = 1, far = 0.5"),
    ("camera:\n  eye: [0, 0, 1]\n  target: [0, 0, 1]\nobjects: []\n", "3: camera.target",
     "target equals eye [0.0, 0.0, 1.0]: no view direction"),
    ("camera:\n  eye: [0, 5, 0]\nobjects: []\n", "1: camera",
     "up is zero or parallel to the view direction (target − eye = [0.0, -5.0, 0.0])"),
    ("camera:\n  eye: [0, 0]\nobjects: []\n", "2: camera.eye", "expected 3 numbers [x, y, z], got [0, 0]"),
    ("lights:\n  points:\n    - intensity: 5\nobjects: []\n", "3: lights.points[0]",
     'missing required key "position"'),
    ("objetcs: []\n", "1: objetcs",
     'unknown key "objetcs" (did you mean "objects"?); allowed: render, camera, lights, materials, '
     'textures, objects'),
    ("objects:\n  - primitive: {type: cube}\n    material:\n      shininess: high\n",
     "4: objects[0].material.shininess", 'expected a number >= 0, got "high"'),
    ("objects:\n  - primitive: {type: cube}\n    material: {shader: phong}\n",
     "3: objects[0].material.shader",
     'expected one of normal, color, depth, blinn_phong, pbr, got "phong" (did you mean "blinn_phong"?)'),
    ("objects:\n  - primitive: {type: cube}\n    material: shiny\nmaterials:\n  shinny: {}\n",
     "3: objects[0].material", 'unknown material "shiny" (did you mean "shinny"?); defined materials: shinny'),
    ("objects:\n  - primitive: {type: sphere}\n", "2: objects[0].primitive.type",
     'expected one of uv_sphere, icosphere, plane, cube, torus, cylinder, got "sphere" '
     '(did you mean "uv_sphere"?)'),
    ("objects:\n  - primitive: {type: cube, radius: 2}\n", "2: objects[0].primitive.radius",
     'unknown key "radius"; allowed: type, size'),
    ("objects:\n  - primitive: {type: uv_sphere, segments: 2}\n", "2: objects[0].primitive.segments",
     "expected an integer 3..4096, got 2"),
    ("objects:\n  - name: a\n", "2: objects[0]",
     'object "a" needs exactly one of "mesh" (a file) or "primitive"'),
    ("objects:\n  - mesh: x.obj\n    primitive: {type: cube}\n", "3: objects[0].primitive",
     'give either "mesh" (a file) or "primitive", not both'),
    ("objects:\n  - primitive: {type: cube}\n    transform: {scale: 0}\n", "3: objects[0].transform.scale",
     "expected a number > 0, got 0"),
    ("objects:\n  - primitive: {type: cube}\n    material: {color: vertex}\n", "3: objects[0].material",
     'object "object0" uses color: vertex but primitive cube has no vertex colours'),
    ("textures:\n  t: {type: checker, file: a.png}\nobjects: []\n", "2: textures.t.file",
     'unknown key "file" ("file" is for type image, this texture is type checker); '
     'allowed: type, size, scale, colors, filter, wrap, max_anisotropy'),
    ("textures:\n  t: {type: checker, filter: bilnear}\nobjects: []\n", "2: textures.t.filter",
     'expected one of nearest, bilinear, trilinear, anisotropic, got "bilnear" (did you mean "bilinear"?)'),
    ("textures:\n  t: {type: image}\nobjects: []\n", "2: textures.t",
     'missing required key "file" for a texture of type image'),
    ("textures:\n  checker: {type: checker}\nobjects:\n  - primitive: {type: cube}\n"
     "    material: {color: chekcer}\n", "5: objects[0].material.color",
     'unknown texture "chekcer" (did you mean "checker"?); color must be an RGB list, a number, "vertex", '
     'a texture name (defined: checker) or an inline texture mapping'),
    ("render:\n  width: 16384\n  height: 16384\n  samples: 4\nobjects: []\n", "4: render.samples",
     "width*height*samples = 16384*16384*4 = 1073741824 exceeds the memory guard of 2**28 = 268435456 "
     "samples; lower the resolution or the sample count"),
    ("render:\n  width: 1\n  width: 2\nobjects: []\n", "3: render.width", 'duplicate key "width"'),
    ("objects: 5\n", "1: objects", "expected a list of objects, got a number 5"),
    ("render: {exposure: 1e3}\nobjects: []\n", "1: render.exposure",
     'expected a number >= -64 and <= 64, got 1000.0'),
    ("render: {exposure: \"1e3\"}\nobjects: []\n", "1: render.exposure",
     'expected a number >= -64 and <= 64, got "1e3" (a quoted number is text in YAML; write it without quotes)'),
])
def test_error_messages_exact(tmp_path, text, where, message):
    p = write(tmp_path, text)
    e = error_of(p)
    assert str(e) == f"{p}:{where}: {message}"
    assert e.file == str(p) and e.message == message


def test_error_fields_and_str_format():
    e = SceneError("bad", file="s.yaml", line=3, key="a.b")
    assert str(e) == "s.yaml:3: a.b: bad" and (e.file, e.line, e.key) == ("s.yaml", 3, "a.b")
    assert str(SceneError("bad", key="a")) == "a: bad"
    assert str(SceneError("bad", file="s.yaml")) == "s.yaml: bad"
    assert str(SceneError("bad")) == "bad"


def test_malformed_yaml_has_line(tmp_path):
    p = write(tmp_path, "render:\n  width: 64\n  height: [1, 2\nobjects: []\n")
    e = error_of(p)
    assert e.file == str(p) and e.line == 4 and "invalid YAML" in str(e)
    p = write(tmp_path, "render:\n  width: 64\n bad: 1\n")
    assert error_of(p).line == 3


def test_unsafe_yaml_rejected(tmp_path):
    p = write(tmp_path, "objects: !!python/object/apply:os.system ['echo hi']\n")
    e = error_of(p)
    assert e.line == 1 and "invalid YAML" in str(e)


@pytest.mark.parametrize("text, message", [
    ("", "the scene is empty"),
    ("# only a comment\n", "the scene is empty"),
    ("- a\n- b\n", "expected a mapping at the top level"),
    ("hello\n", "expected a mapping at the top level"),
    ("render: {}\n", 'missing required key "objects" (a list; may be empty)'),
])
def test_bad_top_level(tmp_path, text, message):
    p = write(tmp_path, text)
    e = error_of(p)
    assert message in str(e) and str(e).startswith(str(p))


def test_missing_scene_file(tmp_path):
    e = error_of(tmp_path / "nope.yaml")
    assert str(e) == f"{tmp_path / 'nope.yaml'}: scene file not found"


def test_empty_objects_allowed(tmp_path):
    assert load_scene(write(tmp_path, "objects: []\n")).objects == []
    assert load_scene(write(tmp_path, "objects:\n")).objects == []


def test_defaults(tmp_path):
    s = load_scene(write(tmp_path, "objects:\n  - primitive: {type: cube}\n"))
    r, c = s.render, s.camera
    assert (r.width, r.height, r.samples, r.output, r.color_space, r.exposure, r.cull, r.interpolation) == \
        (640, 480, 1, "render.png", "srgb", 0.0, "none", "perspective")
    np.testing.assert_array_equal(r.background, [0, 0, 0])
    assert (c.type, c.fov, c.height, c.near, c.far) == ("perspective", 45, 2.0, 0.1, 50)
    np.testing.assert_array_equal(c.eye, [0, 0, 10])
    assert s.objects[0].name == "object0" and s.objects[0].material.shader == "normal"
    np.testing.assert_array_equal(s.lights.ambient, [0, 0, 0])
    assert s.lights.points == []


def test_rgb_scalar_and_materials_shared(tmp_path):
    p = write(tmp_path, """\
        render: {background: 0.5}
        lights: {ambient: [1, 2, 3], points: [{position: [1, 2, 3], intensity: 7}]}
        textures:
          c: {type: checker, size: [8, 4], scale: 2, colors: [0.2, [1, 0, 0]]}
        materials:
          m: {color: c, ka: 0.1, ks: [0.1, 0.2, 0.3], shininess: 4}
        objects:
          - {name: a, primitive: {type: cube}, material: m}
          - {name: b, primitive: {type: plane}, material: m}
        """)
    s = load_scene(p)
    np.testing.assert_array_equal(s.render.background, [0.5] * 3)
    np.testing.assert_array_equal(s.lights.points[0].intensity, [7] * 3)
    a, b = s.objects
    assert a.material is b.material is s.materials["m"]
    assert a.material.shader == "blinn_phong" and a.material.texture is s.textures["c"]
    assert s.textures["c"].image().shape == (4, 8, 3)
    np.testing.assert_allclose(s.textures["c"].image()[-1, 0], [0.2, 0.2, 0.2], rtol=1e-6)


# ----------------------------------------------------------------------------- overrides

def test_overrides(tmp_path):
    p = write(tmp_path, """\
        camera: {fov: 45}
        objects:
          - primitive: {type: cube}
            material: {shader: blinn_phong, shininess: 10}
        """)
    s = load_scene(p, overrides=["camera.fov=35", "objects[0].material.shininess=2",
                                 "render.background=[1,0,0]", "render.exposure=1.5",
                                 "lights.ambient=0.25", "objects[0].transform.scale=2",
                                 "objects[1]={primitive: {type: uv_sphere}, name: extra}"])
    assert s.camera.fov == 35 and s.objects[0].material.shininess == 2
    np.testing.assert_array_equal(s.render.background, [1, 0, 0])
    assert s.render.exposure == 1.5
    np.testing.assert_array_equal(s.lights.ambient, [0.25] * 3)
    np.testing.assert_allclose(s.objects[0].model, np.diag([2, 2, 2, 1.0]))
    assert s.objects[1].name == "extra"
    assert s.data["camera"]["fov"] == 35 and s.data["objects"][0]["material"]["shininess"] == 2


@pytest.mark.parametrize("override, message", [
    ("camera.fvo=30", 'camera.fvo: unknown key "fvo" (did you mean "fov"?); allowed: type, eye, target, up, '
                      'fov, height, near, far, shift, aspect, from_file (from --set camera.fvo=30)'),
    ("render.width=0", "render.width: expected an integer 1..16384, got 0 (from --set render.width=0)"),
    ("objects[3].name=x", 'objects[3].name: bad --set override "objects[3].name=x": index [3] is out of '
                          'range (objects has 1 item; [1] appends)'),
    ("camera.fov", 'bad --set override "camera.fov": expected key.path=value (e.g. camera.fov=35)'),
    ("objects[x].name=1", 'bad --set override "objects[x].name=1": cannot parse the key path at "[x].name" '
                          '(expected e.g. objects[0].material.shininess=2)'),
    ("[0].a=1", 'bad --set override "[0].a=1": the key path must start with a key name'),
    ("render.width.x=1", 'render.width.x: bad --set override "render.width.x=1": render.width is a number, '
                         'not a mapping or list'),
    ("render[0]=1", 'render[0]: bad --set override "render[0]=1": render is a mapping, not a list, so it has '
                    'no item [0]'),
    ("camera[0]=1", "camera: expected a mapping, got a list [1] (from --set camera[0]=1)"),
    ("camera.fov=[1, 2", None),
])
def test_bad_overrides(tmp_path, override, message):
    p = write(tmp_path, MINI)
    e = error_of(p, overrides=[override])
    if message is None:
        assert "cannot parse the value" in str(e) and e.key == "camera.fov"
    else:
        assert str(e) == message


def test_override_clears_stale_lines(tmp_path):
    p = write(tmp_path, "render:\n  width: 64\nobjects: []\n")
    e = error_of(p, overrides=["render={width: -1}"])
    assert e.line is None and str(e).endswith("(from --set render={width: -1})")


def test_dict_source_and_override():
    s = load_scene({"objects": [{"primitive": {"type": "cube"}}]}, overrides=["render.width=32"])
    assert s.path is None and s.render.width == 32
    e = error_of({"render": {"width": "big"}, "objects": []})
    assert str(e) == 'render.width: expected an integer 1..16384, got "big"'
    src = {"objects": []}
    load_scene(src, overrides=["render.width=8"])
    assert src == {"objects": []}                      # the caller's dict is not modified


# ----------------------------------------------------------------------------- asset search

def obj_text():
    m = cube(1.0)
    lines = [f"v {x} {y} {z}" for x, y, z in m.positions.tolist()]
    lines += ["f " + " ".join(str(i + 1) for i in f) for f in m.faces.tolist()]
    return "\n".join(lines) + "\n"


SCENE_WITH_FILES = """\
textures:
  t: {file: tex/a.png}
objects:
  - mesh: meshes/m.obj
    material: {color: t}
"""


def make_assets(root, tris=12, uvs=True):
    (root / "meshes").mkdir(parents=True, exist_ok=True)
    (root / "tex").mkdir(parents=True, exist_ok=True)
    text = obj_text().splitlines()
    verts = [ln for ln in text if ln.startswith("v ")]
    faces = [ln for ln in text if ln.startswith("f ")][:tris]
    # UVs (one per vertex, "f a/a b/b c/c"): the scene's material samples a texture
    vts = [f"vt {i % 2} {i // 2 % 2}" for i in range(len(verts))] if uvs else []
    if uvs:
        faces = ["f " + " ".join(f"{v}/{v}" for v in ln.split()[1:]) for ln in faces]
    (root / "meshes" / "m.obj").write_text("\n".join(verts + vts + faces) + "\n")
    import imageio.v3 as iio
    iio.imwrite(root / "tex" / "a.png", np.zeros((2, 2, 3), np.uint8))


def test_asset_search_order(tmp_path, monkeypatch):
    scene_dir, a1, a2, env1, env2 = (tmp_path / n for n in ("scene", "a1", "a2", "env1", "env2"))
    p = write(scene_dir, SCENE_WITH_FILES)
    monkeypatch.setenv("RASTER_ASSETS", os.pathsep.join([str(env1), str(env2)]))
    make_assets(env2, tris=2)
    s = load_scene(p, assets=[a1, a2])
    assert s.objects[0].source == str(env2 / "meshes" / "m.obj") and s.objects[0].mesh.triangle_count == 2
    make_assets(env1, tris=3)
    assert load_scene(p, assets=[a1, a2]).objects[0].mesh.triangle_count == 3
    make_assets(a2, tris=4)                          # --assets before RASTER_ASSETS
    assert load_scene(p, assets=[a1, a2]).objects[0].mesh.triangle_count == 4
    make_assets(a1, tris=5)
    assert load_scene(p, assets=[a1, a2]).objects[0].mesh.triangle_count == 5
    make_assets(scene_dir, tris=6)                   # the scene's folder comes first
    s = load_scene(p, assets=[a1, a2])
    assert s.objects[0].mesh.triangle_count == 6
    assert s.textures["t"].path == scene_dir / "tex" / "a.png"


def test_missing_file_lists_where_it_looked(tmp_path, monkeypatch):
    p = write(tmp_path / "scene", SCENE_WITH_FILES)
    monkeypatch.setenv("RASTER_ASSETS", str(tmp_path / "env"))
    e = error_of(p, assets=[tmp_path / "extra"])
    from rasterizer.scene.asset_paths import PACKAGED_ASSETS        # searched last
    looked = ", ".join(str(d / "tex" / "a.png") for d in (tmp_path / "scene", tmp_path / "extra",
                                                          tmp_path / "env", PACKAGED_ASSETS))
    assert str(e) == (f'{p}:2: textures.t.file: texture file not found: "tex/a.png"; looked in: {looked} '
                      f'(add a folder with --assets or RASTER_ASSETS)')


def test_absolute_paths_and_mesh_cache(tmp_path, monkeypatch):
    monkeypatch.delenv("RASTER_ASSETS", raising=False)
    make_assets(tmp_path / "abs")
    mesh = tmp_path / "abs" / "meshes" / "m.obj"
    p = write(tmp_path / "s", f"objects:\n  - mesh: {mesh}\n  - mesh: {mesh}\n")
    a, b = load_scene(p).objects
    assert a.mesh is b.mesh and a.mesh.triangle_count == 12 and a.mesh.normals is not None
    e = error_of(write(tmp_path / "s", f"objects:\n  - mesh: {tmp_path / 'none.obj'}\n"))
    assert str(e).endswith(f'objects[0].mesh: mesh file not found: "{tmp_path / "none.obj"}"')


def test_bad_mesh_file_is_named(tmp_path):
    (tmp_path / "bad.obj").write_text("v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n")
    p = write(tmp_path, "objects:\n  - name: x\n    mesh: bad.obj\n")
    e = error_of(p)
    assert str(e) == (f'{p}:3: objects[0].mesh: cannot use mesh "{tmp_path / "bad.obj"}": '
                      f'1 vertex position(s) are NaN or infinite (first: vertex 1)')


def test_vertex_colors(tmp_path):
    tm = trimesh.Trimesh(cube(1.0).positions, cube(1.0).faces, process=False)
    tm.export(tmp_path / "plain.ply")
    tm.visual.vertex_colors = np.tile([255, 0, 0, 255], (24, 1)).astype(np.uint8)
    tm.export(tmp_path / "col.ply")
    ok = load_scene(write(tmp_path, "objects:\n  - mesh: col.ply\n    material: {color: vertex}\n"))
    assert ok.objects[0].material.color_source == "vertex" and ok.objects[0].mesh.colors is not None
    p = write(tmp_path, "objects:\n  - name: box\n    mesh: plain.ply\n    material: {color: vertex}\n")
    e = error_of(p)
    assert str(e) == (f'{p}:4: objects[0].material: object "box" uses color: vertex but its mesh '
                      f'"{tmp_path / "plain.ply"}" has no vertex colours')


def test_validation_happens_before_mesh_loading(tmp_path, monkeypatch):
    import rasterizer.assets.mesh_files
    calls = []
    monkeypatch.setattr(rasterizer.assets.mesh_files, "load_mesh", lambda *a, **k: calls.append(a))
    make_assets(tmp_path)
    p = write(tmp_path, "objects:\n  - mesh: meshes/m.obj\n  - primitive: {type: cube, size: -1}\n")
    error_of(p)
    assert calls == []


# ----------------------------------------------------------------------------- summary

def test_scene_summary():
    s = load_scene()
    info = scene_summary(s)
    json.dumps(info)                                    # plain data only
    assert info["render"]["width"] == 960 and info["lights"]["count"] == len(s.lights.points)
    assert info["totals"]["objects"] == len(s.objects)
    assert info["totals"]["triangles"] == sum(o.mesh.triangle_count for o in s.objects)
    assert info["totals"]["vertices"] == sum(o.mesh.vertex_count for o in s.objects)
    first = info["objects"][0]
    assert set(first) >= {"name", "source", "vertices", "triangles", "attributes", "material", "shader"}
    assert first["attributes"] == ["normals", "uvs"]
    assert {t["name"] for t in info["textures"]} >= {"ground_checker", "box_grid"}
    assert {m["name"] for m in info["materials"]} >= {"red_plastic", "ground"}


def test_summary_spot(assets_dir):
    s = load_scene(SCENES / "games101" / "texture.yaml", assets=[assets_dir])
    info = scene_summary(s)
    assert info["totals"] == {"objects": 1, "meshes": 1, "vertices": 3225, "triangles": 5856}
    assert info["objects"][0]["attributes"] == ["normals", "uvs"]
    assert info["textures"][0]["file"].endswith("spot_texture.png")


# ----------------------------------------------------------------------------- surface detail maps

from rasterizer.scene import Bump, Displacement, NormalMap  # noqa: E402
from rasterizer.assets.textures import bricks_normal, luminance, waves  # noqa: E402

DETAIL = """\
textures:
  bricks_n: {type: bricks_normal, size: 16, scale: 2, mortar: 0.2}
  hmap: {type: noise, size: 8}
  ridges: {type: waves, size: [8, 4], scale: 2, axis: v}
materials:
  m:
    normal_map: {texture: bricks_n, space: object, strength: 0.5, flip_green: true}
    bump: {texture: hmap, kh: 0.3, kn: 0.2}
    displacement: {texture: ridges, scale: -0.1, midlevel: 0.5, mode: geometry, subdivisions: 5,
                   budget_px: 2}
    tangent_frame: per_vertex
objects:
  - primitive: {type: cube}
    material: m
"""


def test_detail_maps_parsed(tmp_path):
    s = load_scene(write(tmp_path, DETAIL))
    m = s.materials["m"]
    assert s.objects[0].material is m
    assert isinstance(m.normal_map, NormalMap) and isinstance(m.bump, Bump)
    assert isinstance(m.displacement, Displacement)
    n, b, d = m.normal_map, m.bump, m.displacement
    assert (n.texture, n.space, n.strength, n.flip_green) == (s.textures["bricks_n"], "object", 0.5, True)
    assert (b.texture, b.kh, b.kn, b.height_scale) == (s.textures["hmap"], 0.3, 0.2, None)
    assert (d.texture, d.scale, d.midlevel, d.mode, d.subdivisions, d.budget_px) == \
        (s.textures["ridges"], -0.1, 0.5, "geometry", 5, 2.0)
    assert isinstance(d.subdivisions, int) and isinstance(d.budget_px, float)
    assert m.tangent_frame == "per_vertex" and m.map_features() == ["normal_map", "bump", "displacement"]
    assert s.textures["bricks_n"].params == {"size": 16, "scale": 2.0, "mortar": 0.2}
    assert s.textures["ridges"].params == {"size": [8, 4], "scale": 2.0, "axis": "v"}
    assert s.textures["bricks_n"].image().shape == (16, 16, 3)
    assert s.textures["ridges"].image().shape == (4, 8, 1)


def test_detail_map_defaults(tmp_path):
    s = load_scene(write(tmp_path, """\
        textures:
          h: {type: noise}
          w: {type: waves}
          b: {type: bricks_normal}
        materials:
          plain: {}
          m:
            normal_map: {texture: b}
            bump: {texture: h}
            displacement: {texture: h}
          nulls: {normal_map: null, bump: null, displacement: null}
        objects: []
        """))
    plain, m, off = (s.materials[k] for k in ("plain", "m", "nulls"))
    for x in (plain, off):
        assert (x.normal_map, x.bump, x.displacement, x.tangent_frame) == (None, None, None, "per_pixel")
        assert x.map_features() == []
    n, b, d = m.normal_map, m.bump, m.displacement
    assert (n.space, n.strength, n.flip_green) == ("tangent", 1.0, False)
    assert (b.kh, b.kn, b.height_scale) == (0.2, 44.17, None)
    assert (d.scale, d.midlevel, d.mode, d.subdivisions, d.budget_px) == (0.05, 0.0, "geometry", 3, None)
    assert m.tangent_frame == "per_pixel"
    assert s.textures["w"].params == {"size": 512, "scale": 8.0, "axis": "u"}
    assert s.textures["b"].params == {"size": 512, "scale": 4.0, "mortar": 0.08}   # every parameter
    assert all(not t.srgb for t in s.textures.values())


def test_bump_height_scale_and_inline_textures(tmp_path):
    s = load_scene(write(tmp_path, """\
        objects:
          - primitive: {type: uv_sphere}
            material:
              bump: {texture: {type: waves, size: 4}, height_scale: 0.02}
              normal_map: {texture: {type: bricks_normal, size: 4}}
        """))
    m = s.objects[0].material
    assert m.bump.height_scale == 0.02 and (m.bump.kh, m.bump.kn) == (0.2, 44.17)
    assert m.bump.texture.name == "objects[0].material.bump.texture" and m.bump.texture.type == "waves"
    assert m.normal_map.texture.type == "bricks_normal" and not m.normal_map.texture.srgb


def test_render_new_settings(tmp_path):
    r = load_scene(write(tmp_path, "objects: []\n")).render
    assert (r.coverage, r.tile_size, r.threads) == ("fixed8", 64, None)
    r = load_scene(write(tmp_path, "render: {coverage: float, tile_size: 128, threads: 3}\nobjects: []\n")).render
    assert (r.coverage, r.tile_size, r.threads) == ("float", 128, 3)
    assert isinstance(r.tile_size, int)
    r = load_scene(write(tmp_path, "render: {coverage: fixed4, tile_size: 8.0, threads: null}\nobjects: []\n")).render
    assert (r.coverage, r.tile_size, r.threads) == ("fixed4", 8, None) and type(r.tile_size) is int


NM = "textures:\n  b: {type: bricks_normal}\n  h: {type: noise}\nobjects:\n  - primitive: {type: cube}\n" \
     "    material:\n"


@pytest.mark.parametrize("text, where, message", [
    ("render:\n  coverage: fixed16\nobjects: []\n", "2: render.coverage",
     'expected one of fixed8, fixed4, float, got "fixed16" (did you mean "fixed8"?)'),
    ("render:\n  tile_size: 48\nobjects: []\n", "2: render.tile_size",
     "expected one of 8, 16, 32, 64, 128, got 48"),
    ("render:\n  tile_size: true\nobjects: []\n", "2: render.tile_size",
     "expected one of 8, 16, 32, 64, 128, got true"),
    ("render:\n  threads: 0\nobjects: []\n", "2: render.threads",
     "expected an integer >= 1 or null (all cores), got 0"),
    ("render:\n  threads: all\nobjects: []\n", "2: render.threads",
     'expected an integer >= 1 or null (all cores), got "all"'),
    ("render:\n  tile: 32\nobjects: []\n", "2: render.tile",
     'unknown key "tile" (did you mean "tile_size"?); allowed: width, height, samples, background, output, '
     'color_space, exposure, cull, interpolation, coverage, precision, shading, tile_size, threads, '
     'memory_limit, transparency, k_buffer'),
    (NM + "      normal_maps: {texture: b}\n", "7: objects[0].material.normal_maps",
     'unknown key "normal_maps" (did you mean "normal_map"?); allowed: shader, color, ka, ks, shininess, '
     'normal_map, bump, displacement, tangent_frame, alpha_mode, opacity, alpha_cutoff, cast_shadows, double_sided, metallic, roughness, emissive'),
    (NM + "      normal_map: b\n", "7: objects[0].material.normal_map",
     'expected a mapping for a normal map like {texture: b}, got a string "b"'),
    (NM + "      normal_map: {space: tangent}\n", "7: objects[0].material.normal_map",
     'missing required key "texture" for a normal map'),
    (NM + "      normal_map: {texture: c}\n", "7: objects[0].material.normal_map.texture",
     'unknown texture "c"; expected a texture name (defined: b, h) or an inline texture mapping'),
    (NM + "      normal_map: {texture: bb}\n", "7: objects[0].material.normal_map.texture",
     'unknown texture "bb" (did you mean "b"?); expected a texture name (defined: b, h) or an inline '
     'texture mapping'),
    (NM + "      normal_map: {texture: 3}\n", "7: objects[0].material.normal_map.texture",
     "expected a texture name or an inline texture mapping, got a number 3"),
    (NM + "      normal_map: {texture: b, space: world}\n", "7: objects[0].material.normal_map.space",
     'expected one of tangent, object, got "world"'),
    (NM + "      normal_map: {texture: b, strength: -1}\n", "7: objects[0].material.normal_map.strength",
     "expected a number >= 0, got -1"),
    (NM + "      normal_map: {texture: b, flip_green: 1}\n", "7: objects[0].material.normal_map.flip_green",
     "expected true or false, got 1"),
    (NM + "      normal_map: {texture: b, flip_gren: true}\n", "7: objects[0].material.normal_map.flip_gren",
     'unknown key "flip_gren" (did you mean "flip_green"?); allowed: texture, space, strength, flip_green'),
    (NM + "      bump: {texture: h, kh: 0.2, height_scale: 0.1}\n", "7: objects[0].material.bump.height_scale",
     "height_scale and kh are mutually exclusive: give either height_scale (world units per unit of height) "
     "or the course parameters kh, kn"),
    (NM + "      bump: {texture: h, kh: 0.2, kn: 1, height_scale: 0.1}\n",
     "7: objects[0].material.bump.height_scale",
     "height_scale and kh/kn are mutually exclusive: give either height_scale (world units per unit of "
     "height) or the course parameters kh, kn"),
    (NM + "      bump: {texture: h, kn: x}\n", "7: objects[0].material.bump.kn", 'expected a number, got "x"'),
    (NM + "      bump: {texture: h, height: 1}\n", "7: objects[0].material.bump.height",
     'unknown key "height" (did you mean "height_scale"?); allowed: texture, kh, kn, height_scale'),
    (NM + "      bump: {}\n", "7: objects[0].material.bump", 'missing required key "texture" for bump mapping'),
    (NM + "      displacement: {texture: h, mode: vertex}\n", "7: objects[0].material.displacement.mode",
     'expected one of geometry, shading, got "vertex"'),
    (NM + "      displacement: {texture: h, subdivisions: 8}\n",
     "7: objects[0].material.displacement.subdivisions", "expected an integer 0..7, got 8"),
    (NM + "      displacement: {texture: h, budget_px: 0}\n", "7: objects[0].material.displacement.budget_px",
     "expected a number > 0 (pixels) or null (uniform subdivision), got 0"),
    (NM + "      displacement: {texture: h, scale: .inf}\n", "7: objects[0].material.displacement.scale",
     "expected a number, got Infinity"),
    (NM + "      displacement: {texture: h, midlevel: [0]}\n", "7: objects[0].material.displacement.midlevel",
     "expected a number, got [0]"),
    (NM + "      displacement: [h]\n", "7: objects[0].material.displacement",
     'expected a mapping for displacement, got a list ["h"]'),
    (NM + "      tangent_frame: per-pixel\n", "7: objects[0].material.tangent_frame",
     'expected one of per_pixel, per_vertex, got "per-pixel" (did you mean "per_pixel"?)'),
    ("textures:\n  w: {type: waves, axis: x}\nobjects: []\n", "2: textures.w.axis", 'expected one of u, v, got "x"'),
    ("textures:\n  b: {type: bricks_normal, mortar: 0.5}\nobjects: []\n", "2: textures.b.mortar",
     "expected a number > 0 and < 0.5, got 0.5"),
    ("textures:\n  b: {type: bricks_normal, colors: [0, 1]}\nobjects: []\n", "2: textures.b.colors",
     'unknown key "colors" ("colors" is for type checker / grid / noise / leaf, this texture is type bricks_normal); '
     'allowed: type, size, scale, mortar, filter, wrap, max_anisotropy'),
    ("textures:\n  c: {type: checker, axis: u}\nobjects: []\n", "2: textures.c.axis",
     'unknown key "axis" ("axis" is for type waves, this texture is type checker); '
     'allowed: type, size, scale, colors, filter, wrap, max_anisotropy'),
    ("textures:\n  c: {type: wave}\nobjects: []\n", "2: textures.c.type",
     'expected one of image, checker, grid, noise, bricks_normal, waves, leaf, got "wave" (did you mean "waves"?)'),
])
def test_detail_error_messages_exact(tmp_path, text, where, message):
    p = write(tmp_path, text)
    e = error_of(p)
    assert str(e) == f"{p}:{where}: {message}"


IMG_SCENE = """\
textures:
  t: {file: tex/a.png%s}
materials:
  colour: {color: t}
  mapped: {bump: {texture: t}}
objects:
  - primitive: {type: cube}
    material: %s
"""


def test_height_map_srgb_explicit_true_is_an_error(tmp_path):
    make_assets(tmp_path)
    p = write(tmp_path, IMG_SCENE % (", srgb: true", "mapped"))
    e = error_of(p)
    assert str(e) == (f'{p}:2: textures.t.srgb: texture "t" is used as a height map by '
                      f'materials.mapped.bump.texture; normal/height maps are linear data; set srgb: false')
    p = write(tmp_path, "objects:\n  - primitive: {type: cube}\n    material:\n      normal_map:\n"
                        "        texture: {file: tex/a.png, srgb: true}\n")
    assert str(error_of(p)) == (f"{p}:5: objects[0].material.normal_map.texture.srgb: this inline texture "
                                f"is used as a normal map; normal/height maps are linear data; set srgb: false")
    e = error_of(write(tmp_path, IMG_SCENE % ("", "mapped")), overrides=["textures.t.srgb=true"])
    assert str(e).endswith("set srgb: false (from --set textures.t.srgb=true)")


def test_height_map_srgb_default_becomes_linear(tmp_path):
    make_assets(tmp_path)
    # also used as a colour (by material "colour"): the map gets a separate linear object and the
    # colour texture stays sRGB
    s = load_scene(write(tmp_path, IMG_SCENE % ("", "mapped")))
    t, bt = s.textures["t"], s.materials["mapped"].bump.texture
    assert t.srgb and s.materials["colour"].texture is t
    assert bt is not t and not bt.srgb and bt.path == t.path and bt.name == "t (linear)"
    assert (bt.filter, bt.wrap) == (t.filter, t.wrap)
    # used only as a map: the named texture itself becomes linear
    text = IMG_SCENE.replace("  colour: {color: t}\n", "") % ("", "mapped")
    s = load_scene(write(tmp_path, text))
    assert s.materials["mapped"].bump.texture is s.textures["t"] and not s.textures["t"].srgb
    # several map uses of a colour texture share one linear copy; explicit srgb: false is kept
    s = load_scene(write(tmp_path, IMG_SCENE.replace("mapped: {bump: {texture: t}}",
                                                     "mapped: {bump: {texture: t}, displacement: {texture: t}}")
                         % ("", "mapped")))
    m = s.materials["mapped"]
    assert m.bump.texture is m.displacement.texture and not m.bump.texture.srgb
    s = load_scene(write(tmp_path, IMG_SCENE % (", srgb: false", "colour")))
    assert s.materials["mapped"].bump.texture is s.textures["t"] is s.materials["colour"].texture
    # an inline image map defaults to linear too
    s = load_scene(write(tmp_path, "objects:\n  - primitive: {type: cube}\n    material:\n"
                                   "      displacement: {texture: {file: tex/a.png}}\n"))
    assert not s.objects[0].material.displacement.texture.srgb


def test_colour_use_by_inline_object_material_counts(tmp_path):
    make_assets(tmp_path)
    s = load_scene(write(tmp_path, """\
        textures:
          t: {file: tex/a.png}
        materials:
          mapped: {normal_map: {texture: t}}
        objects:
          - {primitive: {type: cube}, material: mapped}
          - {primitive: {type: cube}, material: {color: t}}
        """))
    assert s.textures["t"].srgb and s.objects[1].material.texture is s.textures["t"]
    assert not s.objects[0].material.normal_map.texture.srgb


def test_detail_overrides(tmp_path):
    p = write(tmp_path, DETAIL)
    s = load_scene(p, overrides=["materials.m.normal_map.strength=2", "materials.m.bump.kn=0.5",
                                 "materials.m.displacement.mode=geometry",
                                 "materials.m.displacement.budget_px=null",
                                 "materials.m.tangent_frame=per_pixel", "render.coverage=float",
                                 "render.tile_size=16", "render.threads=2",
                                 "textures.bricks_n.mortar=0.05"])
    m = s.materials["m"]
    assert (m.normal_map.strength, m.bump.kn, m.displacement.mode, m.displacement.budget_px) == \
        (2.0, 0.5, "geometry", None)
    assert m.tangent_frame == "per_pixel" and s.textures["bricks_n"].params["mortar"] == 0.05
    assert (s.render.coverage, s.render.tile_size, s.render.threads) == ("float", 16, 2)
    s = load_scene(p, overrides=["materials.m.bump={texture: hmap, height_scale: 0.01}",
                                 "materials.m.normal_map=null", "render.threads=null"])
    m = s.materials["m"]
    assert m.bump.height_scale == 0.01 and m.normal_map is None and s.render.threads is None
    s = load_scene(write(tmp_path, MINI, "mini.yaml"),
                   overrides=["objects[0].material.displacement.texture={type: waves}"])
    assert s.objects[0].material.displacement.texture.type == "waves"
    e = error_of(p, overrides=["materials.m.bump.height_scale=0.1"])
    assert str(e) == ("materials.m.bump.height_scale: height_scale and kh/kn are mutually exclusive: give "
                      "either height_scale (world units per unit of height) or the course parameters kh, kn "
                      "(from --set materials.m.bump.height_scale=0.1)")
    e = error_of(p, overrides=["materials.m.displacement.subdivisions=9"])
    assert str(e) == ("materials.m.displacement.subdivisions: expected an integer 0..7, got 9 "
                      "(from --set materials.m.displacement.subdivisions=9)")


def test_detail_maps_need_uvs(tmp_path):
    make_assets(tmp_path, uvs=False)                    # meshes/m.obj has no vt lines
    p = write(tmp_path, """\
        textures:
          h: {type: noise}
        materials:
          rough: {bump: {texture: h}, displacement: {texture: h}}
        objects:
          - name: box
            mesh: meshes/m.obj
            material: rough
        """)
    e = error_of(p)
    assert str(e) == (f'{p}:8: objects[0].material: object "box" uses bump, displacement (material "rough"), '
                      f'which need UVs, but its mesh "{tmp_path / "meshes" / "m.obj"}" has none'
                      + UV_FIX)
    p = write(tmp_path, "objects:\n  - name: box\n    mesh: meshes/m.obj\n"
                        "    material: {normal_map: {texture: {type: bricks_normal}}}\n")
    assert str(error_of(p)).endswith('objects[0].material: object "box" uses normal_map (material '
                                     '"box.material"), which needs UVs, but its mesh '
                                     f'"{tmp_path / "meshes" / "m.obj"}" has none' + UV_FIX)
    assert load_scene(write(tmp_path, "objects:\n  - mesh: meshes/m.obj\n    material: {shader: blinn_phong}\n"))


def test_detail_summary(tmp_path):
    make_assets(tmp_path)
    s = load_scene(write(tmp_path, DETAIL.replace("  hmap: {type: noise, size: 8}\n",
                                                  "  hmap: {file: tex/a.png}\n")
                         + "  - primitive: {type: cube}\n    material: {color: hmap}\n"))
    info = scene_summary(s)
    json.dumps(info)
    assert {k: info["render"][k] for k in ("coverage", "tile_size", "threads")} == \
        {"coverage": "fixed8", "tile_size": 64, "threads": None}
    m = next(x for x in info["materials"] if x["name"] == "m")
    assert m["normal_map"] == {"texture": "bricks_n", "space": "object", "strength": 0.5, "flip_green": True}
    assert m["bump"] == {"texture": "hmap (linear)", "kh": 0.3, "kn": 0.2}
    assert m["displacement"] == {"texture": "ridges", "scale": -0.1, "midlevel": 0.5, "mode": "geometry",
                                 "subdivisions": 5, "budget_px": 2.0}
    assert m["tangent_frame"] == "per_vertex"
    tex = {t["name"]: t for t in info["textures"]}
    assert tex["hmap"]["srgb"] is True and tex["hmap (linear)"]["srgb"] is False
    plain = next(x for x in info["materials"] if x["name"] != "m")
    assert not {"normal_map", "bump", "displacement", "tangent_frame"} & set(plain)
    s = load_scene(write(tmp_path, "objects:\n  - primitive: {type: cube}\n    material:\n"
                                   "      bump: {texture: {type: waves}, height_scale: 0.5}\n"))
    info = scene_summary(s)
    assert info["materials"][0]["bump"] == {"texture": "objects[0].material.bump.texture", "height_scale": 0.5}
    assert info["textures"][0]["type"] == "waves"


@pytest.mark.parametrize("name", ["normal_map", "bump", "displacement"])
def test_detail_example_scenes(name):
    s = load_scene(SCENES / f"{name}.yaml")
    mats = [o.material for o in s.objects]
    assert all(name in m.map_features() for m in mats)
    assert all(o.source.startswith("primitive:") for o in s.objects)
    if name == "normal_map":
        assert {o.source for o in s.objects} == {"primitive:plane", "primitive:uv_sphere"}
        assert mats[0].normal_map.texture.type == "bricks_normal" and mats[0].shader == "blinn_phong"
        assert len(s.lights.points) == 2
    elif name == "bump":
        assert mats[0].bump.texture.type == "noise"
    else:
        d = mats[0].displacement
        assert (d.mode, d.subdivisions) == ("geometry", 4)


@pytest.mark.parametrize("name", ["bump", "displacement"])
def test_games101_detail_scenes(assets_dir, name):
    s = load_scene(SCENES / "games101" / f"{name}.yaml", assets=[assets_dir])
    ref = load_scene(SCENES / "games101" / "phong.yaml", assets=[assets_dir])
    (obj,), (robj,) = s.objects, ref.objects
    np.testing.assert_array_equal(obj.model, robj.model)
    assert obj.mesh.triangle_count == 5856 and obj.mesh.uvs is not None
    m, r = obj.material, robj.material
    assert scene_summary(s)["render"] == scene_summary(ref)["render"]
    if name == "displacement":              # displacement_fragment_shader: the course's Blinn-Phong
        for k in ("ka", "ks", "color"):
            np.testing.assert_array_equal(getattr(m, k), getattr(r, k))
        assert (m.shader, m.shininess, m.color_source) == ("blinn_phong", 150, "constant")
        np.testing.assert_array_equal(s.lights.ambient, ref.lights.ambient)
    else:                                   # bump_fragment_shader returns the bumped normal
        assert m.shader == "normal"
    part = getattr(m, name)
    assert part.texture.path == assets_dir / "spot" / "hmap.jpg" and part.texture.srgb is False
    if name == "bump":
        assert (m.bump.kh, m.bump.kn) == (0.2, 35.5) and m.bump.height_scale is None
    else:
        assert (part.mode, part.subdivisions, part.midlevel) == ("geometry", 3, 0.0)
        assert 0 < part.scale <= 0.1


# ----------------------------------------------------------------------------- procedural maps

def test_bricks_normal_generator():
    n = bricks_normal(64, 2, 0.2)
    assert n.shape == (64, 64, 3) and n.dtype == np.float32
    dec = n.astype(np.float64) * 2 - 1
    np.testing.assert_allclose(np.linalg.norm(dec, axis=2), 1, atol=1e-6)
    assert (dec[:, :, 2] > 0).all()                        # never leans past the horizon
    # rows are 16 texels tall: the top two rows are mortar (flat), then a bevel facing up (+v = green)
    col = dec[:6, 5]
    np.testing.assert_allclose(col[:2], [[0, 0, 1]] * 2, atol=1e-6)
    np.testing.assert_allclose(col[2], [0, np.sqrt(0.5), np.sqrt(0.5)], atol=1e-6)
    # along a row: a right-hand bevel (+x) before the vertical joint, a left-hand one (−x) after it
    row = dec[8, :, 0]
    assert row.max() > 0.7 and row.min() < -0.7
    assert np.argmax(row > 0.7) < np.argmax(row < -0.7)
    big = bricks_normal(64, 2, 0.1)
    np.testing.assert_allclose(big[:, :32], big[:, 32:])  # integer scale: periodic in u (tiles)
    with pytest.raises(ValueError):
        bricks_normal(8, 2, 0)


def test_waves_and_luminance():
    h = waves([8, 4], scale=1, axis="u")
    assert h.shape == (4, 8, 1) and h.dtype == np.float32
    u = (np.arange(8) + 0.5) / 8
    np.testing.assert_allclose(h[2, :, 0], 0.5 + 0.5 * np.sin(2 * np.pi * u), atol=1e-6)
    hv = waves([2, 4], scale=1, axis="v")
    v = 1 - (np.arange(4) + 0.5) / 4
    np.testing.assert_allclose(hv[:, 1, 0], 0.5 + 0.5 * np.sin(2 * np.pi * v), atol=1e-6)
    with pytest.raises(ValueError):
        waves(4, 1, "w")
    assert luminance(h).shape == (4, 8) and np.array_equal(luminance(h), h[:, :, 0])
    rgb = np.zeros((1, 3, 3), np.float32)
    rgb[0, 0, 0] = rgb[0, 1, 1] = rgb[0, 2, 2] = 1
    np.testing.assert_allclose(luminance(rgb)[0], [0.2126, 0.7152, 0.0722], rtol=1e-6)
    np.testing.assert_allclose(luminance(np.ones((2, 2, 4))), 1, rtol=1e-6)


def test_bump_with_shading_displacement_is_rejected():
    with pytest.raises(SceneError, match="cannot be combined with bump"):
        load_scene({"objects": [{"primitive": {"type": "uv_sphere"}, "material": {
            "bump": {"texture": {"type": "noise"}},
            "displacement": {"texture": {"type": "noise"}, "mode": "shading"}}}]})


# ----------------------------------------------------------------------------- [len], numbers

def test_set_len_appends(tmp_path):
    p = write(tmp_path, MINI)
    s = load_scene(p, overrides=["objects[len]={primitive: {type: uv_sphere}, name: ball}",
                                 "objects[len]={primitive: {type: cube}}", "lights.points[len]={position: [1, 2, 3]}"])
    assert [o.name for o in s.objects] == ["object0", "ball", "object2"]
    assert len(s.lights.points) == 1
    e = error_of(p, overrides=["render[len]=1"])
    assert str(e) == ('render[len]: bad --set override "render[len]=1": render is a mapping, not a list, '
                      'so it has no item [len]')
    e = error_of(p, overrides=["objects[len].name=x"])
    assert str(e) == ('objects[1]: object "x" needs exactly one of "mesh" (a file) or "primitive" '
                      '(from --set objects[len].name=x)')


@pytest.mark.parametrize("text, check", [
    ("render: {samples: 4.0, width: 64.0, tile_size: 16.0}",
     lambda s: (s.render.samples, s.render.width, s.render.tile_size) == (4, 64, 16)
     and all(type(x) is int for x in (s.render.samples, s.render.width, s.render.tile_size))),
    ("textures: {n: {type: noise, seed: 3.0, octaves: 2.0, size: [8.0, 4]}}",
     lambda s: s.textures["n"].params["seed"] == 3 and type(s.textures["n"].params["octaves"]) is int
     and s.textures["n"].params["size"] == [8, 4]),
])
def test_integral_floats_are_integers_everywhere(tmp_path, text, check):
    assert check(load_scene(write(tmp_path, text + "\nobjects: []\n")))


BIG = "9" * 400


@pytest.mark.parametrize("text, where, message", [
    (f"camera: {{fov: {BIG}}}", "camera.fov", "expected a number > 0 and < 180, got <an integer of 401 digits>"),
    (f"camera: {{eye: [0, 0, {BIG}]}}", "camera.eye", "expected 3 numbers [x, y, z], got [0, 0, <an integer"),
    (f"lights: {{points: [{{position: [0, 0, 1], intensity: {BIG}}}]}}", "lights.points[0].intensity",
     "expected a number >= 0 or a list of 3 numbers >= 0 (RGB), got <an integer of 401 digits>"),
    (f"render: {{width: {BIG}}}", "render.width", "expected an integer 1..16384, got <an integer"),
    (f"render: {{samples: {BIG}}}", "render.samples", "expected one of 1, 4, 8, 16, 64, got <an integer"),
    (f"textures: {{t: {{type: checker, scale: {BIG}}}}}", "textures.t.scale", "expected a number > 0"),
    (f"textures: {{t: {{type: noise, seed: {BIG}}}}}", "textures.t.seed", "expected an integer 0..4294967295"),
    ("render: {exposure: .nan}", "render.exposure", "got NaN"),
    ("render: {samples: .inf}", "render.samples", "got Infinity"),
    ("render: {width: 1e400}", "render.width", 'got Infinity'),
])
def test_huge_and_non_finite_numbers_are_rejected_with_the_key(tmp_path, text, where, message):
    e = error_of(write(tmp_path, text + "\nobjects: []\n"))
    assert e.key == where and message in e.message, str(e)


def test_huge_values_in_primitives_and_transforms(tmp_path):
    e = error_of(write(tmp_path, f"objects:\n  - primitive: {{type: uv_sphere, radius: {BIG}}}\n"))
    assert e.key == "objects[0].primitive.radius" and "an integer of 401 digits" in e.message
    e = error_of(write(tmp_path, f"objects:\n  - primitive: {{type: cube}}\n    transform: {{scale: [1, 1, {BIG}]}}\n"))
    assert e.key == "objects[0].transform.scale"


# ----------------------------------------------------------------------------- hostile YAML

def bomb(levels=9, fan=9):
    lines = ['a0: &a0 ["x", "x", "x", "x", "x", "x", "x", "x", "x"]']
    for i in range(1, levels + 1):
        lines.append(f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * fan) + "]")
    return "\n".join(lines) + "\nobjects: []\n"


def test_alias_bomb_fails_fast(tmp_path):
    import time
    t = time.perf_counter()
    e = error_of(write(tmp_path, bomb()))
    assert time.perf_counter() - t < 2
    assert "expands to more than 200000 values" in e.message and e.line is not None


def test_alias_caps(tmp_path):
    from rasterizer.core.limits import MAX_YAML_ALIASES
    many = "base: &b 1\nlist: [" + ", ".join(["*b"] * (MAX_YAML_ALIASES + 1)) + "]\nobjects: []\n"
    assert f"more than {MAX_YAML_ALIASES} aliases" in error_of(write(tmp_path, many)).message
    assert "nesting deeper than 64" in error_of(write(tmp_path, "objects: " + "[" * 200000 + "]" * 200000)).message
    assert "recursive alias" in error_of(write(tmp_path, "a: &a [*a]\nobjects: []\n")).message
    assert "more than 4300 digits" in error_of(write(tmp_path, f"x: {'9' * 5000}\nobjects: []\n")).message


def test_aliases_and_merges_still_work_and_errors_point_at_the_alias(tmp_path):
    p = write(tmp_path, """\
        materials:
          base: &base {shader: blinn_phong, shininess: 10}
          shiny: {<<: *base, shininess: 80}
          copy: *base
        objects:
          - {primitive: {type: cube}, material: shiny}
        """)
    s = load_scene(p)
    assert s.materials["shiny"].shininess == 80 and s.materials["copy"].shininess == 10
    p = write(tmp_path, "materials:\n  ok: &m {shader: blinn_phong}\nobjects: []\nrender: *m\n")
    e = error_of(p)            # the alias' own keys have no lines: its key's line is used
    assert (e.key, e.line) == ("render.shader", 4) and 'unknown key "shader"' in e.message


def test_scene_file_limits_checked_before_reading(tmp_path):
    from rasterizer.core.limits import MAX_SCENE_BYTES
    big = tmp_path / "big.yaml"
    with open(big, "wb") as f:
        f.truncate(MAX_SCENE_BYTES + 1)              # sparse: nothing would be read fast
    assert "scene files are read only up to 4.0 MiB" in str(error_of(big))
    assert str(error_of("/dev/zero")) == "/dev/zero: is a character device, not a regular scene file"
    fifo = tmp_path / "f.yaml"
    os.mkfifo(fifo)                 # read as a pipe (issue 27): with no writer, a bounded wait
    os.environ["RASTER_PIPE_TIMEOUT"] = "0.3"
    try:
        assert "no data from the pipe within 0.3 s" in str(error_of(fifo))
    finally:
        del os.environ["RASTER_PIPE_TIMEOUT"]


# ----------------------------------------------------------------------------- the path policy

def confine_tree(root):
    (root / "scene").mkdir()
    (root / "outside").mkdir()
    make_assets(root / "outside")
    make_assets(root / "assets")
    (root / "scene" / "link.png").symlink_to(root / "outside" / "tex" / "a.png")
    return root / "scene"


@pytest.mark.parametrize("file, allowed, message", [
    ("../outside/tex/a.png", False, "resolves to {root}/outside/tex/a.png, outside the scene folder"),
    ("link.png", False, "resolves to {root}/outside/tex/a.png"),
    ("{root}/outside/tex/a.png", False, "is an absolute path; with --confine"),
    ("tex/a.png", True, None),                      # found in an --assets folder
])
def test_confine(tmp_path, file, allowed, message):
    scene = confine_tree(tmp_path)
    text = f"objects:\n  - primitive: {{type: cube}}\n    material: {{color: {{file: {file.format(root=tmp_path)}}}}}\n"
    p = write(scene, text)
    load_scene(p, assets=[tmp_path / "assets"])     # not confined: everything is readable
    if allowed:
        assert load_scene(p, assets=[tmp_path / "assets"], confine=True)
        return
    e = error_of(p, assets=[tmp_path / "assets"], confine=True)
    assert e.key == "objects[0].material.color.file" and message.format(root=tmp_path) in e.message


def test_fifo_and_device_assets_are_refused_not_read(tmp_path):
    os.mkfifo(tmp_path / "t.png")
    os.mkfifo(tmp_path / "m.obj")
    e = error_of(write(tmp_path, "objects:\n  - primitive: {type: cube}\n    material: {color: {file: t.png}}\n"))
    assert e.key == "objects[0].material.color.file" and "FIFO" in e.message
    e = error_of(write(tmp_path, "objects:\n  - mesh: m.obj\n"))
    assert e.key == "objects[0].mesh" and "FIFO" in e.message
    e = error_of(write(tmp_path, "objects:\n  - mesh: /dev/zero\n"))
    assert "is a character device, not a regular mesh file" in e.message


def gltf_with_buffer(root, buffer_name="buf.bin"):
    tm = trimesh.Trimesh(cube(1.0).positions, cube(1.0).faces, process=False)
    text, data = gltf_one_buffer(tm, buffer_name)
    (root / "model.gltf").write_text(text)
    return data


def test_gltf_buffers_follow_the_policy(tmp_path):
    (tmp_path / "s").mkdir()
    data = gltf_with_buffer(tmp_path / "s")
    (tmp_path / "s" / "buf.bin").write_bytes(data)
    p = write(tmp_path / "s", "objects:\n  - mesh: model.gltf\n")
    assert load_scene(p, confine=True).objects[0].mesh.triangle_count == 12
    (tmp_path / "s" / "buf.bin").unlink()
    os.mkfifo(tmp_path / "s" / "buf.bin")
    e = error_of(p)
    assert e.key == "objects[0].mesh" and 'file "buf.bin" named by the mesh' in e.message and "FIFO" in e.message
    gltf_with_buffer(tmp_path / "s", "../outside.bin")
    (tmp_path / "outside.bin").write_bytes(data)
    assert load_scene(p).objects[0].mesh.triangle_count == 12
    e = error_of(p, confine=True)
    assert 'file "../outside.bin" named by the mesh resolves to' in e.message and "--confine" in e.message


# ----------------------------------------------------------------------------- mesh files

def test_mesh_load_reports(tmp_path):
    (tmp_path / "two.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf 1 2 3\nf 2 4\nf 2 4 3\n"
                                      "vn 0 0 2\nvn 0 0 1\nvn 0 0 1\nvn 0 0 1\n")
    s = load_scene(write(tmp_path, "objects:\n  - mesh: two.obj\n"))
    o = s.objects[0]
    assert o.mesh.triangle_count == 2
    assert o.load_report["faces_dropped"] == 1
    from rasterizer.assets.mesh_files import report_line
    assert report_line(o.load_report) == "1 face(s) with fewer than 3 vertices dropped"
    assert s.load_reports() == [(o.source, o.load_report)]
    assert scene_summary(s)["objects"][0]["load_report"] == o.load_report


def test_obj_index_zero_and_bad_stl_are_refused(tmp_path):
    (tmp_path / "z.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 0 1 2\n")
    e = error_of(write(tmp_path, "objects:\n  - mesh: z.obj\n"))
    assert "line 5: face index 0 (OBJ vertex indices start at 1" in e.message
    b = bytearray(trimesh.creation.icosphere(1).export(file_type="stl"))
    b[80:84] = (999).to_bytes(4, "little")
    (tmp_path / "b.stl").write_bytes(bytes(b))
    e = error_of(write(tmp_path, "objects:\n  - mesh: b.stl\n"))
    assert "binary STL header declares 999 triangles" in e.message and "the file has 4084 bytes" in e.message


# ----------------------------------------------------------------------------- the budget

@pytest.mark.parametrize("text, key, needle", [
    ("objects:\n  - primitive: {type: icosphere, subdivisions: 7}\n"
     "    material: {displacement: {texture: {type: noise, size: 8}, subdivisions: 7}}\n",
     "objects[0].material.displacement.subdivisions", "5,368,709,120 triangles after 7 displacement"),
    ("textures:\n  n: {type: noise, size: 4, octaves: 16}\nobjects:\n  - primitive: {type: cube}\n"
     "    material: {color: n}\n", "textures.n.octaves", "16 octaves"),
    ("objects:\n  - primitive: {type: uv_sphere, segments: 4096, rings: 4096}\n",
     "objects[0].primitive", "33,546,240 triangles"),
    ("render: {width: 16384, height: 16384}\nobjects: []\n", "render.samples", "frame buffers"),
])
def test_budget_refuses_before_allocating(tmp_path, text, key, needle):
    p = write(tmp_path, text)
    e = error_of(p, overrides=["render.memory_limit=2GiB"])
    assert e.key == key and needle in e.message and "the limit is 2.0 GiB (render.memory_limit)" in e.message
    assert "estimated" in e.message


def test_memory_limit_raises_and_lowers_the_budget(tmp_path):
    p = write(tmp_path, "render: {width: 64, height: 64}\nobjects:\n  - primitive: {type: cube}\n")
    assert load_scene(p).render.memory_limit is None
    e = error_of(p, overrides=["render.memory_limit=100KB"])
    assert e.key == "render.samples" and "the limit is 97.7 KiB" in e.message
    big = "render: {width: 8192, height: 8192, samples: 4}\nobjects: []\n"
    assert load_scene(write(tmp_path, big), overrides=["render.memory_limit=1 TiB"]).render.memory_limit == 1 << 40
    assert "expected a size" in error_of(p, overrides=["render.memory_limit=lots"]).message


@pytest.mark.parametrize("text, value", [
    ("1e-5", 1e-5), ("1E3", 1000.0), ("-2.5e+2", -250.0), (".5e1", 5.0), ("5e-05", 5e-05),
    ("1.0e+3", 1000.0), ("12", 12), ("1.5", 1.5), ('"1e3"', "1e3"), ("e5", "e5"), ("1e", "1e"),
])
def test_yaml_1_2_floats(text, value):
    """Scene files read YAML 1.2 floats (an exponent without a dot): PyYAML's YAML 1.1 made
    `near: 5e-05` a string. Quoted numbers stay text, integers stay integers."""
    from rasterizer.scene.yamlmap import parse_yaml
    got = parse_yaml(f"v: {text}", None)[0]["v"]
    assert got == value and type(got) is type(value)


def test_yaml_1_2_float_in_a_scene_and_in_set(tmp_path):
    s = load_scene(write(tmp_path, "camera: {eye: [0, 0, 5], near: 5e-05, far: 1E3}\nobjects: []\n"),
                   overrides=["render.exposure=-1e-1"])
    assert s.camera.near == 5e-05 and s.camera.far == 1000.0 and s.render.exposure == -0.1
