"""Shadow maps: each shadowed light's depth maps, rendered depth-only by the tile rasterizer and
kept between frames.

Per light with a `shadow:` mapping (rasterizer.scene.lights.Shadow):
  point        a cube of six perspective maps at the light (face 2*axis + (component < 0),
               lighting.cube_face), each a little wider than 90° so that the filter's taps of a
               point on one face never leave it;
  directional  one orthographic map looking along the light, fitted to the scene's bounds
               (a square around the bounding box's projection, near/far around its depth range);
  spot         one perspective map of the outer cone (again a little wider for the taps).
The maps' front ends (vertex, clip + setup, binning) run in one pass of the worker pool
(rasterizer.front.maps: the workers take whole maps); then one depth-only tile loop
(depth_worker) takes the tiles of all the maps (a cube's six faces and the other lights' maps
together) from one shared counter: per tile the rasterizer's own coverage and depth keys
(raster.raster_depth, without the winners), then linear depth (view distance along the map's axis,
float32; empty texels hold float32 max) straight into the map - no sample list, interpolation or
shading compiled for it. A map rendered again skips the tiles whose bin is empty and that hold
float32 max already (per-tile clean flags, map_order): most of a cube's texels see nothing, and
a moving light rewrites only what had or has geometry.

Receivers: maps rendered for new lights or geometry cover only the tiles that the visible
surface points of the frame's view can sample (rasterizer.frame.receivers: per object, the
polytope view volume ∩ object box ∩ map volume projected into the map, grown by the filter's
reach; conservative, so the image is the one whole maps give). A later view that needs a tile
not rendered yet completes the maps (once per key); depth_image completes them too.

Reuse: the maps depend only on the lights and the geometry. A renderer's geometry is fixed (the
prepared scene), so the maps are rendered again only when a light's numbers change
(lighting.light_key): turntables and camera paths render them once. stats["shadow_maps_rendered"]
counts the maps a frame rendered tiles of, stats["shadow_tiles_rendered"] those tiles,
timings["shadow_maps"] their time.

Touches: the prepared positions and faces (read), the pipeline's front end and the raster stage,
and its own buffers: the maps (flat float32), per-worker tile scratch, clip coordinates (the
front end's work arrays are the process-wide ones of pipeline.VisibilityBuffers).
"""
from rasterizer.core import env as _env  # noqa: F401

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from rasterizer.core import transforms, stages
from rasterizer.frame import pipeline
from rasterizer.front import maps as maps_front
from rasterizer.front.setup import Clipped
from rasterizer.core.jit import call_parallel, clock
from rasterizer.core.limits import (SHADOW_MARGIN, SM_COLUMNS,
                                    SM_DEPTH, SM_OFFSET, SM_RES, SM_TEXEL_A, SM_TEXEL_B,
                                    SUBPIXEL, SUBPIXEL_F, TILE_SIZES)
from rasterizer.prepare import area_lights
from rasterizer.tiles.lighting import light_key, light_table
from rasterizer.prepare.pack import LightTables
from rasterizer.tiles.raster import ZMAX, raster_depth
from rasterizer.core.sched import NEXT, enter, fetch_add
from rasterizer.tiles.loop import S_RASTER, Scratch
from rasterizer.tiles.oit import S_MASK, Transparency
from rasterizer.tiles.shade_step import SF_Z, SI_WIN

F32 = np.float32
FLT_MAX = np.float32(np.finfo(np.float32).max)
IOTA = np.arange(max(TILE_SIZES), dtype=np.float64)     # a map tile row's texel offsets
NEAR_SHARE = 1e-5          # perspective maps: near = far * this (depth keys are -1/w: their
                           # float32 precision is relative, so a small near costs nothing)
# cube faces: (axis direction, up); the order is lighting.cube_face's
CUBE_FACES = (((1, 0, 0), (0, 1, 0)), ((-1, 0, 0), (0, 1, 0)), ((0, 1, 0), (0, 0, 1)),
              ((0, -1, 0), (0, 0, 1)), ((0, 0, 1), (0, 1, 0)), ((0, 0, -1), (0, 1, 0)))


