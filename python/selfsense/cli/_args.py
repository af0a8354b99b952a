"""Shared arguments of the commands that take a ``--board``, and what they report of it."""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable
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


# ------------------------------------------------------------------ checked values
#
# argparse ``type=`` callables: a value outside the range is refused by the parser, as a
# one-line error naming the flag (``argument --fs: ...``), before anything runs. The same
# checks serve the keys of a scenario file (:func:`check_number`).


def check_number(
    value: Any,
    name: str,
    *,
    minimum: float | None = None,
    exclusive: bool = True,
    integer: bool = False,
    allow_inf: bool = False,
    maximum: float | None = None,
    minimum_value: float | None = None,
) -> Any:
    """``value`` if it is a number in range, else ``ValueError`` naming ``name``.

    Parameters
    ----------
    value : object
        The value (an ``int``/``float``; ``bool`` is not a number here).
    name : str
        What to call it in the message (a flag or a scenario key).
    minimum : float, optional
        Lower bound; ``exclusive`` (default) makes it strict.
    integer : bool
        Require an integer (``1.7`` is refused, never truncated).
    allow_inf : bool
        Accept ``+inf`` (e.g. "no limit").
    maximum : float, optional
        Upper bound (inclusive; ``inf`` passes it where ``allow_inf``).
    minimum_value : float, optional
        A further lower bound (inclusive), e.g. the largest negative magnitude.
    """
    kind = "an integer" if integer else "a number"
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError(f"{name} must be {kind}, got {value!r} ({type(value).__name__})")
    if integer and not isinstance(value, int):
        raise ValueError(f"{name} must be {kind}, got {value!r}")
    if value != value or (math.isinf(value) and not (allow_inf and value > 0)):
        raise ValueError(f"{name} must be finite, got {value!r}")
    if minimum is not None and (value <= minimum if exclusive else value < minimum):
        raise ValueError(f"{name} must be {'>' if exclusive else '>='} {minimum:g}, got {value!r}")
    if maximum is not None and value > maximum and not math.isinf(value):
        raise ValueError(f"{name} must be <= {maximum:g}, got {value!r}")
    if minimum_value is not None and value < minimum_value:
        raise ValueError(f"{name} must be >= {minimum_value:g}, got {value!r}")
    return value


#: Largest magnitude a float flag or scenario value takes (SI units): no quantity here comes
#: near it, and up to its cube every product stays finite in float64.
MAGNITUDE = 1e100


def _typed(parse: Callable[[str], Any], what: str, **limits: Any) -> Callable[[str], Any]:
    if parse is float:
        limits.setdefault("maximum", MAGNITUDE)
        limits.setdefault("minimum_value", -MAGNITUDE)

    def convert(text: str) -> Any:
        try:
            v = parse(text)
        except (ValueError, OverflowError):
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None
        try:
            return check_number(v, "the value", **limits)
        except ValueError as e:
            raise argparse.ArgumentTypeError(str(e)) from None

    convert.__name__ = what  # argparse names the type in its messages
    return convert


#: A finite number > 0 (a rate, a frequency, a capacitance, a duration).
positive = _typed(float, "a number", minimum=0.0)
#: A number > 0 or ``inf`` (a time limit).
positive_or_inf = _typed(float, "a number", minimum=0.0, allow_inf=True)
#: A finite number >= 0.
non_negative = _typed(float, "a number", minimum=0.0, exclusive=False)
#: A finite number.
finite = _typed(float, "a number")
#: An integer >= 1 (a window, a hop, a line rate).
count = _typed(int, "an integer", minimum=1, exclusive=False, integer=True)
#: A noise seed: an integer in [0, 2**64).
seed = _typed(int, "an integer", minimum=0, exclusive=False, integer=True, maximum=2**64 - 1)
