"""The study's outputs: heat-map panels, the time-vs-error Pareto plot, markdown tables."""
from __future__ import annotations

import math
import re

import numpy as np

from rasterizer.core.atomic import write_file

from .knobs import HEAT_GAIN

def heat_panel(ref_disp, img_disp, color_space="srgb", gain=HEAT_GAIN) -> np.ndarray:
    """uint8 [reference | setting | |error| x gain through a colour ramp], 2-px grey gaps."""
    from rasterizer.frame.output import encode8
    a = encode8(ref_disp.astype(np.float32), color_space)
    b = encode8(img_disp.astype(np.float32), color_space)
    from rasterizer.core.metrics import error_colors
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

def _unique_points(rows, reference=None):
    """[(time ms, rmse, label)] once per distinct configuration (and reference), in row order;
    reference: only the rows measured against that reference ("converged" or
    "exact_visibility"), None = all. Rows without a time are left out."""
    pts, seen = [], set()
    for r in rows:
        k = (r["config_id"], r.get("reference", "converged"))
        if k in seen or r["time_ms"] is None:
            continue
        if reference is not None and r.get("reference", "converged") != reference:
            continue
        seen.add(k)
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
    kinds = {r.get("reference", "converged") for r in rows if r["time_ms"] is not None}
    # with both references: the shadow knobs' rows (vs exact visibility) as orange squares with
    # their own front - their errors are not comparable with the converged reference's
    two = len(kinds) > 1
    kind_of = {}
    for r in rows:
        kind_of.setdefault(r["label"], r.get("reference", "converged"))
    pos = [e for _, e, _ in pts if e > 0]
    lo = min(pos) if pos else 1e-3
    hi = max(pos) if pos else 1.0
    floor = lo / 4.0
    fig, ax = plt.subplots(figsize=(8.5, 5.6), dpi=110)
    xs = [t for t, _, _ in pts]
    ys = [e if e > 0 else floor for _, e, _ in pts]
    exact = [e <= 0 for _, e, _ in pts]
    sh = [two and kind_of[lab] == "exact_visibility" for _, _, lab in pts]
    ax.scatter([x for x, z, q in zip(xs, exact, sh) if not z and not q],
               [y for y, z, q in zip(ys, exact, sh) if not z and not q], s=20, color="tab:blue",
               zorder=3)
    if any(sh):
        ax.scatter([x for x, z, q in zip(xs, exact, sh) if not z and q],
                   [y for y, z, q in zip(ys, exact, sh) if not z and q], s=22, marker="s",
                   color="tab:orange", zorder=3, label="shadow knobs (vs exact visibility)")
    if any(exact):
        ax.scatter([x for x, z in zip(xs, exact) if z], [floor] * sum(exact), s=34, marker="v",
                   color="tab:green", zorder=3, label="= reference (RMSE 0)")
        ax.axhspan(floor / 1.6, floor * 1.6, color="tab:green", alpha=0.08, lw=0)
    labels = [lab for _, _, lab in pts]
    for kind in sorted(kinds):
        idx = [i for i, (_, _, lab) in enumerate(pts) if not two or kind_of[lab] == kind]
        front = [idx[i] for i in pareto_front([(pts[i][0], pts[i][1]) for i in idx])]
        shadow_front = two and kind == "exact_visibility"
        if front:
            ax.plot([xs[i] for i in front], [ys[i] for i in front],
                    "--" if shadow_front else "-",
                    color="tab:orange" if shadow_front else "tab:red", lw=1.4, zorder=2,
                    label="Pareto front, shadow knobs" if shadow_front else "Pareto front")
        if not two:
            break
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlim(min(xs) / 1.5, max(xs) * 2.2)
    ax.set_ylim(floor / 2.5, hi * 6.0)
    ax.set_xlabel("frame time (ms, median)")
    ax.set_ylabel("RMSE vs reference (linear, clamped)" if kinds != {"exact_visibility"}
                  else "RMSE vs exact visibility (linear, clamped)")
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
    """One line per row; with shadow rows two more columns: the frame reusing its shadow maps
    (time ms is then the frame rendering them again) and the wrong lit/shadowed share."""
    shadows = any("lit_wrong" in r for r in rows)
    head = ("| knob | setting | time ms | rel. time | RMSE | PSNR dB | max err | share > 1/255 "
            "| edge RMSE |")
    rule = "|---|---|---:|---:|---:|---:|---:|---:|---:|"
    if shadows:
        head += " maps reused ms | lit/shadow wrong |"
        rule += "---:|---:|"
    lines = [head, rule]
    for r in rows:
        setting = r["setting"] + (" (baseline)" if r["is_baseline"] and r["knob"] != "baseline"
                                  else "")
        line = (f"| {r['knob']} | {setting} | {_f(r['time_ms'], '.2f')} "
                f"| {_f(r['relative_time'], '.2f')}× "
                f"| {r['rmse']:.5f} | {_f(r['psnr'], '.2f')} | {r['max_abs']:.4f} "
                f"| {r['share_over'] * 100:.2f} % | {_f(r.get('edge_rmse'), '.5f')} |")
        if shadows:
            lw = r.get("lit_wrong")
            line += (f" {_f(r.get('maps_reused_ms'), '.2f')} | "
                     f"{'—' if lw is None else format(lw * 100, '.3f') + ' %'} |")
        lines.append(line)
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
                   "RMSE, linear; frame time in ms)\n")
        ms = ch.get("ms", {})
        out.append("| filter | " + " | ".join(f"{s} spp" for s in ch["spp"])
                   + "".join(f" | ms {s} spp" for s in ch["spp"] if ms) + " |")
        out.append("|---|" + "---:|" * (len(ch["spp"]) * (2 if ms else 1)))
        for f, errs in ch["rmse"].items():
            out.append(f"| {f} | " + " | ".join(f"{e:.4f}" for e in errs)
                       + "".join(f" | {t:.1f}" for t in ms.get(f, [])) + " |")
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
    from .area import markdown as area_markdown
    out += area_markdown(a.get("area_light"))
    from .area import pbr_markdown as area_pbr_markdown
    out += area_pbr_markdown(a.get("area_light_pbr"))
    from .area_shadow import markdown as area_shadow_markdown
    out += area_shadow_markdown(a.get("area_shadow"))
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
             f"Time: {doc['timing']}; {doc['frames']} timed frames after 1 warm-up"
             + (f" in each of {doc['rounds']} interleaved rounds" if doc.get("rounds", 1) > 1
                else "") + f", {doc['threads']} threads.",
             f"Metrics: {doc['metrics']}.", ""]
    if ref.get("measured", True):
        lines += [f"Reference: {s['samples']} spp, {s['filter']} colour textures, "
                  f"{s['interpolation']}, {s['coverage']} coverage, {s['precision']} shading, "
                  f"tessellation {s['tessellation']['subdivisions']} levels uniform, "
                  f"{s['tangent_frame']} tangent frames ({s['notes']}). "
                  f"Cache {'hit' if ref['cache']['hit'] else 'miss'}: `{ref['cache']['path']}`.",
                  ""]
    ev = doc.get("exact_visibility")
    if ev:
        lines += [f"Shadow knobs (and the baseline of a study of shadow knobs only) against "
                  f"exact visibility: {ev['what']}; {ev['samples']:,} covered samples. "
                  f"lit/shadow wrong: {ev['lit_wrong']}. {ev['timing']}. Cache "
                  f"{'hit' if ev['cache']['hit'] else 'miss'}: `{ev['cache']['path']}`.", ""]
    lines += [markdown_table(doc["rows"]), ""]
    if doc["skipped"]:
        lines.append("Skipped: " + "; ".join(f"{k} ({v})" for k, v in doc["skipped"].items())
                     + ".")
        lines.append("")
    lines.append("Pareto front (time vs RMSE): " + " → ".join(doc["pareto"]) + ".")
    if doc.get("pareto_shadows"):
        lines.append("")
        lines.append("Pareto front of the shadow knobs (vs exact visibility): "
                     + " → ".join(doc["pareto_shadows"]) + ".")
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
    if "shadows" in s:
        parts.append("shadows " + ", ".join(
            f"{d['light']} {d['resolution']}² pcf {d['pcf']} bias {d['bias']:g}/"
            f"{d['slope_bias']:g}" for d in s["shadows"]))
    return ", ".join(parts)