class MapBins(NamedTuple):
    """The bins of one depth-only pass over several maps, concatenated (tile g of the pass:
    entries bin_items[bin_off[g]:bin_off[g+1]], entry ids global)."""
    tmap: np.ndarray       # (tiles,) int64: the pass's map of each tile
    mp: np.ndarray         # (maps, 7) float64 per map: res, tiles_x, ortho, (far - near)/2,
                           # (far + near)/2, offset of its texels, its first tile
    bin_off: np.ndarray    # (tiles + 1,) int64
    bin_items: np.ndarray  # int32
    edges: np.ndarray      # (E, 9) int64
    bbox: np.ndarray       # (E, 4) int32
    zplane: np.ndarray     # (E, 5) float64
    offs: np.ndarray       # (1, 2) int64 the sample offset
    tile: int


class MaskedCasters(NamedTuple):
    """What the maps' alpha test reads for a scene with mask or blend materials (one map per
    pass): the map's geometry with its bins split by caster class, the frame's attributes and
    material tables, and the transparency input's split (transparency.split_bins: blend entries
    that cast no shadow come last and are left out), fi and ff (the rest empty: no blend)."""
    geo: object            # rasterizer.front.binning.Geometry
    attrs: object          # rasterizer.prepare.prepared.Attributes
    mats: object           # rasterizer.prepare.pack.Materials
    oit: Transparency


