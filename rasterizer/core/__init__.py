"""Foundation: limits and constants, errors, scene-key declarations, checked file reads, atomic
writes, image metrics, the per-process memo, matrices, sample patterns, and the numba plumbing
(process set-up before numba is imported, the kernel cache, dispatch bookkeeping, the worker pool,
separately compiled stages). Imports nothing else of the package."""

__version__ = "0.1.0"
