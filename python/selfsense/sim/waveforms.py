"""HV command waveforms: callables ``w(t) -> ndarray`` of time in seconds.

Each constructor returns a :class:`Waveform`; waveforms add (``a + b``), scale
(``2.0 * a``) and shift (``a + 100.0``). They are evaluated per block by
:func:`selfsense.sim.stream`, so a long run never holds a whole waveform in memory.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from selfsense.errors import ParameterError, ShapeError, UnknownNameError

__all__ = ["Waveform", "dc", "sine", "ramp", "trapezoid", "steps", "chirp", "swept", "from_array"]


class Waveform:
    """A function of time (s) returning values (V or F or Ω), vectorised over numpy arrays.

    Parameters
    ----------
    fn : callable
        ``fn(t)`` for an ndarray ``t`` of times, s.
    name : str
        Description for ``repr``.
    """

    def __init__(self, fn: Callable[[np.ndarray], np.ndarray], name: str = "waveform"):
        self._fn = fn
        self.name = name

    def __call__(self, t) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        return np.broadcast_to(np.asarray(self._fn(t), dtype=float), t.shape).astype(
            float, copy=False
        )

    def __add__(self, other) -> Waveform:
        if isinstance(other, Waveform):
            return Waveform(lambda t: self(t) + other(t), f"({self.name} + {other.name})")
        return Waveform(lambda t: self(t) + float(other), f"({self.name} + {other})")

    __radd__ = __add__

    def __mul__(self, k) -> Waveform:
        if isinstance(k, Waveform):
            return Waveform(lambda t: self(t) * k(t), f"({self.name} * {k.name})")
        return Waveform(lambda t: self(t) * float(k), f"({k} * {self.name})")

    __rmul__ = __mul__

    def __repr__(self) -> str:
        return f"Waveform({self.name})"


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
