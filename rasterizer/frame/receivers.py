"""Which shadow-map tiles the receivers in view can sample (rasterizer.frame.shadows renders only
those when it must render the maps anyway).

A shadow lookup reads texels around the projection of a visible surface point. Every such point
lies in the camera's view volume (the frame clips to it) and inside its object's bounding box, so
it lies in the convex polytope  view volume ∩ object box  (one per object). For a map, that
polytope is cut once more by the map's own volume (a point outside a spot's or a fitted
directional map's volume is lit without a lookup; a cube face is looked up only by points inside
its widened pyramid), and the bounds of the result's vertices projected into the map, grown by
the filter's reach, are the texels that object's visible points can read. Vertices: every triple
of the half-spaces' planes solved (Cramer's rule, batched), kept where it satisfies all of them -
exact for a convex polytope, and a few hundred 3x3 solves per object and map. Everything is
padded outwards (relative 1e-4 of the view volume, 1e-5 of the scene's size for the boxes): the
answer may name a few tiles too many, never one too few.

The frame's kernel is map_rects (float64, every (map, object) pair in one call: ~0.3 ms for a
cube map and a sun over two objects); vertices + map_rect are its NumPy oracle (the test
compares them), with no matrix products (BLAS threads would spin on the tile loop's cores).
"""
from rasterizer.core import env as _env  # noqa: F401

import itertools

import numpy as np
from numba import njit

from rasterizer.core.jit import call

VIEW_PAD = 1e-4          # the view and map volumes: |x|, |y|, |z| <= w (1 + this)
BOX_PAD = 1e-5           # object boxes grow by this share of the scene's diagonal


def volume_planes(m, pad=VIEW_PAD) -> np.ndarray:
    """(6, 4) half-spaces a.p + d >= 0 of the clip volume -w <= x, y, z <= w of the 4x4 matrix m
    (view-projection, float64), each with a unit normal."""
    m = np.asarray(m, np.float64)
    w = m[3] * (1.0 + pad)
    p = np.array([w + m[0], w - m[0], w + m[1], w - m[1], w + m[2], w - m[2]])
    return _unit(p)


def box_planes(lo, hi) -> np.ndarray:
    """(6, 4) half-spaces of the box lo <= p <= hi."""
    p = np.zeros((6, 4))
    for k in range(3):
        p[2 * k, k], p[2 * k, 3] = 1.0, -lo[k]
        p[2 * k + 1, k], p[2 * k + 1, 3] = -1.0, hi[k]
    return p


def _unit(p):
    n = np.sqrt((p[:, :3] ** 2).sum(axis=1))
    n[n == 0.0] = 1.0
    return p / n[:, None]


_TRIPLES = {}


def vertices(planes) -> np.ndarray:
    """(k, 3) vertices of the convex polytope {p: planes[:, :3] . p + planes[:, 3] >= 0} (empty or
    unbounded directions give no vertices; the callers' volumes are bounded)."""
    n = planes.shape[0]
    tri = _TRIPLES.get(n)
    if tri is None:
        tri = _TRIPLES[n] = np.array(list(itertools.combinations(range(n), 3)), np.int64)
    a, b, c = planes[tri[:, 0]], planes[tri[:, 1]], planes[tri[:, 2]]
    bc = np.cross(b[:, :3], c[:, :3])
    ca = np.cross(c[:, :3], a[:, :3])
    ab = np.cross(a[:, :3], b[:, :3])
    det = (a[:, :3] * bc).sum(axis=1)
    ok = np.abs(det) > 1e-12
    det = np.where(ok, det, 1.0)
    p = -(a[:, 3:4] * bc + b[:, 3:4] * ca + c[:, 3:4] * ab) / det[:, None]
    p = p[ok]
    if p.shape[0] == 0:
        return p
    scale = 1.0 + np.abs(p).max(axis=1)
    val = (p[:, None, :] * planes[None, :, :3]).sum(axis=2) + planes[None, :, 3]
    inside = (val >= -1e-9 * scale[:, None]).all(axis=1)
    return p[inside]


