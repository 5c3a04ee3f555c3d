"""Fit the linearly transformed cosines (Heitz et al. 2016) of shader pbr's GGX specular lobe.

    python -m rasterizer.prepare.ltc_fit_ggx          # rewrite rasterizer/data/ltc_ggx.npz
    python -m rasterizer.prepare.ltc_fit_ggx --check  # refit and compare with the shipped table

The specular term of shader pbr under an area light is L·∫_P F·D·Vis·(n·l) dl over the light's
solid angle P (rasterizer.tiles.pbr's GGX D, Smith height-correlated Vis, Schlick F). With
f(l) = D·Vis·(n·l) (F = 1) and Schlick's F = F0 + (1 − F0)(1 − v·h)^5,
    ∫_P F·f ≈ (F0·norm + (1 − F0)·fres) · ∫_P D_ltc,
    norm = ∫_{z>0} f,   fres = ∫_{z>0} f·(1 − v·h)^5           (the paper's magnitude/Fresnel)
and D_ltc is the cosine linearly transformed by M (rasterizer.prepare.ltc_fit's ltc_pdf, the
same inverse-matrix form [[m00, 0, m02], [0, m11, 0], [m20, 0, 1]]) fitted to f/norm, whose
polygon integral the kernel evaluates exactly (rasterizer.tiles.area_pbr).

Grid: θv = (π/2 − ε)·i/(N−1) (as the Blinn-Phong table) × perceptual roughness
r = R_MIN + (1 − R_MIN)·j/(N−1) (a = r², limits.PBR_MIN_ROUGHNESS = R_MIN). Stored per entry:
(a·m00, a·m02, a·m11, m20, norm, fres): M⁻¹'s spread grows as 1/a for a sharp lobe, so the first
three are stored times a (near constant as a → 0, so linear interpolation in r stays good) and
the kernel divides them by a. Each entry minimises the weighted L1 distance between D_ltc and
f/norm above the horizon plus the LTC's mass below it, on directions l = reflect(v, h) of a
polar grid of half vectors around n with tan θh = a·tan(u·π/2) (dense where D is: a sharp
lobe is resolved at any view angle), starting from the better of the rougher neighbour's fit
and a cosine turned to the lobe's mean direction (Nelder-Mead, scipy). norm and fres are
integrated on the same grid. NumPy + scipy (scipy only for this script).
"""
from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

from rasterizer.prepare.ltc_fit import THETA_MAX, ltc_pdf, run

N_THETA = 32
N_ROUGH = 32
R_MIN = 0.04
TABLE = Path(__file__).resolve().parents[1] / "data" / "ltc_ggx.npz"


def thetas() -> np.ndarray:
    """The view angles: ltc_fit's range (THETA_MAX = π/2 − 1e-3) in N_THETA steps."""
    return np.linspace(0.0, THETA_MAX, N_THETA)


def roughnesses() -> np.ndarray:
    return R_MIN + (1.0 - R_MIN) * np.arange(N_ROUGH) / (N_ROUGH - 1)


def ggx_lobe(l, theta, a):
    """(f, (1 − v·h)^5) at unit directions l (..., 3): f = D·Vis·(n·l) for l.z > 0, else 0,
    v = (sin θ, 0, cos θ), n = z (rasterizer.tiles.pbr's formulas in float64)."""
    v = np.array([math.sin(theta), 0.0, math.cos(theta)])
    h = l + v
    hn = np.linalg.norm(h, axis=-1)
    hn = np.where(hn > 0, hn, 1.0)
    ndh = np.clip(h[..., 2] / hn, 0.0, 1.0)
    vdh = np.clip((h @ v) / hn, 0.0, 1.0)
    ndl = np.clip(l[..., 2], 0.0, 1.0)
    ndv = min(max(v[2], 0.0), 1.0)
    a2 = a * a
    D = a2 / (math.pi * (ndh * ndh * (a2 - 1.0) + 1.0) ** 2)
    den = ndl * math.sqrt(ndv * ndv * (1 - a2) + a2) + ndv * np.sqrt(ndl * ndl * (1 - a2) + a2)
    vis = np.where(den > 0, 0.5 / np.where(den > 0, den, 1.0), 0.0)
    f = np.where(l[..., 2] > 0, D * vis * ndl, 0.0)
    return f, (1.0 - vdh) ** 5


