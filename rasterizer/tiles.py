"""The tile loop: one parallel region per frame does every bit of a tile's pixel work.

After clip/setup and binning (rasterizer.pipeline), tiles_worker runs on every worker thread
(rasterizer.sched), each taking the next tile from a shared atomic counter until none is left,
so a worker that loses its core holds up one tile, not a fixed share. Per tile, with every buffer
tile-local and in cache:

  1. raster     coverage and depth of the tile's bin entries (raster.raster_tile);
  2. list       the samples to shade, with triangle and perspective-correct barycentrics: every
                covered sample, or with per-pixel shading (MSAA) the first sample of each
                triangle in a pixel, weighted at the pixel centre when that lies inside; the
                frame-wide visibility buffer is written here only when asked for (vis);
  3. shade      the list sorted by material and shaded in blocks of TILE_BLOCK samples: the
                attributes that material uses, uv derivatives, texture lookups, normal/bump
                maps, its shader (interpolate.py and shade.py block kernels, chosen per block
                from the material table of rasterizer.pack);
  4. resolve    samples to pixels (box filter, float64 sums in sample order), the linear colour
                into Frame.color and, when asked for (image8), the 8-bit encoded image.

Every tile writes only its own pixels and every value depends only on its own sample's inputs,
so the image is bitwise the same for any thread count, tile order and tile size. Optional inputs
that change much code are None when absent and compiled out: the visibility buffer, the 8-bit
image, the float32 coverage variant (fverts) and the phase profile (prof); everything else is
decided per tile or per block at run time, so one compiled loop serves every scene.

The stages are separately compiled units called through an address table (rasterizer.stages):
a frame's table holds only the stages its materials use (stages_for), so a scene without
textures never compiles or loads the texture sampler, and no stage is compiled twice.

The tile loop's kernels never allocate, so numba's reference counting is off for them
(jit.INTERNAL: _nrt=False): with it on, every array taken out of the argument tuples or sliced
cost an atomic increment and decrement on its allocation's count - shared by all workers, so the
cache line moved between cores - about 1.9 us per tile call even for an empty tile.
"""
from . import _env  # noqa: F401

import numpy as np
from numba import njit

from . import stages as st
from .interpolate import (lerp_block, normal_block, tangent_block, uv_derivatives_block,
                          vertex_rows, weights_block)
from .jit import INTERNAL
from .lighting import shade_lit
from .limits import (ATTR_COLOR, ATTR_NORMAL, ATTR_POSITION, ATTR_TANGENT, ATTR_UV, ATTR_UVLEN,
                     FILTER_TRILINEAR, KD_MULT_BASE, KD_MULT_VERTEX, MF_BASE, MF_BUMP_C1,
                     MF_BUMP_C2, MF_DISP, MF_KA, MF_KS, MF_MID, MF_NMAP_STRENGTH, MF_SHININESS,
                     MI_ATTRS, MI_BUMP_MOVES, MI_BUMP_SCALED, MI_BUMP_TEX, MI_KA_KD, MI_KD_MULT,
                     MI_KD_TEX, MI_MIPMAPS, MI_NMAP_FLIP, MI_NMAP_OBJECT, MI_NMAP_TEX, MI_PER_PIXEL,
                     MI_SHADER, MI_SPECULAR, PH_INTERPOLATE, PH_LIST, PH_RASTER, PH_RESOLVE,
                     PH_SHADE, PH_TEXTURE, SHADER_BLINN_PHONG, SHADER_COLOR, SHADER_DEPTH,
                     SHADER_NORMAL, SHADER_REFERENCE, SUBPIXEL, SUBPIXEL_F, TI_FILTER, TI_LEVEL0,
                     TI_LUT, TI_NLEVELS, TI_WRAP, TILE_BLOCK, TS_BUMPED, TS_CLAMPED, TS_COLUMNS,
                     TS_COVERED, TS_LIT, TS_NORMAL_MAPPED, TS_SHADED, TS_TEXTURED)
from .raster import LANES, ZMAX, _bary_eval, bary_plane, raster_tile
from .resolve import encode_row
from .sched import NEXT, cycles, enter, fetch_add
from .shade import apply_bump, apply_normal_map, sample_block, shade_blinn_phong, shade_normal
from .stages import (B_1, B_2, BOOL, F32, F32_1, F32_2, F32_3, F64, F64_1, F64_2, F64_3, I8_1,
                     I32_1, I32_2, I32_3, I64, I64_1, I64_2, I64_3, NONE, U8_1, U8_3, invoke,
                     tuple_of)

F = np.float32
FASTMATH = {"contract"}      # why not more: see shade.py

# rows of a worker's float32 block scratch (TILE_BLOCK columns each)
R_POS, R_NRM, R_UV, R_COL, R_TAN, R_UVL, R_DUV, R_KD, R_NMT = 0, 3, 6, 8, 11, 15, 17, 21, 24
R_H0, R_HU, R_HV, R_SUV, R_BLK, R_RGB, R_W, R_WTS = 27, 30, 33, 36, 38, 50, 53, 56
BLOCK_ROWS = 59
# rows of a worker's int64 block scratch: object index, texture taps, mip level, vertex indices
I_OBJ, I_TAPS, I_LEV, I_V = 0, 1, 5, 6
BLOCK_IROWS = 9
MAX_SPP = 64

