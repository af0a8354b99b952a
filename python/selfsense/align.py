"""Aligning two recordings made by independent instruments (e.g. board and laser).

The capacitance stream from the self-sensing board and the displacement from a laser
sensor have their own clocks (offset by seconds to tens of seconds), irregular sample
times, their own offsets and, for the laser, a sign that depends on how it was mounted.
The drive is usually periodic, so a plain cross-correlation has several near-equal peaks.
:func:`align` finds the lag without guessing:

1. both streams are resampled onto uniform grids at a common rate (linear interpolation;
   default the slower stream's median rate; gaps longer than ``max_gap`` are masked);
2. each is detrended (linear, or offset only) and scaled to unit variance;
3. the normalised (Pearson) correlation over the overlap is computed for every lag in a
   bounded window, by FFT, with masked samples left out of each overlap;
4. candidates are the extreme of each lobe of the correlation (positive lobes: same sign,
   negative lobes: the second stream inverted); the best is refined to sub-sample
   precision by a parabola through the peak and its neighbours;
5. it is accepted on correlation alone if it beats every other lobe by ``min_ratio``;
   otherwise the **start of actuation** decides: the first crossing, in the actuation
   direction, of the mid-level of each stream (which must start at rest) gives a lag per
   sign hypothesis, and exactly one candidate must agree with it (within
   ``onset_tolerance``), or beat the other agreeing ones by ``min_ratio``;
6. the onset lag and the correlation lag are compared always: a disagreement beyond
   ``onset_tolerance`` is a refusal naming both; a caller's window that leaves out a
   stronger peak is reported (``window_excludes_peak``), and refused when that peak beats
   the best inside by ``min_ratio``;
7. if nothing settles it, :class:`AlignmentError` is raised (or, with
   ``on_ambiguous="flag"``, the result comes back with ``ambiguous=True``).

Both streams are clipped to a little beyond their 1-99 % range before correlating, so an
instrument's out-of-range codes and spikes cannot pull the lag.

Convention: ``lag`` is such that ``t_ref = t_other + lag``; an event at time ``t`` on the
second instrument's clock happened at ``t + lag`` on the reference's clock. ``sign`` is
``+1`` if the second stream rises with the reference, ``-1`` if it is inverted.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, replace

import numpy as np
import numpy.typing as npt

from selfsense._core import SelfsenseError
from selfsense.io.recording import Recording

__all__ = [
    "Alignment",
    "AlignmentError",
    "PairedSeries",
    "align",
    "onset_time",
    "pair",
    "refine_lag",
    "resample",
]


class AlignmentError(SelfsenseError, ValueError):
    """The lag between two recordings cannot be determined unambiguously.

    ``alignment`` holds the (flagged) result for inspection.
    """

    def __init__(self, message: str, alignment: Alignment | None = None):
        super().__init__(message)
        self.alignment = alignment


def _as_recording(r: Recording | tuple, name: str) -> Recording:
    if isinstance(r, Recording):
        return r
    t, x = r
    return Recording.series(t, x, name=name)


def resample(
    t: npt.ArrayLike,
    x: npt.ArrayLike,
    rate: float,
    *,
    t0: float | None = None,
    t1: float | None = None,
    max_gap: float | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Linear interpolation of an irregularly sampled stream onto a uniform grid.

    Parameters
    ----------
    t, x : array_like
        Sample times (s, increasing) and values; non-finite values are gaps.
    rate : float
        Grid rate, Hz.
    t0, t1 : float, optional
        Grid span, s (default the first and last sample time).
    max_gap : float, optional
        Grid points inside an interval between samples longer than this (s) are NaN;
        default 5 median intervals.

    Returns
    -------
    grid, values : ndarray
        ``grid = t0 + k / rate``; NaN outside the samples and inside long gaps.
    """
    ts = np.asarray(t, dtype=float)
    xs = np.asarray(x, dtype=float)
    ok = np.isfinite(xs) & np.isfinite(ts)
    ts, xs = ts[ok], xs[ok]
    if ts.size < 2:
        raise SelfsenseError("resample needs at least 2 finite samples")
    if not (rate > 0 and math.isfinite(rate)):
        raise SelfsenseError(f"rate = {rate} must be finite and > 0 (Hz)")
    t0 = ts[0] if t0 is None else t0
    t1 = ts[-1] if t1 is None else t1
    n = int(math.floor((t1 - t0) * rate + 1e-9)) + 1
    grid = t0 + np.arange(max(n, 0)) / rate
    v = np.interp(grid, ts, xs, left=np.nan, right=np.nan)
    dt = np.diff(ts)
    gap = 5.0 * float(np.median(dt)) if max_gap is None else max_gap
    j = np.searchsorted(ts, grid, side="right") - 1
    inside = (j >= 0) & (j < ts.size - 1)
    long_gap = np.zeros(grid.size, bool)
    long_gap[inside] = dt[j[inside]] > gap
    v[long_gap] = np.nan
    return grid, v


