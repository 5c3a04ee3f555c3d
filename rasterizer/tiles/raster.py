"""Coverage + depth of one tile (called by the tile loop, rasterizer.tiles.loop) and barycentric planes.

For every binned entry of the tile, raster_tile walks the entry's bbox inside the tile, evaluates
the three int64 edge equations per sample and depth-tests covered samples with a strict `<`, so
on equal depth the earlier (lower index) triangle keeps the sample. The exact path does each row
in runs of LANES samples with LLVM vector instructions and no branches (depth_run: numba leaves
such short rows scalar, and the tests at a span's ends and the depth test mispredict often);
every lane does the scalar formula's IEEE operations in its order, so the result is bit for bit
the same. At one sample per pixel the bbox goes in blocks of BLOCK rows x LANES pixels, each
classified exactly from its corners first (_block_class, as llvmpipe's 64 -> 16 -> 4 does): a
block outside an edge is skipped, and a block inside all three (the whole tile, inside a large
triangle) runs the depth test alone (depth_run_in, no edge tests).
Depth and the winner's bin position live in tile-local buffers (tile-major: ((y - py0) * tw +
x - px0) * S + s). Perspective-correct barycentrics of a winner come from its unclipped triangle
(bary_plane, _bary_eval; float64 coordinates for a clipped one), evaluated by the tile loop for
the samples it shades. raster_depth is the 1-sample path's depth keys alone, without the winner
stores, for depth-only passes (the shadow maps).
"""
from rasterizer.core import env as _env  # noqa: F401

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.core import cgutils
from numba.extending import intrinsic

from rasterizer.core.jit import INTERNAL
from rasterizer.core.limits import ST_CLIP, SUBPIXEL, SUBPIXEL_F

ZMAX = np.float32(np.finfo(np.float32).max)
LANES = 8                   # pixels of a row per depth_run (zt, et: LANES elements of slack)


def _vtypes():
    L = LANES
    return (ir.VectorType(ir.IntType(64), L), ir.VectorType(ir.DoubleType(), L),
            ir.VectorType(ir.FloatType(), L), ir.VectorType(ir.IntType(32), L))


def _splat(builder, v, vty):
    u = builder.insert_element(ir.Constant(vty, ir.Undefined), v, ir.Constant(ir.IntType(32), 0))
    return builder.shuffle_vector(u, ir.Constant(vty, ir.Undefined),
                                  ir.Constant(ir.VectorType(ir.IntType(32), LANES), [0] * LANES))


def _vptr(context, builder, ty, val, at, vty):
    data = context.make_array(ty)(context, builder, val).data
    return builder.bitcast(builder.gep(data, [at]), vty.as_pointer())


def _emit_run(context, builder, aty, args, rs, eoff, dx, dzdy_dy, n, k0, dzdx, jl):
    # the common part of every run: inside (rs None: only lane < n), depth key, depth test,
    # selects, stores
    vi64, vf64, vf32, vi32 = _vtypes()
    L = LANES
    lane = ir.Constant(vi64, list(range(L)))
    inside = builder.icmp_signed("<", lane, _splat(builder, n, vi64))
    if rs is not None:
        acc = None
        for r, off in zip(rs, eoff):
            v = builder.add(_splat(builder, r, vi64), off)
            acc = v if acc is None else builder.or_(acc, v)
        inside = builder.and_(builder.icmp_signed(">=", acc, ir.Constant(vi64, [0] * L)), inside)
    z = builder.fadd(builder.fadd(_splat(builder, k0, vf64),
                                  builder.fmul(_splat(builder, dzdx, vf64), dx)), dzdy_dy)
    z = builder.fptrunc(z, vf32)
    zp = _vptr(context, builder, aty[0], args[0], args[2], vf32)
    old = builder.load(zp, align=4)
    win = builder.and_(inside, builder.fcmp_ordered("<", z, old))
    builder.store(builder.select(win, z, old), zp, align=4)
    if not isinstance(aty[1], types.NoneType):         # et None: depth keys only
        ep = _vptr(context, builder, aty[1], args[1], args[2], vi32)
        eold = builder.load(ep, align=4)
        builder.store(builder.select(win, _splat(builder, jl, vi32), eold), ep, align=4)


