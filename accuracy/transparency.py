"""The transparency knob of the accuracy study and its reference.

Knob `transparency` (scenes with an alpha_mode blend material; render.transparency and
render.k_buffer): exact (every fragment in front of the opaque surface sorted per sample),
k_buffer with K = 1, 2, 4, 8 (the K nearest sorted, the rest merged into one layer behind them),
weighted (McGuire and Bavoil 2013's weighted blended OIT: no sort).

Its reference is the scene as written with render.transparency exact, rendered by the renderer
itself (float32 shading: the exact composite is the renderer's own rule, so an error of a row is
what the cheaper method changes, nothing else). The converged float64 reference does not
composite blend materials, so in a scene with one the other knobs are skipped.
"""
from __future__ import annotations

import time

import numpy as np

TRANSPARENCY_KNOBS = ("transparency",)
K_SIZES = (1, 2, 4, 8)
EXACT_LABEL = "exact (reference)"


def blends(scene) -> bool:
    return any(o.material.alpha_mode == "blend" for o in scene.objects)


def transparency_key(scene) -> tuple:
    r = scene.render
    return (r.transparency, r.k_buffer) if blends(scene) else ()


def transparency_settings(scene) -> dict | None:
    r = scene.render
    return {"method": r.transparency, "k_buffer": r.k_buffer} if blends(scene) else None


def apply_transparency(scene, value):
    method, k = value
    scene.render.transparency = method
    scene.render.k_buffer = int(k)


def transparency_knob_settings(scene) -> tuple[list, str | None]:
    if not blends(scene):
        return [], "no alpha_mode blend material"
    k0 = scene.render.k_buffer
    return ([("exact", ("exact", k0))] + [(f"k_buffer{k}", ("k_buffer", k)) for k in K_SIZES]
            + [("weighted", ("weighted", k0))]), None


def exact_reference(scene, threads=None) -> dict:
    """The scene as written with render.transparency exact: colour, triangle and object ids and
    depth of each pixel (the arrays of accuracy.reference), and its render time."""
    import copy

    import rasterizer as rz
    sc = copy.deepcopy(scene)
    apply_transparency(sc, ("exact", sc.render.k_buffer))
    R = rz.Renderer(sc, aovs=("triangle_id", "depth"))
    R.render(threads=threads)                       # warm-up (JIT, buffers)
    t0 = time.perf_counter()
    f = R.render(threads=threads)
    secs = time.perf_counter() - t0
    tid = f.aovs["triangle_id"]
    tri_obj = np.asarray(R.prepared.tri_obj)
    obj = np.where(tid > 0, tri_obj[np.maximum(tid, 1) - 1] + 1, 0).astype(np.int32)
    return {"color": f.color.copy(), "triangle_id": tid, "object_id": obj,
            "depth": f.aovs["depth"], "seconds": secs}
