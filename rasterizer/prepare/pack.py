"""Material plans and textures -> the flat tables the tile loop reads (rasterizer.tiles.loop).

The tile loop is compiled once for every scene: which shader, which textures and which surface
detail a material uses are numbers in these tables, read once per block of samples. pack() takes
the prepared material plans (prepare.MaterialPlan; `_plan_fields` is the one place that reads
them) and returns

  mat_i (M, MI_COLUMNS) int64    shader code, attribute bits, texture rows, flags (limits.MI_*)
  mat_f (M, MF_COLUMNS) float32  colour, ka, ks, shininess, map strengths (limits.MF_*)
  tex_i (T, TI_COLUMNS) int64    per texture: first level row, level count, filter, wrap, table,
                                 max_anisotropy
  levels (L, 4) int64            per mip level: (offset, width, height, channels) in its atlas
  atlas_f float32, atlas_u8 uint8  every texel of every texture, flat (8-bit images keep bytes)
  luts (N, 4, 256) float32       exact decode tables of the 8-bit textures
"""
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from rasterizer.core.arrays import owned
from rasterizer.core.limits import (MF_AO_STRENGTH, MF_EMISSIVE, MF_METALLIC, MF_ROUGHNESS,
                                    MI_AO_TEX, MI_EM_TEX, MI_MR_TEX)
from rasterizer.core.limits import (ATTR_COLOR, ATTR_NORMAL, ATTR_POSITION, ATTR_TANGENT, ATTR_UV,
                                    ATTR_UVLEN, KD_MULT_BASE, KD_MULT_NONE, KD_MULT_VERTEX, MF_BASE,
                                    MF_BUMP_C1, MF_BUMP_C2, MF_COLUMNS, MF_DISP, MF_KA, MF_KS,
                                    MF_MID, MF_NMAP_STRENGTH, MF_SHININESS, MI_ATTRS, MI_BUMP_MOVES,
                                    MI_BUMP_SCALED, MI_BUMP_TEX, MI_COLUMNS, MI_KD_MULT, MI_KA_KD,
                                    MI_KD_TEX, MI_MIPMAPS, MI_NMAP_FLIP, MI_NMAP_OBJECT,
                                    MI_NMAP_TEX, MI_PER_PIXEL, MI_SHADER, MI_SPECULAR,
                                    SHADER_REFERENCE, SHADERS, TI_COLUMNS, TI_ANISO, TI_FILTER, TI_LEVEL0,
                                    TI_LUT, TI_NLEVELS, TI_WRAP)
from rasterizer.core.limits import ALPHA_MODES, MF_CUTOFF, MF_OPACITY, MI_ALPHA_MODE, MI_ALPHA_TEX

F32 = np.float32
_ATTR_BITS = {"position": ATTR_POSITION, "normal": ATTR_NORMAL, "uv": ATTR_UV,
              "color": ATTR_COLOR, "tangent": ATTR_TANGENT, "uvlen": ATTR_UVLEN}


@dataclass
class Packed:
    mat_i: np.ndarray
    mat_f: np.ndarray
    tex_i: np.ndarray
    levels: np.ndarray
    atlas_f: np.ndarray
    atlas_u8: np.ndarray
    luts: np.ndarray

    def tables(self) -> dict:
        """The tables by their field names in Materials."""
        return dict(vars(self))


class LightTables(NamedTuple):
    """A frame's light table and shadow maps (rasterizer.tiles.lighting.light_table,
    rasterizer.frame.shadows; lighting.NO_LIGHTS: no rows, a scene of unshadowed point lights)."""
    lights: np.ndarray       # (L, LX_COLUMNS) float32, one row per light (limits.LX_*)
    shadow_maps: np.ndarray  # flat float32 depth maps of every shadowed light
    map_table: np.ndarray    # (maps, SM_COLUMNS) float64: where each map lies and its matrix


class Materials(NamedTuple):
    """The tile loop's material, texture and light input for one frame (its numba type:
    rasterizer.tiles.shade_step.MATERIALS): pack()'s tables, the point lights, the eye and depth
    range, then the LightTables fields."""
    mat_i: np.ndarray        # (M, MI_COLUMNS) int64
    mat_f: np.ndarray        # (M, MF_COLUMNS) float32
    tex_i: np.ndarray        # (T, TI_COLUMNS) int64
    levels: np.ndarray       # (L, 4) int64 mip levels
    atlas_f: np.ndarray      # float32 texels
    atlas_u8: np.ndarray     # uint8 texels
    luts: np.ndarray         # (N, 4, 256) float32 decode tables
    ambient: np.ndarray      # (3,) float32
    light_pos: np.ndarray    # (P, 3) float32 point lights (the seed's kernel)
    light_int: np.ndarray    # (P, 3) float32
    eye: np.ndarray          # (3,) float32
    depth: np.ndarray        # (3,) float64: near, far, 1.0 when orthographic
    lights: np.ndarray       # LightTables' fields
    shadow_maps: np.ndarray
    map_table: np.ndarray


