"""Loaded mesh files cached on disk as exact arrays, so a warm start never imports trimesh.

Importing trimesh (with scipy and networkx) takes ~0.4 s, more than the rest of a warm
`raster render` together. mesh_files.load_mesh() first looks for the file's arrays here: an .npz
named by the SHA-256 of the file's bytes (as read and checked), in a folder keyed by the
package's source hash (next to the kernel cache, so a change to the loader or its checks
invalidates it). The arrays are the ones trimesh produced, bit for bit, with the load report.
Files that name other files (glTF buffers) are not cached here. Any problem reading or writing
the cache just means trimesh loads the file.
"""
import hashlib
import os
from pathlib import Path

import numpy as np

from rasterizer.core import env as _env

FIELDS = ("positions", "faces", "normals", "uvs", "colors")


def _folder() -> Path | None:
    if not _env.CACHE_DIR:
        return None
    return Path(_env.CACHE_DIR) / "meshes"


def key_of(data: bytes) -> str:
    """The cache key of a mesh file's bytes (already read through files.read_checked)."""
    return hashlib.sha256(data).hexdigest()


def load(key):
    """The cached arrays (FIELDS present) for this file key, or None."""
    folder = _folder()
    if folder is None:
        return None
    path = folder / f"{key}.npz"
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in FIELDS + ("report",) if k in z.files}
    except FileNotFoundError:
        return None
    except MemoryError:
        raise
    except Exception as e:  # noqa: BLE001 - empty, truncated, garbage: dropped and rebuilt
        _drop(path, e)
        return None
    if "positions" not in arrays or "faces" not in arrays:
        _drop(path, ValueError("arrays missing"))
        return None
    return arrays


_warned = []


def _drop(path, exc):
    """Remove an unreadable cache entry (trimesh loads the file and store() rewrites it); one
    warning line per process."""
    try:
        os.unlink(path)
    except OSError:
        pass
    if not _warned:
        _warned.append(path)
        import sys
        sys.stderr.write(f"raster: warning: {path}: unreadable mesh cache entry "
                         f"({type(exc).__name__}); dropped, the mesh is loaded again\n")


def store(key, arrays):
    """Keep the arrays (FIELDS, None ones left out) under this file key."""
    folder = _folder()
    if folder is None:
        return
    arrays = {k: v for k, v in arrays.items() if k in FIELDS + ("report",) and v is not None}
    tmp = None
    try:
        folder.mkdir(parents=True, exist_ok=True)
        tmp = folder / f".{key}.{os.getpid()}.npz"
        with open(tmp, "wb") as f:
            np.savez(f, **arrays)
        os.replace(tmp, folder / f"{key}.npz")
    except OSError:
        if tmp is not None:
            try:
                tmp.unlink()
            except OSError:
                pass
