"""`python -m benchmarks` / `raster bench`: our rasterizer against llvmpipe, interleaved in one run
(the sections and options: benchmarks/options.py)."""
import fnmatch
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import click

from . import machine, report
from .options import HELP, QUICK_DEFAULT, SECTIONS, bench_options, make_args
from .peer import Peer, combine, workload_args
from .stats import ratio

REPO = Path(__file__).resolve().parents[1]
SCHEMA = "raster-bench/1"


@dataclass
class Workload:
    name: str
    shader: str             # normal | phong | texture (peer --shader; our games101/<shader>.yaml)
    width: int
    height: int
    spp: int = 1
    sphere: float | None = None     # UV sphere with about this many triangles instead of Spot
    tiny: bool = False              # asset-free procedural scene, no peer
    default: bool = True            # part of a full run


WORKLOADS = [
    Workload("spot-normal-700", "normal", 700, 700),
    Workload("spot-phong-700", "phong", 700, 700),
    Workload("spot-texture-700", "texture", 700, 700),
    Workload("spot-texture-700-4spp", "texture", 700, 700, spp=4),
    Workload("spot-texture-1080", "texture", 1920, 1080),
    Workload("sphere-1m-1080", "phong", 1920, 1080, sphere=1e6),
    Workload("tiny-phong-128", "phong", 128, 128, tiny=True, default=False),
]
SWEEP_TRIS = [1e3, 3e3, 1e4, 3e4, 1e5, 3e5, 1e6]
SWEEP_TRIS_QUICK = [1e3, 1e4, 1e5]
SWEEP_RES = [256, 512, 1024, 2048, 4096]
SWEEP_RES_QUICK = [256, 512, 1024]


def log(msg):
    print(f"[bench] {msg}", file=sys.stderr, flush=True)


def all_names():
    return [w.name for w in WORKLOADS] + [s.name for s in SECTIONS]


def select(args):
    names = all_names()
    if args.only:
        chosen = []
        for pat in args.only:
            hit = [n for n in names if fnmatch.fnmatchcase(n, pat)]
            if not hit:
                raise click.BadParameter(f"{pat!r} matches nothing; names: {', '.join(names)}",
                                         param_hint="'--only'")
            chosen += [n for n in hit if n not in chosen]
        return chosen
    if args.quick:
        return list(QUICK_DEFAULT)
    return [w.name for w in WORKLOADS if w.default] + [s.name for s in SECTIONS]


# ------------------------------------------------------------------------------------ context

class Ctx:
    def __init__(self, args, invoke=None):
        self.args = args
        self.invoke = invoke        # run a `raster` command in this process: args -> (code, out, err)
        self.assets = None
        from .scenes import find_assets
        self.assets = find_assets(REPO, args.assets)
        self.peer = Peer(REPO, args.peer_python, args.peer_script, disabled=args.no_peer)
        self.tmp = Path(tempfile.mkdtemp(prefix="raster-bench-"))
        self.repo = REPO
        self.log = log
        self.notes = []
        self.peer_note_printed = False

    def note(self, msg):
        self.notes.append(msg)
        log(msg)

    def peer_skip(self, reason):
        msg = f"peer skipped: {reason}"
        if msg not in self.notes:
            self.notes.append(msg)
            print(msg, flush=True)

    def spot(self):
        return self.assets / "spot" if self.assets else None


def _threads_pairs():
    """(our numba threads, peer --lp-threads) pairs, fastest configuration first."""
    import numba
    pairs = [(2, None), (1, 0)]
    if numba.config.NUMBA_NUM_THREADS < 2:
        pairs = [(1, None), (1, 0)]
    return pairs


def _tkey(t):
    return f"threads_{t}"


def _pkey(lp):
    return "default" if lp is None else f"lp_threads_{lp}"


