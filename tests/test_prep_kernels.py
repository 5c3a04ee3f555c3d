"""The preparation kernels (rasterizer.assets.prep_kernels) against their NumPy oracles, bit for bit: mip
chains of odd, even, tall, wide and single-texel images, also packed flat and with a procedural
texture's level 0 generated in place; every procedural texture that has a
kernel over sizes, scales (integer and not), colours, seeds and octaves; face normals including
degenerate faces; 8-bit images converted to float by table look-up against the arithmetic."""
import numpy as np
import pytest

from rasterizer.assets import prep_kernels as prepkernels
from rasterizer.assets import procedural, sampler
from rasterizer.core import transforms as geometry


@pytest.fixture(autouse=True)
def always_the_kernels(monkeypatch):
    """Small inputs normally go to the NumPy oracle; here every size runs the kernel."""
    monkeypatch.setattr(prepkernels, "MIN_WORK", dict.fromkeys(prepkernels.MIN_WORK, 0))


def _same(a, b):
    return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()


@pytest.mark.parametrize("shape", [(1, 1, 1), (1, 9, 3), (9, 1, 3), (5, 3, 3), (7, 9, 4),
                                   (64, 33, 1), (2, 7, 2), (37, 64, 3)])
def test_mip_chain_kernel_is_the_numpy_chain(shape):
    img = np.random.default_rng(sum(shape)).random(shape).astype(np.float32) * 4 - 1
    want, got = sampler.build_mips(img), prepkernels.build_mips(img)
    assert len(want) == len(got) == len(sampler.mip_sizes(shape[1], shape[0]))
    assert all(_same(a, b) for a, b in zip(want, got))


@pytest.mark.parametrize("shape", [(1, 1, 3), (1, 9, 3), (9, 1, 1), (7, 9, 4), (37, 64, 3)])
def test_the_packed_chain_is_the_oracle_chain_packed(shape):
    """packed_mips lays the levels out as the sampling kernels read them (pack_levels)."""
    img = np.random.default_rng(sum(shape) + 1).random(shape).astype(np.float32)
    want, got = sampler.pack_levels(sampler.build_mips(img)), prepkernels.packed_mips(img)
    assert _same(want[0], got[0]) and _same(want[1], got[1])


@pytest.mark.parametrize("kernels", [True, False])
@pytest.mark.parametrize("kind", sorted(set(prepkernels.FAST) | {"waves", "leaf"}))
def test_a_procedural_chain_is_its_image_mipped_and_packed(kind, kernels, monkeypatch):
    """The generator writes level 0 straight into the packed array (or, small or without a
    kernel, its NumPy image is copied there): the same bytes as the oracle image's chain."""
    if not kernels:
        monkeypatch.setattr(prepkernels, "MIN_WORK", dict.fromkeys(prepkernels.MIN_WORK, 1 << 40))
    params = {"size": [40, 23], "scale": 3}
    want = sampler.pack_levels(sampler.build_mips(procedural.PROCEDURAL[kind](**params)))
    got = prepkernels.packed_procedural(kind, params)
    assert _same(want[0], got[0]) and _same(want[1], got[1])


def test_mip_chain_kernel_takes_2d_and_uint8_images():
    img = np.random.default_rng(3).integers(0, 256, (13, 6), dtype=np.uint8)
    assert all(_same(a, b) for a, b in zip(sampler.build_mips(img), prepkernels.build_mips(img)))


CASES = [dict(size=1), dict(size=37), dict(size=[64, 19], scale=3), dict(size=[20, 45], scale=2.7),
         dict(size=48, scale=0.5)]


