"""Interleaved rounds: the timing loop every side-by-side section of `raster bench` shares.

Each Renderer renders once before anything is timed (JIT, mips and buffers), then every round
renders each kind in turn (`warmup` untimed frames, `frames` timed ones), so that a neighbour's
load falls on every kind alike. Times are milliseconds of the frame's own timer
(frame.stats["timings"]["frame"], JIT excluded) or of the whole render() call (`clock="wall"`).
"""
import time

from .stats import median, ratio, summary


def interleaved(ctx, name, renderers, rounds, frames, warmup, threads, clock="frame"):
    """renderers: {key: Renderer} -> {key: [ms, ...]}, rounds × frames samples, round-major."""
    def one(R):
        t0 = time.perf_counter()
        f = R.render(threads=threads, reuse=True)
        if clock == "wall":
            return (time.perf_counter() - t0) * 1e3
        return f.stats["timings"]["frame"] * 1e3

    for R in renderers.values():
        one(R)
    times = {key: [] for key in renderers}
    for r in range(rounds):
        for key, R in renderers.items():
            what = " ".join(str(k) for k in key) if isinstance(key, tuple) else str(key)
            ctx.log(f"{name}: round {r + 1}/{rounds}, {what}")
            for _ in range(warmup):
                one(R)
            times[key] += [one(R) for _ in range(frames)]
    return times


def row(t, base, rounds, frames, vs):
    """The timing columns of one row: summary, the ratio to `base` (a list of ms) named `vs`,
    and each round's median (the spread a reader checks for a drifting neighbour)."""
    return {"frame": summary(t), vs: ratio(median(t), median(base)),
            "round_medians_ms": [round(median(t[i * frames:(i + 1) * frames]), 3)
                                 for i in range(rounds)]}


def header(m, timer="frame = the frame's own timer"):
    """The sentence under a section's title saying how its rows were timed."""
    return (f"{m['rounds']} interleaved rounds × ({m['warmup']} warm-up + {m['frames']} timed "
            f"frames) of each kind, {m['threads']} thread(s); {timer}; median [min–max] ms")
