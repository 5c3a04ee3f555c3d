"""Camera extremes: up parallel to the view direction, fov 1e-3 and 179.9, zero-height orthographic
volumes, extreme near/far, the eye on a vertex or inside a mesh, invalid camera values."""
import dataclasses

import numpy as np
import pytest

from rasterizer.core.errors import SceneError

from ._harness import SceneCase, base_scene, params, run_scene_case

AOVS = ("depth", "triangle_id", "normal", "position")
BIG_PLANE = [{"primitive": {"type": "plane", "size": 200}, "transform": {"rotate": [90, 0, 0]},
              "material": "m"}]


def cam(**kw):
    c = {"eye": [0, 0, 4], "target": [0, 0, 0], "up": [0, 1, 0], "fov": 45, "near": 0.1, "far": 50}
    c.update(kw)
    return c


def up_along_view(sc):
    """A camera object (as a turntable would pass) whose up is exactly the view direction: the
    loader's check is bypassed, look_at must substitute a stable up."""
    return dataclasses.replace(sc.camera, up=sc.camera.target - sc.camera.eye)


def full(frame, sc):
    assert (frame.aovs["triangle_id"] > 0).all(), "the plane must fill the view"


def nearer_plane_wins(frame, sc):
    """Objects: 0 = far plane (tris 1, 2), 1 = nearer smaller plane (tris 3, 4)."""
    tid = frame.aovs["triangle_id"]
    n_far = sc.objects[0].mesh.triangle_count
    centre = tid[6:10, 6:10]
    assert (centre > n_far).all(), "the nearer plane must win in the centre"
    d = frame.aovs["depth"]
    assert np.isfinite(d).all() and (d[tid > 0] > 0).all()


def two_planes(near, far, z_front):
    return base_scene(
        camera=cam(near=near, far=far),
        objects=[{"primitive": {"type": "plane", "size": 2}, "transform": {"rotate": [90, 0, 0]},
                  "material": "m"},
                 {"primitive": {"type": "plane", "size": 1},
                  "transform": {"rotate": [90, 0, 0], "translate": [0, 0, z_front]},
                  "material": "m"}])


CASES = [
    SceneCase("up_parallel_to_view_rejected",
              "camera.up parallel to target - eye: SceneError naming camera.up",
              base_scene(camera=cam(up=[0, 0, -1])), error=SceneError,
              message=("camera.up", "parallel")),
    SceneCase("up_antiparallel_to_view_rejected",
              "camera.up anti-parallel to the view direction: SceneError",
              base_scene(camera=cam(up=[0, 0, 7])), error=SceneError, message=("camera.up",)),
    SceneCase("up_zero_rejected", "camera.up = [0, 0, 0]: SceneError",
              base_scene(camera=cam(up=[0, 0, 0])), error=SceneError, message=("camera.up", "zero")),
    SceneCase("up_parallel_camera_object_renders",
              "a camera object with up exactly along the view (bypassing the loader): renders, finite",
              base_scene(), camera=up_along_view, aovs=AOVS, covered_min=1),
    SceneCase("up_nearly_parallel_renders",
              "up 1e-9 rad away from the view direction: accepted, renders, finite",
              base_scene(camera=cam(up=[0, 1e-9, -1])), aovs=AOVS, covered_min=1),
    SceneCase("fov_1e-3",
              "fov 0.001 degrees: finite; the quad fills the whole view",
              base_scene(camera=cam(fov=1e-3)), aovs=AOVS, check=full),
    SceneCase("fov_179.9",
              "fov 179.9 degrees close to a big plane: finite, something covered",
              base_scene(camera=cam(fov=179.9, eye=[0, 0, 0.05], near=1e-3),
                         objects=BIG_PLANE), aovs=AOVS, covered_min=1),
    SceneCase("fov_0_rejected", "fov 0: SceneError naming camera.fov and the allowed range",
              base_scene(camera=cam(fov=0)), error=SceneError, message=("camera.fov", "> 0")),
    SceneCase("fov_180_rejected", "fov 180: SceneError naming camera.fov",
              base_scene(camera=cam(fov=180)), error=SceneError, message=("camera.fov", "< 180")),
    SceneCase("orthographic_zero_height_rejected",
              "orthographic height 0: SceneError 'camera.height: expected a number > 0'",
              base_scene(camera={"type": "orthographic", "height": 0}), error=SceneError,
              message=("camera.height", "expected a number > 0, got 0")),
    SceneCase("orthographic_negative_height_rejected", "orthographic height -1: SceneError",
              base_scene(camera={"type": "orthographic", "height": -1}), error=SceneError,
              message=("camera.height",)),
    SceneCase("orthographic_tiny_height_finite",
              "orthographic height 1e-300 (projection overflows float32): renders, finite",
              base_scene(camera={"type": "orthographic", "height": 1e-300}), aovs=AOVS),
    SceneCase("near_equals_far_rejected", "near = far: SceneError 'expected far > near'",
              base_scene(camera=cam(near=5, far=5)), error=SceneError, message=("far > near",)),
    SceneCase("eye_equals_target_rejected", "eye = target: SceneError (no view direction)",
              base_scene(camera=cam(eye=[1, 2, 3], target=[1, 2, 3])), error=SceneError,
              message=("no view direction",)),
    SceneCase("near_far_1e-6_1e6_scene",
              "near/far 1e-6/1e6, planes 0.01 apart: the nearer plane wins; depth AOV finite > 0",
              two_planes(1e-6, 1e6, 0.01), aovs=AOVS, check=nearer_plane_wins),
    SceneCase("near_far_1e-4_1e4_scene",
              "near/far 1e-4/1e4, planes 0.001 apart: the nearer plane wins",
              two_planes(1e-4, 1e4, 0.001), aovs=AOVS, check=nearer_plane_wins),
    SceneCase("eye_at_mesh_vertex",
              "camera eye exactly at a vertex of the quad: near-clipped, finite",
              base_scene(camera=cam(eye=[1, 1, 0], target=[0, 0, -1])), aovs=AOVS),
    SceneCase("eye_inside_sphere",
              "camera inside a closed sphere (cull none): the inside fills the view, finite",
              base_scene(camera=cam(eye=[0, 0, 0], target=[0, 0, -1], near=1e-3),
                         objects=[{"primitive": {"type": "uv_sphere", "segments": 16, "rings": 8},
                                   "material": "m"}]), aovs=AOVS, check=full),
    SceneCase("eye_inside_sphere_back_culled",
              "camera inside a closed sphere with cull back: every face is a back face, nothing drawn",
              base_scene(render={"cull": "back"},
                         camera=cam(eye=[0, 0, 0], target=[0, 0, -1], near=1e-3),
                         objects=[{"primitive": {"type": "uv_sphere", "segments": 16, "rings": 8},
                                   "material": "m"}]), aovs=AOVS, covered=0),
]


@pytest.mark.parametrize("case", params(CASES))
def test_case(case, tmp_path):
    run_scene_case(case, tmp_path)
