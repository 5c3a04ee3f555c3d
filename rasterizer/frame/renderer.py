"""Renderer: a scene's frames. It coordinates and nothing more: the scene is prepared once
(rasterizer.prepare.prepared), objects are placed per frame (render(transforms=)), and each
frame's inputs - camera matrices, lights and shadow maps (rasterizer.frame.shadows), frame
buffers (kept between frames, rasterizer.frame.framebuffers), the tables packed by
rasterizer.prepare.pack - go to rasterizer.frame.pipeline.run_frame, which runs the front end,
the tile loop, the float64 reference shading and the AOV pass.
"""
import os
import pickle
import warnings
from collections.abc import Mapping

import numpy as np

from rasterizer.core import env as _env
from rasterizer.frame import framebuffers, pipeline, progress
from rasterizer.core import transforms
from rasterizer.front import setup
from rasterizer.frame.frame import Frame
from rasterizer.core.errors import RenderError, SceneError, check_environment
from rasterizer.core.jit import call, clock, jit_times, new_variants, reset_used, used_variants
from rasterizer.core.jit import records as jit_records
from rasterizer.tiles.lighting import NO_LIGHTS, light_key, light_table, needs_table
from rasterizer.prepare.pack import FrameMaterials
from rasterizer.prepare.prepared import (attributes, face_culls, movable_copy, place_object,
                                         prepare)
from rasterizer.scene import defaults as scene_defaults
from rasterizer.scene.budget import out_of_memory
from rasterizer.scene.model import parse_transform

from rasterizer.core.limits import AOV_NAMES, F32_MAX, MAX_SAMPLES_TOTAL

F32 = np.float32