def _prepare(v: np.ndarray, detrend: str | None) -> np.ndarray:
    ok = np.isfinite(v)
    out = np.zeros_like(v)
    if ok.sum() < 4:
        raise SelfsenseError("too few valid samples after resampling")
    k = np.flatnonzero(ok)
    # outlier-robust: values beyond the bulk (an instrument's out-of-range code, a spike)
    # are clipped to a quarter of the 1-99 % range beyond it, so they cannot pull the lag
    q1, q99 = np.percentile(v[ok], [1.0, 99.0])
    w = q99 - q1
    y = np.clip(v[ok], q1 - 0.25 * w, q99 + 0.25 * w)
    if detrend == "linear":
        p = np.polyfit(k.astype(float), y, 1)
        y = y - np.polyval(p, k.astype(float))
    elif detrend in ("constant", "mean", "offset"):
        y = y - y.mean()
    elif detrend is not None:
        raise SelfsenseError(f"detrend must be 'linear', 'constant' or None, got {detrend!r}")
    s = float(np.std(y))
    if not s > 0:
        raise SelfsenseError("a recording is constant: nothing to align")
    out[ok] = y / s
    return out


def _masked_ncc(x: np.ndarray, mx: np.ndarray, y: np.ndarray, my: np.ndarray, kmin: int, kmax: int):
    """Pearson correlation of ``x[i]`` with ``y[i - k]`` over the valid overlap, k in [kmin, kmax]."""
    n = x.size + y.size - 1
    nfft = 1 << int(np.ceil(np.log2(max(n, 2))))
    fx = {}

    def F(a, key):
        if key not in fx:
            fx[key] = np.fft.rfft(a, nfft)
        return fx[key]

    def xc(ka, a, kb, b):
        c = np.fft.irfft(F(a, ka) * np.conj(F(b, kb)), nfft)
        ks = np.arange(kmin, kmax + 1)
        return c[ks % nfft]

    xm, ym = x * mx, y * my
    cnt = np.round(xc("mx", mx, "my", my))
    sx = xc("xm", xm, "my", my)
    sy = xc("mx", mx, "ym", ym)
    sxx = xc("xx", xm * x, "my", my)
    syy = xc("mx", mx, "yy", ym * y)
    sxy = xc("xm", xm, "ym", ym)
    with np.errstate(invalid="ignore", divide="ignore"):
        cov = sxy - sx * sy / cnt
        vx = sxx - sx * sx / cnt
        vy = syy - sy * sy / cnt
        r = cov / np.sqrt(np.maximum(vx, 0) * np.maximum(vy, 0))
    r[~np.isfinite(r)] = np.nan
    return np.clip(r, -1.0, 1.0), cnt


def _lobes(xa, ma, xb, mb, base, fs, kmin, kmax, need, signs):
    """Correlation over lags ``kmin..kmax`` and the extreme of each of its lobes, best first:
    ``(lag, sign, |r|, index, at_edge)`` (positive lobes: sign +1; negative: -1)."""
    r, cnt = _masked_ncc(xa, ma, xb, mb, kmin, kmax)
    r[cnt < need] = np.nan
    lags = base + np.arange(kmin, kmax + 1) / fs
    valid = np.isfinite(r)
    rv = np.where(valid, r, 0.0)
    cands = []
    if valid.any():
        s = np.sign(rv)
        bounds = np.flatnonzero(np.diff(s) != 0) + 1
        for seg in np.split(np.arange(r.size), bounds):
            sg = int(s[seg[0]])
            if sg == 0 or sg not in signs:
                continue
            vals = sg * rv[seg]
            i = int(seg[np.argmax(vals)])
            edge = i == 0 or i == r.size - 1 or not valid[i - 1] or not valid[i + 1]
            cands.append((float(lags[i]), sg, float(sg * rv[i]), i, edge))
    cands.sort(key=lambda c: -c[2])
    return r, cnt, lags, valid, rv, cands