def map_rect(vp, res, pts, reach):
    """Texel rectangle (x0, y0, x1, y1), inclusive, of points pts (k, 3) projected by map
    matrix vp (as the lookup does: u = (x/w + 1)/2 res, v = (1 - y/w)/2 res) and grown by reach
    texels, clamped to the map; None when pts is empty."""
    if pts.shape[0] == 0:
        return None
    vp = np.asarray(vp, np.float64)
    c = (pts[:, None, :] * vp[None, :, :3]).sum(axis=2) + vp[None, :, 3]
    w = np.maximum(c[:, 3], 1e-300)
    u = (c[:, 0] / w * 0.5 + 0.5) * res
    v = (0.5 - c[:, 1] / w * 0.5) * res
    x0 = int(np.clip(np.floor(u.min()) - reach, 0, res - 1))
    x1 = int(np.clip(np.floor(u.max()) + reach, 0, res - 1))
    y0 = int(np.clip(np.floor(v.min()) - reach, 0, res - 1))
    y1 = int(np.clip(np.floor(v.max()) + reach, 0, res - 1))
    return x0, y0, x1, y1


def object_boxes(positions, objects) -> list:
    """Per object with vertices, its (lo, hi) float64 box grown by BOX_PAD of the scene's
    diagonal (float32 rounding of the shaded points)."""
    p = np.asarray(positions)
    if p.shape[0] == 0:
        return []
    size = float(np.linalg.norm(p.max(axis=0).astype(np.float64) - p.min(axis=0)))
    out = []
    for o in objects:
        if o.v1 <= o.v0:
            continue
        q = p[o.v0:o.v1]
        lo = q.min(axis=0).astype(np.float64)
        hi = q.max(axis=0).astype(np.float64)
        pad = BOX_PAD * size + 1e-6 * (1.0 + np.abs(np.concatenate([lo, hi])).max())
        out.append((lo - pad, hi + pad))
    return out


@njit(cache=True, error_model="numpy")
def map_rects(view, boxes, own, vps, res, reach, out):
    """out[i, b] <- the texel rectangle (x0, y0, x1, y1, inclusive; x0 = -1: none) that the
    points of view volume ∩ box b ∩ map i's volume project to in map i, grown by reach[i]
    texels and clamped (vertices + map_rect per pair, in one call). view (6, 4) and own (M, 6,
    4): volume_planes; boxes (B, 2, 3) lo, hi (box_planes); vps (M, 4, 4); res, reach (M,)."""
    P = np.empty((18, 4))
    for i in range(vps.shape[0]):
        for b in range(boxes.shape[0]):
            for r in range(6):
                for c in range(4):
                    P[r, c] = view[r, c]
                    P[12 + r, c] = own[i, r, c]
                    P[6 + r, c] = 0.0
            for k in range(3):
                P[6 + 2 * k, k] = 1.0
                P[6 + 2 * k, 3] = -boxes[b, 0, k]
                P[7 + 2 * k, k] = -1.0
                P[7 + 2 * k, 3] = boxes[b, 1, k]
            umin = vmin = np.inf
            umax = vmax = -np.inf
            for p in range(18):
                for q in range(p + 1, 18):
                    # q x r and r x p, p x q for Cramer's rule
                    for r in range(q + 1, 18):
                        bx = P[q, 1] * P[r, 2] - P[q, 2] * P[r, 1]
                        by = P[q, 2] * P[r, 0] - P[q, 0] * P[r, 2]
                        bz = P[q, 0] * P[r, 1] - P[q, 1] * P[r, 0]
                        det = P[p, 0] * bx + P[p, 1] * by + P[p, 2] * bz
                        if not abs(det) > 1e-12:
                            continue
                        cx = P[r, 1] * P[p, 2] - P[r, 2] * P[p, 1]
                        cy = P[r, 2] * P[p, 0] - P[r, 0] * P[p, 2]
                        cz = P[r, 0] * P[p, 1] - P[r, 1] * P[p, 0]
                        ax = P[p, 1] * P[q, 2] - P[p, 2] * P[q, 1]
                        ay = P[p, 2] * P[q, 0] - P[p, 0] * P[q, 2]
                        az = P[p, 0] * P[q, 1] - P[p, 1] * P[q, 0]
                        x = -(P[p, 3] * bx + P[q, 3] * cx + P[r, 3] * ax) / det
                        y = -(P[p, 3] * by + P[q, 3] * cy + P[r, 3] * ay) / det
                        z = -(P[p, 3] * bz + P[q, 3] * cz + P[r, 3] * az) / det
                        tol = -1e-9 * (1.0 + max(abs(x), abs(y), abs(z)))
                        inside = True
                        for h in range(18):
                            if P[h, 0] * x + P[h, 1] * y + P[h, 2] * z + P[h, 3] < tol:
                                inside = False
                                break
                        if not inside:
                            continue
                        m = vps[i]
                        w = max(m[3, 0] * x + m[3, 1] * y + m[3, 2] * z + m[3, 3], 1e-300)
                        u = ((m[0, 0] * x + m[0, 1] * y + m[0, 2] * z + m[0, 3]) / w * 0.5
                             + 0.5) * res[i]
                        v = (0.5 - (m[1, 0] * x + m[1, 1] * y + m[1, 2] * z + m[1, 3]) / w
                             * 0.5) * res[i]
                        umin, umax = min(umin, u), max(umax, u)
                        vmin, vmax = min(vmin, v), max(vmax, v)
            if umin > umax:
                out[i, b, 0] = -1
                continue
            hi = res[i] - 1
            out[i, b, 0] = min(max(np.int64(np.floor(umin)) - reach[i], 0), hi)
            out[i, b, 1] = min(max(np.int64(np.floor(vmin)) - reach[i], 0), hi)
            out[i, b, 2] = min(max(np.int64(np.floor(umax)) + reach[i], 0), hi)
            out[i, b, 3] = min(max(np.int64(np.floor(vmax)) + reach[i], 0), hi)


