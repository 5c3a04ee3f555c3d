"""Light types and shadow maps: the scene keys and their errors, the light formulas against
hand-computed values and the float64 oracle, shadow-map lit/shadowed states against an exact ray
cast, reuse of the maps across camera moves, and that a scene without shadowed lights compiles
and runs no shadow code (fresh interpreter, as tests/test_effects.py)."""
import copy
import dataclasses
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import rasterizer as rz
from accuracy.visibility import lit_states, occluded, wrong_share

ROOT = Path(__file__).resolve().parent.parent


def floor_and_ball(lights, width=64, height=48):
    """A 4x4 floor (y = 0) and a ball of radius 0.5 at height 0.8, seen from above."""
    return {"render": {"width": width, "height": height},
            "camera": {"eye": [0, 4, 3], "target": [0, 0, 0], "fov": 50},
            "lights": lights,
            "materials": {"floor": {"color": [0.8, 0.8, 0.8], "ka": 0.1, "ks": 0},
                          "ball": {"color": [0.8, 0.3, 0.2], "ka": 0.1}},
            "objects": [{"primitive": {"type": "plane", "size": 4}, "material": "floor"},
                        {"primitive": {"type": "uv_sphere", "radius": 0.5, "segments": 24,
                                       "rings": 12},
                         "transform": {"translate": [0, 0.8, 0]}, "material": "ball"}]}


SPOT = {"position": [1.0, 3.0, 0.5], "direction": [-1.0, -3.0, -0.5], "intensity": 12,
        "inner_angle": 25, "outer_angle": 35}
SUN = {"direction": [-0.5, -1.0, -0.3], "irradiance": 1.2}
BULB = {"position": [-1.0, 2.0, 1.0], "intensity": 8}


# ----------------------------------------------------------------------------- keys and errors

@pytest.mark.parametrize("lights, message", [
    ({"directional": [{"direction": [0, 0, 0]}]},
     "lights.directional[0].direction: expected a non-zero direction"),
    ({"spots": [{"position": [0, 1, 0], "direction": [0, -1, 0], "inner_angle": 40,
                 "outer_angle": 30}]},
     "lights.spots[0].inner_angle: expected inner_angle <= outer_angle"),
    ({"spots": [{"position": [0, 1, 0], "direction": [0, -1, 0], "outer_angle": 90}]},
     "lights.spots[0].outer_angle: expected a number > 0 and <= 89 (degrees), got 90"),
    ({"points": [{"position": [0, 1, 0], "shadow": {"resolution": -8}}]},
     "lights.points[0].shadow.resolution: expected an integer 16..8192, got -8"),
    ({"points": [{"position": [0, 1, 0], "shadow": {"pcf": 4}}]},
     "lights.points[0].shadow.pcf: expected one of 1, 2, 3, 5, got 4"),
    ({"spots": [{"position": [0, 1, 0], "direction": [0, -1, 0], "shadow": {"bias": -1}}]},
     "lights.spots[0].shadow.bias: expected a number >= 0 (texels), got -1"),
    ({"directional": [{"direction": [0, -1, 0], "shadow": {"filter": 3}}]},
     'lights.directional[0].shadow.filter: unknown key "filter"'),
    ({"directional": [{"direction": [0, -1, 0], "shadow": 3}]},
     "lights.directional[0].shadow: expected a mapping for a shadow map, got a number 3"),
])
def test_bad_light_keys_are_one_line_errors(lights, message):
    with pytest.raises(rz.SceneError) as e:
        rz.load_scene({"lights": lights, "objects": []})
    assert str(e.value).startswith(message), str(e.value)
    assert "\n" not in str(e.value)


