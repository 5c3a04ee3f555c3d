"""The `raster` command line: exit codes, one-line errors, JSON schemas, outputs left behind.

Renders are tiny (<= 64x48) and share one material setup so that few kernel variants are needed.
"""
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import imageio.v3 as iio
import numpy as np
import pytest
from click.testing import CliRunner

import rasterizer
from cli.main import cli

REPO = Path(__file__).resolve().parents[1]

TINY = """\
render: {width: 32, height: 24, samples: 1, output: tiny.png}
camera: {eye: [0, 0, 4], target: [0, 0, 0], fov: 45}
lights:
  ambient: 0.2
  points:
    - {position: [2, 3, 4], intensity: 20}
materials:
  m: {shader: blinn_phong, color: [0.8, 0.3, 0.2], ks: 0.5, shininess: 30}
objects:
  - name: ball
    primitive: {type: uv_sphere, radius: 1, segments: 16, rings: 8}
    material: m
"""

BROKEN = """\
objects:
  - primitive: {type: cube}
    material: {shader: phong}
"""

MISSING_ASSET = """\
render: {width: 32, height: 24}
objects:
  - mesh: nowhere/missing_mesh.obj
"""


@pytest.fixture(autouse=True)
def _no_first_run_note(monkeypatch):
    """The cold-cache note is printed once per process; keep it out of the stderr assertions."""
    from cli import common
    monkeypatch.setattr(common, "_compile_note_done", True)


def run(*args, **kw):
    return CliRunner().invoke(cli, [str(a) for a in args], catch_exceptions=False, **kw)


def assert_one_line_error(res, code, *needles):
    assert res.exit_code == code, (res.exit_code, res.stdout, res.stderr)
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1, res.stderr
    assert lines[0].startswith("raster: error: "), lines[0]
    assert "Traceback" not in res.stderr
    for n in needles:
        assert n in lines[0], lines[0]


