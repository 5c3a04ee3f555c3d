"""The tile-fused frame: the 8-bit image written in the tile loop equals output.encode8 of the
linear image byte for byte; the visibility buffer is written only when asked for and then equals
pipeline.visibility; reused buffers and the instrumented (profiled) loop give the same image;
the phase profile and the effect counters report what ran."""
import numpy as np
import pytest

import rasterizer
from rasterizer.frame import output, pipeline

TEX = {"type": "checker", "size": 32, "scale": 4, "filter": "bilinear"}


def _scene(samples=1, shading="sample", color_space="srgb", exposure=0.0, material=None,
           background=(0.1, 0.2, 0.3)):
    return rasterizer.load_scene({
        "render": {"width": 70, "height": 45, "samples": samples, "shading": shading,
                   "color_space": color_space, "exposure": exposure,
                   "background": list(background)},
        "camera": {"eye": [0, 0, 4]},
        "lights": {"ambient": 0.2, "points": [{"position": [2, 2, 4], "intensity": 30}]},
        "objects": [{"primitive": {"type": "uv_sphere", "segments": 24, "rings": 12},
                     "material": material or {"shader": "blinn_phong", "color": TEX}},
                    {"primitive": {"type": "cube", "size": 0.8},
                     "transform": {"translate": [1.2, 0.4, 1.0]},
                     "material": {"shader": "normal"}}]})


@pytest.mark.parametrize("samples,shading", [(1, "sample"), (4, "pixel"), (4, "sample")])
@pytest.mark.parametrize("color_space,exposure", [("srgb", 0.0), ("srgb", 1.5), ("linear", -0.5)])
def test_image8_in_the_loop_equals_encode8(samples, shading, color_space, exposure):
    sc = _scene(samples, shading, color_space, exposure)
    R = rasterizer.Renderer(sc)
    for _ in range(2):                   # the second frame skips the tiles that stayed clean
        f = R.render(encode8=True)
        want = output.encode8(f.color, color_space, exposure)
        assert f.image8.dtype == np.uint8 and f.image8.shape == (45, 70, 3)
        assert np.array_equal(f.image8, want)
    plain = R.render()
    assert plain.image8 is None
    assert np.array_equal(plain.color, f.color)


@pytest.mark.parametrize("samples,shading", [(1, "sample"), (4, "pixel")])
def test_8bit_only_frames_write_the_same_bytes_and_make_color_on_request(samples, shading):
    """linear=False: the tile loop writes only the 8-bit image (the linear image buffer keeps
    what it held), the same bytes as a full frame, over reused buffers whose tiles were left
    clean by frames of either kind; Frame.color renders the frame again when first read."""
    sc = _scene(samples, shading)
    R = rasterizer.Renderer(sc)
    full = R.render(encode8=True)
    want8, want = full.image8.copy(), full.color.copy()
    del full
    moved = {1: {"translate": [-1.0, -0.3, 0.5]}}
    for kw in ({}, {"transforms": moved}, {}, {}):
        f = R.render(encode8=True, linear=False, reuse=True, **kw)
        if not kw:
            assert np.array_equal(f.image8, want8)
        assert f._color is None             # nothing linear made ...
    assert np.array_equal(f.color, want)   # ... until asked for
    g = R.render(encode8=True, linear=False, transforms=moved)
    assert np.array_equal(g.color, R.render(transforms=moved).color)
    assert np.array_equal(g.image8, output.encode8(g.color, "srgb", 0.0))
    assert repr(g).startswith("<Frame 70x45")
    with pytest.raises(rasterizer.RenderError, match="encode8=True"):
        R.render(linear=False)


def test_visibility_only_when_asked_for_and_equal_to_the_pipeline():
    sc = _scene(4, "pixel")
    R = rasterizer.Renderer(sc)
    f = R.render()
    assert f.visibility is None
    with pytest.raises(rasterizer.RenderError, match="visibility"):
        f.depth
    g = R.render(visibility=True)
    view, proj, _ = R.matrices()
    clip = R.clip_coords(proj @ view).copy()
    want = pipeline.visibility(clip, R.prepared.faces, 70, 45, 4, sc.render.cull)
    for k in ("tri_id", "zkey", "b0", "b1"):
        assert np.array_equal(getattr(g.visibility, k), getattr(want, k)), k
    assert np.array_equal(f.color, g.color)
    assert g.stats["samples_covered"] == int((want.tri_id > 0).sum())


def test_background_change_and_reuse_give_the_fresh_image():
    R = rasterizer.Renderer(_scene())
    R.render(encode8=True)
    sc2 = _scene(background=(0.9, 0.1, 0.0))
    R.scene.render.background = sc2.render.background
    got = R.render(encode8=True)
    fresh = rasterizer.Renderer(sc2).render(encode8=True)
    assert np.array_equal(got.color, fresh.color)
    assert np.array_equal(got.image8, fresh.image8)
    assert np.allclose(got.color[0, 0], [0.9, 0.1, 0.0])


