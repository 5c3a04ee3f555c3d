"""Prepared assets cached on disk, content-addressed: mip chains, decoded image files, procedural
textures and prepared objects (displaced, tessellated meshes with their normals and tangents), so a
second process skips their preparation.

An entry is a file of exact arrays (a JSON header, then raw bytes) under <kernel cache>/assets/, named by the SHA-256 of what it
was made from: its kind, the input bytes (an image file's bytes, a mesh's arrays), every
parameter, and the package's source hash (so an edit to a generator is never answered from an old
entry). Arrays come back bit for bit as they were made.

Entries are written through atomic.write_file (a temporary file renamed into place), and the
folder is changed only under an exclusive lock on its .lock file, so two processes filling the cache at once each see
either no entry or a complete one. The folder is kept under a size bound (ASSET_CACHE_BYTES,
RASTER_ASSET_CACHE_BYTES overrides it; 0 turns the cache off): after a write the least recently
used entries (a hit touches its entry) are removed until it fits. An entry that cannot be read
(truncated, not an entry, arrays beyond its end) counts as a miss: the asset is made again and the entry
replaced. No cache problem is ever an error; at worst the asset is prepared as without a cache.
"""
from __future__ import annotations

import hashlib
import os
from pathlib import Path

import numpy as np

from rasterizer.core import env as _env
from rasterizer.core.limits import ASSET_CACHE_BYTES

SUFFIX = ".asset"
LOCK_NAME = ".lock"
LOCK_SECONDS = 10.0                # waiting longer for the folder lock skips the write, not fails
STALE_TEMP_SECONDS = 3600.0       # a temporary file this old belongs to no running writer
_source = None
_digests: dict = {}


def limit() -> int:
    """The size bound in bytes (RASTER_ASSET_CACHE_BYTES, else ASSET_CACHE_BYTES); 0 = off."""
    try:
        return max(0, int(os.environ.get("RASTER_ASSET_CACHE_BYTES", ASSET_CACHE_BYTES)))
    except ValueError:
        return ASSET_CACHE_BYTES


def folder() -> Path | None:
    """Where entries live, beside the mesh cache; None when there is no cache folder."""
    if not _env.CACHE_DIR:
        return None
    return Path(_env.CACHE_DIR) / "assets"


def _source_hash() -> str:
    global _source
    if _source is None:
        _source = _env.source_hash()
    return _source


def key(kind: str, *parts) -> str:
    """The entry name for `kind` made from `parts`: bytes, arrays (dtype, shape and bytes),
    numbers, strings, None or tuples of those, in order."""
    h = hashlib.sha256()
    h.update(f"{kind}\0{_source_hash()}\0".encode())
    for p in parts:
        _feed(h, p)
    return h.hexdigest()


def _feed(h, p):
    if isinstance(p, (bytes, bytearray, memoryview)):
        h.update(b"b%d\0" % len(p))
        h.update(p)
    elif isinstance(p, np.ndarray):
        a = np.ascontiguousarray(p)
        h.update(f"a{a.dtype.str}{a.shape}\0".encode())
        h.update(a.view(np.uint8).reshape(-1).data if a.size else b"")
    elif isinstance(p, (tuple, list)):
        h.update(b"t%d\0" % len(p))
        for q in p:
            _feed(h, q)
    else:
        h.update(f"s{type(p).__name__}:{p!r}\0".encode())


def file_digest(path) -> str | None:
    """SHA-256 of a file's bytes, or None when it cannot be read (remembered per path, size and
    modification time for the life of the process)."""
    try:
        real = os.path.realpath(path)
        st = os.stat(real)
    except OSError:
        return None
    stamp = (real, st.st_size, st.st_mtime_ns)
    if stamp not in _digests:
        _digests[stamp] = _digest_of(real)
    return _digests[stamp]


def _digest_of(path) -> str | None:
    h = hashlib.sha256()
    try:
        with open(path, "rb") as f:
            while chunk := f.read(1 << 20):
                h.update(chunk)
    except OSError:
        return None
    return h.hexdigest()