def test_shadow_maps_count_in_the_memory_budget():
    """Six 8192² maps of a point light (1.5 GiB, + 1 GiB of visibility buffer) are refused under
    a 1 GiB limit with one line naming the key; the same maps pass a 4 GiB limit."""
    d = {"render": {"width": 16, "height": 16, "memory_limit": "1GiB"},
         "lights": {"points": [{"position": [0, 1, 0], "shadow": {"resolution": 8192}}]},
         "objects": []}
    with pytest.raises(rz.SceneError) as e:
        rz.load_scene(d)
    msg = str(e.value)
    assert msg.startswith("lights.points[0].shadow.resolution: the scene needs an estimated 2.")
    assert "shadow maps of lights.points[0] (6x8192² texels)" in msg and "\n" not in msg
    d["render"]["memory_limit"] = "4GiB"
    rz.load_scene(d)
    from rasterizer.scene.budget import scene_budget
    sc = rz.load_scene({"lights": {"spots": [{"position": [0, 1, 0], "direction": [0, -1, 0],
                                              "shadow": {"resolution": 512}}],
                                   "directional": [{"direction": [0, -1, 0],
                                                    "shadow": {"resolution": 512}}]},
                        "objects": []})
    items = {p[:3]: n for p, n, _ in scene_budget(sc).items if p[0] == "lights"}
    # one visibility buffer per distinct resolution: counted with the first map of that size
    assert items == {("lights", "directional", 0): 512 * 512 * (4 + 16),
                     ("lights", "spots", 0): 512 * 512 * 4}


def test_python_api_and_round_trip(tmp_path):
    with pytest.raises(rz.SceneError, match=r"^SpotLight\(direction\): expected a non-zero"):
        rz.SpotLight(position=(0, 1, 0), direction=(0, 0, 0))
    with pytest.raises(rz.SceneError, match=r"^Shadow\(pcf\): expected one of 1, 2, 3, 5"):
        rz.Shadow(pcf=4)
    s = rz.Scene(width=32, height=24, ambient=0.1)
    s.lights.append(rz.PointLight(position=(0, 2, 0), intensity=5))
    s.lights.append(rz.DirectionalLight(direction=(0, -1, 0), shadow=rz.Shadow(resolution=64)))
    s.lights.append(rz.SpotLight(position=(0, 3, 0), direction=(0, -1, 0),
                                 shadow={"pcf": 5, "bias": 0.25}))
    assert len(s.lights) == 1 and len(s.lights.all()) == 3 and len(s.lights.shadowed()) == 2
    path = rz.save_scene(s, tmp_path / "s.yaml")
    back = rz.load_scene(path)
    assert [type(l).__name__ for l in back.lights.all()] == ["PointLight", "DirectionalLight",
                                                             "SpotLight"]
    assert back.lights.spots[0].shadow.pcf == 5 and back.lights.spots[0].shadow.bias == 0.25
    assert back.lights.points[0].shadow is None
    text = path.read_text()
    assert "shadow: null" not in text          # an unshadowed light is saved as before
    from rasterizer.scene import scene_summary
    assert scene_summary(back)["lights"]["shadowed"] == 2


# ----------------------------------------------------------------------------- light formulas

def _plane(lights, ka=0.0, ks=0.0, size=64):
    """A 4x4 plane facing +y under an orthographic camera looking straight down: pixel (i, j)
    sees the world point x = (j + 0.5)/size*4 - 2, z = (i + 0.5)/size*4 - 2 (y = 0)."""
    return rz.load_scene({
        "render": {"width": size, "height": size},
        "camera": {"type": "orthographic", "eye": [0, 5, 0], "target": [0, 0, 0], "up": [0, 0, -1],
                   "height": 4},
        "lights": lights,
        "objects": [{"primitive": {"type": "plane", "size": 4},
                     "material": {"color": [0.5, 0.5, 0.5], "ka": ka, "ks": ks}}]})


def _world(size=64):
    c = (np.arange(size) + 0.5) / size * 4 - 2
    return np.meshgrid(c, c)          # x (columns), z (rows)


def test_directional_light_is_kd_E_cos():
    d = np.array([1.0, -2.0, 0.5])
    f = rz.render(_plane({"directional": [{"direction": d.tolist(), "irradiance": [1, 2, 3]}]}))
    cos = 2.0 / np.linalg.norm(d)
    expect = 0.5 * np.array([1, 2, 3]) * cos
    assert np.allclose(f.color.reshape(-1, 3), expect, rtol=2e-6, atol=0)


