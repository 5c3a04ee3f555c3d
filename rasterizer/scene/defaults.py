"""What a scene gets when it leaves something out: a camera fitted to the scene's bounds when it
places none, the default light rig when it has no lights at all, and the reasons a frame can come
out empty or black (the warnings the renderer gives).

* Camera: a scene without ``camera`` (or whose ``camera`` sets neither ``eye`` nor ``target``;
  in Python: ``Scene()`` without ``camera=`` and a camera never replaced or moved) is rendered
  with ``Camera.fit(scene, ...)`` using the camera's own type, fov, up (and near/far when given):
  it looks at the centre of the scene's world-space bounds along FIT_DIRECTION (from the front,
  +Z, and about 19° above, so flat things lying in the XZ or the XY plane both show), from the
  distance at which the bounding sphere of the bounds fills the smaller of the two fields of
  view.
* Lights: a scene without a ``lights`` key (in Python: ``Scene()`` without ``lights=`` or
  ``ambient=``, nothing appended, ambient left 0) whose objects use the lit shader (blinn_phong)
  gets DEFAULT_RIG: a key and a fill directional light placed relative to the camera and a
  little ambient. ``lights: {}`` (``Scene(lights=[])``) keeps the scene unlit. Scenes of unlit
  shaders (normal, color, depth) get no rig: light would not change their pixels.

The scene itself is never changed: `resolve(scene)` returns a shallow copy with the camera and
lights the frame uses, and the notes saying which defaults applied (Frame.stats["defaults"],
`raster info`). Pure NumPy: imports the scene model only.
"""
from __future__ import annotations

import copy

import numpy as np

from rasterizer.core.errors import SceneError
from rasterizer.scene.camera import fit_camera, scene_bounds  # noqa: F401  (scene_bounds: API)
from rasterizer.scene.lights import DirectionalLight, Lights

__all__ = ["DEFAULT_RIG", "PBR_RIG", "pbr_rig", "scene_bounds", "fit_camera", "default_rig", "resolve", "lit_objects",
           "empty_frame_reasons", "RenderWarning"]

# the rig, in the camera's frame (x right, y up, z towards the viewer): directions the light
# travels, irradiance; ambient Ia. Key from the upper left behind the camera, fill from the right.
DEFAULT_RIG = {"key": ((0.45, -0.6, -1.0), 0.8), "fill": ((-0.7, -0.1, -1.0), 0.3), "ambient": 0.1}
# the rig of a scene with pbr objects (a glTF file's materials) and no light anywhere: a key
# light from above the camera's left shoulder and a dimmer fill from the right, as irradiance
# in lux-like units (a white pbr surface facing the key shows 3/π ≈ 0.95), and a little ambient
PBR_RIG = {"key": 3.0, "fill": 1.0, "ambient": 0.1}


class RenderWarning(UserWarning):
    """A frame that will come out empty or black for a reason the renderer can name."""


def default_rig(camera) -> Lights:
    """DEFAULT_RIG placed in world space relative to `camera` (key and fill directional lights)."""
    eye = np.asarray(camera.eye, np.float64)
    fwd = np.asarray(camera.target, np.float64) - eye
    fwd /= np.linalg.norm(fwd)
    right = np.cross(fwd, np.asarray(camera.up, np.float64))
    right /= np.linalg.norm(right)
    up = np.cross(right, fwd)
    lights = Lights(ambient=DEFAULT_RIG["ambient"])
    for name in ("key", "fill"):
        (x, y, z), e = DEFAULT_RIG[name]
        lights.append(DirectionalLight(direction=x * right + y * up - z * fwd, irradiance=e))
    return lights


def pbr_rig(camera):
    """PBR_RIG's lights for `camera`: [key, fill] directional lights and the ambient."""
    eye, target = np.asarray(camera.eye, np.float64), np.asarray(camera.target, np.float64)
    fwd = target - eye
    fwd /= np.linalg.norm(fwd)
    right = np.cross(fwd, np.asarray(camera.up, np.float64))
    right /= np.linalg.norm(right) or 1.0
    up = np.cross(right, fwd)
    key = fwd - 0.6 * up + 0.5 * right        # travels away from the camera, down, to the right
    fill = fwd + 0.2 * up - 0.8 * right
    return [DirectionalLight(direction=key, irradiance=PBR_RIG["key"]),
            DirectionalLight(direction=fill, irradiance=PBR_RIG["fill"])], PBR_RIG["ambient"]


def lit_objects(scene) -> list:
    """Indices of the objects whose material is lit (blinn_phong, pbr)."""
    return [i for i, o in enumerate(scene.objects) if o.material.shader in ("blinn_phong", "pbr")]


def _camera_is_auto(scene):
    auto = getattr(scene, "_auto_camera", None)
    if auto is None or auto[0] is not scene.camera:
        return None
    cam, given, snap = auto
    if any(not np.array_equal(getattr(cam, k), v) for k, v in snap.items()):
        return None                 # moved in Python after the scene was made
    return given


def _lights_are_auto(scene):
    L = scene.lights
    return getattr(scene, "_auto_lights", None) is L and not L.all() and not np.any(L.ambient)


