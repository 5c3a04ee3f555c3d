"""raster bench: the benchmark suite (benchmarks/) against Mesa llvmpipe, from the CLI."""
from __future__ import annotations

import click


@click.command(short_help="Run the benchmark suite (ours vs llvmpipe, side by side).",
               context_settings={"ignore_unknown_options": True, "allow_extra_args": True,
                                 "help_option_names": []})
@click.pass_context
def bench(ctx):
    """Same as `python -m benchmarks ARGS...`; `raster bench --help` lists its options
    (--quick, --only, --frames, --json FILE, --plot FILE.png, --no-peer, ...)."""
    import benchmarks
    ctx.exit(benchmarks.main(list(ctx.args)))
