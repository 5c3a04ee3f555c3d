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

def plot_pareto(path, rows, title) -> str | None:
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
