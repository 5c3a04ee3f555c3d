"""Checked reading of input files: only regular files, only up to a size limit, never blocking.

Every file the package reads on a scene's behalf (scene YAML, meshes and the files a mesh names,
texture images) goes through `read_checked`: it opens without blocking (O_NONBLOCK, so a FIFO
cannot hang the open), checks on the open descriptor that the file is a regular file within its
limit (so a path swapped after validation is still caught), and reads at most limit + 1 bytes.
Failures raise `BadFile` (a message without the file name); callers turn it into a SceneError or
RenderError naming the file and the key. Pure Python: no numpy, no numba.
"""
from __future__ import annotations

import os
import stat

_FLAGS = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0) | \
    getattr(os, "O_CLOEXEC", 0) | getattr(os, "O_BINARY", 0)


class BadFile(Exception):
    """A file that must not or cannot be read; `message` does not repeat the file name."""

    def __init__(self, message: str):
        super().__init__(message)
        self.message = message


def size_text(n: float) -> str:
    """1536 -> '1.5 KiB'."""
    n = float(n)
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if abs(n) < 1024 or unit == "PiB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1024
    return f"{n:.1f} PiB"


def file_type(mode: int) -> str:
    if stat.S_ISDIR(mode):
        return "a directory"
    if stat.S_ISFIFO(mode):
        return "a FIFO (named pipe)"
    if stat.S_ISCHR(mode):
        return "a character device"
    if stat.S_ISBLK(mode):
        return "a block device"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "not a regular file"


def _check(st, limit: int, what: str):
    if not stat.S_ISREG(st.st_mode):
        t = file_type(st.st_mode)
        raise BadFile(f"is {t}, not a regular {what} file" if t != "not a regular file"
                      else f"is not a regular {what} file")
    if st.st_size > limit:
        raise BadFile(f"is {size_text(st.st_size)}; {what} files are read only up to "
                      f"{size_text(limit)}")


def check_file(path, limit: int, what: str) -> int:
    """Size of `path` after checking (stat, following links) that it is a regular file of at most
    `limit` bytes; BadFile otherwise (including a missing file)."""
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise BadFile(f"{what} file not found") from None
    except OSError as e:
        raise BadFile(f"cannot read {what} file: {e.strerror or e}") from None
    _check(st, limit, what)
    return st.st_size


def open_checked(path, limit: int, what: str):
    """A binary file object for `path`, checked on the open descriptor (see the module doc)."""
    try:
        fd = os.open(path, _FLAGS)
    except FileNotFoundError:
        raise BadFile(f"{what} file not found") from None
    except IsADirectoryError:
        raise BadFile(f"is a directory, not a regular {what} file") from None
    except OSError as e:
        raise BadFile(f"cannot read {what} file: {e.strerror or e}") from None
    try:
        _check(os.fstat(fd), limit, what)
    except BaseException:
        os.close(fd)
        raise
    return os.fdopen(fd, "rb")


def read_checked(path, limit: int, what: str) -> bytes:
    """The bytes of `path`: a regular file of at most `limit` bytes (BadFile otherwise)."""
    with open_checked(path, limit, what) as f:
        try:
            data = f.read(limit + 1)
        except OSError as e:
            raise BadFile(f"cannot read {what} file: {e.strerror or e}") from None
    if len(data) > limit:                       # it grew after the check
        raise BadFile(f"is over {size_text(limit)}; {what} files are read only up to "
                      f"{size_text(limit)}")
    return data


def inside(path, roots) -> bool:
    """True when the real path of `path` (symlinks resolved) is one of `roots` or below one."""
    real = os.path.realpath(path)
    for r in roots:
        r = os.path.realpath(r)
        if real == r or real.startswith(r.rstrip(os.sep) + os.sep):
            return True
    return False


def pipe_timeout() -> float:
    """Seconds a pipe or FIFO may stay silent before reading it gives up (RASTER_PIPE_TIMEOUT,
    default PIPE_TIMEOUT): a FIFO nobody writes to fails instead of hanging."""
    from rasterizer.core.limits import PIPE_TIMEOUT
    try:
        t = float(os.environ.get("RASTER_PIPE_TIMEOUT", PIPE_TIMEOUT))
    except ValueError:
        t = PIPE_TIMEOUT
    return t if t > 0 else PIPE_TIMEOUT


def is_pipe(path) -> bool:
    """True for a FIFO or a pipe (a process substitution's /dev/fd/N), without opening it."""
    try:
        return stat.S_ISFIFO(os.stat(path).st_mode)
    except OSError:
        return False


def read_pipe(fd: int, limit: int, what: str, timeout: float | None = None) -> bytes:
    """All bytes of an open pipe/FIFO descriptor up to end of file, at most `limit` (BadFile
    beyond), waiting at most `timeout` seconds (pipe_timeout()) for each next piece of data: a
    writer that never comes, or stops without closing, ends in BadFile, never a hang."""
    import select
    import time
    timeout = pipe_timeout() if timeout is None else timeout
    chunks, total = [], 0
    poller = select.poll()
    poller.register(fd, select.POLLIN | select.POLLHUP | select.POLLERR)
    got_any = False
    while True:
        deadline = time.monotonic() + timeout
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                raise BadFile(f"no {'more ' if got_any else ''}data from the pipe within "
                              f"{timeout:g} s (is anything writing to it? RASTER_PIPE_TIMEOUT "
                              f"sets the wait)")
            events = poller.poll(int(min(left, 0.25) * 1000) + 1)
            if events:
                break
        try:
            data = os.read(fd, 1 << 16)
        except BlockingIOError:
            continue
        except OSError as e:
            raise BadFile(f"cannot read {what} from the pipe: {e.strerror or e}") from None
        if not data:
            if got_any or any(ev & select.POLLHUP for _, ev in events):
                break
            time.sleep(0.02)                # a FIFO with no writer yet reads as EOF: wait
            continue
        got_any = True
        chunks.append(data)
        total += len(data)
        if total > limit:
            raise BadFile(f"sends more than {size_text(limit)}; {what} files are read only up "
                          f"to {size_text(limit)}")
    return b"".join(chunks)


def read_pipe_path(path, limit: int, what: str) -> bytes:
    """read_pipe of a FIFO/pipe path, opened without blocking."""
    try:
        fd = os.open(path, _FLAGS)
    except OSError as e:
        raise BadFile(f"cannot read {what} file: {e.strerror or e}") from None
    try:
        return read_pipe(fd, limit, what)
    finally:
        os.close(fd)
