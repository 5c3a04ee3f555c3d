"""The tile loop's shading step: a tile's listed samples sorted by material, shaded in blocks.

rasterizer.tiles.loop lists the samples each tile must shade (triangle, perspective-correct
barycentrics, depth key); shade_tile here sorts them by material (a counting sort, so each
material's samples are one contiguous run) and hands each run to shade_material TILE_BLOCK
samples at a time: the attributes that material uses (interpolate_rows), uv derivatives for
mip-mapped lookups, texture taps, normal or bump maps, then its shader (normal, unlit colour,
depth, or Blinn-Phong - the seed's point-light kernel, or rasterizer.tiles.lighting's when the scene
has directional, spot or shadowed lights). What a material uses are numbers in the packed tables
of rasterizer.prepare.pack, read once per block, so one compiled loop serves every scene; the block
kernels themselves live in interpolate.py, shade.py and lighting.py and are called through the
stage address table (rasterizer.core.stages: declared below with their argument types).

Touches: the worker's block scratch (B float32 rows R_*, BI int64 rows I_*), the tile's list and
its per-entry colours (lc); reads the frame's geometry, attributes and packed material tables.
"""
from rasterizer.core import env as _env  # noqa: F401

import numpy as np
from numba import njit

from rasterizer.core import stages as st
from rasterizer.tiles.aniso import S_SAMPLE_ANISO
from rasterizer.tiles.area_soft import AREA_ROWS
from rasterizer.tiles.interpolate import (lerp_block, normal_block, tangent_block,
                                          uv_derivatives_block, vertex_rows, weights_block)
from rasterizer.core.jit import INTERNAL
from rasterizer.tiles.lighting import shade_lit
from rasterizer.tiles.pbr import shade_pbr_lit
from rasterizer.core.limits import (MF_AO_STRENGTH, MF_EMISSIVE, MF_METALLIC, MF_ROUGHNESS,
                                    MI_AO_TEX, MI_EM_TEX, MI_MR_TEX, SHADER_PBR)
from rasterizer.core.limits import (ATTR_COLOR, ATTR_NORMAL, ATTR_POSITION, ATTR_TANGENT, ATTR_UV,
                                    ATTR_UVLEN, FILTER_ANISOTROPIC, KD_MULT_BASE,
                                    KD_MULT_VERTEX, MF_BASE, MF_BUMP_C1, MF_BUMP_C2, MF_DISP, MF_KA,
                                    MF_KS, MF_MID, MF_NMAP_STRENGTH, MF_SHININESS, MI_ATTRS,
                                    MI_BUMP_MOVES, MI_BUMP_SCALED, MI_BUMP_TEX, MI_KA_KD,
                                    MI_KD_MULT, MI_KD_TEX, MI_MIPMAPS, MI_NMAP_FLIP, MI_NMAP_OBJECT,
                                    MI_NMAP_TEX, MI_PER_PIXEL, MI_SHADER, MI_SPECULAR,
                                    PH_INTERPOLATE, PH_SHADE, PH_TEXTURE, SHADER_BLINN_PHONG,
                                    SHADER_COLOR, SHADER_DEPTH, SHADER_NORMAL, SHADER_REFERENCE,
                                    TI_ANISO, TI_FILTER, TI_LEVEL0, TI_LUT, TI_NLEVELS, TI_WRAP,
                                    TILE_BLOCK, TS_BUMPED, TS_LIT, TS_NORMAL_MAPPED, TS_TEXTURED)
from rasterizer.core.limits import ALPHA_BLEND, MI_ALPHA_MODE, MI_ALPHA_TEX
from rasterizer.core.sched import cycles
from rasterizer.tiles.shade import (HEIGHTS, SURFACE, Heights, Surface, apply_bump,
                                    apply_normal_map, sample_block, shade_blinn_phong, shade_normal)
from typing import NamedTuple

from rasterizer.core.stages import (B_2, BOOL, F32, F32_1, F32_2, F32_3, F64, F64_1, F64_2,
                                    F64_3, I32_1, I32_3, I64, I64_1, I64_2, I64_3, NONE, U8_1,
                                    invoke, named_of)
from rasterizer.front.binning import GEOMETRY
from rasterizer.prepare.pack import Materials
from rasterizer.prepare.prepared import Attributes

F = np.float32

