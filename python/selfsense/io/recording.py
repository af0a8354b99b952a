"""The selfsense recording format: columns of samples with metadata, on disk.

A recording is a set of named columns of equal length ``n`` (1-D, or 2-D ``(n, k)`` for
multi-channel data such as two ADC channels), their units, and a metadata dictionary
(sample rate ``fs`` in Hz, sensing frequency ``f`` in Hz, chain, circuit, provenance, ...).

Two encodings, chosen by the file extension:

``.npz``
    A zip archive holding ``meta.json`` and one flat ``<column>.npy`` per column, so that
    plain numpy reads it: ``np.load(path)["ca"]``. It is written chunk by chunk into
    ``<name>.partial`` (per column, chunks ``<column>/<index>.npy`` in order, so a long
    recording never sits whole in memory) and, on close, streamed into the flat layout
    (one more pass over the data, never a whole column in memory) with ``meta.json``
    (``"layout": "flat"``); the chunked layout of a partial file (and of older files) is
    read as well. ``meta.json`` is written last, so a file whose writer never closed is
    detected as truncated.
``.csv``
    ``# selfsense-recording 1`` then ``# meta: <json>``, a header row with the column names
    (``name[i]`` for channel ``i`` of a 2-D column), the rows, and a closing
    ``# end rows=<n>`` line written on close (its absence means truncation).

Both are written to ``<name>.partial`` and renamed onto ``<name>`` only when complete, so
an existing file is never replaced by a short one; a writer that stops early (an error,
Ctrl-C) leaves its rows in ``<name>.partial``, marked incomplete (``incomplete.json``
instead of ``meta.json``; a ``# incomplete rows=<n>: <reason>`` line instead of the end
line), which :func:`load` reports as truncated and ``load(..., partial=True)`` reads.
Readers check every size a file claims against the file itself and the available memory
before they allocate.

HDF5 is not used: it would add a compiled dependency for no capability these two lack here.
"""

from __future__ import annotations

import datetime as _dt
import errno
import io
import json
import math
import shutil
import struct
import zipfile
import zlib
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.lib.format as npformat

from selfsense._files import PARTIAL, check_memory, commit, in_place, partial_path, size_text
from selfsense.errors import ParameterError

FORMAT = "selfsense-recording"
VERSION = 1


class RecordingError(ParameterError):
    """A recording file is truncated, inconsistent or not a selfsense recording."""


