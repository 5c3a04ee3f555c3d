"""Lighting extremes: a light exactly at the shading point or inside a closed mesh, shininess 0 and
10^4, zero and enormous intensities."""
import dataclasses

import numpy as np
import pytest

import rasterizer
from rasterizer.frame import output

from ._harness import SceneCase, base_scene, params, run_scene_case

AOVS = ("depth", "triangle_id", "normal", "position")


def light(pos, intensity):
    return {"ambient": 0.5, "points": [{"position": pos, "intensity": intensity}]}


def ambient_only(frame, sc):
    """Covered pixels show exactly ka * Ia (no light adds anything)."""
    hit = frame.aovs["triangle_id"] > 0
    assert hit.any()
    mat = sc.objects[0].material
    expected = (np.float32(mat.ka) * np.float32(sc.lights.ambient)).astype(np.float32)
    np.testing.assert_allclose(frame.color[hit], np.broadcast_to(expected, frame.color[hit].shape),
                               rtol=1e-6, atol=0)


def saturates(frame, sc):
    hit = frame.aovs["triangle_id"] > 0
    rgb8 = output.encode8(frame.color, sc.render.color_space, sc.render.exposure)
    assert (rgb8[hit] == 255).any(), "an enormous light must saturate the lit pixels"
    assert frame.color.max() < np.float32(np.inf)


def specular_adds_only(frame, sc):
    """With ks = 0 the picture can only get darker: spec >= 0 everywhere (shininess extreme)."""
    m = sc.objects[0].material
    sc2 = dataclasses.replace(sc, objects=[dataclasses.replace(
        sc.objects[0], material=dataclasses.replace(m, ks=np.zeros(3)))])
    dark = rasterizer.render(sc2).color
    assert (frame.color >= dark - 1e-6).all()


SPHERE = [{"primitive": {"type": "uv_sphere", "radius": 1, "segments": 16, "rings": 8},
           "material": "m"}]

CASES = [
    SceneCase("light_at_shading_point",
              "point light exactly on the plane under the centre sample (odd 15x15 image): finite",
              base_scene(render={"width": 15, "height": 15}, lights=light([0, 0, 0], 10)),
              aovs=AOVS, covered_min=1),
    SceneCase("light_at_mesh_vertex",
              "point light exactly at a vertex of the quad: finite",
              base_scene(lights=light([1, 1, 0], 10)), aovs=AOVS, covered_min=1),
    SceneCase("light_inside_closed_mesh",
              "light at the centre of a closed sphere, ks = 0: outside shows exactly ka*Ia",
              base_scene(objects=SPHERE, lights=light([0, 0, 0], 50),
                         materials={"m": {"color": [0.8, 0.3, 0.2], "ka": 0.1, "ks": 0}}),
              aovs=AOVS, covered_min=1, check=ambient_only),
    SceneCase("shininess_0",
              "shininess 0 (pow(x, 0) = 1): finite; the specular term only adds light",
              base_scene(materials={"m": {"ks": 0.5, "shininess": 0}}), aovs=AOVS, covered_min=1,
              check=specular_adds_only),
    SceneCase("shininess_1e4",
              "shininess 10^4: finite (no 0^p NaN); the specular term only adds light",
              base_scene(materials={"m": {"ks": 0.5, "shininess": 1e4}}), aovs=AOVS, covered_min=1,
              check=specular_adds_only),
    SceneCase("zero_intensity",
              "light intensity 0: covered pixels are exactly ka*Ia",
              base_scene(lights=light([1, 2, 3], 0)), aovs=AOVS, covered_min=1, check=ambient_only),
    SceneCase("no_lights_no_ambient",
              "no lights and ambient 0: covered pixels are exactly 0",
              base_scene(lights={"ambient": 0, "points": []}), aovs=AOVS, covered_min=1,
              check=ambient_only),
    SceneCase("enormous_intensity_1e30",
              "intensity 1e30: colour finite, lit pixels saturate to 255 in the 8-bit output",
              base_scene(lights=light([1, 2, 3], 1e30)), aovs=AOVS, covered_min=1, check=saturates),
    SceneCase("intensity_beyond_float32_1e300",
              "intensity 1e300 (inf in float32): colour still finite",
              base_scene(lights=light([1, 2, 3], [1e300, 1, 0])), aovs=AOVS, covered_min=1),
    SceneCase("many_lights_mixed_extremes",
              "64 lights, some at the shading plane, some 1e30, some 0: finite",
              base_scene(lights={"ambient": 0.1, "points": [
                  {"position": [np.cos(k) * (k % 3), np.sin(k) * (k % 3), (k % 4) - 1.0],
                   "intensity": [0, 1, 1e30][k % 3]} for k in range(64)]}),
              aovs=AOVS, covered_min=1),
]


@pytest.mark.parametrize("case", params(CASES))
def test_case(case, tmp_path):
    run_scene_case(case, tmp_path)
