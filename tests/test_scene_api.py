"""The scene model built by hand (issue 14): constructors validated like scene files, cameras from
intrinsics, save_scene / load_scene round trips, and the same render from Python as from YAML."""
import math
import textwrap
from pathlib import Path

import imageio.v3 as iio
import numpy as np
import pytest
import trimesh

import rasterizer as rz
from rasterizer.core import transforms
from rasterizer.core.errors import SceneError
from rasterizer.scene import load_scene, save_scene, scene_summary

REPO = Path(__file__).resolve().parents[1]
TRI_V = np.array([[-1, -1, 0], [1, -1, 0], [0, 1, 0]], np.float32)
TRI_F = np.array([[0, 1, 2]])


def err(fn, *a, **k) -> str:
    with pytest.raises(SceneError) as info:
        fn(*a, **k)
    s = str(info.value)
    assert "\n" not in s
    return s


# ----------------------------------------------------------------------------- constructors

def test_scene_keywords_are_the_render_keys():
    s = rz.Scene(width=64, height=48, samples=4, background=0.5, ambient=[0.1, 0.2, 0.3])
    r = s.render
    assert (r.width, r.height, r.samples) == (64, 48, 4) and type(r.samples) is int
    np.testing.assert_array_equal(r.background, [0.5] * 3)
    np.testing.assert_array_equal(s.lights.ambient, [0.1, 0.2, 0.3])
    assert err(rz.Scene, width=0) == "Scene(width): expected an integer 1..16384, got 0"
    assert err(rz.Scene, samples=3) == "Scene(samples): expected one of 1, 4, 8, 16, 64, got 3"
    assert err(rz.Scene, widht=3).startswith('Scene: unknown keyword "widht" (did you mean "width"?)')
    assert "memory guard" in err(rz.Scene, width=16384, height=16384, samples=64)
    assert rz.Scene(samples=4.0).render.samples == 4      # integral floats are integers


def test_add_mesh_material_transform_and_lights():
    s = rz.Scene(width=32, height=32)
    uv = np.array([[0, 0], [1, 0], [0.5, 1]], np.float32)
    img = np.zeros((4, 4, 3), np.uint8)
    o = s.add(rz.Mesh(TRI_V, TRI_F, uvs=uv), material=rz.Material(color=rz.Texture(img)),
              transform={"translate": [1, 2, 3], "scale": 2})
    want = np.diag([2.0, 2, 2, 1])
    want[:3, 3] = [1, 2, 3]
    np.testing.assert_allclose(o.model, want)
    m = o.material
    assert (m.color_source, m.shader, m.name) == ("texture", "blinn_phong", "object0.material")
    assert m.texture.name == "objects[0].material.color" and m.texture.image8()[0].shape == (4, 4, 3)
    o2 = s.add(rz.Mesh(vertices=TRI_V, faces=TRI_F), transform=np.eye(4), name="plain")
    assert o2.material.shader == "normal" and o2.material.name == "default"     # no material
    o3 = s.add(rz.Mesh(TRI_V, TRI_F), material=rz.Material(color=(0.8, 0.3, 0.2)))
    np.testing.assert_array_equal(o3.material.color, [0.8, 0.3, 0.2])
    s.camera = rz.Camera.look_at(eye=(0, 1, 5), target=(0, 0, 0), fov=45)
    s.lights.append(rz.PointLight(position=(5, 5, 5), intensity=50))
    assert len(s.lights) == 1 and s.lights.points[0] is list(s.lights)[0]
    np.testing.assert_array_equal(s.lights.points[0].intensity, [50.0] * 3)
    assert [x.name for x in s.objects] == ["object0", "plain", "object2"]
    with pytest.raises(SceneError, match="expected a PointLight"):
        s.lights.append((1, 2, 3))


