"""One scene object's prepared arrays, as prepare gathers them: world positions, normals and face
normals, tangent frames, |dP/du|, and displacement tessellated into real geometry. An object
whose preparation is real work (displacement, tangent frames, |dP/du|) is kept whole in the asset
cache, keyed by its mesh, transform, the attributes made and its displacement's inputs, so a warm
cache prepares it without tessellating or computing anything.
"""
from __future__ import annotations

import numpy as np

from rasterizer.assets import asset_cache as assetcache
from rasterizer.assets.textures import luminance
from rasterizer.core import transforms
from rasterizer.core.errors import RenderError
from rasterizer.core.limits import MIP_FILTERS

F32 = np.float32


def uv_lengths(positions, uvs, faces) -> np.ndarray:
    """(V, 2) |dP/du|, |dP/dv| per vertex (area-weighted over faces with a usable UV mapping)."""
    p = positions.astype(np.float64)
    t = uvs.astype(np.float64)
    f = faces
    e1, e2 = p[f[:, 1]] - p[f[:, 0]], p[f[:, 2]] - p[f[:, 0]]
    d1, d2 = t[f[:, 1]] - t[f[:, 0]], t[f[:, 2]] - t[f[:, 0]]
    det = d1[:, 0] * d2[:, 1] - d2[:, 0] * d1[:, 1]
    ok = np.abs(det) > 1e-20
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)[:, None]
    dpdu = (e1 * d2[:, 1:2] - e2 * d1[:, 1:2]) * inv
    dpdv = (e2 * d1[:, 0:1] - e1 * d2[:, 0:1]) * inv
    area = 0.5 * np.linalg.norm(np.cross(e1, e2), axis=1) * ok
    acc = np.zeros((len(p), 2))
    wsum = np.zeros(len(p))
    lens = np.stack([np.linalg.norm(dpdu, axis=1), np.linalg.norm(dpdv, axis=1)], axis=1)
    for k in range(3):
        np.add.at(acc, f[:, k], lens * area[:, None])
        np.add.at(wsum, f[:, k], area)
    return np.ascontiguousarray(acc / np.maximum(wsum, 1e-300)[:, None], dtype=F32)


def _displace(obj, m, scene, stats):
    """Displacement mapping of the real geometry, in world space: tessellate (Phong-curved
    midpoints, so smooth surfaces converge to the surface, not to the base polyhedron), move
    vertices along the smooth normal by scale * (height - midlevel) world units, recompute
    normals (crack-free across UV seams: tessellate.displace welds seam vertices). Heights are
    sampled with the texture's filter, nearest or bilinear (vertices have no screen footprint,
    so the scene loader refuses trilinear here)."""
    from rasterizer.prepare import tess_kernels, tessellate
    d = obj.material.displacement
    if d.texture.filter in MIP_FILTERS:          # a scene changed in Python after loading
        from rasterizer.core.errors import SceneError
        from rasterizer.scene.model import DISPLACEMENT_TRILINEAR
        i = next(k for k, o in enumerate(scene.objects) if o is obj)
        raise SceneError(DISPLACEMENT_TRILINEAR, key=f"objects[{i}].material.displacement.texture.filter")
    filt, wrap = d.texture.filter, d.texture.wrap
    view_proj = _view_proj(scene, d)

    def make():
        from rasterizer.assets.meshes import Mesh, smooth_normals
        from rasterizer.assets.textures import sample_reference
        himg = luminance(d.texture.image())
        n = m.normals if m.normals is not None else smooth_normals(m.positions, m.faces)
        mw = Mesh(transforms.transform_points(obj.model, m.positions).astype(F32), m.faces,
                  transforms.transform_normals(obj.model, n), m.uvs, m.colors, m.name)
        if view_proj is not None:
            project = tessellate.perspective_projector(*view_proj, near_w=1e-9)
            mt = tessellate.adaptive(mw, project, d.budget_px, max_levels=d.subdivisions,
                                     curved=True)
        else:
            mt = tess_kernels.subdivide(mw, d.subdivisions, curved=True) if d.subdivisions else mw

        def height(uvs):
            return sample_reference(himg, uvs[:, 0], uvs[:, 1], filt, wrap)[..., 0]
        md, _info = tess_kernels.displace(mt, height, d.scale, d.midlevel,
                                          height_map=(himg, filt, wrap))
        return _mesh_arrays(md)

    # not cached by itself: object_arrays keeps the whole prepared object, these arrays included
    md = _mesh_of(make(), m.name)
    stats["tessellated_triangles"] += md.triangle_count
    return md


def _view_proj(scene, d):
    """(view-projection, width, height) when displacement `d` adapts to a pixel budget."""
    if not d.budget_px:
        return None
    r = scene.render
    view, proj, _ = transforms.camera_matrices(scene.camera, r.width, r.height)
    return (proj @ view, r.width, r.height)


def _displacement_inputs(obj, m, scene):
    """What obj's displaced geometry is made from, for cache keys: mesh m, the model matrix, the
    height texture's content, filter and wrap, the parameters, the camera when a pixel budget
    adapts it; None when the texture's content cannot be told (nothing is cached)."""
    d = obj.material.displacement
    content = d.texture.content_key()
    if content is None:
        return None
    return (_mesh_arrays(m), np.asarray(obj.model, np.float64), content, d.texture.filter,
            d.texture.wrap, float(d.scale), float(d.midlevel), int(d.subdivisions), d.budget_px,
            _view_proj(scene, d))


_MESH_FIELDS = ("positions", "faces", "normals", "uvs", "colors")


def _entry(vals) -> list:
    """Optional arrays as one asset-cache entry: a presence mask, then the arrays present."""
    return [np.array([v is not None for v in vals])] + [v for v in vals if v is not None]


