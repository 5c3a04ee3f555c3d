"""The area-light section: what a rectangle area light costs against a point light.

scenes/softbox.yaml (Spot on a floor) at 700², 1 spp, with only its softbox (3 × 2, radiance
1.8) against the same scene lit by a point light at the softbox's centre of intensity L·A =
10.8 (the far-field equivalent), one Renderer each, in interleaved rounds. Area lights are
unshadowed (no soft shadows yet), so the point light is unshadowed too. Frame times are the
frame's own timer (frame.stats timings, JIT excluded).
"""
import copy

from .stats import median, ratio, spread, summary

KINDS = ("point light", "area light")
SIZES = ((700, 700),)
CENTRE, SIZE, RADIANCE = [0.0, 2.2, 0.6], (3.0, 2.0), 1.8


def scene(repo, assets, width, height, kind):
    import rasterizer
    sc = rasterizer.load_scene(str(repo / "scenes" / "softbox.yaml"),
                               overrides=[f"render.width={width}", f"render.height={height}",
                                          "render.samples=1"], assets=[str(assets)])
    sc = copy.deepcopy(sc)
    box = sc.lights.areas[0]
    sc.lights.areas = [box] if kind == "area light" else []
    if kind == "point light":
        sc.lights.points = [rasterizer.PointLight(position=CENTRE,
                                                  intensity=RADIANCE * SIZE[0] * SIZE[1])]
    return sc


def run(ctx, rounds, frames, warmup, sizes=SIZES, threads=2):
    """-> {"workload", "rows": [...], ...} or {"skipped": why}."""
    from pathlib import Path
    from .ours import usable_threads
    import rasterizer
    if ctx.assets is None:
        return {"skipped": "Spot assets not found (use --assets DIR or RASTER_ASSETS)"}
    repo = Path(__file__).resolve().parent.parent
    n = usable_threads(threads)
    rend = {(w, h, k): rasterizer.Renderer(scene(repo, ctx.assets, w, h, k))
            for w, h in sizes for k in KINDS}

    def one(key):
        return rend[key].render(threads=n, reuse=True).stats["timings"]["frame"] * 1e3

    for key in rend:                                # JIT and buffers before any timing
        one(key)
    times = {key: [] for key in rend}
    for r in range(rounds):
        for key in rend:
            ctx.log(f"area lights: round {r + 1}/{rounds}, {key[0]}x{key[1]} {key[2]}")
            for _ in range(warmup):
                one(key)
            times[key] += [one(key) for _ in range(frames)]
    rows = []
    for w, h in sizes:
        base = median(times[(w, h, KINDS[0])])
        for k in KINDS:
            t = times[(w, h, k)]
            rows.append({"size": [w, h], "kind": k, "frame": summary(t),
                         "vs_point": ratio(median(t), base),
                         "round_medians_ms": [round(median(t[i * frames:(i + 1) * frames]), 3)
                                              for i in range(rounds)]})
    return {"workload": "Spot on a floor under a 3×2 softbox (scenes/softbox.yaml, 1 spp, "
                        "unshadowed) vs a point light of intensity L·A at its centre",
            "threads": n, "rounds": rounds, "frames": frames, "warmup": warmup, "rows": rows}


def markdown(m):
    if not m:
        return []
    if m.get("skipped"):
        return ["", f"## Area lights — skipped: {m['skipped']}"]
    lines = ["", f"## Area lights: {m['workload']}", "",
             f"{m['rounds']} interleaved rounds × ({m['warmup']} warm-up + {m['frames']} timed "
             f"frames) of each kind, {m['threads']} thread(s); frame = the frame's own timer; "
             "median [min–max] ms; per round: each round's median.", "",
             "| frame | light | ms | vs point light | per round |", "|---|---|---:|---:|---|"]
    for r in m["rows"]:
        lines.append(f"| {r['size'][0]}×{r['size'][1]} | {r['kind']} | {spread(r['frame'])} | "
                     f"{r['vs_point']:.2f}× | "
                     + " / ".join(f"{v:.3g}" for v in r["round_medians_ms"]) + " |")
    return lines