def _lane_dx(builder, DX):
    # lane i's dx = (DX + i*SUBPIXEL) / SUBPIXEL_F as DX / SUBPIXEL_F + i: the same float64
    # (|DX| < 2^30 inside the guard band: both forms are exact) without a vector int64 ->
    # float64 conversion, which AVX2 does not have (LLVM makes it 8 scalar ones)
    vf64 = _vtypes()[1]
    d = builder.fmul(builder.sitofp(DX, ir.DoubleType()), ir.Constant(ir.DoubleType(),
                                                                       1.0 / SUBPIXEL_F))
    return builder.fadd(_splat(builder, d, vf64), ir.Constant(vf64, [float(i) for i in
                                                                     range(LANES)]))


def _arr1(a, dt):
    return isinstance(a, types.Array) and a.dtype == dt and a.layout == "C" and a.ndim == 1


def _winners(et):
    # et: the winners' int32 array, or None (a depth-only pass: no winner stores)
    return _arr1(et, types.int32) or isinstance(et, types.NoneType)


@intrinsic
def depth_run(typingctx, zt, et, base, r0, r1, r2, d0, d1, d2, n, DX, k0, dzdx, zy, jl):
    """One sample per pixel: pixels base .. base+LANES-1 of a row as LLVM vector operations, no
    branches. Lane i is inside when r_k + i*d_k >= 0 for all three edges and i < n; its depth
    key is float32((k0 + dzdx*dx) + zy), dx = (DX + i*SUBPIXEL) / SUBPIXEL_F, zy = dzdy*dy -
    the scalar loop's IEEE operations in its order, so bit for bit the same; inside and nearer
    (strict <) -> zt <- z, et <- jl, else the old values are written back. zt float32 / et
    int32 arrays need LANES elements from base; et None: depth keys only."""
    i64, f64 = types.int64, types.float64
    if not (_arr1(zt, types.float32) and _winners(et)):
        return None
    sig = types.void(zt, et, i64, i64, i64, i64, i64, i64, i64, i64, i64, f64, f64, f64,
                     types.int32)

    def codegen(context, builder, signature, args):
        base_, r0_, r1_, r2_, d0_, d1_, d2_, n_, DX_, k0_, dzdx_, zy_, jl_ = args[2:]
        vi64, vf64 = _vtypes()[:2]
        lane = ir.Constant(vi64, list(range(LANES)))
        eoff = [builder.mul(lane, _splat(builder, d, vi64)) for d in (d0_, d1_, d2_)]
        _emit_run(context, builder, signature.args, args, (r0_, r1_, r2_), eoff,
                  _lane_dx(builder, DX_), _splat(builder, zy_, vf64), n_, k0_, dzdx_, jl_)
        return context.get_dummy_value()

    return sig, codegen


@intrinsic
def depth_run_in(typingctx, zt, et, base, n, DX, k0, dzdx, zy, jl):
    """depth_run for a run whose samples are all inside the triangle (a trivially accepted
    block): no edge tests, lanes i < n only."""
    i64, f64 = types.int64, types.float64
    if not (_arr1(zt, types.float32) and _winners(et)):
        return None
    sig = types.void(zt, et, i64, i64, i64, f64, f64, f64, types.int32)

    def codegen(context, builder, signature, args):
        n_, DX_, k0_, dzdx_, zy_, jl_ = args[3:]
        vf64 = _vtypes()[1]
        _emit_run(context, builder, signature.args, args, None, None, _lane_dx(builder, DX_),
                  _splat(builder, zy_, vf64), n_, k0_, dzdx_, jl_)
        return context.get_dummy_value()

    return sig, codegen


