"""Simulate only the effects a scene calls for: the effect set drives which stages and kernels run.

The specialisation checks run in a fresh interpreter, where the dispatchers' compiled signatures
show exactly which kernel variants a render needed.
"""
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import rasterizer
from rasterizer.prepare import effects

ROOT = Path(__file__).resolve().parent.parent

_PROBE = r"""
import json, sys
import rasterizer
from rasterizer.tiles import shade, shade_step as tile_shade, loop as tiles
scene = rasterizer.load_scene(json.loads(sys.argv[1]))
frame = rasterizer.render(scene)
sigs = {name: [[str(t) for t in s] for s in getattr(mod, name).signatures]
        for mod, names in ((shade, ["shade_normal", "shade_blinn_phong", "apply_normal_map",
                                    "apply_bump", "sample_block"]),
                           (tile_shade, ["interpolate_rows", "shade_depth"]),
                           (tiles, ["encode_tile", "tiles_worker"]))
        for name in names}
print(json.dumps({"sigs": sigs, "modules": sorted(m for m in sys.modules if m.startswith("rasterizer")),
                  "stages": frame.stats["effects"]["stages"], "kernels": frame.stats["kernels"],
                  "stats": {k: v for k, v in frame.stats.items() if k.startswith("samples_")}}))
"""


def _probe(scene: dict) -> dict:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    out = subprocess.run([sys.executable, "-c", _PROBE, json.dumps(scene)], capture_output=True,
                         text=True, env=env, timeout=300, cwd=ROOT)
    assert out.returncode == 0, out.stderr[-2000:]
    return json.loads(out.stdout.strip().splitlines()[-1])


def _scene(material, samples=1, lights=None):
    return {"render": {"width": 48, "height": 32, "samples": samples},
            "camera": {"eye": [0, 0, 4]},
            "lights": lights or {"ambient": 0.1, "points": [{"position": [2, 2, 4], "intensity": 20}]},
            "objects": [{"primitive": {"type": "uv_sphere", "segments": 16, "rings": 8},
                         "material": material}]}


def test_normal_shader_compiles_no_texture_tangent_or_tessellation_code():
    """The tile loop's stages are compiled (or loaded) only when a material uses them: a
    normal-shaded frame never touches the sampler, the lighting or the surface-detail code, and
    the big optional outputs (visibility buffer, 8-bit image, float coverage, phase profile) are
    None in the tile loop's signature, so their code is absent."""
    r = _probe(_scene({"shader": "normal"}))
    sigs = r["sigs"]
    assert sigs["shade_normal"], "the normal shader must have run"
    assert sigs["interpolate_rows"], "normals are interpolated"
    for k in ("shade_blinn_phong", "apply_normal_map", "apply_bump", "sample_block", "shade_depth",
              "encode_tile"):
        assert sigs[k] == [], f"{k} was compiled for a normal-shaded scene"
    (worker,) = sigs["tiles_worker"]
    from rasterizer.core.stages import NONE, named_of
    from rasterizer.tiles.loop import Options
    # the tile loop's optional inputs (fverts, vis, prof, oit): all none
    assert worker[-1] == str(named_of(Options, NONE, NONE, NONE, NONE))
    assert r["stats"]["samples_shaded"] > 0 and r["stats"]["samples_textured"] == 0
    assert r["stats"]["samples_lit"] == 0
    assert "rasterizer.prepare.tangents" not in r["modules"]
    assert "rasterizer.prepare.tessellate" not in r["modules"]
    assert not any("texture" in s or "tangent" in s or "resolve" in s for s in r["stages"])


def test_untextured_blinn_phong_has_no_texture_code_and_specular_is_a_variant():
    r = _probe(_scene({"shader": "blinn_phong", "color": [0.8, 0.3, 0.2]}))
    (args,) = r["sigs"]["shade_blinn_phong"]
    assert args[3] != "none"                    # ks given: the specular variant
    assert r["sigs"]["sample_block"] == []
    assert r["stats"]["samples_lit"] == r["stats"]["samples_shaded"] > 0
    assert r["stats"]["samples_textured"] == 0
    # ks = 0: the diffuse-only variant (ks None), the specular term compiled out
    r = _probe(_scene({"shader": "blinn_phong", "color": [0.8, 0.3, 0.2], "ks": 0}))
    (args,) = r["sigs"]["shade_blinn_phong"]
    assert args[3] == "none"


def test_textured_scene_compiles_the_sampler_it_uses():
    r = _probe(_scene({"shader": "blinn_phong",
                       "color": {"type": "checker", "size": 16, "filter": "bilinear"}}))
    (args,) = r["sigs"]["sample_block"]
    assert args[0] == "array(float32, 1d, C)" and args[1] == "none"   # float texels, no table
    assert r["stats"]["samples_textured"] == r["stats"]["samples_shaded"] > 0