@dataclass
class Recording:
    """Columns of equal length with units and metadata.

    A recording read from disk holds whatever columns were written (e.g. ``codes``,
    ``ca_true``). One instrument's time-stamped stream, as the CSV readers of
    :mod:`selfsense.io.tables` and :mod:`selfsense.align` use it, is the special case of a
    time column ``t`` (s, on the instrument's own clock) and one value column, built with
    :meth:`Recording.series`; :attr:`t`, :attr:`x`, :attr:`name`, :attr:`unit`,
    :attr:`source`, :attr:`duration` and :attr:`median_rate` read it.

    Attributes
    ----------
    columns : dict of str to ndarray
        Each ``(n,)`` or ``(n, k)``.
    units : dict of str to str
        SI unit of each column (``"V"``, ``"F"``, ``"m"``, ``"code"``, ``"s"``, ...).
    meta : dict
        JSON-serialisable metadata: ``fs`` (Hz), ``f`` (Hz), chain, circuit, provenance;
        for a stream ``value`` (the value column's name), ``source`` and the cleaning
        counts of :meth:`series`.
    """

    columns: dict[str, np.ndarray]
    units: dict[str, str] = field(default_factory=dict)
    meta: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        from selfsense.errors import ParameterTypeError

        args: tuple[tuple[str, object, bool], ...] = (
            ("columns", self.columns, False),
            ("units", self.units, True),
            ("meta", self.meta, True),
        )
        for name, given, optional in args:
            if not isinstance(given, Mapping) and not (optional and given is None):
                kind = type(given).__name__
                raise ParameterTypeError(
                    f"{name}: expected a mapping of column names, got {kind}"
                    if name != "meta"
                    else f"meta: expected a mapping, got {kind}",
                    parameter=name,
                )
        if self.units is None:
            self.units = {}
        if self.meta is None:
            self.meta = {}
        for k, v in self.columns.items():
            if not isinstance(k, str):
                raise ParameterTypeError(
                    f"columns: names must be strings, got {k!r}", parameter="columns"
                )
            if np.ndim(v) == 0:
                raise RecordingError(f"column {k!r} must be 1-D or 2-D, got a scalar")
        lengths = {k: len(v) for k, v in self.columns.items()}
        if len(set(lengths.values())) > 1:
            raise RecordingError(f"columns must have equal lengths, got {lengths}")
        for k, v in self.columns.items():
            if np.ndim(v) not in (1, 2):
                raise RecordingError(
                    f"column {k!r} must be 1-D or 2-D, got {np.ndim(v)} dimensions"
                )

    @classmethod
    def series(
        cls,
        t: Any,
        x: Any,
        name: str = "signal",
        unit: str = "",
        source: str = "",
        meta: Mapping[str, Any] | None = None,
    ) -> Recording:
        """One instrument's time-stamped stream: columns ``t`` (s) and ``name``.

        Parameters
        ----------
        t : array_like
            Sample times, s, on the instrument's own clock (need not be evenly spaced).
        x : array_like
            Values, same length.
        name : str, default "signal"
            What the values are (e.g. ``"displacement"``); the value column's name.
        unit : str, default ""
            Their unit (``"m"``, ``"F"``, ``"a.u."``).
        source : str, default ""
            Where they came from (a path).
        meta : mapping, optional
            Anything else (counts of dropped rows, ...).

        Notes
        -----
        Rows with a non-finite time are dropped, the rows are sorted by time (stable) and
        repeated time stamps are reduced to their first sample; the counts are in ``meta``.
        Non-finite values are kept (they are data gaps, handled downstream).

        Raises
        ------
        ParameterError
            (a ValueError) when ``t`` and ``x`` differ in length, fewer than 2 distinct
            finite times remain, or ``name`` is ``"t"``.
        """
        if name == "t":
            raise ParameterError("name: 't' is the time column; name the values otherwise")
        tv = np.asarray(t, dtype=float).ravel()
        xv = np.asarray(x, dtype=float).ravel()
        if tv.shape != xv.shape:
            raise ParameterError(
                f"{name}: t and x must have the same length, got {tv.size} and {xv.size}"
            )
        ok = np.isfinite(tv)
        n_bad_t = int(tv.size - ok.sum())
        tv, xv = tv[ok], xv[ok]
        order = np.argsort(tv, kind="stable")
        n_unsorted = int(np.count_nonzero(np.diff(order) != 1)) if order.size > 1 else 0
        tv, xv = tv[order], xv[order]
        keep = np.concatenate([[True], np.diff(tv) > 0]) if tv.size else np.zeros(0, bool)
        n_dup = int(tv.size - keep.sum())
        if int(keep.sum()) < 2:
            raise ParameterError(
                f"{name}: a recording needs at least 2 samples with distinct finite times"
            )
        info = {
            **dict(meta or {}),
            "value": name,
            "source": source,
            "dropped_nonfinite_time": n_bad_t,
            "reordered": n_unsorted,
            "dropped_duplicate_time": n_dup,
        }
        return cls({"t": tv[keep], name: xv[keep]}, {"t": "s", name: unit}, info)

    # ------------------------------------------------------------------ one stream

    def _value(self) -> str:
        v = self.meta.get("value")
        if v is None:
            rest = [k for k in self.columns if k != "t"]
            if "t" not in self.columns or len(rest) != 1:
                raise AttributeError(
                    "not a time-stamped stream (Recording.series): no 't' column and one value "
                    f"column; columns {sorted(self.columns)}"
                )
            v = rest[0]
        return str(v)

    @property
    def t(self) -> np.ndarray:
        """Sample times of a stream, s."""
        self._value()
        return self.columns["t"]

    @property
    def x(self) -> np.ndarray:
        """Values of a stream."""
        return self.columns[self._value()]

    @property
    def name(self) -> str:
        """What a stream's values are (its value column's name)."""
        return self._value()

    @property
    def unit(self) -> str:
        """Unit of a stream's values."""
        return self.units.get(self._value(), "")

    @property
    def source(self) -> str:
        """Where a stream came from (a path; ``""`` if unknown)."""
        return str(self.meta.get("source", ""))

    @property
    def duration(self) -> float:
        """Last minus first sample time of a stream, s."""
        return float(self.t[-1] - self.t[0])

    @property
    def median_rate(self) -> float:
        """Median sample rate of a stream, Hz (1 / median interval)."""
        return 1.0 / float(np.median(np.diff(self.t)))

    def __len__(self) -> int:
        return len(next(iter(self.columns.values()))) if self.columns else 0

    def __getitem__(self, name: str) -> np.ndarray:
        return self.columns[name]

    def __repr__(self) -> str:
        try:
            name, t = self._value(), self.t
        except AttributeError:
            cols = ", ".join(f"{k}{tuple(np.shape(v))}" for k, v in self.columns.items())
            return f"Recording({cols})"
        return (
            f"Recording({name!r} [{self.unit}], n={t.size}, t={t[0]:.4g}..{t[-1]:.4g} s, "
            f"~{self.median_rate:.4g} Hz)"
        )

    def save(self, path: str | Path, chunk_rows: int = 1 << 20, *, flat: bool = True) -> Path:
        """Write to ``path`` (``.npz`` or ``.csv``), atomically: an existing file is
        replaced only by the complete new one.

        Parameters
        ----------
        path : str or Path
            Destination; the extension picks the encoding.
        chunk_rows : int
            Rows per NPZ chunk (the blocks :func:`iter_chunks` yields).
        flat : bool, default True
            As :class:`RecordingWriter`: one flat array per column in an ``.npz``.

        Returns
        -------
        Path
            The path written.
        """
        if isinstance(chunk_rows, bool) or not isinstance(chunk_rows, int | np.integer):
            raise ParameterError(
                f"chunk_rows: expected an integer, got {chunk_rows!r}", parameter="chunk_rows"
            )
        if chunk_rows < 1:
            raise ParameterError(
                f"chunk_rows = {chunk_rows} must be >= 1", parameter="chunk_rows", value=chunk_rows
            )
        spec = {k: (v.dtype, v.shape[1:], self.units.get(k, "")) for k, v in self.columns.items()}
        w = RecordingWriter(path, spec, meta=self.meta, flat=flat)
        try:
            for i in range(0, len(self), chunk_rows):
                w.write({k: v[i : i + chunk_rows] for k, v in self.columns.items()})
        except BaseException:
            w.discard()
            raise
        w.close()
        return Path(path)


