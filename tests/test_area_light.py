"""Rectangle area lights: the exact diffuse integral (analytic square light, the point-light
limit, horizon clipping, hard cases), the LTC specular against a converged Monte Carlo
estimate, the kernel against its float64 twin, scene keys and errors, and that scenes without
area lights never compile the stage."""
import copy
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

import rasterizer as rz
from accuracy.area import converged, kernel_terms, mc_terms
from rasterizer.prepare.area_lights import area_terms
from raster_helpers import area_points as _pts, soft_scene

ROOT = Path(__file__).resolve().parent.parent


def _light(**kw):
    d = dict(position=[0.0, 1.0, 0.0], normal=[0.0, -1.0, 0.0], size=[2.0, 2.0])
    d.update(kw)
    return rz.AreaLight(**d)


def _square_center(a, b, h):
    """∫cos dω under the centre of a 2a × 2b rectangle at height h (parallel, facing down):
    π × four times the corner form factor of an a × b rectangle."""
    X, Y = a / h, b / h
    ff = (X / math.sqrt(1 + X * X) * math.atan(Y / math.sqrt(1 + X * X))
          + Y / math.sqrt(1 + Y * Y) * math.atan(X / math.sqrt(1 + Y * Y))) / (2 * math.pi)
    return math.pi * 4 * ff


@pytest.mark.parametrize("a,b,h", [(1, 1, 1), (0.5, 2, 0.3), (3, 3, 10), (1e-3, 1e-3, 1)])
def test_diffuse_under_a_rectangle_is_the_analytic_irradiance(a, b, h):
    light = _light(position=[0, h, 0], size=[2 * a, 2 * b])
    pos = np.zeros((1, 3))
    n = np.array([[0.0, 1.0, 0.0]])
    d, _ = kernel_terms(light, pos, n, n, 10.0)
    want = _square_center(a, b, h)
    assert d[0] == pytest.approx(want, rel=1e-5)
    assert area_terms(light, pos, n, n, 10.0)[0][0] == pytest.approx(want, rel=1e-12)


@pytest.mark.parametrize("area", [1e-6, 1e-2])
def test_far_field_is_a_point_light_of_intensity_LA_cos(area):
    """Seen from r ≫ √A the diffuse integral is A·cos θ_l·cos θ_x / r² (relative O(A/r²))."""
    rng = np.random.default_rng(5)
    s = math.sqrt(area)
    light = rz.AreaLight(position=[0.3, 50.0, -0.2], normal=[0.2, -1.0, 0.4], size=[s, s],
                         up=[1, 0, 0])
    pos, n, v = _pts(64, seed=int(rng.integers(100)))
    d, _ = kernel_terms(light, pos, n, v, 10.0)
    nl = light.frame()[0]
    l = light.position - pos
    r = np.linalg.norm(l, axis=1)
    lu = l / r[:, None]
    want = area * np.maximum(-(lu @ nl), 0) * np.maximum((lu * n).sum(1), 0) / r ** 2
    assert np.allclose(d, want, rtol=2e-4, atol=0)


def test_tiny_area_light_renders_like_the_point_light():
    """A 1e-3 × 1e-3 light (area 1e-6) of radiance I/A facing a diffuse sphere 100 units away
    renders as the point light of intensity I at its place (cos θ_l ≈ 1 over the sphere); a
    zero-area light adds exactly nothing."""
    def scene(lights):
        return rz.load_scene({
            "render": {"width": 40, "height": 40, "color_space": "linear"},
            "camera": {"eye": [0, 0, 4]},
            "lights": dict(lights, ambient=0.05),
            "objects": [{"primitive": {"type": "uv_sphere", "segments": 24, "rings": 12},
                         "material": {"shader": "blinn_phong", "color": [0.8, 0.6, 0.4],
                                      "ks": 0, "ka": 1}}]})
    point = rz.render(scene({"points": [{"position": [30, 40, 100], "intensity": 4e4}]})).color
    d = np.array([30, 40, 100.0]) / np.linalg.norm([30, 40, 100])
    area = rz.render(scene({"areas": [{"position": [30, 40, 100], "normal": (-d).tolist(),
                                       "size": [1e-3, 1e-3], "radiance": 4e4 / 1e-6}]})).color
    lit = point > 0.06
    assert lit.sum() > 500
    assert np.abs(area - point).max() < 1e-3 * point.max()
    zero = rz.render(scene({"areas": [{"position": [30, 40, 100], "normal": (-d).tolist(),
                                       "size": [0, 0], "radiance": 1e30}]})).color
    ambient = rz.render(scene({})).color
    assert np.array_equal(zero, ambient)


