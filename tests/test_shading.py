"""Blinn-Phong shading through the public API, against values computed here from the formula

    L = ka·Ia + Σ_lights [ kd·(I/r²)·max(0, n·l) + ks·(I/r²)·max(0, n·h)^p ]

in world space, with v = normalize(eye − P), l = normalize(light − P), h = normalize(l + v) and
eye = the camera position.  Exact shading points come from a camera-facing plane: each pixel centre's
primary ray is intersected with the plane here in float64 (independent of the renderer's matrices),
so expected values need nothing from the renderer.  Renders are tiny (≤ 48×48, 1 spp, linear).
"""
import math

import numpy as np
import pytest

import rasterizer
from rasterizer.assets.meshes import Mesh

TOL = 1e-4
EYE = (0.0, 0.0, 5.0)
FOV = 45.0


# ----------------------------------------------------------------------------- helpers

def _scene(material, lights=(), ambient=0.0, W=32, H=32, eye=EYE, target=(0, 0, 0),
           obj=None, rotate=(90, 0, 0), spp=1):
    """A plane of size 8 in z = 0 facing +Z (plane primitive rotated 90° about X) filling the view."""
    mat = {"shader": "blinn_phong", **material}
    if obj is None:
        obj = {"primitive": {"type": "plane", "size": 8}, "transform": {"rotate": list(rotate)}}
    obj = {**obj, "material": mat}
    return rasterizer.load_scene({
        "render": {"width": W, "height": H, "samples": spp, "color_space": "linear",
                   "background": [0, 0, 0]},
        "camera": {"eye": list(eye), "target": list(target), "up": [0, 1, 0], "fov": FOV,
                   "near": 0.1, "far": 50},
        "lights": {"ambient": ambient,
                   "points": [{"position": list(p), "intensity": i} for p, i in lights]},
        "objects": [obj],
    })


def _rays(W, H, eye=EYE, target=(0, 0, 0), up=(0, 1, 0), fov=FOV, offset=(0.5, 0.5)):
    """(H, W, 3) unit world directions of the primary rays through the pixel centres (or through
    the point `offset` pixels from each pixel's top-left corner)."""
    eye, target, up = (np.asarray(v, float) for v in (eye, target, up))
    f = target - eye
    f /= np.linalg.norm(f)
    s = np.cross(f, up)
    s /= np.linalg.norm(s)
    u = np.cross(s, f)
    t = math.tan(math.radians(fov) / 2)
    xn = (np.arange(W) + offset[0]) / W * 2 - 1
    yn = 1 - (np.arange(H) + offset[1]) / H * 2
    d = (f[None, None] + (xn[None, :, None] * t * W / H) * s[None, None]
         + (yn[:, None, None] * t) * u[None, None])
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


def _plane_points(W, H, eye=EYE, target=(0, 0, 0), point=(0, 0, 0), normal=(0, 0, 1),
                  offset=(0.5, 0.5)):
    """World positions where the pixel-centre (or `offset`) rays hit the plane (point, normal)."""
    d = _rays(W, H, eye, target, offset=offset)
    e = np.asarray(eye, float)
    n = np.asarray(normal, float)
    t = ((np.asarray(point, float) - e) @ n) / (d @ n)
    return e + t[..., None] * d


def _rgb(x):
    return np.broadcast_to(np.asarray(x, float), (3,))


def blinn_phong(P, N, kd, ka, ks, p, Ia, lights, eye=EYE):
    """The formula above in float64; P, N (..., 3); kd scalar/RGB or (..., 3)."""
    P = np.asarray(P, float)
    N = np.asarray(N, float)
    with np.errstate(invalid="ignore", divide="ignore"):     # empty AOV pixels have n = 0
        N = N / np.linalg.norm(N, axis=-1, keepdims=True)
    kd = np.asarray(kd, float)
    L = np.broadcast_to(_rgb(ka) * _rgb(Ia), P.shape).copy()
    v = np.asarray(eye, float) - P
    v /= np.linalg.norm(v, axis=-1, keepdims=True)
    for pos, inten in lights:
        l = np.asarray(pos, float) - P
        r2 = np.sum(l * l, axis=-1, keepdims=True)
        l = l / np.sqrt(r2)
        h = l + v
        h /= np.linalg.norm(h, axis=-1, keepdims=True)
        E = _rgb(inten) / r2
        ndl = np.maximum(0.0, np.sum(N * l, axis=-1, keepdims=True))
        ndh = np.maximum(0.0, np.sum(N * h, axis=-1, keepdims=True))
        L = L + kd * E * ndl + _rgb(ks) * E * ndh ** p
    return L