class RecordingWriter:
    """Streaming writer: ``write`` blocks of rows, ``close`` to finish (or use ``with``).

    The rows stream into ``<path>.partial`` beside the destination; :meth:`close` writes
    the closing metadata that marks the file complete and renames it onto ``path``
    (``os.replace``), so an existing file at ``path`` is replaced only by a complete
    recording. A writer that stops early (an exception or Ctrl-C inside ``with``, or
    :meth:`abort`) leaves ``path`` as it was and keeps the rows written so far in
    ``<path>.partial``, marked incomplete: :func:`load` refuses it as truncated and
    ``load(..., partial=True)`` reads its rows. A writer stopped before any row removes it.

    Parameters
    ----------
    path : str or Path
        ``.npz`` or ``.csv`` destination.
    columns : mapping of str to (dtype, shape tail, unit)
        Column specification: ``{"codes": ("int16", (2,), "code"), "t": ("float64", (), "s")}``;
        dtypes are numeric (bool, integer, float, complex).
    meta : dict, optional
        JSON-serialisable metadata (SI units). ``provenance`` is added if absent.
    flat : bool, default True
        For ``.npz``: finish with one flat array per column (``np.load(path)[name]``);
        ``False`` keeps the chunks (``<column>/<index>.npy``) and saves the pass over the
        data on close.

    Attributes
    ----------
    partial : Path
        Where the rows are written until :meth:`close` (``<path>.partial``; ``path``
        itself for a device such as ``/dev/null``, which cannot be replaced).
    rows : int
        Rows written so far.
    """

    def __init__(
        self,
        path: str | Path,
        columns: Mapping[str, tuple[Any, tuple[int, ...], str]],
        meta: Mapping[str, Any] | None = None,
        *,
        flat: bool = True,
    ):
        self.path = Path(path)
        self.flat = bool(flat)
        self.kind = self.path.suffix.lower()
        if self.kind not in (".npz", ".csv"):
            raise ParameterError(
                f"path: unsupported extension {self.path.suffix!r} of {self.path}; "
                "use .npz or .csv",
                parameter="path",
                value=str(path),
            )
        if not columns:
            raise ParameterError("columns: a recording needs at least one column")
        self.spec = {}
        for k, (dt, tail, unit) in columns.items():
            d = np.dtype(dt)
            if d.kind not in _NUMERIC:
                raise ParameterError(
                    f"columns[{k!r}]: dtype {d} is not numeric (bool, integer, float, complex)"
                )
            self.spec[k] = (d, tuple(tail), str(unit))
        for k, (_, tail, _) in self.spec.items():
            if len(tail) > 1:
                raise ParameterError(f"columns[{k!r}]: only 1-D or 2-D columns are supported")
        self.meta = dict(meta or {})
        self.meta.setdefault("provenance", _provenance())
        json.dumps(self.meta)  # fail early on non-serialisable metadata
        self.rows = 0
        self.chunks = 0
        self._chunk_rows: list[int] = []
        self._closed = False
        self._in_place = in_place(self.path)
        self.partial = self.path if self._in_place else partial_path(self.path)
        try:
            if self.kind == ".npz":
                self._zip = zipfile.ZipFile(
                    self.partial, "w", compression=zipfile.ZIP_STORED, allowZip64=True
                )
            else:
                self._csv = open(self.partial, "w", encoding="utf-8", newline="\n")
        except OSError as e:
            # name the destination the user gave, not the .partial beside it
            raise type(e)(e.errno, f"cannot write {self.path}: {e.strerror}") from None
        if self.kind == ".csv":
            head = {
                "meta": self.meta,
                "units": self._units(),
                "dtypes": {k: s[0].str for k, s in self.spec.items()},
            }
            self._csv.write(f"# {FORMAT} {VERSION}\n# meta: {json.dumps(head)}\n")
            self._csv.write(",".join(self._csv_names()) + "\n")

    def _units(self) -> dict[str, str]:
        return {k: s[2] for k, s in self.spec.items()}

    def _csv_names(self) -> list[str]:
        names = []
        for k, (_, tail, _) in self.spec.items():
            names += [k] if not tail else [f"{k}[{i}]" for i in range(tail[0])]
        return names

    def write(self, block: Mapping[str, Any]) -> None:
        """Append rows: one array per column, equal lengths, shapes as specified.

        Parameters
        ----------
        block : mapping of str to array_like
            Every column of the specification, each ``(m,)`` or ``(m, k)``. Values are
            converted to the column's dtype only where that is exact: a NaN, a fraction or
            an out-of-range value for an integer column is refused (naming the column and
            the row), never wrapped or rounded.
        """
        if self._closed:
            raise ParameterError("write: the writer is closed")
        missing = set(self.spec) - set(block)
        extra = set(block) - set(self.spec)
        if missing or extra:
            raise ParameterError(
                f"block: missing columns {sorted(missing)}, unknown columns {sorted(extra)}"
            )
        arrays = {}
        for k, (dt, tail, _) in self.spec.items():
            a = np.asarray(block[k])
            if a.ndim == 0 or a.shape[1:] != tail:
                raise ParameterError(
                    f"block[{k!r}]: rows shaped {a.shape[1:]}, expected {tail}", parameter=k
                )
            arrays[k] = _exact_cast(a, dt, f"block[{k!r}]")
        lengths = {len(a) for a in arrays.values()}
        if len(lengths) != 1:
            raise ParameterError(f"block: columns have unequal lengths {sorted(lengths)}")
        (m,) = lengths
        if m == 0:
            return
        if self.kind == ".npz":
            for k, a in arrays.items():
                buf = io.BytesIO()
                np.save(buf, np.ascontiguousarray(a), allow_pickle=False)
                self._zip.writestr(f"{k}/{self.chunks:06d}.npy", buf.getvalue())
        else:
            flat = [a.reshape(m, -1) for a in arrays.values()]
            np.savetxt(
                self._csv,
                np.hstack([f.astype(np.float64) for f in flat]),
                delimiter=",",
                fmt="%.17g",
            )
        self.rows += m
        self.chunks += 1
        self._chunk_rows.append(m)

    def _header(self) -> dict[str, Any]:
        return {
            "format": FORMAT,
            "version": VERSION,
            "rows": self.rows,
            "chunks": self.chunks,
            "columns": {
                k: {"dtype": s[0].str, "shape": list(s[1]), "unit": s[2]}
                for k, s in self.spec.items()
            },
            "meta": self.meta,
        }

    def close(self) -> None:
        """Finish the file: write the closing metadata that marks it complete and move it
        onto ``path`` (atomically)."""
        if self._closed:
            return
        self._closed = True
        flat = None
        try:
            if self.kind == ".npz":
                self._zip.writestr("meta.json", json.dumps(self._header(), indent=1))
                self._zip.close()
                if not self._in_place and self.flat:
                    flat = partial_path(self.path.with_name(self.path.name + ".flat"))
                    _flatten(self.partial, flat, {**self._header(), "chunk_rows": self._chunk_rows})
                    commit(flat, self.path)
                    self.partial.unlink(missing_ok=True)
                    return
            else:
                self._csv.write(f"# end rows={self.rows}\n")
                self._csv.close()
            if not self._in_place:
                commit(self.partial, self.path)
        except BaseException:
            self._release()
            if not self._in_place:
                self.partial.unlink(missing_ok=True)
                if flat is not None:
                    flat.unlink(missing_ok=True)
            raise

    def abort(self, reason: str = "stopped") -> None:
        """Stop early: ``path`` is left as it was; the rows written so far stay in
        :attr:`partial`, marked incomplete (with ``reason``), or, if there are none, it
        is removed."""
        if self._closed:
            return
        self._closed = True
        if self.rows == 0:
            self._release()
            if not self._in_place:
                self.partial.unlink(missing_ok=True)
            return
        try:
            if self.kind == ".npz":
                info = {**self._header(), "complete": False, "reason": reason}
                self._zip.writestr(_INCOMPLETE, json.dumps(info, indent=1))
            else:
                self._csv.write(f"# incomplete rows={self.rows}: {reason}\n")
        finally:
            self._release()

    def discard(self) -> None:
        """Stop and remove :attr:`partial`: ``path`` is left as it was."""
        if not self._closed:
            self._closed = True
            self._release()
        if not self._in_place:
            self.partial.unlink(missing_ok=True)

    def _release(self) -> None:
        try:
            (self._zip if self.kind == ".npz" else self._csv).close()
        except Exception:  # noqa: BLE001 - already failing; the partial file is what is left
            pass

    def __enter__(self) -> RecordingWriter:
        return self

    def __exit__(self, exc_type: Any, exc: Any, tb: Any) -> None:
        if exc_type is None:
            self.close()
        else:
            text = str(exc).splitlines()[0] if str(exc) else ""
            self.abort(f"{exc_type.__name__}: {text}" if text else exc_type.__name__)


