"""Prepare stage: a loaded scene -> PreparedScene, the static data every frame of it reads.

World-space vertex arrays of all objects concatenated (positions, and only the attributes some
material uses: normals, uvs, vertex colours, tangent frames, |dP/du|), displacement tessellated
into real geometry, textures packed with their mip chains, one MaterialPlan per distinct material
(named fields, the effect set of that material), lights as flat arrays, and the counts of what
preparation did. Reads the scene model and the effect set; knows nothing of frames or buffers, so
the renderer, the float64 oracle (reference_shade) and the accuracy study take the same public
inputs. Each object's arrays come from prepare.objects, packed mip chains through the asset
cache; NumPy, with the heavy loops (mip chains, procedural textures, face normals) in the
kernels of rasterizer.assets.prep_kernels.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from rasterizer.prepare import effects as fx
from rasterizer.core import transforms
from rasterizer.core.errors import RenderError
from rasterizer.core.limits import CULL_BACK, CULL_MODES, FILTERS, MIP_FILTERS, WRAPS
from rasterizer.assets.textures import luminance
from rasterizer.prepare.objects import face_normals_of, object_arrays, uv_lengths, world_tangents

F32 = np.float32
FILTER_CODES = {name: code for code, name in enumerate(FILTERS)}     # = limits.FILTER_*
WRAP_CODES = {name: code for code, name in enumerate(WRAPS)}         # = limits.WRAP_*


def rgb32(x) -> np.ndarray:
    """A scalar or RGB value as a contiguous (3,) float32 array."""
    return np.ascontiguousarray(np.broadcast_to(np.asarray(x, dtype=np.float64), (3,)), dtype=F32)


@dataclass(eq=False)
class PackedTexture:
    """All mip levels of one texture flattened into one array, as the sampling kernels read it.

    data: flat texels, row 0 = top of each level, C channels interleaved; float32, or uint8 with
    `lut` (C, 256) float32 the exact per-channel decode (8-bit files with one level: a quarter of
    the memory traffic, the same values). levels[l] = (offset into data, width, height, C).
    filter / wrap: limits.FILTER_* / WRAP_* codes; max_anisotropy: the anisotropic filter's taps."""
    data: np.ndarray
    levels: np.ndarray
    filter: int
    wrap: int
    lut: np.ndarray | None = None
    max_anisotropy: int = 1

    @property
    def width(self) -> int:
        return int(self.levels[0, 1])

    @property
    def height(self) -> int:
        return int(self.levels[0, 2])


def pack_texture(tex, mipmaps: bool, derive=None, image=None) -> PackedTexture:
    """Pack a scene Texture, or with derive = (name, fn) the image fn(tex) made from it (its
    alpha channel, its luminance as a height map...), or an explicit float `image` standing for
    it (not cached). Whole packed chains come from the asset cache, keyed by the texture's
    content (and `name`), memory-mapped: a warm cache reads no texel before the frame samples
    it and builds nothing."""
    from rasterizer.assets.sampler import pack_levels
    flt, wrap = FILTER_CODES[tex.filter], WRAP_CODES[tex.wrap]
    if image is not None:
        derive = ("", lambda t: image)
    raw8 = tex.image8() if (derive is None and not mipmaps) else None
    if raw8 is not None:
        img8, lut = raw8
        h, w, c = img8.shape
        if tex.array is not None and np.shares_memory(img8, tex.array):
            img8 = img8.copy()          # the renderer's own texels (the copy rule)
        return PackedTexture(img8.ravel(), np.array([[0, w, h, c]], np.int64), flt, wrap, lut,
                             tex.max_anisotropy)
    if derive is not None:
        kind, fn = derive

        def make(alloc=None):
            from rasterizer.assets.prep_kernels import packed_mips
            img = fn(tex)
            return list(packed_mips(img, alloc) if mipmaps else pack_levels([img]))
        data, table = (tex._on_disk_into(f"packed-{kind}-{int(bool(mipmaps))}", make) if kind
                       else make())
    elif mipmaps:
        data, table = tex._on_disk_into("packed", lambda alloc: list(
            pack_levels(tex._mips) if tex._mips is not None else tex.packed_mips(alloc)))
    else:
        data, table = pack_levels([tex.image()])
    return PackedTexture(data, table, flt, wrap, max_anisotropy=tex.max_anisotropy)


def _alpha(tex):
    return np.ascontiguousarray(tex.image()[:, :, 3:4])


