"""Warm start-up: a mesh file is loaded from its cached arrays (no trimesh import) with the very
arrays trimesh gave; 8-bit images are read with Pillow directly, equal to imageio's; the CLI
initialises numba without its BLAS bindings, which leaves SciPy and the kernels working."""
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from rasterizer.core import memo
from rasterizer.assets import mesh_cache, mesh_files, textures

ROOT = Path(__file__).resolve().parent.parent

OBJ = """v 0 0 0
v 1 0 0
v 0 1 0
v 1 1 0.5
vt 0 0
vt 1 0
vt 0 1
vt 1 1
vn 0 0 1
f 1/1/1 2/2/1 3/3/1
f 2/2/1 4/4/1 3/3/1
"""


def _python(code, *args):
    """`python -c code args...` with this checkout on the path."""
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.run([sys.executable, "-c", code, *args], env=env, capture_output=True,
                          text=True)


def test_mesh_cache_gives_the_trimesh_arrays(tmp_path):
    path = tmp_path / "quad.obj"
    path.write_text(OBJ)
    memo.CACHE.clear()                             # the in-process cache would answer first
    first = mesh_files.load_mesh(path)             # trimesh, then cached on disk
    key = mesh_cache.key_of(path.read_bytes())
    assert mesh_cache.load(key) is not None
    memo.CACHE.clear()
    again = mesh_files.load_mesh(path, name="q")
    assert again.name == "q"
    for k in mesh_cache.FIELDS:
        a, b = getattr(first, k), getattr(again, k)
        assert (a is None) == (b is None), k
        if a is not None:
            assert a.dtype == b.dtype and np.array_equal(a, b), k
    path.write_text(OBJ.replace("0.5", "0.25"))    # another file content: another key
    assert mesh_cache.key_of(path.read_bytes()) != key
    assert mesh_files.load_mesh(path).positions[3, 2] == np.float32(0.25)


def test_warm_mesh_load_does_not_import_trimesh(tmp_path):
    path = tmp_path / "quad.obj"
    path.write_text(f"# {os.urandom(8).hex()}\n" + OBJ)      # a file the cache has not seen
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    code = ("import sys; from rasterizer.assets import mesh_files; m = mesh_files.load_mesh(sys.argv[1]); "
            "print(m.triangle_count, 'trimesh' in sys.modules)")
    first = subprocess.run([sys.executable, "-c", code, str(path)], env=env, capture_output=True,
                           text=True, check=True).stdout.split()
    warm = subprocess.run([sys.executable, "-c", code, str(path)], env=env, capture_output=True,
                          text=True, check=True).stdout.split()
    assert first == ["2", "True"] and warm == ["2", "False"]


@pytest.mark.parametrize("mode", ["L", "RGB", "RGBA"])
def test_pillow_fast_path_equals_imageio(tmp_path, mode):
    import imageio.v3 as iio
    from PIL import Image
    rng = np.random.default_rng(1)
    shape = (7, 5) if mode == "L" else (7, 5, len(mode))
    arr = rng.integers(0, 256, shape, dtype=np.uint8)
    path = tmp_path / "t.png"
    Image.fromarray(arr, mode).save(path)
    got = textures._read_pixels(path)
    want = iio.imread(path)
    assert got.dtype == want.dtype and np.array_equal(got, want)
    assert got.flags.writeable and got.flags.c_contiguous
    for srgb in (True, False):
        raw, lut = textures.load_image8(path, srgb)
        assert np.array_equal(lut[np.arange(raw.shape[2])[None, None, :], raw],
                              textures.load_image(path, srgb))


