"""The tangent-frame kernel (rasterizer.prepare.tangent_kernels) against its NumPy oracle
(rasterizer.prepare.tangents.compute_tangents), bit for bit with the same counts: spheres, a
plane, a torus, Spot when the assets are there, mirrored UVs, degenerate triangles (UV and area),
zero and non-finite normals (repaired), no normals, vertices no triangle uses."""
from pathlib import Path

import numpy as np
import pytest

from rasterizer.assets import mesh_files, meshes
from rasterizer.prepare import tangent_kernels, tangents

SPOT = Path(__file__).resolve().parents[1].parent / "shared" / "assets" / "spot" / "spot_triangulated_good.obj"


@pytest.fixture(autouse=True)
def always_the_kernel(monkeypatch):
    """Small meshes normally go to the NumPy oracle; here every size runs the kernel."""
    monkeypatch.setattr(tangent_kernels, "MIN_WORK", 0)


def _same(want, got):
    assert got.tangents.dtype == want.tangents.dtype and got.tangents.shape == want.tangents.shape
    assert got.tangents.tobytes() == want.tangents.tobytes()
    assert (got.degenerate_triangles, got.fallback_vertices, got.repaired_normals) == \
        (want.degenerate_triangles, want.fallback_vertices, want.repaired_normals)


def _cases():
    out = [meshes.uv_sphere(1.0, 24, 12), meshes.plane(3.0, 4), meshes.torus(1.0, 0.3, 16, 8),
           meshes.icosphere(1.0, 2), meshes.cylinder(0.5, 1.0, 12)]
    if SPOT.is_file():
        out.append(mesh_files.load_mesh(SPOT))
    cases = [(m.name, m.positions, m.normals, m.uvs, m.faces) for m in out]
    rng = np.random.default_rng(4)
    s = meshes.uv_sphere(1.0, 16, 8)
    uv = s.uvs.copy()
    uv[:, 0] = 1.0 - uv[:, 0]                                  # mirrored: handedness -1
    cases.append(("mirrored", s.positions, s.normals, uv, s.faces))
    n = s.normals.copy()
    n[::7] = 0.0                                               # zero normals: repaired
    n[3] = np.nan
    n[5] = (np.inf, 0, 0)
    cases.append(("bad normals", s.positions, n, s.uvs, s.faces))
    cases.append(("no normals", s.positions, None, s.uvs, s.faces))
    p = rng.random((12, 3)).astype(np.float32)
    uv = rng.random((12, 2)).astype(np.float32)
    uv[4] = uv[3]                                              # duplicate uvs
    uv[8] = (uv[6] + uv[7]) / 2                                # (nearly) collinear uvs
    p[11] = p[10]                                              # zero area
    f = np.array([[0, 1, 2], [3, 4, 5], [6, 7, 8], [9, 10, 11], [0, 0, 1], [2, 1, 0]], np.int32)
    nr = rng.normal(size=(12, 3)).astype(np.float32)
    nr[9] = 0
    cases.append(("degenerate", p, nr, uv, f))
    return cases


CASES = _cases()


@pytest.mark.parametrize("i", range(len(CASES)), ids=[c[0] for c in CASES])
def test_tangent_kernel_is_the_numpy_oracle(i):
    _, p, n, uv, f = CASES[i]
    want = tangents.compute_tangents(p, n, uv, f)
    _same(want, tangent_kernels.compute_tangents(p, n, uv, f))
    if CASES[i][0] == "degenerate":         # the case reaches the branches it is meant for
        assert want.degenerate_triangles >= 4 and want.fallback_vertices > 0
    if CASES[i][0] == "bad normals":
        assert want.repaired_normals > 0
    if CASES[i][0] == "mirrored":
        assert (want.tangents[:, 3] == -1).all()


def test_bad_input_gets_the_oracles_errors():
    s = meshes.plane(1.0, 1)
    with pytest.raises(ValueError, match="uvs must have shape"):
        tangent_kernels.compute_tangents(s.positions, s.normals, s.uvs[:2], s.faces)
    with pytest.raises(ValueError, match="face index out of range"):
        tangent_kernels.compute_tangents(s.positions, s.normals, s.uvs, s.faces + 10)


def test_small_meshes_take_the_oracle(monkeypatch):
    monkeypatch.setattr(tangent_kernels, "MIN_WORK", 100)
    calls = []
    real = tangent_kernels.jit.call
    monkeypatch.setattr(tangent_kernels.jit, "call", lambda name, *a: calls.append(name) or real(name, *a))
    small, big = meshes.plane(1.0, 2), meshes.plane(1.0, 12)        # 9 and 169 vertices
    for m in (small, big):
        tangent_kernels.compute_tangents(m.positions, m.normals, m.uvs, m.faces)
    assert calls == ["prep_tangents"]
