"""Several shadow maps' front ends in one pass: the vertex stage, classification and clipping,
triangle setup and binning of every map of a pass (a point light's six cube faces and the other
lights' maps together) as three phases of the worker pool, each worker taking whole maps from
the shared counter, instead of one front end after another.

Per map the steps are the ones of rasterizer.frame.pipeline.front_end (with positions and a
view-projection, one sample, no culling, fixed8 coverage): the same kernels' code
(setup._project_range, classify, clip_triangles, entry_offsets, the setup stage through the
address table, binning.count_range and _walk), so the entries and bins are the same. Only
their place changes: map k's entries sit at its own base in arrays shared by the pass (its
entry ids in the bins are global), and its tiles at its own base in one CSR over the pass's
tiles.
  vertex_maps   per map: clip coordinates, outcodes, snapped vertices; classify when some
                vertex lies outside a plane (mo: outside, rejected, to clip, non-finite)
  setup_maps    per map: the clipper for the crossing triangles, entry offsets, setup, the
                count pass into the map's tiles of the pass's counts
  fill_maps     per map: the fill pass, after the prefix sum over all the pass's tiles
front_pass runs them; between them, in NumPy, the clip arrays' and the entries' sizes and the
prefix sum.
"""
from rasterizer.core import env as _env  # noqa: F401

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from rasterizer.core import stages
from rasterizer.core.jit import INTERNAL_NRT, call_parallel
from rasterizer.core.limits import GUARD_BAND_PX, MAX_SUB, ST_CLIP
from rasterizer.core.sample_patterns import sample_offsets
from rasterizer.core.sched import NEXT, enter, fetch_add
from rasterizer.core.stages import invoke
from rasterizer.front.binning import _walk, count_range
from rasterizer.front.setup import (F_SETUP_FACES, SETUP_FACES, Clips, Entries, Vertices,
                                    Viewport, _project_range, classify, clip_triangles,
                                    entry_offsets)

# columns of MapFront.mi (per map, int64)
MI_RES, MI_ORTHO, MI_TILES_X, MI_TILE0, MI_ENTRY0, MI_CLIP0 = range(6)
# columns of MapFront.mo (per map, int64, written by the kernels)
MO_OUTSIDE, MO_REJECTED, MO_CLIPPED, MO_BAD, MO_ENTRIES = range(5)


class MapFront(NamedTuple):
    """The work arrays of one front-end pass over M maps of a mesh of V vertices, F faces."""
    mi: np.ndarray         # (M, 6) int64: res, ortho, tiles_x, first tile, first entry,
                           # first clipped triangle (MI_*)
    gxy: np.ndarray        # (M, 2) float64 the guard band in NDC units (x, y)
    mvp: np.ndarray        # (M, 4, 4) float64
    clip: np.ndarray       # (M, V, 4) float32 clip coordinates
    code: np.ndarray       # (M, V) int8 outcodes
    vX: np.ndarray         # (M, V) int64 snapped window x
    vY: np.ndarray         # (M, V) int64
    vK: np.ndarray         # (M, V) float64 depth key
    status: np.ndarray     # (M, F) int8 ST_* (when some vertex is outside)
    slot: np.ndarray       # (M, F) int64 row of a clipped triangle (map-local)
    off: np.ndarray        # (M, F + 1) int64 first entry of each triangle (map-local)
    which: np.ndarray      # (C,) int64 the pass's clipped triangles, map by map
    sub: np.ndarray        # (C, MAX_SUB, 3, 4) float64 their sub-triangles
    nsub: np.ndarray       # (C,) int32
    tri64: np.ndarray      # (C, 3, 4) float64 their unclipped float64 vertices
    mo: np.ndarray         # (M, 5) int64 MO_*
    est: np.ndarray        # (M, 5) int64 entry counts (ok, zero area, culled, off, none)
    fcull: np.ndarray      # (0,) int8 (no per-triangle culling)
    offs: np.ndarray       # (1, 2) int64 the sample offset


@njit(**INTERNAL_NRT)
def _view(fr, k):
    res = fr.mi[k, MI_RES]
    return Viewport(res, res, fr.gxy[k, 0], fr.gxy[k, 1], np.int64(1),
                    fr.mi[k, MI_ORTHO] != 0, np.int64(0), fr.fcull, fr.offs)


@njit(**INTERNAL_NRT)
def _verts(fr, pos, k):
    return Vertices(True, pos, fr.mvp[k], fr.clip[k], fr.code[k], fr.vX[k], fr.vY[k], fr.vK[k])


@njit(**INTERNAL_NRT)
def _tiling(fr, k):
    # map k's resolution, tiles per row and first tile of the pass
    return fr.mi[k, MI_RES], fr.mi[k, MI_TILES_X], fr.mi[k, MI_TILE0]


