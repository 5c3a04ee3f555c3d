"""Transparency: alpha_mode mask and blend, each hard case against an analytic or float64 answer.

Scenes are small orthographic views (camera at z = 5 looking down -Z, view height 2), so a pixel
centre (i + 0.5, j + 0.5) sits at world x = -1 + (i + 0.5) 2/W, y = 1 - (j + 0.5) 2/H, and the
expected colours follow from the composite rule C = sum a_i c_i prod_{j<i} (1 - a_j) +
prod (1 - a_i) C_behind in float64.
"""
import numpy as np
import pytest

import rasterizer as rz
from rasterizer.core.sample_patterns import sample_offsets
from rasterizer.core.limits import SUBPIXEL

W = H = 32
BG = np.array([0.1, 0.2, 0.3])


def quad(x0, y0, x1, y1, z):
    v = np.array([[x0, y0, z], [x1, y0, z], [x1, y1, z], [x0, y1, z]], np.float32)
    return rz.Mesh(v, [[0, 1, 2], [0, 2, 3]])


def scene(samples=1, w=W, h=H, **render):
    s = rz.Scene(width=w, height=h, samples=samples, color_space="linear", background=BG.tolist(),
                 **render)
    s.camera = rz.Camera(type="orthographic", eye=(0, 0, 5), height=2.0)
    return s


def glass(color, opacity, shader="color", **kw):
    return rz.Material(shader=shader, color=color, alpha_mode="blend", opacity=opacity, **kw)


def flat(color, shader="color", **kw):
    return rz.Material(shader=shader, color=color, **kw)


def over(layers, behind):
    """Front-to-back composite of [(alpha, rgb)] over `behind`, float64."""
    out = np.zeros(3)
    T = 1.0
    for a, c in layers:
        out += T * a * np.asarray(c, np.float64)
        T *= 1.0 - a
    return out + T * np.asarray(behind, np.float64)


F = np.float32


def f32(x):
    return np.float64(np.float32(x))


# ----------------------------------------------------------------------------- keys and errors

def test_material_keys_and_errors_name_the_key():
    m = rz.Material(alpha_mode="blend", opacity=0.25, alpha_cutoff=0.1)
    assert (m.alpha_mode, m.opacity, m.alpha_cutoff, m.cast_shadows) == ("blend", 0.25, 0.1, False)
    assert rz.Material().alpha_mode == "opaque" and rz.Material().opacity == 1.0
    for kw, msg in ((dict(opacity=float("nan")), "Material(opacity): expected a number >= 0 and "
                     "<= 1, got NaN"),
                    (dict(opacity=1.5), "Material(opacity): expected a number >= 0 and <= 1, got "
                     "1.5"),
                    (dict(alpha_cutoff=-0.1), "Material(alpha_cutoff): expected a number >= 0 and "
                     "<= 1, got -0.1"),
                    (dict(alpha_mode="glass"), "Material(alpha_mode): expected one of opaque, "
                     "mask, blend, got \"glass\"")):
        with pytest.raises(rz.SceneError) as e:
            rz.Material(**kw)
        assert str(e.value) == msg


def test_yaml_opacity_out_of_range_is_one_line_naming_the_key(tmp_path):
    import subprocess
    import sys
    p = tmp_path / "bad.yaml"
    p.write_text("objects:\n  - primitive: {type: plane}\n    material:\n      alpha_mode: blend\n"
                 "      opacity: .nan\n")
    out = subprocess.run([sys.executable, "-m", "cli.main", "render", str(p), "-o",
                          str(tmp_path / "x.png")], capture_output=True, text=True)
    assert out.returncode == 2
    line = out.stderr.strip().splitlines()
    assert len(line) == 1 and "bad.yaml:5: objects[0].material.opacity: expected a number >= 0 " \
        "and <= 1, got NaN" in line[0]
    assert not (tmp_path / "x.png").exists()


# ----------------------------------------------------------------------------- exact blending

