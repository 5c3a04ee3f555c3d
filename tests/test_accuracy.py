"""accuracy (the package) / `raster accuracy`: the knob sweep on tiny scenes and the analytic references.

Small on purpose (48x32 images, 1 timed frame): the point is the machinery, the schema and the
properties the analytic references must show, not the timings.
"""
import importlib.util
import json
import math
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

import rasterizer
from cli.main import cli
import accuracy as A

W, H = 48, 32


def tiny_scene(samples=1):
    """A textured plane (subdivided, entirely in front of the camera) and a lit sphere."""
    return {
        "render": {"width": W, "height": H, "samples": samples, "background": [0.2, 0.3, 0.5]},
        "camera": {"eye": [0, 1.2, 3.5], "target": [0, -0.2, -2], "fov": 50},
        "lights": {"ambient": 0.3, "points": [{"position": [3, 4, 4], "intensity": 40}]},
        "textures": {"checks": {"type": "checker", "size": 256, "scale": 16,
                                "filter": "bilinear"}},
        "objects": [
            {"primitive": {"type": "plane", "size": 6, "divisions": 4},
             "transform": {"translate": [0, -1, -2.5]},
             "material": {"shader": "color", "color": "checks"}},
            {"primitive": {"type": "uv_sphere", "radius": 0.7, "segments": 24, "rings": 12},
             "material": {"shader": "blinn_phong", "color": [0.8, 0.3, 0.2]}}],
    }


def bumpy_scene():
    """A displaced sphere (geometry mode) with a bump map: tessellation + tangent_frame knobs."""
    return {
        "render": {"width": 32, "height": 32, "samples": 1},
        "camera": {"eye": [0, 0, 4], "target": [0, 0, 0], "fov": 40},
        "lights": {"ambient": 0.2, "points": [{"position": [3, 3, 4], "intensity": 30}]},
        "textures": {"ridges": {"type": "waves", "size": 64, "scale": 4, "axis": "u"}},
        "objects": [{"primitive": {"type": "uv_sphere", "radius": 1, "segments": 8, "rings": 4},
                     "material": {"shader": "blinn_phong", "color": [0.3, 0.5, 0.7],
                                  "bump": {"texture": "ridges", "height_scale": 0.02},
                                  "displacement": {"texture": "ridges", "scale": 0.1,
                                                   "midlevel": 0.5, "subdivisions": 1}}}],
    }


ROW_KEYS = {"knob", "setting", "label", "changes", "settings", "is_baseline", "config_id",
            "time_ms", "times_ms", "prepare_ms", "relative_time", "rmse", "psnr", "max_abs",
            "share_over", "edge_rmse", "triangles", "heat_map"}


@pytest.fixture(scope="module")
def sweep(tmp_path_factory):
    out = tmp_path_factory.mktemp("acc")
    cache = tmp_path_factory.mktemp("cache")
    seen = []
    doc = A.study(tiny_scene(), out_dir=out, frames=1, cache_dir=cache,
                  progress=lambda d, t, w: seen.append((d, t, w)))
    return doc, out, cache, seen