@njit(**INTERNAL_NRT)
def _clips(fr, k):
    c0 = fr.mi[k, MI_CLIP0]
    c1 = c0 + fr.mo[k, MO_CLIPPED]
    return Clips(fr.status[k], fr.slot[k], fr.sub[c0:c1], fr.nsub[c0:c1], fr.off[k])


@njit(nogil=True, cache=True, error_model="numpy")
def vertex_maps(state, w, pos, faces, fr):
    """Phase 1, map k from the shared counter: the vertex stage over all vertices
    (_project_range: clip coordinates from the world positions, outcodes, snapped positions)
    and, when some vertex lies outside a plane, classify. mo[k] <- (outside, rejected, to
    clip, non-finite)."""
    if not enter(state):
        return False
    m = fr.mi.shape[0]
    while True:
        k = fetch_add(state, NEXT, 1)
        if k >= m:
            break
        fr.mo[k, :] = 0
        if pos.shape[0] == 0:
            continue
        outside = _project_range(_verts(fr, pos, k), _view(fr, k), 0, pos.shape[0])
        fr.mo[k, MO_OUTSIDE] = outside
        if outside and faces.shape[0]:
            rej, clp, bad = classify(faces, fr.code[k], fr.status[k])
            fr.mo[k, MO_REJECTED] = rej
            fr.mo[k, MO_CLIPPED] = clp
            fr.mo[k, MO_BAD] = bad
    return True


@njit(nogil=True, cache=True, error_model="numpy")
def setup_maps(state, w, tab, pos, faces, fr, ent, counts, tile, order):
    """Phase 2, map k: the clipper for its crossing triangles (rows MI_CLIP0.. of the pass's
    clip arrays; slot map-local) and the entry offsets when some vertex is outside, then
    triangle setup of all its triangles (the setup stage of tab) into its entries (from
    MI_ENTRY0, room for every entry it can have) and the count pass into its tiles of counts
    (from MI_TILE0). mo[k, MO_ENTRIES] <- its entries, est[k] <- their counts by status.
    order: the maps in the order they are handed out (dearest first)."""
    if not enter(state):
        return False
    m = fr.mi.shape[0]
    nf = faces.shape[0]
    while True:
        i = fetch_add(state, NEXT, 1)
        if i >= m:
            break
        k = order[i]
        res, tiles_x, t0 = _tiling(fr, k)
        counts[t0:t0 + tiles_x * tiles_x] = 0
        fr.est[k, :] = 0
        fr.mo[k, MO_ENTRIES] = 0
        if pos.shape[0] == 0 or nf == 0:
            continue
        verts = _verts(fr, pos, k)
        view = _view(fr, k)
        clips = _clips(fr, k)
        direct = fr.mo[k, MO_OUTSIDE] == 0
        ne = nf
        if not direct:
            nc = clips.nsub.shape[0]
            if nc:
                c0 = fr.mi[k, MI_CLIP0]
                which = fr.which[c0:c0 + nc]
                j = 0
                for f in range(nf):
                    if clips.status[f] == ST_CLIP:
                        clips.slot[f] = j
                        which[j] = f
                        j += 1
                clip_triangles(verts, faces, which, view.gx, view.gy, clips.sub, clips.nsub,
                               fr.tri64[c0:c0 + nc])
            entry_offsets(clips.status, clips.slot, clips.nsub, clips.off)
            ne = clips.off[nf]
        e0 = fr.mi[k, MI_ENTRY0]
        part = Entries(ent.orig[e0:e0 + ne], ent.edges[e0:e0 + ne], ent.bbox[e0:e0 + ne],
                       ent.zplane[e0:e0 + ne], ent.estat[e0:e0 + ne], None)
        invoke(tab, F_SETUP_FACES, (np.int64(0), np.int64(nf), direct, faces, verts, view,
                                    clips, part, fr.est[k]))
        # an int64 start (not the literal 0): the main view's compiled variant of count_range
        count_range(part.estat, part.edges, part.bbox, tile, tiles_x, res, res, np.int64(0), ne,
                    counts[t0:t0 + tiles_x * tiles_x])
        fr.mo[k, MO_ENTRIES] = ne
    return True


@njit(nogil=True, cache=True, error_model="numpy")
def fill_maps(state, w, fr, ent, cursor, items, tile, order):
    """Phase 3, map k: the fill pass of its entries (global ids: its first entry MI_ENTRY0 on)
    into the pass's bins at cursor (its tiles from MI_TILE0; the prefix sum over the pass's
    tiles, so the bins are one CSR, each in submission order). order: as setup_maps'."""
    if not enter(state):
        return False
    m = fr.mi.shape[0]
    while True:
        i = fetch_add(state, NEXT, 1)
        if i >= m:
            break
        k = order[i]
        res, tiles_x, t0 = _tiling(fr, k)
        e0 = fr.mi[k, MI_ENTRY0]
        cur = cursor[t0:t0 + tiles_x * tiles_x]
        _walk(ent.estat, ent.edges, ent.bbox, tile, tiles_x, res, res, e0,
              e0 + fr.mo[k, MO_ENTRIES], cur, items, cur)
    return True


