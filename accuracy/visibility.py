"""Exact light visibility: a ray from each shading point to the light, tested against every
triangle with the exact (float64) Möller-Trumbore ray-triangle test - the reference the shadow
maps are measured against (lit/shadowed state per sample) and the shading of the reference image.

Points are taken in chunks of nearby points (sorted along a Morton curve of their positions);
per chunk only the triangles that can meet one of its segments are tested: their bounding box
meets the bounding box of the chunk's segments, and their projection seen from the light (along
the direction of a directional light; through the position of a point or spot light onto a plane
facing the chunk) meets the projection of the chunk's points - a segment towards the light
projects to its point. Both tests are conservative (a margin, and a triangle reaching behind
the light's plane is always kept), so the answer is that of testing every triangle.
A hit counts when it lies strictly between the point and the light: t in (eps, t_light - eps)
(eps relative to the scene's size), and never on the point's own triangle, so a surface does not
shadow itself at its own point; a directional light's segment runs to the far side of the scene.
"""
from __future__ import annotations

import numpy as np

EPS_REL = 1e-7            # hits nearer than this share of the scene's size to either end ignored
CHUNK = 512               # points per chunk (spatially sorted: small chunks cull tightly)
CONE_COS = 0.5            # light-space culling when a chunk's directions lie within 60 deg
PAIRS = 1 << 22           # point x triangle pairs tested at once (memory bound)


def _segments(light, pts, size):
    """(direction (n, 3), length (n,)) from each point towards the light (its type's towards();
    a light at infinity: to the far side of the scene)."""
    return light.towards(pts, 4.0 * size + 1.0)


def occluded(light, points, positions, faces, own=None) -> np.ndarray:
    """(n,) bool: the segment from points[i] to the light crosses a triangle (positions (V, 3),
    faces (F, 3)); own[i]: the point's own triangle (skipped), or None."""
    pts = np.asarray(points, np.float64).reshape(-1, 3)
    P = np.asarray(positions, np.float64)
    tri = P[np.asarray(faces, np.int64)]                       # (F, 3, 3)
    v0 = tri[:, 0]
    e1 = tri[:, 1] - v0
    e2 = tri[:, 2] - v0
    tlo, thi = tri.min(axis=1), tri.max(axis=1)
    size = float(np.linalg.norm(P.max(axis=0) - P.min(axis=0))) if len(P) else 1.0
    eps = EPS_REL * max(size, 1e-30) + 1e-12
    out = np.zeros(len(pts), bool)
    own = None if own is None else np.asarray(own, np.int64)
    order = _morton_order(pts)
    for c0 in range(0, len(pts), CHUNK):
        sel = order[c0:c0 + CHUNK]
        p = pts[sel]
        d, ln = _segments(light, p, size)
        ends = p + d * ln[:, None]
        lo = np.minimum(p.min(axis=0), ends.min(axis=0)) - eps
        hi = np.maximum(p.max(axis=0), ends.max(axis=0)) + eps
        keep = ((tlo <= hi) & (thi >= lo)).all(axis=1)
        keep &= _seen_from_light(light, p, d, tri)
        cand = np.flatnonzero(keep)
        if cand.size == 0:
            continue
        hit = np.zeros(len(p), bool)
        step = max(1, PAIRS // max(len(p), 1))
        for k0 in range(0, cand.size, step):
            ci = cand[k0:k0 + step]
            a, b, o = e1[ci][None], e2[ci][None], v0[ci][None]    # (1, T, 3)
            dd = d[:, None, :]                                    # (n, 1, 3)
            pv = np.cross(dd, b)
            det = (a * pv).sum(axis=2)
            ok = np.abs(det) > 1e-300
            inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
            tv = p[:, None, :] - o
            u = (tv * pv).sum(axis=2) * inv
            qv = np.cross(tv, a)
            v = (dd * qv).sum(axis=2) * inv
            t = (b * qv).sum(axis=2) * inv
            h = ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > eps) & (t < ln[:, None] - eps)
            if own is not None:
                h &= ci[None, :] != own[sel][:, None]
            hit |= h.any(axis=1)
        out[sel] = hit
    return out


def _morton_order(pts) -> np.ndarray:
    """Indices of the points along a Z-order curve of their positions (10 bits per axis), so that
    a chunk of consecutive indices is a compact patch of the scene."""
    if len(pts) == 0:
        return np.zeros(0, np.int64)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    q = ((pts - lo) / np.maximum(hi - lo, 1e-300) * 1023.0).astype(np.int64).clip(0, 1023)
    code = np.zeros(len(pts), np.int64)
    for b in range(10):
        for a in range(3):
            code |= ((q[:, a] >> b) & 1) << (3 * b + a)
    return np.argsort(code, kind="stable")