def _grid(theta, a, n_theta=64, n_phi=128):
    """Directions l (k, 3) above the horizon and their solid-angle weights (k,): a polar grid
    of half vectors h around n, tan θh = a·tan(u·π/2) (dense where D is, out to the horizon),
    l = reflect(v, h) with dω_l = 4 (v·h) dω_h; each l above the horizon comes from one h."""
    u = (np.arange(n_theta) + 0.5) / n_theta
    tu = np.tan(u * math.pi / 2)
    th = np.arctan(a * tu)
    dth = a * (math.pi / 2) * (1.0 + tu * tu) / (1.0 + a * a * tu * tu) / n_theta
    ph = (np.arange(n_phi) + 0.5) / n_phi * 2 * math.pi
    T, P = np.meshgrid(th, ph, indexing="ij")
    h = np.stack([np.sin(T) * np.cos(P), np.sin(T) * np.sin(P), np.cos(T)], axis=-1).reshape(-1, 3)
    wh = (np.sin(T) * dth[:, None] * (2 * math.pi / n_phi)).reshape(-1)
    v = np.array([math.sin(theta), 0.0, math.cos(theta)])
    vdh = h @ v
    l = 2.0 * vdh[:, None] * h - v
    keep = (vdh > 0) & (l[:, 2] > 0)
    return l[keep], (4.0 * vdh * wh)[keep]


def fit_entry(theta, rough, start):
    """(a·m00, a·m02, a·m11, m20, norm, fres) of one entry; start: the initial stored m."""
    from scipy.optimize import minimize
    a = rough * rough
    d, w = _grid(theta, a)
    f, fw = ggx_lobe(d, theta, a)
    norm = float((f * w).sum())
    fres = float((f * fw * w).sum())
    target = f / norm
    scale = np.array([1.0 / a, 1.0 / a, 1.0 / a, 1.0])

    def err(t):
        m = t * scale
        if m[2] <= 1e-6 or m[2] * (m[0] - m[1] * m[3]) <= 1e-9:
            return 1e30
        D = ltc_pdf(d, m)          # + the LTC's mass below the horizon (it integrates to 1)
        return float((np.abs(D - target) * w).sum() + max(0.0, 1.0 - (D * w).sum()))
    # the neighbour's fit, or a cosine turned to the lobe's mean direction and narrowed to
    # the best of a few widths, whichever is closer
    mean = (f[:, None] * d * w[:, None]).sum(axis=0)
    tb = mean[0] / max(mean[2], 1e-9)
    cb = 1.0 / math.sqrt(1.0 + tb * tb)
    starts = [np.asarray(start, np.float64)]
    for sp in np.geomspace(0.25, 4.0, 9) * 0.5 / a:
        starts.append(np.array([sp, -sp * tb, sp / cb, tb]) / scale)
    x0 = min(starts, key=err)
    best = minimize(err, x0, method="Nelder-Mead",
                    options={"xatol": 1e-6, "fatol": 1e-10, "maxiter": 3000, "maxfev": 6000})
    return np.array(list(best.x) + [norm, fres]), float(best.fun)


def fit_table(log=None):
    """-> (table (N_THETA, N_ROUGH, 6), L1 fit error per entry (N_THETA, N_ROUGH))."""
    th, rs = thetas(), roughnesses()
    out = np.zeros((N_THETA, N_ROUGH, 6))
    errs = np.zeros((N_THETA, N_ROUGH))
    first = np.array([1.0, 0.0, 1.0, 0.0])
    for i, t in enumerate(th):
        m = first
        for j in range(N_ROUGH - 1, -1, -1):   # from the broad lobe to the sharp one
            e, errs[i, j] = fit_entry(t, rs[j], m)
            out[i, j] = e
            m = e[:4]
            if j == N_ROUGH - 1:
                first = m
        if log:
            log(f"theta {math.degrees(t):5.1f}°: norm {out[i, 0, 4]:.4g}..{out[i, -1, 4]:.4g}, "
                f"L1 error max {errs[i].max():.3g}")
    return out, errs


def main(argv=None) -> int:
    errs = {}

    def fit(log):
        table, errs["fit_l1"] = fit_table(log)
        return table
    return run(argv, __doc__, fit, TABLE,
               lambda: dict(fit_l1=errs["fit_l1"].astype(np.float32), thetas=thetas(), roughness=roughnesses(), theta_max=THETA_MAX))


if __name__ == "__main__":
    sys.exit(main())
