"""The on-disk cache of prepared assets (rasterizer.assets.asset_cache): exact round trips, textures and
mip chains answered from it in a later process, two processes writing at once, damaged entries
ignored and rebuilt, the size bound, a warm cache preparing a scene with nothing built, and
`raster cache info|clear`."""
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from rasterizer.assets import asset_cache as assetcache
from rasterizer.assets.textures import Texture
from rasterizer.core import env as _env
from rasterizer.core import memo

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture
def cache_dir(tmp_path, monkeypatch):
    monkeypatch.setattr(_env, "CACHE_DIR", str(tmp_path))
    monkeypatch.delenv("RASTER_ASSET_CACHE_BYTES", raising=False)
    memo.CACHE.clear()
    yield tmp_path / "assets"
    memo.CACHE.clear()


def _arrays(seed=0, n=1000):
    rng = np.random.default_rng(seed)
    return [rng.random((n, 3)).astype(np.float32), rng.integers(0, 9, (4, 2)).astype(np.int32),
            np.array([True, False]), np.float64(seed) * np.ones(()), np.zeros((0, 3), np.int64)]


def test_round_trip_is_exact_and_keys_follow_every_input(cache_dir):
    arrays = _arrays(1)
    name = assetcache.key("test", b"bytes", arrays[0], 0.5, None, ("a", 2))
    assert assetcache.load(name) is None
    assert assetcache.store(name, arrays)
    got = assetcache.load(name)
    assert all(a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()
               for a, b in zip(arrays, got))
    assert all(g.flags.writeable for g in got)
    others = {assetcache.key("test", b"bytez", arrays[0], 0.5, None, ("a", 2)),
              assetcache.key("test", b"bytes", arrays[0] + 1, 0.5, None, ("a", 2)),
              assetcache.key("test", b"bytes", arrays[0], 0.25, None, ("a", 2)),
              assetcache.key("other", b"bytes", arrays[0], 0.5, None, ("a", 2))}
    assert name not in others and len(others) == 4
    assert [p.name for p in cache_dir.iterdir() if p.name != ".lock"] == [name + ".asset"]


def test_a_texture_is_generated_once_then_read_back(cache_dir, monkeypatch):
    from rasterizer.assets import prep_kernels as prepkernels
    calls = []
    real = prepkernels.generate
    monkeypatch.setattr(prepkernels, "generate", lambda k, p: calls.append(k) or real(k, p))
    t = Texture(type="checker", params={"size": 24, "scale": 3})
    img, mips = t.image(), t.mips()
    assert calls == ["checker"] and assetcache.info()["entries"] == 2     # image + mip chain
    memo.CACHE.clear()
    t2 = Texture(type="checker", params={"size": 24, "scale": 3})
    assert np.array_equal(t2.image(), img) and calls == ["checker"]
    assert all(np.array_equal(a, b) for a, b in zip(t2.mips(), mips))
    memo.CACHE.clear()
    Texture(type="checker", params={"size": 24, "scale": 4}).image()     # other parameters
    assert calls == ["checker", "checker"]


def test_image_files_are_keyed_by_their_bytes(cache_dir, tmp_path):
    from PIL import Image
    path = tmp_path / "t.png"
    Image.fromarray(np.full((4, 4, 3), 200, np.uint8)).save(path)
    first = Texture(path).image()
    memo.CACHE.clear()
    Image.fromarray(np.full((4, 4, 3), 10, np.uint8)).save(path)          # same path, new bytes
    second = Texture(path).image()
    assert first[0, 0, 0] > 0.5 > second[0, 0, 0]


WARM_SCENE = """
render: {width: 64, height: 48, samples: 1}
camera: {eye: [0, 1, 5], target: [0, 0, 0], fov: 45}
lights: {ambient: 0.2, points: [{position: [2, 3, 4], intensity: 20}]}
textures:
  heights: {type: noise, size: 40, scale: 4, seed: 1, filter: bilinear}
  bumps: {type: noise, size: 33, scale: 3, filter: trilinear}
  leaves: {type: leaf, size: 32, filter: trilinear}
materials:
  rock: {shader: blinn_phong, color: [0.6, 0.5, 0.4],
         displacement: {texture: heights, scale: 0.1, mode: geometry, subdivisions: 1}}
  rough: {shader: blinn_phong, color: [0.7, 0.55, 0.35], bump: {texture: bumps, height_scale: 0.1}}
  leaf: {shader: blinn_phong, color: leaves, alpha_mode: blend}
objects:
  - {name: rock, primitive: {type: uv_sphere, radius: 1, segments: 12, rings: 6}, material: rock}
  - {name: ball, primitive: {type: uv_sphere, radius: 0.5}, transform: {translate: [1.5, 0, 0]},
     material: rough}
  - {name: leaves, primitive: {type: plane, size: 2}, material: leaf}
"""


