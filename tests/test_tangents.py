"""Tangent frames (rasterizer.prepare.tangents): exact cases, mirrored UVs, spheres, degenerate input."""
from pathlib import Path

import numpy as np
import pytest

from rasterizer.assets import mesh_files, meshes
from rasterizer.prepare.tangents import compute_tangents, frame_from_normal

SPOT = Path(__file__).resolve().parents[1].parent / "shared" / "assets" / "spot" / "spot_triangulated_good.obj"


def xy_grid(n=6, jitter=0.3, seed=0):
    """Jittered (n+1)² grid in the z = 0 plane, CCW seen from +Z, normals +Z."""
    rng = np.random.default_rng(seed)
    t = np.linspace(-1.0, 1.0, n + 1)
    x, y = np.meshgrid(t, t, indexing="xy")
    p = np.stack([x, y, np.zeros_like(x)], -1).reshape(-1, 3)
    inner = (np.abs(p[:, 0]) < 1) & (np.abs(p[:, 1]) < 1)
    p[inner, :2] += rng.uniform(-jitter, jitter, (inner.sum(), 2)) / n
    i, j = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    a = (i * (n + 1) + j).ravel()
    b, c, d = a + 1, a + n + 2, a + n + 1
    faces = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
    p = p.astype(np.float32)
    normals = np.tile(np.float32([0, 0, 1]), (p.shape[0], 1))
    return p, normals, faces.astype(np.int32)


def check_frame(res, normals):
    t = res.tangents.astype(np.float64)
    assert res.tangents.dtype == np.float32 and res.tangents.shape == (normals.shape[0], 4)
    assert np.isfinite(t).all()
    assert np.allclose(np.linalg.norm(t[:, :3], axis=1), 1.0, atol=1e-6)
    assert set(np.unique(t[:, 3])) <= {-1.0, 1.0}
    n = normals.astype(np.float64)
    n = n / np.linalg.norm(n, axis=1, keepdims=True)
    assert np.abs(np.einsum("ij,ij->i", n, t[:, :3])).max() < 1e-6


def test_plane_uv_equals_xy_is_exact():
    p, n, f = xy_grid()
    res = compute_tangents(p, n, p[:, :2].copy(), f)
    expected = np.tile(np.float32([1, 0, 0, 1]), (p.shape[0], 1))
    assert np.array_equal(res.tangents, expected)
    assert res.degenerate_triangles == 0 and res.fallback_vertices == 0


def test_mirrored_uv_gives_negative_handedness():
    p, n, f = xy_grid()
    uv = np.stack([-p[:, 0], p[:, 1]], 1)
    res = compute_tangents(p, n, uv, f)
    assert np.array_equal(res.tangents, np.tile(np.float32([-1, 0, 0, -1]), (p.shape[0], 1)))
    # bitangent rebuilt as w·cross(n, t) is +Y = ∂p/∂v
    b = res.tangents[:, 3:] * np.cross(n, res.tangents[:, :3])
    assert np.allclose(b, [0, 1, 0])


def test_mirrored_halves():
    """u = |x|: left half mirrored, right half not, vertices on x = 0 shared (contributions cancel)."""
    p, n, f = xy_grid(n=8, jitter=0.0)
    uv = np.stack([np.abs(p[:, 0]), p[:, 1]], 1)
    res = compute_tangents(p, n, uv, f)
    check_frame(res, n)
    t = res.tangents
    left, right = p[:, 0] < -1e-6, p[:, 0] > 1e-6
    assert np.array_equal(t[left], np.tile(np.float32([-1, 0, 0, -1]), (left.sum(), 1)))
    assert np.array_equal(t[right], np.tile(np.float32([1, 0, 0, 1]), (right.sum(), 1)))
    # interior vertices of the mirror line get equal-area ±X contributions that cancel exactly
    # (fallback); its two end vertices touch unequal areas on the two sides and keep a tangent
    line = ~left & ~right
    assert res.fallback_vertices == np.count_nonzero(line & (np.abs(p[:, 1]) < 1))


def test_primitive_plane_tangent_is_x():
    m = meshes.plane(2.0, divisions=4)
    res = compute_tangents(m.positions, m.normals, m.uvs, m.faces)
    check_frame(res, m.normals)
    assert np.allclose(res.tangents, [1, 0, 0, 1], atol=1e-6)


@pytest.mark.parametrize("mesh", [meshes.icosphere(1.0, 3), meshes.uv_sphere(1.0, 32, 16),
                                  meshes.torus(1.0, 0.3, 32, 16)], ids=lambda m: m.name)
def test_curved_tangents_orthogonal_unit(mesh):
    res = compute_tangents(mesh.positions, mesh.normals, mesh.uvs, mesh.faces)
    check_frame(res, mesh.normals)
    assert res.degenerate_triangles == 0
    # UVs are not mirrored anywhere on these primitives
    assert (res.tangents[:, 3] == 1).all()
    # away from the poles the tangent follows ∂p/∂u = the eastward direction
    p = mesh.positions.astype(np.float64)
    east = np.stack([p[:, 2], np.zeros(len(p)), -p[:, 0]], 1)
    ok = np.linalg.norm(east, axis=1) > 0.3
    east = east[ok] / np.linalg.norm(east[ok], axis=1, keepdims=True)
    assert np.einsum("ij,ij->i", east, res.tangents[ok, :3]).min() > 0.9