# the tuples the tile loop passes around (types as declared for the stages)
HI = tuple_of(I8_1, I64_1, F64_3)   # status, slot, tri64: clipped triangles (raster.bary_plane)
GEO = tuple_of(I64_1, I32_1, I32_1, I64_2, I32_2, F64_2, F32_2, I32_2, I64_2, I64, I64, I64, I64,
               BOOL, BOOL, HI)  # bins, entries, clip, faces, offsets, W, H, tile, tiles_x, flags
ATTRS = tuple_of(I32_1, I32_1, F32_3, F32_2, F32_2, F32_2, F32_2, F32_2, F32_2, F32_2, F32_1,
                 BOOL)          # tri_mat, tri_obj, obj_nmat, vertex attributes, affine w
MATS = tuple_of(I64_2, F32_2, I64_2, I64_2, F32_1, U8_1, F32_3, F32_1, F32_2, F32_2, F32_1,
                F64_1, F32_2, F32_1, F64_2)
#               packed tables (rasterizer.pack), ambient, point lights, eye, depth, the light
#               table of rasterizer.lighting (no rows: point lights only), shadow maps and table
VIS = tuple_of(I32_1, F32_1, F32_1, F32_1, I8_1)   # tri_id, zkey, b0, b1, clean flags
OUTP = tuple_of(F32_3, F32_1, I8_1, I8_1, BOOL, F32, U8_1, F32_1, I64_2)
#               colour, background, clean flags (colour, 8-bit), sRGB?, exposure, tables, counters
SCR = tuple_of(F32_3, I32_3, I64_3, F64_3, B_2, I64_3, F32_3, I64_3, I64_2, F32_2,
               I64_3)           # see Scratch


# ---------------------------------------------------------------------------------------------
# 2. list the samples to shade
# ---------------------------------------------------------------------------------------------
@njit(**INTERNAL)
def list_samples(px0, py0, px1, py1, j0, zt, et, bin_items, orig, clip, faces, hi, offs, width,
                 height, pixel_rate, pl, have, L_i, L_f, L_w, slot, vis, res):
    """Turn the tile's winners (et) into the list of samples to shade: L_i frame sample index
    (y * W + x) * S + s, L_f triangle, L_w rows b0, b1, zkey; slot[local sample] = its list
    entry (the shared one with per-pixel shading) or -1 (background). Barycentric planes are
    made once per bin entry that won a sample (pl, have; hi: clipped triangles' float64
    vertices, raster.bary_plane). vis: None, or (tri_id, zkey, b0, b1, ..)
    frame buffers written for every sample of the tile (b0/b1 at the sample itself).
    res[:3] <- (covered samples, clamped barycentrics, list length)."""
    S = offs.shape[0]
    tw = px1 - px0
    n = 0
    covered = 0
    clamped = 0
    for y in range(py0, py1):
        for x in range(px0, px1):
            lp = ((y - py0) * tw + (x - px0)) * S
            pix = (y * width + x) * S
            for s in range(S):
                j = et[lp + s] - 1
                if vis is not None:
                    vis[1][pix + s] = zt[lp + s]
                if j < 0:
                    slot[lp + s] = -1
                    if vis is not None:
                        vis[0][pix + s] = 0
                        vis[2][pix + s] = 0.0
                        vis[3][pix + s] = 0.0
                    continue
                f = np.int64(orig[bin_items[j0 + j]])
                covered += 1
                if not have[j]:
                    bary_plane(clip, faces, f, hi, width, height, pl, j)
                    have[j] = True
                sx = (x * SUBPIXEL + offs[s, 0]) / SUBPIXEL_F
                sy = (y * SUBPIXEL + offs[s, 1]) / SUBPIXEL_F
                b0 = 0.0
                b1 = 0.0
                c = 0
                if vis is not None or not pixel_rate:
                    b0, b1, c = _bary_eval(pl, j, sx, sy)
                if vis is not None:
                    vis[0][pix + s] = f + 1
                    vis[2][pix + s] = np.float32(b0)
                    vis[3][pix + s] = np.float32(b1)
                if not pixel_rate:
                    clamped += c
                    q = n
                    n += 1
                else:
                    # one shaded sample per pixel and triangle: the first one it covers
                    q = -1
                    for k in range(s):
                        qk = slot[lp + k]
                        if qk >= 0 and L_f[qk] == f:
                            q = qk
                            break
                    if q >= 0:
                        slot[lp + s] = q
                        continue
                    q = n
                    n += 1
                    # at the pixel centre when it lies inside (a fully covered pixel is shaded
                    # exactly there), else at this covered sample, like centroid sampling
                    b0, b1, c = _bary_eval(pl, j, x + 0.5, y + 0.5)
                    if c:
                        b0, b1, c = _bary_eval(pl, j, sx, sy)
                        clamped += c
                L_i[q] = pix + s
                L_f[q] = f
                L_w[0, q] = np.float32(b0)
                L_w[1, q] = np.float32(b1)
                L_w[2, q] = zt[lp + s]
                slot[lp + s] = q
    res[0] = covered
    res[1] = clamped
    res[2] = n


