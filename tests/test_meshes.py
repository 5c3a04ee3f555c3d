"""Meshes: primitives (normals, winding, UVs, watertightness) and file loading via trimesh."""
import numpy as np
import pytest
import trimesh

from rasterizer.core.errors import SceneError
from rasterizer.assets.mesh_files import load_mesh
from rasterizer.assets.meshes import (PRIMITIVES, Mesh, cube, cylinder, icosphere, make_primitive,
                               plane, smooth_normals, torus, uv_sphere)

SMALL = {
    "uv_sphere": dict(segments=16, rings=8),
    "icosphere": dict(subdivisions=2),
    "plane": dict(size=[2, 3], divisions=3),
    "cube": dict(size=2),
    "torus": dict(segments=16, rings=8),
    "cylinder": dict(segments=16),
}


def face_normals(m):
    p = m.positions.astype(np.float64)
    f = m.faces
    return np.cross(p[f[:, 1]] - p[f[:, 0]], p[f[:, 2]] - p[f[:, 0]])


@pytest.fixture(params=sorted(PRIMITIVES))
def prim(request):
    return request.param, make_primitive(request.param, **SMALL[request.param])


def test_primitive_arrays(prim):
    name, m = prim
    assert m.positions.dtype == np.float32 and m.positions.shape[1] == 3
    assert m.faces.dtype == np.int32 and m.faces.shape[1] == 3
    assert m.normals.shape == m.positions.shape and m.uvs.shape == (m.vertex_count, 2)
    assert m.colors is None
    for a in (m.positions, m.faces, m.normals, m.uvs):
        assert a.flags.c_contiguous
    m.validate()
    np.testing.assert_allclose(np.linalg.norm(m.normals, axis=1), 1.0, atol=1e-6)


def test_primitive_winding_ccw_outward(prim):
    name, m = prim
    fn = face_normals(m)
    assert (np.linalg.norm(fn, axis=1) > 1e-9).all(), "degenerate triangle"
    # right-hand-rule face normal agrees with the vertex normals of the face
    assert (np.einsum("ij,ij->i", fn, m.normals[m.faces].sum(axis=1)) > 0).all()
    centroid = m.positions[m.faces].mean(axis=1).astype(np.float64)
    if name in ("uv_sphere", "icosphere", "cube", "cylinder"):   # convex, centred at the origin
        assert (np.einsum("ij,ij->i", fn, centroid) > 0).all()
    elif name == "torus":                                        # outward from the tube's core
        ring = centroid.copy()
        ring[:, 1] = 0
        ring *= 1.0 / np.linalg.norm(ring, axis=1, keepdims=True)
        assert (np.einsum("ij,ij->i", fn, centroid - ring) > 0).all()
    else:
        assert (fn[:, 1] > 0).all() and np.allclose(fn[:, [0, 2]], 0)


def test_primitive_uvs_in_range(prim):
    name, m = prim
    lo = m.uvs.min(axis=0)
    hi = m.uvs.max(axis=0)
    assert lo.min() >= 0 and hi[1] <= 1
    # icosphere triangles straddling the seam carry u slightly above 1 (documented)
    assert hi[0] <= (1.25 if name == "icosphere" else 1.0)


@pytest.mark.parametrize("name", ["uv_sphere", "icosphere", "cube", "torus", "cylinder"])
def test_closed_primitives_watertight(name):
    m = make_primitive(name, **SMALL[name])
    tm = trimesh.Trimesh(m.positions.astype(np.float64), m.faces, process=False)
    tm.merge_vertices(merge_tex=True, merge_norm=True)       # seams / flat faces are split vertices
    assert tm.is_watertight and tm.is_winding_consistent
    assert tm.volume > 0                                      # CCW outward => positive volume


def test_volumes_close_to_analytic():
    def vol(m):
        tm = trimesh.Trimesh(m.positions.astype(np.float64), m.faces, process=False)
        tm.merge_vertices(merge_tex=True, merge_norm=True)
        return tm.volume
    assert vol(uv_sphere(2.0, 64, 32)) == pytest.approx(4 / 3 * np.pi * 8, rel=5e-3)
    assert vol(cube(3.0)) == pytest.approx(27.0)
    assert vol(torus(1.0, 0.25, 64, 32)) == pytest.approx(2 * np.pi ** 2 * 0.25 ** 2, rel=2e-2)
    assert vol(cylinder(0.5, 2.0, 64)) == pytest.approx(np.pi * 0.25 * 2.0, rel=5e-3)


