"""Kernel cache placement: compiled kernels never go into the source tree, and a cache folder
that cannot be created falls back to a temporary one instead of failing at import."""
import os
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

# One cached kernel of the package (the tile loop's tile order), compiled in the fresh cache: a whole
# render would compile every stage (~30 s of the suite per test) to show the same placement.
_PROBE = r"""
import numpy as np, rasterizer
from rasterizer import _env
from rasterizer.core import sched
bins = np.array([0, 3, 3, 7, 8], np.int64)
clean = np.ones(4, np.int64)
print(_env.CACHE_DIR)
print(len(sched.order_tiles(bins, clean, clean, clean)))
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
    cache_dir, tiles = r.stdout.split()
    assert "raster-numba" in cache_dir and not cache_dir.startswith(str(blocker))
    assert int(tiles) == 3          # the kernel ran: the three tiles with entries, the empty one left out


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
    assert r.stdout.split()[1] == "3"