# rows of a worker's float32 block scratch (TILE_BLOCK columns each)
R_POS, R_NRM, R_UV, R_COL, R_TAN, R_UVL, R_DUV, R_KD, R_NMT = 0, 3, 6, 8, 11, 15, 17, 21, 24
R_H0, R_HU, R_HV, R_SUV, R_BLK, R_RGB, R_W, R_WTS, R_ALP = 27, 30, 33, 36, 38, 50, 53, 56, 59
R_MRA, R_EM, R_TX = 62, 65, 68       # pbr: metallic, roughness, occlusion; emissive; a texel
R_AREA = 71                          # area lights' scratch (AREA_ROWS rows)
BLOCK_ROWS = R_AREA + AREA_ROWS
# rows of a worker's int64 block scratch: object index, texture taps, mip level, vertex indices
I_OBJ, I_TAPS, I_LEV, I_V = 0, 1, 5, 6
BLOCK_IROWS = 9

# the named inputs the tile loop passes around, as declared for the stages (geometry:
# rasterizer.front.binning.GEOMETRY; the classes of these two live in rasterizer.prepare, which
# does not import numba)
ATTRIBUTES = named_of(Attributes, I32_1, I32_1, F32_3, F32_2, F32_2, F32_2, F32_2, F32_2, F32_2,
                      F32_2, F32_1, BOOL)
MATERIALS = named_of(Materials, I64_2, F32_2, I64_2, I64_2, F32_1, U8_1, F32_3, F32_1, F32_2,
                     F32_2, F32_1, F64_1, F32_2, F32_1, F64_2)


class TileScratch(NamedTuple):
    """The tile loop's per-worker buffers (first axis: the worker; rasterizer.tiles.loop.Scratch
    allocates them once per process), tile-local and reused by every tile."""
    floats: np.ndarray    # (W, 10, tile samples + LANES) float32: rows SF_*
    ints: np.ndarray      # (W, 3, tile samples + LANES) int32: rows SI_*
    lists: np.ndarray     # (W, 3, tile samples) int64: rows SL_*
    planes: np.ndarray    # (W, bin capacity, 9) float64 barycentric planes (raster.bary_plane)
    have: np.ndarray      # (W, bin capacity) bool: plane made
    lanes: np.ndarray     # (W, 5, MAX_SPP) int64 raster lane tables
    block: np.ndarray     # (W, BLOCK_ROWS, TILE_BLOCK) float32 block scratch (R_*)
    iblock: np.ndarray    # (W, BLOCK_IROWS, TILE_BLOCK) int64 block scratch (I_*)
    moff: np.ndarray      # (W, materials + 1) int64 per-material list offsets
    row: np.ndarray       # (W, 3 * tile) float32: one encoded row
    sorted: np.ndarray    # (W, 2, tile samples) int64: the list sorted by material (SL_ rows)


# rows of TileScratch.floats: depth key, list b0/b1/z, list colours, sorted b0/b1/z
SF_Z, SF_W, SF_RGB, SF_SW = 0, 1, 4, 7
# rows of TileScratch.ints: winning bin entry, sample -> list entry, list entry -> sorted
SI_WIN, SI_SLOT, SI_ORDER = 0, 1, 2
# rows of TileScratch.lists: frame sample index, triangle; [SL_RES, :3] the listing's counts
SL_IDX, SL_TRI, SL_RES = 0, 1, 2

class BlockSamples(NamedTuple):
    """One block of one material's listed samples (shade_tile's runs), TILE_BLOCK at most."""
    f: np.ndarray         # int64 triangle
    idx: np.ndarray       # int64 frame sample index
    b0: np.ndarray        # float32 perspective-correct barycentrics b0, b1
    b1: np.ndarray
    z: np.ndarray         # float32 depth key


BLOCK_SAMPLES = named_of(BlockSamples, I64_1, I64_1, F32_1, F32_1, F32_1)

SCR = named_of(TileScratch, F32_3, I32_3, I64_3, F64_3, B_2, I64_3, F32_3, I64_3, I64_2, F32_2,
               I64_3)

