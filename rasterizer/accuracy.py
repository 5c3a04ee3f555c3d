"""What accuracy costs in time: sweep the renderer's accuracy knobs against a converged reference.

    result = rasterizer.accuracy.study("scenes/checker_plane.yaml", knobs=["samples", "filter"],
                                       out_dir="accuracy-checker_plane", frames=5)

Each knob is swept one setting at a time from a **baseline** (the scene as written); every setting
is timed like the benchmarks (one Renderer per setting, one untimed warm-up frame so JIT compile or
cache load is excluded, then ``frames`` timed frames, median of ``frame.stats["timings"]["frame"]``)
and compared with a **reference** render in which every knob is at its most accurate setting:

============== ======================================================================================
knob           settings swept (reference setting last where it is one of them)
============== ======================================================================================
samples        1, 4, 16, 64 spp (render.samples). Patterns: D3D standard 4/8/16 (1/16-px grid),
               regular 8×8 grid for 64 (rasterizer.samples). Reference: 64.
filter         nearest, bilinear, trilinear on every colour texture (Texture.filter). Reference:
               bilinear **at 64 spp** (see below). Skipped without colour textures.
interpolation  perspective, affine (render.interpolation). Reference: perspective.
coverage       fixed8, fixed4, float (render.coverage: int64 edge functions on 8 / 4 sub-pixel
               bits with the top-left rule, or float32 edge functions without a tie rule).
               Reference: fixed8.
precision      float32 (Numba kernels), float64 (NumPy, rasterizer.reference_shade).
               Reference: float64.
tessellation   displacement.subdivisions 0..5 (uniform) and budget_px 8/4/2 (adaptive, at most 5
               levels); only materials with geometric displacement. Reference: 5 levels uniform.
tangent_frame  per_vertex, per_pixel (materials with a normal map / bump). Reference: per_pixel.
============== ======================================================================================

plus a joint sweep samples × filter (1/4/16 spp × bilinear/trilinear) when there are textures.

Why bilinear (not trilinear) in the reference: the quantity a pixel should show is the integral of
the (bilinearly reconstructed) texture over the pixel's footprint. 64 box-resolved samples of a
*bilinear* lookup estimate exactly that integral. Trilinear mip-mapping already pre-filters each
lookup over a whole-pixel footprint (its LOD comes from the per-pixel uv derivatives, not the
per-sample spacing), so 64 trilinear samples integrate a blurred texture over the pixel a second
time: the result converges to the integral of the texture convolved with an extra ≈ 1-2 pixel box,
i.e. an over-blurred image. `checker_filter_study` measures this against an analytic checkerboard.

Error metrics are computed in linear space on the clamped [0, 1] image (``color · 2^exposure``):
RMSE, PSNR (peak 1), max abs error, share of pixels whose max channel error exceeds 1/255, and an
edge-only RMSE over the pixels within 1 px of a silhouette. Silhouettes come from the reference's
triangle_id AOV: neighbouring pixels whose triangle differs *and* one is background, they belong to
different objects, or their depths differ by more than 10 % (a depth discontinuity). Plain
triangle-id changes inside a smooth mesh are not silhouettes (they would mark most of a fine mesh).

The reference image is cached per scene (key: SHA-256 of the scene's validated data, the overrides,
the image size, the reference recipe version and the size/mtime of the asset files) in the user
cache dir (platformdirs) or ``cache_dir``. The analytic references (`coverage_area_study`,
`shared_edge_double_hits`, `checker_filter_study`, `uv_interpolation_study`,
`displaced_sphere_study`) need no reference image; they are reported with ``analytic=True``.
"""
from __future__ import annotations

import copy
import hashlib
import json
import math
import os
import re
import tempfile
import time
from pathlib import Path

import numpy as np

from .limits import MAX_SAMPLES_TOTAL

__all__ = [
    "KNOBS", "REFERENCE_SETTINGS", "study", "image_metrics", "silhouette_mask", "render_reference",
    "reference_scene", "coverage_area_study", "shared_edge_double_hits", "checker_filter_study",
    "uv_interpolation_study", "displaced_sphere_study", "analytic_studies", "pareto_front",
    "markdown_table", "analytic_markdown",
]

KNOBS = ("samples", "shading", "filter", "interpolation", "coverage", "precision", "tessellation",
         "tangent_frame")
SHADING_RATES = ("sample", "pixel")
SAMPLES = (1, 4, 16, 64)
FILTERS = ("nearest", "bilinear", "trilinear")
INTERPOLATIONS = ("perspective", "affine")
COVERAGES = ("fixed8", "fixed4", "float")
PRECISIONS = ("float32", "float64")
TESS_LEVELS = (0, 1, 2, 3, 4, 5)
TESS_BUDGETS = (8.0, 4.0, 2.0)
TANGENT_FRAMES = ("per_vertex", "per_pixel")
JOINT_SAMPLES = (1, 4, 16)
JOINT_FILTERS = ("bilinear", "trilinear")
JOINT = "samples_x_filter"
THRESHOLD = 1.0 / 255.0
HEAT_GAIN = 8.0                 # heat maps show |error| x 8 (so 1/8 saturates)
DEPTH_JUMP = 0.10               # relative depth step that counts as a silhouette
REFERENCE_VERSION = 1           # bump when the reference recipe changes (invalidates caches)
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
             "(rasterizer.reference_shade) of every covered sample, resolved in float64 and "
             "stored as float32; tessellation: uniform, the highest level swept (or the scene's, "
             "if higher); visibility: the exact fixed8 top-left-rule rasterizer.",
}


# ============================================================================ scene inspection

def _colour_textures(scene) -> list:
    out, seen = [], set()
    for o in scene.objects:
        m = o.material
        t = m.texture
        if (t is not None and m.color_source == "texture" and m.shader in ("color", "blinn_phong")
                and id(t) not in seen):
            seen.add(id(t))
            out.append(t)
    return out


def _materials(scene) -> list:
    out, seen = [], set()
    for o in scene.objects:
        if id(o.material) not in seen:
            seen.add(id(o.material))
            out.append(o.material)
    return out


def _displacements(scene) -> list:
    return [m.displacement for m in _materials(scene)
            if getattr(m, "displacement", None) is not None and m.displacement.mode == "geometry"]


def _tangent_materials(scene) -> list:
    from .effects import material_effects
    n = len(scene.lights.points)
    return [m for m in _materials(scene) if material_effects(m, n).tangents]


def _precision(scene) -> str:
    return getattr(scene.render, "precision", "float32") or "float32"