@pytest.fixture
def tiny(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    p = tmp_path / "tiny.yaml"
    p.write_text(TINY)
    return p


# ----------------------------------------------------------------------------- top level

def test_version_and_help():
    res = run("--version")
    assert res.exit_code == 0
    assert res.stdout.strip() == f"raster {rasterizer.__version__}"
    res = run("--help")
    assert res.exit_code == 0
    for c in ("render", "info", "compare", "turntable", "render-batch", "golden", "warmup", "cache",
              "_RASTER_COMPLETE=bash_source"):
        assert c in res.stdout
    for c in ("render", "info", "compare", "turntable", "render-batch", "golden", "warmup", "cache"):
        assert run(c, "--help").exit_code == 0


def test_unknown_command_and_option_are_usage_errors():
    assert_one_line_error(run("nosuch"), 2, "nosuch")
    assert_one_line_error(run("render", "--bogus"), 2, "--bogus")


# ----------------------------------------------------------------------------- render

def test_render_tiny_scene(tiny):
    res = run("render", tiny, "-o", "out.png")
    assert res.exit_code == 0, res.stderr
    img = iio.imread("out.png")
    assert img.shape == (24, 32, 3) and img.dtype == np.uint8
    assert img.max() > 0                       # the ball is visible
    line = res.stdout.strip()
    assert len(line.splitlines()) == 1
    for s in ("32x24", "1 spp", "triangles", "samples covered", "frame", "JIT compile", "out.png"):
        assert s in line


def test_render_output_gets_the_usual_file_mode(tiny):
    mask = os.umask(0o022)
    try:
        assert run("render", tiny, "-o", "m.png", "--aov", "depth", "-q").exit_code == 0
    finally:
        os.umask(mask)
    for f in ("m.png", "m.depth.png", "m.depth.npy"):
        assert (tiny.parent / f).stat().st_mode & 0o777 == 0o644, f


def test_render_default_output_comes_from_the_scene(tiny):
    res = run("render", tiny, "-q")
    assert res.exit_code == 0, res.stderr
    assert res.stdout == ""
    assert iio.imread("tiny.png").shape == (24, 32, 3)


def test_render_default_scene_with_size_sugar(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    res = run("render", "--width", 48, "--height", 32, "--samples", 1, "-o", "d.png")
    assert res.exit_code == 0, res.stderr
    assert iio.imread("d.png").shape == (32, 48, 3)


def test_render_set_override_and_npy_output(tiny):
    res = run("render", tiny, "--set", "render.width=40", "--set", "render.background=[1, 0, 0]",
              "-o", "o.npy")
    assert res.exit_code == 0, res.stderr
    a = np.load("o.npy")
    assert a.shape == (24, 40, 3) and a.dtype == np.float32
    assert np.allclose(a[0, 0], [1, 0, 0])     # corner = background


def test_render_json_schema_and_aovs(tiny):
    res = run("render", tiny, "-o", "j.png", "--json", "--aov", "depth,triangle_id", "--aov", "normal")
    assert res.exit_code == 0, res.stderr
    d = json.loads(res.stdout)
    assert d["output"] == "j.png" and d["scene"].endswith("tiny.yaml")
    assert (d["width"], d["height"], d["samples"]) == (32, 24, 1)
    st = d["stats"]
    for k, t in [("triangles_in", int), ("samples_covered", int), ("samples_shaded", int),
                 ("jit_compile_s", (int, float)), ("jit_cache_load_s", (int, float)), ("kernels", list),
                 ("effects", dict), ("stages_run", list), ("threads", int), ("timings", dict)]:
        assert isinstance(st[k], t), k
    assert isinstance(st["timings"]["frame"], float)
    assert "stages" in st["effects"]
    assert set(d["aov_outputs"]) == {"depth", "triangle_id", "normal"}
    for name, paths in d["aov_outputs"].items():
        assert paths["png"] == f"j.{name}.png" and paths["npy"] == f"j.{name}.npy"
        assert iio.imread(paths["png"]).shape == (24, 32, 3)
    depth = np.load("j.depth.npy")
    tid = np.load("j.triangle_id.npy")
    assert depth.shape == (24, 32) and tid.shape == (24, 32)
    assert ((depth > 0) == (tid > 0)).all() and (tid > 0).any()
    assert np.load("j.normal.npy").shape == (24, 32, 3)


def test_render_explain(tiny):
    res = run("render", tiny, "-o", "e.png", "--explain")
    assert res.exit_code == 0, res.stderr
    out = res.stdout
    assert "effect set:" in out and "shader blinn_phong" in out
    assert "stages that will run:" in out and "vertex" in out
    assert "kernel variants used" in out and "tiles.tiles_worker(" in out


@pytest.mark.parametrize("args, code, needle", [
    (["missing.yaml"], 2, "missing.yaml: scene file not found"),
    (["broken.yaml"], 2, "broken.yaml:3: objects[0].material.shader:"),
    (["tiny.yaml", "--set", "camera.fov=high"], 2, "camera.fov"),
    (["tiny.yaml", "--set", "nonsense"], 2, "bad --set override"),
    (["tiny.yaml", "--set", "camra.fov=3"], 2, 'did you mean "camera"'),
    (["tiny.yaml", "--width", "0"], 2, "--width"),
    (["tiny.yaml", "-o", "x.bmp"], 2, ".bmp"),
    (["tiny.yaml", "--aov", "colour"], 2, "unknown AOV 'colour'"),
    (["tiny.yaml", "-o", "no/such/dir/x.png"], 1, "does not exist"),
    (["tiny.yaml", "--set", "render.output=x.gif"], 2, ".gif"),     # unsupported type: usage
])
def test_render_bad_input_one_line_no_output(tiny, args, code, needle):
    (tiny.parent / "broken.yaml").write_text(BROKEN)
    before = set(os.listdir(tiny.parent))
    res = run("render", *args)
    assert_one_line_error(res, code, needle)
    assert res.stdout == ""
    assert set(os.listdir(tiny.parent)) == before       # nothing written, no temp files


def test_render_exr_without_a_plugin_fails_before_rendering(tiny, monkeypatch):
    from cli import cmd_render
    try:
        cmd_render.check_exr_support(Path("probe.exr"))
    except rasterizer.RenderError:
        pass
    else:
        pytest.skip("an EXR-capable imageio plugin is installed")
    monkeypatch.setattr(rasterizer.Renderer, "render", lambda *a, **k: pytest.fail("rendered"))
    before = set(os.listdir(tiny.parent))
    assert_one_line_error(run("render", tiny, "-o", "t.exr"), 1, "t.exr: cannot write EXR here")
    assert set(os.listdir(tiny.parent)) == before


def test_debug_shows_traceback(tiny):
    res = run("--debug", "render", tiny, "--set", "nonsense")
    assert res.exit_code == 2
    assert "Traceback" in res.stderr
    assert res.stderr.strip().splitlines()[-1].startswith("raster: error: bad --set override")


@pytest.mark.parametrize("exc, code, message", [
    (rasterizer.RenderError("texture vanished", file="t.png"), 1, "raster: error: t.png: texture vanished"),
    (KeyboardInterrupt(), 130, "raster: interrupted"),
])
def test_failure_during_render_leaves_existing_output(tiny, monkeypatch, exc, code, message):
    out = tiny.parent / "keep.png"
    out.write_bytes(b"previous image")

    def boom(self, *a, **k):
        raise exc
    monkeypatch.setattr(rasterizer.Renderer, "render", boom)
    before = set(os.listdir(tiny.parent))
    res = run("render", tiny, "-o", out, "--aov", "depth")
    assert res.exit_code == code
    assert res.stderr.strip() == message
    assert "Traceback" not in res.stderr
    assert out.read_bytes() == b"previous image"
    assert set(os.listdir(tiny.parent)) == before


def test_failure_while_writing_leaves_no_partial_set(tiny, monkeypatch):
    """An error after the colour image was staged (while writing an AOV) commits nothing."""
    from rasterizer.frame import output
    out = tiny.parent / "keep.png"
    out.write_bytes(b"previous image")

    def full_disk(path, arr):
        raise OSError(28, "No space left on device", str(path))
    monkeypatch.setattr(output, "save_array", full_disk)
    before = set(os.listdir(tiny.parent))
    res = run("render", tiny, "-o", out, "--aov", "depth")
    assert_one_line_error(res, 1, "No space left on device")
    assert out.read_bytes() == b"previous image"
    assert set(os.listdir(tiny.parent)) == before


def test_scene_error_leaves_existing_output(tiny):
    out = tiny.parent / "keep.png"
    out.write_bytes(b"previous image")
    res = run("render", tiny, "-o", out, "--set", "render.samples=3")
    assert_one_line_error(res, 2, "render.samples")
    assert out.read_bytes() == b"previous image"


def test_cold_cache_detection(tmp_path, monkeypatch):
    from cli import common
    from rasterizer.core import env as _env
    monkeypatch.setattr(_env, "CACHE_DIR", str(tmp_path))
    assert common.cache_is_cold()
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "mod.f-1.py311.nbi").write_bytes(b"")
    assert not common.cache_is_cold()


def test_first_run_note_on_cold_cache(tiny, monkeypatch):
    from cli import common
    from rasterizer.core import jit
    monkeypatch.setattr(common, "_compile_note_done", False)
    monkeypatch.setattr(common, "cache_is_cold", lambda: True)
    monkeypatch.setattr(jit, "seen", lambda: {})
    monkeypatch.setenv("RASTER_PRECOMPILE", "0")
    res = run("render", tiny, "-o", "n.png")
    assert res.exit_code == 0
    first, *done = res.stderr.splitlines()
    assert first == "compiling kernels (first run, cached afterwards)…"
    # then how many kernels it took (none when this process had them all loaded already)
    assert len(done) <= 1 and all(re.fullmatch(r"compiled \d+ kernels in [\d.]+ s", d) for d in done)
    res = run("render", tiny, "-o", "n.png")          # once per process
    assert res.stderr == ""


def test_cold_cache_starts_the_helper_with_the_scenes_to_render(tiny, monkeypatch):
    """On a cold cache the shading half is handed to a helper process (rasterizer.frame.precompile)
    with exactly the scene, overrides and asset folders about to be rendered."""
    from cli import common
    from rasterizer.core import jit
    from rasterizer.frame import precompile
    started = []
    monkeypatch.setattr(common, "_compile_note_done", False)
    monkeypatch.setattr(common, "cache_is_cold", lambda: True)
    monkeypatch.setattr(jit, "seen", lambda: {})
    monkeypatch.setattr(precompile, "start", lambda specs: started.append(specs) or object())
    res = run("render", tiny, "-o", "n.png", "--set", "render.width=20", "--assets", tiny.parent)
    assert res.exit_code == 0, res.stderr
    assert res.stderr.splitlines()[0] == ("compiling kernels (first run, cached afterwards; "
                                          "shading kernels in a helper process)…")
    assert started == [[(str(tiny), ["render.width=20"], (str(tiny.parent),))]]


# ----------------------------------------------------------------------------- info

def test_info_text_and_json(tiny):
    res = run("info", tiny)
    assert res.exit_code == 0, res.stderr
    out = res.stdout
    for s in ("render: 32x24, 1 spp", "camera: perspective", "lights: ambient", "1 point light",
              "objects: 1 (", "ball: primitive:uv_sphere", "attributes [normals, uvs]",
              "m: blinn_phong", "textures: 0", "effects:", "stages:", "shade[blinn_phong]"):
        assert s in out, s
    res = run("info", tiny, "--json", "--set", "render.width=10")
    assert res.exit_code == 0, res.stderr
    d = json.loads(res.stdout)
    for k in ("file", "render", "camera", "lights", "meshes", "objects", "materials", "textures",
              "totals", "effects"):
        assert k in d, k
    assert d["render"]["width"] == 10
    o = d["objects"][0]
    assert o["name"] == "ball" and isinstance(o["triangles"], int) and o["triangles"] > 0
    assert d["totals"]["triangles"] == o["triangles"]
    assert isinstance(d["effects"]["stages"], list) and d["effects"]["samples"] == 1


def test_info_default_scene_and_errors(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    res = run("info")
    assert res.exit_code == 0 and "texture" in res.stdout
    (tmp_path / "broken.yaml").write_text(BROKEN)
    assert_one_line_error(run("info", "broken.yaml"), 2, "broken.yaml:3:")


# ----------------------------------------------------------------------------- compare

@pytest.fixture
def images(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    rng = np.random.default_rng(1)
    a = rng.integers(0, 256, (24, 32, 3), dtype=np.uint8)
    b = a.copy()
    b[5, 7, 1] = (int(b[5, 7, 1]) + 10) % 256
    iio.imwrite("a.png", a)
    iio.imwrite("a2.png", a)
    iio.imwrite("b.png", b)
    iio.imwrite("small.png", a[:, :16])
    np.save("a.npy", a.astype(np.float64) / 255)
    return a, b


def test_compare_identical(images):
    res = run("compare", "a.png", "a2.png")
    assert res.exit_code == 0
    assert "PSNR inf dB" in res.stdout and "ok" in res.stdout
    assert run("compare", "a.png", "a.npy").exit_code == 0     # 8-bit read as [0, 1]


def test_compare_one_changed_pixel(images):
    assert run("compare", "a.png", "b.png").exit_code == 1                       # strict default
    assert run("compare", "a.png", "b.png", "--max-pixels", 0).exit_code == 1
    assert run("compare", "a.png", "b.png", "--max-pixels", 1).exit_code == 0
    assert run("compare", "a.png", "b.png", "--max-rmse", 1e-4).exit_code == 1
    assert run("compare", "a.png", "b.png", "--max-rmse", 0.01).exit_code == 0
    assert run("compare", "a.png", "b.png", "--min-psnr", 70).exit_code == 1
    assert run("compare", "a.png", "b.png", "--min-psnr", 50).exit_code == 0
    assert run("compare", "a.png", "b.png", "--threshold", 0.05).exit_code == 0  # 10/255 < 0.05


def test_compare_json_and_diff(images):
    res = run("compare", "a.png", "b.png", "--json", "--diff", "d.png")
    assert res.exit_code == 1
    d = json.loads(res.stdout)
    assert d["pixels_over"] == 1 and d["pixels"] == 24 * 32
    assert d["max_abs"] == pytest.approx(10 / 255)
    assert d["rmse"] == pytest.approx(np.sqrt((10 / 255) ** 2 / (24 * 32 * 3)))
    assert isinstance(d["psnr"], float) and d["ok"] is False and d["failures"]
    assert d["diff"] == "d.png"
    pic = iio.imread("d.png")
    heat = pic[:24, :32]                          # the map; below it a labelled colour scale
    changed = np.argwhere(np.any(heat != heat[0, 0], axis=2) & (heat.max(axis=2) > 80))
    assert changed.tolist() == [[5, 7]]
    from rasterizer.core import metrics
    bar = pic[24 + 4: 24 + 14, 4: pic.shape[1] - 4]     # the ramp from 0 to the largest error
    assert pic.shape[0] > 24 + 14 and np.array_equal(bar[0], bar[-1])
    np.testing.assert_allclose(bar[5, [0, -1]] / 255.0, metrics.error_colors([0.0, 1.0]), atol=0.01)
    assert np.array_equal(heat[5, 7], np.uint8(metrics.error_colors(1.0) * 255 + 0.5))
    d = json.loads(run("compare", "a.png", "a2.png", "--json").stdout)
    assert d["psnr"] is None and d["identical"] is True and d["ok"] is True   # inf -> null


@pytest.mark.parametrize("args, needle", [
    (["a.png", "nope.png"], "nope.png: file not found"),
    (["a.png", "small.png"], "shape mismatch: 32x24x3 vs 16x24x3"),
    (["a.png", "tiny.txt"], "tiny.txt: cannot read image"),
    (["a.png", "a2.png", "--diff", "d.jpg"], "d.jpg"),
])
def test_compare_bad_input(images, args, needle):
    Path("tiny.txt").write_text("not an image")
    before = set(os.listdir("."))
    assert_one_line_error(run("compare", *args), 2, needle)
    assert set(os.listdir(".")) == before


# ----------------------------------------------------------------------------- turntable

def test_turntable_gif(tiny):
    res = run("turntable", tiny, "--frames", 3, "-o", "spin.gif", "--fps", 10)
    assert res.exit_code == 0, res.stderr
    frames = iio.imread("spin.gif", index=None)
    assert frames.shape[:3] == (3, 24, 32)
    assert "3 frames 32x24" in res.stdout
    assert not (frames[0] == frames[1]).all()     # the camera moved


def test_turntable_orbit_keeps_distance_and_height():
    from rasterizer.core.transforms import orbit_eye
    e = orbit_eye([0, 2, 5], [0, 1, 0], [0, 1, 0], np.pi / 2)
    assert np.allclose(e, [5, 2, 0])              # counter-clockwise seen from +Y
    assert np.allclose(orbit_eye([1, 2, 3], [0, 0, 0], [0, 1, 0], 2 * np.pi), [1, 2, 3])


def test_turntable_bad_output(tiny):
    import importlib.util
    assert_one_line_error(run("turntable", tiny, "--frames", 2, "-o", "spin.avi"), 2, ".avi")
    if importlib.util.find_spec("imageio_ffmpeg") is None:
        assert_one_line_error(run("turntable", tiny, "--frames", 2, "-o", "spin.mp4"), 1,
                              "imageio-ffmpeg")
    assert not Path("spin.mp4").exists()
    res = run("turntable", tiny, "-o", "spin.gif")              # --frames defaults to 36
    assert res.exit_code == 0 and res.stdout.startswith("36 frames"), res.stdout + res.stderr
    assert_one_line_error(run("turntable", tiny, "--frames", 0, "-o", "spin.gif"), 2, "--frames")


def test_help_shows_no_empty_ranges():
    """Options without bounds do not print click's "[x<=None]"; the turntable shows its default."""
    for cmd in (["compare"], ["turntable"], ["golden"]):
        res = run(*cmd, "--help")
        assert res.exit_code == 0 and "None]" not in res.stdout, res.stdout
    assert "[default: 36;" in run("turntable", "--help").stdout


def test_warmup_says_which_scenes_folder(tmp_path, monkeypatch):
    """Run from a folder without scenes/, warmup says it used the checkout's (issue 27)."""
    monkeypatch.chdir(tmp_path)
    import cli.cmd_render as cr
    from cli import common
    monkeypatch.setattr(cr, "find_scenes", lambda d: [])          # render only the built-in
    res = run("warmup", "--json")
    assert res.exit_code == 0, res.stderr
    assert (f"under {common.repo_root_guess() / 'scenes'} (the checkout's scenes/: there is no "
            f"scenes/ folder here)") in res.stderr, res.stderr


# ----------------------------------------------------------------------------- render-batch

def test_render_batch_continues_past_failures(tiny):
    (tiny.parent / "broken.yaml").write_text(BROKEN)
    other = tiny.parent / "other.yaml"
    other.write_text(TINY.replace("[0.8, 0.3, 0.2]", "[0.2, 0.3, 0.8]"))
    res = run("render-batch", tiny, "broken.yaml", other, "--out-dir", "out")
    assert res.exit_code == 1
    assert (tiny.parent / "out" / "tiny.png").is_file()
    assert (tiny.parent / "out" / "other.png").is_file()
    assert not (tiny.parent / "out" / "broken.png").exists()
    out = res.stdout
    assert "FAILED" in out and "broken.yaml:3: objects[0].material.shader" in out
    assert "2 rendered, 1 failed" in out
    res = run("render-batch", tiny, "broken.yaml", "--out-dir", "out2", "--json", "--width", 20)
    assert res.exit_code == 1
    d = json.loads(res.stdout)
    assert (d["ok"], d["failed"]) == (1, 1)
    ok, bad = d["results"]
    assert ok["ok"] is True and ok["width"] == 20 and ok["output"].endswith("tiny.png")
    assert bad["ok"] is False and bad["exit_code"] == 2 and "phong" in bad["error"]
    assert run("render-batch", tiny, "--out-dir", "out3").exit_code == 0


# ----------------------------------------------------------------------------- golden

def test_golden_check_update_cycle(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "scenes" / "sub").mkdir(parents=True)
    (tmp_path / "scenes" / "sub" / "tiny.yaml").write_text(
        TINY.replace("width: 32, height: 24", "width: 64, height: 48"))
    (tmp_path / "scenes" / "needs_asset.yaml").write_text(MISSING_ASSET)
    args = ["--width", 32]
    res = run("golden", "check", *args)
    assert res.exit_code == 1 and "no golden image" in res.stdout
    assert "(run 'raster golden update --width 32')" in res.stdout    # the options echoed back
    res = run("golden", "check", "--scenes", "scenes", "--golden-dir", "my goldens", "--no-builtin")
    assert ("(run 'raster golden update --scenes scenes --golden-dir 'my goldens' --no-builtin')"
            in res.stdout), res.stdout
    res = run("golden", "update", *args)
    assert res.exit_code == 0, res.stdout + res.stderr
    golden = tmp_path / "tests" / "golden" / "sub__tiny.png"
    assert iio.imread(golden).shape == (24, 32, 3)           # 32 wide, aspect kept
    assert "skipped" in res.stdout and "needs_asset.yaml" in res.stdout
    assert not (tmp_path / "tests" / "golden" / "needs_asset.png").exists()
    # in your own folder the built-in scene is left out unless asked for (issue 27)
    assert not (tmp_path / "tests" / "golden" / "default.png").exists()
    res = run("golden", "check", *args, "--json")
    assert res.exit_code == 0, res.stdout
    d = json.loads(res.stdout)
    assert (d["ok"], d["failed"], d["skipped"]) == (1, 0, 1)
    assert run("golden", "update", *args, "--builtin").exit_code == 0
    assert (tmp_path / "tests" / "golden" / "default.png").is_file()
    d = json.loads(run("golden", "check", *args, "--json").stdout)    # default.png there: checked
    assert (d["ok"], d["failed"], d["skipped"]) == (2, 0, 1)
    # break the golden: check fails and writes actual + diff images
    g = iio.imread(golden)
    g[:12] = 255 - g[:12]
    iio.imwrite(golden, g)
    res = run("golden", "check", *args)
    assert res.exit_code == 1 and "failed" in res.stdout
    fails = tmp_path / "tests" / "_failures"
    assert (fails / "sub__tiny.diff.png").is_file() and (fails / "sub__tiny.actual.png").is_file()
    assert run("golden", "check", "--scenes", "nowhere").exit_code == 2


# ----------------------------------------------------------------------------- warmup

def test_warmup(tiny):
    res = run("warmup", tiny, "--json")
    assert res.exit_code == 0, res.stderr
    d = json.loads(res.stdout)
    assert d["cache_dir"] == rasterizer.core.env.CACHE_DIR
    assert d["scenes"] == [str(tiny)] and d["failed"] == []
    assert isinstance(d["compile_s"], (int, float)) and isinstance(d["cache_load_s"], (int, float))
    res = run("warmup", tiny)
    assert "cache dir:" in res.stdout and "kernel variants:" in res.stdout


# ----------------------------------------------------------------------------- real processes

def _env():
    env = dict(os.environ)
    env["PYTHONPATH"] = str(REPO) + os.pathsep + env.get("PYTHONPATH", "")
    env.pop("NO_COLOR", None)
    return env


def _raster(*args, cwd, env=None):
    return subprocess.run([sys.executable, "-m", "cli.main", *map(str, args)], cwd=cwd,
                          env=env or _env(), capture_output=True, text=True, timeout=300)


def test_subprocess_render_and_errors(tiny):
    p = _raster("render", tiny, "-o", "sub.png", cwd=tiny.parent)
    assert p.returncode == 0, p.stderr
    assert "32x24" in p.stdout and iio.imread(tiny.parent / "sub.png").shape == (24, 32, 3)
    p = _raster("render", tiny, "--set", "camera.near=-1", "-o", "never.png", cwd=tiny.parent)
    assert p.returncode == 2
    assert p.stderr.count("\n") == 1 and p.stderr.startswith("raster: error: ")
    assert "camera.near" in p.stderr and "Traceback" not in p.stderr
    assert not (tiny.parent / "never.png").exists()


def test_subprocess_version_and_completion(tmp_path):
    p = _raster("--version", cwd=tmp_path)
    assert p.returncode == 0 and p.stdout.strip() == f"raster {rasterizer.__version__}"
    env = _env()
    env["_RASTER_COMPLETE"] = "bash_source"
    p = _raster(cwd=tmp_path, env=env)
    assert p.returncode == 0 and "_raster_completion" in p.stdout