# ---------------------------------------------------------------------------------------------
# 3. shade: the stages of one block of one material
# ---------------------------------------------------------------------------------------------
@njit(**INTERNAL)
def interpolate_rows(m, bits, mip, f, idx, b0, b1, geo, attrs, B, BI):
    """The attributes in `bits` (ATTR_*) of samples :m into their rows of B, and with `mip` the
    uv derivatives (interpolate.py block kernels)."""
    a = attrs
    v = BI[I_V:I_V + 3]
    vertex_rows(m, f, geo.faces, v)
    w0, w1, w2 = B[R_W], B[R_W + 1], B[R_W + 2]
    if a.affine:
        weights_block(m, v, b0, b1, a.affine_w, w0, w1, w2)
    else:
        weights_block(m, v, b0, b1, None, w0, w1, w2)
    if bits & ATTR_POSITION:
        lerp_block(m, v, w0, w1, w2, a.positions, B[R_POS:R_POS + 3])
    if bits & ATTR_NORMAL:
        normal_block(m, f, v, w0, w1, w2, a.normals, a.face_normals, B[R_NRM:R_NRM + 3])
    if bits & ATTR_UV:
        lerp_block(m, v, w0, w1, w2, a.uvs, B[R_UV:R_UV + 2])
    if bits & ATTR_COLOR:
        lerp_block(m, v, w0, w1, w2, a.colors, B[R_COL:R_COL + 3])
    if bits & ATTR_TANGENT:
        tangent_block(m, v, w0, w1, w2, a.tangents, B[R_TAN:R_TAN + 4])
    if bits & ATTR_UVLEN:
        lerp_block(m, v, w0, w1, w2, a.uvlen, B[R_UVL:R_UVL + 2])
    if mip:
        uv_derivatives_block(m, f, idx, geo.faces, geo.clip, a.uvs, geo.offs, geo.width,
                             geo.height, B[R_DUV:R_DUV + 4])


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



S_INTERPOLATE = st.declare("tile_shade.interpolate_rows", interpolate_rows,
                           (I64, I64, BOOL, I64_1, I64_1, F32_1, F32_1, GEOMETRY, ATTRIBUTES,
                            F32_2, I64_2))
_SAMPLE_TAIL = (I64_2, I64_1, F32_2, F32_2, BOOL, I64, F32_2, I64_2, F32_2, I64_1)
S_SAMPLE = st.declare("shade.sample_block", sample_block, (F32_1, NONE) + _SAMPLE_TAIL)
S_SAMPLE_U8 = st.declare("shade.sample_block/u8", sample_block, (U8_1, F32_2) + _SAMPLE_TAIL)
_NMAP_ARGS = (I64, F32_2, F32_2, F32_2, F32, BOOL, BOOL)
S_NMAP = st.declare("shade.apply_normal_map", apply_normal_map, _NMAP_ARGS + (NONE, I64_1))
S_NMAP_OBJECT = st.declare("shade.apply_normal_map/object", apply_normal_map,
                           _NMAP_ARGS + (F32_3, I64_1))


def _bump_args(uvlen, pos):
    return (I64, F32_2, F32_2, HEIGHTS, uvlen, F32, F32, BOOL, pos, F32, F32)


S_BUMP = st.declare("shade.apply_bump", apply_bump, _bump_args(NONE, NONE))
S_BUMP_SCALED = st.declare("shade.apply_bump/scaled", apply_bump, _bump_args(F32_2, NONE))
S_BUMP_MOVES = st.declare("shade.apply_bump/moves", apply_bump, _bump_args(NONE, F32_2))
S_BUMP_SCALED_MOVES = st.declare("shade.apply_bump/scaled+moves", apply_bump,
                                 _bump_args(F32_2, F32_2))
S_NORMAL = st.declare("shade.shade_normal", shade_normal, (I64, F32_2, F32_2))
S_DEPTH = st.declare("tile_shade.shade_depth", shade_depth, (I64, F32_1, F64, F64, BOOL, F32_2))
_BP_HEAD = (I64, SURFACE, F32_1)
_BP_TAIL = (F32, F32_1, F32_2, F32_2, F32_1, F32_2, F32_2)
S_BLINN_PHONG = st.declare("shade.shade_blinn_phong", shade_blinn_phong,
                           _BP_HEAD + (F32_1,) + _BP_TAIL)
S_BLINN_PHONG_DIFFUSE = st.declare("shade.shade_blinn_phong/diffuse", shade_blinn_phong,
                                   _BP_HEAD + (NONE,) + _BP_TAIL)


@njit(**INTERNAL)
def tick_phase(prof, w, ph, c0):
    # phase ph of worker w ran since c0: add its ticks (prof None: not profiling)
    if prof is None:
        return c0
    c1 = cycles()
    prof[w, ph] += c1 - c0
    return c1


