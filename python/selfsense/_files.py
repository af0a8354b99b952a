"""How selfsense writes files: atomically, and only when they fit.

Every file selfsense writes (board files, recordings, the command line's ``-o``,
``--json FILE`` and plots) goes through this module, so there is one rule: the output is
written to a temporary file in the destination's folder and renamed onto the destination
(``os.replace``) only once it is complete. A write that fails or is interrupted leaves an
existing file byte for byte as it was; the temporary file is removed (a streamed recording
keeps its rows in ``<name>.partial``, marked incomplete, see :mod:`selfsense.io.recording`).

A destination that exists and is not a regular file (``/dev/null``, a FIFO, a terminal) is
written in place: it cannot be replaced. A symbolic link is followed (the file it points to
is replaced, the link stays).
"""

from __future__ import annotations

import os
import secrets
import shutil
import stat
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Any

from selfsense.errors import AllocationError

#: Suffix of a recording still being written (or interrupted).
PARTIAL = ".partial"


def target(path: str | os.PathLike[str]) -> Path:
    """The file a write to ``path`` replaces: ``path``, or what a symbolic link points to."""
    p = Path(path)
    return Path(os.path.realpath(p)) if p.is_symlink() else p


def in_place(path: str | os.PathLike[str]) -> bool:
    """True when ``path`` exists and is not a regular file (a device, FIFO, ...): it is
    written in place, not replaced."""
    try:
        return not stat.S_ISREG(os.stat(path).st_mode)
    except OSError:
        return False


def temp_path(path: str | os.PathLike[str]) -> Path:
    """A fresh temporary name beside ``path`` that keeps its suffix (tools such as
    matplotlib choose the format from it): ``.<name>.<random>.tmp<suffix>``."""
    p = target(path)
    return p.with_name(f".{p.name}.{secrets.token_hex(4)}.tmp{p.suffix}")


def partial_path(path: str | os.PathLike[str]) -> Path:
    """Where a streamed recording bound for ``path`` is written: ``<name>.partial``."""
    p = target(path)
    return p.with_name(p.name + PARTIAL)


def _fsync(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def commit(tmp: str | os.PathLike[str], path: str | os.PathLike[str]) -> None:
    """Move the complete temporary file ``tmp`` onto ``path`` atomically.

    The data is flushed to disk first; an existing destination's permission bits are kept.
    """
    tmp, dest = Path(tmp), target(path)
    _fsync(tmp)
    try:
        os.chmod(tmp, stat.S_IMODE(os.stat(dest).st_mode))
    except OSError:
        pass  # no destination yet: the new file keeps the umask's permissions
    os.replace(tmp, dest)
    try:  # the rename itself, durably (best effort: not every file system allows it)
        _fsync(dest.parent if str(dest.parent) else Path("."))
    except OSError:
        pass


@contextmanager
def replacing(path: str | os.PathLike[str]) -> Iterator[Path]:
    """Give a temporary path to write; on success it replaces ``path`` atomically.

    Parameters
    ----------
    path : path-like
        The destination.

    Yields
    ------
    Path
        Where to write (same folder and suffix as ``path``; ``path`` itself when it is a
        device or FIFO, which cannot be replaced).

    Notes
    -----
    If the body raises (or is interrupted), the temporary file is removed and ``path`` is
    left as it was.
    """
    if in_place(path):
        yield Path(path)
        return
    tmp = temp_path(path)
    try:
        yield tmp
        if not tmp.exists():
            raise FileNotFoundError(f"{path}: nothing was written")
        commit(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


@contextmanager
def open_replacing(path: str | os.PathLike[str], mode: str = "w", **kw: Any) -> Iterator[IO[Any]]:
    """Open a temporary file to write; on success it replaces ``path`` atomically.

    Parameters
    ----------
    path : path-like
        The destination.
    mode : {"w", "wb"}
        Text or binary.
    **kw
        Passed to :func:`open` (``encoding``, ``newline``).

    Yields
    ------
    file object
    """
    if mode not in ("w", "wb"):
        raise ValueError(f"mode: expected 'w' or 'wb', got {mode!r}")
    if mode == "w":
        kw.setdefault("encoding", "utf-8")
    with replacing(path) as tmp:
        with open(tmp, mode if in_place(tmp) else mode.replace("w", "x"), **kw) as fh:
            yield fh


def write_text(path: str | os.PathLike[str], text: str, encoding: str = "utf-8") -> None:
    """Write ``text`` to ``path`` atomically (see :func:`open_replacing`)."""
    with open_replacing(path, "w", encoding=encoding) as fh:
        fh.write(text)


def write_bytes(path: str | os.PathLike[str], data: bytes) -> None:
    """Write ``data`` to ``path`` atomically (see :func:`open_replacing`)."""
    with open_replacing(path, "wb") as fh:
        fh.write(data)


# ---------------------------------------------------------------------- sizes


def size_text(nbytes: float) -> str:
    """A byte count for messages: ``"1.3 GB (1300000000 bytes)"``."""
    n = float(nbytes)
    for unit, scale in (("EB", 1e18), ("PB", 1e15), ("TB", 1e12), ("GB", 1e9), ("MB", 1e6)):
        if n >= scale:
            return f"{n / scale:.3g} {unit} ({n:.4g} bytes)"
    return f"{n:.0f} bytes"


def available_memory() -> int | None:
    """Memory the process may still allocate, bytes (``MemAvailable``; ``None`` if unknown)."""
    try:
        with open("/proc/meminfo", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return int(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    except (OSError, ValueError, AttributeError):
        return None


def check_memory(nbytes: float, what: str, parameter: str | None = None) -> None:
    """Refuse (``AllocationError``, naming ``what`` and the size) an allocation of
    ``nbytes`` that the machine's available memory cannot hold."""
    free = available_memory()
    if free is not None and nbytes > free:
        raise AllocationError(
            f"{what} needs {size_text(nbytes)} of memory; {size_text(free)} is available",
            parameter=parameter,
            value=int(nbytes),
        )


def check_disk(path: str | os.PathLike[str], nbytes: float, what: str) -> None:
    """Refuse (``AllocationError``, naming ``what``, the size and the folder) a file of
    about ``nbytes`` that the free space of ``path``'s folder cannot hold."""
    folder = target(path).parent
    try:
        free = shutil.disk_usage(folder if str(folder) else ".").free
    except OSError:
        return  # the folder is checked (and named) when the file is opened
    if nbytes > free:
        raise AllocationError(
            f"{what} needs about {size_text(nbytes)} on disk; "
            f"{size_text(free)} is free in {folder}",
            parameter=str(path),
            value=int(nbytes),
        )
