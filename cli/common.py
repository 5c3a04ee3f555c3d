"""Shared helpers for the commands: scene options, console output, JSON, staged file writes."""
from __future__ import annotations

import json
import math
import os
import sys
from pathlib import Path

import click

from rasterizer.core.limits import AOV_NAMES as AOV_CHOICES
from rasterizer.core.limits import IMAGE_OUTPUTS


# ----------------------------------------------------------------------------- errors

class CliFailure(Exception):
    """A failure the CLI reports as one line; `code` is the exit status (1 runtime, 2 usage)."""

    def __init__(self, message: str, code: int = 1):
        super().__init__(message)
        self.message = message
        self.code = code

    def __str__(self):
        return self.message


# ----------------------------------------------------------------------------- numbers

class FiniteFloat(click.FloatRange):
    """A float option (optionally within a range) that refuses NaN and infinities: click's own
    FLOAT and FloatRange accept 'nan' and 'inf' (NaN even passes every range check)."""

    name = "float"

    def convert(self, value, param, ctx):
        v = click.FLOAT.convert(value, param, ctx)
        if not math.isfinite(v):          # before the range check: -inf is not "out of range"
            self.fail(f"{value!r} is not a finite number", param, ctx)
        return super().convert(v, param, ctx)

    def _describe_range(self) -> str:
        # no bounds: nothing to show (click would print "[x<=None]" in the help)
        if self.min is None and self.max is None:
            return ""
        return super()._describe_range()


class ByteSizeParam(click.ParamType):
    """A memory size: bytes, or a number with a unit (512MiB, 8 GB); see keys.ByteSize."""

    name = "size"

    def convert(self, value, param, ctx):
        from rasterizer.core.keys import ByteSize, Invalid
        try:
            return ByteSize().parse(value)
        except Invalid as e:
            self.fail(e.message, param, ctx)


# ----------------------------------------------------------------------------- scene options

def _meta(key):
    def store(ctx, param, value):
        if value is not None:
            ctx.meta[key] = value
        return value
    return store


def scene_options(f):
    """--set, --assets, --confine, --memory-limit and the --width/--height/--samples sugar
    (applied after --set). --confine and --memory-limit are kept in the click context and read
    by load(), so commands do not pass them along."""
    opts = [
        click.option("--set", "overrides", multiple=True, metavar="KEY.PATH=VALUE",
                     help="Override a scene value, e.g. --set camera.fov=35 "
                          "--set 'render.background=[1,0,0]' (repeatable; value parsed as YAML)."),
        click.option("--assets", "assets", multiple=True, metavar="DIR",
                     type=click.Path(file_okay=False),
                     help="Extra asset folder searched after the scene's folder and before "
                          "RASTER_ASSETS (repeatable)."),
        click.option("--confine/--no-confine", default=None, expose_value=False,
                     callback=_meta("raster_confine"),
                     help="Refuse absolute paths and files outside the scene folder and the "
                          "asset folders (symlinks resolved). Default: off (on for render-batch)."),
        click.option("--camera", default=None, expose_value=False, metavar="NAME|INDEX",
                     callback=_meta("raster_camera"),
                     help="Look through a camera of the scene's glTF files (by name or index; "
                          "same as --set camera.from_file=NAME)."),
        click.option("--memory-limit", type=ByteSizeParam(), default=None, expose_value=False,
                     callback=_meta("raster_memory_limit"), metavar="SIZE",
                     help="Memory budget for a scene (e.g. 8GiB); default: the scene's "
                          "render.memory_limit, else half the available memory."),
    ]
    for o in reversed(opts):
        f = o(f)
    return f


def size_options(f):
    opts = [
        click.option("--width", type=click.IntRange(1, 16384), default=None,
                     help="Image width (same as --set render.width=N)."),
        click.option("--height", type=click.IntRange(1, 16384), default=None,
                     help="Image height (same as --set render.height=N)."),
        click.option("--samples", type=click.Choice(["1", "4", "8", "16", "64"]), default=None,
                     help="Samples per pixel (same as --set render.samples=N)."),
    ]
    for o in reversed(opts):
        f = o(f)
    return f


