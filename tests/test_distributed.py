"""Distributed rendering (raster_dask, cli/dist.py): scene bundles rebuilt without the original
files, and a 2-worker LocalCluster on 127.0.0.1 shared by the module — batch outputs bit-identical
to in-process renders, a worker killed by PID mid-batch, --shard, --resume, a failing scene,
Ctrl-C, turntable / golden check / accuracy on the cluster, no Dask import without the flags.

The CLI runs as a subprocess against the module's scheduler (--scheduler), as it would against a
remote cluster; one test starts its own embedded cluster (--workers 2). Scenes are tiny.
"""
import glob
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from cli.main import cli

REPO = Path(__file__).resolve().parents[1]

SCENE = """\
render: {{width: {w}, height: {h}, samples: {spp}}}
camera: {{eye: [0, 0, 4], target: [0, 0, 0], fov: 45}}
lights:
  ambient: 0.2
  points:
    - {{position: [2, 3, 4], intensity: 20}}
materials:
  m: {{shader: blinn_phong, color: [{r}, 0.3, 0.2], ks: 0.5, shininess: 30}}
objects:
  - name: ball
    primitive: {{type: uv_sphere, radius: 1, segments: {seg}, rings: {ring}}}
    material: m
"""

BROKEN = "objects:\n  - primitive: {type: cube}\n    material: {shader: phong}\n"

OBJ = """\
mtllib quad.mtl
v -1 -1 0
v 1 -1 0
v 1 1 0
v -1 1 0
vt 0 0
vt 1 0
vt 1 1
vt 0 1
vn 0 0 1
usemtl skin
f 1/1/1 2/2/1 3/3/1
f 1/1/1 3/3/1 4/4/1
"""

MESH_SCENE = """\
render: {width: 40, height: 30}
camera: {eye: [0, 0, 4], target: [0, 0, 0], fov: 45}
lights: {ambient: 0.2, points: [{position: [2, 3, 4], intensity: 20}]}
textures:
  tex: {file: maps/checks.png, filter: nearest}
materials:
  m: {shader: blinn_phong, color: tex, ks: 0.2, shininess: 10}
objects:
  - {name: quad, mesh: meshes/quad.obj, material: m}
  - {name: blob, mesh: meshes/blob.gltf, transform: {scale: 0.4, translate: [0.5, 0, 0.5]}}
"""


def env():
    e = dict(os.environ)
    e["PYTHONPATH"] = str(REPO) + os.pathsep + e.get("PYTHONPATH", "")
    e["RASTER_PRECOMPILE"] = "0"
    e.pop("RASTER_SCHEDULER", None)
    return e


def raster(*args, cwd, timeout=120, **kw):
    """The CLI in a subprocess (as a user or a CI job runs it)."""
    return subprocess.run([sys.executable, "-m", "cli.main", *map(str, args)], cwd=cwd,
                          env=env(), capture_output=True, text=True, timeout=timeout, **kw)


def raster_in_process(*args):
    return CliRunner().invoke(cli, [str(a) for a in args], catch_exceptions=False)


def write_scenes(folder: Path, n: int, size=(32, 24), spp=1, seg=16, ring=8, prefix="s"):
    folder.mkdir(parents=True, exist_ok=True)
    out = []
    for i in range(n):
        p = folder / f"{prefix}{i:02d}.yaml"
        p.write_text(SCENE.format(w=size[0], h=size[1], spp=spp, r=round(0.1 + 0.8 * i / max(1, n), 3),
                                  seg=seg, ring=ring))
        out.append(p)
    return out


def pngs(folder: Path) -> dict:
    return {p.name: p.read_bytes() for p in sorted(Path(folder).glob("*.png"))}


def leftovers(folder: Path) -> list:
    """Anything in an output folder that is not a finished PNG or the manifest."""
    return sorted(p.name for p in Path(folder).iterdir()
                  if not (p.suffix == ".png" and not p.name.startswith("."))
                  and p.name != ".raster-manifest.json")


@pytest.fixture(scope="module")
def cluster():
    """2 single-threaded worker processes on 127.0.0.1 for the whole module (closed after)."""
    from distributed import Client

    from raster_dask.cluster import local_cluster
    c = local_cluster(2)
    client = Client(c, set_as_default=False, timeout=60)
    client.wait_for_workers(2, timeout=60)
    yield c, client
    client.close(timeout=20)
    c.close(timeout=20)


# ----------------------------------------------------------------------------- bundles

