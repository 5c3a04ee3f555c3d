"""A frame's stages in order: run_frame(prepared, inputs) is the one call a frame makes (front
end, tile loop, the float64 reference shading and the AOV pass after it).

`front_end()` runs everything before the tile loop (rasterizer.tiles.loop): the vertex stage (world ->
clip when given positions, outcodes from the float64 clip coordinates and snapped window positions
from the float32 ones in one pass), classification and the float64 clipper (on the float64 clip
coordinates of the world positions again) only when some vertex lies outside a plane, triangle
setup fused with the first binning pass, and the bin fill. Each of these runs serially for small
meshes and as one dynamically scheduled parallel region for large ones, so a small scene's frame
has a single parallel region: the tile loop. The clipped triangles' float64 vertices go to the
tile loop with the bins (Bins.hi) for their barycentric planes. `visibility()` is front_end +
the tile loop writing only the per-sample visibility buffer; `rasterizer.oracle.raster.visibility`
is the slow NumPy oracle with the same signature and result.
"""
import math
import threading
from dataclasses import dataclass, field

from rasterizer.core import env as _env  # noqa: F401  (before numba)

import numpy as np

from rasterizer.front import binning, setup
from rasterizer.tiles import lighting, loop
from rasterizer.core import stages
from rasterizer.tiles.visibility import ZKEY_EMPTY, VisBuffers, Visibility
from rasterizer.core.jit import (call, call_parallel, clock, compile_parallel, deferred,
                                 helpers_running)
from rasterizer.front.binning import BinWork, Geometry
from rasterizer.front.setup import Clipped, Clips, Entries, Vertices, Viewport
from rasterizer.prepare.pack import Materials, pack
from rasterizer.prepare.prepared import Attributes
from rasterizer.tiles.encode import SRGB8_BASE, SRGB8_THR
from rasterizer.core.limits import (BIN_CHUNK, CULL_MODES, DEFAULT_TILE, E_CULLED, E_NO_SAMPLE,
                                    E_OFFSCREEN, E_OK, E_ZERO_AREA, GUARD_BAND_PX, MAX_BIN_CHUNKS,
                                    MAX_SUB, MI_SHADER, MI_SPECULAR, SHADER_BLINN_PHONG, SHADER_PBR,
                                    PARALLEL_MIN_FACES, PHASES, ST_CLIP, TS_BUMPED, TS_CLAMPED,
                                    TS_COLUMNS, TS_COVERED, TS_FRAGMENTS, TS_LIT,
                                    TS_NORMAL_MAPPED, TS_SHADED, TS_TEXTURED, VERTEX_CHUNK)
from rasterizer.core.sample_patterns import sample_offsets


# The front end's per-triangle and per-vertex work arrays, shared by every renderer of the process
# (frames take turns: FRAME_LOCK), grown when too small: a new renderer's first frame then finds
# them allocated and paged in (fresh 100 MB arrays cost more in page faults than the setup kernel
# itself on 1M triangles).
_ENTRIES: dict = {}
FRAME_LOCK = threading.RLock()


