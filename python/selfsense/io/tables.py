"""Reading instrument tables (delimited text): time-stamped streams from independent
instruments, each a :class:`~selfsense.io.recording.Recording` built by
:meth:`Recording.series <selfsense.io.recording.Recording.series>` (columns ``t`` in s on
the instrument's own clock, and the values, SI where the quantity has a unit).

* :func:`read_csv_recording`: any two-or-more column CSV (choose the columns, a unit scale);
* :func:`load_emco_c80`: the seed paper's EMCO C80 recordings (``capacitance_<load>.csv``:
  board DFT output in arbitrary units, time s; ``laser_<load>.csv``: displacement in mm,
  time s), returned as a pair with the displacement in metres;
* :func:`emco_c80_loads`: the loads present in such a folder.
"""

from __future__ import annotations

import os
import re

import numpy as np

from selfsense._core import SelfsenseError
from selfsense.io.recording import Recording

__all__ = ["emco_c80_loads", "load_emco_c80", "read_csv_recording"]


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
