"""Clip + triangle setup: clip-space triangles -> fixed-point edge equations, depth planes, bboxes.

Per vertex, the outcode against the near/far planes and the x/y guard band comes from float64 clip
coordinates M @ (p, 1) of the world position (the stored float32 ones lose the small distance
w - z of a vertex 10^6 away from a far plane at 10^4); per triangle, only triangles with a vertex
outside go through the (slow, float64) Sutherland-Hodgman clipper, which works on those float64
coordinates again, so a 10^7 ground plane's near- and far-plane crossings land where they should.
Triangles with every vertex inside are set up from the float32 clip coordinates (x/w, y/w, 1/w
keep float32's relative precision; z is only ever compared, in float64). Every surviving
(sub)triangle is snapped to 8 sub-pixel bits, culled exactly on its int64 area, turned
counter-clockwise (in window coordinates) and gets three edge equations E(S) = A*SX + B*SY + C with
the top-left rule folded into C. Entries stay in submission order (sub-triangles right after one
another, at their original place).
"""
from rasterizer.core import env as _env  # noqa: F401

from typing import NamedTuple

import numpy as np
from numba import njit

from rasterizer.core.jit import INTERNAL_NRT
from rasterizer.core.limits import (CODE_NONFINITE, CULL_BACK, CULL_FRONT, E_CULLED, E_NO_SAMPLE,
                                    E_OFFSCREEN, E_OK, E_ZERO_AREA, GUARD_BAND_PX, MAX_SUB, ST_CLIP,
                                    ST_INSIDE, ST_NONFINITE, ST_REJECTED, SUBPIXEL, SUBPIXEL_BITS,
                                    SUBPIXEL_F, SUBPIXEL_MASK)
from rasterizer.core.stages import (BOOL, F32_2, F64, F64_1, F64_2, F64_3, F64_4, I8_1, I32_1,
                                    I32_2, I64, I64_1, I64_2, NONE, declare_family, named_of)
from rasterizer.core.sched import NEXT, enter, fetch_add


class Clipped(NamedTuple):
    """The clipper's output as the tile loop reads it (raster.bary_plane: a clipped triangle's
    barycentric plane comes from its unclipped float64 vertices)."""
    status: np.ndarray    # (F,) int8 per input triangle: ST_* (classify)
    slot: np.ndarray      # (F,) int64: row of tri64 of a triangle with status ST_CLIP
    tri64: np.ndarray     # (n_clip, 3, 4) float64 clip coordinates (clip_triangles)


CLIPPED = named_of(Clipped, I8_1, I64_1, F64_3)


class Viewport(NamedTuple):
    """The frame's target as the front end's kernels read it."""
    width: int
    height: int
    gx: float             # the x/y guard band in NDC units (2 GUARD_BAND_PX / width, height)
    gy: float
    snap: int             # sub-pixel snapping step: 1 (8 bits) or 16 (coverage fixed4)
    ortho: bool           # orthographic projection (depth key z/w, else -1/w)
    cull: int             # CULL_* code for every triangle, unless fcull
    fcull: np.ndarray     # (F,) int8 per-triangle cull bits (single-sided materials), or empty
    offs: np.ndarray      # (S, 2) int64 sample offsets (sub-pixel units)


VIEWPORT = named_of(Viewport, I64, I64, F64, F64, I64, BOOL, I64, I8_1, I64_2)


class Vertices(NamedTuple):
    """The vertex stage's input and output (per vertex)."""
    transform: bool       # clip <- M @ (pos, 1); else clip is given (pos, mvp not read)
    pos: np.ndarray       # (V, 3) float32 world positions
    mvp: np.ndarray       # (4, 4) float64
    clip: np.ndarray      # (V, 4) float32 clip coordinates
    code: np.ndarray      # (V,) int8 outcodes (_outcode, CODE_NONFINITE)
    vX: np.ndarray        # (V,) int64 snapped window x of an inside vertex (1/256 px)
    vY: np.ndarray        # (V,) int64 snapped window y
    vK: np.ndarray        # (V,) float64 depth key; NaN: w <= 0 or not inside


VERTICES = named_of(Vertices, BOOL, F32_2, F64_2, F32_2, I8_1, I64_1, I64_1, F64_1)


