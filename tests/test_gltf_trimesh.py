"""Scene.add of what trimesh.load gives for a glTF file (a trimesh.Scene) and of a Trimesh with a
PBRMaterial: one object per node geometry with the file's materials mapped as `objects: [{mesh:
x.glb}]` maps them, the same pixels as the file loaded as a scene, the glTF default rig when the
Python scene has no lights, and never a numba error on the way."""
import numpy as np
import pytest

import rasterizer as rz

trimesh = pytest.importorskip("trimesh")
PBR = trimesh.visual.material.PBRMaterial


def _two_node_scene():
    """A textured quad (nearest-looking 2x1 texture) and a red metal box, placed by two nodes."""
    from PIL import Image
    img = Image.fromarray(np.array([[[255, 0, 0], [0, 255, 0]]], np.uint8))
    v = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], float)
    quad = trimesh.Trimesh(v, [[0, 1, 2], [0, 2, 3]], process=False, visual=trimesh.visual.TextureVisuals(
        uv=[[0, 0], [1, 0], [1, 1], [0, 1]],
        material=PBR(name="tex", baseColorTexture=img, metallicFactor=0.0, roughnessFactor=0.5)))
    box = trimesh.creation.box(extents=[0.8, 0.8, 0.8])
    box.visual = trimesh.visual.TextureVisuals(material=PBR(
        name="metal", baseColorFactor=[255, 0, 0, 255], metallicFactor=1.0, roughnessFactor=0.2))
    sc = trimesh.Scene()
    sc.add_geometry(quad, node_name="quad", transform=trimesh.transformations.translation_matrix(
        [-1.2, 0, 0]))
    sc.add_geometry(box, node_name="box", transform=trimesh.transformations.translation_matrix(
        [1.2, 0, 0]))
    return sc


def test_trimesh_scene_renders_as_its_gltf_file(tmp_path):
    """Each node geometry is an object named name/node with its node matrix under the given
    transform and its pbr material; the frame is the one of the exported file as a scene."""
    p = tmp_path / "two.glb"
    _two_node_scene().export(str(p))
    ref = rz.load_scene(str(p), overrides=["render.width=48", "render.height=32"])
    s = rz.Scene(width=48, height=32)
    objs = s.add(trimesh.load(str(p)), name="pair", transform={"translate": [0, 0.5, 0]})
    assert s.objects == objs
    by = {o.name: o for o in objs}
    assert sorted(by) == ["pair/box", "pair/quad"]
    assert [(by[k].material.shader, by[k].material.name) for k in sorted(by)] == \
        [("pbr", "metal"), ("pbr", "tex")]
    box, quad = by["pair/box"], by["pair/quad"]
    assert box.material.metallic == 1.0 and box.material.roughness == pytest.approx(0.2)
    assert np.allclose(box.model[:3, 3], [1.2, 0.5, 0])
    assert quad.material.texture is not None and quad.mesh.uvs is not None
    for o in ref.objects:
        o.model[1, 3] += 0.5
    s.camera, s.lights = ref.camera, ref.lights
    assert np.array_equal(rz.render(s).color, rz.render(ref).color)


def test_trimesh_material_override_and_pbr_trimesh():
    """material= is used for every part; a single Trimesh with a PBRMaterial gives one object."""
    sc = _two_node_scene()
    s = rz.Scene(width=16, height=16)
    objs = s.add(sc, material=rz.Material(color=(0.2, 0.4, 0.6)))
    assert len(objs) == 2 and all(o.material is objs[0].material for o in objs)
    assert objs[0].material.shader == "blinn_phong"
    box = next(g for g in sc.geometry.values() if g.visual.material.name == "metal")
    obj = s.add(box, name="b")        # a Trimesh with a PBRMaterial: one SceneObject
    assert isinstance(obj, rz.SceneObject) and obj.name == "b" and obj.material.shader == "pbr"
    assert obj.material.color == pytest.approx([1, 0, 0])
    plain = s.add(trimesh.Scene([trimesh.creation.icosphere(1)]))
    assert len(plain) == 1 and plain[0].material.shader == "normal"


def test_python_scene_without_lights_gets_the_gltf_rig():
    """No camera and no lights: the fitted camera and the glTF default rig (pbr needs the
    brighter one: its Lambert lobe has a 1/π); the box is lit, not black."""
    s = rz.Scene(width=48, height=32)
    s.add(_two_node_scene())
    f = rz.render(s)
    assert any("glTF default rig" in n for n in f.stats["defaults"])
    assert f.to_uint8().max() > 100          # the background is black


