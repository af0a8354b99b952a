"""The selfsense recording format: columns of samples with metadata, on disk.

A recording is a set of named columns of equal length ``n`` (1-D, or 2-D ``(n, k)`` for
multi-channel data such as two ADC channels), their units, and a metadata dictionary
(sample rate ``fs`` in Hz, sensing frequency ``f`` in Hz, chain, circuit, provenance, ...).

Two encodings, chosen by the file extension:

``.npz`` (chunked NPZ)
    A zip archive holding ``meta.json`` and, per column, chunks ``<column>/<index>.npy``
    in order. Written chunk by chunk, so a long recording never sits whole in memory;
    ``meta.json`` is written last, on close, with the row count and chunk counts, so a file
    whose writer never closed is detected as truncated. Readable with plain numpy
    (``np.load``) as well as with :func:`load` / :func:`iter_chunks`.
``.csv``
    ``# selfsense-recording 1`` then ``# meta: <json>``, a header row with the column names
    (``name[i]`` for channel ``i`` of a 2-D column), the rows, and a closing
    ``# end rows=<n>`` line written on close (its absence means truncation).

HDF5 is not used: it would add a compiled dependency for no capability these two lack here.
"""

from __future__ import annotations

import datetime as _dt
import io
import json
import zipfile
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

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

    def save(self, path: str | Path, chunk_rows: int = 1 << 20) -> Path:
        """Write to ``path`` (``.npz`` or ``.csv``).

        Parameters
        ----------
        path : str or Path
            Destination; the extension picks the encoding.
        chunk_rows : int
            Rows per NPZ chunk.

        Returns
        -------
        Path
            The path written.
        """
        spec = {k: (v.dtype, v.shape[1:], self.units.get(k, "")) for k, v in self.columns.items()}
        with RecordingWriter(path, spec, meta=self.meta) as w:
            for i in range(0, max(len(self), 1), chunk_rows):
                if len(self):
                    w.write({k: v[i : i + chunk_rows] for k, v in self.columns.items()})
        return Path(path)