class Clips(NamedTuple):
    """Classification and the clipper's output, as triangle setup reads it (placeholders when
    no vertex lies outside a plane: the direct case never reads them)."""
    status: np.ndarray    # (F,) int8 ST_* per triangle (classify)
    slot: np.ndarray      # (F,) int64 row of sub/nsub of a triangle with status ST_CLIP
    sub: np.ndarray       # (n_clip, MAX_SUB, 3, 4) float64 sub-triangles (clip_triangles)
    nsub: np.ndarray      # (n_clip,) int32
    off: np.ndarray       # (F + 1,) int64 first entry of each triangle (entry_offsets)


CLIPS = named_of(Clips, I8_1, I64_1, F64_4, I32_1, I64_1)


class Entries(NamedTuple):
    """Triangle setup's output: one row per setup entry (a triangle, or a sub-triangle of a
    clipped one), in submission order."""
    orig: np.ndarray      # (E,) int32 input triangle
    edges: np.ndarray     # (E, 9) int64 edge equations (A, B, C) x 3
    bbox: np.ndarray      # (E, 4) int32 pixel bounds
    zplane: np.ndarray    # (E, 5) float64 depth plane
    estat: np.ndarray     # (E,) int8 E_* status
    fverts: object        # (E, 6) float32 window coordinates (coverage float), else None


def entries_type(fverts):
    """The numba type of an Entries with (fverts true) or without the float32 vertices."""
    return named_of(Entries, I32_1, I64_2, I32_2, F64_2, I8_1, F32_2 if fverts else NONE)


@njit(cache=True, error_model="numpy")
def _vertex_range(pos, mvp, clip, v0, v1):
    """clip[i] = float32(M @ (p_i, 1)) in float64 arithmetic; pos (V,3) float32, mvp (4,4)."""
    for i in range(v0, v1):
        x = np.float64(pos[i, 0])
        y = np.float64(pos[i, 1])
        z = np.float64(pos[i, 2])
        for r in range(4):
            clip[i, r] = np.float32(mvp[r, 0] * x + mvp[r, 1] * y + mvp[r, 2] * z + mvp[r, 3])


@njit(**INTERNAL_NRT)
def _mvp_row(pos, mvp, i, r):
    # row r of M @ (p_i, 1) in float64: the formula of the vertex stage (_project_range;
    # _vertex_range writes it out) and of the clipper (_exact); no fastmath, so the same IEEE
    # operations give the same bits everywhere
    x = np.float64(pos[i, 0])
    y = np.float64(pos[i, 1])
    z = np.float64(pos[i, 2])
    return mvp[r, 0] * x + mvp[r, 1] * y + mvp[r, 2] * z + mvp[r, 3]


@njit(**INTERNAL_NRT)
def _exact(verts, i, out, k):
    """out[k] <- the float64 clip coordinates of vertex i that classification and clipping use:
    M @ (p_i, 1) from the world position with `transform`, else the float32 clip coordinates."""
    for c in range(4):
        out[k, c] = (_mvp_row(verts.pos, verts.mvp, i, c) if verts.transform
                     else np.float64(verts.clip[i, c]))


@njit(**INTERNAL_NRT)
def _outcode(x, y, z, w, gx, gy):
    # bits 0-5: outside near, far, +x, -x, +y, -y guard band
    c = 0
    if z + w < 0.0:
        c |= 1
    if w - z < 0.0:
        c |= 2
    if gx * w - x < 0.0:
        c |= 4
    if gx * w + x < 0.0:
        c |= 8
    if gy * w - y < 0.0:
        c |= 16
    if gy * w + y < 0.0:
        c |= 32
    return c