def _config(scene) -> tuple:
    """Everything a knob can change, as a hashable tuple (equal tuple = same render)."""
    r = scene.render
    return (r.samples, r.shading, tuple(t.filter for t in _colour_textures(scene)),
            r.interpolation, r.coverage, _precision(scene),
            tuple((d.subdivisions, d.budget_px) for d in _displacements(scene)),
            tuple(m.tangent_frame for m in _tangent_materials(scene)))


def _settings(scene) -> dict:
    """The effective knob settings of a scene, JSON-friendly."""
    r = scene.render
    out = {"samples": r.samples, "shading": r.shading, "interpolation": r.interpolation,
           "coverage": r.coverage, "precision": _precision(scene)}
    tex = _colour_textures(scene)
    if tex:
        out["filter"] = {t.name: t.filter for t in tex}
    disp = _displacements(scene)
    if disp:
        out["tessellation"] = [{"subdivisions": d.subdivisions, "budget_px": d.budget_px}
                               for d in disp]
    tm = _tangent_materials(scene)
    if tm:
        out["tangent_frame"] = {m.name: m.tangent_frame for m in tm}
    return out


def _apply(scene, knob, value):
    """Set one knob on a (copied) loaded scene."""
    if knob == "samples":
        scene.render.samples = int(value)
    elif knob == "shading":
        spp, rate = value
        scene.render.samples = int(spp)
        scene.render.shading = rate
    elif knob == "filter":
        for t in _colour_textures(scene):
            t.filter = value
    elif knob == "interpolation":
        scene.render.interpolation = value
    elif knob == "coverage":
        scene.render.coverage = value
    elif knob == "precision":
        scene.render.precision = value
    elif knob == "tessellation":
        levels, budget = value
        for d in _displacements(scene):
            d.subdivisions = int(levels)
            d.budget_px = budget
    elif knob == "tangent_frame":
        for m in _tangent_materials(scene):
            m.tangent_frame = value
    else:
        raise ValueError(f"unknown knob {knob!r}")


def _max_spp(scene) -> int:
    r = scene.render
    fit = [s for s in SAMPLES if r.width * r.height * s <= MAX_SAMPLES_TOTAL]
    return max(fit) if fit else 1


def _knob_settings(scene, knob) -> tuple[list, str | None]:
    """[(label, value)] for a knob on this scene, or ([], reason it does not apply)."""
    if knob == "samples":
        top = _max_spp(scene)
        return [(str(s), s) for s in SAMPLES if s <= top], None
    if knob == "shading":
        # the shading rate only exists with several samples: the scene's spp, or 4
        spp = scene.render.samples if scene.render.samples > 1 else 4
        return [(f"{spp}spp/{v}", (spp, v)) for v in SHADING_RATES], None
    if knob == "filter":
        if not _colour_textures(scene):
            return [], "no colour textures"
        return [(f, f) for f in FILTERS], None
    if knob == "interpolation":
        return [(v, v) for v in INTERPOLATIONS], None
    if knob == "coverage":
        return [(v, v) for v in COVERAGES], None
    if knob == "precision":
        return [(v, v) for v in PRECISIONS], None
    if knob == "tessellation":
        if not _displacements(scene):
            return [], "no material with geometric displacement"
        top = _reference_levels(scene)
        return ([(f"subdiv={k}", (k, None)) for k in TESS_LEVELS]
                + [(f"budget={b:g}px", (top, b)) for b in TESS_BUDGETS]), None
    if knob == "tangent_frame":
        if not _tangent_materials(scene):
            return [], "no material with a normal map or bump (no tangent frame)"
        return [(v, v) for v in TANGENT_FRAMES], None
    raise ValueError(f"unknown knob {knob!r}; allowed: {', '.join(KNOBS)}")


def _reference_levels(scene) -> int:
    return max([max(TESS_LEVELS)] + [d.subdivisions for d in _displacements(scene)])


def reference_scene(scene):
    """A deep copy of a loaded scene with every knob at its most accurate setting (the colour is
    computed by render_reference, which does the float64 shading in chunks)."""
    ref = copy.deepcopy(scene)
    _apply(ref, "samples", _max_spp(scene))
    _apply(ref, "filter", REFERENCE_SETTINGS["filter"])
    _apply(ref, "interpolation", REFERENCE_SETTINGS["interpolation"])
    _apply(ref, "coverage", REFERENCE_SETTINGS["coverage"])
    _apply(ref, "tessellation", (_reference_levels(scene), None))
    _apply(ref, "tangent_frame", REFERENCE_SETTINGS["tangent_frame"])
    ref.render.precision = "float64"
    ref.render.shading = "sample"
    return ref


# ============================================================================ reference image

def render_reference(ref_scene, chunk=1 << 20) -> dict:
    """Render a reference scene: the fast exact visibility pass, then float64 NumPy shading
    (rasterizer.reference_shade.shade_samples) of every covered sample in chunks of `chunk`
    samples (the renderer's own float64 path shades all samples at once, which needs tens of
    GB at 700x700x64), box-resolved in float64.

    -> {"color" (H,W,3) float32 linear, "triangle_id" (H,W) int32, "object_id" (H,W) int32
    (-1 = background), "depth" (H,W) float32, "seconds"}.
    """
    from .buffers import zkey_to_depth
    from .reference_shade import shade_samples
    from .renderer import Renderer
    t0 = time.perf_counter()
    r = ref_scene.render
    W, H, S = r.width, r.height, r.samples
    wanted = _precision(ref_scene)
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
                rgb = shade_samples(ps, plan, tri, part, clip, eye)
            pix = part // S
            for c in range(3):
                acc[:, c] += np.bincount(pix, weights=rgb[:, c], minlength=W * H)
            count += np.bincount(pix, minlength=W * H)
    bg = np.asarray(r.background, np.float64)
    acc += (S - count)[:, None] * bg[None, :]
    color = (acc / S).reshape(H, W, 3).astype(np.float32)
    obj = np.where(tid > 0, ps.tri_obj[np.maximum(tid, 1) - 1], -1).astype(np.int32)
    return {"color": color, "triangle_id": tid.astype(np.int32), "object_id": obj,
            "depth": depth.astype(np.float32), "seconds": time.perf_counter() - t0}


def _jsonable(o):
    from .output import to_jsonable
    return to_jsonable(o)


def _asset_files(scene) -> list:
    files = set()
    for o in scene.objects:
        if not str(o.source).startswith("primitive:"):
            files.add(str(o.source))
    for m in _materials(scene):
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


def reference_key(scene, overrides=()) -> str:
    """Cache key of a scene's reference image (hex SHA-256)."""
    from . import __version__
    r = scene.render
    doc = {"data": _jsonable(scene.data), "overrides": list(overrides),
           "size": [r.width, r.height], "reference_version": REFERENCE_VERSION,
           "reference": _jsonable(REFERENCE_SETTINGS), "rasterizer": __version__,
           "assets": _asset_files(scene)}
    blob = json.dumps(doc, sort_keys=True, default=str).encode()
    return hashlib.sha256(blob).hexdigest()


