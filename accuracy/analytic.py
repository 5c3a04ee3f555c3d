"""Analytic references: coverage area of random polygons, double hits on a shared edge, a grazing
checkerboard against its integral, uv interpolation against ray/plane intersection, and the
silhouette of a displaced sphere against its analytic radius."""
from __future__ import annotations

import math

import numpy as np

from .knobs import COVERAGES, FILTERS, SAMPLES, TESS_LEVELS

def _ortho_clip(xy_win, width, height) -> np.ndarray:
    """Window (N,2) -> clip (N,4) float32 with w = 1, z = 0 (orthographic)."""
    xy = np.asarray(xy_win, np.float64)
    c = np.zeros((len(xy), 4))
    c[:, 0] = 2.0 * xy[:, 0] / width - 1.0
    c[:, 1] = 1.0 - 2.0 * xy[:, 1] / height
    c[:, 3] = 1.0
    return c.astype(np.float32)

def _win_of_clip(clip, width, height) -> np.ndarray:
    c = clip.astype(np.float64)
    return np.stack([(c[:, 0] / c[:, 3] * 0.5 + 0.5) * width,
                     (0.5 - c[:, 1] / c[:, 3] * 0.5) * height], axis=1)

def _sample_points(width, height, spp):
    from rasterizer.core.sample_patterns import sample_offsets
    offs = sample_offsets(spp)
    j, i = np.mgrid[0:height, 0:width]
    sx = (i[..., None] * 256 + offs[None, None, :, 0]) / 256.0
    sy = (j[..., None] * 256 + offs[None, None, :, 1]) / 256.0
    return sx, sy                                       # (H, W, S) each

def _hits(clip, faces, width, height, spp, coverage) -> tuple[np.ndarray, np.ndarray]:
    """(union covered (H,W,S) bool, hit count per sample (H,W,S)) rasterizing each triangle alone."""
    from rasterizer.frame.pipeline import visibility
    count = np.zeros((height, width, spp), np.int32)
    for f in faces:
        v = visibility(clip[f], np.array([[0, 1, 2]], np.int32), width, height, spp,
                       projection="orthographic", coverage=coverage)
        count += v.tri_id > 0
    return count > 0, count

def _snap(xy, coverage):
    if coverage == "fixed8":
        return np.rint(xy * 256.0) / 256.0
    if coverage == "fixed4":
        return np.rint(xy * 16.0) / 16.0
    return xy.astype(np.float32).astype(np.float64)

def _inside_polygon(px, py, poly, margin=1e-4):
    """Strictly inside (by `margin` px from the boundary) a simple polygon (N,2); crossing rule."""
    inside = np.zeros(px.shape, bool)
    dmin = np.full(px.shape, np.inf)
    n = len(poly)
    for k in range(n):
        ax, ay = poly[k]
        bx, by = poly[(k + 1) % n]
        cond = (ay > py) != (by > py)
        with np.errstate(divide="ignore", invalid="ignore"):
            xint = ax + (py - ay) * (bx - ax) / (by - ay)
        inside ^= cond & (px < xint)
        ex, ey = bx - ax, by - ay
        t = np.clip(((px - ax) * ex + (py - ay) * ey) / max(ex * ex + ey * ey, 1e-300), 0, 1)
        dmin = np.minimum(dmin, np.hypot(px - (ax + t * ex), py - (ay + t * ey)))
    return inside & (dmin > margin)

def random_star_polygon(rng, size, n_min=5, n_max=12):
    """A random star-shaped polygon (N,2) around a centre (2,), window coordinates, CCW on screen
    with y up."""
    n = int(rng.integers(n_min, n_max + 1))
    c = size / 2.0 + rng.uniform(-0.1, 0.1, 2) * size
    # jittered angles: every gap < 1.8 * 2pi/n < pi, so the fan from the centre triangulates it
    ang = np.linspace(0, 2 * np.pi, n, endpoint=False) + rng.uniform(0, 0.8, n) * 2 * np.pi / n
    rad = rng.uniform(0.18, 0.42, n) * size
    pts = c + np.stack([np.cos(ang) * rad, -np.sin(ang) * rad], axis=1)
    return pts, c

def _shoelace(p) -> float:
    x, y = p[:, 0], p[:, 1]
    return 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))

