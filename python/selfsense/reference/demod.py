"""Pure-Python reference of the streaming phase detector (:class:`selfsense.PhaseDetector`).

Everything here is plain loops over :mod:`math` and :mod:`cmath`: slow, but short enough
to read against the definition. The tests check the Rust core against it.

Definition
----------
Window ``k`` covers the absolute samples ``[k*H, k*H + N)`` of the stream (sample 0 is the
first sample ever fed) and its phasor is::

    X_k = (2 / sum(w)) * sum_{n=0}^{N-1} w[n] * x[k*H + n] * exp(-2j*pi * frac(r * (k*H + n)))

with ``r = f / fs`` (cycles per sample, the ``float`` the caller's ``f / fs`` gives) and
``frac(r*s)`` the fractional part of the *exact* product of that float and the integer
sample index ``s``. The reference computes it exactly with :class:`fractions.Fraction`
arithmetic, so the reference oscillator has no drift at all, whatever ``s`` is; the
only rounding is that of the final ``cos``/``sin``.

With this convention a tone ``A*cos(2*pi*f*m/fs + phi)`` gives ``A*exp(1j*phi)`` (exactly for
an integer number of cycles per window and a rectangular window; otherwise up to the
leakage of the tone's negative-frequency image). Amplitudes are in input units (ADC codes
or volts), phases in radians.

The detector then removes the window's constant part (the ADC's level shift), which
leaks into the bin through any window without a null at the DC spacing (Kaiser): it
estimates the constant jointly with the tone from the bin and the window's weighted sum
and subtracts its contribution (:func:`remove_dc`), so that ``X_k`` of ``x + d`` equals
``X_k`` of ``x`` for any constant ``d`` and a pure tone is left exactly as it was.
"""

from __future__ import annotations

import cmath
import math
from collections.abc import Sequence
from fractions import Fraction
from typing import Any, Union

from selfsense.errors import ParameterError, ParameterTypeError, ShapeError, UnknownNameError

__all__ = [
    "WINDOW_NAMES",
    "ReferencePhaseDetector",
    "bessel_i0",
    "dft_bin",
    "frac_cycles",
    "goertzel_bin",
    "reference_phasor",
    "remove_dc",
    "window_weights",
]

WindowSpec = Union[str, "tuple[str, float]", Sequence[float]]

# Coefficients of the cosine-sum windows, w[i] = sum_k (-1)^k a_k cos(2 pi k i / N)
# (periodic form), exactly as scipy.signal.windows spells them.
_COSINE_SUMS: dict[str, tuple[float, ...]] = {
    "hann": (0.5, 0.5),
    "hamming": (0.54, 0.46),
    "blackman": (0.42, 0.50, 0.08),
    "blackmanharris": (0.35875, 0.48829, 0.14128, 0.01168),
    "flattop": (0.21557895, 0.41663158, 0.277263158, 0.083578947, 0.006947368),
}

_ALIASES = {
    "rect": "rect",
    "rectangular": "rect",
    "boxcar": "rect",
    "hann": "hann",
    "hanning": "hann",
    "hamming": "hamming",
    "blackman": "blackman",
    "blackmanharris": "blackmanharris",
    "blackman-harris": "blackmanharris",
    "flattop": "flattop",
    "flat-top": "flattop",
    "kaiser": "kaiser",
}

#: Window names the detector accepts (``"kaiser"`` needs ``("kaiser", beta)``).
WINDOW_NAMES = ("rect", "hann", "hamming", "blackman", "blackmanharris", "flattop", "kaiser")


# --------------------------------------------------------------------------------------
# Reference phase
# --------------------------------------------------------------------------------------
def frac_cycles(r: float | Fraction, s: int) -> float:
    """Fractional part of ``r * s``, computed exactly, rounded once to a float.

    Parameters
    ----------
    r : float or Fraction
        Normalised frequency ``f / fs``, cycles per sample. A float is taken at its exact
        binary value.
    s : int
        Absolute sample index, ``>= 0`` (any size: Python integers do not overflow).

    Returns
    -------
    float
        ``frac(r * s)`` in ``[0, 1)``, cycles.
    """
    t = Fraction(r) * s
    return float(t - math.floor(t)) % 1.0  # the final `% 1.0` maps a rounding to 1.0 onto 0.0