def _two_layers(order, **render):
    s = scene(**render)
    objs = [(quad(-1, -1, 1, 1, -1), flat((1, 0, 0))),
            (quad(-0.5, -0.5, 0.5, 0.5, 0.5), glass((0, 1, 0), 0.25)),
            (quad(-0.75, -0.25, 0.25, 0.75, 0.0), glass((0, 0, 1), 0.5))]
    for i in order:
        s.add(objs[i][0], material=objs[i][1])
    return s


def test_layers_composite_front_to_back_in_any_submission_order():
    ref = None
    for order in ((0, 1, 2), (2, 1, 0), (1, 0, 2), (2, 0, 1)):
        img = rz.render(_two_layers(order)).color
        if ref is None:
            ref = img
        assert np.array_equal(img, ref), order
    # pixel (16, 12): x = 0.0625, y = 0.2188: inside all three
    want = over([(0.25, (0, 1, 0)), (0.5, (0, 0, 1))], (1, 0, 0))
    assert np.abs(ref[12, 16] - want).max() < 1e-7
    # (4, 4): x = -0.72, y = 0.72: only the blue pane over red
    assert np.abs(ref[4, 4] - over([(0.5, (0, 0, 1))], (1, 0, 0))).max() < 1e-7


@pytest.mark.parametrize("render", [dict(tile_size=8), dict(tile_size=16, threads=1),
                                    dict(samples=4, tile_size=8, threads=2)])
def test_bit_identical_for_tile_size_and_threads(render):
    base = {k: v for k, v in render.items() if k == "samples"}
    a = rz.render(_two_layers((0, 1, 2), **base)).color
    b = rz.render(_two_layers((2, 0, 1), **render)).color
    assert np.array_equal(a, b)


def test_coplanar_layers_tie_by_triangle_index():
    """Two coplanar panes: the earlier triangle is in front (the opaque raster's rule), so
    swapping the submission order swaps which one is in front."""
    for first, second in (((0, 1, 0), (0, 0, 1)), ((0, 0, 1), (0, 1, 0))):
        s = scene()
        s.add(quad(-1, -1, 1, 1, 0.25), material=glass(first, 0.5))
        s.add(quad(-1, -1, 1, 1, 0.25), material=glass(second, 0.75))
        img = rz.render(s).color
        want = over([(0.5, first), (0.75, second)], BG)
        assert np.abs(img - want).max() < 1e-7


def test_a_thousand_layers_in_one_pixel():
    rng = np.random.default_rng(7)
    n = 1000
    z = rng.permutation(np.linspace(-0.9, 0.9, n))
    col = rng.uniform(0, 1, (n, 3)).astype(np.float32)
    opac = np.round(rng.uniform(0.001, 0.006, 10), 4)
    # pixel (16, 16)'s centre is (0.03125, -0.03125); each layer a small triangle around it
    cx, cy = 0.03125, -0.03125
    s = scene()
    mats = [glass("vertex", float(a)) for a in opac]
    tri = np.array([[cx - 0.02, cy - 0.02], [cx + 0.02, cy - 0.02], [cx, cy + 0.02]])
    for m in range(10):
        idx = np.arange(m, n, 10)
        v = np.concatenate([np.c_[tri, np.full(3, z[i])] for i in idx]).astype(np.float32)
        f = np.arange(3 * len(idx)).reshape(-1, 3)
        c = np.repeat(col[idx], 3, axis=0)
        s.add(rz.Mesh(v, f, colors=c), material=mats[m])
    fr = rz.render(s, aovs=("alpha",))
    layers = sorted(((z[i], f32(opac[i % 10]), col[i].astype(np.float64)) for i in range(n)),
                    key=lambda t: -t[0])
    want = over([(a, c) for _, a, c in layers], BG)
    assert fr.stats["transparent_fragments"] == n
    assert np.abs(fr.color[16, 16] - want).max() < 2e-6
    T = np.prod([1 - a for _, a, _ in layers])
    assert abs(fr.aovs["alpha"][16, 16] - (1 - T)) < 1e-6
    assert np.array_equal(fr.color[0, 0], BG.astype(np.float32))