def _mesh_scene(tmp_path: Path) -> Path:
    import trimesh
    from PIL import Image
    d = tmp_path / "proj"
    (d / "meshes").mkdir(parents=True)
    (d / "maps").mkdir()
    (d / "meshes" / "quad.obj").write_text(OBJ)
    (d / "meshes" / "quad.mtl").write_text("newmtl skin\nKd 1 1 1\nmap_Kd ../maps/skin.png\n")
    rgb = np.zeros((8, 8, 3), np.uint8)
    rgb[::2, ::2] = (250, 40, 40)
    Image.fromarray(rgb).save(d / "maps" / "checks.png")
    Image.fromarray(rgb[::-1]).save(d / "maps" / "skin.png")
    files = trimesh.exchange.gltf.export_gltf(trimesh.creation.icosphere(subdivisions=1))
    for name, data in files.items():
        (d / "meshes" / ("blob.gltf" if name.endswith(".gltf") else name)).write_bytes(data)
    (d / "scene.yaml").write_text(MESH_SCENE)
    return d / "scene.yaml"


def test_bundle_carries_every_file_and_renders_without_the_originals(tmp_path):
    import rasterizer
    from rasterizer.scene import bundle
    scene_path = _mesh_scene(tmp_path)
    sc = rasterizer.load_scene(scene_path)
    want = rasterizer.Renderer(sc).render(threads=1).color
    b, local = bundle.bundle_scene(sc)
    kinds = sorted(Path(rel).suffix for rel, _ in b.files)
    assert kinds == [".bin", ".bin", ".gltf", ".mtl", ".obj", ".png", ".png"], b.files
    assert b.data["objects"][0]["mesh"] != "meshes/quad.obj"       # rewritten into the bundle
    assert set(b.blobs()) == set(local) and b.nbytes == sum(p.stat().st_size for p in local.values())
    blobs = {sha: p.read_bytes() for sha, p in local.items()}
    shutil.rmtree(scene_path.parent)                                 # no shared file system
    store = tmp_path / "store"
    store.mkdir()
    for sha, data in blobs.items():
        (store / sha).write_bytes(data)
    rebuilt = bundle.materialize(b, tmp_path / "worker", lambda sha: store / sha)
    got = rasterizer.Renderer(rasterizer.load_scene(rebuilt)).render(threads=1).color
    assert np.array_equal(got, want)
    # the MTL's map sits where the OBJ's relative path expects it, above the mesh folder
    mtl = next(rel for rel, _ in b.files if rel.endswith(".mtl"))
    skin = next(rel for rel, _ in b.files if rel.endswith("skin.png"))
    assert (tmp_path / "worker" / Path(mtl).parent / "../maps/skin.png").resolve() == \
        (tmp_path / "worker" / skin).resolve()
    # the key follows content: same data and bytes, same key; one changed byte, another key
    assert bundle.scene_key(b) == bundle.scene_key(b)
    assert bundle.scene_key(b, ["camera.fov=30"]) != bundle.scene_key(b)


def test_bundle_from_the_checked_scene_reads_no_mesh_and_equals_the_loaded_ones(tmp_path,
                                                                             monkeypatch):
    """What a client sends is made without loading meshes (check_scene: keys, values, files
    located and hashed), and is the same bundle (data, files, key) as from the loaded scene; a
    broken key is still a located one-line error there."""
    import rasterizer
    from rasterizer.assets import mesh_files
    from rasterizer.scene import bundle
    from rasterizer.scene.build import check_scene
    scene_path = _mesh_scene(tmp_path)
    full, _ = bundle.bundle_scene(rasterizer.load_scene(scene_path))

    def no_mesh(*a, **k):
        raise AssertionError("a mesh was loaded")
    monkeypatch.setattr(mesh_files, "load_mesh", no_mesh)
    checked = check_scene(scene_path)
    b, local = bundle.bundle_scene(checked)
    assert (b.data, b.files, b.key, b.nbytes) == (full.data, full.files, full.key, full.nbytes)
    assert b.origin[0] == str(scene_path) and b.origin[1][("objects", 0, "mesh")] == 9
    assert set(local) == set(b.blobs())
    bad = tmp_path / "proj" / "bad.yaml"
    bad.write_text(MESH_SCENE.replace("shininess: 10", "shininess: ten"))
    with pytest.raises(rasterizer.SceneError) as e:
        check_scene(bad)
    assert str(e.value).startswith(f"{bad}:7: materials.m.shininess:")