class _ExactPhase:
    """``frac(r * s)`` for one fixed ``r``: the same exact arithmetic as :func:`frac_cycles`,
    with the :class:`~fractions.Fraction` ``r = p / q`` unpacked once (``q`` is a power of
    two for a float ``r``), so that ``frac(r*s) = ((p*s) mod q) / q`` in integers."""

    __slots__ = ("p", "q")

    def __init__(self, r: float | Fraction) -> None:
        fr = Fraction(r)
        self.p, self.q = fr.numerator, fr.denominator

    def cycles(self, s: int) -> float:
        return ((self.p * s) % self.q) / self.q % 1.0  # int / int is correctly rounded

    def phasor(self, s: int) -> complex:
        """``exp(-2j*pi*frac(r*s))``: the reference oscillator at absolute sample ``s``."""
        return cmath.exp(-2j * math.pi * self.cycles(s))


def reference_phasor(r: float | Fraction, s: int) -> complex:
    """The reference oscillator ``exp(-2j*pi*frac(r*s))`` at absolute sample ``s``.

    Parameters
    ----------
    r : float or Fraction
        Normalised frequency ``f / fs``, cycles per sample.
    s : int
        Absolute sample index.

    Returns
    -------
    complex
        Unit phasor (dimensionless).
    """
    return cmath.exp(-2j * math.pi * frac_cycles(r, s))


# --------------------------------------------------------------------------------------
# Windows
# --------------------------------------------------------------------------------------
def bessel_i0(x: float) -> float:
    """Modified Bessel function of the first kind, order 0, by its power series.

    ``I0(x) = sum_k ((x/2)^(2k)) / (k!)^2``; all terms are positive, so the series sums to
    full double precision for every ``|x| <= 100``.

    Parameters
    ----------
    x : float
        Argument (dimensionless).

    Returns
    -------
    float
        ``I0(x)``.
    """
    q = x * x / 4.0
    term = 1.0
    total = 1.0
    k = 1
    while term > 1e-18 * total and k < 1000:
        term *= q / (k * k)
        total += term
        k += 1
    return total


def window_weights(window: WindowSpec, n: int) -> list[float]:
    """Weights of a periodic window of length ``n``, as ``scipy.signal.get_window(window, n)``.

    The periodic ("DFT-even") form is the symmetric window of length ``n + 1`` with its last
    point dropped.

    Parameters
    ----------
    window : str, tuple or sequence of float
        ``"rect"`` (``"rectangular"``, ``"boxcar"``), ``"hann"``, ``"hamming"``,
        ``"blackman"``, ``"blackmanharris"``, ``"flattop"``, ``("kaiser", beta)`` with
        ``0 <= beta <= 100``, or ``n`` explicit non-negative weights.
    n : int
        Window length, samples, ``>= 1``.

    Returns
    -------
    list of float
        The ``n`` weights (dimensionless).

    Raises
    ------
    ValueError
        Unknown name, bad ``beta``, wrong number of weights, or negative/non-finite weights.
    """
    if isinstance(window, str):
        name, beta = window, None
    elif isinstance(window, tuple) and len(window) == 2 and isinstance(window[0], str):
        name, beta = window[0], float(window[1])
    else:
        w = [float(v) for v in window]
        if len(w) != n:
            raise ShapeError(
                f"window has the wrong number of weights: expected {n}, got {len(w)}",
                parameter="window",
            )
        for i, v in enumerate(w):
            if not math.isfinite(v):
                raise ParameterError(
                    f"window must be finite: element {i} is NaN or infinite",
                    parameter="window",
                    value=v,
                    index=i,
                )
            if v < 0.0:
                raise ParameterError(
                    f"window = {v} is out of range: requires weights >= 0",
                    parameter="window",
                    value=v,
                    index=i,
                )
        return w
    key = _ALIASES.get(name.lower())
    if key is None:
        raise UnknownNameError(
            f"window must be one of {WINDOW_NAMES}, got {name!r}", parameter="window", value=name
        )
    if key == "kaiser":
        if beta is None:
            raise ParameterError(
                "window 'kaiser' needs its beta: pass window=('kaiser', beta)",
                parameter="window",
                value=window,
            )
        if not (math.isfinite(beta) and 0.0 <= beta <= 100.0):
            raise ParameterError(
                f"beta = {beta} is out of range: requires 0 <= beta <= 100",
                parameter="beta",
                value=beta,
            )
        alpha = n / 2.0  # symmetric Kaiser of length n + 1
        i0b = bessel_i0(beta)
        out = []
        for i in range(n):
            t = (i - alpha) / alpha
            out.append(bessel_i0(beta * math.sqrt(max(1.0 - t * t, 0.0))) / i0b)
        return out
    if beta is not None:
        raise ParameterError(
            f"window {name!r} takes no parameter", parameter="window", value=window
        )
    if key == "rect":
        return [1.0] * n
    coefs = _COSINE_SUMS[key]
    out = []
    for i in range(n):
        acc = 0.0
        for k, a in enumerate(coefs):
            acc += (-a if k % 2 else a) * math.cos(2.0 * math.pi * k * i / n)
        out.append(acc)
    return out


