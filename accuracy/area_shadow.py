"""An area light's soft shadow against its exact value: converged float64 Monte Carlo with a ray
cast per light sample.

Reference (`soft_reference`): the stratified estimate of accuracy.area.mc_terms - the same
Blinn-Phong integrands, diffuse ∫_P V max(0, n·l) dl and specular ∫_P V max(0, n·h)^p
[n·l > 0] dl - where V = 0 for a light sample y_s the shading point x does not see: a
triangle strictly between x and y_s (accuracy.visibility.segments_blocked: the exact
Möller-Trumbore test in float64 of accuracy.visibility.occluded, the point's own triangle
skipped). Every point gets k0² = 4,096 stratified samples; a point whose diffuse standard error
(from neighbouring strata) is above 1/1024 of its value (values under 1e-3 of the largest count
as that) is estimated again with (2 k0)² = 16,384, and the achieved error is reported. The
study reports the diffuse term: its shadow is what the knobs change (the specular term's error
is dominated by the LTC fit's, accuracy.area).

Study (`area_shadow_study`, `raster accuracy --analytic`): scenes/softbox.yaml's softbox alone
(3 × 2, 0.3 above Spot's back, facing down) over Spot on the floor, at a small size, 1 spp.
Each covered sample (position and triangle from the frame's visibility buffer, recomputed in
float64 as accuracy.visibility.sample_points does; the face normal on the side the camera sees)
is shaded by the renderer's own kernel (rasterizer.tiles.area_light.shade_area, kd = 1, radiance
1, with the frame's shadow maps) and by the reference. Per setting of the soft-shadow knobs -
maps (n of the n × n grid), resolution, bias - the rows give the diffuse error relative to the
reference's RMS over all samples and over the penumbra (samples whose reference lit share
E/E_unshadowed is in (0.02, 0.98)), the max error, and the frame time with the maps rendered
again (the knobs' cost) and reused.
"""
from __future__ import annotations

import copy
import time
from pathlib import Path

import numpy as np

MAPS = (1, 2, 4, 8)
RESOLUTIONS = (256, 512, 1024, 2048)
BIASES = ((0.25, 0.5), (0.5, 1.0), (1.0, 2.0))
BASE = {"maps": 4, "resolution": 512, "bias": 0.5, "slope_bias": 1.0}
PENUMBRA = (0.02, 0.98)


def soft_reference(light, pos, n, v, shininess, bvh, eps, own=None, k0=64, tol=1.0 / 1024):
    """(diffuse, specular, samples per point (n,), largest relative standard error) float64 of
    the soft-shadowed light at points pos (see the module docstring); bvh, eps: of
    accuracy.visibility.build_bvh and its hit rule."""
    from .area import mc_terms
    from .visibility import segments_blocked
    pos = np.asarray(pos, np.float64)
    own = np.full(len(pos), -1, np.int64) if own is None else np.asarray(own, np.int64)

    def run(sel, k, seed):
        def blocked(part, y):
            return segments_blocked(bvh, pos[sel][part], y, eps, own[sel][part])
        return mc_terms(light, pos[sel], n[sel], v[sel], shininess, k, seed, blocked)

    every = np.arange(len(pos))
    d, s, se = run(every, k0, 0)
    samples = np.full(len(pos), k0 * k0, np.int64)

    def rel(d, s, se):
        scale = np.maximum(d, 1e-3 * max(d.max(), 1e-300))
        return se[0] / np.where(scale > 0, scale, 1.0)
    again = np.flatnonzero(rel(d, s, se) > tol)
    if again.size:
        d2, s2, se2 = run(again, 2 * k0, 1)
        d[again], s[again], se[:, again] = d2, s2, se2
        samples[again] = 4 * k0 * k0
    return d, s, samples, float(rel(d, s, se).max()) if len(pos) else 0.0


