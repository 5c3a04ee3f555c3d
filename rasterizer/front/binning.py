"""Tile binning: setup entries -> CSR bins (count -> prefix sum -> fill), in submission order.

The count pass runs right after each chunk's triangle setup (setup_worker); bin_prefix and
fill_worker do the prefix sum and the fill.

A tile gets an entry when the entry's pixel bbox overlaps it and no edge rejects the whole tile
(the edge's maximum over the tile's sample area is below zero). Nothing is ever dropped: the CSR
arrays are sized exactly by the count pass.
"""
from rasterizer.core import env as _env  # noqa: F401

from typing import NamedTuple

import numpy as np
from numba import njit

from rasterizer.core.jit import INTERNAL
from rasterizer.core.limits import E_OK, SUBPIXEL
from rasterizer.core.sched import NEXT, cycles, enter, fetch_add
from rasterizer.front.setup import CLIPPED, F_SETUP_FACES, Clipped, _project_range
from rasterizer.core.stages import (BOOL, F32_2, F64_2, I32_1, I32_2, I64, I64_1, I64_2, invoke,
                                    named_of)


class BinWork(NamedTuple):
    """The binning passes' tiling and work arrays (per chunk of triangles: setup_worker's
    chunks, one for front_serial)."""
    tile: int              # tile size (pixels, a power of two)
    tiles_x: int
    chunk: int             # triangles per chunk
    est: np.ndarray        # (chunks, 5) int64 entry counts (ok, zero area, culled, off, none)
    counts: np.ndarray     # (chunks, ntiles) int64 entries binned per chunk and tile
    bin_off: np.ndarray    # (ntiles + 1,) int64 CSR offsets (bin_prefix)
    cursor: np.ndarray     # (chunks, ntiles) int64 where each chunk's next entry of a tile goes
    items: np.ndarray      # (capacity,) int32 the bins' entries (fill)


class Geometry(NamedTuple):
    """The front end's output as the tile loop reads it: the setup entries, the CSR bins over
    the tiles, and the frame's triangles, sample pattern and size beside them."""
    bin_off: np.ndarray    # (ntiles + 1,) int64 CSR offsets
    bin_items: np.ndarray  # (refs,) int32 entry ids, submission order per tile
    orig: np.ndarray       # (E,) int32 input triangle of each entry
    edges: np.ndarray      # (E, 9) int64 edge equations
    bbox: np.ndarray       # (E, 4) int32 pixel bounds
    zplane: np.ndarray     # (E, 5) float64 depth plane
    clip: np.ndarray       # (V, 4) float32 clip coordinates
    faces: np.ndarray      # (F, 3) int32
    offs: np.ndarray       # (S, 2) int64 sample offsets (sub-pixel units)
    width: int
    height: int
    tile: int              # tile size (pixels, a power of two)
    tiles_x: int
    pixel_rate: bool       # per-pixel shading (MSAA): one shaded sample per pixel and triangle
    shade_on: bool         # False: visibility only
    clipped: Clipped       # the clipped triangles' float64 vertices


GEOMETRY = named_of(Geometry, I64_1, I32_1, I32_1, I64_2, I32_2, F64_2, F32_2, I32_2, I64_2, I64,
                    I64, I64, I64, BOOL, BOOL, CLIPPED)