def onset_time(
    t: npt.ArrayLike,
    x: npt.ArrayLike,
    *,
    direction: int = 1,
    level: float = 0.5,
    hysteresis: float = 0.15,
    settle: float = 0.25,
    min_rest: float = 0.0,
) -> float | None:
    """Time of the first actuation: the first crossing of the mid-level in ``direction``.

    Parameters
    ----------
    t, x : array_like
        Uniformly or irregularly sampled stream (NaN samples ignored).
    direction : {1, -1}, default 1
        ``1``: actuation raises ``x``; ``-1``: it lowers it.
    level : float, default 0.5
        Crossing level as a fraction of the robust range (2nd to 98th percentile).
    hysteresis : float, default 0.15
        The stream must first be below ``level - hysteresis`` (fraction of the range) so a
        record that starts mid-stroke does not count as an onset.
    settle : float, default 0.25
        The record must start at rest: the time it spends above the mid-level before it
        first drops below the arming level (a start-up transient) must not exceed
        ``settle`` times the time from arming to the crossing. Otherwise the record started
        actuated (in this direction) and there is no onset.
    min_rest : float, default 0
        The record must be at rest (below the arming level) for at least this long, s,
        before the crossing; a record that begins just before a pulse, perhaps between two
        pulses of a drive that had already started, gives no onset.

    Returns
    -------
    float or None
        Crossing time, s (linear interpolation between the two samples that straddle it),
        or ``None`` if there is no such crossing or the record does not start at rest.
    """
    ts = np.asarray(t, dtype=float)
    xs = np.asarray(x, dtype=float) * direction
    ok = np.isfinite(xs) & np.isfinite(ts)
    ts, xs = ts[ok], xs[ok]
    if xs.size < 3:
        return None
    lo, hi = np.percentile(xs, [2, 98])
    if not hi > lo:
        return None
    mid = lo + level * (hi - lo)
    arm = mid - hysteresis * (hi - lo)
    below = np.flatnonzero(xs < arm)
    if below.size == 0:
        return None
    above = np.flatnonzero((xs >= mid) & (np.arange(xs.size) > below[0]))
    if above.size == 0:
        return None
    j = int(above[0])
    x0, x1 = xs[j - 1], xs[j]
    frac = (mid - x0) / (x1 - x0) if x1 != x0 else 0.0
    tc = float(ts[j - 1] + frac * (ts[j] - ts[j - 1]))
    i = int(below[0])
    if tc - ts[i] < min_rest:
        return None
    if i > 0:
        dt = np.diff(ts[: i + 1])
        pre_above = float(np.sum(dt[xs[:i] >= mid]))
        if pre_above > settle * (tc - ts[i]):
            return None
    return tc


