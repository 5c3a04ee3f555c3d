"""Renderer: scene -> geometry -> visibility -> interpolate -> shade -> resolve -> Frame.

A Renderer prepares the static data of a scene once (world-space vertices, attribute arrays the
materials need, texture mip chains) and keeps every frame buffer between frames, so turntables,
batches and benchmarks pay for allocation and JIT once.
"""
import pickle

import numpy as np

from . import effects as fx
from . import geometry, interpolate, pipeline, raster, resolve, shade, vertex
from .buffers import Frame, Visibility, zkey_to_depth
from .errors import RenderError
from .jit import call, clock, jit_times, new_variants, reset_used, used_variants
from .jit import seen as jit_seen
from .samples import sample_offsets
from .textures import build_mips

from .limits import AOV_NAMES, FILTERS, MAX_SAMPLES_TOTAL, WRAPS

F32 = np.float32
_FILTERS = {name: code for code, name in enumerate(FILTERS)}     # = limits.FILTER_* codes
_WRAPS = {name: code for code, name in enumerate(WRAPS)}         # = limits.WRAP_* codes


def _rgb(x):
    return np.ascontiguousarray(np.broadcast_to(np.asarray(x, dtype=np.float64), (3,)), dtype=F32)


class _GPUTexture:
    """All mip levels of one texture flattened into one float32 array + a level table."""

    def __init__(self, tex, mipmaps, image=None):
        self.lut = None
        raw8 = tex.image8() if (image is None and not mipmaps) else None
        if raw8 is not None:
            # 8-bit file, one level: keep the bytes and the exact decode table
            img8, self.lut = raw8
            h, w, c = img8.shape
            self.data = img8.ravel()
            self.levels = np.array([[0, w, h, c]], np.int64)
            self.filter = _FILTERS[tex.filter]
            self.wrap = _WRAPS[tex.wrap]
            return
        if image is not None:
            levels = build_mips(image) if mipmaps else [image]
        else:
            levels = tex.mips() if mipmaps else [tex.image()]
        table = np.zeros((len(levels), 4), np.int64)
        parts, off = [], 0
        for i, img in enumerate(levels):
            img = np.ascontiguousarray(img, dtype=F32)
            if img.ndim == 2:
                img = img[:, :, None]
            h, w, c = img.shape
            table[i] = (off, w, h, c)
            parts.append(img.ravel())
            off += img.size
        self.data = np.concatenate(parts)
        self.levels = table
        self.filter = _FILTERS[tex.filter]
        self.wrap = _WRAPS[tex.wrap]


def height_image(tex) -> np.ndarray:
    """Single-channel float32 height: the channel itself, or Rec. 709 luminance of RGB(A)."""
    img = tex.image()
    if img.shape[2] == 1:
        return np.ascontiguousarray(img[:, :, 0], dtype=F32)
    return np.ascontiguousarray(img[:, :, :3] @ np.array([0.2126, 0.7152, 0.0722]), dtype=F32)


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


class _MaterialPlan:
    def __init__(self, index, mat, eff):
        self.index = index
        self.mat = mat
        self.eff = eff
        self.base = _rgb(mat.color)
        self.ka = _rgb(mat.ka)
        self.ks = _rgb(mat.ks) if eff.specular else None
        self.shininess = F32(mat.shininess)
        self.texture = _GPUTexture(mat.texture, eff.mipmaps) if eff.texture else None
        nm = getattr(mat, "normal_map", None)
        self.normal_map = None
        if eff.normal_map:
            self.normal_map = _GPUTexture(nm.texture, nm.texture.filter == "trilinear")
        self.bump = None        # (texture, c1, c2, per-sample uvlen?, displacement, midlevel)
        b = getattr(mat, "bump", None)
        d = getattr(mat, "displacement", None)
        if eff.bump:
            tex = _GPUTexture(b.texture, False, image=height_image(b.texture))
            w, h = tex.levels[0, 1], tex.levels[0, 2]
            if b.height_scale is not None:
                self.bump = (tex, F32(b.height_scale * w), F32(b.height_scale * h), True, None, 0.0)
            else:
                self.bump = (tex, F32(b.kh * b.kn), F32(b.kh * b.kn), False, None, 0.0)
        elif eff.displacement == "shading":
            tex = _GPUTexture(d.texture, False, image=height_image(d.texture))
            w, h = tex.levels[0, 1], tex.levels[0, 2]
            self.bump = (tex, F32(d.scale * w), F32(d.scale * h), True, F32(d.scale),
                         F32(d.midlevel))
        self.per_pixel = getattr(mat, "tangent_frame", "per_pixel") == "per_pixel"


