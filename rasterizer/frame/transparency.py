"""The frame side of transparency: the bin split, the fragment budget and the workers' scratch.

Imported only by a renderer whose scene has a mask or blend material (rasterizer.tiles.oit has the
tile-loop kernels). Per frame, after the front end:

  split_bins      each tile's bin reordered (stable) into its opaque, mask and blend entries,
                  with the two split positions per tile;
  fragment_bound  an upper bound of the blend fragments one band of a tile's rows can hold (the
                  blend entries' bounding boxes clipped to the band, times the samples per
                  pixel), the most of any band: every worker's fragment scratch holds that many,
                  so a band never runs out; over the memory budget (with the workers'
                  per-sample buffers, sample_bytes) the frame is refused before the tile loop;
  frame_input     the tile loop's `oit` tuple.
"""
import numpy as np

from rasterizer.core.errors import SceneError
from rasterizer.core.files import size_text
from rasterizer.core.limits import (ALPHA_BLEND, BUDGET_FRAGMENT_BYTES, MEMORY_SHARE, MI_ALPHA_MODE,
                     OIT_BAND_SAMPLES, OIT_EXACT, OIT_K_BUFFER, OIT_WEIGHTED, TILE_BLOCK)
from rasterizer.tiles.composite import FF_ROWS, FI_ROWS
from rasterizer.tiles.oit import Transparency

_METHODS = {"exact": OIT_EXACT, "k_buffer": OIT_K_BUFFER, "weighted": OIT_WEIGHTED}


def split_bins(bin_off, bin_items, orig, tri_class):
    """-> (bin_items reordered: per tile its opaque, then mask, then blend entries, each in
    submission order; split (ntiles, 2) int64: the end of each tile's opaque and mask parts).
    tri_class: per input triangle 0 opaque, 1 mask, 2 blend."""
    ntiles = bin_off.shape[0] - 1
    lens = np.diff(bin_off)
    tile_of = np.repeat(np.arange(ntiles, dtype=np.int64), lens)
    key = tile_of * 3 + tri_class[orig[bin_items]]
    perm = np.argsort(key, kind="stable")
    items = np.ascontiguousarray(bin_items[perm])
    counts = np.bincount(key, minlength=3 * ntiles).reshape(ntiles, 3)
    split = np.empty((ntiles, 2), np.int64)
    split[:, 0] = bin_off[:-1] + counts[:, 0]
    split[:, 1] = split[:, 0] + counts[:, 1]
    return items, split