# --------------------------------------------------------------------------------------
# One window
# --------------------------------------------------------------------------------------
def dft_bin(
    x: Sequence[float],
    f: float,
    fs: float,
    start: int = 0,
    weights: Sequence[float] | None = None,
) -> complex:
    """The detector's phasor of one window, straight from the definition.

    ``X = (2 / sum(w)) * sum_n w[n] * x[n] * exp(-2j*pi*frac(r*(start + n)))``, ``r = f/fs``,
    with the exact reference phase and error-free (:func:`math.fsum`) sums.

    Parameters
    ----------
    x : sequence of float
        The ``N`` samples of the window, input units.
    f : float
        Sensing frequency, Hz.
    fs : float
        Sample rate, Hz.
    start : int, default 0
        Absolute index of ``x[0]`` in the stream (``k * hop`` for window ``k``).
    weights : sequence of float, optional
        Window weights (``N`` values); rectangular when omitted.

    Returns
    -------
    complex
        Phasor: amplitude in input units, phase in radians.
    """
    ph = _ExactPhase(f / fs)
    w = [1.0] * len(x) if weights is None else list(weights)
    re, im = [], []
    for n, (wn, xn) in enumerate(zip(w, x, strict=False)):
        z = wn * float(xn) * ph.phasor(start + n)
        re.append(z.real)
        im.append(z.imag)
    scale = 2.0 / math.fsum(w)
    return complex(scale * math.fsum(re), scale * math.fsum(im))


def goertzel_bin(
    x: Sequence[float],
    f: float,
    fs: float,
    start: int = 0,
    weights: Sequence[float] | None = None,
) -> complex:
    """The same phasor as :func:`dft_bin`, by Goertzel's recursion with the phase finish.

    The recursion ``s[n] = w[n]*x[n] + 2*cos(w0)*s[n-1] - s[n-2]`` (``w0 = 2*pi*f/fs``,
    ``s[-1] = s[-2] = 0``) gives after ``N`` samples
    ``sum_n w[n]*x[n]*exp(-1j*w0*n) = exp(-1j*w0*(N-1)) * (s[N-1] - exp(-1j*w0)*s[N-2])``.
    Omitting the factor ``exp(-1j*w0*(N-1))`` (the "naive" Goertzel output) gives the right
    magnitude but a wrong phase. The result is then referred to sample 0 of the stream by
    ``exp(-2j*pi*frac(r*start))`` and scaled by ``2 / sum(w)``.

    Parameters
    ----------
    x : sequence of float
        The ``N`` samples of the window, input units.
    f : float
        Sensing frequency, Hz.
    fs : float
        Sample rate, Hz.
    start : int, default 0
        Absolute index of ``x[0]`` in the stream.
    weights : sequence of float, optional
        Window weights; rectangular when omitted.

    Returns
    -------
    complex
        Phasor: amplitude in input units, phase in radians.
    """
    r = f / fs
    ph = _ExactPhase(r)
    n_len = len(x)
    w = [1.0] * n_len if weights is None else list(weights)
    coef = 2.0 * math.cos(2.0 * math.pi * r)
    s1 = s2 = 0.0
    for wn, xn in zip(w, x, strict=False):
        s1, s2 = wn * float(xn) + coef * s1 - s2, s1
    # exp(-j w0 (N-1)) and exp(-j w0) from the exact phase of the integer offsets.
    fin_a = ph.phasor(n_len - 1)
    fin_b = ph.phasor(1)
    y = fin_a * (s1 - fin_b * s2)
    return (2.0 / math.fsum(w)) * ph.phasor(start) * y