def _from_entry(arrays) -> list:
    """_entry's values back (None where absent)."""
    present, rest = arrays[0], list(arrays[1:])
    return [rest.pop(0) if have else None for have in present]


def _mesh_arrays(mesh) -> list:
    """A mesh's arrays for the asset cache."""
    return _entry([getattr(mesh, k) for k in _MESH_FIELDS])


def _mesh_of(arrays, name):
    from rasterizer.assets.meshes import Mesh
    return Mesh(*_from_entry(arrays), name)


def _tangents(model, m, n, stats):
    """-> (world tangents (V, 4) float32, object-space tangents as computed)."""
    from rasterizer.prepare.tangent_kernels import compute_tangents
    given = getattr(m, "file_tangents", None)
    if given is not None:                # the file's own (glTF TANGENT): taken as they are
        return world_tangents(model, given), given
    res = compute_tangents(m.positions, n, m.uvs, m.faces)
    stats["tangent_fallback_vertices"] += int(res.fallback_vertices)
    stats["tangent_degenerate_triangles"] += int(res.degenerate_triangles)
    return world_tangents(model, res.tangents), res.tangents


def world_tangents(model, tangents) -> np.ndarray:
    """Object-space tangents (V, 4) -> unit world tangents, handedness kept (float32)."""
    t = np.asarray(tangents).astype(np.float64)
    tw = t[:, :3] @ model[:3, :3].T     # tangents are directions: the model matrix itself
    ln = np.linalg.norm(tw, axis=1, keepdims=True)
    tw = np.divide(tw, ln, out=np.zeros_like(tw), where=ln > 0)
    return np.ascontiguousarray(np.concatenate([tw, t[:, 3:4]], axis=1), dtype=F32)


def face_normals_of(positions, faces) -> np.ndarray:
    """Unit face normals (F, 3) float32 of world positions (zero for degenerate faces), computed
    by assets.prep_kernels.face_normals (the same bytes as core.transforms.face_normals_numpy,
    its oracle)."""
    from rasterizer.assets.prep_kernels import face_normals
    return face_normals(positions, faces)


_OBJECT_FIELDS = ("positions", "normals", "face_normals", "tangents", "uvlen", "n_obj", "t_obj",
                  "faces", "uvs", "colors", "counts")


def object_arrays(i, obj, plan, need, scene) -> dict:
    """Object i's prepared arrays (_OBJECT_FIELDS, None where not used): world positions,
    normals, face normals, tangents and |dP/du|; n_obj / t_obj the object-space normals and
    tangents they came from; faces, uvs, colours of a displaced tessellation (else None: the
    mesh's own); counts (tessellated triangles, tangent fallback vertices, degenerate
    triangles). An object whose preparation is real work (displacement, tangent frames,
    |dP/du|) comes from the asset cache, keyed by its mesh, transform, the attributes made and
    its displacement's inputs."""
    a = plan.attributes
    name = None
    if plan.effects.displacement == "geometry" or "tangent" in a or "uvlen" in a:
        m = obj.mesh
        disp = (_displacement_inputs(obj, m, scene) if plan.effects.displacement == "geometry"
                else ())
        if disp is not None:
            name = assetcache.key("object", _mesh_arrays(m), getattr(m, "file_tangents", None),
                                  np.asarray(obj.model, np.float64), sorted(need), list(a),
                                  plan.effects.displacement, disp)
    vals = _from_entry(assetcache.fetch(name, lambda: _entry(
        _make_object(i, obj, plan, need, scene))))
    return dict(zip(_OBJECT_FIELDS, vals))


def _make_object(i, obj, plan, need, scene) -> list:
    """object_arrays' values, computed (in _OBJECT_FIELDS order)."""
    a = plan.attributes
    m, model = obj.mesh, obj.model
    st = {"tessellated_triangles": 0, "tangent_fallback_vertices": 0,
          "tangent_degenerate_triangles": 0}
    baked = plan.effects.displacement == "geometry"
    if baked:
        # displaced in world space, so `scale` is in world units whatever the transform
        m = _displace(obj, m, scene, st)
        model = np.eye(4)
    with np.errstate(over="ignore", invalid="ignore"):
        wp = transforms.transform_points(model, m.positions).astype(F32)
    if not np.isfinite(wp).all():
        raise RenderError(f"objects[{i}] ({obj.name}): world positions do not fit float32 "
                          f"(|coordinate| <= {float(np.finfo(F32).max):.3g}): the mesh or "
                          "its transform is too large")
    o = dict.fromkeys(_OBJECT_FIELDS)
    o["positions"] = wp
    n = None
    if "normal" in need or "tangent" in need:
        n = m.normals
        if n is None:
            from rasterizer.assets.meshes import smooth_normals
            n = smooth_normals(m.positions, m.faces)
        o["n_obj"] = None if baked else n
    if "normal" in need:
        o["normals"] = transforms.transform_normals(model, n)
        o["face_normals"] = face_normals_of(wp, np.ascontiguousarray(m.faces, dtype=np.int32))
    if "tangent" in need and "tangent" in a:
        o["tangents"], t_obj = _tangents(model, m, n, st)
        o["t_obj"] = None if baked else t_obj
    if "uvlen" in need and "uvlen" in a:
        o["uvlen"] = uv_lengths(wp, m.uvs, m.faces)
    if baked:
        o["faces"], o["uvs"], o["colors"] = m.faces, m.uvs, m.colors
    o["counts"] = np.array([st["tessellated_triangles"], st["tangent_fallback_vertices"],
                            st["tangent_degenerate_triangles"]], np.int64)
    return [o[k] for k in _OBJECT_FIELDS]
