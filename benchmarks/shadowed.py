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
median of per-frame shares; maps and map tiles rendered per frame from frame.stats (a map pass
renders only the tiles the receivers in view sample).

With pyrender's venv (--pyrender-python or RASTER_PYRENDER_PYTHON), pyrender_rows adds
pyrender's Spot set-up (../shared/peers/pyrender_peer.py) rendered by both, without and with a
directional shadow, in interleaved rounds.
"""
import copy
import dataclasses
import math
import os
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
    """-> {"workload", "rows": [...], "pyrender": {...}, ...} or {"skipped": why}. Every (size,
    kind, thread count) in each round, in that order."""
    from .ours import usable_threads
    import rasterizer
    if ctx.assets is None:
        return {"skipped": "Spot assets not found (use --assets DIR or RASTER_ASSETS)"}
    counts = list(dict.fromkeys(usable_threads(t) for t in thread_counts))
    rend = {}
    for w, h in sizes:
        lit = rasterizer.Renderer(scene(ctx.assets, w, h))
        rend.update({(w, h, KINDS[0]): rasterizer.Renderer(scene(ctx.assets, w, h, False)),
                     (w, h, KINDS[1]): lit, (w, h, KINDS[2]): lit})
    keys = [(w, h, k, n) for w, h in sizes for k in KINDS for n in counts]
    for key in keys:                            # JIT, maps and buffers before any timing
        _frame(rend, key, 0), _frame(rend, key, 1)
    for w, h in sizes:
        rend[(w, h, KINDS[1])].shadow_maps.complete()      # a turntable's whole maps
    samples = {key: [] for key in keys}
    step = 2
    for r in range(rounds):
        for key in keys:
            ctx.log(f"shadows: round {r + 1}/{rounds}, {key[0]}x{key[1]} {key[2]}, "
                    f"{key[3]} thread(s)")
            for i in range(warmup + frames):
                s = _frame(rend, key, step)
                step += 1
                if i >= warmup:
                    samples[key].append(s)
    rows = [_row(samples, w, h, kind, counts, rounds, frames) for w, h in sizes for kind in KINDS]
    lit = rend[(sizes[0][0], sizes[0][1], KINDS[1])]
    texels = sum(s.res * s.res for s in lit.shadow_maps.specs)
    tri = lit.prepared.triangle_count
    return {"workload": f"Spot on a floor (benchmarks/spot_floor.yaml), {tri:,} triangles, "
                        f"a directional and a point light, 2048² maps ({texels / 1e6:.1f}M texels)",
            "threads": counts, "rounds": rounds, "frames": frames, "warmup": warmup,
            "texels": texels, "rows": rows,
            "pyrender": pyrender_rows(ctx, rounds, frames, warmup, counts[0])}


def _camera(cam0, k):
    """The scene's camera orbited about its target by k/240 of a turn (a turntable)."""
    a = 2 * math.pi * k / 240
    t = np.asarray(cam0.target, np.float64)
    v = np.asarray(cam0.eye, np.float64) - t
    r, a0 = math.hypot(v[0], v[2]), math.atan2(v[0], v[2])
    return dataclasses.replace(cam0, eye=t + np.array([r * math.sin(a0 + a), v[1],
                                                       r * math.cos(a0 + a)]))


def _frame(rend, key, k):
    """One frame of kind key[2] at step k of the orbit: (frame ms, map pass ms, maps rendered,
    map tiles rendered, process CPU ms)."""
    w, h, kind, threads = key
    R = rend[(w, h, kind)]
    if kind == "maps rendered":
        R.shadow_maps.invalidate()
    c0 = time.process_time()
    f = R.render(camera=_camera(R.scene.camera, k), threads=threads, reuse=True)
    cpu = (time.process_time() - c0) * 1e3
    t, st = f.stats["timings"], f.stats
    rendered = st.get("shadow_maps_rendered", 0)
    return (t["frame"] * 1e3, t.get("shadow_maps", 0.0) * 1e3, rendered,
            st.get("shadow_tiles_rendered", 0) if rendered else 0, cpu)


def _row(samples, w, h, kind, counts, rounds, frames):
    row = {"size": [w, h], "kind": kind}
    for n in counts:
        fr, mp, rendered, tiles, cpu = (list(c) for c in zip(*samples[(w, h, kind, n)]))
        base = list(zip(*samples[(w, h, KINDS[0], n)]))
        row[f"threads_{n}"] = {
            "frame": summary(fr), "shadow_pass": summary(mp) if kind == KINDS[2] else None,
            "shadow_share": round(median([m / f if f > 0 else 0.0 for m, f in zip(mp, fr)]), 4),
            "maps_per_frame": median(rendered), "map_tiles_per_frame": median(tiles),
            "round_medians_ms": [round(median(fr[i * frames:(i + 1) * frames]), 3)
                                 for i in range(rounds)],
            "vs_no_shadows": ratio(median(fr), median(base[0])),
            # the process's CPU time per frame (all threads): a loaded machine moves it far
            # less than the wall time
            "cpu": summary(cpu), "cpu_vs_no_shadows": ratio(median(cpu), median(base[4]))}
    return row


# ------------------------------------------------------------------------------ pyrender

PYRENDER_KINDS = ("no shadows", "shadowed, maps reused", "shadowed, maps rendered")