@intrinsic
def depth_run_table(typingctx, zt, et, base, r0, r1, r2, lw0, lw1, lw2, fdx, fdy, o, n, DX, DY,
                    k0, dzdx, dzdy, jl):
    """depth_run for several samples per pixel: lane i is the lane tables' sample o+i, with
    edge values r_k + lw_k[o+i], dx = DX / SUBPIXEL_F + fdx[o+i] and dy = DY / SUBPIXEL_F +
    fdy[o+i] (depth key float32((k0 + dzdx*dx) + dzdy*dy)). lw_k: int64 arrays, fdx, fdy:
    float64 arrays (a sample's sub-pixel offsets / SUBPIXEL_F: the sums are exact, the
    float64 of (DX + offset) / SUBPIXEL_F), with LANES elements from o."""
    i64, f64 = types.int64, types.float64
    if not (_arr1(zt, types.float32) and _arr1(et, types.int32)
            and all(_arr1(a, i64) for a in (lw0, lw1, lw2))
            and all(_arr1(a, f64) for a in (fdx, fdy))):
        return None
    sig = types.void(zt, et, i64, i64, i64, i64, lw0, lw1, lw2, fdx, fdy, i64, i64, i64, i64,
                     f64, f64, f64, types.int32)

    def codegen(context, builder, signature, args):
        r0_, r1_, r2_ = args[3:6]
        o_, n_, DX_, DY_, k0_, dzdx_, dzdy_, jl_ = args[11:]
        vi64, vf64 = _vtypes()[:2]
        aty = signature.args

        def lanes(k, vty):
            return builder.load(_vptr(context, builder, aty[k], args[k], o_, vty), align=8)

        def sub(v, k):
            d = builder.fmul(builder.sitofp(v, ir.DoubleType()),
                             ir.Constant(ir.DoubleType(), 1.0 / SUBPIXEL_F))
            return builder.fadd(_splat(builder, d, vf64), lanes(k, vf64))

        _emit_run(context, builder, aty, args, (r0_, r1_, r2_),
                  [lanes(6, vi64), lanes(7, vi64), lanes(8, vi64)], sub(DX_, 9),
                  builder.fmul(_splat(builder, dzdy_, vf64), sub(DY_, 10)), n_, k0_, dzdx_, jl_)
        return context.get_dummy_value()

    return sig, codegen


@njit(**INTERNAL)
def _bary_plane(clip, faces, f, width, height, pl, r):
    # 2D homogeneous edge functions of the original triangle: with u_i = x_i - px*w_i and
    # v_i = y_i - py*w_i at the NDC sample position (px, py), a0 = u1*v2 - v1*u2 (and cyclic) is
    # affine in (px, py); b_i = a_i / sum(a) is already perspective-correct (no 1/w divide).
    # pl[r] <- a_i = pl[r,3i] + pl[r,3i+1]*sx + pl[r,3i+2]*sy in pixel coordinates.
    # float32 inputs make every product below exact in float64; each coefficient rounds once.
    ax = 2.0 / width
    ay = -2.0 / height
    i0 = faces[f, 0]
    i1 = faces[f, 1]
    i2 = faces[f, 2]
    x0 = np.float64(clip[i0, 0])
    y0 = np.float64(clip[i0, 1])
    w0 = np.float64(clip[i0, 3])
    x1 = np.float64(clip[i1, 0])
    y1 = np.float64(clip[i1, 1])
    w1 = np.float64(clip[i1, 3])
    x2 = np.float64(clip[i2, 0])
    y2 = np.float64(clip[i2, 1])
    w2 = np.float64(clip[i2, 3])
    # constants as np.int64: a bare 0/3/6 would compile one Literal[int] variant per value
    _plane_row(pl, r, np.int64(0), x1, y1, w1, x2, y2, w2, ax, ay)
    _plane_row(pl, r, np.int64(3), x2, y2, w2, x0, y0, w0, ax, ay)
    _plane_row(pl, r, np.int64(6), x0, y0, w0, x1, y1, w1, ax, ay)


@njit(**INTERNAL)
def bary_plane(clip, faces, f, hi, width, height, pl, r):
    """pl[r] <- the barycentric planes of input triangle f (see _bary_plane): for a triangle the
    front end clipped, from the float64 clip coordinates of its unclipped vertices (hi: a
    front.setup.Clipped, tri64[slot[f]] when status[f] is ST_CLIP; tri64 has no rows in a frame
    without clipping), else from the float32 ones. A huge clipped triangle's float32
    coordinates are off by up to 2^-24 of its size, which moves the point its barycentrics
    describe by as much (a 10^7 plane: by ~1 unit next to the camera)."""
    tri64 = hi.tri64
    if tri64.shape[0] > 0 and hi.status[f] == ST_CLIP:
        t = hi.slot[f]
        ax = 2.0 / width
        ay = -2.0 / height
        _plane_row(pl, r, np.int64(0), tri64[t, 1, 0], tri64[t, 1, 1], tri64[t, 1, 3],
                   tri64[t, 2, 0], tri64[t, 2, 1], tri64[t, 2, 3], ax, ay)
        _plane_row(pl, r, np.int64(3), tri64[t, 2, 0], tri64[t, 2, 1], tri64[t, 2, 3],
                   tri64[t, 0, 0], tri64[t, 0, 1], tri64[t, 0, 3], ax, ay)
        _plane_row(pl, r, np.int64(6), tri64[t, 0, 0], tri64[t, 0, 1], tri64[t, 0, 3],
                   tri64[t, 1, 0], tri64[t, 1, 1], tri64[t, 1, 3], ax, ay)
    else:
        _bary_plane(clip, faces, f, width, height, pl, r)