def remove_dc(
    z: complex,
    x: Sequence[float],
    f: float,
    fs: float,
    start: int = 0,
    weights: Sequence[float] | None = None,
) -> complex:
    """A window's phasor ``z`` (:func:`dft_bin` or :func:`goertzel_bin`) without the
    window's constant part, as the detector reports it.

    A constant ``d`` in the samples (the ADC's level shift) adds ``d * W`` to the bin
    ``P = sum_n w[n] x[n] e_n`` (``e_n = exp(-2j*pi*frac(r*(start + n)))``), ``W = sum_n
    w[n] e_n`` being the window's own transform at the bin: zero only for windows with a
    null at the DC spacing (rect or Hann over whole cycles), never for a Kaiser window.
    With the weighted sum ``S = sum_n w[n] x[n]`` the window holds ``d`` and the tone's
    phasor ``a`` as ``P = d W + a sum(w)/2`` and ``S = d sum(w) + Re(a conj(W))`` (the
    tone's image aside, as in ``P`` itself), so::

        d = (S - k Re(P conj(W))) / (sum(w) - k |W|^2),   k = 2 / sum(w)

    and the phasor without the constant is ``k (P - d W)``: any constant cancels and a
    pure tone is untouched, whatever the window. Below about half a cycle per window
    (the denominator under ``sum(w) / 4``) the two cannot be told apart and ``z`` is
    returned as it is.

    Parameters
    ----------
    z : complex
        The window's phasor, input units.
    x : sequence of float
        The ``N`` samples of the window.
    f : float
        Sensing frequency, Hz.
    fs : float
        Sample rate, Hz.
    start : int, default 0
        Absolute index of ``x[0]`` in the stream.
    weights : sequence of float, optional
        Window weights; rectangular when omitted.

    Returns
    -------
    complex
        The phasor without the window's constant part, input units.
    """
    w = [1.0] * len(x) if weights is None else list(weights)
    total = math.fsum(w)
    k = 2.0 / total
    p = z / k
    big_w = dft_bin([1.0] * len(w), f, fs, start, w) / k
    s = math.fsum(wn * float(xn) for wn, xn in zip(w, x, strict=False))
    den = total - k * abs(big_w) ** 2
    if den < 0.25 * total:
        return z
    d = (s - k * (p * big_w.conjugate()).real) / den
    return k * (p - d * big_w)


# --------------------------------------------------------------------------------------
# Streaming detector
# --------------------------------------------------------------------------------------
def _check_int(value: Any, name: str) -> int:
    if isinstance(value, bool) or not hasattr(value, "__index__"):
        raise ParameterTypeError(
            f"{name} must be an integer, got {type(value).__name__}", parameter=name, value=value
        )
    return int(value.__index__())