# ---------------------------------------------------------------------------------------------
# 3. shade: the stages of one block of one material
# ---------------------------------------------------------------------------------------------
@njit(**INTERNAL)
def interpolate_rows(m, bits, mip, f, idx, b0, b1, attrs, clip, faces, offs, width, height, B,
                     BI):
    """The attributes in `bits` (ATTR_*) of samples :m into their rows of B, and with `mip` the
    uv derivatives (interpolate.py block kernels)."""
    (tri_mat, tri_obj, obj_nmat, positions, normals, face_normals, uvs, colors, tangents, uvlen,
     affine_w, affine) = attrs
    v = BI[I_V:I_V + 3]
    vertex_rows(m, f, faces, v)
    w0, w1, w2 = B[R_W], B[R_W + 1], B[R_W + 2]
    if affine:
        weights_block(m, v, b0, b1, affine_w, w0, w1, w2)
    else:
        weights_block(m, v, b0, b1, None, w0, w1, w2)
    if bits & ATTR_POSITION:
        lerp_block(m, v, w0, w1, w2, positions, B[R_POS:R_POS + 3])
    if bits & ATTR_NORMAL:
        normal_block(m, f, v, w0, w1, w2, normals, face_normals, B[R_NRM:R_NRM + 3])
    if bits & ATTR_UV:
        lerp_block(m, v, w0, w1, w2, uvs, B[R_UV:R_UV + 2])
    if bits & ATTR_COLOR:
        lerp_block(m, v, w0, w1, w2, colors, B[R_COL:R_COL + 3])
    if bits & ATTR_TANGENT:
        tangent_block(m, v, w0, w1, w2, tangents, B[R_TAN:R_TAN + 4])
    if bits & ATTR_UVLEN:
        lerp_block(m, v, w0, w1, w2, uvlen, B[R_UVL:R_UVL + 2])
    if mip:
        uv_derivatives_block(m, f, idx, faces, clip, uvs, offs, width, height, B[R_DUV:R_DUV + 4])


@njit(**INTERNAL)
def shade_depth(m, z, near, far, ortho, rgb):
    """Depth shader: grey = 1 - (d - near) / (far - near), d the view distance from the depth
    key (float64, as buffers.zkey_to_depth), clamped to [0, 1]."""
    for k in range(m):
        zk = np.float64(z[k])
        d = (zk * (far - near) + (far + near)) / 2.0 if ortho else -1.0 / zk
        g = 1.0 - (d - near) / (far - near)
        g = min(max(g, 0.0), 1.0)
        rgb[0, k] = np.float32(g)
        rgb[1, k] = np.float32(g)
        rgb[2, k] = np.float32(g)


# ---------------------------------------------------------------------------------------------
# 4. resolve and write out
# ---------------------------------------------------------------------------------------------
@njit(fastmath=FASTMATH, **INTERNAL)
def resolve_tile(px0, py0, px1, py1, S, slot, lc, bg, color):
    """Box filter: each pixel is the mean of its S samples (float64 sums in sample order, exact
    to well under a float32 ulp up to 64 spp); a sample's colour is its list entry's (shared
    by the triangle's samples with per-pixel shading) or the background."""
    tw = px1 - px0
    inv = 1.0 / S
    for y in range(py0, py1):
        for x in range(px0, px1):
            lp = ((y - py0) * tw + (x - px0)) * S
            if S == 1:
                q = slot[lp]
                if q >= 0:
                    color[y, x, 0] = lc[0, q]
                    color[y, x, 1] = lc[1, q]
                    color[y, x, 2] = lc[2, q]
                else:
                    color[y, x, 0] = bg[0]
                    color[y, x, 1] = bg[1]
                    color[y, x, 2] = bg[2]
                continue
            r = 0.0
            g = 0.0
            b = 0.0
            for s in range(S):
                q = slot[lp + s]
                if q >= 0:
                    r += lc[0, q]
                    g += lc[1, q]
                    b += lc[2, q]
                else:
                    r += bg[0]
                    g += bg[1]
                    b += bg[2]
            color[y, x, 0] = F(r * inv)
            color[y, x, 1] = F(g * inv)
            color[y, x, 2] = F(b * inv)


@njit(**INTERNAL)
def fill_tile(px0, py0, px1, py1, bg, color):
    """The background into the tile's pixels, row by row as flat runs of floats."""
    n = (px1 - px0) * 3
    b0, b1, b2 = bg[0], bg[1], bg[2]
    for y in range(py0, py1):
        row = color[y, px0:px1].reshape(n)
        for i in range(0, n, 3):
            row[i] = b0
            row[i + 1] = b1
            row[i + 2] = b2


@njit(**INTERNAL)
def encode_tile(px0, py0, px1, py1, color, image8, srgb, scale, base, thr, tmp):
    """The tile's rows of color -> image8 (resolve.encode_row: the bytes of output.encode8)."""
    n = (px1 - px0) * 3
    for y in range(py0, py1):
        encode_row(color[y, px0:px1].reshape(n), n, srgb, scale, base, thr, tmp,
                   image8[y, px0:px1].reshape(n))


# ---------------------------------------------------------------------------------------------
# the stages (slots of the address table) with their declared argument types
# ---------------------------------------------------------------------------------------------
_RASTER_ARGS = (I64, I64, I64, I64, I64, I64, I32_1, I64_2, I32_2, F64_2, I64_2)
S_RASTER = st.declare("raster.raster_tile", raster_tile, _RASTER_ARGS + (NONE, F32_1, I32_1, I64_2))
S_RASTER_FLOAT = st.declare("raster.raster_tile/float", raster_tile,
                            _RASTER_ARGS + (F32_2, F32_1, I32_1, I64_2))
