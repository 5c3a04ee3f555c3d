"""Benchmark suite for raster: our Numba tile rasterizer against Mesa llvmpipe (the GL peer).

Run as ``python -m benchmarks --help`` (or ``raster bench``). ``main(argv)`` returns an exit code.
Nothing here is imported by the library; importing this package is cheap (numba loads on run).
"""


def main(argv=None) -> int:
    """Entry point: parse ``argv`` (default ``sys.argv[1:]``), run, return 0 / 1 / 2."""
    from .suite import main as _main
    return _main(argv)


__all__ = ["main"]
