"""Fit the linearly transformed cosines (Heitz et al. 2016) of the area lights' Blinn-Phong lobe.

    python -m rasterizer.prepare.ltc_fit    # rewrite rasterizer/data/ltc_blinn_phong.npz
    python -m rasterizer.prepare.ltc_fit --check  # refit and compare with the shipped table

The specular term of an area light is ks·L·∫_P f(l) dl over the light's solid angle P, with
f(l) = max(0, n·h)^p for l above the surface (h = normalize(l + v)), the same lobe the point
lights use. In the local frame (n = z, v = (sin θv, 0, cos θv)) f is approximated by a
linearly transformed cosine: with M⁻¹ = [[m00, 0, m02], [0, m11, 0], [m20, 0, 1]],
    D(ω) = max(0, ω'_z)/π · |det M⁻¹| / |M⁻¹ω|³,  ω' = M⁻¹ω / |M⁻¹ω|,
    f(l) ≈ norm · D(l),  norm = ∫_{z>0} f,
so ∫_P f ≈ norm · (the clipped-cosine integral of the polygon M⁻¹P) / π, which the kernel
evaluates exactly (rasterizer.tiles.area_light). The table holds (m00, m02, m11, m20, norm) on a
THETAS × SHININESS grid: θv = (π/2 − ε)·i/(N−1), p = exp(s·log(1 + P_MAX)) − 1 for
s = j/(N−1). Each entry minimises the weighted L2 distance between D and f/norm on a polar
grid of directions around the lobe's peak (its extent shrinks as 1/√p, so sharp lobes are
resolved), starting from the neighbouring entry's fit (Nelder-Mead, scipy). NumPy + scipy
(scipy only for this script; the renderer only loads the table).
"""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

N_THETA = 24
N_SHININESS = 24
P_MAX = 1e4
THETA_MAX = math.pi / 2 - 1e-3
TABLE = Path(__file__).resolve().parents[1] / "data" / "ltc_blinn_phong.npz"


def thetas() -> np.ndarray:
    return THETA_MAX * np.arange(N_THETA) / (N_THETA - 1)


def shininesses() -> np.ndarray:
    s = np.arange(N_SHININESS) / (N_SHININESS - 1)
    return np.expm1(s * math.log1p(P_MAX))


def lobe(l, theta, p):
    """f(l) = max(0, n·h)^p for l.z > 0, else 0 (l: (..., 3) unit)."""
    v = np.array([math.sin(theta), 0.0, math.cos(theta)])
    h = l + v                                  # h = 0 only for l = -v (below the horizon)
    hn = np.linalg.norm(h, axis=-1)
    c = np.where(hn > 0, h[..., 2] / np.where(hn > 0, hn, 1.0), 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        f = np.where(c > 0, np.power(np.maximum(c, 0.0), p), 0.0) if p > 0 else np.ones_like(c)
    return np.where(l[..., 2] > 0, f, 0.0)


def ltc_pdf(l, m):
    """D(l) of the LTC with inverse matrix parameters m = (m00, m02, m11, m20)."""
    m00, m02, m11, m20 = m
    x = m00 * l[..., 0] + m02 * l[..., 2]
    y = m11 * l[..., 1]
    z = m20 * l[..., 0] + l[..., 2]
    r2 = x * x + y * y + z * z
    r = np.sqrt(r2)
    det = abs(m11 * (m00 - m02 * m20))
    return np.maximum(z / r, 0.0) / math.pi * det / (r2 * r)


def _grid(theta, p, n_alpha=72, n_psi=96):
    """Directions (k, 3) and solid-angle weights (k,) on a polar grid around the lobe's peak
    (the mirror direction of v), out to where the lobe has fallen below ~1e-6 of its peak."""
    width = math.pi if p < 4 else min(math.pi, 2.0 * math.sqrt(2.0 * math.log(1e6) / p) + 0.02)
    a = (np.arange(n_alpha) + 0.5) / n_alpha * width
    psi = (np.arange(n_psi) + 0.5) / n_psi * 2 * math.pi
    A, S = np.meshgrid(a, psi, indexing="ij")
    local = np.stack([np.sin(A) * np.cos(S), np.sin(A) * np.sin(S), np.cos(A)], axis=-1)
    w = np.sin(A) * (width / n_alpha) * (2 * math.pi / n_psi)
    r = np.array([-math.sin(theta), 0.0, math.cos(theta)])
    t1 = np.array([math.cos(theta), 0.0, math.sin(theta)])      # r rotated by 90° in xz
    t2 = np.array([0.0, 1.0, 0.0])
    d = local[..., 0:1] * t1 + local[..., 1:2] * t2 + local[..., 2:3] * r
    return d.reshape(-1, 3), w.reshape(-1)


def fit_entry(theta, p, start):
    """(m00, m02, m11, m20, norm) of one table entry; start: the initial m."""
    from scipy.optimize import minimize
    d, w = _grid(theta, p)
    f = lobe(d, theta, p)
    norm = float((f * w).sum())
    target = f / norm

    def err(m):
        if m[2] <= 1e-6 or m[2] * (m[0] - m[1] * m[3]) <= 1e-9:
            return 1e30
        D = ltc_pdf(d, m)
        return float((np.abs(D - target) * w).sum())
    best = minimize(err, np.asarray(start, np.float64), method="Nelder-Mead",
                    options={"xatol": 1e-7, "fatol": 1e-12, "maxiter": 4000, "maxfev": 8000})
    return np.array(list(best.x) + [norm])


def fit_table(log=None) -> np.ndarray:
    th, ps = thetas(), shininesses()
    out = np.zeros((N_THETA, N_SHININESS, 5))
    for i, t in enumerate(th):
        m = np.array([1.0, 0.0, 1.0, 0.0])
        for j, p in enumerate(ps):
            if j > 0:                          # sharper lobe: scale the previous fit's spread
                k = math.sqrt(max(p, 1.0) / max(ps[j - 1], 1.0))
                m = np.array([m[0] * k, m[1] * k, m[2] * k, m[3]])
            e = fit_entry(t, p, m)
            out[i, j] = e
            m = e[:4]
        if log:
            log(f"theta {math.degrees(t):5.1f}°: m00 {out[i, -1, 0]:.4g} .. norm "
                f"{out[i, 0, 4]:.4g}..{out[i, -1, 4]:.3g}")
    return out


def run(argv, doc, fit, path, fields) -> int:
    """The fit scripts' command line: table = fit(log); --check compares it with the shipped
    table at path, else path <- ltc = table (float32) and fields() (called after the fit)."""
    ap = argparse.ArgumentParser(description=doc.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="refit and compare with the table")
    a = ap.parse_args(argv)
    table = fit(lambda s: print(s, file=sys.stderr))
    if a.check:
        old = np.load(path)["ltc"]
        d = float(np.abs(old - table).max())
        print(f"max |shipped - refit| = {d:.3g}")
        return 0 if d < 1e-4 else 1
    path.parent.mkdir(exist_ok=True)
    np.savez(path, ltc=table.astype(np.float32), **fields())
    print(f"wrote {path}")
    return 0


def main(argv=None) -> int:
    return run(argv, __doc__, fit_table, TABLE,
               lambda: dict(thetas=thetas(), shininess=shininesses(), theta_max=THETA_MAX, p_max=P_MAX))


if __name__ == "__main__":
    sys.exit(main())