def default_cache_dir() -> Path:
    import platformdirs
    return Path(platformdirs.user_cache_dir("raster")) / "accuracy"


def _load_cached(path: Path):
    try:
        with np.load(path, allow_pickle=False) as z:
            return {k: z[k].copy() for k in ("color", "triangle_id", "object_id", "depth")}
    except Exception:  # noqa: BLE001 - a broken cache file is just a miss
        return None


def _save_cached(path: Path, ref: dict):
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".npz", dir=path.parent)
    os.close(fd)
    try:
        np.savez_compressed(tmp, **{k: ref[k] for k in ("color", "triangle_id", "object_id",
                                                         "depth")})
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


# ============================================================================ metrics

def _display(color, exposure=0.0) -> np.ndarray:
    c = np.asarray(color, np.float64) * (2.0 ** exposure)
    return np.clip(np.nan_to_num(c, nan=0.0, posinf=1.0, neginf=0.0), 0.0, 1.0)


def image_metrics(img, ref, threshold=THRESHOLD, mask=None) -> dict:
    """Metrics of img vs ref (both already linear, clamped to [0, 1], (H, W, 3)).
    mask (H, W) bool adds "edge_rmse" over the masked pixels."""
    d = np.abs(np.asarray(img, np.float64) - np.asarray(ref, np.float64))
    mse = float(np.mean(d * d)) if d.size else 0.0
    px = d.max(axis=2)
    out = {"rmse": math.sqrt(mse), "psnr": math.inf if mse == 0 else 10 * math.log10(1.0 / mse),
           "max_abs": float(d.max()) if d.size else 0.0,
           "share_over": float(np.count_nonzero(px > threshold)) / max(px.size, 1)}
    if mask is not None:
        out["edge_rmse"] = float(np.sqrt(np.mean(d[mask] ** 2))) if mask.any() else None
    return out


def silhouette_mask(triangle_id, object_id=None, depth=None, jump=DEPTH_JUMP) -> np.ndarray:
    """(H, W) bool: pixels within 1 px of a silhouette of the triangle_id AOV (see module doc)."""
    t = np.asarray(triangle_id)
    o = np.asarray(object_id) if object_id is not None else (t > 0).astype(np.int32)
    d = np.asarray(depth, np.float64) if depth is not None else None
    H, W = t.shape
    edge = np.zeros((H, W), bool)
    for axis in (0, 1):
        sl0 = (slice(None, -1), slice(None)) if axis == 0 else (slice(None), slice(None, -1))
        sl1 = (slice(1, None), slice(None)) if axis == 0 else (slice(None), slice(1, None))
        t0, t1 = t[sl0], t[sl1]
        sil = (t0 != t1) & ((t0 == 0) | (t1 == 0) | (o[sl0] != o[sl1]))
        if d is not None:
            d0, d1 = d[sl0], d[sl1]
            sil |= (t0 != t1) & (np.abs(d0 - d1) > jump * np.minimum(d0, d1))
        edge[sl0] |= sil
        edge[sl1] |= sil
    # within 1 px: dilate with a 3x3 box
    out = edge.copy()
    out[1:, :] |= edge[:-1, :]
    out[:-1, :] |= edge[1:, :]
    e2 = out.copy()
    out[:, 1:] |= e2[:, :-1]
    out[:, :-1] |= e2[:, 1:]
    return out


# ============================================================================ timing

def _measure(scene, frames, threads=None) -> dict:
    from .renderer import Renderer
    t0 = time.perf_counter()
    R = Renderer(scene)
    prepare = time.perf_counter() - t0
    R.render(threads=threads)                    # warm-up: JIT compile / cache load, buffers
    times = []
    f = None
    for _ in range(frames):
        f = R.render(threads=threads)
        times.append(float(f.stats["timings"]["frame"]) * 1e3)
    return {"times_ms": times, "time_ms": float(np.median(times)), "prepare_ms": prepare * 1e3,
            "color": f.color.copy(), "triangles": R.prepared.triangle_count,
            "threads": f.stats.get("threads")}


# ============================================================================ outputs

_RAMP_T = np.array([0.0, 0.2, 0.45, 0.7, 0.9, 1.0])
_RAMP_RGB = np.array([[0, 0, 0], [0.1, 0.15, 0.9], [0.85, 0.1, 0.75], [1.0, 0.45, 0.05],
                      [1.0, 0.95, 0.1], [1.0, 1.0, 1.0]])


def heat_panel(ref_disp, img_disp, color_space="srgb", gain=HEAT_GAIN) -> np.ndarray:
    """uint8 [reference | setting | |error| x gain through a colour ramp], 2-px grey gaps."""
    from .output import encode8
    a = encode8(ref_disp.astype(np.float32), color_space)
    b = encode8(img_disp.astype(np.float32), color_space)
    e = np.clip(np.abs(img_disp - ref_disp).max(axis=2) * gain, 0.0, 1.0)
    c = np.stack([np.interp(e, _RAMP_T, _RAMP_RGB[:, k]) for k in range(3)], axis=2)
    c = (c * 255 + 0.5).astype(np.uint8)
    gap = np.full((a.shape[0], 2, 3), 128, np.uint8)
    return np.concatenate([a, gap, b, gap, c], axis=1)


def _safe_name(s: str) -> str:
    return re.sub(r"[^A-Za-z0-9.+-]+", "_", s).strip("_")


def pareto_front(points) -> list:
    """Indices of the non-dominated (time, error) points, sorted by time (lower is better in both)."""
    order = sorted(range(len(points)), key=lambda i: (points[i][0], points[i][1]))
    out, best = [], math.inf
    for i in order:
        if points[i][1] < best:
            out.append(i)
            best = points[i][1]
    return out


