"""raster: a CPU tile rasterizer (GAMES101 pipeline and shading) with Numba-compiled kernels.

    scene = rasterizer.load_scene("scenes/normals.yaml", overrides=["camera.fov=35"])
    frame = rasterizer.render(scene, aovs=("depth",))
    frame.color   # (H, W, 3) float32 linear;  frame.depth, frame.aovs, frame.stats

Scenes can also be built by hand (docs/python.md, "Building scenes"):

    scene = rasterizer.Scene(width=640, height=480)
    scene.add(rasterizer.Mesh(vertices, faces), material=rasterizer.Material(color=(0.8, 0.3, 0.2)))
    scene.camera = rasterizer.Camera.look_at(eye=(0, 1, 5), target=(0, 0, 0))

Names are imported on first use, so `import rasterizer.core.limits` (or the CLI's --help) does not load
numba or the kernels.
"""
import importlib as _importlib

from rasterizer.core import (env as _env)  # noqa: F401  (sets NUMBA_CACHE_DIR before numba is imported)

from rasterizer.core import __version__  # noqa: F401

_EXPORTS = {
    "RenderWarning": "scene.defaults", "asset_path": "scene.asset_paths", "warmup": "frame.precompile",
    "render": "frame.renderer", "Renderer": "frame.renderer", "Frame": "frame.frame",
    "Visibility": "tiles.visibility", "SceneError": "core.errors", "RenderError": "core.errors",
    "write_image": "frame.output",
    **{name: "scene" for name in ("load_scene", "save_scene", "Scene", "Mesh", "Material",
                                  "Texture", "Camera", "Shadow", "AreaShadow", "Lights",
                                  "NormalMap", "Bump",
                                  "Displacement", "RenderSettings", "SceneObject")},
}
# ... and every light type of rasterizer.scene.lights.LIGHT_TYPES, looked up (with __all__) only
# when asked for, so that `import rasterizer` loads no scene code


def _light_names() -> dict:
    from rasterizer.scene.lights import LIGHT_TYPES
    return {c.__name__: "scene.lights" for c in LIGHT_TYPES}


def __getattr__(name):
    if name == "__all__":
        value = sorted({**_EXPORTS, **_light_names()}) + ["__version__"]
        globals()[name] = value
        return value
    module = _EXPORTS.get(name)
    if module is not None:
        value = getattr(_importlib.import_module(f".{module}", __name__), name)
        globals()[name] = value
        return value
    try:
        return _importlib.import_module(f".{name}", __name__)
    except ModuleNotFoundError as e:
        if e.name != f"{__name__}.{name}":
            raise
    if name in _light_names():
        value = getattr(_importlib.import_module(".scene.lights", __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    # the public names (and the standard module attributes), not the helpers of this file
    return sorted({n for n in globals() if not n.startswith("_") or n.startswith("__")} |
                  set(__getattr__("__all__")))