class VisibilityBuffers:
    """Reusable per-frame buffers for one (width, height, spp): the front end's work arrays
    (entries(), process-wide) and, allocated on first use, the per-sample visibility buffer."""

    def __init__(self, width, height, spp):
        self.key = (width, height, spp)
        self.n = width * height * spp
        self.tri_id = self.zkey = self.b0 = self.b1 = None
        self._entries = _ENTRIES
        self._clean = None            # (tile size, per-tile flags)
        self.bins = None              # (offsets, items) of the last frame

    def visibility_arrays(self):
        """The (tri_id, zkey, b0, b1) sample buffers, allocated empty on first use."""
        if self.tri_id is None:
            self.tri_id = np.zeros(self.n, np.int32)
            self.zkey = np.full(self.n, ZKEY_EMPTY, np.float32)
            self.b0 = np.zeros(self.n, np.float32)
            self.b1 = np.zeros(self.n, np.float32)
            self._clean = None
        return self.tri_id, self.zkey, self.b0, self.b1

    def tile_buffers(self, tile, ntiles) -> VisBuffers:
        """The visibility buffer as the tile loop writes it, for this tiling."""
        return VisBuffers(*self.visibility_arrays(), self.clean_tiles(tile, ntiles))

    def clean_tiles(self, tile, ntiles):
        """Per-tile flags "this tile holds only empty samples" for this tile size. The buffers
        start empty (all clean); switching tile size forgets the state (all unknown)."""
        if self._clean is None or self._clean[0] != tile:
            fresh = self._clean is None
            self._clean = (tile, np.full(ntiles, 1 if fresh else 0, np.int8))
        return self._clean[1]

    def frame_view(self, stats) -> Visibility:
        """The visibility buffer as (H, W, S) arrays (a frame's Frame.visibility)."""
        shape = (self.key[1], self.key[0], self.key[2])
        return Visibility(self.tri_id.reshape(shape), self.zkey.reshape(shape),
                          self.b0.reshape(shape), self.b1.reshape(shape), stats)

    def invalidate(self):
        if self._clean is not None:
            self._clean[1][:] = 0

    def entries(self, name, shape, dtype):
        """A reusable (capacity-grown) array."""
        n = math.prod(shape)
        buf = self._entries.get(name)
        if buf is None or buf.size < n or buf.dtype != dtype:
            buf = np.empty(max(n, 1), dtype)
            self._entries[name] = buf
        return buf[:n].reshape(shape)




@dataclass
class Bins:
    """The front end's output: setup entries (E rows) and CSR bins over the tiles."""
    bin_off: np.ndarray        # (ntiles + 1,) int64
    bin_items: np.ndarray      # (refs,) int32 entry ids, submission order per tile
    orig: np.ndarray           # (E,) int32 input triangle of each entry
    edges: np.ndarray          # (E, 9) int64
    bbox: np.ndarray           # (E, 4) int32
    zplane: np.ndarray         # (E, 5) float64
    fverts: np.ndarray | None  # (E, 6) float32 for coverage "float", else None
    offs: np.ndarray           # (S, 2) sample offsets
    tile: int
    tiles_x: int
    tiles_y: int
    hi: Clipped = None         # the clipped triangles' float64 vertices


