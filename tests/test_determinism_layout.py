"""Bitwise-identical shading wherever the buffers lie in memory.

LLVM vectorizes the shading loops and keeps a scalar version for when it cannot prove at run time
that the arrays do not overlap; the two must round identically (shade.FASTMATH is 'contract'
only: with approximate sqrt/reciprocal flags, cold-cache runs rendered scenes/lights.yaml an ulp
differently in 519 pixels from one renderer to the next). Here the same inputs go once in
separate arrays and once as neighbouring views of one allocation, and several renderers of one
scene are compared bit for bit.
"""
import numpy as np
import pytest

import rasterizer
from rasterizer.tiles import shade

F = np.float32


def _packed(*arrays):
    """Copies of the arrays as adjacent views into one flat allocation."""
    total = sum(a.size for a in arrays)
    flat = np.empty(total, np.float32)
    out, off = [], 0
    for a in arrays:
        v = flat[off:off + a.size].reshape(a.shape)
        v[...] = a
        out.append(v)
        off += a.size
    return out


@pytest.fixture(scope="module")
def batch():
    rng = np.random.default_rng(3)
    n = 5000
    pos = rng.normal(size=(3, n)).astype(F)
    nrm = rng.normal(size=(3, n)).astype(F)
    kd = rng.random((3, n), dtype=F)
    uv = (rng.random((2, n)) * 3 - 1).astype(F)
    return n, pos, nrm, kd, uv


def _blinn_phong(pos, nrm, kd, ks, m=None):
    n = pos.shape[1] if m is None else m
    lp = np.array([[3, 4, 5], [-4, 2, 1]], F)
    li = np.array([[30, 30, 30], [10, 20, 30]], F)
    rgb = np.zeros((3, pos.shape[1]), F)
    surf = shade.Surface(pos, nrm, np.zeros(pos.shape[1], np.int64), np.zeros((1, 3), F), kd)
    shade.shade_blinn_phong(n, surf, np.full(3, 0.05, F), ks, F(37.5),
                            np.full(3, 0.2, F), lp, li, np.array([0, 0, 8], F),
                            np.zeros((12, pos.shape[1]), F), rgb)
    return rgb[:, :n]


def test_blinn_phong_same_bits_for_separate_and_adjacent_buffers(batch):
    n, pos, nrm, kd, _ = batch
    for ks in (np.full(3, 0.7, F), None):
        a = _blinn_phong(pos, nrm, kd, ks)
        p, q, k = _packed(pos, nrm, kd)
        b = _blinn_phong(p, q, k, ks)
        assert np.array_equal(a.view(np.uint32), b.view(np.uint32))


def test_blinn_phong_same_bits_for_any_block_size(batch):
    """The tile loop shades blocks of up to TILE_BLOCK samples, so where a sample falls in the
    vectorized body or the scalar remainder changes with the block: its bits must not."""
    n, pos, nrm, kd, _ = batch
    ks = np.full(3, 0.7, F)
    whole = _blinn_phong(pos, nrm, kd, ks)
    for m in (1, 3, 17, 256, 1000):
        part = _blinn_phong(pos[:, :m].copy(), nrm[:, :m].copy(), kd[:, :m].copy(), ks)
        assert np.array_equal(part.view(np.uint32), whole[:, :m].view(np.uint32)), m


def test_texture_sampling_same_bits_for_separate_and_adjacent_buffers(batch):
    n, _, _, _, uv = batch
    rng = np.random.default_rng(4)
    tex = rng.random((37, 53, 3), dtype=F)
    data = np.ascontiguousarray(tex).ravel()
    levels = np.array([[0, 53, 37, 3]], np.int64)
    empty = np.zeros((4, 0), F)
    for filt in (shade.FILTER_NEAREST, shade.FILTER_BILINEAR):
        for wrap in (shade.WRAP_REPEAT, shade.WRAP_CLAMP, shade.WRAP_MIRROR):
            a = np.zeros((3, n), F)
            shade.sample_batch(data, levels, uv, empty, filt, wrap, a, None)
            uvp, d, b = _packed(uv, data, np.zeros((3, n), F))
            shade.sample_batch(d, levels, uvp, empty, filt, wrap, b, None)
            assert np.array_equal(a.view(np.uint32), b.view(np.uint32)), (filt, wrap)


@pytest.mark.parametrize("scene", ["lights.yaml", "normal_map.yaml", None])
def test_renderers_agree_bitwise(scene):
    """Two renderers of one scene (different buffer addresses) give the same bytes - in the
    process that compiles the kernels, too (the CI failure this guards against: scenes/lights
    differed by an ulp in 519 pixels between the first and a second renderer)."""
    from pathlib import Path
    src = None if scene is None else Path(__file__).resolve().parents[1] / "scenes" / scene
    sc = rasterizer.load_scene(src, overrides=["render.width=48", "render.height=32"])
    a = rasterizer.Renderer(sc).render().color
    junk = []
    for i in range(8):
        junk.append(np.empty(997 * (i + 1) + 13 * i, F))   # shift where the next buffers land
        b = rasterizer.Renderer(sc).render().color
        assert np.array_equal(a.view(np.uint32), b.view(np.uint32)), f"renderer {i + 2} differs"