def test_bundle_refuses_a_side_file_over_the_mesh_limit(tmp_path, monkeypatch):
    """A mesh's side file (here the MTL's map) is read under the loaders' size limit: one
    SceneError naming that file, not an unbounded read."""
    import rasterizer
    from PIL import Image
    from rasterizer.scene import bundle
    path = _mesh_scene(tmp_path)
    skin = tmp_path / "proj" / "maps" / "skin.png"
    Image.fromarray(np.random.default_rng(1).integers(0, 255, (64, 64, 3), np.uint8)).save(skin)
    sc = rasterizer.load_scene(path)
    monkeypatch.setattr(bundle, "MAX_MESH_BYTES", skin.stat().st_size - 1)
    with pytest.raises(rasterizer.SceneError) as e:
        bundle.bundle_scene(sc)
    assert e.value.file.endswith("skin.png") and "read only up to" in str(e.value)


def test_take_shard_union_is_the_whole_and_order_free():
    from cli.dist import take_shard
    items = [f"scene{i}" for i in (5, 3, 9, 1, 7, 2, 8, 0, 6, 4, 10)]
    for n in (1, 2, 3, 4, 11, 15):
        parts = [take_shard(items, (i, n)) for i in range(1, n + 1)]
        flat = [x for p in parts for x in p]
        assert sorted(flat) == sorted(items) and len(flat) == len(items)
        assert max(map(len, parts)) - min(map(len, parts)) <= 1
        assert [take_shard(list(reversed(items)), (i, n)) for i in range(1, n + 1)] == \
            [list(reversed(p)) for p in parts]


def test_batcher_sends_every_scene_once_in_order_with_a_short_tail():
    """Scenes go to the cluster several per task: each exactly once, in order, tasks of at
    most `cap` scenes starting small (every worker busy at once) and ending with single scenes
    (workers finish together); skipped scenes shrink the groups that follow."""
    from raster_dask.run import Batcher

    class Runner:
        def __init__(self):
            self.tasks = []

        def submit(self, task):
            self.tasks.append(task)

    for total, workers, skips in ((50, 2, ()), (7, 4, ()), (1, 2, ()), (30, 2, range(0, 30, 3))):
        r = Runner()
        b = Batcher(r, fn=None, total=total, workers=workers, cap=8, wait_s=1e9)
        for i in range(total):
            if i in skips:
                b.skip()
            else:
                b.add(i, {"i": i}, {f"sha{i}": i})
        b.flush()
        sizes = [len(t.parts) for t in r.tasks]
        assert [i for t in r.tasks for i in t.parts] == [i for i in range(total) if i not in skips]
        assert all(t.index == t.parts[0] and t.frames == len(t.parts) for t in r.tasks)
        assert [j["i"] for t in r.tasks for j in t.job["items"]] == \
            [i for t in r.tasks for i in t.parts]
        assert all(set(t.local) == {f"sha{i}" for i in t.parts} for t in r.tasks)
        assert max(sizes) <= 8 and sizes[:workers] == [min(2, s) for s in sizes[:workers]]
        assert sizes[-1] == 1
    assert len(Runner().tasks) == 0
    r = Runner()
    b = Batcher(r, fn=None, total=50, workers=2)
    for i in range(50):
        b.add(i, {}, {})
    assert len(r.tasks) < 20              # 50 scenes in ~16 tasks, not 50


# ----------------------------------------------------------------------------- in process