PIXELS = [(16, 16), (0, 0), (31, 0), (5, 27), (31, 31), (20, 9)]   # (row, col), centre first


def _check(frame, want, pixels=PIXELS, tol=TOL, rtol=0.0):
    c = frame.color
    assert np.isfinite(c).all()
    for (j, i) in pixels:
        np.testing.assert_allclose(c[j, i], want[j, i], atol=tol, rtol=rtol,
                                   err_msg=f"pixel row {j} col {i}")
    # and every pixel (the plane fills the view)
    np.testing.assert_allclose(c, want, atol=tol, rtol=rtol)


MAT = {"color": [0.6, 0.45, 0.3], "ka": [0.1, 0.2, 0.3], "ks": 0.5, "shininess": 20}
L1 = [((1.0, 2.0, 3.0), 12.0)]
L2 = L1 + [((-3.0, -1.0, 2.0), [2.0, 4.0, 8.0])]


# ----------------------------------------------------------------------------- exact values

@pytest.mark.parametrize("lights", [L1, L2], ids=["one_light", "two_lights"])
def test_plane_blinn_phong_exact(lights):
    f = rasterizer.render(_scene(MAT, lights, ambient=0.7))
    P = _plane_points(32, 32)
    want = blinn_phong(P, (0, 0, 1), MAT["color"], MAT["ka"], MAT["ks"], MAT["shininess"], 0.7, lights)
    _check(f, want)
    assert f.color[16, 16].max() > 0.3          # the expected value is not trivially small


def test_plane_diffuse_only():
    m = {**MAT, "ks": 0}
    f = rasterizer.render(_scene(m, L2, ambient=0.0))
    P = _plane_points(32, 32)
    want = blinn_phong(P, (0, 0, 1), m["color"], 0.0, 0.0, 1, 0.0, L2)
    _check(f, want)


def test_plane_specular_only():
    m = {**MAT, "color": 0, "ka": 0}
    f = rasterizer.render(_scene(m, L2, ambient=3.0))
    P = _plane_points(32, 32)
    want = blinn_phong(P, (0, 0, 1), 0.0, 0.0, m["ks"], m["shininess"], 0.0, L2)
    _check(f, want)
    assert want.max() > 0.1


def test_ambient_only_no_lights():
    f = rasterizer.render(_scene(MAT, (), ambient=[0.5, 1.0, 2.0]))
    want = np.array(MAT["ka"]) * [0.5, 1.0, 2.0]
    np.testing.assert_allclose(f.color.reshape(-1, 3), np.broadcast_to(want, (32 * 32, 3)), atol=1e-6)


def test_ambient_counted_once_with_several_lights():
    # four lights that add nothing (zero intensity; note a light behind the plane is NOT enough:
    # max(0, n·h) is not gated by n·l, so it can still add a specular term)
    lights = [((1, 1, 3), 0.0), ((0, 0, 2), 0.0), ((0, 0, -2), 0.0), ((3, -1, -1), [0, 0, 0])]
    f = rasterizer.render(_scene(MAT, lights, ambient=2.0))
    want = np.array(MAT["ka"]) * 2.0
    np.testing.assert_allclose(f.color.reshape(-1, 3), np.broadcast_to(want, (32 * 32, 3)), atol=1e-6)
    # and with two real lights the ambient part is still ka·Ia once
    f2 = rasterizer.render(_scene(MAT, L2, ambient=2.0))
    P = _plane_points(32, 32)
    _check(f2, blinn_phong(P, (0, 0, 1), MAT["color"], MAT["ka"], MAT["ks"], 20, 2.0, L2))


