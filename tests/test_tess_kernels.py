"""The tessellation kernels (rasterizer.prepare.tess_kernels) against their NumPy oracles
(rasterizer.prepare.tessellate), bit for bit: uniform subdivision (straight and Phong-curved) and
displacement of spheres with seams, a cube's creases, planes, Spot when the assets are there,
meshes without normals, uvs or colours, degenerate and repeated faces, -0.0 coordinates."""
from pathlib import Path

import numpy as np
import pytest

from rasterizer.assets import mesh_files, meshes
from rasterizer.assets.meshes import Mesh
from rasterizer.prepare import tess_kernels, tessellate

SPOT = Path(__file__).resolve().parents[1].parent / "shared" / "assets" / "spot" / "spot_triangulated_good.obj"


@pytest.fixture(autouse=True)
def always_the_kernels(monkeypatch):
    """Small meshes normally go to the NumPy oracle; here every size runs the kernel."""
    monkeypatch.setattr(tess_kernels, "MIN_WORK", 0)


def _same_mesh(a: Mesh, b: Mesh):
    for k in ("positions", "faces", "normals", "uvs", "colors"):
        x, y = getattr(a, k), getattr(b, k)
        assert (x is None) == (y is None), k
        if x is not None:
            assert x.dtype == y.dtype and x.shape == y.shape, k
            assert x.tobytes() == y.tobytes(), k


def _odd_mesh():
    """Repeated vertices, a degenerate (zero-area) face, a face using one vertex twice, -0.0 and
    +0.0 at the same point, opposite normals on one edge, colours, no uvs."""
    p = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [-0.0, 0, 0], [1, 1, 0], [2, 0, 0], [0.5, 0, 0]],
                 np.float32)
    f = np.array([[0, 1, 2], [1, 4, 2], [3, 1, 4], [0, 5, 6], [1, 1, 2], [2, 4, 5]], np.int32)
    n = np.array([[0, 0, 1], [0, 0, 1], [0, 0, -1], [0, 0, 1], [0, 1, 0], [0, 0, 1], [1, 0, 0]],
                 np.float32)
    c = np.random.default_rng(1).random((7, 3)).astype(np.float32)
    return Mesh(p, f, n, None, c, "odd")


def _meshes():
    sphere = meshes.uv_sphere(1.0, 24, 12)
    snapped = meshes.uv_sphere(1.0, 24, 12)
    p = snapped.positions.copy()
    p[np.abs(p) < 1e-9] = 0.0                      # a seam that welds
    snapped.positions = p
    bare = meshes.icosphere(0.7, 1)
    bare = Mesh(bare.positions, bare.faces, None, None, None, "bare")
    out = [sphere, snapped, meshes.icosphere(1.0, 2), meshes.cube(1.0), meshes.plane(2.0, 3),
           meshes.torus(1.0, 0.3, 12, 8), bare, _odd_mesh()]
    if SPOT.is_file():
        out.append(mesh_files.load_mesh(SPOT))
    return out


MESHES = _meshes()


@pytest.mark.parametrize("curved", [False, True])
@pytest.mark.parametrize("i", range(len(MESHES)), ids=[m.name for m in MESHES])
def test_subdivide_kernel_is_the_numpy_subdivision(i, curved):
    mesh = MESHES[i]
    levels = 1 if mesh.triangle_count > 2000 else 2
    _same_mesh(tessellate.subdivide(mesh, levels, curved), tess_kernels.subdivide(mesh, levels, curved))


def _heights(uv):
    return 0.5 + 0.25 * np.sin(7.0 * uv[:, 0]) * np.cos(5.0 * uv[:, 1])


@pytest.mark.parametrize("i", [k for k, m in enumerate(MESHES) if m.uvs is not None],
                         ids=[m.name for m in MESHES if m.uvs is not None])
@pytest.mark.parametrize("scale, midlevel", [(0.1, 0.0), (-0.3, 0.5), (0.0, 0.0)])
def test_displace_kernel_is_the_numpy_displacement(i, scale, midlevel):
    mesh = tessellate.subdivide(MESHES[i], 1, curved=True)
    want, winfo = tessellate.displace(mesh, _heights, scale, midlevel)
    got, ginfo = tess_kernels.displace(mesh, _heights, scale, midlevel)
    _same_mesh(want, got)
    assert winfo == ginfo


