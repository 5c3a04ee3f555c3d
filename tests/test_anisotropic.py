"""filter: anisotropic - the footprint-walk kernel (rasterizer.aniso) against its float64 NumPy
twin (sampler.footprint / sample_anisotropic), its hard cases, what it buys on a grazing
checkerboard, and that scenes without it never compile it."""
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

import rasterizer as rz
from rasterizer.assets.sampler import footprint, sample_reference
from rasterizer.assets.textures import Texture
from rasterizer.prepare.prepared import pack_texture
from rasterizer.tiles import aniso

F32 = np.float32
ROOT = Path(__file__).resolve().parent.parent
TOL = 1e-5


def _fast(tex, uv, duv):
    g = pack_texture(tex, True)
    uv = np.ascontiguousarray(uv, F32)
    out = np.full((3, uv.shape[1]), np.nan, F32)
    aniso.sample_batch(g.data, g.levels, uv, np.ascontiguousarray(duv, F32), g.wrap,
                       tex.max_anisotropy, out)
    return out.T.astype(np.float64)


def _ref(tex, uv, duv, filt="anisotropic"):
    d = [np.asarray(x, F32).astype(np.float64) for x in duv]
    r = sample_reference(tex.mips(), uv[0].astype(np.float64), uv[1].astype(np.float64), filt,
                         tex.wrap, duv=d, max_anisotropy=tex.max_anisotropy)
    return np.repeat(r, 3, axis=-1) if r.shape[-1] == 1 else r[..., :3]


def _duvs(rng, n):
    scale = rng.choice([0.0, 1e-6, 1e-3, 1e-2, 0.1, 1.0, 30.0], size=(1, n))
    d = rng.standard_normal((4, n)) * scale
    # grazing footprints: one screen axis much longer than the other
    k = n // 3
    d[0:2, :k] *= rng.uniform(10, 1e3, size=(1, k))
    # hard cases: zero, infinite, NaN and huge derivatives
    d[:, 0] = 0.0
    d[0, 1] = np.inf
    d[3, 2] = -np.inf
    d[1, 3] = np.nan
    d[2, 4] = 1e30
    d[:, 5] = [1e-30, 0, 0, 1e-30]
    d[:, 6] = [5.0, 0.0, 0.0, 0.0]          # Pmin = 0: max_anisotropy taps
    return d.astype(F32)


@pytest.mark.parametrize("shape", [(37, 64, 3), (1, 50, 1), (50, 1, 3), (1, 1, 4), (16, 16, 1)])
@pytest.mark.parametrize("wrap", ["repeat", "clamp", "mirror"])
def test_kernel_matches_float64_reference(shape, wrap):
    """Random uvs (also far outside [0, 1]) and footprints, including derivatives of 0, ±inf,
    NaN and 1e30, a 1×N and an N×1 texture and a 1×1 one: the float32 kernel equals the float64
    walk to 1e-5 (same tap count, level and positions; only the texel arithmetic rounds)."""
    rng = np.random.default_rng(hash((shape, wrap)) % 2**32)
    img = rng.random(shape).astype(F32)
    tex = Texture(img, filter="anisotropic", wrap=wrap, max_anisotropy=16)
    n = 1500
    uv = rng.uniform(-3, 4, (2, n)).astype(F32)
    duv = _duvs(rng, n)
    got, want = _fast(tex, uv, duv), _ref(tex, uv, duv)
    assert np.isfinite(got).all()
    assert np.abs(got - want).max() < TOL


def test_footprint_walk_matches_its_numpy_twin():
    """Taps, level and major axis per sample: kernel helper == sampler.footprint (float64)."""
    rng = np.random.default_rng(3)
    d = _duvs(rng, 400).astype(np.float64)
    n, lod, su, sv = footprint(d, 256, 64, 16)
    k = d.shape[1]
    got = np.zeros(k, np.int64), np.zeros(k), np.zeros(k), np.zeros(k)
    aniso.footprint_batch(d.astype(F32), 256, 64, 16, *got)
    assert (got[0] == n).all()
    for a, b in zip(got[1:], (lod, su, sv)):
        assert np.allclose(a, b, rtol=1e-12, atol=0)


