"""The tile loop: one parallel region per frame does every bit of a tile's pixel work.

After clip/setup and binning (rasterizer.frame.pipeline), tiles_worker runs on every worker thread
(rasterizer.core.sched), each taking the next tile from a shared atomic counter until none is left,
so a worker that loses its core holds up one tile, not a fixed share. Even workers take the
tile list from its front, odd ones from its back (sched.take_two_ended; the list: tile_order):
a worker renders mostly the same rows of the image frame after frame, whose cache lines are
still in its core's cache. Per tile, with every buffer tile-local and in cache:

  1. raster     coverage and depth of the tile's bin entries (raster.raster_tile);
  2. list       the samples to shade (rasterizer.tiles.listing), with triangle and
                perspective-correct barycentrics: every covered sample, or with per-pixel
                shading (MSAA) the first sample of each triangle in a pixel, weighted at the
                pixel centre when that lies inside; the frame-wide visibility buffer is written
                here only when asked for (vis);
  3. shade      the list sorted by material and shaded in blocks of TILE_BLOCK samples: the
                attributes that material uses, uv derivatives, texture lookups, normal/bump
                maps, its shader (rasterizer.tiles.shade_step, calling the interpolate.py, shade.py
                and lighting.py block kernels chosen per block from the tables of
                rasterizer.prepare.pack);
  4. resolve    samples to pixels (box filter, float64 sums in sample order), the linear colour
                into Frame.color and, when asked for (image8), the 8-bit encoded image in the
                same pass (encode_tile; a frame that asked only for 8-bit output leaves the
                linear image out: its color is the empty (0, 0, 3) stand-in).
An empty tile costs a block fill of the background in each output that does not hold it yet (in
the 8-bit image: the background's three bytes, encoded once per tile).

Every tile writes only its own pixels and every value depends only on its own sample's inputs,
so the image is bitwise the same for any thread count, tile order and tile size. Optional inputs
that change much code are None when absent and compiled out: the visibility buffer, the 8-bit
image, the float32 coverage variant (fverts) and the phase profile (prof); everything else is
decided per tile or per block at run time, so one compiled loop serves every scene.

The stages are separately compiled units called through an address table (rasterizer.core.stages):
a frame's table holds only the stages its materials use (stages_for), so a scene without
textures never compiles or loads the texture sampler, and no stage is compiled twice.

The tile loop's kernels never allocate, so numba's reference counting is off for them
(jit.INTERNAL: _nrt=False): with it on, every array taken out of the argument tuples or sliced
cost an atomic increment and decrement on its allocation's count - shared by all workers, so the
cache line moved between cores - about 1.9 us per tile call even for an empty tile.
"""
from rasterizer.core import env as _env  # noqa: F401

from typing import NamedTuple

import numpy as np
from numba import njit

from rasterizer.core import stages as st
from rasterizer.tiles.aniso import S_SAMPLE_ANISO
from rasterizer.core.jit import INTERNAL
from rasterizer.core.limits import MI_AO_TEX, MI_EM_TEX, MI_MR_TEX, SHADER_PBR
from rasterizer.core.limits import (FILTER_ANISOTROPIC, MI_ATTRS, MI_BUMP_MOVES, MI_BUMP_SCALED,
                                    MI_BUMP_TEX, MI_KD_TEX, MI_NMAP_OBJECT, MI_NMAP_TEX, MI_SHADER,
                                    MI_SPECULAR, PH_LIST, PH_RASTER, PH_RESOLVE, SHADER_BLINN_PHONG,
                                    SHADER_COLOR, SHADER_DEPTH, SHADER_NORMAL, SHADER_REFERENCE,
                                    TI_FILTER, TI_LUT, TILE_BLOCK, TS_CLAMPED, TS_COLUMNS,
                                    TS_COVERED, TS_SHADED)
from rasterizer.tiles.listing import list_samples
from rasterizer.tiles.raster import LANES, ZMAX, raster_tile
from rasterizer.tiles.encode import encode_row
from rasterizer.core.sched import cycles, enter, order_tiles, take_two_ended
from rasterizer.core.stages import (BOOL, BOX, F32, F32_1, F32_2, F32_3, F64_2, I8_1, I32_1,
                                    I32_2, I64, I64_1, I64_2, NONE, U8_1, U8_3, invoke, named_of)