class FrameMaterials:
    """A renderer's material plans, textures and point lights packed for the tile loop, once
    per renderer; materials() adds a frame's eye, depth range and light tables."""

    def __init__(self, prepared, precision="float32"):
        p = pack(prepared.plans, precision)
        self.mat_i, self.tex_i = p.mat_i, p.tex_i
        self._fields = p.tables()
        self._fields.update(
            ambient=np.ascontiguousarray(prepared.ambient, dtype=F32),
            light_pos=np.ascontiguousarray(prepared.light_pos, dtype=F32).reshape(-1, 3),
            light_int=np.ascontiguousarray(prepared.light_int, dtype=F32).reshape(-1, 3))
        self._key = self._view = None

    def materials(self, eye, cam, lit: LightTables) -> Materials:
        key = (tuple(np.asarray(eye, float).tolist()), cam.type, cam.near, cam.far)
        if key != self._key:
            depth = np.array([cam.near, cam.far, 1.0 if cam.type == "orthographic" else 0.0])
            self._view = {"eye": np.ascontiguousarray(eye, dtype=F32), "depth": depth}
            self._key = key
        return Materials(**self._fields, **self._view, **lit._asdict())


@dataclass
class _Fields:
    """What the tile loop needs of one material plan."""
    shader: str
    attributes: tuple
    base: np.ndarray
    ka: np.ndarray | None
    ks: np.ndarray | None
    shininess: float
    mipmaps: bool
    texture: object            # packed texture: .data, .levels, .filter, .wrap, .lut
    normal_map: object
    nmap_object: bool
    nmap_strength: float
    nmap_flip: bool
    bump: object
    bump_c1: float
    bump_c2: float
    bump_scaled: bool
    bump_disp: float | None
    bump_mid: float
    per_pixel: bool
    alpha_mode: str = "opaque"
    opacity: float = 1.0
    alpha_cutoff: float = 0.5
    alpha: object = None       # packed alpha texture (mask, blend) or None
    pbr: dict | None = None


def _plan_fields(plan) -> _Fields:
    """The adapter from a prepared material plan (prepare.MaterialPlan)."""
    eff = plan.effects
    nm = getattr(plan.material, "normal_map", None)
    b = plan.bump
    return _Fields(shader=eff.shader, attributes=tuple(eff.attributes), base=plan.base,
                   ka=plan.ka, ks=plan.ks, shininess=float(plan.shininess), mipmaps=eff.mipmaps,
                   texture=plan.texture, normal_map=plan.normal_map,
                   nmap_object=nm is not None and nm.space == "object",
                   nmap_strength=float(nm.strength) if nm is not None else 1.0,
                   nmap_flip=bool(nm.flip_green) if nm is not None else False,
                   bump=b.height if b is not None else None,
                   bump_c1=float(b.c_u) if b is not None else 0.0,
                   bump_c2=float(b.c_v) if b is not None else 0.0,
                   bump_scaled=bool(b.world_scaled) if b is not None else False,
                   bump_disp=float(b.displace) if b is not None and b.displace is not None
                   else None,
                   bump_mid=float(b.midlevel) if b is not None else 0.0,
                   per_pixel=bool(plan.per_pixel_frame), alpha_mode=eff.alpha_mode,
                   opacity=float(getattr(plan.material, "opacity", 1.0)),
                   alpha_cutoff=float(getattr(plan.material, "alpha_cutoff", 0.5)),
                   alpha=plan.alpha, pbr=getattr(plan, "pbr", None))


class _Atlas:
    def __init__(self):
        self.rows, self.levels, self.f_parts, self.u8_parts, self.luts = [], [], [], [], []
        self.f_size = self.u8_size = 0
        self.index = {}

    def add(self, tex) -> int:
        """Row of texture `tex` in the texture table (each texture object packed once)."""
        key = id(tex)
        if key in self.index:
            return self.index[key]
        lv = np.array(tex.levels, dtype=np.int64).reshape(-1, 4).copy()
        if tex.lut is not None:
            lv[:, 0] += self.u8_size
            self.u8_parts.append(np.ascontiguousarray(tex.data, dtype=np.uint8).ravel())
            self.u8_size += tex.data.size
            lut = np.zeros((4, 256), F32)
            lut[: tex.lut.shape[0]] = tex.lut
            lut_row = len(self.luts)
            self.luts.append(lut)
        else:
            lv[:, 0] += self.f_size
            self.f_parts.append(np.ascontiguousarray(tex.data, dtype=F32).ravel())
            self.f_size += tex.data.size
            lut_row = -1
        row = np.zeros(TI_COLUMNS, np.int64)
        row[TI_LEVEL0] = sum(len(x) for x in self.levels)
        row[TI_NLEVELS] = lv.shape[0]
        row[TI_FILTER] = int(tex.filter)
        row[TI_WRAP] = int(tex.wrap)
        row[TI_LUT] = lut_row
        row[TI_ANISO] = tex.max_anisotropy
        self.levels.append(lv)
        self.rows.append(row)
        self.index[key] = len(self.rows) - 1
        return self.index[key]


