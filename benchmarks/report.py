"""Markdown report and the optional scaling plot."""
from .ours import STAGES


def _ms(x):
    if x is None:
        return "–"
    if x >= 100:
        return f"{x:.0f}"
    if x >= 10:
        return f"{x:.1f}"
    return f"{x:.2f}"


def _spread(s):
    """'median [min–max]' of a summary dict (ours or peer)."""
    if not isinstance(s, dict) or s.get("median_ms") is None:
        return "–"
    return f"{_ms(s['median_ms'])} [{_ms(s.get('min_ms'))}–{_ms(s.get('max_ms'))}]"


def _enc(s):
    return _spread(s.get("with_encode")) if isinstance(s, dict) else "–"


def _readback(p):
    if not isinstance(p, dict) or p.get("readback_median_ms") is None:
        return "–"
    return f"{_ms(p['readback_median_ms'])} [{_ms(p['readback_min_ms'])}–{_ms(p['readback_max_ms'])}]"


def _x(r):
    return "–" if r is None else f"{r:.2f}×"


def _others(cpu):
    if not cpu:
        return "?"
    return f"{100 * cpu['others_share']:.0f}%/{100 * cpu['steal_share']:.0f}%"


def _table(head, rows):
    out = ["| " + " | ".join(head) + " |",
           "|" + "|".join("---" if i == 0 else "---:" for i in range(len(head))) + "|"]
    out += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(out)


def _load(x):
    return "/".join(f"{v:.2f}" for v in x) if x else "?"


def header(res):
    m, p, c = res["machine"], res["peer"], res["config"]
    lines = ["# raster benchmarks", ""]
    cores = f"{m['logical_cpus']} logical CPUs" + (f", {m['physical_cores']} cores" if m.get("physical_cores") else "")
    lines.append(f"- machine: {m.get('cpu') or '?'}; {cores}; {m['platform']}")
    lines.append(f"- ours: raster {m.get('raster')} (git {m.get('git')}), numba {m['numba']} "
                 f"(llvmlite {m['llvmlite']}, threading layer {m.get('numba_threading_layer') or '?'}, "
                 f"NUMBA_NUM_THREADS {m['numba_num_threads']}), numpy {m['numpy']}, python {m['python']}")
    if p.get("available"):
        lines.append(f"- peer: {p.get('renderer')}, {p.get('gl_version')} via {p.get('backend')}, "
                     f"moderngl {p.get('moderngl')} (python {p.get('python')})")
    else:
        lines.append(f"- peer skipped: {p.get('reason')}")
    lines.append(f"- load average (1/5/15 min): before {_load(res.get('load_before'))}, "
                 f"after {_load(res.get('load_after'))}; elapsed {res.get('elapsed_s', '?')} s")
    cpu = res.get("cpu")
    if cpu:
        lines.append(f"- CPU time during the run: others {100 * cpu['others_share']:.0f}%, hypervisor steal "
                     f"{100 * cpu['steal_share']:.0f}%, this suite {100 * cpu['ours_share']:.0f}% of "
                     f"{m['logical_cpus']} CPUs (the load average includes our own threads)")
    lines.append(f"- method: per workload {c['rounds']} interleaved round(s) of [ours 2 threads, peer "
                 f"default, ours 1 thread, peer LP_NUM_THREADS=0], each {c['warmup']} warm-up + "
                 f"{c['frames']} timed frames (peer: one process per block). Times in ms: "
                 "median [min–max]; peer median = median of per-process medians.")
    lines.append("- ours 'frame' = frame.stats timings['frame'] (render to the linear float buffer, "
                 "JIT excluded); peer 'frame' = render + glFinish. '+8-bit' = ours frame with the "
                 "8-bit image written in the tile loop (render(encode8=True)) vs the peer's render + "
                 "glReadPixels.")
    return lines


