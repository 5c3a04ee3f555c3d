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
    p = float(shininess)

    def terms(part, lu, r2, cy):
        nn, vv = n[part], v[part]
        cx = (lu * nn[:, None]).sum(-1)
        fd = np.maximum(cx, 0.0)
        hv = lu + vv[:, None]
        hn = np.linalg.norm(hv, axis=-1)
        ch = np.where(hn > 0, (hv * nn[:, None]).sum(-1) / np.where(hn > 0, hn, 1.0), 0.0)
        fs = np.where(cx > 0, np.maximum(ch, 0.0) ** p if p > 0 else 1.0, 0.0)
        return fd, fs
    return _stratified(light, pos, k, seed, blocked, terms)


def mc_pbr_terms(light, pos, n, v, base, metallic, roughness, k=64, seed=0, blocked=None):
    """mc_terms for shader pbr (rasterizer.tiles.pbr's BRDF, float64, radiance 1, grey base
    colour `base`, scalar metallic and perceptual roughness): (diffuse ∫_P (1 − F)·c_diff/π·
    max(0, n·l) dl, specular ∫_P F·D·Vis·max(0, n·l) dl, standard errors (2, n)). The diffuse
    term samples the rectangle (k×k strata); the specular one combines those samples with k×k
    stratified samples of the GGX lobe (h from D·(n·h), l = reflect(v, h); those that hit the
    rectangle count) by multiple importance sampling (balance heuristic), so a near-mirror lobe
    converges too. Unshadowed only (blocked: None)."""
    from rasterizer.core.limits import PBR_MIN_ROUGHNESS
    if blocked is not None:
        raise NotImplementedError("mc_pbr_terms: unshadowed only")
    a = min(max(float(roughness), PBR_MIN_ROUGHNESS), 1.0) ** 2
    a2 = a * a
    met = float(metallic)
    c_diff = base * (1.0 - met)
    f0 = 0.04 * (1.0 - met) + base * met
    pos = np.asarray(pos, np.float64)
    area = float(light.size[0]) * float(light.size[1])

    def brdf(nn, vv, lu):
        """(f_diffuse, f_specular, pdf of the lobe sampling) at directions lu (b, N, 3)."""
        cx = (lu * nn[:, None]).sum(-1)
        ndl = np.clip(cx, 0.0, 1.0)
        ndv = np.clip((nn * vv).sum(-1), 0.0, 1.0)[:, None]
        hv = lu + vv[:, None]
        hn = np.linalg.norm(hv, axis=-1)
        hn = np.where(hn > 0, hn, 1.0)
        ndh = np.clip((hv * nn[:, None]).sum(-1) / hn, 0.0, 1.0)
        vdh = np.clip((hv * vv[:, None]).sum(-1) / hn, 0.0, 1.0)
        F = f0 + (1.0 - f0) * (1.0 - vdh) ** 5
        D = a2 / (math.pi * (ndh * ndh * (a2 - 1.0) + 1.0) ** 2)
        den = ndl * np.sqrt(ndv * ndv * (1 - a2) + a2) + ndv * np.sqrt(ndl * ndl * (1 - a2) + a2)
        vis = np.where(den > 0, 0.5 / np.where(den > 0, den, 1.0), 0.0)
        lit = cx > 0
        pdf = np.where(vdh > 0, D * ndh / (4.0 * np.where(vdh > 0, vdh, 1.0)), 0.0)
        return (np.where(lit, (1.0 - F) * c_diff / math.pi * ndl, 0.0),
                np.where(lit, F * D * vis * ndl, 0.0), pdf)

    def terms(part, lu, r2, cy):
        fd, fs, pb = brdf(n[part], v[part], lu)
        pa = np.where(cy > 0, r2 / (area * np.where(cy > 0, cy, 1.0)), np.inf)
        return fd, fs * pa / (pa + pb)          # the balance heuristic's weight
    d, s, se = _stratified(light, pos, k, seed, None, terms)
    if area <= 0 or len(pos) == 0:
        return d, s, se
    ss, var = _lobe_part(light, pos, n, v, a, k, seed, brdf)
    se[1] = np.sqrt(se[1] ** 2 + var)
    return d, s + ss, se