def _join(parts, dtype):
    """One flat array of all parts; a single texture is used as it is (no copy)."""
    if not parts:
        return np.zeros(1, dtype)
    if len(parts) == 1:
        return owned(parts[0])
    return np.concatenate(parts)


def pack(plans, precision="float32") -> Packed:
    """-> Packed tables for the given material plans (in material index order). precision
    float64 marks every material but the depth shader for the NumPy reference shader."""
    M = max(len(plans), 1)
    mat_i = np.zeros((M, MI_COLUMNS), np.int64)
    mat_f = np.zeros((M, MF_COLUMNS), F32)
    mat_i[:, [MI_KD_TEX, MI_NMAP_TEX, MI_BUMP_TEX, MI_ALPHA_TEX, MI_MR_TEX, MI_AO_TEX,
              MI_EM_TEX]] = -1
    atlas = _Atlas()
    for m, plan in enumerate(plans):
        p = _plan_fields(plan)
        code = SHADERS.index(p.shader)
        if precision == "float64" and p.shader != "depth":
            code = SHADER_REFERENCE
        mat_i[m, MI_SHADER] = code
        mat_i[m, MI_ATTRS] = sum(_ATTR_BITS[a] for a in p.attributes)
        mat_i[m, MI_MIPMAPS] = int(p.mipmaps)
        mat_i[m, MI_SPECULAR] = int(p.ks is not None)
        mat_i[m, MI_PER_PIXEL] = int(p.per_pixel)
        mat_f[m, MF_BASE:MF_BASE + 3] = p.base
        if p.ka is None:                # ka = kd per sample (the table's ka row stays 0)
            mat_i[m, MI_KA_KD] = 1
        else:
            mat_f[m, MF_KA:MF_KA + 3] = p.ka
        if p.ks is not None:
            mat_f[m, MF_KS:MF_KS + 3] = p.ks
        mat_f[m, MF_SHININESS] = p.shininess
        if p.texture is not None:
            mat_i[m, MI_KD_TEX] = atlas.add(p.texture)
            if "color" in p.attributes:
                mat_i[m, MI_KD_MULT] = KD_MULT_VERTEX
            elif not (p.base == 1).all():
                mat_i[m, MI_KD_MULT] = KD_MULT_BASE
            else:
                mat_i[m, MI_KD_MULT] = KD_MULT_NONE
        mat_i[m, MI_ALPHA_MODE] = ALPHA_MODES.index(p.alpha_mode)
        mat_f[m, MF_OPACITY] = p.opacity
        mat_f[m, MF_CUTOFF] = p.alpha_cutoff
        if p.alpha is not None:
            mat_i[m, MI_ALPHA_TEX] = atlas.add(p.alpha)
        if p.pbr is not None:
            mat_f[m, MF_METALLIC] = p.pbr["metallic"]
            mat_f[m, MF_ROUGHNESS] = p.pbr["roughness"]
            mat_f[m, MF_AO_STRENGTH] = p.pbr["occlusion_strength"]
            mat_f[m, MF_EMISSIVE:MF_EMISSIVE + 3] = p.pbr["emissive"]
            for col, k in ((MI_MR_TEX, "metallic_roughness"), (MI_AO_TEX, "occlusion"),
                           (MI_EM_TEX, "emissive_texture")):
                if k in p.pbr:
                    mat_i[m, col] = atlas.add(p.pbr[k])
        if p.normal_map is not None:
            mat_i[m, MI_NMAP_TEX] = atlas.add(p.normal_map)
            mat_i[m, MI_NMAP_OBJECT] = int(p.nmap_object)
            mat_i[m, MI_NMAP_FLIP] = int(p.nmap_flip)
            mat_f[m, MF_NMAP_STRENGTH] = p.nmap_strength
        if p.bump is not None:
            mat_i[m, MI_BUMP_TEX] = atlas.add(p.bump)
            mat_i[m, MI_BUMP_SCALED] = int(p.bump_scaled)
            mat_i[m, MI_BUMP_MOVES] = int(p.bump_disp is not None and "position" in p.attributes)
            mat_f[m, MF_BUMP_C1] = p.bump_c1
            mat_f[m, MF_BUMP_C2] = p.bump_c2
            mat_f[m, MF_DISP] = p.bump_disp if p.bump_disp is not None else 0.0
            mat_f[m, MF_MID] = p.bump_mid
    tex_i = (np.stack(atlas.rows) if atlas.rows else np.zeros((1, TI_COLUMNS), np.int64))
    levels = (np.concatenate(atlas.levels) if atlas.levels else np.zeros((1, 4), np.int64))
    atlas_f = _join(atlas.f_parts, F32)
    atlas_u8 = _join(atlas.u8_parts, np.uint8)
    luts = np.stack(atlas.luts) if atlas.luts else np.zeros((1, 4, 256), F32)
    return Packed(np.ascontiguousarray(mat_i), np.ascontiguousarray(mat_f),
                  np.ascontiguousarray(tex_i), np.ascontiguousarray(levels),
                  np.ascontiguousarray(atlas_f, dtype=F32), np.ascontiguousarray(atlas_u8),
                  np.ascontiguousarray(luts, dtype=F32))
