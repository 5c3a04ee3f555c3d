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


def translate(t) -> np.ndarray:
    m = np.eye(4)
    m[:3, 3] = t
    return m


def scale(s) -> np.ndarray:
    s = np.broadcast_to(np.asarray(s, dtype=np.float64), (3,))
    return np.diag([s[0], s[1], s[2], 1.0])


def rotate_x(deg: float) -> np.ndarray:
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    m = np.eye(4)
    m[1, 1], m[1, 2], m[2, 1], m[2, 2] = c, -s, s, c
    return m


def rotate_y(deg: float) -> np.ndarray:
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    m = np.eye(4)
    m[0, 0], m[0, 2], m[2, 0], m[2, 2] = c, s, -s, c
    return m


def rotate_z(deg: float) -> np.ndarray:
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    m = np.eye(4)
    m[0, 0], m[0, 1], m[1, 0], m[1, 1] = c, -s, s, c
    return m


def euler_xyz(deg) -> np.ndarray:
    """Rotation applied about X first, then Y, then Z: R = Rz . Ry . Rx (degrees)."""
    return rotate_z(deg[2]) @ rotate_y(deg[1]) @ rotate_x(deg[0])


def model_matrix(translation=(0, 0, 0), rotation=(0, 0, 0), scaling=1.0) -> np.ndarray:
    """M = T . R . S"""
    return translate(translation) @ euler_xyz(rotation) @ scale(scaling)


def look_at(eye, target, up) -> np.ndarray:
    """View matrix. If up is parallel to the view direction a stable substitute up is used."""
    eye, target, up = (np.asarray(v, dtype=np.float64) for v in (eye, target, up))
    f = target - eye
    fn = np.linalg.norm(f)
    if not fn > 0:
        raise ValueError("camera eye and target coincide")
    f = f / fn
    s = np.cross(f, up)
    if np.linalg.norm(s) < 1e-9 * max(np.linalg.norm(up), 1e-300):
        # up is parallel to the view direction: pick the world axis least aligned with f
        alt = np.eye(3)[int(np.argmin(np.abs(f)))]
        s = np.cross(f, alt)
    s = s / np.linalg.norm(s)
    u = np.cross(s, f)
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


def camera_matrices(cam, width: int, height: int):
    """(view, projection, eye) float64 of a scene camera for a width x height image."""
    aspect = width / height
    view = look_at(cam.eye, cam.target, cam.up)
    if cam.type == "orthographic":
        proj = orthographic(cam.height, aspect, cam.near, cam.far)
    else:
        proj = perspective(cam.fov, aspect, cam.near, cam.far)
    return view, proj, np.asarray(cam.eye, dtype=np.float64)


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
