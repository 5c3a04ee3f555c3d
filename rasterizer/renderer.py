"""Renderer: prepared scene -> vertex -> visibility -> interpolate -> shade -> resolve -> Frame.

The static data comes from the prepare stage (rasterizer.prepare); the renderer runs the frame's
stages over it and owns the frame buffers, kept between frames.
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
from .prepare import prepare, rgb32

from .limits import AOV_NAMES, MAX_SAMPLES_TOTAL

F32 = np.float32


class Renderer:
    """Frames of one scene. The static data is prepared once (rasterizer.prepare: `prepared`);
    the renderer owns only the frame buffers, reused between frames, so turntables, batches and
    benchmarks pay for allocation and JIT once."""

    def __init__(self, scene, aovs=()):
        self.scene = scene
        for a in aovs:
            if a not in AOV_NAMES:
                raise RenderError(f"unknown AOV {a!r}; allowed: {', '.join(AOV_NAMES)}")
        self.aovs = tuple(aovs)
        if "uv" in self.aovs and not any(o.mesh.uvs is not None for o in scene.objects):
            raise RenderError("AOV 'uv' requested but no mesh in the scene has UVs")
        t0 = clock()
        self.prepared = prepare(scene, self.aovs)
        self.prepare_seconds = clock() - t0
        self.effects = self.prepared.effects
        self._vis_buffers = None
        self._color = None
        self._color_clean = None
        self._image_clean = None
        self._clip = None
        self._matrices = None          # (camera key, (view, proj, eye))
        self._effects_dict = None
        self._bg_key = self._bg = None    # background the clean colour tiles hold, float32 RGB
        self._image = None
        self._attr = {}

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
               tuple(np.asarray(getattr(cam, "shift", (0.0, 0.0)), float)),
               getattr(cam, "aspect", None), r.width, r.height)
        if self._matrices is not None and self._matrices[0] == key:
            return self._matrices[1]
        out = geometry.camera_matrices(cam, r.width, r.height)
        self._matrices = (key, out)
        return out

    def clip_coords(self, mvp):
        """(V, 4) float32 clip coordinates of the prepared world-space vertices (vertex stage)."""
        n = self.prepared.positions.shape[0]
        if self._clip is None or self._clip.shape[0] != n:
            self._clip = np.empty((n, 4), F32)
        call("vertex.to_clip", vertex.to_clip, self.prepared.positions,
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
        vis = pipeline.visibility(clip, self.prepared.faces, W, H, S, r.cull, cam.type,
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
        stats.update(self.prepared.stats)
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
                    self.prepared.faces, sample_offsets(r.samples), r.width, r.height, b0, b1, True)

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
        self._bg_key, self._bg = tuple(np.ravel(r.background).tolist()), rgb32(r.background)
        if with_compaction:
            self._compact(vb.tri_id, tile, tiles_x, ntiles, counters[:, 0], per_pixel)
        clip = np.zeros((self.prepared.positions.shape[0], 4), F32)
        idx = self._idx[:0]
        if per_pixel and with_compaction:
            self._fill_barycentrics(idx, vb.tri_id, clip, vb.b0, vb.b1)
        shape = (H, W, S)
        vis = Visibility(vb.tri_id.reshape(shape), vb.zkey.reshape(shape), vb.b0.reshape(shape),
                         vb.b1.reshape(shape), {})
        _, _, eye = self.matrices()
        self._shade_plans(idx, np.zeros(len(self.prepared.plans) + 1, np.int64), vb.tri_id, vb.b0, vb.b1,
                          clip, eye, vis, dry=True)
        color = self._resolve(vb.tri_id, per_pixel, tile, tiles_x, counters[:, 0])
        output.encode8(color[:1, :1], r.color_space, r.exposure)
        self._color_clean = None            # colour buffer state unknown again

    def _compact(self, tri, tile, tiles_x, ntiles, covered, per_pixel):
        """Visible samples listed per material (+ background into the empty samples)."""
        r = self.scene.render
        W, H, S = r.width, r.height, r.samples
        nmat = max(len(self.prepared.plans), 1)
        key = tuple(np.ravel(r.background).tolist())
        if (self._color_clean is None or self._color_clean.shape[0] != ntiles
                or key != self._bg_key):
            self._color_clean = np.zeros(ntiles, np.int8)     # colour buffer state unknown
            self._image_clean = np.zeros(ntiles, np.int8)     # resolved image likewise
            self._bg_key, self._bg = key, rgb32(r.background)
        bg = self._bg
        return call("interpolate.compact_visible", interpolate.compact_visible, tri,
                    self.prepared.tri_mat, nmat, self._color, bg, S if per_pixel else 1, S, tile, tiles_x,
                    W, H, covered, self._color_clean, self._idx)

    def _shade_plans(self, idx, moff, tri, b0, b1, clip, eye, vis, dry=False):
        """Interpolate, surface detail and shade each material's samples -> (interp s, shade s).
        dry: also run materials without samples (compile_shading: every variant gets compiled)."""
        r = self.scene.render
        S = r.samples
        affine_w = (np.ascontiguousarray(clip[:, 3]) if r.interpolation == "affine" else None)
        t_interp = t_shade = 0.0
        for plan in self.prepared.plans:
            sub = idx[moff[plan.index]: moff[plan.index + 1]]
            n = sub.shape[0]
            if n == 0 and not dry:
                continue
            eff = plan.effects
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
                     self.prepared.faces, affine_w,
                     self.prepared.face_normals if "normal" in a else None,
                     self.prepared.positions if "position" in a else None,
                     self.prepared.normals if "normal" in a else None,
                     self.prepared.uvs if "uv" in a else None,
                     self.prepared.colors if "color" in a else None,
                     self.prepared.tangents if "tangent" in a else None,
                     self.prepared.uvlen if "uvlen" in a else None,
                     out_pos, out_nrm, out_uv, out_col, out_tan, out_uvl)
            duv = None
            if eff.mipmaps and not reference:
                duv = self._buf("duv", 4, n)
                call("interpolate.uv_derivatives", interpolate.uv_derivatives, sub, tri,
                     self.prepared.faces, clip, self.prepared.uvs, sample_offsets(S), r.width, r.height, duv)
            tb = clock()
            t_interp += tb - ta
            if reference:
                if not dry:
                    from .reference_shade import shade_samples
                    rgb = shade_samples(self.prepared, plan, self._vis_buffers.tri_id, sub, clip,
                                        eye)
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
            nm = plan.material.normal_map
            obj = nm.space == "object"
            texel = self._buf("nmap", 3, n)
            self._sample(t, uv, duv if t.filter == shade.FILTER_TRILINEAR else None, t.filter,
                         texel)
            call("shade.apply_normal_map", shade.apply_normal_map, sub, self._vis_buffers.tri_id,
                 nrm, tan if not obj else self._buf("dummy4", 4, 0), texel, F32(nm.strength),
                 bool(nm.flip_green), plan.per_pixel_frame, self.prepared.obj_nmat if obj else None,
                 self.prepared.tri_obj)
        if plan.bump is not None:
            bp = plan.bump
            t = bp.height
            # h at (u, v), (u + 1/w, v), (u, v + 1/h): three vectorized bilinear passes
            shifted = self._buf("uvshift", 2, n)
            h = [self._buf(f"bump{i}", 3, n) for i in range(3)]
            self._sample(t, uv, None, shade.FILTER_BILINEAR, h[0])
            np.copyto(shifted, uv)
            shifted[0] += F32(1) / F32(t.width)
            self._sample(t, shifted, None, shade.FILTER_BILINEAR, h[1])
            np.copyto(shifted, uv)
            shifted[1] += F32(1) / F32(t.height)
            self._sample(t, shifted, None, shade.FILTER_BILINEAR, h[2])
            disp = bp.displace
            call("shade.apply_bump", shade.apply_bump, sub, nrm, tan, h[0], h[1], h[2],
                 uvl if bp.world_scaled else None, bp.c_u, bp.c_v, plan.per_pixel_frame,
                 pos if (disp is not None and "position" in plan.effects.attributes) else None,
                 F32(disp if disp is not None else 0.0), F32(bp.midlevel))

    def _sample(self, tex, uv, duv, filt, out):
        """tex sampled at uv (2, n) -> out (3, n) (shade.sample_batch; duv only for trilinear)."""
        call("shade.sample_batch", shade.sample_batch, tex.data, tex.levels, uv,
             duv if duv is not None else self._buf("dummy4", 4, 0), filt, tex.wrap, out, tex.lut)

    def _shade(self, plan, sub, pos, nrm, uv, col, duv, eye, vis):
        eff = plan.effects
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
             plan.ka, plan.ks, plan.shininess, self.prepared.ambient, self.prepared.light_pos, self.prepared.light_int,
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
                     self._vis_buffers.tri_id, clip, self.prepared.faces, sample_offsets(S), W, H,
                     self._vis_buffers.b0, self._vis_buffers.b1, False)
            n = vis_idx.shape[0]
            bufs = {a: np.zeros((2 if a == "uv" else 3, n), F32) for a in want}
            dummy3 = np.zeros((3, 0), F32)
            dummy2 = np.zeros((2, 0), F32)
            if "uv" in want and self.prepared.uvs is None:
                raise RenderError("AOV 'uv' requested but no mesh in the scene has UVs")
            if "normal" in want and self.prepared.normals is None:
                raise RenderError("AOV 'normal' needs normals, which this scene's materials do not use")
            call("interpolate.interpolate", interpolate.interpolate, vis_idx,
                 self._vis_buffers.tri_id, self._vis_buffers.b0, self._vis_buffers.b1, self.prepared.faces,
                 None, self.prepared.face_normals if "normal" in want else None,
                 self.prepared.positions if "position" in want else None,
                 self.prepared.normals if "normal" in want else None,
                 self.prepared.uvs if "uv" in want else None, None, None, None,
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