def _frame(a):
    """Two unit vectors completing unit vector a to an orthonormal frame."""
    h = np.array([1.0, 0.0, 0.0]) if abs(a[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = np.cross(a, h)
    u /= np.linalg.norm(u)
    return u, np.cross(a, u)


def _seen_from_light(light, p, d, tri) -> np.ndarray:
    """(F,) bool, conservative: the triangle's projection seen from the light meets the chunk's
    points' projection (a segment from a point to the light projects to that point)."""
    if light.at_infinity:                             # parallel rays, along its direction
        a = d[0]
        u, v = _frame(a)
        tp = np.stack([tri @ u, tri @ v], axis=2)                    # (F, 3, 2)
        pp = np.stack([p @ u, p @ v], axis=1)                        # (n, 2)
        front = (tri @ a).max(axis=1) >= (p @ a).min() - 1e-9 * (1.0 + np.abs(p @ a).max())
    else:
        a = d.mean(axis=0)
        na = np.linalg.norm(a)
        if not na > 0:
            return np.ones(len(tri), bool)
        a = -a / na                                                  # light -> the chunk
        if (-(d @ a)).min() < CONE_COS:
            return np.ones(len(tri), bool)                           # too wide a cone: no cull
        u, v = _frame(a)
        L = np.asarray(light.position, np.float64)
        q = tri - L
        z = q @ a                                                     # (F, 3)
        ahead = (z > 0).all(axis=1)
        zs = np.where(ahead[:, None], z, 1.0)
        tp = np.stack([(q @ u) / zs, (q @ v) / zs], axis=2)
        pq = p - L
        pz = pq @ a
        pp = np.stack([(pq @ u) / pz, (pq @ v) / pz], axis=1)
        # a triangle reaching the light's plane (z <= 0 at a vertex) is kept unless all of it
        # is behind: the segments run at z > 0 except at the light itself (t = length: no hit)
        behind = (z <= 0).all(axis=1)
    plo, phi = pp.min(axis=0), pp.max(axis=0)
    m = 1e-9 * (1.0 + np.abs(pp).max()) + 1e-12
    tlo, thi = tp.min(axis=1), tp.max(axis=1)
    meet = ((tlo <= phi + m) & (thi >= plo - m)).all(axis=1)
    if light.at_infinity:
        return meet & front
    return (meet & ahead) | (~ahead & ~behind)


def sample_points(prepared, vis, clip):
    """World positions (n, 3) float64 and triangles (n,) of the covered samples of a frame's
    visibility buffer (perspective-correct barycentrics recomputed in float64, as the float64
    oracle does), with their flat sample indices."""
    from rasterizer.oracle.shade import barycentrics
    from rasterizer.core.limits import SUBPIXEL
    from rasterizer.core.sample_patterns import sample_offsets
    H, W, S = vis.shape
    tid = vis.tri_id.reshape(-1)
    idx = np.flatnonzero(tid > 0).astype(np.int64)
    offs = sample_offsets(S)
    s = idx % S
    pix = idx // S
    sx = ((pix % W) * SUBPIXEL + offs[s, 0]) / float(SUBPIXEL)
    sy = ((pix // W) * SUBPIXEL + offs[s, 1]) / float(SUBPIXEL)
    tri = tid[idx].astype(np.int64) - 1
    b = barycentrics(clip, prepared.faces, tri, sx, sy, W, H)[0]
    pos = np.einsum("nk,nkc->nc", b, prepared.positions.astype(np.float64)[prepared.faces[tri]])
    return pos, tri, idx


def reaches(light, pos, normals) -> np.ndarray:
    """(n,) bool: the light arrives at the point at all (faces it: n·l > 0; inside a spot's
    outer cone) - the samples whose lit/shadowed state matters."""
    d, _ = _segments(light, pos, 1.0)
    return ((normals * d).sum(axis=1) > 0) & light.reaches(d)


def lit_states(renderer, frame) -> list:
    """Per shadowed light of a rendered frame (rendered with visibility=True): a dict with the
    light, `reached` (the light arrives at the sample at all: reaches()), `map_lit` (the shadow
    map's answer: lit share of the taps >= 1/2, lighting's lookup in float64 NumPy,
    reference_shade.shadow_factor, on the renderer's own maps) and `exact_lit` (no triangle
    between the sample and the light: occluded()), over the frame's covered samples, plus
    `pos` and `index` (flat sample index)."""
    from rasterizer.oracle.shade import shadow_factor
    p = renderer.prepared
    sm = renderer.shadow_maps
    if sm is None:
        return []
    view, proj, _ = renderer.matrices(frame.camera)
    clip = renderer.clip_coords(proj @ view)
    pos, tri, idx = sample_points(p, frame.visibility, clip)
    fn = p.face_normals.astype(np.float64)[tri]
    table, smap, sinfo = sm.out
    out = []
    for j, light in enumerate(renderer.scene.lights.all()):
        if light.shadow is None:
            continue
        d, _ = _segments(light, pos, 1.0)
        cos_t = np.abs((fn * d).sum(axis=1))
        n_sign = np.where((fn * (np.asarray(frame.camera.eye, float) - pos)).sum(axis=1) >= 0,
                          1.0, -1.0)[:, None]          # the side of the surface the camera sees
        out.append({"light": light, "reached": reaches(light, pos, fn * n_sign),
                    "map_lit": shadow_factor(pos, cos_t, table[j], smap, sinfo) >= 0.5,
                    "exact_lit": ~occluded(light, pos, p.positions, p.faces, own=tri),
                    "pos": pos, "index": idx})
    return out


def wrong_share(states) -> float:
    """Share of the light-reached samples (over every shadowed light) whose lit/shadowed state
    differs from the exact ray cast."""
    n = sum(int(s["reached"].sum()) for s in states)
    bad = sum(int((s["reached"] & (s["map_lit"] != s["exact_lit"])).sum()) for s in states)
    return bad / n if n else 0.0


# ---------------------------------------------------------------------------------------------
# Many segments at once (the area light's Monte Carlo reference): a bounding volume hierarchy
# over the triangles, traversed per segment in float64 with the same Möller-Trumbore test and the
# same hit rule as occluded() (t in (eps, length - eps), the point's own triangle skipped). The
# hierarchy only decides which triangles are tested (a box is entered when the segment meets
# it, widened by eps), so the answer is that of testing every triangle.
# ---------------------------------------------------------------------------------------------
LEAF = 4                  # triangles per leaf


def build_bvh(positions, faces):
    """(lo (N, 3), hi (N, 3), node (N, 3) int64: [left child, start, count] with count > 0 a
    leaf of order[start:start + count], else children left and left + 1..., order, triangles
    (F, 3, 3) float64): median splits along the widest axis of the centroids."""
    tri = np.asarray(positions, np.float64)[np.asarray(faces, np.int64)].reshape(-1, 3, 3)
    cen = tri.mean(axis=1)
    tlo, thi = tri.min(axis=1), tri.max(axis=1)
    order = np.arange(len(tri), dtype=np.int64)
    lo, hi, node = [], [], []
    stack = [(0, len(tri), -1, 0)]        # (start, end, parent, which child)
    while stack:
        s, e, parent, which = stack.pop()
        i = len(node)
        if parent >= 0 and which == 0:
            node[parent][0] = i
        idx = order[s:e]
        lo.append(tlo[idx].min(axis=0) if e > s else np.zeros(3))
        hi.append(thi[idx].max(axis=0) if e > s else np.zeros(3))
        if e - s <= LEAF:
            node.append([-1, s, e - s])
            continue
        c = cen[idx]
        ax = int(np.argmax(c.max(axis=0) - c.min(axis=0)))
        mid = (e - s) // 2
        part = np.argpartition(c[:, ax], mid)
        order[s:e] = idx[part]
        node.append([-1, s, 0])
        # the right child is pushed first, so the left one is built next (index i + 1)
        stack.append((s + mid, e, i, 1))
        stack.append((s, s + mid, i, 0))
    node = np.array(node, np.int64).reshape(-1, 3)
    right = np.full(len(node), -1, np.int64)
    # the right child of node i: the node built after all of its left subtree (sizes known)
    size = np.ones(len(node), np.int64)
    for i in range(len(node) - 1, -1, -1):
        if node[i, 2] == 0:
            size[i] += size[i + 1] + size[i + 1 + size[i + 1]]
            right[i] = i + 1 + size[i + 1]
    node[:, 0] = np.where(node[:, 2] == 0, right, -1)
    return (np.array(lo).reshape(-1, 3), np.array(hi).reshape(-1, 3), node, order,
            np.ascontiguousarray(tri))


def segments_blocked(bvh, points, targets, eps, own=None, pair=None):
    """(n, N) bool: the segment from points[i] to targets[s] crosses a triangle strictly inside
    it (t in (eps, |y - x| - eps)), never the point's own triangle own[i]."""
    from accuracy.raycast import blocked_kernel
    lo, hi, node, order, tri = bvh
    pts = np.ascontiguousarray(points, np.float64).reshape(-1, 3)
    tg = np.ascontiguousarray(targets, np.float64).reshape(-1, 3)
    own = (np.full(len(pts), -1, np.int64) if own is None
           else np.ascontiguousarray(own, np.int64))
    out = np.zeros((len(pts), len(tg)), np.bool_)
    if len(tri) and len(pts) and len(tg):
        blocked_kernel(lo, hi, node, order, tri, pts, tg, float(eps), own, out)
    return out
