"""The kernel cache folder is keyed by a hash of the package's sources (rasterizer.core.env): numba's
own cache only checks the file of the function it compiled, so an edit to a helper or constant in
another module must still give every kernel a fresh folder."""
import os
import shutil
import subprocess
import sys
from pathlib import Path

import rasterizer
from rasterizer.core import env as _env

PKG = Path(rasterizer.__file__).resolve().parent


def _copy(tmp_path):
    dst = tmp_path / "rasterizer"
    shutil.copytree(PKG, dst, ignore=shutil.ignore_patterns("__pycache__"))
    return dst


def test_editing_a_helper_in_another_file_changes_the_folder(tmp_path):
    pkg = _copy(tmp_path)
    before = _env.source_hash(str(pkg))
    assert before == _env.source_hash(str(PKG))           # same sources, same key
    limits = pkg / "core" / "limits.py"
    limits.write_text(limits.read_text().replace("SHADE_BLOCK = 1024", "SHADE_BLOCK = 512"))
    assert _env.source_hash(str(pkg)) != before
    # a new module (a shared helper) changes it too
    (pkg / "extra_helper.py").write_text("X = 1\n")
    assert len({before, _env.source_hash(str(pkg))}) == 2


def test_caches_and_other_files_do_not_change_the_key(tmp_path):
    pkg = _copy(tmp_path)
    before = _env.source_hash(str(pkg))
    (pkg / "__pycache__").mkdir(exist_ok=True)
    (pkg / "__pycache__" / "x.cpython-311.pyc").write_bytes(b"junk")
    (pkg / "data" / "notes.txt").write_text("not python")
    assert _env.source_hash(str(pkg)) == before


def test_process_uses_the_keyed_folder_under_raster_cache_dir(tmp_path):
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env["RASTER_CACHE_DIR"] = str(tmp_path / "kc")
    out = subprocess.run([sys.executable, "-c", "import rasterizer.core.env as e; print(e.CACHE_DIR)"],
                         env=env, capture_output=True, text=True, check=True).stdout.strip()
    assert Path(out) == tmp_path / "kc" / _env.source_hash()
    assert Path(out).is_dir()


def test_old_folders_are_pruned_but_recent_ones_kept(tmp_path):
    base = tmp_path / "kc"
    base.mkdir()
    old = []
    for i in range(6):
        d = base / f"{i:016x}"
        d.mkdir()
        t = 1_000_000 + i                    # decades ago
        os.utime(d, (t, t))
        old.append(d)
    recent = base / ("f" * 16)
    recent.mkdir()                           # young: kept whatever its rank
    other = base / "not-a-kernel-folder"
    other.mkdir()
    _env._prune(str(base), keep="0" * 15 + "9")
    left = sorted(p.name for p in base.iterdir())
    # newest KEEP_FOLDERS survive (recent + the two youngest old ones), unrelated folders stay
    assert recent.name in left and other.name in left
    assert [p.name for p in old[-2:]] == [n for n in left if n in {p.name for p in old}]