def exact_terms(scene, prepared) -> dict:
    """{index in scene.lights.all(): terms(pos, n, v, shininess, triangles) -> (diffuse,
    specular) (radiance 1)} for each soft-shadowed area light: soft_reference over the prepared
    geometry (rasterizer.oracle.shade.shade_samples' `visibility` entries)."""
    every = scene.lights.all()
    lights = {j: l for j, l in enumerate(every)
              if l.soft and l.shadow is not None}
    if not lights:
        return {}
    from .visibility import EPS_REL, build_bvh
    P = prepared.positions.astype(np.float64)
    size = float(np.linalg.norm(P.max(axis=0) - P.min(axis=0))) if len(P) else 1.0
    bvh = build_bvh(P, prepared.faces)

    def terms(light):
        unit = copy.deepcopy(light)
        unit.radiance = np.ones(3)

        def f(pos, n, v, shininess, tri):
            d, s, _, _ = soft_reference(unit, pos, n, v, shininess, bvh,
                                        EPS_REL * size + 1e-12, tri)
            return d, s
        return f
    return {j: terms(l) for j, l in lights.items()}


def study_scene(width, height, shadow):
    """scenes/softbox.yaml with its softbox only, soft-shadowed by `shadow` (AreaShadow keys)."""
    import rasterizer
    repo = Path(__file__).resolve().parent.parent
    sc = rasterizer.load_scene(str(repo / "scenes" / "softbox.yaml"),
                               overrides=[f"render.width={width}", f"render.height={height}",
                                          "render.samples=1"])
    sc = copy.deepcopy(sc)
    box = sc.lights.areas[0]
    box.shadow = rasterizer.AreaShadow(**shadow)
    sc.lights.areas = [box]
    return sc


def kernel_diffuse(renderer, pos, n, tri, eye):
    """The renderer's area-light kernel's diffuse term at points pos with normals n (kd = 1,
    radiance 1, the renderer's current shadow maps) -> float64 (n,)."""
    from rasterizer.tiles.area_light import AREA_ROWS, shade_area
    table, smap, sinfo = renderer.shadow_maps.out
    tab = table.copy()
    tab[:, 7:10] = 1.0                   # LX_R..LX_B: radiance 1
    f32 = np.float32
    m = len(pos)
    P = np.ascontiguousarray(np.asarray(pos, f32).T)
    N = np.ascontiguousarray(np.asarray(n, f32).T)
    fn = np.ascontiguousarray(renderer.prepared.face_normals, f32)
    f = np.ascontiguousarray(tri, np.int64)
    e = np.asarray(eye, f32)
    rgb = np.zeros((3, m), f32)
    shade_area(m, P, N, f, fn, np.ones((3, m), f32), None, f32(1), tab, e, smap, sinfo,
               np.zeros((12, m), f32), np.zeros((AREA_ROWS, m), f32), rgb)
    return rgb[0].astype(np.float64)


def _points(R, frame):
    from .visibility import sample_points
    view, proj, _ = R.matrices(frame.camera)
    clip = R.clip_coords(proj @ view)
    pos, tri, _ = sample_points(R.prepared, frame.visibility, clip)
    eye = np.asarray(frame.camera.eye, np.float64)
    fn = R.prepared.face_normals.astype(np.float64)[tri]
    fn /= np.linalg.norm(fn, axis=1, keepdims=True)
    side = np.where((fn * (eye - pos)).sum(axis=1) >= 0, 1.0, -1.0)[:, None]
    v = eye - pos
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    return pos, fn * side, v, tri, eye


def _frame_ms(R, frames, reuse):
    out = []
    for _ in range(frames):
        if not reuse:
            R.shadow_maps.invalidate()
        out.append(R.render().stats["timings"]["frame"] * 1e3)
    return float(np.median(out))


def settings(fast=False) -> list:
    """[(knob, label, AreaShadow keys)] of the sweep: each knob from BASE."""
    maps = (1, 2, 4) if fast else MAPS
    res = (256, 512) if fast else RESOLUTIONS
    out = [("maps", f"{m}×{m}", dict(BASE, maps=m)) for m in maps]
    out += [("resolution", str(r), dict(BASE, resolution=r)) for r in res if r != BASE["resolution"]]
    if not fast:
        out += [("bias", f"{b:g}/{s:g}", dict(BASE, bias=b, slope_bias=s)) for b, s in BIASES
                if (b, s) != (BASE["bias"], BASE["slope_bias"])]
    return out


