"""Reader of LabVIEW ``.lvm`` recordings, and replay of the measured EMCO C80 output.

The authors' ripple files (``../shared/data/psu-ripple/*.lvm``, not part of the package)
hold the converter output through a resistive divider R1 = 199 MΩ over R2 = 116.8 kΩ and a
voltage follower: ``HV = column 2 · (R1 + R2) / R2``. The divider is not compensated, so
amplitudes above a few kHz are not reliable.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from selfsense.errors import ParameterError
from selfsense.sim.waveforms import Waveform, from_samples

__all__ = ["read_lvm", "read_psu_ripple", "ripple_replay", "DIVIDER_R1", "DIVIDER_R2"]

DIVIDER_R1 = 199e6
DIVIDER_R2 = 116.8e3


def read_lvm(path) -> tuple[np.ndarray, np.ndarray, dict]:
    """Read a LabVIEW measurement file (tab separated, header blocks ending in
    ``***End_of_Header***``).

    Parameters
    ----------
    path : str or Path
        The ``.lvm`` file.

    Returns
    -------
    t : ndarray
        Column 1 (time, s).
    y : ndarray
        Column 2 (volts).
    header : dict
        ``key: value`` pairs of the header blocks (later blocks override earlier ones).
    """
    lines = Path(path).read_text(errors="replace").splitlines()
    header: dict = {}
    last = -1
    for i, line in enumerate(lines):
        if line.startswith("***End_of_Header***"):
            last = i
        elif last < i and "\t" in line and not line[:1].isdigit():
            k, _, v = line.partition("\t")
            header.setdefault(k, v.strip("\t "))
    if last < 0:
        raise ParameterError(
            f"{path}: no ***End_of_Header*** line: not a LabVIEW .lvm file",
            parameter="path",
            value=path,
        )
    rows = []
    for line in lines[last + 1 :]:
        parts = line.split("\t")
        try:
            rows.append((float(parts[0]), float(parts[1])))
        except (ValueError, IndexError):
            continue  # column titles
    if not rows:
        raise ParameterError(f"{path}: no data rows after the header", parameter="path", value=path)
    a = np.asarray(rows)
    return a[:, 0], a[:, 1], header


def read_psu_ripple(
    path, r1: float = DIVIDER_R1, r2: float = DIVIDER_R2
) -> tuple[np.ndarray, np.ndarray]:
    """Time (s) and HV (V) of a supply recording through a resistive divider.

    Parameters
    ----------
    path : str or Path
        ``.lvm`` recording.
    r1, r2 : float
        Divider resistors, Ω: ``HV = column 2 · (r1 + r2) / r2``.

    Returns
    -------
    t, hv : ndarray
        Time, s, and HV, V.
    """
    t, y, _ = read_lvm(path)
    return t, y * (r1 + r2) / r2


def ripple_replay(
    path, *, scale: float = 1.0, remove_mean: bool = True, hv: float | None = None
) -> Waveform:
    """A periodic waveform replaying a measured supply recording.

    Parameters
    ----------
    path : str or Path
        ``.lvm`` recording of the supply output.
    scale : float
        Multiplier of the disturbance.
    remove_mean : bool
        Replay only the fluctuation (add it to an HV waveform of your own).
    hv : float, optional
        If given, rescale the fluctuation proportionally to ``hv / mean`` (ripple scales
        roughly with the output voltage between the measured set-points).

    Returns
    -------
    Waveform
        The band-limited replay of the recording (:func:`~selfsense.sim.waveforms.from_samples`:
        no images of the recording's rate reach the simulator's grid), repeated with the
        recording's length (100 ms for the EMCO files; the wrap is a small step); its
        ``bandwidth`` sets the automatic substep count of :func:`~selfsense.sim.stream`.
    """
    t, y, header = read_lvm(path)
    v = y * (DIVIDER_R1 + DIVIDER_R2) / DIVIDER_R2
    mean = float(np.mean(v))
    x = v - mean if remove_mean else v
    if hv is not None:
        x = x * (hv / mean)
    # the time column is printed rounded (e.g. to 1 µs): the step from the header's
    # Delta_X where it has one, else from the column's ends; every sample must lie within
    # half a step of its place on that grid
    try:
        step = float(header.get("Delta_X", "nan"))
    except ValueError:
        step = math.nan
    if not (math.isfinite(step) and step > 0):
        step = float(t[-1] - t[0]) / (t.size - 1)
    dev = float(np.max(np.abs(t - (t[0] + step * np.arange(t.size))))) if step > 0 else np.inf
    if not dev < 0.5 * step:
        raise ParameterError(
            f"{path}: the recording's samples are not evenly spaced (up to {dev:g} s off a "
            f"grid of {step:g} s): a replay needs a uniform record",
            parameter="path",
            value=path,
        )
    return from_samples(
        scale * x, 1.0 / step, periodic=True, name=f"ripple_replay({Path(path).name})"
    )