def test_sweep_writes_every_output(sweep):
    doc, out, _, seen = sweep
    assert (out / "accuracy.md").is_file() and (out / "accuracy.json").is_file()
    on_disk = json.loads((out / "accuracy.json").read_text())
    assert on_disk["schema"] == A.SCHEMA
    for key in ("scene", "size", "frames", "threads", "knobs", "skipped", "baseline", "reference",
                "rows", "pareto", "outputs"):
        assert key in on_disk, key
    assert on_disk["size"] == [W, H]
    assert set(on_disk["knobs"]) == {"samples", "shading", "filter", "interpolation", "coverage",
                                     "precision"}
    assert set(on_disk["skipped"]) == {"tessellation", "tangent_frame", "shadow_resolution",
                                       "shadow_pcf", "shadow_bias", "transparency"}
    assert on_disk["skipped"]["shadow_pcf"] == "no light with a shadow map"
    ref = on_disk["reference"]["settings"]
    assert (ref["samples"], ref["filter"], ref["interpolation"], ref["coverage"],
            ref["precision"]) == (64, "bilinear", "perspective", "fixed8", "float64")
    rows = on_disk["rows"]
    for r in rows:
        assert ROW_KEYS <= set(r), set(ROW_KEYS) - set(r)
        assert (out / r["heat_map"]).is_file(), r["heat_map"]
        assert r["time_ms"] > 0 and r["rmse"] >= 0 and 0 <= r["share_over"] <= 1
    labels = {r["label"] for r in rows}
    for lab in ("baseline", "samples=64", "filter=trilinear", "interpolation=affine",
                "coverage=float", "precision=float64", "samples_x_filter=16/trilinear"):
        assert lab in labels, lab
    heat = __import__("imageio.v3", fromlist=["imread"]).imread(out / "heat_samples_4.png")
    assert heat.shape == (H, 3 * W + 4, 3)         # [reference | setting | error], 2-px gaps
    md = (out / "accuracy.md").read_text()
    assert "| knob | setting | time ms | rel. time | RMSE | PSNR dB | max err |" in md
    assert "samples_x_filter" in md
    if importlib.util.find_spec("matplotlib") is not None:
        assert (out / "pareto.png").is_file()
        assert on_disk["outputs"]["plot"].endswith("pareto.png")
    assert on_disk["pareto"] and on_disk["pareto"][0] in labels
    assert seen and seen[-1][0] == seen[-1][1]      # progress reached the end


def test_sweep_errors_behave(sweep):
    doc, *_ = sweep
    row = {r["label"]: r for r in doc["rows"]}
    # more samples converge to the 64-spp reference; at 64 spp only float32-vs-64 shading remains
    assert row["samples=4"]["rmse"] < row["samples=1"]["rmse"]
    assert row["samples=16"]["rmse"] < row["samples=4"]["rmse"]
    assert row["samples=64"]["rmse"] < 1e-5
    assert row["samples=16"]["edge_rmse"] < row["samples=1"]["edge_rmse"]
    assert row["samples=1"]["edge_rmse"] > row["samples=1"]["rmse"]       # aliasing is at edges
    # affine texture coordinates on a plane seen in perspective are visibly off
    assert row["interpolation=affine"]["rmse"] > row["baseline"]["rmse"] + 1e-3
    assert row["baseline"]["relative_time"] == 1.0
    # rows with the same configuration share one measurement
    assert row["samples=1"]["config_id"] == row["baseline"]["config_id"]
    assert row["samples=1"]["is_baseline"] and not row["samples=4"]["is_baseline"]


def test_reference_is_cached_and_exact(sweep, tmp_path):
    doc, _, cache, _ = sweep
    assert doc["reference"]["cache"]["hit"] is False
    again = A.study(tiny_scene(), knobs=["samples"], out_dir=tmp_path, frames=1, cache_dir=cache,
                    heat_maps=False)
    assert again["reference"]["cache"]["hit"] is True
    assert again["reference"]["cache"]["key"] == doc["reference"]["cache"]["key"]
    r0 = {r["label"]: r["rmse"] for r in doc["rows"]}
    for r in again["rows"]:
        assert r["rmse"] == r0[r["label"]]                   # deterministic renders
    # a different size is a different reference
    sc = tiny_scene()
    sc["render"]["width"] = 40
    assert A.reference_key(rasterizer.load_scene(sc)) != doc["reference"]["cache"]["key"]


def test_float64_reference_vs_itself_is_zero():
    ref = A.reference_scene(rasterizer.load_scene(tiny_scene()))
    a = A.render_reference(ref)
    b = A.render_reference(ref, chunk=97)        # chunking does not change a single bit
    disp_a, disp_b = A.display(a["color"]), A.display(b["color"])
    m = A.image_metrics(disp_b, disp_a)
    assert m["rmse"] == 0.0 and m["max_abs"] == 0.0 and math.isinf(m["psnr"])
    # and it is the renderer's own float64 path (which shades all samples in one go)
    assert ref.render.precision == "float64"
    direct = rasterizer.render(ref).color
    assert np.abs(direct - a["color"]).max() <= 4e-7


