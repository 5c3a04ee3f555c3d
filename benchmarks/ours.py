"""Our side: timed frames of a rasterizer.Renderer (frame.stats timings exclude JIT).

Per timed frame pair: a plain frame (linear float image; compared with the peer's render +
glFinish) and a frame with only the 8-bit image, written in the tile loop (Renderer.render(encode8=True,
linear=False); compared with the peer's render + glReadPixels). The per-stage breakdown: the front end's stages
(wall time) and the tile loop itself, then the tile loop's phases from a few extra frames of its
instrumented variant (time stamp counter ticks around each phase, summed over tiles and workers,
so the phases add up to the loop's CPU time, not its wall time).
"""
import time

import numpy as np

from .stats import median, summary

FRONT = ("vertex", "clip_setup", "bin", "tiles")
PHASES = ("raster", "list", "interpolate", "texture", "shade", "resolve")
STAGES = FRONT + PHASES
PROFILED_FRAMES = 3


def usable_threads(n):
    import numba
    return max(1, min(int(n), numba.config.NUMBA_NUM_THREADS))


class Ours:
    """One Renderer for a scene; ``frames()`` appends timed samples, ``result()`` summarises."""

    def __init__(self, scene):
        import rasterizer
        t0 = time.perf_counter()
        self.scene = scene
        self.R = rasterizer.Renderer(scene)
        self.prepare_s = time.perf_counter() - t0
        self.triangles = self.R.prepared.triangle_count
        self.samples = {}          # threads -> {"frame": [...], "encode": [...], ...}
        self.first = None          # the first frame's JIT stats
        self.last_image = None

    def _one(self, threads, encode8=False, profile=False):
        t0 = time.perf_counter()
        # the 8-bit frame is 8-bit output only (the peer's readback has no float image either)
        f = self.R.render(threads=threads, encode8=encode8, profile=profile, reuse=True,
                          linear=not encode8)
        return f, time.perf_counter() - t0

    def prime(self, threads):
        """Untimed first frames (JIT compile or cache load, buffer allocation) of every variant
        the timed frames use."""
        t0 = time.perf_counter()
        f, _ = self._one(threads)
        if self.first is None:
            self.first = {"wall_s": round(time.perf_counter() - t0, 4),
                          "jit_compile_s": round(float(f.stats.get("jit_compile_s", 0.0)), 4),
                          "jit_cache_load_s": round(float(f.stats.get("jit_cache_load_s", 0.0)), 4),
                          "frame_s": round(float(f.stats["timings"]["frame"]), 5)}
        self._one(threads, encode8=True)
        self._one(threads, encode8=True, profile=True)
        return f

    def frames(self, threads, warmup, n):
        for _ in range(max(0, warmup)):
            self._one(threads)
            self._one(threads, encode8=True)
        s = self.samples.setdefault(threads, {"frame": [], "with_encode": [], "wall": [],
                                              "rounds": [], "stages": {}, "jit_in_timed_s": 0.0})
        rnd = []
        for _ in range(n):
            f, wall = self._one(threads)
            f8, _ = self._one(threads, encode8=True)
            t = f.stats["timings"]
            s["frame"].append(t["frame"] * 1e3)
            s["with_encode"].append(f8.stats["timings"]["frame"] * 1e3)
            s["wall"].append(wall * 1e3)
            rnd.append(t["frame"] * 1e3)
            for k in FRONT:
                if k in t:
                    s["stages"].setdefault(k, []).append(t[k] * 1e3)
            for g in (f, f8):
                s["jit_in_timed_s"] += float(g.stats.get("jit_compile_s", 0.0)) + \
                    float(g.stats.get("jit_cache_load_s", 0.0))
            s["threads_reported"] = f.stats.get("threads")
            self.last_image = f8.image8
        for _ in range(PROFILED_FRAMES):
            f, _ = self._one(threads, encode8=True, profile=True)
            for k, v in f.stats["tile_phases_s"].items():
                s["stages"].setdefault(k, []).append(v * 1e3)
        s["rounds"].append(round(median(rnd), 4) if rnd else None)

    def result(self, threads):
        s = self.samples.get(threads)
        if not s or not s["frame"]:
            return None
        out = dict(summary(s["frame"]))
        out["round_medians_ms"] = s["rounds"]
        out["with_encode"] = summary(s["with_encode"])
        out["encode_median_ms"] = round(median(s["with_encode"]) - median(s["frame"]), 4)
        out["wall_median_ms"] = round(median(s["wall"]), 4)
        out["stages_ms"] = {k: round(median(v), 4) for k, v in s["stages"].items()}
        out["threads"] = s.get("threads_reported", threads)
        out["jit_during_timed_s"] = round(s["jit_in_timed_s"], 4)
        if self.last_image is not None:
            out["covered_px"] = int(np.count_nonzero(self.last_image.any(axis=-1)))
        return out


def image_diff(ours_rgb8, peer_png):
    """Compare our 8-bit frame with the peer's PNG (rasterizer.core.metrics, in 8-bit levels): mean
    |Δ| over channels, p99 of the per-pixel max |Δ| (0..255), share of pixels with some channel
    off by more than 8 levels."""
    from rasterizer.core import metrics
    try:
        import imageio.v3 as iio
        peer = np.ascontiguousarray(iio.imread(peer_png)[..., :3])
    except Exception as e:  # noqa: BLE001 - reporting only
        return {"error": f"{type(e).__name__}: {e}"}
    ours = np.ascontiguousarray(np.asarray(ours_rgb8)[..., :3])
    try:
        m = metrics.compare(ours, peer, threshold=8 / 255)
        px, _ = metrics.error_map(ours, peer)
    except metrics.ImageError as e:
        return {"error": str(e)}
    return {"mean_abs": round(m["mean_abs"] * 255, 3),
            "p99_abs": float(np.percentile(px * 255, 99)),
            "frac_gt_8": round(m["share_over"], 5)}
