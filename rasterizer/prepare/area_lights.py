"""Rectangle area lights in float64 NumPy: the LTC table, the soft shadow's map views, and the
twin of rasterizer.tiles.area_light's kernel (the float64 oracle and the tests use it); the
light-table row is AreaLight.pack (rasterizer.scene.lights).

The formulas are those of rasterizer.tiles.area_light's docstring: the horizon-clipped polygon's
Lambert integral for the diffuse term, the linearly transformed cosine of the Blinn-Phong lobe
(table: rasterizer.prepare.ltc_fit, shipped as data/ltc_blinn_phong.npz) for the specular one. NumPy only.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from rasterizer.core.limits import AREA_SHADOW_MAX_TAN, SHADOW_MARGIN

TABLE_FILE = Path(__file__).resolve().parents[1] / "data" / "ltc_blinn_phong.npz"


def load_table():
    """(ltc (NT, NP, 5) float64 with log(norm) in column 4, theta_max, p_max)."""
    with np.load(TABLE_FILE) as z:
        t = np.array(z["ltc"], np.float64)
        theta_max, p_max = float(z["theta_max"]), float(z["p_max"])
    t[:, :, 4] = np.log(np.maximum(t[:, :, 4], 1e-300))
    return np.ascontiguousarray(t), theta_max, p_max


LTC, THETA_MAX, P_MAX = load_table()     # a global: frozen into the kernel (hashed by _env)
NT, NP_ = LTC.shape[0], LTC.shape[1]


def map_views(light, lo, hi, reach=2) -> list:
    """The soft shadow's maps for scene bounds lo, hi: [(eye, axis, up, tan of the half field
    of view)], in the kernel's order (rasterizer.tiles.area_light.soft_pass): the centres
    of the n x n cells of the rectangle, cell (a, b) at index a·n + b, looking along the normal
    (then along -normal for the back side of a two-sided light). Each map's square field of
    view is fitted to the bounds' corners in front of its plane (plus `reach` texels for the
    filter), at most limits.AREA_SHADOW_MAX_TAN: a point seen further off the normal is lit."""
    n = int(light.shadow.maps)
    res = int(light.shadow.resolution)
    nl, ew, eh = light.frame()
    c = np.asarray(light.position, np.float64)
    hw, hh = 0.5 * float(light.size[0]) * ew, 0.5 * float(light.size[1]) * eh
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                        for z in (lo[2], hi[2])], np.float64)
    size = float(np.linalg.norm(np.asarray(hi, np.float64) - lo))
    out = []
    for axis in ([nl, -nl] if light.two_sided else [nl]):
        for a in range(n):
            for b in range(n):
                eye = c + ((2 * a + 1) / n - 1) * hw + ((2 * b + 1) / n - 1) * hh
                q = corners - eye
                z = q @ axis
                if (z <= 1e-6 * max(size, 1e-30)).any():
                    t = AREA_SHADOW_MAX_TAN
                else:
                    t = float(np.maximum(np.abs(q @ ew), np.abs(q @ eh)).max() / z.min())
                    t = min(t * (1.0 + SHADOW_MARGIN), AREA_SHADOW_MAX_TAN)
                out.append((eye, axis, eh, t * (1.0 + 2.0 * reach / res)))
    return out


def _edges64(a, nrm):
    """Σ θ_i (n·ĝ_i) of polygons a (k, 4, 3) clipped to n·a >= 0, float64 (the twin of
    clipped_sum, vectorised over k)."""
    k = a.shape[0]
    total = np.zeros(k)
    xit = np.zeros((k, 3))
    ent = np.zeros((k, 3))
    has_x = np.zeros(k, bool)
    has_e = np.zeros(k, bool)

    def edge(p, q):
        c = np.cross(p, q)
        s = np.linalg.norm(c, axis=1)
        with np.errstate(invalid="ignore", divide="ignore"):
            r = np.arctan2(s, (p * q).sum(axis=1)) * (c * nrm).sum(axis=1) / s
        return np.where(s > 0, r, 0.0)
    for i in range(4):
        p, q = a[:, i], a[:, (i + 1) % 4]
        hp, hq = (p * nrm).sum(axis=1), (q * nrm).sum(axis=1)
        with np.errstate(invalid="ignore", divide="ignore"):
            t = (hp / (hp - hq))[:, None]
            cut = p + t * (q - p)
        both = (hp >= 0) & (hq >= 0)
        out = (hp >= 0) & (hq < 0)
        inn = (hp < 0) & (hq >= 0)
        total += np.where(both, edge(p, q), 0.0)
        total += np.where(out, edge(p, np.where(out[:, None], cut, q)), 0.0)
        total += np.where(inn, edge(np.where(inn[:, None], cut, p), q), 0.0)
        xit = np.where(out[:, None], cut, xit)
        ent = np.where(inn[:, None], cut, ent)
        has_x |= out
        has_e |= inn
    total += np.where(has_x & has_e, edge(xit, ent), 0.0)
    return total


def _ltc64(cos_v, p):
    """(m00, m02, m11, m20, norm) arrays: the kernel's table interpolation in NumPy."""
    s = np.log1p(np.clip(float(p), 0.0, P_MAX)) / np.log1p(P_MAX) * (NP_ - 1)
    j0 = min(int(s), NP_ - 2)
    wp = s - j0
    th = np.arccos(np.clip(cos_v, 0.0, 1.0))
    x = np.minimum(th / THETA_MAX, 1.0) * (NT - 1)
    i0 = np.minimum(x.astype(np.int64), NT - 2)
    wt = (x - i0)[:, None]
    a = (1 - wp) * LTC[i0, j0] + wp * LTC[i0, j0 + 1]
    b = (1 - wp) * LTC[i0 + 1, j0] + wp * LTC[i0 + 1, j0 + 1]
    v = (1 - wt) * a + wt * b
    return v[:, 0], v[:, 1], v[:, 2], v[:, 3], np.exp(v[:, 4])