@dataclass
class Alignment:
    """Result of :func:`align`.

    Attributes
    ----------
    lag : float
        ``t_ref = t_other + lag``, s (sub-sample).
    sign : int
        ``+1``: the second stream rises with the reference; ``-1``: it is inverted.
    correlation : float
        Normalised (Pearson) correlation of the reference and ``sign * other`` at the lag.
    peak_ratio : float
        Correlation of the chosen peak over that of the best other lobe (``inf`` if none).
    second_lag, second_sign, second_correlation : float, int, float
        The best competing lobe.
    method : str
        ``"correlation"`` (the peak stood out) or ``"correlation+onset"`` (the start of
        actuation picked among near-equal peaks).
    ambiguous : bool
        ``True`` when neither settled it (only returned with ``on_ambiguous="flag"``).
    reason : str
        Why it is ambiguous (empty otherwise).
    onset_lag : float
        Lag from the start of actuation for the chosen sign (NaN if not found).
    onset_agreement : float
        ``|lag - onset_lag|``, s (NaN if no onset).
    rate : float
        Rate of the common time base, Hz.
    window : tuple of float
        Lag search window, s.
    overlap : float
        Duration both streams cover at the lag, s.
    candidates : list of tuple
        ``(lag, sign, correlation)`` of every lobe, best first.
    correlation_lag : float
        The lag found by correlation, s, before any :func:`refine_lag` (then equal to
        ``lag``).
    fit_r2 : float
        R² of the refinement's polynomial fit at ``lag`` (NaN if not refined).
    onset_tolerance : float
        Largest disagreement, s, allowed between the correlation and the onset lags.
    confidence : {"high", "medium", "low", "none"}
        ``"high"``: the peak stands out (``peak_ratio >= min_ratio``, ``r >= 0.9``) and the
        onset agrees; ``"medium"``: one of the two; ``"low"``: neither (accepted only because
        the onset could not be found); ``"none"``: ambiguous.
    window_excludes_peak : bool
        A caller's window (``window``/``max_lag``) leaves out a stronger correlation peak.
    warnings : list of str
        What the caller should know (a peak outside the window, no onset, ambiguity).
    """

    lag: float
    sign: int
    correlation: float
    peak_ratio: float
    second_lag: float
    second_sign: int
    second_correlation: float
    method: str
    ambiguous: bool
    reason: str
    onset_lag: float
    onset_agreement: float
    rate: float
    window: tuple[float, float]
    overlap: float
    candidates: list = field(default_factory=list)
    correlation_lag: float = math.nan
    fit_r2: float = math.nan
    onset_tolerance: float = math.nan
    confidence: str = ""
    window_excludes_peak: bool = False
    warnings: list = field(default_factory=list)

    def __post_init__(self) -> None:
        if math.isnan(self.correlation_lag):
            self.correlation_lag = self.lag

    def to_dict(self) -> dict:
        """Plain dict (candidates truncated to the best ten)."""
        d = asdict(self)
        d["candidates"] = [list(c) for c in self.candidates[:10]]
        d["window"] = list(self.window)
        return d

    def __str__(self) -> str:
        s = (
            f"lag {self.lag:+.4f} s, sign {self.sign:+d}, r = {self.correlation:.4f}, peak ratio {self.peak_ratio:.3f} "
            f"(next: {self.second_lag:+.2f} s, r = {self.second_correlation:.3f}), {self.method}"
        )
        if math.isfinite(self.onset_lag):
            s += f", onset lag {self.onset_lag:+.3f} s"
        if self.confidence:
            s += f", confidence {self.confidence}"
        if self.ambiguous:
            s += f" [AMBIGUOUS: {self.reason}]"
        return s