def test_stages_follow_the_effect_set():
    base = rasterizer.load_scene(_scene({"shader": "blinn_phong"}))
    aa = rasterizer.load_scene(_scene({"shader": "blinn_phong"}, samples=4))
    tex = rasterizer.load_scene(_scene({"shader": "blinn_phong",
                                        "color": {"type": "checker", "size": 16, "filter": "trilinear"}}))
    f_base = rasterizer.render(base)
    f_aa = rasterizer.render(aa)
    f_tex = rasterizer.render(tex)
    assert "resolve" not in f_base.stats["stages_run"] and "resolve" in f_aa.stats["stages_run"]
    assert "texture" in f_tex.stats["stages_run"] and "texture" not in f_base.stats["stages_run"]
    assert not any(s.startswith("texture") for s in f_base.stats["effects"]["stages"])
    assert any(s.startswith("texture[") and "mipmaps" in s for s in f_tex.stats["effects"]["stages"])
    assert f_base.stats["clip_pass_ran"] is False and "clip" not in f_base.stats["stages_run"]
    # specular off (ks = 0) removes the specular term from the variant: ks is passed as None
    nospec = rasterizer.load_scene(_scene({"shader": "blinn_phong", "ks": 0}))
    eff = effects.derive(nospec)
    assert eff.materials[0].specular is False
    assert effects.derive(base).materials[0].specular is True


def test_no_lights_no_specular_and_lights_counted():
    dark = rasterizer.load_scene(_scene({"shader": "blinn_phong"}, lights={"ambient": 1.0}))
    eff = effects.derive(dark)
    assert eff.lights == 0 and eff.materials[0].specular is False
    two = rasterizer.load_scene(_scene({"shader": "blinn_phong"}, lights={
        "points": [{"position": [1, 1, 1]}, {"position": [-1, 1, 1]}]}))
    assert effects.derive(two).lights == 2


def test_clip_pass_runs_only_when_a_triangle_crosses_the_near_plane():
    s = _scene({"shader": "normal"})
    s["camera"] = {"eye": [0, 0, 0.5], "near": 0.1}       # inside the unit sphere: crosses near
    frame = rasterizer.render(rasterizer.load_scene(s))
    assert frame.stats["clip_pass_ran"] is True and frame.stats["triangles_clipped"] > 0
    assert "clip" in frame.stats["stages_run"]


@pytest.mark.parametrize("aov", ["depth", "normal", "triangle_id"])
def test_aov_buffers_only_when_requested(aov):
    scene = rasterizer.load_scene(_scene({"shader": "normal"}))
    plain = rasterizer.render(scene)
    assert plain.aovs == {} and "aov" not in plain.stats["stages_run"]
    frame = rasterizer.render(scene, aovs=(aov,))
    assert set(frame.aovs) == {aov} and "aov" in frame.stats["stages_run"]


def test_per_pixel_shading_rate_matches_supersampling_where_it_must():
    """render.shading: pixel (MSAA) shades once per pixel and triangle; with flat colours the
    image equals per-sample shading exactly, and with lighting it stays close while shading far
    fewer samples."""
    flat = _scene({"shader": "color", "color": [0.2, 0.6, 0.9]}, samples=4)
    lit = _scene({"shader": "blinn_phong", "color": [0.8, 0.3, 0.2]}, samples=4)
    for sc, exact in ((flat, True), (lit, False)):
        a = rasterizer.render(rasterizer.load_scene(sc))
        sc = dict(sc, render=dict(sc["render"], shading="pixel"))
        b = rasterizer.render(rasterizer.load_scene(sc))
        assert b.stats["samples_shaded"] < a.stats["samples_shaded"] / 2
        assert any("shaded per pixel" in s for s in b.stats["effects"]["stages"])
        if exact:
            assert np.array_equal(a.color, b.color)
        else:
            assert np.sqrt(((a.color - b.color) ** 2).mean()) < 0.01


def test_per_pixel_shading_keeps_exact_aovs():
    """With render.shading: pixel the raster pass skips barycentrics (filled only for shaded
    samples); the AOVs, taken at each pixel's nearest sample, must still equal the per-sample
    mode's bit for bit."""
    base = _scene({"shader": "blinn_phong", "color": {"type": "checker", "size": 16}}, samples=4)
    aovs = ("normal", "uv", "position", "depth", "triangle_id")
    a = rasterizer.render(rasterizer.load_scene(base), aovs=aovs)
    b = rasterizer.render(rasterizer.load_scene(dict(base, render=dict(base["render"],
                                                                         shading="pixel"))),
                          aovs=aovs)
    for k in aovs:
        assert np.array_equal(a.aovs[k], b.aovs[k]), k
