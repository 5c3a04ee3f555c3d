"""The Scene from its validated parts (build.load_scene's last step): the cameras and lights the
scene's files give (camera.from_file, a glTF or mesh file given as the scene, KHR_lights_punctual,
the default rig for glTF materials), the area-light/pbr check and the defaults marked."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from rasterizer.assets.gltf import is_gltf
from rasterizer.core.keys import suggest
from rasterizer.core.limits import MESH_EXTENSIONS
from rasterizer.scene.defaults import mark_defaults
from rasterizer.scene.gltf_scene import default_rig, framing_camera
from rasterizer.scene.model import Scene, area_pbr_problem

__all__ = ["finish", "is_mesh_scene"]


def is_mesh_scene(path) -> bool:
    """Whether a scene path is a mesh file rendered as a whole scene (by its extension)."""
    return Path(path).suffix.lower() in MESH_EXTENSIONS


def finish(v, data, spath, render, camera, lights, materials, textures, objects, assets):
    """The Scene: the cameras and lights the scene's files give, the defaults marked."""
    gltf_source = is_gltf(spath) if spath else False
    mesh_source = not gltf_source and spath is not None and is_mesh_scene(spath)
    camera = _file_camera(v, camera, assets, render, gltf_source)
    if mesh_source:
        camera = _mesh_camera(camera, data.get("camera"), objects, render)
    given = data.get("render") or {}
    if gltf_source and camera.aspect and "width" not in given and "height" not in given:
        render.width = max(1, round(render.height * camera.aspect))   # the camera's own shape
        camera.aspect = None
    lights = _file_lights(lights, assets, camera, objects)
    scene = Scene(path=spath, render=render, camera=camera, lights=lights, materials=materials,
                  textures=textures, objects=objects, data=data)
    problem = area_pbr_problem(scene)
    if problem:
        v.fail(("lights", "areas", 0), problem[1])
    cam = data.get("camera") if isinstance(data.get("camera"), dict) else {}
    camera_given = (None if gltf_source or mesh_source or "eye" in cam or "target" in cam
                    or cam.get("from_file") is not None else set(cam))
    mark_defaults(scene, camera_given=camera_given,
                  lights_given="lights" in data or getattr(lights, "default_rig", False))
    return scene


def _file_camera(v, camera, assets, render, gltf_source):
    """camera.from_file resolved against the scene's glTF objects (name or index, in object
    order); a .gltf/.glb given as the scene: its first camera, else one framing its bounds."""
    which = camera.from_file
    if which is None and gltf_source:
        if assets[0][1].g.cameras:
            which = 0
        else:
            g = assets[0][1].g
            lo, hi = g.bounds
            return framing_camera(lo, hi, aspect=render.width / render.height)
    if which is None:
        return camera
    if not assets:
        v.fail(("camera", "from_file"), "no object of this scene is a glTF file")
    if isinstance(which, str) and not which.isdigit():
        for P, a, model in assets:
            if which in a.camera_names():
                return a.camera(which, model)
        names = [n for _, a, _ in assets for n in a.camera_names()]
        v.fail(("camera", "from_file"), f"no camera named {which!r}{suggest(which, names)} in the "
               f"scene's glTF files (cameras: {', '.join(map(repr, names)) or 'none'})")
    i = int(which)
    for P, a, model in assets:
        n = len(a.g.cameras)
        if i < n:
            return a.camera(i, model)
        i -= n
    total = sum(len(a.g.cameras) for _, a, _ in assets)
    v.fail(("camera", "from_file"), f"camera index {which} out of range: the scene's glTF files "
           f"have {total} camera(s)")


def _mesh_camera(camera, given, objects, render):
    """The camera of a mesh file given as the scene: one framing the mesh (framing_camera, the
    camera's fov and aspect), unless the overrides place the camera (camera.eye or .target)."""
    given = given if isinstance(given, dict) else {}
    if "eye" in given or "target" in given or camera.type != "perspective":
        return camera
    pts = np.concatenate([o.mesh.positions.astype(np.float64) @ o.model[:3, :3].T + o.model[:3, 3]
                          for o in objects])
    framed = framing_camera(pts.min(axis=0), pts.max(axis=0), fov=camera.fov,
                            aspect=render.width / render.height)
    if "near" in given or "far" in given:
        framed.near, framed.far = camera.near, camera.far
    return framed


def _file_lights(lights, assets, camera, objects):
    """The scene's lights plus every glTF object's KHR_lights_punctual lights (placed by the
    object's transform); with no light anywhere and an object drawn with a file's material,
    the default rig (defaults.PBR_RIG)."""
    lights.from_files = []
    for P, a, model in assets:
        for light in a.lights(model):
            lights.append(light)
            lights.from_files.append(light)
    if not lights.all() and any(getattr(o.material, "gltf", None) for o in objects):
        rig, ambient = default_rig(camera)
        for light in rig:
            lights.append(light)
            lights.from_files.append(light)
        if not np.any(lights.ambient > 0):
            lights.ambient = np.full(3, ambient)
        lights.default_rig = True
    return lights
