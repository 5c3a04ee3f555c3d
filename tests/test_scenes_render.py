"""Every scene shipped under scenes/ (recursively) and the built-in default scene renders at a small
size with a finite image; the GAMES101 scenes (Spot the cow, needs the shared assets) agree on
coverage, and at the course's 700×700 the normal scene covers exactly the pixels llvmpipe does.
"""
from pathlib import Path

import numpy as np
import pytest
import yaml

import rasterizer

SCENES_DIR = Path(__file__).resolve().parents[1] / "scenes"
SCENES = sorted(p.relative_to(SCENES_DIR).as_posix() for p in SCENES_DIR.rglob("*.yaml"))
GAMES101 = {"games101/normal.yaml", "games101/phong.yaml", "games101/texture.yaml"}
SMALL = ["render.width=48", "render.height=36"]

# covered pixels of scenes/games101/normal.yaml at 700×700, 1 spp, measured with Mesa llvmpipe
LLVMPIPE_NORMAL_700_COVERED = 60768


def _external_files(name):
    """mesh:/file: values of a scene that are not next to the scene file (need the assets dir)."""
    path = SCENES_DIR / name
    found = []

    def walk(node):
        if isinstance(node, dict):
            for k, v in node.items():
                if k in ("mesh", "file") and isinstance(v, str) and not (path.parent / v).exists():
                    found.append(v)
                walk(v)
        elif isinstance(node, list):
            for v in node:
                walk(v)

    walk(yaml.safe_load(path.read_text(encoding="utf-8")))
    return found


def _check_frame(frame, scene):
    c = frame.color
    r = scene.render
    assert c.shape == (r.height, r.width, 3) and c.dtype == np.float32
    assert np.isfinite(c).all()
    assert (c >= 0).all()
    cov = frame.visibility.tri_id > 0
    assert cov.any(), "nothing drawn"
    # something besides the background is drawn
    assert np.abs(c - np.asarray(r.background, np.float32)).max() > 1e-3


def test_scene_list_is_complete():
    assert {"checker_plane.yaml", "lights.yaml", "normals.yaml", "textured_sphere.yaml"} <= set(SCENES)
    assert GAMES101 <= set(SCENES)
    assert all(_external_files(n) for n in GAMES101)


@pytest.mark.parametrize("name", SCENES)
def test_scene_renders_small(name, request):
    assets = ()
    if _external_files(name):
        assets = (request.getfixturevalue("assets_dir"),)     # skips cleanly when absent
    scene = rasterizer.load_scene(SCENES_DIR / name, overrides=SMALL, assets=assets)
    _check_frame(rasterizer.render(scene, visibility=True), scene)


def test_default_scene_renders_small():
    scene = rasterizer.load_scene(None, overrides=SMALL)
    frame = rasterizer.render(scene, visibility=True)
    _check_frame(frame, scene)
    tid = frame.visibility.tri_id
    if scene.render.shading == "pixel":
        # MSAA shading rate: one shaded sample per (pixel, covering triangle)
        pairs = sum(len(set(px[px > 0].tolist())) for px in tid.reshape(-1, tid.shape[2]))
        assert frame.stats["samples_shaded"] == pairs < int((tid > 0).sum())
    else:
        assert frame.stats["samples_shaded"] == int((tid > 0).sum())


@pytest.fixture(scope="module")
def games101_175(assets_dir):
    out = {}
    for name in ("normal", "phong", "texture"):
        sc = rasterizer.load_scene(SCENES_DIR / "games101" / f"{name}.yaml",
                                   overrides=["render.width=175", "render.height=175"],
                                   assets=[assets_dir])
        f = rasterizer.render(sc, visibility=True)
        out[name] = (sc, f.color.copy(), f.visibility.tri_id[..., 0].copy())
    return out


def test_games101_small_coverage_agrees(games101_175):
    """Same mesh, model and camera in all three: identical triangle ids per pixel."""
    _, _, tn = games101_175["normal"]
    for name in ("phong", "texture"):
        _, c, t = games101_175[name]
        np.testing.assert_array_equal(t, tn, err_msg=name)
        assert np.isfinite(c).all()
        # the background stays black (background [0, 0, 0]) and the cow is lit
        assert (c[t == 0] == 0).all()
        assert c[t > 0].mean() > 0.05
    cov = (tn > 0).sum()
    # 1/16 of the 700×700 coverage up to edge effects (measured 3802 vs 60768 / 16 = 3798)
    assert abs(cov - LLVMPIPE_NORMAL_700_COVERED / 16) < 0.01 * LLVMPIPE_NORMAL_700_COVERED / 16, cov


def test_games101_normal_shader_values(games101_175):
    """normal shader: colour = (n + 1) / 2 of a unit normal, so |2c − 1| = 1 on covered pixels."""
    _, c, t = games101_175["normal"]
    n = 2.0 * c[t > 0].astype(np.float64) - 1.0
    np.testing.assert_allclose(np.linalg.norm(n, axis=-1), 1.0, atol=1e-5)


def test_games101_normal_700_coverage_matches_llvmpipe(assets_dir):
    sc = rasterizer.load_scene(SCENES_DIR / "games101" / "normal.yaml", assets=[assets_dir])
    assert (sc.render.width, sc.render.height, sc.render.samples) == (700, 700, 1)
    f = rasterizer.render(sc, visibility=True)
    assert np.isfinite(f.color).all()
    assert int((f.visibility.tri_id > 0).sum()) == LLVMPIPE_NORMAL_700_COVERED