def test_material_color_forms_and_defaults():
    assert rz.Material().shader == "blinn_phong"               # a declared material
    assert rz.Material.unassigned().shader == "normal"         # an object without one
    m = rz.Material(color=0.25)
    assert m.color_source == "constant" and m.texture is None
    np.testing.assert_array_equal(m.color, [0.25] * 3)
    m = rz.Material(color="vertex")
    assert m.color_source == "vertex" and m.texture is None
    m = rz.Material(color=np.full((2, 3, 4), 0.5, np.float32))
    assert m.color_source == "texture" and isinstance(m.texture, rz.Texture)
    np.testing.assert_array_equal(m.color, [1, 1, 1])
    assert err(rz.Material, shader="phong") == \
        'Material(shader): expected one of normal, color, depth, blinn_phong, pbr, got "phong" (did you mean ' \
        '"blinn_phong"?)'
    assert err(rz.Material, ks=[1, 2]).startswith("Material(ks): expected a number >= 0 or a list of 3")
    assert "cannot be combined with bump" in err(
        rz.Material, bump=rz.Bump(np.zeros((2, 2))), displacement=rz.Displacement(np.zeros((2, 2)),
                                                                                    mode="shading"))


def test_map_textures_are_linear():
    img = np.full((2, 2, 3), 200, np.uint8)
    t = rz.Texture(img)
    nm = rz.NormalMap(t)
    assert t.srgb and not nm.texture.srgb and nm.texture is t.linear()
    np.testing.assert_allclose(nm.texture.image(), 200 / 255, rtol=1e-6)
    assert "linear data" in err(rz.NormalMap, rz.Texture(img, srgb=True))
    assert "mutually exclusive" in err(rz.Bump, t, kh=0.5, height_scale=0.1)


@pytest.mark.parametrize("make, needles", [
    (lambda: rz.Mesh(np.zeros((4, 2)), TRI_F), ("positions must have shape (V, 3)", "(4, 2)")),
    (lambda: rz.Mesh(vertices=np.zeros((4, 2)), faces=TRI_F), ("vertices must have shape (V, 3)", "(4, 2)")),
    (lambda: rz.Mesh(np.zeros((3, 3), complex), TRI_F), ("positions", "numbers", "complex128")),
    (lambda: rz.Mesh(TRI_V, [[0, 1]]), ("faces must have shape (F, 3)", "(1, 2)")),
    (lambda: rz.Mesh(TRI_V, [[0, 1, 2.5]]), ("faces must be integer", "float64")),
    (lambda: rz.Mesh(TRI_V, [[0, 1, 2 ** 40]]), ("outside int32",)),
    (lambda: rz.Mesh(TRI_V, TRI_F, uvs=np.zeros((2, 2))), ("uvs must have shape (3, 2)", "(2, 2)")),
    (lambda: rz.Mesh(TRI_V, TRI_F, normals=np.zeros((3, 2))), ("normals must have shape (V, 3)",)),
    (lambda: rz.Scene().add(rz.Mesh([[0, 0, 0], [np.nan, 0, 0], [0, 1, 0]], TRI_F)),
     ("Scene.add(mesh)", "NaN or infinite", "vertex 1")),
    (lambda: rz.Scene().add(rz.Mesh(TRI_V, [[0, 1, 3]])), ("Scene.add(mesh)", "index 3", "0..2")),
    (lambda: rz.Scene().add("spot.obj"), ("Scene.add(mesh)", "trimesh.Trimesh", "str")),
    (lambda: rz.Scene().add(rz.Mesh(TRI_V, TRI_F), transform=np.ones((3, 3))),
     ("Scene.add(transform)", "4x4", "(3, 3)")),
    (lambda: rz.Scene().add(rz.Mesh(TRI_V, TRI_F), transform=np.zeros((4, 4)) + np.eye(4) * [1, 1, 0, 1]),
     ("Scene.add(transform)", "singular")),
    (lambda: rz.Scene().add(rz.Mesh(TRI_V, TRI_F), transform={"scale": 0}),
     ("Scene.add(transform.scale)", "expected a number > 0, got 0")),
    (lambda: rz.Scene().add(rz.Mesh(TRI_V, TRI_F), material=rz.Material(color="vertex")),
     ("Scene.add(material)", "uses color: vertex", "no vertex colours")),
    (lambda: rz.Scene().add(rz.Mesh(TRI_V, TRI_F), material=rz.Material(
        normal_map=rz.NormalMap(np.zeros((2, 2, 3))))), ("uses normal_map", "needs UVs")),
    (lambda: rz.Texture(np.zeros((4, 4, 5), np.uint8)), ("Texture(image)", "(H, W, 1|2|3|4)",
                                                         "(4, 4, 5)")),
    (lambda: rz.Texture(np.zeros(5, np.uint8)), ("Texture(image)", "(H, W, 1|2|3|4)", "(5,)")),
    (lambda: rz.Texture(np.zeros((2, 2, 3), np.int32)), ("Texture(image)", "uint8, uint16 or float", "int32")),
    (lambda: rz.Texture(np.full((2, 2, 1), np.nan)), ("Texture(image)", "NaN")),
    (lambda: rz.Texture("no/such/file.png"), ("Texture(path)", "not found", "no/such/file.png")),
    (lambda: rz.Texture(np.zeros((2, 2, 3)), filter="cubic"), ("Texture(filter)", "nearest, bilinear")),
    (lambda: rz.PointLight(position=(0, 0, np.inf)), ("PointLight(position)", "3 numbers", "Infinity")),
    (lambda: rz.PointLight(position=(0, 0, 1), intensity=10 ** 400),
     ("PointLight(intensity)", "an integer of 401 digits")),
    (lambda: rz.Camera.look_at(eye=(0, 0, 1), target=(0, 0, 1)), ("Camera.look_at(target)", "no view")),
    (lambda: rz.Camera.look_at(eye=(0, 5, 0), target=(0, 0, 0)), ("Camera.look_at(up)", "parallel")),
    (lambda: rz.Camera.look_at(eye=(0, 0, 5), target=(0, 0, 0), fov=float("nan")), ("Camera(fov)", "NaN")),
    (lambda: rz.Camera.orthographic(eye=(0, 0, 5), target=(0, 0, 0), height=-1), ("Camera(height)", "> 0")),
])
def test_bad_arrays_and_arguments(make, needles):
    msg = err(make)
    for n in needles:
        assert n in msg, (n, msg)


