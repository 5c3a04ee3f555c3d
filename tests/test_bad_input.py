"""Bad inputs end to end through the `raster` CLI (cli.main:main): click's CliRunner for most, real
`python -m cli.main` subprocesses for a few, and a real SIGINT during a long render.

Every case asserts:
  * the exit status: 2 for usage and scene errors, 1 for runtime failures (130 for Ctrl-C);
  * exactly one line on stderr, ``raster: error: ...``, naming the file / key / value and what is
    allowed (the case's `needles`); nothing on stdout; no "Traceback" anywhere;
  * no partial output: the folder holds exactly the files it held before (no output, no temp
    files), and an existing output file is left byte-identical.

Hostile input (issue 17) ends the file: alias bombs, huge and deep YAML, devices and FIFOs
anywhere a file is read, numbers no float can hold, paths outside the scene under --confine, mesh
files that trimesh would read wrongly, and scenes over the memory budget. Cases that could hang or
allocate if they regressed run in real processes with a timeout and a bound on the child's peak
RSS (os.wait4's resource usage of that child).

Unwritable outputs: the tests run as root, and root ignores permission bits (chmod 0o555 does not
stop it), so an unwritable folder is simulated with /proc (a kernel filesystem where files cannot
be created) and with a regular file used as a folder ("scene.yaml/out.png").
"""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import imageio.v3 as iio
import numpy as np
import pytest
from click.testing import CliRunner

from cli.main import cli
from raster_helpers import gltf_one_buffer

REPO = Path(__file__).resolve().parents[1]
DIR = object()          # marker in Bad.files: create a directory
FIFO = object()         # ... a named pipe (reading it would block forever)


@dataclass
class Sparse:           # ... a sparse file of this many bytes (nothing written)
    size: int


@dataclass
class Link:             # ... a symlink to this path (relative to the case folder)
    target: str

SCENE = """\
render: {width: 8, height: 8, samples: 1}
camera: {eye: [0, 0, 4], target: [0, 0, 0]}
objects:
  - primitive: {type: cube}
"""


def tex_scene(file):
    return ("render: {width: 8, height: 8}\nobjects:\n  - primitive: {type: cube}\n"
            f"    material: {{shader: color, color: {{type: image, file: {file}}}}}\n")


def mesh_scene(file):
    return f"render: {{width: 8, height: 8}}\nobjects:\n  - mesh: {file}\n"


@dataclass
class Bad:
    name: str
    files: dict                     # relative path -> str | bytes | DIR
    args: list                      # after `raster render`
    code: int
    needles: tuple                  # substrings of the one stderr line
    out: str | None = "out.png"     # -o OUT (pre-existing, must survive); None: args have it
    xfail: str | None = None
    command: str = "render"

    def __str__(self):
        return self.name


CORRUPT_PNG = b"\x89PNG\r\n\x1a\n" + b"\x00\x00\x00\rIHDR" + b"garbage" * 20
CORRUPT_JPG = b"\xff\xd8\xff\xe0\x00\x10JFIF\x00" + b"garbage" * 20