def test_read_only_trimesh_arrays_and_bad_input():
    """Read-only vertex and face arrays go through; a Scene without triangles is one line."""
    sc = _two_node_scene()
    for g in sc.geometry.values():
        g.vertices.flags.writeable = False
    s = rz.Scene(width=16, height=16)
    assert len(s.add(sc)) == 2
    rz.render(s)
    empty = trimesh.Scene([trimesh.PointCloud(np.zeros((3, 3)))])
    with pytest.raises(rz.SceneError, match=r"Scene\.add\(mesh\)"):
        s.add(empty)


def _textured_scene():
    """Three quads: two share one material (a JPEG texture), the third has its own material
    object equal to it (an equal copy of the image); one palette-image quad."""
    from PIL import Image
    rng = np.random.default_rng(3)
    jpg = Image.open(_jpeg(rng.integers(0, 256, (32, 48, 3), dtype=np.uint8)))
    copy = Image.open(_jpeg(np.asarray(jpg)))
    pal = Image.fromarray(rng.integers(0, 4, (8, 8), dtype=np.uint8), mode="P")
    pal.putpalette([255, 0, 0, 0, 255, 0, 0, 0, 255, 255, 255, 0] + [0] * 756)
    v = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], float)
    uv = [[0, 0], [1, 0], [1, 1], [0, 1]]
    shared = PBR(name="jpg", baseColorTexture=jpg, metallicFactor=0.0, roughnessFactor=0.6)
    mats = [shared, shared, PBR(name="jpg", baseColorTexture=copy, metallicFactor=0.0,
                                roughnessFactor=0.6),
            PBR(name="pal", baseColorTexture=pal, metallicFactor=0.0, roughnessFactor=0.6)]
    sc = trimesh.Scene()
    for i, m in enumerate(mats):
        q = trimesh.Trimesh(v, [[0, 1, 2], [0, 2, 3]], process=False,
                            visual=trimesh.visual.TextureVisuals(uv=uv, material=m))
        sc.add_geometry(q, node_name=f"q{i}",
                        transform=trimesh.transformations.translation_matrix([2.2 * i, 0, 0]))
    return sc


def _jpeg(a):
    import io

    from PIL import Image
    b = io.BytesIO()
    Image.fromarray(a).save(b, format="JPEG", quality=70)
    b.seek(0)
    return b


def test_trimesh_textures_are_not_re_encoded(tmp_path, monkeypatch):
    """Scene.add hands trimesh's exporter 1×1 stand-ins (the images are not encoded again: a
    JPEG re-encode also changed the pixels) and takes the images' own pixels: the textures,
    the material sharing and the frame are exactly those of the file loaded as a scene; the
    trimesh scene keeps its images."""
    from PIL import Image
    p = tmp_path / "quads.glb"
    _textured_scene().export(str(p))
    ref = rz.load_scene(str(p), overrides=["render.width=64", "render.height=24"])
    tm = trimesh.load(str(p))
    before = {n: g.visual.material.baseColorTexture for n, g in tm.geometry.items()}
    saved = []
    real_save = Image.Image.save
    monkeypatch.setattr(Image.Image, "save", lambda im, *a, **k: (saved.append(im.size),
                                                                  real_save(im, *a, **k))[1])
    s = rz.Scene(width=64, height=24)
    objs = s.add(tm, name="q")
    monkeypatch.undo()
    assert saved and set(saved) == {(1, 1)}
    assert {n: g.visual.material.baseColorTexture for n, g in tm.geometry.items()} == before
    objs = sorted(objs, key=lambda o: o.name.split("/")[1])
    refs = sorted(ref.objects, key=lambda o: o.name.split("/")[1])
    assert [o.name.split("/")[1] for o in objs] == [o.name.split("/")[1] for o in refs]
    for o, r in zip(objs, refs):
        assert np.array_equal(o.material.texture._array, r.material.texture._array)
    share = [[a.material is b.material for b in objs] for a in objs]
    assert share == [[a.material is b.material for b in refs] for a in refs]
    s.camera, s.lights = ref.camera, ref.lights
    assert np.array_equal(rz.render(s).color, rz.render(ref).color)
