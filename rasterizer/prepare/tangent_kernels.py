"""Tangent frames in compiled code: tangents.compute_tangents (the oracle) as one Numba kernel,
giving the same bytes and counts (tests/test_tangent_kernels.py compares them bit for bit).

Bit-identity holds because every float64 operation of the oracle is done in its order (no
fastmath, so LLVM neither reorders nor fuses into FMAs): np.bincount accumulates in index order,
which the serial corner loop repeats; a row's np.linalg.norm is sqrt((x² + y²) + z²), a row's
einsum "ij,ij->i" ((x0·y0 + x1·y1) + x2·y2), np.cross (a1·b2 − a2·b1, a2·b0 − a0·b2, a0·b1 − a1·b0),
np.hypot libm's hypot. The kernel is serial: the sums are sequential by definition, and the
heaviest shipped mesh (a 4.7k-vertex sphere) takes ~1 ms; meshes under MIN_WORK
vertices go to the oracle (loading the cached kernel, 30-40 ms inside a Renderer() on the loaded
2-core machine, costs more than NumPy takes for them: 50 ms for 4.7k vertices there).
"""
from __future__ import annotations

import numpy as np
from numba import njit

from rasterizer.core import jit
from rasterizer.prepare import tangents as oracle
from rasterizer.prepare.tangents import AREA_SIN_EPS, FALLBACK_REL_EPS, UV_SIN_EPS, TangentResult

OPTS = {"cache": True, "error_model": "numpy", "nogil": True}
#: below this many vertices the NumPy oracle runs (same bytes)
MIN_WORK = 10_000


@njit(**OPTS)
def _norm3(x, y, z):
    return np.sqrt((x * x + y * y) + z * z)