@njit(**INTERNAL)
def _plane_row(pl, r, c, xj, yj, wj, xk, yk, wk, ax, ay):
    K = xj * yk - yj * xk
    P = yj * wk - wj * yk              # d a / d px
    Q = wj * xk - xj * wk              # d a / d py
    pl[r, c] = K - P + Q               # px = ax*sx - 1, py = ay*sy + 1
    pl[r, c + 1] = P * ax
    pl[r, c + 2] = Q * ay


@njit(**INTERNAL)
def _bary_eval(pl, r, sx, sy):
    """-> (b0, b1, clamped) of plane row r at pixel-space sample (sx, sy)."""
    return bary_of(pl[r, 0] + pl[r, 1] * sx + pl[r, 2] * sy,
                   pl[r, 3] + pl[r, 4] * sx + pl[r, 5] * sy,
                   pl[r, 6] + pl[r, 7] * sx + pl[r, 8] * sy)


@intrinsic
def bary_run(typingctx, w0, w1, at, pl, r, sx, sy, n):
    """One sample per pixel: the barycentrics (bary_of) of plane row r of pl at the samples
    (sx + i, sy) of a row's run of LANES pixels as LLVM vector operations; float32 b0 and b1
    stored at w0[at + i], w1[at + i] for every lane (LANES elements of slack from at). Lane
    i's plane values, sum, 1 / sum and products are the scalar formula's IEEE operations in its
    order (_bary_eval, sx + i exact), so bit for bit the same. -> 1 when a lane i < n needs
    bary_of's other branches (a sum that is zero or not finite, a barycentric outside [0, 1]):
    the caller redoes the run with the scalar code; else 0."""
    i64, f64 = types.int64, types.float64
    if not (_arr1(w0, types.float32) and _arr1(w1, types.float32)
            and isinstance(pl, types.Array) and pl.dtype == f64 and pl.ndim == 2
            and pl.layout == "C"):
        return None
    sig = i64(w0, w1, i64, pl, i64, f64, f64, i64)

    def codegen(context, builder, signature, args):
        w0_, w1_, at_, pl_, r_, sx_, sy_, n_ = args
        vi64, vf64, vf32 = _vtypes()[:3]
        aty = signature.args[3]
        arr = context.make_array(aty)(context, builder, pl_)
        k64 = ir.IntType(64)
        c = [builder.load(cgutils.get_item_pointer(context, builder, aty, arr,
                                                   [r_, ir.Constant(k64, k)]))
             for k in range(9)]
        sxv = builder.fadd(_splat(builder, sx_, vf64),
                           ir.Constant(vf64, [float(i) for i in range(LANES)]))

        def plane(k):
            # (pl[r, 3k] + pl[r, 3k+1] * sx) + pl[r, 3k+2] * sy
            return builder.fadd(builder.fadd(_splat(builder, c[3 * k], vf64),
                                             builder.fmul(_splat(builder, c[3 * k + 1], vf64),
                                                          sxv)),
                                _splat(builder, builder.fmul(c[3 * k + 2], sy_), vf64))

        a0, a1, a2 = plane(0), plane(1), plane(2)
        s = builder.fadd(builder.fadd(a0, a1), a2)
        zero = ir.Constant(vf64, [0.0] * LANES)
        one = ir.Constant(vf64, [1.0] * LANES)
        # s != 0 and finite (s - s is 0 exactly when s is finite)
        ok = builder.and_(builder.fcmp_ordered("!=", s, zero),
                          builder.fcmp_ordered("==", builder.fsub(s, s), zero))
        inv = builder.fdiv(one, s)
        b = [builder.fmul(a, inv) for a in (a0, a1, a2)]
        out = builder.not_(ok)
        for bk in b:
            out = builder.or_(out, builder.or_(builder.fcmp_ordered("<", bk, zero),
                                               builder.fcmp_ordered(">", bk, one)))
        lane = ir.Constant(vi64, list(range(LANES)))
        out = builder.and_(out, builder.icmp_signed("<", lane, _splat(builder, n_, vi64)))
        for wk, wa, bk in ((w0_, signature.args[0], b[0]), (w1_, signature.args[1], b[1])):
            builder.store(builder.fptrunc(bk, vf32), _vptr(context, builder, wa, wk, at_, vf32),
                          align=4)
        bits = builder.bitcast(out, ir.IntType(LANES))
        return builder.zext(builder.icmp_unsigned("!=", bits, ir.Constant(ir.IntType(LANES), 0)),
                            k64)

    return sig, codegen


