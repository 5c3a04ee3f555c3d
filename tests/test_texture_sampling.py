"""The fast Numba sampler (rasterizer.tiles.shade.sample_batch) against the NumPy oracle
(rasterizer.assets.textures.sample_reference), and the analytic uv derivatives that drive mip selection.

Textures are flattened into (data, levels) exactly as the renderer does (prepare.pack_texture).
The same float32 uv values go to both samplers (the oracle promotes them to float64).
"""
import math

import numpy as np
import pytest

from rasterizer.core import transforms
from rasterizer.tiles import interpolate, shade
from rasterizer.assets import meshes
from rasterizer.frame import pipeline
from rasterizer.prepare.prepared import pack_texture
from rasterizer.core.sample_patterns import sample_offsets
from rasterizer.scene import model_matrix
from rasterizer.assets.textures import Texture, build_mips, sample_reference

TOL = 1e-5
F32 = np.float32
WRAPS = ("repeat", "clamp", "mirror")


def _tex(img, filt, wrap):
    return Texture(np.ascontiguousarray(img, dtype=F32), name="t", filter=filt, wrap=wrap)


def _fast(tex, uv, duv=None):
    g = pack_texture(tex, mipmaps=tex.filter == "trilinear")
    uv = np.ascontiguousarray(uv, dtype=F32)
    out = np.full((3, uv.shape[1]), np.nan, F32)
    d = None if duv is None else np.ascontiguousarray(duv, dtype=F32)
    shade.sample_batch(g.data, g.levels, uv, d, g.filter, g.wrap, out)
    return out.T.astype(np.float64)


def _ref(tex, uv, lod=None):
    src = tex.mips() if tex.filter == "trilinear" else tex.image()
    r = sample_reference(src, uv[0].astype(np.float64), uv[1].astype(np.float64), tex.filter, tex.wrap,
                         lod)
    return np.repeat(r, 3, axis=-1) if r.shape[-1] == 1 else r[..., :3]


def _special_uvs():
    f = np.finfo(F32)
    s = [0.0, -0.0, 1.0, -1.0, 0.5, 2.0, -2.0, 3.0, 1.5, -0.5, 0.25, 0.75,
         float(np.nextafter(F32(1), F32(0))), float(np.nextafter(F32(0), F32(1))),
         float(np.nextafter(F32(1), F32(2))), float(np.nextafter(F32(-1), F32(0))),
         1e30, -1e30, 1e7 + 0.25, -1e7 - 0.25, 8388607.5, float(f.max), float(-f.max),
         float("nan"), float("inf"), float("-inf")]
    a = np.array(s, dtype=F32)
    u, v = np.meshgrid(a, a)
    return np.stack([u.ravel(), v.ravel()])


