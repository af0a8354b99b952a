"""Line-text streams of the authors' firmware, read as they come.

The seed's Teensy sketches print over USB serial at 115200 baud, as text, one reading per
line: ``Teensy_Pure_DFT_V4_cap_Phase_collect`` the capacitance in pF
(``Serial.println(Ca)``), ``V5_Closed_loop`` the displacement, and a commented variant the
phasor columns ``theta |V_Rm| |V_Tot|`` (degrees, volts). :class:`LineReader` decodes such
a stream incrementally (any split of the bytes, CRLF, LF or CR line ends, partial lines
across reads), stamps every reading with the host's clock on receipt, and counts what it
cannot read instead of failing: a board that prints a banner, a reset that garbles a line
or a half-written last line costs one counted line, never the run.

:func:`sniff` tells the binary frames of :mod:`selfsense.io.board` from text, and
:func:`to_si` turns readings into SI quantities (the phasor layout through the exact solve
on a board).
"""

from __future__ import annotations

import math
import re
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from selfsense.errors import ParameterError, UnknownNameError

__all__ = [
    "LAYOUTS",
    "UNITS",
    "LineReader",
    "TextSample",
    "TextStats",
    "sniff",
    "to_si",
]

#: The line layouts, with their column count.
LAYOUTS = {"capacitance": 1, "displacement": 1, "phasor": 3}

#: Units a one-value layout may be given in, as factors to SI (``arbitrary`` keeps the
#: board's own numbers, e.g. DFT counts, for a calibration to map).
UNITS = {
    "capacitance": {"F": 1.0, "nF": 1e-9, "pF": 1e-12, "fF": 1e-15, "arbitrary": 1.0},
    "displacement": {"m": 1.0, "mm": 1e-3, "um": 1e-6, "arbitrary": 1.0},
}

#: Default unit per one-value layout: the firmware's own (pF, mm).
DEFAULT_UNIT = {"capacitance": "pF", "displacement": "mm"}

_SPLIT = re.compile(rb"[\s,;]+")
_EOL = re.compile(rb"[\r\n]")
_EXAMPLES = 5


@dataclass(frozen=True)
class TextSample:
    """One reading.

    Attributes
    ----------
    t : float
        Host time on receipt of the line's end, s (the reader's clock, by default
        :func:`time.time`).
    values : tuple of float
        The line's numbers in the firmware's units (pF, mm, or degrees and volts).
    """

    t: float
    values: tuple[float, ...]


@dataclass
class TextStats:
    """What a :class:`LineReader` has seen.

    Attributes
    ----------
    bytes : int
        Bytes fed.
    lines : int
        Complete non-empty lines.
    readings : int
        Lines read as readings.
    non_finite : int
        Readings with a ``nan``/``inf`` (passed on: the board printed them).
    malformed : int
        Lines that are not readings of the layout (text, wrong column count, over-long or
        binary lines), dropped.
    examples : list of str
        The first few malformed lines (shortened), for the report.
    """

    bytes: int = 0
    lines: int = 0
    readings: int = 0
    non_finite: int = 0
    malformed: int = 0
    examples: list[str] = field(default_factory=list)

    def as_dict(self) -> dict[str, Any]:
        """The counts (and examples) for ``--json``."""
        return {
            "bytes": self.bytes,
            "lines": self.lines,
            "readings": self.readings,
            "non_finite": self.non_finite,
            "malformed": self.malformed,
            "malformed_examples": list(self.examples),
        }


