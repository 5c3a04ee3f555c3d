"""Shadow maps: each shadowed light's depth maps, rendered depth-only by the tile rasterizer and
kept between frames.

Per light with a `shadow:` mapping (rasterizer.scene.lights.Shadow):
  point        a cube of six perspective maps at the light (face 2*axis + (component < 0),
               lighting.cube_face), each a little wider than 90° so that the filter's taps of a
               point on one face never leave it;
  directional  one orthographic map looking along the light, fitted to the scene's bounds
               (a square around the bounding box's projection, near/far around its depth range);
  spot         one perspective map of the outer cone (again a little wider for the taps).
A map is the ordinary pipeline's front end (vertex, clip + setup, binning) and a depth-only tile
loop (depth_worker): per tile the rasterizer's own coverage and depth stage (raster.raster_tile),
then linear depth (view distance along the map's axis, float32; empty texels hold float32 max)
straight into the map - no sample list, interpolation or shading compiled for it. A map rendered
again skips the tiles whose bin is empty and that hold float32 max already (per-tile clean
flags, map_order): most of a cube's texels see nothing, and a moving light rewrites only what
had or has geometry.

Reuse: the maps depend only on the lights and the geometry. A renderer's geometry is fixed (the
prepared scene), so the maps are rendered again only when a light's numbers change
(lighting.light_key): turntables and camera paths render them once. stats["shadow_maps_rendered"]
counts the maps a frame rendered, timings["shadow_maps"] their time.

Touches: the prepared positions and faces (read), the pipeline's front end and the raster stage,
and its own buffers: the maps (flat float32), per-worker tile scratch, clip coordinates (the
front end's work arrays are the process-wide ones of pipeline.VisibilityBuffers).
"""
from rasterizer.core import env as _env  # noqa: F401

import math

import numpy as np
from numba import njit

from rasterizer.core import transforms, stages
from rasterizer.frame import pipeline
from rasterizer.core.jit import call_parallel, clock
from rasterizer.core.limits import (SHADOW_MARGIN, SM_COLUMNS, SM_DEPTH, SM_OFFSET, SM_RES,
                                    SM_TEXEL_A, SM_TEXEL_B)
from rasterizer.prepare import area_lights
from rasterizer.tiles.lighting import light_key, light_table
from rasterizer.prepare.pack import LightTables
from rasterizer.tiles.raster import ZMAX
from rasterizer.core.sched import NEXT, enter, fetch_add
from rasterizer.tiles.loop import S_RASTER
from rasterizer.tiles.oit import S_MASK

F32 = np.float32
FLT_MAX = np.float32(np.finfo(np.float32).max)
NEAR_SHARE = 1e-5          # perspective maps: near = far * this (depth keys are -1/w: their
                           # float32 precision is relative, so a small near costs nothing)
# cube faces: (axis direction, up); the order is lighting.cube_face's
CUBE_FACES = (((1, 0, 0), (0, 1, 0)), ((-1, 0, 0), (0, 1, 0)), ((0, 1, 0), (0, 0, 1)),
              ((0, -1, 0), (0, 0, 1)), ((0, 0, 1), (0, 1, 0)), ((0, 0, -1), (0, 1, 0)))


