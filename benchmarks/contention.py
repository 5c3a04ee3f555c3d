"""The contention section: ours and llvmpipe on a shared machine, with neighbours started here.

Conditions, each measured in several interleaved rounds (per round and condition: start the
neighbours, our timed block, one peer process, stop the neighbours): no neighbour; one busy-loop
process; two busy-loop processes; a second raster process rendering Spot 1920x1080 texture in a
loop. Every neighbour ends itself after a deadline and is also ended by its own PID when its
condition is done, so nothing outlives the section. The workload is Spot 700^2 texture with 2
threads (ours) and llvmpipe's default threads.
"""
import os
import subprocess
import sys
import time

from . import machine
from .peer import combine, workload_args
from .stats import median, ratio, summary

CONDITIONS = [
    ("none", "none (idle machine)", ()),
    ("busy1", "one busy-loop process", ("busy",)),
    ("busy2", "two busy-loop processes", ("busy", "busy")),
    ("raster1080", "a second raster process rendering Spot 1080p in a loop", ("raster",)),
]
NEIGHBOUR_DEADLINE_S = 240          # a neighbour never runs longer than this on its own

_BUSY = "import time\nt = time.time() + {s}\nwhile time.time() < t:\n    pass\n"
_RASTER = r"""
import sys, time
t_end = time.time() + float(sys.argv[1])
import rasterizer
sc = rasterizer.load_scene(sys.argv[2], assets=[sys.argv[3]],
                           overrides=["render.width=1920", "render.height=1080"])
R = rasterizer.Renderer(sc)
R.render(reuse=True)
print("ready", flush=True)
while time.time() < t_end:
    R.render(reuse=True)
"""


class Neighbours:
    """The neighbour processes of one condition; stop() ends them by PID."""

    def __init__(self, kinds, repo, assets):
        self.procs = []
        env = dict(os.environ, PYTHONPATH=os.pathsep.join(
            [str(repo)] + [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]))
        for kind in kinds:
            if kind == "busy":
                p = subprocess.Popen([sys.executable, "-c", _BUSY.format(s=NEIGHBOUR_DEADLINE_S)],
                                     stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            else:
                scene = str(repo / "scenes" / "games101" / "texture.yaml")
                p = subprocess.Popen([sys.executable, "-c", _RASTER, str(NEIGHBOUR_DEADLINE_S),
                                      scene, str(assets)], stdout=subprocess.PIPE,
                                     stderr=subprocess.DEVNULL, text=True, env=env)
                p.stdout.readline()             # its first frame is done: now it is rendering
            self.procs.append(p)
        time.sleep(0.3 if self.procs else 0.0)      # let them reach their steady state

    def stop(self):
        for p in self.procs:
            if p.poll() is None:
                p.terminate()
        for p in self.procs:
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
        self.procs = []


def run(ctx, rounds, frames, warmup):
    """-> {"workload", "rows": [...], "rounds", "frames"} or {"skipped": why}."""
    from .ours import Ours, usable_threads
    from .scenes import games101
    if ctx.assets is None:
        return {"skipped": "Spot assets not found (use --assets DIR or RASTER_ASSETS)"}
    threads = usable_threads(2)
    ours = Ours(games101(ctx.repo, "texture", 700, 700, 1, ctx.assets))
    ours.prime(threads)
    use_peer = ctx.peer.available
    wl = _Workload()
    base = workload_args(wl, ctx.spot()) if use_peer else None
    samples = {key: {"ours": [], "peer": [], "load": []} for key, _, _ in CONDITIONS}
    for r in range(rounds):
        for key, label, kinds in CONDITIONS:
            ctx.log(f"contention: round {r + 1}/{rounds}, {label}")
            nb = Neighbours(kinds, ctx.repo, ctx.assets)
            try:
                samples[key]["load"].append(machine.loadavg())
                for _ in range(warmup):
                    ours.R.render(threads=threads, reuse=True)
                for _ in range(frames):
                    f = ours.R.render(threads=threads, reuse=True)
                    samples[key]["ours"].append(f.stats["timings"]["frame"] * 1e3)
                if use_peer:
                    out = ctx.peer.run(base + ["--frames", frames, "--warmup", warmup])
                    samples[key]["peer"].append(out)
                samples[key]["load"].append(machine.loadavg())
            finally:
                nb.stop()
    rows = []
    idle = {}
    for key, label, _ in CONDITIONS:
        s = samples[key]
        o = summary(s["ours"])
        p = combine(s["peer"]) if use_peer else {"skipped": ctx.peer.reason}
        row = {"condition": key, "neighbour": label, "ours": o, "peer": p,
               "load_1m": [x[0] for x in s["load"] if x]}
        if key == "none":
            idle = {"ours": o["median_ms"], "peer": p.get("median_ms")}
        rows.append(row)
    for row in rows:
        o, p = row["ours"], row["peer"]
        row["ratio"] = ratio(o["median_ms"], p.get("median_ms"))
        row["ours_slowdown"] = ratio(o["median_ms"], idle.get("ours"))
        row["peer_slowdown"] = ratio(p.get("median_ms"), idle.get("peer"))
        row["ours_round_medians_ms"] = _round_medians(samples[row["condition"]]["ours"], rounds)
    return {"workload": "spot-texture-700 (scenes/games101/texture.yaml)", "threads": threads,
            "rounds": rounds, "frames": frames, "warmup": warmup, "rows": rows}


def _round_medians(xs, rounds):
    n = len(xs) // max(rounds, 1)
    return [round(median(xs[i * n:(i + 1) * n]), 3) for i in range(rounds)] if n else []


class _Workload:
    """The peer's side of the workload (see peer.workload_args)."""
    width = height = 700
    shader = "texture"
    spp = 1
    sphere = None