#: Member of an interrupted NPZ recording that replaces ``meta.json``.
_INCOMPLETE = "incomplete.json"
#: dtype kinds a recording holds.
_NUMERIC = "biufc"
#: Largest meta.json read, bytes (a hostile archive may claim any size).
_META_LIMIT = 64 << 20


def _exact_cast(a: np.ndarray, dtype: Any, name: str, rows: Any = None) -> np.ndarray:
    """``a`` as ``dtype`` where the conversion is exact; else a :class:`RecordingError`
    naming ``name`` and the first bad row (``rows[i]`` describes row ``i``: e.g. a line
    number; default the row index)."""
    dt = np.dtype(dtype)
    a = np.asarray(a)
    if a.dtype == dt:
        return a
    if a.dtype.kind not in _NUMERIC:
        raise RecordingError(f"{name}: dtype {a.dtype} is not numeric", parameter=name)
    bad: np.ndarray | None = None
    if dt.kind in "iub" and a.dtype.kind in "fc":
        v = a.real if a.dtype.kind == "c" else a
        with np.errstate(invalid="ignore"):
            lo, hi = (0, 1) if dt.kind == "b" else (np.iinfo(dt).min, np.iinfo(dt).max)
            bad = ~np.isfinite(v) | (v != np.round(v)) | (v < lo) | (v > hi)
            if dt.itemsize == 8:
                bad |= np.abs(v) > 2.0**53  # no longer exact in float64
        if a.dtype.kind == "c":
            bad |= a.imag != 0
    elif dt.kind in "iub" and a.dtype.kind in "iub":
        lo, hi = (0, 1) if dt.kind == "b" else (np.iinfo(dt).min, np.iinfo(dt).max)
        bad = (a < lo) | (a > hi)
    elif dt.kind == "f" and a.dtype.kind in "fc":
        v = a.real if a.dtype.kind == "c" else a
        with np.errstate(over="ignore", invalid="ignore"):
            bad = np.isfinite(v) & ~np.isfinite(v.astype(dt))
        if a.dtype.kind == "c":
            bad |= a.imag != 0
    elif dt.kind in "iubf" and a.dtype.kind == "c":
        bad = a.imag != 0
    if bad is not None and bad.any():
        i = np.argwhere(bad)[0]
        r = int(i[0])
        where = rows[r] if rows is not None else f"row {r}"
        col = f"[{int(i[1])}]" if len(i) > 1 else ""
        value = a[tuple(i)].item()
        raise RecordingError(
            f"{name}{col}: {where} holds {value!r}, which {dt} cannot hold exactly",
            parameter=name,
            value=value,
            index=r,
        )
    return a.astype(dt)


def _provenance() -> dict[str, str]:
    from selfsense._core import __version__

    return {
        "software": f"selfsense {__version__}",
        "written": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
    }