def test_sphere_against_interpolated_attributes():
    """A lit sphere: the shading of every covered pixel equals the formula applied to that pixel's
    interpolated position and normal (the position/normal AOVs of the same 1-spp render)."""
    obj = {"primitive": {"type": "uv_sphere", "radius": 1.5, "segments": 48, "rings": 24},
           "transform": {"rotate": [20, 30, 0]}}
    sc = _scene(MAT, L2, ambient=0.4, W=40, H=40, obj=obj)
    f = rasterizer.Renderer(sc, aovs=("position", "normal", "triangle_id")).render()
    cov = f.aovs["triangle_id"] > 0
    assert cov[20, 20] and not cov[0, 0]
    want = blinn_phong(f.aovs["position"], f.aovs["normal"], MAT["color"], MAT["ka"], MAT["ks"], 20,
                       0.4, L2)
    for j, i in [(20, 20), (10, 20), (28, 14), (20, 31)]:
        assert cov[j, i]
        np.testing.assert_allclose(f.color[j, i], want[j, i], atol=TOL, err_msg=f"pixel {j},{i}")
    np.testing.assert_allclose(f.color[cov], want[cov], atol=TOL)
    np.testing.assert_allclose(f.color[~cov], 0.0)
    # the centre pixel is (close to) the analytic sphere point on the eye axis: n = (0, 0, 1)
    np.testing.assert_allclose(f.aovs["position"][20, 20], [0.0, 0.0, 1.5], atol=0.06)


def test_vertex_colour_kd():
    """color: vertex — kd is the perspective-correctly interpolated vertex colour (one large
    triangle in z = 0 covering the view; kd expected from world-space barycentrics)."""
    sc = _scene({**MAT, "ks": 0.3}, L1, ambient=0.5, W=24, H=24)
    A, B, C = np.array([[-6.0, -5.0, 0], [6.0, -5.0, 0], [0.0, 8.0, 0]])
    cols = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.2, 1.0]])
    obj = sc.objects[0]
    obj.mesh = Mesh(np.stack([A, B, C]), np.array([[0, 1, 2]]), np.tile([0.0, 0.0, 1.0], (3, 1)),
                    None, cols, "tri")
    obj.model = np.eye(4)
    obj.material.color_source = "vertex"
    f = rasterizer.render(sc)
    P = _plane_points(24, 24)
    # barycentrics of P in triangle ABC (2D, z = 0)
    T = np.array([[A[0] - C[0], B[0] - C[0]], [A[1] - C[1], B[1] - C[1]]])
    lam = np.linalg.solve(T, (P[..., :2] - C[:2]).reshape(-1, 2).T).T.reshape(24, 24, 2)
    assert (lam >= 0).all() and (lam.sum(-1) <= 1).all()
    kd = lam[..., :1] * cols[0] + lam[..., 1:] * cols[1] + (1 - lam.sum(-1, keepdims=True)) * cols[2]
    want = blinn_phong(P, (0, 0, 1), kd, MAT["ka"], 0.3, MAT["shininess"], 0.5, L1)
    _check(f, want, pixels=[(12, 12), (0, 0), (23, 23), (3, 20)])
    # the three colours really vary across the image
    assert np.ptp(f.color[..., 0]) > 0.2 and np.ptp(f.color[..., 2]) > 0.2


# ----------------------------------------------------------------------------- exponents

def test_shininess_zero():
    """p = 0: max(0, n·h)^0 = 1 everywhere, so the specular term is ks·I/r² at every pixel."""
    m = {**MAT, "shininess": 0}
    f = rasterizer.render(_scene(m, L2, ambient=0.5))
    P = _plane_points(32, 32)
    want = blinn_phong(P, (0, 0, 1), m["color"], m["ka"], m["ks"], 0.0, 0.5, L2)
    _check(f, want)


def test_shininess_huge():
    """p = 1e4: a pin-point highlight. float32 n·h carries ~6e-8 relative error, which p = 1e4
    amplifies to ~6e-4 relative in the highlight, hence rtol 2e-3 here."""
    m = {**MAT, "shininess": 1e4, "ks": 1.0}
    # light mirrored about the plane normal through the pixel (16,16) point -> highlight there
    P = _plane_points(32, 32)
    c = P[16, 16]
    light = (2 * c[0] - EYE[0], 2 * c[1] - EYE[1], EYE[2])
    lights = [(light, 25.0)]
    f = rasterizer.render(_scene(m, lights, ambient=0.0))
    want = blinn_phong(P, (0, 0, 1), m["color"], 0.0, 1.0, 1e4, 0.0, lights)
    _check(f, want, rtol=2e-3)
    spec_peak = want[16, 16] - blinn_phong(P, (0, 0, 1), m["color"], 0, 0, 1, 0, lights)[16, 16]
    assert spec_peak.min() > 0.5                 # the highlight is really in the test