def test_intersecting_transparent_and_opaque_surfaces():
    """A tilted pane (z = x) crosses an opaque wall (z = 0, left half) and another pane (z = -x):
    per sample the depth order changes at x = 0, against a float64 depth per pixel centre."""
    s = scene()
    s.add(quad(-1, -1, 0, 1, 0.0), material=flat((1, 1, 0)))          # opaque, x < 0 only
    v = np.array([[-1, -1, -1], [1, -1, 1], [1, 1, 1], [-1, 1, -1]], np.float32)   # z = x
    s.add(rz.Mesh(v, [[0, 1, 2], [0, 2, 3]]), material=glass((1, 0, 0), 0.5))
    v2 = v.copy()
    v2[:, 2] *= -1                                                      # z = -x
    s.add(rz.Mesh(v2, [[0, 1, 2], [0, 2, 3]]), material=glass((0, 0, 1), 0.25))
    img = rz.render(s).color
    for j in range(H):
        for i in range(W):
            x = -1 + (i + 0.5) * 2 / W
            red, blue = (x, 0.5, (1, 0, 0)), (-x, 0.25, (0, 0, 1))
            behind = (1, 1, 0) if x < 0 else BG
            layers = [(a, c) for z, a, c in sorted((red, blue), key=lambda t: -t[0])
                      if x >= 0 or z > 0]
            assert np.abs(img[j, i] - over(layers, behind)).max() < 1e-6, (i, j)


def test_opacity_zero_and_one():
    def build(mat):
        s = scene()
        s.add(quad(-1, -1, 1, 1, -1), material=flat((1, 0, 0)))
        s.add(quad(-0.5, -0.5, 0.5, 0.5, 0.5), material=mat)
        return rz.render(s, aovs=("depth", "triangle_id")).color
    behind = scene()
    behind.add(quad(-1, -1, 1, 1, -1), material=flat((1, 0, 0)))
    lit = dict(shader="blinn_phong", ks=0.5)
    assert np.array_equal(build(glass((0, 1, 0), 0.0)), rz.render(behind).color)
    assert np.array_equal(build(glass((0, 1, 0), 1.0)), build(flat((0, 1, 0))))


def test_blinn_phong_and_every_light_apply_to_transparent_surfaces():
    """Over a black background, a pane of opacity a shows a times the same surface drawn opaque
    (to float32 rounding), lit by point, directional and spot lights (specular included)."""
    def build(mat):
        s = rz.Scene(width=W, height=H, color_space="linear")
        s.camera = rz.Camera(eye=(0.5, 0.3, 4))
        s.lights = rz.Lights(ambient=0.1, points=[rz.PointLight(position=(1, 1, 3), intensity=8)],
                             directional=[rz.DirectionalLight(direction=(-1, -1, -1),
                                                              irradiance=0.5)],
                             spots=[rz.SpotLight(position=(0, 0, 3), direction=(0, 0, -1),
                                                 intensity=5)])
        s.add(quad(-1, -1, 1, 1, 0), material=mat)
        return rz.render(s).color.astype(np.float64)
    kw = dict(shader="blinn_phong", color=(0.8, 0.4, 0.2), ks=0.5, shininess=20)
    opaque = build(rz.Material(**kw))
    pane = build(rz.Material(alpha_mode="blend", opacity=0.375, **kw))
    assert opaque.max() > 0.5 and (opaque[..., 0] > 0).mean() > 0.3
    assert np.abs(pane - f32(0.375) * opaque).max() <= 1e-7 * opaque.max()


# ----------------------------------------------------------------------------- textures and masks

