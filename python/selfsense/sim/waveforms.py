"""HV command waveforms: callables ``w(t) -> ndarray`` of time in seconds.

Each constructor returns a :class:`Waveform`; waveforms add (``a + b``), scale
(``2.0 * a``) and shift (``a + 100.0``). They are evaluated per block by
:func:`selfsense.sim.stream`, at the integrator's substep instants, so a long run never
holds a whole waveform in memory. :func:`from_samples` replays a uniformly sampled
recording band-limited (no images of its sample rate, no alias when the simulator
evaluates it on its own grid) and states the recording's bandwidth, from which the
automatic substep count follows.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np

from selfsense.errors import ParameterError, ShapeError, UnknownNameError

__all__ = [
    "Waveform",
    "dc",
    "sine",
    "ramp",
    "trapezoid",
    "steps",
    "chirp",
    "swept",
    "from_array",
    "from_samples",
]

GridFn = Callable[[int, float, int], np.ndarray]


class Waveform:
    """A function of time (s) returning values (V or F or Ω), vectorised over numpy arrays.

    Parameters
    ----------
    fn : callable
        ``fn(t)`` for an ndarray ``t`` of times, s.
    name : str
        Description for ``repr``.
    grid : callable, optional
        ``grid(g0, dt, n)``: the values at ``(g0 + k)·dt`` for ``k < n`` (``g0`` an
        integer), when the waveform has a better way than ``fn`` on those instants (a
        band-limited replay resamples its recording once); default ``fn`` on the instants.
    bandwidth : float, optional
        Highest frequency the waveform carries that matters, Hz (``None``: smooth or not
        known; then it does not raise the automatic substep count).
    """

    def __init__(
        self,
        fn: Callable[[np.ndarray], np.ndarray],
        name: str = "waveform",
        grid: GridFn | None = None,
        bandwidth: float | None = None,
    ):
        self._fn = fn
        self._grid = grid
        self.name = name
        self.bandwidth = bandwidth

    def __call__(self, t) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        return np.broadcast_to(np.asarray(self._fn(t), dtype=float), t.shape).astype(
            float, copy=False
        )

    def grid(self, g0: int, dt: float, n: int) -> np.ndarray:
        """The values at the instants ``(g0 + k)·dt``, ``k < n`` (``g0`` an integer, so
        the instants of a stream cut into blocks are the same whatever the cut).

        Parameters
        ----------
        g0 : int
            Index of the first instant on the grid.
        dt : float
            Grid step, s.
        n : int
            Number of instants.

        Returns
        -------
        ndarray
            ``n`` values.
        """
        if self._grid is not None:
            return np.asarray(self._grid(int(g0), float(dt), int(n)), dtype=float)
        return self((int(g0) + np.arange(int(n))) * float(dt))

    def _combine(self, other, op, name: str, bw) -> Waveform:
        if isinstance(other, Waveform):
            o = other
            return Waveform(
                lambda t: op(self(t), o(t)),
                name,
                grid=lambda g0, dt, n: op(self.grid(g0, dt, n), o.grid(g0, dt, n)),
                bandwidth=bw(self.bandwidth, o.bandwidth),
            )
        k = float(other)
        return Waveform(
            lambda t: op(self(t), k),
            name,
            grid=lambda g0, dt, n: op(self.grid(g0, dt, n), k),
            bandwidth=self.bandwidth,
        )

    def __add__(self, other) -> Waveform:
        other_name = other.name if isinstance(other, Waveform) else other
        return self._combine(other, np.add, f"({self.name} + {other_name})", _bw_max)

    __radd__ = __add__

    def __mul__(self, k) -> Waveform:
        if isinstance(k, Waveform):
            return self._combine(k, np.multiply, f"({self.name} * {k.name})", _bw_sum)
        return self._combine(k, np.multiply, f"({k} * {self.name})", _bw_max)

    __rmul__ = __mul__

    def __repr__(self) -> str:
        return f"Waveform({self.name})"


def _bw_max(a: float | None, b: float | None) -> float | None:
    known = [x for x in (a, b) if x is not None]
    return max(known) if known else None


def _bw_sum(a: float | None, b: float | None) -> float | None:
    known = [x for x in (a, b) if x is not None]
    return sum(known) if known else None


def dc(value: float) -> Waveform:
    """Constant.

    Parameters
    ----------
    value : float
        The value.
    """
    return Waveform(lambda t: np.full_like(t, float(value)), f"dc({value})")


def sine(amplitude: float, frequency: float, offset: float = 0.0, phase: float = 0.0) -> Waveform:
    """``offset + amplitude · sin(2π·frequency·t + phase)``.

    Parameters
    ----------
    amplitude : float
        Peak amplitude.
    frequency : float
        Hz.
    offset : float
        DC offset.
    phase : float
        rad.
    """
    w = 2 * np.pi * frequency
    return Waveform(
        lambda t: offset + amplitude * np.sin(w * t + phase),
        f"sine({amplitude}, {frequency} Hz, +{offset})",
    )


def ramp(start: float, stop: float, t0: float, t1: float) -> Waveform:
    """Linear ramp.

    Parameters
    ----------
    start, stop : float
        Values before ``t0`` and after ``t1``.
    t0, t1 : float
        Start and end of the ramp, s (``t1 > t0``).
    """
    if not t1 > t0:
        raise ParameterError(f"ramp needs t1 > t0, got t0={t0}, t1={t1}", parameter="t1", value=t1)
    return Waveform(
        lambda t: start + (stop - start) * np.clip((t - t0) / (t1 - t0), 0.0, 1.0),
        f"ramp({start}->{stop})",
    )


def trapezoid(
    low: float,
    high: float,
    period: float,
    rise: float,
    hold: float,
    fall: float,
    delay: float = 0.0,
) -> Waveform:
    """Periodic trapezoid: ``low``, ramp up in ``rise`` s, ``high`` for ``hold`` s, ramp
    down in ``fall`` s, ``low`` for the rest of ``period`` (the seed's Fig. 5 drive is a
    0.05 Hz trapezoid 0 → 5.5 kV).

    Parameters
    ----------
    low, high : float
        Levels.
    period : float
        s.
    rise, hold, fall : float
        Durations of the up-ramp, the high level and the down-ramp, s.
    delay : float
        Shift of the start, s.
    """
    if rise < 0 or hold < 0 or fall < 0 or rise + hold + fall > period:
        name, value = next(
            ((k, v) for k, v in (("rise", rise), ("hold", hold), ("fall", fall)) if v < 0),
            ("period", period),
        )
        raise ParameterError(
            "trapezoid needs rise, hold, fall >= 0 and rise + hold + fall <= period",
            parameter=name,
            value=value,
        )

    def fn(t):
        p = np.mod(t - delay, period)
        up = np.clip(p / rise, 0, 1) if rise > 0 else (p >= 0).astype(float)
        down = (
            np.clip((p - rise - hold) / fall, 0, 1)
            if fall > 0
            else (p >= rise + hold).astype(float)
        )
        return low + (high - low) * (up - down)

    return Waveform(fn, f"trapezoid({low}->{high}, {period} s)")


def steps(times: Sequence[float], levels: Sequence[float]) -> Waveform:
    """Piecewise constant: ``levels[0]`` before ``times[0]``, ``levels[i+1]`` from
    ``times[i]`` on.

    Parameters
    ----------
    times : sequence of float
        Step instants, s, increasing.
    levels : sequence of float
        ``len(times) + 1`` levels.
    """
    ts = np.asarray(times, float)
    lv = np.asarray(levels, float)
    if lv.size != ts.size + 1:
        raise ShapeError(
            f"steps needs len(levels) == len(times) + 1, got {lv.size} and {ts.size}",
            parameter="levels",
        )
    return Waveform(lambda t: lv[np.searchsorted(ts, t, side="right")], f"steps({len(ts)})")


def chirp(
    amplitude: float,
    f0: float,
    f1: float,
    duration: float,
    offset: float = 0.0,
    method: str = "linear",
) -> Waveform:
    """Sine sweep from ``f0`` to ``f1`` Hz over ``duration`` s (``"linear"`` or
    ``"log"``), ``offset + amplitude · sin(phase(t))``; held at ``f1`` afterwards.

    Parameters
    ----------
    amplitude : float
        Peak amplitude.
    f0, f1 : float
        Start and end frequencies, Hz.
    duration : float
        Sweep duration, s.
    offset : float
        DC offset.
    method : {"linear", "log"}
        Sweep law.
    """
    if method == "linear":
        k = (f1 - f0) / duration

        def phase(t):
            tc = np.minimum(t, duration)
            return 2 * np.pi * (f0 * tc + 0.5 * k * tc**2 + f1 * np.maximum(t - duration, 0))

    elif method == "log":
        if f0 <= 0 or f1 <= 0:
            raise ParameterError(
                "log chirp needs f0, f1 > 0",
                parameter="f0" if f0 <= 0 else "f1",
                value=f0 if f0 <= 0 else f1,
            )
        b = np.log(f1 / f0) / duration

        def phase(t):
            tc = np.minimum(t, duration)
            return 2 * np.pi * (f0 * (np.exp(b * tc) - 1) / b + f1 * np.maximum(t - duration, 0))

    else:
        raise UnknownNameError(
            f"chirp method must be 'linear' or 'log', got {method!r}",
            parameter="method",
            value=method,
        )
    return Waveform(lambda t: offset + amplitude * np.sin(phase(t)), f"chirp({f0}->{f1} Hz)")


def swept(
    offset: float, a0: float, a1: float, f0: float, f1: float, duration: float, start: float = 0.0
) -> Waveform:
    """The seed's characterisation drives: ``offset + A(τ)·sin(2π(f0·τ + (f1 − f0)·τ²/(2·duration)))``
    with the amplitude ``A`` linear from ``a0`` to ``a1`` and ``τ = t − start`` clipped to
    ``[0, duration]`` (at the offset before, frozen after).

    Parameters
    ----------
    offset : float
        DC offset.
    a0, a1 : float
        Amplitude at the start and at the end.
    f0, f1 : float
        Frequency at the start and at the end (linear sweep), Hz.
    duration : float
        Length of the sweep, s (> 0).
    start : float
        Time the sweep starts, s.
    """
    if not duration > 0:
        raise ParameterError(
            f"duration must be > 0 s, got {duration}", parameter="duration", value=duration
        )

    def fn(t):
        tau = np.clip(t - start, 0.0, duration)
        amp = a0 + (a1 - a0) * tau / duration
        return offset + amp * np.sin(2 * np.pi * (f0 * tau + (f1 - f0) * tau**2 / (2 * duration)))

    return Waveform(fn, f"swept({a0}->{a1}, {f0}->{f1} Hz)")


def from_array(t: np.ndarray, values: np.ndarray, periodic: bool = False) -> Waveform:
    """Linear interpolation of samples ``values`` at times ``t`` (s); held at the end
    values outside, or repeated with period ``t[-1] - t[0] + dt`` if ``periodic``.

    Parameters
    ----------
    t : ndarray
        Sample times, s, increasing, evenly spaced if ``periodic``.
    values : ndarray
        Samples.
    periodic : bool
        Repeat the record.
    """
    t = np.asarray(t, float)
    v = np.asarray(values, float)
    if t.ndim != 1 or t.shape != v.shape or t.size < 2:
        raise ShapeError(
            "from_array needs 1-D t and values of equal length >= 2",
            parameter="t" if t.ndim != 1 or t.size < 2 else "values",
        )
    if periodic:
        dt = t[1] - t[0]
        period = t[-1] - t[0] + dt
        tt = np.append(t, t[-1] + dt)
        vv = np.append(v, v[0])
        return Waveform(
            lambda x: np.interp(np.mod(x - t[0], period) + t[0], tt, vv),
            f"from_array({t.size}, periodic)",
        )
    return Waveform(lambda x: np.interp(x, t, v), f"from_array({t.size})")


#: Half-length of the windowed-sinc interpolator of :func:`from_samples` (taps each side)
#: and its Kaiser β: images of the recording's rate stay below ≈ −80 dB.
SINC_HALF_LENGTH = 32
SINC_BETA = 8.6


def _sinc_at(x: np.ndarray, u: np.ndarray, periodic: bool) -> np.ndarray:
    """Kaiser-windowed sinc interpolation of the samples ``x`` at fractional indices
    ``u`` (wrapped when ``periodic``, else the end values held outside)."""
    h = SINC_HALF_LENGTH
    out = np.empty(u.shape)
    k = np.arange(-h + 1, h + 1)
    step = 1 << 14
    norm = np.i0(SINC_BETA)
    for a in range(0, u.size, step):
        uu = u[a : a + step]
        n0 = np.floor(uu)
        idx = n0[:, None] + k[None, :]
        d = uu[:, None] - idx
        w = np.sinc(d) * np.i0(SINC_BETA * np.sqrt(np.clip(1 - (d / h) ** 2, 0, 1))) / norm
        ii = idx.astype(np.int64)
        ii = np.mod(ii, x.size) if periodic else np.clip(ii, 0, x.size - 1)
        out[a : a + step] = np.sum(w * x[ii], axis=1)
    if not periodic:
        # outside the record: its end values
        out[u <= 0] = x[0]
        out[u >= x.size - 1] = x[-1]
    return out


def _bandwidth(x: np.ndarray, rate: float, fraction: float) -> float:
    """The frequency below which the derivative of ``x`` (mean removed) holds all but
    ``fraction`` of its rms, Hz (0 for a constant)."""
    spec = np.fft.rfft(x - np.mean(x))
    f = np.fft.rfftfreq(x.size, 1 / rate)
    e = np.abs(spec * f) ** 2
    total = float(np.sum(e))
    if total == 0:
        return 0.0
    above = total - np.cumsum(e)  # energy above f[i]
    i = int(np.argmax(above <= fraction**2 * total))
    return float(f[i])


#: Share of a replayed recording's derivative rms allowed above its stated bandwidth
#: (:func:`from_samples`).
BANDWIDTH_FRACTION = 1e-2


def from_samples(
    values: np.ndarray, rate: float, *, periodic: bool = True, t0: float = 0.0, name: str = ""
) -> Waveform:
    """Band-limited replay of a uniformly sampled recording.

    The waveform is the band-limited interpolant of the samples (content up to
    ``rate / 2``, nothing above): on a grid whose period is a whole number of grid steps
    (a periodic recording replayed by the simulator on its substep grid) the exact
    trigonometric interpolation, computed once per grid step by FFT
    (``scipy.signal.resample``); elsewhere a Kaiser-windowed sinc of
    ``2·SINC_HALF_LENGTH`` taps. Unlike linear interpolation, this leaves no images of
    the recording's rate that the simulator's grid would fold into the sensing band.

    Parameters
    ----------
    values : ndarray
        The samples (1-D, at least 2, finite).
    rate : float
        Their sample rate, Hz.
    periodic : bool
        Repeat the record with period ``len(values) / rate`` (else hold the end values).
    t0 : float
        Time of ``values[0]``, s.
    name : str
        Description for ``repr``.

    Returns
    -------
    Waveform
        With ``bandwidth`` the frequency below which the recording's derivative holds all
        but :data:`BANDWIDTH_FRACTION` of its rms.
    """
    x = np.ascontiguousarray(values, dtype=float)
    if x.ndim != 1 or x.size < 2:
        raise ShapeError(
            f"values: from_samples needs a 1-D record of at least 2 samples, got shape {x.shape}",
            parameter="values",
        )
    if not np.all(np.isfinite(x)):
        i = int(np.argmin(np.isfinite(x)))
        raise ParameterError(
            f"values: sample {i} is not finite ({x[i]})", parameter="values", value=x[i]
        )
    if not (math.isfinite(rate) and rate > 0):
        raise ParameterError(
            f"rate must be > 0 Hz and finite, got {rate}", parameter="rate", value=rate
        )
    n = x.size
    period = n / rate
    cache: dict[int, np.ndarray] = {}

    def fn(t: np.ndarray) -> np.ndarray:
        u = (np.ravel(np.asarray(t, float)) - t0) * rate
        return _sinc_at(x, u, periodic).reshape(np.shape(t))

    def grid(g0: int, dt: float, count: int) -> np.ndarray:
        m = period / dt
        shift = t0 / dt
        if periodic and abs(m - round(m)) < 1e-9 * m and abs(shift - round(shift)) < 1e-6:
            mm = int(round(m))
            if mm not in cache:
                from scipy.signal import resample

                if len(cache) >= 4:  # a few grids at a time
                    cache.pop(next(iter(cache)))
                cache[mm] = resample(x, mm) if mm != n else x
            y = cache[mm]
            idx = np.mod(g0 - int(round(shift)) + np.arange(count), mm)
            return y[idx]
        return fn((g0 + np.arange(count)) * dt)

    label = name or f"from_samples({n} at {rate:g} Hz{', periodic' if periodic else ''})"
    return Waveform(fn, label, grid=grid, bandwidth=_bandwidth(x, rate, BANDWIDTH_FRACTION))