def test_kernel_matches_its_float64_twin():
    rng = np.random.default_rng(2)
    for trial in range(4):
        light = rz.AreaLight(position=rng.uniform(-1, 1, 3) + [0, 1.5, 0],
                             normal=rng.normal(size=3) + [0, -2, 0],
                             size=rng.uniform(0.1, 3, 2), two_sided=bool(trial % 2))
        pos, n, v = _pts(64, seed=trial)
        for p in (0.0, 7.0, 150.0, 1e4):
            d, s = kernel_terms(light, pos, n, v, p)
            d64, s64 = area_terms(light, pos, n, v, p)
            assert np.allclose(d, d64, rtol=2e-5, atol=1e-7)
            assert np.allclose(s, s64, rtol=2e-4, atol=1e-6 * max(1.0, s64.max()))


def test_a_sample_shades_the_same_alone_and_in_a_block():
    """shade_area's vectorized passes (diffuse, specular) and its scalar loop for the clipped
    rest give each sample the same bits whether it is shaded in a block of 512 (the vector
    body) or alone (the scalar remainder), lights in front of, behind and beside the points,
    normals all round (clipped and unclipped polygons), shininess 0 to 1e4, ks or not."""
    from rasterizer.tiles.area_light import AREA_ROWS, shade_area
    from rasterizer.tiles.lighting import light_table
    f32 = np.float32
    rng = np.random.default_rng(5)
    lights = rz.Lights(areas=[_light(position=[0.3, 1.2, -0.2], size=[3.0, 2.0]),
                              _light(position=[-2.0, 0.3, 1.0], normal=[1.0, 0.0, -0.3],
                                     size=[1.0, 3.0]),
                              _light(position=[0.5, 0.4, 0.0], normal=[0.0, 1.0, 0.2],
                                     size=[0.5, 0.5], two_sided=True)])
    tab = light_table(lights, [-1, -1, -1])
    m = 512
    pos = rng.uniform(-3, 3, (3, m)).astype(f32)
    nrm = rng.normal(size=(3, m)).astype(f32)
    nrm[:, :m // 2] = [[0.0], [1.0], [0.0]]              # a floor: mostly unclipped polygons
    pos[1, :m // 2] = 0.0
    nrm[:, 7] = 0.0                                     # an unusable normal
    kd = rng.uniform(0, 1, (3, m)).astype(f32)
    eye = np.array([0.0, 3.0, 9.0], f32)
    for p in (0.0, 20.0, 1e4):
        for ks in (None, np.array([0.3, 0.4, 0.5], f32)):
            block = np.full((3, m), 0.1, f32)
            shade_area(m, pos, nrm, None, None, kd, ks, f32(p), tab, eye, None, None,
                       np.zeros((12, m), f32), np.zeros((AREA_ROWS, m), f32), block)
            alone = np.full((3, m), 0.1, f32)
            for k in range(m):
                one = alone[:, k:k + 1].copy()
                shade_area(1, pos[:, k:k + 1].copy(), nrm[:, k:k + 1].copy(), None, None,
                           kd[:, k:k + 1].copy(), ks, f32(p), tab, eye, None, None,
                           np.zeros((12, 1), f32), np.zeros((AREA_ROWS, 1), f32), one)
                alone[:, k] = one[:, 0]
            assert np.array_equal(block, alone), (p, ks is None)
            assert np.isfinite(block).all() and (block > 0.1).any()


def test_horizon_clipping_and_grazing_lights_match_monte_carlo():
    """Lights standing on the floor (half below a tilted surface's horizon) and one seen at
    grazing incidence: the exact diffuse integral equals the converged Monte Carlo estimate."""
    lights = [rz.AreaLight(position=[0, 0.2, -1], normal=[0, 0, 1], size=[3, 1.5]),
              rz.AreaLight(position=[2, 0.05, 0], normal=[-1, 0.02, 0], size=[1, 0.1]),
              rz.AreaLight(position=[0, 1.5, 0], normal=[0, -1, 0.3], size=[5, 5])]
    pos, n, v = _pts(48, seed=3, spread=0.8)
    for light in lights:
        d, _, k, _ = converged(light, pos, n, v, 10.0)
        got = area_terms(light, pos, n, v, 10.0)[0]
        assert np.allclose(got, d, rtol=3e-3, atol=3e-4 * d.max()), k
        assert np.allclose(kernel_terms(light, pos, n, v, 10.0)[0], got, rtol=1e-4, atol=1e-6)


def test_points_on_or_behind_the_light_and_two_sided_lights():
    light = _light()
    pos = np.array([[0.0, 1.0, 0.0], [0.3, 1.0, 5.0], [0.0, 2.0, 0.0], [0.0, 0.0, 0.0]])
    n = np.array([[0.0, 1.0, 0.0], [0.0, 1.0, 0.0], [0.0, -1.0, 0.0], [0.0, 1.0, 0.0]])
    d, s = kernel_terms(light, pos, n, n, 50.0)
    assert d[:3].tolist() == [0.0, 0.0, 0.0] and s[:3].tolist() == [0.0, 0.0, 0.0]
    assert d[3] > 0
    two = _light(two_sided=True)
    d2, _ = kernel_terms(two, pos, n, n, 50.0)
    assert d2[2] == pytest.approx(d[3], rel=1e-6)      # mirrored point behind: same light
    assert d2[0] == 0.0 and d2[1] == 0.0                # on the plane: nothing


def test_huge_light_fills_the_hemisphere():
    """A 1e6 × 1e6 light one unit above: ∫cos dω → π (to 1e-5), finite, no NaN."""
    light = _light(size=[1e6, 1e6])
    pos, n, v = _pts(16, seed=4)
    d, s = kernel_terms(light, pos, n[:, :] * 0 + [0, 1, 0], v, 100.0)
    assert np.allclose(d, math.pi, rtol=1e-5)
    assert np.isfinite(s).all() and (s > 0).all()


@pytest.mark.parametrize("p,bound", [(0.0, 0.35), (10.0, 0.25), (150.0, 0.25), (1e4, 0.35)])
def test_ltc_specular_against_monte_carlo(p, bound):
    """The LTC specular of the softbox over floor points against the converged Monte Carlo
    estimate: within the fit's accuracy (relative RMS; the bounds document the fitted table:
    rasterizer.ltc_fit), finite at shininess 0 and 1e4."""
    from accuracy.area import floor_points
    light = _light()
    pos, n, v = floor_points(64)
    d_ref, s_ref, k, _ = converged(light, pos, n, v, p, k_max=128)
    d, s = kernel_terms(light, pos, n, v, p)
    scale = np.sqrt(np.mean(s_ref ** 2))
    assert np.isfinite(s).all()
    assert np.sqrt(np.mean((s - s_ref) ** 2)) / scale < bound
    assert np.sqrt(np.mean((d - d_ref) ** 2)) / np.sqrt(np.mean(d_ref ** 2)) < 2e-3


def test_monte_carlo_reference_converges_to_the_exact_diffuse():
    light = _light()
    pos, n, v = _pts(32, seed=6)
    d, _, se = mc_terms(light, pos, n, v, 10.0, k=128)
    exact = area_terms(light, pos, n, v, 10.0)[0]
    assert np.abs(d - exact).max() < 5 * se[0].max() + 1e-6


def test_scene_keys_errors_and_round_trip(tmp_path):
    from cli.main import cli
    base = {"camera": {"eye": [0, 0, 4]}, "objects": [],
            "lights": {"areas": [{"position": [0, 2, 0], "normal": [0, -1, 0], "size": [1, 2],
                                  "radiance": [1, 2, 3], "two_sided": True, "up": [1, 0, 0]}]}}
    sc = rz.load_scene(base)
    a = sc.lights.areas[0]
    assert a.two_sided and a.radiance.tolist() == [1, 2, 3] and sc.lights.all() == [a]
    rz.save_scene(sc, tmp_path / "s.yaml")
    back = rz.load_scene(str(tmp_path / "s.yaml")).lights.areas[0]
    assert np.allclose(back.corners(), a.corners()) and back.two_sided
    for edit, needle in ((("normal", [0, 0, 0]), "lights.areas[0].normal"),
                         (("size", [1, -2]), "lights.areas[0].size"),
                         (("up", [0, 3, 0]), "lights.areas[0].up"),
                         (("shadow", {"maps": 0}), "lights.areas[0].shadow")):
        bad = json.loads(json.dumps(base))
        bad["lights"]["areas"][0][edit[0]] = edit[1]
        p = tmp_path / "bad.yaml"
        p.write_text(json.dumps(bad))
        res = CliRunner().invoke(cli, ["render", str(p), "-o", str(tmp_path / "o.png")])
        assert res.exit_code == 2, res.output
        assert needle in res.stderr and len(res.stderr.strip().splitlines()) == 1
        assert not (tmp_path / "o.png").exists()


_PROBE = r"""
import json, sys
import rasterizer
scene = rasterizer.load_scene(json.loads(sys.argv[1]))
frame = rasterizer.render(scene)
print(json.dumps({"kernels": frame.stats["kernels"], "stages": frame.stats["effects"]["stages"]}))
"""


@pytest.mark.parametrize("shader", ["blinn_phong", "pbr"])
@pytest.mark.parametrize("areas", [False, True, "soft"])
def test_compiled_only_when_used(areas, shader):
    """In a fresh interpreter: a spot-lit scene (rasterizer.lighting) never compiles or loads
    the area-light stage; one with an area light does, and its stages say so; the soft-shadow
    variant only when the light asks for a shadow. Under shader pbr the same holds for its own
    stage (area_pbr), and Blinn-Phong's is never run, nor pbr's under Blinn-Phong."""
    lights = {"spots": [{"position": [0, 3, 3], "direction": [0, -1, -1]}]}
    if areas:
        lights["areas"] = [{"position": [0, 2, 1], "normal": [0, -1, 0], "size": [1, 1]}]
    if areas == "soft":
        lights["areas"][0]["shadow"] = {"maps": 2, "resolution": 128}
    scene = {"render": {"width": 32, "height": 24}, "camera": {"eye": [0, 0, 4]},
             "lights": lights,
             "objects": [{"primitive": {"type": "uv_sphere", "segments": 12, "rings": 6},
                          "material": {"shader": shader}}]}
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    out = subprocess.run([sys.executable, "-c", _PROBE, json.dumps(scene)], capture_output=True,
                         text=True, env=env, timeout=300, cwd=ROOT)
    assert out.returncode == 0, out.stderr[-2000:]
    r = json.loads(out.stdout.strip().splitlines()[-1])
    stage = "area_light." if shader == "blinn_phong" else "area_pbr."
    other = "area_pbr." if shader == "blinn_phong" else "area_light."
    assert any(k.startswith(stage) for k in r["kernels"]) == bool(areas)
    assert not any(k.startswith(other) for k in r["kernels"])
    assert any("1 area" in s for s in r["stages"]) == bool(areas)
    assert any("/soft" in k for k in r["kernels"]) == (areas == "soft")
    assert any("soft" in s for s in r["stages"]) == (areas == "soft")


def test_same_bytes_for_any_thread_count_and_tile_size():
    """An area-lit scene with an anisotropically filtered floor: the same image for 1 and 2
    threads and tiles of 16 and 64 pixels."""
    def scene(tile):
        return rz.load_scene({
            "render": {"width": 72, "height": 40, "tile_size": tile, "color_space": "linear"},
            "camera": {"eye": [0, 0.6, 5], "target": [0, 0, -5]},
            "textures": {"c": {"type": "checker", "size": 256, "scale": 32,
                               "filter": "anisotropic", "max_anisotropy": 8}},
            "lights": {"ambient": 0.05, "areas": [{"position": [0, 1.5, 0], "normal": [0, -1, 0],
                                                   "size": [2, 1], "radiance": 2}]},
            "objects": [{"primitive": {"type": "plane", "size": 40},
                         "material": {"shader": "blinn_phong", "color": "c", "ks": 0.3,
                                      "shininess": 30}}]})
    a = rz.render(scene(16), threads=1).color
    b = rz.render(scene(64), threads=2).color
    assert a.max() > 0.1
    assert np.array_equal(a, b)


@pytest.mark.parametrize("two_sided", [False, True])
def test_soft_shadow_kernel_matches_its_float64_twin(two_sided):
    """render.precision float64 (rasterizer.oracle.shade.soft_share over the same maps) agrees
    with the float32 kernel; the occluder darkens the floor, with a penumbra between umbra and
    lit floor."""
    sh = {"maps": 3, "resolution": 256}
    a = rz.render(soft_scene(sh, two_sided=two_sided)).color
    b = rz.render(soft_scene(sh, "float64", two_sided)).color
    open_ = rz.render(soft_scene(None, two_sided=two_sided)).color
    assert np.abs(a - b).max() < 1e-5 * a.max()
    share = a[..., 0][open_[..., 0] > 1e-3] / open_[..., 0][open_[..., 0] > 1e-3]
    assert (share < 0.02).sum() > 20 and ((share > 0.1) & (share < 0.9)).sum() > 20
    assert (share > 0.999).sum() > 200 and share.max() < 1 + 1e-5


@pytest.mark.parametrize("two_sided", [False, True])
def test_soft_shadow_same_bytes_for_any_tile_size_and_thread_count(two_sided):
    """The soft shadow skips a map's taps where every lookup of a shading block is lit or every
    one dark (rasterizer.tiles.area_soft._cell_class); blocks change with the tile size, the
    bytes do not (umbra, penumbra and lit floor in one image)."""
    def frame(tile, threads):
        sc = soft_scene({"maps": 3, "resolution": 256}, two_sided=two_sided)
        sc.render.tile_size = tile
        return rz.render(sc, threads=threads).color
    a = frame(8, 1)
    assert np.array_equal(a, frame(64, 2)) and np.array_equal(a, frame(16, 2))
    assert a.max() > 0


def test_soft_shadow_against_the_ray_cast_monte_carlo():
    """On a line of floor points across the occluder's shadow, the diffuse term of the n × n
    maps against the float64 Monte Carlo with a ray cast per light sample
    (accuracy.area_shadow.soft_reference): 4 × 4 maps within 8% of the unshadowed maximum (a
    penumbra of 16 point-light steps of 1/16 each), a quarter of the hard shadow's error (1 × 1)."""
    from accuracy.area_shadow import kernel_diffuse, soft_reference
    from accuracy.visibility import build_bvh
    from rasterizer.frame.renderer import Renderer
    xs = np.linspace(-1.6, 1.6, 41)
    pos = np.stack([xs, np.zeros_like(xs), 0.13 * np.ones_like(xs)], 1)
    n = np.tile([0.0, 1.0, 0.0], (len(xs), 1))
    eye = np.array([0.0, 3.0, 3.0])
    v = (eye - pos) / np.linalg.norm(eye - pos, axis=1, keepdims=True)
    errs = {}
    for maps in (1, 4):
        R = Renderer(soft_scene({"maps": maps, "resolution": 512}))
        R.render()
        p = R.prepared
        floor = int(np.flatnonzero(np.abs(p.positions[p.faces][:, :, 1]).max(axis=1) < 1e-6)[0])
        tri = np.full(len(xs), floor)
        if maps == 1:
            light = copy.deepcopy(R.scene.lights.areas[0])
            light.radiance = np.ones(3)
            bvh = build_bvh(p.positions, p.faces)
            ref, _, _, rse = soft_reference(light, pos, n, v, 1.0, bvh, 1e-9, tri)
            assert rse < 1e-2
            unshadowed = area_terms(light, pos, n, v, 1.0)[0]
            share = ref / unshadowed
            pen = (share > 0.1) & (share < 0.9)
            assert share.min() < 1e-3 and share.max() > 0.999 and pen.sum() >= 6
        errs[maps] = np.abs(kernel_diffuse(R, pos, n, tri, eye) - ref).max() / unshadowed.max()
    assert errs[4] < 0.08 and errs[4] < errs[1] / 4, errs


def test_soft_shadow_is_saved_summarised_and_listed(tmp_path):
    """save_scene writes an area light's soft shadow with its own keys (maps, not pcf) and loads
    back the same; raster info and the effect set name its n x n maps."""
    from cli.cmd_info import info_lines
    from rasterizer.prepare import effects
    from rasterizer.scene.summary import scene_summary
    sc = rz.load_scene({"camera": {"eye": [0, 0, 4]}, "objects": [],
                        "lights": {"areas": [{"position": [0, 2, 0], "normal": [0, -1, 0],
                                              "size": [1, 2], "two_sided": True,
                                              "shadow": {"maps": 3, "resolution": 64}}]}})
    rz.save_scene(sc, tmp_path / "s.yaml")
    back = rz.load_scene(str(tmp_path / "s.yaml")).lights.areas[0].shadow
    assert (back.maps, back.resolution, back.bias, back.slope_bias) == (3, 64, 0.5, 1.0)
    lines = info_lines(scene_summary(sc), effects.derive(sc).as_dict())
    assert any("area at" in ln and "soft shadow 3×3 maps of 64²" in ln for ln in lines), lines
    assert effects.shadow_passes(sc.lights) == [
        "area light 0: soft 18x perspective 64² (3x3 grid, both sides), pcf soft 3x3 maps x 2x2 "
        "bilinear, bias 0.5+1·slope texels"]