def _plot(path, rows, title) -> str | None:
    """pareto.png; returns None, or a note when matplotlib is missing."""
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return "matplotlib is not installed (pip install 'raster[plot]'): pareto.png skipped"
    pts, labels, seen = [], [], {}
    for r in rows:
        k = r["config_id"]
        if k in seen:
            continue
        seen[k] = len(pts)
        floor = 1e-7
        pts.append((max(r["time_ms"], 1e-3), max(r["rmse"], floor)))
        labels.append(r["label"])
    fig, ax = plt.subplots(figsize=(8, 5.5), dpi=110)
    xs, ys = zip(*pts) if pts else ((), ())
    ax.scatter(xs, ys, s=18, color="tab:blue", zorder=3)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.autoscale_view()
    # place each label at the first vertical offset where its box (display points, ~4.3 pt per
    # character at size 7) overlaps no label placed before it
    boxes = []
    scale = fig.dpi / 72.0
    for (x, y), lab in sorted(zip(pts, labels)):
        X, Y = ax.transData.transform((x, y)) / scale
        w = 4.3 * len(lab)
        for dy in [3] + [s * k for k in range(10, 120, 10) for s in (-1, 1)]:
            box = (X + 4, Y + dy, X + 4 + w, Y + dy + 8)
            if not any(box[0] < q[2] and q[0] < box[2] and box[1] < q[3] and q[1] < box[3]
                       for q in boxes):
                break
        boxes.append(box)
        ax.annotate(lab, (x, y), fontsize=7, xytext=(4, dy), textcoords="offset points",
                    arrowprops={"arrowstyle": "-", "lw": 0.4, "color": "0.6"} if dy != 3 else None)
    front = pareto_front(pts)
    if front:
        ax.plot([pts[i][0] for i in front], [pts[i][1] for i in front], "-", color="tab:red",
                lw=1.5, zorder=2, label="Pareto front")
        ax.legend(loc="upper right", fontsize=8)
    ax.set_xlabel("frame time (ms, median)")
    ax.set_ylabel("RMSE vs reference (linear, clamped)")
    ax.set_title(title, fontsize=9)
    ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    fd, tmp = tempfile.mkstemp(prefix=".pareto.", suffix=".png", dir=Path(path).parent)
    os.close(fd)
    try:
        fig.savefig(tmp)
        os.replace(tmp, path)
    finally:
        plt.close(fig)
        if os.path.exists(tmp):
            os.unlink(tmp)
    return None


def _f(x, fmt):
    if x is None:
        return "—"
    if isinstance(x, float) and math.isinf(x):
        return "∞"
    return format(x, fmt)


def markdown_table(rows) -> str:
    lines = ["| knob | setting | time ms | rel. time | RMSE | PSNR dB | max err | share > 1/255 "
             "| edge RMSE |",
             "|---|---|---:|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        setting = r["setting"] + (" (baseline)" if r["is_baseline"] and r["knob"] != "baseline"
                                  else "")
        lines.append(f"| {r['knob']} | {setting} | {r['time_ms']:.2f} | {r['relative_time']:.2f}× "
                     f"| {r['rmse']:.5f} | {_f(r['psnr'], '.2f')} | {r['max_abs']:.4f} "
                     f"| {r['share_over'] * 100:.2f} % | {_f(r.get('edge_rmse'), '.5f')} |")
    return "\n".join(lines)


def analytic_markdown(a) -> str:
    out = []
    cov = a.get("coverage_area")
    if cov:
        out.append(f"**Coverage area** ({cov['polygons']} random star polygons, {cov['size']} px "
                   "window; mean |covered samples / spp − shoelace area| in px², double hits / "
                   "holes summed over all polygons)\n")
        out.append("| coverage | " + " | ".join(f"{s} spp" for s in cov["spp"]) + " | double hits "
                   "| holes |")
        out.append("|---|" + "---:|" * (len(cov["spp"]) + 2))
        for mode, m in cov["modes"].items():
            out.append(f"| {mode} | " + " | ".join(f"{e:.3f}" for e in m["mean_abs_error_px"])
                       + f" | {sum(m['double_hits'])} | {sum(m['holes'])} |")
        se = a.get("shared_edge")
        if se:
            out.append("\nShared diagonal edge through " + str(se["fixed8"]["samples_on_edge"])
                       + " sample points: double hits " + ", ".join(
                           f"{k} {v['double_hits']}" for k, v in se.items()) + ".")
        out.append("")
    ch = a.get("checker")
    if ch:
        out.append(f"**Checkerboard at a grazing angle** vs its {ch['supersample']}×"
                   f"{ch['supersample']}-ray analytic integral ({ch['width']}×{ch['height']}; "
                   "RMSE, linear)\n")
        out.append("| filter | " + " | ".join(f"{s} spp" for s in ch["spp"]) + " |")
        out.append("|---|" + "---:|" * len(ch["spp"]))
        for f, errs in ch["rmse"].items():
            out.append(f"| {f} | " + " | ".join(f"{e:.4f}" for e in errs) + " |")
        out.append("")
    uv = a.get("uv_interpolation")
    if uv:
        out.append("**UV interpolation** on a tilted quad vs ray/plane intersection "
                   f"({uv['samples']} samples; error in texels of a {uv['texels']}² texture)\n")
        out.append("| interpolation | RMS | max |")
        out.append("|---|---:|---:|")
        for k in ("perspective", "affine"):
            out.append(f"| {k} | {uv[k]['rms_texels']:.4g} | {uv[k]['max_texels']:.4g} |")
        out.append("")
    ds = a.get("displaced_sphere")
    if ds:
        out.append(f"**Displaced sphere** (uv_sphere {ds['segments']}×{ds['rings']}, r = "
                   f"{ds['radius']} + constant height {ds['height']}; analytic silhouette radius "
                   f"{ds['analytic_radius_px']:.3f} px)\n")
        out.append("| subdivisions | triangles | radius px | error px |")
        out.append("|---:|---:|---:|---:|")
        for L in ds["levels"]:
            out.append(f"| {L['level']} | {L['triangles']} | {L['radius_px']:.3f} | "
                       f"{L['error_px']:+.3f} |")
        out.append("")
    return "\n".join(out)


def _write_text(path: Path, text: str):
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=path.suffix, dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
        mask = os.umask(0)
        os.umask(mask)
        os.chmod(tmp, 0o666 & ~mask)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


# ============================================================================ the study

def _load(scene, overrides, assets):
    from .scene import Scene, load_scene
    if isinstance(scene, Scene):
        if overrides:
            raise ValueError("overrides apply to a scene path or dict, not to a loaded Scene")
        return scene
    return load_scene(scene, overrides=list(overrides), assets=list(assets))


def _plan(base, knobs) -> tuple[list, dict]:
    """[(knob, label, [(knob, value), ...])] and {knob: reason skipped}."""
    plan, skipped = [("baseline", "as written", [])], {}
    for k in knobs:
        settings, why = _knob_settings(base, k)
        if why:
            skipped[k] = why
            continue
        plan += [(k, lab, [(k, val)]) for lab, val in settings]
    if "samples" in knobs and "filter" in knobs and _colour_textures(base):
        top = _max_spp(base)
        plan += [(JOINT, f"{s}/{f}", [("samples", s), ("filter", f)])
                 for s in JOINT_SAMPLES if s <= top for f in JOINT_FILTERS]
    return plan, skipped