CASES = [
    # --------------------------------------------------------------- scene file (exit 2)
    Bad("malformed_yaml", {"s.yaml": "render: {width: 8\nobjects: [\n"}, ["s.yaml"], 2,
        ("s.yaml:2", "invalid YAML")),
    Bad("scene_is_a_list", {"s.yaml": "- render\n- objects\n"}, ["s.yaml"], 2,
        ("s.yaml:1", "expected a mapping at the top level", "got a list")),
    Bad("empty_scene_file", {"s.yaml": ""}, ["s.yaml"], 2,
        ("s.yaml", "the scene is empty", '"objects"')),
    Bad("scene_file_missing", {}, ["nowhere.yaml"], 2, ("nowhere.yaml", "scene file not found")),
    Bad("scene_not_utf8", {"s.yaml": b"\xff\xfe\x00\x80garbage"}, ["s.yaml"], 2,
        ("s.yaml", "not UTF-8")),
    Bad("scene_is_a_directory", {"sdir": DIR}, ["sdir"], 2, ("sdir", "is a directory")),
    Bad("scene_path_empty", {}, [""], 2, ("scene", "empty")),
    Bad("yaml_python_tag_refused", {"s.yaml": "render: !!python/object:os.system {}\nobjects: []\n"},
        ["s.yaml"], 2, ("s.yaml:1", "invalid YAML", "python/object")),
    Bad("duplicate_key", {"s.yaml": "render: {width: 8}\nrender: {width: 9}\nobjects: []\n"},
        ["s.yaml"], 2, ("s.yaml:2", 'duplicate key "render"')),
    Bad("unknown_top_level_key", {"s.yaml": "rendr: {width: 8}\nobjects: []\n"}, ["s.yaml"], 2,
        ("s.yaml:1", "rendr", 'did you mean "render"', "allowed:")),
    Bad("unknown_nested_key", {"s.yaml": "render: {widht: 8}\nobjects: []\n"}, ["s.yaml"], 2,
        ("render.widht", 'did you mean "width"', "allowed:")),
    Bad("wrong_type_width", {"s.yaml": "render: {width: abc}\nobjects: []\n"}, ["s.yaml"], 2,
        ("s.yaml:1", "render.width", "expected an integer 1..16384", '"abc"')),
    Bad("wrong_type_objects_mapping", {"s.yaml": "objects: {a: 1}\n"}, ["s.yaml"], 2,
        ("objects", "expected a list of objects", "mapping")),
    Bad("negative_resolution", {"s.yaml": "render: {width: -3}\nobjects: []\n"}, ["s.yaml"], 2,
        ("render.width", "1..16384", "-3")),
    Bad("samples_3", {"s.yaml": "render: {samples: 3}\nobjects: []\n"}, ["s.yaml"], 2,
        ("render.samples", "one of 1, 4, 8, 16, 64", "got 3")),
    Bad("fov_0", {"s.yaml": "camera: {fov: 0}\nobjects: []\n"}, ["s.yaml"], 2,
        ("camera.fov", "> 0 and < 180", "got 0")),
    Bad("fov_nan", {"s.yaml": "camera: {fov: .nan}\nobjects: []\n"}, ["s.yaml"], 2,
        ("camera.fov", "NaN")),
    Bad("unknown_material_name",
        {"s.yaml": "materials: {red: {color: [1, 0, 0]}}\nobjects:\n  - primitive: {type: cube}\n"
                   "    material: rde\n"}, ["s.yaml"], 2,
        ("s.yaml:4", 'unknown material "rde"', 'did you mean "red"')),
    # --------------------------------------------------------------- assets
    Bad("missing_mesh_file", {"s.yaml": mesh_scene("nope.obj")}, ["s.yaml"], 2,
        ("s.yaml:3", "objects[0].mesh", '"nope.obj"', "not found", "--assets")),
    Bad("missing_texture_file", {"s.yaml": tex_scene("nope.png")}, ["s.yaml"], 2,
        ("objects[0].material.color.file", '"nope.png"', "not found")),
    Bad("mesh_path_is_a_directory", {"s.yaml": mesh_scene("adir"), "adir": DIR}, ["s.yaml"], 2,
        ("objects[0].mesh", "adir", "directory")),
    Bad("texture_path_is_a_directory", {"s.yaml": tex_scene("tdir"), "tdir": DIR}, ["s.yaml"], 2,
        ("color.file", "tdir", "directory")),
    # a texture file that is not an image is a scene error (issue 27): exit 2, the scene's line
    # and key, what to do
    Bad("corrupt_png_texture", {"s.yaml": tex_scene("bad.png"), "bad.png": CORRUPT_PNG},
        ["s.yaml"], 2, ("s.yaml:4", "color.file", "bad.png", "starts like a PNG file but cannot be read "
                         "(truncated or corrupt)", "name an image file")),
    Bad("corrupt_jpeg_texture", {"s.yaml": tex_scene("bad.jpg"), "bad.jpg": CORRUPT_JPG},
        ["s.yaml"], 2, ("s.yaml:4", "bad.jpg", "starts like a JPEG file but cannot be read")),
    Bad("texture_not_an_image", {"s.yaml": tex_scene("notes.txt"), "notes.txt": "hello"},
        ["s.yaml"], 2, ("s.yaml:4", "color.file", "notes.txt", "is not an image file (expected PNG")),
    Bad("texture_without_uvs", {"s.yaml": "render: {width: 8, height: 8}\nobjects:\n  - mesh: m.obj\n"
                                          "    material: {color: {type: checker}}\n",
                                "m.obj": "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"}, ["s.yaml"], 2,
        ("s.yaml:4", "objects[0].material", "uses a color texture", "needs UVs", "give the mesh UVs")),
    Bad("mesh_without_faces", {"s.yaml": mesh_scene("m.obj"),
                               "m.obj": "v 0 0 0\nv 1 0 0\nv 0 1 0\n"}, ["s.yaml"], 2,
        ("s.yaml:3", "objects[0].mesh", "m.obj", "no faces")),
    Bad("mesh_index_out_of_range", {"s.yaml": mesh_scene("m.obj"),
                                    "m.obj": "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 7\n"}, ["s.yaml"], 2,
        ("m.obj", "out of range")),
    Bad("mesh_with_nan", {"s.yaml": mesh_scene("m.obj"),
                          "m.obj": "v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n"}, ["s.yaml"], 2,
        ("m.obj", "NaN or infinite", "vertex 1")),
    Bad("mesh_unsupported_format", {"s.yaml": mesh_scene("m.xyz"), "m.xyz": "v 0 0 0\n"},
        ["s.yaml"], 2, ("m.xyz", "unsupported mesh format", ".obj", ".ply")),
    Bad("mesh_corrupt_glb", {"s.yaml": mesh_scene("m.glb"), "m.glb": b"glTF\x02\x00\x00\x00junk"},
        ["s.yaml"], 2, ("m.glb", "cannot read mesh")),
    # --------------------------------------------------------------- output path
    Bad("output_in_missing_directory", {"s.yaml": SCENE}, ["s.yaml", "-o", "nodir/x.png"], 1,
        ("nodir/x.png", "does not exist"), out=None),
    Bad("output_parent_is_a_file", {"s.yaml": SCENE}, ["s.yaml", "-o", "s.yaml/x.png"], 1,
        ("s.yaml/x.png",), out=None),
    Bad("output_unwritable_proc", {"s.yaml": SCENE}, ["s.yaml", "-o", "/proc/raster_x.png"], 1,
        ("/proc/raster_x.png",), out=None),
    Bad("output_extension_xyz", {"s.yaml": SCENE}, ["s.yaml", "-o", "out.xyz"], 2,
        ("out.xyz", "'.xyz'", ".png", ".npy"), out=None),
    Bad("output_is_a_directory", {"s.yaml": SCENE, "odir": DIR}, ["s.yaml", "-o", "odir"], 2,
        ("odir", "is a directory"), out=None),
    # --------------------------------------------------------------- --set and options
    Bad("set_bad_path", {"s.yaml": SCENE}, ["s.yaml", "--set", "render.widht=3"], 2,
        ("render.widht", 'did you mean "width"', "--set render.widht=3")),
    Bad("set_bad_value", {"s.yaml": SCENE}, ["s.yaml", "--set", "render.width=abc"], 2,
        ("render.width", "1..16384", '"abc"', "--set")),
    Bad("set_unparsable_value", {"s.yaml": SCENE}, ["s.yaml", "--set", "camera.fov=[1,"], 2,
        ("camera.fov", "cannot parse the value")),
    Bad("set_without_equals", {"s.yaml": SCENE}, ["s.yaml", "--set", "nokey"], 2,
        ("bad --set override", '"nokey"', "key.path=value")),
    Bad("set_index_out_of_range", {"s.yaml": SCENE}, ["s.yaml", "--set", "objects[5].name=x"], 2,
        ("objects[5]", "out of range", "1 item")),
    Bad("absurd_resolution_memory_guard", {"s.yaml": SCENE},
        ["s.yaml", "--width", "16384", "--height", "16384", "--samples", "64"], 2,
        ("render.samples", "memory guard", "2**28")),
    Bad("samples_option_3", {"s.yaml": SCENE}, ["s.yaml", "--samples", "3"], 2,
        ("--samples", "'3'", "'64'")),
    Bad("width_option_0", {"s.yaml": SCENE}, ["s.yaml", "--width", "0"], 2,
        ("--width", "1<=x<=16384")),
    Bad("unknown_option", {"s.yaml": SCENE}, ["s.yaml", "--bogus"], 2, ("--bogus",)),
]