from rasterizer.front.binning import GEOMETRY, tile_box
from rasterizer.tiles.shade_step import (ATTRIBUTES, BLOCK_IROWS, BLOCK_ROWS, MATERIALS, SCR,
                                         SF_RGB, SF_Z, SHADE_MATERIAL, SI_SLOT, SI_WIN, SL_RES,
                                         S_BLINN_PHONG,
                                         S_BLINN_PHONG_DIFFUSE, S_BUMP, S_BUMP_MOVES,
                                         S_BUMP_SCALED, S_BUMP_SCALED_MOVES, S_DEPTH,
                                         S_INTERPOLATE, S_NMAP, S_NMAP_OBJECT, S_NORMAL, S_SAMPLE,
                                         S_SAMPLE_U8, TileScratch, tick_phase, shade_tile)
from rasterizer.tiles.visibility import VIS
from rasterizer.core.limits import ALPHA_BLEND, ALPHA_MASK, MI_ALPHA_MODE, MI_ALPHA_TEX
from rasterizer.tiles.oit import OIT, S_BLEND, S_MASK

F = np.float32
FASTMATH = {"contract"}      # why not more: see shade.py

MAX_SPP = 64



class Outputs(NamedTuple):
    """What the tile loop writes: the frame's images, which of their tiles hold the background,
    and the per-tile counters (rasterizer.frame.framebuffers holds the arrays)."""
    color: np.ndarray        # (H, W, 3) float32 linear image, or the empty (0, 0, 3) stand-in
    bg: np.ndarray           # (3,) float32 background
    color_clean: np.ndarray  # (ntiles,) int8: 1 = the tile holds the background (color)
    image_clean: np.ndarray  # (ntiles,) int8: the same for image8
    image8: object           # (H, W, 3) uint8 encoded image, or None
    srgb: bool               # image8's transfer: sRGB (else linear), times `scale`
    scale: np.float32        # 2 ** exposure
    base8: np.ndarray        # encode.SRGB8_BASE
    thr8: np.ndarray         # encode.SRGB8_THR
    tstats: np.ndarray       # (ntiles, TS_COLUMNS) int64 per-tile counters


def outputs_type(image8):
    """The numba type of an Outputs with (image8 true) or without the 8-bit image."""
    return named_of(Outputs, F32_3, F32_1, I8_1, I8_1, U8_3 if image8 else NONE, BOOL, F32, U8_1,
                    F32_1, I64_2)


# ---------------------------------------------------------------------------------------------
# 4. resolve and write out
# ---------------------------------------------------------------------------------------------
@njit(fastmath=FASTMATH, **INTERNAL)
def _resolve_px(lp, S, inv, slot, lc, bg):
    """Pixel lp's colour: its S samples' mean (float64 sums in sample order, exact to well under
    a float32 ulp up to 64 spp); a sample's colour is its list entry's (shared by the triangle's
    samples with per-pixel shading) or the background."""
    if S == 1:
        q = slot[lp]
        if q >= 0:
            return lc[0, q], lc[1, q], lc[2, q]
        return bg[0], bg[1], bg[2]
    r = 0.0
    g = 0.0
    b = 0.0
    for s in range(S):
        q = slot[lp + s]
        if q >= 0:
            r += lc[0, q]
            g += lc[1, q]
            b += lc[2, q]
        else:
            r += bg[0]
            g += bg[1]
            b += bg[2]
    return F(r * inv), F(g * inv), F(b * inv)


@njit(fastmath=FASTMATH, **INTERNAL)
def resolve_tile(box, S, slot, lc, bg, color):
    """Box filter (_resolve_px) of the tile's samples into its pixels (box: px0, py0, px1,
    py1) of the linear image."""
    px0, py0, px1, py1 = box
    tw = px1 - px0
    inv = 1.0 / S
    for y in range(py0, py1):
        for x in range(px0, px1):
            r, g, b = _resolve_px(((y - py0) * tw + (x - px0)) * S, S, inv, slot, lc, bg)
            color[y, x, 0] = r
            color[y, x, 1] = g
            color[y, x, 2] = b