def coverage_area_study(n_polygons=12, size=48, spps=SAMPLES, modes=COVERAGES, seed=1) -> dict:
    """(a) Covered-sample area of random polygons vs the exact (shoelace) area.

    Each polygon is fan-triangulated from an interior centre, put in clip space orthographically
    (w = 1) and rasterized per triangle with rasterizer.frame.pipeline.visibility. Area estimate = number
    of covered samples / spp (px²). Also counts double hits (samples covered by two triangles) and
    holes (samples strictly inside the mode's snapped polygon covered by none).
    """
    rng = np.random.default_rng(seed)
    polys = [random_star_polygon(rng, size) for _ in range(n_polygons)]
    out = {"polygons": n_polygons, "size": size, "spp": list(spps), "seed": seed, "modes": {}}
    for mode in modes:
        m = {"mean_abs_error_px": [], "mean_rel_error": [], "double_hits": [], "holes": [],
             "abs_error_px": []}
        for spp in spps:
            sx, sy = _sample_points(size, size, spp)
            errs, rel, dbl, holes = [], [], 0, 0
            for pts, c in polys:
                verts = np.vstack([c[None], pts])
                clip = _ortho_clip(verts, size, size)
                win = _win_of_clip(clip, size, size)
                n = len(pts)
                faces = np.array([[0, 1 + k, 1 + (k + 1) % n] for k in range(n)], np.int32)
                union, count = _hits(clip, faces, size, size, spp, mode)
                exact = _shoelace(win[1:])
                est = float(union.sum()) / spp
                errs.append(abs(est - exact))
                rel.append(abs(est - exact) / exact)
                dbl += int((count > 1).sum())
                inner = _inside_polygon(sx, sy, _snap(win[1:], mode))
                holes += int((inner & (count == 0)).sum())
            m["abs_error_px"].append(errs)
            m["mean_abs_error_px"].append(float(np.mean(errs)))
            m["mean_rel_error"].append(float(np.mean(rel)))
            m["double_hits"].append(dbl)
            m["holes"].append(holes)
        out["modes"][mode] = m
    return out

def shared_edge_double_hits(size=16, spp=1, modes=COVERAGES) -> dict:
    """A size×size square split along its diagonal, which passes exactly through the centre of
    every diagonal pixel: the top-left rule gives each of those samples to exactly one triangle;
    float edge functions without a tie rule give them to both (E = 0 on both sides)."""
    verts = np.array([[0, 0], [size, 0], [size, size], [0, size]], np.float64)
    clip = _ortho_clip(verts, size, size)
    faces = np.array([[0, 1, 2], [0, 2, 3]], np.int32)
    sx, sy = _sample_points(size, size, spp)
    on_edge = int(np.count_nonzero(sx == sy))
    out = {}
    for mode in modes:
        union, count = _hits(clip, faces, size, size, spp, mode)
        out[mode] = {"double_hits": int((count > 1).sum()), "holes": int((count == 0).sum()),
                     "samples_on_edge": on_edge, "covered": int(union.sum())}
    return out

def _checker_scene(filt, spp, width, height, size, scale):
    return {
        "render": {"width": width, "height": height, "samples": spp, "color_space": "linear",
                   "background": [0.45, 0.6, 0.85]},
        "camera": {"eye": [0, 0.6, 6], "target": [0, 0, -10], "fov": 50, "near": 0.1, "far": 200},
        "textures": {"checks": {"type": "checker", "size": size, "scale": scale,
                                "colors": [[0.9, 0.9, 0.9], [0.05, 0.05, 0.05]],
                                "filter": filt, "wrap": "repeat"}},
        "objects": [{"primitive": {"type": "plane", "size": 200},
                     "material": {"shader": "color", "color": "checks"}}],
    }

def _camera_rays(cam, width, height, sx, sy):
    """World ray directions (…,3) through window points (sx, sy) of a perspective camera."""
    from rasterizer.core.transforms import look_at
    view = look_at(cam.eye, cam.target, cam.up)
    t = math.tan(math.radians(cam.fov) / 2.0)
    nx = 2.0 * sx / width - 1.0
    ny = 1.0 - 2.0 * sy / height
    d = np.stack([nx * t * (width / height), ny * t, -np.ones_like(nx)], axis=-1)
    return d @ view[:3, :3]                      # view rotation is orthonormal: inverse = T