# ----------------------------------------------------------------------------- robustness

def test_back_facing_normals():
    """Viewed from behind (n points away from the eye): no two-sided lighting, the formula as is.
    A light on the eye's side gives ambient only; one on the normal's side lights diffusely."""
    eye = (0.3, -0.2, -5.0)
    lights = [((1.0, 1.0, -3.0), 40.0)]          # eye side: n·l < 0 and n·h < 0
    f = rasterizer.render(_scene(MAT, lights, ambient=1.5, eye=eye))
    np.testing.assert_allclose(f.color.reshape(-1, 3),
                               np.broadcast_to(np.array(MAT["ka"]) * 1.5, (32 * 32, 3)), atol=1e-6)
    lights = [((1.0, 1.0, 3.0), 40.0)]           # normal side
    f = rasterizer.render(_scene(MAT, lights, ambient=1.5, eye=eye))
    P = _plane_points(32, 32, eye=eye)
    _check(f, blinn_phong(P, (0, 0, 1), MAT["color"], MAT["ka"], MAT["ks"], 20, 1.5, lights, eye=eye))


def test_light_exactly_at_a_shading_point():
    sc = _scene(MAT, [((0.0, 0.0, 1.0), 1.0)], ambient=1.0)
    R = rasterizer.Renderer(sc, aovs=("position",))
    p = R.render().aovs["position"][16, 16].copy()       # the exact float32 shading point
    sc.lights.points[0].position = p.astype(np.float64)
    f = rasterizer.Renderer(sc).render()
    assert np.isfinite(f.color).all()
    # the light has no direction there and adds nothing: ambient only
    np.testing.assert_allclose(f.color[16, 16], np.array(MAT["ka"]) * 1.0, atol=1e-6)
    # elsewhere the light lies in the plane: n·l = 0, only the (finite) specular term
    assert (f.color >= np.array(MAT["ka"]) - 1e-6).all()


def test_normal_interpolating_to_zero():
    """Opposite vertex normals (+Z on the left edge, −Z on the right) cancel on the centre column
    x = 0 (an odd width puts a pixel centre exactly there). Everything stays finite; the centre
    column falls back to the face normal (+Z: documented in rasterizer.tiles.interpolate.interpolate),
    elsewhere the normal is ±Z."""
    sc = _scene(MAT, L1, ambient=0.5, W=33, H=33)
    pos = np.array([[-4, -4, 0], [4, -4, 0], [4, 4, 0], [-4, 4, 0]], float)
    nrm = np.array([[0, 0, 1], [0, 0, -1], [0, 0, -1], [0, 0, 1]], float)
    obj = sc.objects[0]
    obj.mesh = Mesh(pos, np.array([[0, 1, 2], [0, 2, 3]]), nrm, None, None, "quad")
    obj.model = np.eye(4)
    f = rasterizer.render(sc)
    assert np.isfinite(f.color).all()
    P = _plane_points(33, 33)
    up = blinn_phong(P, (0, 0, 1), MAT["color"], MAT["ka"], MAT["ks"], 20, 0.5, L1)
    down = np.broadcast_to(np.array(MAT["ka"]) * 0.5, up.shape)      # n = −Z: ambient only
    np.testing.assert_allclose(f.color[:, :16], up[:, :16], atol=TOL)
    np.testing.assert_allclose(f.color[:, 17:], down[:, 17:], atol=TOL)
    np.testing.assert_allclose(f.color[:, 16], up[:, 16], atol=TOL)