@njit(fastmath=FASTMATH, **INTERNAL)
def encode_tile(box, S, slot, lc, bg, color, image8, srgb, scale, base, thr, tmp):
    """resolve_tile row by row into tmp (float32, >= 3 * tile width), then the row's bytes into
    image8 (encode.encode_row, in place in tmp: the bytes of output.encode8 of those values).
    The linear image gets the row too unless it is the empty (0, 0, 3) stand-in of a frame
    that asked only for 8-bit output (Renderer.render(linear=False))."""
    px0, py0, px1, py1 = box
    tw = px1 - px0
    n = tw * 3
    inv = 1.0 / S
    linear = color.shape[0] > 0
    for y in range(py0, py1):
        for i in range(tw):
            r, g, b = _resolve_px(((y - py0) * tw + i) * S, S, inv, slot, lc, bg)
            tmp[3 * i] = r
            tmp[3 * i + 1] = g
            tmp[3 * i + 2] = b
        if linear:
            row = color[y, px0:px1].reshape(n)
            for i in range(n):
                row[i] = tmp[i]
        encode_row(tmp, n, srgb, scale, base, thr, tmp, image8[y, px0:px1].reshape(n))


@njit(**INTERNAL)
def fill_tile(box, bg, color):
    """The background into the tile's pixels, row by row as flat runs of floats."""
    px0, py0, px1, py1 = box
    n = (px1 - px0) * 3
    b0, b1, b2 = bg[0], bg[1], bg[2]
    for y in range(py0, py1):
        row = color[y, px0:px1].reshape(n)
        for i in range(0, n, 3):
            row[i] = b0
            row[i + 1] = b1
            row[i + 2] = b2


@njit(**INTERNAL)
def fill8_tile(box, bg, image8, srgb, scale, base, thr, tmp):
    """An empty tile's 8-bit pixels: the background encoded once (encode.encode_row, the bytes
    every background pixel gets), then a block fill of those three bytes."""
    px0, py0, px1, py1 = box
    first = image8[py0, px0]
    encode_row(bg, 3, srgb, scale, base, thr, tmp, first)
    n = (px1 - px0) * 3
    b0, b1, b2 = first[0], first[1], first[2]
    for y in range(py0, py1):
        row = image8[y, px0:px1].reshape(n)
        for i in range(0, n, 3):
            row[i] = b0
            row[i + 1] = b1
            row[i + 2] = b2


# ---------------------------------------------------------------------------------------------
# the stages (slots of the address table) with their declared argument types
# ---------------------------------------------------------------------------------------------
_RASTER_ARGS = (BOX, I64, I64, I32_1, I64_2, I32_2, F64_2, I64_2)
S_RASTER = st.declare("raster.raster_tile", raster_tile, _RASTER_ARGS + (NONE, F32_1, I32_1, I64_2))
S_RASTER_FLOAT = st.declare("raster.raster_tile/float", raster_tile,
                            _RASTER_ARGS + (F32_2, F32_1, I32_1, I64_2))
S_LIST = st.declare("tiles.list_samples", list_samples, (I64, I64, GEOMETRY, SCR, NONE))
S_LIST_VIS = st.declare("tiles.list_samples/vis", list_samples, (I64, I64, GEOMETRY, SCR, VIS))
S_RESOLVE = st.declare("tiles.resolve_tile", resolve_tile,
                       (BOX, I64, I32_1, F32_2, F32_1, F32_3))
S_ENCODE = st.declare("tiles.encode_tile", encode_tile,
                      (BOX, I64, I32_1, F32_2, F32_1, F32_3, U8_3, BOOL, F32, U8_1, F32_1,
                       F32_1))
# ---------------------------------------------------------------------------------------------
# one tile, and the loop over tiles
# ---------------------------------------------------------------------------------------------
@njit(**INTERNAL)
def render_tile(tab, t, w, geo, attrs, mats, outp, scr, fverts, vis, prof, oit):
    """All of tile t's work, on worker w's scratch (see the module docstring). oit: None, or the
    transparency input of a scene with mask or blend materials (rasterizer.tiles.oit)."""
    counts = outp.tstats[t]
    for c in range(TS_COLUMNS):
        counts[c] = 0
    j0 = geo.bin_off[t]
    j1 = geo.bin_off[t + 1]
    if j1 > j0:
        _cover(tab, t, w, geo, attrs, mats, scr, fverts, vis, prof, oit)
        res = scr.lists[w][SL_RES]
        counts[TS_COVERED] = res[0]
        counts[TS_CLAMPED] = res[1]
        counts[TS_SHADED] = res[2]
        blend = oit is not None and oit.split[t, 1] < j1
        if geo.shade_on and (res[0] > 0 or blend):
            shade_tile(tab, res[2], _samples(geo, t), geo, attrs, mats, scr, w, counts, prof)
            _write_out(tab, t, w, geo, attrs, mats, outp, outp.image8, scr, prof, oit, counts)
            return
    elif vis is not None and not vis.clean[t]:
        _clear_vis(t, geo, vis)
    if geo.shade_on:
        # nothing covered: a block fill of the background in each output that does not
        # already hold it from an earlier frame
        _fill_empty(t, geo, outp, outp.image8, scr.row[w])