@pytest.fixture(autouse=True)
def _no_first_run_note(monkeypatch):
    """The cold-cache note goes to stderr once per process; keep it out of the one-line check."""
    from cli import common
    monkeypatch.setattr(common, "_compile_note_done", True)


def existing_png(path):
    iio.imwrite(path, np.full((2, 3, 3), 77, np.uint8))
    return Path(path).read_bytes()


def listing(root):
    return sorted(str(p.relative_to(root)) for p in Path(root).rglob("*"))


def setup_case(case, tmp_path):
    for rel, content in case.files.items():
        p = tmp_path / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        if content is DIR:
            p.mkdir()
        elif content is FIFO:
            os.mkfifo(p)
        elif isinstance(content, Sparse):
            with open(p, "wb") as f:
                f.truncate(content.size)
        elif isinstance(content, Link):
            p.symlink_to(tmp_path / content.target)
        elif isinstance(content, bytes):
            p.write_bytes(content)
        else:
            p.write_text(content)
    old = existing_png(tmp_path / case.out) if case.out else None
    args = list(case.args) + (["-o", case.out] if case.out else [])
    return args, old


def assert_clean_failure(code, stdout, stderr, case, tmp_path, before, old):
    assert code == case.code, (code, stdout, stderr)
    assert "Traceback" not in stderr and "Traceback" not in stdout
    lines = stderr.strip().splitlines()
    assert len(lines) == 1, f"expected one stderr line, got {stderr!r}"
    line = lines[0]
    assert line.startswith("raster: error: "), line
    for n in case.needles:
        assert n in line, f"{n!r} not in {line!r}"
    assert stdout == ""
    assert listing(tmp_path) == before, "files appeared or vanished (partial output / temp file)"
    if old is not None:
        assert (tmp_path / case.out).read_bytes() == old, "the existing output was modified"


