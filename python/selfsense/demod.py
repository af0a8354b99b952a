"""Phase detection: one-shot helpers around :class:`selfsense.PhaseDetector`."""

from __future__ import annotations

from typing import Any, Literal

import numpy as np

from selfsense._core import PhaseDetector

__all__ = ["PhaseDetector", "demodulate", "window_times"]


def demodulate(
    x: Any,
    f: float,
    fs: float,
    window_length: int,
    hop: int | None = None,
    *,
    algorithm: Literal["iq", "goertzel"] = "iq",
    window: Any = "rect",
) -> np.ndarray:
    """Demodulate a whole recording at one frequency.

    Parameters
    ----------
    x : ndarray or sequence of ndarray
        Samples shaped ``(n, C)`` or ``(n,)``, or ``C`` equal-length 1-D arrays; int16,
        uint16, int32, uint32, float32 or float64.
    f : float
        Sensing frequency, Hz, ``0 < f < fs/2``.
    fs : float
        Sample rate, Hz.
    window_length : int
        Window length ``N``, samples (``>= 2``).
    hop : int, optional
        Hop ``H`` between windows, samples, ``1 <= H <= N``; default ``N``.
    algorithm : {"iq", "goertzel"}
        Demodulation algorithm (same result up to rounding).
    window : str, tuple or array_like
        Window function, see :class:`PhaseDetector`.

    Returns
    -------
    ndarray of complex128, shape (m, C)
        Phasors of the ``m = (n - N) // H + 1`` complete windows (input units, radians).
    """
    channels = _channel_count(x)
    det = PhaseDetector(f, fs, window_length, hop, channels, algorithm, window)
    return det.process(x)


def window_times(
    m: int, fs: float, window_length: int, hop: int | None = None, start: int = 0
) -> np.ndarray:
    """Centre time of each window, s, for ``m`` windows starting at window ``start``.

    Parameters
    ----------
    m : int
        Number of windows.
    fs : float
        Sample rate, Hz.
    window_length : int
        Window length ``N``, samples.
    hop : int, optional
        Hop ``H``, samples; default ``N``.
    start : int
        Index of the first window.

    Returns
    -------
    ndarray of float64, shape (m,)
        ``((start + k) * H + (N - 1) / 2) / fs``: the time of the window's centre sample.
    """
    h = window_length if hop is None else hop
    k = np.arange(start, start + m, dtype=np.float64)
    return (k * h + (window_length - 1) / 2.0) / fs


def _channel_count(x: Any) -> int:
    if isinstance(x, (list, tuple)) and x and all(np.ndim(c) == 1 for c in x):
        if len(x) > 0 and not np.isscalar(x[0]):
            return len(x)
    a = np.asarray(x)
    return 1 if a.ndim == 1 else int(a.shape[1]) if a.ndim == 2 else 1