@njit(**INTERNAL)
def bary_of(a0, a1, a2):
    """-> (b0, b1, clamped) of the plane values a0, a1, a2 at a sample (_bary_eval)."""
    s = a0 + a1 + a2
    clamped = 0
    if s != 0.0 and np.isfinite(s):
        inv = 1.0 / s
        b0 = a0 * inv
        b1 = a1 * inv
        b2 = a2 * inv
    else:
        b0 = 1.0 / 3.0
        b1 = 1.0 / 3.0
        b2 = 1.0 / 3.0
        clamped = 1
    # last defence: samples of the snapped triangle may sit a fraction of a sub-pixel outside the
    # exact one; clamp and renormalise (counted, tests check it stays rare)
    if b0 < 0.0 or b1 < 0.0 or b2 < 0.0 or b0 > 1.0 or b1 > 1.0 or b2 > 1.0:
        clamped = 1
        b0 = min(max(b0, 0.0), 1.0)
        b1 = min(max(b1, 0.0), 1.0)
        b2 = min(max(b2, 0.0), 1.0)
        t = b0 + b1 + b2
        b0 /= t
        b1 /= t
    return b0, b1, clamped


@njit(**INTERNAL)
def _inside_float(fv, e, px, py):
    inside = True
    for k in range(3):
        k2 = (k + 1) % 3
        ax = fv[e, 2 * k]
        ay = fv[e, 2 * k + 1]
        bx = fv[e, 2 * k2]
        by = fv[e, 2 * k2 + 1]
        if (bx - ax) * (py - ay) - (by - ay) * (px - ax) < np.float32(0):
            inside = False
    return inside


BLOCK = LANES               # trivial accept / reject blocks: BLOCK rows x one run of LANES pixels


@njit(**INTERNAL)
def _block_class(r0, r1, r2, d0, d1, d2, v0, v1, v2, n, h):
    """A block of h rows x n pixels whose first sample has edge values r_k (steps d_k per
    pixel, v_k per row): 1 when every sample is inside all three edges, -1 when none is inside
    one of them, else 0. Exact: an edge function is affine, so its least and greatest values
    over the block are at its corners (int64, no rounding)."""
    lo_all = True
    for k in range(3):
        r = r0 if k == 0 else (r1 if k == 1 else r2)
        dx = (n - 1) * (d0 if k == 0 else (d1 if k == 1 else d2))
        dy = (h - 1) * (v0 if k == 0 else (v1 if k == 1 else v2))
        if r + max(dx, 0) + max(dy, 0) < 0:
            return -1
        if r + min(dx, 0) + min(dy, 0) < 0:
            lo_all = False
    return 1 if lo_all else 0


