"""Slow, obviously-correct NumPy reference rasterizer: the oracle of the tests.

This module implements the coverage rules (docs/architecture.md: fixed-point snapping, exact
edge functions, the top-left rule) literally and readably; the fast Numba path
(`rasterizer.frame.pipeline`) must reproduce it bit for bit in ``tri_id`` and ``zkey`` (``b0``/``b1``
to 1e-5).  It is deliberately simple: a Python loop over (sub)triangles, each one vectorised
with NumPy over the samples of its bounding box.  No numba here, on purpose -- the oracle must not share machinery with what it checks.

Public functions
----------------
visibility(clip, faces, width, height, spp=1, cull="none", projection="perspective", exact=None)
    -> rasterizer.tiles.visibility.Visibility
reference_clip(clip, faces, width=None, height=None, exact=None)
    -> list of (original triangle index, (3, 4) float64 clip-space vertices)
clip64(positions, mvp)
    -> (V, 4) float64 clip coordinates of world positions, as the renderer computes them
coverage(clip, faces, width, height, spp=1, cull="none", exact=None)
    -> (H, W, S) int32: how many (sub)triangles cover each sample (no depth test)
covered_sample_count(clip, faces, width, height, spp=1, cull="none")
    -> (F,) int64: number of samples covered by each original triangle
"""
from __future__ import annotations

import numpy as np

from rasterizer.tiles.visibility import Visibility
from rasterizer.core import limits
from rasterizer.core.sample_patterns import sample_offsets

__all__ = ["visibility", "reference_clip", "coverage", "covered_sample_count",
           "clip_polygon", "clip64", "snap", "GUARD_BAND_PX"]

#: half-width of the guard band in pixels: |x_win - W/2| <= 2^21 after clipping
GUARD_BAND_PX = float(limits.GUARD_BAND_PX)
_EMPTY_Z = np.finfo(np.float32).max
_CULL_MODES = limits.CULL_MODES
_PROJECTIONS = limits.CAMERA_TYPES
SUBPIXEL = limits.SUBPIXEL     # window coordinates in 1/256 px


# --------------------------------------------------------------------------- rule 1: clipping
def _plane_distances(width, height):
    """The clip planes in spec order, each a function (n,4) vertices -> (n,) signed distance."""
    planes = [
        lambda v: v[:, 2] + v[:, 3],   # near  z + w >= 0
        lambda v: v[:, 3] - v[:, 2],   # far   w - z >= 0
    ]
    if width is not None and height is not None:
        gx = 2.0 * GUARD_BAND_PX / width
        gy = 2.0 * GUARD_BAND_PX / height
        planes += [
            lambda v: gx * v[:, 3] - v[:, 0],
            lambda v: gx * v[:, 3] + v[:, 0],
            lambda v: gy * v[:, 3] - v[:, 1],
            lambda v: gy * v[:, 3] + v[:, 1],
        ]
    return planes


