"""The render side of the Python API (#14): frames the caller owns, 8-bit pictures and Jupyter
display, objects moved per frame without preparing the scene again, cameras from intrinsics
landing points where K says, and a scene fed key by key to the constructors rendering like its
YAML file."""
import dataclasses
import io
from pathlib import Path

import numpy as np
import pytest
import yaml
from PIL import Image

import rasterizer as rz
from rasterizer.frame import output
from rasterizer.core.errors import SceneError
from rasterizer.assets.meshes import make_primitive
from rasterizer.scene.model import model_matrix

REPO = Path(__file__).resolve().parent.parent
SMALL = ["render.width=96", "render.height=64"]


def _default(extra=()):
    return rz.load_scene(None, overrides=SMALL + list(extra))


def _cams(scene, n=3):
    return [dataclasses.replace(scene.camera, eye=scene.camera.eye + np.array([d, 0.0, 0.0]))
            for d in np.linspace(-1, 1, n)]


# ----------------------------------------------------------------------------- frames you keep

def test_frames_in_a_list_are_distinct_and_right():
    """[r.render(camera=c).color for c in cams] used to return one array N times."""
    sc = _default()
    R = rz.Renderer(sc)
    kept = [R.render(camera=c).color for c in _cams(sc)]
    assert len({id(a) for a in kept}) == 3
    fresh = [rz.Renderer(_default()).render(camera=c).color for c in _cams(sc)]
    assert all(np.array_equal(a, b) for a, b in zip(kept, fresh))
    assert not np.array_equal(kept[0], kept[2])


def test_reuse_renders_into_the_same_buffers():
    sc = _default()
    R = rz.Renderer(sc)
    frames = [R.render(camera=c, reuse=True) for c in _cams(sc)]
    assert len({id(f.color) for f in frames}) == 1              # opt-in: like a GL context
    last = rz.Renderer(_default()).render(camera=_cams(sc)[-1]).color
    assert np.array_equal(frames[0].color, last)                 # the earlier frame changed


def test_a_loop_that_drops_its_frames_does_not_allocate_per_frame():
    """`f = R.render(...)` keeps the previous frame alive while the next renders: the renderer
    takes another buffer set from the pool, then cycles through the few that are free - no
    allocation per frame (the exact number depends on who still holds the last frame's
    arrays for a moment, e.g. the worker pool's arguments)."""
    from rasterizer.frame import framebuffers
    sc = _default(["render.width=88"])                 # a size no other test uses
    R = rz.Renderer(sc)
    seen = set()
    for c in _cams(sc, 10):
        f = R.render(camera=c)
        seen.add(id(f.color))
    assert 2 <= len(seen) <= 3
    assert sum(fb.key == (88, 64, 4) for fb in framebuffers._POOL) <= 3


def test_to_uint8_is_the_written_png(tmp_path):
    sc = _default(["render.exposure=0.5"])
    f = rz.render(sc)
    img8 = f.to_uint8()
    assert img8.shape == (64, 96, 3) and img8.dtype == np.uint8
    output.write_image(tmp_path / "x.png", f.color, sc.render.color_space, sc.render.exposure)
    assert np.array_equal(np.asarray(Image.open(tmp_path / "x.png")), img8)
    encoded = rz.Renderer(sc).render(encode8=True)
    assert np.array_equal(encoded.to_uint8(), img8)              # the in-loop encode, same bytes
    png = Image.open(io.BytesIO(f._repr_png_()))
    assert np.array_equal(np.asarray(png), img8)                 # Jupyter shows the same picture


# ----------------------------------------------------------------------------- moving objects

def _prepared_with(src, overrides, i, model, aovs=()):
    sc = rz.load_scene(src, overrides=overrides)
    sc.objects[i].model = np.asarray(model, dtype=np.float64)
    return rz.Renderer(sc, aovs=aovs).render()


@pytest.mark.parametrize("src, key", [(None, "torus"), (REPO / "scenes" / "normal_map.yaml", 0),
                                      (REPO / "scenes" / "bump.yaml", 0)])
def test_moved_object_equals_a_scene_prepared_with_that_transform(src, key):
    """Normals, tangents and |dP/du| follow the object: the same bytes as preparing again."""
    M = model_matrix([0.3, 0.2, -0.5], [10, 30, 0], [1.2, 0.8, 1.0])
    aovs = ("normal", "position")
    R = rz.Renderer(rz.load_scene(src, overrides=SMALL), aovs=aovs)
    before = R.render().color.copy()
    moved = R.render(transforms={key: M})
    i = key if isinstance(key, int) else [o.name for o in R.scene.objects].index(key)
    ref = _prepared_with(src, SMALL, i, M, aovs)
    assert np.array_equal(moved.color, ref.color)
    assert all(np.array_equal(moved.aovs[a], ref.aovs[a]) for a in aovs)
    assert not np.array_equal(moved.color, before)
    assert np.array_equal(R.render().color, before)              # back where the scene puts it
    assert R.geometry_version == 2 and R.prepared.positions is not R.geometry.positions


