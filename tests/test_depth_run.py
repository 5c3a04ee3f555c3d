"""raster.depth_run / depth_run_table (LLVM vector runs of LANES samples) against the scalar
formula they replace: same inside test, same float32 depth key bits, strict < (ties keep the
old winner), lanes past n and outside samples written back unchanged."""
import numpy as np
from numba import njit

from rasterizer.core.limits import SUBPIXEL, SUBPIXEL_F
from rasterizer.tiles.raster import (LANES, _bary_eval, bary_run, depth_run, depth_run_in,
                                     depth_run_table)


@njit(cache=False)
def _run(zt, et, base, r, d, n, DX, k0, dzdx, zy, jl):
    depth_run(zt, et, base, r[0], r[1], r[2], d[0], d[1], d[2], n, DX, k0, dzdx, zy, jl)


@njit(cache=False)
def _run_in(zt, et, base, n, DX, k0, dzdx, zy, jl):
    depth_run_in(zt, et, base, n, DX, k0, dzdx, zy, jl)


@njit(cache=False)
def _run_table(zt, et, base, r, lt, o, n, DX, DY, k0, dzdx, dzdy, jl):
    depth_run_table(zt, et, base, r[0], r[1], r[2], lt[0], lt[1], lt[2], lt[3] / SUBPIXEL_F,
                    lt[4] / SUBPIXEL_F, o, n, DX, DY, k0, dzdx, dzdy, jl)


def _scalar(zt, et, base, w, dxi, dyterm, n, k0, dzdx, jl):
    zt, et = zt.copy(), et.copy()
    for i in range(LANES):
        if i < n and w[0][i] >= 0 and w[1][i] >= 0 and w[2][i] >= 0:
            z = np.float32(k0 + dzdx * (np.float64(dxi[i]) / SUBPIXEL_F) + dyterm[i])
            if z < zt[base + i]:
                zt[base + i] = z
                et[base + i] = jl
    return zt, et


def test_one_sample_runs_match_the_scalar_loop():
    rng = np.random.default_rng(7)
    for trial in range(300):
        zt = rng.uniform(-1, 1, 40).astype(np.float32)
        zt[rng.integers(0, 40, 5)] = np.float32(np.finfo(np.float32).max)
        et = rng.integers(0, 9, 40).astype(np.int32)
        base = int(rng.integers(0, 40 - LANES))
        r = rng.integers(-3 * SUBPIXEL, 3 * SUBPIXEL, 3).astype(np.int64)
        d = rng.integers(-SUBPIXEL, SUBPIXEL, 3).astype(np.int64)
        n = int(rng.integers(0, LANES + 3))
        # window coordinates reach 2^29 sub-pixels inside the guard band
        DX = int(rng.integers(-2000, 2000)) if trial % 2 else int(rng.integers(-2**29, 2**29))
        k0, dzdx, dzdy = rng.normal(size=3)
        zy = dzdy * rng.normal()
        if trial % 7 == 0:          # ties with the stored depth keep the old winner
            zt[base:base + LANES] = np.float32(k0 + dzdx * (DX / SUBPIXEL_F) + zy)
        w = [r[k] + np.arange(LANES) * d[k] for k in range(3)]
        dxi = DX + np.arange(LANES) * SUBPIXEL
        want = _scalar(zt, et, base, w, dxi, [zy] * LANES, n, k0, dzdx, 5)
        z2, e2 = zt.copy(), et.copy()
        _run(z2, e2, base, r, d, n, DX, k0, dzdx, zy, np.int32(5))
        assert np.array_equal(z2.view(np.int32), want[0].view(np.int32))
        assert np.array_equal(e2, want[1])
        # a trivially accepted run: the same depth test with every lane inside
        inside = [np.zeros(LANES, np.int64)] * 3
        want = _scalar(zt, et, base, inside, dxi, [zy] * LANES, n, k0, dzdx, 6)
        z2, e2 = zt.copy(), et.copy()
        _run_in(z2, e2, base, n, DX, k0, dzdx, zy, np.int32(6))
        assert np.array_equal(z2.view(np.int32), want[0].view(np.int32))
        assert np.array_equal(e2, want[1])