def clip_polygon(tri, width=None, height=None, exact=None):
    """Clip one (3,4) clip-space triangle; return the list of fan sub-triangles ((3,4) float64).

    ``exact`` ((3,4) float64, default ``tri``): the coordinates the planes are tested on and the
    crossings computed from - the renderer's float64 clip coordinates M @ (p, 1) of the world
    positions (``clip64``), of which ``tri`` is the float32 rounding. Triangles with every vertex
    inside every plane are returned unchanged (``tri``); a triangle with all vertices outside one
    plane is dropped.  Otherwise Sutherland-Hodgman, plane by plane in spec order: walking edges
    a -> b of the polygon, emit a when d(a) >= 0 (an original vertex as its ``tri`` row), and
    emit the crossing point when exactly one of a, b is inside, computed from the inside end:
    p_in + t (p_out - p_in), t = d_in / (d_in - d_out) (so both triangles sharing an edge get
    the same point).  The result (p0, ..., pn-1) is fan-triangulated (p0, pk, pk+1).
    """
    tri = np.asarray(tri, dtype=np.float64)
    ex = tri if exact is None else np.asarray(exact, dtype=np.float64)
    if not np.isfinite(ex).all():
        return []            # a triangle with a NaN/inf coordinate is dropped (and counted) whole
    planes = _plane_distances(width, height)
    dists = [plane(ex) for plane in planes]
    inside = np.all([d >= 0 for d in dists], axis=0)
    if (inside & ~np.isfinite(tri).all(axis=1)).any():
        return []            # ... and so is one with an inside vertex that overflowed float32
    if all((d >= 0).all() for d in dists):
        return [tri]
    if any((d < 0).all() for d in dists):
        return []
    poly = [(ex[k], tri[k]) for k in range(3)]     # (exact, what is snapped)
    for plane in planes:
        d = plane(np.array([p[0] for p in poly]))
        if (d >= 0).all():
            continue
        out = []
        n = len(poly)
        for i in range(n):
            a, b = poly[i], poly[(i + 1) % n]
            da, db = d[i], d[(i + 1) % n]
            if da >= 0:
                out.append(a)
            if (da >= 0) != (db >= 0):
                (pi, di), (po, do) = ((a, da), (b, db)) if da >= 0 else ((b, db), (a, da))
                t = di / (di - do)
                x = pi[0] + t * (po[0] - pi[0])
                out.append((x, x))
        poly = out
        if len(poly) < 3:
            return []
    return [np.array([poly[0][1], poly[k][1], poly[k + 1][1]]) for k in range(1, len(poly) - 1)]


def clip64(positions, mvp):
    """(V,3) world positions (float32) -> (V,4) float64 clip coordinates M @ (p, 1), the same
    IEEE operations in the same order as the renderer's vertex stage (setup._mvp_row)."""
    p = np.asarray(positions, dtype=np.float32).astype(np.float64)
    m = np.asarray(mvp, dtype=np.float64)
    return np.stack([m[r, 0] * p[:, 0] + m[r, 1] * p[:, 1] + m[r, 2] * p[:, 2] + m[r, 3]
                     for r in range(4)], axis=1)


def reference_clip(clip, faces, width=None, height=None, exact=None):
    """All sub-triangles in submission order: list of (original index, (3,4) float64 verts).

    ``width``/``height`` enable the guard-band planes (they depend on the image size); without
    them only the near and far planes are applied. ``exact``: (V,4) float64 clip coordinates
    the planes are tested on (``clip64``; default the float32 ``clip``).
    """
    clip = np.asarray(clip, dtype=np.float32).astype(np.float64)
    faces = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    ex = None if exact is None else np.asarray(exact, dtype=np.float64).reshape(-1, 4)
    out = []
    for f, face in enumerate(faces):
        for sub in clip_polygon(clip[face], width, height, None if ex is None else ex[face]):
            out.append((f, sub))
    return out


# --------------------------------------------------------------------------- rule 2: snapping
def snap(verts, width, height):
    """(n,4) float64 clip verts -> (X, Y) int64 fixed-point window coords (1/SUBPIXEL px).

    Returns None when a position is not finite. The spec leaves this undefined; it can only
    happen for a clipped vertex that lands exactly on the clip-space origin (0, 0, 0, 0) -- every
    clip plane passes through it -- e.g. after underflow with |w| ~ 1e-20. Such a sub-triangle
    has no meaningful screen position and is dropped.
    """
    x, y, w = verts[:, 0], verts[:, 1], verts[:, 3]
    with np.errstate(divide="ignore", invalid="ignore"):
        xw = (x / w * 0.5 + 0.5) * width
        yw = (0.5 - y / w * 0.5) * height
    if not (np.isfinite(xw).all() and np.isfinite(yw).all()):
        return None
    return np.rint(xw * SUBPIXEL).astype(np.int64), np.rint(yw * SUBPIXEL).astype(np.int64)


