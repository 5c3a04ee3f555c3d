"""The benchmark suite runs end to end on a tiny workload and writes the documented JSON schema.
No assertions on timings (the machine is shared)."""
import json
import os

import benchmarks
from benchmarks import suite


def _summary_ok(s):
    assert set(s) >= {"median_ms", "min_ms", "max_ms", "q1_ms", "q3_ms", "n"}
    assert s["n"] >= 1
    assert s["min_ms"] <= s["median_ms"] <= s["max_ms"]


def test_quick_json_schema(tmp_path, capsys):
    from benchmarks.scenes import find_assets
    name = "spot-normal-700" if find_assets(suite.REPO) else "tiny-phong-128"
    out = tmp_path / "bench.json"
    rc = benchmarks.main(["--quick", "--only", name, "--frames", "2", "--warmup", "0",
                          "--json", str(out)])
    assert rc == 0
    md = capsys.readouterr().out
    assert "# raster benchmarks" in md and name in md and "load average" in md

    res = json.loads(out.read_text())
    assert res["schema"] == suite.SCHEMA
    for key in ("machine", "peer", "config", "load_before", "load_after", "workloads", "sweeps",
                "jit", "effects", "contention", "notes"):
        assert key in res
    assert res["machine"]["logical_cpus"] >= 1 and res["machine"]["numba"]
    assert res["config"]["selected"] == [name]
    (w,) = res["workloads"]
    assert w["name"] == name and w["skipped"] is None and w["triangles"] > 0
    assert "cpu" in w and "load_before" in w and "load_after" in w
    assert w["ours"], "no timed configurations"
    for key, o in w["ours"].items():
        assert key.startswith("threads_")
        _summary_ok(o)
        _summary_ok(o["with_encode"])
        assert o["n"] == 2
        assert {"vertex", "bin", "tiles", "raster", "shade", "resolve"} <= set(o["stages_ms"])
        assert o["jit_during_timed_s"] == 0.0
    if res["peer"]["available"] and name.startswith("spot"):
        for key, p in w["peer"].items():
            if "error" in p:
                continue
            assert p["median_ms"] > 0 and p["readback_median_ms"] > 0
        assert all(isinstance(v, float) or v is None for v in w["ratios"].values())
    else:
        assert "peer skipped" in md or "skipped" in json.dumps(w["peer"])


def test_only_rejects_unknown_name(capsys):
    assert benchmarks.main(["--only", "no-such-workload"]) == 2
    assert "matches nothing" in capsys.readouterr().err


def test_list_names(capsys):
    assert benchmarks.main(["--list"]) == 0
    names = capsys.readouterr().out.split()
    assert "spot-normal-700" in names and "effects" in names and "jit" in names


def test_contention_neighbours_are_started_and_ended_by_pid():
    """The contention section's neighbours run until stopped (or their own deadline) and are
    ended by their PIDs: nothing outlives the section."""
    import os
    import time
    from benchmarks import contention
    nb = contention.Neighbours(("busy", "busy"), suite.REPO, None)
    pids = [p.pid for p in nb.procs]
    assert len(pids) == 2 and all(p.poll() is None for p in nb.procs)
    t0 = time.process_time()
    nb.stop()
    assert nb.procs == [] and time.process_time() - t0 < 1
    for pid in pids:
        try:
            os.kill(pid, 0)
            alive = True
        except ProcessLookupError:
            alive = False
        assert not alive, pid


def test_raster_bench_is_a_click_command_with_the_suites_options():
    """`raster bench` and `python -m benchmarks` share one declaration of the options; usage errors
    are one line and exit 2, without importing the suite for --help."""
    from click.testing import CliRunner
    from cli.main import cli
    r = CliRunner().invoke(cli, ["bench", "--help"])
    assert r.exit_code == 0
    for opt in ("--quick", "--only NAME", "--frames", "--warmup", "--rounds", "--json FILE",
                "--plot FILE.png", "--peer-python", "--peer-script", "--no-peer", "--assets",
                "--pyrender-python"):
        assert opt in r.output
    assert "contention" in r.output and "moving" in r.output      # the sections are listed
    r = CliRunner().invoke(cli, ["bench", "--frames", "0"])
    assert r.exit_code == 2 and "'--frames': 0 is not in the range x>=1" in r.output
    r = CliRunner().invoke(cli, ["bench", "--list"])
    assert r.exit_code == 0 and r.output.split() == suite.all_names()
    assert benchmarks.main(["--rounds", "nan"]) == 2


