"""Image sizes: 1x1 at every sample count, 1xN / Nx1 / odd sizes against the reference, a
4096x4096 one-triangle render, and the memory guard (loader and renderer)."""
import dataclasses

import numpy as np
import pytest

import rasterizer
from rasterizer.core.errors import RenderError, SceneError

from ._harness import (ArrayCase, SceneCase, base_scene, params, run_array_case, run_scene_case,
                       soup, win)

ALL_AOVS = ("depth", "triangle_id", "normal", "position", "uv")


def one_by_one(spp):
    def check(frame, sc):
        assert frame.color.shape == (1, 1, 3)
        assert frame.depth.shape == (1, 1)
        assert frame.visibility.tri_id.shape == (1, 1, spp)
        assert frame.aovs["triangle_id"][0, 0] > 0
    return check


def whole_screen(frame, sc):
    W, H = sc.render.width, sc.render.height
    assert frame.stats["samples_covered"] == W * H
    assert frame.color.shape == (H, W, 3)


def _huge(W, H):
    return win([[-1e7, -1e7], [1e7, 0], [0, 1e7]], W, H)


ARRAY_CASES = [
    ArrayCase(f"image_{w}x{h}_vs_reference",
              f"{w}x{h} image, a triangle and a screen-covering one, tiles 8/64: = reference",
              np.concatenate([win([[0.2, 0.3], [w - 0.1, h * 0.4], [w * 0.3, h - 0.2]], w, h, z=-0.5),
                              _huge(w, h)]), soup(2),
              width=w, height=h, spp=4, tile_sizes=(8, 64), covered=w * h * 4)
    for w, h in ((1, 1), (1, 64), (64, 1), (7, 3), (33, 17))
]

SCENE_CASES = [
    SceneCase(f"render_1x1_{spp}spp", f"1x1 image at {spp} spp with every AOV: shapes right, finite",
              base_scene(render={"width": 1, "height": 1, "samples": spp}, objects=[
                  {"primitive": {"type": "plane", "size": 10}, "transform": {"rotate": [90, 0, 0]},
                   "material": "m"}]), aovs=ALL_AOVS,
              check=one_by_one(spp))
    for spp in (1, 4, 64)
] + [
    SceneCase("render_4096x4096_one_triangle",
              "4096x4096 at 1 spp, one screen-covering triangle: renders, all 2^24 samples covered",
              lambda t: {"render": {"width": 4096, "height": 4096},
                         "camera": {"eye": [0, 0, 1], "target": [0, 0, 0]},
                         "objects": [{"mesh": _big_triangle(t), "material": {"shader": "color"}}]},
              aovs=(), check=whole_screen, full_checks=False),
    SceneCase("memory_guard_16384x16384x64",
              "16384x16384 at 64 spp: SceneError naming render.samples and the 2**28 guard",
              base_scene(render={"width": 16384, "height": 16384, "samples": 64}),
              error=SceneError, message=("render.samples", "memory guard", "2**28")),
    SceneCase("memory_guard_8192x8192x64",
              "8192x8192 at 64 spp: SceneError (memory guard)",
              base_scene(render={"width": 8192, "height": 8192, "samples": 64}),
              error=SceneError, message=("memory guard", "8192*8192*64")),
    SceneCase("width_above_16384_rejected", "width 16385: SceneError naming the allowed range",
              base_scene(render={"width": 16385}), error=SceneError,
              message=("render.width", "1..16384", "16385")),
]

CASES = ARRAY_CASES + SCENE_CASES


def _big_triangle(tmp_path):
    p = tmp_path / "big.obj"
    p.write_text("v -1000 -1000 0\nv 1000 -1000 0\nv 0 1000 0\nf 1 2 3\n")
    return str(p)


@pytest.mark.parametrize("case", params(ARRAY_CASES))
def test_array_case(case):
    run_array_case(case)


@pytest.mark.parametrize("case", params(SCENE_CASES))
def test_scene_case(case, tmp_path):
    run_scene_case(case, tmp_path)


def test_memory_guard_boundary_in_loader():
    """width*height*samples == 2**28 is allowed, one sample count more is refused. (The resource
    budget would refuse 2**28 samples on most machines: its limit is raised here so that the
    sample guard itself is what is tested.)"""
    ok = rasterizer.load_scene(base_scene(render={"width": 16384, "height": 16384, "samples": 1,
                                                  "memory_limit": "1 TiB"}))
    assert ok.render.width * ok.render.height == 2 ** 28
    with pytest.raises(SceneError, match="memory guard"):
        rasterizer.load_scene(base_scene(render={"width": 16384, "height": 16384, "samples": 4}))


def test_memory_guard_in_renderer():
    """A scene changed after loading is refused by the Renderer with the loader's own check
    (the prepare stage runs Scene.check) before any buffer is allocated."""
    sc = rasterizer.load_scene(base_scene())
    sc.render = dataclasses.replace(sc.render, width=16384, height=16384, samples=64)
    with pytest.raises(SceneError, match="memory guard") as ei:
        rasterizer.Renderer(sc).render()
    assert ei.value.key == "render.samples" and "16384*16384*64" in str(ei.value)
