"""shader: pbr (rasterizer.pbr) against its float64 oracle (reference_shade.pbr_terms, through
render.precision float64): every light type, shadow maps, metallic-roughness, occlusion and
emissive textures; and a scene without pbr never runs (or loads) its stages."""
import numpy as np

import rasterizer as rz
from rasterizer.assets.meshes import make_primitive


def _scene(precision, shadow=False, maps=False):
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
    # pcf 3: pbr looks shadow maps up with the box filters (pcf 1/3/5); the bilinear 2x2 filter
    # (pcf 2, the default since the shadow-filter change on main) is not wired into pbr yet
    sh = rz.Shadow(resolution=128, pcf=3) if shadow else None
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


def test_pbr_shadows_and_maps_match_oracle():
    """With shadow maps on every light and metallic-roughness (bilinear), occlusion (trilinear)
    and emissive (nearest) textures: the same bound; the frame ran the shadowed pbr stage."""
    f = rz.render(_scene("float32", shadow=True, maps=True))
    b = rz.render(_scene("float64", shadow=True, maps=True)).color
    assert any(k.startswith("pbr.shade_pbr/shadows") for k in f.stats["kernels"])
    assert "pbr_maps[emissive_texture,metallic_roughness,occlusion]" in \
        f.stats["effects"]["stages"]
    diff = np.abs(f.color - b)
    # shadow taps may differ where float32 and float64 positions straddle a depth test
    assert np.quantile(diff, 0.995) < 1e-4 * max(1.0, float(b.max()))


def test_scene_without_pbr_runs_no_pbr_stage():
    s = _scene("float32")
    for o in s.objects:
        o.material.shader = "blinn_phong"
    f = rz.render(s)
    assert not any(k.startswith("pbr.") for k in f.stats["kernels"])
    assert f.color.max() > 0
