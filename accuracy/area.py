"""Rectangle area lights against a converged Monte Carlo estimate (float64).

The reference integrates the same Blinn-Phong terms the renderer approximates,
    diffuse ∫_P max(0, n·l) dl,   specular ∫_P max(0, n·h)^p [n·l > 0] dl,
by stratified sampling of the rectangle: N = k×k jittered points y_s (one per cell), each
weighted by its solid angle dA·cos θ_y / r² (θ_y: angle between the light's normal and y → x;
zero on the side that does not emit), so the estimate is A/N Σ f(l_s) cos θ_y / r². The
standard error is estimated from the strata (pairs of neighbouring cells) and reported; the
study doubles k until it is below 1/1024 of the value or k reaches 256 (65,536 samples: a
sharp lobe, p = 1e4, does not converge that far; its achieved error is in the table). Unshadowed
here; the soft shadow's reference (the same estimate with the exact ray cast per sample) is
accuracy.area_shadow.

`area_light_study` measures the renderer's kernel (rasterizer.tiles.area_light.shade_area: exact
diffuse, LTC specular) on points of a floor under a large light low above it, for several
shininesses (frame times are in `raster bench`'s lights section).
"""
from __future__ import annotations

import math
import time

import numpy as np


def mc_terms(light, pos, n, v, shininess, k=64, seed=0, blocked=None):
    """(diffuse, specular, standard errors (2, n)) float64 per point by stratified Monte Carlo
    with k×k samples on the rectangle (see the module docstring). blocked: None (unshadowed), or
    blocked(slice of the points, samples (N, 3)) -> (points, N) bool, the samples a point does
    not see (accuracy.area_shadow: the exact ray cast), whose terms count 0."""
    rng = np.random.default_rng(seed)
    c = light.corners()
    nl, ew, eh = light.frame()
    w, h = float(light.size[0]), float(light.size[1])
    area = w * h
    pos = np.asarray(pos, np.float64)
    npts = len(pos)
    if area <= 0 or npts == 0:
        z = np.zeros(npts)
        return z, z.copy(), np.zeros((2, npts))
    i, j = np.meshgrid(np.arange(k), np.arange(k), indexing="ij")
    jit = rng.random((k, k, 2))
    su = (i + jit[..., 0]) / k
    sv = (j + jit[..., 1]) / k
    y = c[0] + su[..., None] * w * ew + sv[..., None] * h * eh          # (k, k, 3)
    y = y.reshape(-1, 3)
    d_sum = np.zeros(npts)
    s_sum = np.zeros(npts)
    d_var = np.zeros(npts)
    s_var = np.zeros(npts)
    p = float(shininess)
    b = max(1, (1 << 20) // len(y))                 # points per chunk: ~1M (point, sample) pairs
    for a in range(0, npts, b):
        x = pos[a:a + b]
        nn = n[a:a + b]
        vv = v[a:a + b]
        l = y[None] - x[:, None]                                         # (b, N, 3)
        r2 = (l ** 2).sum(-1)
        lu = l / np.sqrt(r2)[..., None]
        cy = -(lu @ nl)
        if light.two_sided:
            cy = np.abs(cy)
        wgt = np.maximum(cy, 0.0) / r2 * (area / len(y))
        if blocked is not None:
            wgt = np.where(blocked(slice(a, a + len(x)), y), 0.0, wgt)
        cx = (lu * nn[:, None]).sum(-1)
        fd = np.maximum(cx, 0.0)
        hv = lu + vv[:, None]
        hn = np.linalg.norm(hv, axis=-1)
        ch = np.where(hn > 0, (hv * nn[:, None]).sum(-1) / np.where(hn > 0, hn, 1.0), 0.0)
        fs = np.where(cx > 0, np.maximum(ch, 0.0) ** p if p > 0 else 1.0, 0.0)
        td, ts = fd * wgt, fs * wgt
        d_sum[a:a + b] = td.sum(-1)
        s_sum[a:a + b] = ts.sum(-1)
        # variance of a stratified estimate from differences of neighbouring strata
        dd = td.reshape(len(x), k * k // 2, 2)
        ds = ts.reshape(len(x), k * k // 2, 2)
        d_var[a:a + b] = ((dd[..., 0] - dd[..., 1]) ** 2).sum(-1) / 2
        s_var[a:a + b] = ((ds[..., 0] - ds[..., 1]) ** 2).sum(-1) / 2
    return d_sum, s_sum, np.sqrt(np.stack([d_var, s_var]))


def converged(light, pos, n, v, shininess, k0=64, k_max=256, tol=1.0 / 1024):
    """mc_terms with k doubled until every standard error is below tol × its value (values
    below 1e-3 of the largest one count as that) or k reaches k_max;
    -> (diffuse, specular, k, the largest relative standard error of the specular)."""
    k = k0
    while True:
        d, s, se = mc_terms(light, pos, n, v, shininess, k)
        val = np.stack([d, s])
        scale = np.maximum(val, 1e-3 * val.max(axis=1, keepdims=True))
        scale = np.where(scale > 0, scale, 1.0)
        if (se <= tol * scale).all() or k >= k_max:
            return d, s, k, float((se[1] / scale[1]).max())
        k *= 2


def kernel_terms(light, pos, n, v, shininess):
    """(diffuse, specular) per point from the renderer's kernel (kd = ks = 1, radiance 1)."""
    from rasterizer.tiles.area_light import shade_area
    from rasterizer.tiles.lighting import light_table
    from rasterizer.scene import AreaLight, Lights
    L = AreaLight(position=light.position, normal=light.normal, size=light.size, up=light.up,
                  radiance=1.0, two_sided=light.two_sided)
    tab = light_table(Lights(areas=[L]), [-1])
    m = len(pos)
    f32 = np.float32
    P = np.ascontiguousarray(np.asarray(pos, f32).T)
    N = np.ascontiguousarray(np.asarray(n, f32).T)
    ones = np.ones((3, m), f32)
    # the eye one unit along v from each point: the kernel takes one eye per call
    out = np.zeros((2, m))
    blk, ab = np.zeros((12, 1), f32), np.zeros((32, 1), f32)
    for i in range(m):
        eye = (np.asarray(pos[i]) + np.asarray(v[i])).astype(f32)
        rgb = np.zeros((3, 1), f32)
        shade_area(1, P[:, i:i + 1].copy(), N[:, i:i + 1].copy(), None, None, ones[:, :1].copy(),
                   None, f32(shininess), tab, eye, None, None, blk, ab, rgb)
        out[0, i] = rgb[0, 0]
        rgb2 = np.zeros((3, 1), f32)
        shade_area(1, P[:, i:i + 1].copy(), N[:, i:i + 1].copy(), None, None,
                   np.zeros((3, 1), f32), np.ones(3, f32), f32(shininess), tab, eye, None, None,
                   blk, ab, rgb2)
        out[1, i] = rgb2[0, 0]
    return out[0], out[1]


def floor_points(n_points=256, seed=1):
    """Points on the floor y = 0 (|x|, |z| <= 2) with normal +y and eyes towards (0, 1.5, 4)."""
    rng = np.random.default_rng(seed)
    pos = np.stack([rng.uniform(-2, 2, n_points), np.zeros(n_points),
                    rng.uniform(-2, 2, n_points)], axis=1)
    n = np.tile([0.0, 1.0, 0.0], (n_points, 1))
    eye = np.array([0.0, 1.5, 4.0])
    v = eye - pos
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    return pos, n, v


def area_light_study(shininesses=(1.0, 10.0, 100.0, 1000.0), n_points=128) -> dict:
    """The renderer's area light (a 2×2 softbox 1 unit above a floor, facing down) vs the
    converged Monte Carlo reference: relative RMS and max error of the diffuse and specular
    integrals over floor points, and the reference's time (frame times: raster bench)."""
    from rasterizer.scene import AreaLight
    light = AreaLight(position=[0.0, 1.0, 0.0], normal=[0.0, -1.0, 0.0], size=[2.0, 2.0])
    pos, n, v = floor_points(n_points)
    out = {"light": "2×2 at height 1 over the floor, facing down", "points": n_points,
           "rows": []}
    for p in shininesses:
        t0 = time.perf_counter()
        d_ref, s_ref, k, rse = converged(light, pos, n, v, p)
        t_ref = time.perf_counter() - t0
        d, s = kernel_terms(light, pos, n, v, p)

        def rel(a, b):
            scale = max(float(np.sqrt(np.mean(b ** 2))), 1e-30)
            return (float(np.sqrt(np.mean((a - b) ** 2))) / scale,
                    float(np.max(np.abs(a - b))) / scale)
        dr, dm = rel(d, d_ref)
        sr, sm = rel(s, s_ref)
        out["rows"].append({"shininess": p, "mc_samples": k * k, "mc_rel_se": rse,
                            "diffuse_rel_rms": dr, "diffuse_rel_max": dm,
                            "specular_rel_rms": sr, "specular_rel_max": sm,
                            "reference_s": t_ref})
    return out


def markdown(st) -> list:
    if not st:
        return []
    out = [f"**Area light** ({st['light']}; {st['points']} floor points) vs a converged "
           "stratified Monte Carlo estimate (float64): error relative to the reference's RMS\n",
           "| shininess | MC samples | MC std. error (specular, max rel.) | diffuse RMS | "
           "diffuse max | specular (LTC) RMS | specular max |", "|---:|---:|---:|---:|---:|---:|---:|"]
    for r in st["rows"]:
        out.append(f"| {r['shininess']:g} | {r['mc_samples']} | {r['mc_rel_se']:.1e} | "
                   f"{r['diffuse_rel_rms']:.2e} | "
                   f"{r['diffuse_rel_max']:.2e} | {r['specular_rel_rms']:.3f} | "
                   f"{r['specular_rel_max']:.3f} |")
    out.append("")
    return out