def test_shard_union_equals_the_whole_batch(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    write_scenes(tmp_path / "scenes", 5)
    write_scenes(tmp_path / "scenes" / "sub", 2)                    # stems s00, s01 clash
    assert raster_in_process("render-batch", "scenes", "--out-dir", "whole").exit_code == 0
    whole = pngs(tmp_path / "whole")
    assert sorted(whole) == ["s02.png", "s03.png", "s04.png", "scenes__s00.png",
                             "scenes__s01.png", "scenes__sub__s00.png", "scenes__sub__s01.png"]
    union = {}
    for i in (1, 2, 3):
        res = raster_in_process("render-batch", "scenes", "--out-dir", f"shard{i}",
                                "--shard", f"{i}/3", "--json")
        assert res.exit_code == 0, res.output
        part = pngs(tmp_path / f"shard{i}")
        assert part and not set(part) & set(union)
        assert json.loads(res.stdout)["ok"] == len(part)
        union.update(part)
    assert union == whole
    res = raster_in_process("render-batch", "scenes", "--out-dir", "x", "--shard", "4/3")
    assert res.exit_code == 2 and "--shard" in res.stderr and "1 <= i <= n" in res.stderr
    (tmp_path / "empty").mkdir()
    res = raster_in_process("render-batch", "empty", "--out-dir", "x")
    assert res.exit_code == 2 and "empty: no *.yaml scenes in this folder" in res.stderr
    assert not (tmp_path / "x").exists()


def test_no_dask_import_without_distributed_options(tmp_path):
    write_scenes(tmp_path, 1)
    code = ("import sys; from cli.main import main\n"
            "try:\n    main(['render-batch', 's00.yaml', '--out-dir', 'o', '-h'])\n"
            "except SystemExit: pass\n"
            "from click.testing import CliRunner; from cli.main import cli\n"
            "r = CliRunner().invoke(cli, ['render-batch', 's00.yaml', '--out-dir', 'o'])\n"
            "assert r.exit_code == 0, r.output\n"
            "bad = sorted(m for m in sys.modules if m.split('.')[0] in "
            "('dask', 'distributed', 'raster_dask'))\n"
            "print('LOADED', bad)\n")
    p = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env(), capture_output=True,
                       text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    assert "LOADED []" in p.stdout, p.stdout


# ----------------------------------------------------------------------------- on the cluster

def test_batch_on_cluster_is_bit_identical_and_reports_failures(tmp_path, cluster, monkeypatch):
    c, _ = cluster
    monkeypatch.chdir(tmp_path)
    write_scenes(tmp_path / "scenes", 4)
    mesh_scene = _mesh_scene(tmp_path)
    (tmp_path / "scenes" / "broken.yaml").write_text(BROKEN)
    # a corrupt texture passes the client's checks (a PNG whose header is intact, so it is an
    # image file; the pixel data cut short) and fails on the worker, at render time
    (tmp_path / "bad").mkdir()
    import io
    from PIL import Image
    buf = io.BytesIO()
    Image.fromarray(np.random.default_rng(0).integers(0, 255, (64, 64, 3), dtype=np.uint8)).save(buf, "PNG")
    junk = buf.getvalue()[:80]
    (tmp_path / "bad" / "junk.png").write_bytes(junk)
    (tmp_path / "bad" / "corrupt.yaml").write_text(
        MESH_SCENE.replace("maps/checks.png", "junk.png").replace(
            "  - {name: quad, mesh: meshes/quad.obj, material: m}\n", "").replace(
            "  - {name: blob, mesh: meshes/blob.gltf,", "  - {name: ball, primitive: {type: "
            "uv_sphere}, material: m,"))
    # a mesh whose contents are wrong: the client checks keys, values and that files exist,
    # the worker reads the mesh, and says so in the words (and line) of the in-process command
    (tmp_path / "bad" / "garbage.obj").write_text("v 0 0 0\nv 1 0 0\nf 1 2 7\n")
    (tmp_path / "bad" / "badmesh.yaml").write_text(
        "render: {width: 40, height: 30}\nobjects:\n  - {name: g, mesh: garbage.obj}\n")
    # mesh files given as scenes: framed by their camera (glTF: its own camera or framing)
    meshes = [str(mesh_scene.parent / "meshes" / n) for n in ("quad.obj", "blob.gltf")]
    args = ["scenes", str(mesh_scene), *meshes, "bad/corrupt.yaml", "bad/badmesh.yaml",
            "--width", 40]
    local = raster_in_process("render-batch", *args, "--out-dir", "local", "--json")
    assert local.exit_code == 1
    res = raster("render-batch", *args, "--out-dir", "remote", "--scheduler",
                 c.scheduler_address, "--json", cwd=tmp_path)
    assert res.returncode == 1, res.stderr
    doc = json.loads(res.stdout)
    assert (doc["ok"], doc["failed"]) == (7, 3)
    local_errors = [r for r in json.loads(local.stdout)["results"] if not r["ok"]]
    bad, corrupt, badmesh = [r for r in doc["results"] if not r["ok"]]
    assert bad["scene"] == "scenes/broken.yaml" and bad["exit_code"] == 2
    assert "broken.yaml:3: objects[0].material.shader" in bad["error"]
    assert corrupt["scene"] == "bad/corrupt.yaml" and corrupt["exit_code"] == 1
    # the worker's message names the client's file, as the in-process render does
    assert corrupt["error"] == local_errors[1]["error"]
    assert str(tmp_path / "bad" / "junk.png") in corrupt["error"], corrupt["error"]
    assert badmesh["exit_code"] == 2 and badmesh["error"] == local_errors[2]["error"]
    assert badmesh["error"].startswith(
        f'bad/badmesh.yaml:3: objects[0].mesh: cannot use mesh "{tmp_path / "bad" / "garbage.obj"}": '
        "face references a vertex index out of range"), badmesh["error"]
    assert pngs(tmp_path / "remote") == pngs(tmp_path / "local")
    assert len(pngs(tmp_path / "remote")) == 7 and leftovers(tmp_path / "remote") == []
    assert {r["worker"] for r in doc["results"] if r["ok"]} <= set(doc["workers"])
    # every scene the client passed (7 rendered + corrupt texture, bad mesh) went out once,
    # several to a task
    assert doc["traffic"]["scenes"] == 9 and doc["traffic"]["tasks"] < 9
    assert sum(w["frames"] for w in doc["workers"].values()) == 7
    assert sum(w["tasks"] for w in doc["workers"].values()) == doc["traffic"]["tasks"]
    # every file the scenes use went to the cluster, once
    assert doc["traffic"]["blob_bytes"] == len(junk) + (tmp_path / "bad" / "garbage.obj").stat(
        ).st_size + sum(p.stat().st_size for p in (tmp_path / "proj").rglob("*") if p.is_file()
                        and p.name != "scene.yaml")
    manifest = json.loads((tmp_path / "remote" / ".raster-manifest.json").read_text())
    assert sorted(manifest["outputs"]) == sorted(pngs(tmp_path / "remote"))


def test_worker_killed_mid_batch_is_survived(tmp_path, cluster):
    c, client = cluster
    scenes = write_scenes(tmp_path / "scenes", 16, size=(160, 120), spp=4, seg=96, ring=48)
    assert raster_in_process("render-batch", *scenes, "--out-dir", tmp_path / "local").exit_code == 0
    pids = client.run(os.getpid)
    out = tmp_path / "remote"
    proc = subprocess.Popen([sys.executable, "-m", "cli.main", "render-batch", "scenes",
                             "--out-dir", out, "--scheduler", c.scheduler_address, "--json"],
                            cwd=tmp_path, env=env(), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    victim, t0 = None, time.monotonic()
    try:
        while victim is None and time.monotonic() - t0 < 60 and proc.poll() is None:
            if glob.glob(str(out / "*.png")):
                busy = [a for a, keys in client.processing().items()
                        if any(k.startswith("raster-render-image") for k in keys)]
                if busy:
                    victim = busy[0]
                    os.kill(pids[victim], signal.SIGKILL)          # fault injection
            time.sleep(0.01)
        stdout, stderr = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert victim is not None, "the batch finished before a worker could be killed"
    assert proc.returncode == 0, stderr
    doc = json.loads(stdout)
    assert (doc["ok"], doc["failed"]) == (16, 0)
    assert pngs(out) == pngs(tmp_path / "local") and leftovers(out) == []
    with pytest.raises(ProcessLookupError):
        os.kill(pids[victim], 0)
    if victim in doc["workers"]:
        assert doc["workers"][victim]["connected"] is False
    client.wait_for_workers(2, timeout=60)                   # the nanny restarted it


def test_resume_renders_only_what_is_missing(tmp_path, cluster):
    c, _ = cluster
    write_scenes(tmp_path / "scenes", 6)
    addr = ["--scheduler", c.scheduler_address]
    first = raster("render-batch", "scenes", "--out-dir", "out", "--json", *addr, cwd=tmp_path)
    assert first.returncode == 0, first.stderr
    before = pngs(tmp_path / "out")
    (tmp_path / "out" / "s01.png").unlink()                             # lost in a crash
    (tmp_path / "out" / "s02.png").write_bytes(b"truncated")            # clobbered
    sc = tmp_path / "scenes" / "s03.yaml"
    sc.write_text(sc.read_text().replace("shininess: 30", "shininess: 31"))   # edited
    mtime = (tmp_path / "out" / "s00.png").stat().st_mtime_ns
    res = raster("render-batch", "scenes", "--out-dir", "out", "--json", "--resume", *addr,
                 cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    doc = json.loads(res.stdout)
    skipped = sorted(Path(r["output"]).name for r in doc["results"] if r.get("skipped"))
    assert skipped == ["s00.png", "s04.png", "s05.png"] and doc["skipped"] == 3
    assert doc["traffic"]["scenes"] == 3
    after = pngs(tmp_path / "out")
    assert after["s01.png"] == before["s01.png"] and after["s02.png"] == before["s02.png"]
    assert after["s03.png"] != before["s03.png"]
    assert (tmp_path / "out" / "s00.png").stat().st_mtime_ns == mtime
    # all up to date: no cluster needed (an unreachable scheduler is never contacted)
    res = raster("render-batch", "scenes", "--out-dir", "out", "--json", "--resume",
                 "--scheduler", "tcp://127.0.0.1:9", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    assert json.loads(res.stdout)["skipped"] == 6
    # --set changes the key: nothing is up to date any more
    res = raster("render-batch", "scenes", "--out-dir", "out", "--json", "--resume",
                 "--set", "camera.fov=40", *addr, cwd=tmp_path)
    assert json.loads(res.stdout)["skipped"] == 0


def test_ctrl_c_cancels_and_leaves_no_partial_files(tmp_path, cluster):
    c, client = cluster
    write_scenes(tmp_path / "scenes", 40, size=(160, 120), spp=4, seg=96, ring=48)
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "cli.main", "render-batch", "scenes",
                             "--out-dir", out, "--scheduler", c.scheduler_address],
                            cwd=tmp_path, env=env(), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    t0 = time.monotonic()
    try:
        while not glob.glob(str(out / "*.png")) and time.monotonic() - t0 < 60:
            time.sleep(0.01)
        proc.send_signal(signal.SIGINT)
        stdout, stderr = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, stderr
    assert stderr.strip().splitlines()[-1] == "raster: interrupted" and "Traceback" not in stderr
    done = pngs(out)
    assert 0 < len(done) < 40 and leftovers(out) == []
    # what was written is complete and correct
    ref = raster_in_process("render-batch", *[tmp_path / "scenes" / n.replace(".png", ".yaml")
                                              for n in done], "--out-dir", tmp_path / "ref")
    assert ref.exit_code == 0 and pngs(tmp_path / "ref") == done
    # the cluster drops the cancelled tasks
    deadline = time.monotonic() + 20
    while any(client.processing().values()) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not any(client.processing().values())
    manifest = json.loads((out / ".raster-manifest.json").read_text())["outputs"]
    assert set(manifest) <= set(done)


def test_turntable_on_an_embedded_cluster_matches_in_process(tmp_path):
    write_scenes(tmp_path, 1, size=(48, 36))
    local = raster_in_process("turntable", tmp_path / "s00.yaml", "--frames", 10,
                              "-o", tmp_path / "local.gif")
    assert local.exit_code == 0, local.output
    res = raster("turntable", "s00.yaml", "--frames", 10, "-o", "spin.gif", "--workers", 2,
                 "--json", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    doc = json.loads(res.stdout)
    assert doc["frames"] == 10 and sum(w["frames"] for w in doc["workers"].values()) == 10
    assert all(a.startswith("tcp://127.0.0.1:") for a in doc["workers"])
    assert (tmp_path / "spin.gif").read_bytes() == (tmp_path / "local.gif").read_bytes()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["local.gif", "s00.yaml", "spin.gif"]


def test_golden_check_and_accuracy_on_cluster(tmp_path, cluster, monkeypatch):
    c, _ = cluster
    monkeypatch.chdir(tmp_path)
    write_scenes(tmp_path / "scenes", 3, size=(64, 48))
    assert raster_in_process("golden", "update", "--no-builtin", "--width", 32).exit_code == 0
    (tmp_path / "scenes" / "s01.yaml").write_text(
        (tmp_path / "scenes" / "s01.yaml").read_text().replace("0.3, 0.2", "0.9, 0.9"))
    local = raster_in_process("golden", "check", "--no-builtin", "--width", 32, "--json")
    res = raster("golden", "check", "--no-builtin", "--width", 32, "--json", "--diff-dir",
                 "fail2", "--scheduler", c.scheduler_address, cwd=tmp_path)
    assert local.exit_code == 1 and res.returncode == 1, res.stderr
    a, b = json.loads(local.stdout), json.loads(res.stdout)
    assert [(r["status"], r.get("rmse")) for r in a["results"]] == \
        [(r["status"], r.get("rmse")) for r in b["results"]]
    assert [r["status"] for r in b["results"]] == ["ok", "failed", "ok"]
    assert (tmp_path / "fail2" / "s01.actual.png").read_bytes() == \
        (tmp_path / "tests" / "_failures" / "s01.actual.png").read_bytes()
    args = ["accuracy", "scenes/s00.yaml", "--knob", "samples", "--width", 24, "--height", 16,
            "--frames", 1, "--no-cache", "--json"]
    local = raster_in_process(*args, "--out-dir", "acc1")
    res = raster(*args, "--out-dir", "acc2", "--scheduler", c.scheduler_address, cwd=tmp_path)
    assert local.exit_code == 0 and res.returncode == 0, res.stderr
    rows1, rows2 = json.loads(local.stdout)["rows"], json.loads(res.stdout)["rows"]
    assert [(r["label"], r["rmse"]) for r in rows1] == [(r["label"], r["rmse"]) for r in rows2]
    assert len(rows2) == 5            # baseline + 1, 4, 16, 64 spp


def test_unreachable_scheduler_is_a_one_line_error(tmp_path):
    write_scenes(tmp_path, 1)
    e = env()
    e["RASTER_CONNECT_TIMEOUT"] = "2"
    e["RASTER_SCHEDULER"] = "tcp://127.0.0.1:9"
    p = subprocess.run([sys.executable, "-m", "cli.main", "render-batch", "s00.yaml",
                        "--out-dir", "o"], cwd=tmp_path, env=e, capture_output=True, text=True,
                       timeout=60)
    assert p.returncode == 1
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(
        "raster: error: cannot connect to the Dask scheduler at tcp://127.0.0.1:9"), p.stderr
    assert lines[0].endswith("(the address is RASTER_SCHEDULER's)"), p.stderr
    res = raster("render-batch", "s00.yaml", "--out-dir", "o", "--scheduler", "tcp://x:1",
                 "--scheduler-file", "f.json", cwd=tmp_path)
    assert res.returncode == 2 and "not both" in res.stderr


def test_tls_scheduler_with_dask_security_config(tmp_path):
    """--scheduler tls://... takes its certificates from Dask's own configuration
    (DASK_DISTRIBUTED__COMM__TLS__* here); without them the connection is refused."""
    from distributed import Client, LocalCluster
    from distributed.security import Security
    sec = Security.temporary()
    for name, pem in (("ca.pem", sec.tls_ca_file), ("cert.pem", sec.tls_client_cert),
                      ("key.pem", sec.tls_client_key)):
        (tmp_path / name).write_text(pem)
    write_scenes(tmp_path / "scenes", 2)
    c = LocalCluster(n_workers=1, threads_per_worker=1, processes=True, host="127.0.0.1",
                     protocol="tls", security=sec, dashboard_address=None, scheduler_port=0,
                     scheduler_kwargs={"dashboard_address": "127.0.0.1:0"})
    try:
        client = Client(c, security=sec, set_as_default=False)
        client.wait_for_workers(1, timeout=60)
        assert c.scheduler_address.startswith("tls://127.0.0.1:")
        e = env()
        e.update(RASTER_CONNECT_TIMEOUT="3",
                 DASK_DISTRIBUTED__COMM__REQUIRE_ENCRYPTION="True",
                 DASK_DISTRIBUTED__COMM__TLS__CA_FILE=str(tmp_path / "ca.pem"),
                 DASK_DISTRIBUTED__COMM__TLS__CLIENT__CERT=str(tmp_path / "cert.pem"),
                 DASK_DISTRIBUTED__COMM__TLS__CLIENT__KEY=str(tmp_path / "key.pem"))
        args = [sys.executable, "-m", "cli.main", "render-batch", "scenes", "--out-dir", "out",
                "--scheduler", c.scheduler_address]
        p = subprocess.run(args, cwd=tmp_path, env=e, capture_output=True, text=True, timeout=120)
        assert p.returncode == 0, p.stderr
        assert sorted(pngs(tmp_path / "out")) == ["s00.png", "s01.png"]
        for k in [k for k in e if k.startswith("DASK_DISTRIBUTED__COMM__TLS")]:
            del e[k]
        p = subprocess.run(args, cwd=tmp_path, env=e, capture_output=True, text=True, timeout=120)
        assert p.returncode == 1 and "cannot connect to the Dask scheduler at tls://" in p.stderr
        assert "distributed.comm.tls.ca-file" in p.stderr
        assert len(p.stderr.strip().splitlines()) == 1, p.stderr
        client.close(timeout=20)
    finally:
        c.close(timeout=20)


def test_batch_names_stay_inside_the_output_folder(tmp_path, monkeypatch):
    """Two scenes with one stem given by absolute paths (or a folder given absolutely): named by
    their paths without the leading '/', written inside --out-dir."""
    monkeypatch.chdir(tmp_path)
    a, b = write_scenes(tmp_path / "a", 1), write_scenes(tmp_path / "b", 1)
    res = raster_in_process("render-batch", a[0].resolve(), b[0].resolve(), "--out-dir", "out",
                            "--json")
    assert res.exit_code == 0, res.output
    outs = [Path(r["output"]) for r in json.loads(res.stdout)["results"]]
    assert all(o.parent == Path("out") for o in outs), outs
    assert sorted(o.name for o in outs) == sorted(
        "__".join(p.resolve().with_suffix("").parts[1:]) + ".png" for p in (a[0], b[0]))


def _readme_blocks(section: str) -> list[str]:
    """Indented code blocks of one section (## title) of docs/distributed.md, as shell scripts."""
    import re
    text = (REPO / "docs" / "distributed.md").read_text()
    start = text.index(f"\n## {section}\n")
    end = text.find("\n#", start + 4)
    body = text[start:end if end > 0 else None]
    return ["\n".join(line[4:] for line in b.splitlines())
            for b in re.findall(r"\n\n((?:    .*\n)+)", body)]


def test_readme_real_cluster_commands_run(tmp_path):
    """docs/distributed.md's scheduler + workers example, verbatim, with `raster` on PATH."""
    (block,) = _readme_blocks("On a real cluster")
    assert "dask scheduler" in block and "dask worker" in block
    shutil.copytree(REPO / "scenes", tmp_path / "scenes")
    bindir = tmp_path / "bin"
    bindir.mkdir()
    (bindir / "raster").write_text(f'#!/bin/sh\nexec "{sys.executable}" -m cli.main "$@"\n')
    (bindir / "raster").chmod(0o755)
    e = env()
    e["PATH"] = f"{bindir}{os.pathsep}{Path(sys.executable).parent}{os.pathsep}{e['PATH']}"
    p = subprocess.run(["bash", "-e", "-c", block], cwd=tmp_path, env=e, capture_output=True,
                       text=True, timeout=180)
    assert p.returncode == 0, p.stdout + p.stderr
    assert "2 rendered, 0 failed" in p.stdout
    assert sorted(pngs(tmp_path / "cluster-out")) == ["lights.png", "normals.png"]
    local = raster_in_process("render-batch", tmp_path / "scenes" / "normals.yaml",
                              tmp_path / "scenes" / "lights.yaml", "--width", 64, "--height", 48,
                              "--out-dir", tmp_path / "local")
    assert local.exit_code == 0 and pngs(tmp_path / "local") == pngs(tmp_path / "cluster-out")


def test_embedded_cluster_listens_on_loopback_only(cluster):
    import psutil
    me = psutil.Process()
    procs = [me] + me.children(recursive=True)
    listening = [(p.pid, c.laddr) for p in procs for c in p.net_connections(kind="inet")
                 if c.status == psutil.CONN_LISTEN]
    assert len(listening) >= 4                      # scheduler, its HTTP routes, 2 workers, ...
    assert all(addr.ip == "127.0.0.1" for _, addr in listening), listening
    assert all(addr.port != 8787 for _, addr in listening), listening


def test_file_blob_lost_with_its_worker_is_recomputed(cluster):
    """File bytes travel as tasks of their own (not scattered data): when the only worker
    holding one dies, the scheduler recomputes it from its task and dependants still run."""
    import uuid

    from raster_dask import worker
    _, client = cluster
    client.wait_for_workers(2, timeout=60)
    pids = client.run(os.getpid)
    holder = sorted(pids)[0]
    data = os.urandom(100_000)
    blob = client.submit(worker.blob, data, key=f"raster-blob-test-{uuid.uuid4().hex}",
                         pure=False, workers=[holder], allow_other_workers=True)
    blob.result(timeout=30)
    assert set(client.who_has([blob])[blob.key]) == {holder}
    os.kill(pids[holder], signal.SIGKILL)
    assert client.submit(len, blob, pure=False).result(timeout=60) == len(data)
    assert holder not in client.who_has([blob])[blob.key]         # recomputed elsewhere
    client.wait_for_workers(2, timeout=60)
