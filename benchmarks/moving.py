"""The moving section: what a frame costs when the camera and an object move every frame.

One Renderer of Spot 700^2 texture (reused buffers, like a GL context), three kinds of frame in
interleaved rounds: static (the same camera every frame), camera (an orbit: a new camera every
frame) and camera + object (the orbit and the cow re-placed with Renderer.render(transforms=...)
every frame: its vertices, normals and face normals recomputed, nothing prepared again). Each is
timed end to end in Python (wall time of render(), what a user's loop pays) and by the frame's
own timer; the ratios are against the static frame.
"""
import math
import time

import numpy as np

from .stats import median, ratio, spread, summary

KINDS = ("static", "camera", "camera+object")


def run(ctx, rounds, frames, warmup):
    """-> {"workload", "rows": [...], ...} or {"skipped": why}."""
    import dataclasses

    from .ours import usable_threads
    from .scenes import games101
    import rasterizer
    if ctx.assets is None:
        return {"skipped": "Spot assets not found (use --assets DIR or RASTER_ASSETS)"}
    threads = usable_threads(2)
    sc = games101(ctx.repo, "texture", 700, 700, 1, ctx.assets)
    R = rasterizer.Renderer(sc)
    cam0 = sc.camera
    name = sc.objects[0].name

    def camera(k):
        a = 2 * math.pi * k / 240
        eye = np.array([10 * math.sin(a), 0.5 * math.sin(3 * a), 10 * math.cos(a)])
        return dataclasses.replace(cam0, eye=eye)

    def model(k):
        from rasterizer.scene.model import model_matrix
        return model_matrix([0, 0.2 * math.sin(k / 7), 0], [0, 140 + 3 * k, 0], 2.5)

    def one(kind, k):
        t0 = time.perf_counter()
        if kind == "static":
            f = R.render(threads=threads, reuse=True)
        elif kind == "camera":
            f = R.render(camera=camera(k), threads=threads, reuse=True)
        else:
            f = R.render(camera=camera(k), transforms={name: model(k)}, threads=threads,
                         reuse=True)
        return time.perf_counter() - t0, f.stats["timings"]["frame"]

    for kind in KINDS:                       # JIT and buffers before anything is timed
        one(kind, 0)
    samples = {k: {"wall": [], "frame": []} for k in KINDS}
    step = 1
    for r in range(rounds):
        for kind in KINDS:
            ctx.log(f"moving: round {r + 1}/{rounds}, {kind}")
            for _ in range(warmup):
                one(kind, step)
                step += 1
            for _ in range(frames):
                w, fr = one(kind, step)
                step += 1
                samples[kind]["wall"].append(w * 1e3)
                samples[kind]["frame"].append(fr * 1e3)
    static_wall = median(samples["static"]["wall"])
    rows = []
    for kind in KINDS:
        s = samples[kind]
        rows.append({"kind": kind, "wall": summary(s["wall"]), "frame": summary(s["frame"]),
                     "wall_vs_static": ratio(median(s["wall"]), static_wall)})
    return {"workload": "spot-texture-700 (scenes/games101/texture.yaml), 5,856 triangles",
            "threads": threads, "rounds": rounds, "frames": frames, "warmup": warmup,
            "rows": rows}


def markdown(m):
    if not m:
        return []
    if m.get("skipped"):
        return ["", f"## Moving camera and objects — skipped: {m['skipped']}"]

    lines = ["", f"## Moving camera and objects: {m['workload']}, {m['threads']} threads", "",
             f"{m['rounds']} interleaved rounds × ({m['warmup']} warm-up + {m['frames']} timed "
             "frames) of each kind; wall = the whole render() call from Python, frame = the "
             "frame's own timer; median [min–max] ms.", "",
             "| frames | wall ms | frame ms | wall vs static |", "|---|---:|---:|---:|"]
    for r in m["rows"]:
        x = r["wall_vs_static"]
        lines.append(f"| {r['kind']} | {spread(r['wall'])} | {spread(r['frame'])} | "
                     f"{'—' if x is None else f'{x:.2f}×'} |")
    return lines
