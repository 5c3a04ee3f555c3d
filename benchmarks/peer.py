"""The llvmpipe peer (shared/peers/gl_peer.py run by its own venv's python), one process per run."""
import json
import os
import subprocess
from pathlib import Path

from .stats import median

TIMEOUT_S = 900


class Peer:
    """Locates the peer; ``available`` is False with ``reason`` set when it cannot be used."""

    def __init__(self, repo: Path, python=None, script=None, disabled=False):
        self.python = python or os.environ.get("RASTER_PEER_PYTHON") or str(repo.parent / ".venv-gl" / "bin" / "python")
        self.script = (script or os.environ.get("RASTER_PEER_SCRIPT")
                       or str(repo.parent / "shared" / "peers" / "gl_peer.py"))
        self.available, self.reason, self.info = True, None, {}
        if disabled:
            self._off("disabled (--no-peer)")
        elif not Path(self.python).is_file():
            self._off(f"no peer python at {self.python} (set --peer-python or RASTER_PEER_PYTHON)")
        elif not Path(self.script).is_file():
            self._off(f"no peer script at {self.script} (set --peer-script)")

    def _off(self, reason):
        self.available, self.reason = False, reason

    def probe(self):
        """One tiny run: checks the GL stack and records the renderer / Mesa version."""
        if not self.available:
            return
        res = self.run(["--sphere", "200", "--width", "16", "--height", "16", "--shader", "normal",
                        "--frames", "1", "--warmup", "0"])
        if "error" in res:
            self._off(res["error"])
            return
        self.info = {k: res.get(k) for k in ("renderer", "gl_version", "mesa_version", "backend",
                                             "moderngl", "python", "llvmpipe_threads")}

    def run(self, args):
        """Run the peer with ``args``; its JSON dict, or {"error": text}."""
        env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "LP_NUM_THREADS")}
        cmd = [self.python, self.script] + [str(a) for a in args]
        try:
            p = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=TIMEOUT_S)
        except (OSError, subprocess.SubprocessError) as e:
            return {"error": f"{type(e).__name__}: {e}"}
        if p.returncode != 0:
            tail = " | ".join((p.stderr or p.stdout).strip().splitlines()[-2:])
            return {"error": f"exit {p.returncode}: {tail}"[:400]}
        for line in reversed(p.stdout.strip().splitlines()):
            try:
                return json.loads(line)
            except ValueError:
                continue
        return {"error": "no JSON line on stdout"}


def workload_args(wl, assets_spot):
    """Peer arguments for a workload description (see suite.Workload)."""
    a = ["--width", wl.width, "--height", wl.height, "--shader", wl.shader]
    if wl.sphere:
        a += ["--sphere", int(wl.sphere)]
    else:
        a += ["--mesh", assets_spot / "spot_triangulated_good.obj"]
        if wl.shader == "texture":
            a += ["--texture", assets_spot / "spot_texture.png"]
    if wl.spp > 1:
        a += ["--msaa", wl.spp]
    if wl.shader != "normal":
        a.append("--ambient-per-light")     # our GAMES101 scenes use ambient 20 = ka*Ia per light
    return a


def combine(runs):
    """Per-process results -> one summary: median of process medians, min of mins, max of maxes."""
    ok = [r for r in runs if "error" not in r]
    if not ok:
        return {"error": runs[0]["error"] if runs else "not run"}
    out = {
        "median_ms": round(median([r["median_ms"] for r in ok]), 4),
        "min_ms": min(r["min_ms"] for r in ok),
        "max_ms": max(r["max_ms"] for r in ok),
        "process_medians_ms": [r["median_ms"] for r in ok],
        "readback_median_ms": round(median([r["readback_median_ms"] for r in ok]), 4),
        "readback_min_ms": min(r["readback_min_ms"] for r in ok),
        "readback_max_ms": max(r["readback_max_ms"] for r in ok),
        "startup_median_ms": round(median([r.get("startup_ms") for r in ok]), 3),
        "processes": len(ok),
        "frames_per_process": ok[0].get("frames"),
        "triangles": ok[0].get("triangles"),
        "covered_px": ok[0].get("covered_px"),
        "lp_num_threads": ok[0].get("lp_num_threads"),
        "llvmpipe_threads": ok[0].get("llvmpipe_threads"),
        "loadavg_1m": [r.get("loadavg_1m") for r in ok],
    }
    errors = [r["error"] for r in runs if "error" in r]
    if errors:
        out["errors"] = errors
    return out