def _rgb(tex):
    return tex.image()[:, :, :3]


def _premultiplied(tex):
    img = tex.image()
    return img[:, :, :3] * _alpha(tex)


def _height(tex):
    return luminance(tex.image())


@dataclass(eq=False)
class BumpPlan:
    """Seed section 5 bump mapping (or the course's shading-only displacement) of one material:
    dp/du = c_u * [h(u + 1/w, v) - h(u, v)], likewise v, from `height` (single channel, sampled
    with its texture's filter; trilinear: all three taps in the level the uv derivatives give,
    1/w and 1/h those of level 0).
    world_scaled: c_u, c_v are height_scale * texels and get divided per sample by |dP/du|,
    |dP/dv| (a true world-space slope); else they are the course's kh * kn.
    displace: shading-mode displacement moves the shading point by displace * (h - midlevel)
    along the normal (None: bump only)."""
    height: PackedTexture
    c_u: np.float32
    c_v: np.float32
    world_scaled: bool
    displace: np.float32 | None = None
    midlevel: np.float32 = F32(0)


@dataclass(eq=False)
class MaterialPlan:
    """One distinct material as the shading stages consume it (index = its triangles' tri_mat)."""
    index: int
    material: object                     # the scene's Material
    effects: fx.MaterialEffects
    base: np.ndarray                     # kd constant, (3,) float32
    ka: np.ndarray | None                # None: ka follows the per-sample kd
    ks: np.ndarray | None                # None: no specular term (compiled out)
    shininess: np.float32
    texture: PackedTexture | None = None         # colour texture
    normal_map: PackedTexture | None = None
    bump: BumpPlan | None = None
    per_pixel_frame: bool = True         # tangent frame squared up per sample (else per vertex)
    alpha: PackedTexture | None = None   # the colour texture's alpha channel (mask, blend); a
                                         # blend material's `texture` is then premultiplied
    pbr: dict | None = None              # shader pbr: metallic, roughness, occlusion_strength,
                                         # emissive and the packed textures of its maps

    @property
    def attributes(self) -> tuple:
        return self.effects.attributes


def plan_material(index, mat, eff) -> MaterialPlan:
    plan = MaterialPlan(index=index, material=mat, effects=eff, base=rgb32(mat.color),
                        ka=rgb32(mat.ka) if mat.ka is not None else None, ks=rgb32(mat.ks) if eff.specular else None,
                        shininess=F32(mat.shininess),
                        per_pixel_frame=getattr(mat, "tangent_frame", "per_pixel") == "per_pixel")
    if eff.texture:
        tri = mat.texture.filter in MIP_FILTERS
        if eff.alpha_texture:
            # colour and alpha filtered separately; a blend material's colour premultiplied, so
            # filtering and mip levels weight each texel's colour by its alpha (a texel of
            # alpha 0 adds nothing) and the shader divides the alpha back out
            plan.alpha = pack_texture(mat.texture, tri, ("alpha", _alpha))
            if eff.alpha_mode == "blend":
                plan.texture = pack_texture(mat.texture, tri, ("premultiplied", _premultiplied))
            else:
                plan.texture = pack_texture(mat.texture, tri, ("rgb", _rgb))
        else:
            plan.texture = pack_texture(mat.texture, tri)
    if eff.shader == "pbr":
        plan.pbr = {"metallic": F32(mat.metallic), "roughness": F32(mat.roughness),
                    "occlusion_strength": F32(mat.occlusion_strength),
                    "emissive": rgb32(mat.emissive)}
        for k in eff.pbr_maps:
            t = getattr(mat, k)
            plan.pbr[k] = pack_texture(t, t.filter in MIP_FILTERS)
    if eff.normal_map:
        nm = mat.normal_map.texture
        plan.normal_map = pack_texture(nm, nm.filter in MIP_FILTERS)
    if eff.bump:
        b = mat.bump
        tex = pack_texture(b.texture, b.texture.filter in MIP_FILTERS, ("height", _height))
        if b.height_scale is not None:
            plan.bump = BumpPlan(tex, F32(b.height_scale * tex.width), F32(b.height_scale * tex.height),
                                 True)
        else:
            plan.bump = BumpPlan(tex, F32(b.kh * b.kn), F32(b.kh * b.kn), False)
    elif eff.displacement == "shading":
        d = mat.displacement
        tex = pack_texture(d.texture, d.texture.filter in MIP_FILTERS, ("height", _height))
        plan.bump = BumpPlan(tex, F32(d.scale * tex.width), F32(d.scale * tex.height), True,
                             F32(d.scale), F32(d.midlevel))
    return plan