@njit(_nrt=False, nogil=True, cache=True, error_model="numpy")
def depth_worker(state, w, tab, order, maps, scr, out, clean, casters):
    """The depth-only tile loop over the tiles of several maps at once (a worker of
    rasterizer.core.sched's pool, tiles from the shared counter, so both threads stay busy to
    the last tile whichever map it belongs to): tile g of the pass (order[i], dearest first)
    belongs to map tmap[g], whose row of mp is (res, tiles_x, ortho, (far - near)/2,
    (far + near)/2, offset of its texels in out, its first tile). bin_off/bin_items/edges/bbox/
    zplane: the maps' bins concatenated (tile g's entries bin_items[bin_off[g]:bin_off[g+1]],
    entry ids global). Per tile the rasterizer's coverage and depth keys (raster.raster_depth;
    with casters raster_tile through the address table, whose winners the alpha test reads),
    then each texel's nearest depth key as linear depth - view
    distance along the map's axis: -1/zkey for a perspective map (zkey = -1/w; float32
    division, which equals float64 division rounded to float32: 53 >= 2*24 + 2 bits), zkey a + b
    for an orthographic one (zkey = NDC z) - into the map's texels; float32 max where nothing
    was drawn. No sample list, interpolation or shading. Every tile writes only its own texels,
    so the maps are the same for any thread count and tile order. clean[g]: 1 when tile g holds
    float32 max everywhere (left alone while its bin stays empty; see map_order), set and
    cleared here. maps: the pass's MapBins; scr: the tile loop's scratch (loop.Scratch).
    casters: None, or a MaskedCasters: the mask entries alpha-tested after the opaque ones
    (oit.mask_tile), so masked casters cut holes in the map."""
    if not enter(state):
        return False
    zw, ew, so = scr.floats[w][SF_Z], scr.ints[w][SI_WIN], scr.lanes[w]
    tmap, mp, bin_off, tile = maps.tmap, maps.mp, maps.bin_off, maps.tile
    n = order.shape[0]
    while True:
        it = fetch_add(state, NEXT, 1)
        if it >= n:
            break
        g = order[it]
        i = tmap[g]
        res = np.int64(mp[i, 0])
        tiles_x = np.int64(mp[i, 1])
        ortho = mp[i, 2] != 0.0
        a = mp[i, 3]
        b = mp[i, 4]
        base = np.int64(mp[i, 5])
        t = g - np.int64(mp[i, 6])
        px0 = (t % tiles_x) * tile
        py0 = (t // tiles_x) * tile
        px1 = min(px0 + tile, res)
        py1 = min(py0 + tile, res)
        j0, j1 = bin_off[g], bin_off[g + 1]
        if j1 == j0 + 1 and casters is None and full_tile(px0, py0, px1, py1,
                                                          maps.bin_items[j0], maps, ortho, a,
                                                          b, base, res, out):
            clean[g] = 0
        elif j1 > j0:
            if casters is None:
                raster_depth(px0, py0, px1, py1, j0, j1, maps.bin_items, maps.edges, maps.bbox,
                             maps.zplane, maps.offs, zw)
            else:
                jr = casters.oit.split[t, 0]
                stages.invoke(tab, S_RASTER, ((px0, py0, px1, py1), j0, jr, maps.bin_items,
                                              maps.edges, maps.bbox, maps.zplane, maps.offs,
                                              None, zw, ew, so))
                if casters.oit.split[t, 1] > jr:
                    hv = scr.have[w]
                    for j in range(j1 - j0):
                        hv[j] = False
                    stages.invoke(tab, S_MASK, (tab, t, w, casters.geo, casters.attrs,
                                                casters.mats, scr, casters.oit))
            clean[g] = 0
            linear_rows(zw, out, base, res, px0, py0, px1, py1, ortho, a, b)
        else:
            clean[g] = 1
            for y in range(py0, py1):
                row = base + y * res
                for x in range(px0, px1):
                    out[row + x] = FLT_MAX
    return True


@njit(_nrt=False, nogil=True, cache=True, error_model="numpy")
def full_tile(px0, py0, px1, py1, e, maps, ortho, a, b, base, res, out):
    """A tile inside entry e everywhere (all three int64 edge values >= 0 at its four corner
    samples: they are linear, so at every sample): its linear depths straight into the map, no
    edge tests or tile buffers, and True; False (nothing written) otherwise. Each texel's depth
    key is raster_tile's (depth_run: float32((k0 + dzdx dx) + dzdy dy), the same IEEE
    operations in the same order, no contraction here either), so the map's bits are too.
    maps: the pass's MapBins."""
    edges, bbox, zplane, offs = maps.edges, maps.bbox, maps.zplane, maps.offs
    if not (bbox[e, 0] <= px0 and bbox[e, 1] <= py0 and bbox[e, 2] >= px1 - 1
            and bbox[e, 3] >= py1 - 1):
        return False
    ox = offs[0, 0]
    oy = offs[0, 1]
    for k in range(3):
        A = edges[e, 3 * k]
        B = edges[e, 3 * k + 1]
        C = edges[e, 3 * k + 2]
        for cy in (py0, py1 - 1):
            for cx in (px0, px1 - 1):
                if A * (cx * SUBPIXEL + ox) + B * (cy * SUBPIXEL + oy) + C < 0:
                    return False
    k0 = zplane[e, 0]
    dzdx = zplane[e, 1]
    dzdy = zplane[e, 2]
    X0 = np.int64(zplane[e, 3])
    Y0 = np.int64(zplane[e, 4])
    # texel i's dx = (dx0 + i*SUBPIXEL) / SUBPIXEL_F is dx0 / SUBPIXEL_F + i exactly (|dx0| <
    # 2^30: both exact), as raster._lane_dx: the lanes add IOTA, with no int -> float
    # conversion (AVX2 has no vector int64 -> float64 one), so the row loops vectorize
    dx0 = px0 * SUBPIXEL + ox - X0
    if max(abs(dx0), abs(dx0 + (px1 - px0) * SUBPIXEL)) >= 1 << 30:
        return False
    d0 = np.float64(dx0) / SUBPIXEL_F
    n = px1 - px0
    io = IOTA
    for y in range(py0, py1):
        zy = dzdy * (np.float64(y * SUBPIXEL + oy - Y0) / SUBPIXEL_F)
        row = out[base + y * res + px0:base + y * res + px1]
        if ortho:
            for i in range(n):
                z = np.float32((k0 + dzdx * (d0 + io[i])) + zy)
                d = np.float32(min(a * np.float64(z) + b, 3.0e38))
                row[i] = d if z < ZMAX else FLT_MAX             # depth_run's strict test
        else:
            for i in range(n):
                z = np.float32((k0 + dzdx * (d0 + io[i])) + zy)
                d = min(np.float32(-1.0) / z, np.float32(3.0e38))
                row[i] = d if z < ZMAX else FLT_MAX
    return True


@njit(_nrt=False, nogil=True, cache=True, error_model="numpy")
def linear_rows(zw, out, base, res, px0, py0, px1, py1, ortho, a, b):
    """A rasterized tile's depth keys (zw, tile-local rows) as linear depth into its texels of
    the map (out from base, res texels a row): -1/z (perspective) or z a + b (orthographic),
    float32 max where nothing was drawn (ZMAX). Row slices, so the loops vectorize."""
    tw = px1 - px0
    for y in range(py0, py1):
        src = zw[(y - py0) * tw:(y - py0 + 1) * tw]
        dst = out[base + y * res + px0:base + y * res + px1]
        if ortho:
            for x in range(tw):
                z = src[x]
                d = a * np.float64(z) + b
                dst[x] = FLT_MAX if z == ZMAX else np.float32(min(d, 3.0e38))
        else:
            for x in range(tw):
                z = src[x]
                d = min(np.float32(-1.0) / z, np.float32(3.0e38))
                dst[x] = FLT_MAX if z == ZMAX else d


def map_order(bin_off, clean, want=None) -> np.ndarray:
    """The pass's tiles in the order the depth loop takes them: dearest (most bin entries)
    first, without the tiles whose bin is empty and that hold float32 max already (clean): a
    map rendered again writes only the tiles with geometry now or at its last render. want:
    None (every tile) or a bool per tile (the tiles to bring up to date)."""
    work = np.diff(bin_off)
    order = np.argsort(-work, kind="stable")
    keep = (work > 0) | (clean == 0)
    if want is not None:
        keep &= want
    return order[keep[order]].astype(np.int64)


def _ortho(l, r, b, t, n, f):
    m = np.eye(4)
    m[0, 0], m[0, 3] = 2.0 / (r - l), -(r + l) / (r - l)
    m[1, 1], m[1, 3] = 2.0 / (t - b), -(t + b) / (t - b)
    m[2, 2], m[2, 3] = -2.0 / (f - n), -(f + n) / (f - n)
    return m


def _up_for(d):
    """A world axis far from direction d (for a view basis)."""
    return np.eye(3)[int(np.argmin(np.abs(d)))]


class MapSpec:
    """One map: view-projection, how its keys become depth, texel size, resolution."""

    def __init__(self, view, proj, ortho, near, far, res, texel_a, texel_b):
        self.view, self.proj, self.ortho = view, proj, ortho
        self.near, self.far, self.res = near, far, res
        self.vp = proj @ view
        self.texel_a, self.texel_b = texel_a, texel_b

    def row(self, offset) -> np.ndarray:
        r = np.zeros(SM_COLUMNS)
        r[:16] = self.vp.reshape(-1)
        r[SM_DEPTH:SM_DEPTH + 4] = -self.view[2]          # depth = -z_view
        r[SM_TEXEL_A], r[SM_TEXEL_B] = self.texel_a, self.texel_b
        r[SM_RES], r[SM_OFFSET] = self.res, offset
        return r


def map_specs(light, lo, hi) -> list:
    """The MapSpecs of one shadowed light for scene bounds lo, hi (world AABB corners), by its
    type's shadow_map kind (rasterizer.scene.lights): "ortho" along its direction, fitted to the
    bounds; "perspective" from its position along its direction, outer_angle the half-angle;
    "cube" six faces around its position."""
    s = light.shadow
    res = int(s.resolution)
    reach = s.pcf // 2 + 2                 # taps beyond the cone/face edge, in texels
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                        for z in (lo[2], hi[2])], np.float64)
    size = float(np.linalg.norm(hi - lo))
    pad = SHADOW_MARGIN * size + 1e-6 * (1.0 + float(np.abs(corners).max()))
    kind = light.shadow_map[0]
    if kind == "ortho":
        d = np.asarray(light.direction, np.float64)
        d = d / np.linalg.norm(d)
        c = 0.5 * (lo + hi)
        eye = c - d * (size + 1.0)
        view = transforms.look_at(eye, c, _up_for(d))
        vc = corners @ view[:3, :3].T + view[:3, 3]
        x0, y0 = vc[:, 0].min(), vc[:, 1].min()
        side = max(vc[:, 0].max() - x0, vc[:, 1].max() - y0) + 2 * pad
        side *= 1.0 + 2.0 * reach / res     # the taps of the outermost texels stay inside
        cx = 0.5 * (vc[:, 0].max() + x0)
        cy = 0.5 * (vc[:, 1].max() + y0)
        near, far = -vc[:, 2].max() - pad, -vc[:, 2].min() + pad
        proj = _ortho(cx - side / 2, cx + side / 2, cy - side / 2, cy + side / 2, near, far)
        return [MapSpec(view, proj, True, near, far, res, side / res, 0.0)]
    if kind == "grid":                      # an area light's soft shadow: perspective maps
        return [_perspective(eye, a, u, t, corners, pad, res)
                for eye, a, u, t in area_lights.map_views(light, lo, hi, reach)]
    p = np.asarray(light.position, np.float64)
    far = float(np.linalg.norm(corners - p, axis=1).max()) * (1.0 + SHADOW_MARGIN) + pad
    near = far * NEAR_SHARE
    if kind == "perspective":
        axis = np.asarray(light.direction, np.float64)
        axis = axis / np.linalg.norm(axis)
        tan_half = math.tan(math.radians(light.outer_angle)) * (1.0 + 2.0 * reach / res)
        views = [(axis, _up_for(axis))]
    else:
        tan_half = 1.0 + 2.0 * reach / res
        views = [(np.array(a, np.float64), np.array(u, np.float64)) for a, u in CUBE_FACES]
    fov = 2.0 * math.degrees(math.atan(tan_half))
    proj = transforms.perspective(fov, 1.0, near, far)
    return [MapSpec(transforms.look_at(p, p + a, u), proj, False, near, far, res, 0.0,
                    2.0 * tan_half / res) for a, u in views]