def test_displace_kernel_without_normals_and_with_collapsed_faces():
    """Groups whose faces all vanish take the fallback normal: the mean mesh normal, else +y."""
    p = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [3, 3, 3], [3, 3, 3], [3, 3, 3]], np.float32)
    f = np.array([[0, 1, 2], [3, 4, 5]], np.int32)
    uv = np.random.default_rng(2).random((6, 2)).astype(np.float32)
    nrm = np.array([[0, 0, 1]] * 3 + [[1, 0, 0], [0, 1, 0], [0, 0, 0]], np.float32)
    for normals in (None, nrm):
        mesh = Mesh(p, f, normals, uv, None, "m")
        want, winfo = tessellate.displace(mesh, _heights, 0.2, 0.1)
        got, ginfo = tess_kernels.displace(mesh, _heights, 0.2, 0.1)
        _same_mesh(want, got)
        assert winfo == ginfo


def test_kernels_keep_the_oracles_errors_and_other_weightings(monkeypatch):
    mesh = meshes.icosphere(1.0, 1)
    with pytest.raises(ValueError, match="levels must be an integer"):
        tess_kernels.subdivide(mesh, -1)
    with pytest.raises(ValueError, match="height_fn returned NaN"):
        tess_kernels.displace(mesh, lambda uv: np.full(len(uv), np.nan), 0.1)
    with pytest.raises(ValueError, match="height_fn must return shape"):
        tess_kernels.displace(mesh, lambda uv: np.zeros(3), 0.1)
    calls = []
    real = tess_kernels.jit.call
    monkeypatch.setattr(tess_kernels.jit, "call", lambda name, *a: calls.append(name) or real(name, *a))
    want, _ = tessellate.displace(mesh, _heights, 0.1, weighting="max")
    got, _ = tess_kernels.displace(mesh, _heights, 0.1, weighting="max")      # the oracle runs it
    _same_mesh(want, got)
    assert calls == []


def test_small_meshes_take_the_numpy_oracle(monkeypatch):
    monkeypatch.setattr(tess_kernels, "MIN_WORK", 1000)
    calls = []
    real = tess_kernels.jit.call
    monkeypatch.setattr(tess_kernels.jit, "call", lambda name, *a: calls.append(name) or real(name, *a))
    mesh = meshes.icosphere(1.0, 1)                          # 80 triangles
    tess_kernels.subdivide(mesh, 3)                          # 5120 triangles: the kernel
    assert calls == ["prep_subdivide"] * 3
    calls.clear()
    tess_kernels.subdivide(mesh, 1)                          # 320 triangles: the oracle
    tess_kernels.displace(mesh, _heights, 0.1)               # 42 vertices: the oracle
    assert calls == []


@pytest.mark.parametrize("filt", ["nearest", "bilinear"])
@pytest.mark.parametrize("wrap", ["repeat", "clamp", "mirror"])
def test_heights_sampled_in_the_kernel_are_the_reference_samplers(filt, wrap):
    """With height_map given, the displacement kernel samples the heights itself: the bytes and
    info of the oracle displacing by sampler.sample_reference of that image, for uvs inside,
    outside and on the edges of [0, 1] and non-finite ones (read as 0)."""
    from rasterizer.assets.sampler import sample_reference
    mesh = tessellate.subdivide(meshes.uv_sphere(1.0, 24, 12), 1, curved=True)
    uv = mesh.uvs.copy()
    uv[::7] = uv[::7] * 3.7 - 1.3
    uv[1::11] = [1.0, 0.0]
    uv[2::13, 0] = np.nan
    uv[3::17, 1] = np.inf
    mesh = Mesh(mesh.positions, mesh.faces, mesh.normals, uv, mesh.colors, mesh.name)
    img = np.random.default_rng(5).random((13, 29)).astype(np.float32)

    def height(uvs):
        return sample_reference(img, uvs[:, 0], uvs[:, 1], filt, wrap)[..., 0]
    want, winfo = tessellate.displace(mesh, height, 0.15, 0.4)
    got, ginfo = tess_kernels.displace(mesh, height, 0.15, 0.4, height_map=(img, filt, wrap))
    _same_mesh(want, got)
    assert winfo == ginfo


def test_a_height_map_with_non_finite_heights_is_the_oracles_error():
    mesh = tessellate.subdivide(meshes.uv_sphere(1.0, 24, 12), 1, curved=True)
    img = np.full((4, 4), np.inf, np.float32)
    with pytest.raises(Exception) as want:
        tessellate.displace(mesh, lambda uv: np.full(len(uv), np.inf), 0.1)
    with pytest.raises(type(want.value), match=str(want.value)[:40]):
        tess_kernels.displace(mesh, None, 0.1, height_map=(img, "nearest", "repeat"))
