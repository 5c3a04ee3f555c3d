"""The shadow knobs of the accuracy study and their error against exact visibility.

Knobs (each set on every shadowed light of the scene; a scene without one skips them):

================= ==========================================================================
shadow_resolution texels per side of each map: 256, 512, 1024, 2048, 4096
shadow_pcf        1, 2 (bilinear 2×2, the default), 3 (3×3 taps), 5 (5×5 taps)
shadow_bias       (bias, slope_bias) in texels: 0/0, 0.25/0.5, 0.5/1 (the default), 1/2, 2/4
================= ==========================================================================

Their reference is the scene as written (its own samples per pixel and visibility buffer) with
exact visibility instead of shadow maps: accuracy.reference.render_reference of the unchanged
scene - float64 shading (rasterizer.oracle.shade) of every covered sample, each shadowed
light's term times 1 or 0 from the ray cast of accuracy.visibility (Möller-Trumbore in float64
from the sample's float64 position to the light). So an image error of a shadow row is the
shadow maps' error (plus float32 shading's, < 1e-6 here).

Wrong share (`lit_wrong`): over every shadowed light and every covered sample the light reaches
at all (its geometric normal, on the side the camera sees, faces the light: n·l > 0; inside a
spot's outer cone - accuracy.visibility.reaches), the share whose binary state differs:
  map state   lit  <=>  the lit share of the taps (pcf×pcf, or bilinear-weighted 2×2) >= 1/2
              (rasterizer.tiles.lighting's lookup,
              same maps, taps and bias, evaluated in float64 NumPy by
              rasterizer.oracle.shade.shadow_factor at the sample's float64 position)
  exact state lit  <=>  no triangle strictly between the sample and the light (the ray cast).
The visibility buffer does not depend on the shadow knobs, so the exact states are computed
once (and cached with the reference) and every setting is scored on the same samples.
"""
from __future__ import annotations

import numpy as np

SHADOW_KNOBS = ("shadow_resolution", "shadow_pcf", "shadow_bias")
RESOLUTIONS = (256, 512, 1024, 2048, 4096)
PCFS = (1, 2, 3, 5)
BIASES = ((0.0, 0.0), (0.25, 0.5), (0.5, 1.0), (1.0, 2.0), (2.0, 4.0))
LIT_THRESHOLD = 0.5            # a sample counts as lit when this share of the taps or more is lit
EXACT_LABEL = "exact ray cast (reference)"


def shadowed(scene) -> list:
    """The lights with a shadow map these knobs set: not an area light's soft shadow (its knobs
    and reference are accuracy.area_shadow's)."""
    return [l for l in scene.lights.shadowed() if not l.soft]


def shadow_key(scene) -> tuple:
    return tuple((s.resolution, s.bias, s.slope_bias, s.pcf)
                 for s in (l.shadow for l in shadowed(scene)))


def shadow_settings(scene) -> list:
    return [{"light": type(l).__name__, "resolution": l.shadow.resolution, "bias": l.shadow.bias,
             "slope_bias": l.shadow.slope_bias, "pcf": l.shadow.pcf} for l in shadowed(scene)]


def apply_shadow(scene, knob, value):
    for l in shadowed(scene):
        if knob == "shadow_resolution":
            l.shadow.resolution = int(value)
        elif knob == "shadow_pcf":
            l.shadow.pcf = int(value)
        elif knob == "shadow_bias":
            l.shadow.bias, l.shadow.slope_bias = float(value[0]), float(value[1])
        else:
            raise ValueError(f"unknown knob {knob!r}")


def shadow_knob_settings(scene, knob) -> tuple[list, str | None]:
    if not shadowed(scene):
        return [], "no light with a shadow map"
    if knob == "shadow_resolution":
        return [(str(r), r) for r in RESOLUTIONS], None
    if knob == "shadow_pcf":
        return [(str(p), p) for p in PCFS], None
    return [(f"{b:g}/{s:g}", (b, s)) for b, s in BIASES], None


def exact_states(renderer, frame, clip) -> dict:
    """The exact lit/shadowed state of every covered sample of `frame` (rendered with its
    visibility buffer) under each shadowed light of the renderer's scene (see the module doc)."""
    from .visibility import occluded, reaches, sample_points
    p = renderer.prepared
    pos, tri, idx = sample_points(p, frame.visibility, clip)
    fn = p.face_normals.astype(np.float64)[tri]
    eye = np.asarray(frame.camera.eye, np.float64)
    side = np.where((fn * (eye - pos)).sum(axis=1) >= 0, 1.0, -1.0)[:, None]
    js, reached, lit = [], [], []
    for j, light in enumerate(renderer.scene.lights.all()):
        if light.shadow is None or light.soft:
            continue                      # an area light's soft shadow: area_shadow.exact_terms
        js.append(j)
        reached.append(reaches(light, pos, fn * side))
        lit.append(~occluded(light, pos, p.positions, p.faces, own=tri))
    n = len(idx)
    return {"sample_index": idx, "sample_pos": pos, "sample_tri": tri.astype(np.int64),
            "light_index": np.asarray(js, np.int64),
            "reached": np.asarray(reached, bool).reshape(len(js), n),
            "exact_lit": np.asarray(lit, bool).reshape(len(js), n)}


def map_lit(states, lights, maps, face_normals) -> np.ndarray:
    """(L, n) bool: the shadow maps' state of the same samples; maps = a renderer's
    shadow_maps.out (light table, maps, map table)."""
    from rasterizer.oracle.shade import shadow_factor
    from .visibility import _segments
    table, smap, sinfo = maps
    pos = states["sample_pos"]
    fn = np.asarray(face_normals, np.float64)[states["sample_tri"]]
    every = lights.all()
    out = []
    for j in states["light_index"]:
        d, _ = _segments(every[int(j)], pos, 1.0)
        cos_t = np.abs((fn * d).sum(axis=1))
        out.append(shadow_factor(pos, cos_t, table[int(j)], smap, sinfo) >= LIT_THRESHOLD)
    return np.asarray(out, bool).reshape(states["exact_lit"].shape)


def wrong_share(states, lit) -> float:
    """Share of the light-reached samples (pooled over the shadowed lights) whose state `lit`
    differs from the exact one."""
    reached = states["reached"]
    n = int(reached.sum())
    return int((reached & (lit != states["exact_lit"])).sum()) / n if n else 0.0