def test_degenerate_derivatives_fall_back_to_one_level0_tap():
    """A zero or non-finite derivative gives one tap at level 0 (what trilinear does with it);
    a footprint with no width (Pmin = 0) gets max_anisotropy taps."""
    n, lod, su, sv = footprint([np.array([0.0, np.inf, np.nan, 0.1]), np.zeros(4),
                                np.zeros(4), np.zeros(4)], 64, 64, 8)
    assert n.tolist() == [1, 1, 1, 8]
    assert lod[:3].tolist() == [0, 0, 0] and su[:3].tolist() == [0, 0, 0]
    assert lod[3] == pytest.approx(np.log2(6.4 / 8))
    rng = np.random.default_rng(0)
    img = rng.random((32, 32, 3)).astype(F32)
    tex = Texture(img, filter="anisotropic", wrap="repeat")
    uv = rng.random((2, 50)).astype(F32)
    zero = np.zeros((4, 50), F32)
    inf = zero.copy()
    inf[0] = np.inf
    bil = sample_reference(img, uv[0], uv[1], "bilinear", "repeat")
    assert np.abs(_fast(tex, uv, zero) - bil).max() < TOL
    assert np.abs(_fast(tex, uv, inf) - bil).max() < TOL


def test_isotropic_footprint_is_trilinear():
    """A square footprint (ratio 1) is one tap at trilinear's own level: the same values."""
    rng = np.random.default_rng(1)
    img = rng.random((64, 64, 3)).astype(F32)
    tex = Texture(img, filter="anisotropic", wrap="mirror")
    uv = rng.uniform(-1, 2, (2, 200)).astype(F32)
    s = rng.uniform(1e-3, 0.2, 200).astype(F32)
    duv = np.stack([s, np.zeros_like(s), np.zeros_like(s), s])
    lod = np.log2(s.astype(np.float64) * 64)
    tri = sample_reference(tex.mips(), uv[0], uv[1], "trilinear", "mirror", lod)
    assert np.abs(_fast(tex, uv, duv) - tri).max() < TOL


def test_footprint_longer_than_the_texture_averages_its_periods():
    """A 1×64 texture (one row) and a footprint 3 texture widths long across u (repeat): the
    16 taps cover three whole periods, so the result is the row's mean, to 1%."""
    rng = np.random.default_rng(2)
    row = rng.random((1, 64, 1)).astype(F32)
    tex = Texture(row, filter="anisotropic", wrap="repeat")
    uv = np.stack([rng.random(40), np.full(40, 0.5)]).astype(F32)
    duv = np.zeros((4, 40), F32)
    duv[0] = 3.0
    duv[3] = 1e-3
    got = _fast(tex, uv, duv)[:, 0]
    assert np.abs(got - row.mean()).max() < 0.01
    assert np.abs(got - _ref(tex, uv, duv)[:, 0]).max() < TOL


def test_wrap_modes_at_the_footprints_ends():
    """Footprints that cross u = 0: repeat gives the same as one period further on, mirror is
    symmetric about u = 0, and clamp reads the edge column for a footprint left of the texture."""
    rng = np.random.default_rng(4)
    img = rng.random((8, 32, 3)).astype(F32)
    v = np.linspace(0.1, 0.9, 9)
    duv = np.zeros((4, 9), F32)
    duv[0] = 0.2                                  # 6.4 texels along u, none across
    rep = Texture(img, filter="anisotropic", wrap="repeat")
    a = _fast(rep, np.stack([np.full(9, 0.05), v]), duv)
    b = _fast(rep, np.stack([np.full(9, 1.05), v]), duv)
    assert np.abs(a - b).max() < 1e-5
    mir = Texture(img, filter="anisotropic", wrap="mirror")
    a = _fast(mir, np.stack([np.full(9, 0.03), v]), duv)
    b = _fast(mir, np.stack([np.full(9, -0.03), v]), duv)
    assert np.abs(a - b).max() < 1e-5
    cl = Texture(img, filter="anisotropic", wrap="clamp")
    got = _fast(cl, np.stack([np.full(9, -0.5), v]), duv)
    edge = sample_reference(cl.mips(), np.zeros(9), v, "trilinear", "clamp",
                            np.log2(6.4 / 16) * np.ones(9))
    assert np.abs(got - edge).max() < 1e-5