def _kind(path: Path) -> str:
    """A recording's encoding from its name (``x.npz.partial`` is an NPZ)."""
    name = path.name.lower()
    if name.endswith(PARTIAL):
        name = name[: -len(PARTIAL)]
    return Path(name).suffix


def _unsupported(path: Path) -> RecordingError:
    return RecordingError(
        f"{path}: unsupported format {path.suffix or '(no extension)'!r}; selfsense reads "
        "its recordings as .npz or .csv (tables of other tools: selfsense.io.read_csv_recording, "
        "MATLAB files: selfsense.io.from_mat)",
        parameter="path",
        value=str(path),
    )


def _missing(path: Path) -> OSError:
    p = partial_path(path)
    if p.exists():
        return FileNotFoundError(
            errno.ENOENT,
            f"No such file or directory (an unfinished {p.name} is beside it: its writer "
            "stopped before the end; load(..., partial=True) reads its rows)",
            str(path),
        )
    return FileNotFoundError(errno.ENOENT, "No such file or directory", str(path))


#: What a damaged or hostile archive may raise while it is read.
_ZIP_ERRORS = (
    zipfile.BadZipFile,
    zipfile.LargeZipFile,
    zlib.error,
    EOFError,
    OSError,
    ValueError,
    NotImplementedError,
    RuntimeError,
    struct.error,
    OverflowError,
)


def _npy_header(fh: Any, where: str) -> tuple[tuple[int, ...], bool, np.dtype]:
    """``(shape, fortran_order, dtype)`` of the ``.npy`` header at ``fh``'s position."""
    version = npformat.read_magic(fh)
    if version == (1, 0):
        return npformat.read_array_header_1_0(fh)
    if version == (2, 0):
        return npformat.read_array_header_2_0(fh)
    raise RecordingError(f"{where}: unsupported .npy version {version}")


def _read_into(fh: Any, a: np.ndarray, where: str) -> None:
    """Fill ``a`` (contiguous) with the next bytes of ``fh``; a short read is an error."""
    view = memoryview(a.view(np.uint8).reshape(-1).data)
    got = 0
    while got < len(view):
        r = fh.readinto(view[got:])
        if not r:
            raise RecordingError(f"{where}: {got} of {len(view)} bytes, then the end")
        got += r


#: Rows per block when a flat recording is read block by block (``iter_chunks``).
FLAT_BLOCK_ROWS = 1 << 20


def _flatten(src: Path, dst: Path, header: dict[str, Any]) -> None:
    """Write the chunked archive ``src`` as ``dst`` with one flat ``<column>.npy`` per
    column (what ``np.load(path)[column]`` reads), streamed chunk by chunk so that no
    column is held in memory whole."""
    cols = header["columns"]
    with (
        zipfile.ZipFile(src) as zin,
        zipfile.ZipFile(dst, "w", compression=zipfile.ZIP_STORED, allowZip64=True) as zout,
    ):
        for k, spec in cols.items():
            dtype = np.dtype(spec["dtype"])
            shape = (header["rows"], *spec["shape"])
            with zout.open(f"{k}.npy", "w", force_zip64=True) as out:
                npformat.write_array_header_2_0(
                    out,
                    {
                        "descr": npformat.dtype_to_descr(dtype),
                        "fortran_order": False,
                        "shape": shape,
                    },
                )
                for i in range(header["chunks"]):
                    with zin.open(f"{k}/{i:06d}.npy") as fh:
                        _npy_header(fh, f"{src}: chunk {i} of column {k!r}")
                        shutil.copyfileobj(fh, out, 1 << 22)
        zout.writestr("meta.json", json.dumps({**header, "layout": "flat"}, indent=1))


def _flat_entry(z: zipfile.ZipFile, path: Path, k: str, spec: dict[str, Any], rows: int):
    """An open flat column of a recording, its header checked against meta.json and the
    archive before anything is read."""
    where = f"{path}: column {k!r}"
    try:
        info = z.getinfo(f"{k}.npy")
    except KeyError:
        raise RecordingError(f"{where} is missing") from None
    try:
        fh = z.open(info)
        shape, fortran, dtype = _npy_header(fh, where)
    except RecordingError:
        raise
    except _ZIP_ERRORS as e:
        raise RecordingError(f"{where} is unreadable: {e}") from None
    if tuple(shape) != (rows, *spec["shape"]) or dtype.str != spec["dtype"] or fortran:
        fh.close()
        raise RecordingError(f"{where} is {dtype.str}{tuple(shape)}, meta.json says {spec}")
    nbytes = math.prod(shape) * dtype.itemsize
    if info.file_size - fh.tell() != nbytes:
        fh.close()
        raise RecordingError(
            f"{where}: its header claims {size_text(nbytes)}, the archive holds "
            f"{size_text(max(info.file_size - fh.tell(), 0))}"
        )
    return fh, dtype, tuple(spec["shape"])


def _flat_blocks(
    z: zipfile.ZipFile, meta: dict[str, Any], path: Path, block_rows: int | None = None
) -> Iterator[dict[str, np.ndarray]]:
    block_rows = block_rows or FLAT_BLOCK_ROWS
    sizes = meta.get("chunk_rows")
    if not (
        isinstance(sizes, list)
        and all(_is_count(v) and v > 0 for v in sizes)
        and sum(sizes) == meta["rows"]
    ):
        sizes = None  # not the blocks it was written in: blocks of block_rows
    entries = {k: _flat_entry(z, path, k, s, meta["rows"]) for k, s in meta["columns"].items()}
    try:
        at = 0
        i = 0
        while at < meta["rows"]:
            m = sizes[i] if sizes else min(block_rows, meta["rows"] - at)
            i += 1
            block = {}
            for k, (fh, dtype, tail) in entries.items():
                count = m * math.prod(tail)
                check_memory(count * dtype.itemsize, f"{path}: reading column {k!r}")
                a = np.empty(count, dtype)
                _read_into(fh, a, f"{path}: column {k!r} after {at} rows")
                block[k] = a.reshape((m, *tail))
            at += m
            yield block
    except _ZIP_ERRORS as e:
        raise RecordingError(f"{path}: unreadable: {e}") from None
    finally:
        for fh, _, _ in entries.values():
            fh.close()


