"""Shared output helpers of the command line: tables, JSON, quiet mode."""

from __future__ import annotations

import json
import sys
from typing import Any


def emit(args: Any, text: str, data: Any = None) -> None:
    """Print ``text`` unless ``--quiet``; write ``data`` as JSON if ``--json`` was given."""
    if not getattr(args, "quiet", False) and text:
        print(text)
    target = getattr(args, "json", None)
    if target and data is not None:
        payload = json.dumps(data, indent=2, default=float)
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
