"""Scene loading: schema validation with exact file:line:key messages, overrides, asset search."""
import json
import os
import textwrap
from pathlib import Path

import numpy as np
import pytest
import trimesh

from rasterizer.errors import SceneError
from rasterizer.meshes import cube
from rasterizer.scene import DEFAULT_SCENE, load_scene, model_matrix, scene_summary

REPO = Path(__file__).resolve().parents[1]
SCENES = REPO / "scenes"

MINI = """\
render:
  width: 64
  height: 48
objects:
  - primitive: {type: cube}
"""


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
    lights = load_scene(SCENES / "lights.yaml").lights.points
    assert len(lights) >= 3 and len({tuple(p.intensity) for p in lights}) >= 3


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
     'unknown key "fvo" (did you mean "fov"?); allowed: type, eye, target, up, fov, height, near, far'),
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
     'expected one of normal, color, depth, blinn_phong, got "phong" (did you mean "blinn_phong"?)'),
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
     'allowed: type, size, scale, colors, filter, wrap'),
    ("textures:\n  t: {type: checker, filter: bilnear}\nobjects: []\n", "2: textures.t.filter",
     'expected one of nearest, bilinear, trilinear, got "bilnear" (did you mean "bilinear"?)'),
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
     'expected a number >= -64 and <= 64, got "1e3" (YAML reads this as text; write e.g. 1.0e+3 instead of 1e3)'),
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
                      'fov, height, near, far (from --set camera.fvo=30)'),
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


def make_assets(root, tris=12):
    (root / "meshes").mkdir(parents=True, exist_ok=True)
    (root / "tex").mkdir(parents=True, exist_ok=True)
    text = obj_text().splitlines()
    keep = [ln for ln in text if ln.startswith("v ")] + [ln for ln in text if ln.startswith("f ")][:tris]
    (root / "meshes" / "m.obj").write_text("\n".join(keep) + "\n")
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
    looked = ", ".join(str(d / "tex" / "a.png") for d in (tmp_path / "scene", tmp_path / "extra", tmp_path / "env"))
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
    import rasterizer.scene as scene_mod
    calls = []
    monkeypatch.setattr(scene_mod, "load_mesh", lambda path: calls.append(path))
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
