"""Textures: sRGB decode, image loading, procedural textures, mip chains, reference sampler."""
import struct
import zlib

import imageio.v3 as iio
import numpy as np
import pytest

from rasterizer.core.errors import RenderError
from rasterizer.assets.textures import (Texture, build_mips, checker, grid, linear_to_srgb, load_image, mip_sizes,
                                 noise, noise_height, sample_reference, srgb_to_linear, to_rgb)


def write_png16(path, arr, color_type):
    """Minimal 16-bit PNG writer (Pillow cannot write 16-bit RGB)."""
    h, w = arr.shape[:2]
    raw = b"".join(b"\x00" + arr[r].astype(">u2").tobytes() for r in range(h))

    def chunk(t, d):
        return struct.pack(">I", len(d)) + t + d + struct.pack(">I", zlib.crc32(t + d) & 0xFFFFFFFF)

    path.write_bytes(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 16, color_type, 0, 0, 0))
                     + chunk(b"IDAT", zlib.compress(raw)) + chunk(b"IEND", b""))
    return path


# ----------------------------------------------------------------------------- sRGB

def test_srgb_decode_exact_formula():
    c = np.array([0.0, 0.02, 0.04045, 0.0405, 0.5, 1.0])
    want = [0.0, 0.02 / 12.92, 0.04045 / 12.92, ((0.0405 + 0.055) / 1.055) ** 2.4,
            ((0.5 + 0.055) / 1.055) ** 2.4, 1.0]
    np.testing.assert_allclose(srgb_to_linear(c), want, rtol=1e-15, atol=0)
    assert srgb_to_linear(0.5) == pytest.approx(0.21404114048223255, abs=1e-15)
    assert srgb_to_linear(np.float32(0.5)).dtype == np.float32


def test_srgb_8bit_table_round_trip():
    c = np.arange(256) / 255.0
    lin = srgb_to_linear(c)
    assert np.all(np.diff(lin) > 0)
    np.testing.assert_allclose(linear_to_srgb(lin), c, atol=1e-12)
    assert lin[128] == pytest.approx(0.2158605001138992, abs=1e-12)
    assert linear_to_srgb(2.0) == pytest.approx(1.0) and linear_to_srgb(-1.0) == 0.0


# ----------------------------------------------------------------------------- loading

def test_load_png8_rgb_srgb_and_raw(tmp_path):
    a = np.zeros((2, 3, 3), np.uint8)
    a[0, 0] = (255, 128, 0)          # top-left
    a[1, 2] = (10, 20, 30)           # bottom-right
    iio.imwrite(tmp_path / "a.png", a)
    raw = load_image(tmp_path / "a.png", srgb=False)
    assert raw.shape == (2, 3, 3) and raw.dtype == np.float32 and raw.flags.c_contiguous
    np.testing.assert_array_equal(raw, (a / 255.0).astype(np.float32))   # row 0 = top
    lin = load_image(tmp_path / "a.png", srgb=True)
    np.testing.assert_allclose(lin, srgb_to_linear(a / 255.0), rtol=1e-6)


def test_load_grey_and_rgba_and_la(tmp_path):
    g = np.array([[0, 255], [128, 64]], np.uint8)
    iio.imwrite(tmp_path / "g.png", g)
    img = load_image(tmp_path / "g.png", srgb=False)
    assert img.shape == (2, 2, 1)
    np.testing.assert_allclose(img[:, :, 0], g / 255.0, rtol=1e-6)
    rgba = np.zeros((1, 2, 4), np.uint8)
    rgba[0, 0] = (128, 128, 128, 128)
    iio.imwrite(tmp_path / "r.png", rgba)
    img = load_image(tmp_path / "r.png")               # alpha is never sRGB-decoded
    assert img.shape == (1, 2, 4)
    assert img[0, 0, 3] == pytest.approx(128 / 255) and img[0, 0, 0] == pytest.approx(srgb_to_linear(128 / 255))
    la = np.array([[[255, 51]]], np.uint8)
    iio.imwrite(tmp_path / "la.png", la)
    img = load_image(tmp_path / "la.png", srgb=False)
    np.testing.assert_allclose(img[0, 0], [1, 1, 1, 0.2], rtol=1e-6)


