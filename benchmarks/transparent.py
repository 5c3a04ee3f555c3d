"""The transparency section: what blending costs a frame, per method, against the same geometry
drawn opaque.

L = 1, 4, 16 glass panes (Blinn-Phong, opacity 0.3, one point light) fill the whole 640×360 view
in front of an opaque back wall, so every pixel has exactly L transparent layers over an opaque
surface; 1 sample per pixel. Kinds, each its own Renderer, timed in interleaved rounds:
  opaque     the same panes with alpha_mode opaque (the nearest one hides the rest)
  exact      render.transparency exact (every fragment sorted per sample)
  k_buffer4  the 4 nearest sorted, the rest merged
  weighted   weighted blended OIT (no sort)
Frame times are the frame's own timer (frame.stats timings, JIT excluded), 2 threads.
"""
import numpy as np

from .rounds import header, interleaved, row
from .stats import spread

LAYERS = (1, 4, 16)
KINDS = ("opaque", "exact", "k_buffer4", "weighted")
SIZE = (640, 360)


def scene(layers, kind, size=SIZE):
    import rasterizer as rz
    s = rz.Scene(width=size[0], height=size[1], background=[0.05, 0.05, 0.08],
                 ambient=0.2)
    s.camera = rz.Camera(eye=(0, 0, 4), target=(0, 0, 0), fov=50)
    s.lights.points = [rz.PointLight(position=(1, 2, 4), intensity=20)]
    wall = np.array([[-6, -4, -3], [6, -4, -3], [6, 4, -3], [-6, 4, -3]], np.float32)
    quad = [[0, 1, 2], [0, 2, 3]]
    s.add(rz.Mesh(wall, quad), material=rz.Material(color=(0.7, 0.6, 0.5), ks=0.1))
    for i in range(layers):
        z = 1.0 - 3.0 * (i + 0.5) / layers          # panes between z = 1 and z = -2
        v = np.array([[-5, -4, z], [5, -4, z], [5, 4, z], [-5, 4, z]], np.float32)
        m = rz.Material(color=[0.3 + 0.6 * (i % 3 == 0), 0.3 + 0.6 * (i % 3 == 1),
                               0.3 + 0.6 * (i % 3 == 2)], ks=0.5, shininess=80,
                        alpha_mode="opaque" if kind == "opaque" else "blend", opacity=0.3)
        s.add(rz.Mesh(v, quad), material=m)
    if kind == "k_buffer4":
        s.render.transparency, s.render.k_buffer = "k_buffer", 4
    elif kind == "weighted":
        s.render.transparency = "weighted"
    return s


def run(ctx, rounds, frames, warmup, layers=LAYERS, threads=2, size=SIZE):
    """-> {"workload", "rows": [...], ...}: every (layers, kind) in each round, in that order."""
    import rasterizer as rz
    from .ours import usable_threads
    n = usable_threads(threads)
    rend = {(L, k): rz.Renderer(scene(L, k, size)) for L in layers for k in KINDS}
    samples = interleaved(ctx, "transparency", rend, rounds, frames, warmup, n)
    rows = [{"layers": L, "kind": k,
             "fragments": rend[(L, k)].render(threads=n, reuse=True).stats.get(
                 "transparent_fragments", 0),
             **row(samples[(L, k)], samples[(L, "opaque")], rounds, frames, "vs_opaque")}
            for L in layers for k in KINDS]
    return {"workload": f"L glass panes filling a {size[0]}×{size[1]} view over an opaque wall, "
                        f"1 spp, Blinn-Phong, one point light",
            "threads": n, "rounds": rounds, "frames": frames, "warmup": warmup, "rows": rows}


def markdown(m):
    if not m:
        return []
    if m.get("skipped"):
        return ["", f"## Transparency — skipped: {m['skipped']}"]
    lines = ["", f"## Transparency: {m['workload']}", "",
             header(m) + "; per round: each round's median.", "",
             "| layers | method | frame ms | vs opaque | per round |", "|---|---|---:|---:|---:|"]
    for r in m["rows"]:
        x = "—" if r["vs_opaque"] is None else f"{r['vs_opaque']:.2f}×"
        lines.append(f"| {r['layers']} | {r['kind']} | {spread(r['frame'])} | {x} | "
                     + " / ".join(f"{v:.3g}" for v in r["round_medians_ms"]) + " |")
    return lines

