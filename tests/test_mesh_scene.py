"""A mesh file given as the scene (`raster render model.obj`): the mesh with the normal shader
and a camera framing it, in every format the loaders read, wherever and however large the mesh is;
overrides still apply; a broken file is one error line naming it."""
import numpy as np
import pytest
import trimesh
from click.testing import CliRunner

import rasterizer as rz
from cli.main import cli


def _torus(path, offset=(0.0, 0.0, 0.0), scale=1.0):
    t = trimesh.creation.torus(1.0, 0.35)
    t.apply_scale(scale)
    t.apply_translation(offset)
    t.export(path)
    return t


def _framed(frame):
    """The mesh is in the picture and the picture's border is background: framed, not cut."""
    covered = frame.color.any(axis=-1)
    border = np.concatenate([covered[0], covered[-1], covered[:, 0], covered[:, -1]])
    return covered.sum(), border.sum()


@pytest.mark.parametrize("ext", [".obj", ".ply", ".stl", ".off"])
def test_each_mesh_format_renders_framed(tmp_path, ext):
    _torus(tmp_path / f"torus{ext}")
    scene = rz.load_scene(tmp_path / f"torus{ext}", overrides=["render.width=96", "render.height=72"])
    assert [o.name for o in scene.objects] == ["torus"]
    assert scene.objects[0].material.shader == "normal"
    np.testing.assert_allclose(scene.camera.target, 0.0, atol=1e-6)
    covered, border = _framed(rz.render(scene))
    assert covered > 0.1 * 96 * 72 and border == 0


@pytest.mark.parametrize("offset,scale", [((1e3, -5e2, 2e2), 1.0), ((0, 0, 0), 1e-4),
                                          ((-3e4, 0, 7e4), 5e3)])
def test_far_and_odd_sized_meshes_are_framed(tmp_path, offset, scale):
    t = _torus(tmp_path / "m.ply", offset, scale)
    scene = rz.load_scene(tmp_path / "m.ply", overrides=["render.width=80", "render.height=60"])
    np.testing.assert_allclose(scene.camera.target, t.bounds.mean(axis=0), rtol=1e-5,
                               atol=1e-6 * scale)
    frame = rz.render(scene)
    assert np.isfinite(frame.color).all()
    covered, border = _framed(frame)
    assert covered > 0.1 * 80 * 60 and border == 0


def test_overrides_place_the_camera_or_keep_the_framing(tmp_path):
    _torus(tmp_path / "t.obj")
    placed = rz.load_scene(tmp_path / "t.obj", overrides=["camera.eye=[0, 0, 40]"])
    np.testing.assert_allclose(placed.camera.eye, [0, 0, 40])
    narrow = rz.load_scene(tmp_path / "t.obj", overrides=["camera.fov=20"])
    wide = rz.load_scene(tmp_path / "t.obj")
    assert narrow.camera.fov == 20
    # the same bounding sphere in a narrower view: the camera stands further back
    assert np.linalg.norm(narrow.camera.eye) > 2 * np.linalg.norm(wide.camera.eye)
    covered, border = _framed(rz.render(rz.load_scene(
        tmp_path / "t.obj", overrides=["camera.fov=20", "render.width=80", "render.height=60"])))
    assert covered > 0.1 * 80 * 60 and border == 0


def test_degenerate_mesh_renders_nothing_without_nan(tmp_path):
    (tmp_path / "flat.obj").write_text("v 1 1 1\nv 1 1 1\nv 1 1 1\nf 1 2 3\n")
    with pytest.warns(rz.RenderWarning, match="nothing was drawn"):
        frame = rz.render(rz.load_scene(tmp_path / "flat.obj",
                                        overrides=["render.width=32", "render.height=24"]))
    assert np.isfinite(frame.color).all() and not frame.color.any()


def test_cli_renders_and_describes_a_mesh_file(tmp_path):
    _torus(tmp_path / "torus.ply")
    r = CliRunner().invoke(cli, ["render", str(tmp_path / "torus.ply"), "--width", "64",
                                 "--height", "48", "-o", str(tmp_path / "t.png")],
                           catch_exceptions=False)
    assert r.exit_code == 0, r.output
    assert (tmp_path / "t.png").stat().st_size > 0
    r = CliRunner().invoke(cli, ["info", str(tmp_path / "torus.ply")], catch_exceptions=False)
    assert r.exit_code == 0 and "torus" in r.output and "normal" in r.output


def test_cli_broken_mesh_file_is_one_error_line(tmp_path):
    bad = tmp_path / "bad.obj"
    bad.write_text("v 0 0 0\nv 1 0 0\nf 1 2 9\n")
    r = CliRunner().invoke(cli, ["render", str(bad), "-o", str(tmp_path / "x.png")])
    assert r.exit_code == 2
    lines = r.output.strip().splitlines()
    assert len(lines) == 1 and "bad.obj" in lines[0] and "Traceback" not in r.output
    assert not (tmp_path / "x.png").exists()