def test_spot_light_cone_and_falloff():
    lights = {"spots": [{"position": [0, 2, 0], "direction": [0, -1, 0], "intensity": 8,
                         "inner_angle": 20, "outer_angle": 40}]}
    f = rz.render(_plane(lights))
    x, z = _world()
    r2 = x ** 2 + z ** 2 + 4.0
    cos_axis = 2.0 / np.sqrt(r2)               # angle to the axis = angle of incidence here
    co, ci = math.cos(math.radians(40)), math.cos(math.radians(20))
    t = np.clip((cos_axis - co) / (ci - co), 0, 1)
    expect = 0.5 * 8 / r2 * cos_axis * t * t * (3 - 2 * t)
    got = f.color[..., 0]
    assert np.allclose(got, expect, rtol=1e-5, atol=1e-7)
    assert (got[cos_axis < co] == 0).all() and (got[cos_axis > ci] > 0).all()
    # inner == outer: a hard edge
    lights["spots"][0]["inner_angle"] = 40
    g = rz.render(_plane(lights)).color[..., 0]
    inside = cos_axis >= co + 1e-3
    assert np.allclose(g[inside], (0.5 * 8 / r2 * cos_axis)[inside], rtol=1e-5)
    assert (g[cos_axis < co - 1e-3] == 0).all()


# resolution 16: most taps lie on a map's edge or a cube face's border (clamped taps)
@pytest.mark.parametrize("shadow", [None, {"resolution": 256, "pcf": 3},
                                    {"resolution": 256, "pcf": 2}, {"resolution": 16, "pcf": 2}])
def test_fast_kernel_matches_float64_oracle(shadow):
    lights = {"ambient": 0.1, "spots": [dict(SPOT)], "directional": [dict(SUN)],
              "points": [dict(BULB)]}
    if shadow:
        for group in ("spots", "directional", "points"):
            lights[group][0]["shadow"] = shadow
    sc = floor_and_ball(lights)
    fast = rz.Renderer(rz.load_scene(sc)).render().color
    sc["render"]["precision"] = "float64"
    ref = rz.Renderer(rz.load_scene(sc)).render().color
    assert np.isfinite(fast).all()
    diff = np.abs(fast.astype(np.float64) - ref)
    # same maps, same decisions: only float32 vs float64 rounding (a few samples on a shadow
    # edge may decide a tap differently)
    assert np.mean(diff > 1e-3) < 0.002, np.mean(diff > 1e-3)
    assert np.median(diff) < 1e-5


# ----------------------------------------------------------------------------- shadows vs exact

@pytest.mark.parametrize("kind", ["spots", "directional", "points"])
def test_shadow_states_match_exact_ray_cast(kind):
    light = dict({"spots": SPOT, "directional": SUN, "points": BULB}[kind])
    light["shadow"] = {"resolution": 1024}
    sc = rz.load_scene(floor_and_ball({"ambient": 0.05, kind: [light]}, 96, 72))
    R = rz.Renderer(sc)
    f = R.render(visibility=True)
    (st,) = lit_states(R, f)
    reached = st["reached"]
    shadowed = reached & ~st["exact_lit"]
    assert shadowed.sum() > 80, "the ball must cast a visible shadow"
    assert wrong_share([st]) < 0.01
    # a shadowed sample shows less light than it would unshadowed
    plain = copy.deepcopy(sc)
    plain.lights.all()[0].shadow = None
    g = rz.Renderer(plain).render().color.reshape(-1, 3)
    c = f.color.reshape(-1, 3)
    pix = st["index"]                  # 1 spp: sample index = pixel index
    ok = shadowed & ~st["map_lit"]
    assert (c[pix[ok]].sum(axis=1) < g[pix[ok]].sum(axis=1)).all()


def test_occluded_exact_by_hand():
    tri = np.array([[-1, 1, -1], [1, 1, -1], [0, 1, 1]], float)
    light = rz.PointLight(position=(0, 2, 0))
    pts = np.array([[0, 0, 0], [0, 0, 5], [0, 1.5, 0], [0, 1, 0]], float)
    got = occluded(light, pts, tri, np.array([[0, 1, 2]]))
    assert got.tolist() == [True, False, False, False]      # last: on the triangle itself (t = 0)
    sun = rz.DirectionalLight(direction=(0, -1, 0))
    assert occluded(sun, pts[:2], tri, np.array([[0, 1, 2]])).tolist() == [True, False]


@pytest.mark.parametrize("light", [rz.PointLight(position=(0.3, 3, 0.2)),
                                   rz.DirectionalLight(direction=(-0.4, -1, 0.3)),
                                   rz.SpotLight(position=(0, 4, 1), direction=(0, -1, -0.2),
                                                outer_angle=70)])
