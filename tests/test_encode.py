"""8-bit output encoding: exact against the float64 transfer curves, safe for every float."""
import numpy as np

from rasterizer.frame import output
from rasterizer.tiles import encode


def _want_srgb(x):
    xd = np.clip(np.nan_to_num(x.astype(np.float64), nan=0.0), 0.0, 1.0)
    s = np.where(xd <= 0.0031308, xd * 12.92, 1.055 * xd ** (1 / 2.4) - 0.055)
    return np.floor(np.clip(s, 0, 1) * 255 + 0.5).astype(np.uint8)


def _inputs():
    rng = np.random.default_rng(7)
    T = encode.SRGB8_THRESHOLDS
    special = np.array([0.0, -0.0, 1.0, -1.0, 2.0, 1e30, -1e30, np.nan, np.inf, -np.inf, 1e-45,
                        1e-38, 0.0031308, np.nextafter(np.float32(1), np.float32(0))], np.float32)
    return np.concatenate([rng.random(300_000, dtype=np.float32),
                           rng.random(100_000).astype(np.float32) ** 8,   # dark values
                           T, np.nextafter(T, np.float32(0)), np.nextafter(T, np.float32(2)),
                           special]).astype(np.float32)


def test_srgb_encode_is_correctly_rounded_everywhere():
    x = _inputs()
    got = output.encode8(x.reshape(1, -1, 1).repeat(3, axis=2), "srgb")[0, :, 0]
    want = _want_srgb(x)
    assert np.array_equal(got, want), np.flatnonzero(got != want)[:10]


def test_srgb_thresholds_are_the_code_boundaries():
    T = encode.SRGB8_THRESHOLDS
    assert T.dtype == np.float32 and T.shape == (255,) and np.all(np.diff(T) > 0)
    codes = _want_srgb(T)
    below = _want_srgb(np.nextafter(T, np.float32(0)))
    assert np.array_equal(codes, np.arange(1, 256)) and np.array_equal(below, np.arange(255))


def test_linear_encode_and_exposure():
    x = np.array([[[0.0, 0.5, 1.0], [2.0, np.nan, -1.0]]], np.float32)
    assert output.encode8(x, "linear").tolist() == [[[0, 128, 255], [255, 0, 0]]]
    # one stop of exposure doubles the linear value before the transfer
    assert np.array_equal(output.encode8(x * 2, "srgb"), output.encode8(x, "srgb", exposure=1.0))
