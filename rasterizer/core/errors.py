"""Exceptions raised by the scene loader and the renderer.

SceneError  -- the scene description (or an asset it names) is wrong: raised while loading, before
               any rendering work. str() is ``"{file}:{line}: {key}: {message}"`` with missing parts
               omitted, e.g. ``scene.yaml:12: objects[0].material.shininess: expected a number >= 0,
               got "high"``.
RenderError -- a failure found while rendering: a texture/mesh file that vanished or is corrupt when it
               is finally read, the memory guard, an unwritable output path.
"""
from __future__ import annotations


class SceneError(Exception):
    """An error in a scene description, located by file, line (1-based) and key path."""

    def __init__(self, message: str, file=None, line: int | None = None, key: str | None = None):
        super().__init__(message)
        self.message = message
        self.file = None if file is None else str(file)
        self.line = line
        self.key = key

    def location(self) -> str:
        """``file:line`` (or whichever part is known); '' when neither is."""
        if self.file is not None and self.line is not None:
            return f"{self.file}:{self.line}"
        if self.file is not None:
            return self.file
        if self.line is not None:
            return f"line {self.line}"
        return ""

    def __str__(self) -> str:
        parts = [p for p in (self.location(), self.key) if p]
        parts.append(self.message)
        return ": ".join(parts)

    def __reduce__(self):  # keep the fields when pickled (multiprocessing, pytest-xdist)
        return (type(self), (self.message, self.file, self.line, self.key))


class RenderError(Exception):
    """A runtime failure while rendering (missing/corrupt file at render time, memory guard, output)."""

    def __init__(self, message: str, file=None):
        super().__init__(message)
        self.message = message
        self.file = None if file is None else str(file)

    def __str__(self) -> str:
        return f"{self.file}: {self.message}" if self.file else self.message

    def __reduce__(self):
        return (type(self), (self.message, self.file))


def check_environment():
    """Raise the first problem rasterizer.core.env found with the environment variables this
    program depends on (NUMBA_NUM_THREADS, NUMBA_DISABLE_JIT, RASTER_*) as a SceneError naming
    the variable: ``NUMBA_NUM_THREADS: expected a whole number from 1 to 1024, got '0'``."""
    from rasterizer.core import env
    if env.PROBLEMS:
        name, message = env.PROBLEMS[0]
        raise SceneError(message, key=name)