def checker_filter_study(width=96, height=64, filters=FILTERS, spps=(1, 16, 64), supersample=16,
                         tex_size=1024, scale=64) -> dict:
    """(b) A checkerboard plane at a grazing angle vs its analytic pixel integral.

    The texture is a `scale`×`scale` checker on `tex_size`² texels (integer texels per check, so
    its texels are exactly the analytic checker). Reference: `supersample`² rays per pixel
    intersected with the plane y = 0 analytically (float64), the exact checker colour at each
    hit, box-averaged. Reported: RMSE of each filter at each spp vs that integral, and the
    render's time (ms, its timings["frame"]; after a warm-up render, so no compile time).
    """
    from rasterizer.frame.renderer import render
    from rasterizer.scene import load_scene
    sc = load_scene(_checker_scene("bilinear", 1, width, height, tex_size, scale))
    cam = sc.camera
    c0, c1 = np.array([0.9, 0.9, 0.9]), np.array([0.05, 0.05, 0.05])
    kd = np.asarray(sc.objects[0].material.color, np.float64)
    bg = np.asarray(sc.render.background, np.float64)
    n = supersample
    k = (np.arange(n) + 0.5) / n
    acc = np.zeros((height, width, 3))
    eye = np.asarray(cam.eye, np.float64)
    kx, ky = np.meshgrid(k, k)
    for j in range(height):
        sx = np.arange(width)[:, None, None] + kx[None]
        sy = j + np.broadcast_to(ky[None], sx.shape)
        d = _camera_rays(cam, width, height, sx, sy)       # view-space z of d is -1: t = depth
        with np.errstate(divide="ignore", invalid="ignore"):
            t = -eye[1] / d[..., 1]
        p = eye + t[..., None] * d
        hit = (t >= cam.near) & (t <= cam.far) & (np.abs(p[..., 0]) <= 100) & \
              (np.abs(p[..., 2]) <= 100)
        u = p[..., 0] / 200.0 + 0.5
        v = 0.5 - p[..., 2] / 200.0
        odd = (np.floor(u * scale) + np.floor(v * scale)) % 2 == 1
        col = np.where(odd[..., None], c1, c0) * kd
        col = np.where(hit[..., None], col, bg)
        acc[j] = col.mean(axis=(1, 2))
    out = {"width": width, "height": height, "supersample": n, "texture": tex_size,
           "checks": scale, "spp": list(spps), "rmse": {}, "ms": {}}
    for f in filters:
        errs, ms = [], []
        for s in spps:
            scene = load_scene(_checker_scene(f, s, width, height, tex_size, scale))
            render(scene)                                  # warm: kernels and mip chain
            fr = render(scene)
            img = fr.color
            errs.append(float(np.sqrt(np.mean((img.astype(np.float64) - acc) ** 2))))
            ms.append(1e3 * float(fr.stats["timings"]["frame"]))
        out["rmse"][f] = errs
        out["ms"][f] = ms
    return out

def uv_interpolation_study(width=64, height=64, tilt_deg=70.0, texels=1024) -> dict:
    """(c) Interpolated UV at the pixel centres of a tilted quad vs the exact perspective mapping
    (ray/plane intersection, then the quad's affine world→uv map), for perspective-correct and
    affine (screen-space) interpolation, using the renderer's own interpolate kernel."""
    from rasterizer.tiles import interpolate
    from rasterizer.core.transforms import look_at, perspective
    from rasterizer.core.jit import call
    from rasterizer.frame.pipeline import visibility
    from rasterizer.scene import Camera
    a = math.radians(tilt_deg)
    # a 2x2 square rotated about X (top edge tilted away), centred 3 units in front of the camera
    ex = np.array([2.0, 0.0, 0.0])
    ey = np.array([0.0, 2.0 * math.cos(a), -2.0 * math.sin(a)])
    c = np.array([0.0, 0.0, -3.0])
    P = np.array([c - ex / 2 - ey / 2, c + ex / 2 - ey / 2, c + ex / 2 + ey / 2,
                  c - ex / 2 + ey / 2])
    uv = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], np.float32)
    faces = np.array([[0, 1, 2], [0, 2, 3]], np.int32)
    cam = Camera(eye=np.zeros(3), target=np.array([0.0, 0.0, -1.0]), fov=60.0, near=0.1, far=50)
    mvp = perspective(cam.fov, width / height, cam.near, cam.far) @ look_at(cam.eye, cam.target,
                                                                           cam.up)
    from rasterizer.core.transforms import to_clip
    clip = to_clip(mvp, P)
    vis = visibility(clip, faces, width, height, 1)
    tri = np.ascontiguousarray(vis.tri_id.reshape(-1))
    idx = np.flatnonzero(tri > 0).astype(np.int64)
    j, i = np.divmod(idx, width)
    sx, sy = i + 0.5, j + 0.5
    d = _camera_rays(cam, width, height, sx, sy)
    nrm = np.cross(ex, ey)
    t = ((P[0] - cam.eye) @ nrm) / (d @ nrm)
    X = cam.eye + t[:, None] * d
    exact = np.stack([(X - P[0]) @ ex / (ex @ ex), (X - P[0]) @ ey / (ey @ ey)], axis=1)
    out = {"samples": int(idx.size), "texels": texels, "tilt_deg": tilt_deg}
    b0 = np.ascontiguousarray(vis.b0.reshape(-1))
    b1 = np.ascontiguousarray(vis.b1.reshape(-1))
    d3 = np.zeros((3, 0), np.float32)
    d2 = np.zeros((2, 0), np.float32)
    d4 = np.zeros((4, 0), np.float32)
    for mode in ("perspective", "affine"):
        res = np.zeros((2, idx.size), np.float32)
        aw = np.ascontiguousarray(clip[:, 3]) if mode == "affine" else None
        call("interpolate.interpolate", interpolate.interpolate,
             interpolate.VisSamples(idx, tri, b0, b1), faces, aw, None, None, None, uv, None,
             None, None, interpolate.AttrRows(d3, d3, res, d3, d4, d2))
        err = np.hypot(*(res.astype(np.float64) - exact.T))
        out[mode] = {"rms": float(np.sqrt(np.mean(err ** 2))), "max": float(err.max()),
                     "rms_texels": float(np.sqrt(np.mean(err ** 2))) * texels,
                     "max_texels": float(err.max()) * texels}
    return out

