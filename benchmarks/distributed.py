"""The `distributed` benchmark section: 2 single-threaded Dask workers against one process with
2 threads, side by side in interleaved rounds, on a 240-frame turntable of Spot 700² texture
(GIF) and a 50-scene batch (variants of the shipped scenes at 320×240); plus the scheduler's
overhead per task and the bytes moved per task.

Both sides run the real commands (`raster turntable` / `raster render-batch`, in this process
through click): in-process with --threads 2, distributed with --scheduler pointing at a
LocalCluster of 2 worker processes started here, kept for all rounds (like `dask worker`s that
stay up; their kernels stay loaded as this process's do, their turntable Renderers are dropped
before each round). End to end, a fresh `--workers 2` process (cluster start-up included) against
a fresh in-process one, is timed once per round as well.
"""
from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

from . import machine

TURNTABLE_FRAMES = 240
BATCH_SCENES = 50
BATCH_SIZE = (320, 240)
NOOP_TASKS = 300


def _summary(xs):
    xs = [float(x) for x in xs]
    return {"median": round(statistics.median(xs), 4), "min": round(min(xs), 4),
            "max": round(max(xs), 4), "n": len(xs)}


def batch_scenes(repo: Path, folder: Path, n=BATCH_SCENES) -> list[Path]:
    """n variants of the shipped scenes (camera field of view changed per copy), written to
    folder; Spot paths resolve through --assets."""
    import yaml
    shipped = sorted((repo / "scenes").rglob("*.yaml"))
    folder.mkdir(parents=True, exist_ok=True)
    out = []
    k = 0
    while len(out) < n:
        for src in shipped:
            if len(out) >= n:
                break
            data = yaml.safe_load(src.read_text())
            cam = data.setdefault("camera", {}) or {}
            data["camera"] = cam
            cam["fov"] = float(cam.get("fov", 45)) + 2.0 * k
            p = folder / f"{src.parent.name}_{src.stem}_{k}.yaml"
            p.write_text(yaml.safe_dump(data, sort_keys=False))
            out.append(p)
        k += 1
    return out


def _cli(ctx, args):
    """Run a `raster` command in this process (ctx.invoke, given by `raster bench`: the command's
    own time in a warm process) or, from `python -m benchmarks`, in a fresh process."""
    args = [str(a) for a in args]
    t0 = time.perf_counter()
    if ctx.invoke is not None:
        code, out, err = ctx.invoke(args)
    else:
        p = subprocess.run([sys.executable, "-m", "cli.main", *args], capture_output=True,
                           text=True, timeout=600)
        code, out, err = p.returncode, p.stdout, p.stderr
    dt = time.perf_counter() - t0
    if code != 0:
        raise RuntimeError(f"raster {' '.join(args[:2])}: exit {code}: {(err or out)[-300:]}")
    return dt, json.loads(out)


def _subprocess(args, env):
    t0 = time.perf_counter()
    p = subprocess.run([sys.executable, "-m", "cli.main", *map(str, args)], env=env,
                       capture_output=True, text=True, timeout=600)
    if p.returncode != 0:
        raise RuntimeError(f"raster {args[0]}: exit {p.returncode}: {p.stderr[-300:]}")
    return time.perf_counter() - t0


def scheduler_overhead(client, n=NOOP_TASKS) -> dict:
    """Wall time per empty task: n submitted one by one and gathered with as_completed."""
    from distributed import as_completed

    from raster_dask import worker
    per = []
    for _ in range(3):
        t0 = time.perf_counter()
        futs = [client.submit(worker.noop, i, pure=False) for i in range(n)]
        for f in as_completed(futs, loop=client.loop):
            f.result()
        per.append((time.perf_counter() - t0) / n * 1e3)
        del futs
    return {"tasks": n, "ms_per_task": _summary(per)}