def test_lane_table_runs_match_the_scalar_loop():
    rng = np.random.default_rng(8)
    for trial in range(300):
        zt = rng.uniform(-1, 1, 40).astype(np.float32)
        et = rng.integers(0, 9, 40).astype(np.int32)
        base = int(rng.integers(0, 40 - LANES))
        lt = np.zeros((5, 16), np.int64)
        lt[:3] = rng.integers(-2 * SUBPIXEL, 2 * SUBPIXEL, (3, 16))
        lt[3:] = rng.integers(0, SUBPIXEL, (2, 16))
        o = int(rng.integers(0, 16 - LANES + 1))
        r = rng.integers(-SUBPIXEL, SUBPIXEL, 3).astype(np.int64)
        n = int(rng.integers(0, LANES + 2))
        span = 3000 if trial % 2 else 2**29       # the guard band's reach in sub-pixels
        DX, DY = (int(v) for v in rng.integers(-span, span, 2))
        k0, dzdx, dzdy = rng.normal(size=3)
        sl = slice(o, o + LANES)
        w = [r[k] + lt[k, sl] for k in range(3)]
        dyterm = dzdy * ((DY + lt[4, sl]).astype(np.float64) / SUBPIXEL_F)
        want = _scalar(zt, et, base, w, DX + lt[3, sl], dyterm, n, k0, dzdx, 3)
        z2, e2 = zt.copy(), et.copy()
        _run_table(z2, e2, base, r, lt, o, n, DX, DY, k0, dzdx, dzdy, np.int32(3))
        assert np.array_equal(z2.view(np.int32), want[0].view(np.int32))
        assert np.array_equal(e2, want[1])


@njit(cache=False)
def _bary(w0, w1, at, pl, r, sx, sy, n):
    return bary_run(w0, w1, at, pl, r, sx, sy, n)


@njit(cache=False)
def _bary_scalar(pl, r, sx, sy):
    return _bary_eval(pl, r, sx, sy)


def test_barycentric_runs_match_the_scalar_formula():
    """raster.bary_run (the listing's vector barycentrics at one sample per pixel) against
    _bary_eval per sample: the same float32 b0, b1 bits wherever it reports no clamped lane,
    and a report exactly when some lane below n is clamped or degenerate."""
    rng = np.random.default_rng(11)
    seen = {0: 0, 1: 0}
    for trial in range(400):
        pl = rng.normal(size=(3, 9)) * rng.choice([1e-3, 1.0, 1e4], 9)
        r = int(rng.integers(0, 3))
        if trial % 5 == 0:                                  # a plane that stays inside
            pl[r, [1, 2, 4, 5, 7, 8]] *= 1e-6
            pl[r, [0, 3, 6]] = np.abs(pl[r, [0, 3, 6]]) + 1.0
        if trial % 11 == 0:                                 # zero sum: the degenerate branch
            pl[r] = 0.0
        if trial % 13 == 0:
            pl[r, 0] = np.inf
        x = int(rng.integers(0, 4096))
        sx = (x * SUBPIXEL + int(rng.integers(0, SUBPIXEL))) / SUBPIXEL_F
        sy = (int(rng.integers(0, 4096)) * SUBPIXEL + 128) / SUBPIXEL_F
        n = int(rng.integers(1, LANES + 1))
        at = int(rng.integers(0, 8))
        w0 = np.full(at + 2 * LANES, np.float32(7), np.float32)
        w1 = w0.copy()
        bad = _bary(w0, w1, at, pl, r, sx, sy, n)
        want = [_bary_scalar(pl, r, sx + i, sy) for i in range(n)]
        assert bad == int(any(c for _, _, c in want)), trial
        seen[bad] += 1
        if not bad:
            assert np.array_equal(w0[at:at + n].view(np.int32),
                                  np.float32([b0 for b0, _, _ in want]).view(np.int32))
            assert np.array_equal(w1[at:at + n].view(np.int32),
                                  np.float32([b1 for _, b1, _ in want]).view(np.int32))
        assert (w0[:at] == 7).all() and (w0[at + LANES:] == 7).all()
    assert min(seen.values()) > 40, seen