@njit(**INTERNAL_NRT)
def _project_range(verts, view, v0, v1):
    """Once per vertex (a closed mesh shares each vertex among ~6 triangles): with `transform`
    the clip coordinates M @ (p, 1) in float64 from the world position, stored as float32 into
    clip; the outcode (_outcode, or CODE_NONFINITE) from the float64 values - the ones the
    clipper uses, so far from the camera, where float32 loses the small distance w - z of a
    vertex near the far plane, classification is still exact; and for an inside vertex the
    snapped window position in 1/256 px (vX, vY) and the depth key vK from the float32 clip
    coordinates (x/w, y/w and 1/w keep float32's relative precision); vK = NaN marks w <= 0.
    Triangles that need no clipping are set up from these, exactly as _setup_one would from
    the same float32 coordinates. An inside vertex whose float32 coordinates overflowed
    (|w| > 3.4e38) counts as non-finite. -> number of vertices with a non-zero outcode."""
    transform, pos, mvp, clip = verts.transform, verts.pos, verts.mvp, verts.clip
    code, vX, vY, vK = verts.code, verts.vX, verts.vY, verts.vK
    gx, gy, width, height, snap, ortho = (view.gx, view.gy, view.width, view.height, view.snap,
                                          view.ortho)
    outside = 0
    for v in range(v0, v1):
        if transform:
            x = _mvp_row(pos, mvp, v, np.int64(0))
            y = _mvp_row(pos, mvp, v, np.int64(1))
            z = _mvp_row(pos, mvp, v, np.int64(2))
            w = _mvp_row(pos, mvp, v, np.int64(3))
            xs = np.float32(x)
            ys = np.float32(y)
            zs = np.float32(z)
            ws = np.float32(w)
            clip[v, 0] = xs
            clip[v, 1] = ys
            clip[v, 2] = zs
            clip[v, 3] = ws
        else:
            xs, ys, zs, ws = clip[v, 0], clip[v, 1], clip[v, 2], clip[v, 3]
            x = np.float64(xs)
            y = np.float64(ys)
            z = np.float64(zs)
            w = np.float64(ws)
        x32, y32, z32, w32 = np.float64(xs), np.float64(ys), np.float64(zs), np.float64(ws)
        vK[v] = np.nan
        c = _code64(x, y, z, w, gx, gy)
        # finiteness without branches: a - a is 0 exactly for a finite a, NaN otherwise
        if c == 0 and not ((x32 - x32) + (y32 - y32) + (z32 - z32) + (w32 - w32) == 0.0):
            c = CODE_NONFINITE
        code[v] = c
        outside += 1 if c != 0 else 0
        if c == 0 and w32 > 0.0:
            vX[v] = _snap(x32, w32, width, snap)
            vY[v] = _snap(y32, w32, -height, snap)
            vK[v] = z32 / w32 if ortho else -1.0 / w32
    return outside


@njit(**INTERNAL_NRT)
def _code64(x, y, z, w, gx, gy):
    # the outcode of float64 clip coordinates, CODE_NONFINITE for a NaN/inf one
    if not ((x - x) + (y - y) + (z - z) + (w - w) == 0.0):
        return CODE_NONFINITE
    return _outcode(x, y, z, w, gx, gy)


