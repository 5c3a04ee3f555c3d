"""Process set-up that must happen before numba is imported anywhere.

numba reads NUMBA_CACHE_DIR (and the threading-layer priority) when it is first imported; the in-tree __pycache__ default
breaks on read-only installs (see notes), so compiled kernels go to the user cache dir.
RASTER_CACHE_DIR overrides; an explicit NUMBA_CACHE_DIR is left alone.
"""
import os
import sys


def _cache_dir() -> str:
    explicit = os.environ.get("RASTER_CACHE_DIR")
    if explicit:
        return explicit
    try:
        from platformdirs import user_cache_dir
        base = user_cache_dir("raster", appauthor=False)
    except Exception:  # platformdirs missing: fall back to ~/.cache
        base = os.path.join(os.path.expanduser("~"), ".cache", "raster")
    return os.path.join(base, "numba")


if "numba" not in sys.modules and "NUMBA_CACHE_DIR" not in os.environ:
    _dir = _cache_dir()
    try:
        os.makedirs(_dir, exist_ok=True)
        if not os.access(_dir, os.W_OK):
            raise OSError
    except OSError:
        import tempfile
        _dir = os.path.join(tempfile.gettempdir(), f"raster-numba-{os.getuid() if hasattr(os, 'getuid') else 'user'}")
        os.makedirs(_dir, exist_ok=True)
    os.environ["NUMBA_CACHE_DIR"] = _dir

elif "numba" in sys.modules and "NUMBA_CACHE_DIR" not in os.environ:
    # numba was imported first (e.g. by a test): its config is already read, so set it directly;
    # the cache locator reads config.CACHE_DIR when each kernel is decorated
    _dir = _cache_dir()
    os.makedirs(_dir, exist_ok=True)
    os.environ["NUMBA_CACHE_DIR"] = _dir
    sys.modules["numba"].config.CACHE_DIR = _dir

if "numba" not in sys.modules:
    # OpenMP first when present: the lowest launch cost, and no failed TBB probe (~5-80 ms) in
    # every process on machines without TBB; tbb and workqueue stay as fallbacks
    os.environ.setdefault("NUMBA_THREADING_LAYER_PRIORITY", "omp tbb workqueue")

CACHE_DIR = os.environ.get("NUMBA_CACHE_DIR", "")