def study(scene, knobs=None, out_dir=None, overrides=(), assets=(), frames=5, progress=None, *,
          analytic=False, cache_dir=None, use_cache=True, heat_maps=True, threads=None) -> dict:
    """Sweep the accuracy knobs of `scene` (path, dict or loaded Scene) and write the outputs.

    knobs: names from KNOBS (None = all that apply to the scene); out_dir: default
    ./accuracy-<scene stem>; frames: timed frames per setting (after one warm-up frame);
    progress(done, total, label): optional callback; analytic: also run `analytic_studies`;
    cache_dir: where reference images are cached (default: the user cache dir), use_cache=False
    recomputes (and rewrites) it; threads: render threads (None = numba's default).
    Returns the JSON document written to accuracy.json.
    """
    t_start = time.perf_counter()
    if knobs is None or len(knobs) == 0:
        knobs = list(KNOBS)
    knobs = list(dict.fromkeys(knobs))
    bad = [k for k in knobs if k not in KNOBS]
    if bad:
        raise ValueError(f"unknown knob {bad[0]!r}; allowed: {', '.join(KNOBS)}")
    frames = int(frames)
    if frames < 1:
        raise ValueError("frames must be >= 1")
    base = _load(scene, overrides, assets)
    if isinstance(scene, (str, os.PathLike)):
        stem, label = Path(scene).stem, str(scene)
    else:
        stem = base.path.stem if base.path is not None else "scene"
        label = str(base.path) if base.path is not None else "(scene dict)"
    out = Path(out_dir) if out_dir is not None else Path.cwd() / f"accuracy-{stem}"
    out.mkdir(parents=True, exist_ok=True)

    plan, skipped = _plan(base, knobs)
    variants, order, plan_cfg = {}, [], []
    for knob, lab, changes in plan:
        sc = copy.deepcopy(base)
        for k, v in changes:
            _apply(sc, k, v)
        cfg = _config(sc)
        plan_cfg.append(cfg)
        if cfg not in variants:
            variants[cfg] = (sc, f"{knob}={lab}" if knob != "baseline" else "baseline")
            order.append(cfg)
    total = len(order) + 1 + (1 if analytic else 0)
    done = [0]

    def tick(what):
        if progress is not None:
            progress(done[0], total, what)

    # --- reference (cached)
    tick("reference")
    key = reference_key(base, overrides)
    cdir = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    cpath = cdir / f"reference-{key[:24]}.npz"
    ref = _load_cached(cpath) if use_cache else None
    hit = ref is not None
    ref_seconds = None
    ref_sc = reference_scene(base)
    if ref is None:
        ref = render_reference(ref_sc)
        ref_seconds = ref["seconds"]
        try:
            _save_cached(cpath, ref)
        except OSError:
            pass
    ref_settings_eff = _settings(ref_sc)
    ref_spp = ref_sc.render.samples
    del ref_sc
    done[0] += 1
    r0 = base.render
    ref_disp = _display(ref["color"], r0.exposure)
    mask = silhouette_mask(ref["triangle_id"], ref["object_id"], ref["depth"])

    # --- sweep (each distinct configuration once; its scene copy is dropped afterwards)
    measured = {}
    for i, cfg in enumerate(order):
        sc, what = variants.pop(cfg)
        tick(what)
        m = _measure(sc, frames, threads)
        disp = _display(m.pop("color"), r0.exposure)
        m.update(image_metrics(disp, ref_disp, mask=mask))
        m["settings"] = _settings(sc)
        del sc
        m["config_id"] = i
        if heat_maps:
            m["heat"] = heat_panel(ref_disp, disp, r0.color_space)
        measured[cfg] = m
        done[0] += 1
    base_cfg = _config(base)
    t_base = measured[base_cfg]["time_ms"]
    rows = []
    for (knob, lab, changes), cfg in zip(plan, plan_cfg):
        m = measured[cfg]
        name = ("heat_baseline.png" if knob == "baseline"
                else f"heat_{_safe_name(knob)}_{_safe_name(lab)}.png")
        row = {"knob": knob, "setting": lab,
               "label": "baseline" if knob == "baseline" else f"{knob}={lab}",
               "changes": {k: v for k, v in changes}, "settings": m["settings"],
               "is_baseline": cfg == base_cfg, "config_id": m["config_id"],
               "time_ms": m["time_ms"], "times_ms": m["times_ms"], "prepare_ms": m["prepare_ms"],
               "relative_time": m["time_ms"] / t_base if t_base else None,
               "rmse": m["rmse"], "psnr": m["psnr"], "max_abs": m["max_abs"],
               "share_over": m["share_over"], "edge_rmse": m.get("edge_rmse"),
               "triangles": m["triangles"], "heat_map": name if heat_maps else None}
        if knob == "tessellation":
            row["changes"] = {"subdivisions": changes[0][1][0], "budget_px": changes[0][1][1]}
        rows.append(row)
        if heat_maps:
            from .output import write_png8
            write_png8(out / name, m["heat"])

    ana = None
    if analytic:
        tick("analytic references")
        ana = analytic_studies()
        done[0] += 1
    tick("writing outputs")

    threads = next(iter(measured.values()))["threads"] if measured else None
    ref_settings = dict(REFERENCE_SETTINGS)
    ref_settings["samples"] = ref_spp
    ref_settings["effective"] = ref_settings_eff
    doc = {
        "schema": SCHEMA,
        "scene": label,
        "size": [r0.width, r0.height],
        "overrides": list(overrides),
        "frames": frames,
        "warmup_frames": 1,
        "threads": threads,
        "timing": "median of frame.stats['timings']['frame'] over the timed frames (JIT, "
                  "Renderer construction and tessellation excluded: see prepare_ms)",
        "metrics": "linear colour * 2^exposure clamped to [0, 1] vs the reference; share_over: "
                   "pixels whose max channel error > 1/255; edge_rmse: pixels within 1 px of a "
                   "reference silhouette",
        "knobs": [k for k in knobs if k not in skipped],
        "skipped": skipped,
        "baseline": {"settings": _settings(base), "time_ms": t_base},
        "reference": {"settings": ref_settings, "cache": {"key": key, "path": str(cpath),
                                                         "hit": hit},
                      "render_s": ref_seconds,
                      "edge_pixels": int(mask.sum()), "pixels": int(mask.size)},
        "rows": rows,
        "pareto": [],
        "analytic": ana,
        "outputs": {},
    }
    uniq = {}
    for r in rows:
        uniq.setdefault(r["config_id"], r)
    ids = list(uniq)
    front = pareto_front([(uniq[i]["time_ms"], uniq[i]["rmse"]) for i in ids])
    doc["pareto"] = [uniq[ids[i]]["label"] for i in front]

    md_path, js_path, png_path = out / "accuracy.md", out / "accuracy.json", out / "pareto.png"
    note = _plot(png_path, rows, f"{label} {r0.width}x{r0.height}: time vs error "
                                 f"(reference: {ref_spp} spp, float64)")
    doc["outputs"] = {"dir": str(out), "markdown": str(md_path), "json": str(js_path),
                      "plot": None if note else str(png_path), "plot_note": note,
                      "heat_maps": [r["heat_map"] for r in rows] if heat_maps else []}
    doc["seconds"] = time.perf_counter() - t_start
    _write_text(md_path, markdown_document(doc))
    _write_text(js_path, json.dumps(_jsonable(doc), indent=2, allow_nan=False) + "\n")
    done[0] = total
    tick("done")
    return doc