def _prepared_bytes(ps):
    arrays = [ps.positions, ps.faces, ps.normals, ps.face_normals, ps.uvs, ps.tangents, ps.uvlen]
    for plan in ps.plans:
        for t in (plan.texture, plan.alpha, plan.bump.height if plan.bump else None):
            if t is not None:
                arrays += [t.data, t.levels]
    return [None if a is None else (a.dtype.str, a.shape, a.tobytes()) for a in arrays], ps.stats


def test_a_warm_cache_prepares_a_scene_without_building_anything(cache_dir, tmp_path, monkeypatch):
    """With the cache warm, preparing a scene with geometry displacement, a bump map (tangent
    frames, |dP/du|) and an alpha-blended texture runs no generator, mip chain, tessellation,
    tangent frame or |dP/du|, nor the face normals of those objects: packed chains and prepared
    objects come from the cache, and every prepared array and count is the one made without a cache."""
    import rasterizer as rz
    from rasterizer.assets import prep_kernels
    from rasterizer.prepare import objects, prepared, tangent_kernels, tess_kernels
    path = tmp_path / "warm.yaml"
    path.write_text(WARM_SCENE)
    monkeypatch.setenv("RASTER_ASSET_CACHE_BYTES", "0")
    without = _prepared_bytes(prepared.prepare(rz.load_scene(path)))
    monkeypatch.delenv("RASTER_ASSET_CACHE_BYTES")
    memo.CACHE.clear()
    cold = _prepared_bytes(prepared.prepare(rz.load_scene(path)))
    assert cold == without and cold[1]["tessellated_triangles"] > 0
    assert assetcache.info()["entries"] >= 6

    def boom(*a, **k):
        raise AssertionError("built with a warm cache")
    for mod, name in [(prep_kernels, "packed_mips"), (prep_kernels, "packed_procedural"),
                      (prep_kernels, "build_mips"), (prep_kernels, "generate"),
                      (tess_kernels, "subdivide"), (tess_kernels, "displace"),
                      (tangent_kernels, "compute_tangents"), (objects, "uv_lengths")]:
        monkeypatch.setattr(mod, name, boom)
    normals = []
    real = objects.face_normals_of
    monkeypatch.setattr(objects, "face_normals_of", lambda p, f: normals.append(len(f)) or real(p, f))
    memo.CACHE.clear()
    assert _prepared_bytes(prepared.prepare(rz.load_scene(path))) == without
    assert normals == [2]          # only the plane's (an object without real work is not cached)


WRITER = """
import sys, numpy as np
from rasterizer.assets import asset_cache as assetcache
seed, rounds, through = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3] == "through"
assetcache.WRITE_THROUGH_BYTES = 1 << 16
bad = 0
for r in range(rounds):
    for k in range(4):                       # the same 4 names in both processes
        arrays = [np.full((20000, 3), k, np.float32), np.arange(k + 1)]
        name = assetcache.key("race", k)
        if through:                          # made inside the entry's file (fetch_into)
            def make(alloc):
                big = alloc(60000, np.float32)
                big[:] = k
                return [big, np.arange(k + 1)]
            got = assetcache.fetch_into(name, make)
            got[0] = got[0].reshape(20000, 3)
            bad += not (np.array_equal(got[0], arrays[0]) and np.array_equal(got[1], arrays[1]))
            continue
        got = assetcache.load(name)
        if got is not None and not (np.array_equal(got[0], arrays[0]) and
                                    np.array_equal(got[1], arrays[1])):
            bad += 1
        assetcache.store(name, arrays)
print(bad)
"""