def collect_overrides(overrides, width=None, height=None, samples=None) -> list[str]:
    out = list(overrides)
    if width is not None:
        out.append(f"render.width={width}")
    if height is not None:
        out.append(f"render.height={height}")
    if samples is not None:
        out.append(f"render.samples={samples}")
    return out


def load(scene, overrides=(), assets=()):
    """load_scene with the command's --confine / --memory-limit; prints one warning line when
    loading meshes repaired or dropped something."""
    return loaded(check(scene, overrides, assets))


def check(scene, overrides=(), assets=()):
    """check_scene (validated, files located, no mesh read) with the command's --confine,
    --memory-limit and --camera; loaded() finishes it."""
    from rasterizer.scene.build import check_scene
    ctx = click.get_current_context(silent=True)
    meta = ctx.meta if ctx is not None else {}
    confine = meta.get("raster_confine", meta.get("raster_confine_default", False))
    ov = list(overrides)
    if meta.get("raster_memory_limit") is not None:
        ov.append(f"render.memory_limit={meta['raster_memory_limit']}")
    cam = meta.get("raster_camera")
    if cam is not None:
        import json
        ov.append(f"camera.from_file={cam if cam.isdigit() else json.dumps(cam)}")
    return check_scene(scene, overrides=ov, assets=list(assets), confine=confine)


def loaded(checked):
    """The Scene of a check(): meshes read, budget checked; the repair warning printed."""
    from rasterizer.assets.mesh_files import report_line
    sc = checked.load()
    warn_repairs([f"{src}: {line}" for src, rep in sc.load_reports()
                  if (line := report_line(rep))])
    return sc


def warn_repairs(notes):
    """One warning line for what loading meshes repaired or dropped (also a worker's notes)."""
    if notes:
        click.echo(f"raster: warning: {'; '.join(notes)}", err=True)


def scene_label(scene_path) -> str:
    return str(scene_path) if scene_path is not None else "(built-in default scene)"


def comma_choices(choices, what, verb="choose from"):
    """click callback: repeatable, comma-separated names checked against `choices`, de-duplicated
    in order of first appearance."""
    def parse(ctx, param, values):
        out = []
        for v in values:
            for name in v.split(","):
                name = name.strip()
                if not name:
                    continue
                if name not in choices:
                    raise click.BadParameter(f"unknown {what} {name!r}; {verb} "
                                             f"{', '.join(choices)}", ctx=ctx, param=param)
                if name not in out:
                    out.append(name)
        return tuple(out)
    return parse


parse_aovs = comma_choices(AOV_CHOICES, "AOV")


# ----------------------------------------------------------------------------- shipped scenes

def repo_root_guess() -> Path:
    return Path(__file__).resolve().parent.parent


def shipped_scenes_dir() -> Path | None:
    """./scenes when it exists, else the scenes/ folder next to the installed cli package."""
    for d in (Path.cwd() / "scenes", repo_root_guess() / "scenes"):
        if d.is_dir():
            return d
    return None


def find_scenes(root: Path) -> list[Path]:
    return sorted(p for p in Path(root).rglob("*") if p.suffix in (".yaml", ".yml") and p.is_file())


def is_missing_asset(exc) -> bool:
    return "file not found" in getattr(exc, "message", str(exc)) and "scene file" not in str(exc)


# ----------------------------------------------------------------------------- console

def _no_color() -> bool:
    return bool(os.environ.get("NO_COLOR"))


def stdout_console():
    from rich.console import Console
    return Console(file=sys.stdout, no_color=_no_color(), highlight=False, soft_wrap=True)


def stderr_console():
    from rich.console import Console
    return Console(file=sys.stderr, no_color=_no_color(), highlight=False, soft_wrap=True)


def is_tty(stream) -> bool:
    try:
        return stream.isatty()
    except (AttributeError, ValueError):
        return False


