"""Decoded and generated assets are cached per process (rasterizer.core.memo): the second scene that
uses a file or a procedural texture gets it without parsing or generating again, always as its
own copy, and an edited file is read again."""
import os

import numpy as np
import pytest

import rasterizer
from rasterizer.core import memo
from rasterizer.assets.mesh_files import load_mesh
from rasterizer.assets.textures import Texture

OBJ = "v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 0 1\nf 1/1 2/2 3/3\n"


@pytest.fixture(autouse=True)
def fresh_cache(monkeypatch):
    monkeypatch.setattr(memo, "CACHE", memo.ByteLRU(64 << 20))
    yield


def test_mesh_parsed_once_and_copied(tmp_path):
    p = tmp_path / "t.obj"
    p.write_text(OBJ)
    a = load_mesh(p)
    b = load_mesh(p)
    assert memo.CACHE.hits == 1 and memo.CACHE.misses == 1
    assert np.array_equal(a.positions, b.positions) and a.positions is not b.positions
    a.positions[0] = 7                      # a scene changing its mesh never reaches another's
    assert load_mesh(p).positions[0].tolist() == [0, 0, 0]


def test_edited_file_is_read_again(tmp_path):
    p = tmp_path / "t.obj"
    p.write_text(OBJ)
    load_mesh(p)
    p.write_text(OBJ.replace("v 1 0 0", "v 2 0 0"))
    st = p.stat()
    os.utime(p, ns=(st.st_atime_ns, st.st_mtime_ns + 1_000_000))   # a new mtime, as an edit makes
    assert load_mesh(p).positions[1].tolist() == [2, 0, 0]


def test_procedural_texture_and_mips_generated_once():
    def tex():
        return Texture(type="checker", params={"size": 64, "scale": 4}, filter="trilinear")
    a, b = tex(), tex()
    ia, ib = a.image(), b.image()
    assert np.array_equal(ia, ib) and ia is not ib
    ma, mb = a.mips(), b.mips()
    assert len(ma) == 7 and all(np.array_equal(x, y) and x is not y for x, y in zip(ma, mb))
    assert memo.CACHE.hits == 2
    c = Texture(type="checker", params={"size": 64, "scale": 5})
    assert not np.array_equal(c.image(), ia)        # other parameters, other entry


def test_limit_and_off_switch():
    lru = memo.ByteLRU(100)
    lru.put("a", 1, 60)
    lru.put("b", 2, 60)                             # evicts a
    assert lru.get("a") is None and lru.get("b") == 2 and lru.nbytes == 60
    lru.put("huge", 3, 101)                         # larger than the limit: not kept
    assert lru.get("huge") is None
    memo.CACHE = memo.ByteLRU(0)
    calls = []
    assert memo.cached(("k",), lambda: calls.append(1) or 5, lambda v: v, lambda v: 8) == 5
    assert memo.cached(("k",), lambda: calls.append(1) or 5, lambda v: v, lambda v: 8) == 5
    assert len(calls) == 2


def test_renders_equal_with_and_without_the_cache():
    d = {"render": {"width": 48, "height": 32},
         "textures": {"c": {"type": "checker", "size": 32, "filter": "trilinear"}},
         "objects": [{"primitive": {"type": "plane", "size": 4},
                      "transform": {"rotate": [60, 0, 0]},
                      "material": {"shader": "color", "color": "c"}}],
         "camera": {"eye": [0, 1, 4]}}
    first = rasterizer.render(rasterizer.load_scene(d)).color.copy()
    again = rasterizer.render(rasterizer.load_scene(d)).color
    assert memo.CACHE.hits >= 1 and np.array_equal(first, again)