def test_trimesh_with_texture_visuals():
    tm = trimesh.creation.box()
    uv = np.random.default_rng(0).random((len(tm.vertices), 2))
    pil = __import__("PIL.Image", fromlist=["Image"]).fromarray(np.full((4, 8, 3), 90, np.uint8))
    tm.visual = trimesh.visual.TextureVisuals(uv=uv, image=pil)
    s = rz.Scene()
    o = s.add(tm)
    assert o.source == "trimesh" and o.mesh.triangle_count == 12
    np.testing.assert_array_equal(o.mesh.uvs, uv.astype(np.float32))
    assert o.material.color_source == "texture" and o.material.texture.array.shape == (4, 8, 3)
    # a material given explicitly wins over the mesh's image
    assert s.add(tm, material=rz.Material(color=0.5)).material.color_source == "constant"


# ----------------------------------------------------------------------------- cameras

@pytest.mark.parametrize("convention", ["opencv", "opengl"])
def test_from_intrinsics_projects_onto_the_pixel_k_predicts(convention):
    W, H = 640, 480
    K = np.array([[520.0, 0.0, 301.7], [0.0, 470.0, 211.3], [0.0, 0.0, 1.0]])  # off-centre, fx != fy
    a = math.radians(25.0)
    R = np.array([[math.cos(a), 0, math.sin(a)], [0, 1, 0], [-math.sin(a), 0, math.cos(a)]])
    R = R @ np.array([[1, 0, 0], [0, math.cos(0.3), -math.sin(0.3)], [0, math.sin(0.3), math.cos(0.3)]])
    w2c = np.eye(4)
    w2c[:3, :3], w2c[:3, 3] = R, [0.2, -0.1, 4.0]
    flip = np.diag([1.0, -1.0, -1.0, 1.0])
    m = w2c if convention == "opencv" else flip @ w2c      # the same camera in either convention
    cam = rz.Camera.from_intrinsics(K, W, H, world_to_camera=m, convention=convention)
    view = transforms.look_at(cam.eye, cam.target, cam.up)
    proj = transforms.projection(cam, W, H)
    rng = np.random.default_rng(3)
    for _ in range(20):
        X = rng.uniform(-1, 1, 3)
        pc = w2c @ np.append(X, 1.0)                       # OpenCV camera coordinates
        u, v = (K @ (pc[:3] / pc[2]))[:2]
        clip = proj @ view @ np.append(X, 1.0)
        ndc = clip[:3] / clip[3]
        xw, yw = transforms.viewport(ndc[None, :2], W, H)[0]  # README "Conventions"
        assert abs((xw - 0.5) - u) < 1e-7 and abs((yw - 0.5) - v) < 1e-7
    assert cam.aspect == pytest.approx(W / H * 470 / 520) and cam.shift[0] != 0
    with pytest.raises(SceneError, match="skew"):
        rz.Camera.from_intrinsics([[500, 3, 320], [0, 500, 240], [0, 0, 1]], W, H)
    with pytest.raises(SceneError, match="rigid"):
        rz.Camera.from_intrinsics(K, W, H, world_to_camera=np.diag([2.0, 2, 2, 1]))