# --------------------------------------------------------------------------- rules 3-5
def _raster_subtriangles(clip, faces, width, height, spp, cull, projection, exact=None):
    """Yield (orig, (j0, j1, i0, i1), covered (nj,ni,S) bool, z (nj,ni,S) float32) per sub-tri."""
    if cull not in _CULL_MODES:
        raise ValueError(f"cull must be one of {_CULL_MODES}, got {cull!r}")
    if projection not in _PROJECTIONS:
        raise ValueError(f"projection must be one of {_PROJECTIONS}, got {projection!r}")
    off = np.asarray(sample_offsets(spp), dtype=np.int64)
    for orig, sub in reference_clip(clip, faces, width, height, exact):
        snapped = snap(sub, width, height)
        if snapped is None:
            continue
        X, Y = snapped
        # rule 3: exact integer area, cull, make counter-clockwise in y-down (area > 0)
        area = (X[1] - X[0]) * (Y[2] - Y[0]) - (Y[1] - Y[0]) * (X[2] - X[0])
        if area == 0:
            continue
        if cull == "back" and area > 0:
            continue
        if cull == "front" and area < 0:
            continue
        order = [0, 2, 1] if area < 0 else [0, 1, 2]
        X, Y, sub = X[order], Y[order], sub[order]

        # bounding box in pixels (a superset; the edge functions decide), clamped to the image
        i0 = max(0, int(X.min()) // SUBPIXEL - 1)
        i1 = min(width - 1, int(X.max()) // SUBPIXEL + 1)
        j0 = max(0, int(Y.min()) // SUBPIXEL - 1)
        j1 = min(height - 1, int(Y.max()) // SUBPIXEL + 1)
        if i0 > i1 or j0 > j1:
            continue
        ii = np.arange(i0, i1 + 1, dtype=np.int64)
        jj = np.arange(j0, j1 + 1, dtype=np.int64)
        SX = ii[None, :, None] * SUBPIXEL + off[None, None, :, 0]          # (1, ni, S)
        SY = jj[:, None, None] * SUBPIXEL + off[None, None, :, 1]          # (nj, 1, S)
        SX, SY = np.broadcast_arrays(SX, SY)                          # (nj, ni, S)

        # rule 4: edge functions with the top-left bias
        covered = np.ones(SX.shape, dtype=bool)
        for k in range(3):
            aX, aY = X[k], Y[k]
            bX, bY = X[(k + 1) % 3], Y[(k + 1) % 3]
            dX, dY = bX - aX, bY - aY
            top_left = dY < 0 or (dY == 0 and dX > 0)
            bias = 0 if top_left else -1
            E = dX * (SY - aY) - dY * (SX - aX)
            covered &= (E + bias) >= 0
        if not covered.any():
            continue

        # rule 5: depth plane on the snapped positions, float64, rounded to float32 at the end
        if projection == "perspective":
            kz = -1.0 / sub[:, 3]
        else:
            kz = sub[:, 2] / sub[:, 3]
        x = X.astype(np.float64) / SUBPIXEL
        y = Y.astype(np.float64) / SUBPIXEL
        A = (x[1] - x[0]) * (y[2] - y[0]) - (x[2] - x[0]) * (y[1] - y[0])
        dzdx = ((kz[1] - kz[0]) * (y[2] - y[0]) - (kz[2] - kz[0]) * (y[1] - y[0])) / A
        dzdy = ((kz[2] - kz[0]) * (x[1] - x[0]) - (kz[1] - kz[0]) * (x[2] - x[0])) / A
        z = (kz[0] + dzdx * (SX / SUBPIXEL - x[0]) + dzdy * (SY / SUBPIXEL - y[0])).astype(np.float32)
        yield orig, (j0, j1 + 1, i0, i1 + 1), covered, z


# --------------------------------------------------------------------------- rule 7
def _barycentrics(clip, faces, tri_id, width, height, spp, exact=None):
    """Perspective-correct b0, b1 (float32) of the winning original triangle at each sample;
    with ``exact``, a triangle that needed clipping (a vertex outside some plane) uses those
    float64 coordinates of its vertices, as the renderer's tile loop (raster.bary_plane)."""
    H, W, S = tri_id.shape
    b0 = np.zeros(tri_id.shape, dtype=np.float32)
    b1 = np.zeros(tri_id.shape, dtype=np.float32)
    jj, ii, ss = np.nonzero(tri_id)
    if jj.size == 0:
        return b0, b1
    off = np.asarray(sample_offsets(spp), dtype=np.int64)
    SX = ii.astype(np.int64) * SUBPIXEL + off[ss, 0]
    SY = jj.astype(np.int64) * SUBPIXEL + off[ss, 1]
    px = 2 * (SX / SUBPIXEL) / width - 1
    py = 1 - 2 * (SY / SUBPIXEL) / height
    tris = clip.astype(np.float64)[faces]                                # (F, 3, 4)
    if exact is not None:
        ex = np.asarray(exact, dtype=np.float64).reshape(-1, 4)
        inside = np.all([d >= 0 for d in (p(ex) for p in _plane_distances(width, height))], axis=0)
        clipped = ~inside[faces].all(axis=1)
        tris[clipped] = ex[faces[clipped]]
    tri = tris[tri_id[jj, ii, ss] - 1]                                    # (n, 3, 4)
    u = tri[:, :, 0] - px[:, None] * tri[:, :, 3]
    v = tri[:, :, 1] - py[:, None] * tri[:, :, 3]
    a0 = u[:, 1] * v[:, 2] - v[:, 1] * u[:, 2]
    a1 = u[:, 2] * v[:, 0] - v[:, 2] * u[:, 0]
    a2 = u[:, 0] * v[:, 1] - v[:, 0] * u[:, 1]
    with np.errstate(divide="ignore", invalid="ignore"):
        s = a0 + a1 + a2
        b = np.stack([a0 / s, a1 / s, a2 / s])
        b = np.clip(b, 0.0, 1.0)
        b = b / b.sum(axis=0)
    b0[jj, ii, ss] = b[0]
    b1[jj, ii, ss] = b[1]
    return b0, b1


# --------------------------------------------------------------------------- public API
def _prepare(clip, faces):
    clip = np.ascontiguousarray(clip, dtype=np.float32).reshape(-1, 4)
    faces = np.ascontiguousarray(faces, dtype=np.int32).reshape(-1, 3)
    return clip, faces


def visibility(clip, faces, width, height, spp=1, cull="none", projection="perspective",
               exact=None):
    """Reference visibility buffer: same signature and result as `rasterizer.frame.pipeline`.
    exact: (V,4) float64 clip coordinates for classification and clipping (``clip64`` of the
    world positions, as the renderer's front end; default the float32 clip)."""
    clip, faces = _prepare(clip, faces)
    S = len(sample_offsets(spp))
    tri_id = np.zeros((height, width, S), dtype=np.int32)
    zkey = np.full((height, width, S), _EMPTY_Z, dtype=np.float32)
    for orig, (j0, j1, i0, i1), covered, z in _raster_subtriangles(
            clip, faces, width, height, spp, cull, projection, exact):
        # rule 6: strictly-less depth test in submission order
        zs = zkey[j0:j1, i0:i1]
        ts = tri_id[j0:j1, i0:i1]
        win = covered & (z < zs)
        zs[win] = z[win]
        ts[win] = orig + 1
    b0, b1 = _barycentrics(clip, faces, tri_id, width, height, spp, exact)
    return Visibility(tri_id=tri_id, zkey=zkey, b0=b0, b1=b1)


def coverage(clip, faces, width, height, spp=1, cull="none", exact=None):
    """(H, W, S) int32: number of (sub)triangles covering each sample, ignoring depth."""
    clip, faces = _prepare(clip, faces)
    S = len(sample_offsets(spp))
    count = np.zeros((height, width, S), dtype=np.int32)
    for _, (j0, j1, i0, i1), covered, _z in _raster_subtriangles(
            clip, faces, width, height, spp, cull, "orthographic", exact):
        count[j0:j1, i0:i1] += covered
    return count


def covered_sample_count(clip, faces, width, height, spp=1, cull="none"):
    """(F,) int64: how many samples of the image each original triangle covers (no depth test)."""
    clip, faces = _prepare(clip, faces)
    counts = np.zeros(len(faces), dtype=np.int64)
    for orig, _box, covered, _z in _raster_subtriangles(
            clip, faces, width, height, spp, cull, "orthographic"):
        counts[orig] += int(covered.sum())
    return counts