def test_uv_sphere_layout():
    s, r = 12, 6
    m = uv_sphere(1.5, s, r)
    assert m.vertex_count == (r + 1) * (s + 1) - 2            # minus the two unused pole vertices
    assert m.triangle_count == 2 * s * (r - 1)                 # one triangle per pole quad
    assert np.unique(m.faces).size == m.vertex_count           # every vertex is used
    top, mid, bottom = m.positions[:s], m.positions[s:s + (r - 1) * (s + 1)], m.positions[-s:]
    np.testing.assert_allclose(top, [[0, 1.5, 0]] * s, atol=1e-6)
    np.testing.assert_allclose(bottom, [[0, -1.5, 0]] * s, atol=1e-6)
    grid = mid.reshape(r - 1, s + 1, 3)
    uv = m.uvs[s:s + (r - 1) * (s + 1)].reshape(r - 1, s + 1, 2)
    np.testing.assert_allclose(grid[:, 0], grid[:, -1], atol=1e-6)   # seam column duplicated
    assert (uv[:, 0, 0] == 0).all() and (uv[:, -1, 0] == 1).all()
    np.testing.assert_allclose(m.uvs[:s, 0], (np.arange(s) + 0.5) / s)   # pole u at segment centres
    np.testing.assert_allclose(m.uvs[-s:, 0], (np.arange(s) + 0.5) / s)
    assert (m.uvs[:s, 1] == 1).all() and (m.uvs[-s:, 1] == 0).all()    # v = 1 at the top pole
    np.testing.assert_allclose(np.linalg.norm(m.positions, axis=1), 1.5, rtol=1e-6)
    # seen from +Z (outside, +Y up) u increases to the right (+X): the texture is not mirrored
    i, front = r // 2 - 1, s // 2                              # equator row; u = 0.5 faces +Z
    np.testing.assert_allclose(grid[i, front], [0, 0, 1.5], atol=1e-6)
    assert grid[i, front + 1, 0] > grid[i, front, 0]


def test_plane_orientation_and_uv():
    m = plane([4, 2], 2)
    assert m.vertex_count == 9 and m.triangle_count == 8
    assert np.all(m.positions[:, 1] == 0) and np.all(m.normals == [0, 1, 0])
    k = np.flatnonzero((m.uvs == [0, 0]).all(axis=1))[0]
    np.testing.assert_allclose(m.positions[k], [-2, 0, 1])     # uv (0,0) at -X, +Z
    k = np.flatnonzero((m.uvs == [1, 1]).all(axis=1))[0]
    np.testing.assert_allclose(m.positions[k], [2, 0, -1])
    assert plane(3.0).positions[:, 0].max() == pytest.approx(1.5)


def test_cube_faces_flat_and_upright():
    m = cube(2.0)
    assert m.vertex_count == 24 and m.triangle_count == 12
    np.testing.assert_allclose(np.abs(m.positions), 1.0)
    for k in range(6):
        n = m.normals[4 * k: 4 * k + 4]
        assert (n == n[0]).all()
        # v increases towards +Y on the side faces (texture upright)
        if n[0, 1] == 0:
            p, uv = m.positions[4 * k: 4 * k + 4], m.uvs[4 * k: 4 * k + 4]
            assert (p[uv[:, 1] == 1, 1] > p[uv[:, 1] == 0, 1].max()).all()


def test_primitive_parameter_errors():
    with pytest.raises(ValueError):
        uv_sphere(segments=2)
    with pytest.raises(ValueError):
        icosphere(radius=-1)
    with pytest.raises(ValueError):
        make_primitive("sphere")
    with pytest.raises(ValueError):
        make_primitive("cube", radius=1)


def test_smooth_normals_area_weighted():
    # vertex 0 is shared by a big triangle in the XY plane and a small one in the XZ plane
    p = np.array([[0, 0, 0], [2, 0, 0], [0, 2, 0], [0, 0, -1], [1, 0, 0]], float)
    f = np.array([[0, 1, 2], [0, 4, 3]])
    n = smooth_normals(p, f)
    w = np.array([0, 0, 4.0]) + np.array([0, 1.0, 0])          # cross products: (0,0,4) and (0,1,0)
    np.testing.assert_allclose(n[0], w / np.linalg.norm(w), rtol=1e-6)
    np.testing.assert_allclose(n[1], [0, 0, 1])
    np.testing.assert_allclose(n[3], [0, 1, 0])


def write_obj(path, v, f, vn=None, vt=None):
    def num(row):
        return " ".join(repr(float(x)) for x in row)
    lines = [f"v {num(r)}" for r in v]
    if vt is not None:
        lines += [f"vt {num(r)}" for r in vt]
    if vn is not None:
        lines += [f"vn {num(r)}" for r in vn]
    for tri in f:
        idx = [i + 1 for i in tri]
        if vn is not None and vt is not None:
            lines.append("f " + " ".join(f"{i}/{i}/{i}" for i in idx))
        elif vt is not None:
            lines.append("f " + " ".join(f"{i}/{i}" for i in idx))
        else:
            lines.append("f " + " ".join(str(i) for i in idx))
    path.write_text("\n".join(lines) + "\n")
    return path


