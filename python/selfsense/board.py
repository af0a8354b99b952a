"""The one description of a self-sensing set-up, and its files.

:class:`Board` (the Rust core's type, ``selfsense._core.Board``) holds the network
(:class:`~selfsense.Circuit`), the HV supply's output network (:class:`~selfsense.Supply`),
the Zener clamp (:class:`Clamp`), each channel's analogue chain and ADC
(:class:`~selfsense.Chain`), the sensing tone, the sample rate and the channel order of the
board's raw stream. The simulator, the pipeline, the closed-loop harness and the command
line all take one; a board saved here by one loads in all.

Files are TOML (``.toml``) or JSON (``.json``), holding :meth:`Board.to_dict`'s fields,
optionally over a ``preset``::

    preset = "seed"
    f = 1000.0

    [circuit]
    rs = 3710.0

    [vm]
    gain = 2.0

Unknown keys, wrong types and out-of-range values are errors naming the key.

Examples
--------
>>> import tempfile, pathlib
>>> from selfsense.board import Board, load, save
>>> p = pathlib.Path(tempfile.mkdtemp()) / "board.toml"
>>> b = Board.upgrade().replace(circuit={"rs": 3710.0})
>>> save(b, p)
>>> load(p) == b
True
"""

from __future__ import annotations

import json
import math
import os
import tempfile
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import tomli_w

from selfsense._core import Board, Clamp
from selfsense.errors import ParameterError, ParameterTypeError

__all__ = [
    "Board",
    "Clamp",
    "as_json",
    "describe",
    "dumps",
    "load",
    "preset_name",
    "resolve",
    "save",
]


def _json_safe(v: Any) -> Any:
    """JSON has no infinity: write infinite floats as the strings ``"inf"``/``"-inf"``."""
    if isinstance(v, dict):
        return {k: _json_safe(x) for k, x in v.items()}
    if isinstance(v, float) and math.isinf(v):
        return "inf" if v > 0 else "-inf"
    return v


def as_json(board: Board) -> dict[str, Any]:
    """:meth:`Board.to_dict` with infinite floats as the strings ``"inf"``/``"-inf"``, for
    JSON (a recording's metadata); :meth:`Board.from_dict` reads it back."""
    return _json_safe(board.to_dict())


def preset_name(board: Board) -> str | None:
    """The name of the preset ``board`` equals, or ``None`` when it is none of them."""
    return next((n for n in Board.presets() if Board.preset(n) == board), None)


def describe(board: Board) -> dict[str, Any]:
    """What a command's ``--json`` output says of the board it used: ``preset`` (its name
    or ``None``) and every field (:func:`as_json`)."""
    return {"preset": preset_name(board), **as_json(board)}


def _format(path: Path, fmt: str | None) -> str:
    kind = (fmt or path.suffix.lstrip(".")).lower()
    if kind not in ("toml", "json"):
        raise ParameterError(
            f"path: {str(path)!r}: a board file is .toml or .json (or pass format='toml'/'json')",
            parameter="path",
            value=str(path),
        )
    return kind


def dumps(board: Board, format: str = "toml") -> str:
    """The text of a board file.

    Parameters
    ----------
    board : Board
        The set-up.
    format : {"toml", "json"}
        File format.

    Returns
    -------
    str
        Every field of the board (no preset), in SI units.
    """
    d = board.to_dict()
    if format == "toml":
        return tomli_w.dumps(d)
    if format == "json":
        return json.dumps(as_json(board), indent=2) + "\n"
    raise ParameterError(
        f"format = {format!r}: expected 'toml' or 'json'", parameter="format", value=format
    )


def save(board: Board, path: str | os.PathLike[str], format: str | None = None) -> None:
    """Write a board to a TOML or JSON file, atomically (a temporary file in the same
    folder, then a rename: an existing file is replaced only by a complete one).

    Parameters
    ----------
    board : Board
        The set-up.
    path : path-like
        Destination; its suffix (``.toml`` or ``.json``) chooses the format unless
        ``format`` is given.
    format : {"toml", "json"}, optional
        File format.
    """
    if not isinstance(board, Board):
        raise ParameterTypeError(
            f"board: expected a Board, got {type(board).__name__}", parameter="board"
        )
    p = Path(path)
    text = dumps(board, _format(p, format))
    fd, tmp = tempfile.mkstemp(dir=p.parent if str(p.parent) else ".", prefix=f".{p.name}.")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
        os.replace(tmp, p)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def load(path: str | os.PathLike[str], format: str | None = None) -> Board:
    """Read a board from a TOML or JSON file.

    Parameters
    ----------
    path : path-like
        A file as :func:`save` writes it, or any subset of its fields over a ``preset``.
    format : {"toml", "json"}, optional
        File format (default: from the suffix).

    Returns
    -------
    Board

    Raises
    ------
    ParameterError
        The file cannot be parsed (the message names the file and the parser's reason), or
        a value is out of range; :class:`~selfsense.errors.UnknownNameError` for an unknown
        key or preset, :class:`~selfsense.errors.ParameterTypeError` for a wrong type
        (both name the key, e.g. ``board.vm.gain``).
    """
    p = Path(path)
    kind = _format(p, format)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as e:
        raise ParameterError(f"path: cannot read {str(p)!r}: {e}", parameter="path") from None
    try:
        d = tomllib.loads(text) if kind == "toml" else json.loads(text)
    except (tomllib.TOMLDecodeError, json.JSONDecodeError) as e:
        raise ParameterError(
            f"path: {str(p)!r} is not valid {kind.upper()}: {e}", parameter="path"
        ) from None
    return Board.from_dict(d)


def resolve(board: Board | str | os.PathLike[str] | Mapping[str, Any] | None) -> Board:
    """A board from what a user may pass: a :class:`Board`, a preset name, a path to a
    board file, a dict of fields, or ``None`` (the seed board).

    Parameters
    ----------
    board : Board, str, path-like, mapping or None

    Returns
    -------
    Board
    """
    if board is None:
        return Board.seed()
    if isinstance(board, Board):
        return board
    if isinstance(board, Mapping):
        return Board.from_dict(dict(board))
    if isinstance(board, os.PathLike) or (
        isinstance(board, str) and board.lower().endswith((".toml", ".json"))
    ):
        return load(board)
    if isinstance(board, str):
        return Board.preset(board)
    raise ParameterTypeError(
        "board: expected a Board, a preset name, a .toml/.json file or a dict, "
        f"got {type(board).__name__}",
        parameter="board",
    )
