"""Geometry -> visibility: clip + setup -> binning -> per-tile raster, with explicit buffers and stats.

`visibility()` is the fast path the renderer uses; `rasterizer.reference.visibility` is the slow
NumPy oracle with the same signature and result.
"""
import math

from . import _env  # noqa: F401  (before numba)

import numba
import numpy as np

from . import binning, raster, setup
from .buffers import ZKEY_EMPTY, Visibility
from .jit import call, clock
from .limits import (COVERAGE_MODES, CULL_MODES, DEFAULT_TILE, E_CULLED, E_NO_SAMPLE,
                     E_OFFSCREEN, E_OK, E_ZERO_AREA, GUARD_BAND_PX, MAX_SUB, ST_CLIP)
from .samples import sample_offsets


def tile_order(bin_off: np.ndarray, threads: int) -> np.ndarray:
    """Tile visiting order for raster_tiles' prange, whose static schedule gives each of the
    `threads` threads one contiguous slice of the order. Tiles are dealt round-robin by estimated
    cost (bin entries + 8 for the write-out of a non-empty tile), each thread's share kept in
    tile order for locality: the slices get about equal work (Spot at 1080p: raster 2.46 ->
    2.35 ms, 2 threads). The order only decides which thread rasterizes a tile - every tile
    writes only its own pixels - so the image does not depend on it."""
    work = np.diff(bin_off)
    cost = work + 8 * (work > 0)
    ranked = np.argsort(-cost, kind="stable")
    threads = max(1, int(threads))
    return np.concatenate([np.sort(ranked[k::threads]) for k in range(threads)]).astype(np.int64)


class VisibilityBuffers:
    """Reusable visibility buffers for one (width, height, spp); avoids page faults every frame."""

    def __init__(self, width, height, spp):
        n = width * height * spp
        self.key = (width, height, spp)
        self.tri_id = np.zeros(n, np.int32)
        self.zkey = np.full(n, ZKEY_EMPTY, np.float32)
        self.b0 = np.zeros(n, np.float32)
        self.b1 = np.zeros(n, np.float32)
        self._entries = {}
        self._clean = None            # (tile size, per-tile flags)
        self._fresh = True

    def clean_tiles(self, tile, ntiles):
        """Per-tile flags "this tile holds only empty samples" for this tile size. The buffers
        start empty (all clean); switching tile size forgets the state (all unknown)."""
        if self._clean is None or self._clean[0] != tile:
            flags = np.full(ntiles, 1 if self._fresh else 0, np.int8)
            self._clean = (tile, flags)
        self._fresh = False
        return self._clean[1]

    def invalidate(self):
        if self._clean is not None:
            self._clean[1][:] = 0

    def entries(self, name, shape, dtype):
        """A reusable (capacity-grown) array for per-triangle setup data: fresh 100 MB arrays
        every frame cost more in page faults than the setup kernel itself on 1M triangles."""
        n = math.prod(shape)
        buf = self._entries.get(name)
        if buf is None or buf.size < n or buf.dtype != dtype:
            buf = np.empty(max(n, 1), dtype)
            self._entries[name] = buf
        return buf[:n].reshape(shape)


COVERAGE = COVERAGE_MODES


