"""Hostile input, round three (issue 28): the Python API's values and aliasing, memory under a
process limit, 16-bit images, FIFOs, Dask endpoints, resume manifests, the on-disk caches and the
environment.

Cases that could hang or allocate run in real `python -m cli.main` processes, killed after a
time limit, the memory cases under a 4 GiB address-space limit (RLIMIT_AS, set in the child
before it starts) with the child's peak RSS read from os.wait4. Every CLI failure is one stderr
line ``raster: error: ...`` naming what was wrong, with the documented exit status and no
traceback.
"""
from __future__ import annotations

import json
import os
import shutil
import signal
import socket
import struct
import subprocess
import sys
import time
import zlib
from pathlib import Path

import imagecodecs
import imageio.v3 as iio
import numpy as np
import pytest
import tifffile
from click.testing import CliRunner

import rasterizer as rz
from cli.main import cli

REPO = Path(__file__).resolve().parents[1]
GiB = 1 << 30

SCENE = """\
render: {width: 8, height: 8, samples: 1}
camera: {eye: [0, 0, 4], target: [0, 0, 0]}
objects:
  - primitive: {type: cube}
"""


# ----------------------------------------------------------------------------- processes

# The command runs under a small launcher that forks it and reports its peak RSS: a child forked
# straight from pytest starts with pytest's own high-water mark (Linux keeps ru_maxrss across fork
# and exec), which is ~1 GB late in the suite.
LAUNCH = """
import os, resource, signal, sys
limit = int(os.environ.pop("_RASTER_TEST_AS"))
report = os.environ.pop("_RASTER_TEST_RSS")
pid = os.fork()
if pid == 0:
    if limit:
        resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
    os.execv(sys.argv[1], sys.argv[1:])
_, status, usage = os.wait4(pid, 0)
with open(report, "w") as f:
    f.write(str(usage.ru_maxrss))
code = os.waitstatus_to_exitcode(status)
if code < 0:
    signal.signal(-code, signal.SIG_DFL)
    os.kill(os.getpid(), -code)
sys.exit(code)
"""


