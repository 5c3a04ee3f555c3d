"""raster: a CPU tile rasterizer (GAMES101 pipeline and shading) with Numba-compiled kernels.

    scene = rasterizer.load_scene("scenes/normals.yaml", overrides=["camera.fov=35"])
    frame = rasterizer.render(scene, aovs=("depth",))
    frame.color   # (H, W, 3) float32 linear;  frame.depth, frame.aovs, frame.stats

Scenes can also be built by hand (README "Building scenes in Python"):

    scene = rasterizer.Scene(width=640, height=480)
    scene.add(rasterizer.Mesh(vertices, faces), material=rasterizer.Material(color=(0.8, 0.3, 0.2)))
    scene.camera = rasterizer.Camera.look_at(eye=(0, 1, 5), target=(0, 0, 0))
"""
from . import _env  # noqa: F401  (sets NUMBA_CACHE_DIR before numba is imported)

__version__ = "0.1.0"

from .buffers import Frame, Visibility  # noqa: E402
from .errors import RenderError, SceneError  # noqa: E402
from .renderer import Renderer, render  # noqa: E402
from .scene import (Bump, Camera, Displacement, Lights, Material, Mesh, NormalMap,  # noqa: E402
                    PointLight, RenderSettings, Scene, SceneObject, Texture, load_scene, save_scene)
from .output import write_image  # noqa: E402

__all__ = ["load_scene", "save_scene", "render", "Renderer", "Frame", "Visibility", "SceneError",
           "RenderError", "write_image", "__version__",
           "Scene", "Mesh", "Material", "Texture", "Camera", "PointLight", "Lights", "NormalMap",
           "Bump", "Displacement", "RenderSettings", "SceneObject"]
