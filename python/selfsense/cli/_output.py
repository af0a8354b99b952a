"""Shared output helpers of the command line: tables, JSON, quiet mode."""

from __future__ import annotations

import json
import sys
from typing import Any

from selfsense._json import plain


def emit(args: Any, text: str, data: Any = None) -> None:
    """Print ``text`` unless ``--quiet``; write ``data`` as JSON if ``--json`` was given.

    With ``--json -`` the JSON alone goes to standard output (``text`` to standard error),
    so that it parses; NaN is written as ``null`` and infinities as ``"inf"``/``"-inf"``.
    """
    target = getattr(args, "json", None)
    if not getattr(args, "quiet", False) and text:
        print(text, file=sys.stderr if target == "-" else sys.stdout)
    if target and data is not None:
        payload = json.dumps(plain(data), indent=2, default=float, allow_nan=False)
        if target == "-":
            sys.stdout.write(payload + "\n")
        else:
            with open(target, "w") as f:
                f.write(payload + "\n")


def table(header: list[str], rows: list[list[Any]]) -> str:
    """A markdown table."""
    out = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    out += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return "\n".join(out)