def band_rows(tile, spp) -> int:
    """Rows of a tile the blend pass handles at once (about OIT_BAND_SAMPLES samples): its
    fragment lists then stay in the core's cache."""
    return max(1, min(tile, OIT_BAND_SAMPLES // (tile * spp)))


def fragment_bound(bin_off, items, split, bbox, tile, tiles_x, width, height, spp) -> int:
    """The most blend fragments any one band of a tile (band_rows) can produce: the samples of
    its blend entries' bounding boxes inside the band (an upper bound of their coverage), the
    largest over bands."""
    ntiles = bin_off.shape[0] - 1
    lens = bin_off[1:] - split[:, 1]
    if not lens.any():
        return 0
    tile_of = np.repeat(np.arange(ntiles, dtype=np.int64), lens)
    pos = np.concatenate([np.arange(a, b) for a, b in zip(split[:, 1], bin_off[1:]) if b > a])
    e = items[pos]
    tx0 = (tile_of % tiles_x) * tile
    ty0 = (tile_of // tiles_x) * tile
    tx1 = np.minimum(tx0 + tile, width) - 1
    ty1 = np.minimum(ty0 + tile, height) - 1
    bb = bbox[e].astype(np.int64)
    w = np.maximum(np.minimum(bb[:, 2], tx1) - np.maximum(bb[:, 0], tx0) + 1, 0)
    band = band_rows(tile, spp)
    best = 0
    for b0 in range(0, tile, band):
        y0 = ty0 + b0
        y1 = np.minimum(y0 + band - 1, ty1)
        h = np.maximum(np.minimum(bb[:, 3], y1) - np.maximum(bb[:, 1], y0) + 1, 0)
        best = max(best, int(np.bincount(tile_of, weights=w * h, minlength=ntiles).max()))
    return best * int(spp)


def sample_bytes(tile_samples, band_samples) -> int:
    """Bytes of one worker's per-sample blend buffers (FragmentScratch.get's arrays after the
    two fragment lists): run bounds (int64 per tile sample + 1), the sums (9 float64 per band
    sample), the composited colour and alpha (4 float32) and slots (int32) per tile sample, and
    weighted OIT's TILE_BLOCK float64 weights."""
    return (tile_samples + 1) * 8 + band_samples * 9 * 8 + tile_samples * (4 * 4 + 4) \
        + TILE_BLOCK * 8


class FragmentScratch:
    """Per-worker fragment lists and per-sample buffers, kept between frames and grown (never
    shrunk) when a frame needs more."""

    def __init__(self):
        self.cap = 0
        self.key = None
        self.arrays = None

    def get(self, workers, tile_samples, band_samples, cap):
        cap = max(cap, TILE_BLOCK)
        key = (workers, tile_samples, band_samples)
        if self.arrays is None or self.key != key or cap > self.cap:
            self.cap = max(cap, self.cap if self.key == key else 0)
            self.key = key
            c = self.cap
            self.arrays = (np.zeros((workers, FI_ROWS, c), np.int64),
                           np.zeros((workers, FF_ROWS, c), np.float32),
                           np.zeros((workers, tile_samples + 1), np.int64),
                           np.zeros((workers, band_samples, 9), np.float64),
                           np.zeros((workers, TILE_BLOCK), np.float64),
                           np.zeros((workers, 4, tile_samples), np.float32),
                           np.zeros((workers, tile_samples), np.int32))
        return self.arrays


SCRATCH = FragmentScratch()


def check_budget(bound, workers, limit, per_worker):
    """SceneError (one line) when the workers' fragment scratch for `bound` fragments per band,
    with per_worker bytes of per-sample buffers each (sample_bytes), exceeds the memory limit
    (render.memory_limit, or MEMORY_SHARE of the available memory). -> the bytes."""
    need = (max(bound, TILE_BLOCK) * BUDGET_FRAGMENT_BYTES + per_worker) * workers
    given = limit is not None
    if limit is None:
        from rasterizer.scene.budget import default_limit
        limit = default_limit()
    if need > limit:
        source = "render.memory_limit" if given else f"{MEMORY_SHARE:.0%} of the available memory"
        raise SceneError(f"the transparent layers need up to {bound:,} fragments in one tile band, "
                         f"{size_text(need)} of fragment lists and per-sample sums for {workers} "
                         f"workers; the limit is {size_text(limit)} ({source}); raise it, or use "
                         f"fewer or smaller transparent layers, fewer samples or a smaller "
                         f"render.tile_size",
                         key="render.memory_limit")
    return need


def frame_input(bins, tri_mat, mat_i, render, workers, alpha_px):
    """-> (bin_items split per tile, the tile loop's oit tuple, stats) for one frame."""
    tri_class = np.ascontiguousarray(mat_i[:, MI_ALPHA_MODE][tri_mat], dtype=np.int64)
    items, split = split_bins(bins.bin_off, bins.bin_items, bins.orig, tri_class)
    S = bins.offs.shape[0]
    bound = fragment_bound(bins.bin_off, items, split, bins.bbox, bins.tile, bins.tiles_x,
                           alpha_px.shape[1], alpha_px.shape[0], S)
    band = band_rows(bins.tile, S)
    tile_samples, band_samples = bins.tile * bins.tile * S, band * bins.tile * S
    need = check_budget(bound, workers, render.memory_limit,
                        sample_bytes(tile_samples, band_samples))
    fi, ff, cnt, acc, wz, pc, ps = SCRATCH.get(workers, tile_samples, band_samples, bound)
    method = np.array([_METHODS[render.transparency], render.k_buffer, band], np.int64)
    has_blend = bool((mat_i[:, MI_ALPHA_MODE] == ALPHA_BLEND).any())
    stats = {"fragment_bound_per_tile": bound, "fragment_scratch_bytes": need if has_blend else 0}
    return items, Transparency(split, method, fi, ff, cnt, acc, wz, pc, ps, alpha_px), stats
