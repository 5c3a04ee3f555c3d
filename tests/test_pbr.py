"""shader: pbr (rasterizer.pbr) against its float64 oracle (reference_shade.pbr_terms, through
render.precision float64): every light type, shadow maps, metallic-roughness, occlusion and
emissive textures; and a scene without pbr never runs (or loads) its stages."""

import numpy as np
import pytest

import rasterizer as rz
from rasterizer.assets.meshes import make_primitive


def _scene(precision, shadow=False, maps=False, pcf=2):
    s = rz.Scene(width=40, height=32, ambient=0.05, precision=precision)
    sphere = make_primitive("uv_sphere", radius=0.6, segments=24, rings=12)
    rng = np.random.default_rng(3)
    tex = {}
    if maps:
        tex = dict(metallic_roughness=rz.Texture(rng.integers(0, 256, (8, 8, 3), dtype=np.uint8),
                                                 srgb=False, filter="bilinear"),
                   occlusion=rz.Texture(rng.integers(0, 256, (8, 8, 1), dtype=np.uint8),
                                        srgb=False, filter="trilinear"),
                   emissive_texture=rz.Texture(rng.integers(0, 256, (4, 4, 3), dtype=np.uint8),
                                               filter="nearest"))
    for i, (m, r) in enumerate([(0.0, 0.3), (1.0, 0.6), (0.4, 0.0)]):
        mat = rz.Material(shader="pbr", color=(0.9, 0.4, 0.2), metallic=m, roughness=r,
                          emissive=(0.03, 0.01, 0.0))
        for k, t in tex.items():
            setattr(mat, k, t)
        mat.occlusion_strength = 0.7
        s.add(sphere, material=mat, transform={"translate": [(i - 1) * 1.3, 0, 0]})
    s.add(make_primitive("plane", size=6), material=rz.Material(shader="pbr", color=0.7),
          transform={"translate": [0, -0.7, 0]})
    s.camera = rz.Camera.look_at(eye=(0, 1.0, 4), target=(0, 0, 0), fov=45)
    sh = rz.Shadow(resolution=128, pcf=pcf) if shadow else None
    s.lights.append(rz.PointLight(position=(2, 3, 3), intensity=20, shadow=sh))
    s.lights.append(rz.DirectionalLight(direction=(-1, -1, -1), irradiance=2, shadow=sh))
    s.lights.append(rz.SpotLight(position=(0, 3, 2), direction=(0, -3, -2), intensity=15,
                                 inner_angle=10, outer_angle=25, shadow=sh))
    return s


def test_pbr_matches_float64_oracle():
    """float32 kernels vs the float64 NumPy twin, every light type, no shadows: relative error
    below 1e-4 of the brightest pixel."""
    a = rz.render(_scene("float32")).color
    b = rz.render(_scene("float64")).color
    assert a.max() > 0.5
    assert np.abs(a - b).max() < 1e-4 * max(1.0, float(b.max()))


@pytest.mark.parametrize("pcf", [2, 3])
def test_pbr_shadows_and_maps_match_oracle(pcf):
    """With shadow maps on every light (the bilinear 2x2 filter, pcf 2 the default, and a 3x3
    box) and metallic-roughness (bilinear), occlusion (trilinear) and emissive (nearest)
    textures: the same bound; the frame ran the shadowed pbr stage."""
    f = rz.render(_scene("float32", shadow=True, maps=True, pcf=pcf))
    b = rz.render(_scene("float64", shadow=True, maps=True, pcf=pcf)).color
    assert any(k.startswith("pbr.shade_pbr/shadows") for k in f.stats["kernels"])
    assert "pbr_maps[emissive_texture,metallic_roughness,occlusion]" in \
        f.stats["effects"]["stages"]
    diff = np.abs(f.color - b)
    # shadow taps may differ where float32 and float64 positions straddle a depth test
    assert np.quantile(diff, 0.995) < 1e-4 * max(1.0, float(b.max()))


def test_pbr_pcf2_is_the_bilinear_filter():
    """pcf 2 is not read as the 3x3 box any more: the penumbrae differ, the lit areas agree."""
    a = rz.render(_scene("float32", shadow=True, pcf=2)).color
    b = rz.render(_scene("float32", shadow=True, pcf=3)).color
    d = np.abs(a - b).max(axis=-1)
    assert 0 < np.count_nonzero(d > 1e-3) < 0.2 * d.size


def test_scene_without_pbr_runs_no_pbr_stage():
    s = _scene("float32")
    for o in s.objects:
        o.material.shader = "blinn_phong"
    f = rz.render(s)
    assert not any(k.startswith("pbr.") for k in f.stats["kernels"])
    assert f.color.max() > 0


def test_pbr_takes_the_colour_texture_alpha():
    """An RGBA colour texture's alpha under shader pbr (as glTF's baseColorTexture alpha):
    blend composites texel alpha 128/255 over a red backdrop, mask at cutoff 0.6 drops it."""
    img = np.zeros((4, 4, 4), np.uint8)
    img[..., 2], img[..., 3] = 255, 128
    out = {}
    for mode in ("blend", "mask"):
        s = rz.Scene(width=16, height=16, ambient=1.0, color_space="linear")
        s.add(make_primitive("plane", size=10), material=rz.Material(shader="color", color=(1, 0, 0)),
              transform={"rotate": [90, 0, 0], "translate": [0, 0, -1]})
        s.add(make_primitive("plane", size=10), transform={"rotate": [90, 0, 0]},
              material=rz.Material(shader="pbr", color=rz.Texture(img, srgb=False), metallic=0,
                                   alpha_mode=mode, alpha_cutoff=0.6))
        s.camera = rz.Camera.look_at(eye=(0, 0, 3), target=(0, 0, 0))
        out[mode] = rz.render(s).color[8, 8]
    a = 128 / 255
    assert np.allclose(out["blend"], [1 - a, 0, a], atol=2e-3), out["blend"]   # Ia·c_diff = 1
    assert np.allclose(out["mask"], [1, 0, 0]), out["mask"]
