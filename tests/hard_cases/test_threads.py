"""Threads: whole renders (textures, MSAA, normal/bump maps, many lights) bitwise identical for 1
and 2 threads; thread counts above the core count; render.threads must not leak into the next
scene rendered in the same process (render-batch, warmup, notebooks)."""
from pathlib import Path

import numba
import numpy as np
import pytest
import yaml

import rasterizer

from ._harness import SceneCase, base_scene, params, run_scene_case

REPO = Path(__file__).resolve().parents[2]
AOVS = ("depth", "triangle_id", "normal", "position", "uv")


def shipped(name, width=48, height=32, samples=4):
    """A shipped scene (procedural textures only) as a dict, shrunk."""
    def make(tmp_path):
        d = yaml.safe_load((REPO / "scenes" / name).read_text())
        d.setdefault("render", {}).update(width=width, height=height, samples=samples)
        d["render"].pop("output", None)
        return d
    return make


def default_scene(tmp_path):
    d = yaml.safe_load((REPO / "rasterizer" / "data" / "default.yaml").read_text())
    d["render"].update(width=48, height=32, samples=4)
    return d


def restore_threads(fn):
    def wrapped(frame, sc):
        before = numba.get_num_threads()
        try:
            fn(frame, sc)
        finally:
            numba.set_num_threads(before)
    return wrapped


@restore_threads
def same_for_1_and_2_threads(frame, sc):
    R = rasterizer.Renderer(sc, aovs=tuple(frame.aovs))
    outs = []
    for n in (1, 2):
        f = R.render(threads=n, visibility=True)
        outs.append((f.color.copy(), {k: v.copy() for k, v in f.aovs.items()},
                     f.visibility.tri_id.copy(), f.stats["samples_covered"]))
    (c1, a1, t1, n1), (c2, a2, t2, n2) = outs
    assert n1 == n2 and np.array_equal(t1, t2)
    assert np.array_equal(c1.view(np.uint32), c2.view(np.uint32)), "colour depends on threads"
    for k in a1:
        assert np.array_equal(a1[k], a2[k]), f"AOV {k} depends on the thread count"


@restore_threads
def threads_clamped(frame, sc):
    assert 1 <= frame.stats["threads"] <= numba.config.NUMBA_NUM_THREADS


@restore_threads
def default_threads_after_threads_1(frame, sc):
    """A scene with render.threads: 1, then this one (threads: null = all cores)."""
    rasterizer.render(rasterizer.load_scene(base_scene(render={"threads": 1})))
    f = rasterizer.render(sc)
    assert f.stats["threads"] == numba.config.NUMBA_NUM_THREADS, \
        f"render.threads: null rendered with {f.stats['threads']} thread(s) after a threads: 1 scene"


CASES = [
    SceneCase("threads_1_vs_2_default_scene",
              "built-in default scene (textures, trilinear, 3 lights, 4 spp): colour and every AOV "
              "bitwise identical for 1 and 2 threads", default_scene, aovs=AOVS,
              check=same_for_1_and_2_threads),
    SceneCase("threads_1_vs_2_normal_map_scene",
              "scenes/normal_map.yaml shrunk: bitwise identical for 1 and 2 threads",
              shipped("normal_map.yaml"), aovs=AOVS, check=same_for_1_and_2_threads),
    SceneCase("threads_1_vs_2_bump_64spp",
              "scenes/bump.yaml at 64 spp: bitwise identical for 1 and 2 threads",
              shipped("bump.yaml", 24, 24, 64), aovs=AOVS, check=same_for_1_and_2_threads),
    SceneCase("threads_above_core_count",
              "render.threads: 64 on a smaller machine: clamped to the cores, renders",
              base_scene(render={"threads": 64}), check=threads_clamped),
    SceneCase("threads_do_not_leak_into_next_scene",
              "render.threads: 1 in one scene must not make the next (threads: null = all cores) "
              "render single-threaded", base_scene(), check=default_threads_after_threads_1),
]


@pytest.mark.parametrize("case", params(CASES))
def test_case(case, tmp_path):
    run_scene_case(case, tmp_path)
