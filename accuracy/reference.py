"""The converged reference image of a scene: exact visibility, float64 NumPy shading of every
covered sample (rasterizer.oracle.shade), box-resolved in float64; cached on disk by a key over
the scene data, overrides, size, recipe version and asset files."""
from __future__ import annotations

import hashlib
import json
import os
import time
from pathlib import Path

import numpy as np

from rasterizer.core.atomic import write_file
from rasterizer.frame.output import to_jsonable

from .knobs import REFERENCE_SETTINGS, REFERENCE_VERSION, precision_of, unique_materials

def render_reference(ref_scene, chunk=1 << 20) -> dict:
    """Render a reference scene: the fast exact visibility pass, then float64 NumPy shading
    (rasterizer.oracle.shade.shade_samples) of every covered sample in chunks of `chunk`
    samples (the renderer's own float64 path shades all samples at once, which needs tens of
    GB at 700x700x64), box-resolved in float64.

    Lights: every type (rasterizer.oracle.shade.light_terms); a shadowed light's shadow is
    the exact ray cast of accuracy.visibility (a sample is lit by it when no triangle lies
    between the sample and the light), never a shadow map; a soft-shadowed area light's terms
    are the converged Monte Carlo estimate with a ray cast per light sample
    (accuracy.area_shadow.exact_terms: 4,096+ rays per covered sample, so keep such a
    scene's reference small).

    -> {"color" (H,W,3) float32 linear, "triangle_id" (H,W) int32, "object_id" (H,W) int32
    (-1 = background), "depth" (H,W) float32, "seconds"}, plus, with shadowed lights, the
    exact states of the covered samples (accuracy.shadows.exact_states: "sample_index",
    "sample_pos", "sample_tri", "light_index", "reached", "exact_lit").
    """
    from rasterizer.tiles.visibility import zkey_to_depth
    from rasterizer.tiles.lighting import needs_table
    from rasterizer.oracle.shade import shade_samples
    from rasterizer.frame.renderer import Renderer
    t0 = time.perf_counter()
    r = ref_scene.render
    W, H, S = r.width, r.height, r.samples
    wanted = precision_of(ref_scene)
    r.precision = "float32"                  # visibility + AOVs from the fast path
    try:
        R = Renderer(ref_scene, aovs=("triangle_id", "depth"))
        frame = R.render()
    finally:
        r.precision = wanted
    tid = frame.aovs["triangle_id"].copy()
    depth = frame.aovs["depth"].copy()
    ps = R.prepared
    view, proj, eye = R.matrices()
    clip = R.clip_coords(proj @ view)
    tri = frame.visibility.tri_id.reshape(-1)
    zkey = frame.visibility.zkey.reshape(-1)
    covered = np.flatnonzero(tri > 0).astype(np.int64)
    mat = ps.tri_mat[tri[covered] - 1]
    vis_all, states = None, {}
    if needs_table(ref_scene.lights):
        from .shadows import exact_states
        states = exact_states(R, frame, clip)
        vis_all = {int(j): lit.astype(np.float64)
                   for j, lit in zip(states.get("light_index", []), states.get("exact_lit", []))}
    from .area_shadow import exact_terms
    soft = exact_terms(ref_scene, R.prepared)     # soft-shadowed area lights: ray-cast MC
    acc = np.zeros((W * H, 3), np.float64)
    count = np.zeros(W * H, np.float64)
    cam = ref_scene.camera
    for plan in ps.plans:
        sub = covered[mat == plan.index]
        for k in range(0, sub.shape[0], chunk):
            part = sub[k: k + chunk]
            if plan.effects.shader == "depth":
                d = zkey_to_depth(zkey[part], cam)
                g = np.clip(1.0 - (d - cam.near) / (cam.far - cam.near), 0.0, 1.0)
                rgb = np.repeat(g[:, None], 3, axis=1)
            else:
                vis = None
                if vis_all is not None:      # covered == states["sample_index"] (both sorted)
                    at = np.searchsorted(covered, part)
                    vis = {j: v[at] for j, v in vis_all.items()}
                if soft:
                    vis = dict(vis or {}, **soft)
                rgb = shade_samples(ps, plan, tri, part, clip, eye, visibility=vis)
            pix = part // S
            for c in range(3):
                acc[:, c] += np.bincount(pix, weights=rgb[:, c], minlength=W * H)
            count += np.bincount(pix, minlength=W * H)
    bg = np.asarray(r.background, np.float64)
    acc += (S - count)[:, None] * bg[None, :]
    color = (acc / S).reshape(H, W, 3).astype(np.float32)
    obj = np.where(tid > 0, ps.tri_obj[np.maximum(tid, 1) - 1], -1).astype(np.int32)
    out = {"color": color, "triangle_id": tid.astype(np.int32), "object_id": obj,
           "depth": depth.astype(np.float32), "seconds": time.perf_counter() - t0}
    out.update(states)
    return out

def asset_files(scene) -> list:
    files = set()
    for o in scene.objects:
        if not str(o.source).startswith("primitive:"):
            files.add(str(o.source))
    for m in unique_materials(scene):
        for t in [m.texture] + [getattr(getattr(m, k, None), "texture", None)
                                for k in ("normal_map", "bump", "displacement")]:
            if t is not None and getattr(t, "path", None) is not None:
                files.add(str(t.path))
    out = []
    for f in sorted(files):
        try:
            st = os.stat(f)
            out.append([f, st.st_size, st.st_mtime_ns])
        except OSError:
            out.append([f, None, None])
    return out

def reference_key(scene, overrides=(), exact_visibility=False) -> str:
    """Cache key of a scene's reference image (hex SHA-256); exact_visibility: of the scene as
    written with exact shadows (the shadow knobs' reference) instead of the converged one."""
    from rasterizer import __version__
    r = scene.render
    doc = {"data": to_jsonable(scene.data), "overrides": list(overrides),
           "size": [r.width, r.height], "reference_version": REFERENCE_VERSION,
           "reference": to_jsonable(REFERENCE_SETTINGS), "rasterizer": __version__,
           "assets": asset_files(scene)}
    if exact_visibility:
        doc["reference"] = "exact visibility, as written"
    blob = json.dumps(doc, sort_keys=True, default=str).encode()
    return hashlib.sha256(blob).hexdigest()

def default_cache_dir() -> Path:
    import platformdirs
    return Path(platformdirs.user_cache_dir("raster")) / "accuracy"

ARRAYS = ("color", "triangle_id", "object_id", "depth")
STATE_ARRAYS = ("sample_index", "sample_pos", "sample_tri", "light_index", "reached", "exact_lit")


def load_cached(path: Path):
    try:
        with np.load(path, allow_pickle=False) as z:
            out = {k: z[k].copy() for k in ARRAYS}
            out.update({k: z[k].copy() for k in STATE_ARRAYS if k in z.files})
            if "seconds" in z.files:
                out["seconds"] = float(z["seconds"])
            return out
    except Exception:  # noqa: BLE001 - a broken cache file is just a miss
        return None

def save_cached(path: Path, ref: dict):
    path.parent.mkdir(parents=True, exist_ok=True)
    arrays = {k: ref[k] for k in ARRAYS + STATE_ARRAYS if k in ref}
    if ref.get("seconds") is not None:
        arrays["seconds"] = np.float64(ref["seconds"])
    write_file(path, lambda t: np.savez_compressed(t, **arrays))
