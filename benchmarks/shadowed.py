"""The shadows section: what shadow maps cost a frame.

Spot on a floor under one directional and one point light with 2048² maps
(benchmarks/spot_floor.yaml: 1 + 6 maps, 29.4M texels), 700² and 1920×1080. One Renderer per
kind and size, the camera orbiting as in a turntable (a new camera every frame), three kinds of
frame in interleaved rounds:
  no shadows     the same lights with `shadow: null` (lighting.shade_lights without lookups)
  maps reused    shadowed, the maps rendered once and kept (only the camera moves: a turntable)
  maps rendered  shadowed, the maps rendered again every frame (ShadowMaps.invalidate(): as when
                 a light or an object moves)
Each kind runs with 2 threads and with 1 (a neighbour holding one core of a 2-core machine moves
the 1-thread times less). Frame times are the frame's own timer (frame.stats timings, JIT
excluded); the shadow pass is timings["shadow_maps"] (the depth-only map loop), its share the
median of per-frame shares.
"""
import copy
import dataclasses
import math
import time
from pathlib import Path

import numpy as np

from .stats import median, ratio, spread, summary

KINDS = ("no shadows", "maps reused", "maps rendered")
SIZES = ((700, 700), (1920, 1080))
SCENE = Path(__file__).resolve().parent / "spot_floor.yaml"


def scene(assets, width, height, shadows=True):
    import rasterizer
    sc = rasterizer.load_scene(str(SCENE), overrides=[f"render.width={width}",
                                                      f"render.height={height}"],
                               assets=[str(assets)])
    if not shadows:
        sc = copy.deepcopy(sc)
        for l in sc.lights.all():
            l.shadow = None
    return sc


def run(ctx, rounds, frames, warmup, sizes=SIZES, thread_counts=(2, 1)):
    """-> {"workload", "rows": [...], ...} or {"skipped": why}. Every (size, kind, thread
    count) in each round, in that order."""
    from .ours import usable_threads
    import rasterizer
    if ctx.assets is None:
        return {"skipped": "Spot assets not found (use --assets DIR or RASTER_ASSETS)"}
    counts = list(dict.fromkeys(usable_threads(t) for t in thread_counts))
    rend, cams = {}, {}
    for w, h in sizes:
        plain = rasterizer.Renderer(scene(ctx.assets, w, h, shadows=False))
        lit = rasterizer.Renderer(scene(ctx.assets, w, h))
        rend[(w, h, "no shadows")] = plain
        rend[(w, h, "maps reused")] = lit
        rend[(w, h, "maps rendered")] = lit
        cams[(w, h)] = plain.scene.camera
    texels = sum(s.res * s.res for s in _specs(rend[(sizes[0][0], sizes[0][1], "maps reused")]))

    def camera(cam0, k):
        a = 2 * math.pi * k / 240                    # orbit about the target, as a turntable
        t = np.asarray(cam0.target, np.float64)
        v = np.asarray(cam0.eye, np.float64) - t
        r = math.hypot(v[0], v[2])
        a0 = math.atan2(v[0], v[2])
        eye = t + np.array([r * math.sin(a0 + a), v[1], r * math.cos(a0 + a)])
        return dataclasses.replace(cam0, eye=eye)

    def one(w, h, kind, threads, k):
        R = rend[(w, h, kind)]
        if kind == "maps rendered":
            R.shadow_maps.invalidate()
        c0 = time.process_time()
        f = R.render(camera=camera(cams[(w, h)], k), threads=threads, reuse=True)
        cpu = (time.process_time() - c0) * 1e3
        t = f.stats["timings"]
        return t["frame"] * 1e3, t.get("shadow_maps", 0.0) * 1e3, f.stats.get(
            "shadow_maps_rendered", 0), cpu

    for w, h in sizes:                              # JIT, maps and buffers before any timing
        for kind in KINDS:
            for n in counts:
                one(w, h, kind, n, 0)
                one(w, h, kind, n, 1)
        rend[(w, h, "maps reused")].shadow_maps.complete()     # a turntable's whole maps
    keys = [(w, h, k, n) for w, h in sizes for k in KINDS for n in counts]
    samples = {key: {"frame": [], "maps": [], "share": [], "rendered": [], "cpu": []}
               for key in keys}
    step = 2
    for r in range(rounds):
        for w, h, kind, n in keys:
            ctx.log(f"shadows: round {r + 1}/{rounds}, {w}x{h} {kind}, {n} thread(s)")
            for _ in range(warmup):
                one(w, h, kind, n, step)
                step += 1
            for _ in range(frames):
                fr, mp, m, cpu = one(w, h, kind, n, step)
                step += 1
                s = samples[(w, h, kind, n)]
                s["frame"].append(fr)
                s["maps"].append(mp)
                s["share"].append(mp / fr if fr > 0 else 0.0)
                s["rendered"].append(m)
                s["cpu"].append(cpu)
    rows = []
    for w, h in sizes:
        for kind in KINDS:
            row = {"size": [w, h], "kind": kind}
            for n in counts:
                s = samples[(w, h, kind, n)]
                base = median(samples[(w, h, "no shadows", n)]["frame"])
                row[f"threads_{n}"] = {
                    "frame": summary(s["frame"]),
                    "shadow_pass": summary(s["maps"]) if kind == "maps rendered" else None,
                    "shadow_share": round(median(s["share"]), 4),
                    "maps_per_frame": median(s["rendered"]),
                    "round_medians_ms": [round(median(s["frame"][i * frames:(i + 1) * frames]), 3)
                                         for i in range(rounds)],
                    "vs_no_shadows": ratio(median(s["frame"]), base),
                    # the process's CPU time per frame (all threads): a loaded machine moves it
                    # far less than the wall time
                    "cpu": summary(s["cpu"]),
                    "cpu_vs_no_shadows": ratio(median(s["cpu"]),
                                               median(samples[(w, h, "no shadows", n)]["cpu"]))}
            rows.append(row)
    tri = rend[(sizes[0][0], sizes[0][1], "no shadows")].prepared.triangle_count
    return {"workload": f"Spot on a floor (benchmarks/spot_floor.yaml), {tri:,} triangles, "
                        f"a directional and a point light, 2048² maps ({texels / 1e6:.1f}M texels)",
            "threads": counts, "rounds": rounds, "frames": frames, "warmup": warmup,
            "texels": texels, "rows": rows}