def workloads(res):
    ws = [w for w in res["workloads"]]
    if not ws:
        return []
    lines = ["", "## Workloads: frame time", ""]
    rows, rows8, img, skipped = [], [], [], []
    for w in ws:
        if w.get("skipped"):
            skipped.append(f"- {w['name']}: skipped: {w['skipped']}")
            continue
        o, p, r = w["ours"], w["peer"], w["ratios"]
        size = f"{w['width']}×{w['height']}"
        o2, o1 = o.get("threads_2"), o.get("threads_1")
        pd, p0 = p.get("default"), p.get("lp_threads_0")
        rows.append([w["name"], f"{w.get('triangles', 0):,}", size, w["spp"], _spread(o2), _spread(pd),
                     _x(r.get("threads_2_vs_default")), _spread(o1), _spread(p0),
                     _x(r.get("threads_1_vs_lp_threads_0")), _others(w.get("cpu"))])
        rows8.append([w["name"], _enc(o2), _readback(pd), _x(r.get("threads_2_vs_default_with_encode_vs_readback")),
                      _enc(o1), _readback(p0), _x(r.get("threads_1_vs_lp_threads_0_with_encode_vs_readback"))])
        ic = w.get("image_check")
        if ic and "error" not in ic:
            img.append([w["name"], f"{ic.get('covered_px_ours'):,}", f"{ic.get('covered_px_peer') or 0:,}",
                        f"{ic['mean_abs']:.2f}", f"{ic['p99_abs']:.0f}", f"{100 * ic['frac_gt_8']:.2f}%"])
    lines.append(_table(["workload", "triangles", "size", "spp", "ours 2 thr", "peer default",
                         "ours/peer", "ours 1 thr", "peer LP=0", "ours/peer", "others/steal CPU"], rows))
    lines += ["", "## Workloads: including the 8-bit output", ""]
    lines.append(_table(["workload", "ours 2 thr +8-bit", "peer default +readback", "ours/peer",
                         "ours 1 thr +8-bit", "peer LP=0 +readback", "ours/peer"], rows8))
    if img:
        lines += ["", "Image check (first round, 8-bit, ours vs peer): covered pixels, mean and p99 of "
                  "|Δ| in 0..255, share of pixels off by more than 8/255.", ""]
        lines.append(_table(["workload", "covered ours", "covered peer", "mean |Δ|", "p99 |Δ|", "> 8/255"], img))
    for key, label in (("threads_2", "2 threads"), ("threads_1", "1 thread")):
        srows = []
        for w in ws:
            o = (w.get("ours") or {}).get(key)
            if not o:
                continue
            st = o["stages_ms"]
            srows.append([w["name"]] + [_ms(st.get(k)) if k in st else "–" for k in STAGES]
                         + [_ms(o["median_ms"])])
        if srows:
            lines += ["", f"## Per-stage breakdown (ours, {label}, median ms)", "",
                      "vertex, clip_setup, bin, tiles: wall time of the front end's stages and of "
                      "the tile loop; raster … resolve: the tile loop's phases (instrumented "
                      "frames, 8-bit output on), CPU time summed over tiles and workers.", ""]
            lines.append(_table(["workload"] + list(STAGES) + ["frame"], srows))
    lines += skipped and ([""] + skipped) or []
    return lines


def sweeps(res):
    sw = res.get("sweeps") or {}
    lines = []
    t = sw.get("triangles")
    if t and t.get("skipped"):
        lines += ["", f"## Scaling: triangles — skipped: {t['skipped']}"]
    elif t:
        lines += ["", f"## Scaling: triangles (UV sphere, {t['width']}×{t['height']}, Blinn-Phong, "
                  "ours 2 threads vs peer default)", ""]
        rows = []
        for p in t["points"]:
            o = p.get("ours")
            mtri = (p["triangles"] / (o["median_ms"] * 1e3)) if o and o["median_ms"] else None
            rows.append([f"{p['triangles']:,}", _spread(o), _spread(p.get("peer")), _x(p.get("ratio")),
                         f"{mtri:.3g}" if mtri else "–",
                         _ms((p.get("ours_stages_ms") or {}).get("raster")),
                         _ms((p.get("ours_stages_ms") or {}).get("shade")), _others(p.get("cpu"))])
        lines.append(_table(["triangles", "ours ms", "peer ms", "ours/peer", "ours Mtri/s",
                             "ours raster (CPU)", "ours shade (CPU)", "others/steal CPU"], rows))
    r = sw.get("resolution")
    if r:
        lines += ["", "## Scaling: resolution (Spot, normal shader, ours 2 threads vs peer default)", ""]
        if r.get("skipped"):
            lines.append(f"skipped: {r['skipped']}")
        rows = []
        for p in r["points"]:
            o = p.get("ours")
            mpx = (p["pixels"] / (o["median_ms"] * 1e3)) if o and o["median_ms"] else None
            rows.append([f"{p['size']}²", f"{p['pixels']:,}", _spread(o), _spread(p.get("peer")),
                         _x(p.get("ratio")), f"{mpx:.3g}" if mpx else "–", _others(p.get("cpu"))])
        if rows:
            lines.append(_table(["size", "pixels", "ours ms", "peer ms", "ours/peer", "ours Mpx/s",
                                 "others/steal CPU"], rows))
    th = sw.get("threads")
    if th:
        lines += ["", "## Threads: 1 vs 2 (spot 1920×1080 texture)", ""]
        if th.get("skipped"):
            lines.append(f"skipped: {th['skipped']}")
        else:
            o, p = th["ours"], th["peer"]
            rows = [["ours (numba threads)", _ms(o["threads_1_ms"]), _ms(o["threads_2_ms"]), _x(o["speedup"])]]
            if "speedup" in p:
                rows.append([f"peer (LP_NUM_THREADS=0 vs default = {p.get('default_threads')} workers)",
                             _ms(p["lp_threads_0_ms"]), _ms(p["default_ms"]), _x(p["speedup"])])
            else:
                rows.append(["peer", "–", "–", p.get("skipped", "–")])
            lines.append(_table(["renderer", "1 thread ms", "2 threads ms", "speedup"], rows))
            ss = th.get("ours_stage_speedup")
            if ss:
                lines.append("")
                lines.append("ours per-stage speedup: " + ", ".join(f"{k} {_x(v)}" for k, v in ss.items()))
    return lines