def area_shadow_study(width=64, height=64, frames=3, fast=False) -> dict:
    """The soft-shadow knobs against the ray-cast Monte Carlo reference (module docstring)."""
    from rasterizer.frame.renderer import Renderer
    from .visibility import EPS_REL, build_bvh
    base = Renderer(study_scene(width, height, BASE))
    frame = base.render(visibility=True)
    pos, n, v, tri, eye = _points(base, frame)
    p = base.prepared
    light = base.scene.lights.areas[0]
    unit = copy.deepcopy(light)
    unit.radiance = np.ones(3)
    shin = 1.0                           # the diffuse term does not depend on it
    P = p.positions.astype(np.float64)
    size = float(np.linalg.norm(P.max(axis=0) - P.min(axis=0)))
    t0 = time.perf_counter()
    bvh = build_bvh(P, p.faces)
    k0 = 32 if fast else 64
    d_ref, s_ref, samples, rse = soft_reference(unit, pos, n, v, shin, bvh,
                                                EPS_REL * size + 1e-12, tri, k0=k0)
    t_ref = time.perf_counter() - t0
    from rasterizer.prepare.area_lights import area_terms
    d_open = area_terms(unit, pos, n, v, shin)[0]          # exact, unshadowed
    share = np.where(d_open > 0, d_ref / np.where(d_open > 0, d_open, 1.0), 1.0)
    pen = (share > PENUMBRA[0]) & (share < PENUMBRA[1])
    scale = max(float(np.sqrt(np.mean(d_ref ** 2))), 1e-30)
    rows = []
    for knob, label, keys in settings(fast):
        R = Renderer(study_scene(width, height, keys))
        R.render()
        d = kernel_diffuse(R, pos, n, tri, eye)
        err = d - d_ref
        rows.append({"knob": knob, "setting": label, "maps": keys["maps"] ** 2,
                     "resolution": keys["resolution"], "bias": keys["bias"],
                     "slope_bias": keys["slope_bias"],
                     "diffuse_rel_rms": float(np.sqrt(np.mean(err ** 2))) / scale,
                     "penumbra_rel_rms": (float(np.sqrt(np.mean(err[pen] ** 2))) / scale
                                          if pen.any() else 0.0),
                     "diffuse_rel_max": float(np.abs(err).max()) / scale,
                     "maps_rendered_ms": _frame_ms(R, frames, False),
                     "maps_reused_ms": _frame_ms(R, frames, True)})
    return {"scene": f"scenes/softbox.yaml, softbox only, {width}×{height}, 1 spp",
            "points": int(len(pos)), "penumbra_points": int(pen.sum()),
            "mc_samples": [int(samples.min()), int(samples.max())], "mc_rel_se": rse,
            "reference_s": t_ref, "rows": rows}


def markdown(st) -> list:
    if not st:
        return []
    out = [f"**Area light soft shadow** ({st['scene']}; {st['points']} samples, "
           f"{st['penumbra_points']} in the penumbra) vs float64 Monte Carlo with a ray cast per "
           f"light sample ({st['mc_samples'][0]}–{st['mc_samples'][1]} stratified samples per "
           f"point, largest relative standard error {st['mc_rel_se']:.1e}, "
           f"{st['reference_s']:.0f} s): diffuse error relative to the reference's RMS\n",
           "| knob | setting | maps | resolution | bias | diffuse RMS | penumbra RMS | max | "
           "frame, maps rendered (ms) | frame, maps reused (ms) |",
           "|---|---|---:|---:|---|---:|---:|---:|---:|---:|"]
    for r in st["rows"]:
        out.append(f"| {r['knob']} | {r['setting']} | {r['maps']} | {r['resolution']} | "
                   f"{r['bias']:g}/{r['slope_bias']:g} | {r['diffuse_rel_rms']:.4f} | "
                   f"{r['penumbra_rel_rms']:.4f} | {r['diffuse_rel_max']:.3f} | "
                   f"{r['maps_rendered_ms']:.1f} | {r['maps_reused_ms']:.1f} |")
    out.append("")
    return out