_LIST_ARGS = (I64, I64, I64, I64, I64, F32_1, I32_1, I32_1, I32_1, F32_2, I32_2, HI, I64_2, I64,
              I64, BOOL, F64_2, B_1, I64_1, I64_1, F32_2, I32_1)
S_LIST = st.declare("tiles.list_samples", list_samples, _LIST_ARGS + (NONE, I64_1))
S_LIST_VIS = st.declare("tiles.list_samples/vis", list_samples, _LIST_ARGS + (VIS, I64_1))
S_RESOLVE = st.declare("tiles.resolve_tile", resolve_tile,
                       (I64, I64, I64, I64, I64, I32_1, F32_2, F32_1, F32_3))
S_ENCODE = st.declare("tiles.encode_tile", encode_tile,
                      (I64, I64, I64, I64, F32_3, U8_3, BOOL, F32, U8_1, F32_1, F32_1))
S_INTERPOLATE = st.declare("tiles.interpolate_rows", interpolate_rows,
                           (I64, I64, BOOL, I64_1, I64_1, F32_1, F32_1, ATTRS, F32_2, I32_2,
                            I64_2, I64, I64, F32_2, I64_2))
_SAMPLE_TAIL = (I64_2, I64, I64, I64, I64, F32_2, F32_2, BOOL, I64, F32_2, I64_2, F32_2, I64_1)
S_SAMPLE = st.declare("shade.sample_block", sample_block, (F32_1, NONE) + _SAMPLE_TAIL)
S_SAMPLE_U8 = st.declare("shade.sample_block/u8", sample_block, (U8_1, F32_2) + _SAMPLE_TAIL)
_NMAP_ARGS = (I64, F32_2, F32_2, F32_2, F32, BOOL, BOOL)
S_NMAP = st.declare("shade.apply_normal_map", apply_normal_map, _NMAP_ARGS + (NONE, I64_1))
S_NMAP_OBJECT = st.declare("shade.apply_normal_map/object", apply_normal_map,
                           _NMAP_ARGS + (F32_3, I64_1))


def _bump_args(uvlen, pos):
    return (I64, F32_2, F32_2, F32_2, F32_2, F32_2, uvlen, F32, F32, BOOL, pos, F32, F32)


S_BUMP = st.declare("shade.apply_bump", apply_bump, _bump_args(NONE, NONE))
S_BUMP_SCALED = st.declare("shade.apply_bump/scaled", apply_bump, _bump_args(F32_2, NONE))
S_BUMP_MOVES = st.declare("shade.apply_bump/moves", apply_bump, _bump_args(NONE, F32_2))
S_BUMP_SCALED_MOVES = st.declare("shade.apply_bump/scaled+moves", apply_bump,
                                 _bump_args(F32_2, F32_2))
S_NORMAL = st.declare("shade.shade_normal", shade_normal, (I64, F32_2, F32_2))
S_DEPTH = st.declare("tiles.shade_depth", shade_depth, (I64, F32_1, F64, F64, BOOL, F32_2))
_BP_HEAD = (I64, F32_2, F32_2, F32_2, F32_1)
_BP_TAIL = (F32, F32_1, F32_2, F32_2, F32_1, F32_2, F32_2)
S_BLINN_PHONG = st.declare("shade.shade_blinn_phong", shade_blinn_phong,
                           _BP_HEAD + (F32_1,) + _BP_TAIL)
S_BLINN_PHONG_DIFFUSE = st.declare("shade.shade_blinn_phong/diffuse", shade_blinn_phong,
                                   _BP_HEAD + (NONE,) + _BP_TAIL)


@njit(**INTERNAL)
def _tick(prof, w, ph, c0):
    # phase ph of worker w ran since c0: add its ticks (prof None: not profiling)
    if prof is None:
        return c0
    c1 = cycles()
    prof[w, ph] += c1 - c0
    return c1


@njit(**INTERNAL)
def sample_texture(tab, ti, mats, uv, duv, use_duv, m, out, BI, wts):
    """Texture row ti of the packed tables sampled at uv[:, :m] -> out[:, :m]."""
    tex_i, levels = mats[2], mats[3]
    l0 = tex_i[ti, TI_LEVEL0]
    nl = tex_i[ti, TI_NLEVELS]
    filt = tex_i[ti, TI_FILTER]
    wrap = tex_i[ti, TI_WRAP]
    lr = tex_i[ti, TI_LUT]
    taps = BI[I_TAPS:I_TAPS + 4]
    if lr >= 0:
        invoke(tab, S_SAMPLE_U8, (mats[5], mats[6][lr], levels, l0, nl, filt, wrap, uv, duv,
                                  use_duv, m, out, taps, wts, BI[I_LEV]))
    else:
        invoke(tab, S_SAMPLE, (mats[4], None, levels, l0, nl, filt, wrap, uv, duv, use_duv, m,
                               out, taps, wts, BI[I_LEV]))


