"""What a new user meets first (issue 27): the fitted camera and the default light rig of a scene
that leaves them out, the warnings for an empty or black frame, the traps of the Python API
(unknown attributes and keywords, scene.render(), rz.render(path), texture mappings, Frame.save
and its repr), and scenes read from a pipe."""
import os
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
import trimesh
from click.testing import CliRunner

import rasterizer as rz
from cli.main import cli
from rasterizer.scene import defaults

REPO = Path(__file__).resolve().parents[1]
TORUS = "render: {width: 48, height: 32}\n%sobjects:\n  - primitive: {type: torus}\n    material: {color: [0.8, 0.3, 0.2]}\n"


def torus_scene(**kw):
    s = rz.Scene(width=48, height=32, **kw)
    s.add(trimesh.creation.torus(1.0, 0.3), material=rz.Material(color=(0.8, 0.3, 0.2)))
    return s


def render_quiet(scene, **kw):
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        f = rz.render(scene, **kw)
    return f, [str(x.message) for x in w if issubclass(x.category, rz.RenderWarning)]


# ----------------------------------------------------------------------------- defaults

def test_no_lights_no_camera_gets_the_rig_and_a_fitted_camera():
    s = torus_scene()
    f, warned = render_quiet(s)
    assert warned == []
    assert [n.split(":")[0] for n in f.stats["defaults"]] == ["camera", "lights"]
    lo, hi = defaults.scene_bounds(s)
    assert np.allclose(f.camera.target, (lo + hi) / 2)
    img = f.to_uint8()
    rows, cols = np.nonzero(img.max(axis=2))
    assert rows.min() > 0 and cols.min() > 0 and rows.max() < 31 and cols.max() < 47   # a margin
    assert (rows.max() - rows.min() > 16) or (cols.max() - cols.min() > 24)         # it fills
    assert img.max() > 100                # and it is lit
    assert s.lights.all() == [] and np.array_equal(s.camera.eye, [0, 0, 10])   # scene unchanged


def test_explicit_empty_lights_stay_unlit_and_warn():
    f, warned = render_quiet(torus_scene(lights=[]))
    assert f.to_uint8().max() == 0 and f.stats["defaults"] == [defaults.resolve(torus_scene())[1][0]]
    assert len(warned) == 1 and "no light" in warned[0] and "default light rig" in warned[0]


def test_rig_only_when_nothing_was_given():
    s = torus_scene()
    s.lights.append(rz.PointLight(position=(0, 0, 5), intensity=5))
    assert not defaults.lights_are_default(s)
    s = torus_scene(ambient=0.3)
    assert not defaults.lights_are_default(s)
    s = torus_scene()
    s.camera = rz.Camera.look_at(eye=(0, 0, 10), target=(0, 0, 0))
    assert not defaults.camera_is_fitted(s)
    s = torus_scene()
    s.camera.eye = np.array([0.0, 1.0, 9.0])        # moving the default camera places it
    assert not defaults.camera_is_fitted(s)


def test_yaml_lights_key_and_camera_keys(tmp_path):
    p = tmp_path / "t.yaml"
    p.write_text(TORUS % "")
    s = rz.load_scene(p)
    assert defaults.lights_are_default(s) and defaults.camera_is_fitted(s)
    p.write_text(TORUS % "lights: {}\n")
    assert not defaults.lights_are_default(rz.load_scene(p))
    p.write_text(TORUS % "camera: {fov: 20}\n")                   # fov kept, still fitted
    f, _ = render_quiet(rz.load_scene(p))
    assert f.camera.fov == 20 and f.stats["defaults"]
    p.write_text(TORUS % "camera: {eye: [0, 0, 10]}\n")
    assert not defaults.camera_is_fitted(rz.load_scene(p))


def test_unlit_scene_without_lights_gets_no_rig():
    """Shipped scenes without a lights key use unlit shaders: no rig, same pixels as before."""
    for name in ("normals", "checker_plane"):
        s = rz.load_scene(REPO / "scenes" / f"{name}.yaml")
        assert not defaults.lit_objects(s) and defaults.resolve(s) == (s, [])


