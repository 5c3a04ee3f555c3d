"""Our side of each workload: scene construction (GAMES101 scene files + overrides, UV spheres
matching the peer's, the procedural effect-cost scene)."""
import copy
import math
from pathlib import Path

import yaml

SPOT_OBJ = "spot/spot_triangulated_good.obj"


def sphere_stacks(n_tris: float) -> int:
    """The peer's UV-sphere size rule: stacks s, slices 2s, 4·s·(s−1) triangles ≈ n_tris."""
    return max(2, int(round((1.0 + math.sqrt(1.0 + float(n_tris))) / 2.0)))


def sphere_triangles(n_tris: float) -> int:
    s = sphere_stacks(n_tris)
    return 4 * s * (s - 1)


def find_assets(repo: Path, extra=()):
    """The folder holding spot/ (extra --assets dirs, RASTER_ASSETS, ../shared/assets), or None
    (rasterizer.scene.asset_paths.find_asset_folder, the one asset search)."""
    from rasterizer.scene.asset_paths import find_asset_folder
    return find_asset_folder(SPOT_OBJ, "spot/spot_texture.png", extra=extra,
                             fallbacks=[repo.parent / "shared" / "assets"])


def games101(repo, shader, width, height, spp, assets):
    """scenes/games101/<shader>.yaml with --set style overrides for size and samples."""
    import rasterizer
    path = repo / "scenes" / "games101" / f"{shader}.yaml"
    ov = [f"render.width={width}", f"render.height={height}", f"render.samples={spp}"]
    if spp > 1:
        ov.append("render.shading=pixel")   # MSAA like the peer: shade once per pixel/triangle
    return rasterizer.load_scene(str(path), overrides=ov, assets=[str(assets)])


def sphere(repo, n_tris, width, height, spp=1, shader="phong"):
    """The peer's --sphere scene: unit UV sphere under M = R_y(140°)·S(2.5), eye (0,0,10), the
    GAMES101 lights and Blinn-Phong material (scenes/games101/phong.yaml with the mesh swapped)."""
    import rasterizer
    data = yaml.safe_load((repo / "scenes" / "games101" / f"{shader}.yaml").read_text())
    s = sphere_stacks(n_tris)
    data["render"].update(width=int(width), height=int(height), samples=int(spp))
    mat = next(iter(data["materials"]))
    data["objects"] = [{"name": "sphere",
                        "primitive": {"type": "uv_sphere", "radius": 1.0, "segments": 2 * s, "rings": s},
                        "transform": {"rotate": [0, 140, 0], "scale": 2.5},
                        "material": mat}]
    return rasterizer.load_scene(data)


def tiny(width=128, height=128):
    """Asset-free small scene (quick runs and tests when Spot is missing)."""
    import rasterizer
    return rasterizer.load_scene({
        "render": {"width": width, "height": height, "samples": 1, "background": [0, 0, 0],
                   "color_space": "linear"},
        "camera": {"eye": [0, 0, 10], "target": [0, 0, 0], "fov": 45, "near": 0.1, "far": 50},
        "lights": {"ambient": 20, "points": [{"position": [20, 20, 30], "intensity": 500}]},
        "materials": {"m": {"shader": "blinn_phong", "color": [0.58, 0.47, 0.36], "ka": 0.005,
                            "ks": 0.7937, "shininess": 150}},
        "objects": [{"primitive": {"type": "uv_sphere", "radius": 2.5, "segments": 32, "rings": 16},
                     "material": "m"}],
    })


# ---------------------------------------------------------------- effect-cost scene (procedural)

EFFECT_BASE = {
    "render": {"width": 1280, "height": 720, "samples": 1, "background": [0.02, 0.02, 0.03],
               "color_space": "srgb", "cull": "back"},
    "camera": {"eye": [0, 0.4, 4.2], "target": [0, 0, 0], "fov": 40, "near": 0.1, "far": 50},
    "lights": {"ambient": 0.3, "points": [{"position": [-4, 4, 4], "intensity": 50}]},
    "textures": {},
    "materials": {"m": {"shader": "blinn_phong", "color": [0.7, 0.55, 0.35], "ka": 0.05,
                        "ks": 0.5, "shininess": 60}},
    "objects": [{"name": "sphere",
                 "primitive": {"type": "uv_sphere", "radius": 1.3, "segments": 64, "rings": 32},
                 "material": "m"}],
}


def _texture(d):
    d["textures"]["albedo"] = {"type": "checker", "size": 1024, "scale": 16,
                               "colors": [[0.8, 0.6, 0.3], [0.25, 0.15, 0.08]],
                               "filter": "bilinear", "wrap": "repeat"}
    d["materials"]["m"]["color"] = "albedo"


def _normal_map(d, fallback=False):
    d["textures"]["nmap"] = ({"type": "noise", "size": 512, "scale": 12, "colors": [[0.44, 0.44, 1.0],
                                                                                  [0.56, 0.56, 1.0]]}
                             if fallback else {"type": "bricks_normal", "size": 1024, "scale": 8})
    d["textures"]["nmap"].update(filter="bilinear", wrap="repeat")
    d["materials"]["m"]["normal_map"] = {"texture": "nmap", "space": "tangent", "strength": 1.0}


def _height(d):
    d["textures"].setdefault("height", {"type": "noise", "size": 512, "scale": 10, "seed": 3,
                                        "octaves": 4, "filter": "bilinear", "wrap": "repeat"})


def _bump(d):
    _height(d)
    d["materials"]["m"]["bump"] = {"texture": "height", "kh": 0.2, "kn": 0.1}


def _displacement(d):
    _height(d)
    d["materials"]["m"]["displacement"] = {"texture": "height", "scale": 0.05, "mode": "geometry",
                                           "subdivisions": 3}


def _spp4(d):
    d["render"]["samples"] = 4
    d["render"]["shading"] = "pixel"


def _lights(d):
    d["lights"]["points"] += [{"position": [5, 1, 2], "intensity": [8, 10, 16]},
                              {"position": [0, 4, -5], "intensity": [14, 18, 28]}]


# (row name, edit, fallback edit or None); applied cumulatively
EFFECT_STEPS = [
    ("base: blinn_phong, 1 light", None, None),
    ("+ texture (checker 1024², bilinear)", _texture, None),
    ("+ normal map (tangent space)", _normal_map, lambda d: _normal_map(d, fallback=True)),
    ("+ bump (kh, kn)", _bump, None),
    ("+ displacement (geometry, 3 subdivisions)", _displacement, None),
    ("+ 4 spp", _spp4, None),
    ("+ 2 more lights", _lights, None),
]


def effect_scenes():
    """Yield (name, scene or None, note) cumulatively; a step whose keys the loader rejects is
    skipped with the loader's message and left out of the following rows."""
    import rasterizer
    from rasterizer.core.errors import SceneError
    d = copy.deepcopy(EFFECT_BASE)
    for name, edit, fallback in EFFECT_STEPS:
        note = None
        trial = copy.deepcopy(d)
        if edit is not None:
            edit(trial)
        try:
            sc = rasterizer.load_scene(copy.deepcopy(trial))
        except SceneError as e:
            if fallback is None:
                yield name, None, f"skipped: scene schema rejected it ({e})"
                continue
            trial = copy.deepcopy(d)
            fallback(trial)
            try:
                sc = rasterizer.load_scene(copy.deepcopy(trial))
                note = f"fallback texture ({str(e)[:80]})"
            except SceneError as e2:
                yield name, None, f"skipped: scene schema rejected it ({e2})"
                continue
        d = trial
        yield name, sc, note
