"""Tessellation and displacement in compiled code: uniform (Phong-curved) subdivision and
displacement along welded smooth normals as Numba kernels, giving the same bytes as their NumPy
oracles in rasterizer.prepare.tessellate (tests/test_tess_kernels.py compares them bit for bit).

Bit-identity holds because every float64 operation of the oracle is done in the oracle's order
(no fastmath: LLVM neither reorders nor fuses into FMAs): np.bincount and ufunc.at accumulate in
index order, which the kernels' serial loops repeat; lengths are sqrt((x² + y²) + z²) as
np.linalg.norm of a row; np.cross is (a1·b2 − a2·b1, a2·b0 − a0·b2, a0·b1 − a1·b0).
Two things differ on purpose, neither visible in the results:
- welding numbers position groups by first appearance (a hash of the position bits), where the
  oracle numbers them in np.unique's byte order. Every output is a per-vertex, per-group or
  per-edge value that does not depend on the numbering: group sums run in vertex or face order,
  a group's representative is its first vertex in both, and an edge's midpoint is symmetric in
  its two ends ((a + b)/2 commutes and the Phong correction only changes sign twice when the ends
  are swapped, both exactly);
- edges are listed per lower vertex (buckets sorted in place) instead of np.unique over keys: the
  same (lo, hi) order, so new vertices get the oracle's indices.
Serial kernels: the accumulations are sequential by definition, and a 375k-triangle level takes
a few tens of ms. Small meshes go to the oracle (loading a cached kernel costs more than NumPy).
Screen-adaptive refinement and N. Max's weighting stay in NumPy (no shipped scene uses them).
"""
from __future__ import annotations

import numpy as np
from numba import njit

from rasterizer.assets.meshes import Mesh
from rasterizer.core import jit
from rasterizer.core.limits import FILTER_BILINEAR, FILTER_NEAREST, WRAP_CLAMP, WRAP_MIRROR, WRAP_REPEAT
from rasterizer.prepare import tessellate

F32 = np.float32
OPTS = {"cache": True, "error_model": "numpy", "nogil": True}
#: below this many output triangles (subdivision) or vertices (displacement) the oracle runs
MIN_WORK = 20_000


@njit(**OPTS)
def _weld(p):
    """(group id per vertex, representative (first) vertex per group, number of groups): vertices
    with the same position bits (−0.0 read as +0.0, as the oracle's p + 0.0) share a group."""
    nv = p.shape[0]
    bits = np.empty((nv, 3), np.uint32)
    flat = p.reshape(-1).view(np.uint32)
    for i in range(nv):
        for k in range(3):
            b = flat[3 * i + k]
            bits[i, k] = np.uint32(0) if b == np.uint32(0x80000000) else b
    size = 1
    while size < 2 * nv:
        size *= 2
    mask = size - 1
    table = np.full(size, -1, np.int64)
    g = np.empty(nv, np.int64)
    rep = np.empty(nv, np.int64)
    ng = 0
    for i in range(nv):
        h = np.uint64(bits[i, 0]) * np.uint64(0x9E3779B97F4A7C15)
        h ^= np.uint64(bits[i, 1]) * np.uint64(0xC2B2AE3D27D4EB4F)
        h ^= np.uint64(bits[i, 2]) * np.uint64(0x165667B19E3779F9)
        h ^= h >> np.uint64(29)
        s = np.int64(h & np.uint64(mask))
        while True:
            t = table[s]
            if t < 0:
                table[s] = ng
                rep[ng] = i
                g[i] = ng
                ng += 1
                break
            r = rep[t]
            if bits[r, 0] == bits[i, 0] and bits[r, 1] == bits[i, 1] and bits[r, 2] == bits[i, 2]:
                g[i] = t
                break
            s = (s + 1) & mask
    return g, rep[:ng].copy(), ng


@njit(**OPTS)
def _norm3(x, y, z):
    return np.sqrt((x * x + y * y) + z * z)


