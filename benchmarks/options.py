"""The benchmark suite's command-line options, shared by `python -m benchmarks` and `raster bench`
(click only: the CLI imports this module at start-up, the suite itself only when it runs)."""
from types import SimpleNamespace
from typing import NamedTuple

import click

class Section(NamedTuple):
    """One benchmark section: its --only name, its lines of --help, where it runs
    (benchmarks.<module>.<func>), where its result goes in the report's JSON (a dotted key) and
    what it is called with: "ctx" (ctx), "done" (ctx, the workloads' results), "rounds"
    (ctx, rounds) or "frames" (ctx, rounds, frames, warmup). A new section is one row here."""
    name: str
    help: tuple
    module: str
    func: str
    key: str
    call: str


# in the order a full run runs them (contention last: it starts neighbours)
SECTIONS = (
    Section("sweep-triangles", ("UV spheres 10^3..10^6 triangles, 1920x1080 Blinn-Phong, ours vs peer",),
            "suite", "sweep_triangles", "sweeps.triangles", "done"),
    Section("sweep-resolution", ("Spot, normal shader, 256^2..4096^2, ours vs peer",),
            "suite", "sweep_resolution", "sweeps.resolution", "ctx"),
    Section("sweep-threads", ("1 vs 2 threads on spot 1920x1080 texture (ours and the peer)",),
            "suite", "sweep_threads", "sweeps.threads", "done"),
    Section("effects", ("procedural scene, effects added one at a time",),
            "suite", "effects", "effects", "ctx"),
    Section("jit", ("fresh processes: cold (empty RASTER_CACHE_DIR) and warm cache, default scene",),
            "suite", "jit", "jit", "ctx"),
    Section("distributed", ("2 Dask workers vs 1 process with 2 threads: 240-frame turntable, 50-scene",
                            "batch, scheduler overhead and bytes per task (benchmarks/distributed.py)"),
            "distributed", "run", "distributed", "ctx"),
    Section("moving", ("Spot 700^2 texture: static frames vs a moving camera vs camera + an object",
                       "moved every frame with Renderer.render(transforms=) (benchmarks/moving.py)"),
            "moving", "run", "moving", "frames"),
    Section("shadows", ("Spot on a floor, a directional and a point light with 2048^2 maps, 700^2 and",
                        "1080p: no shadows vs maps reused (turntable) vs maps rendered every frame,",
                        "and the shadow pass's share (benchmarks/shadowed.py)"),
            "shadowed", "run", "shadows", "frames"),
    Section("filtering", ("grazing checkerboard 960x540: trilinear vs anisotropic x4 and x16",
                          "(benchmarks/filtering.py)"),
            "filtering", "run", "filtering", "frames"),
    Section("area-lights", ("Spot under a 3x2 softbox 700^2: the area light vs a point light of",
                            "intensity L*A, unshadowed and shadowed (benchmarks/area.py)"),
            "area", "run", "area_lights", "frames"),
    Section("startup", ("fresh processes: warm `raster render` of games101/texture.yaml vs the peer's",
                        "whole process, per shipped scene Renderer() with an empty and a warm asset",
                        "cache, first vs warm frame, `raster golden check` (benchmarks/startup.py)"),
            "startup", "run", "startup", "rounds"),
    Section("transparency", ("1, 4 and 16 glass panes filling a 640x360 view: exact, k_buffer (K=4) and",
                             "weighted blended OIT vs the same panes opaque (benchmarks/transparent.py)"),
            "transparent", "run", "transparency", "frames"),
    Section("pbr", ("Spot 700^2 (games101 phong set-up): shader pbr vs blinn_phong in interleaved",
                    "rounds (benchmarks/pbr.py)"),
            "pbr", "run", "pbr", "frames"),
    Section("contention", ("Spot 700^2 texture under neighbours started here (one and two busy loops, a",
                           "second raster process rendering 1080p): ours vs peer in interleaved rounds"),
            "contention", "run", "contention", "frames"),
)