def test_camera_fit():
    b = ((-1, -2, -3), (3, 2, 1))
    c = rz.Camera.fit(b, direction=(0, 0, -1), fov=40)
    assert np.allclose(c.target, (1, 0, -1)) and c.eye[2] > 1 and c.fov == 40
    r = np.linalg.norm(np.subtract(b[1], b[0])) / 2
    d = np.linalg.norm(c.eye - c.target)
    assert np.isclose(r / d, np.sin(np.radians(20)) / 1.05)        # the sphere fills the fov
    assert c.near < d - r and c.far > d + r
    top = rz.Camera.fit(b, direction=(0, -1, 0))                    # straight down: up = -Z
    assert np.allclose(top.up, (0, 0, -1))
    o = rz.Camera.fit(b, type="orthographic", aspect=2.0)
    assert o.type == "orthographic" and o.height >= 2 * r
    s = torus_scene()
    f, _ = render_quiet(s, camera=rz.Camera.fit(s, direction=(1, -1, -1)))
    assert f.stats["samples_covered"] > 100
    with pytest.raises(rz.SceneError, match=r"Camera.fit\(direction\)"):
        rz.Camera.fit(b, direction=(0, 0, 0))
    with pytest.raises(rz.SceneError, match="no objects"):
        rz.Camera.fit(rz.Scene())


@pytest.mark.parametrize("camera, cull, needle", [
    (((0, 0, 10), (0, 0, 20)), "none", "behind the camera"),
    (((0, 30, 10), (0, 30, 0)), "none", "outside the camera's view"),
    (((0, 0.0, 0.05), (0, 0, 5)), "back", "inside object"),
])
def test_empty_frame_warnings(camera, cull, needle):
    s = torus_scene(cull=cull)
    s.camera = rz.Camera.look_at(*camera)
    f, warned = render_quiet(s)
    assert f.stats["samples_covered"] == 0
    assert len(warned) == 1 and needle in warned[0], warned


def test_all_culled_warning():
    s = rz.Scene(width=32, height=24, cull="back")
    v = np.array([[-1, -1, 0], [0, 1, 0], [1, -1, 0]], np.float32)     # clockwise: a back face
    s.add(rz.Mesh(v, [[0, 1, 2]]), material=rz.Material(color=0.5))
    s.camera = rz.Camera.look_at((0, 0, 5), (0, 0, 0))
    _, warned = render_quiet(s)
    assert len(warned) == 1 and "every triangle was culled (render.cull: back)" in warned[0]