def test_rgba_texture_alpha_zero_texels_add_no_colour_under_bilinear():
    """A 2x1 RGBA texture: red (alpha 1) | green (alpha 0). Bilinear at u blends premultiplied:
    the pane adds (1 - t) red and alpha (1 - t) with t = clamp(2u - 0.5, 0, 1) - never green."""
    img = np.array([[[1, 0, 0, 1], [0, 1, 0, 0]]], np.float32)
    tex = rz.Texture(img, filter="bilinear", wrap="clamp")
    v = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], np.float32)
    uv = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], np.float32)
    s = scene()
    s.add(rz.Mesh(v, [[0, 1, 2], [0, 2, 3]], uvs=uv),
          material=rz.Material(shader="color", color=tex, alpha_mode="blend", opacity=0.5))
    fr = rz.render(s, aovs=("alpha",))
    for i in range(W):
        u = (i + 0.5) / W
        t = min(max(2 * u - 0.5, 0.0), 1.0)
        a = 0.5 * (1 - t)
        want = np.array([a, 0, 0]) + (1 - a) * BG
        assert np.abs(fr.color[10, i] - want).max() < 2e-6, i
        assert abs(fr.aovs["alpha"][10, i] - a) < 2e-6


def _step_alpha(n=256):
    """An RGBA texture, white, alpha 1 for u < 0.5 and 0 beyond (every mip level then has alpha
    exactly 0.5 at u = 0.5, above it left and below it right)."""
    img = np.ones((n, n, 4), np.float32)
    img[:, n // 2:, 3] = 0.0
    return img


def _mask_scene(samples, filt, tilt, shading="sample"):
    s = rz.Scene(width=W, height=H, samples=samples, color_space="linear", shading=shading)
    s.camera = rz.Camera(type="orthographic", eye=(0, 0, 10), height=2.0)   # z spans ±tan(tilt)
    c, sn = np.cos(np.radians(tilt)), np.sin(np.radians(tilt))
    # a plane through the origin tilted about the y axis: x_world = c * xp, z = -sn * xp
    xp = 1.0 / c
    v = np.array([[-xp * c, -1, xp * sn], [xp * c, -1, -xp * sn], [xp * c, 1, -xp * sn],
                  [-xp * c, 1, xp * sn]], np.float32)
    uv = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], np.float32)
    tex = rz.Texture(_step_alpha(), filter=filt, wrap="clamp")
    v[:, 0] += SHIFT                # the step 0.4 px into a pixel column
    s.add(rz.Mesh(v, [[0, 1, 2], [0, 2, 3]], uvs=uv),
          material=rz.Material(shader="color", color=tex, alpha_mode="mask", alpha_cutoff=0.5))
    return s


SHIFT = 0.4 * 2 / W


@pytest.mark.parametrize("samples,filt,tilt", [(1, "trilinear", 80.0), (4, "trilinear", 80.0),
                                               (16, "bilinear", 0.0)])
def test_mask_covers_exactly_the_samples_under_the_step(samples, filt, tilt):
    """Coverage of a masked plane = the samples with u < 0.5: under trilinear filtering at a
    grazing angle (80°, several mip levels) and with MSAA, where the cut-out edge is
    anti-aliased (pixels straddling u = 0.5 partly covered)."""
    fr = rz.render(_mask_scene(samples, filt, tilt), visibility=True)
    cov = fr.visibility.tri_id > 0
    offs = sample_offsets(samples) / SUBPIXEL
    xs = -1 + (np.arange(W)[:, None] + offs[None, :, 0]) * 2 / W      # world x per sample
    u = (xs - SHIFT) / 2 + 0.5    # the plane spans 2 in x in view whatever its tilt
    want = (u >= 0) & (u < 0.5)
    clear = (np.abs(u - 0.5) > 1e-3) & (np.abs(u) > 1e-3)
    assert np.array_equal(cov[:, clear], np.broadcast_to(want, cov.shape)[:, clear])
    if samples > 1:
        part = fr.color[:, :, 0].mean(axis=0)
        assert ((part > 0) & (part < 1)).any()      # the edge pixel column is anti-aliased


