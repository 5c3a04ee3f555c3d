"""The start-up section: what a user waits for around the frame, in fresh processes.

- whole process, warm kernel cache: `raster render scenes/games101/texture.yaml` against the
  llvmpipe peer's whole process on the same mesh and texture (gl_peer.py --frames 1), in
  alternating pairs; the ratio is the median of the per-pair ratios;
- per shipped scene, one fresh process each with the package imported first: numba's target
  set-up (as the CLI does it), load_scene, Renderer(scene) with an EMPTY asset cache (a new
  folder) and again in a second process with that folder WARM, the process's first frame and a
  warm frame;
- `raster golden check` of the shipped scenes, whole process.
The first run on a fresh clone (empty kernel cache) is the jit section's cold row and the Dask
batch the distributed section's; the report quotes them next to the targets when they ran.
"""
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

from .stats import median, ratio, summary

SCENE_PROBE = r"""
import json, sys, time
from pathlib import Path
t0 = time.perf_counter()
from rasterizer.core import env
env.claim_process()                         # as the `raster` command's process (cli.main.main)
import rasterizer as rz
from rasterizer.assets import asset_cache as assetcache
from rasterizer.core import jit
from rasterizer.frame import renderer  # noqa: F401
t1 = time.perf_counter()
jit.init_target_without_blas()
t2 = time.perf_counter()
folder = Path(sys.argv[2])
assetcache.folder = lambda: folder          # this run's own asset cache (empty or warm)
sc = rz.load_scene(sys.argv[1] or None)
t3 = time.perf_counter()
R = rz.Renderer(sc)
t4 = time.perf_counter()
R.render()
t5 = time.perf_counter()
R.render()
t6 = time.perf_counter()
print(json.dumps({"import_ms": 1e3 * (t1 - t0), "target_ms": 1e3 * (t2 - t1),
                  "load_ms": 1e3 * (t3 - t2), "prepare_ms": 1e3 * (t4 - t3),
                  "first_frame_ms": 1e3 * (t5 - t4), "warm_frame_ms": 1e3 * (t6 - t5)}))
"""

TARGETS = {"whole_vs_peer": 1.3, "prepare_each_ms": 100.0, "prepare_sum_ms": 300.0,
           "prepare_warm_ms": 20.0, "first_over_warm_ms": 150.0, "golden_s": 1.5,
           "fresh_clone_s": 10.0, "dask_speedup": 1.5}