def test_load_16bit(tmp_path):
    g = np.array([[0, 20000], [40000, 65535]], np.uint16)
    write_png16(tmp_path / "g16.png", g, 0)
    img = load_image(tmp_path / "g16.png", srgb=False)
    np.testing.assert_allclose(img[:, :, 0], g / 65535.0, rtol=1e-7)
    iio.imwrite(tmp_path / "g16.tif", g)
    np.testing.assert_allclose(load_image(tmp_path / "g16.tif", srgb=False)[:, :, 0], g / 65535.0, rtol=1e-7)
    rgb = np.full((2, 2, 3), 32896, np.uint16)          # 0x8080: identical in 8 and 16 bit
    write_png16(tmp_path / "rgb16.png", rgb, 2)
    img = load_image(tmp_path / "rgb16.png", srgb=False)
    assert img.shape == (2, 2, 3)
    np.testing.assert_allclose(img, 128 / 255, atol=1e-6)   # Pillow reads 16-bit RGB at 8-bit precision


@pytest.mark.filterwarnings("ignore::DeprecationWarning")   # imageio's vendored tifffile
def test_load_jpeg_and_float_tiff(tmp_path):
    iio.imwrite(tmp_path / "x.jpg", np.full((8, 8, 3), 200, np.uint8))
    img = load_image(tmp_path / "x.jpg", srgb=False)
    assert img.shape == (8, 8, 3) and abs(img.mean() - 200 / 255) < 0.01
    f = np.array([[0.25, 3.0]], np.float32)              # float data: linear, never decoded
    iio.imwrite(tmp_path / "f.tif", f)
    np.testing.assert_array_equal(load_image(tmp_path / "f.tif", srgb=True)[:, :, 0], f)


@pytest.mark.filterwarnings("ignore::DeprecationWarning")   # imageio probes legacy plugins
def test_load_errors_name_the_file(tmp_path):
    with pytest.raises(RenderError, match="texture file not found") as info:
        load_image(tmp_path / "missing.png")
    assert str(tmp_path / "missing.png") in str(info.value)
    (tmp_path / "bad.png").write_bytes(b"not a png at all")
    with pytest.raises(RenderError, match="cannot read image") as info:
        load_image(tmp_path / "bad.png")
    assert info.value.file == str(tmp_path / "bad.png")


def test_spot_texture(assets_dir):
    img = load_image(assets_dir / "spot" / "spot_texture.png", srgb=False)
    assert img.shape == (1024, 1024, 3) and img.dtype == np.float32 and img.flags.c_contiguous
    assert 0 <= img.min() and img.max() <= 1


def test_to_rgb():
    assert to_rgb(np.ones((2, 2, 1))).shape == (2, 2, 3)
    assert to_rgb(np.ones((2, 2, 4))).shape == (2, 2, 3)


# ----------------------------------------------------------------------------- procedural

def test_checker_layout():
    img = checker([8, 4], 2, [[1, 1, 1], [0, 0, 0]])
    assert img.shape == (4, 8, 3) and img.dtype == np.float32 and img.flags.c_contiguous
    assert (img[-1, 0] == 1).all()           # bottom-left (u, v ≈ 0) = colors[0]
    assert (img[0, 0] == 0).all()            # top-left (v ≈ 1) = colors[1]
    assert (img[-1, -1] == 0).all()
    assert (img[:2, :4] == 0).all() and (img[2:, :4] == 1).all()