def area_terms(light, pos, n, v, shininess):
    """float64 (diffuse integral ∫_P max(0, n·l) dl, specular ≈ ∫_P max(0, n·h)^p dl by the
    LTC) per point: pos, n (unit), v (unit) (k, 3). Multiply by kd·L and ks·L."""
    pos = np.asarray(pos, np.float64)
    c = light.corners()[[0, 3, 2, 1]]
    a = c[None] - pos[:, None]
    nl = light.frame()[0]
    side = ((pos - np.asarray(light.position, np.float64)) * nl).sum(axis=1)
    lit = (side > 0) | (bool(light.two_sided) & (side < 0))
    diff = np.where(lit, np.abs(0.5 * _edges64(a, n)), 0.0)
    cv = (v * n).sum(axis=1)
    t = v - cv[:, None] * n
    tl = np.linalg.norm(t, axis=1)
    sg = np.where(n[:, 2] >= 0, 1.0, -1.0)
    q = -1.0 / (sg + n[:, 2])
    duff = np.stack([1 + sg * n[:, 0] ** 2 * q, sg * n[:, 0] * n[:, 1] * q, -sg * n[:, 0]], 1)
    t = np.where((tl ** 2 > 1e-24)[:, None], t, duff)
    t = t / np.linalg.norm(t, axis=1, keepdims=True)
    b = np.cross(n, t)
    m00, m02, m11, m20, norm = _ltc64(cv, shininess)
    lx, ly, lz = (a * t[:, None]).sum(-1), (a * b[:, None]).sum(-1), (a * n[:, None]).sum(-1)
    w = np.stack([m00[:, None] * lx + m02[:, None] * lz, m11[:, None] * ly,
                  m20[:, None] * lx + lz], axis=-1)
    spec = norm * np.abs(_edges64(w, np.array([0.0, 0.0, 1.0]))) / (2 * math.pi)
    return diff, np.where(lit, spec, 0.0)