def test_centred_intrinsics_equal_look_at_defaults():
    """A centred principal point ((W-1)/2, (H-1)/2) and fx = fy: no shift, the image's aspect."""
    cam = rz.Camera.from_intrinsics([[400, 0, 99.5], [0, 400, 49.5], [0, 0, 1]], 200, 100)
    np.testing.assert_allclose(cam.shift, [0, 0], atol=1e-15)
    assert cam.aspect == pytest.approx(2.0)
    ref = transforms.perspective(cam.fov, 2.0, cam.near, cam.far)
    np.testing.assert_allclose(transforms.projection(cam, 200, 100), ref, atol=1e-15)
    np.testing.assert_array_equal(cam.eye, [0, 0, 0])
    np.testing.assert_array_equal(cam.target, [0, 0, 1])            # OpenCV looks along +z


def test_up_threshold_is_shared_and_no_legal_camera_is_rotated():
    """An up 1e-9 rad off the view direction is legal, and look_at then uses it: the frame is
    the analytic one (x right, y up), not a substitute axis 90 degrees off."""
    from rasterizer.core.limits import UP_PARALLEL_EPS
    for tilt in (1e-9, 1e-11, 10 * UP_PARALLEL_EPS):
        up = [0.0, tilt, -1.0]
        c = rz.Camera.look_at(eye=(0, 0, 4), target=(0, 0, 0), up=up)      # accepted
        v = transforms.look_at(c.eye, c.target, c.up)
        np.testing.assert_allclose(v[:3, :3], np.eye(3), atol=1e-3)
    up = [0.0, UP_PARALLEL_EPS / 10, -1.0]
    assert transforms.up_parallel([0, 0, -4], up)
    with pytest.raises(SceneError, match="parallel"):
        load_scene({"camera": {"eye": [0, 0, 4], "up": up}, "objects": []})


# ----------------------------------------------------------------------------- save / load

def _same(a, b, files_written=False):
    """Same scene; files_written: a's meshes/textures were in memory and are files in b."""
    sa, sb = scene_summary(a), scene_summary(b)
    for d in (sa, sb):
        d.pop("file")
        if files_written:
            d.pop("meshes"), d["totals"].pop("meshes")
            for o in d["objects"]:
                o.pop("source")
            for t in d["textures"]:
                t.pop("file"), t.pop("array", None)
    assert sa == sb
    for x, y in zip(a.objects, b.objects):
        for k in ("positions", "faces", "normals", "uvs", "colors"):
            p, q = getattr(x.mesh, k), getattr(y.mesh, k)
            assert (p is None) == (q is None) and (p is None or np.array_equal(p, q)), k
        np.testing.assert_array_equal(x.model, y.model)
        for k in ("color", "ka", "ks"):
            np.testing.assert_array_equal(getattr(x.material, k), getattr(y.material, k))
        tx, ty = x.material.textures(), y.material.textures()
        assert len(tx) == len(ty)
        for t, u in zip(tx, ty):
            assert (t.srgb, t.filter, t.wrap) == (u.srgb, u.filter, u.wrap)
            np.testing.assert_array_equal(t.image(), u.image())


def test_round_trip_default_scene(tmp_path):
    a = load_scene()
    b = load_scene(save_scene(a, tmp_path / "d.yaml"))
    _same(a, b)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["d.yaml"]     # nothing else needed


def test_round_trip_games101_texture(tmp_path, assets_dir):
    a = load_scene(REPO / "scenes" / "games101" / "texture.yaml", assets=[assets_dir])
    b = load_scene(save_scene(a, tmp_path / "t.yaml"))
    _same(a, b)
    assert b.objects[0].source == a.objects[0].source