def _checker(filt, spp=1):
    from accuracy.analytic import _checker_scene
    return _checker_scene(filt, spp, 48, 32, 256, 16)


def test_grazing_checkerboard_is_closer_to_the_analytic_integral_than_trilinear():
    """The analytic grazing checkerboard (accuracy.analytic): at 1 spp anisotropic has a lower
    RMSE than trilinear (which blurs the distance to grey), and the render matches the float64
    oracle (render.precision: float64) sample for sample."""
    from accuracy.analytic import checker_filter_study
    r = checker_filter_study(width=48, height=32, supersample=8, tex_size=1024, scale=64,
                             filters=("trilinear", "anisotropic"), spps=(1,))
    assert r["rmse"]["anisotropic"][0] < 0.8 * r["rmse"]["trilinear"][0]
    sc = rz.load_scene(_checker("anisotropic"))
    a = rz.render(sc).color
    sc.render.precision = "float64"
    b = rz.render(sc).color
    assert np.abs(a - b).max() < 1e-4


def test_max_anisotropy_key_and_bad_values(tmp_path):
    """max_anisotropy loads, saves and round-trips; out of range is one clean scene error."""
    sc = _checker("anisotropic")
    sc["textures"]["checks"]["max_anisotropy"] = 4
    scene = rz.load_scene(sc)
    assert scene.textures["checks"].max_anisotropy == 4
    assert scene.objects[0].material.texture.max_anisotropy == 4
    from cli.main import cli
    sc["textures"]["checks"]["max_anisotropy"] = 0
    p = tmp_path / "bad.yaml"
    p.write_text(json.dumps(sc))
    res = CliRunner().invoke(cli, ["render", str(p), "-o", str(tmp_path / "o.png")])
    assert res.exit_code == 2
    assert "textures.checks.max_anisotropy" in res.stderr and "1..64" in res.stderr
    assert not (tmp_path / "o.png").exists()
    with pytest.raises(rz.SceneError, match="max_anisotropy"):
        Texture(np.zeros((2, 2, 3), F32), filter="anisotropic", max_anisotropy=65)


_PROBE = r"""
import json, sys
import rasterizer
from rasterizer.tiles import aniso
scene = rasterizer.load_scene(json.loads(sys.argv[1]))
frame = rasterizer.render(scene)
print(json.dumps({"kernels": frame.stats["kernels"], "stages": frame.stats["effects"]["stages"],
                  "sigs": len(aniso.sample_aniso_block.signatures)}))
"""


@pytest.mark.parametrize("filt", ["trilinear", "anisotropic"])
def test_compiled_only_when_used(filt):
    """In a fresh interpreter: a trilinear scene never compiles or loads the anisotropic stage;
    an anisotropic one does, and says so in its stages."""
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    out = subprocess.run([sys.executable, "-c", _PROBE, json.dumps(_checker(filt))],
                         capture_output=True, text=True, env=env, timeout=300, cwd=ROOT)
    assert out.returncode == 0, out.stderr[-2000:]
    r = json.loads(out.stdout.strip().splitlines()[-1])
    used = any(k.startswith("aniso.") for k in r["kernels"])
    assert used == (filt == "anisotropic")
    assert r["sigs"] == (1 if filt == "anisotropic" else 0)
    assert (f"texture[{filt},mipmaps]" in r["stages"])
