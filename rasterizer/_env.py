"""Process set-up that must happen before numba is imported anywhere.

numba reads NUMBA_CACHE_DIR (and the threading-layer priority) when it is first imported. The
in-tree __pycache__ default breaks on read-only installs, so compiled kernels go to the user cache
folder (RASTER_CACHE_DIR overrides it; an explicit NUMBA_CACHE_DIR is left alone).

The kernel folder is keyed by a hash of every .py file of this package: numba's own cache checks
only the source file of the function it compiled, so an edit to a helper or a constant in another
module (limits.py, a shared @njit helper) would otherwise load stale machine code. With the key,
any edit anywhere in the package gives a fresh folder, and modules may share jitted helpers and
constants freely. Old folders beyond the newest few are removed when a new one is created.
"""
import hashlib
import os
import sys
import time

PACKAGE_DIR = os.path.dirname(os.path.abspath(__file__))
KEEP_FOLDERS = 3                  # kernel folders of other source versions kept for a while
_STALE_SECONDS = 3600.0           # ... and never removed while younger than this


def source_hash(package_dir: str = PACKAGE_DIR) -> str:
    """16 hex digits over the relative paths and bytes of every .py file under package_dir."""
    h = hashlib.sha256()
    for root, dirs, files in os.walk(package_dir):
        dirs[:] = sorted(d for d in dirs if d != "__pycache__" and not d.startswith("."))
        for name in sorted(files):
            if not name.endswith(".py"):
                continue
            path = os.path.join(root, name)
            h.update(os.path.relpath(path, package_dir).replace(os.sep, "/").encode())
            h.update(b"\0")
            with open(path, "rb") as f:
                h.update(f.read())
            h.update(b"\0")
    return h.hexdigest()[:16]


def _base_dir() -> str:
    explicit = os.environ.get("RASTER_CACHE_DIR")
    if explicit:
        return explicit
    try:
        from platformdirs import user_cache_dir
        base = user_cache_dir("raster", appauthor=False)
    except Exception:  # platformdirs missing: fall back to ~/.cache
        base = os.path.join(os.path.expanduser("~"), ".cache", "raster")
    return os.path.join(base, "numba")


def _prune(base: str, keep: str):
    """Remove kernel folders of other source versions: all but the newest KEEP_FOLDERS, and only
    those untouched for an hour (another process of an older version may still be using one)."""
    import shutil
    try:
        entries = [e for e in os.scandir(base) if e.is_dir() and e.name != keep
                   and len(e.name) == 16 and all(c in "0123456789abcdef" for c in e.name)]
    except OSError:
        return
    entries.sort(key=lambda e: e.stat().st_mtime, reverse=True)
    now = time.time()
    for e in entries[KEEP_FOLDERS:]:
        if now - e.stat().st_mtime > _STALE_SECONDS:
            shutil.rmtree(e.path, ignore_errors=True)


def _cache_dir() -> str:
    base = _base_dir()
    key = source_hash()
    folder = os.path.join(base, key)
    if not os.path.isdir(folder):
        os.makedirs(folder, exist_ok=True)
        _prune(base, key)
    return folder


def _writable_cache_dir() -> str:
    try:
        folder = _cache_dir()
        if not os.access(folder, os.W_OK):
            raise OSError
        return folder
    except OSError:
        import tempfile
        uid = os.getuid() if hasattr(os, "getuid") else "user"
        folder = os.path.join(tempfile.gettempdir(), f"raster-numba-{uid}", source_hash())
        os.makedirs(folder, exist_ok=True)
        return folder


if "NUMBA_CACHE_DIR" not in os.environ:
    _dir = _writable_cache_dir()
    os.environ["NUMBA_CACHE_DIR"] = _dir
    if "numba" in sys.modules:
        # numba was imported first (e.g. by a test): its config is already read, so set it
        # directly; the cache locator reads config.CACHE_DIR when each kernel is decorated
        sys.modules["numba"].config.CACHE_DIR = _dir

if "numba" not in sys.modules:
    # OpenMP first when present: the lowest launch cost, and no failed TBB probe (~5-80 ms) in
    # every process on machines without TBB; tbb and workqueue stay as fallbacks
    os.environ.setdefault("NUMBA_THREADING_LAYER_PRIORITY", "omp tbb workqueue")

CACHE_DIR = os.environ.get("NUMBA_CACHE_DIR", "")
