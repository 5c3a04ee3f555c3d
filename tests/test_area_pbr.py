"""shader pbr under rectangle area lights (rasterizer.tiles.area_pbr): the kernel against its
float64 twin and against a converged Monte Carlo estimate of the GGX BRDF over the rectangle,
the hard cases (on or behind the light, zero and tiny area, huge light, grazing, roughness 0
and 1), soft shadows against the oracle, the fitted table against its script, and that the
stage is compiled only when a scene has both."""
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import rasterizer as rz
from accuracy.area import converged, floor_points, kernel_pbr_terms
from rasterizer.prepare.area_lights import pbr_area_terms
from raster_helpers import area_points as _pts, soft_scene

ROOT = Path(__file__).resolve().parent.parent
SOFTBOX = dict(position=[0.0, 1.0, 0.0], normal=[0.0, -1.0, 0.0], size=[2.0, 2.0])


def _twin(light, pos, n, v, base, met, rough):
    k = len(pos)
    d, s = pbr_area_terms(light, pos, n, v, np.full((k, 3), base), np.full(k, met),
                          np.full(k, rough))
    return d[:, 0], s[:, 0]


def _rel_rms(a, b):
    return float(np.sqrt(np.mean((a - b) ** 2)) / np.sqrt(np.mean(b ** 2)))


def test_kernel_matches_its_float64_twin():
    """float32 kernel vs float64 NumPy: random lights (one- and two-sided), tilted normals,
    grazing views, roughness 0 (clamped to 0.04) to 1, metals and dielectrics."""
    rng = np.random.default_rng(2)
    for trial in range(4):
        light = rz.AreaLight(position=rng.uniform(-1, 1, 3) + [0, 1.5, 0],
                             normal=rng.normal(size=3) + [0, -2, 0],
                             size=rng.uniform(0.1, 3, 2), two_sided=bool(trial % 2))
        pos, n, v = _pts(48, seed=trial, grazing=trial >= 2)
        for base, met, rough in ((0.8, 0.0, 0.0), (0.5, 0.3, 0.3), (0.9, 1.0, 0.6),
                                 (0.7, 0.0, 1.0)):
            got = kernel_pbr_terms(light, pos, n, v, base, met, rough)
            want = sum(_twin(light, pos, n, v, base, met, rough))
            assert np.isfinite(got).all()
            assert np.allclose(got, want, rtol=2e-4, atol=1e-6 * max(1.0, want.max()))


# (base, metallic, roughness, bound on the relative RMS error of the kernel's total): the
# measured errors (docs/accuracy.md) are 0.001, 0.025, 0.081, 0.031 (metal: the LTC fit's
# error alone) and 0.002, 0.003, 0.007, 0.003 (dielectric), on 128 points
@pytest.mark.parametrize("base,met,rough,bound", [
    (0.9, 1.0, 0.0, 0.01), (0.9, 1.0, 0.25, 0.04), (0.9, 1.0, 0.5, 0.12), (0.9, 1.0, 1.0, 0.05),
    (0.8, 0.0, 0.04, 0.01), (0.8, 0.0, 0.5, 0.015), (0.8, 0.0, 1.0, 0.01)])
def test_ltc_ggx_against_monte_carlo(base, met, rough, bound):
    """The softbox over floor points: the kernel (LTC GGX + exact Lambert) against the
    stratified float64 Monte Carlo integral of the same BRDF over the rectangle (area samples
    and GGX lobe samples combined by MIS), within the stated bound; the reference itself is
    converged far below it, and the exact diffuse part is within 0.3 % (the (1 − F) of the
    diffuse mix taken at the light's centre)."""
    light = rz.AreaLight(**SOFTBOX)
    pos, n, v = floor_points(48)
    d_ref, s_ref, k, rse = converged(light, pos, n, v, 0.0, k_max=128, pbr=(base, met, rough))
    assert rse < 0.05
    got = kernel_pbr_terms(light, pos, n, v, base, met, rough)
    assert _rel_rms(got, d_ref + s_ref) < bound
    if met < 1:
        assert _rel_rms(_twin(light, pos, n, v, base, met, rough)[0], d_ref) < 3e-3


