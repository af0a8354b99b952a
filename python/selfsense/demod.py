"""Phase detection: one-shot helpers around :class:`selfsense.PhaseDetector`."""

from __future__ import annotations

from typing import Any, Literal

import numpy as np

from selfsense._core import PhaseDetector

__all__ = ["PhaseDetector", "board_phasors", "demodulate", "window_times"]


def demodulate(
    x: Any,
    f: float,
    fs: float,
    window_length: int,
    hop: int | None = None,
    *,
    algorithm: Literal["iq", "goertzel", "iq_f32", "iq_q15"] = "iq",
    window: Any = None,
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
    algorithm : {"iq", "goertzel", "iq_f32", "iq_q15"}
        Demodulation algorithm (the same result up to rounding; ``"iq_f32"`` and
        ``"iq_q15"`` up to their precision, see :class:`PhaseDetector`).
    window : str, tuple or array_like, optional
        Window function, see :class:`PhaseDetector` (default
        :data:`selfsense.board.DEFAULT_WINDOW`, Hann; it says why).

    Returns
    -------
    ndarray of complex128, shape (m, C)
        Phasors of the ``m = (n - N) // H + 1`` complete windows (input units, radians).
    """
    from selfsense.board import DEFAULT_WINDOW

    channels = _channel_count(x)
    window = DEFAULT_WINDOW if window is None else window
    det = PhaseDetector(f, fs, window_length, hop, channels, algorithm, window)
    return det.process(x)


def board_phasors(
    codes: Any,
    board: Any,
    window_length: int | None = None,
    hop: int | None = None,
    *,
    window: Any = None,
    start: int = 0,
) -> tuple[np.ndarray, np.ndarray]:
    """The detector and de-embedding path of a board: its two ADC channels demodulated at
    its tone and each channel's chain removed.

    Parameters
    ----------
    codes : ndarray, shape (n, 2)
        ADC codes in the board's raw column order (:attr:`selfsense.Board.order`).
    board : Board, str or path
        The set-up (a :class:`selfsense.Board`, a preset name or a board file).
    window_length : int, optional
        Window, samples (default: ten cycles of the board's tone).
    hop : int, optional
        Samples between windows (default: the window).
    window : str, tuple or array_like, optional
        Window function (default :data:`selfsense.board.DEFAULT_WINDOW`, Hann: it rejects
        the HV-coupled low-frequency current far better than ``"rect"``).
    start : int
        Absolute index of ``codes[0]`` (the phase reference is absolute sample 0).

    Returns
    -------
    vnet, vm : ndarray of complex128
        Phasors at the network (chain inputs), V, one per window, referenced to sample 0;
        pass them with ``board.circuit``, ``board.supply`` and ``board.f`` to
        :func:`selfsense.solve_capacitance` (or give it ``board=``).

    Examples
    --------
    >>> from selfsense import Board, sim, solve_capacitance
    >>> from selfsense.demod import board_phasors
    >>> b = Board.seed()
    >>> codes = sim.simulate(sim.SimulationConfig(board=b), 0.05, ca=470e-12).codes
    >>> vnet, vm = board_phasors(codes, b, window="rect")
    >>> ca = solve_capacitance(vnet, vm, board=b)
    >>> bool(abs(ca[1:] / 470e-12 - 1).max() < 1e-3)
    True
    """
    from selfsense.board import DEFAULT_WINDOW, default_window, resolve

    b = resolve(board)
    n = window_length if window_length is not None else default_window(b.fs, b.f)
    cols = list(b.columns)
    x = np.asarray(codes)
    if x.ndim == 2 and x.shape[1] == 2 and cols != [0, 1]:
        x = x[:, cols]
    det = PhaseDetector(b.f, b.fs, n, hop, 2, "iq", DEFAULT_WINDOW if window is None else window)
    z = det.process(np.ascontiguousarray(x))
    if start:
        z = z * np.exp(2j * np.pi * b.f * start / b.fs)
    return b.vnet.deembed(z[:, 0], b.f), b.vm.deembed(z[:, 1], b.f)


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
