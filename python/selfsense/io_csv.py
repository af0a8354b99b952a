"""Reading recordings from CSV files: time-stamped streams from independent instruments.

A :class:`Recording` is one instrument's stream: sample times (s, its own clock) and
values (SI where the quantity has a unit). Loaders:

* :func:`read_csv_recording`: any two-or-more column CSV (choose the columns, a unit scale);
* :func:`load_emco_c80`: the seed paper's EMCO C80 recordings (``capacitance_<load>.csv``:
  board DFT output in arbitrary units, time s; ``laser_<load>.csv``: displacement in mm,
  time s), returned as a pair with the displacement in metres;
* :func:`emco_c80_loads`: the loads present in such a folder.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass, field

import numpy as np

from selfsense._core import SelfsenseError

__all__ = ["Recording", "emco_c80_loads", "load_emco_c80", "read_csv_recording"]


@dataclass
class Recording:
    """One instrument's time-stamped stream.

    Parameters
    ----------
    t : array_like
        Sample times, s, on the instrument's own clock (need not be evenly spaced).
    x : array_like
        Values, same length.
    name : str, default "signal"
        What the values are (e.g. ``"displacement"``).
    unit : str, default ""
        Their unit (``"m"``, ``"F"``, ``"a.u."``).
    source : str, default ""
        Where they came from (a path).
    meta : dict, optional
        Anything else (counts of dropped rows, ...).

    Notes
    -----
    On construction rows with a non-finite time are dropped, the rows are sorted by time
    (stable) and repeated time stamps are reduced to their first sample; the counts are in
    ``meta``. Non-finite values are kept (they are data gaps, handled downstream).
    """

    t: np.ndarray
    x: np.ndarray
    name: str = "signal"
    unit: str = ""
    source: str = ""
    meta: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        t = np.asarray(self.t, dtype=float).ravel()
        x = np.asarray(self.x, dtype=float).ravel()
        if t.shape != x.shape:
            raise SelfsenseError(
                f"{self.name}: t and x must have the same length, got {t.size} and {x.size}"
            )
        ok = np.isfinite(t)
        n_bad_t = int(t.size - ok.sum())
        t, x = t[ok], x[ok]
        order = np.argsort(t, kind="stable")
        n_unsorted = int(np.count_nonzero(np.diff(order) != 1)) if order.size > 1 else 0
        t, x = t[order], x[order]
        keep = np.concatenate([[True], np.diff(t) > 0]) if t.size else np.zeros(0, bool)
        n_dup = int(t.size - keep.sum())
        self.t, self.x = t[keep], x[keep]
        self.meta = {
            **self.meta,
            "dropped_nonfinite_time": n_bad_t,
            "reordered": n_unsorted,
            "dropped_duplicate_time": n_dup,
        }
        if self.t.size < 2:
            raise SelfsenseError(
                f"{self.name}: a recording needs at least 2 samples with distinct finite times"
            )

    @property
    def duration(self) -> float:
        """Last minus first sample time, s."""
        return float(self.t[-1] - self.t[0])

    @property
    def median_rate(self) -> float:
        """Median sample rate, Hz (1 / median interval)."""
        return 1.0 / float(np.median(np.diff(self.t)))

    def __len__(self) -> int:
        return int(self.t.size)

    def __repr__(self) -> str:
        return (
            f"Recording({self.name!r} [{self.unit}], n={self.t.size}, t={self.t[0]:.4g}..{self.t[-1]:.4g} s, "
            f"~{self.median_rate:.4g} Hz)"
        )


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
        Rows that do not parse are NaN (a value) or dropped (a time); see ``meta``.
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
    return Recording(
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

    Sorted by total mass (``"137add20g"`` is 157 g).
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