def test_cli_start_up_does_not_import_the_suite():
    import subprocess
    import sys
    code = ("import sys; from click.testing import CliRunner; from cli.main import cli; "
            "r = CliRunner().invoke(cli, ['bench', '--help']); "
            "print(r.exit_code, 'benchmarks.suite' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=str(suite.REPO))
    assert out.stdout.split() == ["0", "False"], out.stderr[-800:]


def test_shadows_section_tiny():
    """The shadows section on a tiny frame: three kinds per size, maps rendered only by the
    kind that renders them every frame, and its table."""
    import pytest
    from benchmarks import shadowed
    from benchmarks.scenes import find_assets
    assets = find_assets(suite.REPO)
    if assets is None:
        pytest.skip("Spot assets not found")

    class Ctx:
        log = staticmethod(lambda msg: None)
    Ctx.assets = assets
    m = shadowed.run(Ctx(), rounds=2, frames=1, warmup=0, sizes=((64, 48),))
    assert [r["kind"] for r in m["rows"]] == list(shadowed.KINDS)
    n = m["threads"][0]
    by = {r["kind"]: r[f"threads_{n}"] for r in m["rows"]}
    # the maps (of 7) holding tiles that the receivers in view sample, every frame
    assert 1 <= by["maps rendered"]["maps_per_frame"] <= 7
    assert by["maps reused"]["maps_per_frame"] == 0
    assert by["no shadows"]["maps_per_frame"] == 0 and m["texels"] == 7 * 2048 * 2048
    assert 0 < by["maps rendered"]["shadow_share"] < 1 and by["no shadows"]["vs_no_shadows"] == 1
    for r in m["rows"]:
        for t in m["threads"]:
            _summary_ok(r[f"threads_{t}"]["frame"])
            assert len(r[f"threads_{t}"]["round_medians_ms"]) == 2
    md = "\n".join(shadowed.markdown(m))
    assert "| 64×48 | maps rendered |" in md and "shadow-pass share" in md
    assert "CPU vs no shadows" in md and by["maps rendered"]["cpu"]["median_ms"] > 0
    assert by["maps rendered"]["map_tiles_per_frame"] >= by["maps rendered"]["maps_per_frame"]
    if not os.environ.get("RASTER_PYRENDER_PYTHON"):       # no pyrender venv: a skipped row
        assert m["pyrender"] == {"skipped": "no pyrender venv (--pyrender-python or "
                                            "RASTER_PYRENDER_PYTHON)"}
        assert "pyrender's shadowed frame — skipped: no pyrender venv" in md


def test_shadows_section_pyrender_table():
    """pyrender's rows: ours, pyrender's median and per-process medians, the ratio; a failed
    pyrender process is a dash, not an error."""
    from benchmarks import shadowed
    s = {"median_ms": 10.0, "min_ms": 9.0, "max_ms": 12.0, "q1_ms": 9.5, "q3_ms": 11.0, "n": 3}
    p = {"threads": 2, "rows": [
        {"kind": "no shadows", "ours": s, "ratio": 0.25,
         "pyrender": {"median_ms": 40.0, "min_ms": 38.0, "process_medians_ms": [40.0, 41.0]}},
        {"kind": "shadowed, maps rendered", "ours": s, "ratio": None,
         "pyrender": {"error": "exit 1: no EGL"}}]}
    md = shadowed.pyrender_markdown(p)
    assert "| no shadows | 10 [9–12] | 40 (min 38) | 40 / 41 | 0.25× |" in md
    assert "| shadowed, maps rendered | 10 [9–12] | — |  | — |" in md


def test_filtering_section_tiny():
    """The filtering section on a tiny frame: trilinear and both anisotropic kinds, ratios to
    trilinear, and its table."""
    from benchmarks import filtering

    class Ctx:
        log = staticmethod(lambda msg: None)
    m = filtering.run(Ctx(), rounds=2, frames=1, warmup=0, sizes=((64, 48),), threads=1)
    assert [r["kind"] for r in m["rows"]] == [k for k, _ in filtering.KINDS]
    assert m["rows"][0]["vs_trilinear"] == 1
    for r in m["rows"]:
        _summary_ok(r["frame"])
        assert len(r["round_medians_ms"]) == 2
    md = "\n".join(filtering.markdown(m))
    assert "| 64×48 | anisotropic ×16 |" in md and "vs trilinear" in md


def test_area_lights_section_tiny():
    """The area-lights section on a tiny frame: unshadowed and shadowed kinds, each area light's
    ratio to the point light of its kind, its table."""
    import pytest
    from benchmarks import area
    from benchmarks.scenes import find_assets
    assets = find_assets(suite.REPO)
    if assets is None:
        pytest.skip("Spot assets not found")

    class Ctx:
        log = staticmethod(lambda msg: None)
    Ctx.assets = assets
    m = area.run(Ctx(), rounds=2, frames=1, warmup=0, sizes=((48, 48),), threads=1)
    assert [r["kind"] for r in m["rows"]] == list(area.KINDS)
    assert m["rows"][0]["vs_point"] == 1 and m["rows"][2]["vs_point"] == 1
    for r in m["rows"]:
        _summary_ok(r["frame"])
    md = "\n".join(area.markdown(m))
    assert "| 48×48 | area light |" in md and "vs point light" in md
    assert "| 48×48 | area light, soft shadow |" in md
    assert "| 48×48 | area light, soft shadow, pbr |" in md and m["rows"][4]["vs_point"] == 1


def test_startup_section_reports_every_target_with_its_verdict():
    """The start-up section's table: each of the issue's targets with the measured value and
    met / missed / not measured (numbers made up here; the section itself runs processes)."""
    from benchmarks import startup
    scene = {"import_ms": 300.0, "target_ms": 150.0, "load_ms": 10.0, "prepare_ms": 80.0,
             "first_frame_ms": 400.0, "warm_frame_ms": 20.0, "prepare_warm_ms": 5.0,
             "first_frame_warm_cache_ms": 390.0}
    res = {"rounds": 3, "whole": {"command": "raster render x.yaml", "ours": {"median_ms": 900.0},
                                  "peer": {"median_ms": 600.0}, "ratio": 1.5,
                                  "ratio_range": [1.4, 1.6]},
           "scenes": [dict(scene, scene="a.yaml"), dict(scene, scene="b.yaml", prepare_ms=120.0)],
           "prepare_sum_ms": 200.0, "golden": {"wall": {"median_ms": 1200.0}}}
    text = "\n".join(startup.markdown(res, jit={"runs": [{"wall_s": 12.5}]}))
    assert "| a.yaml | 300 | 150 | 10 | 80 | 5 | 400 | 20 | 380 |" in text
    assert "| warm whole process / peer | 1.5× | ≤ 1.3× | missed |" in text
    assert "| Renderer(scene), slowest scene, empty cache | 120 ms | ≤ 100 ms | missed |" in text
    assert "| Renderer(scene), summed, empty cache | 200 ms | ≤ 300 ms | met |" in text
    assert "| Renderer(scene), slowest scene, warm cache | 5 ms | ≤ 20 ms | met |" in text
    assert "| first frame − warm frame, worst scene | 380 ms | ≤ 150 ms | missed |" in text
    assert "| raster golden check, whole process | 1.2 s | ≤ 1.5 s | met |" in text
    assert "| first run, empty kernel cache (jit section) | 12.5 s | ≤ 10 s | missed |" in text
    assert "(distributed section) | — | ≥ 1.5× | not measured |" in text
    assert "startup" in suite.all_names()


def test_transparency_section_tiny():
    """The transparency section on a tiny frame: every method per layer count against the same
    panes drawn opaque, exactly layers x pixels fragments for the blending kinds, and its table."""
    from benchmarks import transparent

    class Ctx:
        log = staticmethod(lambda msg: None)
    m = transparent.run(Ctx(), rounds=2, frames=1, warmup=0, layers=(1, 4), size=(32, 18))
    assert [(r["layers"], r["kind"]) for r in m["rows"]] == [
        (L, k) for L in (1, 4) for k in transparent.KINDS]
    for r in m["rows"]:
        _summary_ok(r["frame"])
        assert len(r["round_medians_ms"]) == 2
        assert r["fragments"] == (0 if r["kind"] == "opaque" else r["layers"] * 32 * 18)
        assert (r["vs_opaque"] == 1) == (r["kind"] == "opaque") or r["kind"] != "opaque"
    md = "\n".join(transparent.markdown(m))
    assert "| 4 | weighted |" in md and "vs opaque" in md


def test_every_section_row_runs_something_and_is_listed():
    """A section is one row of benchmarks.options.SECTIONS: its function exists and takes the
    arguments its row says, --help and --list name it, and its JSON key is unique."""
    import importlib
    import inspect

    from benchmarks.options import HELP, SECTIONS
    arity = {"ctx": 1, "done": 2, "rounds": 2, "frames": 4}
    for sec in SECTIONS:
        fn = getattr(importlib.import_module(f"benchmarks.{sec.module}"), sec.func)
        params = [p for p in inspect.signature(fn).parameters.values()
                  if p.default is inspect.Parameter.empty]
        assert len(params) == arity[sec.call], (sec.name, params)
        assert f"  {sec.name:<16} {sec.help[0]}" in HELP
    assert len({s.key for s in SECTIONS}) == len({s.name for s in SECTIONS}) == len(SECTIONS)
    assert suite.all_names()[-len(SECTIONS):] == [s.name for s in SECTIONS]


def test_jit_section_reports_each_processs_compile_cpu(tmp_path):
    """The cold row names the main process's and the helper's compile CPU time and their
    dearest kernels, read from the compile trace (RASTER_JIT_TRACE lines: pid, kernel, source,
    start, end, cpu s); cache loads do not count."""
    from benchmarks import report, suite
    trace = tmp_path / "trace.txt"
    trace.write_text("11 maps.setup_maps compiled 1.0 4.0 3.25\n"
                     "12 lighting.shade_lights/shadows compiled 2.0 8.0 5.5\n"
                     "11 raster.raster_tile compiled 4.0 6.0 1.75\n"
                     "11 tiles.encode_tile cache 8.0 8.1 0.01\n")
    cpu = suite._jit_trace(trace, 11)
    assert cpu == {"main": {"compile_cpu_s": 5.0, "kernels": [["maps.setup_maps", 3.25],
                                                             ["raster.raster_tile", 1.75]]},
                   "helper": {"compile_cpu_s": 5.5,
                              "kernels": [["lighting.shade_lights/shadows", 5.5]]}}
    run = {"run": "cold", "wall_s": 20.0, "helper_process": True, "helper_wait_s": 0.5,
           "variants_compiled": 2, "variants_loaded": 1, "jit_compile_s": 9.0,
           "jit_cache_load_s": 0.1, "frame_s": 0.1, "compile_cpu": cpu}
    text = "\n".join(report.jit({"jit": {"scene": "built-in default scene", "command": "c",
                                         "runs": [run]}}))
    assert "- main process: 5.00 s over 2 kernels (maps.setup_maps 3.25, raster.raster_tile 1.75)" in text
    assert "- helper process: 5.50 s over 1 kernels (lighting.shade_lights/shadows 5.50)" in text