def test_obj_round_trip_keeps_order_normals_uvs(tmp_path):
    rng = np.random.default_rng(1)
    src = uv_sphere(1.0, 10, 5)
    perm = rng.permutation(src.vertex_count)            # scramble the vertex order on purpose
    inv = np.argsort(perm)
    v = src.positions[perm].astype(np.float64)
    faces = inv[src.faces]
    vn = rng.normal(size=(src.vertex_count, 3))
    vn /= np.linalg.norm(vn, axis=1, keepdims=True)     # deliberately NOT the geometric normals
    vt = rng.random((src.vertex_count, 2))
    m = load_mesh(write_obj(tmp_path / "s.obj", v, faces, vn, vt))
    np.testing.assert_array_equal(m.positions, v.astype(np.float32))
    np.testing.assert_array_equal(m.faces, faces)
    np.testing.assert_array_equal(m.normals, vn.astype(np.float32))
    np.testing.assert_array_equal(m.uvs, vt.astype(np.float32))
    assert m.name == "s" and m.colors is None


def test_obj_without_normals_gets_smooth_normals(tmp_path):
    src = cube(2.0)
    m = load_mesh(write_obj(tmp_path / "c.obj", src.positions, src.faces, vt=src.uvs))
    np.testing.assert_allclose(m.normals, smooth_normals(src.positions, src.faces))
    np.testing.assert_allclose(m.normals, src.normals, atol=1e-6)   # flat faces: split vertices
    assert m.uvs is not None


def test_ply_vertex_colors_are_decoded_to_linear(tmp_path):
    tm = trimesh.Trimesh(cube(1.0).positions, cube(1.0).faces, process=False)
    tm.visual.vertex_colors = np.tile([255, 128, 0, 255], (tm.vertices.shape[0], 1)).astype(np.uint8)
    path = tmp_path / "c.ply"
    tm.export(path)
    m = load_mesh(path)
    assert m.colors.shape == (24, 3)
    np.testing.assert_allclose(m.colors[0], [1.0, ((128 / 255 + 0.055) / 1.055) ** 2.4, 0.0], rtol=1e-6)


@pytest.mark.parametrize("ext", ["stl", "off", "glb", "ply"])
def test_other_formats_load(tmp_path, ext):
    src = icosphere(1.0, 1)
    tm = trimesh.Trimesh(src.positions, src.faces, process=False)
    path = tmp_path / f"m.{ext}"
    tm.export(path)
    m = load_mesh(path)
    assert m.triangle_count == src.triangle_count
    np.testing.assert_allclose(np.linalg.norm(m.normals, axis=1), 1, atol=1e-5)


@pytest.mark.parametrize("text, message", [
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\n", "mesh has no faces"),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 5\n", "out of range"),
    ("v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n", "NaN or infinite"),
    ("v 0 0 0\nv inf 0 0\nv 0 1 0\nf 1 2 3\n", "NaN or infinite"),
    ("", "mesh has no faces"),
])
def test_bad_obj_files(tmp_path, text, message):
    path = tmp_path / "bad.obj"
    path.write_text(text)
    with pytest.raises(SceneError) as info:
        load_mesh(path)
    assert info.value.file == str(path)
    assert str(info.value).startswith(f"{path}: ") and message in str(info.value)


def test_missing_corrupt_and_unsupported(tmp_path):
    with pytest.raises(SceneError, match="mesh file not found"):
        load_mesh(tmp_path / "nope.obj")
    (tmp_path / "x.ply").write_bytes(b"garbage\x00\x01")
    with pytest.raises(SceneError, match="cannot read mesh") as info:
        load_mesh(tmp_path / "x.ply")
    assert str(tmp_path / "x.ply") in str(info.value)
    (tmp_path / "x.fbx").write_text("")
    with pytest.raises(SceneError, match="unsupported mesh format"):
        load_mesh(tmp_path / "x.fbx")


def test_validate_rejects_bad_arrays():
    p = np.zeros((3, 3))
    with pytest.raises(SceneError, match="no faces"):
        Mesh(p, np.zeros((0, 3))).validate()
    with pytest.raises(SceneError, match="out of range"):
        Mesh(p, [[0, 1, 3]]).validate()
    with pytest.raises(SceneError, match="out of range"):
        Mesh(p, [[0, -1, 2]]).validate()
    with pytest.raises(SceneError, match="uvs must have shape"):
        Mesh(p, [[0, 1, 2]], uvs=np.zeros((2, 2))).validate()
    with pytest.raises(SceneError, match="positions must have shape"):
        Mesh(np.zeros((3, 2)), [[0, 1, 2]]).validate()
    with pytest.raises(SceneError) as info:
        Mesh(np.array([[0, 0, np.nan]] * 3), [[0, 1, 2]]).validate(file="m.obj")
    assert str(info.value).startswith("m.obj: 3 vertex position(s) are NaN or infinite")


def test_spot_loads_exactly_as_in_file(assets_dir):
    m = load_mesh(assets_dir / "spot" / "spot_triangulated_good.obj")
    assert (m.vertex_count, m.triangle_count) == (3225, 5856)
    # first v / vn / vt lines and the first face line of the file
    np.testing.assert_array_equal(m.positions[0], np.float32([0.348799, -0.334989, -0.083233]))
    np.testing.assert_array_equal(m.normals[0], np.float32([0.713667, 0.093012, -0.694283]))
    np.testing.assert_array_equal(m.uvs[0], np.float32([0.854030, 0.663650]))
    np.testing.assert_array_equal(m.faces[0], [738, 734, 735])
    assert m.colors is None
