"""Tile binning: setup entries -> CSR bins (count -> prefix sum -> fill), in submission order.

A tile gets an entry when the entry's pixel bbox overlaps it and no edge rejects the whole tile
(the edge's maximum over the tile's sample area is below zero). Nothing is ever dropped: the CSR
arrays are sized exactly by the count pass.
"""
from . import _env  # noqa: F401

import numpy as np
from numba import njit


@njit(cache=True, error_model="numpy")
def _tile_rejected(edges, e, px0, py0, px1, py1):
    # px1/py1 exclusive pixel bounds; samples lie in [px0*256, px1*256 - 1]
    for k in range(3):
        A = edges[e, 3 * k]
        B = edges[e, 3 * k + 1]
        C = edges[e, 3 * k + 2]
        sx = px1 * 256 - 1 if A > 0 else px0 * 256
        sy = py1 * 256 - 1 if B > 0 else py0 * 256
        if A * sx + B * sy + C < 0:
            return True
    return False


@njit(cache=True, error_model="numpy")
def _walk(estat, edges, bbox, tile, tiles_x, width, height, counts, items, cursor):
    # one walk over the entries; counts when items is None, fills otherwise (same decisions)
    for e in range(estat.shape[0]):
        if estat[e] != 0:
            continue
        tx0 = bbox[e, 0] // tile
        ty0 = bbox[e, 1] // tile
        tx1 = bbox[e, 2] // tile
        ty1 = bbox[e, 3] // tile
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


@njit(cache=True, error_model="numpy")
def bin_entries(estat, edges, bbox, tile, tiles_x, tiles_y, width, height):
    """-> (offsets (ntiles+1,) int64, items (total,) int32) CSR bins."""
    ntiles = tiles_x * tiles_y
    counts = np.zeros(ntiles, np.int64)
    _walk(estat, edges, bbox, tile, tiles_x, width, height, counts, None, counts)
    offsets = np.zeros(ntiles + 1, np.int64)
    for t in range(ntiles):
        offsets[t + 1] = offsets[t] + counts[t]
    items = np.empty(offsets[ntiles], np.int32)
    cursor = offsets[:ntiles].copy()
    _walk(estat, edges, bbox, tile, tiles_x, width, height, counts, items, cursor)
    return offsets, items