def test_occluded_culling_changes_no_answer(light, monkeypatch):
    """The light-space culling of accuracy.visibility is conservative: the same answers as
    testing every triangle against every point (random soup, points on and between them)."""
    import accuracy.visibility as V
    rng = np.random.default_rng(7)
    P = rng.uniform(-2, 2, (300, 3)) * [1, 0.5, 1] + [0, 1, 0]
    F = rng.integers(0, 300, (200, 3))
    pts = np.concatenate([rng.uniform(-2.5, 2.5, (1500, 3)) * [1, 0.4, 1],
                          P[F].mean(axis=1)])       # and points on the triangles
    got = V.occluded(light, pts, P, F)
    monkeypatch.setattr(V, "_seen_from_light", lambda light, p, d, tri: np.ones(len(tri), bool))
    monkeypatch.setattr(V, "CHUNK", 1 << 20)
    want = V.occluded(light, pts, P, F)
    assert want.sum() > 100 and np.array_equal(got, want)


# ----------------------------------------------------------------------------- reuse

def test_maps_are_reused_while_only_the_camera_moves():
    sc = rz.load_scene(floor_and_ball({"ambient": 0.05, "spots": [dict(SPOT, shadow={
        "resolution": 128})], "points": [dict(BULB, shadow={"resolution": 64})]}, 32, 24))
    R = rz.Renderer(sc)
    counts, images = [], []
    for k in range(3):
        cam = copy.deepcopy(sc.camera)
        a = 0.4 * k
        cam.eye = np.array([4 * math.sin(a), 4, 3 * math.cos(a)])
        f = R.render(camera=cam)
        counts.append(f.stats["shadow_maps_rendered"])
        assert ("shadow_maps" in f.stats["stages_run"]) == (k == 0)
    # 1 spot map + the cube faces the receivers in view can sample, once (the camera's moves
    # need no texel the first view did not)
    assert 1 < counts[0] <= 7 and counts[1:] == [0, 0]
    first = R.render().color.copy()
    sc.lights.spots[0].position = np.array([1.5, 3.0, 0.5])      # the light moves
    f = R.render()
    moved = f.stats["shadow_maps_rendered"]
    assert 1 < moved <= 7 and not np.array_equal(f.color, first)
    sc.lights.spots[0].position = np.array(SPOT["position"], float)
    f = R.render()
    assert np.array_equal(f.color, first)                       # and back: the same image
    assert R.shadow_maps.rendered_total == counts[0] + moved + f.stats["shadow_maps_rendered"]



def test_maps_rendered_again_equal_fresh_maps():
    """A map rendered again writes only the tiles with geometry now or at its last render (the
    others hold float32 max already): after the light moves, and moves back, every map equals
    the one a fresh renderer makes for the same light."""
    lights = {"ambient": 0.05, "spots": [dict(SPOT, shadow={"resolution": 128})],
              "points": [dict(BULB, shadow={"resolution": 64})]}
    sc = rz.load_scene(floor_and_ball(lights, 32, 24))
    sc.render.tile_size = 8                   # maps of 16 x 16 and 8 x 8 tiles
    R = rz.Renderer(sc)
    R.render()
    for pos in ([1.5, 3.0, 0.5], [-2.0, 1.0, 2.5], SPOT["position"]):
        sc.lights.spots[0].position = np.array(pos, float)
        sc.lights.points[0].position = np.array(pos, float) * [-1, 1, 1]
        R.render()
        fresh = rz.Renderer(copy.deepcopy(sc))
        fresh.render()
        for i in range(7):
            assert np.array_equal(R.shadow_maps.depth_image(i), fresh.shadow_maps.depth_image(i))
        empty = [(fresh.shadow_maps.depth_image(i) == np.finfo(np.float32).max).mean()
                 for i in range(7)]
        assert 0 < min(empty) and max(empty) == 1.0       # some faces see nothing at all


# ----------------------------------------------------------------------------- receivers

def _cameras(sc):
    """A wide view, close-ups of part of the floor and of the ball, an orthographic one."""
    c = sc.camera
    return [c, dataclasses.replace(c, eye=np.array([1.2, 1.0, 1.6]), target=np.array([1.5, 0, 1])),
            dataclasses.replace(c, eye=np.array([-0.3, 1.6, 1.2]), target=np.array([0, 0.8, 0])),
            rz.Camera.orthographic([0.5, 3, 2], [-1, 0, -1], height=1.5)]