def test_numba_without_blas_still_renders_and_scipy_imports():
    code = ("from rasterizer.core import jit; jit.init_target_without_blas(); "
            "import sys; assert 'scipy.linalg.cython_blas' not in sys.modules; "
            "assert 'cffi' not in sys.modules and 'pycparser' not in sys.modules; "
            "import rasterizer; f = rasterizer.render(rasterizer.load_scene({'render': "
            "{'width': 16, 'height': 12}, 'objects': [{'primitive': {'type': 'cube'}}]})); "
            "import importlib.util as u; has = u.find_spec('scipy') is not None; "
            "d = __import__('scipy.linalg', fromlist=['det']).det([[2.0]]) if has else 'none'; "
            "u.find_spec('cffi') is None or __import__('cffi').FFI(); "
            "print(float(f.color.sum()) > 0, d)")
    out = _python(code)
    assert out.returncode == 0, out.stderr[-1500:]
    import importlib.util
    # SciPy is no dependency (a fresh `pip install .[test]` has none): checked when present
    want = "2.0" if importlib.util.find_spec("scipy") is not None else "none"
    assert out.stdout.split() == ["True", want]


MODULES_AT_EXIT = """
import atexit, sys
atexit.register(lambda: sys.stderr.write("MODULES " + " ".join(sorted(sys.modules)) + "\\n"))
from cli.main import main
main(sys.argv[1:])
"""


def test_raster_render_imports_only_what_it_needs(tmp_path):
    """A warm `raster render` of a mesh scene with a procedural texture: no Dask, matplotlib,
    hypothesis, and no trimesh once the mesh cache holds the file (the first run fills it)."""
    (tmp_path / "quad.obj").write_text(f"# {os.urandom(8).hex()}\n" + OBJ)
    (tmp_path / "s.yaml").write_text(
        "render: {width: 24, height: 16}\n"
        "textures: {c: {type: checker, size: 16}}\n"
        "materials: {m: {color: c}}\n"
        "objects:\n  - {mesh: quad.obj, material: m}\n")
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    runs = []
    for _ in range(2):
        out = subprocess.run([sys.executable, "-c", MODULES_AT_EXIT, "render", str(tmp_path / "s.yaml"),
                              "-o", str(tmp_path / "out.png"), "-q"], env=env, capture_output=True,
                             text=True, cwd=tmp_path)
        assert out.returncode == 0, out.stderr[-1500:]
        line = [ln for ln in out.stderr.splitlines() if ln.startswith("MODULES ")][-1]
        runs.append(set(line.split()[1:]))
    assert "trimesh" in runs[0]                       # the mesh was loaded by trimesh once
    tops = [{m.split(".")[0] for m in run} for run in runs]
    for banned in ("dask", "distributed", "matplotlib", "hypothesis", "trimesh", "cffi", "pytest",
                   "scipy"):
        assert banned not in tops[1], banned
    # numba's array and string implementations are needed to compile, not to load cached kernels
    for banned in ("numba.np.arrayobj", "numba.cpython.unicode", "numba.np.linalg"):
        assert banned not in runs[1], banned
    assert {"numba", "numpy", "rasterizer", "click", "yaml"} <= tops[1]


@pytest.mark.parametrize("given, want", [(None, "1"), ("3", "3")])
def test_blas_gets_one_thread_unless_the_user_says(given, want):
    """import rasterizer before numpy: OpenBLAS gets one thread (OPENBLAS_NUM_THREADS=1) unless
    the variable is set; the BLAS products are the same."""
    env = {k: v for k, v in os.environ.items() if k != "OPENBLAS_NUM_THREADS"}
    env["PYTHONPATH"] = str(ROOT)
    if given is not None:
        env["OPENBLAS_NUM_THREADS"] = given
    code = ("import os, rasterizer, numpy as np; p = np.arange(30.0).reshape(10, 3); "
            "print(os.environ['OPENBLAS_NUM_THREADS'], (p @ np.eye(3)).tobytes() == p.tobytes())")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                         check=True).stdout.split()
    assert out == [want, "True"]


