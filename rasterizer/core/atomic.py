"""Atomic file output: every file a command writes appears complete or not at all, and all files
of one command appear together or not at all.

Each output is written to a temporary file in its own folder (so the final rename stays on one
file system). commit() first checks every target, then moves each existing target aside, renames
each temporary file into place and only then deletes the old copies; if any step fails, the new
files are removed, the old ones put back and every temporary file deleted, and the error names
the output the user asked for. Standard library only.
"""
from __future__ import annotations

import os
import secrets
from pathlib import Path

from rasterizer.core.errors import RenderError


def _reason(exc) -> str:
    if isinstance(exc, RenderError):
        return exc.message
    if isinstance(exc, OSError):
        return exc.strerror or str(exc)
    return str(exc)


def _usual_mode(tmp: Path, final: Path):
    """temporary files are made 0600; give the result the mode a plain open() would (the replaced
    file's mode, else 0666 minus the umask)."""
    try:
        mode = final.stat().st_mode & 0o777
    except OSError:
        mask = os.umask(0)
        os.umask(mask)
        mode = 0o666 & ~mask
    try:
        os.chmod(tmp, mode)
    except OSError:
        pass


class OutputSet:
    """The files of one command. write(final, fn) calls fn(temporary path); commit() puts all
    of them in place or none (see the module doc). As a context manager: commit on success,
    roll back on any exception (KeyboardInterrupt included)."""

    def __init__(self):
        self.pending: list[tuple[Path, Path]] = []      # (temporary, final)

    def temp_for(self, final) -> Path:
        """A new empty temporary file beside `final` (same suffix, so writers pick the format)."""
        final = Path(final)
        parent = final.parent if str(final.parent) else Path(".")
        # the name is registered before the file exists, so a KeyboardInterrupt at any point
        # (Ctrl-C racing a manifest write) leaves nothing behind: rollback() unlinks it
        for _ in range(100):
            tmp = parent / f".{final.name}.{secrets.token_hex(4)}{final.suffix}"
            self.pending.append((tmp, final))
            try:
                fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
            except FileExistsError:
                self.pending.pop()
                continue
            except OSError as e:
                self.pending.pop()
                raise RenderError(f"cannot write: {_reason(e)}", file=final) from None
            os.close(fd)
            return tmp
        raise RenderError("cannot write: no free temporary name", file=final)

    def write(self, final, fn) -> Path:
        """fn(temporary path) writes the data; errors name `final`, never the temporary file."""
        tmp = self.temp_for(final)
        try:
            fn(tmp)
        except RenderError as e:                       # (subclasses keep their type)
            raise type(e)(e.message, file=final) from None
        except OSError as e:
            raise RenderError(f"cannot write: {_reason(e)}", file=final) from None
        return Path(final)

    def commit(self):
        for _, final in self.pending:
            if final.is_dir():
                self.rollback()
                raise RenderError("is a directory, expected an output file path", file=final)
        moved: list[tuple[Path, Path | None]] = []     # (final, backup of the old file or None)
        current = None
        try:
            for n, (tmp, final) in enumerate(self.pending):
                current = final
                backup = None
                if final.exists() or final.is_symlink():
                    backup = final.with_name(f".{final.name}.old.{os.getpid()}.{n}")
                    os.replace(final, backup)
                moved.append((final, backup))
                _usual_mode(tmp, backup if backup is not None else final)
                os.replace(tmp, final)
        except BaseException as e:
            for final, backup in reversed(moved):
                try:
                    if backup is not None:
                        os.replace(backup, final)
                    elif final.exists():
                        final.unlink()
                except OSError:
                    pass
            self.rollback()
            if isinstance(e, OSError):
                raise RenderError(f"cannot write: {_reason(e)}", file=current) from None
            raise
        for _, backup in moved:
            if backup is not None:
                try:
                    backup.unlink()
                except OSError:
                    pass
        self.pending.clear()

    def rollback(self):
        for tmp, _ in self.pending:
            try:
                tmp.unlink()
            except OSError:
                pass
        self.pending.clear()

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        if exc_type is None:
            self.commit()
        else:
            self.rollback()
        return False


def write_file(final, fn) -> Path:
    """One file, atomically: fn(temporary path) writes it, then it replaces `final`."""
    with OutputSet() as out:
        out.write(final, fn)
    return Path(final)