_WORKLOADS_HELP = (
    "spot-normal-700, spot-phong-700, spot-texture-700, spot-texture-700-4spp,",
    "spot-texture-1080, sphere-1m-1080 (tiny-phong-128: asset-free, only on request)")


def _help() -> str:
    rows = [("workloads", _WORKLOADS_HELP)] + [(s.name, s.help) for s in SECTIONS]
    lines = [f"  {name:<16} {text[0]}" + "".join(f"\n{'':19}{t}" for t in text[1:])
             for name, text in rows]
    return ("Our rasterizer against Mesa llvmpipe (the GL peer), interleaved in one run.\n\n"
            "\b\nSections (select with --only, shell-style patterns allowed):\n"
            + "\n".join(lines) + "\n")


HELP = _help()
QUICK_DEFAULT = ["spot-normal-700", "spot-texture-700", "sweep-triangles"]


def bench_options(fn):
    """The suite's options (click: the same parser for `python -m benchmarks` and `raster bench`)."""
    opts = [
        click.option("--quick", is_flag=True, help="Few frames, one round, small default subset ("
                     + ", ".join(QUICK_DEFAULT) + ")."),
        click.option("--only", multiple=True, metavar="NAME", help="Run only these workloads/"
                     "sections (repeatable, comma-separated, shell-style globs)."),
        click.option("--list", "list_", is_flag=True, help="List workload and section names and exit."),
        click.option("--frames", type=click.IntRange(min=1), default=None,
                     help="Timed frames per config and round (default 20, --quick 3)."),
        click.option("--warmup", type=click.IntRange(min=0), default=None,
                     help="Untimed frames before each timed block (default 3, --quick 1); our very "
                          "first frame (JIT) is always extra."),
        click.option("--rounds", type=click.IntRange(min=1), default=None,
                     help="Interleaved ours/peer rounds per workload (default 3, --quick 1); "
                          "sweeps use 1."),
        click.option("--json", "json_path", type=click.Path(dir_okay=False), metavar="FILE",
                     help="Write all results as JSON."),
        click.option("--plot", type=click.Path(dir_okay=False), metavar="FILE.png",
                     help="Plot the scaling sweeps (needs matplotlib)."),
        click.option("--peer-python", metavar="PATH", help="Python of the peer venv (default "
                     "$RASTER_PEER_PYTHON, else ../.venv-gl/bin/python next to the repo)."),
        click.option("--peer-script", metavar="PATH",
                     help="gl_peer.py (default $RASTER_PEER_SCRIPT, else ../shared/peers/gl_peer.py)."),
        click.option("--no-peer", is_flag=True, help="Do not run the llvmpipe peer."),
        click.option("--pyrender-python", metavar="PATH", help="Python of pyrender's venv "
                     "(default $RASTER_PYRENDER_PYTHON): the shadows section adds pyrender's "
                     "frame of its Spot set-up (../shared/peers/pyrender_peer.py, or "
                     "$RASTER_PYRENDER_SCRIPT) beside ours."),
        click.option("--assets", multiple=True, metavar="DIR",
                     help="Folder containing spot/ (also RASTER_ASSETS, ../shared/assets)."),
    ]
    for o in reversed(opts):
        fn = o(fn)
    return fn


def make_args(quick=False, only=(), list_=False, frames=None, warmup=None, rounds=None,
              json_path=None, plot=None, peer_python=None, peer_script=None, no_peer=False,
              assets=(), pyrender_python=None):
    """The run's settings from the options (defaults that depend on --quick filled in)."""
    return SimpleNamespace(
        quick=quick, list=list_, json=json_path, plot=plot, peer_python=peer_python,
        peer_script=peer_script, no_peer=no_peer, assets=list(assets),
        pyrender_python=pyrender_python,
        frames=frames if frames is not None else (3 if quick else 20),
        warmup=warmup if warmup is not None else (1 if quick else 3),
        rounds=rounds if rounds is not None else (1 if quick else 3),
        only=[p.strip() for item in only for p in item.split(",") if p.strip()])