def test_cli_warning_line(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    Path("dark.yaml").write_text(TORUS % "lights: {}\n")
    res = CliRunner().invoke(cli, ["render", "dark.yaml", "-o", "dark.png", "-q"])
    assert res.exit_code == 0
    assert res.stderr.strip().splitlines()[-1].startswith("raster: warning: the scene has no light")
    Path("lit.yaml").write_text(TORUS % "")
    res = CliRunner().invoke(cli, ["render", "lit.yaml", "-o", "lit.png", "-q"])
    assert res.exit_code == 0 and "warning" not in res.stderr
    info = CliRunner().invoke(cli, ["info", "lit.yaml"])
    assert "default light rig" in info.stdout and "fitted to its bounds" in info.stdout


# ----------------------------------------------------------------------------- API traps

def test_model_classes_refuse_unknown_attributes():
    s = rz.Scene()
    with pytest.raises(AttributeError, match=r'Scene has no attribute "ambient" \(did you mean scene.lights.ambient\?\)'):
        s.ambient = 0.3
    with pytest.raises(AttributeError, match=r"scene.render.width"):
        s.width = 3
    for obj, name in ((rz.Camera(), "fvo"), (rz.Material(), "colour"), (rz.PointLight((0, 0, 0)), "pos"),
                      (rz.Mesh(np.zeros((3, 3)), [[0, 1, 2]]), "uv"), (rz.Texture(np.zeros((2, 2, 3))), "fliter")):
        with pytest.raises(AttributeError, match=f'has no attribute "{name}"'):
            setattr(obj, name, 1)
    s.lights.ambient = 0.2                        # declared attributes still work
    s.render.width = 32
    assert s.render.width == 32


def test_did_you_mean_for_constructor_keywords():
    with pytest.raises(rz.SceneError, match=r'Material: unknown keyword "shinyness" \(did you mean "shininess"\?\)'):
        rz.Material(shinyness=5)
    with pytest.raises(rz.SceneError, match=r'unknown keyword "uv" \(did you mean "uvs"\?\)'):
        rz.Mesh(np.zeros((3, 3)), [[0, 1, 2]], uv=np.zeros((3, 2)))
    assert not hasattr(rz.Mesh(np.zeros((3, 3)), [[0, 1, 2]]), "uv")   # one name: uvs
    with pytest.raises(rz.SceneError, match='unknown keyword "intensty"'):
        rz.PointLight(position=(0, 0, 0), intensty=3)


def test_scene_render_is_callable_and_render_takes_a_path(tmp_path):
    s = torus_scene()
    a = s.render()
    assert isinstance(a, rz.Frame) and s.render.width == 48
    b = rz.render(s)
    assert np.array_equal(a.color, b.color)
    p = tmp_path / "t.yaml"
    p.write_text(TORUS % "")
    c = rz.render(str(p))
    assert np.array_equal(c.color, rz.render(p).color) and c.color.shape == (32, 48, 3)
    with pytest.raises(TypeError, match="expected a Scene or a scene file path"):
        rz.render(42)


def test_material_color_takes_a_texture_mapping(tmp_path):
    import imageio.v3 as iio
    iio.imwrite(tmp_path / "t.png", np.full((4, 4, 3), 200, np.uint8))
    m = rz.Material(color={"file": str(tmp_path / "t.png"), "filter": "nearest"})
    assert m.color_source == "texture" and m.texture.filter == "nearest"
    m = rz.Material(color={"type": "checker", "scale": 4})
    assert m.texture.type == "checker" and m.texture.params["scale"] == 4
    with pytest.raises(rz.SceneError, match=r'unknown key "fiel" \(did you mean "file"\?\)'):
        rz.Material(color={"fiel": "t.png"})


def test_texture_refuses_a_file_that_is_not_an_image(tmp_path):
    (tmp_path / "notes.txt").write_text("hello")
    with pytest.raises(rz.SceneError, match=r'Texture\(path\): ".*notes.txt" is not an image file'):
        rz.Texture(tmp_path / "notes.txt")


def test_frame_save_repr_and_depth(tmp_path):
    import imageio.v3 as iio
    s = torus_scene(samples=4)
    f = rz.render(s)
    assert f.save(tmp_path / "a.png") == tmp_path / "a.png"
    assert np.array_equal(iio.imread(tmp_path / "a.png"), f.to_uint8())
    f.save(tmp_path / "a.npy")
    assert np.array_equal(np.load(tmp_path / "a.npy"), f.color)
    rz.write_image(tmp_path / "b.png", f)
    assert (tmp_path / "b.png").read_bytes() == (tmp_path / "a.png").read_bytes()
    r = repr(f)
    assert r.startswith("<Frame 48x32, 4 spp, ") and "samples covered" in r and "ms" in r and \
        "aovs: none" in r
    with pytest.raises(rz.RenderError, match="visibility=True"):
        f.depth
    g = rz.render(s, aovs=("depth",))
    assert "aovs: depth" in repr(g) and g.depth.max() > 0


def test_dir_shows_public_names_only():
    names = dir(rz)
    assert "importlib" not in names and "_importlib" not in names and "_env" not in names
    assert {"render", "Scene", "Camera", "warmup", "RenderWarning", "__version__"} <= set(names)


# ----------------------------------------------------------------------------- pipes

def _raster(args, cwd, stdin=None, env=None, timeout=120):
    e = {**os.environ, "PYTHONPATH": str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", ""),
         **(env or {})}
    return subprocess.run([sys.executable, "-m", "cli.main", *args], cwd=cwd, input=stdin,
                          capture_output=True, text=True, env=e, timeout=timeout)


def test_scene_from_stdin_and_process_substitution(tmp_path):
    text = TORUS % "lights: {ambient: 0.5}\n"
    (tmp_path / "s.yaml").write_text(text)
    r = _raster(["render", "-", "-o", "a.png", "-q"], tmp_path, stdin=text)
    assert r.returncode == 0, r.stderr
    r = subprocess.run(["bash", "-c", f"{sys.executable} -m cli.main render <(cat s.yaml) -o b.png -q"],
                       cwd=tmp_path, capture_output=True, text=True, timeout=120,
                       env={**os.environ, "PYTHONPATH": str(REPO)})
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "a.png").read_bytes() == (tmp_path / "b.png").read_bytes()
    big = "#" * (5 << 20)
    r = _raster(["render", "-", "-o", "c.png"], tmp_path, stdin=big)
    assert r.returncode == 2 and "read only up to 4.0 MiB" in r.stderr and "Traceback" not in r.stderr
    assert not (tmp_path / "c.png").exists()


def test_fifo_without_writer_cannot_hang(tmp_path):
    os.mkfifo(tmp_path / "f.yaml")
    r = _raster(["render", "f.yaml", "-o", "x.png"], tmp_path, env={"RASTER_PIPE_TIMEOUT": "0.3"},
                timeout=30)
    assert r.returncode == 2 and "no data from the pipe within 0.3 s" in r.stderr, r.stderr


def test_save_scene_keeps_the_defaults(tmp_path):
    s = torus_scene()
    rz.save_scene(s, tmp_path / "t.yaml")
    back = rz.load_scene(tmp_path / "t.yaml")
    assert defaults.camera_is_fitted(back) and defaults.lights_are_default(back)
    s = torus_scene(lights=[])
    s.camera = rz.Camera.look_at((0, 0, 6), (0, 0, 0))
    rz.save_scene(s, tmp_path / "u.yaml")
    back = rz.load_scene(tmp_path / "u.yaml")
    assert not defaults.camera_is_fitted(back) and not defaults.lights_are_default(back)