def load(name: str) -> list[np.ndarray] | None:
    """The arrays of entry `name` (in the order stored, writable, owned by the caller), or None:
    missing, unreadable or not an entry this module wrote (then the caller makes the asset again
    and store() replaces it)."""
    base = folder()
    if base is None or limit() == 0:
        return None
    path = base / f"{name}{SUFFIX}"
    try:
        arrays = _read(path)
    except Exception:          # noqa: BLE001  (any damage: short file, bad header, bad dtype)
        return None
    try:
        os.utime(path)         # most recently used
    except OSError:
        pass
    return arrays


def store(name: str, arrays) -> bool:
    """Keep `arrays` (a sequence of ndarrays) as entry `name`, then trim the folder to the size
    bound. False (and nothing written) when the cache is off, busy or not writable."""
    base = folder()
    lim = limit()
    if base is None or lim == 0:
        return False
    arrays = [np.asarray(a, order="C") for a in arrays]
    if any(a.dtype.kind not in "biuf" for a in arrays) or sum(a.nbytes for a in arrays) > lim:
        return False
    from rasterizer.core.atomic import write_file
    from rasterizer.core.errors import RenderError
    try:
        base.mkdir(parents=True, exist_ok=True)
        with _FolderLock(base):
            write_file(base / f"{name}{SUFFIX}", lambda tmp: _write(tmp, arrays))
            _trim(base, lim)
    except (OSError, RenderError, TimeoutError):
        return False
    return True