@dataclass(eq=False)
class ObjectRange:
    """Where one scene object's data sit in the prepared arrays, and what re-placing it needs
    (place_object): vertices v0:v1, faces f0:f1, the model matrix the arrays were made with and
    its object-space sources (the mesh's own positions and normals, the object-space tangents).
    baked: displaced geometry tessellated in world space (the arrays are its object space for
    the identity; a new model applies as model . old_model^-1)."""
    v0: int
    v1: int
    f0: int
    f1: int
    model: np.ndarray
    positions: np.ndarray
    normals: np.ndarray | None
    tangents: np.ndarray | None          # (V, 4) object space, handedness in w
    uvs: np.ndarray | None
    faces: np.ndarray                    # the mesh's own (object-local) faces
    baked: bool = False
    uvlen: bool = False                  # its material uses |dP/du| (recomputed when placed)


@dataclass(eq=False)
class PreparedScene:
    """Everything static a frame of `scene` reads. Per-vertex arrays are (V, C) float32 in world
    space over all objects; an attribute no material uses is None. faces (F, 3) int32 index them;
    tri_mat / tri_obj (F,) int32 give each triangle's MaterialPlan index and object index."""
    scene: object
    effects: fx.EffectSet
    positions: np.ndarray
    faces: np.ndarray
    tri_mat: np.ndarray
    tri_obj: np.ndarray
    obj_nmat: np.ndarray                 # (objects, 3, 3) normal matrices (object-space maps)
    plans: list
    light_pos: np.ndarray                # (L, 3) float32
    light_int: np.ndarray                # (L, 3) float32
    ambient: np.ndarray                  # (3,) float32
    normals: np.ndarray | None = None
    face_normals: np.ndarray | None = None   # (F, 3) unit, where normals are used
    uvs: np.ndarray | None = None
    colors: np.ndarray | None = None
    tangents: np.ndarray | None = None   # (V, 4): world tangent xyz + handedness
    uvlen: np.ndarray | None = None      # (V, 2): |dP/du|, |dP/dv|
    objects: list = field(default_factory=list)     # ObjectRange per scene object
    stats: dict = field(default_factory=dict)
    seconds: float = 0.0

    @property
    def vertex_count(self) -> int:
        return int(self.positions.shape[0])

    @property
    def triangle_count(self) -> int:
        return int(self.faces.shape[0])


class Attributes(NamedTuple):
    """The tile loop's per-triangle and per-vertex inputs (their numba type:
    rasterizer.tiles.shade_step.ATTRIBUTES); an attribute no material uses is an empty array,
    never read."""
    tri_mat: np.ndarray       # (F,) int32 MaterialPlan index
    tri_obj: np.ndarray       # (F,) int32 object index
    obj_nmat: np.ndarray      # (objects, 3, 3) float32 normal matrices
    positions: np.ndarray     # (V, 3) float32, world space
    normals: np.ndarray       # (V, 3)
    face_normals: np.ndarray  # (F, 3)
    uvs: np.ndarray           # (V, 2)
    colors: np.ndarray        # (V, 3)
    tangents: np.ndarray      # (V, 4)
    uvlen: np.ndarray         # (V, 2)
    affine_w: np.ndarray      # (V,) float32 clip w with render.interpolation affine, else empty
    affine: bool              # render.interpolation affine


def attributes(p: PreparedScene, affine: bool) -> Attributes:
    """p's arrays as the tile loop reads them (affine_w still empty: the frame's clip w)."""
    def arr(x, width):
        return x if x is not None else np.zeros((0, width), F32)
    return Attributes(np.ascontiguousarray(p.tri_mat, dtype=np.int32),
                      np.ascontiguousarray(p.tri_obj, dtype=np.int32),
                      np.ascontiguousarray(p.obj_nmat, dtype=F32), p.positions,
                      arr(p.normals, 3), arr(p.face_normals, 3), arr(p.uvs, 2), arr(p.colors, 3),
                      arr(p.tangents, 4), arr(p.uvlen, 2), np.zeros(0, F32), bool(affine))


def _cat(parts, width):
    if not parts:
        return None
    return np.ascontiguousarray(np.concatenate(parts), dtype=F32).reshape(-1, width)