def resolve(scene):
    """(the scene the frame renders, [notes]): a shallow copy with the fitted camera and/or the
    default rig when they apply, else `scene` itself."""
    notes = []
    camera, lights = scene.camera, scene.lights
    given = _camera_is_auto(scene)
    if given is not None and scene.objects:
        c = scene.camera
        kw = {k: getattr(c, k) for k in ("near", "far") if k in given}
        try:
            camera = fit_camera(scene, fov=c.fov, up=c.up, type=c.type, where="camera", **kw)
            notes.append("camera: none placed in the scene, fitted to its bounds (Camera.fit: "
                         "from the front and above, looking at the bounds' centre)")
        except SceneError:
            camera = scene.camera   # nothing finite to frame: the fixed default stays
    lit = lit_objects(scene) if _lights_are_auto(scene) else []
    if any(scene.objects[i].material.shader == "pbr" for i in lit):
        rig, ambient = pbr_rig(camera)
        lights = Lights(ambient=ambient)
        for light in rig:
            lights.append(light)
        notes.append("lights: none in the scene, the glTF default rig (pbr materials: a key and "
                     "a fill directional light of irradiance 3 and 1, ambient 0.1)")
    elif lit:
        lights = default_rig(camera)
        notes.append("lights: none in the scene, the default light rig (a key and a fill "
                     "directional light from the camera's side, ambient 0.1)")
    if not notes:
        return scene, notes
    out = copy.copy(scene)
    object.__setattr__(out, "camera", camera)
    object.__setattr__(out, "lights", lights)
    return out, notes


def mark_defaults(scene, camera_given=None, lights_given=True):
    """Record on a Scene which of its camera and lights are defaults: camera_given is the set of
    camera keys a file gave (None: a camera was given); lights_given False: no lights key."""
    if camera_given is not None:
        c = scene.camera
        object.__setattr__(scene, "_auto_camera", (c, frozenset(camera_given),
                                                   {k: np.array(getattr(c, k)) for k in ("eye", "target")}))
    else:
        object.__setattr__(scene, "_auto_camera", None)
    object.__setattr__(scene, "_auto_lights", None if lights_given else scene.lights)


def camera_is_fitted(scene) -> bool:
    return _camera_is_auto(scene) is not None


def lights_are_default(scene) -> bool:
    return _lights_are_auto(scene)


def _view_space_corners(scene, camera, obj):
    from rasterizer.core.transforms import camera_matrices
    p = np.asarray(obj.mesh.positions, np.float64)
    ok = np.isfinite(p).all(axis=1) if p.size else np.zeros(0, bool)
    if not ok.any():
        return None
    p = p[ok]
    a, b = p.min(axis=0), p.max(axis=0)
    corners = np.array([[x, y, z, 1.0] for x in (a[0], b[0]) for y in (a[1], b[1])
                        for z in (a[2], b[2])])
    view, proj, _ = camera_matrices(camera, scene.render.width, scene.render.height)
    world = corners @ np.asarray(obj.model, np.float64).T
    return world, world @ np.asarray(view, np.float64).T, world @ (np.asarray(proj) @ view).T


def empty_frame_reasons(scene, stats) -> list:
    """Messages for a frame that is empty or black for a reason that can be named: no objects,
    every object behind the camera or outside the view, every triangle culled, the camera inside
    an object, lit objects with no light."""
    cam, r = scene.camera, scene.render
    out = []
    if not scene.objects:
        return ["the scene has no objects: the frame is only the background"]
    if stats.get("samples_covered", 1) == 0 and not stats.get("transparent_fragments"):
        behind = outside = 0
        inside = []
        eye = np.asarray(cam.eye, np.float64)
        for o in scene.objects:
            c = _view_space_corners(scene, cam, o)
            if c is None:
                continue
            world, v, clip = c
            lo, hi = world[:, :3].min(axis=0), world[:, :3].max(axis=0)
            if (eye >= lo).all() and (eye <= hi).all():
                inside.append(o.name)
            if cam.type == "perspective" and (v[:, 2] > -cam.near).all():
                behind += 1
            elif any((clip[:, i] > clip[:, 3]).all() or (clip[:, i] < -clip[:, 3]).all()
                     for i in range(3)):
                outside += 1
        n = len(scene.objects)
        if inside:
            out.append(f"the camera (eye {np.round(eye, 4).tolist()}) is inside object "
                       f"\"{inside[0]}\"'s bounds and nothing was drawn: move camera.eye out")
        elif behind == n:
            out.append("every object is behind the camera (or nearer than camera.near): nothing "
                       "was drawn; check camera.eye and camera.target")
        elif behind + outside == n:
            out.append("every object is outside the camera's view: nothing was drawn; check "
                       "camera.eye, target, fov and near/far (or leave the camera out to fit it)")
        elif stats.get("culled_facing", 0) and \
                stats.get("culled_facing", 0) + stats.get("culled_zero_area", 0) >= \
                stats.get("triangles_in", 1) - stats.get("triangles_outside", 0):
            why, fix = ((f"render.cull: {r.cull}", "render.cull: none") if r.cull != "none" else
                        ("materials with double_sided: false", "double_sided: true"))
            out.append(f"every triangle was culled ({why}): nothing was drawn; use {fix}, or "
                       f"check the winding")
        else:
            out.append("nothing was drawn: no triangle covers a sample (objects outside the view "
                       "or smaller than a sample)")
        return out
    lit = lit_objects(scene)
    L = scene.lights
    if lit and len(lit) == len(scene.objects) and not L.all() and not np.any(L.ambient) and \
            not np.any(r.background):
        out.append("the scene has no light (no ambient, point, directional or spot light) and "
                   "every object uses a lit shader (blinn_phong, pbr), so the frame is black: add a "
                   "light, or leave the lights key out of the scene for the default light rig")
    return out

