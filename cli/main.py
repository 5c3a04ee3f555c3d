"""`raster` — command line for the rasterizer.

Exit status: 0 success, 1 runtime failure (RenderError, OSError while writing, compare/golden
outside thresholds), 2 usage or scene error (bad option, bad --set, SceneError), 130 interrupted.
Errors are one line on stderr, ``raster: error: <file>:<line>: <key>: <message>``; ``--debug``
shows the traceback as well.

Shell completion (bash; zsh/fish likewise with zsh_source/fish_source):
    eval "$(_RASTER_COMPLETE=bash_source raster)"
"""
from __future__ import annotations

import gc
import sys
import traceback

import click

from .common import CliFailure

PROG = "raster"
DISTRIBUTION = "raster-games101"      # the name on the package index ("raster" there is another project)


class _Interrupted(Exception):
    pass


_SIGINT = {"seen": False}


def _on_sigint(signum, frame):
    # a Ctrl-C that lands inside numba's compiler (a ctypes callback of LLVM) surfaces as some
    # other exception, after Python printed "Exception ignored ..." for the KeyboardInterrupt:
    # remember that the user asked to stop, so whatever the command then raises is "interrupted"
    _SIGINT["seen"] = True
    raise KeyboardInterrupt


def _unraisable(hook):
    def quiet(arg):
        if not (_SIGINT["seen"] and isinstance(arg.exc_value, KeyboardInterrupt)):
            hook(arg)
    return quiet


def _watch_sigint():
    import signal
    import threading
    if threading.current_thread() is threading.main_thread() and \
            signal.getsignal(signal.SIGINT) is signal.default_int_handler:
        signal.signal(signal.SIGINT, _on_sigint)
        sys.unraisablehook = _unraisable(sys.unraisablehook)


class _EndOfFile(Exception):
    """An EOFError raised by a command (an unexpected end of some file's data)."""

    def __init__(self, exc):
        super().__init__(f"EOFError: {exc}" if str(exc) else "EOFError")


def _version() -> str:
    try:
        from importlib.metadata import version
        return version(DISTRIBUTION)
    except Exception:  # not installed (PYTHONPATH use): ask the package
        import rasterizer
        return rasterizer.__version__


def _show_version(ctx, value):
    # looked up only when asked for: importlib.metadata costs ~18 ms of every command's start
    if value and not ctx.resilient_parsing:
        click.echo(f"{PROG} {_version()}")
        ctx.exit()


def _one_line(msg: str) -> str:
    return " ".join(str(msg).split("\n")).strip()


def _classify(exc: BaseException) -> tuple[int, str] | None:
    """-> (exit code, message) for errors reported as one line; None = unexpected."""
    errors = sys.modules.get("rasterizer.core.errors")
    output = sys.modules.get("rasterizer.frame.output")
    if output is not None and isinstance(exc, output.UnsupportedOutput):
        return 2, str(exc)                 # an output type we cannot write: a usage error
    if errors is not None:
        if isinstance(exc, errors.SceneError):
            return 2, str(exc)
        if isinstance(exc, errors.RenderError):
            return 1, str(exc)
    if isinstance(exc, CliFailure):
        return exc.code, exc.message
    if isinstance(exc, click.UsageError):
        msg = exc.format_message()
        ctx = exc.ctx
        if ctx is not None:
            msg += f" (see '{ctx.command_path} --help')"
        return 2, msg
    if isinstance(exc, click.ClickException):
        return exc.exit_code, exc.format_message()
    if isinstance(exc, MemoryError):
        from rasterizer.scene.budget import out_of_memory
        return 1, out_of_memory().message
    if isinstance(exc, OSError):
        where = f"{exc.filename}: " if getattr(exc, "filename", None) else ""
        return 1, f"{where}{exc.strerror or exc}"
    return None


def _show_warning(message, category, filename, lineno, file=None, line=None):
    """The renderer's warnings (rasterizer.scene.defaults.RenderWarning: an empty or black frame)
    as one `raster: warning:` line; any other warning as Python shows it."""
    if category.__name__ == "RenderWarning":
        click.echo(f"{PROG}: warning: {_one_line(message)}", err=True)
        return
    import warnings
    sys.stderr.write(warnings.formatwarning(message, category, filename, lineno, line))