def _open_zip(path: Path) -> zipfile.ZipFile:
    if not path.exists() and not path.is_symlink():
        raise _missing(path)
    if path.is_dir():
        raise IsADirectoryError(errno.EISDIR, "Is a directory", str(path))
    try:
        return zipfile.ZipFile(path)
    except _ZIP_ERRORS as e:
        raise RecordingError(
            f"{path}: not a readable NPZ recording (a damaged or truncated zip archive: {e})",
            parameter="path",
            value=str(path),
        ) from None


def _read_json(z: zipfile.ZipFile, member: str, path: Path) -> Any:
    try:
        info = z.getinfo(member)
        if info.file_size > _META_LIMIT:
            raise RecordingError(
                f"{path}: {member} claims {size_text(info.file_size)}; a recording's "
                f"metadata is at most {size_text(_META_LIMIT)}"
            )
        with z.open(info) as fh:
            raw = fh.read(_META_LIMIT + 1)
        return json.loads(raw)
    except RecordingError:
        raise
    except _ZIP_ERRORS as e:
        raise RecordingError(f"{path}: {member} is unreadable: {e}") from None


def _is_count(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool) and v >= 0


def _check_header(meta: Any, path: Path, member: str) -> dict[str, Any]:
    """Validate the structure of a recording's ``meta.json`` (every key named)."""

    def bad(what: str) -> RecordingError:
        return RecordingError(f"{path}: {member}: {what}")

    if not isinstance(meta, dict):
        raise bad(f"expected an object, got {type(meta).__name__}")
    if meta.get("format") != FORMAT:
        raise RecordingError(f"{path}: not a {FORMAT} file")
    if meta.get("version") != VERSION:
        raise RecordingError(
            f"{path}: unsupported version {meta.get('version')} (this reader knows {VERSION})"
        )
    for key in ("rows", "chunks"):
        if not _is_count(meta.get(key)):
            raise bad(f"'{key}' must be a non-negative integer, got {meta.get(key)!r}")
    cols = meta.get("columns")
    if not isinstance(cols, dict) or not cols:
        raise bad(f"'columns' must be a non-empty object, got {cols!r}")
    for k, spec in cols.items():
        if not isinstance(spec, dict):
            raise bad(f"columns[{k!r}] must be an object, got {spec!r}")
        try:
            dt = np.dtype(spec.get("dtype"))
        except TypeError:
            raise bad(f"columns[{k!r}]['dtype'] = {spec.get('dtype')!r} is not a dtype") from None
        if dt.kind not in _NUMERIC or not isinstance(spec.get("dtype"), str):
            raise bad(f"columns[{k!r}]['dtype'] = {spec.get('dtype')!r} is not a numeric dtype")
        shape = spec.get("shape")
        if not (isinstance(shape, list) and len(shape) <= 1 and all(map(_is_count, shape))):
            raise bad(f"columns[{k!r}]['shape'] must be [] or [k], got {shape!r}")
        if not isinstance(spec.get("unit", ""), str):
            raise bad(f"columns[{k!r}]['unit'] must be a string, got {spec.get('unit')!r}")
    if not isinstance(meta.get("meta", {}), dict):
        raise bad(f"'meta' must be an object, got {type(meta.get('meta')).__name__}")
    return meta


def _npz_meta(z: zipfile.ZipFile, path: Path, partial: bool = False) -> dict[str, Any]:
    names = set(z.namelist())
    unfinished = path.name.lower().endswith(PARTIAL)
    if "meta.json" in names and (not unfinished or partial):
        meta = _check_header(_read_json(z, "meta.json", path), path, "meta.json")
    elif _INCOMPLETE in names:
        meta = _check_header(_read_json(z, _INCOMPLETE, path), path, _INCOMPLETE)
        if not partial:
            raise RecordingError(
                f"{path}: truncated recording: its writer stopped ({meta.get('reason')}) after "
                f"{meta['rows']} rows; load(path, partial=True) reads them"
            )
    elif unfinished and "meta.json" in names:
        raise RecordingError(
            f"{path}: an unfinished recording (complete but never moved to its name); "
            "load(path, partial=True) reads it"
        )
    else:
        raise RecordingError(f"{path}: truncated recording: no meta.json (was the writer closed?)")
    if meta.get("layout") == "flat":
        for k in meta["columns"]:
            if f"{k}.npy" not in names:
                raise RecordingError(f"{path}: column {k!r} is missing ({k}.npy)")
        return dict(meta)
    for k in meta["columns"]:
        have = sum(1 for n in names if n.startswith(f"{k}/"))
        if have != meta["chunks"]:
            raise RecordingError(
                f"{path}: column {k!r} has {have} chunks, meta.json says {meta['chunks']}"
            )
    return dict(meta)


