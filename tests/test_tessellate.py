"""Tessellation and displacement (rasterizer.prepare.tessellate): counts, watertightness, seam bit-identity,
exact displacement of spheres, screen-adaptive refinement without T-junctions."""
from pathlib import Path

import numpy as np
import pytest

from rasterizer.core import transforms
from rasterizer.assets import mesh_files, meshes, textures
from rasterizer.assets.meshes import Mesh
from rasterizer.prepare.tessellate import (adaptive, displace, perspective_projector, subdivide,
                                           weld_positions)

SPOT = Path(__file__).resolve().parents[1].parent / "shared" / "assets" / "spot" / "spot_triangulated_good.obj"


def exact_seam(mesh: Mesh) -> Mesh:
    """uv_sphere/torus/cylinder build their seam column from sin(±π) = ±1.2e-16, so the seam
    vertices differ in the last bits; snap those to 0 so the seam welds by exact position."""
    p = mesh.positions.copy()
    p[np.abs(p) < 1e-9] = 0.0
    mesh.positions = p
    return mesh


def closed_meshes():
    out = [meshes.icosphere(1.0, 2), exact_seam(meshes.uv_sphere(1.0, 24, 12)), meshes.cube(1.0)]
    if SPOT.is_file():
        out.append(mesh_files.load_mesh(SPOT))
    return out


def welded_edges(mesh: Mesh):
    g, _ = weld_positions(mesh.positions)
    f = g[mesh.faces]
    return np.stack([f.ravel(), f[:, [1, 2, 0]].ravel()], 1)


def assert_watertight(mesh: Mesh):
    """After welding by position every directed edge occurs once and its reverse once, i.e. every
    undirected edge is shared by exactly 2 consistently oriented faces (no cracks, no T-junctions)."""
    d = welded_edges(mesh)
    assert (d[:, 0] != d[:, 1]).all(), "degenerate (zero-length) edge"
    und = np.sort(d, axis=1)
    _, cnt = np.unique(und, axis=0, return_counts=True)
    assert (cnt == 2).all(), f"edges not shared by exactly 2 faces: counts {np.unique(cnt)}"
    _, dcnt = np.unique(d, axis=0, return_counts=True)
    assert (dcnt == 1).all(), "inconsistent orientation"


def assert_groups_bit_identical(mesh: Mesh, groups):
    """Every vertex of a group has exactly the same position bits as the group's first vertex."""
    first = np.full(groups.max() + 1, -1)
    first[groups[::-1]] = np.arange(len(groups))[::-1]
    ref = mesh.positions[first[groups]]
    assert ref.tobytes() == mesh.positions.tobytes()


def n_pos_edges(mesh: Mesh):
    return np.unique(np.sort(welded_edges(mesh), axis=1), axis=0).shape[0]


# ----------------------------------------------------------------------------- weld

def test_weld_positions_exact():
    p = np.float32([[0, 0, 0], [1, 2, 3], [-0.0, 0, 0], [1, 2, 3.0000002], [1, 2, 3]])
    g, n = weld_positions(p)
    assert n == 3
    assert g[0] == g[2] and g[1] == g[4] and g[3] != g[1]
    assert g.shape == (5,) and g.dtype == np.int64


# ----------------------------------------------------------------------------- subdivide

@pytest.mark.parametrize("mesh", closed_meshes(), ids=lambda m: m.name)
def test_subdivide_counts_and_watertight(mesh):
    assert_watertight(mesh)
    levels = 1 if mesh.triangle_count > 2000 else 2
    cur = mesh
    for _ in range(levels):
        nxt = subdivide(cur, 1)
        _, ng0 = weld_positions(cur.positions)
        _, ng1 = weld_positions(nxt.positions)
        # exactly one new position per welded edge (seam edges' midpoints coincide bit for bit)
        assert ng1 == ng0 + n_pos_edges(cur)
        cur = nxt
    assert cur.triangle_count == mesh.triangle_count * 4 ** levels
    assert_watertight(cur)
    assert_groups_bit_identical(cur, weld_positions(cur.positions)[0])
    assert np.allclose(np.linalg.norm(cur.normals, axis=1), 1.0, atol=1e-6)
    assert cur.uvs.shape == (cur.vertex_count, 2) and np.isfinite(cur.uvs).all()