def jit(res):
    j = res.get("jit")
    if not j:
        return []
    if j.get("skipped"):
        return ["", f"## JIT — skipped: {j['skipped']}"]
    lines = ["", f"## JIT: fresh processes, {j['scene']} ({j['command']})", ""]
    rows = []
    for r in j["runs"]:
        if "error" in r:
            rows.append([r["run"], "–", "–", "–", r.get("wall_s", "–"), r["error"]])
            continue
        note = []
        if "variants_compiled" in r:
            note.append(f"{r['variants_compiled']} variants compiled here, "
                        f"{r['variants_loaded']} loaded")
        if r.get("helper_process"):
            note.append(f"shading stages compiled by the helper process (waited "
                        f"{r['helper_wait_s']:.2f} s for it)")
        rows.append([r["run"] + (" (empty RASTER_CACHE_DIR)" if r["run"] == "cold" else " (cache from the cold run)"),
                     f"{r['jit_compile_s']:.2f}", f"{r['jit_cache_load_s']:.2f}",
                     _ms(r["frame_s"] * 1e3), f"{r['wall_s']:.2f}", "; ".join(note)])
    lines.append(_table(["process", "first-frame compile s", "cache load s", "frame ms (excl. JIT)",
                         "process wall s", "note"], rows))
    cold = next((r for r in j["runs"] if r["run"] == "cold" and r.get("compile_cpu")), None)
    if cold:
        lines.append("")
        lines.append("Cold start, compile CPU time per process (thread time of each compiled "
                     "variant; dearest kernels):")
        lines.append("")
        for side in ("main", "helper"):
            c = cold["compile_cpu"].get(side)
            if c:
                top = ", ".join(f"{k} {s:.2f}" for k, s in c["kernels"][:6])
                lines.append(f"- {side} process: {c['compile_cpu_s']:.2f} s over "
                             f"{len(c['kernels'])} kernels ({top})")
    if j.get("import_rasterizer_s") is not None:
        lines += ["", f"`python -c 'import rasterizer'` alone: {j['import_rasterizer_s']:.2f} s."]
    return lines


def effects(res):
    e = res.get("effects")
    if not e:
        return []
    if e.get("skipped"):
        return ["", f"## Effect cost — skipped: {e['skipped']}"]
    lines = ["", f"## Effect cost (procedural sphere, {e['width']}×{e['height']}, effects added one at a time, "
             "ours 2 threads)", ""]
    rows = []
    for r in e["rows"]:
        if r.get("skipped"):
            rows.append([r["step"], "–", "–", "–", "–", "–", "–", r["skipped"]])
            continue
        rows.append([r["step"], f"{r['triangles']:,}", r["spp"], r["lights"], f"{r['prepare_s']:.2f}",
                     _spread(r["frame"]), "–" if r["added_ms"] is None else f"{r['added_ms']:+.2f}",
                     r.get("note") or ""])
    lines.append(_table(["step", "triangles", "spp", "lights", "prepare s", "frame ms",
                         "added ms", "note"], rows))
    srows = [[r["step"]] + [_ms(r["stages_ms"].get(k)) if k in r["stages_ms"] else "–" for k in STAGES]
             + [_ms(r["frame"]["median_ms"])] for r in e["rows"] if not r.get("skipped")]
    if srows:
        lines += ["", "Effect cost per stage (median ms; 'prepare' = Renderer() set-up incl. "
                  "tessellation, not in the frame):", ""]
        lines.append(_table(["step"] + list(STAGES) + ["frame"], srows))
    return lines


