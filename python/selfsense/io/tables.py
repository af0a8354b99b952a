"""Reading instrument tables (delimited text): time-stamped streams from independent
instruments, each a :class:`~selfsense.io.recording.Recording` built by
:meth:`Recording.series <selfsense.io.recording.Recording.series>` (columns ``t`` in s on
the instrument's own clock, and the values, SI where the quantity has a unit).

* :func:`read_table`: the field's files as they are (CSV or .xlsx; the layout recognised or
  given, instrument out-of-range codes, terminator rows and NaN rows dropped and counted in
  a :class:`TableReport`);
* :func:`read_csv_recording`: any two-or-more column CSV (choose the columns, a unit scale);
* :func:`load_emco_c80`: the seed paper's EMCO C80 recordings (``capacitance_<load>.csv``:
  board DFT output in arbitrary units, time s; ``laser_<load>.csv``: displacement in mm,
  time s), returned as a pair with the displacement in metres;
* :func:`emco_c80_loads`: the loads present in such a folder.
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import asdict, dataclass

import numpy as np

from selfsense._core import SelfsenseError
from selfsense.errors import ParameterError
from selfsense.io.recording import Recording, RecordingError

__all__ = [
    "LAYOUTS",
    "TableReport",
    "emco_c80_loads",
    "load_emco_c80",
    "read_csv_recording",
    "read_table",
]


def read_csv_recording(
    path: str | os.PathLike,
    *,
    value_col: int = 0,
    time_col: int = 1,
    scale: float = 1.0,
    name: str = "signal",
    unit: str = "",
    delimiter: str = ",",
    skip_header: int | None = None,
) -> Recording:
    """Read a recording from a delimited text file.

    Parameters
    ----------
    path : str or path-like
        The file.
    value_col, time_col : int, default 0, 1
        Column indices (0-based) of the values and the times (s).
    scale : float, default 1
        Multiplies the values (a unit conversion, e.g. ``1e-3`` for mm to m).
    name, unit : str
        What the values are, in the unit after scaling.
    delimiter : str, default ","
        Column separator.
    skip_header : int, optional
        Lines to skip; default: as many leading lines as do not parse as numbers.

    Returns
    -------
    Recording
        A time-stamped stream (:meth:`Recording.series`: columns ``t`` and ``name``). Rows
        that do not parse are NaN (a value) or dropped (a time); see ``meta``.
    """
    path = os.fspath(path)
    if skip_header is None:
        skip_header = 0
        with open(path, encoding="utf-8", errors="replace") as fh:
            for line in fh:
                cells = line.strip().split(delimiter)
                try:
                    float(cells[max(value_col, time_col)])
                    break
                except (ValueError, IndexError):
                    skip_header += 1
    data = np.genfromtxt(
        path,
        delimiter=delimiter,
        skip_header=skip_header,
        usecols=(value_col, time_col),
        invalid_raise=False,
        ndmin=2,
    )
    if data.size == 0:
        raise SelfsenseError(f"{path}: no numeric rows")
    return Recording.series(
        data[:, 1],
        data[:, 0] * scale,
        name=name,
        unit=unit,
        source=path,
        meta={"rows": int(data.shape[0]), "skip_header": skip_header},
    )


_EMCO_RE = re.compile(r"^capacitance_(.+)\.csv$")


def emco_c80_loads(directory: str | os.PathLike) -> list[str]:
    """Loads (``"0g"``, ``"137g"``, ``"137add20g"``, ...) with both files in ``directory``.

    Parameters
    ----------
    directory : str or path-like
        Folder in the EMCO C80 layout (``capacitance_<load>.csv``, ``laser_<load>.csv``).

    Returns
    -------
    list of str
        The loads, sorted by total mass (``"137add20g"`` is 157 g).
    """
    names = os.listdir(directory)
    loads = [
        m.group(1) for n in names if (m := _EMCO_RE.match(n)) and f"laser_{m.group(1)}.csv" in names
    ]

    def grams(load: str) -> float:
        nums = [float(v) for v in re.findall(r"\d+(?:\.\d+)?", load)]
        return sum(nums) if nums else float("inf")

    return sorted(loads, key=lambda s: (grams(s), s))


def load_emco_c80(directory: str | os.PathLike, load: str) -> tuple[Recording, Recording]:
    """The pair of recordings of one load in the EMCO C80 layout.

    Parameters
    ----------
    directory : str or path-like
        Folder with ``capacitance_<load>.csv`` and ``laser_<load>.csv``.
    load : str
        E.g. ``"0g"``, ``"137add50g"``.

    Returns
    -------
    capacitance, displacement : Recording
        The board's DFT output (arbitrary units, rises with capacitance; board clock, s) and
        the laser displacement converted from mm to m (laser clock, s). The two clocks are
        independent: align them with :func:`selfsense.align.align`.
    """
    d = os.fspath(directory)
    cap = read_csv_recording(
        os.path.join(d, f"capacitance_{load}.csv"), name="DFT output", unit="a.u."
    )
    las = read_csv_recording(
        os.path.join(d, f"laser_{load}.csv"), scale=1e-3, name="displacement", unit="m"
    )
    cap.meta["load"] = las.meta["load"] = load
    return cap, las


# ---------------------------------------------------------------------------------------
# the field's files as they are: layouts recognised, sentinels, terminators, NaN rows

#: Named layouts: (value column, time column or None, what the layout is).
LAYOUTS: dict[str, tuple[int, int | None, str]] = {
    "value,time": (0, 1, "value, time s (the authors' capacitance_*.csv / laser_*.csv)"),
    "time,value": (1, 0, "time s, value"),
    "time,value,volts": (1, 0, "time s, value, a voltage column (the authors' Trek laser files)"),
    "keyence": (2, None, "Keyence export: header block, one value per row in column 3, no time"),
    "value": (0, None, "one value per row, no time"),
}


@dataclass
class TableReport:
    """How a table was read: the columns chosen and every row left out.

    Attributes
    ----------
    path : str
        The file.
    layout : str
        The layout used (a key of :data:`LAYOUTS`, or ``"columns"`` when given by index).
    recognised : bool
        ``True`` when the layout was recognised automatically, ``False`` when given.
    value_col : int
        0-based column of the values.
    time_col : int or None
        0-based column of the times, ``None`` when the times come from ``rate``.
    rate : float or None
        Sample rate, Hz, that gave the times of a file without a time column.
    rows : int
        Data rows in the file (after the header block).
    header_rows : int
        Leading rows that are not data.
    n_nonnumeric : int
        Data rows whose value or time does not parse (or is NaN/inf): dropped.
    n_sentinel : int
        Values that are an instrument's out-of-range code (``+-999.999`` and the like, or
        one of ``sentinels``): dropped.
    n_terminator : int
        Trailing all-zero rows (``t,0,0``): dropped.
    n_duplicate_time : int
        Rows whose time repeats an earlier one (the first is kept).
    n_reordered : int
        Rows that were out of time order (sorted).
    n_kept : int
        Samples in the recording.
    """

    path: str
    layout: str
    recognised: bool
    value_col: int
    time_col: int | None
    rate: float | None
    rows: int
    header_rows: int
    n_nonnumeric: int = 0
    n_sentinel: int = 0
    n_terminator: int = 0
    n_duplicate_time: int = 0
    n_reordered: int = 0
    n_kept: int = 0

    def describe(self) -> str:
        """One line: the layout (how it was chosen), the columns, and what was dropped."""
        how = "recognised" if self.recognised else "given"
        tcol = (
            f"time col {self.time_col}"
            if self.time_col is not None
            else f"times at {self.rate:g} Hz"
        )
        drops = [
            (self.n_sentinel, "out-of-range codes"),
            (self.n_terminator, "terminator rows"),
            (self.n_nonnumeric, "non-numeric/NaN rows"),
            (self.n_duplicate_time, "duplicate time stamps"),
        ]
        dropped = ", ".join(f"{n} {what}" for n, what in drops if n) or "nothing"
        return (
            f"{os.path.basename(self.path)}: layout {self.layout} ({how}; value col {self.value_col}, "
            f"{tcol}), {self.n_kept} of {self.rows} rows kept; dropped {dropped}"
        )

    def to_dict(self) -> dict:
        """Plain dict."""
        return asdict(self)


def _sniff(lines: list[str]) -> tuple[str | None, bool]:
    """(delimiter, decimal comma) of a text table: the separator that splits the most of the
    last lines into the same number (> 1) of cells; ``None`` for whitespace."""
    tail = [ln for ln in lines[-50:] if ln.strip()]
    best: tuple[int, str | None] = (0, ",")
    for d in ("\t", ";", ",", None):
        counts = [len(ln.split(d)) for ln in tail]
        if counts and min(counts) > 1 and len(set(counts)) == 1:
            score = sum(1 for c in counts if c > 1)
            if score > best[0]:
                best = (score, d)
    d = best[1]
    comma = d in ("\t", ";", None) and any(re.search(r"\d,\d", ln) for ln in tail)
    return d, comma


def _cells(path: str, delimiter: str | None) -> list[list[str]]:
    if path.lower().endswith((".xlsx", ".xlsm")):
        return _xlsx_cells(path)
    with open(path, encoding="utf-8", errors="replace") as fh:
        lines = [line.rstrip("\r\n") for line in fh]
    comma = False
    if delimiter == "auto":
        delimiter, comma = _sniff(lines)
    rows = [ln.split(delimiter) for ln in lines]
    if comma:  # decimal commas (a European locale's export)
        rows = [[c.replace(",", ".") for c in r] for r in rows]
    return rows


def _xlsx_cells(path: str) -> list[list[str]]:
    """The first sheet of an Excel workbook as rows of strings (no dependency)."""
    import zipfile
    from xml.etree import ElementTree as ET

    ns = "{http://schemas.openxmlformats.org/spreadsheetml/2006/main}"
    try:
        z = zipfile.ZipFile(path)
    except zipfile.BadZipFile:
        raise RecordingError(f"{path}: not an Excel workbook (.xlsx)") from None
    with z:
        names = z.namelist()
        shared: list[str] = []
        if "xl/sharedStrings.xml" in names:
            root = ET.fromstring(z.read("xl/sharedStrings.xml"))
            shared = [
                "".join(t.text or "" for t in si.iter(f"{ns}t")) for si in root.iter(f"{ns}si")
            ]
        sheets = sorted(n for n in names if re.match(r"xl/worksheets/sheet\d+\.xml$", n))
        if not sheets:
            raise RecordingError(f"{path}: the workbook has no worksheet")
        root = ET.fromstring(z.read(sheets[0]))
    rows: list[list[str]] = []
    for row in root.iter(f"{ns}row"):
        cells: dict[int, str] = {}
        for c in row.iter(f"{ns}c"):
            ref = c.get("r", "")
            letters = re.match(r"[A-Z]+", ref)
            col = 0
            for ch in letters.group(0) if letters else "A":
                col = col * 26 + ord(ch) - 64
            v = c.find(f"{ns}v")
            text = v.text if v is not None and v.text is not None else ""
            if c.get("t") == "s" and text:
                text = shared[int(text)]
            elif c.get("t") == "inlineStr":
                text = "".join(t.text or "" for t in c.iter(f"{ns}t"))
            cells[col - 1] = text
        rows.append([cells.get(k, "") for k in range(max(cells) + 1)] if cells else [])
    return rows


def _matrix(rows: list[list[str]]) -> np.ndarray:
    width = max((len(r) for r in rows), default=0)
    out = np.full((len(rows), width), np.nan)
    for i, r in enumerate(rows):
        for j, c in enumerate(r):
            c = c.strip()
            if c:
                try:
                    out[i, j] = float(c)
                except ValueError:
                    pass
    return out


def _is_sentinel(v: np.ndarray) -> np.ndarray:
    """Values written as all nines (``999.999``, ``-99999``, ``9999.99``: five or more)."""
    out = np.zeros(v.shape, bool)
    fin = np.isfinite(v)
    for i in np.flatnonzero(fin & (np.abs(v) >= 99.999)):
        s = f"{abs(float(v[i])):.6f}".rstrip("0").rstrip(".").replace(".", "")
        out[i] = len(s) >= 5 and set(s) == {"9"}
    return out


def _monotone(t: np.ndarray) -> bool:
    t = t[np.isfinite(t)]
    if t.size < 3:
        return False
    d = np.diff(t)
    return bool(np.mean(d >= 0) >= 0.999 and np.mean(d > 0) >= 0.5 and t[-1] > t[0])


def _recognise(m: np.ndarray) -> tuple[str, int, int | None]:
    """The layout of a numeric matrix (rows after the header): (name, value col, time col)."""
    frac = np.mean(np.isfinite(m), axis=0) if m.size else np.zeros(0)
    numeric = [j for j in range(m.shape[1]) if frac[j] >= 0.9]
    if len(numeric) == 1:
        j = numeric[0]
        return ("keyence" if j == 2 else "value"), j, None
    if len(numeric) >= 2:
        a, b = numeric[0], numeric[1]
        mono_a, mono_b = _monotone(m[:, a]), _monotone(m[:, b])
        if mono_b and not mono_a:
            return "value,time", a, b
        if mono_a and not mono_b:
            return ("time,value,volts" if len(numeric) >= 3 else "time,value"), b, a
        if mono_a and mono_b:  # both rise: the time is the evenly spaced one
            cv = [
                float(np.std(np.diff(m[:, k]))) / max(abs(float(np.mean(np.diff(m[:, k])))), 1e-300)
                for k in (a, b)
            ]
            if cv[0] < cv[1]:
                return ("time,value,volts" if len(numeric) >= 3 else "time,value"), b, a
            return "value,time", a, b
        raise RecordingError(
            f"no column of the table rises steadily enough to be a time (columns {a} and {b}); "
            "give the columns (value,time) or the rate of a file without times"
        )
    raise RecordingError("no column of numbers found")


def read_table(
    path: str | os.PathLike,
    *,
    columns: tuple[int, int | None] | None = None,
    layout: str = "auto",
    rate: float | None = None,
    scale: float = 1.0,
    name: str = "signal",
    unit: str = "",
    delimiter: str | None = "auto",
    sentinels: tuple[float, ...] = (),
) -> tuple[Recording, TableReport]:
    """Read one instrument's stream from a file as it is (CSV, or the first sheet of .xlsx).

    Parameters
    ----------
    path : str or path-like
        The file: delimited text or an Excel workbook (``.xlsx``).
    columns : (int, int or None), optional
        ``(value column, time column)``, 0-based; ``None`` as the time column for a file
        without times (then ``rate`` is needed). Overrides ``layout``.
    layout : str, default "auto"
        A key of :data:`LAYOUTS`, or ``"auto"``: recognised from the data (the time is
        the column that rises steadily; one numeric column alone is a file without times).
    rate : float, optional
        Sample rate, Hz, of a file without a time column (times ``k / rate``).
    scale : float, default 1
        Multiplies the values (a unit conversion, e.g. ``1e-3`` for mm to m).
    name, unit : str
        What the values are, in the unit after scaling.
    delimiter : str or None, default "auto"
        Column separator of a text file; ``"auto"`` picks among comma, semicolon, tab and
        whitespace (``None``) the one that splits the last rows evenly, and reads decimal
        commas when the separator is not a comma.
    sentinels : tuple of float
        Further out-of-range codes of the instrument, dropped like ``+-999.999``.

    Returns
    -------
    recording : Recording
        The stream (:meth:`Recording.series`); ``meta["read"]`` holds the report.
    report : TableReport
        The layout and columns used and every row left out (print :meth:`TableReport.describe`).

    Raises
    ------
    RecordingError
        (a ValueError) naming the file: no numeric column, no time column where one is
        needed, a column index beyond the table, too few samples.
    """
    path = os.fspath(path)
    try:
        m = _matrix(_cells(path, delimiter))
    except RecordingError as e:
        raise RecordingError(f"{path}: {e}") from None
    if m.size == 0:
        raise RecordingError(f"{path}: empty file")
    # header block: leading rows with no number in the columns that carry data
    frac = np.mean(np.isfinite(m), axis=0)
    data_cols = [j for j in range(m.shape[1]) if frac[j] >= 0.5] or [int(np.argmax(frac))]
    rowok = np.all(np.isfinite(m[:, data_cols]), axis=1)
    if not rowok.any():
        raise RecordingError(f"{path}: no numeric rows")
    head = int(np.argmax(rowok))
    body = m[head:]
    recognised = False
    if columns is not None:
        vcol, tcol = int(columns[0]), None if columns[1] is None else int(columns[1])
        layout = "columns"
    elif layout == "auto":
        try:
            layout, vcol, tcol = _recognise(body)
        except RecordingError as e:
            raise RecordingError(f"{path}: {e}") from None
        recognised = True
    elif layout in LAYOUTS:
        vcol, tcol = LAYOUTS[layout][0], LAYOUTS[layout][1]
    else:
        raise RecordingError(
            f"layout = {layout!r} is not one of 'auto', {', '.join(map(repr, LAYOUTS))}",
            parameter="layout",
            value=layout,
        )
    for what, c in (("value", vcol), ("time", tcol)):
        if c is not None and not 0 <= c < body.shape[1]:
            raise RecordingError(
                f"{path}: the {what} column {c} is beyond the table's {body.shape[1]} columns",
                parameter="columns",
                value=c,
            )
    if tcol is None and rate is None:
        raise RecordingError(
            f"{path}: layout {layout} has no time column: give the sample rate (rate, Hz)",
            parameter="rate",
        )
    if rate is not None and not (rate > 0 and math.isfinite(rate)):
        raise RecordingError(
            f"rate = {rate} must be finite and > 0 (Hz)", parameter="rate", value=rate
        )
    v = body[:, vcol].copy()
    t = body[:, tcol].copy() if tcol is not None else np.arange(body.shape[0]) / float(rate or 1.0)
    n_rows = int(body.shape[0])
    # a trailing terminator: rows whose every cell but the time is exactly zero
    others = [
        j for j in range(body.shape[1]) if j != tcol and np.mean(np.isfinite(body[:, j])) >= 0.5
    ]
    n_term = 0
    end = n_rows
    while end > 1 and n_term < 3:
        row = body[end - 1, others]
        prev = body[end - 2, vcol]
        if np.all(row == 0.0) and prev != 0.0:
            end -= 1
            n_term += 1
        else:
            break
    v, t = v[:end], t[:end]
    sent = _is_sentinel(v) | np.isin(v, np.asarray(sentinels, float))
    n_sent = int(sent.sum())
    bad = ~(np.isfinite(v) & np.isfinite(t)) & ~sent
    keep = ~(sent | bad)
    if keep.sum() < 2:
        raise RecordingError(f"{path}: fewer than 2 usable rows in value column {vcol}")
    try:
        rec = Recording.series(t[keep], v[keep] * scale, name=name, unit=unit, source=path)
    except ParameterError as e:
        raise RecordingError(f"{path}: {e}") from None
    rep = TableReport(
        path=path,
        layout=layout,
        recognised=recognised,
        value_col=vcol,
        time_col=tcol,
        rate=None if tcol is not None else float(rate or 0.0),
        rows=n_rows,
        header_rows=head,
        n_nonnumeric=int(bad.sum()),
        n_sentinel=n_sent,
        n_terminator=n_term,
        n_duplicate_time=int(rec.meta["dropped_duplicate_time"]),
        n_reordered=int(rec.meta["reordered"]),
        n_kept=len(rec),
    )
    rec.meta["read"] = rep.to_dict()
    return rec, rep
