"""raster bench: the benchmark suite (benchmarks/) against Mesa llvmpipe, from the CLI. The options
are declared once (benchmarks/options.py); the suite is imported only when it runs."""
from __future__ import annotations

import click

from benchmarks.options import HELP, bench_options, make_args


@click.command(short_help="Run the benchmark suite (ours vs llvmpipe, side by side).", help=HELP,
               context_settings={"max_content_width": 100})
@bench_options
@click.pass_context
def bench(ctx, **opts):
    from benchmarks import suite
    args = make_args(**opts)
    if args.list:
        click.echo("\n".join(suite.all_names()))
        return
    root = ctx.find_root().command
    ctx.exit(suite.run(args, suite.select(args), invoke=lambda a: _invoke(root, a)))


def _invoke(root, args):
    """One `raster` command in this process (the distributed section's warm timings)."""
    from click.testing import CliRunner
    res = CliRunner().invoke(root, args, catch_exceptions=False)
    return res.exit_code, res.stdout, res.stderr