def contention(res):
    c = res.get("contention")
    if not c:
        return []
    if c.get("skipped"):
        return ["", f"## Shared cores — skipped: {c['skipped']}"]
    lines = ["", f"## Shared cores: {c['workload']}, ours {c['threads']} threads vs llvmpipe "
             "default threads, under neighbours started by the suite", "",
             f"{c['rounds']} interleaved rounds × ({c['warmup']} warm-up + {c['frames']} timed "
             "frames); per round and condition the neighbours are started, our block runs, then "
             "one peer process, then the neighbours are ended. Median [min–max] over all rounds' "
             "frames; peer = median of its per-process medians.", ""]
    rows = []
    for r in c["rows"]:
        load = r.get("load_1m") or []
        rows.append([r["neighbour"], _spread(r["ours"]), _spread(r["peer"]), _x(r.get("ratio")),
                     _x(r.get("ours_slowdown")), _x(r.get("peer_slowdown")),
                     " / ".join(f"{v:.3g}" for v in r.get("ours_round_medians_ms") or []),
                     f"{min(load):.2f}–{max(load):.2f}" if load else "?"])
    lines.append(_table(["neighbour on the same cores", "ours ms", "llvmpipe ms", "ours/llvmpipe",
                         "ours vs idle", "llvmpipe vs idle", "ours per round", "load 1 min"],
                        rows))
    return lines


def markdown(res):
    lines = header(res)
    lines += workloads(res) + sweeps(res) + effects(res) + jit(res) + contention(res)
    from .distributed import markdown as distributed_markdown
    from .moving import markdown as moving_markdown
    lines += moving_markdown(res.get("moving"))
    from .shadowed import markdown as shadows_markdown
    lines += shadows_markdown(res.get("shadows"))
    from .filtering import markdown as filtering_markdown
    lines += filtering_markdown(res.get("filtering"))
    from .area import markdown as area_markdown
    lines += area_markdown(res.get("area_lights"))
    from .transparent import markdown as transparency_markdown
    lines += transparency_markdown(res.get("transparency"))
    from .pbr import markdown as pbr_markdown
    lines += pbr_markdown(res.get("pbr"))
    lines += distributed_markdown(res.get("distributed"))
    from .startup import markdown as startup_markdown
    lines += startup_markdown(res.get("startup"), res.get("jit"), res.get("distributed"))
    notes = [n for n in res.get("notes", []) if n and not n.startswith("peer skipped")]
    if notes:
        lines += ["", "Notes:"] + [f"- {n}" for n in notes]
    return "\n".join(lines) + "\n"


def plot(res, path):
    """Log-log plots of the two scaling sweeps; returns a one-line status message."""
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return "plot skipped: matplotlib is not installed"
    sw = res.get("sweeps") or {}
    panels = [(k, sw[k]) for k in ("triangles", "resolution") if sw.get(k) and sw[k].get("points")]
    if not panels:
        return "plot skipped: no scaling sweep in this run (--only sweep-triangles,sweep-resolution)"
    fig, axes = plt.subplots(1, len(panels), figsize=(6 * len(panels), 4.5), squeeze=False)
    for ax, (kind, data) in zip(axes[0], panels):
        xk = "triangles" if kind == "triangles" else "pixels"
        for who, style in (("ours", "o-"), ("peer", "s--")):
            pts = [(p[xk], p[who]["median_ms"]) for p in data["points"]
                   if isinstance(p.get(who), dict) and p[who].get("median_ms")]
            if pts:
                xs, ys = zip(*pts)
                lo = [p[who]["median_ms"] - p[who]["min_ms"] for p in data["points"]
                      if isinstance(p.get(who), dict) and p[who].get("median_ms")]
                hi = [p[who]["max_ms"] - p[who]["median_ms"] for p in data["points"]
                      if isinstance(p.get(who), dict) and p[who].get("median_ms")]
                ax.errorbar(xs, ys, yerr=[lo, hi], fmt=style, capsize=3,
                            label="ours (numba, 2 threads)" if who == "ours" else "llvmpipe (default threads)")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("triangles" if kind == "triangles" else "pixels")
        ax.set_ylabel("frame time, ms (median, min–max)")
        ax.set_title("UV sphere, 1920×1080, Blinn-Phong" if kind == "triangles"
                     else "Spot, normal shader, square images")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend()
    m = res["machine"]
    fig.suptitle(f"raster vs llvmpipe — {m.get('cpu') or '?'}, load {_load(res.get('load_before'))}", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return f"wrote {path}"