@njit(nogil=True, cache=True, error_model="numpy")
def vertex_worker(state, w, verts, view, chunk, per_chunk):
    """The vertex stage, one pass per vertex, as a worker of the pool (rasterizer.core.sched): chunks
    of `chunk` vertices from the shared counter; with `transform` world positions -> clip
    coordinates (into clip), outcodes and snapped window positions (_project_range).
    per_chunk[c] <- vertices of chunk c outside some plane (all 0: no triangle needs
    classifying)."""
    if not enter(state):
        return False
    nv = verts.clip.shape[0]
    nch = -(-nv // chunk)
    while True:
        c = fetch_add(state, NEXT, 1)
        if c >= nch:
            break
        v0 = c * chunk
        v1 = min(nv, v0 + chunk)
        per_chunk[c] = _project_range(verts, view, v0, v1)
    return True


@njit(cache=True, error_model="numpy")
def classify(faces, code, status):
    """AND of the vertex outcodes != 0 -> outside one plane, OR != 0 -> needs clipping.
    -> (rejected, to clip, non-finite) triangle counts. Only runs when some vertex lies outside
    a plane (vertex_worker), so it is serial."""
    n_rej = n_clip = n_bad = 0
    for f in range(faces.shape[0]):
        c0 = code[faces[f, 0]]
        c1 = code[faces[f, 1]]
        c2 = code[faces[f, 2]]
        if (c0 | c1 | c2) & CODE_NONFINITE:
            status[f] = ST_NONFINITE
            n_bad += 1
        elif c0 & c1 & c2:
            status[f] = ST_REJECTED
            n_rej += 1
        elif c0 | c1 | c2:
            status[f] = ST_CLIP
            n_clip += 1
        else:
            status[f] = ST_INSIDE
    return n_rej, n_clip, n_bad


@njit(**INTERNAL_NRT)
def _plane_dist(p, i, plane, gx, gy):
    x, y, z, w = p[i, 0], p[i, 1], p[i, 2], p[i, 3]
    if plane == 0:
        return z + w
    if plane == 1:
        return w - z
    if plane == 2:
        return gx * w - x
    if plane == 3:
        return gx * w + x
    if plane == 4:
        return gy * w - y
    return gy * w + y


@njit(cache=True, error_model="numpy")
def clip_triangles(verts, faces, which, gx, gy, sub, nsub, tri64):
    """Sutherland-Hodgman in float64 for the triangles listed in `which` -> fan sub-triangles.
    Serial: only triangles crossing a plane come here, a small share of any real mesh.

    Plane distances and crossings use the exact float64 clip coordinates (_exact: from the world
    positions with `transform`, the ones the outcodes came from), never the float32 ones: a 10^7
    plane's near- and far-plane crossings are found to float64 precision. Each crossing is
    computed from the edge's inside end (p_in + t (p_out - p_in), t = d_in / (d_in - d_out)), so
    two triangles sharing the edge get the same bits whichever way they walk it. The
    sub-triangles hold the crossings and, for the original vertices that survive (inside every
    plane), their float32 clip coordinates: they snap exactly like the unclipped neighbours'
    shared vertices (no cracks along a shared edge). tri64[j] <- the exact coordinates of the
    unclipped triangle (its barycentric planes in the tile loop, raster.bary_plane)."""
    a = np.empty((12, 4))           # exact coordinates of the polygon
    b = np.empty((12, 4))
    ao = np.empty((12, 4))          # what setup snaps (float32 for original vertices)
    bo = np.empty((12, 4))
    clip = verts.clip
    for j in range(which.shape[0]):
        f = which[j]
        for k in range(3):
            i = faces[f, k]
            _exact(verts, i, a, k)
            for c in range(4):
                ao[k, c] = np.float64(clip[i, c])
                tri64[j, k, c] = a[k, c]
        n = 3
        for plane in range(6):
            m = 0
            for i in range(n):
                i2 = (i + 1) % n
                da = _plane_dist(a, i, plane, gx, gy)
                db = _plane_dist(a, i2, plane, gx, gy)
                if da >= 0.0:
                    for c in range(4):
                        b[m, c] = a[i, c]
                        bo[m, c] = ao[i, c]
                    m += 1
                if (da >= 0.0) != (db >= 0.0):
                    p, q, dp, dq = (i, i2, da, db) if da >= 0.0 else (i2, i, db, da)
                    t = dp / (dp - dq)
                    for c in range(4):
                        b[m, c] = a[p, c] + t * (a[q, c] - a[p, c])
                        bo[m, c] = b[m, c]
                    m += 1
            n = m
            for i in range(n):
                for c in range(4):
                    a[i, c] = b[i, c]
                    ao[i, c] = bo[i, c]
            if n < 3:
                break
        cnt = 0
        if n >= 3:
            for k in range(1, n - 1):
                for c in range(4):
                    sub[j, cnt, 0, c] = ao[0, c]
                    sub[j, cnt, 1, c] = ao[k, c]
                    sub[j, cnt, 2, c] = ao[k + 1, c]
                cnt += 1
        nsub[j] = cnt


@njit(cache=True, error_model="numpy")
def entry_offsets(status, slot, nsub, off):
    """Prefix sum of entries per input triangle into off (nf+1): 1 if inside, nsub if clipped,
    0 otherwise."""
    nf = status.shape[0]
    off[0] = 0
    for f in range(nf):
        s = status[f]
        c = 0
        if s == ST_INSIDE:
            c = 1
        elif s == ST_CLIP:
            c = nsub[slot[f]]
        off[f + 1] = off[f] + c


@njit(**INTERNAL_NRT)
def _culled(area, cull, e, estat):
    # exact zero-area cull; then facing: front-facing = CCW on screen with y up = negative area
    # in y-down window coordinates (cull bits: 1 = back, 2 = front, 3 = both)
    if area == 0:
        estat[e] = E_ZERO_AREA
        return True
    if ((cull & CULL_BACK) != 0 and area > 0) or ((cull & CULL_FRONT) != 0 and area < 0):
        estat[e] = E_CULLED
        return True
    return False


@njit(**INTERNAL_NRT)
def _finish(e, K, xs, ys, unit, box, bbox, zplane, estat):
    """Depth plane over window positions xs, ys = (x0, xa, xb), (y0, ya, yb) in pixels, and the
    bbox box = (xmin, ymin, xmax, ymax).
    zplane = (k0, dk/dx, dk/dy, x0*unit, y0*unit): the reference point in 1/256 px."""
    (x0, xa, xb), (y0, ya, yb), (xmin, ymin, xmax, ymax) = xs, ys, box
    x1 = xa - x0
    y1 = ya - y0
    x2 = xb - x0
    y2 = yb - y0
    A2 = x1 * y2 - x2 * y1
    zplane[e, 0] = K[0]
    zplane[e, 1] = ((K[1] - K[0]) * y2 - (K[2] - K[0]) * y1) / A2
    zplane[e, 2] = ((K[2] - K[0]) * x1 - (K[1] - K[0]) * x2) / A2
    zplane[e, 3] = x0 * unit
    zplane[e, 4] = y0 * unit
    bbox[e, 0] = xmin
    bbox[e, 1] = ymin
    bbox[e, 2] = xmax
    bbox[e, 3] = ymax
    estat[e] = E_OK


@njit(**INTERNAL_NRT)
def _setup_float(v, e, width, height, cull, ortho, bbox, zplane, estat, fverts):
    # accuracy-ladder variant: float32 window coordinates, float edge functions, no tie rule
    xs = np.empty(3, np.float32)
    ys = np.empty(3, np.float32)
    K = np.empty(3)
    for k in range(3):
        iw = v[k, 3]
        if not (iw > 0.0):
            estat[e] = E_ZERO_AREA
            return
        xs[k] = np.float32((v[k, 0] / iw * 0.5 + 0.5) * width)
        ys[k] = np.float32((0.5 - v[k, 1] / iw * 0.5) * height)
        K[k] = v[k, 2] / iw if ortho else -1.0 / iw
    area = (xs[1] - xs[0]) * (ys[2] - ys[0]) - (ys[1] - ys[0]) * (xs[2] - xs[0])
    if _culled(area, cull, e, estat):
        return
    if area < 0:
        xs[1], xs[2] = xs[2], xs[1]
        ys[1], ys[2] = ys[2], ys[1]
        K[1], K[2] = K[2], K[1]
    xmin = max(np.int64(np.floor(min(xs[0], min(xs[1], xs[2])))), 0)
    ymin = max(np.int64(np.floor(min(ys[0], min(ys[1], ys[2])))), 0)
    xmax = min(np.int64(np.floor(max(xs[0], max(xs[1], xs[2])))), width - 1)
    ymax = min(np.int64(np.floor(max(ys[0], max(ys[1], ys[2])))), height - 1)
    if xmin > xmax or ymin > ymax:
        estat[e] = E_OFFSCREEN
        return
    for k in range(3):
        fverts[e, 2 * k] = xs[k]
        fverts[e, 2 * k + 1] = ys[k]
    _finish(e, K, (np.float64(xs[0]), np.float64(xs[1]), np.float64(xs[2])),
            (np.float64(ys[0]), np.float64(ys[1]), np.float64(ys[2])), SUBPIXEL_F,
            (xmin, ymin, xmax, ymax), bbox, zplane, estat)


@njit(**INTERNAL_NRT)
def _snap(c, w, size, snap):
    # NDC -> window -> fixed point (1/256 px), rounded to multiples of `snap` units
    win = c / w * 0.5 + 0.5 if size > 0 else 0.5 - c / w * 0.5
    win *= abs(size)
    if snap == 1:
        return _rint(win * SUBPIXEL_F)
    return _rint(win * SUBPIXEL_F / snap) * snap


@njit(**INTERNAL_NRT)
def _rint(x):
    # round half to even exactly like np.rint, for |x| < 2^51 (ours are < 2^31): adding and
    # subtracting 1.5 * 2^52 leaves the nearest integer (no fastmath here, so it is not folded)
    M = 6755399441055744.0
    return np.int64((x + M) - M)


@njit(**INTERNAL_NRT)
def _setup_one(p, e, width, height, cull, ortho, snap, offs, edges, bbox, zplane, estat):
    # p: (3, 4) float64 clip coordinates of a clipped sub-triangle; snap: 1 (8 sub-pixel bits)
    # or 16 (4 bits, accuracy ladder)
    w0 = p[0, 3]
    w1 = p[1, 3]
    w2 = p[2, 3]
    if not (w0 > 0.0 and w1 > 0.0 and w2 > 0.0):
        # only (0,0,0,0) survives near+far clipping with w <= 0: a degenerate point
        estat[e] = E_ZERO_AREA
        return
    if ortho:
        K0, K1, K2 = p[0, 2] / w0, p[1, 2] / w1, p[2, 2] / w2
    else:
        K0, K1, K2 = -1.0 / w0, -1.0 / w1, -1.0 / w2
    _setup_snapped((_snap(p[0, 0], w0, width, snap), _snap(p[1, 0], w1, width, snap),
                    _snap(p[2, 0], w2, width, snap)), (_snap(p[0, 1], w0, -height, snap),
                   _snap(p[1, 1], w1, -height, snap), _snap(p[2, 1], w2, -height, snap)),
                   (K0, K1, K2), e, (width, height, cull), offs, edges, bbox, zplane, estat)


@njit(**INTERNAL_NRT)
def _setup_snapped(X, Y, K, e, view, offs, edges, bbox, zplane, estat):
    # the three vertices' snapped window positions X, Y (1/256 px) and depth keys K
    (X0, X1, X2), (Y0, Y1, Y2), (K0, K1, K2), (width, height, cull) = X, Y, K, view
    area = (X1 - X0) * (Y2 - Y0) - (Y1 - Y0) * (X2 - X0)
    if _culled(area, cull, e, estat):
        return
    if area < 0:
        X1, X2 = X2, X1
        Y1, Y2 = Y2, Y1
        K1, K2 = K2, K1
    fx0 = min(X0, min(X1, X2))
    fx1 = max(X0, max(X1, X2))
    fy0 = min(Y0, min(Y1, Y2))
    fy1 = max(Y0, max(Y1, Y2))
    xmin = max(fx0 >> SUBPIXEL_BITS, 0)
    xmax = min(fx1 >> SUBPIXEL_BITS, width - 1)
    ymin = max(fy0 >> SUBPIXEL_BITS, 0)
    ymax = min(fy1 >> SUBPIXEL_BITS, height - 1)
    if xmin > xmax or ymin > ymax:
        estat[e] = E_OFFSCREEN
        return
    # small-triangle cull: no sample position of the pattern inside the fixed-point bbox
    # (floor((max - o)/256) < ceil((min - o)/256) on either axis) -> nothing can be covered
    hit = False
    for s in range(offs.shape[0]):
        ox = offs[s, 0]
        oy = offs[s, 1]
        if ((fx1 - ox) >> SUBPIXEL_BITS) >= ((fx0 - ox + SUBPIXEL_MASK) >> SUBPIXEL_BITS) and \
                ((fy1 - oy) >> SUBPIXEL_BITS) >= ((fy0 - oy + SUBPIXEL_MASK) >> SUBPIXEL_BITS):
            hit = True
            break
    if not hit:
        estat[e] = E_NO_SAMPLE
        return
    _edge(edges, e, np.int64(0), X0, Y0, X1, Y1)
    _edge(edges, e, np.int64(1), X1, Y1, X2, Y2)
    _edge(edges, e, np.int64(2), X2, Y2, X0, Y0)
    _finish(e, (K0, K1, K2), (X0 / SUBPIXEL_F, X1 / SUBPIXEL_F, X2 / SUBPIXEL_F),
            (Y0 / SUBPIXEL_F, Y1 / SUBPIXEL_F, Y2 / SUBPIXEL_F), SUBPIXEL_F,
            (xmin, ymin, xmax, ymax), bbox, zplane, estat)


@njit(**INTERNAL_NRT)
def _edge(edges, e, k, aX, aY, bX, bY):
    dX = bX - aX
    dY = bY - aY
    A = -dY
    B = dX
    # top-left rule: left edges (dY < 0) and top edges (dY == 0, dX > 0) own their samples;
    # the others lose the E == 0 samples through the -1 bias (exact in integers)
    bias = 0 if (dY < 0 or (dY == 0 and dX > 0)) else -1
    edges[e, 3 * k] = A
    edges[e, 3 * k + 1] = B
    edges[e, 3 * k + 2] = -(A * aX + B * aY) + bias


@njit(**INTERNAL_NRT)
def _setup_faces(f0, f1, direct, faces, verts, view, clips, ent, est):
    """Fill the entries (ent) of input triangles f0..f1-1: orig index, edges (E,9) int64, bbox
    (E,4) int32, zplane (E,5), estat. direct: no vertex lies outside any plane, so every
    triangle is inside and entry e = triangle f (clips is not read); else the entries of
    triangle f are clips.off[f]..off[f+1]-1 (sub-triangles of a clipped one in clips.sub).
    Unclipped triangles use the per-vertex snapped positions (verts.vX, vY, vK). ent.fverts is
    None except for the float32 coverage variant (accuracy ladder). est[:5] += entry counts
    (ok, zero area, culled by facing, offscreen, no sample). view.fcull (F,) int8: each
    triangle's cull bits (single-sided materials), or empty: view.cull for every triangle."""
    _setup_range(f0, f1, direct, faces, verts, view, clips, ent, ent.fverts, est)


@njit(**INTERNAL_NRT)
def _setup_range(f0, f1, direct, faces, verts, view, clips, ent, fverts, est):
    # _setup_faces with fverts an argument (its None compiles the float32 path out)
    clip, status, slot, sub, nsub, off = (verts.clip, clips.status, clips.slot, clips.sub,
                                          clips.nsub, clips.off)
    width, height, cull0, fcull, ortho, snap, offs = (view.width, view.height, view.cull,
                                                      view.fcull, view.ortho, view.snap,
                                                      view.offs)
    orig, edges, bbox, zplane, estat = ent.orig, ent.edges, ent.bbox, ent.zplane, ent.estat
    vX, vY, vK = verts.vX, verts.vY, verts.vK
    per_face = fcull.shape[0] != 0
    # counted apart, added once: est rows of chunks set up on two workers share a cache line
    cnt = np.zeros(5, np.int64)
    for f in range(f0, f1):
        cull = fcull[f] if per_face else cull0
        e = f if direct else off[f]
        s = ST_INSIDE if direct else status[f]
        if s == ST_INSIDE:
            orig[e] = f
            if fverts is None:
                i0 = faces[f, 0]
                i1 = faces[f, 1]
                i2 = faces[f, 2]
                K0 = vK[i0]
                K1 = vK[i1]
                K2 = vK[i2]
                if not (K0 == K0 and K1 == K1 and K2 == K2):
                    estat[e] = E_ZERO_AREA        # a vertex with w <= 0: a degenerate point
                else:
                    _setup_snapped((vX[i0], vX[i1], vX[i2]), (vY[i0], vY[i1], vY[i2]),
                                   (K0, K1, K2), e, (width, height, cull), offs, edges, bbox,
                                   zplane, estat)
            else:
                v = np.empty((3, 4))
                for k in range(3):
                    for c in range(4):
                        v[k, c] = np.float64(clip[faces[f, k], c])
                _setup_float(v, e, width, height, cull, ortho, bbox, zplane, estat, fverts)
        elif s == ST_CLIP:
            j = slot[f]
            for t in range(nsub[j]):
                orig[e + t] = f
                if fverts is None:
                    _setup_one(sub[j, t], e + t, width, height, cull, ortho, snap, offs, edges,
                               bbox, zplane, estat)
                else:
                    _setup_float(sub[j, t], e + t, width, height, cull, ortho, bbox, zplane,
                                 estat, fverts)
        e1 = f + 1 if direct else off[f + 1]
        for t in range(e, e1):
            st = estat[t]
            cnt[0] += 1 if st == E_OK else 0
            cnt[1] += 1 if st == E_ZERO_AREA else 0
            cnt[2] += 1 if st == E_CULLED else 0
            cnt[3] += 1 if st == E_OFFSCREEN else 0
            cnt[4] += 1 if st == E_NO_SAMPLE else 0
    est[:5] += cnt


F_SETUP_FACES, SETUP_FACES = declare_family(
    "setup._setup_faces", _setup_faces,
    [(I64, I64, BOOL, I32_2, VERTICES, VIEWPORT, CLIPS, entries_type(fv), I64_1)
     for fv in (False, True)])