@njit(**OPTS)
def _edges(faces, nv):
    """Unique undirected vertex edges in (lo, hi) order -> (lo, hi, edge id of each face edge)."""
    nf = faces.shape[0]
    start = np.zeros(nv + 1, np.int64)
    for i in range(nf):
        for k in range(3):
            a = faces[i, k]
            b = faces[i, (k + 1) % 3]
            start[min(a, b) + 1] += 1
    for v in range(nv):
        start[v + 1] += start[v]
    fill = start[:-1].copy()
    his = np.empty(3 * nf, np.int64)
    for i in range(nf):
        for k in range(3):
            a = faces[i, k]
            b = faces[i, (k + 1) % 3]
            lo = min(a, b)
            his[fill[lo]] = max(a, b)
            fill[lo] += 1
    # sort each bucket (insertion sort: buckets hold a few edges), drop repeats, number the rest
    uniq = np.empty(nv, np.int64)           # unique entries at the front of each bucket
    ne = 0
    for v in range(nv):
        s, e = start[v], start[v + 1]
        for j in range(s + 1, e):
            x = his[j]
            q = j - 1
            while q >= s and his[q] > x:
                his[q + 1] = his[q]
                q -= 1
            his[q + 1] = x
        u = s
        for j in range(s, e):
            if j == s or his[j] != his[u - 1]:
                his[u] = his[j]
                u += 1
        uniq[v] = u - s
        ne += u - s
    base = np.empty(nv, np.int64)
    elo = np.empty(ne, np.int64)
    ehi = np.empty(ne, np.int64)
    n = 0
    for v in range(nv):
        base[v] = n
        for j in range(uniq[v]):
            elo[n] = v
            ehi[n] = his[start[v] + j]
            n += 1
    eid = np.empty(3 * nf, np.int64)
    for i in range(nf):
        for k in range(3):
            a = faces[i, k]
            b = faces[i, (k + 1) % 3]
            lo, hi = min(a, b), max(a, b)
            s = start[lo]
            j = 0
            while his[s + j] != hi:
                j += 1
            eid[3 * i + k] = base[lo] + j
    return elo, ehi, eid


@njit(**OPTS)
def _smooth_groups(normals, g, ng, curved):
    """tessellate._curved_midpoints' per-group data: unit mean normal and the `smooth` flag
    (empty when not curved)."""
    if normals is None or not curved:
        return np.zeros((0, 3)), np.zeros(0, np.bool_)
    nv = g.shape[0]
    gn = np.zeros((ng, 3))
    cnt = np.zeros(ng, np.int64)
    for i in range(nv):
        for k in range(3):
            gn[g[i], k] += np.float64(normals[i, k])
        cnt[g[i]] += 1
    for q in range(ng):
        c = np.float64(max(cnt[q], 1))
        for k in range(3):
            gn[q, k] = gn[q, k] / c
    spread = np.zeros(ng)
    for i in range(nv):
        q = g[i]
        d = _norm3(np.float64(normals[i, 0]) - gn[q, 0], np.float64(normals[i, 1]) - gn[q, 1],
                   np.float64(normals[i, 2]) - gn[q, 2])
        if not (spread[q] >= d) and not np.isnan(spread[q]):   # np.maximum: NaN wins
            spread[q] = d
    smooth = np.empty(ng, np.bool_)
    for q in range(ng):
        ln = _norm3(gn[q, 0], gn[q, 1], gn[q, 2])
        smooth[q] = spread[q] < 1e-4 and ln > 0.5
        for k in range(3):
            gn[q, k] = gn[q, k] / ln if ln > 0 else 0.0
    return gn, smooth