def client_costs(scenes, assets, spot) -> dict:
    """What stays serial on the client: checking + bundling each scene before it is sent (ms per
    scene; render-batch's check_scene: no mesh read), and assembling a GIF from workers' palette frames (ms per frame)."""
    import dataclasses
    import math

    import rasterizer
    from rasterizer.core.transforms import orbit_eye
    from rasterizer.frame.output import save_gif_frames
    from rasterizer.scene import bundle
    from rasterizer.frame import output
    from raster_dask.worker import gif_frame_png
    from rasterizer.scene.build import check_scene
    prep = []
    for p in scenes:
        t0 = time.perf_counter()
        sc = check_scene(str(p), overrides=[f"render.width={BATCH_SIZE[0]}",
                                            f"render.height={BATCH_SIZE[1]}"],
                         assets=assets, confine=True)
        bundle.bundle_scene(sc, assets)
        prep.append((time.perf_counter() - t0) * 1e3)
    sc = rasterizer.load_scene(str(spot), assets=assets)
    R = rasterizer.Renderer(sc)
    frames = []
    for i in range(24):
        c = dataclasses.replace(sc.camera, eye=orbit_eye(sc.camera.eye, sc.camera.target,
                                                         sc.camera.up, 2 * math.pi * i / 24))
        frames.append(gif_frame_png(output.encode8(R.render(camera=c).color,
                                                   sc.render.color_space, sc.render.exposure)))
    t0 = time.perf_counter()
    save_gif_frames(Path(os.devnull), frames, 24)
    gif_ms = (time.perf_counter() - t0) * 1e3 / len(frames)
    return {"prep_ms_per_scene": _summary(prep), "gif_assembly_ms_per_frame": round(gif_ms, 3),
            "palette_png_bytes_per_frame": round(statistics.mean(map(len, frames)))}


def summarize(out, t, traffic):
    """Per-workload seconds, frames per second and speed-ups from the rounds' timings `t`."""
    for key, frames, sec in (("tt", TURNTABLE_FRAMES, out["turntable"]),
                             ("bt", BATCH_SCENES, out["batch"])):
        loc = [frames / x for x in t[f"{key}_local"]]
        dis = [frames / x for x in t[f"{key}_dist"]]
        sec["in_process_2_threads"] = {"seconds": _summary(t[f"{key}_local"]),
                                       "frames_per_s": _summary(loc)}
        sec["dask_2_workers"] = {"seconds": _summary(t[f"{key}_dist"]),
                                 "frames_per_s": _summary(dis)}
        sec["speedup"] = _summary([a / b for a, b in zip(dis, loc)])
        sec["traffic"] = traffic["turntable" if key == "tt" else "batch"]
    out["batch"]["end_to_end"] = {
        "in_process_2_threads_s": _summary(t["e2e_local"]),
        "workers_2_s": _summary(t["e2e_dist"]),
        "speedup": _summary([a / b for a, b in zip(t["e2e_local"], t["e2e_dist"])])}


def run(ctx) -> dict:
    from distributed import Client

    from raster_dask import worker
    from raster_dask.cluster import local_cluster
    repo = Path(__file__).resolve().parents[1]
    if ctx.assets is None:
        return {"skipped": "Spot assets not found (use --assets DIR)"}
    rounds = ctx.args.rounds or 3
    # the batch's copies of the shipped scenes find Spot and the scenes' own files (pbr_spheres.glb)
    # through --assets
    assets = ["--assets", str(ctx.assets), "--assets", str(repo / "scenes")]
    tmp = ctx.tmp / "distributed"
    scenes_dir = tmp / "batch"
    batch_scenes(repo, scenes_dir)
    spot = repo / "scenes" / "games101" / "texture.yaml"
    tt = ["turntable", spot, "--frames", TURNTABLE_FRAMES, *assets, "--json"]
    bt = ["render-batch", scenes_dir, "--width", BATCH_SIZE[0], "--height", BATCH_SIZE[1],
          *assets, "--json"]
    env = dict(os.environ)
    env["PYTHONPATH"] = str(repo) + os.pathsep + env.get("PYTHONPATH", "")
    out = {"rounds": rounds, "turntable": {"frames": TURNTABLE_FRAMES, "scene":
                                           "games101/texture 700x700"},
           "batch": {"scenes": BATCH_SCENES, "size": list(BATCH_SIZE)},
           "load_before": machine.loadavg()}
    meter = machine.CpuMeter()
    cluster = local_cluster(2)
    client = Client(cluster, set_as_default=False)
    try:
        client.wait_for_workers(2, timeout=60)
        addr = ["--scheduler", cluster.scheduler_address]
        # warm both sides once (kernel cache loads, first-use costs), untimed
        _cli(ctx, tt[:2] + ["--frames", 8, "-o", tmp / "w.gif"] + tt[4:] + ["--threads", 2])
        _cli(ctx, tt[:2] + ["--frames", 8, "-o", tmp / "w2.gif"] + tt[4:] + addr)
        _cli(ctx, bt + ["--out-dir", tmp / "w-local", "--threads", 2])
        _cli(ctx, bt + ["--out-dir", tmp / "w-dist"] + addr)
        t = {"tt_local": [], "tt_dist": [], "bt_local": [], "bt_dist": [], "e2e_local": [],
             "e2e_dist": []}
        traffic = {}
        identical = True
        for r in range(rounds):
            client.run(worker.forget_renderers)
            dt, _ = _cli(ctx, tt[:2] + ["-o", tmp / "tl.gif"] + tt[2:] + ["--threads", 2])
            t["tt_local"].append(dt)
            dt, doc = _cli(ctx, tt[:2] + ["-o", tmp / "td.gif"] + tt[2:] + addr)
            t["tt_dist"].append(dt)
            traffic["turntable"] = doc.get("traffic")
            identical &= (tmp / "tl.gif").read_bytes() == (tmp / "td.gif").read_bytes()
            dt, _ = _cli(ctx, bt + ["--out-dir", tmp / f"bl{r}", "--threads", 2])
            t["bt_local"].append(dt)
            dt, doc = _cli(ctx, bt + ["--out-dir", tmp / f"bd{r}"] + addr)
            t["bt_dist"].append(dt)
            traffic["batch"] = doc.get("traffic")
            identical &= all((tmp / f"bl{r}" / p.name).read_bytes() == p.read_bytes()
                             for p in (tmp / f"bd{r}").glob("*.png"))
            # end to end: fresh processes, the distributed one starting its own cluster
            t["e2e_local"].append(_subprocess(bt + ["--out-dir", tmp / f"el{r}", "--threads", 2],
                                              env))
            t["e2e_dist"].append(_subprocess(bt + ["--out-dir", tmp / f"ed{r}", "--workers", 2],
                                             env))
        out["overhead"] = scheduler_overhead(client)
        out["client"] = client_costs(sorted(scenes_dir.glob("*.yaml")), assets[1::2], spot)
    finally:
        client.close(timeout=20)
        cluster.close(timeout=20)
    summarize(out, t, traffic)
    out["bit_identical"] = identical
    out["load_after"] = machine.loadavg()
    out["cpu"] = meter.stop()
    return out