def align(
    ref: Recording | tuple,
    other: Recording | tuple,
    *,
    max_lag: float | None = None,
    window: tuple[float, float] | None = None,
    rate: float | None = None,
    detrend: str | None = "linear",
    sign: int | str = "auto",
    min_ratio: float = 1.25,
    min_correlation: float = 0.5,
    min_overlap: float = 0.5,
    onset: str | None = "rising",
    onset_tolerance: float | None = None,
    min_rest: float | None = None,
    on_ambiguous: str = "raise",
    max_gap: float | None = None,
) -> Alignment:
    """Find the clock offset (and sign) between two recordings of the same motion.

    Parameters
    ----------
    ref : Recording or (t, x)
        Reference stream (e.g. the board's capacitance), times in s on its clock.
    other : Recording or (t, y)
        The other stream (e.g. laser displacement) on its own clock.
    max_lag : float, optional
        Search ``|lag| <= max_lag`` s; default half the shorter duration.
    window : (float, float), optional
        Search ``window[0] <= lag <= window[1]`` s instead (e.g. a known offset +- slack).
    rate : float, optional
        Rate of the common time base, Hz; default the slower stream's median rate.
    detrend : {"linear", "constant", None}, default "linear"
        What is removed from each stream before correlating (the correlation is Pearson
        over each overlap, so offsets never matter; a linear drift does).
    sign : {"auto", 1, -1}, default "auto"
        Sign of ``other`` relative to ``ref``; ``"auto"`` detects it.
    min_ratio : float, default 1.25
        The best lobe must beat every other by this factor to be accepted on correlation
        (and a peak outside a caller's window beating the best inside by it is a refusal).
    min_correlation : float, default 0.5
        Below this peak correlation the streams are not considered to match.
    min_overlap : float, default 0.5
        Lags whose overlap is shorter than this fraction of the shorter stream are ignored.
    onset : {"rising", "falling", None}, default "rising"
        Direction in which actuation moves ``ref`` (a HASEL's capacitance rises); used to
        pick among near-equal peaks. ``None``: never use it (refuse instead).
    onset_tolerance : float, optional
        Largest disagreement, s, between a peak and the onset lag; default a quarter of the
        median spacing of the candidate peaks (a quarter period for a periodic drive).
    min_rest : float, optional
        Rest, s, each stream must show before its onset for the onset to count (see
        :func:`onset_time`); default a quarter of the same spacing (or 0.15 of it when
        the onset so found points at the best correlation peak). The onset feature
        assumes both instruments were recording before the drive started.
    on_ambiguous : {"raise", "flag"}, default "raise"
        ``"raise"``: :class:`AlignmentError`; ``"flag"``: return with ``ambiguous=True``.
    max_gap : float, optional
        Gaps between samples longer than this (s) are masked (default 5 median intervals).

    Returns
    -------
    Alignment

    Raises
    ------
    AlignmentError
        When the lag is ambiguous (``on_ambiguous="raise"``), carrying the result.
    SelfsenseError
        Bad input (too short, constant, empty window).
    """
    a = _as_recording(ref, "ref")
    b = _as_recording(other, "other")
    if on_ambiguous not in ("raise", "flag"):
        raise SelfsenseError(f"on_ambiguous must be 'raise' or 'flag', got {on_ambiguous!r}")
    if sign not in ("auto", 1, -1):
        raise SelfsenseError(f"sign must be 'auto', 1 or -1, got {sign!r}")
    if onset not in ("rising", "falling", None):
        raise SelfsenseError(f"onset must be 'rising', 'falling' or None, got {onset!r}")
    fs = float(rate) if rate is not None else min(a.median_rate, b.median_rate)
    if not (fs > 0 and math.isfinite(fs)):
        raise SelfsenseError(f"rate = {fs} must be finite and > 0 (Hz)")
    ga, va = resample(a.t, a.x, fs, max_gap=max_gap)
    gb, vb = resample(b.t, b.x, fs, max_gap=max_gap)
    if ga.size < 8 or gb.size < 8:
        raise SelfsenseError("recordings too short for the chosen rate (fewer than 8 grid points)")
    ma, mb = np.isfinite(va).astype(float), np.isfinite(vb).astype(float)
    xa, xb = _prepare(va, detrend), _prepare(vb, detrend)
    # lag L = ga[0] - gb[0] + k / fs  (pairing xa[i] with xb[i - k])
    base = ga[0] - gb[0]
    user_window = window is not None or max_lag is not None
    if window is None:
        m = 0.5 * min(a.duration, b.duration) if max_lag is None else float(max_lag)
        window = (-m, m)
    lo, hi = float(window[0]), float(window[1])
    if not hi > lo:
        raise SelfsenseError(f"empty lag window ({lo}, {hi})")
    kmin = max(int(math.ceil((lo - base) * fs)), -(xb.size - 1))
    kmax = min(int(math.floor((hi - base) * fs)), xa.size - 1)
    if kmax - kmin < 2:
        raise SelfsenseError(f"lag window ({lo}, {hi}) s does not overlap the recordings")
    signs = (1, -1) if sign == "auto" else (int(sign),)
    need = min_overlap * min(ma.sum(), mb.sum())
    r, cnt, lags, valid, rv, cands = _lobes(xa, ma, xb, mb, base, fs, kmin, kmax, need, signs)
    if not valid.any():
        raise SelfsenseError(
            "no lag in the window gives enough overlap (lower min_overlap or widen the window)"
        )
    if not cands:
        raise SelfsenseError("the streams do not correlate at any lag in the window")
    best = cands[0]
    second = cands[1] if len(cands) > 1 else (math.nan, 0, 0.0, -1, False)
    ratio = best[2] / second[2] if second[2] > 0 else math.inf
    warnings: list[str] = []

    # a window given by the caller: is there a stronger peak outside it?
    outside = (math.nan, 0, 0.0, -1, False)
    if user_window:
        full = 0.5 * min(a.duration, b.duration)
        fk0 = max(int(math.ceil((-full - base) * fs)), -(xb.size - 1))
        fk1 = min(int(math.floor((full - base) * fs)), xa.size - 1)
        if fk1 - fk0 >= 2:
            *_, fc = _lobes(xa, ma, xb, mb, base, fs, fk0, fk1, need, signs)
            out = [c for c in fc if not (lo <= c[0] <= hi) and not c[4]]
            if out and out[0][2] > best[2]:
                outside = out[0]
                warnings.append(
                    f"the lag window ({lo:+.3f}, {hi:+.3f}) s excludes the correlation peak at "
                    f"{outside[0]:+.3f} s (r = {outside[2]:.3f}; best inside r = {best[2]:.3f})"
                )

    # spacing of the candidate peaks (a period, for a periodic drive) for the onset tolerance
    strong = sorted(c[0] for c in cands if c[2] >= 0.5 * best[2] and c[1] == best[1])
    spacing = float(np.median(np.diff(strong))) if len(strong) > 1 else (hi - lo)
    tol = 0.25 * spacing if onset_tolerance is None else float(onset_tolerance)
    rest = 0.25 * spacing if min_rest is None else float(min_rest)

    def onset_lag_for(sg: int, rest: float) -> float:
        if onset is None:
            return math.nan
        d = 1 if onset == "rising" else -1
        ta = onset_time(a.t, a.x, direction=d, min_rest=rest)
        tb = onset_time(b.t, b.x, direction=d * sg, min_rest=rest)
        return math.nan if ta is None or tb is None else ta - tb

    onset_lags = {sg: onset_lag_for(sg, rest) for sg in signs}
    if min_rest is None and not any(math.isfinite(v) for v in onset_lags.values()):
        # a shorter rest before the first pulse (an instrument started just before the
        # drive) counts only where it points at the best correlation peak
        short = {sg: onset_lag_for(sg, 0.15 * spacing) for sg in signs}
        v = short.get(best[1], math.nan)
        if math.isfinite(v) and abs(best[0] - v) <= tol:
            onset_lags = {sg: (v if sg == best[1] else math.nan) for sg in signs}
            warnings.append(
                f"short rest before the start of actuation (under {rest:.3g} s): the onset "
                "was taken only because it agrees with the best correlation peak"
            )
    chosen, method, reason = None, "correlation", ""
    if best[2] < min_correlation:
        reason = f"best correlation {best[2]:.3f} < min_correlation {min_correlation}"
    elif best[4]:
        reason = f"best peak at the edge of the search window ({best[0]:+.3f} s): widen it"
    elif outside[2] >= min_ratio * best[2]:
        reason = warnings[-1]
    elif ratio >= min_ratio:
        chosen = best
    else:
        pool = [c for c in cands if c[2] >= min_correlation and not c[4]]
        match = [
            c
            for c in pool
            if math.isfinite(onset_lags[c[1]]) and abs(c[0] - onset_lags[c[1]]) <= tol
        ]
        if onset is None:
            reason = (
                f"peak ratio {ratio:.3f} < min_ratio {min_ratio} and onset disambiguation is off"
            )
        elif not any(math.isfinite(v) for v in onset_lags.values()):
            reason = f"peak ratio {ratio:.3f} < min_ratio {min_ratio} and no start of actuation was found"
        elif len(match) == 1 or (len(match) > 1 and match[0][2] >= min_ratio * match[1][2]):
            chosen, method = match[0], "correlation+onset"
        elif not match:
            reason = (
                f"peak ratio {ratio:.3f} < min_ratio {min_ratio} and no peak lies within {tol:.3g} s of the "
                f"onset lag(s) {', '.join(f'{v:+.3f}' for v in onset_lags.values())}"
            )
        else:
            reason = (
                f"peak ratio {ratio:.3f} < min_ratio {min_ratio} and {len(match)} peaks agree with the onset "
                f"within {tol:.3g} s (r = {match[0][2]:.3f} and {match[1][2]:.3f})"
            )
    # the onset and the correlation are compared always
    if chosen is not None and method == "correlation":
        ol = onset_lags.get(chosen[1], math.nan)
        if math.isfinite(ol) and abs(chosen[0] - ol) > tol:
            reason = (
                f"the correlation lag {chosen[0]:+.3f} s and the onset lag {ol:+.3f} s disagree "
                f"by {abs(chosen[0] - ol):.3g} s (> {tol:.3g} s)"
            )
            chosen = None
        elif not math.isfinite(ol) and any(math.isfinite(v) for v in onset_lags.values()):
            osg = next(k for k, v in onset_lags.items() if math.isfinite(v))
            reason = (
                f"the correlation lag {chosen[0]:+.3f} s (sign {chosen[1]:+d}) and the onset lag "
                f"{onset_lags[osg]:+.3f} s (sign {osg:+d}) disagree"
            )
            chosen = None
        elif not math.isfinite(ol):
            warnings.append(
                "no start of actuation found in both streams: the lag rests on correlation alone"
                if onset is not None
                else "onset check off: the lag rests on correlation alone"
            )
    pick = chosen if chosen is not None else best
    i = pick[3]
    val = pick[1] * rv
    off = 0.0
    if 0 < i < r.size - 1 and valid[i - 1] and valid[i + 1]:
        ym1, y0, yp1 = val[i - 1], val[i], val[i + 1]
        den = ym1 - 2 * y0 + yp1
        if den < 0:
            off = float(np.clip(0.5 * (ym1 - yp1) / den, -0.5, 0.5))
    lag = float(lags[i] + off / fs)
    comp = [c for c in cands if c is not pick]
    sec = comp[0] if comp else (math.nan, 0, 0.0, -1, False)
    ol = onset_lags.get(pick[1], math.nan)
    agree = math.isfinite(ol) and abs(lag - ol) <= tol
    pr = float(pick[2] / sec[2]) if sec[2] > 0 else math.inf
    if chosen is None:
        confidence = "none"
        warnings.append(f"ambiguous: {reason}")
    elif agree and pr >= min_ratio and pick[2] >= 0.9:
        confidence = "high"
    elif agree or (pr >= min_ratio and pick[2] >= 0.9):
        confidence = "medium"
    else:
        confidence = "low"
    result = Alignment(
        lag=lag,
        sign=int(pick[1]),
        correlation=float(pick[2]),
        peak_ratio=pr,
        second_lag=float(sec[0]),
        second_sign=int(sec[1]),
        second_correlation=float(sec[2]),
        method=method,
        ambiguous=chosen is None,
        reason=reason,
        onset_lag=float(ol),
        onset_agreement=abs(lag - ol) if math.isfinite(ol) else math.nan,
        rate=fs,
        window=(lo, hi),
        overlap=float(cnt[i] / fs),
        candidates=[(c[0], c[1], c[2]) for c in cands],
        onset_tolerance=tol,
        confidence=confidence,
        window_excludes_peak=math.isfinite(outside[0]),
        warnings=warnings,
    )
    if result.ambiguous and on_ambiguous == "raise":
        raise AlignmentError(
            f"ambiguous alignment: {reason} (best {best[0]:+.3f} s r={best[2]:.3f}, "
            f"next {second[0]:+.3f} s r={second[2]:.3f})",
            result,
        )
    return result