def test_tessellation_and_tangent_frame_knobs(tmp_path):
    doc = A.study(bumpy_scene(), knobs=["tessellation", "tangent_frame", "samples"],
                  out_dir=tmp_path, frames=1, cache_dir=tmp_path / "cache", heat_maps=False)
    labels = [r["label"] for r in doc["rows"]]
    for lab in ["tessellation=subdiv=0", "tessellation=subdiv=5", "tessellation=budget=2px",
                "tangent_frame=per_vertex", "tangent_frame=per_pixel"]:
        assert lab in labels, labels
    assert not doc["skipped"]
    row = {r["label"]: r for r in doc["rows"]}
    assert row["tessellation=subdiv=5"]["triangles"] > row["tessellation=subdiv=0"]["triangles"]
    assert row["tessellation=subdiv=0"]["rmse"] > row["tessellation=subdiv=3"]["rmse"]
    assert doc["reference"]["settings"]["tessellation"] == {"subdivisions": 5, "budget_px": None}


# ----------------------------------------------------------------------------- analytic

@pytest.fixture(scope="module")
def coverage():
    return A.coverage_area_study(n_polygons=10, size=40, seed=3)


def test_more_samples_do_not_increase_area_error(coverage):
    # mean |area error| over 10 random polygons (px²). Noise bound: 0.15 px² (one more or less
    # covered sample at 1-4 spp on a few of the polygons); measured fixed8 1.8 / 0.8 / 0.2 / 0.04.
    bound = 0.15
    for mode in ("fixed8", "float"):
        e = coverage["modes"][mode]["mean_abs_error_px"]
        assert all(b <= a + bound for a, b in zip(e, e[1:])), (mode, e)
        assert e[-1] < 0.25 * e[0], (mode, e)
    # 4 sub-pixel bits: snapping moves vertices by up to 1/32 px, which more samples cannot fix
    e8, e4 = coverage["modes"]["fixed8"]["mean_abs_error_px"], \
        coverage["modes"]["fixed4"]["mean_abs_error_px"]
    assert e4[-1] > 2 * e8[-1], (e4, e8)


def test_fixed_point_coverage_is_watertight(coverage):
    for mode in ("fixed8", "fixed4"):
        m = coverage["modes"][mode]
        assert sum(m["double_hits"]) == 0 and sum(m["holes"]) == 0, (mode, m)
    se = A.shared_edge_double_hits(size=16)
    assert se["fixed8"]["double_hits"] == 0 and se["fixed8"]["holes"] == 0
    assert se["fixed8"]["covered"] == 16 * 16
    # float edge functions without a tie rule: every sample on the shared diagonal is hit twice
    assert se["float"]["samples_on_edge"] == 16
    assert se["float"]["double_hits"] - se["fixed8"]["double_hits"] == 16


def test_perspective_uv_beats_affine():
    uv = A.uv_interpolation_study()
    assert uv["samples"] > 200
    assert uv["perspective"]["rms_texels"] < 1e-2          # float32 rounding only
    assert uv["affine"]["rms_texels"] > 10.0
    assert uv["affine"]["rms"] > 1000 * uv["perspective"]["rms"]


def test_checker_filters_vs_analytic_integral():
    ch = A.checker_filter_study(width=48, height=32, supersample=12)
    e = ch["rmse"]          # [1 spp, 64 spp]
    assert e["trilinear"][0] < e["bilinear"][0] and e["trilinear"][0] < e["nearest"][0]
    # at 64 spp bilinear converges towards the integral, trilinear stays over-blurred
    assert e["bilinear"][1] < 0.7 * e["bilinear"][0]
    assert e["bilinear"][1] < e["trilinear"][1]


def test_displaced_sphere_silhouette():
    ds = A.displaced_sphere_study(levels=(0, 1, 2), size=64)
    err = [abs(L["error_px"]) for L in ds["levels"]]
    assert err[2] <= err[0]
    assert all(abs(L["rel_error"]) < 0.03 for L in ds["levels"])     # faceting of a 16x8 base
    assert all(L["error_px"] < 0 for L in ds["levels"])              # inscribed: always inside