def test_subdivide_attributes_and_layout():
    m = meshes.plane(2.0, 1)
    m.colors = np.random.default_rng(0).random((m.vertex_count, 3)).astype(np.float32)
    s = subdivide(m, 1)
    assert s.triangle_count == 8 and s.vertex_count == 4 + 5
    assert np.array_equal(s.positions[:4], m.positions)          # originals keep their indices
    # children of face 0 = (a, b, c): (a, ab, ca), (ab, b, bc), (ca, bc, c), (ab, bc, ca)
    a, b, c = m.faces[0]
    ab, bc, ca = s.faces[0, 1], s.faces[1, 2], s.faces[0, 2]
    assert s.faces[1, 1] == b and s.faces[2, 2] == c and list(s.faces[3]) == [ab, bc, ca]
    for mid, (i, j) in ((ab, (a, b)), (bc, (b, c)), (ca, (c, a))):
        assert np.allclose(s.positions[mid], (m.positions[i] + m.positions[j]) / 2)
        assert np.allclose(s.uvs[mid], (m.uvs[i] + m.uvs[j]) / 2)
        assert np.allclose(s.colors[mid], (m.colors[i] + m.colors[j]) / 2)
    fn = np.cross(s.positions[s.faces[:, 1]] - s.positions[s.faces[:, 0]],
                  s.positions[s.faces[:, 2]] - s.positions[s.faces[:, 0]])
    assert (fn[:, 1] > 0).all()                                  # all children CCW (+Y) like parents
    assert subdivide(m, 0) is m or subdivide(m, 0).triangle_count == 2
    s3 = subdivide(m, 3)
    assert s3.triangle_count == 2 * 64 and s3.vertex_count == 81
    with pytest.raises(ValueError):
        subdivide(m, -1)


def test_subdivide_seam_midpoints_bit_identical():
    m = meshes.icosphere(1.0, 1)
    s = subdivide(m, 2)
    g, ng = weld_positions(s.positions)
    assert ng < s.vertex_count                     # there are split seam vertices
    assert_groups_bit_identical(s, g)
    # a seam group really has different uvs
    order = np.argsort(g, kind="stable")
    gs = g[order]
    dup = np.flatnonzero(gs[1:] == gs[:-1])
    assert (s.uvs[order[dup]] != s.uvs[order[dup + 1]]).any(axis=1).any()


# ----------------------------------------------------------------------------- displace

@pytest.mark.parametrize("h", [0.1, 0.5, -0.3])
def test_displace_sphere_constant_height_max_weights(h):
    m = meshes.icosphere(1.0, 3)
    d, info = displace(m, lambda uv: np.full(len(uv), h), 1.0, weighting="max")
    r = np.linalg.norm(d.positions.astype(np.float64), axis=1)
    assert np.abs(r - (1.0 + h)).max() < 1e-6
    radial = d.positions / r[:, None]
    assert np.abs(d.normals - radial).max() < 1e-5
    assert info["vertices"] == m.vertex_count and info["triangles"] == m.triangle_count
    assert info["seam_groups"] > 0 and abs(info["max_displacement"] - abs(h)) < 1e-6


@pytest.mark.parametrize("mesh", [meshes.icosphere(1.0, 3), exact_seam(meshes.uv_sphere(1.0, 32, 16))],
                         ids=lambda m: m.name)
def test_displace_sphere_constant_height(mesh):
    """Both weightings give one radial-ish direction per welded vertex; "max" is exact on a sphere,
    "area" (default) deviates by O(h·θ²) where the fan around a vertex is asymmetric."""
    h = 0.1
    for weighting, tol in (("max", 1e-6), ("area", 1e-4)):
        d, _ = displace(mesh, lambda uv: np.full(len(uv), h), 1.0, weighting=weighting)
        r = np.linalg.norm(d.positions.astype(np.float64), axis=1)
        assert np.abs(r - (1.0 + h)).max() < tol, weighting
        assert_watertight(d)


def noise_sampler():
    img = textures.noise_height(64, scale=4, seed=3)
    return lambda uv: textures.sample_reference(img, uv[:, 0], uv[:, 1], "bilinear", "repeat")[:, 0]


