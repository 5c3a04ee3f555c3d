"""The float64 ray-cast kernel of accuracy.visibility.segments_blocked: per (point, target)
segment a walk of the bounding volume hierarchy with an explicit stack, the slab test against
each box (widened by eps) and the exact Möller-Trumbore test (float64, no fastmath) against the
triangles of the leaves it reaches - the same test and hit rule as accuracy.visibility.occluded,
which tests every triangle (tests/test_area_shadow.py compares the two)."""
from rasterizer.core import env as _env  # noqa: F401

import math
from typing import NamedTuple

import numpy as np
from numba import njit, prange

STACK = 64                # the hierarchy's depth is ~log2(F / 4): 64 holds any mesh


@njit(cache=True)
def _box_hit(lo, hi, i, px, py, pz, ix, iy, iz, tmax, eps):
    t0 = -eps
    t1 = tmax + eps
    for a in range(3):
        p = px if a == 0 else (py if a == 1 else pz)
        inv = ix if a == 0 else (iy if a == 1 else iz)
        l = lo[i, a] - eps
        h = hi[i, a] + eps
        if math.isinf(inv):
            if p < l or p > h:
                return False
            continue
        ta = (l - p) * inv
        tb = (h - p) * inv
        if ta > tb:
            ta, tb = tb, ta
        t0 = max(t0, ta)
        t1 = min(t1, tb)
        if t0 > t1:
            return False
    return True


class Hierarchy(NamedTuple):
    """The bounding volume hierarchy blocked_kernel walks (accuracy.visibility.build_bvh)."""
    lo: np.ndarray       # (N, 3) float64 box minima
    hi: np.ndarray       # (N, 3) float64 box maxima
    node: np.ndarray     # (N, 3) int64 right child, start in order, count (0: an inner node)
    order: np.ndarray    # (F,) int64 the leaves' triangles
    tri: np.ndarray      # (F, 3, 3) float64 the triangles' corners


@njit(cache=True)
def _segment(bvh, p, q, eps, own, stack):
    """Whether the segment p -> q (3-tuples) crosses a triangle other than `own`."""
    lo, hi, node, order, tri = bvh
    px, py, pz = p
    qx, qy, qz = q
    dx, dy, dz = qx - px, qy - py, qz - pz
    ln = math.sqrt(dx * dx + dy * dy + dz * dz)
    if not ln > 0.0:
        return False
    dx, dy, dz = dx / ln, dy / ln, dz / ln
    ix = 1.0 / dx if dx != 0.0 else math.inf
    iy = 1.0 / dy if dy != 0.0 else math.inf
    iz = 1.0 / dz if dz != 0.0 else math.inf
    sp = 0
    stack[0] = 0
    sp = 1
    while sp > 0:
        sp -= 1
        i = stack[sp]
        if not _box_hit(lo, hi, i, px, py, pz, ix, iy, iz, ln, eps):
            continue
        cnt = node[i, 2]
        if cnt == 0:
            stack[sp] = i + 1
            stack[sp + 1] = node[i, 0]
            sp += 2
            continue
        for k in range(node[i, 1], node[i, 1] + cnt):
            f = order[k]
            if f == own:
                continue
            v0x, v0y, v0z = tri[f, 0, 0], tri[f, 0, 1], tri[f, 0, 2]
            e1x, e1y, e1z = tri[f, 1, 0] - v0x, tri[f, 1, 1] - v0y, tri[f, 1, 2] - v0z
            e2x, e2y, e2z = tri[f, 2, 0] - v0x, tri[f, 2, 1] - v0y, tri[f, 2, 2] - v0z
            pvx = dy * e2z - dz * e2y
            pvy = dz * e2x - dx * e2z
            pvz = dx * e2y - dy * e2x
            det = e1x * pvx + e1y * pvy + e1z * pvz
            if not abs(det) > 1e-300:
                continue
            inv = 1.0 / det
            tvx, tvy, tvz = px - v0x, py - v0y, pz - v0z
            u = (tvx * pvx + tvy * pvy + tvz * pvz) * inv
            qvx = tvy * e1z - tvz * e1y
            qvy = tvz * e1x - tvx * e1z
            qvz = tvx * e1y - tvy * e1x
            v = (dx * qvx + dy * qvy + dz * qvz) * inv
            t = (e2x * qvx + e2y * qvy + e2z * qvz) * inv
            if u >= 0.0 and v >= 0.0 and u + v <= 1.0 and t > eps and t < ln - eps:
                return True
    return False


@njit(cache=True, parallel=True)
def blocked_kernel(lo, hi, node, order, tri, pts, targets, eps, own, out):
    """out[i, s] <- the segment pts[i] -> targets[s] is blocked (see the module docstring)."""
    n = pts.shape[0]
    bvh = Hierarchy(lo, hi, node, order, tri)
    for i in prange(n):
        stack = np.empty(STACK, np.int64)
        for s in range(targets.shape[0]):
            out[i, s] = _segment(bvh, (pts[i, 0], pts[i, 1], pts[i, 2]),
                                 (targets[s, 0], targets[s, 1], targets[s, 2]), eps, own[i], stack)