@njit(**INTERNAL)
def _samples(geo, t):
    px0, py0, px1, py1 = tile_box(geo, t)
    return (px1 - px0) * (py1 - py0) * geo.offs.shape[0]


@njit(**INTERNAL)
def _cover(tab, t, w, geo, attrs, mats, scr, fverts, vis, prof, oit):
    """Steps 1 and 2 of a tile with bin entries - raster, the alpha test, the listing - into
    worker w's scratch (its listing's counts: scr.lists[w][SL_RES, :3])."""
    box = tile_box(geo, t)
    j0 = geo.bin_off[t]
    j1 = geo.bin_off[t + 1]
    c0 = cycles() if prof is not None else 0
    zt, et, have, so = scr.floats[w][SF_Z], scr.ints[w][SI_WIN], scr.have[w], scr.lanes[w]
    jr = j1 if oit is None else oit.split[t, 0]      # the opaque entries come first
    if fverts is None:
        invoke(tab, S_RASTER, (box, j0, jr, geo.bin_items, geo.edges, geo.bbox, geo.zplane,
                               geo.offs, None, zt, et, so))
    else:
        invoke(tab, S_RASTER_FLOAT, (box, j0, jr, geo.bin_items, geo.edges, geo.bbox,
                                     geo.zplane, geo.offs, fverts, zt, et, so))
    for j in range(j1 - j0):
        have[j] = False
    if oit is not None and oit.split[t, 1] > jr:
        invoke(tab, S_MASK, (tab, t, w, geo, attrs, mats, scr, oit))
    c0 = tick_phase(prof, w, PH_RASTER, c0)
    if vis is None:
        invoke(tab, S_LIST, (t, w, geo, scr, None))
    else:
        invoke(tab, S_LIST_VIS, (t, w, geo, scr, vis))
        vis.clean[t] = 1 if scr.lists[w][SL_RES, 0] == 0 else 0
    tick_phase(prof, w, PH_LIST, c0)


@njit(**INTERNAL)
def _write_out(tab, t, w, geo, attrs, mats, outp, image8, scr, prof, oit, counts):
    """Step 4 of a shaded tile: the blend pass when it has blend entries, then the resolve (and
    the 8-bit encode in the same pass, image8 given) into the frame's images."""
    box = tile_box(geo, t)
    S = geo.offs.shape[0]
    c0 = cycles() if prof is not None else 0
    rs, rc = scr.ints[w][SI_SLOT], scr.floats[w][SF_RGB:SF_RGB + 3]
    if oit is not None and oit.split[t, 1] < geo.bin_off[t + 1]:
        invoke(tab, S_BLEND, (tab, t, w, geo, attrs, mats, outp.bg, scr, oit, counts))
        rs, rc = oit.ps[w], oit.pc[w][:3]
    if image8 is None:
        invoke(tab, S_RESOLVE, (box, S, rs, rc, outp.bg, outp.color))
        outp.color_clean[t] = 0
    else:
        # resolve and encode in one pass over the tile (the linear image unless 8-bit only)
        invoke(tab, S_ENCODE, (box, S, rs, rc, outp.bg, outp.color, image8, outp.srgb,
                               outp.scale, outp.base8, outp.thr8, scr.row[w]))
        outp.image_clean[t] = 0
        if outp.color.shape[0] > 0:
            outp.color_clean[t] = 0
    tick_phase(prof, w, PH_RESOLVE, c0)


@njit(**INTERNAL)
def _clear_vis(t, geo, vis):
    # an empty bin: clear the tile's visibility samples (they are not all empty yet)
    px0, py0, px1, py1 = tile_box(geo, t)
    S = geo.offs.shape[0]
    for y in range(py0, py1):
        base = (y * geo.width + px0) * S
        for i in range(base, base + (px1 - px0) * S):
            vis.tri_id[i] = 0
            vis.zkey[i] = ZMAX
            vis.b0[i] = 0.0
            vis.b1[i] = 0.0
    vis.clean[t] = 1


@njit(**INTERNAL)
def _fill_empty(t, geo, outp, image8, tmp):
    """The background into an empty tile's pixels of the linear image (unless the frame asked
    only for 8-bit output) and of image8, where they do not hold it yet."""
    box = tile_box(geo, t)
    if outp.color.shape[0] > 0 and not outp.color_clean[t]:
        fill_tile(box, outp.bg, outp.color)
        outp.color_clean[t] = 1
    if image8 is not None and not outp.image_clean[t]:
        fill8_tile(box, outp.bg, image8, outp.srgb, outp.scale, outp.base8, outp.thr8, tmp)
        outp.image_clean[t] = 1