@dataclass
class PairedSeries:
    """Two aligned streams on the reference's sample times.

    Attributes
    ----------
    t : ndarray
        Reference sample times, s (reference clock), within the overlap.
    x : ndarray
        Reference values at ``t``.
    y : ndarray
        The other stream interpolated (linearly) at ``t - lag``; multiplied by ``sign`` if
        requested.
    n_dropped : int
        Reference samples left out (outside the overlap, in a gap, or non-finite).
    """

    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    n_dropped: int


def pair(
    ref: Recording | tuple,
    other: Recording | tuple,
    alignment: Alignment,
    *,
    apply_sign: bool = False,
    max_gap: float | None = None,
) -> PairedSeries:
    """Put ``other`` on the reference's sample times using an :class:`Alignment`.

    Parameters
    ----------
    ref, other : Recording or (t, x)
        The two streams given to :func:`align`.
    alignment : Alignment
        Its result.
    apply_sign : bool, default False
        Multiply ``other`` by ``alignment.sign`` (so it rises with the reference).
    max_gap : float, optional
        Reference times falling in a gap of ``other`` longer than this (s) are dropped
        (default 5 median intervals of ``other``).

    Returns
    -------
    PairedSeries
    """
    a = _as_recording(ref, "ref")
    b = _as_recording(other, "other")
    tb = b.t + alignment.lag
    okb = np.isfinite(b.x)
    tbo, xbo = tb[okb], b.x[okb]
    y = np.interp(a.t, tbo, xbo, left=np.nan, right=np.nan)
    gap = 5.0 * float(np.median(np.diff(tbo))) if max_gap is None else max_gap
    j = np.clip(np.searchsorted(tbo, a.t, side="right") - 1, 0, tbo.size - 2)
    y[(tbo[j + 1] - tbo[j]) > gap] = np.nan
    if apply_sign:
        y = alignment.sign * y
    ok = np.isfinite(y) & np.isfinite(a.x)
    return PairedSeries(t=a.t[ok], x=a.x[ok], y=y[ok], n_dropped=int(a.t.size - ok.sum()))