@njit(**INTERNAL)
def _raster_one(e, jl, rect, py0, tw, lp0, edges, zplane, ox, oy, zt, et):
    """One sample per pixel, exact edges: the entry's pixels rect = (x0, y0, x1, y1), [x0, x1] x
    [y0, y1], in blocks of
    BLOCK rows x LANES pixels (a block bigger than one run is classified first: rejected
    blocks are skipped, accepted ones take depth_run_in, with no edge tests), each block row
    one vector run. lp0: the tile-local sample index of pixel (x0, py0)."""
    x0, y0, x1, y1 = rect
    A0 = edges[e, 0]
    B0 = edges[e, 1]
    A1 = edges[e, 3]
    B1 = edges[e, 4]
    A2 = edges[e, 6]
    B2 = edges[e, 7]
    k0 = zplane[e, 0]
    dzdx = zplane[e, 1]
    dzdy = zplane[e, 2]
    X0 = np.int64(zplane[e, 3])
    Y0 = np.int64(zplane[e, 4])
    d0, d1, d2 = A0 * SUBPIXEL, A1 * SUBPIXEL, A2 * SUBPIXEL
    v0, v1, v2 = B0 * SUBPIXEL, B1 * SUBPIXEL, B2 * SUBPIXEL
    SX = x0 * SUBPIXEL + ox
    nx = x1 - x0 + 1
    for by in range(y0, y1 + 1, BLOCK):
        h = min(BLOCK, y1 + 1 - by)
        SY = by * SUBPIXEL + oy
        q0 = A0 * SX + B0 * SY + edges[e, 2]
        q1 = A1 * SX + B1 * SY + edges[e, 5]
        q2 = A2 * SX + B2 * SY + edges[e, 8]
        for c in range(0, nx, LANES):
            n = min(LANES, nx - c)
            r0, r1, r2 = q0 + c * d0, q1 + c * d1, q2 + c * d2
            cls = _block_class(r0, r1, r2, d0, d1, d2, v0, v1, v2, n, h) if n * h > LANES else 0
            if cls < 0:
                continue
            DX = SX - X0 + c * SUBPIXEL
            for i in range(h):
                zy = dzdy * (np.float64(SY + i * SUBPIXEL - Y0) / SUBPIXEL_F)
                lp = lp0 + (by + i - py0) * tw + c
                if cls > 0:
                    depth_run_in(zt, et, lp, n, DX, k0, dzdx, zy, jl)
                else:
                    depth_run(zt, et, lp, r0 + i * v0, r1 + i * v1, r2 + i * v2, d0, d1, d2, n,
                              DX, k0, dzdx, zy, jl)


@njit(**INTERNAL)
def _raster_table(e, jl, rect, py0, tw, lp0, edges, zplane, offs, zt, et, so):
    """Several samples per pixel, exact edges: each row of rect = (x0, y0, x1, y1) in vector runs
    over lane tables of a group of P pixels x S samples (G = max(S, LANES) lanes): lane
    q = p*S + s holds pixel p's sample s relative to the group's first pixel - its edge offsets
    (so[0..2]), x and y in pixels (so[3], so[4], float64). lp0: as _raster_one's, in samples."""
    x0, y0, x1, y1 = rect
    S = offs.shape[0]
    sf = so.view(np.float64)
    G = max(S, LANES)
    P = G // S                          # pixels per lane group (sample counts: powers of two)
    A0, B0, C0 = edges[e, 0], edges[e, 1], edges[e, 2]
    A1, B1, C1 = edges[e, 3], edges[e, 4], edges[e, 5]
    A2, B2, C2 = edges[e, 6], edges[e, 7], edges[e, 8]
    d0, d1, d2 = A0 * SUBPIXEL, A1 * SUBPIXEL, A2 * SUBPIXEL
    for p in range(P):
        for s in range(S):
            q = p * S + s
            so[0, q] = p * d0 + A0 * offs[s, 0] + B0 * offs[s, 1]
            so[1, q] = p * d1 + A1 * offs[s, 0] + B1 * offs[s, 1]
            so[2, q] = p * d2 + A2 * offs[s, 0] + B2 * offs[s, 1]
            sf[3, q] = (p * SUBPIXEL + offs[s, 0]) / SUBPIXEL_F
            sf[4, q] = offs[s, 1] / SUBPIXEL_F
    nx = x1 - x0 + 1
    ns = nx * S
    DX = x0 * SUBPIXEL - np.int64(zplane[e, 3])
    for y in range(y0, y1 + 1):
        SYb = y * SUBPIXEL
        r0 = A0 * (x0 * SUBPIXEL) + B0 * SYb + C0
        r1 = A1 * (x0 * SUBPIXEL) + B1 * SYb + C1
        r2 = A2 * (x0 * SUBPIXEL) + B2 * SYb + C2
        row = lp0 + (y - py0) * tw * S
        for g in range(0, nx, P):
            for o in range(0, G, LANES):
                q0 = g * S + o
                depth_run_table(zt, et, row + q0, r0 + g * d0, r1 + g * d1, r2 + g * d2,
                                so[0], so[1], so[2], sf[3], sf[4], o, ns - q0,
                                DX + g * SUBPIXEL, SYb - np.int64(zplane[e, 4]), zplane[e, 0],
                                zplane[e, 1], zplane[e, 2], jl)