# render_tile's variants: member (fverts, vis, image8, prof, oit given) as bits 1, 2, 4, 8, 16
F_RENDER_TILE, RENDER_TILE = st.declare_family(
    "tiles.render_tile", render_tile,
    [(I64_1, I64, I64, GEOMETRY, ATTRIBUTES, MATERIALS, outputs_type(k & 4), SCR,
      F32_2 if k & 1 else NONE, VIS if k & 2 else NONE, I64_2 if k & 8 else NONE,
      OIT if k & 16 else NONE)
     for k in range(32)])


class Options(NamedTuple):
    """The tile loop's optional inputs, each None when the frame has none (compiled out)."""
    fverts: object           # (E, 6) float32 window coordinates: the float32 coverage variant
    vis: object              # visibility.VisBuffers to write
    prof: object             # (workers, phases) int64 phase ticks (the instrumented loop)
    oit: object              # the transparency input (rasterizer.tiles.oit)


@njit(_nrt=False, nogil=True, cache=True, error_model="numpy")
def tiles_worker(state, w, tab, order, geo, attrs, mats, outp, scr, opt):
    """The frame's tile loop as a worker of the pool (rasterizer.core.sched): the next tile of `order`
    from the shared counter (from the front or the back, sched.take_two_ended) until all are
    done. opt: the frame's Options."""
    if not enter(state):
        return False
    n = order.shape[0]
    fverts, vis, prof, oit = opt.fverts, opt.vis, opt.prof, opt.oit
    while True:
        it = take_two_ended(state, w, n)
        if it < 0:
            break
        invoke(tab, F_RENDER_TILE, (tab, order[it], w, geo, attrs, mats, outp, scr, fverts, vis,
                                    prof, oit))
    return True


# ---------------------------------------------------------------------------------------------
# Python side: per-worker scratch (kept between frames and renderers) and the call
# ---------------------------------------------------------------------------------------------
class Scratch:
    """Per-worker tile buffers, allocated once and reused by every frame of every renderer in
    the process (fresh arrays every frame would cost their page faults every frame)."""

    def __init__(self):
        self.key = None
        self.arrays = None
        self.bin_cap = 0

    def get(self, workers, tile, spp, nmat, bin_len):
        ts = tile * tile * spp
        key = (workers, ts, tile, nmat)
        if self.key != key:
            self.key = key
            self.bin_cap = 0
            pad = ts + LANES            # raster.depth_run may reach LANES - 1 past the tile
            self.arrays = [np.zeros((workers, 10, pad), F),       # zt, b0/b1/z, colours, sorted
                           np.zeros((workers, 3, pad), np.int32),  # winners, slots, order
                           np.zeros((workers, 3, ts), np.int64),  # list: sample index, triangle; counts
                           None, None,
                           np.zeros((workers, 5, MAX_SPP), np.int64),     # raster lane tables
                           np.zeros((workers, BLOCK_ROWS, TILE_BLOCK), F),
                           np.zeros((workers, BLOCK_IROWS, TILE_BLOCK), np.int64),
                           np.zeros((workers, nmat + 1), np.int64),
                           np.zeros((workers, tile * 3), F),
                           np.zeros((workers, 2, ts), np.int64)]   # sorted: sample index, triangle
        if bin_len > self.bin_cap or self.arrays[3] is None:
            self.bin_cap = max(bin_len, 2 * self.bin_cap, 64)
            self.arrays[3] = np.zeros((workers, self.bin_cap, 9))
            self.arrays[4] = np.zeros((workers, self.bin_cap), np.bool_)
        return TileScratch(*self.arrays)


SCRATCH = Scratch()




