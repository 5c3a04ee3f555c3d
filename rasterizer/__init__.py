"""raster: a CPU tile rasterizer (GAMES101 pipeline and shading) with Numba-compiled kernels.

    scene = rasterizer.load_scene("scenes/normals.yaml", overrides=["camera.fov=35"])
    frame = rasterizer.render(scene, aovs=("depth",))
    frame.color   # (H, W, 3) float32 linear;  frame.depth, frame.aovs, frame.stats
"""
from . import _env  # noqa: F401  (sets NUMBA_CACHE_DIR before numba is imported)

__version__ = "0.1.0"

from .buffers import Frame, Visibility  # noqa: E402
from .errors import RenderError, SceneError  # noqa: E402
from .renderer import Renderer, render  # noqa: E402
from .scene import load_scene  # noqa: E402
from .output import write_image  # noqa: E402

__all__ = ["load_scene", "render", "Renderer", "Frame", "Visibility", "SceneError", "RenderError",
           "write_image", "__version__"]