def test_mask_under_trilinear_at_a_grazing_angle_against_float64_rays():
    """A masked floor seen at a grazing angle (perspective, the far end ~80° from the normal):
    the step's mip levels all cross alpha 0.5 at u = 0.5, so a sample is covered exactly when
    its ray meets the floor at x < 0 - checked against float64 ray-plane intersections."""
    from rasterizer.core.transforms import camera_matrices
    S = 4
    s = rz.Scene(width=W, height=H, samples=S, color_space="linear")
    s.camera = rz.Camera(eye=(0.013, 0.0, 1.0), target=(0.013, -0.35, -2.0), fov=60)
    v = np.array([[-1, -0.5, 0.5], [1, -0.5, 0.5], [1, -0.5, -3], [-1, -0.5, -3]], np.float32)
    uv = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], np.float32)
    tex = rz.Texture(_step_alpha(), filter="trilinear", wrap="clamp")
    s.add(rz.Mesh(v, [[0, 1, 2], [0, 2, 3]], uvs=uv),
          material=rz.Material(shader="color", color=tex, alpha_mode="mask"))
    fr = rz.render(s, visibility=True)
    cov = fr.visibility.tri_id > 0
    view, proj, eye = camera_matrices(s.camera, W, H)
    inv = np.linalg.inv(proj @ view)
    offs = sample_offsets(S) / SUBPIXEL
    sx = np.arange(W)[None, :, None] + offs[None, None, :, 0]
    sy = np.arange(H)[:, None, None] + offs[None, None, :, 1]
    ndc = np.stack(np.broadcast_arrays(2 * sx / W - 1, 1 - 2 * sy / H, np.ones_like(sx),
                                       np.ones_like(sx)), -1)
    far = ndc @ inv.T
    d = far[..., :3] / far[..., 3:] - eye
    t = (-0.5 - eye[1]) / d[..., 1]
    hit = eye + t[..., None] * d
    on = (t > 0) & (np.abs(hit[..., 0]) < 1) & (hit[..., 2] > -3) & (hit[..., 2] < 0.5)
    want = on & (hit[..., 0] < 0)
    clear = (np.abs(hit[..., 0]) > 1e-3) & (np.abs(np.abs(hit[..., 0]) - 1) > 1e-3) & \
        (np.abs(hit[..., 2] + 3) > 1e-2)
    assert want[clear].sum() > 100 and (on & ~want)[clear].sum() > 100
    assert np.array_equal(cov[clear], want[clear])
    assert fr.stats["effects"]["mipmaps"]


def test_msaa_and_per_pixel_shading_blend_coverage():
    """A pane whose edge x = 0.3 px into pixel column 20 (4 and 16 spp, per-sample and per-pixel
    shading): each pixel of that column is (k (a c + (1 - a) bg) + (S - k) bg) / S for its k
    covered samples, its alpha AOV k a / S."""
    x_edge = -1 + 20.3 * 2 / W
    for S in (4, 16):
        offs = sample_offsets(S) / SUBPIXEL
        k = int(((20 + offs[:, 0]) * 2 / W - 1 < x_edge).sum())
        assert 0 < k < S
        for rate in ("sample", "pixel"):
            s = scene(samples=S, shading=rate)
            s.add(quad(-1, -1, x_edge, 1, 0.0), material=glass((1, 1, 1), 0.5))
            fr = rz.render(s, aovs=("alpha",))
            px = 0.5 * np.ones(3) + 0.5 * BG
            want = (k * px + (S - k) * BG) / S
            assert np.abs(fr.color[5, 20] - want).max() < 1e-6, (S, rate)
            assert np.abs(fr.color[5, 10] - px).max() < 1e-6
            assert abs(fr.aovs["alpha"][5, 20] - k * 0.5 / S) < 1e-6


# ----------------------------------------------------------------------------- AOVs, budget

