"""Shared output helpers of the command line: tables, JSON, quiet mode, progress, and the
checks every output file passes before a command starts its work."""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path
from typing import Any

from selfsense._files import in_place, open_replacing, replacing
from selfsense._json import plain
from selfsense._markdown import table  # noqa: F401  (the commands import it from here)

#: Figure formats ``--plot``/``--figure`` write (matplotlib's, by suffix).
FIGURE_SUFFIXES = (".png", ".pdf", ".svg", ".jpg", ".jpeg", ".eps", ".ps", ".tif", ".tiff")


def emit(args: Any, text: str, data: Any = None) -> None:
    """Print ``text`` unless ``--quiet``; write ``data`` as JSON if ``--json`` was given.

    With ``--json -`` the JSON alone goes to standard output (``text`` to standard error),
    so that it parses; NaN is written as ``null`` and infinities as ``"inf"``/``"-inf"``.
    ``--json FILE`` is written atomically (a complete file or the old one).
    """
    target = getattr(args, "json", None)
    if not getattr(args, "quiet", False) and text:
        print(text, file=sys.stderr if target == "-" else sys.stdout)
    if target and data is not None:
        payload = json.dumps(plain(data), indent=2, default=float, allow_nan=False)
        if target == "-":
            sys.stdout.write(payload + "\n")
        else:
            with open_replacing(target, "w") as f:
                f.write(payload + "\n")


def progress(args: Any) -> Any:
    """A progress display on standard error (never on standard output, where ``--json -``
    writes), off with ``--quiet`` and where standard error is not a terminal."""
    from rich.console import Console
    from rich.progress import Progress

    quiet = bool(getattr(args, "quiet", False)) or not sys.stderr.isatty()
    return Progress(console=Console(stderr=True), disable=quiet, transient=True)


def check_output(path: str | None, flag: str, suffixes: tuple[str, ...] | None = None) -> None:
    """Refuse, before any work, an output ``path`` that cannot be written: a folder that
    does not exist or is not writable, a directory in its place, or (``suffixes``) an
    unsupported extension. The message names ``flag`` and the path."""
    if not path or path == "-":
        return
    p = Path(path)
    if suffixes is not None and p.suffix.lower() not in suffixes:
        raise ValueError(
            f"{flag} {path}: unsupported extension {p.suffix or '(none)'!r}; use one of "
            + ", ".join(suffixes)
        )
    if p.is_dir():
        raise IsADirectoryError(f"{flag} {path}: is a directory")
    folder = p.resolve().parent
    if not folder.is_dir():
        raise FileNotFoundError(f"{flag} {path}: the folder {folder} does not exist")
    if not in_place(p) and not os.access(folder, os.W_OK | os.X_OK):
        raise PermissionError(f"{flag} {path}: the folder {folder} is not writable")


def save_figure(fig: Any, path: str, **kw: Any) -> None:
    """``fig.savefig`` atomically (a complete figure or the old file)."""
    with replacing(path) as tmp:
        fig.savefig(tmp, format=Path(path).suffix.lstrip(".").lower() or None, **kw)