class _FolderLock:
    """The folder's exclusive lock (its .lock file), waited for at most LOCK_SECONDS
    (TimeoutError then). POSIX: fcntl.flock, which the kernel releases when the holder dies;
    elsewhere the filelock package (importing it costs ~15-30 ms, which every process that
    filled the cache paid)."""

    def __init__(self, base: Path):
        self.path = str(base / LOCK_NAME)
        self.fd = None
        self.other = None

    def __enter__(self):
        try:
            import fcntl
        except ImportError:
            from filelock import FileLock, Timeout
            self.other = FileLock(self.path, timeout=LOCK_SECONDS)
            try:
                self.other.acquire()
            except Timeout:
                raise TimeoutError(self.path) from None
            return self
        import time
        self.fd = os.open(self.path, os.O_CREAT | os.O_RDWR, 0o644)
        give_up = time.monotonic() + LOCK_SECONDS
        while True:
            try:
                fcntl.flock(self.fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                return self
            except BlockingIOError:
                if time.monotonic() > give_up:
                    self.__exit__()
                    raise TimeoutError(self.path) from None
                time.sleep(0.005)
            except OSError:
                self.__exit__()
                raise

    def __exit__(self, *exc):
        if self.other is not None:
            self.other.release()
            self.other = None
        if self.fd is not None:
            os.close(self.fd)               # closing releases the flock
            self.fd = None
        return False


# An entry: MAGIC, the header's length (8 bytes, little-endian), the JSON header
# {"arrays": [[dtype, shape, offset], ...], "bytes": total file size}, then each array's bytes
# at its offset (64-byte aligned), so the arrays can be views of the mapped file.
MAGIC = b"RASTER-ASSET-1\n\0"
ALIGN = 64


def _layout(arrays, header_room):
    specs, off = [], header_room
    for a in arrays:
        off = -(-off // ALIGN) * ALIGN
        specs.append([a.dtype.str, list(a.shape), off])
        off += a.nbytes
    return specs, off


def _write(tmp, arrays):
    import json
    room = len(MAGIC) + 8 + 256 + 64 * len(arrays)
    while True:
        specs, total = _layout(arrays, room)
        header = json.dumps({"arrays": specs, "bytes": total}).encode()
        if len(MAGIC) + 8 + len(header) <= room:
            break
        room *= 2
    with open(tmp, "wb") as f:
        f.write(MAGIC + len(header).to_bytes(8, "little") + header)
        for a, (_, _, off) in zip(arrays, specs):
            f.seek(off)
            f.write(a.data if a.size else b"")
        f.truncate(total)


def _read(path) -> list[np.ndarray]:
    """The arrays of one entry: views of a private (copy-on-write) memory map of the file, so a
    large texture costs nothing until the frame reads its texels, and writing to an array never
    reaches the file. Entries are only ever replaced by a rename, never changed in place, so a
    mapped file cannot change under its readers."""
    import json
    import mmap
    with open(path, "rb") as f:
        size = os.fstat(f.fileno()).st_size
        if size < len(MAGIC) + 8:
            raise ValueError("not an asset entry")
        buf = mmap.mmap(f.fileno(), size, access=mmap.ACCESS_COPY)
    if buf[:len(MAGIC)] != MAGIC:
        raise ValueError("not an asset entry")
    n = int.from_bytes(buf[len(MAGIC):len(MAGIC) + 8], "little")
    head = json.loads(bytes(buf[len(MAGIC) + 8:len(MAGIC) + 8 + n]))
    if head["bytes"] != size:
        raise ValueError("truncated entry")
    return _views(buf, head["arrays"], size)


def _views(buf, specs, size) -> list[np.ndarray]:
    """The arrays `specs` ([dtype, shape, offset] each) of an entry's mapped bytes."""
    out = []
    for dtype, shape, off in specs:
        dt = np.dtype(dtype)
        if dt.kind not in "biuf":
            raise ValueError("unexpected dtype")
        count = int(np.prod(shape, dtype=np.int64))
        if off < 0 or off + count * dt.itemsize > size:
            raise ValueError("array beyond the entry")
        out.append(np.frombuffer(buf, dt, count, off).reshape(tuple(shape)))
    return out


def fetch(name: str | None, make):
    """The cached arrays of entry `name`, else make() (a list of ndarrays), stored and returned.
    name None: no caching."""
    if name is None:
        return make()
    got = load(name)
    if got is not None:
        return got
    value = make()
    store(name, value)
    return value


def fetch_into(name: str | None, make):
    """fetch() for a make(alloc) that takes its largest array from alloc(count, dtype) (a 1-D
    array to fill; at most one such call gets a file-backed one). An array of WRITE_THROUGH_BYTES
    or more is then made straight inside the new entry's temporary file (a shared memory map), so
    storing it copies nothing: the rest of the entry is written around it, and the file renamed
    into place under the folder lock, like store(). The caller gets copy-on-write views of that
    file, as from load(): its writes never reach the entry. Whenever that cannot be done (the
    cache off or not writable, the array not among make()'s results), the arrays are the plain
    ones and store() keeps them as before."""
    if name is None:
        return make(_plain)
    got = load(name)
    if got is not None:
        return got
    base, lim = folder(), limit()
    if base is None or lim == 0:
        return make(_plain)
    out = _Through(base)
    try:
        value = make(out.alloc)
    except BaseException:
        out.discard()
        raise
    return out.finish(name, value, lim)


WRITE_THROUGH_BYTES = 4 << 20        # smaller arrays are written by store(); a copy costs little
THROUGH_ROOM = 4096                  # the header's room before a written-through array


def _plain(count, dtype):
    return np.empty(int(count), dtype)


class _Through:
    """One entry being made in place (fetch_into)."""

    def __init__(self, base: Path):
        self.base = base
        self.tmp = self.fd = self.big = None

    def alloc(self, count, dtype):
        dtype = np.dtype(dtype)
        nbytes = int(count) * dtype.itemsize
        if self.big is not None or nbytes < WRITE_THROUGH_BYTES or nbytes > limit():
            return _plain(count, dtype)
        import mmap
        import secrets
        try:
            self.base.mkdir(parents=True, exist_ok=True)
            tmp = self.base / f".{secrets.token_hex(8)}.tmp{SUFFIX}"     # _trim's stale pattern
            self.fd = os.open(tmp, os.O_CREAT | os.O_EXCL | os.O_RDWR, 0o644)
            self.tmp = tmp
            # blocks reserved now: a full disk is an OSError here, never a SIGBUS when the
            # generator writes a page of the map
            os.posix_fallocate(self.fd, 0, THROUGH_ROOM + nbytes)
            buf = mmap.mmap(self.fd, THROUGH_ROOM + nbytes, mmap.MAP_SHARED,
                            mmap.PROT_READ | mmap.PROT_WRITE)
        except (OSError, ValueError, AttributeError):      # (no posix_fallocate, MAP_SHARED)
            self.discard()
            return _plain(count, dtype)
        self.big = np.frombuffer(buf, dtype, int(count), THROUGH_ROOM)
        return self.big

    def finish(self, name, value, lim):
        arrays = [np.asarray(a, order="C") for a in value]
        at = [i for i, a in enumerate(arrays) if self.big is not None and a is self.big]
        if not at:
            self.discard()
            store(name, arrays)
            return value
        got = value
        try:
            specs, total = self._fill(arrays, at[0])
            import mmap
            got = _views(mmap.mmap(self.fd, total, access=mmap.ACCESS_COPY), specs, total)
            if total <= lim:
                with _FolderLock(self.base):
                    os.replace(self.tmp, self.base / f"{name}{SUFFIX}")
                    self.tmp = None
                    _trim(self.base, lim)
        except (OSError, ValueError, TimeoutError):
            pass                    # not stored: the arrays are still good
        self.discard()
        return got

    def _fill(self, arrays, big):
        """Write every array but the big one after it, then the header; -> (specs, size)."""
        import json
        specs, off = [], THROUGH_ROOM + arrays[big].nbytes
        for i, a in enumerate(arrays):
            if a.dtype.kind not in "biuf":
                raise ValueError("unexpected dtype")
            if i == big:
                specs.append([a.dtype.str, list(a.shape), THROUGH_ROOM])
                continue
            off = -(-off // ALIGN) * ALIGN
            specs.append([a.dtype.str, list(a.shape), off])
            if a.size:
                os.pwrite(self.fd, a.data, off)
            off += a.nbytes
        os.ftruncate(self.fd, off)
        header = json.dumps({"arrays": specs, "bytes": off}).encode()
        if len(MAGIC) + 8 + len(header) > THROUGH_ROOM:
            raise ValueError("header too long")
        os.pwrite(self.fd, MAGIC + len(header).to_bytes(8, "little") + header, 0)
        return specs, off

    def discard(self):
        if self.fd is not None:
            os.close(self.fd)
            self.fd = None
        if self.tmp is not None:
            try:
                os.unlink(self.tmp)
            except OSError:
                pass
            self.tmp = None


def entries(base: Path | None = None) -> list[os.DirEntry]:
    base = folder() if base is None else base
    if base is None:
        return []
    try:
        return [e for e in os.scandir(base) if e.name.endswith(SUFFIX) and e.is_file()
                and not e.name.startswith(".")]
    except OSError:
        return []


def _trim(base: Path, lim: int):
    """Remove least recently used entries until the folder holds at most `lim` bytes, and
    temporary files a killed writer left behind (called with the folder lock held)."""
    import time
    try:
        for e in os.scandir(base):
            if e.name.startswith(".") and e.name.endswith(SUFFIX) and \
                    time.time() - e.stat().st_mtime > STALE_TEMP_SECONDS:
                os.unlink(e.path)
    except OSError:
        pass
    items = []
    for e in entries(base):
        try:
            st = e.stat()
        except OSError:
            continue
        items.append((st.st_mtime_ns, st.st_size, e.path))
    total = sum(s for _, s, _ in items)
    for _, size, path in sorted(items):
        if total <= lim:
            break
        try:
            os.unlink(path)
            total -= size
        except OSError:
            pass


def info() -> dict:
    """{'folder', 'entries', 'bytes', 'limit'} of the asset cache."""
    base = folder()
    n = size = 0
    for e in entries(base):
        try:
            size += e.stat().st_size
            n += 1
        except OSError:
            pass
    return {"folder": str(base) if base is not None else None, "entries": n, "bytes": size,
            "limit": limit()}


def clear() -> int:
    """Remove every entry (under the lock); returns how many were removed."""
    base = folder()
    if base is None or not base.is_dir():
        return 0
    removed = 0
    with _FolderLock(base):
        for e in entries(base):
            try:
                os.unlink(e.path)
                removed += 1
            except OSError:
                pass
    return removed