def _env(repo, tmp):
    """The processes' environment: this checkout first on the path, and the package's compiled
    bytecode kept as a user's install keeps it. With PYTHONDONTWRITEBYTECODE set (some shells
    and CI set it) every process would compile the package's ~100 modules from source again,
    ~0.2 s that no installed `raster` pays after its first run; the bytecode then goes to a
    folder of this run (PYTHONPYCACHEPREFIX), never into the checkout."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(repo)] + [p for p in env.get("PYTHONPATH", "").split(
        os.pathsep) if p])
    if env.pop("PYTHONDONTWRITEBYTECODE", None):
        env["PYTHONPYCACHEPREFIX"] = str(tmp / "pycache")
    return env


def _timed(cmd, env, cwd):
    t0 = time.perf_counter()
    p = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=str(cwd), timeout=900)
    wall = time.perf_counter() - t0
    if p.returncode != 0:
        tail = " | ".join((p.stderr or p.stdout).strip().splitlines()[-2:])
        raise RuntimeError(f"{' '.join(map(str, cmd[:4]))}: exit {p.returncode}: {tail}"[:400])
    return wall, p.stdout


def shipped_scenes(repo):
    return [None] + sorted((repo / "scenes").rglob("*.yaml"))


def whole_process(ctx, rounds, env):
    """Warm `raster render scenes/games101/texture.yaml` against the peer's whole process on the
    same mesh and texture, in alternating pairs; the ratio is the median of per-pair ratios."""
    repo = ctx.repo
    tex = repo / "scenes" / "games101" / "texture.yaml"
    if ctx.assets is None:
        return {"skipped": "Spot assets not found (use --assets DIR or RASTER_ASSETS)"}
    ours_cmd = [sys.executable, "-m", "cli.main", "render", str(tex), "-o",
                str(ctx.tmp / "startup.png"), "-q", "--assets", str(ctx.assets)]
    _timed(ours_cmd, env, repo)                                  # kernels and caches warm
    spot = ctx.spot()
    peer_args = ["--mesh", spot / "spot_triangulated_good.obj", "--texture",
                 spot / "spot_texture.png", "--shader", "texture", "--frames", "1", "--warmup", "0"]
    ours, peer, ratios = [], [], []
    for r in range(rounds):
        ctx.log(f"startup: whole-process pair {r + 1}/{rounds}")
        ours.append(_timed(ours_cmd, env, repo)[0] * 1e3)
        if ctx.peer.available:
            t0 = time.perf_counter()
            res = ctx.peer.run(peer_args)
            if "error" in res:
                ctx.peer_skip(res["error"])
            else:
                peer.append((time.perf_counter() - t0) * 1e3)
                ratios.append(ours[-1] / peer[-1])
    return {"command": f"raster render {tex.relative_to(repo)}", "ours": summary(ours),
            "peer": summary(peer), "ratio": round(median(ratios), 3) if ratios else None,
            "ratio_range": [round(min(ratios), 3), round(max(ratios), 3)] if ratios else None}


def scene_row(ctx, rounds, env, path, folder_of):
    """One shipped scene: SCENE_PROBE with an empty asset folder, then again with it warm, per
    round; medians."""
    repo = ctx.repo
    name = str(path.relative_to(repo / "scenes")) if path else "(built-in default)"
    if ctx.assets is not None:
        env = dict(env, RASTER_ASSETS=str(ctx.assets))
    runs = {"empty": [], "warm": []}
    for r in range(rounds):
        ctx.log(f"startup: {name} round {r + 1}/{rounds}")
        folder = folder_of(r)
        shutil.rmtree(folder, ignore_errors=True)
        for kind in ("empty", "warm"):
            cmd = [sys.executable, "-c", SCENE_PROBE, str(path) if path else "", str(folder)]
            try:
                runs[kind].append(json.loads(_timed(cmd, env, repo)[1].strip().splitlines()[-1]))
            except RuntimeError as e:
                runs[kind].append({"error": str(e)})
        shutil.rmtree(folder, ignore_errors=True)
    ok = {k: [x for x in v if "error" not in x] for k, v in runs.items()}
    if not ok["empty"]:
        return {"scene": name, "error": runs["empty"][0].get("error")}

    def med(kind, key):
        return round(median([x[key] for x in ok[kind]]), 1) if ok[kind] else None
    return {"scene": name, **{k: med("empty", k) for k in (
        "import_ms", "target_ms", "load_ms", "prepare_ms", "first_frame_ms", "warm_frame_ms")},
        "prepare_warm_ms": med("warm", "prepare_ms"),
        "first_frame_warm_cache_ms": med("warm", "first_frame_ms")}


def golden_check(ctx, rounds, env):
    """`raster golden check` of the shipped scenes, whole process, per round."""
    walls = []
    for r in range(rounds):
        ctx.log(f"startup: golden check {r + 1}/{rounds}")
        try:
            walls.append(_timed([sys.executable, "-m", "cli.main", "golden", "check", "--diff-dir",
                                 str(ctx.tmp / "golden-diff")], env, ctx.repo)[0] * 1e3)
        except RuntimeError as e:
            return {"error": str(e)}
    return {"wall": summary(walls)}


def run(ctx, rounds):
    """-> {"whole": ..., "scenes": [...], "golden": ...}."""
    env = _env(ctx.repo, ctx.tmp)
    out = {"rounds": rounds, "whole": whole_process(ctx, rounds, env)}
    rows = []
    for path in shipped_scenes(ctx.repo):
        rows.append(scene_row(ctx, rounds, env, path,
                              lambda r, i=len(rows): ctx.tmp / f"assets-{i}-{r}"))
    out["scenes"] = rows
    good = [r for r in rows if "error" not in r]
    out["prepare_sum_ms"] = round(sum(r["prepare_ms"] for r in good), 1) if good else None
    out["prepare_warm_sum_ms"] = round(sum(r["prepare_warm_ms"] or 0 for r in good), 1) \
        if good else None
    out["golden"] = golden_check(ctx, rounds, env)
    return out


def _ms(x):
    return "—" if x is None else f"{x:.0f}"


def _verdict(value, target, lower_is_better=True):
    if value is None:
        return "not measured"
    ok = value <= target if lower_is_better else value >= target
    return "met" if ok else "missed"


def markdown(s, jit=None, distributed=None):
    if not s:
        return []
    lines = ["", "## Start-up: the whole process, preparation and the first frame", "",
             f"Fresh processes, {s['rounds']} round(s) each, medians; kernel cache warm "
             "(except the fresh-clone row). Empty asset cache = a new asset folder per round.", ""]
    w = s.get("whole") or {}
    if w.get("skipped"):
        lines.append(f"Whole process vs peer — skipped: {w['skipped']}")
    else:
        rng = w.get("ratio_range")
        lines += ["| whole process | ours ms | llvmpipe peer ms | ours / peer (per pair) |",
                  "|---|---:|---:|---:|",
                  f"| {w['command']} vs gl_peer.py --frames 1 | "
                  f"{_ms((w.get('ours') or {}).get('median_ms'))} | "
                  f"{_ms((w.get('peer') or {}).get('median_ms'))} | "
                  + ("—" if w.get("ratio") is None else
                     f"{w['ratio']:.2f}× [{rng[0]:.2f}–{rng[1]:.2f}]") + " |", ""]
    lines += ["| scene | import | numba target | load_scene | Renderer(), empty cache | "
              "Renderer(), warm cache | first frame | warm frame | first − warm |",
              "|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
    worst_first = None
    for r in s.get("scenes", []):
        if "error" in r:
            lines.append(f"| {r['scene']} | error: {r['error']} |")
            continue
        over = r["first_frame_ms"] - r["warm_frame_ms"]
        worst_first = over if worst_first is None else max(worst_first, over)
        lines.append(f"| {r['scene']} | {_ms(r['import_ms'])} | {_ms(r['target_ms'])} | "
                     f"{_ms(r['load_ms'])} | {_ms(r['prepare_ms'])} | {_ms(r['prepare_warm_ms'])} "
                     f"| {_ms(r['first_frame_ms'])} | {_ms(r['warm_frame_ms'])} | {_ms(over)} |")
    g = s.get("golden") or {}
    golden_s = g["wall"]["median_ms"] / 1e3 if g.get("wall") else None
    good = [r for r in s.get("scenes", []) if "error" not in r]
    worst_prep = max((r["prepare_ms"] for r in good), default=None)
    worst_warm = max((r["prepare_warm_ms"] or 0 for r in good), default=None)
    cold = None
    if jit and jit.get("runs") and "wall_s" in jit["runs"][0]:
        cold = jit["runs"][0]["wall_s"]
    dask = None
    if distributed and isinstance(distributed.get("batch"), dict):
        sp = distributed["batch"].get("speedup")
        dask = sp.get("median") if isinstance(sp, dict) else sp
    T = TARGETS
    rows = [
        ("warm whole process / peer", w.get("ratio"), T["whole_vs_peer"], "×", True),
        ("Renderer(scene), slowest scene, empty cache", worst_prep, T["prepare_each_ms"], " ms", True),
        ("Renderer(scene), summed, empty cache", s.get("prepare_sum_ms"), T["prepare_sum_ms"], " ms",
         True),
        ("Renderer(scene), slowest scene, warm cache", worst_warm, T["prepare_warm_ms"], " ms", True),
        ("first frame − warm frame, worst scene", worst_first, T["first_over_warm_ms"], " ms", True),
        ("raster golden check, whole process", golden_s, T["golden_s"], " s", True),
        ("first run, empty kernel cache (jit section)", cold, T["fresh_clone_s"], " s", True),
        ("Dask batch, 2 workers vs 1 process (distributed section)", dask, T["dask_speedup"], "×",
         False)]
    lines += ["", "| target | measured | target | verdict |", "|---|---:|---:|---|"]
    for label, value, target, unit, lower in rows:
        shown = "—" if value is None else f"{value:.3g}{unit}"
        lines.append(f"| {label} | {shown} | {'≤' if lower else '≥'} {target:g}{unit} | "
                     f"{_verdict(value, target, lower)} |")
    return lines