def refine_lag(
    ref: Recording | tuple,
    other: Recording | tuple,
    alignment: Alignment,
    *,
    order: int = 2,
    span: float | None = None,
) -> Alignment:
    """Refine a lag by maximising the R² of a calibration fit instead of a linear correlation.

    The Pearson correlation of :func:`align` is linear; a capacitance-displacement relation
    is not, and with rise and fall at different speeds its best linear match can sit a few
    samples away from the lag at which a calibration curve fits best. This searches
    ``alignment.lag +- span`` (golden section) for the lag that maximises the R² of an
    ordinary least-squares polynomial of ``order`` of ``other`` on ``ref``.

    Parameters
    ----------
    ref, other : Recording or (t, x)
        The streams given to :func:`align`.
    alignment : Alignment
        Its (unambiguous) result.
    order : int, default 2
        Polynomial order of the fit scored (2: the paper's calibration).
    span : float, optional
        Half-width of the search, s; default 25 grid intervals (``25 / alignment.rate``),
        well inside a period so the periodic choice made by :func:`align` stands.

    Returns
    -------
    Alignment
        A copy with the refined ``lag``, ``method`` suffixed ``"+fit"``, ``fit_r2`` set and
        ``correlation_lag`` keeping the lag found by correlation.

    Notes
    -----
    The clock offset and any lag of the sensor behind the motion cannot be told apart from
    two recordings with independent clocks: refining absorbs the latter into the former,
    so a phase lag measured afterwards between estimate and truth is zero by construction.
    """
    if alignment.ambiguous:
        raise AlignmentError("refusing to refine an ambiguous alignment", alignment)
    a = _as_recording(ref, "ref")
    b = _as_recording(other, "other")
    h = 25.0 / alignment.rate if span is None else float(span)
    if not h > 0:
        raise SelfsenseError(f"span = {span} must be > 0 (s)")
    okb = np.isfinite(b.x)
    tb, xb = b.t[okb], b.x[okb]
    c, s = 0.5 * (np.nanmax(a.x) + np.nanmin(a.x)), 0.5 * (np.nanmax(a.x) - np.nanmin(a.x))

    def score(lag: float) -> float:
        y = np.interp(a.t, tb + lag, xb, left=np.nan, right=np.nan)
        ok = np.isfinite(y) & np.isfinite(a.x)
        u = (a.x[ok] - c) / s
        v = np.vander(u, order + 1)
        coef, *_ = np.linalg.lstsq(v, y[ok], rcond=None)
        r = y[ok] - v @ coef
        return 1.0 - float(np.dot(r, r)) / float(np.sum((y[ok] - y[ok].mean()) ** 2))

    lo, hi = alignment.lag - h, alignment.lag + h
    g = (math.sqrt(5) - 1) / 2
    c1, c2 = hi - g * (hi - lo), lo + g * (hi - lo)
    f1, f2 = score(c1), score(c2)
    while hi - lo > 1e-4 / alignment.rate:
        if f1 > f2:
            hi, c2, f2 = c2, c1, f1
            c1 = hi - g * (hi - lo)
            f1 = score(c1)
        else:
            lo, c1, f1 = c1, c2, f2
            c2 = lo + g * (hi - lo)
            f2 = score(c2)
    lag = 0.5 * (lo + hi)
    return replace(
        alignment,
        lag=float(lag),
        method=alignment.method + "+fit",
        fit_r2=score(lag),
        correlation_lag=alignment.correlation_lag,
        onset_agreement=abs(lag - alignment.onset_lag)
        if math.isfinite(alignment.onset_lag)
        else math.nan,
    )
