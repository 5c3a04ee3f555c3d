"""The pbr section: `shader: pbr` against Blinn-Phong on Spot 700² (scenes/games101/phong.yaml,
the same cow, lights and camera; only the material's shader differs: pbr with the same base
colour, metallic 0, roughness 0.5). One Renderer each, frames timed in interleaved rounds (the
machine is shared: the ratio of medians taken side by side is the number to read).
"""
import time

from .stats import median, ratio, spread, summary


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
    for R in renderers.values():              # JIT and buffers before anything is timed
        R.render(threads=threads, reuse=True)
    samples = {k: [] for k in renderers}
    for r in range(rounds):
        for shader, R in renderers.items():
            ctx.log(f"pbr: round {r + 1}/{rounds}, {shader}")
            for _ in range(warmup):
                R.render(threads=threads, reuse=True)
            for _ in range(frames):
                t0 = time.perf_counter()
                R.render(threads=threads, reuse=True)
                samples[shader].append((time.perf_counter() - t0) * 1e3)
    base = median(samples["blinn_phong"])
    rows = [{"shader": k, "frame": summary(v), "vs_blinn_phong": ratio(median(v), base)}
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
             f"{m['rounds']} interleaved rounds × ({m['warmup']} warm-up + {m['frames']} timed "
             "frames) of each shader; render() wall time, median [min–max] ms.", "",
             "| shader | frame ms | vs blinn_phong |", "|---|---:|---:|"]
    for r in m["rows"]:
        x = r["vs_blinn_phong"]
        lines.append(f"| {r['shader']} | {spread(r['frame'])} | "
                     f"{'—' if x is None else f'{x:.2f}×'} |")
    return lines