def _face_chunk(nf):
    if nf < PARALLEL_MIN_FACES:
        return max(nf, 1)
    return max(BIN_CHUNK, -(-nf // MAX_BIN_CHUNKS))


def front_end(clip, faces, width, height, spp, cull, projection, tile_size, buffers, coverage,
              stats, timings, positions=None, mvp=None, workers=None, face_cull=None) -> Bins:
    """Vertex stage, clip + setup and binning. With `positions` (V,3) float32 and `mvp`, the
    vertex stage also transforms them into `clip` (V,4) float32 (written in place), and
    classification and clipping use M @ (p, 1) in float64 (without them: the float32 `clip`).
    workers: threads of the worker pool to use (None: numba's current thread count).
    face_cull: (F,) int8 cull bits per triangle (1 back, 2 front; per-material culling), which
    then replace `cull`; None: `cull` for every triangle."""
    width, height, spp, tile_size = int(width), int(height), int(spp), int(tile_size)
    if tile_size < 1 or tile_size & (tile_size - 1):
        raise ValueError(f"tile_size must be a power of two, got {tile_size}")
    B = buffers
    workers = _workers() if workers is None else workers
    t0 = clock()
    view = Viewport(width, height, 2.0 * GUARD_BAND_PX / width, 2.0 * GUARD_BAND_PX / height,
                    16 if coverage == "fixed4" else 1, projection == "orthographic",
                    CULL_MODES.index(cull), _NO_FCULL if face_cull is None else face_cull,
                    sample_offsets(spp))
    verts = _vertices(B, clip, positions, mvp)
    tiling = (tile_size, -(-width // tile_size), -(-height // tile_size))
    nf, nv = faces.shape[0], clip.shape[0]
    outside = 0
    if nv and serial_front(nf, nv):
        # a small mesh: the whole front end in one serial call when no vertex is outside
        done = _front_serial(B, faces, verts, view, tiling, coverage, stats, timings, t0)
        if not isinstance(done, int):
            return done
        outside = done                  # only the vertex stage ran: classify and clip below
    elif nv:
        nvch = max(1, -(-nv // VERTEX_CHUNK))
        per_chunk = B.entries("vchunks", (nvch,), np.int64)
        call_parallel("setup.vertex_worker", setup.vertex_worker, min(workers, nvch // 2 or 1),
                      verts, view, VERTEX_CHUNK, per_chunk)
        outside = int(per_chunk.sum())
    t_vertex = clock()
    direct = outside == 0
    clips, tri64, ne, rejected, t1 = _NO_CLIPS, _NO_TRI64, nf, (0, 0, 0), t_vertex
    if not direct and nf:
        clips, tri64, ne, rejected, t1 = _classify_clip(B, faces, verts, view)
    t2 = clock()
    ent = _entry_arrays(B, ne, coverage)
    work, es = _setup_count(B, faces, verts, view, clips, ent, direct, tiling, workers)
    t3 = clock()
    total = _fill(B, ent, view, work, direct, clips.off, nf, workers)
    t4 = clock()
    timings.update(vertex=t_vertex - t0, clip_setup=(t1 - t_vertex) + (t3 - t2), clip=t2 - t1,
                   bin=t4 - t3)
    _front_stats(stats, nf, rejected, ne, es, total, tiling)
    return _bins(B, ent, work, total, view, tiling, Clipped(clips.status, clips.slot, tri64))


def _vertices(B, clip, positions, mvp) -> Vertices:
    """The vertex stage's arrays (the work buffers B, reused between frames)."""
    nv = clip.shape[0]
    transform = positions is not None
    return Vertices(transform, positions if transform else _NO_POS, mvp if transform else _NO_MVP,
                    clip, B.entries("vcode", (nv,), np.int8), B.entries("vX", (nv,), np.int64),
                    B.entries("vY", (nv,), np.int64), B.entries("vK", (nv,), np.float64))


def _classify_clip(B, faces, verts, view):
    """Classification and the clipper, when some vertex lies outside a plane.
    -> (Clips, the clipped triangles' float64 vertices, entries, (rejected, clipped,
    non-finite), time after classification)."""
    nf = faces.shape[0]
    status = B.entries("status", (nf,), np.int8)
    n_rej, n_clip, n_bad = call("setup.classify", setup.classify, faces, verts.code, status)
    # slot[f] (index into sub) is only read for triangles with status ST_CLIP, which are all
    # set here: the reused buffer needs no clearing
    slot = B.entries("slot", (nf,), np.int64)
    t1 = clock()
    sub, nsub, tri64 = _NO_SUB, _NO_NSUB, _NO_TRI64
    if n_clip:
        which = np.flatnonzero(status == ST_CLIP).astype(np.int64)
        slot[which] = np.arange(n_clip)
        sub = np.zeros((n_clip, MAX_SUB, 3, 4), np.float64)
        nsub = np.zeros(n_clip, np.int32)
        tri64 = np.zeros((n_clip, 3, 4), np.float64)
        call("setup.clip_triangles", setup.clip_triangles, verts, faces, which, view.gx, view.gy,
             sub, nsub, tri64)
    off = B.entries("off", (nf + 1,), np.int64)
    call("setup.entry_offsets", setup.entry_offsets, status, slot, nsub, off)
    return (Clips(status, slot, sub, nsub, off), tri64, int(off[-1]), (n_rej, n_clip, n_bad),
            t1)


def _setup_count(B, faces, verts, view, clips, ent, direct, tiling, workers):
    """Triangle setup and the count pass (binning.setup_worker) in chunks, then the prefix sum.
    -> (BinWork, entry counts (5,))."""
    nf = faces.shape[0]
    tile, tiles_x, tiles_y = tiling
    ntiles = tiles_x * tiles_y
    chunk = _face_chunk(nf)
    nch = max(1, -(-nf // chunk))
    work = BinWork(tile, tiles_x, chunk, B.entries("est", (nch, 5), np.int64),
                   B.entries("bincounts", (nch, ntiles), np.int64),
                   B.entries("bin_off", (ntiles + 1,), np.int64),
                   B.entries("cursor", (nch, ntiles), np.int64), _NO_ITEMS)
    if nf:
        tab = stages.table_for([setup.SETUP_FACES[ent.fverts is not None]])
        call_parallel("binning.setup_worker", binning.setup_worker, min(workers, nch), tab, direct,
                      faces, verts, view, clips, ent, work)
        es = work.est.sum(axis=0)
    else:
        work.counts[:] = 0
        es = np.zeros(5, np.int64)
    return work, es


def _fill(B, ent, view, work, direct, off, nf, workers):
    """The prefix sum and the fill pass (binning.fill_worker) into the process's bin items
    (kept, grown when too small, for the next frames). -> total bin references."""
    nch = work.counts.shape[0]
    total = int(call("binning.bin_prefix", binning.bin_prefix, work.counts, nch, work.bin_off,
                     work.cursor))
    items = _items(total)
    bounds = _bounds(direct, off, work.chunk, nch, nf)
    call_parallel("binning.fill_worker", binning.fill_worker, min(workers, nch), ent,
                  view.width, view.height, work._replace(items=items), nch, bounds)
    return total


def _items(total, grow=1):
    """The process's bin items array, with room for `total` (grown to at least grow x its
    size when not)."""
    items = _ENTRIES.get("bin_items")
    if items is None or items.shape[0] < total:
        n = max(total, 1 << 16 if items is None else grow * items.shape[0])
        items = _ENTRIES["bin_items"] = np.empty(n, np.int32)
    return items


def _bins(B, ent, work, total, view, tiling, hi) -> Bins:
    bin_items = _ENTRIES["bin_items"][:total]
    B.bins = (work.bin_off, bin_items)
    return Bins(work.bin_off, bin_items, ent.orig, ent.edges, ent.bbox, ent.zplane, ent.fverts,
                view.offs, tiling[0], tiling[1], tiling[2], hi)


def serial_front(nf, nv) -> bool:
    """Whether a mesh is small enough for binning.front_serial (its stages would run serially
    anyway: below the parallel thresholds)."""
    return nf < PARALLEL_MIN_FACES and nv < 4 * VERTEX_CHUNK


def _entry_arrays(B, ne, coverage) -> Entries:
    """The setup's per-entry arrays for ne entries (the work buffers B, reused between frames)."""
    edges = B.entries("edges", (ne, 9), np.int64)
    return Entries(B.entries("orig", (ne,), np.int32), edges, B.entries("bbox", (ne, 4), np.int32),
                   B.entries("zplane", (ne, 5), np.float64), B.entries("estat", (ne,), np.int8),
                   _fverts(coverage, ne, edges))


def _fverts(coverage, ne, edges):
    if coverage != "float":
        return None
    edges[:] = 0   # never set by the float setup: the tile-reject test in binning passes all
    return np.zeros((ne, 6), np.float32)


def _front_stats(stats, nf, classified, ne, es, total, tiling):
    n_rej, n_clip, n_bad = classified
    tile, tiles_x, tiles_y = tiling
    stats.update(triangles_in=nf, triangles_outside=int(n_rej), triangles_nonfinite=int(n_bad),
                 triangles_clipped=int(n_clip), clip_pass_ran=bool(n_clip), setup_entries=ne,
                 culled_zero_area=int(es[E_ZERO_AREA]), culled_facing=int(es[E_CULLED]),
                 culled_offscreen=int(es[E_OFFSCREEN]), culled_no_sample=int(es[E_NO_SAMPLE]),
                 rasterized=int(es[E_OK]), bin_refs=int(total), tiles=tiles_x * tiles_y,
                 tile_size=tile, tiles_x=tiles_x, tiles_y=tiles_y)


_TICKS = np.zeros(4, np.int64)


def _front_serial(B, faces, verts, view, tiling, coverage, stats, timings, t0):
    """binning.front_serial: -> the frame's Bins, or (int) the number of vertices outside some
    plane when there are any (then only the vertex stage ran)."""
    nf = faces.shape[0]
    tile, tiles_x, tiles_y = tiling
    ntiles = tiles_x * tiles_y
    ent = _entry_arrays(B, nf, coverage)
    work = BinWork(tile, tiles_x, nf, B.entries("est", (1, 5), np.int64),
                   B.entries("bincounts", (1, ntiles), np.int64),
                   B.entries("bin_off", (ntiles + 1,), np.int64),
                   B.entries("cursor", (1, ntiles), np.int64), _items(0))
    tab = stages.table_for([setup.SETUP_FACES[ent.fverts is not None]])
    outside, total = call("binning.front_serial", binning.front_serial, tab, faces, verts, view,
                          _NO_CLIPS, ent, work, _TICKS)
    t_end = clock()
    if outside:
        return int(outside)
    if total > work.items.shape[0]:      # grown (kept for the next frames), then the fill pass
        work.cursor[0] = work.bin_off[:-1]
        call_parallel("binning.fill_worker", binning.fill_worker, 1, ent, view.width,
                      view.height, work._replace(items=_items(total, 2)), 1,
                      _bounds(True, None, nf, 1, nf))
        t_end = clock()
    # one call: its wall time split between the stages by their time stamp counts
    c0, c1, c2, c3 = _TICKS.tolist()
    wall = t_end - t0
    tot = c3 - c0
    share = ((c1 - c0) / tot, (c2 - c1) / tot, (c3 - c2) / tot) if tot > 0 else (1.0, 0.0, 0.0)
    timings.update(vertex=wall * share[0], clip_setup=wall * share[1], clip=0.0,
                   bin=wall * share[2])
    _front_stats(stats, nf, (0, 0, 0), nf, work.est[0], total, tiling)
    return _bins(B, ent, work, total, view, tiling, _NO_HI)


def _workers():
    # pipeline.visibility() called directly follows numba's thread count (set_num_threads)
    import numba
    return numba.get_num_threads()


def _bounds(direct, off, chunk, nch, nf):
    f = np.minimum(np.arange(nch + 1, dtype=np.int64) * chunk, nf)
    return f if direct else np.ascontiguousarray(off[f])


# stand-ins for arrays a run does not read (same types as the real ones: one compiled variant)
_NO_POS = np.zeros((0, 3), np.float32)
_NO_MVP = np.eye(4)
_NO_STATUS = np.zeros(1, np.int8)
_NO_SLOT = np.zeros(1, np.int64)
_NO_SUB = np.zeros((1, MAX_SUB, 3, 4), np.float64)
_NO_NSUB = np.zeros(1, np.int32)
_NO_OFF = np.zeros(1, np.int64)
_NO_FCULL = np.zeros(0, np.int8)
_NO_TRI64 = np.zeros((0, 3, 4), np.float64)
_NO_HI = Clipped(_NO_STATUS, _NO_SLOT, _NO_TRI64)
_NO_CLIPS = Clips(_NO_STATUS, _NO_SLOT, _NO_SUB, _NO_NSUB, _NO_OFF)
_NO_ITEMS = np.zeros(0, np.int32)


def visibility(clip, faces, width, height, spp=1, cull="none", projection="perspective",
               tile_size=DEFAULT_TILE, buffers=None, stats=None, timings=None,
               coverage="fixed8") -> Visibility:
    """Rasterize clip-space triangles into a per-sample visibility buffer (see buffers.Visibility):
    the front end and the tile loop with shading off.

    coverage: fixed8 (int64, 8 sub-pixel bits, top-left rule: the exact default), fixed4 (4 bits)
    or float (float32 edge functions without a tie rule) - the latter two only as accuracy knobs.
    """
    clip = np.ascontiguousarray(clip, dtype=np.float32)
    faces = np.ascontiguousarray(faces, dtype=np.int32).reshape(-1, 3)
    width, height, spp = int(width), int(height), int(spp)
    stats = {} if stats is None else stats
    timings = {} if timings is None else timings
    if buffers is None or buffers.key != (width, height, spp):
        buffers = VisibilityBuffers(width, height, spp)
    with FRAME_LOCK:
        bins = front_end(clip, faces, width, height, spp, cull, projection, tile_size, buffers,
                         coverage, stats, timings)
        t0 = clock()
        vis = buffers.tile_buffers(bins.tile, bins.tiles_x * bins.tiles_y)
        tstats = run_tiles(bins, clip, faces, width, height, False, None, None, None, vis)
        timings["raster"] = clock() - t0
    stats["samples_covered"] = int(tstats[:, TS_COVERED].sum())
    stats["bary_clamped"] = int(tstats[:, TS_CLAMPED].sum())
    shape = (height, width, spp)
    return Visibility(buffers.tri_id.reshape(shape), buffers.zkey.reshape(shape),
                      buffers.b0.reshape(shape), buffers.b1.reshape(shape), stats)


def run_tiles(bins, clip, faces, width, height, pixel_rate, attrs, mats, outp, vis, prof=None,
              nmat=1, workers=None, oit=None):
    """One call of the tile loop (loop.tiles_worker on every worker) over the front end's bins.
    attrs, mats and outp (loop.Outputs) None: visibility only (no shading); outp's colour
    NO_COLOR (with its image8 given): 8-bit output only. vis: None or the VisBuffers to write.
    oit: None, or the transparency input (rasterizer.frame.transparency.frame_input;
    bins.bin_items then split per tile). -> the per-tile counters (ntiles, TS_COLUMNS)."""
    ntiles = bins.tiles_x * bins.tiles_y
    shade_on = outp is not None
    if not shade_on:
        attrs, mats = _NO_ATTRS, _NO_MATS
        outp = outputs(NO_COLOR, _NO_BG, _NO_FLAGS, _NO_FLAGS, None, "linear", 0.0,
                       np.zeros((ntiles, TS_COLUMNS), np.int64))
    import numba
    lens = np.diff(bins.bin_off)
    # scratch for every worker the process may run (any frame's thread count reuses it)
    scr = loop.SCRATCH.get(numba.config.NUMBA_NUM_THREADS, bins.tile, bins.offs.shape[0], nmat,
                           int(lens.max()) if lens.size else 0)
    geo = geometry(bins, clip, faces, width, height, pixel_rate, shade_on)
    slots = _tile_slots(mats, vis, outp.image8, bins.fverts, prof, shade_on, oit)
    # tiles that stay empty and already hold what an empty tile writes are not visited (their
    # counters are zero: a clean flag is only ever set together with zeroed counters)
    # (an 8-bit-only frame's colour is the empty stand-in: its flags do not count)
    linear = shade_on and outp.color.shape[0] > 0
    clean = ([outp.color_clean] if linear else []) + \
        ([outp.image_clean] if outp.image8 is not None else []) + \
        ([vis.clean] if vis is not None else [])
    args = (loop.tile_order(bins.bin_off, clean), geo, attrs, mats, outp, scr,
            loop.Options(bins.fverts, vis, prof, oit))
    if helpers_running() and any(deferred(stages.STAGES[s].name) for s in slots):
        # cold start with a helper process: this process's own stages and the worker first,
        # the helper's last (by then it should have them in the cache)
        own = stages.table_for([s for s in slots if not deferred(stages.STAGES[s].name)])
        compile_parallel("tiles.tiles_worker", loop.tiles_worker, own, *args)
    tab = stages.table_for(slots)
    call_parallel("tiles.tiles_worker", loop.tiles_worker,
                  _workers() if workers is None else workers, tab, *args)
    return outp.tstats


def outputs(color, bg, color_clean, image_clean, image8, color_space, exposure, tstats):
    """The tile loop's Outputs: the images (image8 None: no 8-bit output; color NO_COLOR: no
    linear image), their clean flags, the 8-bit transfer and the per-tile counters."""
    return loop.Outputs(color, bg, color_clean, image_clean, image8, color_space == "srgb",
                        np.float32(2.0 ** exposure), SRGB8_BASE, SRGB8_THR, tstats)


def _tile_slots(mats, vis, image8, fverts, prof, shade_on, oit):
    """The stages a tile loop call needs (loop.stages_for, and the lighting's and pbr's)."""
    slots = loop.stages_for(mats.mat_i, mats.tex_i, vis, image8, fverts, prof, shade_on,
                            light_table=mats.lights.shape[0] > 0, oit=oit)
    if shade_on:
        slots = sorted(set(slots) | set(lighting.stages_for(
            [row[MI_SPECULAR] != 0 for row in mats.mat_i if row[MI_SHADER] == SHADER_BLINN_PHONG],
            mats.lights, mats.shadow_maps)))
        if any(row[MI_SHADER] == SHADER_PBR for row in mats.mat_i):
            from rasterizer.tiles import area_light, pbr
            slots = sorted(set(slots) | set(pbr.slots_for(
                mats.shadow_maps.shape[0] > 0, area_light.has_area(mats.lights),
                area_light.has_soft(mats.lights))))
    return slots


def geometry(bins, clip, faces, width, height, pixel_rate=False, shade_on=True) -> Geometry:
    """The front end's bins with the frame's triangles beside them, as the tile loop reads them."""
    return Geometry(bins.bin_off, bins.bin_items, bins.orig, bins.edges, bins.bbox, bins.zplane,
                    clip, faces, bins.offs, int(width), int(height), bins.tile, bins.tiles_x,
                    bool(pixel_rate), bool(shade_on), bins.hi if bins.hi is not None else _NO_HI)


_F0 = np.zeros((0,), np.float32)
_NO_ATTRS = Attributes(np.zeros(1, np.int32), np.zeros(1, np.int32),
                       np.zeros((1, 3, 3), np.float32), np.zeros((0, 3), np.float32),
                       np.zeros((0, 3), np.float32), np.zeros((0, 3), np.float32),
                       np.zeros((0, 2), np.float32), np.zeros((0, 3), np.float32),
                       np.zeros((0, 4), np.float32), np.zeros((0, 2), np.float32), _F0, False)
_NO_MATS = Materials(**pack([]).tables(), ambient=np.zeros(3, np.float32),
                     light_pos=np.zeros((0, 3), np.float32), light_int=np.zeros((0, 3), np.float32),
                     eye=np.zeros(3, np.float32), depth=np.zeros(3, np.float64),
                     **lighting.NO_LIGHTS._asdict())
NO_COLOR = np.zeros((0, 0, 3), np.float32)
_NO_BG = np.zeros(3, np.float32)
_NO_FLAGS = np.zeros(1, np.int8)


@dataclass
class FrameInputs:
    """What one frame of a prepared scene takes (Renderer._render builds it): where and how to
    render, the frame's buffers and the packed tables the tile loop reads."""
    render: object             # the scene's render settings (rasterizer.scene.model.Render)
    camera: object             # this frame's camera
    mvp: np.ndarray            # (4, 4) float64 proj @ view
    eye: np.ndarray            # (3,) camera position
    clip: np.ndarray           # (V, 4) float32 buffer for the clip coordinates
    buffers: object            # rasterizer.frame.framebuffers.FrameBuffers
    lights: object             # the light table and shadow maps (prepare.pack.LightTables)
    attrs: Attributes
    materials: Materials
    mat_i: np.ndarray          # the material rows (prepare.pack.FrameMaterials.mat_i)
    face_cull: object = None   # per-triangle cull bits, or None (front_end)
    threads: int = 1
    keep_vis: bool = False     # keep the visibility buffer (FrameOutput.visibility)
    encode8: bool = False      # also the 8-bit image
    linear: bool = True        # the linear image (False: 8-bit only)
    profile: bool = False      # time the tile loop's phases
    aovs: tuple = ()
    alpha_px: object = None    # (H, W) float32 per-pixel alpha buffer: a mask or blend scene
    stats: dict = field(default_factory=dict)
    timings: dict = field(default_factory=dict)


@dataclass
class FrameOutput:
    color: object              # (H, W, 3) float32, or None (8-bit only)
    image8: object             # (H, W, 3) uint8, or None
    visibility: object         # Visibility, or None
    aovs: dict


def run_frame(prepared, inputs: FrameInputs) -> FrameOutput:
    """One frame of `prepared` (placed where the frame wants its objects): the front end, the
    tile loop, then render.precision float64's reference shading (rasterizer.oracle.frame, over
    the visibility buffer) and the AOV pass (rasterizer.frame.aovs). Counters and stage times go
    into inputs.stats and inputs.timings."""
    i, r = inputs, inputs.render
    W, H, S = r.width, r.height, r.samples
    stats, timings, fb = i.stats, i.timings, i.buffers
    reference = r.precision == "float64"
    keep_vis = i.keep_vis or bool(i.aovs) or reference
    per_pixel = S > 1 and r.shading == "pixel"
    bins = front_end(i.clip, prepared.faces, W, H, S, r.cull, i.camera.type, r.tile_size, fb.vis,
                     r.coverage, stats, timings, positions=prepared.positions, mvp=i.mvp,
                     workers=i.threads, face_cull=i.face_cull)
    t0 = clock()
    attrs = i.attrs
    if attrs.affine:                  # affine interpolation: w of this frame's clip coordinates
        attrs = attrs._replace(affine_w=np.ascontiguousarray(i.clip[:, 3]))
    ntiles = bins.tiles_x * bins.tiles_y
    vis = fb.vis.tile_buffers(bins.tile, ntiles) if keep_vis else None
    color_clean, image_clean = fb.outputs(bins.tile, ntiles, r.background,
                                          (r.color_space, float(r.exposure)))
    image8 = None
    if i.encode8 and not reference:
        image8 = fb.image8(not fb.bg.any())      # black encodes to 0 with any transfer
    linear = i.linear or image8 is None
    outp = outputs(fb.color if linear else NO_COLOR, fb.bg, color_clean, image_clean, image8,
                   r.color_space, r.exposure, fb.tstats)
    prof = np.zeros((_pool_size(), len(PHASES)), np.int64) if i.profile else None
    oit = None
    if i.alpha_px is not None:
        bins, oit = _transparency(bins, prepared, i, stats)
    tstats = run_tiles(bins, i.clip, prepared.faces, W, H, per_pixel, attrs, i.materials, outp,
                       vis, prof, i.mat_i.shape[0], workers=i.threads, oit=oit)
    t1 = clock()
    timings["tiles"] = t1 - t0
    _tile_stats(stats, tstats, oit is not None, prof)
    visb = fb.vis.frame_view(stats) if keep_vis else None
    color = fb.color if linear else None
    if reference:
        from rasterizer.oracle.frame import reference_frame
        color = reference_frame(prepared, r, fb.vis, fb.bg, i.clip, i.eye, i.camera, per_pixel,
                                i.lights)
        timings["reference"] = clock() - t1
        if i.encode8:
            from rasterizer.frame.output import encode8 as enc
            image8 = enc(color, r.color_space, r.exposure)
    aovs = {}
    if i.aovs:
        from rasterizer.frame.aovs import aov_pass
        aovs = aov_pass(prepared, i.aovs, visb, i.camera, i.threads, i.alpha_px)
        timings["aov"] = clock() - t1
    return FrameOutput(color, image8, visb, aovs)


def _transparency(bins, prepared, inputs, stats):
    """The frame's transparency input (rasterizer.frame.transparency): -> (bins split per
    tile, loop's oit input)."""
    import dataclasses

    from rasterizer.frame import transparency
    inputs.alpha_px.fill(np.nan)               # tiles without blend entries leave it NaN
    items, oit, st = transparency.frame_input(bins, prepared.tri_mat, inputs.mat_i,
                                              inputs.render, _pool_size(), inputs.alpha_px)
    stats.update(st)
    return dataclasses.replace(bins, bin_items=items), oit


def _tile_stats(stats, tstats, transparent, prof):
    """The tile loop's counters (and phase times) summed over the tiles into stats."""
    tot = tstats.sum(axis=0)
    for key, col in (("samples_covered", TS_COVERED), ("bary_clamped", TS_CLAMPED),
                     ("samples_shaded", TS_SHADED), ("samples_textured", TS_TEXTURED),
                     ("samples_normal_mapped", TS_NORMAL_MAPPED), ("samples_bumped", TS_BUMPED),
                     ("samples_lit", TS_LIT)):
        stats[key] = int(tot[col])
    if transparent:
        stats["transparent_fragments"] = int(tot[TS_FRAGMENTS])
    if prof is not None:
        from rasterizer.core.sched import cycles_per_second
        rate = cycles_per_second() or 1.0
        stats["tile_phases_s"] = {ph: float(v) / rate for ph, v in zip(PHASES, prof.sum(axis=0))}


def _pool_size():
    # every worker the process may run (per-worker scratch and profile rows)
    import numba
    return numba.config.NUMBA_NUM_THREADS