@njit(**INTERNAL)
def sample_texture(tab, ti, mats, uv, duv, use_duv, m, out, BI, wts):
    """Texture row ti of the packed tables sampled at uv[:, :m] -> out[:, :m]; use_duv: the
    material computes uv derivatives duv (MI_MIPMAPS: some texture of it needs them,
    limits.DERIVATIVE_FILTERS); each filter's kernel decides what it does with them."""
    tex_i, levels = mats.tex_i, mats.levels
    trow = tex_i[ti]
    lr = trow[TI_LUT]
    taps = BI[I_TAPS:I_TAPS + 4]
    if trow[TI_FILTER] == FILTER_ANISOTROPIC:     # float32 mip chain, always with uv derivatives
        invoke(tab, S_SAMPLE_ANISO, (mats.atlas_f, levels, trow[TI_LEVEL0], trow[TI_NLEVELS],
                                     trow[TI_WRAP], trow[TI_ANISO], uv, duv, m, out))
    elif lr >= 0:
        invoke(tab, S_SAMPLE_U8, (mats.atlas_u8, mats.luts[lr], levels, trow, uv, duv, use_duv, m,
                                  out, taps, wts, BI[I_LEV]))
    else:
        invoke(tab, S_SAMPLE, (mats.atlas_f, None, levels, trow, uv, duv, use_duv, m, out, taps,
                               wts, BI[I_LEV]))


@njit(**INTERNAL)
def unpremultiply(tab, at, mats, uv, duv, mip, m, kd, B, BI):
    """A blend material's texel alpha (texture row at) -> B[R_ALP] (read by rasterizer.tiles.oit), and
    its premultiplied texel colour kd divided by it (0 where the alpha is 0)."""
    alp = B[R_ALP:R_ALP + 3]
    sample_texture(tab, at, mats, uv, duv, mip, m, alp, BI, B[R_WTS:R_WTS + 3])
    for k in range(m):
        a = alp[0, k]
        inv = F(1) / a if a > F(0) else F(0)
        for c in range(3):
            kd[c, k] = kd[c, k] * inv

@njit(**INTERNAL)
def pbr_inputs(tab, mt, m, uv, duv, mip, mats, B, BI, wts):
    """Shader pbr's per-sample inputs -> B rows R_MRA (metallic = factor x texel B, roughness =
    factor x texel G, occlusion = 1 + strength x (texel R - 1)) and R_EM (emissive factor x
    texel)."""
    mat_i, mat_f = mats.mat_i, mats.mat_f
    mra, em, tx = B[R_MRA:R_MRA + 3], B[R_EM:R_EM + 3], B[R_TX:R_TX + 3]
    met, rough = mat_f[mt, MF_METALLIC], mat_f[mt, MF_ROUGHNESS]
    for k in range(m):
        mra[0, k] = met
        mra[1, k] = rough
        mra[2, k] = F(1)
    t = mat_i[mt, MI_MR_TEX]
    if t >= 0:
        sample_texture(tab, t, mats, uv, duv, mip, m, tx, BI, wts)
        for k in range(m):
            mra[0, k] = met * tx[2, k]
            mra[1, k] = rough * tx[1, k]
    t = mat_i[mt, MI_AO_TEX]
    if t >= 0:
        sample_texture(tab, t, mats, uv, duv, mip, m, tx, BI, wts)
        s = mat_f[mt, MF_AO_STRENGTH]
        for k in range(m):
            mra[2, k] = F(1) + s * (tx[0, k] - F(1))
    for c in range(3):
        e = mat_f[mt, MF_EMISSIVE + c]
        for k in range(m):
            em[c, k] = e
    t = mat_i[mt, MI_EM_TEX]
    if t >= 0:
        sample_texture(tab, t, mats, uv, duv, mip, m, tx, BI, wts)
        for c in range(3):
            for k in range(m):
                em[c, k] = em[c, k] * tx[c, k]


