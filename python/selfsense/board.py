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
import os
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import tomli_w

from selfsense._core import Board, Clamp
from selfsense._json import plain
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


def as_json(board: Board) -> dict[str, Any]:
    """:meth:`Board.to_dict` with infinite floats as the strings ``"inf"``/``"-inf"``, for
    JSON (a recording's metadata); :meth:`Board.from_dict` reads it back."""
    return plain(board.to_dict())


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
    if "\0" in str(p):
        raise ParameterError(
            f"path: {str(p)!r} contains a NUL byte, which no file name can hold",
            parameter="path",
        )
    text = dumps(board, _format(p, format))
    from selfsense._files import write_text

    write_text(p, text)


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
    except (OSError, ValueError) as e:  # ValueError: a NUL byte in the path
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


#: What a board gives for each argument name the library's functions use.
_PARTS: dict[str, Any] = {
    "circuit": lambda b: b.circuit,
    "supply": lambda b: b.supply,
    "f": lambda b: b.f,
    "fs": lambda b: b.fs,
    "vnet": lambda b: b.amplitude,
    "ct": lambda b: b.circuit.ct,
    "rs": lambda b: b.circuit.rs,
    "chain": lambda b: b.vm,
    "chain_vm": lambda b: b.vm,
    "chain_vnet": lambda b: b.vnet,
}


#: The demodulation window every entry point defaults to (``build_pipeline``,
#: ``demod.phasors``, ``demod.board_phasors``, ``selfsense estimate``): Hann. Under HV
#: actuation the drive couples a large low-frequency current into Vm; the rectangular
#: window's sidelobes (falling as 1/f) leak it into the tone's bin, Hann's (as 1/f³) do
#: not, nor the supply's ripple lines off the tone's bins. The price is noise: Hann's
#: variance factor is 1.5 against the rectangular window's 1 (``docs/noise-bound.md``), so
#: ``"rect"`` is the better choice for a static transducer with a clean supply (the tone,
#: its harmonics and the ADC's offset sit on its zeros with the default ten-cycle window).
DEFAULT_WINDOW = "hann"


def default_window(fs: float, f: float) -> int:
    """The default demodulation window: ten cycles of the tone, ``round(10 fs / f)``
    samples (at least 2).

    Parameters
    ----------
    fs, f : float
        Sample rate and tone frequency, Hz.

    Returns
    -------
    int
    """
    return max(2, round(10 * float(fs) / float(f)))


def fill(board: Any, **given: Any) -> dict[str, Any]:
    """The arguments ``given``, each that is ``None`` taken from ``board`` by its name
    (``circuit``, ``supply``, ``f``, ``fs``, ``vnet`` (the amplitude), ``ct``, ``rs``,
    ``chain``/``chain_vm``, ``chain_vnet``; ``window_length``: :func:`default_window`).
    With ``board=None`` they are returned as given.

    Parameters
    ----------
    board : Board, str, path-like, mapping or None
        As :func:`resolve` takes it.
    **given
        The arguments as the caller received them.

    Returns
    -------
    dict
        The arguments, in their order.
    """
    if board is None:
        return dict(given)
    b = resolve(board)
    out = {k: _PARTS[k](b) if v is None and k in _PARTS else v for k, v in given.items()}
    if "window_length" in out and out["window_length"] is None:
        out["window_length"] = default_window(out.get("fs") or b.fs, out.get("f") or b.f)
    return out


def require(func: str, **args: Any) -> None:
    """Raise :class:`~selfsense.errors.ParameterError` naming the first argument that is
    ``None`` (``"func: name is needed (or a board)"``).

    Parameters
    ----------
    func : str
        The caller's name, for the message.
    **args
        The arguments to check.
    """
    for name, v in args.items():
        if v is None:
            raise ParameterError(f"{func}: {name} is needed (or a board)", parameter=name)