def test_points_on_or_behind_the_light_and_two_sided_lights():
    light = rz.AreaLight(**SOFTBOX)
    pos = np.array([[0.0, 1.0, 0.0], [0.3, 1.0, 5.0], [0.0, 2.0, 0.0], [0.0, 0.0, 0.0]])
    n = np.array([[0.0, 1.0, 0.0], [0.0, 1.0, 0.0], [0.0, -1.0, 0.0], [0.0, 1.0, 0.0]])
    for rough in (0.0, 0.5, 1.0):
        got = kernel_pbr_terms(light, pos, n, n, 0.8, 0.0, rough)
        assert got[:3].tolist() == [0.0, 0.0, 0.0] and got[3] > 0
        two = kernel_pbr_terms(rz.AreaLight(**SOFTBOX, two_sided=True), pos, n, n, 0.8, 0.0,
                               rough)
        assert two[2] == pytest.approx(got[3], rel=1e-5)   # mirrored point behind: same light
        assert two[0] == 0.0 and two[1] == 0.0              # on the plane: nothing


def test_huge_light_gives_the_directional_albedo():
    """A 1e6 × 1e6 light one unit above covers the whole lobe: a metal's value tends to the GGX
    lobe's directional albedo with Schlick's F (integrated on a fine grid of half vectors at
    each point's own view angle, not the table's); finite, no NaN, also for a dielectric."""
    import math
    from rasterizer.prepare.ltc_fit_ggx import _grid, ggx_lobe
    light = rz.AreaLight(position=[0, 1, 0], normal=[0, -1, 0], size=[1e6, 1e6])
    pos, _, v = _pts(16, seed=4)
    n = np.tile([0.0, 1.0, 0.0], (len(pos), 1))
    for rough in (0.3, 1.0):
        got = kernel_pbr_terms(light, pos, n, v, 0.9, 1.0, rough)
        want = []
        for vv in v:
            th = math.acos(min(1.0, float(vv[1])))
            d, w = _grid(th, rough * rough, 128, 256)
            f, fw = ggx_lobe(d, th, rough * rough)
            want.append(float((f * (0.9 + 0.1 * fw) * w).sum()))
        assert np.allclose(got, want, rtol=0.03)
        assert np.isfinite(kernel_pbr_terms(light, pos, n, v, 0.8, 0.0, rough)).all()


@pytest.mark.parametrize("rough", [0.0, 1.0])
def test_grazing_views_and_lights_against_monte_carlo(rough):
    """A wall light standing on the floor (half below tilted surfaces' horizon) seen at grazing
    angles (73-89° from the normal, its mirror image on the light): within 10 % of the Monte
    Carlo integral (RMS), metal and dielectric; views below the horizon stay finite."""
    light = rz.AreaLight(position=[0, 0.2, -1], normal=[0, 0, 1], size=[3, 1.5])
    pos, n, v = _pts(32, seed=3, spread=0.8, grazing=True)
    for base, met in ((0.9, 1.0), (0.8, 0.0)):
        d, s, _, _ = converged(light, pos, n, v, 0.0, k_max=128, pbr=(base, met, rough))
        got = kernel_pbr_terms(light, pos, n, v, base, met, rough)
        assert np.isfinite(got).all() and _rel_rms(got, d + s) < 0.1
        assert np.isfinite(kernel_pbr_terms(light, pos, n, -v, base, met, rough)).all()


def _sphere(lights, shader="pbr", **mat):
    m = {"shader": shader, "color": [0.8, 0.6, 0.4], "roughness": 0.5, "metallic": 0.0}
    m.update(mat)
    return rz.load_scene({
        "render": {"width": 40, "height": 40, "color_space": "linear"},
        "camera": {"eye": [0, 0, 4]}, "lights": dict(lights, ambient=0.05),
        "objects": [{"primitive": {"type": "uv_sphere", "segments": 24, "rings": 12},
                     "material": m}]})


def test_tiny_area_light_renders_like_the_point_light():
    """A 1e-3 × 1e-3 light (area 1e-6) of radiance I/A 100 units away renders as the point
    light of intensity I at its place: the Lambert term exactly in the limit, the specular one
    within the LTC fit (a rough dielectric: within 1 % of the brightest pixel); a zero-area
    light adds exactly nothing."""
    d = np.array([30, 40, 100.0]) / np.linalg.norm([30, 40, 100])
    point = rz.render(_sphere({"points": [{"position": [30, 40, 100], "intensity": 4e4}]})).color
    area = rz.render(_sphere({"areas": [{"position": [30, 40, 100], "normal": (-d).tolist(),
                                         "size": [1e-3, 1e-3], "radiance": 4e4 / 1e-6}]})).color
    assert (point > 0.1).sum() > 500
    assert np.abs(area - point).max() < 1e-2 * point.max()
    zero = rz.render(_sphere({"areas": [{"position": [30, 40, 100], "normal": (-d).tolist(),
                                         "size": [0, 0], "radiance": 1e30}]})).color
    assert np.array_equal(zero, rz.render(_sphere({})).color)