@pytest.mark.filterwarnings("ignore:overflow encountered in cast:RuntimeWarning")   # 1e300 -> f32 inf
@pytest.mark.parametrize("intensity", [0.0, 1e30, 1e300], ids=["zero", "1e30", "1e300"])
def test_extreme_intensities_finite(intensity):
    lights = [((1.0, 2.0, 3.0), intensity), ((-1.0, 0.5, 0.2), intensity)]
    for ambient in (0.5, intensity):
        f = rasterizer.render(_scene(MAT, lights, ambient=ambient))
        assert np.isfinite(f.color).all()
        assert (f.color >= 0).all()
        if intensity == 0.0:        # zero light -> ambient only
            np.testing.assert_allclose(f.color.reshape(-1, 3),
                                       np.broadcast_to(np.array(MAT["ka"]) * ambient, (1024, 3)),
                                       atol=1e-6)
        else:                       # enormous light: lit pixels are enormous, not inf/NaN
            assert f.color[16, 16].min() > 1e20


@pytest.mark.parametrize("spp", [4, 16])
def test_msaa_shades_every_sample_and_box_resolves(spp):
    """With MSAA every sample is shaded at its own position, the pixel is the plain mean
    (box resolve): expected = mean of the formula over the sample-pattern points."""
    from rasterizer.core.sample_patterns import sample_offsets
    sc = _scene(MAT, L2, ambient=0.7, W=24, H=24, spp=spp)
    f = rasterizer.render(sc)
    want = np.zeros((24, 24, 3))
    for ox, oy in sample_offsets(spp):
        P = _plane_points(24, 24, offset=(ox / 256.0, oy / 256.0))
        want += blinn_phong(P, (0, 0, 1), MAT["color"], MAT["ka"], MAT["ks"], 20, 0.7, L2)
    want /= spp
    assert f.stats["samples_shaded"] == 24 * 24 * spp
    _check(f, want, pixels=[(12, 12), (0, 0), (23, 5)])
    # it differs measurably from shading once at the pixel centre
    centre = blinn_phong(_plane_points(24, 24), (0, 0, 1), MAT["color"], MAT["ka"], MAT["ks"], 20, 0.7, L2)
    assert np.abs(want - centre).max() > 10 * TOL


def test_specular_power_accuracy():
    """shade.spec_pow_block (binary exponentiation over a block) against float64 pow: exact
    for p = 0 and 1, relative error below (p + 4) * 2^-24 wherever the result is >= 1e-6."""
    from numba import njit
    from rasterizer.tiles import shade

    @njit
    def run(x, p, out):
        n = np.int64(p)
        shade.spec_pow_block(x.copy(), out, x.shape[0], n, p - np.float32(n))

    x = np.concatenate([np.linspace(0, 1, 20001), [0.0, 1.0]]).astype(np.float32)
    for p in (0.0, 1.0, 2.0, 7.5, 20.0, 150.0, 150.3, 1e4):
        got = np.empty_like(x)
        run(x, np.float32(p), got)
        want = x.astype(np.float64) ** np.float64(np.float32(p))
        if p in (0.0, 1.0):
            assert np.array_equal(got, want.astype(np.float32))
        big = want >= 1e-6
        rel = np.abs(got[big] - want[big]) / want[big]
        assert rel.max() <= (p + 4) * 2.0 ** -24, (p, rel.max())
        assert np.all(np.abs(got[~big] - want[~big]) <= 1e-6)


def test_default_ka_follows_kd_per_sample():
    """ka: null (the default) makes the ambient term kd·Ia with the sample's own kd (texel here),
    so `lights.ambient` shows the surface colour; an explicit ka keeps ka·Ia."""
    import rasterizer
    tex = {"type": "checker", "size": 8, "scale": 2, "filter": "nearest",
           "colors": [[0.8, 0.2, 0.1], [0.1, 0.4, 0.9]]}

    def render(**mat):
        s = rasterizer.load_scene({
            "render": {"width": 32, "height": 32, "color_space": "linear"},
            "camera": {"type": "orthographic", "eye": [0, 5, 0], "up": [0, 0, -1], "height": 1},
            "lights": {"ambient": [0.5, 0.25, 1.0]},
            "objects": [{"primitive": {"type": "plane", "size": 1},
                         "material": {"color": tex, **mat}}]})
        return rasterizer.render(s).color
    img = render()
    ia = np.array([0.5, 0.25, 1.0], np.float32)
    cols = {tuple(c) for c in img.reshape(-1, 3).tolist()}
    want = {tuple((np.array(c, np.float32) * ia).tolist()) for c in tex["colors"]}
    assert cols == want
    grey = render(ka=0.3)
    assert np.allclose(grey, np.float32(0.3) * ia, rtol=0, atol=0)
