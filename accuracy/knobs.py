"""The accuracy knobs: what each one changes on a loaded scene, the settings swept, the reference
configuration (every knob at its most accurate setting) and the sweep plan."""
from __future__ import annotations

import copy

from rasterizer.prepare.effects import unique_materials
from rasterizer.core.limits import MAX_SAMPLES_TOTAL

from .shadows import (SHADOW_KNOBS, apply_shadow, shadow_key, shadow_knob_settings,
                      shadow_settings)

KNOBS = ("samples", "shading", "filter", "interpolation", "coverage", "precision", "tessellation",
         "tangent_frame") + SHADOW_KNOBS
SHADING_RATES = ("sample", "pixel")
SAMPLES = (1, 4, 16, 64)
FILTERS = ("nearest", "bilinear", "trilinear", "anisotropic")
INTERPOLATIONS = ("perspective", "affine")
COVERAGES = ("fixed8", "fixed4", "float")
PRECISIONS = ("float32", "float64")
TESS_LEVELS = (0, 1, 2, 3, 4, 5)
TESS_BUDGETS = (8.0, 4.0, 2.0)
TANGENT_FRAMES = ("per_vertex", "per_pixel")
JOINT_SAMPLES = (1, 4, 16)
JOINT_FILTERS = ("bilinear", "trilinear", "anisotropic")
JOINT = "samples_x_filter"
THRESHOLD = 1.0 / 255.0
HEAT_GAIN = 8.0                 # heat maps show |error| x 8 (so 1/8 saturates)
DEPTH_JUMP = 0.10               # relative depth step that counts as a silhouette
REFERENCE_VERSION = 2           # bump when the reference recipe changes (invalidates caches)
SCHEMA = "raster.accuracy/1"
REFERENCE_SETTINGS = {
    "samples": 64,
    "filter": "bilinear",
    "interpolation": "perspective",
    "coverage": "fixed8",
    "precision": "float64",
    "shading": "sample",
    "tessellation": {"subdivisions": max(TESS_LEVELS), "budget_px": None},
    "tangent_frame": "per_pixel",
    "resolve": "box",
    "notes": "samples: 64-spp regular 8x8 grid, box resolve; filter: bilinear on every colour "
             "texture (64 bilinear samples = the pixel integral of the texture; trilinear would "
             "pre-filter each sample over a whole pixel again); precision: float64 NumPy shading "
             "(rasterizer.oracle.shade) of every covered sample, resolved in float64 and "
             "stored as float32; tessellation: uniform, the highest level swept (or the scene's, "
             "if higher); visibility: the exact fixed8 top-left-rule rasterizer; shadows: "
             "exact ray casts (accuracy.visibility), no shadow maps.",
}


def colour_textures(scene) -> list:
    out, seen = [], set()
    for o in scene.objects:
        m = o.material
        t = m.texture
        if (t is not None and m.color_source == "texture" and m.shader in ("color", "blinn_phong")
                and id(t) not in seen):
            seen.add(id(t))
            out.append(t)
    return out

def displacements(scene) -> list:
    return [m.displacement for m in unique_materials(scene)
            if getattr(m, "displacement", None) is not None and m.displacement.mode == "geometry"]

def tangent_materials(scene) -> list:
    from rasterizer.prepare.effects import material_effects
    n = len(scene.lights.points)
    return [m for m in unique_materials(scene) if material_effects(m, n).tangents]

def precision_of(scene) -> str:
    return getattr(scene.render, "precision", "float32") or "float32"

def config_key(scene) -> tuple:
    """Everything a knob can change, as a hashable tuple (equal tuple = same render)."""
    r = scene.render
    return (r.samples, r.shading, tuple(t.filter for t in colour_textures(scene)),
            r.interpolation, r.coverage, precision_of(scene),
            tuple((d.subdivisions, d.budget_px) for d in displacements(scene)),
            tuple(m.tangent_frame for m in tangent_materials(scene)), shadow_key(scene))

def settings_of(scene) -> dict:
    """The effective knob settings of a scene, JSON-friendly."""
    r = scene.render
    out = {"samples": r.samples, "shading": r.shading, "interpolation": r.interpolation,
           "coverage": r.coverage, "precision": precision_of(scene)}
    tex = colour_textures(scene)
    if tex:
        out["filter"] = {t.name: t.filter for t in tex}
    disp = displacements(scene)
    if disp:
        out["tessellation"] = [{"subdivisions": d.subdivisions, "budget_px": d.budget_px}
                               for d in disp]
    tm = tangent_materials(scene)
    if tm:
        out["tangent_frame"] = {m.name: m.tangent_frame for m in tm}
    sh = shadow_settings(scene)
    if sh:
        out["shadows"] = sh
    return out

