"""Reference trajectories for the closed loop (seed Fig. 7d), in metres and seconds."""

from __future__ import annotations

import numpy as np


def steps(
    t: np.ndarray, levels=(0.004, 0.016, 0.024, 0.016, 0.004), hold: float = 5.0
) -> np.ndarray:
    """Staircase: each level held for ``hold`` s (seed: 4 → 16 → 24 → 16 → 4 mm, 5 s holds).

    Parameters
    ----------
    t : ndarray
        Times, s (from 0).
    levels : sequence of float
        Levels, m.
    hold : float
        Hold per level, s.

    Returns
    -------
    ndarray
        Reference, m.
    """
    idx = np.clip((np.asarray(t) // hold).astype(int), 0, len(levels) - 1)
    return np.asarray(levels, float)[idx]


def ramp(
    t: np.ndarray, start: float = 0.004, end: float = 0.024, rate: float = 0.003, hold: float = 2.0
) -> np.ndarray:
    """Hold ``start`` for ``hold`` s, ramp at ``rate`` m/s to ``end``, hold (seed: 3 mm/s, 4 → 24 mm).

    Parameters
    ----------
    t : ndarray
        Times, s.
    start, end : float
        Levels, m.
    rate : float
        Ramp rate, m/s (positive).
    hold : float
        Hold before and after, s.

    Returns
    -------
    ndarray
        Reference, m.
    """
    t = np.asarray(t, float)
    dur = abs(end - start) / rate
    frac = np.clip((t - hold) / dur, 0.0, 1.0)
    return start + (end - start) * frac


def sine(
    t: np.ndarray,
    offset: float = 0.014,
    amplitude: float = 0.010,
    f: float = 0.2,
    hold: float = 2.0,
    cycles: float = 1.0,
) -> np.ndarray:
    """One cycle of a sine (seed: 0.2 Hz, 14 ± 10 mm), starting from its minimum after a hold.

    Parameters
    ----------
    t : ndarray
        Times, s.
    offset, amplitude : float
        m.
    f : float
        Hz.
    hold : float
        Hold at the minimum before and after, s.
    cycles : float
        Number of cycles.

    Returns
    -------
    ndarray
        Reference, m.
    """
    t = np.asarray(t, float)
    tau = np.clip(t - hold, 0.0, cycles / f)
    return offset - amplitude * np.cos(2 * np.pi * f * tau)