def test_pareto_and_mask_helpers():
    pts = [(1.0, 0.5), (2.0, 0.6), (3.0, 0.1), (0.5, 0.9), (4.0, 0.1)]
    assert A.pareto_front(pts) == [3, 0, 2]
    tid = np.zeros((6, 6), np.int32)
    tid[2:4, 2:4] = 1
    m = A.silhouette_mask(tid)
    assert m[2:4, 2:4].all() and m[1, 1] and not m[0, 0]
    # a triangle change inside one object at equal depth is not a silhouette
    tid2 = np.ones((4, 4), np.int32)
    tid2[:, 2:] = 2
    assert not A.silhouette_mask(tid2, np.zeros((4, 4), np.int32), np.ones((4, 4))).any()


# ----------------------------------------------------------------------------- CLI

def run(*args):
    return CliRunner().invoke(cli, [str(a) for a in args], catch_exceptions=False)


def test_cli_knob_names_match_the_library():
    from cli.cmd_accuracy import KNOB_NAMES
    assert tuple(KNOB_NAMES) == tuple(A.KNOBS)


def test_cli_bad_knob_exits_2_with_allowed_list(tmp_path):
    res = run("accuracy", "scenes/checker_plane.yaml", "--knob", "sampels", "--out-dir", tmp_path)
    assert res.exit_code == 2, (res.exit_code, res.stdout, res.stderr)
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("raster: error: "), res.stderr
    for k in A.KNOBS:
        assert k in lines[0]
    assert not any(tmp_path.iterdir())          # nothing written


def test_cli_missing_scene_exits_2(tmp_path):
    res = run("accuracy", tmp_path / "nope.yaml", "--out-dir", tmp_path / "o")
    assert res.exit_code == 2
    assert "scene file not found" in res.stderr


def test_cli_runs_and_prints_the_table(tmp_path):
    import yaml
    p = tmp_path / "tiny.yaml"
    p.write_text(yaml.safe_dump(tiny_scene()))
    res = run("accuracy", p, "--knob", "interpolation", "--frames", "1", "--out-dir",
              tmp_path / "out", "--cache-dir", tmp_path / "cache", "--json")
    assert res.exit_code == 0, res.stderr
    doc = json.loads(res.stdout)
    assert doc["schema"] == A.SCHEMA and doc["knobs"] == ["interpolation"]
    res = run("accuracy", p, "--knob", "interpolation", "--frames", "1", "--out-dir",
              tmp_path / "out", "--cache-dir", tmp_path / "cache")
    assert res.exit_code == 0, res.stderr
    assert res.stdout.startswith("| knob | setting |")
    assert "interpolation | affine" in res.stdout
    assert "reference from cache" in res.stderr


def test_pareto_plot_is_readable():
    """#18: labels of a tight cluster do not collide, the zero-error reference point sits on a
    floor band instead of squashing the axis, and the title carries no absolute path."""
    pytest.importorskip("matplotlib")
    import matplotlib.pyplot as plt
    from accuracy.report import pareto_figure
    from accuracy.study import display_path
    pts = [("baseline", 10.0, 0.0058), ("interpolation=affine", 7.9, 0.0058),
           ("coverage=fixed4", 7.9, 0.00577), ("coverage=float", 9.6, 0.00579),
           ("filter=trilinear", 10.2, 0.00587), ("filter=nearest", 7.7, 0.0067),
           ("samples=4", 38.9, 0.0021), ("samples=64", 388.2, 0.0)]
    rows = [{"config_id": i, "time_ms": t, "rmse": e, "label": lab} for i, (lab, t, e) in enumerate(pts)]
    fig, boxes = pareto_figure(rows, "t")
    try:
        assert len(boxes) == len(pts)
        assert not [(i, j) for i, a in enumerate(boxes) for j, b in enumerate(boxes) if i < j and a.overlaps(b)]
        ax = fig.axes[0]
        frame = ax.get_window_extent(fig.canvas.get_renderer())
        assert all(frame.x0 <= b.x0 and b.x1 <= frame.x1 and frame.y0 <= b.y0 and b.y1 <= frame.y1
                   for b in boxes)
        lo, hi = ax.get_ylim()
        assert 0 < lo < 0.0021 / 4 and hi > 0.0067          # floor just below the smallest error
    finally:
        plt.close(fig)
    assert display_path(Path.cwd() / "scenes" / "x.yaml") == "scenes/x.yaml"
    assert not display_path("/somewhere/else/scenes/x.yaml").startswith("/")