@njit(**OPTS)
def _subdivide_level(p, faces, normals, uvs, colors, curved):
    """One level of tessellate.subdivide (all positional edges split) -> positions, faces (int32),
    normals, uvs, colors of the refined mesh (attributes None where the input has none)."""
    nv = p.shape[0]
    nf = faces.shape[0]
    g, rep, ng = _weld(p)
    elo, ehi, eid = _edges(faces, nv)
    ne = elo.shape[0]
    pos = np.empty((nv + ne, 3), np.float32)
    pos[:nv] = p
    gn, smooth = _smooth_groups(normals, g, ng, curved)
    use_curve = smooth.shape[0] > 0 or ng == 0
    for e in range(ne):
        ga, gb = g[elo[e]], g[ehi[e]]
        lo, hi = min(ga, gb), max(ga, gb)
        ra, rb = rep[lo], rep[hi]
        for k in range(3):
            a = np.float64(p[ra, k])
            b = np.float64(p[rb, k])
            pos[nv + e, k] = (a + b) * 0.5
        if use_curve:
            ax, ay, az = np.float64(p[ra, 0]), np.float64(p[ra, 1]), np.float64(p[ra, 2])
            bx, by, bz = np.float64(p[rb, 0]), np.float64(p[rb, 1]), np.float64(p[rb, 2])
            dx, dy, dz = bx - ax, by - ay, bz - az
            smooth_edge = smooth[lo] and smooth[hi]
            da = (dx * gn[lo, 0] + dy * gn[lo, 1]) + dz * gn[lo, 2]
            db = (dx * gn[hi, 0] + dy * gn[hi, 1]) + dz * gn[hi, 2]
            mid = ((ax + bx) * 0.5, (ay + by) * 0.5, (az + bz) * 0.5)
            for k in range(3):
                c = -0.125 * (da * gn[lo, k] - db * gn[hi, k]) if smooth_edge else 0.0
                pos[nv + e, k] = mid[k] + c
    out_n = None
    if normals is not None:
        out_n = np.empty((nv + ne, 3), np.float32)
        out_n[:nv] = normals
        for e in range(ne):
            a, b = elo[e], ehi[e]
            x0, y0, z0 = np.float64(normals[a, 0]), np.float64(normals[a, 1]), np.float64(normals[a, 2])
            x, y, z = x0 + normals[b, 0], y0 + normals[b, 1], z0 + normals[b, 2]
            ln = _norm3(x, y, z)
            if np.isfinite(ln) and ln > 1e-12:
                x, y, z = x / ln, y / ln, z / ln
            else:
                x, y, z = x0, y0, z0                     # opposite normals: keep the lower one
            out_n[nv + e, 0] = x
            out_n[nv + e, 1] = y
            out_n[nv + e, 2] = z
    out_uv = None if uvs is None else _mid_attr(uvs, elo, ehi)
    out_c = None if colors is None else _mid_attr(colors, elo, ehi)
    f = np.empty((4 * nf, 3), np.int32)
    for i in range(nf):
        a, b, c = faces[i, 0], faces[i, 1], faces[i, 2]
        ab, bc, ca = nv + eid[3 * i], nv + eid[3 * i + 1], nv + eid[3 * i + 2]
        f[4 * i, 0], f[4 * i, 1], f[4 * i, 2] = a, ab, ca
        f[4 * i + 1, 0], f[4 * i + 1, 1], f[4 * i + 1, 2] = ab, b, bc
        f[4 * i + 2, 0], f[4 * i + 2, 1], f[4 * i + 2, 2] = ca, bc, c
        f[4 * i + 3, 0], f[4 * i + 3, 1], f[4 * i + 3, 2] = ab, bc, ca
    return pos, f, out_n, out_uv, out_c


@njit(**OPTS)
def _mid_attr(a, elo, ehi):
    nv, w = a.shape
    ne = elo.shape[0]
    out = np.empty((nv + ne, w), np.float32)
    out[:nv] = a
    for e in range(ne):
        for k in range(w):
            out[nv + e, k] = (np.float64(a[elo[e], k]) + np.float64(a[ehi[e], k])) * 0.5
    return out


def subdivide(mesh: Mesh, levels: int = 1, curved: bool = False) -> Mesh:
    """tessellate.subdivide (the oracle, same arguments and bytes) in a kernel per level; meshes
    whose result stays under MIN_WORK triangles go to the oracle."""
    if isinstance(levels, bool) or int(levels) != levels or levels < 0:
        return tessellate.subdivide(mesh, levels, curved)      # its error message
    if mesh.triangle_count * 4 ** int(levels) < MIN_WORK:
        return tessellate.subdivide(mesh, levels, curved)
    for _ in range(int(levels)):
        args = [np.ascontiguousarray(mesh.positions, F32),
                np.ascontiguousarray(mesh.faces, np.int64)]
        args += [None if a is None else np.ascontiguousarray(a, F32)
                 for a in (mesh.normals, mesh.uvs, mesh.colors)]
        pos, f, n, uv, c = jit.call("prep_subdivide", _subdivide_level, *args, bool(curved))
        mesh = Mesh(pos, f, n, uv, c, mesh.name)
    return mesh


@njit(**OPTS)
def _group_normals(rp, gf, ng, fb):
    """tessellate._group_normals (area weighting) then _fallback_normals' choice (fb: the
    fallback normal per group) for groups without a usable face normal."""
    acc = np.zeros((ng, 3))
    for f in range(gf.shape[0]):
        i0, i1, i2 = gf[f, 0], gf[f, 1], gf[f, 2]
        ax, ay, az = rp[i1, 0] - rp[i0, 0], rp[i1, 1] - rp[i0, 1], rp[i1, 2] - rp[i0, 2]
        bx, by, bz = rp[i2, 0] - rp[i0, 0], rp[i2, 1] - rp[i0, 1], rp[i2, 2] - rp[i0, 2]
        cx = ay * bz - az * by
        cy = az * bx - ax * bz
        cz = ax * by - ay * bx
        if not (np.isfinite(cx) and np.isfinite(cy) and np.isfinite(cz)):
            cx, cy, cz = 0.0, 0.0, 0.0
        for k in range(3):
            q = gf[f, k]
            acc[q, 0] += cx
            acc[q, 1] += cy
            acc[q, 2] += cz
    out = np.empty((ng, 3))
    for q in range(ng):
        ln = _norm3(acc[q, 0], acc[q, 1], acc[q, 2])
        if np.isfinite(ln) and ln > 0:
            for k in range(3):
                out[q, k] = acc[q, k] / ln
        else:
            for k in range(3):
                out[q, k] = fb[q, k]
    return out


