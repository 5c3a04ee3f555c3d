"""Timing a configuration like the benchmarks, and its error against the reference (the display
transform, image metrics through rasterizer.core.metrics, the silhouette mask of edge pixels)."""
from __future__ import annotations

import time

import numpy as np

from .knobs import DEPTH_JUMP, THRESHOLD

def display(color, exposure=0.0) -> np.ndarray:
    c = np.asarray(color, np.float64) * (2.0 ** exposure)
    return np.clip(np.nan_to_num(c, nan=0.0, posinf=1.0, neginf=0.0), 0.0, 1.0)

def image_metrics(img, ref, threshold=THRESHOLD, mask=None) -> dict:
    """Metrics of img vs ref (both already linear, clamped to [0, 1], (H, W, 3)): rmse, psnr,
    max_abs, share_over and, with mask (H, W) bool, edge_rmse (rasterizer.core.metrics.compare)."""
    from rasterizer.core import metrics
    c = metrics.compare(np.asarray(img, np.float64), np.asarray(ref, np.float64), threshold,
                        mask=mask)
    out = {k: c[k] for k in ("rmse", "psnr", "max_abs", "share_over")}
    if mask is not None:
        out["edge_rmse"] = c["edge_rmse"]
    return out


def silhouette_mask(triangle_id, object_id=None, depth=None, jump=DEPTH_JUMP) -> np.ndarray:
    """(H, W) bool: pixels within 1 px of a silhouette of the triangle_id AOV (see module doc)."""
    t = np.asarray(triangle_id)
    o = np.asarray(object_id) if object_id is not None else (t > 0).astype(np.int32)
    d = np.asarray(depth, np.float64) if depth is not None else None
    H, W = t.shape
    edge = np.zeros((H, W), bool)
    for axis in (0, 1):
        sl0 = (slice(None, -1), slice(None)) if axis == 0 else (slice(None), slice(None, -1))
        sl1 = (slice(1, None), slice(None)) if axis == 0 else (slice(None), slice(1, None))
        t0, t1 = t[sl0], t[sl1]
        sil = (t0 != t1) & ((t0 == 0) | (t1 == 0) | (o[sl0] != o[sl1]))
        if d is not None:
            d0, d1 = d[sl0], d[sl1]
            sil |= (t0 != t1) & (np.abs(d0 - d1) > jump * np.minimum(d0, d1))
        edge[sl0] |= sil
        edge[sl1] |= sil
    # within 1 px: dilate with a 3x3 box
    out = edge.copy()
    out[1:, :] |= edge[:-1, :]
    out[:-1, :] |= edge[1:, :]
    e2 = out.copy()
    out[:, 1:] |= e2[:, :-1]
    out[:, :-1] |= e2[:, 1:]
    return out

def measure(scene, frames, threads=None, states=None) -> dict:
    """Median frame time of `frames` frames after a warm-up, and the last frame's colour. With
    shadowed lights time_ms is the frame with its shadow maps rendered again (as when a light
    or an object moves; shadow_maps_ms the map pass of it) and maps_reused_ms the frame that
    reuses them (a turntable); with `states` (accuracy.shadows.exact_states) lit_wrong is the
    share of those samples the maps light or shadow wrongly."""
    return measure_all([(scene, states)], frames, 1, threads)[0]


class _Timed:
    """One configuration's Renderer and its timing samples."""

    def __init__(self, scene, threads):
        from rasterizer.frame.renderer import Renderer
        t0 = time.perf_counter()
        self.R = Renderer(scene)
        self.prepare = time.perf_counter() - t0
        self.threads = threads
        self.R.render(threads=threads, reuse=True)   # warm-up: JIT compile / cache load, buffers
        self.times, self.again, self.maps = [], [], []
        self.frame = None

    def block(self, frames):
        R, th = self.R, self.threads
        for _ in range(frames):
            self.frame = R.render(threads=th, reuse=True)
            self.times.append(float(self.frame.stats["timings"]["frame"]) * 1e3)
        sm = R.shadow_maps
        if sm is not None:
            for _ in range(frames):
                sm.invalidate()
                self.frame = R.render(threads=th, reuse=True)
                t = self.frame.stats["timings"]
                self.again.append(float(t["frame"]) * 1e3)
                self.maps.append(float(t["shadow_maps"]) * 1e3)

    def result(self, states) -> dict:
        R, f = self.R, self.frame
        out = {"times_ms": self.times, "time_ms": float(np.median(self.times)),
               "prepare_ms": self.prepare * 1e3, "triangles": R.prepared.triangle_count,
               "threads": f.stats.get("threads")}
        sm = R.shadow_maps
        if sm is not None:
            out.update(maps_reused_ms=out["time_ms"], maps_reused_times_ms=self.times,
                       times_ms=self.again, time_ms=float(np.median(self.again)),
                       shadow_maps_ms=float(np.median(self.maps)))
            if states is not None and "exact_lit" in states:
                from .shadows import map_lit, wrong_share
                lit = map_lit(states, R.scene.lights, sm.out, R.prepared.face_normals)
                out["lit_wrong"] = wrong_share(states, lit)
        out["color"] = f.color.copy()
        return out


def measure_all(items, frames, rounds=1, threads=None) -> list:
    """measure() of every (scene, states) in `items`; with rounds > 1 every configuration keeps
    its Renderer and is timed in `rounds` interleaved rounds of `frames` frames (a neighbour's
    burst on a shared machine then spreads over all of them instead of one configuration's
    block); medians over all rounds. rounds = 1: one configuration after the other, each
    Renderer dropped before the next is made."""
    if rounds <= 1:
        out = []
        for sc, st in items:
            t = _Timed(sc, threads)
            t.block(frames)
            out.append(t.result(st))
            del t
        return out
    timed = [_Timed(sc, threads) for sc, _ in items]
    for _ in range(rounds):
        for t in timed:
            t.block(frames)
    return [t.result(st) for t, (_, st) in zip(timed, items)]