def _scene_for(ctx, wl):
    from . import scenes
    if wl.tiny:
        return scenes.tiny(wl.width, wl.height)
    if wl.sphere:
        return scenes.sphere(REPO, wl.sphere, wl.width, wl.height, wl.spp, wl.shader)
    return scenes.games101(REPO, wl.shader, wl.width, wl.height, wl.spp, ctx.assets)


def run_pair(ctx, wl, pairs, rounds, frames, warmup, compare_image=True):
    """Interleave ours and the peer: per round, for each (ours threads, peer threads) pair,
    our timed block then one peer process. -> result dict for the workload."""
    from .ours import Ours, image_diff, usable_threads
    res = {"name": wl.name, "shader": wl.shader, "width": wl.width, "height": wl.height,
           "spp": wl.spp, "scene": ("tiny procedural sphere" if wl.tiny else
                                   f"uv_sphere ~{int(wl.sphere):,} tris" if wl.sphere
                                   else f"scenes/games101/{wl.shader}.yaml"),
           "rounds": rounds, "frames": frames, "warmup": warmup, "ours": {}, "peer": {},
           "ratios": {}, "skipped": None, "notes": []}
    if not wl.tiny and not wl.sphere and ctx.assets is None:
        res["skipped"] = "Spot assets not found (use --assets DIR or RASTER_ASSETS)"
        ctx.note(f"{wl.name}: skipped: {res['skipped']}")
        return res
    res["load_before"] = machine.loadavg()
    meter = machine.CpuMeter()
    scene = _scene_for(ctx, wl)
    ours = Ours(scene)
    res["triangles"] = ours.triangles
    res["prepare_s"] = round(ours.prepare_s, 4)
    pairs = [(usable_threads(t), lp) for t, lp in pairs]
    ours.prime(pairs[0][0])
    res["first_frame"] = ours.first
    use_peer = ctx.peer.available and not wl.tiny
    if not ctx.peer.available:
        ctx.peer_skip(ctx.peer.reason)
    peer_runs = {_pkey(lp): [] for _, lp in pairs}
    peer_png = ctx.tmp / f"{wl.name}.peer.png"
    ours_img = None
    base = workload_args(wl, ctx.spot()) if use_peer else None
    for r in range(rounds):
        for i, (t, lp) in enumerate(pairs):
            log(f"{wl.name}: round {r + 1}/{rounds} ours threads={t}")
            ours.frames(t, warmup, frames)
            if i == 0 and r == 0:
                ours_img = ours.last_image.copy()
            if not use_peer:
                continue
            log(f"{wl.name}: round {r + 1}/{rounds} peer {_pkey(lp)}")
            extra = ["--frames", frames, "--warmup", warmup]
            if lp is not None:
                extra += ["--lp-threads", lp]
            if compare_image and r == 0 and i == 0:
                extra += ["--out", peer_png]
            out = ctx.peer.run(base + extra)
            if "error" in out:
                res["notes"].append(f"peer {_pkey(lp)}: {out['error']}")
                log(f"{wl.name}: peer error: {out['error']}")
            peer_runs[_pkey(lp)].append(out)
    for t, _ in pairs:
        res["ours"].setdefault(_tkey(t), ours.result(t))
    if use_peer:
        for k, runs in peer_runs.items():
            res["peer"][k] = combine(runs)
        if compare_image and peer_png.is_file() and ours_img is not None:
            res["image_check"] = image_diff(ours_img, peer_png)
            res["image_check"]["covered_px_ours"] = int((ours_img.any(axis=-1)).sum())
            res["image_check"]["covered_px_peer"] = res["peer"][_pkey(pairs[0][1])].get("covered_px")
    else:
        res["peer"] = {"skipped": "tiny scene has no peer equivalent" if wl.tiny else ctx.peer.reason}
    for t, lp in pairs:
        o, p = res["ours"].get(_tkey(t)), res["peer"].get(_pkey(lp))
        if o and isinstance(p, dict) and "median_ms" in p:
            key = f"{_tkey(t)}_vs_{_pkey(lp)}"
            res["ratios"][key] = ratio(o["median_ms"], p["median_ms"])
            res["ratios"][key + "_with_encode_vs_readback"] = ratio(o["with_encode"]["median_ms"],
                                                                    p["readback_median_ms"])
    res["load_after"] = machine.loadavg()
    res["cpu"] = meter.stop()
    return res