def apply_knob(scene, knob, value):
    """Set one knob on a (copied) loaded scene."""
    if knob == "samples":
        scene.render.samples = int(value)
    elif knob == "shading":
        spp, rate = value
        scene.render.samples = int(spp)
        scene.render.shading = rate
    elif knob == "filter":
        for t in colour_textures(scene):
            t.filter = value
    elif knob == "interpolation":
        scene.render.interpolation = value
    elif knob == "coverage":
        scene.render.coverage = value
    elif knob == "precision":
        scene.render.precision = value
    elif knob == "tessellation":
        levels, budget = value
        for d in displacements(scene):
            d.subdivisions = int(levels)
            d.budget_px = budget
    elif knob == "tangent_frame":
        for m in tangent_materials(scene):
            m.tangent_frame = value
    elif knob in SHADOW_KNOBS:
        apply_shadow(scene, knob, value)
    else:
        raise ValueError(f"unknown knob {knob!r}")

def max_spp(scene) -> int:
    r = scene.render
    fit = [s for s in SAMPLES if r.width * r.height * s <= MAX_SAMPLES_TOTAL]
    return max(fit) if fit else 1

def knob_settings(scene, knob) -> tuple[list, str | None]:
    """[(label, value)] for a knob on this scene, or ([], reason it does not apply)."""
    if knob == "samples":
        top = max_spp(scene)
        return [(str(s), s) for s in SAMPLES if s <= top], None
    if knob == "shading":
        # the shading rate only exists with several samples: the scene's spp, or 4
        spp = scene.render.samples if scene.render.samples > 1 else 4
        return [(f"{spp}spp/{v}", (spp, v)) for v in SHADING_RATES], None
    if knob == "filter":
        if not colour_textures(scene):
            return [], "no colour textures"
        return [(f, f) for f in FILTERS], None
    if knob == "interpolation":
        return [(v, v) for v in INTERPOLATIONS], None
    if knob == "coverage":
        return [(v, v) for v in COVERAGES], None
    if knob == "precision":
        return [(v, v) for v in PRECISIONS], None
    if knob == "tessellation":
        if not displacements(scene):
            return [], "no material with geometric displacement"
        top = reference_levels(scene)
        return ([(f"subdiv={k}", (k, None)) for k in TESS_LEVELS]
                + [(f"budget={b:g}px", (top, b)) for b in TESS_BUDGETS]), None
    if knob == "tangent_frame":
        if not tangent_materials(scene):
            return [], "no material with a normal map or bump (no tangent frame)"
        return [(v, v) for v in TANGENT_FRAMES], None
    if knob in SHADOW_KNOBS:
        return shadow_knob_settings(scene, knob)
    raise ValueError(f"unknown knob {knob!r}; allowed: {', '.join(KNOBS)}")

def reference_levels(scene) -> int:
    return max([max(TESS_LEVELS)] + [d.subdivisions for d in displacements(scene)])

def reference_scene(scene):
    """A deep copy of a loaded scene with every knob at its most accurate setting (the colour is
    computed by render_reference, which does the float64 shading in chunks)."""
    ref = copy.deepcopy(scene)
    apply_knob(ref, "samples", max_spp(scene))
    apply_knob(ref, "filter", REFERENCE_SETTINGS["filter"])
    apply_knob(ref, "interpolation", REFERENCE_SETTINGS["interpolation"])
    apply_knob(ref, "coverage", REFERENCE_SETTINGS["coverage"])
    apply_knob(ref, "tessellation", (reference_levels(scene), None))
    apply_knob(ref, "tangent_frame", REFERENCE_SETTINGS["tangent_frame"])
    ref.render.precision = "float64"
    ref.render.shading = "sample"
    return ref

def plan_sweep(base, knobs) -> tuple[list, dict]:
    """[(knob, label, [(knob, value), ...])] and {knob: reason skipped}."""
    plan, skipped = [("baseline", "as written", [])], {}
    for k in knobs:
        settings, why = knob_settings(base, k)
        if why:
            skipped[k] = why
            continue
        plan += [(k, lab, [(k, val)]) for lab, val in settings]
    if "samples" in knobs and "filter" in knobs and colour_textures(base):
        top = max_spp(base)
        plan += [(JOINT, f"{s}/{f}", [("samples", s), ("filter", f)])
                 for s in JOINT_SAMPLES if s <= top for f in JOINT_FILTERS]
    return plan, skipped