# ----------------------------------------------------------------------------- cold start from Python

PROGRESS = """
import logging, sys
records = []
class H(logging.Handler):
    def emit(self, r):
        records.append(r.getMessage())
logging.getLogger("rasterizer").addHandler(H())
logging.getLogger("rasterizer").setLevel(logging.INFO)
import rasterizer as rz
from rasterizer.frame import progress
progress.cache_is_cold = lambda: True      # kernels load from the (warm) cache: counted as well
f = rz.render(rz.load_scene(sys.argv[1]))
used = len({k.split("(")[0] for k in f.stats["kernels"]})
print(records[0]); print(records[-2]); print(records[-1]); print(used)
print(rz.warmup([sys.argv[1]], helper=False)["scenes"])
"""


@pytest.mark.parametrize("scene", [None, "scenes/lights.yaml"])
def test_api_reports_cold_start_with_the_right_total(tmp_path, scene):
    """From Python, the first frame on a cold cache logs "compiling N kernels" and one record
    per kernel, N right from the start (the clipping and shadow passes counted too)."""
    (tmp_path / "s.yaml").write_text(TORUS % "")
    path = str(REPO / scene) if scene else str(tmp_path / "s.yaml")
    r = subprocess.run([sys.executable, "-c", PROGRESS, path], capture_output=True, text=True,
                       timeout=300, env={**os.environ, "PYTHONPATH": str(REPO),
                                         "RASTER_PRECOMPILE": "0"})
    assert r.returncode == 0, r.stderr
    first, last_kernel, done, used, warmed = r.stdout.split("\n")[:5]
    n = int(first.split()[1])
    assert first.startswith(f"compiling {n} kernels (first run") and n == int(used)
    assert last_kernel.startswith(f"kernel {n}/{n} ")
    assert done.startswith(f"compiled {n} kernels in") and warmed == "1"


# ----------------------------------------------------------------------------- Spot, package name

def test_spot_ships_with_the_package(tmp_path):
    """Without RASTER_ASSETS the Spot scenes load the packaged mesh and texture (the same bytes
    as Crane's files), and the height map is the generated stand-in the script makes."""
    from rasterizer.scene.asset_paths import GENERATED, PACKAGED_ASSETS
    env = {k: v for k, v in os.environ.items() if k != "RASTER_ASSETS"}
    r = subprocess.run([sys.executable, "-c", "import rasterizer as rz; "
                        "s = rz.load_scene('scenes/games101/displacement.yaml'); "
                        "print(s.objects[0].source); print(s.textures['hmap'].path); "
                        "print(rz.asset_path('spot/spot_texture.png'))"],
                       cwd=REPO, capture_output=True, text=True, timeout=120,
                       env={**env, "PYTHONPATH": str(REPO)})
    assert r.returncode == 0, r.stderr
    mesh, hmap, tex = r.stdout.split()
    assert Path(mesh) == PACKAGED_ASSETS / "spot" / "spot_triangulated_good.obj"
    assert Path(hmap) == GENERATED[0] and Path(tex) == PACKAGED_ASSETS / "spot" / "spot_texture.png"
    assert "public domain" in (PACKAGED_ASSETS / "spot" / "LICENSE-spot.txt").read_text()
    with pytest.raises(rz.SceneError, match=r'asset file not found: "spot/nope.png"; looked in: .*RASTER_ASSETS'):
        rz.asset_path("spot/nope.png")


def test_generated_height_map_matches_its_script():
    import imageio.v3 as iio
    sys.path.insert(0, str(REPO / "scripts"))
    try:
        import make_spot_hmap
    finally:
        sys.path.pop(0)
    want = make_spot_hmap.image().astype(np.float64)
    got = iio.imread(REPO / "rasterizer" / "data" / "assets" / "spot" / "hmap.jpg").astype(np.float64)
    assert got.shape == want.shape == (800, 800, 3)
    assert np.abs(got - want).mean() < 6.0       # JPEG quality 90, 4:4:4, of thin stone borders
    assert np.corrcoef(got.ravel(), want.ravel())[0, 1] > 0.95
    assert np.allclose(want.reshape(-1, 3).mean(axis=0), (127.5, 127.5, 213), atol=3)


def test_distribution_name():
    import tomllib
    meta = tomllib.loads((REPO / "pyproject.toml").read_text())
    assert meta["project"]["name"] == "raster-games101"
    assert meta["project"]["scripts"] == {"raster": "cli.main:main"}
    assert "data/assets/spot/*" in meta["tool"]["setuptools"]["package-data"]["rasterizer"]
    from cli import main
    assert main.DISTRIBUTION == "raster-games101"
    assert "raster-games101" in (REPO / "README.md").read_text()