@njit(_nrt=False, nogil=True, cache=True, error_model="numpy")
def depth_worker(state, w, tab, order, bin_off, bin_items, edges, bbox, zplane, offs, width,
                 height, tile, tiles_x, ortho, near, far, zt, et, so, out, clean, mk):
    """The depth-only tile loop (a worker of rasterizer.core.sched's pool, tiles from the shared
    counter): per tile the rasterizer's coverage and depth stage (raster.raster_tile, through the
    address table), then each pixel's nearest depth key as linear depth - view distance along
    the map's axis: -1/zkey for a perspective map (zkey = -1/w), (zkey (far - near) + far +
    near) / 2 for an orthographic one (zkey = NDC z) - into out[y * width + x]; float32 max
    where nothing was drawn. No sample list, interpolation or shading. Every tile writes only
    its own texels, so the map is the same for any thread count and tile order. clean[t]: 1
    when tile t holds float32 max everywhere (left alone while its bin stays empty; see
    map_order), set and cleared here.
    mk: None, or for a scene with mask or blend materials (split, geo, attrs, mats, pl, have, fi,
    ff, B, BI): each tile's bin split as in the frame (rasterizer.frame.transparency.split_bins;
    blend entries that cast no shadow come last and are left out), the mask entries
    alpha-tested after the opaque ones (oit.mask_tile), so masked casters cut holes in the map."""
    if not enter(state):
        return False
    a = 0.5 * (far - near)
    b = 0.5 * (far + near)
    zw, ew = zt[w], et[w]
    n = order.shape[0]
    while True:
        it = fetch_add(state, NEXT, 1)
        if it >= n:
            break
        t = order[it]
        px0 = (t % tiles_x) * tile
        py0 = (t // tiles_x) * tile
        px1 = min(px0 + tile, width)
        py1 = min(py0 + tile, height)
        j0, j1 = bin_off[t], bin_off[t + 1]
        tw = px1 - px0
        if j1 > j0:
            jr = j1 if mk is None else mk[0][t, 0]
            stages.invoke(tab, S_RASTER, (px0, py0, px1, py1, j0, jr, bin_items, edges, bbox,
                                          zplane, offs, None, zw, ew, so[w]))
            if mk is not None and mk[0][t, 1] > jr:
                hv = mk[5][w]
                for j in range(j1 - j0):
                    hv[j] = False
                stages.invoke(tab, S_MASK, (tab, px0, py0, px1, py1, j0, jr, mk[0][t, 1], mk[1],
                                            mk[2], mk[3], zw, ew, mk[4][w], hv, mk[6][w],
                                            mk[7][w], mk[8][w], mk[9][w]))
            clean[t] = 0
        else:
            clean[t] = 1
        for y in range(py0, py1):
            row = y * width
            for x in range(px0, px1):
                z = ZMAX if j1 == j0 else zw[(y - py0) * tw + (x - px0)]
                zd = np.float64(z)
                d = a * zd + b if ortho else -1.0 / zd
                out[row + x] = FLT_MAX if z == ZMAX else np.float32(min(d, 3.0e38))
    return True


def map_order(bin_off, clean) -> np.ndarray:
    """The map's tiles in the order the depth loop takes them: dearest (most bin entries) first,
    without the tiles whose bin is empty and that hold float32 max already (clean): a map
    rendered again writes only the tiles with geometry now or at its last render."""
    work = np.diff(bin_off)
    order = np.argsort(-work, kind="stable")
    keep = (work > 0) | (clean == 0)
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
        self._vis: dict = {}
        self._clip = None
        self._scratch = None
        self._clean = None             # per map and tile: holds no geometry (_clean_flags)
        self.rendered_total = 0
        self.alpha = None
        self.map_stats = []            # the front end's stats of each map last rendered

    def update(self, lights, tile, workers, stats, timings, geometry=None, version=0, alpha=None):
        """geometry: the prepared scene as the frame places it (objects moved by
        Renderer.render(transforms=)); version: its Renderer.geometry_version - the maps are
        rendered again when it or a light changed. alpha: None, or for a scene with mask or
        blend materials (per-triangle caster class: 0 opaque, 1 mask, 2 casts nothing; the
        renderer's attribute tuple; its material tables; their stage slots)."""
        self.alpha = alpha
        if geometry is not None:
            self.prepared = geometry
        if version != self.version:
            p = self.prepared.positions.astype(np.float64)
            self.lo = p.min(axis=0) if len(p) else np.zeros(3)
            self.hi = p.max(axis=0) if len(p) else np.zeros(3)
            self.version, self.key = version, None
        key = light_key(lights)
        if key == self.key:
            stats["shadow_maps_rendered"] = 0
            return self.out
        t0 = clock()
        specs, first = [], []
        for l in lights.all():
            first.append(len(specs) if l.shadow is not None else -1)
            if l.shadow is not None:
                specs += map_specs(l, self.lo, self.hi)
        self.map_stats = []
        sizes = [s.res * s.res for s in specs]
        offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
        total = int(offsets[-1])
        if self._maps is None or self._maps.shape[0] != total:
            self._maps = np.empty(total, F32)
            self._clean = None
        info = np.ascontiguousarray([s.row(int(o)) for s, o in zip(specs, offsets)],
                                    dtype=np.float64).reshape(-1, SM_COLUMNS)
        for i, (s, o) in enumerate(zip(specs, offsets)):
            self._render(i, int(o), s, self._maps[o:o + s.res * s.res], tile, workers)
        self.specs, self.first = specs, first
        self.out = LightTables(light_table(lights, first), self._maps, info)
        self.key = key
        self.rendered_total += len(specs)
        stats["shadow_maps_rendered"] = len(specs)
        timings["shadow_maps"] = clock() - t0
        return self.out

    def invalidate(self):
        """Render the maps again at the next frame (as if a light had moved): for timing."""
        self.key = None

    def _render(self, i, offset, spec, out, tile, workers):
        """One map: the pipeline's front end, then the depth-only tile loop (depth_worker)."""
        p = self.prepared
        res = spec.res
        vb = self._vis.get(res)
        if vb is None:
            vb = self._vis[res] = pipeline.VisibilityBuffers(res, res, 1)
        n = p.positions.shape[0]
        if self._clip is None or self._clip.shape[0] != n:
            self._clip = np.empty((n, 4), F32)
        st, tm = {}, {}
        bins = pipeline.front_end(self._clip, p.faces, res, res, 1, "none",
                                  "orthographic" if spec.ortho else "perspective", tile, vb,
                                  "fixed8", st, tm, positions=p.positions,
                                  mvp=np.ascontiguousarray(spec.vp, np.float64), workers=workers)
        self.map_stats.append(st)
        import numba
        nw = numba.config.NUMBA_NUM_THREADS
        ts = bins.tile * bins.tile
        if self._scratch is None or self._scratch[0].shape != (nw, ts):
            self._scratch = (np.zeros((nw, ts), F32), np.zeros((nw, ts), np.int32),
                             np.zeros((nw, 3, 1), np.int64))
        zt, et, so = self._scratch
        items, mk, slots = bins.bin_items, None, [S_RASTER]
        if self.alpha is not None:
            items, mk, slots = self._alpha_input(bins, res, nw)
        tab = stages.table_for(slots)
        clean = self._clean_flags(i, (offset, res, bins.tile), bins.tiles_x * bins.tiles_y)
        call_parallel("shadows.depth_worker", depth_worker, workers, tab,
                      map_order(bins.bin_off, clean), bins.bin_off, items, bins.edges,
                      bins.bbox, bins.zplane, bins.offs, res, res, bins.tile, bins.tiles_x,
                      bool(spec.ortho), float(spec.near), float(spec.far), zt, et, so, out,
                      clean, mk)

    def _clean_flags(self, i, key, ntiles):
        """Map i's per-tile flags: 1 = the tile holds float32 max (no geometry) since the map was
        last rendered. key: where the map lies in the buffer and its tiling (offset, res, tile);
        fresh maps (np.empty) and another key start unknown (0)."""
        if self._clean is None:
            self._clean = {}
        c = self._clean.get(i)
        if c is None or c[0] != key:
            c = self._clean[i] = (key, np.zeros(ntiles, np.int8))
        return c[1]

    def _alpha_input(self, bins, res, nw):
        """The map's bins split by caster class and the alpha test's inputs (depth_worker's mk),
        with the stage slots its table needs."""
        from rasterizer.tiles.oit import FF_ROWS, FI_ROWS
        from rasterizer.tiles.shade_step import BLOCK_IROWS, BLOCK_ROWS
        from rasterizer.core.limits import TILE_BLOCK
        from rasterizer.frame.transparency import split_bins
        tri_class, attrs, mats, slots = self.alpha
        items, split = split_bins(bins.bin_off, bins.bin_items, bins.orig, tri_class)
        lens = np.diff(bins.bin_off)
        cap = max(int(lens.max()) if lens.size else 0, 1)
        sc = getattr(self, "_mask_scratch", None)
        if sc is None or sc[0].shape[0] != nw or sc[0].shape[1] < cap:
            sc = self._mask_scratch = (np.zeros((nw, cap, 9)), np.zeros((nw, cap), np.bool_),
                                       np.zeros((nw, FI_ROWS, TILE_BLOCK), np.int64),
                                       np.zeros((nw, FF_ROWS, TILE_BLOCK), F32),
                                       np.zeros((nw, BLOCK_ROWS, TILE_BLOCK), F32),
                                       np.zeros((nw, BLOCK_IROWS, TILE_BLOCK), np.int64))
        geo = pipeline.geometry(bins, self._clip, self.prepared.faces, res, res, False,
                                False)._replace(bin_items=items)
        return items, (split, geo, attrs, mats) + sc, [S_RASTER] + list(slots)

    def depth_image(self, i) -> np.ndarray:
        """Map i as a (res, res) float32 image of linear depth (row 0 at the top)."""
        s = self.specs[i]
        o = int(self.out[2][i, SM_OFFSET])
        return self._maps[o:o + s.res * s.res].reshape(s.res, s.res)
