"""Kernel cache placement: compiled kernels never go into the source tree, and a cache folder
that cannot be created falls back to a temporary one instead of failing at import."""
import os
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

_PROBE = r"""
import sys, rasterizer
from rasterizer import _env
f = rasterizer.render(rasterizer.load_scene({"render": {"width": 16, "height": 12},
                                             "objects": [{"primitive": {"type": "cube"}}]}),
                      visibility=True)
print(_env.CACHE_DIR)
print(int((f.visibility.tri_id > 0).sum()))
"""


def _run(env_extra, cwd, pythonpath):
    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", "RASTER_CACHE_DIR")}
    env.update(env_extra, PYTHONPATH=str(pythonpath), PYTHONDONTWRITEBYTECODE="1")
    return subprocess.run([sys.executable, "-c", _PROBE], capture_output=True, text=True, env=env,
                          cwd=cwd, timeout=600)


def test_unusable_cache_dir_falls_back_to_a_temporary_one(tmp_path):
    blocker = tmp_path / "not_a_dir"
    blocker.write_text("x")
    r = _run({"RASTER_CACHE_DIR": str(blocker / "cache")}, tmp_path, ROOT)
    assert r.returncode == 0, r.stderr[-1500:]
    cache_dir, covered = r.stdout.split()
    assert "raster-numba" in cache_dir and not cache_dir.startswith(str(blocker))
    assert int(covered) > 0


def test_no_cache_files_in_the_source_tree(tmp_path):
    src = tmp_path / "src"
    shutil.copytree(ROOT / "rasterizer", src / "rasterizer",
                    ignore=shutil.ignore_patterns("__pycache__"))
    cache = tmp_path / "cache"
    r = _run({"RASTER_CACHE_DIR": str(cache)}, tmp_path, src)
    assert r.returncode == 0, r.stderr[-1500:]
    from rasterizer.core import env as _env
    assert r.stdout.split()[0] == str(cache / _env.source_hash(str(src / "rasterizer")))
    assert not [p for p in (src / "rasterizer").rglob("*") if p.suffix in (".nbi", ".nbc")]
    assert list(cache.rglob("*.nbi"))