def _lobe_part(light, pos, n, v, a, k, seed, brdf):
    """mc_pbr_terms' GGX-lobe samples: (the specular sums, their variances) per point."""
    nl, ew, eh = light.frame()
    cen = np.asarray(light.position, np.float64)
    area = float(light.size[0]) * float(light.size[1])
    # the lobe's samples: stratified (u1, u2), tan θh = a·sqrt(u1 / (1 - u1)), φ = 2π u2
    rng = np.random.default_rng(seed + 1)
    i, j = np.meshgrid(np.arange(k), np.arange(k), indexing="ij")
    jit = rng.random((k, k, 2))
    u1 = ((i + jit[..., 0]) / k).reshape(-1)
    u2 = ((j + jit[..., 1]) / k).reshape(-1)
    th = np.arctan(a * np.sqrt(u1 / (1.0 - u1)))
    hl = np.stack([np.sin(th) * np.cos(2 * math.pi * u2), np.sin(th) * np.sin(2 * math.pi * u2),
                   np.cos(th)], -1)
    ss = np.zeros(len(pos))
    var = np.zeros(len(pos))
    b = max(1, (1 << 20) // len(u1))
    for c in range(0, len(pos), b):
        x, nn, vv = pos[c:c + b], n[c:c + b], v[c:c + b]
        t1 = np.where(np.abs(nn[:, 0:1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
        t1 = t1 - (t1 * nn).sum(-1, keepdims=True) * nn
        t1 /= np.linalg.norm(t1, axis=-1, keepdims=True)
        t2 = np.cross(nn, t1)
        h = (hl[None, :, 0:1] * t1[:, None] + hl[None, :, 1:2] * t2[:, None]
             + hl[None, :, 2:3] * nn[:, None])
        vdh = (h * vv[:, None]).sum(-1)
        lu = 2.0 * vdh[..., None] * h - vv[:, None]
        ld = lu @ nl                                   # l·n_L: < 0 towards the emitting side
        with np.errstate(divide="ignore", invalid="ignore"):
            t = ((cen - x) @ nl)[:, None] / ld
        hit = x[:, None] + t[..., None] * lu - cen
        inside = ((np.abs(hit @ ew) <= 0.5 * float(light.size[0]))
                  & (np.abs(hit @ eh) <= 0.5 * float(light.size[1])) & (t > 0) & (vdh > 0))
        cy = np.abs(ld) if light.two_sided else -ld
        inside &= cy > 0
        _, fs, pb = brdf(nn, vv, lu)
        pa = np.where(inside, t * t / (area * np.where(cy > 0, cy, 1.0)), 0.0)
        with np.errstate(divide="ignore", invalid="ignore"):
            w = np.where(inside & (pb > 0), fs / (pa + pb) / len(u1), 0.0)
        ss[c:c + b] = w.sum(-1)
        dd = w.reshape(len(x), -1, 2)
        var[c:c + b] = ((dd[..., 0] - dd[..., 1]) ** 2).sum(-1) / 2
    return ss, var


def _stratified(light, pos, k, seed, blocked, terms):
    """The stratified estimate of ∫_P f dl for the two integrands terms(slice of the points,
    unit directions to the samples (b, N, 3), their r², cos θ_y) -> (f1, f2) (b, N): (sum1,
    sum2, errors (2, n))."""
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
    b = max(1, (1 << 20) // len(y))                 # points per chunk: ~1M (point, sample) pairs
    for a in range(0, npts, b):
        x = pos[a:a + b]
        l = y[None] - x[:, None]                                         # (b, N, 3)
        r2 = (l ** 2).sum(-1)
        lu = l / np.sqrt(r2)[..., None]
        cy = -(lu @ nl)
        if light.two_sided:
            cy = np.abs(cy)
        wgt = np.maximum(cy, 0.0) / r2 * (area / len(y))
        if blocked is not None:
            wgt = np.where(blocked(slice(a, a + len(x)), y), 0.0, wgt)
        fd, fs = terms(slice(a, a + len(x)), lu, r2, cy)
        td, ts = fd * wgt, fs * wgt
        d_sum[a:a + b] = td.sum(-1)
        s_sum[a:a + b] = ts.sum(-1)
        # variance of a stratified estimate from differences of neighbouring strata
        dd = td.reshape(len(x), k * k // 2, 2)
        ds = ts.reshape(len(x), k * k // 2, 2)
        d_var[a:a + b] = ((dd[..., 0] - dd[..., 1]) ** 2).sum(-1) / 2
        s_var[a:a + b] = ((ds[..., 0] - ds[..., 1]) ** 2).sum(-1) / 2
    return d_sum, s_sum, np.sqrt(np.stack([d_var, s_var]))


def converged(light, pos, n, v, shininess, k0=64, k_max=256, tol=1.0 / 1024, pbr=None):
    """mc_terms (pbr: (base, metallic, roughness): mc_pbr_terms) with k doubled until every
    standard error is below tol × its value (values below 1e-3 of the largest one count as
    that) or k reaches k_max;
    -> (diffuse, specular, k, the largest relative standard error of the specular)."""
    k = k0
    while True:
        if pbr is None:
            d, s, se = mc_terms(light, pos, n, v, shininess, k)
        else:
            d, s, se = mc_pbr_terms(light, pos, n, v, *pbr, k=k)
        val = np.stack([d, s])
        scale = np.maximum(val, 1e-3 * val.max(axis=1, keepdims=True))
        scale = np.where(scale > 0, scale, 1.0)
        if (se <= tol * scale).all() or k >= k_max:
            return d, s, k, float((se[1] / scale[1]).max())
        k *= 2


def kernel_terms(light, pos, n, v, shininess):
    """(diffuse, specular) per point from the renderer's kernel (kd = ks = 1, radiance 1)."""
    from rasterizer.tiles.area_light import AREA_ROWS, shade_area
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
    blk, ab = np.zeros((12, 1), f32), np.zeros((AREA_ROWS, 1), f32)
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


def kernel_pbr_terms(light, pos, n, v, base, metallic, roughness):
    """The renderer's shader pbr under the area light (rasterizer.tiles.area_pbr, radiance 1,
    grey base colour): diffuse + specular per point."""
    from rasterizer.tiles.area_pbr import shade_area_pbr
    from rasterizer.tiles.lighting import light_table
    from rasterizer.scene import AreaLight, Lights
    L = AreaLight(position=light.position, normal=light.normal, size=light.size, up=light.up,
                  radiance=1.0, two_sided=light.two_sided)
    tab = light_table(Lights(areas=[L]), [-1])
    f32 = np.float32
    kd = np.full((3, 1), base, f32)
    mra = np.array([[metallic], [roughness], [1.0]], f32)
    out = np.zeros(len(pos))
    for i in range(len(pos)):
        eye = (np.asarray(pos[i]) + np.asarray(v[i])).astype(f32)
        rgb = np.zeros((3, 1), f32)
        shade_area_pbr(1, np.asarray(pos[i:i + 1], f32).T.copy(), np.asarray(n[i:i + 1], f32).T.copy(),
                       None, None, kd, mra, tab, eye, None, None, rgb)
        out[i] = rgb[0, 0]
    return out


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


PBR_MATERIALS = (("metal", 0.9, 1.0), ("dielectric", 0.8, 0.0))


def pbr_area_light_study(roughnesses=(0.04, 0.25, 0.5, 1.0), n_points=128) -> dict:
    """shader pbr under the same softbox (rasterizer.tiles.area_pbr: exact Lambert, LTC GGX
    with the paper's norm and Fresnel terms) vs the converged Monte Carlo reference
    (mc_pbr_terms) for a grey metal and a grey dielectric: errors of the kernel's total relative
    to the reference's RMS, and of its specular and diffuse parts (the float64 twin, equal to the
    kernel to float32 rounding) relative to theirs."""
    from rasterizer.prepare.area_lights import pbr_area_terms
    from rasterizer.scene import AreaLight
    light = AreaLight(position=[0.0, 1.0, 0.0], normal=[0.0, -1.0, 0.0], size=[2.0, 2.0])
    pos, n, v = floor_points(n_points)
    out = {"light": "2×2 at height 1 over the floor, facing down", "points": n_points,
           "rows": []}

    def rel(a, b):
        scale = max(float(np.sqrt(np.mean(b ** 2))), 1e-30)
        return float(np.sqrt(np.mean((a - b) ** 2))) / scale, float(np.max(np.abs(a - b))) / scale
    for name, base, met in PBR_MATERIALS:
        for r in roughnesses:
            t0 = time.perf_counter()
            d_ref, s_ref, k, rse = converged(light, pos, n, v, 0.0, k_max=128,
                                             pbr=(base, met, r))
            t_ref = time.perf_counter() - t0
            got = kernel_pbr_terms(light, pos, n, v, base, met, r)
            k3 = np.full((len(pos), 3), base)
            d, s = pbr_area_terms(light, pos, n, v, k3, np.full(len(pos), met),
                                  np.full(len(pos), r))
            tr, tm = rel(got, d_ref + s_ref)
            row = {"material": name, "roughness": r, "mc_samples": 2 * k * k, "mc_rel_se": rse,
                   "total_rel_rms": tr, "total_rel_max": tm,
                   "specular_rel_rms": rel(s[:, 0], s_ref)[0],
                   "diffuse_rel_rms": rel(d[:, 0], d_ref)[0] if met < 1 else None,
                   "reference_s": t_ref}
            out["rows"].append(row)
    return out


def pbr_markdown(st) -> list:
    if not st:
        return []
    out = [f"**Area light, shader pbr** ({st['light']}; {st['points']} floor points; LTC GGX vs "
           "a converged stratified Monte Carlo estimate with lobe sampling (MIS), float64): "
           "error relative to the reference's RMS\n",
           "| material | roughness | MC samples | MC std. error (specular, max rel.) | total RMS | "
           "total max | specular RMS | diffuse RMS |", "|---|---:|---:|---:|---:|---:|---:|---:|"]
    for r in st["rows"]:
        dif = "—" if r["diffuse_rel_rms"] is None else f"{r['diffuse_rel_rms']:.2e}"
        out.append(f"| {r['material']} | {r['roughness']:g} | {r['mc_samples']} | "
                   f"{r['mc_rel_se']:.1e} | {r['total_rel_rms']:.3f} | {r['total_rel_max']:.3f} | "
                   f"{r['specular_rel_rms']:.3f} | {dif} |")
    out.append("")
    return out