@njit(**INTERNAL)
def tile_box(geo, t):
    """Tile t's pixels [px0, px1) x [py0, py1) -> (px0, py0, px1, py1)."""
    px0 = (t % geo.tiles_x) * geo.tile
    py0 = (t // geo.tiles_x) * geo.tile
    return px0, py0, min(px0 + geo.tile, geo.width), min(py0 + geo.tile, geo.height)


@njit(**INTERNAL)
def _tile_rejected(edges, e, px0, py0, px1, py1):
    # px1/py1 exclusive pixel bounds; samples lie in [px0*SUBPIXEL, px1*SUBPIXEL - 1]
    for k in range(3):
        A = edges[e, 3 * k]
        B = edges[e, 3 * k + 1]
        C = edges[e, 3 * k + 2]
        sx = px1 * SUBPIXEL - 1 if A > 0 else px0 * SUBPIXEL
        sy = py1 * SUBPIXEL - 1 if B > 0 else py0 * SUBPIXEL
        if A * sx + B * sy + C < 0:
            return True
    return False


@njit(**INTERNAL)
def _walk(estat, edges, bbox, tile, tiles_x, width, height, e0, e1, counts, items, cursor):
    # one walk over entries e0..e1-1; counts when items is None, fills otherwise (same decisions)
    sh = 0                      # tile is a power of two: shifts, not four integer divides
    while (1 << sh) < tile:
        sh += 1
    for e in range(e0, e1):
        if estat[e] != E_OK:
            continue
        tx0 = bbox[e, 0] >> sh
        ty0 = bbox[e, 1] >> sh
        tx1 = bbox[e, 2] >> sh
        ty1 = bbox[e, 3] >> sh
        single = tx0 == tx1 and ty0 == ty1
        for ty in range(ty0, ty1 + 1):
            for tx in range(tx0, tx1 + 1):
                if not single:
                    px0 = tx * tile
                    py0 = ty * tile
                    if _tile_rejected(edges, e, px0, py0, min(px0 + tile, width),
                                      min(py0 + tile, height)):
                        continue
                t = ty * tiles_x + tx
                if items is None:
                    counts[t] += 1
                else:
                    items[cursor[t]] = e
                    cursor[t] += 1


@njit(**INTERNAL)
def count_range(estat, edges, bbox, tile, tiles_x, width, height, e0, e1, counts):
    """counts[t] += number of entries e0..e1-1 binned to tile t (the count pass)."""
    _walk(estat, edges, bbox, tile, tiles_x, width, height, e0, e1, counts, None, counts)


@njit(_nrt=False, cache=True, error_model="numpy")
def bin_prefix(counts, nch, offsets, cursor):
    """The prefix sum between the two passes: chunk c's entries of a tile go after those of
    chunks < c, so every bin lists its entries in submission order and the bins are the same for
    any thread count. offsets (ntiles+1,) <- CSR offsets, cursor[c, t] <- where chunk c's first
    entry of tile t goes. -> total bin references."""
    ntiles = offsets.shape[0] - 1
    total = 0
    for t in range(ntiles):
        offsets[t] = total
        for c in range(nch):
            cursor[c, t] = total
            total += counts[c, t]
    offsets[ntiles] = total
    return total


@njit(_nrt=False, nogil=True, cache=True, error_model="numpy")
def fill_worker(state, w, ent, width, height, work, nch, bounds):
    """The fill pass as a worker of the pool: chunk c (entries bounds[c]..bounds[c+1]-1, from
    the shared counter) writes its entries (ent) into the bins work.items at work.cursor[c]."""
    if not enter(state):
        return False
    while True:
        c = fetch_add(state, NEXT, 1)
        if c >= nch:
            break
        _walk(ent.estat, ent.edges, ent.bbox, work.tile, work.tiles_x, width, height, bounds[c],
              bounds[c + 1], work.counts[c], work.items, work.cursor[c])
    return True


@njit(_nrt=False, nogil=True, cache=True, error_model="numpy")
def setup_worker(state, w, tab, direct, faces, verts, view, clips, ent, work):
    """Triangle setup (setup._setup_faces, a stage of tab) and the first binning pass in one, as
    a worker of the pool: chunk c (from the shared counter) sets up triangles [c*chunk,
    (c+1)*chunk) and counts its entries' tiles into work.counts[c] (count_range), its entry
    counts into work.est[c]."""
    if not enter(state):
        return False
    nf = faces.shape[0]
    chunk = work.chunk
    nch = -(-nf // chunk)
    while True:
        c = fetch_add(state, NEXT, 1)
        if c >= nch:
            break
        f0 = c * chunk
        f1 = min(nf, f0 + chunk)
        work.est[c, :] = 0
        work.counts[c, :] = 0
        invoke(tab, F_SETUP_FACES, (f0, f1, direct, faces, verts, view, clips, ent, work.est[c]))
        count_range(ent.estat, ent.edges, ent.bbox, work.tile, work.tiles_x, view.width,
                    view.height, f0 if direct else clips.off[f0], f1 if direct else clips.off[f1],
                    work.counts[c])
    return True


@njit(_nrt=False, cache=True, error_model="numpy")
def front_serial(tab, faces, verts, view, clips, ent, work, ticks):
    """A small mesh's whole front end in one call (no pool phases, no Python in between): the
    vertex stage over all vertices, and when none lies outside a plane (the direct case) the
    setup of every triangle (entry e = triangle e), the count pass, the prefix sum and the fill,
    as one chunk - the same steps and bins as vertex_worker, setup_worker, bin_prefix and
    fill_worker with one chunk. -> (vertices outside some plane, total bin references); with
    outside > 0 only the vertex stage ran, and with total > len(work.items) the fill did not run
    (the caller classifies and clips, or grows items and fills). clips: placeholders (not read
    in the direct case). ticks[:4] <- time stamps (sched.cycles) at the start, after the vertex
    stage, after setup + count, at the end."""
    nv = verts.clip.shape[0]
    nf = faces.shape[0]
    ticks[0] = cycles()
    outside = _project_range(verts, view, 0, nv)
    ticks[1] = cycles()
    if outside:
        ticks[2] = ticks[3] = ticks[1]
        return outside, 0
    est, counts, cursor = work.est, work.counts, work.cursor
    est[0, :] = 0
    counts[0, :] = 0
    if nf:
        invoke(tab, F_SETUP_FACES, (np.int64(0), np.int64(nf), True, faces, verts, view, clips,
                                    ent, est[0]))
        count_range(ent.estat, ent.edges, ent.bbox, work.tile, work.tiles_x, view.width,
                    view.height, 0, nf, counts[0])
    ticks[2] = cycles()
    total = bin_prefix(counts, 1, work.bin_off, cursor)
    if total <= work.items.shape[0]:
        _walk(ent.estat, ent.edges, ent.bbox, work.tile, work.tiles_x, view.width, view.height,
              0, nf, counts[0], work.items, cursor[0])
    ticks[3] = cycles()
    return outside, total