@njit(**INTERNAL)
def shade_material(tab, mt, m, f, idx, b0, b1, z, geo, attrs, mats, B, BI, counts, prof, w):
    """Shade samples :m of material mt (triangle f, frame sample index idx, barycentrics b0, b1,
    depth key z) -> B[R_RGB:R_RGB + 3]: interpolation, surface detail, kd, the shader.
    counts: the tile's stats row (which effects ran)."""
    clip, faces, offs, width, height = geo[6], geo[7], geo[8], geo[9], geo[10]
    tri_obj, obj_nmat = attrs[1], attrs[2]
    mat_i, mat_f, tex_i, levels = mats[0], mats[1], mats[2], mats[3]
    ambient, light_pos, light_int, eye, depth = mats[7], mats[8], mats[9], mats[10], mats[11]
    code = mat_i[mt, MI_SHADER]
    rgb = B[R_RGB:R_RGB + 3]
    if code == SHADER_REFERENCE:          # render.precision float64: shaded in NumPy afterwards
        for c in range(3):
            for k in range(m):
                rgb[c, k] = F(0)
        return
    c0 = cycles() if prof is not None else 0
    bits = mat_i[mt, MI_ATTRS]
    mip = mat_i[mt, MI_MIPMAPS] != 0
    if bits != 0:
        invoke(tab, S_INTERPOLATE, (m, bits, mip, f, idx, b0, b1, attrs, clip, faces, offs, width,
                                    height, B, BI))
    c0 = _tick(prof, w, PH_INTERPOLATE, c0)
    pos, nrm, uv = B[R_POS:R_POS + 3], B[R_NRM:R_NRM + 3], B[R_UV:R_UV + 2]
    col, tan, uvl = B[R_COL:R_COL + 3], B[R_TAN:R_TAN + 4], B[R_UVL:R_UVL + 2]
    duv, kd, wts = B[R_DUV:R_DUV + 4], B[R_KD:R_KD + 3], B[R_WTS:R_WTS + 3]
    per_pixel = mat_i[mt, MI_PER_PIXEL] != 0
    nt = mat_i[mt, MI_NMAP_TEX]
    if nt >= 0:
        texel = B[R_NMT:R_NMT + 3]
        sample_texture(tab, nt, mats, uv, duv, mip and tex_i[nt, TI_FILTER] == FILTER_TRILINEAR,
                       m, texel, BI, wts)
        strength = mat_f[mt, MF_NMAP_STRENGTH]
        flip = mat_i[mt, MI_NMAP_FLIP] != 0
        obj = BI[I_OBJ]
        if mat_i[mt, MI_NMAP_OBJECT]:
            for k in range(m):
                obj[k] = tri_obj[f[k]]
            invoke(tab, S_NMAP_OBJECT, (m, nrm, tan, texel, strength, flip, per_pixel, obj_nmat,
                                        obj))
        else:
            invoke(tab, S_NMAP, (m, nrm, tan, texel, strength, flip, per_pixel, None, obj))
        counts[TS_NORMAL_MAPPED] += m
    bt = mat_i[mt, MI_BUMP_TEX]
    if bt >= 0:
        # h at (u, v), (u + 1/w, v), (u, v + 1/h) (level-0 texels): three lookups with the map's
        # filter, trilinear ones all in the mip level of the sample's uv derivatives
        h0, hu, hv, suv = B[R_H0:R_H0 + 3], B[R_HU:R_HU + 3], B[R_HV:R_HV + 3], B[R_SUV:R_SUV + 2]
        tri = mip and tex_i[bt, TI_FILTER] == FILTER_TRILINEAR
        sample_texture(tab, bt, mats, uv, duv, tri, m, h0, BI, wts)
        l0 = tex_i[bt, TI_LEVEL0]
        du = F(1) / F(levels[l0, 1])
        dv = F(1) / F(levels[l0, 2])
        for k in range(m):
            suv[0, k] = uv[0, k] + du
            suv[1, k] = uv[1, k]
        sample_texture(tab, bt, mats, suv, duv, tri, m, hu, BI, wts)
        for k in range(m):
            suv[0, k] = uv[0, k]
            suv[1, k] = uv[1, k] + dv
        sample_texture(tab, bt, mats, suv, duv, tri, m, hv, BI, wts)
        c1, c2 = mat_f[mt, MF_BUMP_C1], mat_f[mt, MF_BUMP_C2]
        disp, mid = mat_f[mt, MF_DISP], mat_f[mt, MF_MID]
        moves = mat_i[mt, MI_BUMP_MOVES] != 0
        if mat_i[mt, MI_BUMP_SCALED]:
            if moves:
                invoke(tab, S_BUMP_SCALED_MOVES, (m, nrm, tan, h0, hu, hv, uvl, c1, c2, per_pixel,
                                                  pos, disp, mid))
            else:
                invoke(tab, S_BUMP_SCALED, (m, nrm, tan, h0, hu, hv, uvl, c1, c2, per_pixel,
                                            None, disp, mid))
        elif moves:
            invoke(tab, S_BUMP_MOVES, (m, nrm, tan, h0, hu, hv, None, c1, c2, per_pixel, pos,
                                       disp, mid))
        else:
            invoke(tab, S_BUMP, (m, nrm, tan, h0, hu, hv, None, c1, c2, per_pixel, None, disp,
                                 mid))
        counts[TS_BUMPED] += m

    if code == SHADER_NORMAL:
        c0 = _tick(prof, w, PH_TEXTURE, c0)
        invoke(tab, S_NORMAL, (m, nrm, rgb))
        _tick(prof, w, PH_SHADE, c0)
        return
    if code == SHADER_DEPTH:
        c0 = _tick(prof, w, PH_TEXTURE, c0)
        invoke(tab, S_DEPTH, (m, z, depth[0], depth[1], depth[2] != 0.0, rgb))
        _tick(prof, w, PH_SHADE, c0)
        return
    # kd per sample: the texel (times the vertex colour or the material colour), the vertex
    # colour, or the material colour
    kt = mat_i[mt, MI_KD_TEX]
    if kt >= 0:
        sample_texture(tab, kt, mats, uv, duv, mip and tex_i[kt, TI_FILTER] == FILTER_TRILINEAR,
                       m, kd, BI, wts)
        mult = mat_i[mt, MI_KD_MULT]
        if mult == KD_MULT_VERTEX:
            for c in range(3):
                for k in range(m):
                    kd[c, k] = kd[c, k] * col[c, k]
        elif mult == KD_MULT_BASE:
            for c in range(3):
                b = mat_f[mt, MF_BASE + c]
                for k in range(m):
                    kd[c, k] = kd[c, k] * b
        counts[TS_TEXTURED] += m
    elif bits & ATTR_COLOR:
        for c in range(3):
            for k in range(m):
                kd[c, k] = col[c, k]
    else:
        for c in range(3):
            b = mat_f[mt, MF_BASE + c]
            for k in range(m):
                kd[c, k] = b
    c0 = _tick(prof, w, PH_TEXTURE, c0)
    if code == SHADER_COLOR:
        for c in range(3):
            for k in range(m):
                rgb[c, k] = kd[c, k]
    elif code == SHADER_BLINN_PHONG:
        row = mat_f[mt]
        ka, ks, shin = row[MF_KA:MF_KA + 3], row[MF_KS:MF_KS + 3], row[MF_SHININESS]
        blk = B[R_BLK:R_BLK + 12]
        ka_kd = mat_i[mt, MI_KA_KD] != 0   # ka = kd: the kernels add 0·0, kd·Ia comes after
        amb = ka if ka_kd else ambient
        if mats[12].shape[0] > 0:          # directional / spot lights or shadows
            shade_lit(tab, mat_i[mt, MI_SPECULAR] != 0, m, pos, nrm, f, attrs[5], kd, ka, ks,
                      shin, amb, mats[12], eye, mats[13], mats[14], blk, rgb)
        elif mat_i[mt, MI_SPECULAR]:
            invoke(tab, S_BLINN_PHONG, (m, pos, nrm, kd, ka, ks, shin, amb, light_pos,
                                        light_int, eye, blk, rgb))
        else:
            invoke(tab, S_BLINN_PHONG_DIFFUSE, (m, pos, nrm, kd, ka, None, shin, amb,
                                                light_pos, light_int, eye, blk, rgb))
        if ka_kd:
            for c in range(3):
                for k in range(m):
                    rgb[c, k] = min(rgb[c, k] + kd[c, k] * ambient[c], F(1e37))
        counts[TS_LIT] += m
    _tick(prof, w, PH_SHADE, c0)