@njit(**OPTS)
def _fallbacks(normals, g, ng):
    """tessellate._fallback_normals' fallback per group: the mean of the mesh normals, else
    (0, 1, 0) (normals None: always (0, 1, 0))."""
    fb = np.zeros((ng, 3))
    fb[:, 1] = 1.0
    if normals is not None:
        acc = np.zeros((ng, 3))
        for i in range(g.shape[0]):
            for k in range(3):
                acc[g[i], k] += np.float64(normals[i, k])
        for q in range(ng):
            ln = _norm3(acc[q, 0], acc[q, 1], acc[q, 2])
            if np.isfinite(ln) and ln > 0:
                for k in range(3):
                    fb[q, k] = acc[q, k] / ln
    return fb


# height maps: nearest and bilinear only (vertices have no screen footprint)
FILTER_CODES = {"nearest": FILTER_NEAREST, "bilinear": FILTER_BILINEAR}
WRAP_CODES = {"repeat": WRAP_REPEAT, "clamp": WRAP_CLAMP, "mirror": WRAP_MIRROR}


@njit(**OPTS)
def _wrap_index(i, n, wrap):
    """sampler._wrap_index of one texel index (any i: Python's modulo, as np.mod)."""
    if wrap == WRAP_REPEAT:
        return i % n
    if wrap == WRAP_MIRROR:
        m = i % (2 * n)
        return m if m < n else 2 * n - 1 - m
    return min(max(i, 0), n - 1)


@njit(**OPTS)
def _reduced(t, wrap):
    """sampler._safe then sampler._reduce of one coordinate (float64)."""
    if not np.isfinite(t):
        t = 0.0
    if wrap == WRAP_REPEAT:
        return t - np.floor(t)
    if wrap == WRAP_MIRROR:
        return t - 2.0 * np.floor(t * 0.5)
    return min(max(t, -1.0), 2.0)


@njit(**OPTS)
def _heights(img, uv, filt, wrap):
    """sampler.sample_reference(img, u, v, nearest | bilinear, wrap)[..., 0] at each row of uv:
    the same float64 operations in the same order (img (H, W) float32)."""
    hh = img.shape[0]
    ww = img.shape[1]
    out = np.empty(uv.shape[0])
    for i in range(uv.shape[0]):
        u = _reduced(np.float64(uv[i, 0]), wrap)
        v = _reduced(np.float64(uv[i, 1]), wrap)
        if filt == FILTER_NEAREST:
            col = _wrap_index(np.int64(np.floor(u * ww)), ww, wrap)
            row = hh - 1 - _wrap_index(np.int64(np.floor(v * hh)), hh, wrap)
            out[i] = np.float64(img[row, col])
            continue
        x = u * ww - 0.5
        y = v * hh - 0.5
        x0 = np.floor(x)
        y0 = np.floor(y)
        fx = x - x0
        fy = y - y0
        c0 = _wrap_index(np.int64(x0), ww, wrap)
        c1 = _wrap_index(np.int64(x0) + 1, ww, wrap)
        r0 = hh - 1 - _wrap_index(np.int64(y0), hh, wrap)
        r1 = hh - 1 - _wrap_index(np.int64(y0) + 1, hh, wrap)
        out[i] = ((((1 - fx) * (1 - fy)) * np.float64(img[r0, c0])
                   + (fx * (1 - fy)) * np.float64(img[r0, c1]))
                  + ((1 - fx) * fy) * np.float64(img[r1, c0])) + (fx * fy) * np.float64(img[r1, c1])
    return out