def displaced_sphere_study(levels=TESS_LEVELS, size=128, spp=16, radius=1.0, height=0.25,
                           segments=16, rings=8, distance=6.0, fov=30.0) -> dict:
    """(d) A uv_sphere displaced by a constant height (a constant height texture, geometry mode):
    silhouette radius in pixels, sqrt(covered area / pi) from a `spp`-sample coverage render,
    vs the analytic projected radius f·R/sqrt(d² − R²) of the sphere of radius R = radius + height.

    Uniform midpoint subdivision is flat, so the new vertices lie on the base mesh's facets and
    are pushed out by `height` along the facet normal: the result converges to the offset of the
    base *polyhedron*, not to the round sphere (subdivision refines the height field sampling,
    not the base geometry).
    """
    from rasterizer.frame.renderer import Renderer
    from rasterizer.scene import load_scene
    R = radius + height
    f = (size / 2.0) / math.tan(math.radians(fov) / 2.0)
    analytic = f * R / math.sqrt(distance ** 2 - R ** 2)
    out = {"radius": radius, "height": height, "segments": segments, "rings": rings,
           "size": size, "spp": spp, "analytic_radius_px": analytic, "levels": []}
    for L in levels:
        sc = load_scene({
            "render": {"width": size, "height": size, "samples": spp, "color_space": "linear"},
            "camera": {"eye": [0, 0, distance], "target": [0, 0, 0], "fov": fov},
            "textures": {"flat": {"type": "checker", "size": 4, "scale": 1,
                                  "colors": [[1, 1, 1], [1, 1, 1]]}},
            "objects": [{"primitive": {"type": "uv_sphere", "radius": radius,
                                       "segments": segments, "rings": rings},
                         "material": {"shader": "color", "color": [1, 1, 1],
                                      "displacement": {"texture": "flat", "scale": height,
                                                       "midlevel": 0.0, "mode": "geometry",
                                                       "subdivisions": int(L)}}}],
        })
        rr = Renderer(sc)
        img = rr.render().color
        area = float(img[..., 0].astype(np.float64).sum())
        rad = math.sqrt(area / math.pi)
        out["levels"].append({"level": int(L), "triangles": rr.prepared.triangle_count,
                              "radius_px": rad, "error_px": rad - analytic,
                              "rel_error": (rad - analytic) / analytic})
    return out

def analytic_studies(fast=False) -> dict:
    """All analytic references (a)-(d), and the area light against its Monte Carlo reference
    (accuracy.area, Blinn-Phong and shader pbr; its soft shadow against the ray-cast one: accuracy.area_shadow), with their
    default set-ups (fast=True: smaller ones)."""
    from .area import area_light_study, pbr_area_light_study
    from .area_shadow import area_shadow_study
    if fast:
        return {"coverage_area": coverage_area_study(n_polygons=6, size=32),
                "shared_edge": shared_edge_double_hits(),
                "checker": checker_filter_study(width=48, height=32, supersample=8),
                "uv_interpolation": uv_interpolation_study(),
                "displaced_sphere": displaced_sphere_study(levels=(0, 1, 2), size=64),
                "area_light": area_light_study(shininesses=(10.0, 100.0), n_points=32),
                "area_light_pbr": pbr_area_light_study(roughnesses=(0.25, 1.0), n_points=16),
                "area_shadow": area_shadow_study(32, 32, frames=1, fast=True)}
    return {"coverage_area": coverage_area_study(),
            "shared_edge": shared_edge_double_hits(),
            "checker": checker_filter_study(),
            "uv_interpolation": uv_interpolation_study(),
            "displaced_sphere": displaced_sphere_study(),
            "area_light": area_light_study(shininesses=(0.0, 1.0, 10.0, 100.0, 1000.0, 1e4)),
            "area_light_pbr": pbr_area_light_study(),
            "area_shadow": area_shadow_study()}