def test_aovs_keep_the_nearest_opaque_surface():
    s = scene()
    s.add(quad(-1, -1, 0, 1, -1), material=flat((1, 0, 0)))
    s.add(quad(-1, -1, 1, 1, 0.5), material=glass((0, 1, 0), 0.5))
    fr = rz.render(s, aovs=("depth", "triangle_id", "alpha"))
    tid = fr.aovs["triangle_id"]
    assert (tid[:, :16] > 0).all() and (tid[:, :16] <= 2).all()     # the opaque wall's ids
    assert (tid[:, 16:] == 0).all()
    assert np.allclose(fr.aovs["depth"][:, :16], 6.0)                # the wall at z = -1
    assert (fr.aovs["alpha"][:, :16] == 1).all() and np.allclose(fr.aovs["alpha"][:, 16:], 0.5)


def test_cli_writes_the_alpha_aov(tmp_path):
    import subprocess
    import sys
    import imageio.v2 as imageio
    p = tmp_path / "s.yaml"
    p.write_text("render: {width: 16, height: 8}\ncamera: {type: orthographic, eye: [0, 0, 5], "
                 "height: 2}\nobjects:\n  - primitive: {type: plane, size: 1}\n    transform: "
                 "{rotate: [90, 0, 0]}\n    material: {shader: color, alpha_mode: blend, "
                 "opacity: 0.5}\n")
    out = subprocess.run([sys.executable, "-m", "cli.main", "render", str(p), "-o",
                          str(tmp_path / "r.png"), "--aov", "alpha"], capture_output=True,
                         text=True)
    assert out.returncode == 0, out.stderr
    a = np.load(tmp_path / "r.alpha.npy")
    assert a.shape == (8, 16) and a.max() == np.float32(0.5) and a.min() == 0
    png = imageio.imread(tmp_path / "r.alpha.png")
    assert png.max() == 128 and png.min() == 0


def test_float_coverage_and_float64_blend_are_refused_with_one_line():
    for render, want in ((dict(coverage="float"), "render.coverage: render.coverage float has no "
                          "tie rule, which alpha_mode mask and blend need; use fixed8 or fixed4"),
                         (dict(precision="float64"), "render.precision: the float64 reference "
                          "shader does not composite alpha_mode blend materials; use float32")):
        s = scene(**render)
        s.add(quad(-1, -1, 1, 1, 0), material=glass((1, 1, 1), 0.5))
        with pytest.raises(rz.SceneError) as e:
            rz.render(s)
        assert str(e.value) == want


def test_over_budget_is_refused_before_rendering():
    s = scene(samples=16, w=64, h=64, memory_limit="24MiB")
    for i in range(128):
        s.add(quad(-1, -1, 1, 1, -0.5 + i / 128), material=glass((1, 1, 1), 0.01))
    with pytest.raises(rz.SceneError) as e:
        rz.render(s)
    msg = str(e.value)
    # 128 panes of 2 triangles, each one's bounding box the whole 64 x 64 tile; at 16 spp the
    # blend pass takes one row of a tile at a time
    assert msg.startswith(f"render.memory_limit: the transparent layers need up to "
                          f"{128 * 2 * 64 * 1 * 16:,} fragments in one tile band") and \
        "the limit is 24.0 MiB" in msg
    assert "\n" not in msg


