"""How scenes/games101/bump.yaml's kn was chosen: match the course's bump slopes on hmap.jpg.

The course (GAMES101 A3, bump_fragment_shader) takes the height as the norm of the 8-bit RGB
colour, h_c = |(R, G, B)| in 0..255·√3, read at the nearest texel, and slopes
dU = kh·kn_c·(h_c(u + 1/w) − h_c(u)) with kh = 0.2, kn_c = 0.1. raster's height is the Rec. 709
luminance of the linear values, h = (0.2126 R + 0.7152 G + 0.0722 B)/255 in [0, 1]. For a grey
map h_c = 255·√3·h, so kn = 0.1·255·√3 = 44.17 would give the course's slopes; hmap.jpg is a colour
image (mean RGB ≈ 127, 127, 213), so we fit kn to its per-texel forward differences instead.

    python tests/test_games101_kn.py [assets folder]      # prints the numbers
"""
import os
import sys
from pathlib import Path

import numpy as np
import pytest

COURSE_KN = 0.1
GREY_KN = COURSE_KN * 255 * np.sqrt(3)        # 44.17
CHOSEN_KN = 35.5                                # scenes/games101/bump.yaml


def slope_numbers(hmap_path) -> dict:
    """Per-texel forward differences of both heights over the whole map, per axis (u: columns,
    v: rows) and both together: rms ratio ours/course for a kn, least-squares kn and correlation."""
    from PIL import Image
    rgb = np.asarray(Image.open(hmap_path).convert("RGB"), dtype=np.float64)
    course = np.linalg.norm(rgb, axis=2)
    ours = rgb @ np.array([0.2126, 0.7152, 0.0722]) / 255.0
    diffs = {a: (np.diff(ours, axis=ax).ravel(), np.diff(course, axis=ax).ravel())
             for a, ax in (("u", 1), ("v", 0))}
    diffs["both"] = tuple(np.concatenate([diffs["u"][i], diffs["v"][i]]) for i in range(2))
    out = {"mean_rgb": rgb.reshape(-1, 3).mean(axis=0).round(1).tolist()}
    for axis, (do, dc) in diffs.items():
        rms_o, rms_c = np.sqrt((do ** 2).mean()), np.sqrt((dc ** 2).mean())
        out[axis] = {
            "lsq_kn": float(COURSE_KN * (do * dc).sum() / (do * do).sum()),
            "correlation": float(np.corrcoef(do, dc)[0, 1]),
            "rms_ratio_grey_kn": float(GREY_KN * rms_o / (COURSE_KN * rms_c)),
            "rms_ratio_chosen_kn": float(CHOSEN_KN * rms_o / (COURSE_KN * rms_c)),
        }
    return out


def test_chosen_kn_matches_the_course_slopes_on_hmap(assets_dir):
    r = slope_numbers(assets_dir / "spot" / "hmap.jpg")
    # measured: grey kn 44.17 gives 1.065x (u) and 1.265x (v) the course's rms slope
    assert 1.03 < r["u"]["rms_ratio_grey_kn"] < 1.10 and 1.22 < r["v"]["rms_ratio_grey_kn"] < 1.31
    # least squares over both axes: kn 35.54 (correlation 0.959); per axis u 39.98, v 33.57
    assert abs(r["both"]["lsq_kn"] - CHOSEN_KN) < 0.5 and r["both"]["correlation"] > 0.95
    assert 38 < r["u"]["lsq_kn"] < 42 and 32 < r["v"]["lsq_kn"] < 35.5
    # with kn 35.5 the rms slopes are 0.86x (u) and 1.02x (v) the course's
    assert 0.80 < r["u"]["rms_ratio_chosen_kn"] < 0.92 and 0.96 < r["v"]["rms_ratio_chosen_kn"] < 1.08
    from rasterizer import load_scene
    scene = load_scene(Path(__file__).resolve().parents[1] / "scenes" / "games101" / "bump.yaml",
                       assets=[assets_dir])
    bump = scene.objects[0].material.bump
    assert (bump.kh, bump.kn) == (0.2, CHOSEN_KN)


def normal_angles(assets, settings=("0.05/2", "0.09/3"), size=700) -> dict:
    """Mean angle (degrees) between each pixel's shaded normal and the unperturbed normal, for
    bump.yaml and for displacement.yaml at each 'scale/subdivisions' setting (shader: normal)."""
    import rasterizer as rz
    folder = Path(__file__).resolve().parents[1] / "scenes" / "games101"
    small = [f"render.width={size}", f"render.height={size}"]

    def normals(name, extra=()):
        s = rz.load_scene(folder / name, overrides=small + list(extra), assets=[assets])
        c = rz.render(s).color.astype(np.float64)
        return c * 2 - 1, c.sum(axis=-1) > 0

    def angle(a, b, mask):
        d = (a * b).sum(-1) / np.linalg.norm(a, axis=-1) / np.linalg.norm(b, axis=-1)
        return float(np.degrees(np.arccos(np.clip(d, -1, 1)[mask])).mean())
    smooth, covered = normals("bump.yaml", ["materials.spot.bump=null"])
    out = {}
    for filt in ("nearest", "bilinear"):
        n, mask = normals("bump.yaml", [f"textures.hmap.filter={filt}"])
        out[f"bump ({filt})"] = angle(n, smooth, mask & covered)
    for setting in settings:
        scale, sub = setting.split("/")
        n, mask = normals("displacement.yaml", ["materials.spot.shader=normal",
                                                f"materials.spot.displacement.scale={scale}",
                                                f"materials.spot.displacement.subdivisions={sub}"])
        out[f"displacement {setting}"] = angle(n, smooth, mask & covered)
    return out


if __name__ == "__main__":
    import json
    args = sys.argv[1:]
    folder = Path(args[0] if args and args[0] != "--angles" else os.environ.get("RASTER_ASSETS", "."))
    print(json.dumps(slope_numbers(folder / "spot" / "hmap.jpg"), indent=1))
    if "--angles" in args:
        print(json.dumps(normal_angles(folder, args[args.index("--angles") + 1:] or
                                       ("0.05/2", "0.09/3")), indent=1))
