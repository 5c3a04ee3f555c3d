"""Tile binning: setup entries -> CSR bins (count -> prefix sum -> fill), in submission order.

A tile gets an entry when the entry's pixel bbox overlaps it and no edge rejects the whole tile
(the edge's maximum over the tile's sample area is below zero). Nothing is ever dropped: the CSR
arrays are sized exactly by the count pass.
"""
from . import _env  # noqa: F401

import numpy as np
from numba import njit, prange

from .limits import BIN_CHUNK, E_OK, MAX_BIN_CHUNKS, SUBPIXEL


@njit(cache=True, error_model="numpy")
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


@njit(cache=True, error_model="numpy")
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


@njit(parallel=True, cache=True, error_model="numpy")
def bin_entries(estat, edges, bbox, tile, tiles_x, tiles_y, width, height):
    """-> (offsets (ntiles+1,) int64, items (total,) int32) CSR bins.

    The entries are cut into chunks walked in parallel: per-chunk tile counts, then a prefix sum
    that puts chunk c's entries of a tile after those of chunks < c, so every bin stays in
    submission order and the result is the same for any thread count."""
    ntiles = tiles_x * tiles_y
    ne = estat.shape[0]
    nch = max(1, min(MAX_BIN_CHUNKS, ne // BIN_CHUNK))
    size = (ne + nch - 1) // nch
    counts = np.zeros((nch, ntiles), np.int64)
    for c in prange(nch):
        _walk(estat, edges, bbox, tile, tiles_x, width, height, c * size, min(ne, (c + 1) * size),
              counts[c], None, counts[c])
    offsets = np.zeros(ntiles + 1, np.int64)
    cursor = np.empty((nch, ntiles), np.int64)
    total = 0
    for t in range(ntiles):
        offsets[t] = total
        for c in range(nch):
            cursor[c, t] = total
            total += counts[c, t]
    offsets[ntiles] = total
    items = np.empty(total, np.int32)
    for c in prange(nch):
        _walk(estat, edges, bbox, tile, tiles_x, width, height, c * size, min(ne, (c + 1) * size),
              counts[c], items, cursor[c])
    return offsets, items
