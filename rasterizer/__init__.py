"""raster: a CPU tile rasterizer (GAMES101 pipeline and shading) with Numba-compiled kernels."""
from . import _env  # noqa: F401  (sets NUMBA_CACHE_DIR before numba is imported)

__version__ = "0.1.0"