def shadow_scene():
    """A ball over a wide floor under a shadowed sun (coarse texels at low map resolutions)."""
    return {
        "render": {"width": 96, "height": 72, "samples": 1},
        "camera": {"eye": [0, 3, 6], "target": [0, 0.3, 0], "fov": 40},
        "lights": {"ambient": 0.1, "directional": [{"direction": [-0.5, -1, -0.3],
                                                    "irradiance": 1.0,
                                                    "shadow": {"resolution": 2048}}]},
        "objects": [
            {"primitive": {"type": "plane", "size": 30, "divisions": 1},
             "material": {"shader": "blinn_phong", "color": 0.6, "ks": 0.0}},
            {"primitive": {"type": "uv_sphere", "radius": 0.8, "segments": 24, "rings": 12},
             "transform": {"translate": [0, 0.9, 0]},
             "material": {"shader": "blinn_phong", "color": [0.8, 0.3, 0.2]}}],
    }


def test_shadow_knobs_vs_exact_visibility(tmp_path):
    """The shadow knobs against the scene with exact ray-cast visibility: the reference has no
    error against itself, finer maps light fewer samples wrongly, no bias is acne."""
    doc = A.study(shadow_scene(), knobs=["shadow_resolution", "shadow_bias"], out_dir=tmp_path,
                  frames=1, cache_dir=tmp_path / "cache", heat_maps=False, rounds=2)
    assert doc["reference"]["measured"] is False and doc["exact_visibility"]["samples"] > 3000
    rows = {r["label"]: r for r in doc["rows"]}
    assert all(r["reference"] == "exact_visibility" for r in rows.values())
    exact = rows["shadows=exact"]
    assert exact["lit_wrong"] == 0.0 and exact["rmse"] == 0.0 and exact["time_ms"] > 0
    wrong = {k: rows[f"shadow_resolution={k}"]["lit_wrong"] for k in (256, 2048)}
    assert wrong[2048] < wrong[256], wrong
    assert rows["shadow_resolution=2048"]["rmse"] < rows["shadow_resolution=256"]["rmse"]
    assert rows["shadow_bias=0/0"]["lit_wrong"] > 10 * rows["shadow_bias=0.5/1"]["lit_wrong"]
    for r in rows.values():
        if r["knob"] != "shadows":            # 2 interleaved rounds of 1 frame each
            assert r["maps_reused_ms"] > 0 and r["shadow_maps_ms"] > 0 and len(r["times_ms"]) == 2
    md = (tmp_path / "accuracy.md").read_text()
    assert "lit/shadow wrong" in md and "exact ray cast (reference)" in md
    # the exact states are cached with the reference image
    again = A.study(shadow_scene(), knobs=["shadow_pcf"], out_dir=tmp_path / "b", frames=1,
                    cache_dir=tmp_path / "cache", heat_maps=False)
    assert again["exact_visibility"]["cache"]["hit"] is True
    r2 = {r["label"]: r for r in again["rows"]}
    assert r2["shadow_pcf=2"]["lit_wrong"] == rows["shadow_resolution=2048"]["lit_wrong"]


def test_area_light_soft_shadow_rows():
    """accuracy.area_shadow (in `raster accuracy --analytic`): one row per soft-shadow setting
    against the ray-cast Monte Carlo, with times; more maps, smaller error; the markdown table
    names them."""
    from accuracy.area_shadow import area_shadow_study, markdown
    st = area_shadow_study(24, 24, frames=1, fast=True)
    rows = {(r["knob"], r["setting"]): r for r in st["rows"]}
    assert set(rows) == {("maps", "1×1"), ("maps", "2×2"), ("maps", "4×4"), ("resolution", "256")}
    assert st["points"] > 100 and st["penumbra_points"] > 10 and st["mc_samples"][0] >= 1024
    e = [rows[("maps", m)]["diffuse_rel_rms"] for m in ("1×1", "2×2", "4×4")]
    assert e[2] < e[0] / 2 and e[2] < 0.25, e
    assert all(r["maps_rendered_ms"] > 0 and r["maps_reused_ms"] > 0 for r in st["rows"])
    md = "\n".join(markdown(st))
    assert "Area light soft shadow" in md and "| maps | 4×4 | 16 | 512 |" in md