def test_the_budget_counts_every_workers_per_sample_buffers():
    import numba
    workers = numba.config.NUMBA_NUM_THREADS
    s = scene(samples=16, w=16, h=16)
    s.add(quad(-1, -1, 1, 1, 0), material=glass((1, 1, 1), 0.5))
    stats = rz.render(s).stats
    # a 16 x 16 view in one 64-pixel tile at 16 spp: a band is one tile row (1,024 samples),
    # 2 triangles x 16 pixels x 16 samples = 512 fragments of 84 bytes; per worker also the run
    # bounds (65,537 int64), the sums (1,024 x 9 float64), colour and alpha (4 x 65,536 float32),
    # slots (65,536 int32) and the weights (256 float64) of a 64 x 64 tile
    lists = 512 * 84
    per_sample = 65537 * 8 + 1024 * 9 * 8 + 65536 * (16 + 4) + 256 * 8
    assert stats["fragment_bound_per_tile"] == 512
    assert stats["fragment_scratch_bytes"] == workers * (lists + per_sample)
    # a limit the fragment lists alone fit in, the per-sample buffers not
    s = scene(samples=16, w=16, h=16, memory_limit=workers * (lists + per_sample // 2))
    s.add(quad(-1, -1, 1, 1, 0), material=glass((1, 1, 1), 0.5))
    with pytest.raises(rz.SceneError) as e:
        rz.render(s)
    assert str(e.value).startswith("render.memory_limit: the transparent layers need up to 512 "
                                   "fragments in one tile band, ") and \
        f"of fragment lists and per-sample sums for {workers} workers" in str(e.value)


# ----------------------------------------------------------------------------- shadows

def _shadow_scene(material):
    """A floor (y = 0) seen from above, lit by a directional light travelling along (1, -1, 0);
    a caster at y = 2 (x in [-3.5, -1.5], out of view) throws its shadow 2 to the right: its
    u < 0.5 half onto x in [-1.5, -0.5], its other half onto [-0.5, 0.5]."""
    s = rz.Scene(width=W, height=H, color_space="linear")
    s.camera = rz.Camera(type="orthographic", eye=(0, 5, 0), target=(0, 0, 0), up=(0, 0, -1),
                         height=2.0)
    s.lights = rz.Lights(ambient=0.1, directional=[rz.DirectionalLight(
        direction=(1, -1, 0), irradiance=1.0, shadow=rz.Shadow(resolution=512, pcf=1))])
    floor = np.array([[-4, 0, 2], [4, 0, 2], [4, 0, -2], [-4, 0, -2]], np.float32)
    s.add(rz.Mesh(floor, [[0, 1, 2], [0, 2, 3]]), material=flat(0.8, shader="blinn_phong", ks=0))
    if material is not None:
        v = np.array([[-3.5, 2, 2], [-1.5, 2, 2], [-1.5, 2, -2], [-3.5, 2, -2]], np.float32)
        uv = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], np.float32)
        s.add(rz.Mesh(v, [[0, 1, 2], [0, 2, 3]], uvs=uv), material=material)
    return s


def test_masked_casters_cut_holes_and_blend_casts_no_shadow_unless_asked():
    lit = rz.render(_shadow_scene(None)).color
    x = -1 + (np.arange(W) + 0.5) * 2 / W
    dark_cols = (x > -0.95) & (x < -0.55)
    hole_cols = (x > -0.45) & (x < 0.45)
    tex = rz.Texture(_step_alpha(64), filter="bilinear", wrap="clamp")
    mask = rz.render(_shadow_scene(rz.Material(color=tex, alpha_mode="mask", ks=0))).color
    assert (mask[:, dark_cols, 0] < 0.5 * lit[:, dark_cols, 0]).all()      # in shadow
    assert np.array_equal(mask[:, hole_cols], lit[:, hole_cols])            # through the hole
    opaque = rz.render(_shadow_scene(rz.Material(color=tex, ks=0))).color
    assert (opaque[:, hole_cols, 0] < 0.5 * lit[:, hole_cols, 0]).all()
    glass_ = rz.render(_shadow_scene(glass(0.5, 0.5, shader="blinn_phong"))).color
    assert np.array_equal(glass_, lit)
    cast = rz.render(_shadow_scene(glass(0.5, 0.5, shader="blinn_phong", cast_shadows=True))).color
    assert np.array_equal(cast[:, hole_cols | dark_cols], opaque[:, hole_cols | dark_cols])


# ----------------------------------------------------------------------------- compiled out

