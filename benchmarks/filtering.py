"""The filtering section: what anisotropic texture filtering costs against trilinear.

scenes/checker_plane.yaml (a 2048² checkerboard seen at a grazing angle: most pixels' footprints
are long and thin) at 960×540, the same scene with `filter: trilinear` and `filter: anisotropic`
(max_anisotropy 16 and 4), one Renderer each, in interleaved rounds so that a neighbour's load
falls on every kind alike. Frame times are the frame's own timer (frame.stats timings, JIT
excluded); the texture phase is not timed separately (the whole frame is what a user waits for).
"""
from pathlib import Path

from .rounds import header, interleaved, row
from .stats import spread

KINDS = (("trilinear", None), ("anisotropic ×4", 4), ("anisotropic ×16", 16))
SIZES = ((960, 540),)
SCENE = Path(__file__).resolve().parent.parent / "scenes" / "checker_plane.yaml"


def scene(width, height, max_anisotropy=None):
    import rasterizer
    ov = [f"render.width={width}", f"render.height={height}"]
    if max_anisotropy is not None:
        ov += ["textures.checks.filter=anisotropic",
               f"textures.checks.max_anisotropy={max_anisotropy}"]
    return rasterizer.load_scene(str(SCENE), overrides=ov)


def run(ctx, rounds, frames, warmup, sizes=SIZES, threads=2):
    """-> {"workload", "rows": [...], ...}: every (size, kind) in each round, in that order."""
    from .ours import usable_threads
    import rasterizer
    n = usable_threads(threads)
    rend = {(w, h, k): rasterizer.Renderer(scene(w, h, a)) for w, h in sizes for k, a in KINDS}
    times = interleaved(ctx, "filtering", rend, rounds, frames, warmup, n)
    rows = [{"size": [w, h], "kind": k,
             **row(times[(w, h, k)], times[(w, h, KINDS[0][0])], rounds, frames, "vs_trilinear")}
            for w, h in sizes for k, _ in KINDS]
    return {"workload": "grazing checkerboard (scenes/checker_plane.yaml, 2048² checker, 1 spp)",
            "threads": n, "rounds": rounds, "frames": frames, "warmup": warmup, "rows": rows}


def markdown(m):
    if not m:
        return []
    if m.get("skipped"):
        return ["", f"## Texture filtering — skipped: {m['skipped']}"]
    lines = ["", f"## Texture filtering: {m['workload']}", "",
             header(m) + "; per round: each round's median.", "",
             "| frame | filter | ms | vs trilinear | per round |", "|---|---|---:|---:|---|"]
    for r in m["rows"]:
        lines.append(f"| {r['size'][0]}×{r['size'][1]} | {r['kind']} | {spread(r['frame'])} | "
                     f"{r['vs_trilinear']:.2f}× | "
                     + " / ".join(f"{v:.3g}" for v in r["round_medians_ms"]) + " |")
    return lines