def tile_order(bin_off: np.ndarray, clean=()) -> np.ndarray:
    """The tiles in the order the workers take them: the image split at the tile (in row-major
    order) where the estimated cost (bin entries + 8 for the write-out of a non-empty tile)
    reaches half, the upper part's tiles dearest first at the front of the list and the lower
    part's at the back, dearest last. Workers take the list from both ends
    (sched.take_two_ended), each dearest first, so the last tiles handed out are the cheap ones
    and the workers finish together, and each writes mostly its own rows of the image (no
    cache line shared with the other's tiles, the same tiles every frame). The order decides
    only which worker renders a tile.
    clean: per-tile flags (int8, 1 = already holds what an empty tile writes) of every output
    the frame writes; a tile with an empty bin that is clean in all of them is left out.
    One kernel call (sched.order_tiles; the NumPy steps it replaces took ~0.09 ms a frame)."""
    from rasterizer.core.jit import call
    n = bin_off.shape[0] - 1
    ones = _ONES.get(n)
    if ones is None:
        ones = _ONES[n] = np.ones(n, np.int8)
    flags = list(clean) if clean else [np.zeros(n, np.int8)]
    flags += [ones] * (3 - len(flags))
    return call("tiles.tile_order", order_tiles, bin_off, *flags)


_ONES: dict = {}        # tiles -> all-ones flags (an output the frame does not write)


def stages_for(mat_i, tex_i, vis, image8, fverts, prof, shading=True, light_table=False,
               oit=None):
    """The stage slots a frame can call: the tile function and raster and listing (their
    variants), and with shading the resolve, the encode (image8) and exactly the stages the
    materials in mat_i use. light_table: the scene's Blinn-Phong goes through rasterizer.tiles.lighting
    (directional, spot or shadowed lights; its stages: lighting.stages_for), not the seed's
    point-light kernel."""
    out = {S_RASTER if fverts is None else S_RASTER_FLOAT, S_LIST if vis is None else S_LIST_VIS,
           RENDER_TILE[(fverts is not None) + 2 * (vis is not None) + 4 * (image8 is not None)
                       + 8 * (prof is not None) + 16 * (oit is not None)]}
    if not shading:
        return sorted(out)
    out.add(SHADE_MATERIAL[prof is not None])
    out.add(S_RESOLVE if image8 is None else S_ENCODE)
    if oit is not None:
        out |= oit_stages(mat_i, tex_i, oit)
    for row in mat_i:
        code = row[MI_SHADER]
        if code == SHADER_REFERENCE:
            continue
        if row[MI_ATTRS]:
            out.add(S_INTERPOLATE)
        if code == SHADER_NORMAL:
            out.add(S_NORMAL)
        elif code == SHADER_DEPTH:
            out.add(S_DEPTH)
        elif code == SHADER_BLINN_PHONG and not light_table:
            out.add(S_BLINN_PHONG if row[MI_SPECULAR] else S_BLINN_PHONG_DIFFUSE)
        textures = [row[MI_NMAP_TEX], row[MI_BUMP_TEX]]
        if code in (SHADER_COLOR, SHADER_BLINN_PHONG, SHADER_PBR):
            textures += [row[MI_KD_TEX], row[MI_ALPHA_TEX]]
        if code == SHADER_PBR:
            textures += [row[MI_MR_TEX], row[MI_AO_TEX], row[MI_EM_TEX]]
        for ti in textures:
            if ti >= 0:
                out.add(S_SAMPLE_ANISO if tex_i[ti, TI_FILTER] == FILTER_ANISOTROPIC
                        else S_SAMPLE_U8 if tex_i[ti, TI_LUT] >= 0 else S_SAMPLE)
        if row[MI_NMAP_TEX] >= 0:
            out.add(S_NMAP_OBJECT if row[MI_NMAP_OBJECT] else S_NMAP)
        if row[MI_BUMP_TEX] >= 0:
            scaled, moves = row[MI_BUMP_SCALED], row[MI_BUMP_MOVES]
            out.add(S_BUMP_SCALED_MOVES if scaled and moves else S_BUMP_SCALED if scaled
                    else S_BUMP_MOVES if moves else S_BUMP)
    return sorted(out)


def oit_stages(mat_i, tex_i, oit) -> set:
    """The transparency stages a frame with mask or blend materials calls (rasterizer.oit): the
    alpha test (with the interpolation and sampler its alpha textures need), the blend pass (and
    the shading member it calls, never profiled)."""
    out = set()
    for row in mat_i:
        if row[MI_ALPHA_MODE] == ALPHA_MASK:
            out.add(S_MASK)
            if row[MI_ALPHA_TEX] >= 0:
                out.add(S_INTERPOLATE)
                out.add(S_SAMPLE_U8 if tex_i[row[MI_ALPHA_TEX], TI_LUT] >= 0 else S_SAMPLE)
        elif row[MI_ALPHA_MODE] == ALPHA_BLEND:
            out.add(S_BLEND)
            out.add(SHADE_MATERIAL[0])
    return out