class Renderer:
    def __init__(self, scene, aovs=()):
        self.scene = scene
        for a in aovs:
            if a not in AOV_NAMES:
                raise RenderError(f"unknown AOV {a!r}; allowed: {', '.join(AOV_NAMES)}")
        self.aovs = tuple(aovs)
        if "uv" in self.aovs and not any(o.mesh.uvs is not None for o in scene.objects):
            raise RenderError("AOV 'uv' requested but no mesh in the scene has UVs")
        self.effects = fx.derive(scene, self.aovs)
        self._vis_buffers = None
        self._color = None
        self._color_clean = None
        self._image_clean = None
        self._clip = None
        self._matrices = None          # (camera key, (view, proj, eye)): adaptive tessellation
        self._effects_dict = None      # in _prepare() already asks for the matrices
        self._bg_key = self._bg = None    # background the clean colour tiles hold, float32 RGB
        self._image = None
        self._attr = {}
        self._prepare()

    # ------------------------------------------------------------------ static scene data
    def _prepare(self):
        t0 = clock()
        scene = self.scene
        need = set(self.effects.attributes)
        mats, plans = {}, []
        pos, nrm, uv, col, tan, uvl, faces, tri_mat, tri_obj, obj_nmat = ([] for _ in range(10))
        self.geometry_stats = {"tessellated_triangles": 0, "tangent_fallback_vertices": 0,
                               "tangent_degenerate_triangles": 0}
        base = 0
        for i, obj in enumerate(scene.objects):
            m = obj.mesh
            key = id(obj.material)
            if key not in mats:
                mats[key] = len(plans)
                eff = self.effects.materials[len(plans)]
                plans.append(_MaterialPlan(len(plans), obj.material, eff))
            eff = plans[mats[key]].eff
            if "uv" in eff.attributes and m.uvs is None:
                raise RenderError(f"objects[{i}] ({obj.name}): material {obj.material.name!r} "
                                  "samples a texture but the mesh has no UVs")
            if "color" in eff.attributes and m.colors is None:
                raise RenderError(f"objects[{i}] ({obj.name}): material {obj.material.name!r} "
                                  "uses vertex colours but the mesh has none")
            model = obj.model
            if eff.displacement == "geometry":
                # displaced in world space, so `scale` is in world units whatever the transform
                m = self._displace(i, obj, m)
                model = np.eye(4)
            pos.append(geometry.transform_points(model, m.positions).astype(F32))
            n = None
            if "normal" in need or "tangent" in need:
                n = m.normals
                if n is None:
                    from .meshes import smooth_normals
                    n = smooth_normals(m.positions, m.faces)
            if "normal" in need:
                nrm.append(geometry.transform_normals(model, n))
            if "uv" in need:
                uv.append(m.uvs if m.uvs is not None else np.zeros((m.vertex_count, 2), F32))
            if "color" in need:
                col.append(m.colors if m.colors is not None else np.zeros((m.vertex_count, 3), F32))
            if "tangent" in need:
                tan.append(self._tangents(model, m, n, "tangent" in eff.attributes))
            if "uvlen" in need:
                uvl.append(uv_lengths(pos[-1], m.uvs, m.faces) if "uvlen" in eff.attributes
                           else np.zeros((m.vertex_count, 2), F32))
            faces.append(m.faces.astype(np.int64) + base)
            tri_mat.append(np.full(m.triangle_count, mats[key], np.int32))
            tri_obj.append(np.full(m.triangle_count, i, np.int32))
            obj_nmat.append(geometry.normal_matrix(obj.model))
            base += m.vertex_count

        def cat(parts, width):
            if not parts:
                return None
            return np.ascontiguousarray(np.concatenate(parts), dtype=F32).reshape(-1, width)

        self.positions = cat(pos, 3) if pos else np.zeros((0, 3), F32)
        self.normals = cat(nrm, 3)
        self.uvs = cat(uv, 2)
        self.colors = cat(col, 3)
        self.tangents = cat(tan, 4)
        self.uvlen = cat(uvl, 2)
        self.tri_obj = np.concatenate(tri_obj) if tri_obj else np.zeros(0, np.int32)
        self.obj_nmat = np.ascontiguousarray(obj_nmat, dtype=F32).reshape(-1, 3, 3)
        self.faces = (np.ascontiguousarray(np.concatenate(faces), dtype=np.int32) if faces
                      else np.zeros((0, 3), np.int32))
        self.tri_mat = (np.concatenate(tri_mat) if tri_mat else np.zeros(0, np.int32))
        self.plans = plans
        if self.normals is not None:
            p = self.positions.astype(np.float64)
            fn = np.cross(p[self.faces[:, 1]] - p[self.faces[:, 0]], p[self.faces[:, 2]] - p[self.faces[:, 0]])
            ln = np.linalg.norm(fn, axis=1, keepdims=True)
            self.face_normals = np.ascontiguousarray(
                np.divide(fn, ln, out=np.zeros_like(fn), where=ln > 0), dtype=F32)
        else:
            self.face_normals = None
        lights = scene.lights.points
        self.light_pos = np.ascontiguousarray([l.position for l in lights], dtype=F32).reshape(-1, 3)
        self.light_int = np.ascontiguousarray([l.intensity for l in lights], dtype=F32).reshape(-1, 3)
        self.ambient = _rgb(scene.lights.ambient)
        self.prepare_seconds = clock() - t0

    def _displace(self, i, obj, m):
        """Displacement mapping of the real geometry, in world space: tessellate (Phong-curved
        midpoints, so smooth surfaces converge to the surface, not to the base polyhedron), move
        vertices along the smooth normal by scale * (height - midlevel) world units, recompute
        normals (crack-free across UV seams: tessellate.displace welds seam vertices)."""
        from . import tessellate
        from .meshes import Mesh, smooth_normals
        from .textures import sample_reference
        d = obj.material.displacement
        himg = height_image(d.texture)
        wrap = d.texture.wrap
        n = m.normals if m.normals is not None else smooth_normals(m.positions, m.faces)
        mw = Mesh(geometry.transform_points(obj.model, m.positions).astype(F32), m.faces,
                  geometry.transform_normals(obj.model, n), m.uvs, m.colors, m.name)
        if d.budget_px:
            view, proj, _ = self.matrices()
            r = self.scene.render
            mvp = proj @ view

            def project(p):
                c = geometry.to_clip(mvp, p).astype(np.float64)
                w = c[:, 3:4]
                ndc = np.where(w > 1e-9, c[:, :2] / np.where(w > 1e-9, w, 1.0), np.nan)
                return geometry.viewport(ndc, r.width, r.height)
            mt = tessellate.adaptive(mw, project, d.budget_px, max_levels=d.subdivisions, curved=True)
        else:
            mt = tessellate.subdivide(mw, d.subdivisions, curved=True) if d.subdivisions else mw

        def height(uvs):
            return sample_reference(himg, uvs[:, 0], uvs[:, 1], "bilinear", wrap)[..., 0]
        md, _info = tessellate.displace(mt, height, d.scale, d.midlevel)
        self.geometry_stats["tessellated_triangles"] += md.triangle_count
        return md

    def _tangents(self, model, m, n, needed):
        if not needed:
            return np.zeros((m.vertex_count, 4), F32)
        from .tangents import compute_tangents
        res = compute_tangents(m.positions, n, m.uvs, m.faces)
        self.geometry_stats["tangent_fallback_vertices"] += int(res.fallback_vertices)
        self.geometry_stats["tangent_degenerate_triangles"] += int(res.degenerate_triangles)
        t = res.tangents.astype(np.float64)
        tw = t[:, :3] @ model[:3, :3].T     # tangents are directions: the model matrix itself
        ln = np.linalg.norm(tw, axis=1, keepdims=True)
        tw = np.divide(tw, ln, out=np.zeros_like(tw), where=ln > 0)
        return np.ascontiguousarray(np.concatenate([tw, t[:, 3:4]], axis=1), dtype=F32)

    # ------------------------------------------------------------------ per-frame helpers
    def _buf(self, name, rows, n):
        """(rows, n) float32 view of a reusable flat buffer (contiguous)."""
        b = self._attr.get(name)
        if b is None or b.size < rows * n:
            b = np.empty(max(rows * n, 1), F32)
            self._attr[name] = b
        return b[: rows * n].reshape(rows, n)

    def matrices(self, camera=None):
        cam = camera or self.scene.camera
        r = self.scene.render
        key = (cam.type, tuple(np.asarray(cam.eye, float)), tuple(np.asarray(cam.target, float)),
               tuple(np.asarray(cam.up, float)), cam.fov, cam.height, cam.near, cam.far,
               r.width, r.height)
        if self._matrices is not None and self._matrices[0] == key:
            return self._matrices[1]
        out = self._compute_matrices(cam, r)
        self._matrices = (key, out)
        return out

    def _compute_matrices(self, cam, r):
        aspect = r.width / r.height
        view = geometry.look_at(cam.eye, cam.target, cam.up)
        if cam.type == "orthographic":
            proj = geometry.orthographic(cam.height, aspect, cam.near, cam.far)
        else:
            proj = geometry.perspective(cam.fov, aspect, cam.near, cam.far)
        return view, proj, np.asarray(cam.eye, dtype=np.float64)

    def clip_coords(self, mvp):
        """(V, 4) float32 clip coordinates of the prepared world-space vertices (vertex stage)."""
        n = self.positions.shape[0]
        if self._clip is None or self._clip.shape[0] != n:
            self._clip = np.empty((n, 4), F32)
        call("vertex.to_clip", vertex.to_clip, self.positions,
             np.ascontiguousarray(mvp, dtype=np.float64), self._clip)
        return self._clip

    # ------------------------------------------------------------------ the frame
    def render(self, camera=None, threads=None) -> Frame:
        import numba
        r = self.scene.render
        W, H, S = r.width, r.height, r.samples
        if W * H * S > MAX_SAMPLES_TOTAL:
            raise RenderError(f"{W}x{H} at {S} spp needs {W * H * S:,} samples; the limit is "
                              f"{MAX_SAMPLES_TOTAL:,} (lower render.width/height/samples)")
        threads = threads if threads is not None else r.threads
        previous = numba.get_num_threads()
        n = (min(int(threads), numba.config.NUMBA_NUM_THREADS) if threads is not None
             else numba.config.NUMBA_NUM_THREADS)
        numba.set_num_threads(n)
        try:
            return self._render(camera, n)
        finally:
            numba.set_num_threads(previous)     # a scene's thread count never leaks into the next

    def _render(self, camera, threads):
        r = self.scene.render
        W, H, S = r.width, r.height, r.samples
        reset_used()
        timings, stats = {}, {}
        t_start = clock()
        cam = camera or self.scene.camera
        view, proj, eye = self.matrices(camera)
        clip = self.clip_coords(proj @ view)
        t_vertex = clock()
        timings["vertex"] = t_vertex - t_start

        self._frame_buffers(W, H, S)
        per_pixel = S > 1 and r.shading == "pixel"
        vis = pipeline.visibility(clip, self.faces, W, H, S, r.cull, cam.type,
                                  tile_size=r.tile_size,
                                  buffers=self._vis_buffers, stats=stats, timings=timings,
                                  coverage=r.coverage, barycentrics=not per_pixel,
                                  threads=threads)
        tri = self._vis_buffers.tri_id
        b0 = self._vis_buffers.b0
        b1 = self._vis_buffers.b1

        t0 = clock()
        tile, tiles_x = stats["tile_size"], stats["tiles_x"]
        covered = self._vis_buffers.tile_covered
        idx, moff = self._compact(tri, tile, tiles_x, tiles_x * stats["tiles_y"], covered,
                                  per_pixel)
        if per_pixel:
            stats["bary_clamped"] = int(self._fill_barycentrics(idx, tri, clip, b0, b1))
        t_interp, t_shade = self._shade_plans(idx, moff, tri, b0, b1, clip, eye, vis)
        timings["interpolate"] = t_interp
        timings["shade"] = t_shade
        t1 = clock()
        timings["compact"] = (t1 - t0) - t_interp - t_shade
        color = self._resolve(tri, per_pixel, tile, tiles_x, covered)
        t2 = clock()
        if S > 1:
            timings["resolve"] = t2 - t1
        aovs = self._aovs(vis, clip, cam) if self.aovs else {}
        t3 = clock()
        if self.aovs:
            timings["aov"] = t3 - t2
        timings["frame"] = t3 - t_start
        used = used_variants()
        new = new_variants()
        comp, load = jit_times(new)
        # stage timers run on jit.clock(): first-use compile / cache-load time is reported apart
        stats["samples_shaded"] = int(idx.shape[0])
        stats.update(self.geometry_stats)
        stats["jit_compile_s"] = comp
        stats["jit_cache_load_s"] = load
        # variants first needed by this frame: compiled here, loaded from the cache, or (with
        # the cold-start helper process) the time spent waiting for it as "precompile.helper"
        seen = jit_seen() if new else {}
        stats["jit_variants"] = [{"kernel": k[0], "source": seen[k]["source"],
                                  "seconds": round(seen[k]["seconds"], 4)} for k in new]
        stats["kernels"] = [f"{n}{sig}" for n, sig in used]
        if self._effects_dict is None:          # static per renderer; a fresh copy per frame
            self._effects_dict = pickle.dumps(self.effects.as_dict(), pickle.HIGHEST_PROTOCOL)
        stats["effects"] = pickle.loads(self._effects_dict)
        stats["stages_run"] = [k for k in ("vertex", "clip", "clip_setup", "bin", "raster",
                                           "compact", "interpolate", "shade", "resolve", "aov")
                               if k in timings and (k != "clip" or stats.get("clip_pass_ran"))]
        stats["threads"] = threads
        stats["timings"] = timings
        return Frame(color=color, aovs=aovs, stats=stats, visibility=vis, camera=cam)

    def _frame_buffers(self, W, H, S):
        if self._vis_buffers is None or self._vis_buffers.key != (W, H, S):
            self._vis_buffers = pipeline.VisibilityBuffers(W, H, S)
            self._color = np.empty(W * H * S * 3, F32)
            self._idx = np.empty(W * H * S, np.int64)      # compact_visible's sample list
            self._color_clean = None
            self._image = np.empty(W * H * 3, F32) if S > 1 else None

    def _fill_barycentrics(self, idx, tri, clip, b0, b1):
        r = self.scene.render
        return call("raster.fill_barycentrics", raster.fill_barycentrics, idx, tri, clip,
                    self.faces, sample_offsets(r.samples), r.width, r.height, b0, b1, True)

    def _resolve(self, tri, per_pixel, tile, tiles_x, covered):
        r = self.scene.render
        W, H, S = r.width, r.height, r.samples
        if S == 1:
            return self._color.reshape(H, W, 3)
        call("resolve.resolve_box", resolve.resolve_box, self._color, S, self._image,
             tri if per_pixel else None, tile, tiles_x, W, H, covered, self._image_clean)
        return self._image.reshape(H, W, 3)

    def compile_shading(self, with_compaction=True):
        """Compile (or load from the cache) every kernel variant the second half of a frame
        needs - compaction and barycentrics (unless with_compaction is False), interpolation,
        surface detail, shading, resolve, 8-bit encode - by running it over an empty visibility
        buffer: no raster kernel runs, and the variants are the same as a real frame's. A helper
        process does this while a cold-cache first frame compiles the rest (rasterizer.precompile)."""
        from . import output
        r = self.scene.render
        W, H, S = r.width, r.height, r.samples
        self._frame_buffers(W, H, S)
        vb = self._vis_buffers
        tile = r.tile_size
        tiles_x, tiles_y = -(-W // tile), -(-H // tile)
        ntiles = tiles_x * tiles_y
        counters = np.zeros((ntiles, 2), np.int64)      # same layout as pipeline.visibility's
        per_pixel = S > 1 and r.shading == "pixel"
        # claim every tile holds background, so the dry passes touch no pixel; forgotten below
        self._color_clean = np.ones(ntiles, np.int8)
        self._image_clean = np.ones(ntiles, np.int8)
        self._bg_key, self._bg = tuple(np.ravel(r.background).tolist()), _rgb(r.background)
        if with_compaction:
            self._compact(vb.tri_id, tile, tiles_x, ntiles, counters[:, 0], per_pixel)
        clip = np.zeros((self.positions.shape[0], 4), F32)
        idx = self._idx[:0]
        if per_pixel and with_compaction:
            self._fill_barycentrics(idx, vb.tri_id, clip, vb.b0, vb.b1)
        shape = (H, W, S)
        vis = Visibility(vb.tri_id.reshape(shape), vb.zkey.reshape(shape), vb.b0.reshape(shape),
                         vb.b1.reshape(shape), {})
        _, _, eye = self.matrices()
        self._shade_plans(idx, np.zeros(len(self.plans) + 1, np.int64), vb.tri_id, vb.b0, vb.b1,
                          clip, eye, vis, dry=True)
        color = self._resolve(vb.tri_id, per_pixel, tile, tiles_x, counters[:, 0])
        output.encode8(color[:1, :1], r.color_space, r.exposure)
        self._color_clean = None            # colour buffer state unknown again

    def _compact(self, tri, tile, tiles_x, ntiles, covered, per_pixel):
        """Visible samples listed per material (+ background into the empty samples)."""
        r = self.scene.render
        W, H, S = r.width, r.height, r.samples
        nmat = max(len(self.plans), 1)
        key = tuple(np.ravel(r.background).tolist())
        if (self._color_clean is None or self._color_clean.shape[0] != ntiles
                or key != self._bg_key):
            self._color_clean = np.zeros(ntiles, np.int8)     # colour buffer state unknown
            self._image_clean = np.zeros(ntiles, np.int8)     # resolved image likewise
            self._bg_key, self._bg = key, _rgb(r.background)
        bg = self._bg
        return call("interpolate.compact_visible", interpolate.compact_visible, tri,
                    self.tri_mat, nmat, self._color, bg, S if per_pixel else 1, S, tile, tiles_x,
                    W, H, covered, self._color_clean, self._idx)

    def _shade_plans(self, idx, moff, tri, b0, b1, clip, eye, vis, dry=False):
        """Interpolate, surface detail and shade each material's samples -> (interp s, shade s).
        dry: also run materials without samples (compile_shading: every variant gets compiled)."""
        r = self.scene.render
        S = r.samples
        affine_w = (np.ascontiguousarray(clip[:, 3]) if r.interpolation == "affine" else None)
        t_interp = t_shade = 0.0
        for plan in self.plans:
            sub = idx[moff[plan.index]: moff[plan.index + 1]]
            n = sub.shape[0]
            if n == 0 and not dry:
                continue
            eff = plan.eff
            ta = clock()
            a = eff.attributes
            out_pos = self._buf("pos", 3, n) if "position" in a else self._buf("dummy", 3, 0)
            out_nrm = self._buf("nrm", 3, n) if "normal" in a else self._buf("dummy", 3, 0)
            out_uv = self._buf("uv", 2, n) if "uv" in a else self._buf("dummy2", 2, 0)
            out_col = self._buf("col", 3, n) if "color" in a else self._buf("dummy", 3, 0)
            out_tan = self._buf("tan", 4, n) if "tangent" in a else self._buf("dummy4", 4, 0)
            out_uvl = self._buf("uvl", 2, n) if "uvlen" in a else self._buf("dummy2", 2, 0)
            reference = r.precision == "float64" and eff.shader != "depth"
            if a and not reference:     # the float64 reference shader interpolates itself
                call("interpolate.interpolate", interpolate.interpolate, sub, tri, b0, b1,
                     self.faces, affine_w,
                     self.face_normals if "normal" in a else None,
                     self.positions if "position" in a else None,
                     self.normals if "normal" in a else None,
                     self.uvs if "uv" in a else None,
                     self.colors if "color" in a else None,
                     self.tangents if "tangent" in a else None,
                     self.uvlen if "uvlen" in a else None,
                     out_pos, out_nrm, out_uv, out_col, out_tan, out_uvl)
            duv = None
            if eff.mipmaps and not reference:
                duv = self._buf("duv", 4, n)
                call("interpolate.uv_derivatives", interpolate.uv_derivatives, sub, tri,
                     self.faces, clip, self.uvs, sample_offsets(S), r.width, r.height, duv)
            tb = clock()
            t_interp += tb - ta
            if reference:
                if not dry:
                    from .reference_shade import shade_samples
                    rgb = shade_samples(self, plan, sub, clip, eye)
                    self._color.reshape(-1, 3)[sub] = rgb.astype(F32)
            else:
                if plan.normal_map is not None or plan.bump is not None:
                    self._surface_detail(plan, sub, out_pos, out_nrm, out_uv, out_tan, out_uvl, duv)
                self._shade(plan, sub, out_pos, out_nrm, out_uv, out_col, duv, eye, vis)
            t_shade += clock() - tb
        return t_interp, t_shade

    def _surface_detail(self, plan, sub, pos, nrm, uv, tan, uvl, duv):
        """Normal map and/or bump perturb the interpolated normals in place (before shading)."""
        n = sub.shape[0]
        if plan.normal_map is not None:
            t = plan.normal_map
            nm = plan.mat.normal_map
            obj = nm.space == "object"
            texel = self._buf("nmap", 3, n)
            self._sample(t, uv, duv if t.filter == shade.FILTER_TRILINEAR else None, t.filter,
                         texel)
            call("shade.apply_normal_map", shade.apply_normal_map, sub, self._vis_buffers.tri_id,
                 nrm, tan if not obj else self._buf("dummy4", 4, 0), texel, F32(nm.strength),
                 bool(nm.flip_green), plan.per_pixel, self.obj_nmat if obj else None,
                 self.tri_obj)
        if plan.bump is not None:
            t, c1, c2, scaled, disp, mid = plan.bump
            # h at (u, v), (u + 1/w, v), (u, v + 1/h): three vectorized bilinear passes
            shifted = self._buf("uvshift", 2, n)
            h = [self._buf(f"bump{i}", 3, n) for i in range(3)]
            self._sample(t, uv, None, shade.FILTER_BILINEAR, h[0])
            np.copyto(shifted, uv)
            shifted[0] += F32(1) / F32(t.levels[0, 1])
            self._sample(t, shifted, None, shade.FILTER_BILINEAR, h[1])
            np.copyto(shifted, uv)
            shifted[1] += F32(1) / F32(t.levels[0, 2])
            self._sample(t, shifted, None, shade.FILTER_BILINEAR, h[2])
            call("shade.apply_bump", shade.apply_bump, sub, nrm, tan, h[0], h[1], h[2],
                 uvl if scaled else None, c1, c2, plan.per_pixel,
                 pos if (disp is not None and "position" in plan.eff.attributes) else None,
                 F32(disp if disp is not None else 0.0), F32(mid))

    def _sample(self, tex, uv, duv, filt, out):
        """tex sampled at uv (2, n) -> out (3, n) (shade.sample_batch; duv only for trilinear)."""
        call("shade.sample_batch", shade.sample_batch, tex.data, tex.levels, uv,
             duv if duv is not None else self._buf("dummy4", 4, 0), filt, tex.wrap, out, tex.lut)

    def _shade(self, plan, sub, pos, nrm, uv, col, duv, eye, vis):
        eff = plan.eff
        tex = plan.texture
        color = self._color
        if eff.shader == "normal":
            call("shade.shade_normal", shade.shade_normal, sub, nrm, color)
            return
        if eff.shader == "depth":
            self._shade_depth(sub, vis)
            return
        kd = col if "color" in eff.attributes else None
        if tex is not None:
            # texture lookups as their own flat pass into a per-sample kd buffer
            n = sub.shape[0]
            texel = self._buf("kd", 3, n)
            self._sample(tex, uv, duv if eff.mipmaps and tex.filter == shade.FILTER_TRILINEAR
                         else None, tex.filter, texel)
            if kd is not None:
                texel *= kd                       # vertex colour times texel
            elif not (plan.base == 1).all():
                texel *= plan.base[:, None]
            kd = texel
        if eff.shader == "color":
            call("shade.shade_unlit", shade.shade_unlit, sub, plan.base, kd, color)
            return
        call("shade.shade_blinn_phong", shade.shade_blinn_phong, sub, pos, nrm, plan.base, kd,
             plan.ka, plan.ks, plan.shininess, self.ambient, self.light_pos, self.light_int,
             eye.astype(F32), color)

    def _shade_depth(self, sub, vis):
        cam = self.scene.camera
        d = zkey_to_depth(vis.zkey.reshape(-1)[sub], cam)
        g = 1.0 - (d - cam.near) / (cam.far - cam.near)
        g = np.clip(g, 0.0, 1.0).astype(F32)
        c = self._color.reshape(-1, 3)
        c[sub] = g[:, None]

    def _aovs(self, vis, clip, cam):
        """Per-pixel AOVs taken from each pixel's nearest sample."""
        H, W, S = vis.shape
        zk = vis.zkey.reshape(H * W, S)
        s_near = np.argmin(zk, axis=1) if S > 1 else np.zeros(H * W, np.int64)
        flat = np.arange(H * W) * S + s_near
        tid = vis.tri_id.reshape(-1)[flat]
        out = {}
        if "triangle_id" in self.aovs:
            out["triangle_id"] = tid.reshape(H, W).astype(np.int32)
        if "depth" in self.aovs:
            d = zkey_to_depth(vis.zkey.reshape(-1)[flat], cam)
            out["depth"] = np.where(tid > 0, d, 0.0).astype(F32).reshape(H, W)
        want = [a for a in ("normal", "uv", "position") if a in self.aovs]
        if want:
            vis_idx = flat[tid > 0].astype(np.int64)
            if self.scene.render.shading == "pixel" and S > 1:
                # raster skipped barycentrics: evaluate them at each AOV sample itself
                call("raster.fill_barycentrics", raster.fill_barycentrics, vis_idx,
                     self._vis_buffers.tri_id, clip, self.faces, sample_offsets(S), W, H,
                     self._vis_buffers.b0, self._vis_buffers.b1, False)
            n = vis_idx.shape[0]
            bufs = {a: np.zeros((2 if a == "uv" else 3, n), F32) for a in want}
            dummy3 = np.zeros((3, 0), F32)
            dummy2 = np.zeros((2, 0), F32)
            if "uv" in want and self.uvs is None:
                raise RenderError("AOV 'uv' requested but no mesh in the scene has UVs")
            if "normal" in want and self.normals is None:
                raise RenderError("AOV 'normal' needs normals, which this scene's materials do not use")
            call("interpolate.interpolate", interpolate.interpolate, vis_idx,
                 self._vis_buffers.tri_id, self._vis_buffers.b0, self._vis_buffers.b1, self.faces,
                 None, self.face_normals if "normal" in want else None,
                 self.positions if "position" in want else None,
                 self.normals if "normal" in want else None,
                 self.uvs if "uv" in want else None, None, None, None,
                 bufs.get("position", dummy3), bufs.get("normal", dummy3),
                 bufs.get("uv", dummy2), dummy3, dummy3, dummy2)
            mask = tid > 0
            for a in want:
                c = bufs[a].shape[0]
                img = np.zeros((H * W, c), F32)
                v = bufs[a].T
                if a == "normal":
                    ln = np.linalg.norm(v, axis=1, keepdims=True)
                    v = np.divide(v, ln, out=np.zeros_like(v), where=ln > 0)
                img[mask] = v
                out[a] = img.reshape(H, W, c)
        return out


def render(scene, aovs=(), threads=None, camera=None) -> Frame:
    """Render one frame of a loaded scene (see rasterizer.load_scene)."""
    return Renderer(scene, aovs).render(camera=camera, threads=threads)
