"""Texture aliasing: a checkerboard plane at a grazing angle (the scenes/checker_plane.yaml set-up,
shrunk to 64×48). At 1 spp, nearest and bilinear shimmer on the distant checks; trilinear mip-mapping
fades them to their average. Reference: the same scene, bilinear, 64 spp (box resolve), which
integrates the texture over each pixel.
"""
import numpy as np
import pytest

import rasterizer

W, H = 64, 48


def _scene(filt, spp):
    return rasterizer.load_scene({
        "render": {"width": W, "height": H, "samples": spp, "color_space": "linear",
                   "background": [0.45, 0.6, 0.85]},
        "camera": {"eye": [0, 0.6, 6], "target": [0, 0, -10], "fov": 50, "near": 0.1, "far": 200},
        "textures": {"checks": {"type": "checker", "size": 1024, "scale": 200,
                                "colors": [[0.9, 0.9, 0.9], [0.05, 0.05, 0.05]],
                                "filter": filt, "wrap": "repeat"}},
        "objects": [{"primitive": {"type": "plane", "size": 200},
                     "material": {"shader": "color", "color": "checks"}}],
    })


def _rmse(a, b):
    return float(np.sqrt(np.mean((np.asarray(a, np.float64) - b) ** 2)))


@pytest.fixture(scope="module")
def renders():
    out = {f: rasterizer.render(_scene(f, 1)).color.copy() for f in ("nearest", "bilinear", "trilinear")}
    out["ref"] = rasterizer.render(_scene("bilinear", 64)).color.copy()
    return out


def test_trilinear_reduces_aliasing(renders):
    ref = renders["ref"]
    e = {f: _rmse(renders[f], ref) for f in ("nearest", "bilinear", "trilinear")}
    # measured (64×48, 1 spp vs bilinear 64 spp): nearest 0.179, bilinear 0.130, trilinear 0.065
    # (trilinear/bilinear = 0.50; the 16-spp reference differs from the 64-spp one by only 0.021)
    assert e["trilinear"] <= 0.7 * e["bilinear"], e
    assert e["bilinear"] <= e["nearest"], e
    for c in renders.values():
        assert np.isfinite(c).all()


def test_distant_checks_fade_to_the_mean(renders):
    """Near the horizon the trilinear image is close to the checker's average colour and varies far
    less from pixel to pixel than the bilinear one."""
    tri, bil = renders["trilinear"], renders["bilinear"]
    plane = np.any(np.abs(renders["ref"] - [0.45, 0.6, 0.85]) > 1e-3, axis=-1)   # not sky
    rows = [j for j in range(H) if plane[j].all()][:6]          # the farthest fully-covered rows
    assert len(rows) >= 3
    band_t, band_b = tri[rows], bil[rows]
    # measured (rows 22-27): trilinear mean 0.475, std 0.033; bilinear std 0.343
    assert abs(band_t.mean() - 0.475) < 0.05
    assert band_t.std() < 0.5 * band_b.std(), (band_t.std(), band_b.std())


def test_filter_renders_are_deterministic(renders):
    again = rasterizer.render(_scene("trilinear", 1)).color
    np.testing.assert_array_equal(again, renders["trilinear"])