@pytest.mark.parametrize("kind", sorted(prepkernels.FAST))
@pytest.mark.parametrize("case", range(len(CASES)))
def test_procedural_kernels_are_the_numpy_generators(kind, case):
    kw = dict(CASES[case])
    if kind == "bricks_normal":
        kw["mortar"] = (0.08, 0.13, 0.3, 0.02, 0.5)[case]
    if kind in ("checker", "grid", "noise", "leaf"):
        kw["colors"] = [[0.2, 0.5, 0.9], [1.0, 0.0, 0.25]] if case % 2 else [0.3, 0.7]
    if kind == "grid":
        kw["line_width"] = (0.05, 0.2, 0.01, 0.5, 0.1)[case]
    if kind == "noise":
        kw.update(seed=case * 7, octaves=1 + case % 4)
    want = procedural.PROCEDURAL[kind](**kw)
    got = prepkernels.generate(kind, kw)
    assert _same(want, got), kind


def test_noise_height_kernel_is_the_numpy_one():
    for kw in (dict(size=[31, 17], scale=3, seed=5, octaves=5), dict(size=8, scale=1.5)):
        assert _same(procedural.noise_height(**kw), prepkernels.noise_height(**kw))


def test_small_inputs_take_the_numpy_oracle(monkeypatch):
    monkeypatch.setattr(prepkernels, "MIN_WORK", {"mips": 100, "texture": 100, "faces": 100})
    calls = []
    real = prepkernels.jit.call
    monkeypatch.setattr(prepkernels.jit, "call", lambda name, *a: calls.append(name) or real(name, *a))
    prepkernels.checker(size=9)
    prepkernels.build_mips(np.zeros((5, 5, 3), np.float32))
    assert calls == []
    prepkernels.checker(size=10)
    prepkernels.build_mips(np.zeros((6, 6, 3), np.float32))
    assert calls == ["prep_pick2", "prep_mip_chain"]      # the whole chain 6 -> 3 -> 1 in one call


def test_generators_without_a_kernel_run_numpy():
    assert _same(prepkernels.generate("waves", {"size": 16, "scale": 2, "axis": "v"}),
                 procedural.waves(size=16, scale=2, axis="v"))


def test_kernel_generators_refuse_what_the_oracles_refuse():
    with pytest.raises(ValueError, match="mortar"):
        prepkernels.bricks_normal(size=8, mortar=0)
    with pytest.raises(ValueError, match="texture size"):
        prepkernels.checker(size=0)


def test_face_normal_kernel_is_the_numpy_one():
    rng = np.random.default_rng(11)
    p = (rng.normal(size=(500, 3)) * [1, 1e3, 1e-3]).astype(np.float32)
    f = rng.integers(0, 500, (2000, 3)).astype(np.int32)
    f[:10, 1] = f[:10, 0]                       # degenerate: zero normals
    f[10:20, 2] = f[10:20, 1] = f[10:20, 0]
    want, got = geometry.face_normals_numpy(p, f), prepkernels.face_normals(p, f)
    assert _same(want, got)
    ln = np.linalg.norm(got.astype(np.float64), axis=1)
    assert not got[:20].any() and np.all((ln == 0) | (np.abs(ln - 1) < 1e-6))
    assert np.count_nonzero(ln) > 1900
    assert prepkernels.face_normals(p, f[:0]).shape == (0, 3)


@pytest.mark.parametrize("channels", [1, 2, 3, 4])
@pytest.mark.parametrize("srgb", [True, False])
def test_8bit_images_by_table_are_the_arithmetic(channels, srgb, monkeypatch):
    """Large 8-bit images are converted by looking each code up in _table8; the bytes are those
    of the per-value arithmetic (sRGB decode, /255, grey + alpha to RGBA) on every code."""
    from rasterizer.assets import images
    arr = np.random.default_rng(channels).integers(0, 256, (30, 300, channels), dtype=np.uint8)
    arr[0, :256] = np.arange(256, dtype=np.uint8)[:, None]            # every code in every channel
    monkeypatch.setattr(images, "_TABLE_TEXELS", 1)
    got = images._normalise_pixels(arr, srgb)
    monkeypatch.setattr(images, "_TABLE_TEXELS", 1 << 40)
    assert _same(got, images._normalise_pixels(arr, srgb))