def params(cases):
    return [pytest.param(c, id=c.name, marks=[pytest.mark.xfail(strict=True, reason=c.xfail)]
                         if c.xfail else []) for c in cases]


@pytest.mark.parametrize("case", params(CASES))
def test_bad_input(case, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("RASTER_PIPE_TIMEOUT", "0.5")
    args, old = setup_case(case, tmp_path)
    before = listing(tmp_path)
    res = CliRunner().invoke(cli, [case.command, *args])
    assert res.exception is None or isinstance(res.exception, SystemExit), repr(res.exception)
    assert_clean_failure(res.exit_code, res.stdout, res.stderr, case, tmp_path, before, old)


# ----------------------------------------------------------------------------- real processes

SUBPROCESS_CASES = ["malformed_yaml", "missing_mesh_file", "corrupt_png_texture",
                    "output_extension_xyz", "absurd_resolution_memory_guard", "set_bad_path"]


def run_raster(args, cwd, timeout=120):
    env = {**os.environ, "PYTHONPATH": str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    return subprocess.run([sys.executable, "-m", "cli.main", *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=timeout)


@pytest.mark.parametrize("name", SUBPROCESS_CASES)
def test_bad_input_subprocess(name, tmp_path):
    """The same cases in a real process (`python -m cli.main render -q ...`): -q keeps the
    first-run compile note off stderr on a cold kernel cache; errors are still printed."""
    case = next(c for c in CASES if c.name == name)
    args, old = setup_case(case, tmp_path)
    before = listing(tmp_path)
    p = run_raster(["render", "-q", *args], tmp_path)
    assert_clean_failure(p.returncode, p.stdout, p.stderr, case, tmp_path, before, old)


LONG_SCENE = """\
render: {width: 4096, height: 4096, samples: 1}
lights: {ambient: 0.2, points: [{position: [2, 3, 4], intensity: 20}]}
materials:
  m: {shader: blinn_phong, color: [0.8, 0.3, 0.2], ks: 0.5, shininess: 30}
objects:
  - primitive: {type: uv_sphere, radius: 3, segments: 1024, rings: 512}
    material: m
"""


@pytest.mark.parametrize("command", ["render", "turntable"])
def test_ctrl_c_during_a_long_render(tmp_path, command):
    """SIGINT while frames of a 1M-triangle scene are being rendered (a 4096x4096 render, or a
    1000-frame turntable at 512x512, which cannot finish within the wait): exit 130, one line
    'raster: interrupted', no traceback, no output or temp file, the old output untouched. The
    turntable is still rendering when the signal comes on any machine; the single render can
    finish first on a fast one (then the test says so and skips)."""
    (tmp_path / "long.yaml").write_text(LONG_SCENE)
    out_name = "long.png" if command == "render" else "long.gif"
    old = existing_png(tmp_path / out_name)
    before = listing(tmp_path)
    env = {**os.environ, "PYTHONPATH": str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    args = (["render", "long.yaml", "-o", out_name] if command == "render" else
            ["turntable", "long.yaml", "--frames", "1000", "--width", "512", "--height", "512",
             "-o", out_name])
    p = subprocess.Popen([sys.executable, "-m", "cli.main", *args], cwd=tmp_path, env=env,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(2.0 if command == "render" else 4.0)
    if p.poll() is not None:
        pytest.skip(f"{command} finished before the signal (rc {p.returncode}); nothing to "
                    "interrupt")
    p.send_signal(signal.SIGINT)
    try:
        out, err = p.communicate(timeout=120)
    except subprocess.TimeoutExpired:
        p.kill()
        raise
    if command == "render" and p.returncode == 0:
        pytest.skip("the render finished as the signal arrived; nothing to interrupt")
    assert p.returncode == 130, (p.returncode, err)
    assert "Traceback" not in err and "Traceback" not in out
    assert err.strip().splitlines()[-1] == "raster: interrupted", err
    assert len(err.strip().splitlines()) <= 2, err        # at most the first-run compile note
    assert listing(tmp_path) == before
    assert (tmp_path / out_name).read_bytes() == old


def test_keyboard_interrupt_in_process(tmp_path, monkeypatch):
    """KeyboardInterrupt raised inside the renderer (deterministic Ctrl-C): same contract."""
    import rasterizer

    def interrupted(self, *a, **k):
        raise KeyboardInterrupt

    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(rasterizer.Renderer, "render", interrupted)
    (tmp_path / "s.yaml").write_text(SCENE)
    old = existing_png(tmp_path / "out.png")
    before = listing(tmp_path)
    res = CliRunner().invoke(cli, ["render", "s.yaml", "-o", "out.png"])
    assert res.exit_code == 130
    assert res.stderr.strip().splitlines() == ["raster: interrupted"]
    assert "Traceback" not in res.stderr + res.stdout
    assert listing(tmp_path) == before
    assert (tmp_path / "out.png").read_bytes() == old


# ============================================================================= hostile input

def alias_bomb(levels=9, fan=9):
    """A 1 KB YAML whose nine anchors each list nine aliases of the previous one: 9**9 values."""
    lines = ['a0: &a0 ["x", "x", "x", "x", "x", "x", "x", "x", "x"]']
    lines += [f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * fan) + "]" for i in range(1, levels + 1)]
    return "\n".join(lines) + "\nobjects: []\n"


BIG = "9" * 400
PNG = None


def png_bytes():
    global PNG
    if PNG is None:
        PNG = iio.imwrite("<bytes>", np.zeros((2, 2, 3), np.uint8), extension=".png")
    return PNG


def stl_wrong_count():
    import trimesh
    b = bytearray(trimesh.creation.icosphere(1).export(file_type="stl"))
    b[80:84] = (999).to_bytes(4, "little")
    return bytes(b)


def gltf_files(buffer_name="buf.bin"):
    """{name: bytes} of a cube as .gltf with one external buffer named buffer_name."""
    import trimesh
    text, data = gltf_one_buffer(trimesh.creation.box(), buffer_name)
    return {"model.gltf": text, "buf.bin": data}


CONFINED_TEX = tex_scene("../outside/tex.png")
ICO_DISPLACED = ("render: {width: 8, height: 8}\nobjects:\n  - primitive: {type: icosphere, subdivisions: 7}\n"
                 "    material: {displacement: {texture: {type: noise, size: 8}, subdivisions: 7}}\n")
NOISE_BOMB = ("render: {width: 8, height: 8}\ntextures:\n  n: {type: noise, size: 4, octaves: 16}\n"
              "objects:\n  - primitive: {type: cube}\n    material: {color: n}\n")

HOSTILE = [
    # --------------------------------------------------------------- YAML and scene files
    Bad("yaml_alias_bomb_9x9", {"s.yaml": alias_bomb()}, ["s.yaml"], 2,
        ("s.yaml:", "expands to more than 200000 values")),
    Bad("yaml_nesting_100k", {"s.yaml": "objects: " + "[" * 100000 + "]" * 100000 + "\n"}, ["s.yaml"], 2,
        ("s.yaml:1", "nesting deeper than 64 levels")),
    Bad("yaml_recursive_alias", {"s.yaml": "a: &a [*a]\nobjects: []\n"}, ["s.yaml"], 2,
        ("s.yaml:1", "recursive alias")),
    Bad("yaml_5000_digit_int", {"s.yaml": f"camera: {{fov: {'9' * 5000}}}\nobjects: []\n"}, ["s.yaml"], 2,
        ("s.yaml", "invalid YAML", "more than 4300 digits")),
    Bad("scene_50mb", {"s.yaml": Sparse(50 << 20)}, ["s.yaml"], 2,
        ("s.yaml", "is 50.0 MiB", "scene files are read only up to 4.0 MiB")),
    Bad("scene_dev_zero", {}, ["/dev/zero"], 2, ("/dev/zero", "is a character device", "regular scene file")),
    # a scene FIFO is read as the pipe it is (raster render <(gen)); with no writer it fails
    # after RASTER_PIPE_TIMEOUT (0.5 s in these tests) instead of hanging
    Bad("scene_fifo", {"s.yaml": FIFO}, ["s.yaml"], 2, ("s.yaml", "no data from the pipe within 0.5 s")),
    # --------------------------------------------------------------- numbers
    Bad("fov_400_digit_int", {"s.yaml": f"camera: {{fov: {BIG}}}\nobjects: []\n"}, ["s.yaml"], 2,
        ("s.yaml:1", "camera.fov", "> 0 and < 180", "an integer of 401 digits")),
    Bad("eye_400_digit_int", {"s.yaml": f"camera: {{eye: [0, 0, {BIG}]}}\nobjects: []\n"}, ["s.yaml"], 2,
        ("camera.eye", "3 numbers [x, y, z]")),
    Bad("intensity_400_digit_int",
        {"s.yaml": f"lights: {{points: [{{position: [0, 0, 1], intensity: {BIG}}}]}}\nobjects: []\n"},
        ["s.yaml"], 2, ("lights.points[0].intensity", "RGB", "an integer of 401 digits")),
    Bad("samples_nan", {"s.yaml": SCENE}, ["s.yaml", "--set", "render.samples=.nan"], 2,
        ("render.samples", "one of 1, 4, 8, 16, 64", "NaN")),
    Bad("turntable_degrees_nan", {"s.yaml": SCENE}, ["s.yaml", "--frames", "2", "--degrees", "nan"], 2,
        ("--degrees", "'nan' is not a finite number"), out="spin.gif", command="turntable"),
    Bad("turntable_degrees_inf", {"s.yaml": SCENE}, ["s.yaml", "--frames", "2", "--degrees", "inf"], 2,
        ("--degrees", "'inf' is not a finite number"), out="spin.gif", command="turntable"),
    Bad("turntable_fps_nan", {"s.yaml": SCENE}, ["s.yaml", "--frames", "2", "--fps", "nan"], 2,
        ("--fps", "'nan' is not a finite number"), out="spin.gif", command="turntable"),
    Bad("golden_threshold_nan", {}, ["check", "--threshold", "nan"], 2,
        ("--threshold", "'nan' is not a finite number"), out=None, command="golden"),
    Bad("golden_max_rmse_inf", {}, ["check", "--max-rmse", "inf"], 2,
        ("--max-rmse", "'inf' is not a finite number"), out=None, command="golden"),
    Bad("plane_size_beyond_float32",
        {"s.yaml": "render: {width: 8, height: 8}\nobjects:\n  - primitive: {type: plane, size: 1.0e+39}\n"},
        ["s.yaml"], 2, ("objects[0].primitive.size", "beyond float32's range")),
    Bad("transform_scale_beyond_float32",
        {"s.yaml": "render: {width: 8, height: 8}\nobjects:\n  - primitive: {type: cube}\n"
                   "    transform: {scale: 1.0e+32, translate: [3.0e+38, 0, 0]}\n  - primitive: {type: cube}\n"
                   "    transform: {scale: 3.0e+38, translate: [3.0e+38, 0, 0]}\n"},
        ["s.yaml"], 1, ("objects[1]", "world positions do not fit float32", "too large")),
    # --------------------------------------------------------------- paths
    Bad("texture_outside_confined", {"sc/s.yaml": CONFINED_TEX, "outside/tex.png": png_bytes()},
        ["sc/s.yaml", "--confine"], 2,
        ("sc/s.yaml:4", "color.file", '"../outside/tex.png"', "outside the scene folder", "--confine")),
    Bad("texture_absolute_confined", {"sc/s.yaml": tex_scene("/etc/hostname")}, ["sc/s.yaml", "--confine"], 2,
        ("color.file", '"/etc/hostname" is an absolute path', "--confine")),
    Bad("texture_symlink_escape_confined",
        {"sc/s.yaml": tex_scene("link.png"), "outside/tex.png": png_bytes(), "sc/link.png": Link("outside/tex.png")},
        ["sc/s.yaml", "--confine"], 2, ('"link.png" resolves to', "outside/tex.png", "--confine")),
    Bad("texture_fifo", {"s.yaml": tex_scene("t.png"), "t.png": FIFO}, ["s.yaml"], 2,
        ("s.yaml:4", "color.file", "is a FIFO (named pipe), not a regular texture file")),
    Bad("mesh_fifo", {"s.yaml": mesh_scene("m.obj"), "m.obj": FIFO}, ["s.yaml"], 2,
        ("s.yaml:3", "objects[0].mesh", "FIFO")),
    Bad("mesh_dev_zero", {"s.yaml": mesh_scene("/dev/zero")}, ["s.yaml"], 2,
        ("objects[0].mesh", "character device")),
    Bad("gltf_buffer_fifo", {"s.yaml": mesh_scene("model.gltf"), "model.gltf": gltf_files()["model.gltf"],
                             "buf.bin": FIFO}, ["s.yaml"], 2,
        ("objects[0].mesh", 'file "buf.bin" named by the mesh', "FIFO")),
    Bad("gltf_buffer_outside_confined",
        {"sc/s.yaml": mesh_scene("model.gltf"), "sc/model.gltf": gltf_files("../buf.bin")["model.gltf"],
         "buf.bin": gltf_files()["buf.bin"]}, ["sc/s.yaml", "--confine"], 2,
        ('file "../buf.bin" named by the mesh resolves to', "--confine")),
    # --------------------------------------------------------------- mesh files
    Bad("obj_face_index_0", {"s.yaml": mesh_scene("m.obj"),
                             "m.obj": "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n"}, ["s.yaml"], 2,
        ("objects[0].mesh", "m.obj", "line 4: face index 0", "start at 1")),
    Bad("stl_wrong_triangle_count", {"s.yaml": mesh_scene("m.stl"), "m.stl": stl_wrong_count()}, ["s.yaml"], 2,
        ("objects[0].mesh", "m.stl", "binary STL header declares 999 triangles", "4084 bytes")),
    # --------------------------------------------------------------- the memory budget
    Bad("budget_icosphere_7_displacement_7", {"s.yaml": ICO_DISPLACED}, ["s.yaml"], 2,
        ("s.yaml:4", "objects[0].material.displacement.subdivisions", "estimated 1.0 TiB",
         "5,368,709,120 triangles", "the limit is", "--memory-limit")),
    Bad("budget_noise_16_octaves", {"s.yaml": NOISE_BOMB}, ["s.yaml"], 2,
        ("s.yaml:3", "textures.n.octaves", "estimated 512.0 GiB", "16 octaves", "the limit is")),
    Bad("memory_limit_option_lowers_the_budget", {"s.yaml": SCENE},
        ["s.yaml", "--width", "64", "--height", "64", "--memory-limit", "100KiB"], 2,
        ("s.yaml:1", "render.samples", "frame buffers (64x64 at 1 spp)", "the limit is 100.0 KiB")),
    Bad("memory_limit_option_not_a_size", {"s.yaml": SCENE}, ["s.yaml", "--memory-limit", "lots"], 2,
        ("--memory-limit", "expected a size", '"lots"')),
    Bad("set_len_on_a_mapping", {"s.yaml": SCENE}, ["s.yaml", "--set", "render[len]=1"], 2,
        ("render[len]", "not a list", "[len]")),
]


@pytest.mark.parametrize("case", params([c for c in HOSTILE if FIFO not in c.files.values()]))
def test_hostile_input(case, tmp_path, monkeypatch):
    """In process (CliRunner); the FIFO cases run only in test_hostile_input_bounded, where a
    regression would time out instead of hanging the suite."""
    test_bad_input(case, tmp_path, monkeypatch)


# A child's ru_maxrss includes the memory of the process it was forked from (until exec), so the
# CLI is started by a small wrapper process, which reports the wait4 resource usage of its child.
_WRAPPER = """import os, subprocess, sys
p = subprocess.Popen(sys.argv[2:])
_, status, usage = os.wait4(p.pid, 0)
open(sys.argv[1], "w").write(str(usage.ru_maxrss))
sys.exit(os.waitstatus_to_exitcode(status))
"""


def run_measured(args, cwd, timeout=20.0):
    """(returncode, stdout, stderr, peak RSS in bytes, seconds) of `python -m cli.main ARGS`; the
    child is killed (and the test fails) after `timeout` seconds, so a hang cannot stall the suite."""
    env = {**os.environ, "PYTHONPATH": str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", ""),
           "RASTER_PIPE_TIMEOUT": "0.5"}
    side = cwd.parent
    rss_file = side / f"{cwd.name}.rss"
    with open(side / f"{cwd.name}.out", "w+") as out, open(side / f"{cwd.name}.err", "w+") as err:
        t0 = time.perf_counter()
        p = subprocess.Popen([sys.executable, "-c", _WRAPPER, str(rss_file), sys.executable, "-m",
                              "cli.main", *args], cwd=cwd, env=env, stdout=out, stderr=err,
                             stdin=subprocess.DEVNULL, start_new_session=True)
        try:
            p.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait()
            pytest.fail(f"raster {' '.join(args)} still running after {timeout} s")
        seconds = time.perf_counter() - t0
        out.seek(0)
        err.seek(0)
        return p.returncode, out.read(), err.read(), int(rss_file.read_text()) * 1024, seconds


PEAK_RSS_LIMIT = 400 << 20      # the CLI with numpy, numba and trimesh imported is ~110 MiB here
BOUNDED = ["yaml_alias_bomb_9x9", "yaml_nesting_100k", "scene_50mb", "scene_dev_zero", "scene_fifo",
           "texture_fifo", "mesh_fifo", "gltf_buffer_fifo", "budget_icosphere_7_displacement_7",
           "budget_noise_16_octaves"]


@pytest.mark.parametrize("name", BOUNDED)
def test_hostile_input_bounded(name, tmp_path):
    """The same cases in a real process: one stderr line, exit 2, under 10 s, bounded peak RSS."""
    case = next(c for c in HOSTILE if c.name == name)
    work = tmp_path / "w"
    work.mkdir()
    args, old = setup_case(case, work)
    before = listing(work)
    code, out, err, rss, seconds = run_measured([case.command, "-q", *args], work)
    assert_clean_failure(code, out, err, case, work, before, old)
    assert seconds < 10, f"{seconds:.1f} s"
    assert rss < PEAK_RSS_LIMIT, f"peak RSS {rss / 2**20:.0f} MiB"


def test_obj_mtllib_fifo_is_never_opened(tmp_path):
    """Materials a mesh names are not read, so an OBJ whose mtllib is a FIFO renders (exit 0)."""
    work = tmp_path / "w"
    work.mkdir()
    (work / "m.obj").write_text("mtllib pipe.mtl\nusemtl x\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    os.mkfifo(work / "pipe.mtl")
    (work / "s.yaml").write_text("render: {width: 8, height: 8}\ncamera: {eye: [0.3, 0.3, 3], "
                                 "target: [0.3, 0.3, 0]}\nobjects:\n  - mesh: m.obj\n")
    code, out, err, rss, seconds = run_measured(["render", "-q", "s.yaml", "-o", "o.png"], work, timeout=120)
    assert (code, err) == (0, ""), err
    assert iio.imread(work / "o.png").max() > 0


def test_dropped_faces_are_reported_in_one_warning_line(tmp_path, monkeypatch):
    """A 2-vertex face among good faces: rendered, and one 'raster: warning:' line says so."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "m.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf 1 2 3\nf 2 4\nf 2 4 3\n")
    (tmp_path / "s.yaml").write_text("render: {width: 8, height: 8}\ncamera: {eye: [0.5, 0.5, 3], "
                                     "target: [0.5, 0.5, 0]}\nobjects:\n  - mesh: m.obj\n")
    res = CliRunner().invoke(cli, ["info", "s.yaml", "--json"])
    assert res.exit_code == 0
    assert res.stderr.splitlines() == [f"raster: warning: {tmp_path / 'm.obj'}: 1 face(s) with fewer "
                                       f"than 3 vertices dropped"]
    import json
    obj = json.loads(res.stdout)["objects"][0]
    assert obj["triangles"] == 2 and obj["load_report"] == {"faces_dropped": 1, "normals_generated": True}


def test_render_batch_confines_by_default(tmp_path, monkeypatch):
    """render-batch renders scenes written by others: a texture outside the scene's folder is
    refused unless --no-confine is given."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "outside").mkdir()
    (tmp_path / "outside" / "tex.png").write_bytes(png_bytes())
    (tmp_path / "sc").mkdir()
    (tmp_path / "sc" / "s.yaml").write_text(CONFINED_TEX)
    import json
    res = CliRunner().invoke(cli, ["render-batch", "sc/s.yaml", "--out-dir", "out", "--json"])
    assert res.exit_code == 1
    r = json.loads(res.stdout)["results"][0]
    assert not r["ok"] and "outside the scene folder" in r["error"] and "--confine" in r["error"]
    assert not (tmp_path / "out" / "s.png").exists()
    res = CliRunner().invoke(cli, ["render-batch", "sc/s.yaml", "--out-dir", "out", "--no-confine"])
    assert res.exit_code == 0, res.output
    assert (tmp_path / "out" / "s.png").is_file()
