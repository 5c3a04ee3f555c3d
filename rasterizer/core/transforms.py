"""Vertex stage: model / view / projection matrices and vertex transforms (NumPy, float64 maths).

Conventions (stated once, here and in the README):
  * world and view space are right-handed, +Y up; the camera looks down -Z in view space;
  * clip space is OpenGL's: after the divide by w, NDC x, y, z are in [-1, 1] (z = -1 at near);
  * window: x_win = (x_ndc/2 + 1/2) W, y_win = (1/2 - y_ndc/2) H, image row 0 is the top;
  * front faces are counter-clockwise on screen; normals go through the inverse transpose of the
    model matrix and shading happens in world space.
"""
import math

import numpy as np

from rasterizer.core.limits import UP_PARALLEL_EPS


def _cross(a, b) -> np.ndarray:
    """a × b of two 3-vectors: np.cross's products and differences in its order (the same
    bits), without its general-shape set-up (~30 µs a call, a shadowed frame makes dozens)."""
    a0, a1, a2 = float(a[0]), float(a[1]), float(a[2])
    b0, b1, b2 = float(b[0]), float(b[1]), float(b[2])
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def up_parallel(forward, up) -> bool:
    """True when `up` is zero or parallel to `forward` (no usable camera frame):
    |forward × up| <= UP_PARALLEL_EPS·|forward|·|up|.  The scene check and look_at share this test,
    so a camera the scene accepts is never given a substitute up."""
    f = np.asarray(forward, dtype=np.float64)
    u = np.asarray(up, dtype=np.float64)
    nu = float(np.linalg.norm(u))
    return not nu > 0 or float(np.linalg.norm(_cross(f, u))) <= UP_PARALLEL_EPS * float(np.linalg.norm(f)) * nu


def look_at(eye, target, up) -> np.ndarray:
    """View matrix. If up is parallel to the view direction a stable substitute up is used."""
    eye, target, up = (np.asarray(v, dtype=np.float64) for v in (eye, target, up))
    f = target - eye
    fn = np.linalg.norm(f)
    if not fn > 0:
        raise ValueError("camera eye and target coincide")
    degenerate = up_parallel(f, up)
    f = f / fn
    if degenerate:
        # only for cameras the scene check never saw (e.g. made by hand): pick the world axis
        # least aligned with f
        up = np.eye(3)[int(np.argmin(np.abs(f)))]
    s = _cross(f, up)
    s = s / np.linalg.norm(s)
    u = _cross(s, f)
    m = np.eye(4)
    m[0, :3], m[1, :3], m[2, :3] = s, u, -f
    m[:3, 3] = -m[:3, :3] @ eye
    return m


def perspective(fov_deg: float, aspect: float, near: float, far: float) -> np.ndarray:
    """OpenGL perspective: vertical field of view in degrees, NDC z in [-1, 1]."""
    t = 1.0 / math.tan(math.radians(fov_deg) / 2.0)
    m = np.zeros((4, 4))
    m[0, 0] = t / aspect
    m[1, 1] = t
    m[2, 2] = -(far + near) / (far - near)
    m[2, 3] = -2.0 * far * near / (far - near)
    m[3, 2] = -1.0
    return m


def orthographic(height: float, aspect: float, near: float, far: float) -> np.ndarray:
    """OpenGL orthographic projection of a view volume `height` world units tall, centred on the axis."""
    if not (height > 0 and far > near):
        raise ValueError("orthographic view volume must have height > 0 and far > near")
    m = np.eye(4)
    m[0, 0] = 2.0 / (height * aspect)
    m[1, 1] = 2.0 / height
    m[2, 2] = -2.0 / (far - near)
    m[2, 3] = -(far + near) / (far - near)
    return m