class Renderer:
    """Frames of one scene. The static data is prepared once (rasterizer.prepare.prepared: `prepared`);
    the renderer owns only the frame buffers, reused between frames, so turntables, batches and
    benchmarks pay for allocation and JIT once."""

    def __init__(self, scene, aovs=()):
        check_environment()
        if isinstance(scene, (str, os.PathLike)):
            from rasterizer.scene import load_scene
            scene = load_scene(scene)
        if not hasattr(scene, "objects") or not hasattr(scene, "check"):
            raise TypeError(f"expected a Scene or a scene file path, got {type(scene).__name__}")
        # a fitted camera and the default light rig when the scene gives none (scene/defaults.py)
        self.scene, self.defaults = scene_defaults.resolve(scene)
        self.source_scene = scene
        self._warned = False
        scene = self.scene
        for a in aovs:
            if a not in AOV_NAMES:
                raise RenderError(f"unknown AOV {a!r}; allowed: {', '.join(AOV_NAMES)}")
        self.aovs = tuple(aovs)
        if "uv" in self.aovs and not any(o.mesh.uvs is not None for o in scene.objects):
            raise RenderError("AOV 'uv' requested but no mesh in the scene has UVs")
        t0 = clock()
        try:
            self.prepared = prepare(scene, self.aovs)
        except MemoryError:
            raise out_of_memory("preparing the scene") from None
        self.prepare_seconds = clock() - t0
        self.effects = self.prepared.effects
        self._geo = self.prepared           # the geometry the next frame renders (see _place)
        self._placed_models = None
        self.geometry_version = 0           # +1 whenever render(transforms=) moves an object
        self._clip = None
        self._culls = (None, None)      # (render.cull, face_culls of it)
        self._matrices = None          # (camera key, (view, proj, eye))
        self._effects_dict = None
        self._attr = {}                # frame buffers (framebuffers.py), packed inputs, caches

    # ------------------------------------------------------------------ per-frame helpers
    def matrices(self, camera=None):
        cam = camera or self.scene.camera
        r = self.scene.render
        key = (cam.type, tuple(np.asarray(cam.eye, float)), tuple(np.asarray(cam.target, float)),
               tuple(np.asarray(cam.up, float)), cam.fov, cam.height, cam.near, cam.far,
               tuple(np.asarray(getattr(cam, "shift", (0.0, 0.0)), float)),
               getattr(cam, "aspect", None), r.width, r.height)
        if self._matrices is not None and self._matrices[0] == key:
            return self._matrices[1]
        out = transforms.camera_matrices(cam, r.width, r.height)
        self._matrices = (key, out)
        return out

    def clip_coords(self, mvp):
        """(V, 4) float32 clip coordinates of the prepared world-space vertices (vertex stage)."""
        n = self._geo.positions.shape[0]
        if self._clip is None or self._clip.shape[0] != n:
            self._clip = np.empty((n, 4), F32)
        call("setup._vertex_range", setup._vertex_range, self._geo.positions,
             np.ascontiguousarray(mvp, dtype=np.float64), self._clip, 0, n)
        return self._clip

    # ------------------------------------------------------------------ the frame
    def render(self, camera=None, threads=None, visibility=False, encode8=False,
               profile=False, transforms=None, reuse=False, linear=True) -> Frame:
        """Render one frame.

        camera: a scene Camera for this frame (default: the scene's). transforms: {object name
        or index: model matrix (4x4, or a mapping of translate / rotate / scale)} placing those
        objects for this frame (the others where the scene puts them), without preparing the
        scene again. visibility: keep the per-sample visibility buffer (Frame.visibility,
        Frame.depth; always kept with AOVs). encode8: also write the 8-bit image (exposure and
        render.color_space applied, the bytes of output.encode8) into Frame.image8, inside the
        tile loop. profile: time the tile loop's phases (stats["tile_phases_s"], summed over
        tiles; an instrumented variant of the loop). linear=False (with encode8=True): write
        only the 8-bit image - the tile loop then skips the linear float image, and
        Frame.color renders this frame again (same camera, transforms and threads) when it
        is first read.

        reuse: frames own their arrays by default - a frame you keep is never overwritten by a
        later one (the renderer takes other buffers while an earlier frame's are still
        referenced, so a loop that drops each frame costs nothing extra). reuse=True always
        renders into the same buffers, like a GL context: the previous frame's arrays change."""
        import numba
        r = self.scene.render
        W, H, S = r.width, r.height, r.samples
        if W * H * S > MAX_SAMPLES_TOTAL:
            raise RenderError(f"{W}x{H} at {S} spp needs {W * H * S:,} samples; the limit is "
                              f"{MAX_SAMPLES_TOTAL:,} (lower render.width/height/samples)")
        threads = threads if threads is not None else r.threads
        # the frame's workers (rasterizer.core.sched's pool; numba's own threading layer is not
        # started: it runs only the AOV pass, frame/aovs.py); a scene's count never leaks into the next
        limit = min(_env.DEFAULT_THREADS, numba.config.NUMBA_NUM_THREADS)
        n = min(int(threads), numba.config.NUMBA_NUM_THREADS) if threads is not None else limit
        if not linear and not encode8:
            raise RenderError("linear=False leaves only the 8-bit image: it needs encode8=True")
        self._place(transforms)
        # the first frame of a process on a cold cache: report the compiling (logging, or a
        # count on stderr when interactive) with the right total (rasterizer.frame.progress)
        report = progress.first_frame(self, camera, encode8)
        try:
            with pipeline.FRAME_LOCK:       # one frame at a time: shared workers and buffers
                try:
                    frame = self._render(camera, n, visibility, encode8, profile, reuse,
                                         linear)
                except MemoryError:
                    raise out_of_memory("rendering a frame") from None
        finally:
            if report is not None:
                report()
        if not linear:
            # 8-bit output only: the linear image when asked for, from the same frame again
            again = dict(camera=camera, threads=threads, visibility=False,
                         transforms=None if transforms is None else dict(transforms))
            frame.color_source(lambda: self.render(**again).color)
        return frame

    def _face_cull(self, cull):
        """Per-triangle cull bits when a material is single-sided (else None), kept per cull."""
        if self._culls[0] != cull:
            self._culls = (cull, face_culls(self.prepared, cull))
        return self._culls[1]

    @property
    def geometry(self):
        """The prepared scene as the last frame placed it (rasterizer.prepare.prepared): `prepared`
        itself until an object is moved with render(transforms=...)."""
        return self._geo

    def _place(self, transforms):
        """Put every object where this frame wants it: transforms override the scene's model
        matrices for this frame; objects whose placement did not change are not touched."""
        objs = self.scene.objects
        want, named = {}, {}
        if transforms is not None and not isinstance(transforms, Mapping):
            raise SceneError("expected a mapping {object name or index: 4x4 matrix or {translate, "
                             f"rotate, scale}}}}, got {type(transforms).__name__} "
                             f"{_short(transforms)}", key="Renderer.render(transforms)")
        for key, m in (transforms or {}).items():
            if isinstance(key, (int, np.integer)) and not isinstance(key, bool):
                if not 0 <= int(key) < len(objs):
                    raise SceneError(f"no object {int(key)}; the scene has {len(objs)}",
                                     key=f"Renderer.render(transforms[{int(key)}])")
                i = int(key)
            else:
                hits = [j for j, o in enumerate(objs) if o.name == key]
                if len(hits) != 1:
                    names = ", ".join(repr(o.name) for o in objs) or "none"
                    raise SceneError((f"no object named {key!r}" if not hits else
                                      f"{len(hits)} objects are named {key!r}; use an index")
                                     + f" (objects: {names})",
                                     key=f"Renderer.render(transforms[{key!r}])")
                i = hits[0]
            want[i], _ = parse_transform(m, "Renderer.render", f"transforms[{key!r}]")
            named[i] = key
        if not want and self._geo is self.prepared:
            return
        if self._geo is self.prepared:
            self._geo = movable_copy(self.prepared)
            self._placed_models = [o.model for o in objs]
            self._attr.pop("attrs", None)
        for i, o in enumerate(objs):
            m = want.get(i, o.model)
            if not np.array_equal(m, self._placed_models[i]):
                with np.errstate(over="ignore", invalid="ignore"):
                    place_object(self._geo, i, m)
                r = self._geo.objects[i]
                if not np.isfinite(self._geo.positions[r.v0:r.v1]).all():
                    place_object(self._geo, i, self._placed_models[i])     # where it was
                    raise SceneError(
                        f"this matrix places object {i} ({o.name!r}) beyond float32's range "
                        f"(world |coordinate| <= {F32_MAX:.4g}, what the renderer computes "
                        "in)", key=f"Renderer.render(transforms[{named.get(i, i)!r}])")
                self._placed_models[i] = np.array(m, dtype=np.float64)
                self.geometry_version += 1

    def _render(self, camera, threads, keep_vis, encode8, profile, reuse, linear=True):
        r = self.scene.render
        reset_used()
        stats, timings = {}, {}
        t_start = clock()
        cam = camera or self.scene.camera
        view, proj, eye = self.matrices(camera)
        mvp = self._mvp(view, proj)
        clip = self._clip_buffer()
        fb = self._frame_buffers(r.width, r.height, r.samples, reuse)
        lit = self._lights(threads, stats, timings, mvp)    # shadow maps first: they share the
        packed = self._packed()                             # front end's work arrays
        alpha_px = self._alpha_buffer(stats) if self.effects.blend or self.effects.mask else None
        out = pipeline.run_frame(self._geo, pipeline.FrameInputs(
            r, cam, mvp, eye, clip, fb, lit, self._attrs(), packed.materials(eye, cam, lit),
            packed.mat_i, self._face_cull(r.cull), threads, keep_vis, encode8, linear, profile,
            self.aovs, alpha_px, stats, timings))
        timings["frame"] = clock() - t_start
        self._frame_stats(stats, timings, threads)
        self._warn_empty(stats, camera, cam)
        return Frame(color=out.color, aovs=out.aovs, stats=stats, visibility=out.visibility,
                     camera=cam, image8=out.image8, transfer=(r.color_space, float(r.exposure)))

    def _clip_buffer(self):
        """The (V, 4) float32 clip coordinates' buffer for the placed vertices (kept)."""
        n = self._geo.positions.shape[0]
        if self._clip is None or self._clip.shape[0] != n:
            self._clip = np.empty((n, 4), F32)
        return self._clip

    def _frame_stats(self, stats, timings, threads):
        """The frame's bookkeeping besides the stages' counters: kernels, effects, stages run."""
        used = used_variants()
        new = new_variants()
        comp, load = jit_times(new)
        # stage timers run on jit.clock(): first-use compile / cache-load time is reported apart
        stats.update(self.prepared.stats)
        stats["jit_compile_s"] = comp
        stats["jit_cache_load_s"] = load
        # variants first needed by this frame: compiled here, loaded from the cache, or (with
        # the cold-start helper process) the time spent waiting for it as "precompile.helper"
        stats["jit_variants"] = jit_records(new)
        stats["kernels"] = [f"{n}{sig}" for n, sig in used]
        if self._effects_dict is None:          # static per renderer; a fresh copy per frame
            self._effects_dict = pickle.dumps(self.effects.as_dict(), pickle.HIGHEST_PROTOCOL)
        stats["effects"] = pickle.loads(self._effects_dict)
        S = self.scene.render.samples
        stats["stages_run"] = self._stages_run(stats, timings, S)
        stats["threads"] = threads
        stats["timings"] = timings
        stats["defaults"] = list(self.defaults)
        stats["samples_per_pixel"] = S

    def _warn_empty(self, stats, camera, cam):
        """A RenderWarning (once per renderer) naming why a frame came out empty or black."""
        L = self.scene.lights
        if not self._warned and (stats["samples_covered"] == 0 or
                                 not (L.all() or np.any(L.ambient))):
            scene = self.scene if camera is None else _with_camera(self.scene, cam)
            reasons = scene_defaults.empty_frame_reasons(scene, stats)
            for msg in reasons:
                warnings.warn(msg, scene_defaults.RenderWarning, stacklevel=_caller_level())
            self._warned = bool(reasons)

    def _lights(self, threads, stats, timings, view=None):
        """The frame's light table, shadow maps and map table (rasterizer.tiles.lighting): empty for a
        scene of unshadowed point lights (the seed's Blinn-Phong kernel runs), the maps rendered
        only when a light changed since the last frame (rasterizer.frame.shadows, imported only for
        a scene with a shadowed light)."""
        lights = self.scene.lights
        pbr = any(m.shader == "pbr" for m in self.effects.materials)
        if not self.effects.lights or not needs_table(lights, pbr):
            return NO_LIGHTS
        if not lights.shadowed():
            key = light_key(lights)
            t = self._attr.get("light_table")
            if t is None or t[0] != key:
                t = self._attr["light_table"] = (
                    key, NO_LIGHTS._replace(lights=light_table(lights, [-1] * len(key))))
            return t[1]
        sm = self._attr.get("shadows")
        if sm is None:
            from rasterizer.frame.shadows import ShadowMaps
            sm = self._attr["shadows"] = ShadowMaps(self.prepared)
        alpha = None
        if self.effects.mask or self.effects.blend:
            alpha = self._shadow_alpha()
        return sm.update(lights, self.scene.render.tile_size, threads, stats, timings,
                         geometry=self._geo, version=self.geometry_version, alpha=alpha,
                         view=view)

    def _shadow_alpha(self):
        """What the shadow maps need of mask and blend materials (ShadowMaps.update's alpha):
        per triangle 0 (opaque caster), 1 (masked caster, alpha-tested) or 2 (blend without
        cast_shadows: casts nothing), the attributes, the material tables, the mask stages."""
        from rasterizer.core.limits import ALPHA_BLEND, ALPHA_MASK, MI_ALPHA_MODE
        from rasterizer.tiles.loop import oit_stages
        packed = self._packed()
        cls = np.zeros(packed.mat_i.shape[0], np.int64)
        for plan in self._geo.plans:
            mode = packed.mat_i[plan.index, MI_ALPHA_MODE]
            if mode == ALPHA_MASK:
                cls[plan.index] = 1
            elif mode == ALPHA_BLEND and not plan.material.cast_shadows:
                cls[plan.index] = 2
        tri_class = np.ascontiguousarray(cls[self._geo.tri_mat])
        mats = packed.materials(np.zeros(3), self.scene.camera, NO_LIGHTS)
        attrs = self._attrs()._replace(affine_w=np.zeros(0, F32), affine=False)
        mask_rows = packed.mat_i[packed.mat_i[:, MI_ALPHA_MODE] == ALPHA_MASK]
        slots = sorted(oit_stages(mask_rows, packed.tex_i, True))
        return tri_class, attrs, mats, slots

    @property
    def shadow_maps(self):
        """The renderer's ShadowMaps (rasterizer.frame.shadows) after a frame that used them, or None."""
        return self._attr.get("shadows")

    def _mvp(self, view, proj):
        """proj @ view, once per camera: a matrix product per frame wakes NumPy's BLAS threads,
        which then spin on the cores the tile loop is using."""
        mv = self._attr.get("mvp")
        if mv is None or mv[0] is not view or mv[1] is not proj:
            mv = self._attr["mvp"] = (view, proj, np.ascontiguousarray(proj @ view, np.float64))
        return mv[2]

    @staticmethod
    def _stages_run(stats, timings, S):
        """The stages that did work this frame (the tile loop's from its counters)."""
        out = ["shadow_maps"] if stats.get("shadow_maps_rendered") else []
        out += ["vertex", "clip_setup"] + (["clip"] if stats.get("clip_pass_ran") else [])
        out += ["bin", "raster"]
        if stats["samples_shaded"]:
            out.append("interpolate+shade")
        for key, name in (("samples_textured", "texture"), ("samples_normal_mapped", "normal_map"),
                          ("samples_bumped", "bump"), ("samples_lit", "lighting")):
            if stats[key]:
                out.append(name)
        if stats.get("alpha_mask"):
            out.append("alpha_mask")
        if stats.get("transparent_fragments"):
            out.append("transparency")
        if S > 1:
            out.append("resolve")
        if "aov" in timings:
            out.append("aov")
        return out

    def _frame_buffers(self, W, H, S, reuse=True):
        """This renderer's output buffers (rasterizer.frame.framebuffers: taken over from an earlier
        renderer of the same size when nothing uses them any more). Without reuse, buffers an
        earlier frame's arrays still reference are left to that frame."""
        fb = self._attr.get("buffers")
        # a frame rendered without reuse is never overwritten, not even by a later reuse=True
        # frame: buffers last handed to such a frame are left to it while it is referenced
        if fb is None or fb.key != (W, H, S) or ((not reuse or fb.kept) and
                                                 framebuffers.held_outside(fb)):
            fb = self._attr["buffers"] = framebuffers.acquire(W, H, S)
        fb.kept = not reuse
        return fb

    # ------------------------------------------------------------------ prepared data adapter
    def _attrs(self):
        """The tile loop's attributes (absent attributes as empty arrays: never read; affine
        interpolation's w comes from the frame's clip coordinates, pipeline.run_frame)."""
        a = self._attr.get("attrs")
        if a is None:
            a = self._attr["attrs"] = attributes(self._geo,
                                                 self.scene.render.interpolation == "affine")
        return a

    def _packed(self):
        p = self._attr.get("packed")
        if p is None:
            p = self._attr["packed"] = FrameMaterials(self.prepared, self.scene.render.precision)
        return p

    def _alpha_buffer(self, stats):
        """The per-pixel alpha buffer of a scene with a mask or blend material (kept; the
        transparency pass writes it, rasterizer.frame.transparency), after the checks of what
        those materials cannot be rendered with."""
        r = self.scene.render
        if r.coverage == "float":
            raise SceneError("render.coverage float has no tie rule, which alpha_mode mask and "
                             "blend need; use fixed8 or fixed4", key="render.coverage")
        if r.precision == "float64" and self.effects.blend:
            raise SceneError("the float64 reference shader does not composite alpha_mode blend "
                             "materials; use float32", key="render.precision")
        alpha_px = self._attr.get("alpha_px")
        if alpha_px is None or alpha_px.shape != (r.height, r.width):
            alpha_px = self._attr["alpha_px"] = np.empty((r.height, r.width), F32)
        stats["alpha_mask"] = self.effects.mask
        return alpha_px


def _caller_level() -> int:
    """warnings.warn's stacklevel of the first frame outside this package (the user's call)."""
    import sys
    here = os.path.dirname(os.path.abspath(__file__))
    f, level = sys._getframe(1), 1
    while f is not None and os.path.abspath(f.f_code.co_filename).startswith(here + os.sep):
        f, level = f.f_back, level + 1
    return level


def _with_camera(scene, camera):
    import copy
    out = copy.copy(scene)
    object.__setattr__(out, "camera", camera)
    return out


def render(scene, aovs=(), threads=None, camera=None, visibility=False, encode8=False,
           linear=True) -> Frame:
    """Render one frame of a scene: a Scene (rasterizer.load_scene, or built in Python) or the
    path of a scene file (see Renderer.render). A frame that comes out empty or black for a
    reason the renderer can name (no light, every object behind the camera or culled, the
    camera inside an object) gives a RenderWarning."""
    return Renderer(scene, aovs).render(camera=camera, threads=threads, visibility=visibility,
                                        encode8=encode8, linear=linear)


def _short(v) -> str:
    text = " ".join(repr(v).split())
    return text if len(text) <= 60 else text[:57] + "..."