def test_icosphere_comes_from_the_asset_cache_without_trimesh(tmp_path):
    """The icosphere primitive's trimesh arrays are cached: a second process builds the same
    mesh without importing trimesh."""
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    code = ("import sys, hashlib; from pathlib import Path; "
            "from rasterizer.assets import asset_cache, meshes; "
            "asset_cache.folder = lambda: Path(sys.argv[1]); m = meshes.icosphere(0.5, 2); "
            "h = hashlib.sha256(b''.join(a.tobytes() for a in (m.positions, m.faces, m.normals, m.uvs))); "
            "print(h.hexdigest(), 'trimesh' in sys.modules)")
    runs = [subprocess.run([sys.executable, "-c", code, str(tmp_path)], env=env, capture_output=True,
                           text=True, check=True).stdout.split() for _ in range(2)]
    assert runs[0][1] == "True" and runs[1][1] == "False"
    assert runs[0][0] == runs[1][0]


def test_the_command_claims_its_process_and_in_process_use_does_not(tmp_path):
    """`raster` (cli.main.main) runs numba trimmed (env.OWN_PROCESS) with its own collector
    thresholds and gives the same image as the library in an ordinary process; the CLI run
    in-process (CliRunner) leaves the caller's collector and numba as they were."""
    import gc
    from click.testing import CliRunner
    from cli.main import cli
    from rasterizer.core import env as _env
    scene = ("{render: {width: 40, height: 30}, textures: {c: {type: checker, size: 16}}, "
             "materials: {m: {color: c}}, objects: [{primitive: {type: uv_sphere}, material: m}]}")
    (tmp_path / "s.yaml").write_text(scene)
    before = gc.get_threshold()
    res = CliRunner().invoke(cli, ["render", "-q", str(tmp_path / "s.yaml"), "-o",
                                   str(tmp_path / "inproc.png")])
    assert res.exit_code == 0, res.output
    assert gc.get_threshold() == before and not _env.OWN_PROCESS
    code = ("import atexit, gc, sys\n"
            "from rasterizer.core import env\n"
            "atexit.register(lambda: sys.stderr.write(f'CLAIMED {env.OWN_PROCESS} "
            "{gc.get_threshold()[0]}\\n'))\n"
            "from cli.main import main\nmain(sys.argv[1:])\n")
    out = _python(code, "render", "-q", str(tmp_path / "s.yaml"), "-o", str(tmp_path / "cli.png"))
    assert out.returncode == 0, out.stderr[-1500:]
    assert f"CLAIMED True {_env.GC_YOUNG_THRESHOLD}" in out.stderr
    from PIL import Image
    a, b = (np.asarray(Image.open(tmp_path / n)) for n in ("inproc.png", "cli.png"))
    assert a.shape == (30, 40, 3) and np.array_equal(a, b) and a.any()


def test_numba_module_environments_without_constants_are_not_imported():
    """The claimed process rebuilds a cached kernel's environment of a numba module not yet
    imported without importing it (its globals are never read by nopython code); one with
    constants, or of another module, is numba's own."""
    code = ("import sys; from rasterizer.core import env; env.claim_process()\n"
            "from rasterizer.core import jit\n"
            "from numba.core import environment as e\n"
            "name = 'numba.np.arrayobj'; assert name not in sys.modules\n"
            "a = e._rebuild_env(name, [], '_ZN08NumbaEnvX1')\n"
            "assert a.globals == {'__name__': name} and name not in sys.modules\n"
            "assert e._rebuild_env(name, [], '_ZN08NumbaEnvX1') is a\n"
            "b = e._rebuild_env(name, [1.5], '_ZN08NumbaEnvX2')\n"
            "assert name in sys.modules and b.globals is sys.modules[name].__dict__\n"
            "assert list(b.consts) == [1.5]\n"
            "c = e._rebuild_env('rasterizer.core.jit', [], '_ZN08NumbaEnvX3')\n"
            "assert c.globals is jit.__dict__\n"
            "print('ok')\n")
    out = _python(code)
    assert out.returncode == 0 and out.stdout.split() == ["ok"], out.stderr[-1500:]