def wanted_tiles(view_mvp, boxes, specs, reaches, tile) -> list:
    """Per map spec: a bool array over its tiles (row-major, ceil(res / tile) per side) of the
    tiles the visible points of every box can read with that map's filter (reaches[i] texels
    around the point's texel)."""
    nm, nb = len(specs), len(boxes)
    out = []
    if nb:
        rects = np.zeros((nm, nb, 4), np.int64)
        call("receivers.map_rects", map_rects, volume_planes(view_mvp),
             np.array(boxes, np.float64).reshape(nb, 2, 3),
             np.array([volume_planes(s.vp) for s in specs]).reshape(nm, 6, 4),
             np.array([s.vp for s in specs], np.float64).reshape(nm, 4, 4),
             np.array([s.res for s in specs], np.int64), np.array(reaches, np.int64), rects)
    for i, spec in enumerate(specs):
        nt = -(-spec.res // tile)
        want = np.zeros((nt, nt), bool)
        for b in range(nb):
            x0, y0, x1, y1 = rects[i, b]
            if x0 >= 0:
                want[y0 // tile:y1 // tile + 1, x0 // tile:x1 // tile + 1] = True
        out.append(want.reshape(-1))
    return out


def wanted_tiles_numpy(view_mvp, boxes, specs, reaches, tile) -> list:
    """wanted_tiles by the NumPy oracle (vertices, map_rect)."""
    view = volume_planes(view_mvp)
    out = []
    for spec, reach in zip(specs, reaches):
        nt = -(-spec.res // tile)
        want = np.zeros((nt, nt), bool)
        own = volume_planes(spec.vp)
        for lo, hi in boxes:
            pts = vertices(np.concatenate([view, box_planes(lo, hi), own]))
            r = map_rect(spec.vp, spec.res, pts, reach)
            if r is not None:
                x0, y0, x1, y1 = r
                want[y0 // tile:y1 // tile + 1, x0 // tile:x1 // tile + 1] = True
        out.append(want.reshape(-1))
    return out