@njit(**INTERNAL)
def surface_detail(tab, mt, m, f, attrs, mats, B, BI, counts, mip):
    """The normal map and bump of material mt on samples :m (B's normals, tangents and, for a
    bump that moves, positions)."""
    tri_obj, obj_nmat = attrs.tri_obj, attrs.obj_nmat
    mat_i, mat_f, tex_i, levels = mats.mat_i, mats.mat_f, mats.tex_i, mats.levels
    pos, nrm, uv = B[R_POS:R_POS + 3], B[R_NRM:R_NRM + 3], B[R_UV:R_UV + 2]
    tan, uvl = B[R_TAN:R_TAN + 4], B[R_UVL:R_UVL + 2]
    duv, wts = B[R_DUV:R_DUV + 4], B[R_WTS:R_WTS + 3]
    per_pixel = mat_i[mt, MI_PER_PIXEL] != 0
    nt = mat_i[mt, MI_NMAP_TEX]
    if nt >= 0:
        texel = B[R_NMT:R_NMT + 3]
        sample_texture(tab, nt, mats, uv, duv, mip, m, texel, BI, wts)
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
        sample_texture(tab, bt, mats, uv, duv, mip, m, h0, BI, wts)
        l0 = tex_i[bt, TI_LEVEL0]
        du = F(1) / F(levels[l0, 1])
        dv = F(1) / F(levels[l0, 2])
        for k in range(m):
            suv[0, k] = uv[0, k] + du
            suv[1, k] = uv[1, k]
        sample_texture(tab, bt, mats, suv, duv, mip, m, hu, BI, wts)
        for k in range(m):
            suv[0, k] = uv[0, k]
            suv[1, k] = uv[1, k] + dv
        sample_texture(tab, bt, mats, suv, duv, mip, m, hv, BI, wts)
        c1, c2 = mat_f[mt, MF_BUMP_C1], mat_f[mt, MF_BUMP_C2]
        disp, mid = mat_f[mt, MF_DISP], mat_f[mt, MF_MID]
        moves = mat_i[mt, MI_BUMP_MOVES] != 0
        hts = Heights(h0, hu, hv)
        if mat_i[mt, MI_BUMP_SCALED]:
            if moves:
                invoke(tab, S_BUMP_SCALED_MOVES, (m, nrm, tan, hts, uvl, c1, c2, per_pixel, pos,
                                                  disp, mid))
            else:
                invoke(tab, S_BUMP_SCALED, (m, nrm, tan, hts, uvl, c1, c2, per_pixel, None, disp,
                                            mid))
        elif moves:
            invoke(tab, S_BUMP_MOVES, (m, nrm, tan, hts, None, c1, c2, per_pixel, pos, disp,
                                       mid))
        else:
            invoke(tab, S_BUMP, (m, nrm, tan, hts, None, c1, c2, per_pixel, None, disp, mid))
        counts[TS_BUMPED] += m



@njit(**INTERNAL)
def material_kd(tab, mt, m, bits, mats, B, BI, counts, mip):
    """kd of material mt on samples :m -> B[R_KD:R_KD + 3]."""
    mat_i, mat_f = mats.mat_i, mats.mat_f
    uv, col, duv = B[R_UV:R_UV + 2], B[R_COL:R_COL + 3], B[R_DUV:R_DUV + 4]
    kd, wts = B[R_KD:R_KD + 3], B[R_WTS:R_WTS + 3]
    # kd per sample: the texel (times the vertex colour or the material colour), the vertex
    # colour, or the material colour
    kt = mat_i[mt, MI_KD_TEX]
    if kt >= 0:
        sample_texture(tab, kt, mats, uv, duv, mip, m, kd, BI, wts)
        if mat_i[mt, MI_ALPHA_MODE] == ALPHA_BLEND and mat_i[mt, MI_ALPHA_TEX] >= 0:
            unpremultiply(tab, mat_i[mt, MI_ALPHA_TEX], mats, uv, duv, mip, m, kd, B, BI)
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


@njit(**INTERNAL)
def shade_code(tab, code, mt, m, f, attrs, mats, B, counts):
    """Material mt's shader (colour, Blinn-Phong or pbr) on samples :m -> B[R_RGB:R_RGB + 3]."""
    mat_i, mat_f = mats.mat_i, mats.mat_f
    ambient, eye = mats.ambient, mats.eye
    rgb, kd = B[R_RGB:R_RGB + 3], B[R_KD:R_KD + 3]
    surf = Surface(B[R_POS:R_POS + 3], B[R_NRM:R_NRM + 3], f, attrs.face_normals, kd)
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
        if mats.lights.shape[0] > 0:       # directional / spot lights or shadows
            shade_lit(tab, mat_i[mt, MI_SPECULAR] != 0, m, surf, ka, ks, shin, amb, mats, blk,
                      B[R_AREA:R_AREA + AREA_ROWS], rgb)
        elif mat_i[mt, MI_SPECULAR]:
            invoke(tab, S_BLINN_PHONG, (m, surf, ka, ks, shin, amb, mats.light_pos,
                                        mats.light_int, eye, blk, rgb))
        else:
            invoke(tab, S_BLINN_PHONG_DIFFUSE, (m, surf, ka, None, shin, amb, mats.light_pos,
                                                mats.light_int, eye, blk, rgb))
        if ka_kd:
            for c in range(3):
                for k in range(m):
                    rgb[c, k] = min(rgb[c, k] + kd[c, k] * ambient[c], F(1e37))
        counts[TS_LIT] += m
    elif code == SHADER_PBR:
        shade_pbr_lit(tab, m, surf, B[R_MRA:R_MRA + 3], B[R_EM:R_EM + 3], ambient, mats,
                      B[R_BLK:R_BLK + 12], rgb)
        counts[TS_LIT] += m