@pytest.mark.parametrize("mesh", closed_meshes(), ids=lambda m: m.name)
def test_subdivide_then_displace_keeps_seams_closed(mesh):
    s = subdivide(mesh, 1)
    g, ng = weld_positions(s.positions)
    d, info = displace(s, noise_sampler(), 0.2, midlevel=0.5)
    assert info["seam_groups"] == np.count_nonzero(np.bincount(g) > 1)
    g2, ng2 = weld_positions(d.positions)
    assert ng2 == ng                                              # no group opened or merged
    assert np.unique(np.stack([g, g2], 1), axis=0).shape[0] == ng  # same partition
    assert_groups_bit_identical(d, g)
    assert_watertight(d)
    # shading normals: one per welded position, unit
    assert np.array_equal(d.normals, d.normals[np.unique(g, return_index=True)[1]][g])
    assert np.allclose(np.linalg.norm(d.normals, axis=1), 1.0, atol=1e-6)
    assert info["max_displacement"] <= 0.2 * 0.5 + 1e-6 and info["max_displacement"] > 0


def test_displace_flat_height_is_identity():
    for mesh in closed_meshes():
        for scale in (0.0, 3.0):
            d, info = displace(mesh, lambda uv: np.full(len(uv), 0.25), scale, midlevel=0.25)
            assert np.array_equal(d.positions, mesh.positions)
            assert info["max_displacement"] == 0.0
            assert np.array_equal(d.faces, mesh.faces) and np.array_equal(d.uvs, mesh.uvs)


def test_displace_plane_analytic_height_and_normals():
    m = meshes.plane(2.0, 16)
    d, _ = displace(m, lambda uv: uv[:, 0], 0.5)        # y = 0.5·u, a ramp along +X
    assert np.allclose(d.positions[:, 1], 0.5 * m.uvs[:, 0], atol=1e-7)
    assert np.array_equal(d.positions[:, [0, 2]], m.positions[:, [0, 2]])
    # ramp slope: y = 0.5·(x/2 + 0.5) -> normal ∝ (−0.25, 1, 0)
    expect = np.array([-0.25, 1.0, 0.0]) / np.hypot(0.25, 1.0)
    assert np.allclose(d.normals, expect, atol=1e-6)


def test_displace_errors():
    m = meshes.icosphere(1.0, 1)
    with pytest.raises(ValueError):
        displace(m, lambda uv: np.zeros(3), 1.0)
    with pytest.raises(ValueError):
        displace(m, lambda uv: np.full(len(uv), np.nan), 1.0)
    with pytest.raises(ValueError):
        displace(Mesh(m.positions, m.faces, m.normals, None), lambda uv: uv[:, 0], 1.0)
    with pytest.raises(ValueError):
        displace(m, lambda uv: uv[:, 0], 1.0, weighting="angle")


# ----------------------------------------------------------------------------- adaptive

def ortho_project(scale=100.0):
    return lambda p: p[:, :2] * scale + 200.0


def max_projected_edge(mesh, project):
    g, ng = weld_positions(mesh.positions)
    first = np.unique(g, return_index=True)[1]
    scr = project(mesh.positions[first].astype(np.float64))
    e = np.unique(np.sort(welded_edges(mesh), axis=1), axis=0)
    return np.linalg.norm(scr[e[:, 1]] - scr[e[:, 0]], axis=1).max()


@pytest.mark.parametrize("mesh", closed_meshes(), ids=lambda m: m.name)
def test_adaptive_budget_and_watertight(mesh):
    proj = ortho_project(100.0 if mesh.triangle_count < 2000 else 300.0)
    before = max_projected_edge(mesh, proj)
    budget = before / 5.0
    a = adaptive(mesh, proj, budget, max_levels=10)
    assert max_projected_edge(a, proj) <= budget
    assert_watertight(a)
    assert_groups_bit_identical(a, weld_positions(a.positions)[0])
    # genuinely adaptive: fewer triangles than uniform subdivision to the same edge length
    assert mesh.triangle_count < a.triangle_count < mesh.triangle_count * 4 ** 3
    # orientation preserved: face normals agree with the (interpolated) vertex normals
    p = a.positions.astype(np.float64)
    fn = np.cross(p[a.faces[:, 1]] - p[a.faces[:, 0]], p[a.faces[:, 2]] - p[a.faces[:, 0]])
    vn = a.normals[a.faces].sum(axis=1)
    assert (np.einsum("ij,ij->i", fn, vn) > 0).mean() > 0.99