def test_round_trip_arrays_and_matrix(tmp_path):
    s = rz.Scene(width=16, height=12, ambient=0.2)
    uv = np.array([[0, 0], [1, 0], [0.5, 1]], np.float32)
    col = np.array([[1, 0, 0], [0, 1, 0], [0, 0, 1]], np.float32)
    s.add(rz.Mesh(TRI_V * 1.1, TRI_F, uvs=uv, colors=col), material=rz.Material(color="vertex"),
          transform=np.array([[0, -1, 0, 1], [1, 0, 0, 2], [0, 0, 1, 3], [0, 0, 0, 1]], float))
    rgb8 = np.arange(4 * 5 * 3, dtype=np.uint8).reshape(4, 5, 3)
    hf = np.linspace(0, 1, 12, dtype=np.float32).reshape(3, 4, 1)
    s.add(rz.Mesh(TRI_V, TRI_F, uvs=uv), name="mapped",
          material=rz.Material(color=rz.Texture(rgb8, filter="nearest"), bump=rz.Bump(hf, height_scale=0.1)))
    s.lights.append(rz.PointLight((1, 2, 3), [4, 5, 6]))
    s.camera = rz.Camera.from_intrinsics([[20, 0, 7], [0, 18, 5], [0, 0, 1]], 16, 12)
    p = save_scene(s, tmp_path / "a.yaml")
    b = load_scene(p)
    _same(s, b, files_written=True)
    names = sorted(x.name for x in tmp_path.iterdir())
    assert names == ["a.mapped.npz", "a.object0.npz", "a.objects_1_material_bump_texture.npy",
                     "a.objects_1_material_color.png", "a.yaml"]
    assert np.array_equal(iio.imread(tmp_path / "a.objects_1_material_color.png"), rgb8)
    np.testing.assert_array_equal(b.camera.shift, s.camera.shift)
    assert b.camera.aspect == s.camera.aspect


def test_save_is_all_or_nothing(tmp_path, monkeypatch):
    """A failure while the files are written leaves the old scene file, no side file and no
    temporary behind."""
    s = rz.Scene()
    s.add(rz.Mesh(TRI_V, TRI_F))
    s.add(rz.Mesh(TRI_V, TRI_F), name="second")
    (tmp_path / "x.yaml").write_text("objects: []\n")
    import rasterizer.scene.save as save_mod
    real, n = save_mod.os.fdopen, []

    def fdopen(*a, **k):
        n.append(1)
        if len(n) == 2:
            raise OSError(28, "No space left on device")
        return real(*a, **k)
    monkeypatch.setattr(save_mod.os, "fdopen", fdopen)
    with pytest.raises(OSError, match="No space"):
        save_scene(s, tmp_path / "x.yaml")
    assert [p.name for p in tmp_path.iterdir()] == ["x.yaml"]
    assert (tmp_path / "x.yaml").read_text() == "objects: []\n"


# ----------------------------------------------------------------------------- same pictures

def test_api_scene_renders_like_yaml(assets_dir):
    """Spot textured, built from trimesh + an image array, equals the YAML scene bit for bit."""
    over = ["render.width=96", "render.height=96"]
    ys = load_scene(REPO / "scenes" / "games101" / "texture.yaml", assets=[assets_dir], overrides=over)
    spot = assets_dir / "spot"
    tm = trimesh.load(spot / "spot_triangulated_good.obj", process=False, maintain_order=True)
    yo, ym = ys.objects[0], ys.objects[0].material
    s = rz.Scene(**{k: getattr(ys.render, k) for k in ("width", "height", "samples", "color_space")},
                 camera=ys.camera, ambient=ys.lights.ambient)
    for p in ys.lights:
        s.lights.append(rz.PointLight(p.position, p.intensity))
    t = ym.texture
    s.add(tm, material=rz.Material(
        shader=ym.shader, ka=ym.ka, ks=ym.ks, shininess=ym.shininess,
        color=rz.Texture(iio.imread(spot / "spot_texture.png"), srgb=t.srgb, filter=t.filter, wrap=t.wrap)),
        transform={"rotate": [0, 140, 0], "scale": 2.5})
    np.testing.assert_array_equal(s.objects[0].model, yo.model)
    a, b = rz.render(ys).color, rz.render(s).color
    assert (a > 0).any() and np.array_equal(a, b)