_SM = (I64_1, I64, I64, I64_1, I64_1, F32_1, F32_1, F32_1, GEO, ATTRS, MATS, F32_2, I64_2,
       I64_1)
F_SHADE_MATERIAL, SHADE_MATERIAL = st.declare_family("tiles.shade_material", shade_material,
                                                     [_SM + (NONE, I64), _SM + (I64_2, I64)])


@njit(**INTERNAL)
def shade_tile(tab, n, L_i, L_f, L_w, slot, nloc, geo, attrs, mats, order, moff, sorted_i,
               sorted_f, sorted_w, lc, B, BI, counts, prof, w):
    """Shade the tile's n listed samples -> lc[:, q] linear RGB of list entry q. With several
    materials the list is first sorted by material (counting sort) into the sorted_* arrays
    and the tile's slots (nloc samples) renumbered to match, so every material's samples are one
    contiguous run, shaded TILE_BLOCK at a time."""
    tri_mat = attrs[0]
    nmat = moff.shape[0] - 1
    src_i, src_f, src_w = L_i, L_f, L_w
    if nmat == 1:
        moff[0] = 0
        moff[1] = n
    else:
        for mt in range(nmat + 1):
            moff[mt] = 0
        for q in range(n):
            moff[tri_mat[L_f[q]] + 1] += 1
        for mt in range(nmat):
            moff[mt + 1] += moff[mt]
        for q in range(n):                  # order[q] <- the sorted position of entry q
            mt = tri_mat[L_f[q]]
            p = moff[mt]
            order[q] = p
            moff[mt] = p + 1
            sorted_i[p] = L_i[q]
            sorted_f[p] = L_f[q]
            sorted_w[0, p] = L_w[0, q]
            sorted_w[1, p] = L_w[1, q]
            sorted_w[2, p] = L_w[2, q]
        for mt in range(nmat, 0, -1):
            moff[mt] = moff[mt - 1]
        moff[0] = 0
        for k in range(nloc):
            if slot[k] >= 0:
                slot[k] = order[slot[k]]
        src_i, src_f, src_w = sorted_i, sorted_f, sorted_w
    rgb = B[R_RGB:R_RGB + 3]
    for mt in range(nmat):
        for q0 in range(moff[mt], moff[mt + 1], TILE_BLOCK):
            m = min(TILE_BLOCK, moff[mt + 1] - q0)
            q1 = q0 + m
            invoke(tab, F_SHADE_MATERIAL, (tab, mt, m, src_f[q0:q1], src_i[q0:q1],
                                           src_w[0][q0:q1], src_w[1][q0:q1], src_w[2][q0:q1],
                                           geo, attrs, mats, B, BI, counts, prof, w))
            for c in range(3):
                for k in range(m):
                    lc[c, q0 + k] = rgb[c, k]