def test_profile_reports_phases_and_changes_nothing():
    R = rasterizer.Renderer(_scene(4, "pixel"))
    a = R.render(encode8=True)
    a_color, a8 = a.color.copy(), a.image8.copy()
    b = R.render(encode8=True, profile=True)
    assert np.array_equal(b.color, a_color) and np.array_equal(b.image8, a8)
    ph = b.stats["tile_phases_s"]
    assert set(ph) == {"raster", "list", "interpolate", "texture", "shade", "resolve"}
    assert all(v >= 0 for v in ph.values()) and ph["raster"] > 0 and ph["shade"] > 0
    assert "tile_phases_s" not in a.stats


def test_effect_counters_follow_the_materials():
    f = rasterizer.render(_scene())
    st = f.stats
    # the sphere is textured and lit, the cube normal-shaded: both are shaded, only one is lit
    assert st["samples_shaded"] > st["samples_lit"] == st["samples_textured"] > 0
    assert st["samples_normal_mapped"] == st["samples_bumped"] == 0
    assert {"texture", "lighting", "interpolate+shade"} <= set(st["stages_run"])


def test_float64_precision_shades_the_same_samples_in_numpy():
    """render.precision float64: the tile loop provides the visibility, the float64 NumPy shader
    the colours, resolved in float64 in sample order; with supersampling both precisions shade
    the same sample positions, so they agree to float32 rounding."""
    mat = {"shader": "blinn_phong", "color": [0.7, 0.3, 0.2]}
    sc = _scene(4, "sample", material=mat)
    sc.render.precision = "float64"
    f = rasterizer.Renderer(sc).render(encode8=True)
    g = rasterizer.Renderer(_scene(4, "sample", material=mat)).render()
    assert f.visibility is not None and f.color.shape == g.color.shape
    assert np.abs(f.color - g.color).max() < 1e-4
    assert np.array_equal(f.image8, output.encode8(f.color, "srgb", 0.0))


def test_pooled_buffers_never_change_a_frame_still_in_use():
    """rasterizer.render() takes over the buffers of renderers that are gone - but only when no
    frame (or view of one) still uses them."""
    from rasterizer.frame import framebuffers
    a = rasterizer.render(_scene())
    keep = a.color.copy()
    view = a.image8 if a.image8 is not None else a.color[3:9]
    b = rasterizer.render(_scene(material={"shader": "normal"}, background=(0.0, 0.0, 0.0)))
    assert b.color is not a.color
    assert np.array_equal(a.color, keep) and not np.array_equal(b.color, keep)
    base = a.color
    del a, view
    c = rasterizer.render(_scene())
    assert np.array_equal(c.color, keep)
    # the idle buffers were taken over, with their tile state
    assert c.color is base or any(fb.color is base for fb in framebuffers._POOL)


def test_thread_count_is_the_number_of_workers_the_tile_loop_may_use():
    from rasterizer.core import sched
    R = rasterizer.Renderer(_scene())
    one = R.render(threads=1, encode8=True)
    assert sched.POOL.last_entered == 1
    one8 = one.image8.copy()
    two = R.render(threads=2, encode8=True)
    # a second worker that is not scheduled before the tiles run out never enters the gate
    assert 1 <= sched.POOL.last_entered <= 2
    assert np.array_equal(two.image8, one8)


def test_one_sample_listing_equals_the_per_sample_one():
    """At one sample per pixel the listing goes in runs of pixels with one winner (vector
    barycentrics); with the visibility buffer asked for it goes sample by sample. Both give the
    same image bit for bit and the same counts, here with tiny far triangles, a ground plane
    through the near plane (clipped, float64 planes) and grazing faces (clamped barycentrics)."""
    sc = rasterizer.load_scene({
        "render": {"width": 173, "height": 97, "samples": 1, "tile_size": 32},
        "camera": {"eye": [0, 0.3, 3], "target": [0, 0, 0], "near": 0.05},
        "lights": {"ambient": 0.3, "points": [{"position": [2, 3, 4], "intensity": 30}]},
        "objects": [{"primitive": {"type": "uv_sphere", "segments": 96, "rings": 48},
                     "transform": {"translate": [0.4, 0.2, -6], "scale": 0.3},
                     "material": {"shader": "blinn_phong", "color": TEX}},
                    {"primitive": {"type": "plane", "size": 400},
                     "transform": {"translate": [0, -0.5, 0]},
                     "material": {"shader": "blinn_phong", "color": TEX}},
                    {"primitive": {"type": "cube", "size": 0.8},
                     "transform": {"translate": [-0.6, 0.1, 0.5], "rotate": [0, 44.9, 0]},
                     "material": {"shader": "normal"}}]})
    R = rasterizer.Renderer(sc)
    f = R.render()
    g = R.render(visibility=True)
    assert np.array_equal(f.color.view(np.int32), g.color.view(np.int32))
    for k in ("samples_covered", "samples_shaded", "bary_clamped"):
        assert f.stats[k] == g.stats[k], k
    assert f.stats["bary_clamped"] > 0 and f.stats["samples_covered"] > 5000
