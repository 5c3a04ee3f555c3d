"""Hostile glTF JSON: any value of any JSON type at any key of a valid file, and node trees that
are not trees. Loading such a file either works or raises one SceneError that names the file
and the JSON path; never another exception (which the CLI would report as an internal error),
never a numba error. The files are written here (tests/gltf_builder.py); nothing is rendered."""
import copy
import json
import math
import subprocess
import sys

import struct

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import rasterizer as rz
from gltf_builder import QUAD, Gltf


def _rich_doc():
    """A file that uses every part of the reader: textures with a sampler and a texture
    transform, a normal / occlusion / emissive map, a node tree with TRS and a matrix, a
    camera, the three KHR_lights_punctual types, a sparse accessor."""
    g = Gltf()
    img = g.image(np.array([[[255, 0, 0, 255], [0, 255, 0, 128]]], np.uint8))
    t = g.texture(img, {"magFilter": 9729, "minFilter": 9987, "wrapS": 10497, "wrapT": 33071})
    m = g.material(
        pbrMetallicRoughness={"baseColorFactor": [1, 0.5, 0.5, 1], "metallicFactor": 0.2,
                              "roughnessFactor": 0.7,
                              "baseColorTexture": {"index": t, "extensions": {
                                  "KHR_texture_transform": {"offset": [0.1, 0], "rotation": 0.1,
                                                            "scale": [2, 2]}}},
                              "metallicRoughnessTexture": {"index": t}},
        normalTexture={"index": t, "scale": 0.5}, occlusionTexture={"index": t, "strength": 0.5},
        emissiveTexture={"index": t}, emissiveFactor=[0.1, 0.1, 0.1], alphaMode="MASK",
        alphaCutoff=0.4, doubleSided=True,
        extensions={"KHR_materials_emissive_strength": {"emissiveStrength": 2.0}})
    mesh = g.mesh([dict(QUAD, material=m), dict(QUAD, colors=[[1, 0, 0]] * 4)])
    child = g.node(root=False, mesh=mesh, translation=[0, 0, -1], rotation=[0, 0, 0, 1],
                   scale=[1, 2, 1])
    g.node(mesh=mesh, children=[child], matrix=[1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1])
    cam = g.camera(type="perspective", perspective={"yfov": 0.8, "znear": 0.1, "zfar": 50,
                                                     "aspectRatio": 1.5})
    g.node(camera=cam, translation=[0, 0, 6], name="cam")
    for light in ({"type": "point", "color": [1, 0.5, 0.2], "intensity": 20, "range": 9},
                  {"type": "spot", "intensity": 30, "spot": {"innerConeAngle": 0.2,
                                                             "outerConeAngle": 0.6}},
                  {"type": "directional", "intensity": 2}):
        g.node(extensions={"KHR_lights_punctual": {"light": g.light(**light)}},
               translation=[0, 3, 3])
    acc = g.doc["accessors"][g.doc["meshes"][0]["primitives"][0]["attributes"]["POSITION"]]
    acc["sparse"] = {"count": 1,
                     "indices": {"bufferView": g._view(np.array([2], np.uint32).tobytes()),
                                 "componentType": 5125},
                     "values": {"bufferView": g._view(np.array([1, 1, 0.5], np.float32).tobytes())}}
    return g


def _pack(doc, binary, path):
    """A GLB of exactly this JSON (buffers included, unlike Gltf.write_glb) and binary chunk."""
    js = json.dumps(doc).encode()
    js += b" " * (-len(js) % 4)
    binary = bytes(binary) + b"\0" * (-len(binary) % 4)
    body = struct.pack("<II", len(js), 0x4E4F534A) + js + \
        struct.pack("<II", len(binary), 0x004E4942) + binary
    path.write_bytes(struct.pack("<III", 0x46546C67, 2, 12 + len(body)) + body)
    return path


def _sites(doc, path=()):
    """Every (container, key) pair of the JSON tree, in a fixed order."""
    items = doc.items() if isinstance(doc, dict) else enumerate(doc)
    for k, v in items:
        yield path + (k,)
        if isinstance(v, (dict, list)):
            yield from _sites(v, path + (k,))


def _set(doc, path, value):
    node = doc
    for k in path[:-1]:
        node = node[k]
    if value is _DELETE:
        del node[path[-1]]
    else:
        node[path[-1]] = value