class ReferencePhaseDetector:
    """Streaming single-bin DFT phase detector, the readable reference.

    Same interface and semantics as :class:`selfsense.PhaseDetector`: window ``k`` covers
    absolute samples ``[k*hop, k*hop + window_length)`` and is emitted by the call that
    feeds its last sample; state is carried across calls, so any chunking of a stream gives
    the same outputs.

    Parameters
    ----------
    f : float
        Sensing frequency, Hz, ``0 < f < fs/2``.
    fs : float
        Sample rate, Hz, finite and ``> 0``.
    window_length : int
        Window length ``N``, samples, ``N >= 2``.
    hop : int, optional
        Samples between window starts ``H``, ``1 <= H <= N``; default ``N``.
    channels : int, default 2
        Number of channels ``C`` demodulated in lockstep.
    algorithm : {"iq", "goertzel"}, default "iq"
        ``"iq"``: the definition summed directly (:func:`dft_bin`); ``"goertzel"``: the
        recursion with the phase finish (:func:`goertzel_bin`).
    window : str, tuple or sequence of float, default "rect"
        See :func:`window_weights`.

    Raises
    ------
    ValueError
        A parameter out of range; the message names it.
    TypeError
        A parameter of the wrong type.
    """

    def __init__(
        self,
        f: float,
        fs: float,
        window_length: int,
        hop: int | None = None,
        channels: int | None = 2,
        algorithm: str = "iq",
        window: WindowSpec | None = "rect",
    ) -> None:
        n = _check_int(window_length, "window_length")
        h = n if hop is None else _check_int(hop, "hop")
        c = 2 if channels is None else _check_int(channels, "channels")
        f = float(f)
        fs = float(fs)
        if not (math.isfinite(fs) and fs > 0.0):
            raise ParameterError(
                f"fs = {fs} is out of range: requires 0 < fs < inf", parameter="fs", value=fs
            )
        if not (math.isfinite(f) and 0.0 < f < fs / 2.0):
            raise ParameterError(
                f"f = {f} is out of range: requires 0 < f < fs/2 = {fs / 2.0}",
                parameter="f",
                value=f,
            )
        if n < 2:
            raise ParameterError(
                f"window_length = {n} is out of range: requires window_length >= 2",
                parameter="window_length",
                value=n,
            )
        if not 1 <= h <= n:
            raise ParameterError(
                f"hop = {h} is out of range: requires 1 <= hop <= window_length = {n}",
                parameter="hop",
                value=h,
            )
        if c < 1:
            raise ParameterError(
                f"channels = {c} is out of range: requires channels >= 1",
                parameter="channels",
                value=c,
            )
        alg = algorithm.lower()
        if alg in ("table", "table_iq"):
            alg = "iq"
        if alg not in ("iq", "goertzel"):
            raise UnknownNameError(
                f"algorithm must be 'iq' or 'goertzel', got {algorithm!r}",
                parameter="algorithm",
                value=algorithm,
            )
        self._weights = window_weights("rect" if window is None else window, n)
        if not math.fsum(self._weights) > 0.0:
            raise ParameterError(
                "window = 0 is out of range: requires sum of weights > 0",
                parameter="window",
                value=window,
            )
        self._f, self._fs, self._n, self._h, self._c, self._alg = f, fs, n, h, c, alg
        self._phase = _ExactPhase(f / fs)
        self.reset()

    # -- properties ---------------------------------------------------------------------
    @property
    def f(self) -> float:
        """Sensing frequency, Hz."""
        return self._f

    @property
    def fs(self) -> float:
        """Sample rate, Hz."""
        return self._fs

    @property
    def window_length(self) -> int:
        """Window length ``N``, samples."""
        return self._n

    @property
    def hop(self) -> int:
        """Hop ``H`` between window starts, samples."""
        return self._h

    @property
    def channels(self) -> int:
        """Number of channels ``C``."""
        return self._c

    @property
    def algorithm(self) -> str:
        """``"iq"`` or ``"goertzel"``."""
        return self._alg

    @property
    def weights(self) -> list[float]:
        """The window weights (a copy)."""
        return list(self._weights)

    @property
    def samples_seen(self) -> int:
        """Samples (frames) fed so far."""
        return self._total

    @property
    def windows_emitted(self) -> int:
        """Windows emitted so far."""
        return self._next

    # -- streaming ----------------------------------------------------------------------
    def reset(self) -> None:
        """Forget the stream: the next sample fed is sample 0 again."""
        self._total = 0
        self._next = 0
        # Samples still needed by windows not yet emitted: absolute index _buf_start onward.
        self._buf: list[list[float]] = []
        self._buf_start = 0

    def window_start(self, k: int) -> int:
        """First absolute sample index covered by window ``k`` (``k * hop``)."""
        k = _check_int(k, "k")
        if k < 0:
            raise ParameterError(
                f"k = {k} is out of range: must be a non-negative integer", parameter="k", value=k
            )
        return k * self._h

    def outputs_for(self, n: int) -> int:
        """Number of windows that feeding ``n`` more samples would emit."""
        n = _check_int(n, "n")
        if n < 0:
            raise ParameterError(
                f"n = {n} is out of range: must be a non-negative integer", parameter="n", value=n
            )
        t1 = self._total + n
        if t1 < self._n:
            return 0
        return max((t1 - self._n) // self._h + 1 - self._next, 0)

    def _frames(self, x: Any) -> list[list[float]]:
        """Normalise ``x`` to a list of frames, each a list of ``C`` floats.

        Mirrors the core: a tuple, or a non-empty list whose items are all lists or arrays,
        is ``C`` channels; anything else is one array shaped ``(n, C)`` or ``(n,)``.
        """

        def is_array(v: Any) -> bool:
            return hasattr(v, "ndim") and hasattr(v, "tolist")

        if isinstance(x, tuple) or (
            isinstance(x, list) and x and all(isinstance(i, list) or is_array(i) for i in x)
        ):
            chans = [list(ch.tolist()) if is_array(ch) else list(ch) for ch in x]
            if not chans:
                raise ShapeError("x: an empty sequence holds no channel", parameter="x")
            for i, ch in enumerate(chans):
                if any(isinstance(v, (list, tuple)) for v in ch):
                    raise ShapeError(f"x[{i}] must be 1-D (one channel)", parameter="x")
            if len({len(ch) for ch in chans}) > 1:
                raise ShapeError(
                    "x: every channel must hold the same number of samples", parameter="x"
                )
            frames = [list(fr) for fr in zip(*chans, strict=True)]
            if len(chans) != self._c:
                raise ShapeError(
                    f"x has the wrong number of channels: expected {self._c}, got {len(chans)}",
                    parameter="x",
                )
        else:
            rows = x.tolist() if is_array(x) else list(x)
            frames = [list(v) if isinstance(v, (list, tuple)) else [v] for v in rows]
            for fr in frames:
                if len(fr) != self._c:
                    raise ShapeError(
                        f"x has the wrong number of channels: expected {self._c}, got {len(fr)}",
                        parameter="x",
                    )
        out = [[float(v) for v in fr] for fr in frames]
        for i, fr in enumerate(out):
            for c, v in enumerate(fr):
                if not math.isfinite(v):
                    raise ParameterError(
                        f"x must be finite: element {i * self._c + c} is NaN or infinite",
                        parameter="x",
                        value=v,
                        index=i * self._c + c,
                    )
        return out

    def process(self, x: Any) -> list[list[complex]]:
        """Feed a block of frames; return the phasors of the windows it completes.

        Parameters
        ----------
        x : array_like or sequence of sequences
            ``n`` frames shaped ``(n, C)`` (or ``(n,)`` when ``C == 1``), or a tuple of ``C``
            equal-length channel sequences. Input units (ADC codes or volts).

        Returns
        -------
        list of list of complex
            ``m`` rows (one per completed window, in order) of ``C`` phasors.

        Raises
        ------
        ValueError
            Wrong channel count or a NaN/inf sample; the state is then unchanged.
        """
        frames = self._frames(x)  # validated before any state changes
        self._buf.extend(frames)
        self._total += len(frames)
        out: list[list[complex]] = []
        while self._next * self._h + self._n <= self._total:
            start = self._next * self._h
            off = start - self._buf_start
            block = self._buf[off : off + self._n]
            out.append([self._window(block, start, c) for c in range(self._c)])
            self._next += 1
        # Drop samples no pending window needs (everything before the next window's start).
        keep_from = min(self._next * self._h, self._total)
        drop = keep_from - self._buf_start
        if drop > 0:
            del self._buf[:drop]
            self._buf_start = keep_from
        return out

    def _window(self, block: list[list[float]], start: int, c: int) -> complex:
        xs = [fr[c] for fr in block]
        if self._alg == "goertzel":
            z = goertzel_bin(xs, self._f, self._fs, start, self._weights)
        else:
            z = dft_bin(xs, self._f, self._fs, start, self._weights)
        return remove_dc(z, xs, self._f, self._fs, start, self._weights)

    def __repr__(self) -> str:
        return (
            f"ReferencePhaseDetector(f={self._f}, fs={self._fs}, window_length={self._n}, "
            f"hop={self._h}, channels={self._c}, algorithm={self._alg!r})"
        )