# ------------------------------------------------------------------------------------ sweeps

def sweep_triangles(ctx, done):
    from . import scenes
    pts = SWEEP_TRIS_QUICK if ctx.args.quick else SWEEP_TRIS
    rows = []
    for n in pts:
        wl = Workload(f"sphere-{int(n)}", "phong", 1920, 1080, sphere=n)
        r = done.get("sphere-1m-1080") if n == 1e6 else None      # same configuration: reuse
        if r is None or r.get("skipped"):
            r = run_pair(ctx, wl, _threads_pairs()[:1], 1, ctx.args.frames, ctx.args.warmup,
                         compare_image=False)
        rows.append(_sweep_row(r, {"requested": int(n), "triangles": scenes.sphere_triangles(n)}))
    return {"width": 1920, "height": 1080, "shader": "phong", "points": rows}


def sweep_resolution(ctx):
    sizes = SWEEP_RES_QUICK if ctx.args.quick else SWEEP_RES
    rows = []
    for s in sizes:
        wl = Workload(f"spot-normal-{s}", "normal", s, s)
        r = run_pair(ctx, wl, _threads_pairs()[:1], 1, ctx.args.frames, ctx.args.warmup,
                     compare_image=False)
        if r["skipped"]:
            return {"skipped": r["skipped"], "points": []}
        rows.append(_sweep_row(r, {"size": s, "pixels": s * s}))
    return {"shader": "normal", "points": rows}


def _sweep_row(r, extra):
    (tk, o), = list(r["ours"].items())[:1] or [(None, None)]
    p = next(iter(r["peer"].values()), None) if r["peer"] else None
    p = p if isinstance(p, dict) and "median_ms" in p else None
    row = dict(extra)
    row.update({"triangles": r.get("triangles", extra.get("triangles")), "ours": o,
                "ours_threads": o["threads"] if o else None,
                "peer": p, "ratio": ratio(o["median_ms"], p["median_ms"]) if o and p else None,
                "load": r.get("load_after"), "cpu": r.get("cpu")})
    if o:
        row["ours_stages_ms"] = o["stages_ms"]
    return row


def sweep_threads(ctx, done):
    r = done.get("spot-texture-1080")
    if r is None:
        wl = next(w for w in WORKLOADS if w.name == "spot-texture-1080")
        r = run_pair(ctx, wl, _threads_pairs(), ctx.args.rounds, ctx.args.frames, ctx.args.warmup)
    if r["skipped"]:
        return {"skipped": r["skipped"]}
    out = {"workload": r["name"]}
    o1, o2 = r["ours"].get("threads_1"), r["ours"].get("threads_2")
    out["ours"] = {"threads_1_ms": o1 and o1["median_ms"], "threads_2_ms": o2 and o2["median_ms"],
                   "speedup": ratio(o1 and o1["median_ms"], o2 and o2["median_ms"])}
    p0, pd = r["peer"].get("lp_threads_0"), r["peer"].get("default")
    if isinstance(p0, dict) and isinstance(pd, dict) and "median_ms" in p0 and "median_ms" in pd:
        out["peer"] = {"lp_threads_0_ms": p0["median_ms"], "default_ms": pd["median_ms"],
                       "default_threads": pd.get("llvmpipe_threads"),
                       "speedup": ratio(p0["median_ms"], pd["median_ms"])}
    else:
        out["peer"] = {"skipped": ctx.peer.reason or "peer runs failed"}
    if o1 and o2:
        out["ours_stage_speedup"] = {k: ratio(o1["stages_ms"].get(k), v)
                                     for k, v in o2["stages_ms"].items() if v and v > 0.05}
    return out