@njit(**OPTS)
def _tangents(p, uv, f, nrm):
    """compute_tangents' arrays -> (tangents (V, 4) float32, degenerate, fallback, repaired)."""
    nv = p.shape[0]
    nf = f.shape[0]
    T = np.zeros((nv, 3))
    B = np.zeros((nv, 3))
    G = np.zeros((nv, 3))
    wsum = np.zeros(nv)
    degenerate = 0
    for i in range(nf):
        i0, i1, i2 = f[i, 0], f[i, 1], f[i, 2]
        e1 = (p[i1, 0] - p[i0, 0], p[i1, 1] - p[i0, 1], p[i1, 2] - p[i0, 2])
        e2 = (p[i2, 0] - p[i0, 0], p[i2, 1] - p[i0, 1], p[i2, 2] - p[i0, 2])
        x1, y1 = uv[i1, 0] - uv[i0, 0], uv[i1, 1] - uv[i0, 1]
        x2, y2 = uv[i2, 0] - uv[i0, 0], uv[i2, 1] - uv[i0, 1]
        det = x1 * y2 - x2 * y1
        c0 = e1[1] * e2[2] - e1[2] * e2[1]
        c1 = e1[2] * e2[0] - e1[0] * e2[2]
        c2 = e1[0] * e2[1] - e1[1] * e2[0]
        two_area = _norm3(c0, c1, c2)
        ok = (np.isfinite(det) and abs(det) > UV_SIN_EPS * np.hypot(x1, y1) * np.hypot(x2, y2)
              and np.isfinite(two_area)
              and two_area > AREA_SIN_EPS * _norm3(e1[0], e1[1], e1[2]) * _norm3(e2[0], e2[1], e2[2]))
        sd = det if ok else 1.0
        t0, t1, t2 = ((e1[0] * y2 - e2[0] * y1) / sd, (e1[1] * y2 - e2[1] * y1) / sd,
                      (e1[2] * y2 - e2[2] * y1) / sd)
        b0, b1, b2 = ((e2[0] * x1 - e1[0] * x2) / sd, (e2[1] * x1 - e1[1] * x2) / sd,
                      (e2[2] * x1 - e1[2] * x2) / sd)
        lt = _norm3(t0, t1, t2)
        lb = _norm3(b0, b1, b2)
        ok = ok and np.isfinite(lt) and lt > 0 and np.isfinite(lb) and lb > 0
        if ok:
            area = 0.5 * two_area
            t0, t1, t2 = t0 / lt * area, t1 / lt * area, t2 / lt * area
            b0, b1, b2 = b0 / lb * area, b1 / lb * area, b2 / lb * area
        else:
            degenerate += 1
            area = 0.0
            t0, t1, t2 = 0.0, 0.0, 0.0
            b0, b1, b2 = 0.0, 0.0, 0.0
        if not (np.isfinite(two_area) and two_area > 0):
            c0, c1, c2 = 0.0, 0.0, 0.0
        for k in range(3):
            v = f[i, k]
            T[v, 0] += t0
            T[v, 1] += t1
            T[v, 2] += t2
            B[v, 0] += b0
            B[v, 1] += b1
            B[v, 2] += b2
            G[v, 0] += c0
            G[v, 1] += c1
            G[v, 2] += c2
            wsum[v] += area
    out = np.empty((nv, 4), np.float32)
    fallback = 0
    repaired = 0
    for v in range(nv):
        nx, ny, nz = nrm[v, 0], nrm[v, 1], nrm[v, 2]
        ln = _norm3(nx, ny, nz)
        if np.isfinite(ln) and ln > 0:
            nx, ny, nz = nx / ln, ny / ln, nz / ln
        else:
            repaired += 1
            lg = _norm3(G[v, 0], G[v, 1], G[v, 2])
            if np.isfinite(lg) and lg > 0:
                nx, ny, nz = G[v, 0] / lg, G[v, 1] / lg, G[v, 2] / lg
            else:
                nx, ny, nz = 0.0, 1.0, 0.0
        d = (nx * T[v, 0] + ny * T[v, 1]) + nz * T[v, 2]
        tx, ty, tz = T[v, 0] - nx * d, T[v, 1] - ny * d, T[v, 2] - nz * d
        tl = _norm3(tx, ty, tz)
        if np.isfinite(tl) and tl > FALLBACK_REL_EPS * wsum[v] and tl > 0:
            tx, ty, tz = tx / tl, ty / tl, tz / tl
        else:                                # tangents.frame_from_normal(n)[0]
            fallback += 1
            s = np.copysign(1.0, nz)
            a = -1.0 / (s + nz)
            tx, ty, tz = 1.0 + s * nx * nx * a, s * (nx * ny * a), -s * nx
        cx = ny * tz - nz * ty
        cy = nz * tx - nx * tz
        cz = nx * ty - ny * tx
        hand = (cx * B[v, 0] + cy * B[v, 1]) + cz * B[v, 2]
        out[v, 0] = tx
        out[v, 1] = ty
        out[v, 2] = tz
        out[v, 3] = -1.0 if hand < 0 else 1.0
    return out, degenerate, fallback, repaired


def compute_tangents(positions, normals, uvs, faces) -> TangentResult:
    """tangents.compute_tangents (the oracle: same arguments, bytes, counts and errors) in a
    kernel; meshes under MIN_WORK vertices, and bad input, go to the oracle."""
    p = np.asarray(positions, dtype=np.float64)
    nv = p.shape[0] if p.ndim == 2 else 0
    uv = np.asarray(uvs, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    nrm = (np.asarray(normals, dtype=np.float64) if normals is not None else np.zeros((nv, 3)))
    if (nv < MIN_WORK or p.shape[1:] != (3,) or uv.shape != (nv, 2) or nrm.shape != (nv, 3)
            or (f.size and (f.min() < 0 or f.max() >= nv))):
        return oracle.compute_tangents(positions, normals, uvs, faces)
    out, degenerate, fallback, repaired = jit.call(
        "prep_tangents", _tangents, np.ascontiguousarray(p), np.ascontiguousarray(uv),
        np.ascontiguousarray(f), np.ascontiguousarray(nrm))
    return TangentResult(out, int(degenerate), int(fallback), int(repaired))
