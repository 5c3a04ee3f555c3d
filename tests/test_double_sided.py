"""Per-material back-face culling (`double_sided: false`, glTF's doubleSided: false): the back
faces of a single-sided material's objects are culled, other objects keep render.cull; bad values
are refused at their key; glTF files map onto it. Renders are tiny (16 x 8, orthographic)."""
import subprocess
import sys

import numpy as np
import pytest

import rasterizer as rz
from gltf_builder import QUAD, Gltf, ortho_camera

# two planes seen from above (+Y): the left one faces the camera, the right one is turned over
SCENE = """\
render: {{width: 16, height: 8, background: [0, 0, 1], color_space: linear{render}}}
camera: {{type: orthographic, eye: [0, 5, 0], target: [0, 0, 0], up: [0, 0, -1], height: 1}}
objects:
  - primitive: {{type: plane, size: 1}}
    transform: {{translate: [-0.5, 0, 0]}}
    material: {{shader: color, color: [1, 0, 0]{left}}}
  - primitive: {{type: plane, size: 1}}
    transform: {{translate: [0.5, 0, 0], rotate: [180, 0, 0]}}
    material: {{shader: color, color: [0, 1, 0]{right}}}
"""


def _frame(tmp_path, left="", right="", render=""):
    p = tmp_path / "ds.yaml"
    p.write_text(SCENE.format(left=left, right=right, render=render))
    s = rz.load_scene(str(p))
    return s, rz.render(s).color


def test_default_draws_both_sides(tmp_path):
    _, c = _frame(tmp_path)
    assert np.allclose(c[4, 3], [1, 0, 0]) and np.allclose(c[4, 12], [0, 1, 0])


def test_single_sided_material_culls_its_back_faces_only(tmp_path):
    s, c = _frame(tmp_path, left=", double_sided: false", right=", double_sided: false")
    assert [o.material.double_sided for o in s.objects] == [False, False]
    assert np.allclose(c[4, 3], [1, 0, 0])              # front face kept
    assert np.allclose(c[:, 8:], [0, 0, 1])             # the turned-over plane is culled
    # the other object keeps render.cull (none): only the single-sided one loses its back
    _, c = _frame(tmp_path, left=", double_sided: false")
    assert np.allclose(c[4, 3], [1, 0, 0]) and np.allclose(c[4, 12], [0, 1, 0])


def test_single_sided_on_top_of_render_cull(tmp_path):
    """render.cull: front removes the left plane; double_sided: false removes the right one's
    back faces as well: nothing is drawn, and the warning says why."""
    import warnings
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        _, c = _frame(tmp_path, right=", double_sided: false", render=", cull: front")
    assert np.allclose(c, [0, 0, 1])
    assert any("every triangle was culled (render.cull: front)" in str(x.message) for x in w)
    _, c = _frame(tmp_path, render=", cull: front")
    assert np.allclose(c[:, :8], [0, 0, 1]) and np.allclose(c[4, 12], [0, 1, 0])


def test_bad_value_is_refused_at_its_key(tmp_path):
    p = tmp_path / "bad.yaml"
    p.write_text(SCENE.format(left=", double_sided: 2", right="", render=""))
    r = subprocess.run([sys.executable, "-m", "cli.main", "render", str(p), "-o",
                        str(tmp_path / "x.png")], capture_output=True, text=True)
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert "objects[0].material.double_sided" in r.stderr and "true or false" in r.stderr
    assert not (tmp_path / "x.png").exists()
    with pytest.raises(rz.SceneError, match="double_sided"):
        rz.Material(double_sided="no")


def test_gltf_double_sided_maps_onto_the_key(tmp_path):
    """Two back-facing quads (turned about Y): the doubleSided: false one is culled, the
    doubleSided: true one drawn - in one file, so culling is per material, not per scene."""
    g = Gltf()
    turned = [0, 1, 0, 0]                                  # 180 degrees about Y
    for x, ds, rgb in ((-0.5, False, [1, 0, 0, 1]), (0.5, True, [0, 1, 0, 1])):
        m = g.material(doubleSided=ds, pbrMetallicRoughness={"baseColorFactor": rgb},
                       extensions={"KHR_materials_unlit": {}})
        g.node(mesh=g.mesh([dict(QUAD, material=m)]), translation=[x, 0, 0], rotation=turned,
               scale=[0.5, 1, 1])
    ortho_camera(g)
    s = rz.load_scene(str(g.write_glb(tmp_path / "ds.glb")),
                      overrides=["render.width=8", "render.height=8", "render.color_space=linear",
                                 "render.background=[0,0,1]"])
    assert [o.material.double_sided for o in s.objects] == [False, True]
    assert s.render.cull == "none"
    c = rz.render(s).color
    assert np.allclose(c[4, 0:4], [0, 0, 1])         # single-sided, seen from behind: culled
    assert np.allclose(c[4, 4:8], [0, 1, 0])         # double-sided: drawn