# ------------------------------------------------------------------------------------ JIT

_FALLBACK = r"""
import json, sys, time
import rasterizer
from rasterizer.frame import output
sc = rasterizer.load_scene(None)
f = rasterizer.render(sc)
output.write_image(sys.argv[1], f.color, sc.render.color_space, sc.render.exposure)
print(json.dumps({"stats": {k: f.stats[k] for k in ("jit_compile_s", "jit_cache_load_s", "timings")}}))
"""


def _jit_trace(path, pid):
    """The compile trace (RASTER_JIT_TRACE lines: pid, kernel, source, start, end, cpu s) of the
    process `pid` and its helper: {"main"/"helper": {"compile_cpu_s", "kernels": [[kernel, cpu
    s], ...] dearest first}}."""
    out = {}
    try:
        lines = [ln.split() for ln in open(path)]
    except OSError:
        return out
    for ln in lines:
        if len(ln) != 6 or ln[2] != "compiled":
            continue
        side = out.setdefault("main" if ln[0] == str(pid) else "helper",
                              {"compile_cpu_s": 0.0, "kernels": []})
        side["compile_cpu_s"] += float(ln[5])
        side["kernels"].append([ln[1], float(ln[5])])
    for side in out.values():
        side["compile_cpu_s"] = round(side["compile_cpu_s"], 2)
        side["kernels"].sort(key=lambda k: -k[1])
    return out


def _jit_process(cmd, env, label):
    trace = Path(env["RASTER_CACHE_DIR"]).parent / f"jit-trace-{label}.txt"
    trace.unlink(missing_ok=True)
    env = dict(env, RASTER_JIT_TRACE=str(trace))
    t0 = time.perf_counter()
    try:
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                env=env, cwd=str(REPO))
        try:
            out, err = proc.communicate(timeout=1200)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.communicate()
            raise
        p = subprocess.CompletedProcess(cmd, proc.returncode, out, err)
    except (OSError, subprocess.SubprocessError) as e:
        return {"run": label, "error": f"{type(e).__name__}: {e}"}
    wall = time.perf_counter() - t0
    cpu = _jit_trace(trace, proc.pid)
    if p.returncode != 0:
        tail = " | ".join((p.stderr or p.stdout).strip().splitlines()[-2:])
        return {"run": label, "error": f"exit {p.returncode}: {tail}"[:400], "wall_s": round(wall, 3)}
    text = p.stdout
    try:
        data = json.loads(text[text.index("{"):])
    except ValueError:
        return {"run": label, "error": "no JSON on stdout", "wall_s": round(wall, 3)}
    st = data.get("stats", {})
    variants = st.get("jit_variants", [])
    waits = [v["seconds"] for v in variants if v.get("kernel") == "precompile.helper"]
    return {"run": label, "wall_s": round(wall, 3),
            "helper_process": bool(waits) or "helper" in cpu,
            "helper_wait_s": round(float(sum(waits)), 3),
            "variants_compiled": sum(1 for v in variants if v.get("source") == "compiled"
                                     and v.get("kernel") != "precompile.helper"),
            "variants_loaded": sum(1 for v in variants if v.get("source") == "cache"),
            "jit_compile_s": round(float(st.get("jit_compile_s", 0.0)), 3),
            "jit_cache_load_s": round(float(st.get("jit_cache_load_s", 0.0)), 3),
            "frame_s": round(float(st.get("timings", {}).get("frame", 0.0)), 4),
            "compile_cpu": cpu}