def test_grid_lines():
    img = grid(64, 4, [[0, 0, 0], [1, 1, 1]], line_width=0.125)
    col = img[40, :, 0]                       # a row between horizontal lines
    assert col[0] == 1 and col[8] == 0 and col[16] == 1 and col[15] == 1   # lines at cell borders
    assert 0.2 < img[:, :, 0].mean() < 0.3


def test_noise_deterministic_tileable_in_range():
    a = noise_height(64, 4, seed=3)
    assert a.shape == (64, 64) and a.dtype == np.float32
    np.testing.assert_array_equal(a, noise_height(64, 4, seed=3))
    assert not np.array_equal(a, noise_height(64, 4, seed=4))
    assert 0 <= a.min() and a.max() <= 1 and a.std() > 0.05
    # periodic: the step across the wrap-around edge is like any step inside
    inner = np.abs(np.diff(a, axis=1)).max()
    assert np.abs(a[:, 0] - a[:, -1]).max() <= 1.5 * inner
    c = noise(16, 2, [[0, 0, 0], [1, 0.5, 0]], seed=1)
    assert c.shape == (16, 16, 3)
    np.testing.assert_allclose(c[:, :, 1], 0.5 * c[:, :, 0], rtol=1e-6)


# ----------------------------------------------------------------------------- mips