def _random_uvs(rng, n=3000):
    uv = rng.uniform(-3.0, 3.0, size=(2, n))
    uv[:, : n // 3] = rng.uniform(0.0, 1.0, size=(2, n // 3))
    uv[:, n // 3: n // 2] = rng.uniform(-1e5, 1e5, size=(2, n // 2 - n // 3))
    return uv.astype(F32)


def _images(rng):
    return {
        "7x5_rgb": rng.random((5, 7, 3)),
        "7x5_grey": rng.random((5, 7, 1)),
        "1x1_rgb": rng.random((1, 1, 3)),
        "1x1_grey": rng.random((1, 1, 1)),
        "3x8_rgb": rng.random((8, 3, 3)),
    }


IMAGES = ["7x5_rgb", "7x5_grey", "1x1_rgb", "1x1_grey", "3x8_rgb"]


# ----------------------------------------------------------------------------- nearest / bilinear

@pytest.mark.parametrize("img", IMAGES)
@pytest.mark.parametrize("wrap", WRAPS)
@pytest.mark.parametrize("filt", ["nearest", "bilinear"])
def test_fast_matches_reference(filt, wrap, img):
    rng = np.random.default_rng(12345)
    tex = _tex(_images(rng)[img], filt, wrap)
    uv = np.concatenate([_random_uvs(rng), _special_uvs()], axis=1)
    got = _fast(tex, uv)
    want = _ref(tex, uv)
    assert np.isfinite(got).all()
    bad = ~np.isclose(got, want, atol=TOL, rtol=0).all(-1)
    assert not bad.any(), (f"{bad.sum()} mismatches, first uv {uv[:, bad][:, :5].T.tolist()}: "
                           f"got {got[bad][:5].tolist()} want {want[bad][:5].tolist()}")


@pytest.mark.parametrize("wrap", WRAPS)
def test_grey_replicates_to_rgb(wrap):
    rng = np.random.default_rng(1)
    grey = rng.random((5, 7, 1))
    uv = _random_uvs(rng, 500)
    for filt in ("nearest", "bilinear"):
        got = _fast(_tex(grey, filt, wrap), uv)
        np.testing.assert_array_equal(got[:, 0], got[:, 1])
        np.testing.assert_array_equal(got[:, 0], got[:, 2])
        rgb = _fast(_tex(np.repeat(grey, 3, axis=2), filt, wrap), uv)
        np.testing.assert_array_equal(got, rgb)


def test_one_by_one_is_constant():
    c = np.array([[[0.25, 0.5, 0.75]]])
    rng = np.random.default_rng(2)
    uv = np.concatenate([_random_uvs(rng, 300), _special_uvs()], axis=1)
    for filt in ("nearest", "bilinear", "trilinear"):
        for wrap in WRAPS:
            duv = rng.uniform(-1, 1, (4, uv.shape[1])) if filt == "trilinear" else None
            got = _fast(_tex(c, filt, wrap), uv, duv)
            np.testing.assert_allclose(got, np.broadcast_to(c[0, 0], got.shape), atol=1e-7)


def test_tiny_negative_uv_repeat_nearest():
    """u = −1e-9 wraps to 0.999999999 under repeat: the last column (the oracle's answer).
    In float32, u − floor(u) rounds to exactly 1.0 for |u| < 2^-25; the index wrap must still give
    the last texel, not the first (float32 precision at the wrap seam).  (u = −1e-30 rounds to 1.0
    in float64 too, so there both agree on column 0.)  Bug found by this test: the fast sampler
    reduced coordinates in float32; it now reduces them in float64."""
    img = np.arange(7 * 5 * 3, dtype=np.float64).reshape(5, 7, 3) / 105.0
    tex = _tex(img, "nearest", "repeat")
    uv = np.array([[-1e-9, 0.5, -1e-30], [0.5, -1e-9, 0.5]], F32)
    want = _ref(tex, uv)
    got = _fast(tex, uv)
    np.testing.assert_allclose(got, want, atol=TOL)


# ----------------------------------------------------------------------------- trilinear

def _lod_numpy(duv, w, h):
    """The rule in rasterizer.tiles.shade._lod:
    rho² = max((du/dx·W)² + (dv/dx·H)², (du/dy·W)² + (dv/dy·H)²),
    lod = ½·log2(rho²), and 0 when rho² is not > 0 or is inf/NaN (the sampler then reads level 0)."""
    d = np.asarray(duv, np.float64)
    ax, ay, bx, by = d[0] * w, d[1] * h, d[2] * w, d[3] * h
    rho2 = np.maximum(ax * ax + ay * ay, bx * bx + by * by)
    ok = np.isfinite(rho2) & (rho2 > 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(ok, 0.5 * np.log2(np.where(ok, rho2, 1.0)), 0.0)


@pytest.mark.parametrize("size", [(13, 7), (16, 16), (1, 9)])
@pytest.mark.parametrize("wrap", WRAPS)
def test_trilinear_matches_reference_random_lod(wrap, size):
    rng = np.random.default_rng(7)
    w, h = size
    tex = _tex(rng.random((h, w, 3)), "trilinear", wrap)
    uv = np.concatenate([_random_uvs(rng, 2000), _special_uvs()], axis=1)
    n = uv.shape[1]
    # footprints from 1/64 texel to 64 level-0 texels, random directions, both axes
    scale = np.exp2(rng.uniform(-6, 8, size=(1, n))) / max(w, h)
    duv = (rng.normal(size=(4, n)) * scale).astype(F32)
    duv[:, :20] = 0.0                            # lod 0 (magnification limit)
    duv[:, 20:25] = np.nan
    duv[:, 25:30] = np.inf
    duv[:, 30:35] = 1e30                         # rho² overflows float32 -> inf -> lod 0
    lod = _lod_numpy(duv, w, h)
    # float32 rho² overflow (|d·W| > ~1.8e19) counts as inf in the kernel
    big = (np.abs(duv.astype(np.float64)) * max(w, h) > 1.8e19).any(0)
    lod[big] = 0.0
    got = _fast(tex, uv, duv)
    want = _ref(tex, uv, lod)
    assert np.isfinite(got).all()
    np.testing.assert_allclose(got, want, atol=TOL)


@pytest.mark.parametrize("wrap", WRAPS)
def test_trilinear_exact_integer_and_half_lods(wrap):
    """duv = (2^k / W, 0, 0, 0) gives lod = k exactly: the result is bilinear on mip level k alone
    (clamped to the last level); k + ½ is the mean of levels k and k + 1."""
    rng = np.random.default_rng(3)
    w, h = 16, 8
    img = rng.random((h, w, 3))
    mips = build_mips(img)
    tex = _tex(img, "trilinear", wrap)
    n = 400
    uv = _random_uvs(rng, n)
    for k in (0.0, 0.5, 1.0, 1.5, 2.0, 3.0, 3.5, 4.0, 6.0):
        duv = np.zeros((4, n), F32)
        duv[0] = 2.0 ** k / w
        duv[3] = 2.0 ** (k - 1) / h              # shorter axis: ignored (isotropic, max)
        got = _fast(tex, uv, duv)
        kc = min(k, len(mips) - 1)
        lo, hi = int(math.floor(kc)), min(int(math.floor(kc)) + 1, len(mips) - 1)
        t = kc - lo
        a = sample_reference(mips[lo], uv[0], uv[1], "bilinear", wrap)
        b = sample_reference(mips[hi], uv[0], uv[1], "bilinear", wrap)
        np.testing.assert_allclose(got, (1 - t) * a + t * b, atol=TOL, err_msg=f"lod {k}")
        np.testing.assert_allclose(got, _ref(tex, uv, kc), atol=TOL)


def test_no_duv_means_level_zero():
    rng = np.random.default_rng(4)
    img = rng.random((7, 13, 3))
    uv = _random_uvs(rng, 500)
    tri = _fast(_tex(img, "trilinear", "repeat"), uv, None)
    bil = _fast(_tex(img, "bilinear", "repeat"), uv, None)
    np.testing.assert_allclose(tri, bil, atol=1e-7)


# ----------------------------------------------------------------------------- uv derivatives

def _tilted_plane(W, H, tilt=35.0):
    """Clip-space vertices, faces and uvs of a plane (size 6, divisions 2; XZ plane facing +Y,
    turned `tilt` degrees about X so its normal is 90° − tilt away from the view axis) seen by a
    perspective camera: a strongly non-affine uv(x, y) over the image."""
    m = meshes.plane(size=6, divisions=2)
    model = model_matrix((0, -0.3, 0), (tilt, 10.0, 0), 1.0)
    world = transforms.transform_points(model, m.positions)
    view = transforms.look_at((0.4, 0.2, 4.0), (0, 0, 0), (0, 1, 0))
    proj = transforms.perspective(50.0, W / H, 0.1, 50.0)
    clip = transforms.to_clip(proj @ view, world)
    return clip, m.faces, m.uvs


def test_uv_derivatives_match_finite_differences():
    W, H = 64, 48
    clip, faces, uvs = _tilted_plane(W, H)
    vis = pipeline.visibility(clip, faces, W, H, 1, "none", "perspective")
    tri = np.ascontiguousarray(vis.tri_id.reshape(-1))
    b0 = vis.b0.reshape(-1).astype(np.float64)
    b1 = vis.b1.reshape(-1).astype(np.float64)
    cov = tri > 0
    assert cov.mean() > 0.5
    f = np.where(cov, tri - 1, 0)
    U = uvs.astype(np.float64)[faces[f]]                                  # (n, 3, 2)
    uv = (b0[:, None] * U[:, 0] + b1[:, None] * U[:, 1]
          + (1 - b0 - b1)[:, None] * U[:, 2]).reshape(H, W, 2)
    idx = np.flatnonzero(cov).astype(np.int64)
    out = np.zeros((4, idx.size), F32)
    interpolate.uv_derivatives(idx, tri, faces, clip, uvs, sample_offsets(1), W, H, out)
    d = np.zeros((H * W, 4))
    d[idx] = out.T
    d = d.reshape(H, W, 4)
    c = cov.reshape(H, W)
    # central differences where both neighbours are covered (uv is one smooth function over the
    # whole plane: the parametrisation is affine in world space, so triangle seams do not matter)
    inner = c[1:-1, 1:-1] & c[1:-1, 2:] & c[1:-1, :-2] & c[2:, 1:-1] & c[:-2, 1:-1]
    ddx = (uv[1:-1, 2:] - uv[1:-1, :-2]) / 2                               # per pixel to the right
    ddy = (uv[2:, 1:-1] - uv[:-2, 1:-1]) / 2                               # per pixel down
    fd = np.concatenate([ddx, ddy], axis=-1)[inner]
    an = d[1:-1, 1:-1][inner]
    assert inner.sum() > 1000
    scale = np.abs(fd).max()
    err = np.abs(an - fd).max()
    # measured: max |analytic − FD| = 5.7e-5 with max |FD| = 0.045 (1.3e-3 relative): the O(h²)
    # truncation of a one-pixel central difference under strong perspective (see the fine-step check)
    assert err <= 4e-3 * scale, (err, scale)
    # the mapping really is projective: derivatives vary by > 2x across the image
    du = np.hypot(an[:, 0], an[:, 2])
    assert du.max() > 2 * du.min()
    # and the derivative-based lod matches one computed from the finite differences
    lod_a = _lod_numpy(an.T, 256, 256)
    lod_f = _lod_numpy(fd.T, 256, 256)
    assert np.abs(lod_a - lod_f).max() < 0.01            # measured 1.8e-3

    # fine-step central differences (h = 1e-3 px) of the SPEC rule-7 perspective-correct uv,
    # in float64 at each covered pixel centre, inside that pixel's own triangle
    x = idx % W + 0.5
    y = idx // W + 0.5
    fi = tri[idx] - 1

    def uv_at(sx, sy):
        px, py = 2 * sx / W - 1, 1 - 2 * sy / H
        C = clip.astype(np.float64)[faces[fi]]                            # (n, 3, 4)
        u = C[:, :, 0] - px[:, None] * C[:, :, 3]
        v = C[:, :, 1] - py[:, None] * C[:, :, 3]
        a = np.stack([u[:, 1] * v[:, 2] - v[:, 1] * u[:, 2], u[:, 2] * v[:, 0] - v[:, 2] * u[:, 0],
                      u[:, 0] * v[:, 1] - v[:, 0] * u[:, 1]], axis=1)
        b = a / a.sum(1, keepdims=True)
        return (b[:, :, None] * uvs.astype(np.float64)[faces[fi]]).sum(1)

    h = 1e-3
    fine = np.concatenate([(uv_at(x + h, y) - uv_at(x - h, y)) / (2 * h),
                           (uv_at(x, y + h) - uv_at(x, y - h)) / (2 * h)], axis=1)
    # measured: 1.9e-9 absolute (max |d| = 0.049): the analytic derivatives are exact to float32
    np.testing.assert_allclose(out.T, fine, atol=1e-6 * np.abs(fine).max())


# ----------------------------------------------------------------------------- through the renderer

def _plane_render(filt, wrap, shader, W=32, H=32, size=8.0, tex_size=64):
    """A camera-facing quad (z = 0, eye (0, 0, 5), fov 45) with a procedural noise texture; returns
    the frame, the texture object and the float64 uv of each pixel centre (uv = 0.5 + (x, y)/size)."""
    import rasterizer
    sc = rasterizer.load_scene({
        "render": {"width": W, "height": H, "color_space": "linear"},
        "camera": {"eye": [0, 0, 5], "target": [0, 0, 0], "fov": 45},
        # blinn_phong: ka·Ia does not involve kd, so kd is seen through one light at the eye
        "lights": {"ambient": 0.0, "points": [{"position": [0, 0, 5], "intensity": 25.0}]},
        "textures": {"t": {"type": "noise", "size": tex_size, "scale": 4, "seed": 3,
                           "colors": [[0.1, 0.9, 0.3], [0.8, 0.2, 1.0]], "filter": filt, "wrap": wrap}},
        "objects": [{"primitive": {"type": "plane", "size": size}, "transform": {"rotate": [90, 0, 0]},
                     "material": {"shader": shader, "color": "t", "ka": 0.0, "ks": 0}}],
    })
    # replace the primitive by a quad large enough to fill the view whose uv = 0.5 + (x, y)/size
    # (so uv leaves [0, 1] when size is small: wrapping is exercised)
    q = np.array([[-6.0, -6.0, 0.0], [6.0, -6.0, 0.0], [6.0, 6.0, 0.0], [-6.0, 6.0, 0.0]])
    obj = sc.objects[0]
    obj.mesh = meshes.Mesh(q, np.array([[0, 1, 2], [0, 2, 3]]), np.tile([0.0, 0.0, 1.0], (4, 1)),
                           0.5 + q[:, :2] / size, None, "quad")
    obj.model = np.eye(4)
    f = rasterizer.render(sc)
    t = math.tan(math.radians(45) / 2)
    xs = ((np.arange(W) + 0.5) / W * 2 - 1) * t * W / H * 5
    ys = (1 - (np.arange(H) + 0.5) / H * 2) * t * 5
    u = np.broadcast_to(0.5 + xs[None, :] / size, (H, W))
    v = np.broadcast_to(0.5 + ys[:, None] / size, (H, W))
    # the light's irradiance factor (I/r²)·(n·l) at each pixel's point, 1 for the unlit shader
    x, y = np.meshgrid(xs, ys)
    r2 = x * x + y * y + 25.0
    E = (25.0 / r2 * 5.0 / np.sqrt(r2))[..., None] if shader == "blinn_phong" else 1.0
    return f, sc.textures["t"], u, v, 2 * t * 5 / H / size, E      # k: uv units per pixel


@pytest.mark.parametrize("shader", ["color", "blinn_phong"])
@pytest.mark.parametrize("filt", ["nearest", "bilinear"])
def test_textured_plane_render_matches_reference(filt, shader):
    """End to end: kd = texel (unlit: colour = texel; blinn_phong: texel·(I/r²)·(n·l), ka = ks = 0)."""
    f, tex, u, v, _, E = _plane_render(filt, "mirror", shader, size=3.0)   # uv spans [-0.2, 1.2]
    want = sample_reference(tex.image(), u, v, filt, "mirror") * E
    np.testing.assert_allclose(f.color, want, atol=TOL)


@pytest.mark.parametrize("size", [8.0, 1.0])
def test_trilinear_render_uses_the_pixel_footprint(size):
    """Fronto-parallel plane: uv changes by k = 2·5·tan(22.5°)/(H·size) per pixel in x and y, so
    lod = log2(k · 256) exactly (size 8: lod ≈ 2.05; size 1: lod ≈ 5.05)."""
    f, tex, u, v, k, _ = _plane_render("trilinear", "repeat", "color", tex_size=256, size=size)
    lod = math.log2(k * 256)
    want = sample_reference(tex.mips(), u, v, "trilinear", "repeat", lod)
    np.testing.assert_allclose(f.color, want, atol=TOL)
    # and it is not level 0
    lvl0 = sample_reference(tex.image(), u, v, "bilinear", "repeat")
    assert np.abs(want - lvl0).max() > 0.01


def test_8bit_texture_table_gives_the_float_image_exactly(tmp_path):
    """8-bit image files are sampled from their bytes through an exact per-channel table:
    identical to sampling the float32 image (both sRGB-decoded and linear)."""
    import imageio.v3 as iio
    from rasterizer.prepare.prepared import pack_texture
    from rasterizer.assets.textures import Texture, load_image
    rng = np.random.default_rng(3)
    raw = rng.integers(0, 256, (9, 13, 4), dtype=np.uint8)
    path = tmp_path / "t.png"
    iio.imwrite(path, raw)
    uv = np.concatenate([_random_uvs(rng, 500), _special_uvs()], axis=1)
    for srgb in (True, False):
        for filt in ("nearest", "bilinear"):
            tex = Texture(name="t", type="image", path=path, srgb=srgb, filter=filt, wrap="repeat")
            g8 = pack_texture(tex, False)
            assert g8.data.dtype == np.uint8 and g8.lut.shape == (4, 256)
            assert np.array_equal(g8.lut[np.arange(4)[None, None, :], raw], load_image(path, srgb))
            gf = pack_texture(Texture(name="f", type="image", path=path, srgb=srgb, filter=filt,
                                     wrap="repeat"), False, image=load_image(path, srgb))
            a = np.empty((3, uv.shape[1]), F32)
            b = np.empty_like(a)
            shade.sample_batch(g8.data, g8.levels, uv, None, g8.filter, g8.wrap, a, g8.lut)
            shade.sample_batch(gf.data, gf.levels, uv, None, gf.filter, gf.wrap, b)
            assert np.array_equal(a, b)
