"""The pbr section: `shader: pbr` against Blinn-Phong on Spot 700² (scenes/games101/phong.yaml,
the same cow, lights and camera; only the material's shader differs: pbr with the same base
colour, metallic 0, roughness 0.5). One Renderer each, frames timed in interleaved rounds (the
machine is shared: the ratio of medians taken side by side is the number to read).
"""
from .rounds import header, interleaved, row
from .stats import spread


def run(ctx, rounds, frames, warmup):
    """-> {"workload", "rows": [{"shader", "frame", "vs_blinn_phong"}], ...} or {"skipped"}."""
    from .ours import usable_threads
    from .scenes import games101
    import rasterizer
    if ctx.assets is None:
        return {"skipped": "Spot assets not found (use --assets DIR or RASTER_ASSETS)"}
    threads = usable_threads(2)
    renderers = {}
    for shader in ("blinn_phong", "pbr"):
        sc = games101(ctx.repo, "phong", 700, 700, 1, ctx.assets)
        if shader == "pbr":
            m = sc.objects[0].material
            m.shader, m.metallic, m.roughness = "pbr", 0.0, 0.5
        renderers[shader] = rasterizer.Renderer(sc)
    samples = interleaved(ctx, "pbr", renderers, rounds, frames, warmup, threads, clock="wall")
    rows = [{"shader": k, **row(v, samples["blinn_phong"], rounds, frames, "vs_blinn_phong")}
            for k, v in samples.items()]
    return {"workload": "spot-phong-700 (scenes/games101/phong.yaml), 5,856 triangles, 2 point "
                        "lights", "threads": threads, "rounds": rounds, "frames": frames,
            "warmup": warmup, "rows": rows}


def markdown(m):
    if not m:
        return []
    if m.get("skipped"):
        return ["", f"## pbr vs Blinn-Phong — skipped: {m['skipped']}"]
    lines = ["", f"## pbr vs Blinn-Phong: {m['workload']}, {m['threads']} threads", "",
             header(m, "render() wall time") + ".", "",
             "| shader | frame ms | vs blinn_phong |", "|---|---:|---:|"]
    for r in m["rows"]:
        x = r["vs_blinn_phong"]
        lines.append(f"| {r['shader']} | {spread(r['frame'])} | "
                     f"{'—' if x is None else f'{x:.2f}×'} |")
    return lines