class LineReader:
    """Incremental reader of a line-text stream.

    Parameters
    ----------
    layout : {"auto", "capacitance", "displacement", "phasor"}
        What each line holds. ``"auto"`` decides on the first line of numbers: three
        columns are the phasor layout, one column the capacitance layout (the V4-collect
        firmware's); the decision is in :attr:`layout` and :attr:`decided_by` so that a
        caller can print it. A displacement stream (V5) cannot be told from a capacitance
        one by its numbers: name it.
    clock : callable, optional
        Time stamp source, s (default :func:`time.time`).
    max_line : int
        Longest line kept, bytes (default 256): a longer run of bytes without a line end
        is counted as one malformed line and dropped, so a binary stream cannot grow the
        buffer.

    Raises
    ------
    UnknownNameError
        An unknown ``layout``.
    ParameterError
        ``max_line`` below 8.
    """

    def __init__(
        self,
        layout: str = "auto",
        *,
        clock: Callable[[], float] = time.time,
        max_line: int = 256,
    ) -> None:
        if layout != "auto" and layout not in LAYOUTS:
            raise UnknownNameError(
                f"layout must be 'auto' or one of {sorted(LAYOUTS)}, got {layout!r}",
                parameter="layout",
            )
        if int(max_line) < 8:
            raise ParameterError(
                f"max_line must be >= 8 bytes, got {max_line}", parameter="max_line"
            )
        self.layout: str | None = None if layout == "auto" else layout
        self.decided_by = "given" if self.layout else ""
        self._clock = clock
        self._max = int(max_line)
        self._buf = bytearray()
        self._overlong = False
        self.stats = TextStats()

    def feed(self, chunk: bytes, t: float | None = None) -> list[TextSample]:
        """Add received bytes; return the readings whose lines they complete.

        Parameters
        ----------
        chunk : bytes
            Bytes from the port (any length, including 0).
        t : float, optional
            Receipt time of ``chunk``, s (default: the reader's clock now).

        Returns
        -------
        list of TextSample
            Readings in arrival order, stamped ``t``.
        """
        if not chunk:
            return []
        now = self._clock() if t is None else float(t)
        self.stats.bytes += len(chunk)
        out: list[TextSample] = []
        start = 0
        # every line end in one pass (CR, LF; CRLF gives an empty line, skipped)
        for m in _EOL.finditer(chunk):
            self._append(chunk[start : m.start()])
            self._line(now, out)
            start = m.end()
        self._append(chunk[start:])
        return out

    def read(self, stream, size: int = 4096) -> Iterator[TextSample]:
        """Readings from a byte stream (a pyserial ``Serial``, a file); stops when a read
        returns no bytes (end of file, or a serial port's read timeout).

        Parameters
        ----------
        stream : object with ``read(n) -> bytes``
            The source.
        size : int
            Bytes per read.

        Yields
        ------
        TextSample
            Readings, stamped on receipt.
        """
        while True:
            chunk = stream.read(size)
            if not chunk:
                return
            yield from self.feed(chunk)

    def finish(self, t: float | None = None) -> list[TextSample]:
        """The reading of a last line without its line end, if it is one (call at the end
        of a stream; a partial line that does not parse counts as malformed)."""
        if not self._buf and not self._overlong:
            return []
        out: list[TextSample] = []
        self._line(self._clock() if t is None else float(t), out)
        return out

    # ----------------------------------------------------------------- internals

    def _append(self, part: bytes) -> None:
        if self._overlong:
            return
        if len(self._buf) + len(part) > self._max:
            self._overlong = True
            self._buf.clear()
            return
        self._buf += part

    def _line(self, now: float, out: list[TextSample]) -> None:
        if self._overlong:
            self._overlong = False
            self._bad(b"<line longer than %d bytes>" % self._max)
            return
        line = bytes(self._buf).strip()
        self._buf.clear()
        if not line:
            return
        self.stats.lines += 1
        values = _numbers(line)
        if values is None:
            self._bad(line)
            return
        if self.layout is None:
            if len(values) == 3:
                self.layout, self.decided_by = "phasor", "three numbers per line"
            elif len(values) == 1:
                self.layout, self.decided_by = "capacitance", "one number per line"
            else:
                self._bad(line)
                return
        if len(values) != LAYOUTS[self.layout]:
            self._bad(line)
            return
        self.stats.readings += 1
        if not all(math.isfinite(v) for v in values):
            self.stats.non_finite += 1
        out.append(TextSample(now, values))

    def _bad(self, line: bytes) -> None:
        self.stats.malformed += 1
        if len(self.stats.examples) < _EXAMPLES:
            text = line[:60].decode("ascii", "backslashreplace")
            self.stats.examples.append(text + ("…" if len(line) > 60 else ""))