def test_area_weighting_and_uv_scale_invariance():
    """Vertex 0 is shared by triangle A (area 0.5, uv = xy, t = +X) and triangle B (area 1.5,
    uv = s·(y, −x), t = +Y): its tangent is normalise(0.5·X + 1.5·Y) for any UV scale s."""
    p = np.float32([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 1, 0], [-3, 0, 0]])
    n = np.tile(np.float32([0, 0, 1]), (5, 1))
    f = np.int32([[0, 1, 2], [0, 3, 4]])
    expect = np.array([0.5, 1.5, 0.0]) / np.hypot(0.5, 1.5)
    for s in (1.0, 10.0, 0.01):
        uv = np.float32([[0, 0], [1, 0], [0, 1], [s, 0], [0, 3 * s]])
        res = compute_tangents(p, n, uv, f)
        assert np.allclose(res.tangents[0, :3], expect, atol=1e-6), (s, res.tangents[0])
        assert res.tangents[0, 3] == 1
        assert np.allclose(res.tangents[3:, :3], [0, 1, 0], atol=1e-7)


def test_all_equal_uvs():
    m = meshes.icosphere(1.0, 2)
    uv = np.full_like(m.uvs, 0.25)
    res = compute_tangents(m.positions, m.normals, uv, m.faces)
    check_frame(res, m.normals)
    assert res.degenerate_triangles == m.triangle_count
    assert res.fallback_vertices == m.vertex_count
    # the fallback is the Duff frame, handedness +1
    t, b = frame_from_normal(m.normals / np.linalg.norm(m.normals, axis=1, keepdims=True))
    assert np.allclose(res.tangents[:, :3], t, atol=1e-6)
    assert (res.tangents[:, 3] == 1).all()


def test_collinear_uvs_and_zero_area_and_bad_normals():
    p = np.float32([[0, 0, 0], [1, 0, 0], [0, 1, 0],      # good triangle 0
                    [2, 0, 0], [3, 0, 0], [2, 1, 0],      # collinear UVs
                    [4, 0, 0], [5, 0, 0], [6, 0, 0],      # zero area (collinear corners)
                    [7, 0, 0], [8, 1, 0]])                # repeated index triangle
    uv = p[:, :2].copy()
    uv[3:6] = [[0, 0], [0.1, 0.2], [0.3, 0.6]]
    f = np.int32([[0, 1, 2], [3, 4, 5], [6, 7, 8], [9, 10, 9], [0, 1, 1]])
    n = np.tile(np.float32([0, 0, 1]), (11, 1))
    n[4] = 0.0                     # zero-length normal
    n[5] = np.nan                  # non-finite normal
    res = compute_tangents(p, n, uv, f)
    assert np.isfinite(res.tangents).all()
    assert res.degenerate_triangles == 4
    assert res.repaired_normals == 2
    assert np.array_equal(res.tangents[:3], np.tile(np.float32([1, 0, 0, 1]), (3, 1)))
    assert res.fallback_vertices == 8
    t = res.tangents[:, :3].astype(np.float64)
    assert np.allclose(np.linalg.norm(t, axis=1), 1.0, atol=1e-6)
    # repaired normals of vertices 4, 5 are (0, 1, 0) (no valid incident face) -> t ⟂ that
    assert np.abs(t[[4, 5], 1]).max() < 1e-6


def test_tangent_parallel_to_normal_falls_back():
    """A normal equal to ∂p/∂u: squaring up leaves nothing, so the Duff frame is used."""
    p, _, f = xy_grid(n=2, jitter=0.0)
    n = np.tile(np.float32([1, 0, 0]), (p.shape[0], 1))
    res = compute_tangents(p, n, p[:, :2].copy(), f)
    check_frame(res, n)
    assert res.fallback_vertices == p.shape[0]


def test_frame_from_normal_orthonormal_right_handed():
    rng = np.random.default_rng(1)
    n = rng.normal(size=(2000, 3))
    n = np.vstack([n, np.eye(3), -np.eye(3), [[1e-9, 0, -1.0]], [[0, -1e-9, 1.0]]])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    t, b = frame_from_normal(n)
    assert np.isfinite(t).all() and np.isfinite(b).all()
    for v in (t, b):
        assert np.allclose(np.linalg.norm(v, axis=1), 1.0, atol=1e-12)
        assert np.abs(np.einsum("ij,ij->i", v, n)).max() < 1e-12
    assert np.allclose(np.cross(n, t), b, atol=1e-12)
    t1, b1 = frame_from_normal(np.array([0.0, 0.0, -1.0]))
    assert t1.shape == (3,) and np.allclose(np.cross([0, 0, -1.0], t1), b1)


@pytest.mark.skipif(not SPOT.is_file(), reason="Spot assets not found")
def test_spot_tangents():
    m = mesh_files.load_mesh(SPOT)
    res = compute_tangents(m.positions, m.normals, m.uvs, m.faces)
    check_frame(res, m.normals)
    assert res.fallback_vertices < 0.01 * m.vertex_count