def progress(transient=True):
    """A rich progress bar on stderr, disabled unless stderr is a terminal."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
    return Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                    TimeElapsedColumn(), console=stderr_console(), transient=transient,
                    disable=not is_tty(sys.stderr))


def note(msg: str):
    """An informational line on stderr."""
    click.echo(msg, err=True)


# ----------------------------------------------------------------------------- JSON

def _jsonable(o):
    from rasterizer.frame.output import to_jsonable
    return to_jsonable(o)
    return str(o)


def dump_json(obj) -> str:
    return json.dumps(_jsonable(obj), indent=2, allow_nan=False)


def echo_json(obj):
    click.echo(dump_json(obj))


# ----------------------------------------------------------------------------- staged writes

def output_set():
    """All output files of one command, committed together or not at all (rasterizer.core.atomic)."""
    from rasterizer.core.atomic import OutputSet
    return OutputSet()


def write_one(final, write):
    """write(tmp_path) into a temporary file, then rename it over `final` (rasterizer.core.atomic)."""
    from rasterizer.core.atomic import write_file
    return write_file(final, write)


def check_writable_file(path, allowed) -> Path:
    """Early check of an output path for non-image outputs (GIF/MP4/diff PNGs)."""
    from rasterizer.frame import output
    from rasterizer.core.errors import RenderError
    try:
        return output.check_output_path(path, allowed)
    except output.UnsupportedOutput as e:
        raise CliFailure(str(e) + " here", code=2) from None
    except RenderError as e:
        raise CliFailure(str(e)) from None


# ----------------------------------------------------------------------------- JIT cache

def cache_is_cold() -> bool:
    """True when the numba cache dir holds no index files, i.e. kernels will be compiled."""
    from rasterizer.core import env as _env
    d = Path(_env.CACHE_DIR) if _env.CACHE_DIR else None
    if d is None or not d.is_dir():
        return True
    return not any(d.rglob("*.nbi"))


_compile_note_done = False


class CompileProgress:
    """The first-run note, and on a terminal a live "kernels done / total" count after it;
    finish() ends it with the kernels and seconds it took."""

    def __init__(self, text, quiet):
        import time
        self.text, self.quiet = text, quiet
        self.tty = is_tty(sys.stderr)
        self.names, self.total, self.t0 = set(), None, time.perf_counter()
        if not quiet:
            click.echo(text if not self.tty else text + " …", err=True, nl=not self.tty)

    def set_total(self, n):
        self.total = n
        self._show()

    def update(self, name, source, seconds):
        if source in ("compiled", "helper", "cache"):
            self.names.add(name)
            self._show()

    def _show(self):
        if self.quiet or not self.tty or self.total is None:
            return
        done = len(self.names)
        self.total = max(self.total, done)
        click.echo(f"\r{self.text} {done}/{self.total} kernels", err=True, nl=False)

    def finish(self):
        import time
        if self.quiet:
            return
        if self.tty:
            click.echo("", err=True)
        if self.names:
            click.echo(f"compiled {len(self.names)} kernels in {time.perf_counter() - self.t0:.1f} s",
                       err=True)


def maybe_compile_note(quiet=False, specs=()):
    """Once per process, before the first render, on a cold cache: print the first-run note and
    start the helper process that compiles the shading kernels of `specs` ([(scene, overrides,
    assets)], the scenes about to be rendered) meanwhile (rasterizer.frame.precompile; RASTER_PRECOMPILE=0
    turns it off). -> a CompileProgress (set_total / finish) on a cold cache, else None."""
    global _compile_note_done
    if _compile_note_done:
        return None
    _compile_note_done = True
    from rasterizer.core import jit
    if jit.seen() or not cache_is_cold():
        return None
    helper = None
    if specs and os.environ.get("RASTER_PRECOMPILE", "1") != "0":
        from rasterizer.frame import precompile
        helper = precompile.start(specs)
    prog = CompileProgress("compiling kernels (first run, cached afterwards"
                           + ("; shading kernels in a helper process" if helper else "") + ")…",
                           quiet)
    jit.on_progress(prog.update)
    return prog