class RasterGroup(click.Group):
    """A group whose main() turns every failure into one stderr line and an exit status."""

    debug = False

    def invoke(self, ctx):
        from rasterizer.core.errors import check_environment
        check_environment()                # a bad NUMBA_*/RASTER_* variable: one line, exit 2
        try:
            return super().invoke(ctx)
        except KeyboardInterrupt:
            raise _Interrupted() from None
        except EOFError as e:
            # click turns EOFError into Abort ("interrupted", exit 130); only a real Ctrl-C is
            # that, so an EOFError from a truncated file is reported as what it is
            raise _EndOfFile(e) from e

    def main(self, args=None, prog_name=None, complete_var=None, standalone_mode=True, **extra):
        RasterGroup.debug = False
        if args is None:
            args = sys.argv[1:]
        args = list(args)
        # --debug is needed even when parsing fails, so look before click does
        for a in args:
            if a == "--debug":
                RasterGroup.debug = True
            if not a.startswith("-"):
                break
        code = 0
        _SIGINT["seen"] = False
        _watch_sigint()
        import warnings
        previous = warnings.showwarning
        warnings.showwarning = _show_warning
        try:
            rv = super().main(args=args, prog_name=prog_name or PROG, complete_var=complete_var,
                              standalone_mode=False, **extra)
            code = rv if isinstance(rv, int) else 0
        except (_Interrupted, KeyboardInterrupt, click.Abort):
            click.echo(f"{PROG}: interrupted", err=True)
            code = 130
        except click.exceptions.Exit as e:
            code = e.exit_code
        except Exception as exc:  # noqa: BLE001 - the one place errors become exit codes
            if _SIGINT["seen"]:
                click.echo(f"{PROG}: interrupted", err=True)
                if standalone_mode:
                    sys.exit(130)
                return 130
            known = _classify(exc)
            if RasterGroup.debug or known is None:
                traceback.print_exc(file=sys.stderr)
            if known is None:
                known = 1, f"internal error: {type(exc).__name__}: {exc} (rerun with --debug " \
                           "and report it)"
            code, msg = known
            click.echo(f"{PROG}: error: {_one_line(msg)}", err=True)
        finally:
            warnings.showwarning = previous
        if standalone_mode:
            sys.exit(code)
        return code


@click.group(cls=RasterGroup, context_settings={"help_option_names": ["-h", "--help"]},
             help="raster: a CPU tile rasterizer (Python + Numba).\n\n"
                  "Run 'raster COMMAND --help' for each command. Exit status: 0 ok, 1 runtime "
                  "failure, 2 usage or scene error, 130 interrupted.\n\n"
                  "Shell completion (bash): eval \"$(_RASTER_COMPLETE=bash_source raster)\"")
@click.option("--version", is_flag=True, expose_value=False, is_eager=True,
              callback=lambda ctx, param, value: _show_version(ctx, value),
              help="Show the version and exit.")
@click.option("--debug", is_flag=True, help="Show tracebacks for errors.")
def cli(debug):
    if debug:
        RasterGroup.debug = True


from . import cmd_compare, cmd_info, cmd_render, cmd_golden  # noqa: E402
from . import cmd_accuracy, cmd_bench, cmd_cache  # noqa: E402

cli.add_command(cmd_render.render)
cli.add_command(cmd_render.render_batch)
cli.add_command(cmd_render.turntable)
cli.add_command(cmd_render.warmup)
cli.add_command(cmd_info.info)
cli.add_command(cmd_compare.compare)
cli.add_command(cmd_golden.golden)
cli.add_command(cmd_accuracy.accuracy)
cli.add_command(cmd_bench.bench)
cli.add_command(cmd_cache.cache)


def main(argv=None):
    """Console-script entry point."""
    from rasterizer.core import env
    env.claim_process()
    try:
        return cli.main(args=argv, prog_name=PROG)
    finally:
        gc.freeze()     # the process ends: no collection passes over its heap (env.claim_process)


if __name__ == "__main__":
    main()