class RecordingWriter:
    """Streaming writer: ``write`` blocks of rows, ``close`` to finish (or use ``with``).

    Parameters
    ----------
    path : str or Path
        ``.npz`` or ``.csv`` destination.
    columns : mapping of str to (dtype, shape tail, unit)
        Column specification: ``{"codes": ("int16", (2,), "code"), "t": ("float64", (), "s")}``.
    meta : dict, optional
        JSON-serialisable metadata (SI units). ``provenance`` is added if absent.
    """

    def __init__(
        self,
        path: str | Path,
        columns: Mapping[str, tuple[Any, tuple[int, ...], str]],
        meta: Mapping[str, Any] | None = None,
    ):
        self.path = Path(path)
        self.kind = self.path.suffix.lower()
        if self.kind not in (".npz", ".csv"):
            raise ValueError(f"path: unsupported extension {self.path.suffix!r}; use .npz or .csv")
        if not columns:
            raise ValueError("columns: a recording needs at least one column")
        self.spec = {
            k: (np.dtype(dt), tuple(tail), str(unit)) for k, (dt, tail, unit) in columns.items()
        }
        for k, (_, tail, _) in self.spec.items():
            if len(tail) > 1:
                raise ValueError(f"columns[{k!r}]: only 1-D or 2-D columns are supported")
        self.meta = dict(meta or {})
        self.meta.setdefault("provenance", _provenance())
        json.dumps(self.meta)  # fail early on non-serialisable metadata
        self.rows = 0
        self.chunks = 0
        self._closed = False
        if self.kind == ".npz":
            self._zip = zipfile.ZipFile(
                self.path, "w", compression=zipfile.ZIP_STORED, allowZip64=True
            )
        else:
            self._csv = open(self.path, "w", encoding="utf-8", newline="\n")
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
            Every column of the specification, each ``(m,)`` or ``(m, k)``.
        """
        if self._closed:
            raise ValueError("write: the writer is closed")
        missing = set(self.spec) - set(block)
        extra = set(block) - set(self.spec)
        if missing or extra:
            raise ValueError(
                f"block: missing columns {sorted(missing)}, unknown columns {sorted(extra)}"
            )
        arrays = {}
        for k, (dt, tail, _) in self.spec.items():
            a = np.asarray(block[k])
            if a.shape[1:] != tail:
                raise ValueError(f"block[{k!r}]: rows shaped {a.shape[1:]}, expected {tail}")
            arrays[k] = a.astype(dt, copy=False)
        lengths = {len(a) for a in arrays.values()}
        if len(lengths) != 1:
            raise ValueError(f"block: columns have unequal lengths {sorted(lengths)}")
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

    def close(self) -> None:
        """Finish the file (writes the closing metadata that marks it complete)."""
        if self._closed:
            return
        self._closed = True
        if self.kind == ".npz":
            meta = {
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
            self._zip.writestr("meta.json", json.dumps(meta, indent=1))
            self._zip.close()
        else:
            self._csv.write(f"# end rows={self.rows}\n")
            self._csv.close()

    def __enter__(self) -> RecordingWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _provenance() -> dict[str, str]:
    from selfsense._core import __version__

    return {
        "software": f"selfsense {__version__}",
        "written": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
    }


def _npz_meta(z: zipfile.ZipFile, path: Path) -> dict[str, Any]:
    try:
        meta = json.loads(z.read("meta.json"))
    except KeyError:
        raise RecordingError(
            f"{path}: truncated recording: no meta.json (was the writer closed?)"
        ) from None
    if meta.get("format") != FORMAT:
        raise RecordingError(f"{path}: not a {FORMAT} file")
    if meta.get("version") != VERSION:
        raise RecordingError(
            f"{path}: unsupported version {meta.get('version')} (this reader knows {VERSION})"
        )
    names = set(z.namelist())
    for k in meta["columns"]:
        have = sum(1 for n in names if n.startswith(f"{k}/"))
        if have != meta["chunks"]:
            raise RecordingError(
                f"{path}: column {k!r} has {have} chunks, meta.json says {meta['chunks']}"
            )
    return meta


def iter_chunks(path: str | Path) -> Iterator[dict[str, np.ndarray]]:
    """Read a recording block by block (the blocks it was written in).

    Parameters
    ----------
    path : str or Path
        A ``.npz`` recording (CSV files are read whole by :func:`load`).

    Yields
    ------
    dict of str to ndarray
        One block of rows per column.
    """
    path = Path(path)
    if path.suffix.lower() != ".npz":
        raise ValueError(f"path: iter_chunks reads .npz recordings, got {path.suffix!r}")
    with zipfile.ZipFile(path) as z:
        meta = _npz_meta(z, path)
        rows = 0
        for i in range(meta["chunks"]):
            block = {}
            for k, spec in meta["columns"].items():
                try:
                    a = np.load(io.BytesIO(z.read(f"{k}/{i:06d}.npy")), allow_pickle=False)
                except (KeyError, zipfile.BadZipFile, ValueError) as e:
                    raise RecordingError(
                        f"{path}: chunk {i} of column {k!r} is unreadable: {e}"
                    ) from None
                if list(a.shape[1:]) != spec["shape"] or a.dtype.str != spec["dtype"]:
                    raise RecordingError(
                        f"{path}: chunk {i} of column {k!r} is {a.dtype.str}{a.shape}, meta.json says {spec}"
                    )
                block[k] = a
            lengths = {len(a) for a in block.values()}
            if len(lengths) != 1:
                raise RecordingError(
                    f"{path}: chunk {i} has columns of unequal lengths {sorted(lengths)}"
                )
            rows += lengths.pop()
            yield block
        if rows != meta["rows"]:
            raise RecordingError(f"{path}: {rows} rows read, meta.json says {meta['rows']}")


def load(path: str | Path) -> Recording:
    """Read a whole recording (``.npz`` or ``.csv``), validating it.

    Parameters
    ----------
    path : str or Path
        The file.

    Returns
    -------
    Recording
        Columns, units and metadata.

    Raises
    ------
    RecordingError
        Truncated, inconsistent or foreign files, with the reason.
    """
    path = Path(path)
    if path.suffix.lower() == ".npz":
        with zipfile.ZipFile(path) as z:
            meta = _npz_meta(z, path)
        blocks = list(iter_chunks(path))
        cols = {}
        for k, spec in meta["columns"].items():
            parts = [b[k] for b in blocks]
            cols[k] = (
                np.concatenate(parts)
                if parts
                else np.zeros([0, *spec["shape"]], dtype=spec["dtype"])
            )
        return Recording(cols, {k: s["unit"] for k, s in meta["columns"].items()}, meta["meta"])
    if path.suffix.lower() == ".csv":
        return _load_csv(path)
    raise ValueError(f"path: unsupported extension {path.suffix!r}; use .npz or .csv")


def _load_csv(path: Path) -> Recording:
    with open(path, encoding="utf-8") as f:
        first = f.readline().strip()
        if first != f"# {FORMAT} {VERSION}":
            raise RecordingError(
                f"{path}: not a {FORMAT} {VERSION} CSV (first line {first[:40]!r})"
            )
        line = f.readline()
        if not line.startswith("# meta: "):
            raise RecordingError(f"{path}: missing '# meta:' line")
        head = json.loads(line[len("# meta: ") :])
        names = f.readline().strip().split(",")
        rows, end = [], None
        for ln in f:
            if ln.startswith("# end rows="):
                end = int(ln.split("=", 1)[1])
                break
            if ln.strip():
                rows.append(ln)
    if end is None:
        raise RecordingError(
            f"{path}: truncated recording: no '# end' line (was the writer closed?)"
        )
    if end != len(rows):
        raise RecordingError(f"{path}: {len(rows)} rows read, the end line says {end}")
    table = np.loadtxt(rows, delimiter=",", ndmin=2) if rows else np.zeros((0, len(names)))
    if table.shape[1] != len(names):
        raise RecordingError(
            f"{path}: rows have {table.shape[1]} fields, the header names {len(names)}"
        )
    cols: dict[str, np.ndarray] = {}
    j = 0
    for k, dt in head["dtypes"].items():
        width = sum(1 for n in names if n == k or n.startswith(f"{k}["))
        block = table[:, j : j + width]
        j += width
        cols[k] = (block[:, 0] if names[j - width] == k else block).astype(dt)
    return Recording(cols, head["units"], head["meta"])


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