@njit(**INTERNAL)
def shade_material(tab, mt, m, smp, geo, attrs, mats, B, BI, counts, prof, w):
    """Shade samples :m of material mt (smp: their BlockSamples) -> B[R_RGB:R_RGB + 3]:
    interpolation, surface detail, kd, the shader. counts: the tile's stats row (which effects
    ran)."""
    f, idx, b0, b1, z = smp
    mat_i, depth = mats.mat_i, mats.depth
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
        invoke(tab, S_INTERPOLATE, (m, bits, mip, f, idx, b0, b1, geo, attrs, B, BI))
    c0 = tick_phase(prof, w, PH_INTERPOLATE, c0)
    nrm, uv = B[R_NRM:R_NRM + 3], B[R_UV:R_UV + 2]
    duv, wts = B[R_DUV:R_DUV + 4], B[R_WTS:R_WTS + 3]
    surface_detail(tab, mt, m, f, attrs, mats, B, BI, counts, mip)

    if code == SHADER_NORMAL:
        c0 = tick_phase(prof, w, PH_TEXTURE, c0)
        invoke(tab, S_NORMAL, (m, nrm, rgb))
        tick_phase(prof, w, PH_SHADE, c0)
        return
    if code == SHADER_DEPTH:
        c0 = tick_phase(prof, w, PH_TEXTURE, c0)
        invoke(tab, S_DEPTH, (m, z, depth[0], depth[1], depth[2] != 0.0, rgb))
        tick_phase(prof, w, PH_SHADE, c0)
        return
    material_kd(tab, mt, m, bits, mats, B, BI, counts, mip)
    if code == SHADER_PBR:
        pbr_inputs(tab, mt, m, uv, duv, mip, mats, B, BI, wts)
    c0 = tick_phase(prof, w, PH_TEXTURE, c0)
    shade_code(tab, code, mt, m, f, attrs, mats, B, counts)
    tick_phase(prof, w, PH_SHADE, c0)


_SM = (I64_1, I64, I64, BLOCK_SAMPLES, GEOMETRY, ATTRIBUTES, MATERIALS, F32_2, I64_2, I64_1)
F_SHADE_MATERIAL, SHADE_MATERIAL = st.declare_family("tile_shade.shade_material", shade_material,
                                                     [_SM + (NONE, I64), _SM + (I64_2, I64)])


@njit(**INTERNAL)
def shade_tile(tab, n, nloc, geo, attrs, mats, scr, w, counts, prof):
    """Shade the tile's n listed samples (worker w's list in scr) -> the list colours
    scr.floats[w][SF_RGB:, q] of entry q. With several materials the list is first sorted by
    material (counting sort) into scr.sorted and the tile's slots (nloc samples) renumbered to
    match, so every material's samples are one contiguous run, shaded TILE_BLOCK at a time."""
    sf, si, sl, s2 = scr.floats[w], scr.ints[w], scr.lists[w], scr.sorted[w]
    L_i, L_f, L_w, lc = sl[SL_IDX], sl[SL_TRI], sf[SF_W:SF_W + 3], sf[SF_RGB:SF_RGB + 3]
    slot, order, moff = si[SI_SLOT], si[SI_ORDER], scr.moff[w]
    sorted_i, sorted_f, sorted_w = s2[SL_IDX], s2[SL_TRI], sf[SF_SW:SF_SW + 3]
    B, BI = scr.block[w], scr.iblock[w]
    tri_mat = attrs.tri_mat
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
            smp = BlockSamples(src_f[q0:q1], src_i[q0:q1], src_w[0][q0:q1], src_w[1][q0:q1],
                               src_w[2][q0:q1])
            invoke(tab, F_SHADE_MATERIAL, (tab, mt, m, smp, geo, attrs, mats, B, BI, counts, prof,
                                           w))
            for c in range(3):
                for k in range(m):
                    lc[c, q0 + k] = rgb[c, k]


