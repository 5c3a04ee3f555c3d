"""A per-process cache of decoded and generated assets, bounded in bytes.

A batch of scene files, a turntable of fresh renderers or a Python loop over `render()` loads the
same meshes, decodes the same images and generates the same procedural textures and mip chains
again for every scene. Those results depend only on the file's bytes (path, size, mtime) or the
generator's parameters, so they are kept here, least recently used first out, up to
MEMO_BYTES (RASTER_MEMO_BYTES overrides; 0 turns the cache off). Callers get their own copies:
no scene can see another scene's arrays change. Standard library only.
"""
from __future__ import annotations

import os
import threading
from collections import OrderedDict

from rasterizer.core.limits import MEMO_BYTES


def _limit() -> int:
    try:
        return max(0, int(os.environ.get("RASTER_MEMO_BYTES", MEMO_BYTES)))
    except ValueError:
        return MEMO_BYTES


class ByteLRU:
    """key -> (value, nbytes), evicting the least recently used entries beyond `limit` bytes."""

    def __init__(self, limit=None):
        self.limit = _limit() if limit is None else int(limit)
        self._items: OrderedDict = OrderedDict()
        self._bytes = 0
        self._lock = threading.Lock()
        self.hits = self.misses = 0

    def get(self, key):
        with self._lock:
            item = self._items.get(key)
            if item is None:
                self.misses += 1
                return None
            self._items.move_to_end(key)
            self.hits += 1
            return item[0]

    def put(self, key, value, nbytes: int):
        if nbytes > self.limit:
            return
        with self._lock:
            old = self._items.pop(key, None)
            if old is not None:
                self._bytes -= old[1]
            self._items[key] = (value, nbytes)
            self._bytes += nbytes
            while self._bytes > self.limit and self._items:
                _, (_, n) = self._items.popitem(last=False)
                self._bytes -= n

    def clear(self):
        with self._lock:
            self._items.clear()
            self._bytes = 0

    @property
    def nbytes(self) -> int:
        return self._bytes


CACHE = ByteLRU()


def file_key(kind: str, path, *extra):
    """A key for something derived from a file's bytes: its real path, size and mtime (so an
    edited file is read again), or None when the file cannot be stat'ed."""
    try:
        real = os.path.realpath(path)
        st = os.stat(real)
    except OSError:
        return None
    return (kind, real, st.st_size, st.st_mtime_ns) + tuple(extra)


def cached(key, make, copy, nbytes):
    """copy(value) for a cached value, else value = make() stored and copy(value) returned.
    key None: no caching. nbytes(value) sizes the entry."""
    if key is None or CACHE.limit == 0:
        return make()
    value = CACHE.get(key)
    if value is not None:
        return copy(value)
    value = make()
    CACHE.put(key, copy(value), nbytes(value))       # the caller keeps the original
    return value