def prepare(scene, aovs=()) -> PreparedScene:
    """Build the PreparedScene of `scene` for a renderer that will produce `aovs`.
    Raises SceneError when the scene breaks a rule load_scene enforces (scenes built or changed in
    Python), RenderError when an object lacks an attribute its material needs (UVs, colours)."""
    t0 = time.perf_counter()
    scene.check()            # the loader's checks (limits, camera, meshes, budget) for scenes
    effects = fx.derive(scene, aovs)     # built or changed in Python
    need = set(effects.attributes)
    index = {}                          # id(material) -> plan index
    plans = []
    for mat, eff in zip(fx.unique_materials(scene), effects.materials):
        index[id(mat)] = len(plans)
        plans.append(plan_material(len(plans), mat, eff))
    stats = {"tessellated_triangles": 0, "tangent_fallback_vertices": 0,
             "tangent_degenerate_triangles": 0}
    pos, nrm, fnm, uv, col, tan, uvl, faces, tri_mat, tri_obj, obj_nmat, ranges = _gather(
        scene, plans, index, need, stats)
    positions = _cat(pos, 3) if pos else np.zeros((0, 3), F32)
    face_arr = (np.ascontiguousarray(np.concatenate(faces), dtype=np.int32) if faces
                else np.zeros((0, 3), np.int32))
    normals = _cat(nrm, 3)
    face_normals = _cat(fnm, 3)          # per object (a face's normal is its vertices' alone)
    lights = scene.lights.points
    with np.errstate(over="ignore"):     # intensities beyond float32 become inf (shade caps them)
        light_int = np.ascontiguousarray([l.intensity for l in lights], dtype=F32).reshape(-1, 3)
    return PreparedScene(
        scene=scene, effects=effects, positions=positions, faces=face_arr,
        tri_mat=np.concatenate(tri_mat) if tri_mat else np.zeros(0, np.int32),
        tri_obj=np.concatenate(tri_obj) if tri_obj else np.zeros(0, np.int32),
        obj_nmat=np.ascontiguousarray(obj_nmat, dtype=F32).reshape(-1, 3, 3), plans=plans,
        light_pos=np.ascontiguousarray([l.position for l in lights], dtype=F32).reshape(-1, 3),
        light_int=light_int, ambient=rgb32(scene.lights.ambient),
        normals=normals, face_normals=face_normals, uvs=_cat(uv, 2), colors=_cat(col, 3),
        tangents=_cat(tan, 4), uvlen=_cat(uvl, 2), objects=ranges, stats=stats,
        seconds=time.perf_counter() - t0)


def _gather(scene, plans, index, need, stats):
    """Every object's world-space arrays (those the materials `need`), faces, per-triangle
    material and object, face normals, normal matrix and ObjectRange, as lists in object order."""
    pos, nrm, fnm, uv, col, tan, uvl, faces, tri_mat, tri_obj, obj_nmat, ranges = (
        [] for _ in range(12))
    base = 0
    for i, obj in enumerate(scene.objects):
        m = obj.mesh
        plan = plans[index[id(obj.material)]]
        a = plan.attributes
        if "uv" in a and m.uvs is None:
            raise RenderError(f"objects[{i}] ({obj.name}): material {obj.material.name!r} "
                              "samples a texture but the mesh has no UVs")
        if "color" in a and m.colors is None:
            raise RenderError(f"objects[{i}] ({obj.name}): material {obj.material.name!r} "
                              "uses vertex colours but the mesh has none")
        o = object_arrays(i, obj, plan, need, scene)
        baked = plan.effects.displacement == "geometry"
        mf, muv, mcol = (o["faces"], o["uvs"], o["colors"]) if baked else (m.faces, m.uvs, m.colors)
        nv, nf = len(o["positions"]), len(mf)
        for k, v in zip(("tessellated_triangles", "tangent_fallback_vertices",
                         "tangent_degenerate_triangles"), o["counts"]):
            stats[k] += int(v)
        pos.append(o["positions"])
        if "normal" in need:
            nrm.append(o["normals"])
            fnm.append(o["face_normals"])
        if "uv" in need:
            uv.append(muv if muv is not None else np.zeros((nv, 2), F32))
        if "color" in need:
            col.append(mcol if mcol is not None else np.zeros((nv, 3), F32))
        if "tangent" in need:
            tan.append(o["tangents"] if o["tangents"] is not None else np.zeros((nv, 4), F32))
        if "uvlen" in need:
            uvl.append(o["uvlen"] if o["uvlen"] is not None else np.zeros((nv, 2), F32))
        faces.append(mf.astype(np.int64) + base)
        tri_mat.append(np.full(nf, plan.index, np.int32))
        tri_obj.append(np.full(nf, i, np.int32))
        obj_nmat.append(transforms.normal_matrix(obj.model))
        f0 = sum(len(f) for f in faces[:-1])
        # the renderer's own copies of the object-space sources (the copy rule: a scene's
        # arrays changed after Renderer() never reach its frames, moved objects included)
        ranges.append(ObjectRange(base, base + nv, f0, f0 + nf,
                                  np.array(obj.model, dtype=np.float64),
                                  None if baked else m.positions.copy(),
                                  None if o["n_obj"] is None else o["n_obj"].copy(),
                                  None if o["t_obj"] is None else o["t_obj"].copy(),
                                  None if muv is None else muv.copy(), mf.copy(),
                                  baked, "uvlen" in a))
        base += nv
    return pos, nrm, fnm, uv, col, tan, uvl, faces, tri_mat, tri_obj, obj_nmat, ranges