def jit(ctx):
    """Cold compile and warm cache load in fresh processes sharing one new RASTER_CACHE_DIR."""
    cache = ctx.tmp / "jit-cache"
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env["RASTER_CACHE_DIR"] = str(cache)
    env["PYTHONPATH"] = os.pathsep.join([str(REPO)] + [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p])
    out_png = ctx.tmp / "jit.png"
    tries = []
    cli_ok = subprocess.run([sys.executable, "-c", "import cli.main"], env=env, cwd=str(REPO),
                            capture_output=True).returncode == 0
    if cli_ok:
        tries.append(([sys.executable, "-m", "cli.main", "render", "-o", str(out_png), "--json"],
                      "python -m cli.main render --json"))
    else:
        ctx.note("jit: the CLI is not importable; using the python -c fallback")
    tries.append(([sys.executable, "-c", _FALLBACK, str(out_png)],
                  "python -c 'import rasterizer; render; write_image'"))
    rows, how = [], None
    for cmd, how in tries:
        shutil.rmtree(cache, ignore_errors=True)
        cache.mkdir(parents=True)
        rows = []
        for label in ("cold", "warm"):
            log(f"jit: {label} process ({how})")
            rows.append(_jit_process(cmd, env, label))
        if "error" not in rows[0]:
            break
        ctx.note(f"jit: {how} failed ({rows[0]['error']})")
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-c", "import rasterizer"], env=env, cwd=str(REPO),
                   capture_output=True)
    imp = round(time.perf_counter() - t0, 3)
    return {"scene": "built-in default scene", "command": how, "runs": rows,
            "import_rasterizer_s": imp}


# ------------------------------------------------------------------------------------ effects

def effects(ctx):
    from .ours import Ours, usable_threads
    from .scenes import effect_scenes
    from rasterizer.core.errors import RenderError
    t = usable_threads(2)
    rows, prev = [], None
    for name, sc, note in effect_scenes():
        row = {"step": name, "note": note, "skipped": None}
        if sc is None:
            row["skipped"] = note
            rows.append(row)
            ctx.note(f"effects: {name}: {note}")
            continue
        log(f"effects: {name}")
        try:
            o = Ours(sc)
            o.prime(t)
            o.frames(t, ctx.args.warmup, ctx.args.frames * max(1, ctx.args.rounds))
        except (RenderError, NotImplementedError, ValueError) as e:
            row["skipped"] = f"skipped: renderer failed ({type(e).__name__}: {e})"[:300]
            rows.append(row)
            ctx.note(f"effects: {name}: {row['skipped']}")
            continue
        res = o.result(t)
        row.update({"triangles": o.triangles, "spp": sc.render.samples,
                    "lights": len(sc.lights.points), "prepare_s": round(o.prepare_s, 4),
                    "first_frame": o.first, "frame": {k: res[k] for k in ("median_ms", "min_ms",
                                                                         "max_ms", "q1_ms", "q3_ms", "n")},
                    "stages_ms": res["stages_ms"], "threads": res["threads"],
                    "added_ms": round(res["median_ms"] - prev, 4) if prev is not None else None})
        prev = res["median_ms"]
        rows.append(row)
        del o
    return {"width": EFFECT_SIZE[0], "height": EFFECT_SIZE[1], "rows": rows}


from .scenes import EFFECT_BASE  # noqa: E402
EFFECT_SIZE = (EFFECT_BASE["render"]["width"], EFFECT_BASE["render"]["height"])


# ------------------------------------------------------------------------------------ main

@click.command("bench", short_help="Run the benchmark suite (ours vs llvmpipe, side by side).",
               help=HELP, context_settings={"max_content_width": 100})
@bench_options
def command(**opts):
    """`raster bench` and `python -m benchmarks`."""
    args = make_args(**opts)
    if args.list:
        click.echo("\n".join(all_names()))
        return
    rc = run(args, select(args))
    if rc:
        raise SystemExit(rc)