def markdown_document(doc) -> str:
    ref = doc["reference"]
    s = ref["settings"]
    lines = [f"# What accuracy costs: {doc['scene']} ({doc['size'][0]}×{doc['size'][1]})", "",
             f"Baseline = the scene as written ({_fmt_settings(doc['baseline']['settings'])}). "
             f"Time: {doc['timing']}; {doc['frames']} timed frames after 1 warm-up, "
             f"{doc['threads']} threads.",
             f"Metrics: {doc['metrics']}.", "",
             f"Reference: {s['samples']} spp, {s['filter']} colour textures, "
             f"{s['interpolation']}, {s['coverage']} coverage, {s['precision']} shading, "
             f"tessellation {s['tessellation']['subdivisions']} levels uniform, "
             f"{s['tangent_frame']} tangent frames ({s['notes']}). "
             f"Cache {'hit' if ref['cache']['hit'] else 'miss'}: `{ref['cache']['path']}`.", "",
             markdown_table(doc["rows"]), ""]
    if doc["skipped"]:
        lines.append("Skipped: " + "; ".join(f"{k} ({v})" for k, v in doc["skipped"].items())
                     + ".")
        lines.append("")
    lines.append("Pareto front (time vs RMSE): " + " → ".join(doc["pareto"]) + ".")
    lines.append("")
    if doc["outputs"].get("plot"):
        lines.append("![time vs error](pareto.png)")
    elif doc["outputs"].get("plot_note"):
        lines.append(f"({doc['outputs']['plot_note']})")
    lines.append("")
    lines.append("Heat maps: `heat_<knob>_<setting>.png` = [reference | setting | |error| × "
                 f"{HEAT_GAIN:g}].")
    if doc.get("analytic"):
        lines += ["", "## Analytic references", "", analytic_markdown(doc["analytic"])]
    return "\n".join(lines) + "\n"


def _fmt_settings(s) -> str:
    parts = [f"{s['samples']} spp", s["interpolation"], s["coverage"], s["precision"]]
    if "filter" in s:
        parts.append("filter " + ", ".join(f"{k}: {v}" for k, v in s["filter"].items()))
    if "tessellation" in s:
        parts.append("tessellation " + ", ".join(
            f"{d['subdivisions']} levels" + (f" <= {d['budget_px']:g} px" if d["budget_px"] else "")
            for d in s["tessellation"]))
    if "tangent_frame" in s:
        parts.append("tangent frame " + ", ".join(s["tangent_frame"].values()))
    return ", ".join(parts)


# ============================================================================ analytic references

def _ortho_clip(xy_win, width, height) -> np.ndarray:
    """Window (N,2) -> clip (N,4) float32 with w = 1, z = 0 (orthographic)."""
    xy = np.asarray(xy_win, np.float64)
    c = np.zeros((len(xy), 4))
    c[:, 0] = 2.0 * xy[:, 0] / width - 1.0
    c[:, 1] = 1.0 - 2.0 * xy[:, 1] / height
    c[:, 3] = 1.0
    return c.astype(np.float32)


def _win_of_clip(clip, width, height) -> np.ndarray:
    c = clip.astype(np.float64)
    return np.stack([(c[:, 0] / c[:, 3] * 0.5 + 0.5) * width,
                     (0.5 - c[:, 1] / c[:, 3] * 0.5) * height], axis=1)


def _sample_points(width, height, spp):
    from .samples import sample_offsets
    offs = sample_offsets(spp)
    j, i = np.mgrid[0:height, 0:width]
    sx = (i[..., None] * 256 + offs[None, None, :, 0]) / 256.0
    sy = (j[..., None] * 256 + offs[None, None, :, 1]) / 256.0
    return sx, sy                                       # (H, W, S) each


def _hits(clip, faces, width, height, spp, coverage) -> tuple[np.ndarray, np.ndarray]:
    """(union covered (H,W,S) bool, hit count per sample (H,W,S)) rasterizing each triangle alone."""
    from .pipeline import visibility
    count = np.zeros((height, width, spp), np.int32)
    for f in faces:
        v = visibility(clip[f], np.array([[0, 1, 2]], np.int32), width, height, spp,
                       projection="orthographic", coverage=coverage)
        count += v.tri_id > 0
    return count > 0, count


def _snap(xy, coverage):
    if coverage == "fixed8":
        return np.rint(xy * 256.0) / 256.0
    if coverage == "fixed4":
        return np.rint(xy * 16.0) / 16.0
    return xy.astype(np.float32).astype(np.float64)


def _inside_polygon(px, py, poly, margin=1e-4):
    """Strictly inside (by `margin` px from the boundary) a simple polygon (N,2); crossing rule."""
    inside = np.zeros(px.shape, bool)
    dmin = np.full(px.shape, np.inf)
    n = len(poly)
    for k in range(n):
        ax, ay = poly[k]
        bx, by = poly[(k + 1) % n]
        cond = (ay > py) != (by > py)
        with np.errstate(divide="ignore", invalid="ignore"):
            xint = ax + (py - ay) * (bx - ax) / (by - ay)
        inside ^= cond & (px < xint)
        ex, ey = bx - ax, by - ay
        t = np.clip(((px - ax) * ex + (py - ay) * ey) / max(ex * ex + ey * ey, 1e-300), 0, 1)
        dmin = np.minimum(dmin, np.hypot(px - (ax + t * ex), py - (ay + t * ey)))
    return inside & (dmin > margin)


def random_star_polygon(rng, size, n_min=5, n_max=12):
    """A random star-shaped polygon (N,2) around a centre (2,), window coordinates, CCW on screen
    with y up."""
    n = int(rng.integers(n_min, n_max + 1))
    c = size / 2.0 + rng.uniform(-0.1, 0.1, 2) * size
    # jittered angles: every gap < 1.8 * 2pi/n < pi, so the fan from the centre triangulates it
    ang = np.linspace(0, 2 * np.pi, n, endpoint=False) + rng.uniform(0, 0.8, n) * 2 * np.pi / n
    rad = rng.uniform(0.18, 0.42, n) * size
    pts = c + np.stack([np.cos(ang) * rad, -np.sin(ang) * rad], axis=1)
    return pts, c