@pytest.mark.parametrize("w, h, sizes", [
    (7, 5, [(7, 5), (3, 2), (1, 1)]),
    (1, 9, [(1, 9), (1, 4), (1, 2), (1, 1)]),
    (16, 4, [(16, 4), (8, 2), (4, 1), (2, 1), (1, 1)]),
    (1, 1, [(1, 1)]),
    (1023, 600, None),
])
def test_mip_sizes_npot(w, h, sizes):
    got = mip_sizes(w, h)
    if sizes is not None:
        assert got == sizes
    for (w0, h0), (w1, h1) in zip(got, got[1:]):
        assert (w1, h1) == (max(1, w0 // 2), max(1, h0 // 2))
    levels = build_mips(np.zeros((h, w, 3), np.float32)) if w * h < 10 ** 5 else None
    if levels is not None:
        assert [lv.shape[:2][::-1] for lv in levels] == got
        assert all(lv.dtype == np.float32 and lv.flags.c_contiguous for lv in levels)


def test_mip_box_filter_weights():
    row = np.arange(5, dtype=np.float64)[None, :, None]              # n = 5 -> m = 2, weights /2.5
    l1 = build_mips(row)[1]
    np.testing.assert_allclose(l1[0, :, 0], [(0 + 1 + 0.5 * 2) / 2.5, (0.5 * 2 + 3 + 4) / 2.5], rtol=1e-6)
    odd3 = build_mips(np.array([[[1.0], [2.0], [6.0]]]))[1]           # 3 -> 1: plain mean
    assert odd3.shape == (1, 1, 1) and odd3[0, 0, 0] == pytest.approx(3.0)
    even = np.random.default_rng(0).random((6, 4, 3))
    np.testing.assert_allclose(build_mips(even)[1][1, 1], even[2:4, 2:4].mean(axis=(0, 1)), rtol=1e-6)


def test_mips_preserve_mean_and_constants():
    rng = np.random.default_rng(2)
    img = rng.random((37, 23, 3))
    for lv in build_mips(img):       # area weights keep the mean only when each step splits evenly,
        assert np.all(lv >= img.min() - 1e-6) and np.all(lv <= img.max() + 1e-6)
    np.testing.assert_allclose(build_mips(img[:32, :16])[-1][0, 0], img[:32, :16].mean(axis=(0, 1)), rtol=1e-5)
    const = np.full((13, 7, 1), 0.3)
    for lv in build_mips(const):
        np.testing.assert_allclose(lv, 0.3, rtol=1e-6)


def test_texture_object_caches():
    t = Texture(name="c", type="checker", params={"size": 16, "scale": 2})
    assert t.image() is t.image()
    assert t.mips() is t.mips() and t.mips()[0] is t.image()
    assert len(t.mips()) == 5
    with pytest.raises(RenderError, match="no file"):
        Texture(name="x", type="image").image()


# ----------------------------------------------------------------------------- reference sampler

# 2 rows × 3 columns; value = 10*row + col, row 0 = TOP of the image
IMG = np.array([[0.0, 1.0, 2.0], [10.0, 11.0, 12.0]])[:, :, None]
TOP, BOTTOM = 0, 1


def near(u, v, wrap):
    return sample_reference(IMG, u, v, "nearest", wrap)[..., 0]


def bil(u, v, wrap):
    return sample_reference(IMG, u, v, "bilinear", wrap)[..., 0]


@pytest.mark.parametrize("u, wrap, col", [
    (0.0, "repeat", 0), (0.0, "clamp", 0), (0.0, "mirror", 0),
    (0.5, "repeat", 1), (0.999, "repeat", 2),
    (1.0, "repeat", 0), (1.0, "clamp", 2), (1.0, "mirror", 2),      # u = 1.0 exactly
    (-0.1, "repeat", 2), (-0.1, "clamp", 0), (-0.1, "mirror", 0),  # negative
    (1.2, "repeat", 0), (1.2, "clamp", 2), (1.2, "mirror", 2),
    (1.5, "mirror", 1), (-0.5, "mirror", 1), (2.1, "mirror", 0), (-1.1, "mirror", 2),
    (1e30, "repeat", 0), (1e30, "clamp", 2), (-1e30, "clamp", 0),  # huge
    (3e9 + 0.5, "repeat", 1),
    (np.nan, "repeat", 0), (np.inf, "clamp", 0), (-np.inf, "mirror", 0),  # NaN/inf -> 0
])
def test_nearest_columns(u, wrap, col):
    assert near(u, 0.75, wrap) == IMG[TOP, col, 0]


@pytest.mark.parametrize("v, wrap, row", [
    (0.0, "repeat", BOTTOM), (0.0, "clamp", BOTTOM), (0.25, "repeat", BOTTOM), (0.75, "repeat", TOP),
    (1.0, "repeat", BOTTOM), (1.0, "clamp", TOP), (1.0, "mirror", TOP),
    (-0.25, "repeat", TOP), (-0.25, "clamp", BOTTOM), (-0.25, "mirror", BOTTOM),
    (np.nan, "clamp", BOTTOM),
])
def test_nearest_rows(v, wrap, row):
    assert near(0.1, v, wrap) == IMG[row, 0, 0]


def test_bilinear_texel_centres_are_exact():
    for r in range(2):
        for c in range(3):
            u, v = (c + 0.5) / 3, 1 - (r + 0.5) / 2
            for wrap in ("repeat", "clamp", "mirror"):
                assert bil(u, v, wrap) == pytest.approx(IMG[r, c, 0])


@pytest.mark.parametrize("u, v, wrap, want", [
    (1 / 3, 0.75, "repeat", 0.5),                      # halfway between columns 0 and 1 (top row)
    (0.5, 0.5, "repeat", 6.0),                         # halfway between the rows
    (0.0, 0.75, "repeat", 1.0),                        # x = -0.5: columns 2 and 0 -> (2 + 0)/2
    (0.0, 0.75, "clamp", 0.0),
    (0.0, 0.75, "mirror", 0.0),                        # column -1 mirrors to column 0
    (1.0, 0.75, "repeat", 1.0),                        # x = 2.5: columns 2 and 0
    (1.0, 0.75, "clamp", 2.0),
    (1.0, 0.75, "mirror", 2.0),
    (0.5, 1.0, "repeat", 6.0),                         # y: top row and (wrapped) bottom row
    (0.5, 1.0, "clamp", 1.0),
    (0.5, 0.0, "clamp", 11.0),
    (-1 / 6, 0.75, "repeat", 2.0),                     # centre of column 2, one period left
    (-1 / 6, 0.75, "mirror", 0.0),                     # mirrored: centre of column 0
    (np.nan, np.nan, "repeat", (2 + 0 + 12 + 10) / 4),  # NaN -> (0, 0)
    (1e30, 1e30, "clamp", 2.0),
])
def test_bilinear_hand_computed(u, v, wrap, want):
    assert bil(u, v, wrap) == pytest.approx(want, abs=1e-12)


def test_bilinear_weights_fractional():
    # x = 0.4*3 - 0.5 = 0.7 -> 0.3*c0 + 0.7*c1 ; y(GL) = 0.6*2 - 0.5 = 0.7 -> GL row 0 (bottom) 0.3, row 1 (top) 0.7
    want = 0.3 * 0.3 * 10 + 0.7 * 0.3 * 11 + 0.3 * 0.7 * 0 + 0.7 * 0.7 * 1
    assert bil(0.4, 0.6, "clamp") == pytest.approx(want, abs=1e-12)


def test_sampler_shapes_and_channels():
    img = np.random.default_rng(0).random((4, 5, 3)).astype(np.float32)
    out = sample_reference(img, np.linspace(0, 1, 7), 0.3, "bilinear", "repeat")
    assert out.shape == (7, 3)
    out = sample_reference(img, np.zeros((2, 3)), np.zeros((2, 3)), "trilinear", "clamp", lod=1.5)
    assert out.shape == (2, 3, 3)
    assert sample_reference(img[:, :, 0], 0.5, 0.5, "nearest").shape == (1,)


def test_sampler_never_out_of_bounds():
    rng = np.random.default_rng(5)
    img = rng.random((3, 5, 2))
    vals = np.concatenate([rng.normal(0, 1e3, 200), rng.normal(0, 1e25, 50),
                           [np.nan, np.inf, -np.inf, 1.0, 0.0, -1.0, 2.0, 1e308, -1e308, 5e-324]])
    u, v = np.meshgrid(vals, vals[::7])
    for f in ("nearest", "bilinear", "trilinear"):
        for w in ("repeat", "clamp", "mirror"):
            out = sample_reference(img, u, v, f, w, lod=rng.normal(1, 3, u.shape))
            assert np.isfinite(out).all()
            assert out.min() >= img.min() - 1e-6 and out.max() <= img.max() + 1e-6   # mips are float32


def test_trilinear_levels():
    img = np.random.default_rng(3).random((8, 8, 1))
    mips = build_mips(img)
    u, v = 0.3, 0.6
    b0 = sample_reference(mips[0], u, v, "bilinear", "repeat")
    b1 = sample_reference(mips[1], u, v, "bilinear", "repeat")
    np.testing.assert_allclose(sample_reference(mips, u, v, "trilinear", "repeat", lod=0), b0)
    np.testing.assert_allclose(sample_reference(img, u, v, "trilinear", "repeat"), b0)   # lod None -> 0
    np.testing.assert_allclose(sample_reference(mips, u, v, "trilinear", "repeat", lod=0.25),
                               0.75 * b0 + 0.25 * b1)
    np.testing.assert_allclose(sample_reference(mips, u, v, "trilinear", "repeat", lod=-3), b0)
    np.testing.assert_allclose(sample_reference(mips, u, v, "trilinear", "repeat", lod=np.nan), b0)
    np.testing.assert_allclose(sample_reference(mips, u, v, "trilinear", "repeat", lod=99),
                               mips[-1][0, 0], rtol=1e-6)
    # nearest / bilinear ignore lod and read level 0
    np.testing.assert_allclose(sample_reference(mips, u, v, "bilinear", "repeat", lod=2), b0)


def test_sampler_rejects_bad_modes():
    with pytest.raises(ValueError):
        sample_reference(IMG, 0, 0, "cubic")
    with pytest.raises(ValueError):
        sample_reference(IMG, 0, 0, "nearest", "border")