@njit(**INTERNAL)
def _raster_float(e, jl, rect, px0, py0, tw, zplane, offs, fverts, zt, et):
    """The accuracy ladder's float32 edge functions (no tie rule), one sample at a time, over
    rect = (x0, y0, x1, y1)."""
    x0, y0, x1, y1 = rect
    S = offs.shape[0]
    k0, dzdx, dzdy = zplane[e, 0], zplane[e, 1], zplane[e, 2]
    X0 = np.int64(zplane[e, 3])
    Y0 = np.int64(zplane[e, 4])
    for y in range(y0, y1 + 1):
        SYb = y * SUBPIXEL
        row = ((y - py0) * tw - px0) * S
        for x in range(x0, x1 + 1):
            pix = row + x * S
            for s in range(S):
                if _inside_float(fverts, e, np.float32(x + offs[s, 0] / SUBPIXEL_F),
                                 np.float32(y + offs[s, 1] / SUBPIXEL_F)):
                    dx = np.float64(x * SUBPIXEL + offs[s, 0] - X0) / SUBPIXEL_F
                    dy = np.float64(SYb + offs[s, 1] - Y0) / SUBPIXEL_F
                    z = np.float32(k0 + dzdx * dx + dzdy * dy)
                    if z < zt[pix + s]:
                        zt[pix + s] = z
                        et[pix + s] = jl


@njit(**INTERNAL)
def raster_tile(box, j0, j1, bin_items, edges, bbox, zplane, offs, fverts, zt, et, so):
    """Coverage and depth of bin entries j0..j1-1 (bin_items) over the tile's pixels box =
    (px0, py0, px1, py1), [px0, px1) x [py0, py1): zt <- nearest depth key per tile sample (ZMAX where empty), et <- bin position
    j - j0 + 1 of its winner (0 where empty). fverts is None for the exact int64 path; (E,6)
    float32 window coordinates select the accuracy-ladder variant with float32 edge functions
    and no tie rule (cracks/double hits). so: (5, >= max(S, LANES)) int64 scratch. The exact
    path evaluates each bbox row in vector runs of LANES samples (_raster_one in trivially
    accepted and rejected blocks at one sample per pixel, _raster_table above); zt and et need
    LANES elements of slack past the tile's samples."""
    px0, py0, px1, py1 = box
    S = offs.shape[0]
    tw = px1 - px0
    for i in range(tw * (py1 - py0) * S):
        zt[i] = ZMAX
        et[i] = 0
    for j in range(j0, j1):
        e = bin_items[j]
        jl = np.int32(j - j0 + 1)       # et holds the bin position: planes are per entry
        rect = _in_tile(bbox, e, px0, py0, px1, py1)
        if fverts is not None:
            _raster_float(e, jl, rect, px0, py0, tw, zplane, offs, fverts, zt, et)
        elif S == 1:
            _raster_one(e, jl, rect, py0, tw, rect[0] - px0, edges, zplane, offs[0, 0],
                        offs[0, 1], zt, et)
        else:
            _raster_table(e, jl, rect, py0, tw, (rect[0] - px0) * S, edges, zplane, offs, zt,
                          et, so)


@njit(**INTERNAL)
def _in_tile(bbox, e, px0, py0, px1, py1):
    """Entry e's pixel bounds inside the tile [px0, px1) x [py0, py1) (inclusive)."""
    return (max(np.int64(bbox[e, 0]), px0), max(np.int64(bbox[e, 1]), py0),
            min(np.int64(bbox[e, 2]), px1 - 1), min(np.int64(bbox[e, 3]), py1 - 1))


@njit(**INTERNAL)
def raster_depth(px0, py0, px1, py1, j0, j1, bin_items, edges, bbox, zplane, offs, zt):
    """raster_tile's depth keys alone, for a depth-only pass (the shadow maps) at one sample
    per pixel with exact edges: zt <- the nearest depth key per tile pixel, ZMAX where empty -
    the same bits as raster_tile's zt (the winner stores are left out; they cost a third of
    the time)."""
    tw = px1 - px0
    for i in range(tw * (py1 - py0)):
        zt[i] = ZMAX
    for j in range(j0, j1):
        e = bin_items[j]
        rect = _in_tile(bbox, e, px0, py0, px1, py1)
        _raster_one(e, np.int32(0), rect, py0, tw, rect[0] - px0, edges, zplane, offs[0, 0],
                    offs[0, 1], zt, None)