def _read_chunk(z: zipfile.ZipFile, path: Path, i: int, k: str, spec: dict[str, Any]) -> np.ndarray:
    """One chunk, its header checked against the archive before anything is allocated."""
    where = f"{path}: chunk {i} of column {k!r}"
    try:
        info = z.getinfo(f"{k}/{i:06d}.npy")
    except KeyError:
        raise RecordingError(f"{where} is missing") from None
    try:
        with z.open(info) as fh:
            shape, fortran, dtype = _npy_header(fh, where)
            if list(shape[1:]) != spec["shape"] or len(shape) < 1 or dtype.str != spec["dtype"]:
                raise RecordingError(f"{where} is {dtype.str}{tuple(shape)}, meta.json says {spec}")
            count = math.prod(shape)
            nbytes = count * dtype.itemsize
            held = info.file_size - fh.tell()
            if nbytes != held:
                raise RecordingError(
                    f"{where}: its header claims {tuple(shape)} {dtype} = {size_text(nbytes)}, "
                    f"the archive holds {size_text(max(held, 0))}"
                )
            check_memory(nbytes, f"{where}: reading {tuple(shape)} {dtype}")
            flat = np.empty(count, dtype)
            _read_into(fh, flat, where)
    except RecordingError:
        raise
    except _ZIP_ERRORS as e:
        raise RecordingError(f"{where} is unreadable: {e}") from None
    return flat.reshape(shape, order="F" if fortran else "C")


def _chunks(
    z: zipfile.ZipFile, meta: dict[str, Any], path: Path
) -> Iterator[dict[str, np.ndarray]]:
    if meta.get("layout") == "flat":
        yield from _flat_blocks(z, meta, path)
        return
    rows = 0
    for i in range(meta["chunks"]):
        block = {k: _read_chunk(z, path, i, k, spec) for k, spec in meta["columns"].items()}
        lengths = {len(a) for a in block.values()}
        if len(lengths) != 1:
            raise RecordingError(
                f"{path}: chunk {i} has columns of unequal lengths {sorted(lengths)}"
            )
        rows += lengths.pop()
        if rows > meta["rows"]:
            raise RecordingError(f"{path}: more than the {meta['rows']} rows meta.json says")
        yield block
    if rows != meta["rows"]:
        raise RecordingError(f"{path}: {rows} rows read, meta.json says {meta['rows']}")


def iter_chunks(path: str | Path, partial: bool = False) -> Iterator[dict[str, np.ndarray]]:
    """Read a recording block by block (the blocks it was written in).

    Parameters
    ----------
    path : str or Path
        A ``.npz`` recording (CSV files are read whole by :func:`load`).
    partial : bool, default False
        Also read an unfinished recording (``<name>.partial`` of a writer that stopped):
        the rows it holds.

    Yields
    ------
    dict of str to ndarray
        One block of rows per column.

    Raises
    ------
    RecordingError
        Truncated, damaged, inconsistent or foreign files, naming the file and the part.
    AllocationError
        (a MemoryError) a chunk larger than the available memory, with its size.
    """
    path = Path(path)
    if _kind(path) != ".npz":
        if _kind(path) == ".csv":
            raise ParameterError(
                f"path: iter_chunks reads .npz recordings, got {path.suffix!r}", parameter="path"
            )
        raise _unsupported(path)
    with _open_zip(path) as z:
        meta = _npz_meta(z, path, partial)
        yield from _chunks(z, meta, path)


def load(path: str | Path, partial: bool = False) -> Recording:
    """Read a whole recording (``.npz`` or ``.csv``), validating it.

    Parameters
    ----------
    path : str or Path
        The file.
    partial : bool, default False
        Also read an unfinished recording (``<name>.partial``, what a writer that stopped
        early leaves): the rows it holds, with ``meta["incomplete"]`` set to the reason.

    Returns
    -------
    Recording
        Columns, units and metadata.

    Raises
    ------
    RecordingError
        Truncated, damaged, inconsistent or foreign files, naming the file and the part.
    AllocationError
        (a MemoryError) a recording larger than the available memory, with its size.
    """
    path = Path(path)
    kind = _kind(path)
    if kind == ".npz":
        with _open_zip(path) as z:
            meta = _npz_meta(z, path, partial)
            row_bytes = sum(
                np.dtype(s["dtype"]).itemsize * math.prod(s["shape"])
                for s in meta["columns"].values()
            )
            check_memory(meta["rows"] * row_bytes, f"{path}: reading its {meta['rows']} rows")
            cols = {
                k: np.empty([meta["rows"], *s["shape"]], dtype=s["dtype"])
                for k, s in meta["columns"].items()
            }
            at = 0
            for block in _chunks(z, meta, path):
                m = len(next(iter(block.values())))
                for k, a in block.items():
                    cols[k][at : at + m] = a
                at += m
        info = dict(meta["meta"])
        if meta.get("complete") is False:
            info["incomplete"] = str(meta.get("reason", "stopped"))
        return Recording(cols, {k: s.get("unit", "") for k, s in meta["columns"].items()}, info)
    if kind == ".csv":
        return _load_csv(path, partial)
    raise _unsupported(path)


