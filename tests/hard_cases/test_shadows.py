"""Shadows: grazing light without acne at the default bias, a thin caster whose peter-panning the
bias bounds, a light inside a closed mesh, a caster straddling a light's near plane, a scene of
1e4 world units, a point light exactly on a surface - every one finite, with the lit/shadowed
state of the samples checked against the exact ray cast (accuracy.visibility) where it matters.

Each check renders the scene again unshadowed or reads the renderer's maps, so the cases use
small images and maps."""
import copy
import math

import numpy as np
import pytest

import rasterizer
from accuracy.visibility import lit_states, wrong_share

from ._harness import SceneCase, params, run_scene_case

AOVS = ("depth", "triangle_id", "position")


def scene(lights, objects, camera=None, size=(48, 36), materials=None):
    return {"render": {"width": size[0], "height": size[1]},
            "camera": camera or {"eye": [0, 3.2, 2.6], "target": [0, 0, 0], "fov": 55},
            "lights": dict({"ambient": 0.1}, **lights),
            "materials": materials or {"m": {"color": [0.7, 0.7, 0.7], "ka": 0.2, "ks": 0}},
            "objects": objects}


FLOOR = {"primitive": {"type": "plane", "size": 4}, "material": "m"}


def _render(sc, shadows=True):
    if not shadows:
        sc = copy.deepcopy(sc)
        for l in sc.lights.all():
            l.shadow = None
    R = rasterizer.Renderer(sc)
    return R, R.render(visibility=True)


def same_as_unshadowed(frame, sc):
    """No acne: every sample lit exactly as without the shadow map (bit for bit)."""
    _, plain = _render(sc, shadows=False)
    assert np.array_equal(frame.color, plain.color), "shadow acne: samples darker than unshadowed"


def matches_exact(limit):
    def check(frame, sc):
        R, f = _render(sc)
        states = lit_states(R, f)
        assert states and sum(int(s["reached"].sum()) for s in states) > 50
        share = wrong_share(states)
        assert share <= limit, f"{share:.4f} of the samples lit/shadowed wrongly (limit {limit})"
    return check


def peter_panning_bounded(frame, sc):
    """A thin wall (0.05 thick, 0.6 high) on the floor, sun 26.6° from vertical travelling +x:
    the exact shadow starts at the wall's foot x = 0.025. Samples lit by the map but shadowed exactly (the light
    leak of peter-panning) lie within the bias of it: x - 0.5 <= b sin(a) + (r + 1) texel / cos(a),
    b = texel (bias + slope_bias (r + 1) tan a) - and most of the shadow is there."""
    R, f = _render(sc)
    (st,) = lit_states(R, f)
    light = sc.lights.directional[0]
    s = light.shadow
    a = math.atan(0.5)                              # direction (1, -2, 0): tan a = 1/2
    texel = R.shadow_maps.specs[0].texel_a
    reach = (s.pcf + 1) / 2                         # the filter's reach in texels
    b = texel * (s.bias + s.slope_bias * reach * math.tan(a))
    bound = b * math.sin(a) + reach * texel / math.cos(a)
    pos = st["pos"]
    floor = np.abs(pos[:, 1]) < 1e-6
    shadow = floor & ~st["exact_lit"]
    leak = shadow & st["map_lit"]
    assert (pos[shadow, 0] > 0.02).all()
    assert shadow.sum() > 100
    assert leak.sum() < 0.1 * shadow.sum()
    if leak.any():
        assert (pos[leak, 0] - 0.025).max() <= bound, ((pos[leak, 0] - 0.025).max(), bound)
    # and nothing is shadowed where the light really arrives, beyond the filter's reach
    dark = floor & st["exact_lit"] & ~st["map_lit"]
    assert dark.sum() <= 0.02 * floor.sum()


def ambient_only_floor(frame, sc):
    """The floor (object 0) receives no direct light: exactly ka·Ia (kd·Ia·ka)."""
    R, f = _render(sc)
    tid = f.visibility.tri_id.reshape(-1)
    on_floor = (tid > 0) & (R.prepared.tri_obj[np.maximum(tid, 1) - 1] == 0)
    m = sc.objects[0].material
    expect = np.float32(m.ka[0]) * np.float32(sc.lights.ambient[0])
    assert on_floor.sum() > 100
    assert np.array_equal(np.unique(f.color.reshape(-1, 3)[on_floor]), [expect])


def near_plane_clipped(frame, sc):
    """The map pass clipped the straddling caster (not dropped it), and the states match."""
    R, f = _render(sc)
    assert R.shadow_maps.map_stats[0]["triangles_clipped"] > 0
    matches_exact(0.02)(frame, sc)


SUN_GRAZING = {"direction": [math.sin(math.radians(85)), -math.cos(math.radians(85)), 0.0],
               "irradiance": 3.0, "shadow": {"resolution": 256}}
