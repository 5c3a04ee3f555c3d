"""Scene files and the scene model: ``load_scene`` (YAML or a dict -> validated model),
``save_scene`` (model -> YAML), ``scene_summary``, and the model classes the Python API builds by
hand. Layout (each module's docstring says what it does and touches):

    model.py     the dataclasses; every scene key declared once as a field
    schema.py    keys of the sections that are not dataclasses (top level, objects, transform)
    yamlmap.py   checked reading, safe YAML with alias/size caps, key path -> line, located errors
    overrides.py --set key.path=value
    assets.py    asset search path and the one path policy (confine)
    budget.py    the resource estimate checked before anything large is allocated
    build.py     load_scene: validate, locate (check_scene stops there), load meshes, check the
                 budget, build
    assemble.py  the Scene from its parts: cameras and lights of the scene's files, defaults
    summary.py   scene_summary (raster info)
    save.py      save_scene
    docs.py      the scene reference tables of docs/scenes.md, generated from the declarations

    scene = load_scene("scenes/lights.yaml", overrides=["camera.fov=35"], assets=["~/assets"])

Pure Python/NumPy (no numba).
"""
from rasterizer.core.limits import (COVERAGE_MODES, DISPLACEMENT_MODES, MAX_SAMPLES_TOTAL,
                                    NORMAL_MAP_SPACES, SAMPLE_COUNTS, SHADERS, TANGENT_FRAMES,
                                    TILE_SIZES)
from rasterizer.assets.mesh_files import load_mesh  # noqa: F401
from rasterizer.assets.meshes import Mesh
from rasterizer.assets.textures import Texture
from rasterizer.scene.asset_paths import asset_search_path
from rasterizer.scene.build import DEFAULT_SCENE, load_scene
from rasterizer.scene.lights import LIGHT_TYPES, AreaShadow, Shadow
from rasterizer.scene.model import (Bump, Camera, Displacement, Lights, Material, NormalMap,
                                    RenderSettings, Scene, SceneObject, model_matrix)
from rasterizer.scene.save import save_scene
from rasterizer.scene.summary import scene_summary

__all__ = [
    "RenderSettings", "Camera", *(c.__name__ for c in LIGHT_TYPES), "Shadow", "AreaShadow",
    "Lights", "Texture", "NormalMap", "Bump", "Displacement",
    "Material", "SceneObject", "Scene", "Mesh",
    "load_scene", "save_scene", "scene_summary", "model_matrix", "asset_search_path", "DEFAULT_SCENE",
    "SHADERS", "SAMPLE_COUNTS", "MAX_SAMPLES_TOTAL", "COVERAGE_MODES", "TILE_SIZES",
    "NORMAL_MAP_SPACES", "DISPLACEMENT_MODES", "TANGENT_FRAMES",
]
globals().update({c.__name__: c for c in LIGHT_TYPES})   # PointLight, ...: the registry's classes