_DELETE = object()
_JSON = st.recursive(
    st.none() | st.booleans() | st.integers(-2**70, 2**70) | st.sampled_from(
        [0, 1, -1, 2, 3, 4, 5, 6, 7, 5121, 5123, 5125, 5126, 9728, 9987, 10497, 33071, 2**31,
         2**64, 10**400, -10**400]) | st.floats(allow_nan=True, allow_infinity=True) | st.text(max_size=6)
    | st.sampled_from(["SCALAR", "VEC3", "VEC4", "MAT4", "BLEND", "MASK", "spot", "point",
                       "perspective", "orthographic", "data:,", "x.bin"]),
    lambda inner: st.lists(inner, max_size=5) | st.dictionaries(st.text(max_size=4), inner,
                                                                max_size=3),
    max_leaves=8)


def _check_one_line(path, e):
    msg = str(e)
    assert path.name in msg and "\n" not in msg, msg


@pytest.fixture(scope="module")
def rich(tmp_path_factory):
    d = tmp_path_factory.mktemp("hostile")
    g = _rich_doc()
    glb = g.write_glb(d / "rich.glb")
    rz.load_scene(str(glb))                 # the unmutated file loads
    return d, g


@settings(max_examples=250, deadline=None, suppress_health_check=list(HealthCheck))
@given(data=st.data())
def test_any_value_at_any_key(rich, data):
    """1-3 keys of the rich file get any JSON value (or are deleted): load_scene works or
    raises one SceneError naming the file."""
    d, g = rich
    doc = copy.deepcopy(g.doc)
    sites = list(_sites(doc))
    for _ in range(data.draw(st.integers(1, 3))):
        sites = list(_sites(doc))
        if not sites:
            break
        site = sites[data.draw(st.integers(0, len(sites) - 1))]
        _set(doc, site, data.draw(st.just(_DELETE) | _JSON))
    path = _pack(doc, g.bin, d / "m.glb")
    try:
        rz.load_scene(str(path))
    except rz.SceneError as e:
        _check_one_line(path, e)


def _tree(nodes, roots):
    g = Gltf()
    mesh = g.mesh([QUAD])
    g.doc["nodes"] = [dict(n, mesh=mesh) for n in nodes]
    g.doc["scenes"] = [{"nodes": roots}]
    return g


@pytest.mark.parametrize("nodes, roots, message", [
    ([{"children": [1]}, {"children": [0]}], [0], r"nodes\[[01]\]: the node tree has a cycle"),
    ([{"children": [0]}], [0], r"nodes\[[01]\]: the node tree has a cycle"),
    ([{"children": [1]}, {}], [0, 1], r"nodes\[1\] is a root of scenes\[0\] and a child of "
                                      r"nodes\[0\]"),
    ([{"children": [2]}, {"children": [2]}, {}], [0, 1],
     r"nodes\[2\] is a child of both nodes\[0\] and nodes\[1\]"),
    ([{"children": [1, 1]}, {}], [0], r"nodes\[1\] is a child of both nodes\[0\] and nodes\[0\]"),
    ([{"children": 1}], [0], r"nodes\[0\]\.children: expected a list of node indices"),
    ([{}], "0", r"scenes\[0\]\.nodes: expected a list of node indices"),
])
def test_node_trees_that_are_not_trees(tmp_path, nodes, roots, message):
    """glTF's node hierarchy must be a set of disjoint strict trees; each way of breaking it
    gets its own message (not all of them 'a cycle')."""
    path = _tree(nodes, roots).write_glb(tmp_path / "t.glb")
    with pytest.raises(rz.SceneError, match=message) as e:
        rz.load_scene(str(path))
    _check_one_line(path, e.value)


def test_a_deep_chain_is_a_tree(tmp_path):
    """A 5,000-node chain (legal glTF) loads: its world matrix is the product of the chain."""
    n = 5000
    nodes = [{"children": [i + 1], "translation": [0.001, 0, 0]} for i in range(n)] + [{}]
    g = _tree(nodes, [0])
    for nd in g.doc["nodes"][:-1]:
        del nd["mesh"]
    s = rz.load_scene(str(g.write_glb(tmp_path / "deep.glb")))
    (obj,) = s.objects
    assert np.allclose(obj.model[:3, 3], [n * 0.001, 0, 0])