def _numbers(line: bytes) -> tuple[float, ...] | None:
    """The line's numbers, or None if any token is not one."""
    try:
        return tuple(float(tok) for tok in _SPLIT.split(line) if tok)
    except ValueError:
        return None


def sniff(data: bytes) -> str:
    """``"frames"`` if ``data`` (the first bytes of a stream) holds the binary frames'
    sync word and header, ``"text"`` if it is mostly printable ASCII with line ends,
    ``"unknown"`` otherwise (e.g. nothing yet).

    Parameters
    ----------
    data : bytes
        The first bytes received (a few hundred suffice).

    Returns
    -------
    str
    """
    from selfsense.io.board import HEADER_SIZE, SYNC, VERSION

    i = data.find(SYNC)
    if i >= 0 and len(data) >= i + HEADER_SIZE and data[i + 2] == VERSION:
        return "frames"
    if not data:
        return "unknown"
    printable = sum(32 <= b < 127 or b in (9, 10, 13) for b in data)
    if printable >= 0.95 * len(data) and (b"\n" in data or b"\r" in data):
        return "text"
    return "unknown"


def to_si(
    layout: str,
    values: np.ndarray,
    *,
    unit: str | None = None,
    board: Any = None,
) -> dict[str, np.ndarray]:
    """Readings of a layout as SI quantities.

    Parameters
    ----------
    layout : {"capacitance", "displacement", "phasor"}
        The readings' layout.
    values : ndarray, shape (n, columns)
        :attr:`TextSample.values` stacked.
    unit : str, optional
        Unit of a one-value layout (:data:`UNITS`; default :data:`DEFAULT_UNIT`: pF, mm).
    board : Board, str, path-like or mapping, optional
        The set-up whose network solves the phasor layout (default the seed board).

    Returns
    -------
    dict of str to ndarray
        ``{"ca": F}`` (``"ca_arbitrary"`` for the ``arbitrary`` unit), ``{"x": m}`` (or
        ``"x_arbitrary"``), or for the phasor layout ``{"ca": F, "status": uint8, "theta":
        rad, "vm": V, "vnet": V}``: ``Vnet = |V_Tot|`` as the phase reference and
        ``Vm = |V_Rm| exp(j|theta|)`` (a capacitive network's current leads its drive, so
        the magnitude of the firmware's angle is used whatever its sign convention),
        solved by the exact phasor solve on ``board``.

    Raises
    ------
    UnknownNameError
        An unknown layout or unit.
    """
    v = np.asarray(values, dtype=np.float64)
    if layout not in LAYOUTS:
        raise UnknownNameError(
            f"layout must be one of {sorted(LAYOUTS)}, got {layout!r}", parameter="layout"
        )
    v = v.reshape(-1, LAYOUTS[layout])
    if layout == "phasor":
        from selfsense.board import resolve
        from selfsense.solve import solve_capacitance

        b = resolve(board if board is not None else "seed")
        theta = np.radians(np.abs(v[:, 0]))
        vm = v[:, 1] * np.exp(1j * theta)
        vnet = v[:, 2].astype(np.complex128)
        sol = solve_capacitance(vnet, vm, board=b, method="phasor", full=True)
        return {"ca": sol.ca, "status": sol.status, "theta": theta, "vm": vm, "vnet": vnet}
    units = UNITS[layout]
    u = unit or DEFAULT_UNIT[layout]
    if u not in units:
        raise UnknownNameError(
            f"unit for the {layout} layout must be one of {sorted(units)}, got {u!r}",
            parameter="unit",
        )
    name = "ca" if layout == "capacitance" else "x"
    if u == "arbitrary":
        return {f"{name}_arbitrary": v[:, 0].copy()}
    return {name: v[:, 0] * units[u]}
