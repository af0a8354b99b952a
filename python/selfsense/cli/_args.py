"""Shared arguments of the commands that take a ``--board``, and what they report of it."""

from __future__ import annotations

import argparse
import re
from typing import Any

#: ``--board`` help, shared by the commands that take a set-up.
BOARD_HELP = (
    "the set-up: a preset (seed, upgrade, firmware_v4_collect, firmware_v4, firmware_v5) "
    "or a board file (.toml/.json); default seed"
)


def add_board(p: argparse.ArgumentParser, upgrade: str | None = None) -> None:
    """Add ``--board`` and, with ``upgrade`` (its help), the ``--upgrade`` switch."""
    p.add_argument("--board", default=None, metavar="NAME|FILE", help=BOARD_HELP)
    if upgrade is not None:
        p.add_argument("--upgrade", action="store_true", help=upgrade)


def loop_config(args: argparse.Namespace, **kw: Any) -> Any:
    """The :class:`~selfsense.control.LoopConfig` of ``--board`` and ``--upgrade``
    (``kw``: further fields)."""
    from selfsense.board import resolve
    from selfsense.control import LoopConfig

    if args.board:
        kw["board"] = resolve(args.board)
    return LoopConfig.upgrade(**kw) if args.upgrade else LoopConfig(**kw)


def board_preset(board: Any) -> str | None:
    """The preset's name when ``board`` is one (``repr`` is ``Board.preset("name")``)."""
    m = re.fullmatch(r'Board\.preset\("([^"]+)"\)', repr(board))
    return m.group(1) if m else None


def board_json(board: Any) -> dict[str, Any]:
    """What ``--json`` says of the board used: its preset name (or None) and every field."""
    from selfsense.board import as_json

    return {"preset": board_preset(board), **as_json(board)}