def test_mappings_and_displaced_geometry_move_too():
    src = REPO / "scenes" / "displacement.yaml"
    R = rz.Renderer(rz.load_scene(src, overrides=SMALL))
    before = R.render().color.copy()
    moved = R.render(transforms={0: {"translate": [0.2, 0, 0], "rotate": [0, 20, 0]}}).color
    ref = _prepared_with(src, SMALL, 0, model_matrix([0.2, 0, 0], [0, 20, 0], 1.0)).color
    # displaced geometry was tessellated in world space once: it moves rigidly, equal to a new
    # preparation up to float rounding of the positions
    assert np.abs(moved - ref).max() < 1e-4 and not np.array_equal(moved, before)
    assert np.array_equal(R.render().color, before)


@pytest.mark.parametrize("transforms, needle", [
    ({"nope": np.eye(4)}, "no object named 'nope'"),
    ({7: np.eye(4)}, "no object 7"),
    ({"torus": np.eye(3)}, "expected a 4x4 affine matrix"),
    ({"torus": np.full((4, 4), np.nan)}, "expected a 4x4 affine matrix"),
    ({"torus": {"spin": 3}}, 'unknown key "spin"'),
])
def test_bad_transforms_are_scene_errors(transforms, needle):
    R = rz.Renderer(_default())
    with pytest.raises(SceneError, match="transforms") as ei:
        R.render(transforms=transforms)
    assert needle in str(ei.value)


# ----------------------------------------------------------------------------- intrinsics

@pytest.mark.parametrize("convention", ["opencv", "opengl"])
def test_intrinsics_camera_puts_a_point_on_the_pixel_k_predicts(convention):
    """A small square facing the camera at a known 3D point: its rendered centroid is where
    u = K X / Z says (off-centre principal point, fx != fy), in either axis convention."""
    W, H = 160, 120
    K = np.array([[150.0, 0.0, 61.3], [0.0, 130.0, 70.9], [0.0, 0.0, 1.0]])
    w2c = np.eye(4)
    w2c[:3, 3] = [0.1, -0.05, 3.0]                     # world origin 3 units in front (OpenCV)
    flip = np.diag([1.0, -1.0, -1.0, 1.0])
    m = w2c if convention == "opencv" else flip @ w2c
    X = np.array([0.35, 0.2, 0.4])
    pc = w2c @ np.append(X, 1.0)
    u, v = (K @ (pc[:3] / pc[2]))[:2]
    s = rz.Scene(width=W, height=H, color_space="linear")
    s.camera = rz.Camera.from_intrinsics(K, W, H, world_to_camera=m, convention=convention)
    quad = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], np.float32) * 0.04
    # facing the camera: the quad's normal points back along the optical axis (-Z in OpenCV)
    s.add(rz.Mesh(quad, [[0, 2, 1], [0, 3, 2]]),
          material=rz.Material(shader="color", color=1.0),
          transform={"translate": X.tolist()})
    img = rz.render(s).color[..., 0]
    ys, xs = np.nonzero(img > 0)
    assert len(xs) > 4
    # pixel (i, j) has its centre at (i + 0.5, j + 0.5); K's pixel coordinates count centres
    assert abs(xs.mean() - u) < 0.75 and abs(ys.mean() - v) < 0.75


# ----------------------------------------------------------------------------- same pictures

def _texture(d):
    d = dict(d)
    kind = d.pop("type", "image")
    kw = {k: d.pop(k) for k in ("filter", "wrap", "srgb") if k in d}
    return rz.Texture(type=kind, params=d, **kw)


def _material(d, textures):
    d = dict(d)
    c = d.get("color")
    if isinstance(c, str) and c in textures:
        d["color"] = textures[c]
    elif isinstance(c, dict):
        d["color"] = _texture(c)
    return rz.Material(**d)


def test_default_scene_fed_key_by_key_to_the_constructors_renders_like_its_yaml():
    """Keyword names are the YAML keys: the built-in scene's data through Scene, Camera,
    PointLight, Texture, Material, Mesh and Scene.add gives the YAML scene's bytes."""
    d = yaml.safe_load(Path(rz.scene.DEFAULT_SCENE).read_text())
    d["render"].update(width=120, height=68)
    lights = dict(d.get("lights") or {})
    s = rz.Scene(**d["render"], camera=rz.Camera(**d["camera"]), ambient=lights.get("ambient", 0))
    for p in lights.get("points") or []:
        s.lights.append(rz.PointLight(**p))
    textures = {n: _texture(t) for n, t in (d.get("textures") or {}).items()}
    materials = {n: _material(m, textures) for n, m in (d.get("materials") or {}).items()}
    for o in d["objects"]:
        prim = dict(o["primitive"])
        mesh = make_primitive(prim.pop("type"), **prim)
        m = o.get("material")
        mat = materials[m] if isinstance(m, str) else _material(m, textures) if m else None
        s.add(mesh, material=mat, transform=o.get("transform"), name=o.get("name"))
    y = rz.load_scene(None, overrides=["render.width=120", "render.height=68"])
    a, b = rz.render(y).color, rz.render(s).color
    assert (a > 0.05).mean() > 0.2 and np.array_equal(a, b)