def _shoelace(p) -> float:
    x, y = p[:, 0], p[:, 1]
    return 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))


def coverage_area_study(n_polygons=12, size=48, spps=SAMPLES, modes=COVERAGES, seed=1) -> dict:
    """(a) Covered-sample area of random polygons vs the exact (shoelace) area.

    Each polygon is fan-triangulated from an interior centre, put in clip space orthographically
    (w = 1) and rasterized per triangle with rasterizer.pipeline.visibility. Area estimate = number
    of covered samples / spp (px²). Also counts double hits (samples covered by two triangles) and
    holes (samples strictly inside the mode's snapped polygon covered by none).
    """
    rng = np.random.default_rng(seed)
    polys = [random_star_polygon(rng, size) for _ in range(n_polygons)]
    out = {"polygons": n_polygons, "size": size, "spp": list(spps), "seed": seed, "modes": {}}
    for mode in modes:
        m = {"mean_abs_error_px": [], "mean_rel_error": [], "double_hits": [], "holes": [],
             "abs_error_px": []}
        for spp in spps:
            sx, sy = _sample_points(size, size, spp)
            errs, rel, dbl, holes = [], [], 0, 0
            for pts, c in polys:
                verts = np.vstack([c[None], pts])
                clip = _ortho_clip(verts, size, size)
                win = _win_of_clip(clip, size, size)
                n = len(pts)
                faces = np.array([[0, 1 + k, 1 + (k + 1) % n] for k in range(n)], np.int32)
                union, count = _hits(clip, faces, size, size, spp, mode)
                exact = _shoelace(win[1:])
                est = float(union.sum()) / spp
                errs.append(abs(est - exact))
                rel.append(abs(est - exact) / exact)
                dbl += int((count > 1).sum())
                inner = _inside_polygon(sx, sy, _snap(win[1:], mode))
                holes += int((inner & (count == 0)).sum())
            m["abs_error_px"].append(errs)
            m["mean_abs_error_px"].append(float(np.mean(errs)))
            m["mean_rel_error"].append(float(np.mean(rel)))
            m["double_hits"].append(dbl)
            m["holes"].append(holes)
        out["modes"][mode] = m
    return out


def shared_edge_double_hits(size=16, spp=1, modes=COVERAGES) -> dict:
    """A size×size square split along its diagonal, which passes exactly through the centre of
    every diagonal pixel: the top-left rule gives each of those samples to exactly one triangle;
    float edge functions without a tie rule give them to both (E = 0 on both sides)."""
    verts = np.array([[0, 0], [size, 0], [size, size], [0, size]], np.float64)
    clip = _ortho_clip(verts, size, size)
    faces = np.array([[0, 1, 2], [0, 2, 3]], np.int32)
    sx, sy = _sample_points(size, size, spp)
    on_edge = int(np.count_nonzero(sx == sy))
    out = {}
    for mode in modes:
        union, count = _hits(clip, faces, size, size, spp, mode)
        out[mode] = {"double_hits": int((count > 1).sum()), "holes": int((count == 0).sum()),
                     "samples_on_edge": on_edge, "covered": int(union.sum())}
    return out


def _checker_scene(filt, spp, width, height, size, scale):
    return {
        "render": {"width": width, "height": height, "samples": spp, "color_space": "linear",
                   "background": [0.45, 0.6, 0.85]},
        "camera": {"eye": [0, 0.6, 6], "target": [0, 0, -10], "fov": 50, "near": 0.1, "far": 200},
        "textures": {"checks": {"type": "checker", "size": size, "scale": scale,
                                "colors": [[0.9, 0.9, 0.9], [0.05, 0.05, 0.05]],
                                "filter": filt, "wrap": "repeat"}},
        "objects": [{"primitive": {"type": "plane", "size": 200},
                     "material": {"shader": "color", "color": "checks"}}],
    }


def _camera_rays(cam, width, height, sx, sy):
    """World ray directions (…,3) through window points (sx, sy) of a perspective camera."""
    from .geometry import look_at
    view = look_at(cam.eye, cam.target, cam.up)
    t = math.tan(math.radians(cam.fov) / 2.0)
    nx = 2.0 * sx / width - 1.0
    ny = 1.0 - 2.0 * sy / height
    d = np.stack([nx * t * (width / height), ny * t, -np.ones_like(nx)], axis=-1)
    return d @ view[:3, :3]                      # view rotation is orthonormal: inverse = T


def checker_filter_study(width=96, height=64, filters=FILTERS, spps=(1, 64), supersample=16,
                         tex_size=1024, scale=64) -> dict:
    """(b) A checkerboard plane at a grazing angle vs its analytic pixel integral.

    The texture is a `scale`×`scale` checker on `tex_size`² texels (integer texels per check, so
    its texels are exactly the analytic checker). Reference: `supersample`² rays per pixel
    intersected with the plane y = 0 analytically (float64), the exact checker colour at each
    hit, box-averaged. Reported: RMSE of each filter at each spp vs that integral.
    """
    from .renderer import render
    from .scene import load_scene
    sc = load_scene(_checker_scene("bilinear", 1, width, height, tex_size, scale))
    cam = sc.camera
    c0, c1 = np.array([0.9, 0.9, 0.9]), np.array([0.05, 0.05, 0.05])
    kd = np.asarray(sc.objects[0].material.color, np.float64)
    bg = np.asarray(sc.render.background, np.float64)
    n = supersample
    k = (np.arange(n) + 0.5) / n
    acc = np.zeros((height, width, 3))
    eye = np.asarray(cam.eye, np.float64)
    kx, ky = np.meshgrid(k, k)
    for j in range(height):
        sx = np.arange(width)[:, None, None] + kx[None]
        sy = j + np.broadcast_to(ky[None], sx.shape)
        d = _camera_rays(cam, width, height, sx, sy)       # view-space z of d is -1: t = depth
        with np.errstate(divide="ignore", invalid="ignore"):
            t = -eye[1] / d[..., 1]
        p = eye + t[..., None] * d
        hit = (t >= cam.near) & (t <= cam.far) & (np.abs(p[..., 0]) <= 100) & \
              (np.abs(p[..., 2]) <= 100)
        u = p[..., 0] / 200.0 + 0.5
        v = 0.5 - p[..., 2] / 200.0
        odd = (np.floor(u * scale) + np.floor(v * scale)) % 2 == 1
        col = np.where(odd[..., None], c1, c0) * kd
        col = np.where(hit[..., None], col, bg)
        acc[j] = col.mean(axis=(1, 2))
    out = {"width": width, "height": height, "supersample": n, "texture": tex_size,
           "checks": scale, "spp": list(spps), "rmse": {}}
    for f in filters:
        errs = []
        for s in spps:
            img = render(load_scene(_checker_scene(f, s, width, height, tex_size, scale))).color
            errs.append(float(np.sqrt(np.mean((img.astype(np.float64) - acc) ** 2))))
        out["rmse"][f] = errs
    return out