def projection(camera, width: int, height: int) -> np.ndarray:
    """The projection matrix of a scene Camera for a width x height image: perspective(fov, aspect)
    or orthographic(height, aspect), where aspect = camera.aspect or width/height, then the lens
    shift: NDC x += shift[0], y += shift[1] (a principal point off the image centre)."""
    aspect = camera.aspect if getattr(camera, "aspect", None) is not None else width / height
    if camera.type == "orthographic":
        m = orthographic(camera.height, aspect, camera.near, camera.far)
    else:
        m = perspective(camera.fov, aspect, camera.near, camera.far)
    sx, sy = (float(v) for v in getattr(camera, "shift", (0.0, 0.0)))
    if sx or sy:
        # x_ndc = (m0·p)/w + shift with w = m3·p: add shift·(row 3) to rows 0 and 1
        m[0] += sx * m[3]
        m[1] += sy * m[3]
    return m


def camera_matrices(cam, width: int, height: int):
    """(view, projection, eye) float64 of a scene camera for a width x height image."""
    return (look_at(cam.eye, cam.target, cam.up), projection(cam, width, height),
            np.asarray(cam.eye, dtype=np.float64))


def normal_matrix(model: np.ndarray) -> np.ndarray:
    """Inverse transpose of the upper 3x3 (normals stay perpendicular under non-uniform scale)."""
    return np.linalg.inv(model[:3, :3]).T


def transform_points(m: np.ndarray, p: np.ndarray) -> np.ndarray:
    """(N,3) points -> (N,3) through an affine 4x4, float64 maths."""
    p = np.asarray(p, dtype=np.float64)
    return p @ m[:3, :3].T + m[:3, 3]


def to_clip(mvp: np.ndarray, p: np.ndarray) -> np.ndarray:
    """(N,3) points -> (N,4) float32 clip coordinates."""
    p = np.asarray(p, dtype=np.float64)
    out = p @ mvp[:, :3].T + mvp[:, 3]
    return np.ascontiguousarray(out, dtype=np.float32)


def transform_normals(model: np.ndarray, n: np.ndarray) -> np.ndarray:
    """(N,3) normals -> unit (N,3) float32 world normals; zero-length normals stay zero."""
    out = np.asarray(n, dtype=np.float64) @ normal_matrix(model).T
    length = np.linalg.norm(out, axis=1, keepdims=True)
    out = np.divide(out, length, out=np.zeros_like(out), where=length > 0)
    return np.ascontiguousarray(out, dtype=np.float32)


def viewport(ndc_xy: np.ndarray, width: int, height: int) -> np.ndarray:
    """NDC (N,2) -> window (N,2) in pixels, row 0 at the top."""
    x = (ndc_xy[:, 0] * 0.5 + 0.5) * width
    y = (0.5 - ndc_xy[:, 1] * 0.5) * height
    return np.stack([x, y], axis=1)


def orbit_eye(eye, target, up, angle_rad):
    """Rotate eye about the axis through target along `up` (right-handed, counter-clockwise
    seen from above)."""
    eye, target, up = (np.asarray(v, dtype=np.float64) for v in (eye, target, up))
    k = up / np.linalg.norm(up)
    v = eye - target
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    return target + v * c + np.cross(k, v) * s + k * np.dot(k, v) * (1 - c)


def face_normals_numpy(positions, faces) -> np.ndarray:
    """Unit face normals (F, 3) float32 of world positions (zero for degenerate faces); the NumPy
    oracle of assets.prep_kernels.face_normals."""
    p = positions.astype(np.float64)
    a = p[faces[:, 0]]
    e1, e2 = p[faces[:, 1]] - a, p[faces[:, 2]] - a
    fn = np.empty_like(e1)      # np.cross and np.linalg.norm's operations, without their overhead
    fn[:, 0] = e1[:, 1] * e2[:, 2] - e1[:, 2] * e2[:, 1]
    fn[:, 1] = e1[:, 2] * e2[:, 0] - e1[:, 0] * e2[:, 2]
    fn[:, 2] = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
    ln = np.sqrt(fn[:, 0] * fn[:, 0] + fn[:, 1] * fn[:, 1] + fn[:, 2] * fn[:, 2])[:, None]
    return np.ascontiguousarray(np.divide(fn, ln, out=np.zeros_like(fn), where=ln > 0), dtype=np.float32)