# ---------------------------------------------------------------------------------------------
# one tile, and the loop over tiles
# ---------------------------------------------------------------------------------------------
@njit(**INTERNAL)
def render_tile(tab, t, w, geo, attrs, mats, outp, scr, fverts, vis, image8, prof):
    """All of tile t's work, on worker w's scratch (see the module docstring)."""
    (bin_off, bin_items, orig, edges, bbox, zplane, clip, faces, offs, width, height, tile,
     tiles_x, pixel_rate, shade_on, hi) = geo
    color, bg, color_clean, image_clean, srgb, scale, base8, thr8, tstats = outp
    S = offs.shape[0]
    px0 = (t % tiles_x) * tile
    py0 = (t // tiles_x) * tile
    px1 = min(px0 + tile, width)
    py1 = min(py0 + tile, height)
    j0 = bin_off[t]
    j1 = bin_off[t + 1]
    counts = tstats[t]
    for c in range(TS_COLUMNS):
        counts[c] = 0
    covered = 0
    if j1 > j0:
        c0 = cycles() if prof is not None else 0
        sf, si, sl = scr[0][w], scr[1][w], scr[2][w]
        zt, lw, lc = sf[0], sf[1:4], sf[4:7]
        et, slot, order = si[0], si[1], si[2]
        L_i, L_f, res = sl[0], sl[1], sl[2]
        pl, have, so = scr[3][w], scr[4][w], scr[5][w]
        if fverts is None:
            invoke(tab, S_RASTER, (px0, py0, px1, py1, j0, j1, bin_items, edges, bbox, zplane,
                                   offs, None, zt, et, so))
        else:
            invoke(tab, S_RASTER_FLOAT, (px0, py0, px1, py1, j0, j1, bin_items, edges, bbox,
                                         zplane, offs, fverts, zt, et, so))
        for j in range(j1 - j0):
            have[j] = False
        c0 = _tick(prof, w, PH_RASTER, c0)
        if vis is None:
            invoke(tab, S_LIST, (px0, py0, px1, py1, j0, zt, et, bin_items, orig, clip, faces,
                                 hi, offs, width, height, pixel_rate, pl, have, L_i, L_f, lw,
                                 slot, None, res))
        else:
            invoke(tab, S_LIST_VIS, (px0, py0, px1, py1, j0, zt, et, bin_items, orig, clip,
                                     faces, hi, offs, width, height, pixel_rate, pl, have, L_i,
                                     L_f, lw, slot, vis, res))
            vis[4][t] = 1 if res[0] == 0 else 0
        covered = res[0]
        counts[TS_COVERED] = res[0]
        counts[TS_CLAMPED] = res[1]
        counts[TS_SHADED] = res[2]
        c0 = _tick(prof, w, PH_LIST, c0)
        if shade_on and covered > 0:
            B, BI, moff = scr[6][w], scr[7][w], scr[8][w]
            s2 = scr[10][w]
            shade_tile(tab, res[2], L_i, L_f, lw, slot, (px1 - px0) * (py1 - py0) * S, geo, attrs,
                       mats, order, moff, s2[0], s2[1], sf[7:10], lc, B, BI, counts, prof, w)
            c0 = cycles() if prof is not None else 0
            invoke(tab, S_RESOLVE, (px0, py0, px1, py1, S, slot, lc, bg, color))
            color_clean[t] = 0
            if image8 is not None:
                invoke(tab, S_ENCODE, (px0, py0, px1, py1, color, image8, srgb, scale, base8,
                                       thr8, scr[9][w]))
                image_clean[t] = 0
            _tick(prof, w, PH_RESOLVE, c0)
            return
    elif vis is not None:
        if not vis[4][t]:
            # an empty bin: clear the tile's visibility samples unless they already are empty
            for y in range(py0, py1):
                base = (y * width + px0) * S
                for i in range(base, base + (px1 - px0) * S):
                    vis[0][i] = 0
                    vis[1][i] = ZMAX
                    vis[2][i] = 0.0
                    vis[3][i] = 0.0
            vis[4][t] = 1
    if not shade_on:
        return
    # nothing covered: background, unless the tile already holds it from an earlier frame
    if not color_clean[t]:
        fill_tile(px0, py0, px1, py1, bg, color)
        color_clean[t] = 1
    if image8 is not None and not image_clean[t]:
        invoke(tab, S_ENCODE, (px0, py0, px1, py1, color, image8, srgb, scale, base8, thr8,
                               scr[9][w]))
        image_clean[t] = 1


# render_tile's variants: member (fverts, vis, image8, prof given) as bits 1, 2, 4, 8
F_RENDER_TILE, RENDER_TILE = st.declare_family(
    "tiles.render_tile", render_tile,
    [(I64_1, I64, I64, GEO, ATTRS, MATS, OUTP, SCR, F32_2 if k & 1 else NONE,
      VIS if k & 2 else NONE, U8_3 if k & 4 else NONE, I64_2 if k & 8 else NONE)
     for k in range(16)])


@njit(_nrt=False, nogil=True, cache=True, error_model="numpy")
def tiles_worker(state, w, tab, order, geo, attrs, mats, outp, scr, fverts, vis, image8, prof):
    """The frame's tile loop as a worker of the pool (rasterizer.sched): the next tile of `order`
    from the shared counter until all are done."""
    if not enter(state):
        return False
    n = order.shape[0]
    while True:
        it = fetch_add(state, NEXT, 1)
        if it >= n:
            break
        invoke(tab, F_RENDER_TILE, (tab, order[it], w, geo, attrs, mats, outp, scr, fverts, vis,
                                    image8, prof))
    return True


# ---------------------------------------------------------------------------------------------
# Python side: per-worker scratch (kept between frames and renderers) and the call
# ---------------------------------------------------------------------------------------------
class Scratch:
    """Per-worker tile buffers, allocated once and reused by every frame of every renderer in
    the process (fresh arrays every frame would cost their page faults every frame)."""

    def __init__(self):
        self.key = None
        self.arrays = None
        self.bin_cap = 0

    def get(self, workers, tile, spp, nmat, bin_len):
        ts = tile * tile * spp
        key = (workers, ts, tile, nmat)
        if self.key != key:
            self.key = key
            self.bin_cap = 0
            pad = ts + LANES            # raster.depth_run may reach LANES - 1 past the tile
            self.arrays = [np.zeros((workers, 10, pad), F),       # zt, b0/b1/z, colours, sorted
                           np.zeros((workers, 3, pad), np.int32),  # winners, slots, order
                           np.zeros((workers, 3, ts), np.int64),  # list: sample index, triangle; counts
                           None, None,
                           np.zeros((workers, 5, MAX_SPP), np.int64),     # raster lane tables
                           np.zeros((workers, BLOCK_ROWS, TILE_BLOCK), F),
                           np.zeros((workers, BLOCK_IROWS, TILE_BLOCK), np.int64),
                           np.zeros((workers, nmat + 1), np.int64),
                           np.zeros((workers, tile * 3), F),
                           np.zeros((workers, 2, ts), np.int64)]   # sorted: sample index, triangle
        if bin_len > self.bin_cap or self.arrays[3] is None:
            self.bin_cap = max(bin_len, 2 * self.bin_cap, 64)
            self.arrays[3] = np.zeros((workers, self.bin_cap, 9))
            self.arrays[4] = np.zeros((workers, self.bin_cap), np.bool_)
        return tuple(self.arrays)


SCRATCH = Scratch()


def tile_order(bin_off: np.ndarray, clean=()) -> np.ndarray:
    """Tiles by estimated cost, dearest first (bin entries + 8 for the write-out of a non-empty
    tile): the workers take them in this order, so the last tiles handed out are the cheap ones
    and the workers finish together. The order decides only which worker renders a tile.
    clean: per-tile flags (int8, 1 = already holds what an empty tile writes) of every output
    the frame writes; a tile with an empty bin that is clean in all of them is left out."""
    work = np.diff(bin_off)
    cost = work + 8 * (work > 0)
    order = np.argsort(-cost, kind="stable")
    if clean:
        done = work == 0
        for flags in clean:
            done &= flags.view(np.bool_)
        order = order[~done[order]]
    return order.astype(np.int64)


def stages_for(mat_i, tex_i, vis, image8, fverts, prof, shading=True):
    """The stage slots a frame can call: the tile function and raster and listing (their
    variants), and with shading the resolve, the encode (image8) and exactly the stages the
    materials in mat_i use."""
    out = {S_RASTER if fverts is None else S_RASTER_FLOAT, S_LIST if vis is None else S_LIST_VIS,
           RENDER_TILE[(fverts is not None) + 2 * (vis is not None) + 4 * (image8 is not None)
                       + 8 * (prof is not None)]}
    if not shading:
        return sorted(out)
    out.add(SHADE_MATERIAL[prof is not None])
    out.add(S_RESOLVE)
    if image8 is not None:
        out.add(S_ENCODE)
    for row in mat_i:
        code = row[MI_SHADER]
        if code == SHADER_REFERENCE:
            continue
        if row[MI_ATTRS]:
            out.add(S_INTERPOLATE)
        if code == SHADER_NORMAL:
            out.add(S_NORMAL)
        elif code == SHADER_DEPTH:
            out.add(S_DEPTH)
        elif code == SHADER_BLINN_PHONG:
            out.add(S_BLINN_PHONG if row[MI_SPECULAR] else S_BLINN_PHONG_DIFFUSE)
        textures = [row[MI_NMAP_TEX], row[MI_BUMP_TEX]]
        if code in (SHADER_COLOR, SHADER_BLINN_PHONG):
            textures.append(row[MI_KD_TEX])
        for ti in textures:
            if ti >= 0:
                out.add(S_SAMPLE_U8 if tex_i[ti, TI_LUT] >= 0 else S_SAMPLE)
        if row[MI_NMAP_TEX] >= 0:
            out.add(S_NMAP_OBJECT if row[MI_NMAP_OBJECT] else S_NMAP)
        if row[MI_BUMP_TEX] >= 0:
            scaled, moves = row[MI_BUMP_SCALED], row[MI_BUMP_MOVES]
            out.add(S_BUMP_SCALED_MOVES if scaled and moves else S_BUMP_SCALED if scaled
                    else S_BUMP_MOVES if moves else S_BUMP)
    return sorted(out)