@njit(**OPTS)
def _displace(p, faces, h, scale, midlevel, normals, himg, uv, codes):
    """tessellate.displace's arrays (area weighting) -> (positions, normals, seam groups,
    groups, largest displacement, heights). h None: the heights are sampled here from the
    height map himg at uv (codes: filter, wrap; see _heights)."""
    nv = p.shape[0]
    if h is None:
        h = _heights(himg, uv, codes[0], codes[1])
    g, rep, ng = _weld(p)
    count = np.zeros(ng, np.int64)
    hsum = np.zeros(ng)
    for i in range(nv):
        count[g[i]] += 1
        hsum[g[i]] += h[i]
    rp = np.empty((ng, 3))
    for q in range(ng):
        for k in range(3):
            rp[q, k] = p[rep[q], k]
    gf = np.empty(faces.shape, np.int64)
    for f in range(faces.shape[0]):
        for k in range(3):
            gf[f, k] = g[faces[f, k]]
    fb = _fallbacks(normals, g, ng)
    n = _group_normals(rp, gf, ng, fb)
    newp = np.empty((ng, 3), np.float32)
    moved = 0.0
    for q in range(ng):
        s = scale * (hsum[q] / count[q] - midlevel)
        for k in range(3):
            newp[q, k] = rp[q, k] + s * n[q, k]
        m = _norm3(np.float64(newp[q, 0]) - rp[q, 0], np.float64(newp[q, 1]) - rp[q, 1],
                   np.float64(newp[q, 2]) - rp[q, 2])
        moved = m if (m > moved or np.isnan(m)) and not np.isnan(moved) else moved
    n2 = _group_normals(newp.astype(np.float64), gf, ng, fb)
    pos = np.empty((nv, 3), np.float32)
    nrm = np.empty((nv, 3), np.float32)
    for i in range(nv):
        for k in range(3):
            pos[i, k] = newp[g[i], k]
            nrm[i, k] = n2[g[i], k]
    seams = 0
    for q in range(ng):
        if count[q] > 1:
            seams += 1
    return pos, nrm, seams, ng, moved, h


def displace(mesh: Mesh, height_fn, scale: float, midlevel: float = 0.0, weighting: str = "area",
             height_map=None):
    """tessellate.displace (the oracle: same arguments, bytes and info) with its welding and
    normals in a kernel; "max" weighting, small meshes and bad arguments go to the oracle.
    height_map (image (H, W) float32, filter, wrap): height_fn is sampler.sample_reference of
    that image, which the kernel then does itself (nearest and bilinear)."""
    nv = mesh.positions.shape[0]
    if weighting != "area" or mesh.uvs is None or nv < MIN_WORK:
        return tessellate.displace(mesh, height_fn, scale, midlevel, weighting)
    scale, midlevel = float(scale), float(midlevel)
    if not (np.isfinite(scale) and np.isfinite(midlevel)):
        return tessellate.displace(mesh, height_fn, scale, midlevel, weighting)
    himg, uv, codes = np.zeros((1, 1), F32), np.zeros((0, 2)), np.zeros(2, np.int64)
    h = None
    if height_map is not None and height_map[1] in FILTER_CODES and height_map[2] in WRAP_CODES \
            and np.ndim(height_map[0]) == 2 and np.size(height_map[0]):
        himg = np.ascontiguousarray(height_map[0], F32)
        uv = np.ascontiguousarray(mesh.uvs, np.float64)      # as the oracle reads them
        codes = np.array([FILTER_CODES[height_map[1]], WRAP_CODES[height_map[2]]], np.int64)
    else:
        h = np.asarray(height_fn(mesh.uvs.astype(np.float64)), dtype=np.float64)
        if h.shape != (nv,) and h.size == nv:
            h = h.reshape(-1)
        if h.shape != (nv,) or not np.isfinite(h).all():
            return tessellate.displace(mesh, lambda uv: h, scale, midlevel, weighting)  # its error
        h = np.ascontiguousarray(h)
    normals = None if mesh.normals is None else np.ascontiguousarray(mesh.normals, F32)
    pos, nrm, seams, ng, moved, h = jit.call(
        "prep_displace", _displace, np.ascontiguousarray(mesh.positions, F32),
        np.ascontiguousarray(mesh.faces, np.int64), h, scale, midlevel, normals, himg, uv, codes)
    if not np.isfinite(h).all():
        return tessellate.displace(mesh, lambda uv: h, scale, midlevel, weighting)      # its error
    out = Mesh(pos, mesh.faces.copy(), nrm, mesh.uvs.copy(),
               None if mesh.colors is None else mesh.colors.copy(), mesh.name)
    info = {"vertices": int(nv), "triangles": int(mesh.faces.shape[0]),
            "welded_vertices": int(ng), "seam_groups": int(seams),
            "max_displacement": float(moved) if ng else 0.0,
            "height_min": float(h.min()) if nv else 0.0,
            "height_max": float(h.max()) if nv else 0.0}
    return out, info