def test_adaptive_max_levels_and_no_split():
    m = meshes.icosphere(1.0, 1)
    proj = lambda p: np.stack([p[:, 0] * 100 + p[:, 2] * 31, p[:, 1] * 100 + p[:, 2] * 17], 1)
    a1 = adaptive(m, proj, 1e-3, max_levels=1)           # every edge too long: one uniform level
    assert a1.triangle_count == 4 * m.triangle_count
    assert_watertight(a1)
    assert adaptive(m, proj, 1e6).triangle_count == m.triangle_count
    assert adaptive(m, proj, 1e-3, max_levels=0).triangle_count == m.triangle_count
    with pytest.raises(ValueError):
        adaptive(m, proj, 0.0)
    with pytest.raises(ValueError):
        adaptive(m, lambda p: p[:, :1], 1.0)


def test_adaptive_perspective_near_splits_more_and_behind_camera_never():
    """A large ground plane through the camera: near edges are refined most, edges touching points
    behind the camera (NaN from the projector) are not split, and no T-junction appears."""
    m = meshes.plane(20.0, 8)
    width, height = 160, 120
    view = transforms.look_at((0.0, 1.0, 0.0), (0.0, 0.0, -5.0), (0, 1, 0))
    mvp = transforms.perspective(60.0, width / height, 0.1, 100.0) @ view
    proj = perspective_projector(mvp, width, height)
    a = adaptive(m, proj, 40.0, max_levels=5)
    assert a.triangle_count > m.triangle_count
    # conformity on an open mesh: interior edges shared by exactly 2 faces, boundary edges by 1
    # and lying on the square's border
    und = np.sort(welded_edges(a), axis=1)
    e, cnt = np.unique(und, axis=0, return_counts=True)
    assert set(np.unique(cnt)) <= {1, 2}
    g, _ = weld_positions(a.positions)
    first = np.unique(g, return_index=True)[1]
    gp = a.positions[first]
    bnd = e[cnt == 1]
    on_border = lambda q: (np.abs(np.abs(q[:, 0]) - 10) < 1e-5) | (np.abs(np.abs(q[:, 2]) - 10) < 1e-5)
    assert (on_border(gp[bnd[:, 0]]) & on_border(gp[bnd[:, 1]])).all()
    # behind the camera (z > 0) nothing was split
    behind_faces_src = np.count_nonzero(m.positions[m.faces][:, :, 2].min(axis=1) > 0)
    behind_faces_out = np.count_nonzero(a.positions[a.faces][:, :, 2].min(axis=1) > 0)
    assert behind_faces_out == behind_faces_src
    assert behind_faces_src > 0
    # near the camera triangles are smaller than far away
    c = a.positions[a.faces].mean(axis=1)
    area = np.linalg.norm(np.cross(a.positions[a.faces[:, 1]] - a.positions[a.faces[:, 0]],
                                   a.positions[a.faces[:, 2]] - a.positions[a.faces[:, 0]]), axis=1)
    near = (c[:, 2] < -0.5) & (c[:, 2] > -3)
    far = c[:, 2] < -8
    assert area[near].mean() < area[far].mean() / 4


def test_curved_subdivision_converges_to_the_sphere_not_the_polyhedron():
    """Phong-curved midpoints: a coarse UV sphere refines towards the unit sphere (radius error
    2e-3 at 16x8 segments, against 3.7e-2 for flat midpoints), crease-free meshes only."""
    from rasterizer.assets.meshes import uv_sphere
    base = uv_sphere(1.0, 16, 8)
    flat = np.linalg.norm(subdivide(base, 2).positions, axis=1)
    curved = np.linalg.norm(subdivide(base, 2, curved=True).positions, axis=1)
    assert 1 - flat.min() > 0.03
    assert 1 - curved.min() < 0.003 and curved.max() < 1 + 1e-6
    # watertight as before: every welded edge shared by exactly two faces
    m = subdivide(base, 2, curved=True)
    g, _ = weld_positions(m.positions)
    f = g[m.faces]
    e = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
    _, counts = np.unique(e, axis=0, return_counts=True)
    assert (counts == 2).all()


def test_curved_subdivision_keeps_creases_straight():
    from rasterizer.assets.meshes import cube
    c = cube(2.0)
    m = subdivide(c, 2, curved=True)
    assert np.abs(m.positions).max() <= 1.0 + 1e-6      # cube edges do not bulge
