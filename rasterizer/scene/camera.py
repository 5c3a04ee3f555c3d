"""The scene camera: the model dataclass and its constructors (look_at, orthographic,
from_intrinsics with the OpenCV and OpenGL axis conventions).

The renderer builds the projection with geometry.projection(camera, width, height), which honours
`shift` (principal point off the image centre) and `aspect` (non-square pixels). The degenerate-up
test is geometry.up_parallel, the one look_at uses. Touches: keys, limits, geometry.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rasterizer.core.errors import SceneError
from rasterizer.core.transforms import up_parallel
from rasterizer.core.keys import (Choice, Custom, Int, Number, OrNull, Vec, coerce, key, keys_of,
                                  parse_arg, show, strict)
from rasterizer.core.limits import CAMERA_TYPES, MAX_SIZE, RIGID_EPS

__all__ = ["Camera", "fit_camera", "scene_bounds", "FIT_DIRECTION"]

FIT_DIRECTION = (0.0, -0.35, -1.0)      # the view direction of a fitted camera (world)


def _check_square(K):
    try:
        k = np.asarray(K, dtype=np.float64)
    except (TypeError, ValueError):
        raise SceneError(f"expected a 3x3 intrinsics matrix, got {show(K)}",
                         key="Camera.from_intrinsics(K)") from None
    if k.shape != (3, 3) or not np.isfinite(k).all():
        raise SceneError(f"expected a finite 3x3 matrix [[fx, s, cx], [0, fy, cy], [0, 0, 1]], got "
                         f"shape {k.shape}: {show(K)}", key="Camera.from_intrinsics(K)")
    return k


@strict
@dataclass(eq=False)
class Camera:
    """The view. Build one with `Camera.look_at`, `Camera.orthographic` or
    `Camera.from_intrinsics`, or load it from a scene file."""
    type: str = key(Choice(CAMERA_TYPES), "perspective", "the projection")
    eye: np.ndarray = key(Vec(3), [0, 0, 10], "camera position (world)")
    target: np.ndarray = key(Vec(3), [0, 0, 0], "the point looked at")
    up: np.ndarray = key(Vec(3), [0, 1, 0], "approximate up direction; must not be parallel to "
                         "target − eye")
    fov: float = key(Number(0, 180, lo_open=True, hi_open=True), 45.0,
                     "vertical field of view in degrees (perspective)")
    height: float = key(Number(0, lo_open=True), 2.0,
                        "vertical extent of the view volume in world units (orthographic)")
    near: float = key(Number(0, lo_open=True), 0.1, "near clipping distance")
    far: float = key(Number(), 50.0, "far clipping distance, > near")
    shift: np.ndarray = key(Vec(2, "2 numbers [x, y]"), [0, 0],
                            "lens shift in NDC units (1 = half the image): moves the principal "
                            "point off the image centre, x right, y up")
    aspect: float | None = key(OrNull(Number(0, lo_open=True), "the image's width/height"), None,
                               "width/height of the view volume; differs from the image's for "
                               "non-square pixels")
    from_file: str | int | None = key(OrNull(Custom(
        "a camera name or index", accept=lambda v: isinstance(v, (str, int)) and
        not isinstance(v, bool) and (not isinstance(v, int) or v >= 0) and v != "",
        doc="a camera name or index"), "none"), None,
        "a camera of the scene's glTF objects (by name, or index in file order), placed by its "
        "node and the object's transform; the other camera keys are then ignored")

    def __post_init__(self):
        coerce(self, "Camera")

    def problems(self, given=None) -> list:
        """[(key, message)] for what relates several keys: far > near, a view direction, an up
        that is not parallel to it (geometry.up_parallel, the test look_at uses too). `given`
        (the keys a scene file set) picks which key an error names; None: the key itself."""
        g = set(keys_of(Camera)) if given is None else set(given)
        out = []
        if not self.far > self.near:
            out.append(("far" if "far" in g else "near",
                        f"expected far > near, got near = {self.near:g}, far = {self.far:g}"))
        fwd = self.target - self.eye
        if not np.linalg.norm(fwd) > 0:
            out.append(("target" if "target" in g else "eye",
                        f"target equals eye {show(self.eye.tolist())}: no view direction"))
        elif up_parallel(fwd, self.up):
            out.append(("up" if "up" in g else "",
                        f"up is zero or parallel to the view direction (target − eye = "
                        f"{show(fwd.tolist())})"))
        return out

    def check(self, where="Camera"):
        for k, msg in self.problems():
            raise SceneError(msg, key=f"{where}({k})" if k else where)
        return self

    @classmethod
    def look_at(cls, eye, target, up=(0, 1, 0), fov=None, near=None, far=None) -> "Camera":
        """A perspective camera at `eye` looking at `target`; fov is vertical, in degrees."""
        kw = {k: v for k, v in dict(fov=fov, near=near, far=far).items() if v is not None}
        return cls(type="perspective", eye=eye, target=target, up=up, **kw).check("Camera.look_at")

    @classmethod
    def fit(cls, scene_or_bounds, direction=FIT_DIRECTION, fov=45.0, up=(0, 1, 0), aspect=None,
            type="perspective", near=None, far=None) -> "Camera":
        """A camera that frames a Scene (its objects' world-space bounds) or bounds
        ((x0, y0, z0), (x1, y1, z1)): it looks along `direction` at the centre, from the
        distance at which the bounds' bounding sphere fills the smaller field of view (5 %
        margin); near and far enclose the sphere unless given. aspect: width/height of the
        image (default: the scene's, 1 for bounds). type "orthographic" fits `height` instead."""
        return fit_camera(scene_or_bounds, direction, fov, up, aspect, type, near, far)

    @classmethod
    def orthographic(cls, eye, target, up=(0, 1, 0), height=None, near=None, far=None) -> "Camera":
        """An orthographic camera whose view volume is `height` world units tall."""
        kw = {k: v for k, v in dict(height=height, near=near, far=far).items() if v is not None}
        return cls(type="orthographic", eye=eye, target=target, up=up,
                   **kw).check("Camera.orthographic")

    @classmethod
    def from_intrinsics(cls, K, width, height, world_to_camera=None, convention="opencv",
                        near=None, far=None) -> "Camera":
        """A pinhole camera from a 3x3 intrinsics matrix K = [[fx, s, cx], [0, fy, cy], [0, 0, 1]]
        (pixels) for a width x height image, placed by the 4x4 rigid `world_to_camera` matrix.

        convention says which camera axes world_to_camera maps to:
          * "opencv": x right, y down, z forward (the camera looks along +z). Pixel (u, v) =
            (fx·x/z + s·y/z + cx, fy·y/z + cy); integer pixel coordinates are pixel centres (the
            centre of the top-left pixel is (0, 0), so a centred principal point is
            cx = (width − 1)/2).
          * "opengl": x right, y up, z backward (the camera looks along −z), as this renderer's
            view space; the same K applies to (x, −y, −z).
        A principal point off the centre becomes `shift`, fx ≠ fy becomes `aspect`; the renderer
        draws pixel (u, v) at window position (u + 0.5, v + 0.5). Skew (s ≠ 0) is not supported.
        world_to_camera None: the camera sits at the origin looking down the convention's
        forward axis.
        """
        where = "Camera.from_intrinsics"
        k = _check_square(K)
        w = parse_arg(Int(1, MAX_SIZE), width, where, "width")
        h = parse_arg(Int(1, MAX_SIZE), height, where, "height")
        conv = parse_arg(Choice(("opencv", "opengl")), convention, where, "convention")
        if k[2, 2] != 1.0 and k[2, 2] != 0.0:
            k = k / k[2, 2]
        fx, s, cx, fy, cy = k[0, 0], k[0, 1], k[0, 2], k[1, 1], k[1, 2]
        if not (fx > 0 and fy > 0) or k[1, 0] != 0 or k[2, 0] != 0 or k[2, 1] != 0 or k[2, 2] != 1:
            raise SceneError(f"expected [[fx, s, cx], [0, fy, cy], [0, 0, 1]] with fx, fy > 0, got "
                             f"{show(k.tolist())}", key=f"{where}(K)")
        if abs(s) > 1e-9 * fx:
            raise SceneError(f"skew s = {s:g} is not supported (only s = 0)", key=f"{where}(K)")
        if world_to_camera is None:
            m = np.eye(4)
        else:
            try:
                m = np.asarray(world_to_camera, dtype=np.float64)
            except (TypeError, ValueError):
                m = np.zeros(0)
            if m.shape != (4, 4) or not np.isfinite(m).all() or \
                    not np.array_equal(m[3], [0.0, 0.0, 0.0, 1.0]):
                raise SceneError(f"expected a 4x4 rigid matrix [[R, t], [0, 0, 0, 1]], got "
                                 f"{show(world_to_camera)}", key=f"{where}(world_to_camera)")
            r = m[:3, :3]
            if np.abs(r @ r.T - np.eye(3)).max() > RIGID_EPS or np.linalg.det(r) < 0:
                raise SceneError("expected a rigid transform: the 3x3 part must be a rotation "
                                 "(orthonormal, determinant +1), without scale or mirroring",
                                 key=f"{where}(world_to_camera)")
        view = np.diag([1.0, -1.0, -1.0, 1.0]) @ m if conv == "opencv" else m
        r, t = view[:3, :3], view[:3, 3]
        eye = -r.T @ t
        fov = math.degrees(2.0 * math.atan(h / (2.0 * fy)))
        kw = {k_: v for k_, v in dict(near=near, far=far).items() if v is not None}
        return cls(type="perspective", eye=eye, target=eye - r[2], up=r[1], fov=fov,
                   aspect=(w / h) * (fy / fx),
                   shift=[2.0 * (cx + 0.5) / w - 1.0, 1.0 - 2.0 * (cy + 0.5) / h],
                   **kw).check(where)


def scene_bounds(scene):
    """(lo, hi) world-space AABB of every object (each mesh's box under its model matrix), or
    None for a scene with no finite vertex."""
    lo = np.full(3, np.inf)
    hi = np.full(3, -np.inf)
    for o in scene.objects:
        p = np.asarray(o.mesh.positions, np.float64)
        if p.size == 0:
            continue
        ok = np.isfinite(p).all(axis=1)
        if not ok.any():
            continue
        p = p[ok]
        a, b = p.min(axis=0), p.max(axis=0)
        corners = np.array([[x, y, z] for x in (a[0], b[0]) for y in (a[1], b[1])
                            for z in (a[2], b[2])])
        w = corners @ np.asarray(o.model, np.float64)[:3, :3].T + np.asarray(o.model)[:3, 3]
        lo, hi = np.minimum(lo, w.min(axis=0)), np.maximum(hi, w.max(axis=0))
    if not (np.isfinite(lo).all() and np.isfinite(hi).all()):
        return None
    return lo, hi


def _bounds_of(what, where):
    if hasattr(what, "objects"):
        b = scene_bounds(what)
        if b is None:
            raise SceneError("the scene has no objects (no vertices) to frame", key=f"{where}(scene)")
        return b
    try:
        b = np.asarray(what, np.float64)
    except (TypeError, ValueError):
        b = np.zeros(0)
    if b.shape != (2, 3) or not np.isfinite(b).all() or (b[1] < b[0]).any():
        raise SceneError(f"expected a Scene or bounds ((x0, y0, z0), (x1, y1, z1)) with lo <= hi, "
                         f"got {what!r}"[:200], key=f"{where}(bounds)")
    return b[0], b[1]


def fit_camera(what, direction=FIT_DIRECTION, fov=45.0, up=(0.0, 1.0, 0.0), aspect=None,
               type="perspective", near=None, far=None, where="Camera.fit") -> Camera:
    """A camera looking along `direction` at the centre of `what` (a Scene or (lo, hi) bounds)
    from the distance at which the bounds' bounding sphere fills the smaller field of view
    (perspective) or the view volume (orthographic). aspect: width/height (default: the scene's
    image, 1 for bounds). near/far: fitted around the sphere unless given."""
    lo, hi = _bounds_of(what, where)
    if aspect is None:
        aspect = (what.render.width / what.render.height) if hasattr(what, "render") else 1.0
    d = np.asarray(direction, np.float64)
    if d.shape != (3,) or not np.isfinite(d).all() or not np.linalg.norm(d) > 0:
        raise SceneError(f"expected a non-zero direction [x, y, z], got {direction!r}",
                         key=f"{where}(direction)")
    d = d / np.linalg.norm(d)
    centre = (lo + hi) / 2
    r = float(np.linalg.norm(hi - lo)) / 2
    if not r > 0:
        r = 1.0                     # a point or empty box: a unit sphere around it
    probe = Camera(type=type, fov=fov, up=up)     # parses fov, up, type like any camera
    if up_parallel(d, probe.up):                  # looking straight down/up: screen-up is -Z
        probe.up = np.array([0.0, 0.0, -1.0 if d[1] < 0 else 1.0])
    if probe.type == "orthographic":
        dist = 2.0 * r
        height = 2.0 * r * max(1.0, 1.0 / aspect) * 1.05
        extra = {"height": height}
    else:
        half = math.radians(probe.fov) / 2
        half_h = math.atan(math.tan(half) * aspect)
        dist = r / math.sin(min(half, half_h)) * 1.05
        extra = {"fov": probe.fov}
    near = max((dist - r) * 0.5, r * 1e-3) if near is None else near
    far = (dist + r) * 1.5 if far is None else far
    if not far > near:
        far = near + (dist + r) * 1.5
    cam = Camera(type=probe.type, eye=centre - d * dist, target=centre, up=probe.up, near=near,
                 far=far, **extra)
    return cam.check(where)