# ----------------------------------------------------------------------------- moving objects

def movable_copy(ps: PreparedScene) -> PreparedScene:
    """A PreparedScene sharing everything with `ps` but owning the arrays that placing an
    object rewrites (positions, normals, face normals, tangents, |dP/du|, normal matrices)."""
    import dataclasses

    def own(a):
        return None if a is None else a.copy()
    return dataclasses.replace(ps, positions=ps.positions.copy(), normals=own(ps.normals),
                               face_normals=own(ps.face_normals), tangents=own(ps.tangents),
                               uvlen=own(ps.uvlen), obj_nmat=ps.obj_nmat.copy(),
                               objects=list(ps.objects))


def _transform_into(ps, v, o, m):
    """ps's vertex range v <- object o's source positions, normals and tangents under matrix m."""
    ps.positions[v] = transforms.transform_points(m, o.positions).astype(F32)
    if ps.normals is not None and o.normals is not None:
        ps.normals[v] = transforms.transform_normals(m, o.normals)
    if ps.tangents is not None and o.tangents is not None:
        ps.tangents[v] = world_tangents(m, o.tangents)


def place_object(ps: PreparedScene, i: int, model) -> None:
    """Rewrite object i's ranges of ps's arrays (a movable_copy) for the model matrix `model`,
    with the prepare stage's own arithmetic: a scene prepared with that model gives the same
    bytes. Displaced (baked) objects move by model . prepared_model^-1 instead."""
    o = ps.objects[i]
    model = np.asarray(model, dtype=np.float64)
    v, f = slice(o.v0, o.v1), slice(o.f0, o.f1)
    if o.baked:
        base = ps.scene.objects[i].model          # what the baked arrays were made with
        delta = model @ np.linalg.inv(base)
        if o.positions is None:                   # first move: keep the baked arrays as source
            import dataclasses
            o = ps.objects[i] = dataclasses.replace(
                o, positions=ps.positions[v].copy(),
                normals=None if ps.normals is None else ps.normals[v].copy(),
                tangents=None if ps.tangents is None else ps.tangents[v].copy())
        if np.array_equal(model, base):          # back where it was prepared: the exact arrays
            ps.positions[v] = o.positions
            if ps.normals is not None and o.normals is not None:
                ps.normals[v] = o.normals
            if ps.tangents is not None and o.tangents is not None:
                ps.tangents[v] = o.tangents
        else:
            _transform_into(ps, v, o, delta)
    else:
        _transform_into(ps, v, o, model)
    if ps.uvlen is not None and o.uvlen:
        ps.uvlen[v] = uv_lengths(ps.positions[v], o.uvs, o.faces)
    if ps.face_normals is not None:
        ps.face_normals[f] = face_normals_of(ps.positions[v], o.faces)
    ps.obj_nmat[i] = transforms.normal_matrix(model).astype(F32)


def face_culls(ps: PreparedScene, cull: str) -> np.ndarray | None:
    """(F,) int8 cull bits per triangle (setup: 1 back, 2 front) when some material is
    single-sided (double_sided: false culls its back faces on top of render.cull `cull`); None
    when every material is double-sided (render.cull alone, the per-face array compiled out)."""
    single = [p.index for p in ps.plans if not p.material.double_sided]
    if not single:
        return None
    bits = np.full(len(ps.plans), CULL_MODES.index(cull), np.int8)
    bits[single] |= CULL_BACK
    return np.ascontiguousarray(bits[ps.tri_mat])