@pytest.mark.parametrize("light, message", [
    ({"type": "point", "intensity": -5}, r"lights\[0\]\.intensity: -5: .*>= 0"),
    ({"type": "point", "intensity": "x"}, r"lights\[0\]\.intensity: 'x': .*>= 0"),
    ({"type": "point", "intensity": math.inf}, r"lights\[0\]\.intensity: inf"),
    ({"type": "point", "color": "red"}, r"lights\[0\]\.color: 'red': expected 3 finite numbers"),
    ({"type": "point", "color": [math.nan, 1, 1]}, r"lights\[0\]\.color: .*3 finite numbers"),
    ({"type": "spot", "spot": [1, 2]}, r"lights\[0\]\.spot: expected an object"),
    ({"type": "spot", "spot": {"innerConeAngle": 0.9, "outerConeAngle": 0.5}},
     r"lights\[0\]\.spot: innerConeAngle 0\.9 must be >= 0 and < outerConeAngle 0\.5"),
    ({"type": "spot", "spot": {"outerConeAngle": -0.5}},
     r"lights\[0\]\.spot\.outerConeAngle: -0\.5: expected an angle > 0"),
    ({"type": "spot", "spot": {"innerConeAngle": "wide"}},
     r"lights\[0\]\.spot\.innerConeAngle: 'wide': expected an angle >= 0"),
    ({"type": "point", "range": "far"}, r"lights\[0\]\.range: 'far': expected a number > 0"),
    (7, r"lights\[0\]: expected an object"),
])
def test_bad_lights_name_the_key(tmp_path, light, message):
    g = Gltf()
    g.node(mesh=g.mesh([QUAD]))
    g.node(extensions={"KHR_lights_punctual": {"light": g.light(type="point")}})
    g.doc["extensions"]["KHR_lights_punctual"]["lights"][0] = light
    path = g.write_glb(tmp_path / "light.glb")
    with pytest.raises(rz.SceneError, match=r"extensions\.KHR_lights_punctual\." + message) as e:
        rz.load_scene(str(path))
    _check_one_line(path, e.value)


@pytest.mark.parametrize("mutate, message", [
    (lambda d: d["nodes"][0].update(matrix=["a"] * 16), r"nodes\[0\]\.matrix: .*expected 16 finite"),
    (lambda d: d["nodes"][0].update(translation="abc"), r"nodes\[0\]: translation, rotation"),
    (lambda d: (d.update(extensions=[1]),
                d["nodes"].append({"extensions": {"KHR_lights_punctual": {"light": 0}}}),
                d["scenes"][0]["nodes"].append(len(d["nodes"]) - 1)),
     r"extensions: expected an object"),
    (lambda d: d["meshes"][0].update(primitives=3), r"meshes\[0\]\.primitives: expected a list"),
    (lambda d: d["meshes"][0]["primitives"][0].update(attributes=[1]),
     r"meshes\[0\]\.primitives\[0\]\.attributes: expected an object"),
    (lambda d: d["bufferViews"][0].update(byteOffset="0"), r"bufferViews\[0\]\.byteOffset: '0'"),
    (lambda d: d["accessors"][0].update(byteOffset=1.5), r"accessors\[0\]\.byteOffset: 1\.5"),
    (lambda d: d["bufferViews"][0].update(byteStride="4"), r"bufferViews\[0\]\.byteStride: '4'"),
    (lambda d: d["buffers"][0].update(byteLength=-5), r"buffers\[0\]\.byteLength: -5"),
    (lambda d: d.update(materials=[{"pbrMetallicRoughness": {"baseColorFactor": "red"}}]),
     r"materials\[0\]\.baseColorFactor: expected 4 finite number"),
    (lambda d: d.update(materials=[5]), r"materials\[0\]: expected an object"),
    # JSON integers of 400 digits: float() of them overflows, so they are not finite numbers
    (lambda d: d["nodes"][0].update(translation=[10 ** 400, 0, 0]),
     r"nodes\[0\]: translation, rotation, scale must be 3, 4 and 3 finite numbers"),
    (lambda d: d.update(materials=[{"pbrMetallicRoughness": {"metallicFactor": -10 ** 400}}]),
     r"materials\[0\]\.metallicFactor: expected 1 finite number"),
])
def test_wrong_types_name_the_key(tmp_path, mutate, message):
    """The sites the fuzz test above found first, each with its exact message; the CLI exits 2
    with it and writes nothing."""
    g = Gltf()
    g.node(mesh=g.mesh([QUAD]))
    g.doc["buffers"] = [{"byteLength": len(g.bin)}]
    mutate(g.doc)
    path = _pack(g.doc, g.bin, tmp_path / "bad.glb")
    with pytest.raises(rz.SceneError, match=message) as e:
        rz.load_scene(str(path))
    _check_one_line(path, e.value)
    if message.startswith(r"nodes\[0\]\.matrix"):
        out = subprocess.run([sys.executable, "-m", "cli.main", "render", str(path), "-o",
                              str(tmp_path / "x.png")], capture_output=True, text=True)
        assert out.returncode == 2 and "Traceback" not in out.stderr, out.stderr
        assert "internal error" not in out.stderr and not (tmp_path / "x.png").exists()