def visibility(clip, faces, width, height, spp=1, cull="none", projection="perspective",
               tile_size=DEFAULT_TILE, buffers=None, stats=None, timings=None,
               coverage="fixed8", barycentrics=True, threads=None) -> Visibility:
    """Rasterize clip-space triangles into a per-sample visibility buffer (see buffers.Visibility).

    coverage: fixed8 (int64, 8 sub-pixel bits, top-left rule: the exact default), fixed4 (4 bits)
    or float (float32 edge functions without a tie rule) - the latter two only as accuracy knobs.
    barycentrics=False leaves b0/b1 of covered samples unset: the caller fills them for the
    samples it shades (raster.fill_barycentrics; the renderer does so for per-pixel shading).
    threads: the numba thread count in effect (None: ask numba), for the tile order.
    """
    clip = np.ascontiguousarray(clip, dtype=np.float32)
    faces = np.ascontiguousarray(faces, dtype=np.int32).reshape(-1, 3)
    width, height, spp, tile_size = int(width), int(height), int(spp), int(tile_size)
    if tile_size < 1 or tile_size & (tile_size - 1):
        raise ValueError(f"tile_size must be a power of two, got {tile_size}")
    cull_code = CULL_MODES.index(cull)
    ortho = projection == "orthographic"
    stats = {} if stats is None else stats
    timings = {} if timings is None else timings
    offs = sample_offsets(spp)
    nf = faces.shape[0]

    # --- clip + setup -------------------------------------------------------------------
    t0 = clock()
    gx = 2.0 * GUARD_BAND_PX / width
    gy = 2.0 * GUARD_BAND_PX / height
    if buffers is None or buffers.key != (width, height, spp):
        buffers = VisibilityBuffers(width, height, spp)
    status = buffers.entries("status", (nf,), np.int8)
    nv = clip.shape[0]
    code = buffers.entries("vcode", (nv,), np.int8)
    vX = buffers.entries("vX", (nv,), np.int64)
    vY = buffers.entries("vY", (nv,), np.int64)
    vK = buffers.entries("vK", (nv,), np.float64)
    snap = 16 if coverage == "fixed4" else 1
    n_rej = n_clip = n_bad = 0
    if nf:
        call("setup.project_vertices", setup.project_vertices, clip, gx, gy, width, height, snap,
             ortho, code, vX, vY, vK)
        n_rej, n_clip, n_bad = call("setup.classify", setup.classify, faces, code, status)
    # slot[f] (index into sub) is only read for triangles with status ST_CLIP, which are all set
    # here: the reused buffer needs no clearing
    slot = buffers.entries("slot", (nf,), np.int64)
    nsub = np.zeros(max(n_clip, 1), np.int32)
    sub = None
    t1 = clock()
    if n_clip:
        which = np.flatnonzero(status == ST_CLIP).astype(np.int64)
        slot[which] = np.arange(n_clip)
        sub = np.zeros((n_clip, MAX_SUB, 3, 4), np.float64)
        call("setup.clip_triangles", setup.clip_triangles, clip, faces, which, gx, gy, sub, nsub)
    t2 = clock()
    off = buffers.entries("off", (nf + 1,), np.int64)
    call("setup.entry_offsets", setup.entry_offsets, status, slot, nsub, off)
    ne = int(off[-1])
    orig = buffers.entries("orig", (ne,), np.int32)
    edges = buffers.entries("edges", (ne, 9), np.int64)
    bbox = buffers.entries("bbox", (ne, 4), np.int32)
    zplane = buffers.entries("zplane", (ne, 5), np.float64)
    estat = buffers.entries("estat", (ne,), np.int8)
    fverts = np.zeros((ne, 6), np.float32) if coverage == "float" else None
    es = (0, 0, 0, 0, 0)
    if nf:
        es = call("setup.setup_triangles", setup.setup_triangles, clip, faces, status, slot, sub,
                  nsub, off, width, height, cull_code, ortho, snap, offs, orig, edges, bbox,
                  zplane, estat, fverts, vX, vY, vK)
    if fverts is not None:
        edges[:] = 0   # the tile-reject test in binning is skipped (all edges pass)
    t3 = clock()

    # --- binning ------------------------------------------------------------------------
    tiles_x = -(-width // tile_size)
    tiles_y = -(-height // tile_size)
    bin_off, bin_items = call("binning.bin_entries", binning.bin_entries, estat, edges, bbox,
                              tile_size, tiles_x, tiles_y, width, height)
    t4 = clock()

    # --- raster -------------------------------------------------------------------------
    counters = np.zeros((tiles_x * tiles_y, 2), np.int64)
    n_covered, n_clamped = call(
        "raster.raster_tiles", raster.raster_tiles,
        tile_order(bin_off, numba.get_num_threads() if threads is None else threads), bin_off,
        bin_items, edges, bbox, zplane, orig, clip, faces, offs, tile_size, tiles_x, width,
        height, buffers.tri_id, buffers.zkey, buffers.b0, buffers.b1, counters, fverts,
        buffers.clean_tiles(tile_size, tiles_x * tiles_y), bool(barycentrics),
        offs[0].copy() if spp == 1 and fverts is None else None)
    t5 = clock()

    timings.update(clip_setup=(t1 - t0) + (t3 - t2), clip=t2 - t1, bin=t4 - t3, raster=t5 - t4)
    stats.update(
        triangles_in=nf,
        triangles_outside=int(n_rej),
        triangles_nonfinite=int(n_bad),
        triangles_clipped=int(n_clip),
        clip_pass_ran=bool(n_clip),
        setup_entries=ne,
        culled_zero_area=int(es[E_ZERO_AREA]),
        culled_facing=int(es[E_CULLED]),
        culled_offscreen=int(es[E_OFFSCREEN]),
        culled_no_sample=int(es[E_NO_SAMPLE]),
        rasterized=int(es[E_OK]),
        bin_refs=int(bin_items.shape[0]),
        tiles=tiles_x * tiles_y,
        samples_covered=int(n_covered),
        tile_size=tile_size, tiles_x=tiles_x, tiles_y=tiles_y,
        bary_clamped=int(n_clamped),
    )
    buffers.tile_covered = counters[:, 0]
    shape = (height, width, spp)
    return Visibility(buffers.tri_id.reshape(shape), buffers.zkey.reshape(shape),
                      buffers.b0.reshape(shape), buffers.b1.reshape(shape), stats)