def front_pass(pos, faces, maps, tile, workers, bufs):
    """The front ends of maps [(view-projection, res, ortho)] of the mesh (pos (V, 3) float32,
    faces (F, 3) int32) in one pass: the three phases above, the prefix sum between the last
    two. bufs: a dict of work arrays kept between passes (grown when too small). -> (MapFront,
    the pass's Entries, bin offsets over the pass's tiles (map k's from its first tile),
    bin items (global entry ids), each map's first tile and the end)."""
    nv, nf, m = pos.shape[0], faces.shape[0], len(maps)

    def B(name, shape, dtype):
        n = math.prod(shape)
        buf = bufs.get(name)
        if buf is None or buf.size < n:
            buf = bufs[name] = np.empty(max(n, 1), dtype)
        return buf[:n].reshape(shape)

    mi = np.zeros((m, 6), np.int64)
    mi[:, MI_RES] = [r for _, r, _ in maps]
    mi[:, MI_ORTHO] = [o for _, _, o in maps]
    tx = -(-mi[:, MI_RES] // tile)
    mi[:, MI_TILES_X] = tx
    t0 = np.concatenate([[0], np.cumsum(tx * tx)]).astype(np.int64)
    mi[:, MI_TILE0] = t0[:-1]
    gxy = np.array([[2.0 * GUARD_BAND_PX / r] * 2 for _, r, _ in maps], np.float64)
    fr = MapFront(mi, gxy, np.ascontiguousarray([vp for vp, _, _ in maps], np.float64),
                  B("clip", (m, nv, 4), np.float32), B("code", (m, nv), np.int8),
                  B("vX", (m, nv), np.int64), B("vY", (m, nv), np.int64),
                  B("vK", (m, nv), np.float64), B("status", (m, nf), np.int8),
                  B("slot", (m, nf), np.int64), B("off", (m, nf + 1), np.int64),
                  *_clip_arrays(0), np.zeros((m, 5), np.int64), np.zeros((m, 5), np.int64),
                  _NO_FCULL, _OFFS)
    n = min(workers, m)
    call_parallel("maps.vertex_maps", vertex_maps, n, pos, faces, fr)
    mo = fr.mo
    c0 = np.concatenate([[0], np.cumsum(mo[:, MO_CLIPPED])]).astype(np.int64)
    mi[:, MI_CLIP0] = c0[:-1]
    # room for every entry a map can have: a triangle inside, or at most MAX_SUB of a clipped one
    inside = nf - mo[:, MO_REJECTED] - mo[:, MO_BAD] - mo[:, MO_CLIPPED]
    room = np.where(mo[:, MO_OUTSIDE] == 0, nf, inside + mo[:, MO_CLIPPED] * MAX_SUB)
    e0 = np.concatenate([[0], np.cumsum(room)]).astype(np.int64)
    mi[:, MI_ENTRY0] = e0[:-1]
    ne = int(e0[-1])
    fr = fr._replace(**dict(zip(("which", "sub", "nsub", "tri64"), _clip_arrays(int(c0[-1])))))
    ent = Entries(B("orig", (ne,), np.int32), B("edges", (ne, 9), np.int64),
                  B("bbox", (ne, 4), np.int32), B("zplane", (ne, 5), np.float64),
                  B("estat", (ne,), np.int8), None)
    counts = B("counts", (int(t0[-1]),), np.int64)
    tab = stages.table_for([SETUP_FACES[False]])
    # the maps handed out dearest first (setup: by their entries' room, fill: by their bin
    # references), so that no worker starts the dearest map last
    call_parallel("maps.setup_maps", setup_maps, n, tab, pos, faces, fr, ent, counts, tile,
                  np.argsort(-room, kind="stable").astype(np.int64))
    bin_off = np.zeros(counts.shape[0] + 1, np.int64)
    np.cumsum(counts, out=bin_off[1:])
    cursor = bin_off[:-1].copy()
    items = B("items", (int(bin_off[-1]),), np.int32)
    refs = bin_off[t0[1:]] - bin_off[t0[:-1]]
    call_parallel("maps.fill_maps", fill_maps, n, fr, ent, cursor, items, tile,
                  np.argsort(-refs, kind="stable").astype(np.int64))
    return fr, ent, bin_off, items, t0


def _clip_arrays(n):
    """which, sub, nsub, tri64 for n clipped triangles (zeros, as the pipeline's clipper's)."""
    return (np.zeros(n, np.int64), np.zeros((n, MAX_SUB, 3, 4)), np.zeros(n, np.int32),
            np.zeros((n, 3, 4)))


_NO_FCULL = np.zeros(0, np.int8)
_OFFS = sample_offsets(1)