def run(args, cwd, env=None, timeout=60.0, address_space=None, python=None):
    """(returncode, stdout, stderr, peak RSS bytes, seconds) of `python -m cli.main ARGS` (or
    `python -c PYTHON`), killed and failed after `timeout` s; `address_space`: RLIMIT_AS bytes."""
    e = {**os.environ, "PYTHONPATH": str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    e.update(env or {})
    rss_file = cwd / ".rss"
    e["_RASTER_TEST_AS"] = str(int(address_space or 0))
    e["_RASTER_TEST_RSS"] = str(rss_file)
    cmd = [sys.executable, "-c", python] if python else [sys.executable, "-m", "cli.main", *args]
    t0 = time.perf_counter()
    with open(cwd / ".out", "w+") as out, open(cwd / ".err", "w+") as err:
        p = subprocess.Popen([sys.executable, "-c", LAUNCH, *cmd], cwd=cwd, env=e, stdout=out,
                             stderr=err, stdin=subprocess.DEVNULL, start_new_session=True)
        try:
            p.wait(timeout)
        except subprocess.TimeoutExpired:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait()
            pytest.fail(f"{cmd[3:]} still running after {timeout} s")
        out.seek(0)
        err.seek(0)
        o, r = out.read(), err.read()
    (cwd / ".out").unlink()
    (cwd / ".err").unlink()
    rss = int(rss_file.read_text()) * 1024 if rss_file.exists() else 0
    rss_file.unlink(missing_ok=True)
    return p.returncode, o, r, rss, time.perf_counter() - t0


def one_line(code, out, err, want_code, *needles):
    assert code == want_code, (code, out, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("raster: error: "), err
    assert "Traceback" not in out + err and "__del__" not in err
    for n in needles:
        assert n in lines[0], (n, lines[0])
    return lines[0]


@pytest.fixture
def work(tmp_path):
    (tmp_path / "s.yaml").write_text(SCENE)
    return tmp_path


# ============================================================================= (1) memory

def png_header_only(path, w, h, depth=8, color=2):
    """A PNG whose header says w x h (8-bit RGB) and whose pixels are missing: the budget reads
    the header only, so a refused scene never needs the pixels."""
    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(
            ">I", zlib.crc32(kind + data) & 0xFFFFFFFF)
    ihdr = struct.pack(">IIBBBBB", w, h, depth, color, 0, 0, 0)
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IEND", b""))


SHADOWS = """\
render: {width: 16, height: 16}
camera: {eye: [0, 0, 4], target: [0, 0, 0]}
lights:
  points:
    - {position: [2, 3, 4], intensity: 20, shadow: {resolution: 8192}}
    - {position: [-2, 3, 4], intensity: 20, shadow: {resolution: 8192}}
    - {position: [2, -3, 4], intensity: 20, shadow: {resolution: 8192}}
objects:
  - primitive: {type: cube}
    material: {shader: blinn_phong}
"""


# the peak RSS os.wait4 reports covers the process's waited-for children too: no cold-start
# compile helper (it compiles kernels, ~1 GB, when the kernel cache is cold)
NO_HELPER = {"RASTER_PRECOMPILE": "0"}


def test_budget_under_an_address_space_limit(work):
    """Under a 4 GiB RLIMIT_AS (the machine has far more free memory), a 12000² trilinear
    texture and three point lights with 8192² shadow maps are refused by the budget before
    anything is allocated: exit 2, one line naming the key and the limit's source."""
    png_header_only(work / "huge.png", 12000, 12000)
    (work / "tex.yaml").write_text(
        "render: {width: 16, height: 16}\nobjects:\n  - primitive: {type: cube}\n"
        "    material: {shader: color, color: {type: image, file: huge.png, "
        "filter: trilinear}}\n")
    (work / "shadows.yaml").write_text(SHADOWS)
    for scene, key in (("tex.yaml", "objects[0].material.color.file"),
                       ("shadows.yaml", "lights.points[0].shadow.resolution")):
        # once unmeasured: with a cold kernel cache the process compiles (LLVM's own peak is
        # ~1 GB); the measured run loads the kernels as every later run does
        run(["render", "-q", scene, "-o", "o.png"], work, address_space=4 * GiB, timeout=120,
            env=NO_HELPER)
        code, out, err, rss, s = run(["render", "-q", scene, "-o", "o.png"], work,
                                     address_space=4 * GiB, timeout=60, env=NO_HELPER)
        one_line(code, out, err, 2, key, "the address-space limit (ulimit -v)")
        assert rss < 600 << 20 and not (work / "o.png").exists()


def test_memory_error_is_the_one_line_budget_error(work):
    """With the budget lifted (--memory-limit 100GiB) the shadow maps do not fit under 4 GiB:
    the MemoryError is one line (exit 1), not an internal error."""
    (work / "shadows.yaml").write_text(SHADOWS)
    code, out, err, rss, s = run(["render", "-q", "shadows.yaml", "-o", "o.png",
                                  "--memory-limit", "100GiB"], work, address_space=4 * GiB,
                                 timeout=120)
    one_line(code, out, err, 1, "out of memory", "the address-space limit (ulimit -v)",
             "--memory-limit")
    assert not (work / "o.png").exists()


def test_memory_source_is_the_smallest(work):
    """The budget's source: the RLIMIT_AS headroom when it is the smallest, else the available
    memory; a cgroup limit (v1 and v2 layouts) when it is smaller."""
    code, out, err, *_ = run([], work, address_space=3 * GiB, python=(
        "from rasterizer.scene.budget import memory_source, _meminfo\n"
        "n, src = memory_source(); print(n, src, _meminfo())"))
    assert code == 0, err
    n, rest = out.split(" ", 1)
    assert "address-space limit" in rest and 0 < int(n) < 3 * GiB
    from rasterizer.scene import budget
    for layout, ctrl, files in (("v2", "", ("memory.max", "memory.current")),
                                ("v1", "memory", ("memory.limit_in_bytes",
                                                  "memory.usage_in_bytes"))):
        root = work / layout
        folder = root / ("memory" if ctrl else "") / "box"
        folder.mkdir(parents=True)
        (folder / files[0]).write_text(str(512 << 20))
        (folder / files[1]).write_text(str(200 << 20))
        (work / f"{layout}.cgroup").write_text(f"0:{ctrl}:/box\n")
        assert budget._cgroup_headroom(str(work / f"{layout}.cgroup"), str(root)) == [
            (312 << 20, "the cgroup memory limit")]
        (folder / files[0]).write_text("max\n" if not ctrl else str(1 << 62))
        assert budget._cgroup_headroom(str(work / f"{layout}.cgroup"), str(root)) == []


def write_png16(path, a):
    path.write_bytes(imagecodecs.png_encode(np.ascontiguousarray(a, np.uint16)))


def test_compare_of_big_16bit_images_is_bounded(work):
    """raster compare of two 4000² 16-bit RGB PNGs (96 MB of pixels each) under 4 GiB: the
    comparison works a block of rows at a time, so the peak stays near the two decoded images
    (the int64 copies of before were 768 MB more); the one changed pixel is found exactly."""
    a = np.full((4000, 4000, 3), 20000, np.uint16)
    write_png16(work / "a.png", a)
    a[1234, 2345, 1] += 100
    write_png16(work / "b.png", a)
    del a
    # once unmeasured (a cold kernel cache compiles in this process first, see above)
    run(["compare", "a.png", "b.png", "--threshold", "0", "--json"], work,
        address_space=4 * GiB, timeout=240, env=NO_HELPER)
    code, out, err, rss, s = run(["compare", "a.png", "b.png", "--threshold", "0", "--json"],
                                 work, address_space=4 * GiB, timeout=120, env=NO_HELPER)
    assert code == 1, err
    m = json.loads(out)
    assert m["pixels_over"] == 1 and m["max_abs"] == pytest.approx(100 / 65535, abs=0)
    base, images = 250 << 20, 2 * 96 << 20
    assert rss < base + images + (150 << 20), f"peak RSS {rss / 2**20:.0f} MiB"


# ============================================================================= (2) 16-bit

@pytest.mark.parametrize("ext", [".png", ".tif"])
def test_compare_16bit_files_at_full_depth(work, ext):
    """Two 16-bit files differing by 100/65535 in one value: not PSNR inf and exit 0 (as when
    they were read as 8-bit), but that exact difference; one level is one level."""
    a = np.full((6, 7, 3), 30000, np.uint16)
    b = a.copy()
    b[2, 3, 1] += 100
    for name, arr in (("a", a), ("b", b)):
        if ext == ".png":
            write_png16(work / f"{name}{ext}", arr)
        else:
            tifffile.imwrite(work / f"{name}{ext}", arr)
    code, out, err, *_ = run(["compare", f"a{ext}", f"b{ext}", "--threshold", "0", "--json"],
                             work)
    assert code == 1, err
    m = json.loads(out)
    assert m["max_abs"] == 100 / 65535 and m["pixels_over"] == 1 and np.isfinite(m["psnr"])
    code, out, err, *_ = run(["compare", f"a{ext}", f"b{ext}", "--threshold", str(100 / 65535)],
                             work)
    assert code == 0, out + err


@pytest.mark.parametrize("ext,channels", [(".png", 3), (".png", 1), (".png", 4), (".tif", 3)])
def test_texture_16bit_file_keeps_its_levels(tmp_path, ext, channels):
    """Texture(file, srgb=False) of a 16-bit file: 1000 reads as 1000/65535 (not 771 = 3·257,
    the 8-bit truncation), the same value as the uint16 array itself."""
    a = np.zeros((4, 5, channels), np.uint16)
    a[..., 0] = 1000
    a[1, 2, 0] = 65535
    path = tmp_path / f"t{ext}"
    if ext == ".png":
        write_png16(path, a if channels > 1 else a[..., 0])
    else:
        tifffile.imwrite(path, a)
    img = rz.Texture(path, srgb=False).image()
    assert img.shape == (4, 5, channels)
    ref = rz.Texture(a, srgb=False).image()
    assert np.array_equal(img, ref)
    assert img[0, 0, 0] == np.float32(1000 / 65535) and img[1, 2, 0] == 1.0
    srgb = rz.Texture(path).image()
    assert np.array_equal(srgb, rz.Texture(a).image())


# ============================================================================= (3) FIFOs

def test_fifos_are_refused_not_waited_on(work):
    """raster compare of a FIFO (either side), a resume manifest and a scheduler file that are
    FIFOs: none is opened for a blocking read; each finishes within the time limit."""
    iio.imwrite(work / "a.png", np.zeros((4, 4, 3), np.uint8))
    os.mkfifo(work / "fifo.png")
    for args in (["compare", "fifo.png", "a.png"], ["compare", "a.png", "fifo.png"]):
        code, out, err, rss, s = run(args, work, timeout=30)
        one_line(code, out, err, 2, "fifo.png", "FIFO")
    os.mkfifo(work / "sched.json")
    code, out, err, *_ = run(["render-batch", "s.yaml", "--out-dir", "o", "--scheduler-file",
                              "sched.json"], work, timeout=30)
    one_line(code, out, err, 1, "sched.json", "FIFO")
    (work / "o").mkdir(exist_ok=True)
    os.mkfifo(work / "o" / ".raster-manifest.json")
    code, out, err, *_ = run(["render-batch", "s.yaml", "--out-dir", "o", "--resume"], work,
                             timeout=120)
    assert code == 0, err
    lines = [x for x in err.strip().splitlines() if not x.startswith(("compil", "\r"))]
    assert lines == [                           # (less the first-run compile note, if cold)
        "raster: warning: o/.raster-manifest.json: is a FIFO (named pipe), not a regular "
        "manifest file; ignored (it is rebuilt)"]
    doc = json.loads((work / "o" / ".raster-manifest.json").read_text())
    assert list(doc["outputs"]) == ["s.png"]


# ============================================================================= (4) Dask

def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.parametrize("case", ["nonsense", "scheme", "port", "address5", "garbage",
                                  "refused"])
def test_dask_endpoints_fail_fast_in_one_line(work, case):
    """Bad --scheduler / scheduler files are one line (exit 2 for a malformed address or file,
    1 for a refused connection), at once: no Client.__del__ traceback, no wait."""
    (work / "a5.json").write_text('{"address": 5}')
    (work / "garbage.json").write_text("{garbage")
    args, want, needles = {
        "nonsense": (["--scheduler", "nonsense"], 2, ("--scheduler", "'nonsense'")),
        "scheme": (["--scheduler", "http://h:1"], 2, ("unsupported scheme 'http://'",)),
        "port": (["--scheduler", "tcp://h:99999"], 2, ("port from 1 to 65535",)),
        "address5": (["--scheduler-file", "a5.json"], 2, ("a5.json", "address", "got 5")),
        "garbage": (["--scheduler-file", "garbage.json"], 2, ("garbage.json",
                                                              "not a scheduler file")),
        "refused": (["--scheduler", f"tcp://127.0.0.1:{free_port()}"], 1,
                    ("connection refused",)),
    }[case]
    code, out, err, rss, s = run(["render-batch", "s.yaml", "--out-dir", "o", *args], work,
                                 timeout=30)
    one_line(code, out, err, want, *needles)
    assert s < 8, f"{s:.1f} s"


def test_empty_shard_prints_an_empty_table(work):
    code, out, err, *_ = run(["render-batch", "s.yaml", "--out-dir", "o", "--shard", "2/2"], work)
    assert code == 0 and err == "", err
    assert out.splitlines()[-1] == "0 rendered, 0 failed"


def test_workers_are_capped_at_the_usable_cpus(monkeypatch, capsys):
    from cli import dist
    from rasterizer.core import env
    monkeypatch.setattr(env, "usable_cpus", lambda: 2)
    assert dist.Dist(workers=100).workers == 2
    assert capsys.readouterr().err.strip() == (
        "raster: note: --workers 100 capped at 2: this process may use 2 CPU(s) and each "
        "worker renders on one")
    assert dist.Dist(workers=2).workers == 2 and dist.Dist(workers=1).workers == 1
    monkeypatch.setattr(env, "usable_cpus", lambda: 8)
    assert dist.Dist(workers=6).workers == 6 and dist.Dist(workers=9).workers == 8
    monkeypatch.setattr(env, "usable_cpus", lambda: 1)
    assert dist.Dist(workers=3).workers == 2          # a cluster stays a cluster


# ============================================================================= (5) manifests

MANIFESTS = {
    "nested": ("[" * 100_000 + "]" * 100_000, "nested too deeply"),
    "lots": (None, "outputs.s.png.frame_ms: expected a finite number >= 0, got 'lots'"),
    "list": ("[1, 2]", "expected a JSON object, got list"),
    "schema": ('{"schema": "other/9", "outputs": {}}', "schema is 'other/9'"),
    "entry": ('{"schema": "raster.batch-manifest/1", "outputs": {"s.png": 3}}',
              "outputs.s.png: expected an object, got int"),
    "binary": (b"\xff\xfe\x00", "not UTF-8 text"),
}


@pytest.mark.parametrize("case", sorted(MANIFESTS))
def test_unusable_manifest_is_warned_ignored_and_rebuilt(work, case):
    text, needle = MANIFESTS[case]
    out_dir = work / "o"
    manifest = out_dir / ".raster-manifest.json"
    if text is None:                                   # a real manifest with one bad value
        code, out, err, *_ = run(["render-batch", "s.yaml", "--out-dir", "o"], work)
        assert code == 0, err
        doc = json.loads(manifest.read_text())
        doc["outputs"]["s.png"]["frame_ms"] = "lots"
        manifest.write_text(json.dumps(doc))
    else:
        out_dir.mkdir()
        (manifest.write_bytes if isinstance(text, bytes) else manifest.write_text)(text)
    code, out, err, *_ = run(["render-batch", "s.yaml", "--out-dir", "o", "--resume"], work)
    assert code == 0, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(
        "raster: warning: o/.raster-manifest.json: ") and needle in lines[0], err
    assert lines[0].endswith("; ignored (it is rebuilt)") and "Traceback" not in out + err
    assert out.splitlines()[-1] == "1 rendered, 0 failed"
    doc = json.loads(manifest.read_text())
    assert doc["schema"] == "raster.batch-manifest/1" and list(doc["outputs"]) == ["s.png"]
    code, out, err, *_ = run(["render-batch", "s.yaml", "--out-dir", "o", "--resume"], work)
    assert code == 0 and err == "" and "1 up to date" in out, out + err


# ============================================================================= (6) caches

def kernel_folder():
    from rasterizer.core import env
    return Path(env.CACHE_DIR)


@pytest.mark.parametrize("suffix,damage", [(".nbi", "truncated"), (".nbi", "garbage"),
                                           (".nbc", "empty"), (".nbc", "garbage")])
def test_kernel_cache_heals(work, suffix, damage):
    """The index (.nbi) or data (.nbc) files of the worker pool's kernels (small ones every frame
    loads) in a copy of the kernel cache truncated, garbage or empty: the render succeeds with one
    warning line and the same bytes, the entries are rewritten, and the next run is silent. (An
    empty .nbc raised EOFError, which was reported as a false 'interrupted'.)"""
    code, out, err, *_ = run(["render", "-q", "s.yaml", "-o", "ref.png"], work, timeout=300)
    assert code == 0, err
    src = kernel_folder()
    base = work / "kc"
    shutil.copytree(src, base / src.name, ignore=shutil.ignore_patterns("meshes", ".compile-*"))
    files = sorted((base / src.name).rglob(f"sched.*{suffix}"))
    assert files
    rng = np.random.default_rng(0)
    for p in files:
        data = p.read_bytes()
        p.write_bytes({"truncated": data[:len(data) // 2], "empty": b"",
                       "garbage": rng.bytes(200)}[damage])
    env = {"RASTER_CACHE_DIR": str(base), "NUMBA_CACHE_DIR": str(base / src.name)}
    code, out, err, *_ = run(["render", "-q", "s.yaml", "-o", "out.png"], work, env=env,
                             timeout=300)
    assert code == 0, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "unreadable kernel cache entry" in lines[0], err
    assert "sched." in lines[0] and "interrupted" not in err
    assert (work / "out.png").read_bytes() == (work / "ref.png").read_bytes()
    code, out, err, *_ = run(["render", "-q", "s.yaml", "-o", "out.png"], work, env=env,
                             timeout=300)
    assert code == 0 and err == "", err


@pytest.mark.parametrize("damage", ["empty", "garbage", "zip"])
def test_mesh_cache_heals(work, damage):
    import trimesh
    import zipfile
    trimesh.creation.box().export(work / "box.obj")
    (work / "m.yaml").write_text("render: {width: 8, height: 8}\ncamera: {eye: [0, 0, 4], "
                                 "target: [0, 0, 0]}\nobjects:\n  - mesh: box.obj\n")
    base = work / "kc"
    src = kernel_folder()
    shutil.copytree(src, base / src.name, ignore=shutil.ignore_patterns("meshes", ".compile-*"))
    env = {"RASTER_CACHE_DIR": str(base), "NUMBA_CACHE_DIR": str(base / src.name)}
    code, out, err, *_ = run(["render", "-q", "m.yaml", "-o", "ref.png"], work, env=env,
                             timeout=300)
    assert code == 0, err
    [entry] = (base / src.name / "meshes").glob("*.npz")
    if damage == "zip":
        with zipfile.ZipFile(entry, "w") as z:
            z.writestr("positions.npy", b"junk")
    else:
        entry.write_bytes(b"" if damage == "empty" else np.random.default_rng(1).bytes(300))
    code, out, err, *_ = run(["render", "-q", "m.yaml", "-o", "out.png"], work, env=env)
    assert code == 0, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "unreadable mesh cache entry" in lines[0], err
    assert (work / "out.png").read_bytes() == (work / "ref.png").read_bytes()
    code, out, err, *_ = run(["render", "-q", "m.yaml", "-o", "out.png"], work, env=env)
    assert code == 0 and err == "", err


def test_eof_error_is_not_reported_as_interrupted(tmp_path, monkeypatch):
    """Only a real SIGINT is 'interrupted' (exit 130); an EOFError from inside a command is an
    error line, exit 1."""
    def eof(self, *a, **k):
        raise EOFError("Ran out of input")
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(rz.Renderer, "render", eof)
    (tmp_path / "s.yaml").write_text(SCENE)
    res = CliRunner().invoke(cli, ["render", "-q", "s.yaml", "-o", "out.png"])
    assert res.exit_code == 1 and "interrupted" not in res.stderr
    assert res.stderr.strip().splitlines()[-1].startswith("raster: error: ")
    assert "EOFError: Ran out of input" in res.stderr


# ============================================================================= (7) environment

@pytest.mark.parametrize("var,value,needle", [
    ("NUMBA_NUM_THREADS", "0", "expected a whole number from 1 to 1024, got '0'"),
    ("NUMBA_NUM_THREADS", "abc", "got 'abc'"),
    ("NUMBA_DISABLE_JIT", "1", "cannot run uncompiled"),
    ("NUMBA_THREADING_LAYER", "bogus", "expected one of default, safe"),
    ("RASTER_CONNECT_TIMEOUT", "abc", "expected a number of seconds > 0"),
    ("RASTER_CONNECT_TIMEOUT", "-5", "got '-5'"),
    ("RASTER_PRECOMPILE", "maybe", "expected one of 0, 1"),
    ("RASTER_MEMO_BYTES", "lots", "expected a whole number"),
    ("RASTER_ASSET_CACHE_BYTES", "-1", "RASTER_ASSET_CACHE_BYTES"),
])
def test_environment_checked_at_start_up(work, var, value, needle):
    code, out, err, *_ = run(["render", "-q", "s.yaml", "-o", "o.png"], work, env={var: value},
                             timeout=30)
    one_line(code, out, err, 2, f"raster: error: {var}: ", needle)
    assert not (work / "o.png").exists()


def test_environment_checked_by_the_python_api(work):
    code, out, err, *_ = run([], work, env={"NUMBA_NUM_THREADS": "0"}, python=(
        "import rasterizer as rz\n"
        "try:\n    rz.render(rz.load_scene('s.yaml'))\n"
        "except rz.SceneError as e:\n    print(e)\n"))
    assert code == 0 and out.strip() == ("NUMBA_NUM_THREADS: expected a whole number from 1 to "
                                         "1024, got '0'"), out + err


# ============================================================================= (8) API values

V = np.array([[-1, -1, 0], [1, -1, 0], [0, 1, 0]], np.float32)
UV = np.array([[0, 0], [1, 0], [0.5, 1]], np.float32)
F = np.array([[0, 1, 2]])


@pytest.mark.parametrize("make", [
    lambda: rz.Material(color=1e39),
    lambda: rz.Material(ks=[0, 1e39, 0]),
    lambda: rz.Material(shininess=1e39),
    lambda: rz.Texture(np.full((2, 2, 3), 1e39)),
    lambda: rz.Scene(background=1e39),
    lambda: rz.Scene(ambient=1e39),
    lambda: rz.PointLight(position=(1, 0, 0), intensity=1e39),
    lambda: rz.PointLight(position=(1e39, 0, 0), intensity=1),
    lambda: rz.Mesh(np.full((3, 3), 1e39), F),
    lambda: rz.Mesh(V, F, uvs=np.full((3, 2), -1e39)),
], ids=["color", "ks", "shininess", "texture", "background", "ambient", "intensity", "position",
        "vertices", "uv"])
def test_values_beyond_float32_are_refused(make):
    with pytest.raises(rz.SceneError, match="beyond float32's range"):
        make()


def tri_scene(material=None, shadow=False, **kw):
    s = rz.Scene(width=16, height=16, **kw)
    s.add(rz.Mesh(V, F, uvs=UV), material=material or rz.Material(shader="color",
                                                                  color=(1, 0.5, 0)), name="tri")
    s.camera = rz.Camera.look_at(eye=(0, 0, 3), target=(0, 0, 0))
    if shadow:
        s.lights.append(rz.PointLight(position=(2, 2, 3), intensity=20,
                                      shadow=rz.Shadow(resolution=64)))
    return s


@pytest.mark.parametrize("transforms", [[np.eye(4)], "tri", 5])
def test_render_transforms_must_be_a_mapping(transforms):
    with pytest.raises(rz.SceneError, match=r"Renderer.render\(transforms\): expected a mapping"):
        rz.Renderer(tri_scene()).render(transforms=transforms)


@pytest.mark.parametrize("shadow", [False, True])
def test_transform_beyond_float32_is_an_error_and_changes_nothing(shadow):
    """A matrix moving the object to 1e39 was silently dropped (or, shadowed, a raw ValueError
    from look_at): now a SceneError naming the key, and the object stays where it was."""
    scene = tri_scene(rz.Material(shader="blinn_phong", color=(1, 0.5, 0)) if shadow else None,
                      shadow=shadow)
    R = rz.Renderer(scene)
    before = R.render().color.copy()
    m = np.eye(4)
    m[0, 3] = 1e39
    for t in (m, {"translate": [3e38, 0, 0], "scale": 3e38}):
        with pytest.raises(rz.SceneError, match=r"transforms\['tri'\].*beyond float32"):
            R.render(transforms={"tri": t})
    assert np.array_equal(R.render().color, before)


def mutate(a):
    if a.dtype.kind == "f":
        a *= 1.7
        a += 0.25
    else:
        a[...] = np.iinfo(a.dtype).max - a


@pytest.mark.parametrize("kind", ["uint8", "uint16", "float32", "trilinear uint8", "vertices",
                                  "uv", "colors", "faces"])
def test_the_copy_rule(kind):
    """The caller's arrays are copied when the scene objects are made: writing into them later
    (after Renderer(), with or without moving the object) never changes a frame. The frames
    equal those of a scene built from untouched copies."""
    rng = np.random.default_rng(3)
    arrays = {"vertices": V.copy(), "uv": UV.copy(),
              "colors": np.array([[1, 0, 0], [0, 1, 0], [0, 0, 1]], np.float32),
              "faces": F.copy()}
    if "uint8" in kind:
        arrays["tex"] = rng.integers(0, 256, (8, 8, 3)).astype(np.uint8)
    elif kind == "uint16":
        arrays["tex"] = rng.integers(0, 65536, (8, 8, 3)).astype(np.uint16)
    else:
        arrays["tex"] = rng.random((8, 8, 3)).astype(np.float32)
    pristine = {k: v.copy() for k, v in arrays.items()}

    def build(a):
        s = rz.Scene(width=16, height=16)
        tex = rz.Texture(a["tex"], filter="trilinear" if "trilinear" in kind else "bilinear")
        s.add(rz.Mesh(a["vertices"], a["faces"], uvs=a["uv"], colors=a["colors"]),
              material=rz.Material(shader="color", color=tex), name="tri")
        s.add(rz.Mesh(a["vertices"], a["faces"], colors=a["colors"]),
              material=rz.Material(shader="color", color="vertex"), name="vc",
              transform={"translate": [0, 0, -1]})
        s.camera = rz.Camera.look_at(eye=(0, 0, 3), target=(0, 0, 0))
        return s

    scene = build(arrays)
    R = rz.Renderer(scene)
    first = R.render().color.copy()
    target = arrays["tex"] if kind.endswith(("uint8", "uint16", "float32")) else arrays[kind]
    mutate(target)
    moved = {"tri": {"translate": [0.2, 0.1, 0]}, "vc": {"rotate": [0, 0, 20]}}
    again, after_move = R.render().color, R.render(transforms=moved).color
    ref = rz.Renderer(build(pristine))
    assert np.array_equal(again, first)
    assert np.array_equal(after_move, ref.render(transforms=moved).color)
    assert np.array_equal(rz.Renderer(scene).render().color, first)


def test_kept_frame_is_never_overwritten_by_reuse():
    """A frame rendered without reuse is the caller's: a later render(reuse=True) takes other
    buffers while it is referenced (its colour and depth AOV stay from one camera); reuse=True
    frames share one buffer set."""
    R = rz.Renderer(tri_scene(), aovs=("depth",))
    kept = R.render()
    color, depth = kept.color.copy(), kept.aovs["depth"].copy()
    f2 = R.render(reuse=True, transforms={"tri": {"translate": [0.7, 0.5, 0]}})
    assert not np.array_equal(f2.color, color)
    assert np.array_equal(kept.color, color) and np.array_equal(kept.aovs["depth"], depth)
    f3 = R.render(reuse=True)
    assert f3.color is R.render(reuse=True).color