def main(argv=None) -> int:
    """python -m benchmarks ARGS: exit code 0 / 1 / 2 (usage errors), never SystemExit."""
    try:
        command.main(args=sys.argv[1:] if argv is None else list(argv),
                     prog_name="python -m benchmarks", standalone_mode=False)
    except click.exceptions.Exit as e:
        return e.exit_code
    except click.ClickException as e:
        e.show()
        return e.exit_code
    except click.exceptions.Abort:
        return 130
    except SystemExit as e:
        return e.code if isinstance(e.code, int) else (0 if e.code is None else 2)
    return 0


def run(args, chosen, invoke=None) -> int:
    """Run the chosen workloads and sections; print the report. -> exit code. invoke runs a
    `raster` command in this process (given by the CLI; without it, commands run as processes)."""
    ctx = Ctx(args, invoke)
    load_before = machine.loadavg()
    info = machine.describe(REPO)
    ctx.peer.probe()
    if not ctx.peer.available:
        ctx.peer_skip(ctx.peer.reason)
    if ctx.assets is None:
        ctx.note("Spot assets not found: Spot workloads are skipped (use --assets DIR)")
    out = {"schema": SCHEMA, "started": time.strftime("%Y-%m-%dT%H:%M:%S%z"), "machine": info,
           "peer": {"available": ctx.peer.available, "reason": ctx.peer.reason,
                    "python": ctx.peer.python, "script": ctx.peer.script, **ctx.peer.info},
           "config": {"quick": args.quick, "frames": args.frames, "warmup": args.warmup,
                      "rounds": args.rounds, "selected": chosen,
                      "assets": str(ctx.assets) if ctx.assets else None},
           "load_before": load_before, "workloads": [], "sweeps": {}, "jit": None,
           "effects": None, "contention": None, "notes": ctx.notes}
    done = {}
    t_start = time.perf_counter()
    meter = machine.CpuMeter()
    def guarded(name, fn, *a):
        """One workload/section; a failure (the library is edited concurrently) is recorded and
        the suite goes on."""
        try:
            return fn(*a)
        except (KeyboardInterrupt, SystemExit):
            raise
        except Exception as e:  # noqa: BLE001
            ctx.note(f"{name}: failed: {type(e).__name__}: {e}"[:400])
            return {"name": name, "skipped": f"failed: {type(e).__name__}: {e}"[:400]}

    try:
        for wl in WORKLOADS:
            if wl.name in chosen:
                r = guarded(wl.name, run_pair, ctx, wl, _threads_pairs(), args.rounds, args.frames,
                            args.warmup)
                if "ours" in r:
                    done[wl.name] = r
                out["workloads"].append(r)
        for sec in SECTIONS:
            if sec.name in chosen:
                run_section(ctx, sec, out, done, guarded)
    except KeyboardInterrupt:
        ctx.note("interrupted: partial results")
        out["interrupted"] = True
    finally:
        shutil.rmtree(ctx.tmp, ignore_errors=True)
    info["numba_threading_layer"] = machine.threading_layer()
    out["load_after"] = machine.loadavg()
    out["cpu"] = meter.stop()
    out["elapsed_s"] = round(time.perf_counter() - t_start, 1)
    print(report.markdown(out))
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=1, default=_plain) + "\n")
        log(f"wrote {args.json}")
    if args.plot:
        msg = report.plot(out, args.plot)
        log(msg)
    return 130 if out.get("interrupted") else 0


def run_section(ctx, sec, out, done, guarded):
    """Run one Section row (benchmarks/options.py) and store its result at its key in `out`."""
    import importlib
    fn = getattr(importlib.import_module(f".{sec.module}", __package__), sec.func)
    a = ctx.args
    args = {"ctx": (), "done": (done,), "rounds": (a.rounds,),
            "frames": (a.rounds, a.frames, a.warmup)}[sec.call]
    *path, last = sec.key.split(".")
    node = out
    for k in path:
        node = node.setdefault(k, {})
    node[last] = guarded(sec.name, fn, ctx, *args)


def _plain(x):
    try:
        return x.item()
    except AttributeError:
        return str(x)