def uv_interpolation_study(width=64, height=64, tilt_deg=70.0, texels=1024) -> dict:
    """(c) Interpolated UV at the pixel centres of a tilted quad vs the exact perspective mapping
    (ray/plane intersection, then the quad's affine world→uv map), for perspective-correct and
    affine (screen-space) interpolation, using the renderer's own interpolate kernel."""
    from . import interpolate
    from .geometry import look_at, perspective
    from .jit import call
    from .pipeline import visibility
    from .scene import Camera
    a = math.radians(tilt_deg)
    # a 2x2 square rotated about X (top edge tilted away), centred 3 units in front of the camera
    ex = np.array([2.0, 0.0, 0.0])
    ey = np.array([0.0, 2.0 * math.cos(a), -2.0 * math.sin(a)])
    c = np.array([0.0, 0.0, -3.0])
    P = np.array([c - ex / 2 - ey / 2, c + ex / 2 - ey / 2, c + ex / 2 + ey / 2,
                  c - ex / 2 + ey / 2])
    uv = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], np.float32)
    faces = np.array([[0, 1, 2], [0, 2, 3]], np.int32)
    cam = Camera(eye=np.zeros(3), target=np.array([0.0, 0.0, -1.0]), fov=60.0, near=0.1, far=50)
    mvp = perspective(cam.fov, width / height, cam.near, cam.far) @ look_at(cam.eye, cam.target,
                                                                           cam.up)
    from .geometry import to_clip
    clip = to_clip(mvp, P)
    vis = visibility(clip, faces, width, height, 1)
    tri = np.ascontiguousarray(vis.tri_id.reshape(-1))
    idx = np.flatnonzero(tri > 0).astype(np.int64)
    j, i = np.divmod(idx, width)
    sx, sy = i + 0.5, j + 0.5
    d = _camera_rays(cam, width, height, sx, sy)
    nrm = np.cross(ex, ey)
    t = ((P[0] - cam.eye) @ nrm) / (d @ nrm)
    X = cam.eye + t[:, None] * d
    exact = np.stack([(X - P[0]) @ ex / (ex @ ex), (X - P[0]) @ ey / (ey @ ey)], axis=1)
    out = {"samples": int(idx.size), "texels": texels, "tilt_deg": tilt_deg}
    b0 = np.ascontiguousarray(vis.b0.reshape(-1))
    b1 = np.ascontiguousarray(vis.b1.reshape(-1))
    d3 = np.zeros((3, 0), np.float32)
    d2 = np.zeros((2, 0), np.float32)
    d4 = np.zeros((4, 0), np.float32)
    for mode in ("perspective", "affine"):
        res = np.zeros((2, idx.size), np.float32)
        aw = np.ascontiguousarray(clip[:, 3]) if mode == "affine" else None
        call("interpolate.interpolate", interpolate.interpolate, idx, tri, b0, b1, faces, aw,
             None, None, None, uv, None, None, None, d3, d3, res, d3, d4, d2)
        err = np.hypot(*(res.astype(np.float64) - exact.T))
        out[mode] = {"rms": float(np.sqrt(np.mean(err ** 2))), "max": float(err.max()),
                     "rms_texels": float(np.sqrt(np.mean(err ** 2))) * texels,
                     "max_texels": float(err.max()) * texels}
    return out


def displaced_sphere_study(levels=TESS_LEVELS, size=128, spp=16, radius=1.0, height=0.25,
                           segments=16, rings=8, distance=6.0, fov=30.0) -> dict:
    """(d) A uv_sphere displaced by a constant height (a constant height texture, geometry mode):
    silhouette radius in pixels, sqrt(covered area / pi) from a `spp`-sample coverage render,
    vs the analytic projected radius f·R/sqrt(d² − R²) of the sphere of radius R = radius + height.

    Uniform midpoint subdivision is flat, so the new vertices lie on the base mesh's facets and
    are pushed out by `height` along the facet normal: the result converges to the offset of the
    base *polyhedron*, not to the round sphere (subdivision refines the height field sampling,
    not the base geometry).
    """
    from .renderer import Renderer
    from .scene import load_scene
    R = radius + height
    f = (size / 2.0) / math.tan(math.radians(fov) / 2.0)
    analytic = f * R / math.sqrt(distance ** 2 - R ** 2)
    out = {"radius": radius, "height": height, "segments": segments, "rings": rings,
           "size": size, "spp": spp, "analytic_radius_px": analytic, "levels": []}
    for L in levels:
        sc = load_scene({
            "render": {"width": size, "height": size, "samples": spp, "color_space": "linear"},
            "camera": {"eye": [0, 0, distance], "target": [0, 0, 0], "fov": fov},
            "textures": {"flat": {"type": "checker", "size": 4, "scale": 1,
                                  "colors": [[1, 1, 1], [1, 1, 1]]}},
            "objects": [{"primitive": {"type": "uv_sphere", "radius": radius,
                                       "segments": segments, "rings": rings},
                         "material": {"shader": "color", "color": [1, 1, 1],
                                      "displacement": {"texture": "flat", "scale": height,
                                                       "midlevel": 0.0, "mode": "geometry",
                                                       "subdivisions": int(L)}}}],
        })
        rr = Renderer(sc)
        img = rr.render().color
        area = float(img[..., 0].astype(np.float64).sum())
        rad = math.sqrt(area / math.pi)
        out["levels"].append({"level": int(L), "triangles": rr.prepared.triangle_count,
                              "radius_px": rad, "error_px": rad - analytic,
                              "rel_error": (rad - analytic) / analytic})
    return out


def analytic_studies(fast=False) -> dict:
    """All analytic references (a)-(d) with their default set-ups (fast=True: smaller ones)."""
    if fast:
        return {"coverage_area": coverage_area_study(n_polygons=6, size=32),
                "shared_edge": shared_edge_double_hits(),
                "checker": checker_filter_study(width=48, height=32, supersample=8),
                "uv_interpolation": uv_interpolation_study(),
                "displaced_sphere": displaced_sphere_study(levels=(0, 1, 2), size=64)}
    return {"coverage_area": coverage_area_study(),
            "shared_edge": shared_edge_double_hits(),
            "checker": checker_filter_study(),
            "uv_interpolation": uv_interpolation_study(),
            "displaced_sphere": displaced_sphere_study()}
