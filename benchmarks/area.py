"""The area-light section: what a rectangle area light costs against a point light.

scenes/softbox.yaml (Spot on a floor) at 700², 1 spp, with only its softbox (3 × 2, radiance
1.8) against the same scene lit by a point light at the softbox's centre of intensity L·A =
10.8 (the far-field equivalent), one Renderer each, in interleaved rounds: both unshadowed,
and both shadowed (the point light's default cube map, Shadow(); the softbox's default soft
shadow, AreaShadow(): 4 × 4 maps of 512²), each against the point light of its kind; then the
same four with every material switched to shader pbr (the GGX LTC stage, tiles.area_pbr,
against pbr's point light). Maps are
kept between frames (a still camera and scene: a turntable's case). Frame times are the frame's
own timer (frame.stats timings, JIT excluded).
"""
import copy

from .rounds import header, interleaved, row
from .stats import spread

KINDS = ("point light", "area light", "point light, shadowed", "area light, soft shadow")
KINDS = KINDS + tuple(k + ", pbr" for k in KINDS)
BASE = {k: ("point light, shadowed" if "shad" in k else "point light")
        + (", pbr" if k.endswith("pbr") else "") for k in KINDS}
SIZES = ((700, 700),)
CENTRE, SIZE, RADIANCE = [0.0, 2.2, 0.6], (3.0, 2.0), 1.8


def scene(repo, assets, width, height, kind):
    import rasterizer
    sc = rasterizer.load_scene(str(repo / "scenes" / "softbox.yaml"),
                               overrides=[f"render.width={width}", f"render.height={height}",
                                          "render.samples=1"], assets=[str(assets)])
    sc = copy.deepcopy(sc)
    box = sc.lights.areas[0]
    area = kind.startswith("area")
    sc.lights.areas = [box] if area else []
    if area and "shadow" in kind:
        box.shadow = rasterizer.AreaShadow()
    if not area:
        sc.lights.points = [rasterizer.PointLight(
            position=CENTRE, intensity=RADIANCE * SIZE[0] * SIZE[1],
            shadow=rasterizer.Shadow() if "shadow" in kind else None)]
    if kind.endswith("pbr"):
        for o in sc.objects:
            o.material.shader = "pbr"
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
    times = interleaved(ctx, "area lights", rend, rounds, frames, warmup, n)
    rows = [{"size": [w, h], "kind": k,
             **row(times[(w, h, k)], times[(w, h, BASE[k])], rounds, frames, "vs_point")}
            for w, h in sizes for k in KINDS]
    return {"workload": "Spot on a floor under a 3×2 softbox (scenes/softbox.yaml, 1 spp, "
                        "unshadowed, and soft-shadowed by 4 × 4 maps of 512²) vs a point light of "
                        "intensity L·A at its centre (unshadowed, and with a cube shadow map; "
                        "maps kept between frames); then the same with shader pbr",
            "threads": n, "rounds": rounds, "frames": frames, "warmup": warmup, "rows": rows}


def markdown(m):
    if not m:
        return []
    if m.get("skipped"):
        return ["", f"## Area lights — skipped: {m['skipped']}"]
    lines = ["", f"## Area lights: {m['workload']}", "",
             header(m) + "; per round: each round's median.", "",
             "| frame | light | ms | vs point light (of the same kind) | per round |", "|---|---|---:|---:|---|"]
    for r in m["rows"]:
        lines.append(f"| {r['size'][0]}×{r['size'][1]} | {r['kind']} | {spread(r['frame'])} | "
                     f"{r['vs_point']:.2f}× | "
                     + " / ".join(f"{v:.3g}" for v in r["round_medians_ms"]) + " |")
    return lines
