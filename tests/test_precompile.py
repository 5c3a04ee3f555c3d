"""Cold start on two cores: the helper process compiles the shading stages of a frame.

precompile.helper_slots() must name exactly the helper-side stages a real frame uses (otherwise the
helper compiles useless variants and the main process compiles the real ones itself), and a
cold-cache `raster render` must load - not compile - every helper kernel and write the same image.
"""
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

import rasterizer
from rasterizer.core import jit
from rasterizer.frame import output, precompile
from rasterizer.core.stages import STAGES

REPO = Path(__file__).resolve().parents[1]
SCENES = REPO / "scenes"


def _helper_kernel(name):
    return name.startswith(precompile.HELPER_KERNELS)


SHIPPED = [None, "normal_map.yaml", "bump.yaml", "textured_sphere.yaml", "checker_plane.yaml",
           "displacement.yaml", "lights.yaml", "normals.yaml"]


@pytest.mark.parametrize("scene", SHIPPED, ids=lambda s: s or "default")
def test_helper_stages_are_the_shading_stages_of_a_real_frame(scene):
    sc = rasterizer.load_scene(None if scene is None else SCENES / scene,
                               overrides=["render.width=48", "render.height=32"])
    R = rasterizer.Renderer(sc)
    helper = {STAGES[s].name for s in precompile.helper_slots(R)}
    f = R.render(encode8=True)
    used = {k.split("(")[0] for k in f.stats["kernels"]}
    assert helper and helper == {k for k in used if _helper_kernel(k)}, (helper, used)
    # the progress total counts every variant the frame needed, the clipping path's too
    # (predicted from the vertices' outcodes before the frame: issue 27)
    assert precompile.expected_kernels(R) == len(used), sorted(used)


TINY = """\
render: {width: 40, height: 30, samples: 1}
camera: {eye: [0, 0, 4], target: [0, 0, 0], fov: 45}
lights: {ambient: 0.1, points: [{position: [2, 3, 4], intensity: 25}]}
textures:
  chk: {type: checker, size: 64, scale: 4, filter: bilinear}
materials:
  m: {shader: blinn_phong, color: chk, ks: 0.4, shininess: 24}
objects:
  - {name: ball, primitive: {type: uv_sphere, radius: 1, segments: 24, rings: 12}, material: m}
"""


def test_cold_cache_render_with_the_helper_process(tmp_path):
    """A real cold start in a fresh process: the helper compiles the shading half, the render
    loads those variants from the cache (compiling none of them itself), and the image is the
    same as an in-process render."""
    scene = tmp_path / "tiny.yaml"
    scene.write_text(TINY)
    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", "RASTER_PRECOMPILE")}
    env["RASTER_CACHE_DIR"] = str(tmp_path / "cache")
    env["PYTHONPATH"] = os.pathsep.join([str(REPO)] + [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p])
    out = tmp_path / "cold.png"
    r = subprocess.run([sys.executable, "-m", "cli.main", "render", str(scene), "-o", str(out),
                        "--json"], capture_output=True, text=True, env=env, cwd=tmp_path,
                       timeout=900)
    assert r.returncode == 0, r.stderr[-2000:]
    assert "shading kernels in a helper process" in r.stderr
    assert "compiled" in r.stderr and "kernels in" in r.stderr
    st = json.loads(r.stdout)["stats"]
    variants = st["jit_variants"]
    helper_side = [v for v in variants if _helper_kernel(v["kernel"])]
    assert helper_side and all(v["source"] == "cache" for v in helper_side), helper_side
    assert any(v["source"] == "compiled" and v["kernel"].startswith("raster.") for v in variants)
    assert any(v["source"] == "compiled" and v["kernel"] == "tiles.tiles_worker"
               for v in variants)
    sc = rasterizer.load_scene(scene)
    want = tmp_path / "want.png"
    output.write_image(want, rasterizer.render(sc).color, sc.render.color_space, sc.render.exposure)
    assert out.read_bytes() == want.read_bytes()


_LOCKER = r"""
import sys, time
from rasterizer.core import jit
print("ready", flush=True)
t0 = time.perf_counter()
lock = jit._CompileLock(sys.argv[1])
print(f"{time.perf_counter() - t0:.3f}", lock.fd is not None, flush=True)
lock.close()
"""


@pytest.mark.skipif(jit.fcntl is None, reason="inter-process compile lock needs fcntl (POSIX)")
def test_compile_lock_excludes_other_processes_per_kernel(tmp_path):
    """Two processes never compile (and save) variants of one kernel at the same time: numba's
    cache index could otherwise map one variant's key to the other's code. Other kernels'
    locks are independent, so the cold-start helper never waits for the main process."""
    import time
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env["RASTER_CACHE_DIR"] = str(tmp_path)
    env["PYTHONPATH"] = os.pathsep.join([str(REPO)] + [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p])
    from rasterizer.core import env as _env
    old = _env.CACHE_DIR
    _env.CACHE_DIR = str(tmp_path / _env.source_hash())   # the folder the lockers will use
    os.makedirs(_env.CACHE_DIR, exist_ok=True)

    def locker(name):
        p = subprocess.Popen([sys.executable, "-c", _LOCKER, name], stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True, env=env)
        assert p.stdout.readline().strip() == "ready", p.stderr.read()[-1500:]
        return p

    def waited(p):
        line = p.stdout.readline()          # not communicate(): readline() may have buffered it
        p.wait(timeout=120)
        assert p.returncode == 0, p.stderr.read()[-1500:]
        t, ok = line.split()
        assert ok == "True"
        return float(t)
    try:
        held = jit._CompileLock("shade.shade_blinn_phong")
        assert held.fd is not None
        other = locker("shade.shade_normal")          # a different kernel: no waiting
        assert waited(other) < 0.5
        same = locker("shade.shade_blinn_phong")      # the same kernel: waits for the release
        time.sleep(0.8)
        held.close()
        assert waited(same) > 0.5
    finally:
        _env.CACHE_DIR = old


def test_the_main_process_waits_only_for_kernels_in_the_helpers_plan():
    """A kernel of the helper's prefixes that the helper did not plan (another variant: an AOV
    frame's listing, a linear output's resolve) is compiled by the main process at once, not
    after the helper exits; a planned one is waited for until the helper reports it done."""
    p = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        h = jit.defer(p, ("tiles.render_tile", "shade."))
        assert jit.cold_start() and jit.deferred("tiles.render_tile/4")   # no plan yet: may owe it
        jit.helper_plan(h, ["tiles.render_tile/4", "shade.sample_block"])
        assert jit.deferred("tiles.render_tile/4") and jit.deferred("shade.sample_block")
        assert not jit.deferred("tiles.render_tile/6")      # not planned: compiled here
        assert not jit.deferred("raster.raster_tile")        # not the helper's prefix
        jit.helper_done(h, "tiles.render_tile/4")
        assert not jit.deferred("tiles.render_tile/4") and jit.deferred("shade.sample_block")
    finally:
        p.kill()
        p.wait()
        jit._deferred.remove(h)
    assert not jit.deferred("shade.sample_block")


def test_preparation_uses_the_numpy_oracles_during_a_cold_start():
    """While the cold-start helper compiles, preparation runs its NumPy oracles (the same bytes)
    instead of compiling its kernels on the first frame's critical path."""
    from rasterizer.assets import prep_kernels
    assert prep_kernels.use_kernel("mips", 1 << 22)
    jit._helper_process[0] = True
    try:
        assert jit.cold_start() and not prep_kernels.use_kernel("mips", 1 << 22)
    finally:
        jit._helper_process[0] = False
