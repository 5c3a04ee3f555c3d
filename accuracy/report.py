"""The study's outputs: heat-map panels, the time-vs-error Pareto plot, markdown tables."""
from __future__ import annotations

import math
import re

import numpy as np

from rasterizer.atomic import write_file

from .knobs import HEAT_GAIN

def heat_panel(ref_disp, img_disp, color_space="srgb", gain=HEAT_GAIN) -> np.ndarray:
    """uint8 [reference | setting | |error| x gain through a colour ramp], 2-px grey gaps."""
    from rasterizer.output import encode8
    a = encode8(ref_disp.astype(np.float32), color_space)
    b = encode8(img_disp.astype(np.float32), color_space)
    from rasterizer.metrics import error_colors
    e = np.abs(img_disp - ref_disp).max(axis=2) * gain
    c = (error_colors(e) * 255 + 0.5).astype(np.uint8)
    gap = np.full((a.shape[0], 2, 3), 128, np.uint8)
    return np.concatenate([a, gap, b, gap, c], axis=1)

def safe_name(s: str) -> str:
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

def _unique_points(rows):
    """[(time ms, rmse, label)] once per distinct configuration, in row order."""
    pts, seen = [], set()
    for r in rows:
        if r["config_id"] in seen:
            continue
        seen.add(r["config_id"])
        pts.append((max(r["time_ms"], 1e-3), r["rmse"], r["label"]))
    return pts


def _place_labels(fig, ax, xy, labels, avoid):
    """Annotate each point at the first offset (a spiral of candidates, in points) whose measured
    text box overlaps no label placed before, no marker and stays inside the axes. -> boxes."""
    from matplotlib.text import Text
    renderer = fig.canvas.get_renderer()
    frame = ax.get_window_extent(renderer)
    placed = list(avoid)
    cands = [(5, 3)] + sorted({(dx, sy * r * 9) for r in range(0, 24) for sy in (1, -1)
                               for dx in (8, 24, 48, -8, -24, -48) if (r, dx) != (0, 8)},
                              key=lambda c: (abs(c[0]) * 0.6) ** 2 + c[1] ** 2)
    boxes = []
    order = sorted(range(len(xy)), key=lambda i: (xy[i][0], -xy[i][1]))
    for i in order:
        for k, (dx, dy) in enumerate(cands):
            ha = "left" if dx >= 0 else "right"
            ann = ax.annotate(labels[i], xy[i], xytext=(dx, dy), textcoords="offset points",
                              fontsize=7, ha=ha, va="center",
                              arrowprops={"arrowstyle": "-", "lw": 0.5, "color": "0.55"}
                              if k else None)
            ann.update_positions(renderer)
            bb = Text.get_window_extent(ann, renderer).expanded(1.04, 1.2)   # text, no arrow
            inside = (bb.x0 >= frame.x0 and bb.x1 <= frame.x1 and bb.y0 >= frame.y0
                      and bb.y1 <= frame.y1)
            if inside and not any(bb.overlaps(q) for q in placed):
                break
            if k < len(cands) - 1:
                ann.remove()
        placed.append(bb)
        boxes.append(bb)
    return boxes


def pareto_figure(rows, title):
    """The time-vs-error figure (matplotlib, Agg) -> (figure, label boxes in display units).
    Log-log; configurations with no error at all (the reference configuration itself) sit on a
    marked floor band below the smallest error instead of stretching the axis to zero."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.transforms import Bbox
    pts = _unique_points(rows)
    pos = [e for _, e, _ in pts if e > 0]
    lo = min(pos) if pos else 1e-3
    hi = max(pos) if pos else 1.0
    floor = lo / 4.0
    fig, ax = plt.subplots(figsize=(8.5, 5.6), dpi=110)
    xs = [t for t, _, _ in pts]
    ys = [e if e > 0 else floor for _, e, _ in pts]
    exact = [e <= 0 for _, e, _ in pts]
    ax.scatter([x for x, z in zip(xs, exact) if not z], [y for y, z in zip(ys, exact) if not z],
               s=20, color="tab:blue", zorder=3)
    if any(exact):
        ax.scatter([x for x, z in zip(xs, exact) if z], [floor] * sum(exact), s=34, marker="v",
                   color="tab:green", zorder=3, label="= reference (RMSE 0)")
        ax.axhspan(floor / 1.6, floor * 1.6, color="tab:green", alpha=0.08, lw=0)
    labels = [lab for _, _, lab in pts]
    front = pareto_front([(t, e) for t, e, _ in pts])
    if front:
        ax.plot([xs[i] for i in front], [ys[i] for i in front], "-", color="tab:red", lw=1.4,
                zorder=2, label="Pareto front")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlim(min(xs) / 1.5, max(xs) * 2.2)
    ax.set_ylim(floor / 2.5, hi * 6.0)
    ax.set_xlabel("frame time (ms, median)")
    ax.set_ylabel("RMSE vs reference (linear, clamped)")
    ax.set_title(title, fontsize=9)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    avoid = [ax.get_legend().get_window_extent(renderer)]
    for x, y in zip(xs, ys):                   # the markers themselves
        X, Y = ax.transData.transform((x, y))
        avoid.append(Bbox([[X - 4, Y - 4], [X + 4, Y + 4]]))
    boxes = _place_labels(fig, ax, list(zip(xs, ys)), labels, avoid)
    return fig, boxes


def plot_pareto(path, rows, title) -> str | None:
    """pareto.png (atomically); returns None, or a note when matplotlib is missing."""
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        return "matplotlib is not installed (pip install 'raster[plot]'): pareto.png skipped"
    import matplotlib.pyplot as plt
    fig, _ = pareto_figure(rows, title)
    try:
        write_file(path, lambda t: fig.savefig(t, format="png"))
    finally:
        plt.close(fig)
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

def markdown_document(doc) -> str:
    ref = doc["reference"]
    s = ref["settings"]
    lines = [f"# What accuracy costs: {doc['scene']} ({doc['size'][0]}×{doc['size'][1]})", "",
             f"Baseline = the scene as written ({fmt_settings(doc['baseline']['settings'])}). "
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

def fmt_settings(s) -> str:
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