def _load_csv(path: Path, partial: bool = False) -> Recording:
    if not path.exists():
        raise _missing(path)
    try:
        with open(path, encoding="utf-8") as f:
            first = f.readline().strip()
            if first != f"# {FORMAT} {VERSION}":
                raise RecordingError(
                    f"{path}: not a {FORMAT} {VERSION} CSV (first line {first[:40]!r})"
                )
            line = f.readline()
            if not line.startswith("# meta: "):
                raise RecordingError(f"{path}: missing '# meta:' line")
            try:
                head = json.loads(line[len("# meta: ") :])
            except ValueError as e:
                raise RecordingError(
                    f"{path}: line 2: the '# meta:' JSON is invalid: {e}"
                ) from None
            names = f.readline().strip().split(",")
            rows: list[str] = []
            lines: list[int] = []
            end, stopped = None, None
            for no, ln in enumerate(f, start=4):
                if ln.startswith("# end rows="):
                    end = ln.split("=", 1)[1].strip()
                    break
                if ln.startswith("# incomplete rows="):
                    end, _, stopped = ln[len("# incomplete rows=") :].partition(":")
                    stopped = stopped.strip() or "stopped"
                    break
                if ln.strip():
                    rows.append(ln)
                    lines.append(no)
    except UnicodeDecodeError as e:
        raise RecordingError(f"{path}: not a text file ({e})") from None
    if end is None:
        if not partial:
            raise RecordingError(
                f"{path}: truncated recording: no '# end' line (its writer was killed or "
                "not closed); load(path, partial=True) reads its complete rows"
            )
        if rows and not rows[-1].endswith("\n"):  # a row cut in the middle
            rows.pop()
            lines.pop()
        end, stopped = str(len(rows)), "killed"
    try:
        n_end = int(end)
    except ValueError:
        raise RecordingError(
            f"{path}: the end line's row count {end!r} is not an integer"
        ) from None
    if stopped is not None and not partial:
        raise RecordingError(
            f"{path}: truncated recording: its writer stopped ({stopped}) after {n_end} rows; "
            "load(path, partial=True) reads them"
        )
    if n_end != len(rows):
        raise RecordingError(f"{path}: {len(rows)} rows read, the end line says {n_end}")
    if not isinstance(head, dict) or not all(
        isinstance(head.get(k), dict) for k in ("meta", "units", "dtypes")
    ):
        raise RecordingError(
            f"{path}: line 2: the '# meta:' JSON needs objects 'meta', 'units' and 'dtypes'"
        )
    dtypes: dict[str, np.dtype] = {}
    for k, d in head["dtypes"].items():
        try:
            dtypes[k] = np.dtype(d)
        except TypeError:
            dtypes[k] = np.dtype(object)
        if dtypes[k].kind not in _NUMERIC or not isinstance(d, str):
            raise RecordingError(f"{path}: line 2: dtypes[{k!r}] = {d!r} is not a numeric dtype")
    widths = {}
    for k in dtypes:
        widths[k] = sum(1 for n in names if n == k or n.startswith(f"{k}["))
        if widths[k] == 0:
            raise RecordingError(f"{path}: line 3: no field for column {k!r}")
    if sum(widths.values()) != len(names):
        raise RecordingError(
            f"{path}: line 3: the header names {names} do not match the columns {list(dtypes)}"
        )
    table = _parse_rows(path, rows, lines, names)
    where = [f"row {r} (line {no})" for r, no in enumerate(lines)]
    cols: dict[str, np.ndarray] = {}
    j = 0
    for k, dt in dtypes.items():
        w = widths[k]
        block = table[:, j : j + w]
        block = block[:, 0] if names[j] == k else block
        j += w
        cols[k] = _exact_cast(block, dt, f"{path}: column {k!r}", where)
    meta = dict(head["meta"])
    if stopped is not None:
        meta["incomplete"] = stopped
    return Recording(cols, {k: str(v) for k, v in head["units"].items()}, meta)


def _parse_rows(path: Path, rows: list[str], lines: list[int], names: list[str]) -> np.ndarray:
    """The rows as a float table; a bad row is named with its line and field."""
    if not rows:
        return np.zeros((0, len(names)))
    try:
        table = np.loadtxt(rows, delimiter=",", ndmin=2, dtype=np.float64)
        if table.shape[1] == len(names):
            return table
    except ValueError:
        pass
    for r, (ln, no) in enumerate(zip(rows, lines, strict=True)):
        fields = ln.rstrip("\r\n").split(",")
        if len(fields) != len(names):
            raise RecordingError(
                f"{path}: row {r} (line {no}) has {len(fields)} fields, the header names "
                f"{len(names)}"
            )
        for name, v in zip(names, fields, strict=True):
            try:
                float(v)
            except ValueError:
                raise RecordingError(
                    f"{path}: column {name!r}: row {r} (line {no}) holds {v.strip()!r}, "
                    "not a number"
                ) from None
    raise RecordingError(f"{path}: the rows could not be read")  # pragma: no cover


def from_mat(
    path: str | Path,
    columns: list[str] | None = None,
    units: Mapping[str, str] | None = None,
    meta: Mapping[str, Any] | None = None,
) -> Recording:
    """Import numeric variables of a MATLAB ``.mat`` file (v4-v7.2, via scipy) as a recording.

    Parameters
    ----------
    path : str or Path
        The ``.mat`` file.
    columns : list of str, optional
        Variables to take (default: every numeric 1-D/2-D variable of the longest length;
        row vectors are taken as columns).
    units : mapping, optional
        SI unit per column.
    meta : mapping, optional
        Metadata to attach (e.g. ``{"fs": 40e3}``).

    Returns
    -------
    Recording
        The variables as columns.
    """
    from scipy.io import loadmat

    raw = {k: v for k, v in loadmat(path).items() if not k.startswith("__")}
    num = {}
    for k, v in raw.items():
        a = np.asarray(v)
        if a.dtype.kind not in "iuf" or a.ndim > 2:
            continue
        if a.ndim == 2 and a.shape[0] == 1:
            a = a[0]
        elif a.ndim == 2 and a.shape[1] == 1:
            a = a[:, 0]
        num[k] = a
    if columns is None:
        if not num:
            raise RecordingError(f"{path}: no numeric variables")
        n = max(len(a) for a in num.values())
        columns = [k for k, a in num.items() if len(a) == n]
    missing = [c for c in columns if c not in num]
    if missing:
        raise RecordingError(f"{path}: no numeric variable(s) {missing}; have {sorted(num)}")
    return Recording(
        {c: num[c] for c in columns}, dict(units or {}), {"source": str(path), **dict(meta or {})}
    )