@pytest.mark.parametrize("pcf", [1, 2, 5])
def test_maps_bounded_to_the_receivers_in_view_give_the_same_image(pcf):
    """A new key renders only the map tiles the receivers in view can sample (spot, cube, sun
    and an area light's grid of maps). Whatever the other tiles hold (here: 0, which would shadow every lookup), each view's image equals the one made
    with whole maps, bit for bit - and the close-ups render only part of the maps."""
    lights = {"ambient": 0.05, "spots": [dict(SPOT, shadow={"resolution": 128, "pcf": pcf})],
              "points": [dict(BULB, shadow={"resolution": 64, "pcf": pcf})],
              "directional": [dict(SUN, shadow={"resolution": 96, "pcf": pcf})],
              "areas": [{"position": [0.5, 2.0, 0.5], "normal": [0, -1, 0], "size": [1, 0.6],
                         "radiance": 1.0, "shadow": {"maps": 2, "resolution": 64}}]}
    d = floor_and_ball(lights, 40, 30)
    d["render"].update(tile_size=8, samples=4)
    sc = rz.load_scene(d)
    whole = rz.Renderer(sc)
    whole.render()
    sm = whole.shadow_maps
    total = sum((-(-s.res // 8)) ** 2 for s in sm.specs)
    for i in range(len(sm.specs)):
        sm.depth_image(i)                     # every tile
    R = rz.Renderer(sc)
    R.render()
    part = R.shadow_maps
    rendered = []
    for cam in _cameras(sc):
        want = whole.render(camera=cam).color
        assert whole.render(camera=cam).stats["shadow_maps_rendered"] == 0
        part._maps[:] = 0.0                   # poison: stale texels would shadow
        part._clean = None
        part.invalidate()
        got = R.render(camera=cam)
        rendered.append(part.tiles_rendered)
        assert np.array_equal(got.color.view(np.uint32), want.view(np.uint32))
    assert max(rendered) <= total and min(rendered[1:]) < 0.7 * rendered[0], (rendered, total)


def test_receiver_tiles_kernel_matches_its_numpy_oracle():
    """receivers.map_rects (numba, every map and object in one call) names the tiles the NumPy
    oracle (polytope vertices by Cramer's rule, then their projection) names."""
    from rasterizer.frame import receivers
    lights = {"spots": [dict(SPOT, shadow={"resolution": 128, "pcf": 5})],
              "points": [dict(BULB, shadow={"resolution": 64})],
              "directional": [dict(SUN, shadow={"resolution": 96, "pcf": 1})]}
    sc = rz.load_scene(floor_and_ball(lights, 40, 30))
    R = rz.Renderer(sc)
    sm = R.render() and R.shadow_maps
    boxes = receivers.object_boxes(R.prepared.positions, R.prepared.objects)
    assert len(boxes) == 2
    some = 0
    for cam in _cameras(sc):
        view, proj, _ = R.matrices(cam)
        vp = np.asarray(proj, np.float64) @ np.asarray(view, np.float64)
        for tile in (8, 32):
            got = receivers.wanted_tiles(vp, boxes, sm.specs, sm.reaches, tile)
            ref = receivers.wanted_tiles_numpy(vp, boxes, sm.specs, sm.reaches, tile)
            assert all(np.array_equal(a, b) for a, b in zip(got, ref))
            some += sum(int(a.sum()) for a in got)
    assert some > 0


# ----------------------------------------------------------------------------- compiled out

_PROBE = r"""
import json, sys
import rasterizer
from rasterizer.tiles import lighting, shade
out = []
for sc in json.loads(sys.argv[1]):
    f = rasterizer.render(rasterizer.load_scene(sc))
    out.append({"lights": [[str(t) for t in s] for s in lighting.shade_lights.signatures],
                "seed": len(shade.shade_blinn_phong.signatures),
                "shadows_module": "rasterizer.frame.shadows" in sys.modules,
                "kernels": f.stats["kernels"], "stages": f.stats["effects"]["stages"],
                "maps": f.stats.get("shadow_maps_rendered")})
print(json.dumps(out))
"""


def test_scene_without_shadows_compiles_and_runs_no_shadow_code():
    scenes = [floor_and_ball({"ambient": 0.1, "points": [BULB]}, 24, 16),
              floor_and_ball({"ambient": 0.1, "spots": [SPOT]}, 24, 16),
              floor_and_ball({"ambient": 0.1, "spots": [dict(SPOT, shadow={"resolution": 64})]},
                             24, 16)]
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    p = subprocess.run([sys.executable, "-c", _PROBE, json.dumps(scenes)], capture_output=True,
                       text=True, env=env, timeout=300, cwd=ROOT)
    assert p.returncode == 0, p.stderr[-2000:]
    point, spot, shadowed = json.loads(p.stdout.strip().splitlines()[-1])
    # point lights only: the seed's kernel, nothing of lighting.py or shadows.py
    assert point["lights"] == [] and point["seed"] >= 1 and not point["shadows_module"]
    assert not any("lighting." in k or "shadow" in k for k in point["kernels"])
    assert not any("shadow" in s for s in point["stages"]) and point["maps"] is None
    # a spot light without a shadow: the light-type kernel with the lookup compiled out
    assert len(spot["lights"]) == 2                # specular (ball) and diffuse (floor) variants
    for sig in spot["lights"]:
        assert sig[8] == "none" and sig[9] == "none"          # smap, sinfo
    assert not spot["shadows_module"] and not any("shadow" in s for s in spot["stages"])
    # ... and not the seed's point-light kernel, which such a frame never calls
    for sc in (spot, shadowed):
        assert not any(k.startswith("shade.shade_blinn_phong") for k in sc["kernels"])
    # with a shadow: the map pass and the lookup variant
    assert shadowed["shadows_module"] and shadowed["maps"] == 1
    assert any(k.startswith("lighting.shade_lights/shadows") for k in shadowed["kernels"])
    assert shadowed["stages"][0].startswith("shadow_map[spot light 0: perspective 64²")
    assert any(s.startswith("shadow_lookup[pcf 2x2 bilinear]") for s in shadowed["stages"])


def test_info_and_explain_list_the_shadow_passes(tmp_path):
    import yaml
    p = tmp_path / "s.yaml"
    p.write_text(yaml.safe_dump(floor_and_ball({"ambient": 0.1, "points": [dict(BULB, shadow={
        "resolution": 32, "pcf": 5})]}, 16, 12)))
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    for cmd in (["info", str(p)], ["render", str(p), "--explain", "-o", str(tmp_path / "o.png")]):
        out = subprocess.run([sys.executable, "-m", "cli.main"] + cmd, capture_output=True,
                             text=True, env=env, timeout=300, cwd=tmp_path)
        assert out.returncode == 0, out.stderr[-2000:]
        assert "shadow_map[point light 0: cube 6x32², pcf 5x5" in out.stdout, out.stdout[-3000:]
        if cmd[0] == "info":          # the lights themselves, every type, with their shadow
            assert "1 point light(s); 1 with shadows" in out.stdout
            assert "shadow cube 6×32², pcf 5, bias 0.5 + 1·slope texels" in out.stdout


def test_shadowed_frames_are_bitwise_the_same_for_any_threads_and_tile_size():
    """Maps and lookups per tile and per sample: 1 or 2 threads, tiles of 8, 32 or 128 pixels
    (the map passes use the scene's tile size too), MSAA - the same bits."""
    import numba
    before = numba.get_num_threads()
    lights = {"ambient": 0.05, "spots": [dict(SPOT, shadow={"resolution": 128, "pcf": 5})],
              "points": [dict(BULB, shadow={"resolution": 64, "pcf": 1})],
              "directional": [dict(SUN, shadow={"resolution": 96})]}
    out = []
    try:
        for tile, threads in ((32, 1), (32, 2), (8, 2), (128, 1)):
            d = floor_and_ball(lights, 40, 30)
            d["render"].update(tile_size=tile, samples=4)
            R = rz.Renderer(rz.load_scene(d))
            f = R.render(threads=threads)
            sm = R.shadow_maps                  # whole maps (depth_image renders the rest)
            out.append((f.color.copy(), np.concatenate([sm.depth_image(i).ravel()
                                                        for i in range(len(sm.specs))])))
    finally:
        numba.set_num_threads(before)
    for c, m in out[1:]:
        assert np.array_equal(c.view(np.uint32), out[0][0].view(np.uint32))
        assert np.array_equal(m.view(np.uint32), out[0][1].view(np.uint32))