def pyrender_scene(assets, shadows=True):
    """pyrender_peer.py's set-up as our scene: Spot R_y(140°)·S(2.5), an 8 × 8 floor (the top
    of its 0.05 box at y = -1.975), the camera at (0, 0, 10) with fov 45, a point light at (20,
    20, 20) and, shadowed, a sun along R_x(-60°)·(0, 0, -1) with a 2048² map (pyrender's size)."""
    import rasterizer
    import yaml
    d = yaml.safe_load(SCENE.read_text())
    d["render"].update(width=700, height=700)
    d["camera"] = {"eye": [0, 0, 10], "target": [0, 0, 0], "fov": 45, "near": 0.1, "far": 50}
    d["lights"] = {"ambient": 0.1, "points": [{"position": [20, 20, 20], "intensity": 300}],
                   "directional": [{"direction": [0, -math.sin(math.radians(60)), -0.5],
                                    "irradiance": 0.8,
                                    "shadow": {"resolution": 2048} if shadows else None}]}
    d["objects"][0].update(primitive={"type": "plane", "size": 8, "divisions": 1},
                           transform={"translate": [0, -1.975, 0]})
    return rasterizer.load_scene(d, assets=[str(assets)])


def pyrender_rows(ctx, rounds, frames, warmup, threads):
    """Ours against pyrender_peer.py on the same view, in interleaved rounds: our render() call
    of the 8-bit image only (what pyrender's render, which reads the image back, compares with)
    with `threads` threads, then one pyrender process without and one with its shadow."""
    import rasterizer
    from .peer import Peer
    args = getattr(ctx, "args", None)
    python = getattr(args, "pyrender_python", None) or os.environ.get("RASTER_PYRENDER_PYTHON")
    script = os.environ.get("RASTER_PYRENDER_SCRIPT") or str(
        Path(__file__).resolve().parents[2] / "shared" / "peers" / "pyrender_peer.py")
    if not python:
        return {"skipped": "no pyrender venv (--pyrender-python or RASTER_PYRENDER_PYTHON)"}
    peer = Peer(Path(script).parent, python, script)
    if not peer.available:
        return {"skipped": peer.reason}
    R = {k: rasterizer.Renderer(pyrender_scene(ctx.assets, k != PYRENDER_KINDS[0]))
         for k in PYRENDER_KINDS}
    spot = ctx.assets / "spot"
    base = ["--mesh", spot / "spot_triangulated_good.obj", "--texture", spot / "spot_texture.png",
            "--frames", frames, "--warmup", warmup]

    def ours(kind):
        if kind == PYRENDER_KINDS[2] and R[kind].shadow_maps is not None:
            R[kind].shadow_maps.invalidate()
        t0 = time.perf_counter()
        R[kind].render(threads=threads, reuse=True, encode8=True, linear=False)
        return (time.perf_counter() - t0) * 1e3

    for k in PYRENDER_KINDS:
        ours(k)
    mine = {k: [] for k in PYRENDER_KINDS}
    theirs = {False: [], True: []}
    for r in range(rounds):
        ctx.log(f"shadows: round {r + 1}/{rounds}, pyrender's view, ours then pyrender")
        for k in PYRENDER_KINDS:
            mine[k] += [ours(k) for _ in range(warmup + frames)][warmup:]
        for sh in theirs:
            theirs[sh].append(peer.run(base + (["--shadows"] if sh else [])))
    peers = {sh: _processes(runs) for sh, runs in theirs.items()}
    rows = []
    for k in PYRENDER_KINDS:
        p = peers[k != PYRENDER_KINDS[0]]
        rows.append({"kind": k, "ours": summary(mine[k]), "pyrender": p,
                     "ratio": ratio(median(mine[k]), p.get("median_ms"))})
    return {"threads": threads, "rows": rows, "python": python, "script": script}


def _processes(runs):
    """pyrender's processes -> median of their medians, min of their mins, each median."""
    ok = [r for r in runs if "error" not in r]
    if not ok:
        return {"error": runs[0]["error"] if runs else "not run"}
    return {"median_ms": round(median([r["median_ms"] for r in ok]), 3),
            "min_ms": min(r["min_ms"] for r in ok),
            "process_medians_ms": [r["median_ms"] for r in ok], "processes": len(ok),
            "covered": ok[0].get("covered"), "errors": [r["error"] for r in runs if "error" in r]}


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
    return lines + pyrender_markdown(m.get("pyrender"))


def pyrender_markdown(p):
    if not p:
        return []
    if p.get("skipped"):
        return ["", f"pyrender's shadowed frame — skipped: {p['skipped']}"]
    lines = ["", "pyrender's view (benchmarks/shadowed.py pyrender_scene: Spot and an 8 × 8 floor, "
             "a point light and a sun with a 2048² map), 700²: our render() call of the 8-bit "
             f"image only, {p['threads']} threads, against pyrender_peer.py's render (on "
             "llvmpipe, reading the image back; its map is rendered every frame), one pyrender "
             "process per round and kind; median [min–max] ms", "",
             "| frame | ours ms | pyrender ms | pyrender per process | ours / pyrender |",
             "|---|---:|---:|---:|---:|"]
    for r in p["rows"]:
        q = r["pyrender"]
        theirs = "—" if "error" in q else f"{q['median_ms']:.3g} (min {q['min_ms']:.3g})"
        per = " / ".join(f"{v:.3g}" for v in q.get("process_medians_ms", []))
        x = "—" if r["ratio"] is None else f"{r['ratio']:.2f}×"
        lines.append(f"| {r['kind']} | {spread(r['ours'])} | {theirs} | {per} | {x} |")
    return lines