def markdown(d) -> list[str]:
    if not d:
        return []
    lines = ["", "## Distributed: 2 Dask workers (1 thread each) vs 1 process with 2 threads", ""]
    if d.get("skipped"):
        return lines + [f"skipped: {d['skipped']}"]

    def s(x, unit="", nd=2):
        return f"{x['median']:.{nd}f}{unit} ({x['min']:.{nd}f}–{x['max']:.{nd}f})"
    lines += ["| workload | in process, 2 threads | Dask, 2 workers | speed-up |", "|---|---:|---:|---:|"]
    tt, bt = d["turntable"], d["batch"]
    lines.append(f"| turntable {tt['frames']} frames, {tt['scene']} (frames/s) | "
                 f"{s(tt['in_process_2_threads']['frames_per_s'], '', 1)} | "
                 f"{s(tt['dask_2_workers']['frames_per_s'], '', 1)} | {s(tt['speedup'], '×')} |")
    lines.append(f"| batch {bt['scenes']} scenes {bt['size'][0]}x{bt['size'][1]} (scenes/s) | "
                 f"{s(bt['in_process_2_threads']['frames_per_s'], '', 1)} | "
                 f"{s(bt['dask_2_workers']['frames_per_s'], '', 1)} | {s(bt['speedup'], '×')} |")
    e = bt["end_to_end"]
    lines.append(f"| batch end to end, fresh process (s; --workers 2 starts its cluster) | "
                 f"{s(e['in_process_2_threads_s'])} | {s(e['workers_2_s'])} | {s(e['speedup'], '×')} |")
    o = d.get("overhead")
    if o:
        lines += ["", f"Scheduler overhead: {s(o['ms_per_task'], ' ms', 3)} per empty task "
                      f"({o['tasks']} tasks submitted one by one, gathered with as_completed)."]
    cl = d.get("client")
    if cl:
        lines.append(f"Serial on the client: checking + bundling a scene {s(cl['prep_ms_per_scene'], ' ms', 1)}; "
                     f"GIF assembly {cl['gif_assembly_ms_per_frame']:.1f} ms per frame "
                     f"({cl['palette_png_bytes_per_frame']} bytes per palette PNG frame).")
    for name, sec in (("turntable", tt), ("batch", bt)):
        tr = sec.get("traffic") or {}
        if tr:
            lines.append(f"Bytes per task ({name}): payload {tr['payload_bytes_per_task']:.0f}, "
                         f"file blobs {tr['blob_bytes_per_task']:.0f}, result "
                         f"{tr['result_bytes_per_task']:.0f} ({tr['tasks']} tasks).")
    lines.append(f"Outputs bit-identical: {'yes' if d.get('bit_identical') else 'NO'}; "
                 f"{d['rounds']} interleaved rounds, medians (min–max); load average "
                 f"{d.get('load_before')} → {d.get('load_after')}.")
    return lines