def _perspective(p, axis, up, tan_half, corners, pad, res):
    """A perspective MapSpec at p looking along axis, reaching every corner."""
    far = float(np.linalg.norm(corners - p, axis=1).max()) * (1.0 + SHADOW_MARGIN) + pad
    near = far * NEAR_SHARE
    proj = transforms.perspective(2.0 * math.degrees(math.atan(tan_half)), 1.0, near, far)
    return MapSpec(transforms.look_at(p, p + axis, up), proj, False, near, far, res, 0.0,
                   2.0 * tan_half / res)


class ShadowMaps:
    """The shadow maps of one renderer's scene, kept between frames (see the module docstring).
    update() -> (light table, maps, map table) for the tile loop."""

    def __init__(self, prepared):
        self.prepared = prepared
        self.version = None
        self.key = None
        self.out = None
        self.specs = []
        self.first = []
        self._maps = None
        self._bufs = {}                # the map passes' work arrays (front.maps.front_pass)
        self._scratch = Scratch()      # the tile loop's per-worker buffers, this one's own
        self._clean = None             # per map: 1 per tile that holds float32 max (map_order)
        self._valid = None             # per map: 1 per tile rendered for the current key
        self._view = None              # the camera the partial maps were last checked for
        self._boxes = []
        self._last = None
        self.rendered_total = 0
        self.alpha = None
        self.map_stats = []            # the front end's stats of each map last rendered

    def update(self, lights, tile, workers, stats, timings, geometry=None, version=0, alpha=None,
               view=None):
        """geometry: the prepared scene as the frame places it (objects moved by
        Renderer.render(transforms=)); version: its Renderer.geometry_version - the maps are
        rendered again when it or a light changed. alpha: None, or for a scene with mask or
        blend materials (per-triangle caster class: 0 opaque, 1 mask, 2 casts nothing; the
        renderer's attribute tuple; its material tables; their stage slots). view: the frame's
        view-projection (float64 4x4), or None: maps rendered for a new key cover only the
        tiles the receivers in this view can sample (rasterizer.frame.receivers); a later
        camera that needs a tile not rendered yet completes the maps (once per key)."""
        self.alpha = alpha
        if geometry is not None:
            self.prepared = geometry
        if version != self.version:
            p = self.prepared.positions.astype(np.float64)
            self.lo = p.min(axis=0) if len(p) else np.zeros(3)
            self.hi = p.max(axis=0) if len(p) else np.zeros(3)
            self._boxes = None
            self.version, self.key = version, None
        key = light_key(lights)
        self._last = (lights, tile, workers)
        t0 = clock()
        fresh = key != self.key
        if fresh:
            self._layout(lights, tile)
            self.key = key
            self._view = None
        elif all(v.all() for v in self._valid):
            stats["shadow_maps_rendered"] = 0
            return self.out
        want = None
        if view is not None:
            same = self._view is not None and np.array_equal(self._view, view)
            if not fresh and same:
                stats["shadow_maps_rendered"] = 0
                return self.out
            want = self._wanted(view, tile)
            self._view = np.array(view, np.float64)
            if not fresh and not any((w & ~v.astype(bool)).any()
                                     for w, v in zip(want, self._valid)):
                stats["shadow_maps_rendered"] = 0          # every tile this view reads is there
                return self.out
            if not fresh:
                want = None                                # complete the maps, once per key
        rendered = self._render_tiles(want, tile, workers)
        self.rendered_total += rendered
        stats["shadow_maps_rendered"] = rendered
        stats["shadow_tiles_rendered"] = self.tiles_rendered
        timings["shadow_maps"] = clock() - t0
        return self.out

    def _layout(self, lights, tile):
        """The maps of a new key: specs, buffer, map table; every tile not valid."""
        specs, first, self.reaches = [], [], []
        for l in lights.all():
            first.append(len(specs) if l.shadow is not None else -1)
            if l.shadow is not None:
                s = map_specs(l, self.lo, self.hi)
                specs += s
                self.reaches += [int(l.shadow.pcf) // 2 + 2] * len(s)   # as map_specs' reach
        sizes = [s.res * s.res for s in specs]
        offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
        total = int(offsets[-1])
        if self._maps is None or self._maps.shape[0] != total:
            self._maps = np.empty(total, F32)
            self._clean = None
        layout = [(int(o), s.res, tile) for s, o in zip(specs, offsets)]
        if self._clean is None or self._clean[0] != layout:
            # fresh maps (np.empty) and another tiling start unknown (0)
            self._clean = (layout, [np.zeros((-(-s.res // tile)) ** 2, np.int8) for s in specs])
        self._valid = [np.zeros((-(-s.res // tile)) ** 2, np.int8) for s in specs]
        self.offsets = offsets
        info = np.ascontiguousarray([s.row(int(o)) for s, o in zip(specs, offsets)],
                                    dtype=np.float64).reshape(-1, SM_COLUMNS)
        self.specs, self.first = specs, first
        self.out = LightTables(light_table(lights, first), self._maps, info)
        self.map_stats = [None] * len(specs)

    def _wanted(self, view, tile):
        from rasterizer.frame.receivers import object_boxes, wanted_tiles
        if self._boxes is None:
            self._boxes = object_boxes(self.prepared.positions, self.prepared.objects)
        return wanted_tiles(view, self._boxes, self.specs, self.reaches, tile)

    def invalidate(self):
        """Render the maps again at the next frame (as if a light had moved): for timing."""
        self.key = None

    def _render_tiles(self, want, tile, workers) -> int:
        """Bring the tiles in want (per map a bool per tile; None: all) that are not valid up
        to date: the front end of each map with such tiles, then one depth-only tile loop over
        all of them (per map with mask or blend materials). -> the number of maps touched."""
        todo = []
        for i, v in enumerate(self._valid):
            w = v == 0 if want is None else want[i] & (v == 0)
            if w.any():
                todo.append((i, w))
        self.tiles_rendered = 0
        groups = [todo] if self.alpha is None else [[t] for t in todo]
        for g in groups:
            if g:
                self._pass(g, tile, workers)
        for i, w in todo:
            self._valid[i][w] = 1
        return len(todo)

    def _pass(self, todo, tile, workers):
        """One depth-only pass over the wanted tiles of the maps in todo ((map, want) pairs):
        their front ends in one pass (_front), then depth_worker."""
        import numba
        nw = numba.config.NUMBA_NUM_THREADS
        fr, ent, bin_off, items, t0 = self._front(todo, tile, workers)
        m = len(todo)
        mp = np.zeros((m, 7))
        for k, (i, _) in enumerate(todo):
            spec = self.specs[i]
            a, b = 0.5 * (spec.far - spec.near), 0.5 * (spec.far + spec.near)
            mp[k] = (spec.res, fr.mi[k, maps_front.MI_TILES_X], 1.0 if spec.ortho else 0.0,
                     a, b, float(self.offsets[i]), t0[k])
        casters, slots = None, [S_RASTER]
        if self.alpha is not None:                  # one map per pass
            items, casters, slots = self._alpha_input(fr, ent, bin_off, items, tile, nw)
        cap = int(np.diff(bin_off).max()) if bin_off.shape[0] > 1 else 0
        scr = self._scratch.get(nw, tile, 1, 1, cap)
        clean = np.concatenate([self._clean[1][i] for i, _ in todo])
        order = map_order(bin_off, clean, np.concatenate([w for _, w in todo]))
        self.tiles_rendered += int(order.shape[0])
        tx = fr.mi[:, maps_front.MI_TILES_X]
        tab = stages.table_for(slots)
        maps = MapBins(np.repeat(np.arange(m, dtype=np.int64), tx * tx), mp, bin_off, items,
                       ent.edges, ent.bbox, ent.zplane, fr.offs, tile)
        call_parallel("shadows.depth_worker", depth_worker, workers, tab, order, maps, scr,
                      self._maps, clean, casters)
        for k, (i, _) in enumerate(todo):
            self._clean[1][i][:] = clean[t0[k]:t0[k + 1]]

    def _front(self, todo, tile, workers):
        """The front ends of the maps in todo in one pass (rasterizer.front.maps.front_pass);
        map k's front-end stats to map_stats."""
        specs = [self.specs[i] for i, _ in todo]
        out = maps_front.front_pass(self.prepared.positions, self.prepared.faces,
                                    [(s.vp, s.res, s.ortho) for s in specs], tile, workers,
                                    self._bufs)
        fr, ent, bin_off, items, t0 = out
        tx = fr.mi[:, maps_front.MI_TILES_X]
        for k, (i, _) in enumerate(todo):
            st = self.map_stats[i] = {}
            pipeline._front_stats(st, self.prepared.faces.shape[0], fr.mo[k, 1:4],
                                  int(fr.mo[k, maps_front.MO_ENTRIES]), fr.est[k],
                                  int(bin_off[t0[k + 1]] - bin_off[t0[k]]),
                                  (tile, int(tx[k]), int(tx[k])))
        return out

    def complete(self):
        """Render every tile not rendered yet (maps read as a whole; a camera path that will
        visit the whole scene)."""
        if self._valid is not None and not all(v.all() for v in self._valid):
            lights, tile, workers = self._last
            self._render_tiles(None, tile, workers)

    def _alpha_input(self, fr, ent, bin_off, items, tile, nw):
        """The (one) map's bins split by caster class and the alpha test's inputs (depth_worker's
        casters), with the stage slots its table needs."""
        from rasterizer.tiles.composite import FF_ROWS, FI_ROWS
        from rasterizer.core.limits import TILE_BLOCK
        from rasterizer.frame.transparency import split_bins
        tri_class, attrs, mats, slots = self.alpha
        items, split = split_bins(bin_off, items, ent.orig, tri_class)
        sc = getattr(self, "_mask_scratch", None)
        if sc is None or sc[0].shape[0] != nw:
            sc = self._mask_scratch = (np.zeros((nw, FI_ROWS, TILE_BLOCK), np.int64),
                                       np.zeros((nw, FF_ROWS, TILE_BLOCK), F32))
        oit = Transparency(split, _NO_METHOD, sc[0], sc[1], _NO_CNT, _NO_ACC, _NO_WZ, _NO_PC,
                           _NO_PS, _NO_ALPHA)
        res = int(fr.mi[0, maps_front.MI_RES])
        tx = int(fr.mi[0, maps_front.MI_TILES_X])
        bins = pipeline.Bins(bin_off, items, ent.orig, ent.edges, ent.bbox, ent.zplane, None,
                             fr.offs, tile, tx, tx, Clipped(fr.status[0], fr.slot[0], fr.tri64))
        geo = pipeline.geometry(bins, fr.clip[0], self.prepared.faces, res, res, False, False)
        return items, MaskedCasters(geo, attrs, mats, oit), [S_RASTER] + list(slots)

    def depth_image(self, i) -> np.ndarray:
        """Map i as a (res, res) float32 image of linear depth (row 0 at the top), every tile
        rendered (the ones no receiver in view needed too)."""
        self.complete()
        s = self.specs[i]
        o = int(self.out.map_table[i, SM_OFFSET])
        return self._maps[o:o + s.res * s.res].reshape(s.res, s.res)


# the transparency input's parts the maps' alpha test does not read
_NO_METHOD = np.zeros(3, np.int64)
_NO_CNT = np.zeros((0, 0), np.int64)
_NO_ACC = np.zeros((0, 0, 9), np.float64)
_NO_WZ = np.zeros((0, 0), np.float64)
_NO_PC = np.zeros((0, 4, 0), F32)
_NO_PS = np.zeros((0, 0), np.int32)
_NO_ALPHA = np.zeros((0, 0), F32)