SPOT_GRAZING = {"position": [-6.0, 0.35, 0.0], "direction": [1.0, -0.05, 0.0], "intensity": 60,
                "inner_angle": 10, "outer_angle": 20, "shadow": {"resolution": 256}}
BOX = {"primitive": {"type": "cube", "size": 1.0}, "material": "m",
       "transform": {"translate": [0, 0.1, 0], "scale": [1.0, 0.2, 1.0]}}

WALL = {"primitive": {"type": "cube", "size": 1.0}, "material": "m",
        "transform": {"translate": [0, 0.3, 0], "scale": [0.05, 0.6, 1.0]}}

CASES = [
    SceneCase("shadow_grazing_plane_directional_no_acne",
              "sun 85° from the floor's normal, default bias, 256² map: identical to unshadowed",
              scene({"directional": [SUN_GRAZING]}, [FLOOR]), aovs=AOVS, covered_min=400,
              check=same_as_unshadowed),
    SceneCase("shadow_grazing_plane_spot_no_acne",
              "spot skimming the floor at ~3-12°, default bias: identical to unshadowed",
              scene({"spots": [SPOT_GRAZING]}, [FLOOR]), aovs=AOVS, covered_min=400,
              check=same_as_unshadowed),
    SceneCase("shadow_thin_caster_peter_panning",
              "thin wall standing on the floor, oblique sun: light leaks only within the bias of "
              "its foot",
              scene({"directional": [{"direction": [1, -2, 0], "shadow": {"resolution": 512}}]},
                    [FLOOR, WALL], size=(128, 96)),
              aovs=AOVS, covered_min=400, check=peter_panning_bounded),
    SceneCase("shadow_light_inside_closed_mesh",
              "point light with a cube map inside a closed sphere: the floor outside is ambient only",
              scene({"points": [{"position": [0, 1.2, 0], "intensity": 20,
                                 "shadow": {"resolution": 64}}]},
                    [dict(FLOOR, material="f"),
                     {"primitive": {"type": "uv_sphere", "radius": 0.6}, "material": "m",
                      "transform": {"translate": [0, 1.2, 0]}}],
                    materials={"m": {"color": [0.7, 0.7, 0.7], "ka": 0.2},
                               "f": {"color": [0.7, 0.7, 0.7], "ka": 0.25, "ks": 0}}),
              aovs=AOVS, covered_min=400, check=ambient_only_floor),
    SceneCase("shadow_caster_straddles_near_plane",
              "a tilted card passing 1e-5 below a spot (inside its near plane): clipped, states "
              "match the ray cast",
              scene({"spots": [{"position": [0, 1.5, 0], "direction": [0, -1, 0], "intensity": 10,
                                "outer_angle": 50, "inner_angle": 45,
                                "shadow": {"resolution": 256}}]},
                    [FLOOR, {"primitive": {"type": "plane", "size": 1.0}, "material": "m",
                             "transform": {"translate": [0.35, 1.5 - 1e-5, 0],
                                           "rotate": [0, 0, 20]}}]),
              aovs=AOVS, covered_min=400, check=near_plane_clipped),
    SceneCase("shadow_scene_1e4_units",
              "a 2e4-unit floor, a 1e3-unit ball, sun and spot with maps: finite, states match",
              scene({"directional": [{"direction": [-0.4, -1, -0.2], "shadow": {"resolution": 512}}],
                     "spots": [{"position": [3000, 6000, 2000], "direction": [-3, -6, -2],
                                "intensity": 4e7, "outer_angle": 40, "shadow": {"resolution": 512}}]},
                    [{"primitive": {"type": "plane", "size": 20000}, "material": "m"},
                     {"primitive": {"type": "uv_sphere", "radius": 1000}, "material": "m",
                      "transform": {"translate": [0, 1500, 0]}}],
                    camera={"eye": [0, 12000, 14000], "target": [0, 0, 0], "fov": 50,
                            "near": 10, "far": 100000}),
              aovs=AOVS, covered_min=400, check=matches_exact(0.02)),
    SceneCase("shadow_point_light_on_surface",
              "shadowed point light exactly on the floor beside a box: finite; floor (ks 0) ambient only "
              "(n·l = 0)",
              scene({"points": [{"position": [1.0, 0.0, 0.0], "intensity": 5,
                                 "shadow": {"resolution": 64}}]},
                    [dict(FLOOR, material="f"), BOX],
                    materials={"m": {"color": [0.7, 0.7, 0.7], "ka": 0.2},
                               "f": {"color": [0.7, 0.7, 0.7], "ka": 0.25, "ks": 0}}),
              aovs=AOVS, covered_min=400, check=ambient_only_floor),
]


@pytest.mark.parametrize("case", params(CASES))
def test_case(case, tmp_path):
    run_scene_case(case, tmp_path)