@pytest.mark.parametrize("how", ["store", "through"])
def test_two_processes_filling_the_cache_at_once(tmp_path, how):
    env = dict(os.environ, PYTHONPATH=str(ROOT), NUMBA_CACHE_DIR=str(tmp_path))
    env.pop("RASTER_ASSET_CACHE_BYTES", None)
    procs = [subprocess.Popen([sys.executable, "-c", WRITER, str(s), "15", how], env=env,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for s in range(2)]
    outs = [p.communicate(timeout=120) for p in procs]
    assert [p.returncode for p in procs] == [0, 0], [o[1][-800:] for o in outs]
    assert [o[0].split() for o in outs] == [["0"], ["0"]]     # every read whole and right
    names = sorted(p.name for p in (tmp_path / "assets").iterdir())
    assert names == [".lock"] + sorted(assetcache.key("race", k) + ".asset" for k in range(4))


@pytest.mark.parametrize("damage", ["truncate", "garbage", "empty", "header"])
def test_a_damaged_entry_is_a_miss_and_is_rebuilt(cache_dir, damage):
    t = Texture(type="noise", params={"size": 16, "seed": 2})
    want = t.image().copy()
    name = assetcache.key("image", *t._procedural_key())
    path = cache_dir / f"{name}.asset"
    data = path.read_bytes()
    path.write_bytes({"truncate": data[:len(data) - 100], "garbage": os.urandom(len(data)),
                      "empty": b"", "header": data.replace(b'"bytes"', b'"bytez"')}[damage])
    assert assetcache.load(name) is None
    memo.CACHE.clear()
    again = Texture(type="noise", params={"size": 16, "seed": 2}).image()
    assert again.tobytes() == want.tobytes()
    assert assetcache.load(name)[0].tobytes() == want.tobytes()        # replaced by a good one


def test_an_unwritable_cache_is_no_error(tmp_path, monkeypatch):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    monkeypatch.setattr(_env, "CACHE_DIR", str(blocker))      # assets/ cannot be made under it
    memo.CACHE.clear()
    assert not assetcache.store("x", _arrays())
    assert Texture(type="checker", params={"size": 8}).image().shape == (8, 8, 3)
    memo.CACHE.clear()


def test_the_size_bound_evicts_least_recently_used(cache_dir, monkeypatch):
    one = sum(a.nbytes for a in _arrays(0))
    monkeypatch.setenv("RASTER_ASSET_CACHE_BYTES", str(int(3.5 * (one + 1024))))
    names = [assetcache.key("bound", i) for i in range(6)]
    for i in range(3):
        assert assetcache.store(names[i], _arrays(i))
    os.utime(cache_dir / f"{names[0]}.asset", ns=(1, 1))    # make 0 the oldest ...
    os.utime(cache_dir / f"{names[1]}.asset", ns=(2, 2))
    assert assetcache.load(names[0]) is not None            # ... then use it: now 1 is the oldest
    assert assetcache.store(names[3], _arrays(3))
    have = {n for n in names if (cache_dir / f"{n}.asset").exists()}
    assert have == {names[0], names[2], names[3]}
    info = assetcache.info()
    assert info["entries"] == 3 and info["bytes"] <= info["limit"]
    monkeypatch.setenv("RASTER_ASSET_CACHE_BYTES", str(one // 2))      # larger than the bound
    assert not assetcache.store(names[4], _arrays(4))
    monkeypatch.setenv("RASTER_ASSET_CACHE_BYTES", "0")                # off
    assert assetcache.load(names[0]) is None and not assetcache.store(names[5], _arrays(5))


def test_cache_info_and_clear_commands(tmp_path):
    env = dict(os.environ, PYTHONPATH=str(ROOT), NUMBA_CACHE_DIR=str(tmp_path))
    env.pop("RASTER_ASSET_CACHE_BYTES", None)
    code = ("from rasterizer.assets import asset_cache as assetcache; import numpy as np; "
            "[assetcache.store(assetcache.key('cli', i), [np.zeros(1000)]) for i in range(3)]")
    subprocess.run([sys.executable, "-c", code], env=env, check=True)

    def raster(*args):
        return subprocess.run([sys.executable, "-m", "cli.main", "cache", *args], env=env,
                              capture_output=True, text=True)
    info = raster("info", "--json")
    assert info.returncode == 0, info.stderr
    got = json.loads(info.stdout)
    assert got["assets"]["entries"] == 3 and got["assets"]["bytes"] > 3 * 8000
    assert got["assets"]["folder"] == str(tmp_path / "assets")
    text = raster("info").stdout
    assert text.startswith("assets:  3 entries") and str(tmp_path / "assets") in text
    cleared = raster("clear")
    assert cleared.returncode == 0 and "removed 3 asset entries" in cleared.stdout
    assert json.loads(raster("info", "--json").stdout)["assets"]["entries"] == 0
    bad = raster("wipe")
    assert bad.returncode == 2 and "wipe" in bad.stderr


def _packed(tex_params):
    from rasterizer.prepare.prepared import pack_texture
    memo.CACHE.clear()
    p = pack_texture(Texture(type="checker", params=dict(tex_params)), True)
    return p.data, p.levels


def _folder_names(folder):
    return sorted(p.name for p in folder.iterdir()) if folder.is_dir() else []


def test_a_big_chain_is_made_inside_its_entry(cache_dir, monkeypatch):
    """A chain of WRITE_THROUGH_BYTES or more is built inside its entry's file: the entry then
    holds the same bytes as without a cache, reads back equal in a later fetch, and the caller's
    arrays are copy-on-write (writing them changes neither the file nor a later read)."""
    params = {"size": 64, "scale": 4}
    monkeypatch.setenv("RASTER_ASSET_CACHE_BYTES", "0")
    want = [a.tobytes() for a in _packed(params)]
    monkeypatch.delenv("RASTER_ASSET_CACHE_BYTES")
    monkeypatch.setattr(assetcache, "WRITE_THROUGH_BYTES", 1 << 12)        # 64^2 RGB chain: 64 KiB
    made = []
    real = assetcache._Through.alloc
    monkeypatch.setattr(assetcache._Through, "alloc",
                        lambda self, n, dt: made.append(n) or real(self, n, dt))
    data, levels = _packed(params)
    assert made and [data.tobytes(), levels.tobytes()] == want
    [entry] = [n for n in _folder_names(cache_dir) if n != ".lock"]       # no temporary file left
    name = entry[:-len(".asset")]
    data[:] = -1.0                                           # the caller's copy-on-write views
    assert [a.tobytes() for a in assetcache.load(name)] == want
    made.clear()
    again = _packed(params)
    assert not made and [a.tobytes() for a in again] == want              # a hit: nothing built


@pytest.mark.parametrize("case", ["over the bound", "unwritable", "make fails"])
def test_a_chain_made_in_place_that_cannot_be_kept(cache_dir, tmp_path, monkeypatch, case):
    """Over the size bound, with an unwritable folder, or when making it fails, a written-through
    chain leaves no file behind (and no error, but make()'s own)."""
    params = {"size": 64, "scale": 4}
    monkeypatch.setattr(assetcache, "WRITE_THROUGH_BYTES", 1 << 12)
    monkeypatch.setenv("RASTER_ASSET_CACHE_BYTES", "0")
    want = [a.tobytes() for a in _packed(params)]
    monkeypatch.delenv("RASTER_ASSET_CACHE_BYTES")
    if case == "over the bound":
        monkeypatch.setenv("RASTER_ASSET_CACHE_BYTES", "66000")      # the 65 532-byte chain fits, its entry not
        assert [a.tobytes() for a in _packed(params)] == want
        assert _folder_names(cache_dir) in ([], [".lock"])
    elif case == "unwritable":
        blocker = tmp_path / "file"
        blocker.write_text("x")
        monkeypatch.setattr(_env, "CACHE_DIR", str(blocker))
        assert [a.tobytes() for a in _packed(params)] == want
    else:
        def make(alloc):
            alloc(1 << 12, np.float32)[:] = 1
            raise KeyError("inside make")
        with pytest.raises(KeyError, match="inside make"):
            assetcache.fetch_into(assetcache.key("fails"), make)
        assert _folder_names(cache_dir) == []


def test_a_full_disk_makes_the_chain_in_memory(cache_dir, monkeypatch):
    """When the entry's blocks cannot be reserved (a full disk), the chain is made in memory as
    without a cache, and no file is left behind."""
    params = {"size": 64, "scale": 4}
    monkeypatch.setattr(assetcache, "WRITE_THROUGH_BYTES", 1 << 12)
    monkeypatch.setenv("RASTER_ASSET_CACHE_BYTES", "0")
    want = [a.tobytes() for a in _packed(params)]
    monkeypatch.delenv("RASTER_ASSET_CACHE_BYTES")

    def full(fd, off, n):
        raise OSError(28, "No space left on device")
    monkeypatch.setattr(os, "posix_fallocate", full)
    monkeypatch.setattr(assetcache, "store", lambda name, arrays: False)     # nor by store()
    assert [a.tobytes() for a in _packed(params)] == want
    assert _folder_names(cache_dir) == []