def _soft_scene(shadow, precision="float32", two_sided=False):
    """test_area_light's occluder scene with a pbr material."""
    return soft_scene(shadow, precision, two_sided, radiance=3.0,
                      mat={"shader": "pbr", "color": [0.8, 0.7, 0.6], "roughness": 0.4,
                           "metallic": 0.2})


@pytest.mark.parametrize("two_sided", [False, True])
def test_soft_shadow_and_oracle(two_sided):
    """render.precision float64 (the oracle: pbr_area_terms and soft_share with GGX weights over
    the same maps) agrees with the float32 kernels, shadowed and not; the occluder casts an
    umbra and a penumbra on the floor."""
    sh = {"maps": 3, "resolution": 256}
    open32 = rz.render(_soft_scene(None, two_sided=two_sided)).color
    open64 = rz.render(_soft_scene(None, "float64", two_sided)).color
    assert open32.max() > 0.1 and np.abs(open32 - open64).max() < 1e-5 * open32.max()
    a = rz.render(_soft_scene(sh, two_sided=two_sided)).color
    b = rz.render(_soft_scene(sh, "float64", two_sided)).color
    assert np.abs(a - b).max() < 1e-5 * a.max()
    lit = open32[..., 0] > 1e-3
    share = a[..., 0][lit] / open32[..., 0][lit]
    assert (share < 0.02).sum() > 20 and ((share > 0.1) & (share < 0.9)).sum() > 20
    assert (share > 0.999).sum() > 200 and share.max() < 1 + 1e-5


def test_yaml_scene_with_pbr_and_an_area_light_renders(tmp_path):
    """The combination once refused: exit 0, an image lit by the area light."""
    p = tmp_path / "a.yaml"
    p.write_text("render: {width: 32, height: 24}\ncamera: {eye: [0, 1, 3]}\n"
                 "lights:\n  ambient: 0\n  areas:\n    - {position: [0, 3, 0], normal: [0, -1, 0], "
                 "size: [2, 2], radiance: 4}\n"
                 "objects:\n  - primitive: {type: cube}\n    material: {shader: pbr, roughness: 0.3}\n")
    out = tmp_path / "a.png"
    r = subprocess.run([sys.executable, "-m", "cli.main", "render", str(p), "-o", str(out)],
                       capture_output=True, text=True, cwd=ROOT,
                       env=dict(os.environ, PYTHONPATH=str(ROOT)))
    assert r.returncode == 0, r.stderr
    from PIL import Image
    assert np.asarray(Image.open(out))[..., :3].max() > 100


def test_table_is_the_scripts_fit():
    """Two entries of the shipped GGX table refitted by rasterizer.prepare.ltc_fit_ggx from the
    same start (the rougher neighbour) agree with it; norm is the GGX albedo without Fresnel
    (1 for a sharp lobe seen head-on)."""
    from rasterizer.prepare import ltc_fit_ggx as fit     # needs scipy (a test dependency)
    table = np.load(fit.TABLE)["ltc"]
    for i, j in ((0, 5), (20, 12)):
        got, _ = fit.fit_entry(fit.thetas()[i], fit.roughnesses()[j], table[i, j + 1, :4])
        assert np.allclose(got, table[i, j], atol=1e-4, rtol=1e-4)
    assert table[0, 0, 4] == pytest.approx(1.0, abs=1e-3)


def test_accuracy_rows():
    """`raster accuracy --analytic`'s pbr area-light rows: one per material and roughness, the
    reference converged, the kernel within the fit's error, and the report's table."""
    from accuracy.area import pbr_area_light_study
    from accuracy.report import analytic_markdown
    st = pbr_area_light_study(roughnesses=(0.5,), n_points=8)
    assert [(r["material"], r["roughness"]) for r in st["rows"]] == [("metal", 0.5),
                                                                      ("dielectric", 0.5)]
    for r in st["rows"]:
        assert r["mc_rel_se"] < 0.01 and r["total_rel_rms"] < 0.12
    assert st["rows"][0]["diffuse_rel_rms"] is None and st["rows"][1]["diffuse_rel_rms"] < 5e-3
    md = analytic_markdown({"area_light_pbr": st})
    assert "**Area light, shader pbr**" in md and "| dielectric | 0.5 | 32768 |" in md