def _specs(R):
    R.render(reuse=True)
    return R.shadow_maps.specs


def markdown(m):
    if not m:
        return []
    if m.get("skipped"):
        return ["", f"## Shadows — skipped: {m['skipped']}"]

    def x(v):
        return "—" if v is None else f"{v:.2f}×"
    counts = m["threads"]
    lines = ["", f"## Shadows: {m['workload']}", "",
             f"{m['rounds']} interleaved rounds × ({m['warmup']} warm-up + {m['frames']} timed "
             "frames) of each kind and thread count, the camera orbiting; frame = the frame's "
             "own timer, shadow pass = the depth-only map loop, CPU = the process's CPU time "
             "per frame (all threads); median [min–max] ms; per round: "
             f"each round's median ({counts[0]} threads).", ""]
    head = ["frame", "frames"]
    for n in counts:
        head += [f"{n} thread{'s' if n > 1 else ''} ms", "vs no shadows", "shadow pass ms",
                 "shadow-pass share", "CPU ms", "CPU vs no shadows"]
    head.append(f"per round ({counts[0]} threads)")
    lines += ["| " + " | ".join(head) + " |", "|---|---|" + "---:|" * (len(head) - 2)]
    for r in m["rows"]:
        cells = [f"{r['size'][0]}×{r['size'][1]}", r["kind"]]
        for n in counts:
            t = r[f"threads_{n}"]
            share = "—" if r["kind"] != "maps rendered" else f"{t['shadow_share'] * 100:.0f} %"
            cells += [spread(t["frame"]), x(t["vs_no_shadows"]), spread(t["shadow_pass"]), share,
                      spread(t["cpu"]), x(t["cpu_vs_no_shadows"])]
        cells.append(" / ".join(f"{v:.3g}" for v in r[f"threads_{counts[0]}"]["round_medians_ms"]))
        lines.append("| " + " | ".join(cells) + " |")
    return lines
