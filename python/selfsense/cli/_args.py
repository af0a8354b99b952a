"""Shared arguments of the commands that take a ``--board``, and what they report of it."""

from __future__ import annotations

import argparse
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