_PROBE = r"""
import json, sys
import rasterizer
from rasterizer.tiles import oit, loop as tiles
out = []
for sc in json.loads(sys.argv[1]):
    f = rasterizer.render(rasterizer.load_scene(sc))
    out.append({"mask": len(oit.mask_tile.signatures), "blend": len(oit.blend_tile.signatures),
                "worker": [[str(t) for t in s] for s in tiles.tiles_worker.signatures],
                "frame_side": "rasterizer.frame.transparency" in sys.modules,
                "kernels": f.stats["kernels"], "stages": f.stats["effects"]["stages"],
                "run": f.stats["stages_run"], "color": f.color.tobytes().hex()})
print(json.dumps(out))
"""


def _yaml_scene(*materials):
    objs = [{"primitive": {"type": "plane", "size": 2}, "material": m,
             "transform": {"translate": [0, 0, -i], "rotate": [90, 0, 0]}}
            for i, m in enumerate(materials)]
    return {"render": {"width": 24, "height": 16}, "camera": {"eye": [0, 0, 4]},
            "lights": {"ambient": 0.2, "points": [{"position": [1, 1, 3], "intensity": 10}]},
            "objects": objs}


def test_scene_without_transparency_compiles_and_runs_none_of_it():
    """In a fresh interpreter: an opaque scene compiles neither transparency stage, passes None
    for the tile loop's oit input and never imports the frame side; a blend scene runs the pass
    (and lists it); a mask-only scene runs the alpha test but no blend pass."""
    import json
    import os
    import subprocess
    import sys
    from pathlib import Path
    root = Path(__file__).resolve().parent.parent
    red = {"shader": "blinn_phong", "color": [0.8, 0.2, 0.1]}
    scenes = [_yaml_scene(red), _yaml_scene(dict(red, alpha_mode="blend", opacity=0.5), red),
              _yaml_scene(dict(red, alpha_mode="mask", opacity=0.75))]
    p = subprocess.run([sys.executable, "-c", _PROBE, json.dumps(scenes)], capture_output=True,
                       text=True, env=dict(os.environ, PYTHONPATH=str(root)), timeout=600,
                       cwd=root)
    assert p.returncode == 0, p.stderr[-2000:]
    opaque, blend, mask = json.loads(p.stdout.strip().splitlines()[-1])
    assert opaque["mask"] == 0 and opaque["blend"] == 0 and not opaque["frame_side"]
    # the tile loop's Options: fverts, vis, prof and oit all None
    assert [sig[-1] for sig in opaque["worker"]] == ["Options(none x 4)"]
    assert not any(k.startswith("oit.") for k in opaque["kernels"])
    assert not any("transparency" in s or "alpha_mask" in s for s in opaque["stages"])
    assert blend["blend"] == 1 and blend["frame_side"]
    assert any(k.startswith("oit.blend_tile") for k in blend["kernels"])
    assert "transparency[exact: every fragment in front of the opaque surface, sorted per " \
        "sample]" in blend["stages"] and "transparency" in blend["run"]
    assert mask["mask"] == 1 and mask["blend"] == 1 and "alpha_mask" in mask["run"]
    assert "transparency" not in mask["run"]
    # opacity 0.75 >= the cutoff 0.5: the masked plane is the opaque one, the same bytes
    assert mask["color"] == opaque["color"]


def test_info_lists_alpha_modes_and_the_transparency_pass():
    from pathlib import Path
    from click.testing import CliRunner
    from cli.main import cli
    scene_file = Path(__file__).resolve().parent.parent / "scenes" / "transparency.yaml"
    res = CliRunner().invoke(cli, ["info", str(scene_file), "--set",
                                   "render.transparency=k_buffer", "--set", "render.k_buffer=2"])
    assert res.exit_code == 0, res.output
    out = res.output
    assert "shininess 200, alpha blend (opacity 0.35, casts no shadow)" in out
    assert "alpha mask (opacity 1, cutoff 0.5)" in out
    assert ", transparency k_buffer" in out
    assert "alpha_mask[samples under alpha_cutoff not covered]" in out
    assert "transparency[k_buffer K=2: the 2 nearest sorted, the rest merged]" in out
