"""Noise bound on the capacitance estimate, its sensitivities, and component choice.

* :func:`window_variance_factor` and :func:`phasor_sigma`: the noise of one detector
  phasor for white sample noise and a given window.
* :func:`noise_bound`: the Cramer-Rao bound on ``std(Ca)`` for white ADC noise (plus
  quantisation, ``LSB/sqrt(12)``), sensing amplitude, window and circuit, and the
  standard deviation the windowed estimator actually reaches (the bound times the
  window's variance factor). The phasor covariance is propagated through the solve's
  Jacobian (central finite differences of :func:`selfsense.solve_capacitance`).
* :func:`sensitivity`: ``dCa/d|Vm|`` and ``dCa/d(arg Vm)``: what an amplitude or phase
  error of the measurement chain costs.
* :func:`design`: for a transducer's capacitance range and a supply, recommends Rm and
  checks Ct and the ADC range (clipping margin, range used).

The derivation is in ``docs/noise-bound.md``. SI units: F, ohm, V, Hz, rad.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from selfsense._core import Board
from selfsense.board import fill, require
from selfsense.chain import Chain
from selfsense.circuit import Circuit, Supply
from selfsense.solve import forward, solve_capacitance

__all__ = [
    "Design",
    "NoiseBound",
    "Sensitivity",
    "ca_gradient",
    "design",
    "noise_bound",
    "phasor_sigma",
    "sensitivity",
    "window_variance_factor",
]

#: Default Rm candidates: the E12 series over 1 kohm ... 10 Mohm.
E12 = (1.0, 1.2, 1.5, 1.8, 2.2, 2.7, 3.3, 3.9, 4.7, 5.6, 6.8, 8.2)
RM_CANDIDATES = tuple(m * 10.0**d for d in range(3, 7) for m in E12) + (1e7,)


def window_variance_factor(window: Any = "rect", n: int = 1000) -> float:
    """``N sum(w^2) / sum(w)^2``: the single-bin estimator's variance relative to the
    rectangular window (its equivalent noise bandwidth in bins).

    Parameters
    ----------
    window : str, tuple or array_like
        As :class:`selfsense.PhaseDetector` (``"rect"``, ``"hann"``, ...).
    n : int
        Window length ``N``, samples.

    Returns
    -------
    float
        1 for ``"rect"``, 1.5 for ``"hann"``, about 1.36 for ``"hamming"``, 1.73 for
        ``"blackman"``, 3.77 for ``"flattop"``.
    """
    n = int(n)
    if isinstance(window, (str, tuple)):
        return _variance_factor(window, n)
    return _factor(_window_weights(window, n))


def _factor(w: np.ndarray) -> float:
    return float(w.size * np.sum(w * w) / np.sum(w) ** 2)


@functools.lru_cache(maxsize=64)
def _variance_factor(window: str | tuple, n: int) -> float:
    return _factor(_window_weights(window, n))


def _window_weights(window: Any, n: int) -> np.ndarray:
    """The detector's window weights (up to a common scale), as the detector builds them
    (:func:`selfsense.reference.demod.window_weights`, its pure-Python twin; explicit
    weights as given). The detector's DC removal leaves a pure tone's phasor as it is; it
    adds a little noise only where the window's transform at the DC spacing is not small
    (windows of a few cycles), which this factor does not include."""
    from selfsense.reference.demod import window_weights

    w = np.asarray(window_weights(window, n), dtype=float)
    return w / np.max(np.abs(w))


def phasor_sigma(noise_rms: float, window_length: int, window: Any = "rect") -> float:
    """Standard deviation of a detector phasor for white sample noise.

    ``X = (2/sum w) sum w[n] x[n] exp(-j w n)`` with ``x`` carrying white noise of
    standard deviation ``noise_rms`` gives ``E|dX|^2 = 4 noise_rms^2 sum(w^2)/sum(w)^2``,
    split evenly between the real and imaginary parts (for a tone away from 0 and
    Nyquist). For ``"rect"`` this is the Cramer-Rao bound ``4 sigma^2 / N`` of a
    sinusoid's complex amplitude at known frequency.

    Parameters
    ----------
    noise_rms : float
        Sample noise, in the units of the samples (V or codes), rms.
    window_length : int
        ``N``, samples.
    window : str, tuple or array_like
        Window.

    Returns
    -------
    float
        ``sqrt(E|dX|^2)``, same units as ``noise_rms``.
    """
    n = int(window_length)
    return 2.0 * float(noise_rms) * math.sqrt(window_variance_factor(window, n) / n)


def ca_gradient(
    vnet: Any,
    vm: Any,
    circuit: Circuit,
    supply: Supply,
    f: float,
    method: str = "phasor",
    rel_step: float = 1e-6,
) -> np.ndarray:
    """Partial derivatives of the solved ``Ca`` with respect to the measured phasors.

    Central finite differences of :func:`selfsense.solve_capacitance` (step
    ``rel_step * |V|``; truncation error ``~rel_step^2``).

    Parameters
    ----------
    vnet, vm : complex or array_like of complex
        Operating-point phasors, V (broadcast).
    circuit, supply : Circuit, Supply
        Network.
    f : float
        Sensing frequency, Hz.
    method : str, default "phasor"
        Solver to differentiate.
    rel_step : float, default 1e-6
        Relative finite-difference step.

    Returns
    -------
    ndarray of float64, shape (..., 4)
        ``dCa/dRe(vnet), dCa/dIm(vnet), dCa/dRe(vm), dCa/dIm(vm)``, F/V.
    """
    a, b = np.broadcast_arrays(np.asarray(vnet, np.complex128), np.asarray(vm, np.complex128))
    a = np.atleast_1d(a)
    b = np.atleast_1d(b)
    out = np.empty(a.shape + (4,))

    def ca(x, y):
        return solve_capacitance(x, y, circuit, supply, float(f), method=method)

    for i, (which, d) in enumerate((("n", 1), ("n", 1j), ("m", 1), ("m", 1j))):
        h = rel_step * (np.abs(a) if which == "n" else np.abs(b))
        if which == "n":
            out[..., i] = (ca(a + h * d, b) - ca(a - h * d, b)) / (2 * h)
        else:
            out[..., i] = (ca(a, b + h * d) - ca(a, b - h * d)) / (2 * h)
    return out


@dataclass(frozen=True)
class Sensitivity:
    """What amplitude and phase errors of ``Vm`` cost (arrays shaped like ``ca``).

    Attributes
    ----------
    d_amplitude : ndarray
        ``dCa/d|Vm|``, F/V.
    d_phase : ndarray
        ``dCa/d(arg Vm)``, F/rad.
    relative_amplitude : ndarray
        ``(|Vm|/Ca) dCa/d|Vm|``: relative Ca error per relative amplitude error.
    relative_phase : ndarray
        ``(1/Ca) dCa/d(arg Vm)``: relative Ca error per radian of phase error (multiply by
        ``pi/180`` for per degree).
    vm : ndarray of complex
        The operating point's ``Vm``, V.
    """

    d_amplitude: np.ndarray
    d_phase: np.ndarray
    relative_amplitude: np.ndarray
    relative_phase: np.ndarray
    vm: np.ndarray


def sensitivity(
    ca: Any, circuit: Circuit, supply: Supply, f: float, vnet: complex = 1.0, method: str = "phasor"
) -> Sensitivity:
    """Sensitivity of the solved ``Ca`` to amplitude and phase errors of ``Vm``.

    Parameters
    ----------
    ca : array_like of float
        Operating point(s), F.
    circuit, supply : Circuit, Supply
        Network.
    f : float
        Sensing frequency, Hz.
    vnet : complex
        Sine-generator phasor, V.
    method : str
        Solver whose sensitivity is wanted.

    Returns
    -------
    Sensitivity

    Examples
    --------
    A 1 degree phase error of the seed chain left in (the 10 kHz low-pass gives 8.1) costs:

    >>> from selfsense import Circuit, Supply
    >>> s = sensitivity(470e-12, Circuit.authors_board(), Supply.authors_firmware(), 1e3, 12.0)
    >>> abs(float(s.relative_phase[0])) * math.pi / 180 > 0.001
    True
    """
    c = np.atleast_1d(np.asarray(ca, dtype=np.float64))
    vm = np.asarray(forward(c, circuit, supply, float(f), complex(vnet)).vm)
    g = ca_gradient(complex(vnet), vm, circuit, supply, f, method)
    # d/d|Vm| along Vm/|Vm|; d/d(arg) along j Vm.
    u = vm / np.abs(vm)
    d_amp = g[..., 2] * u.real + g[..., 3] * u.imag
    jv = 1j * vm
    d_ph = g[..., 2] * jv.real + g[..., 3] * jv.imag
    return Sensitivity(d_amp, d_ph, d_amp * np.abs(vm) / c, d_ph / c, vm)


@dataclass(frozen=True)
class NoiseBound:
    """Result of :func:`noise_bound` (arrays shaped like ``ca``).

    Attributes
    ----------
    std_ca : ndarray
        Standard deviation of ``Ca`` the windowed single-bin estimator reaches, F
        (``crb_ca * sqrt(variance_factor)``).
    crb_ca : ndarray
        Cramer-Rao bound on ``std(Ca)`` (any unbiased estimator from the same samples;
        reached by the rectangular window with an integer number of cycles), F.
    relative_std : ndarray
        ``std_ca / ca``.
    sigma_vnet, sigma_vm : float
        Standard deviation of the de-embedded phasors, V (``E|dV|^2 = sigma^2``).
    variance_factor : float
        ``N sum(w^2)/sum(w)^2`` of the window.
    sample_sigma : tuple of float
        Per-sample noise at the ADC pin used for (Vnet, Vm), V rms (white plus
        quantisation).
    update_rate : float or None
        Estimates per second, ``fs / N`` (when ``fs`` is known).
    """

    std_ca: np.ndarray
    crb_ca: np.ndarray
    relative_std: np.ndarray
    sigma_vnet: float
    sigma_vm: float
    variance_factor: float
    sample_sigma: tuple
    update_rate: float | None


def _channel_sigma(
    noise_rms: float, chain: Chain | None, quantization: bool, f: float
) -> tuple[float, float]:
    """(per-sample pin noise, factor from pin phasor to chain-input phasor)."""
    if chain is None:
        return float(noise_rms), 1.0
    s2 = float(noise_rms) ** 2 + (chain.adc.quantization_sigma**2 if quantization else 0.0)
    return math.sqrt(s2), 1.0 / abs(chain.response(float(f)))


def noise_bound(
    ca: Any,
    circuit: Circuit | None = None,
    supply: Supply | None = None,
    f: float | None = None,
    vnet: complex | None = None,
    *,
    window_length: int | None = None,
    noise_rms: float = 0.0,
    window: Any = "rect",
    chain_vm: Chain | None = None,
    chain_vnet: Chain | None = None,
    vnet_measured: bool = True,
    quantization: bool = True,
    fs: float | None = None,
    method: str = "phasor",
    board: Any = None,
) -> NoiseBound:
    """Cramer-Rao bound on the capacitance estimate's standard deviation.

    Model: both channels (``Vnet`` and ``Vm``) are sampled with independent white noise
    of ``noise_rms`` (V rms per sample at the ADC pin, or at the chain input when no
    chain is given) plus, with a chain, the quantisation noise ``LSB/sqrt(12)`` (valid
    when the signal and noise span several LSBs). Each channel's phasor then has
    ``E|dV|^2 = 4 s^2 sum(w^2)/sum(w)^2 / |H(f)|^2`` (:func:`phasor_sigma`, de-embedded by
    the chain response ``H``); the covariance is propagated through the solve's Jacobian
    (:func:`ca_gradient`):
    ``var(Ca) = sigma_vnet^2/2 |grad_vnet Ca|^2 + sigma_vm^2/2 |grad_vm Ca|^2``.

    Parameters
    ----------
    ca : array_like of float
        Transducer capacitance(s), F.
    circuit, supply : Circuit, Supply, optional
        Network (``circuit.rs``/``rp`` enter the forward model); default the board's.
    f : float, optional
        Sensing frequency, Hz; default ``board.f``.
    vnet : complex, optional
        Sensing amplitude (phasor of the sine generator), V; default ``board.amplitude``.
    window_length : int, optional
        ``N``, samples per estimate; default (with a board) ten sensing cycles,
        ``round(10 fs / f)``.
    noise_rms : float, default 0
        White noise per sample, V rms (at the ADC pin with a chain).
    window : str, tuple or array_like, default "rect"
        Detector window.
    chain_vm, chain_vnet : Chain, optional
        Chains of the two channels (default: the board's ``vm`` and ``vnet``; without a
        board ``chain_vnet`` defaults to ``chain_vm``).
    vnet_measured : bool, default True
        ``False`` when ``Vnet`` is known exactly (not sampled): its term is dropped.
    quantization : bool, default True
        Add ``LSB/sqrt(12)`` (only with a chain).
    fs : float, optional
        Sample rate, Hz (for ``update_rate``); default ``board.fs``.
    method : str, default "phasor"
        Solver whose Jacobian is used.
    board : Board, str, path-like or mapping, optional
        The set-up (:func:`selfsense.board.resolve`): its circuit, supply, tone, chains
        and sample rate are the defaults of the arguments above; explicit ones override.

    Returns
    -------
    NoiseBound

    Raises
    ------
    ValueError
        ``window_length < 2`` or negative ``noise_rms``;
        :class:`~selfsense.errors.ParameterError` when a needed argument is missing and
        there is no board.
    """
    circuit, supply, f, vnet, fs, chain_vm, chain_vnet, window_length = fill(
        board,
        circuit=circuit,
        supply=supply,
        f=f,
        vnet=vnet,
        fs=fs,
        chain_vm=chain_vm,
        chain_vnet=chain_vnet,
        window_length=window_length,
    ).values()
    require("noise_bound", circuit=circuit, supply=supply, f=f, vnet=vnet)
    require("noise_bound", window_length=window_length)
    assert circuit is not None and supply is not None and f is not None and vnet is not None
    assert window_length is not None  # (for the type checker: require raised otherwise)
    n = int(window_length)
    if n < 2:
        raise ValueError(f"window_length = {n} is out of range: requires window_length >= 2")
    if not (noise_rms >= 0 and math.isfinite(noise_rms)):
        raise ValueError(f"noise_rms = {noise_rms} is out of range: requires 0 <= noise_rms < inf")
    cvn = chain_vnet if chain_vnet is not None else chain_vm
    s_m, k_m = _channel_sigma(noise_rms, chain_vm, quantization, f)
    s_n, k_n = _channel_sigma(noise_rms, cvn, quantization, f)
    factor = window_variance_factor(window, n)
    sig_m = phasor_sigma(s_m, n, window) * k_m
    sig_n = (phasor_sigma(s_n, n, window) * k_n) if vnet_measured else 0.0
    c = np.atleast_1d(np.asarray(ca, dtype=np.float64))
    vm = np.asarray(forward(c, circuit, supply, float(f), complex(vnet)).vm)
    g = ca_gradient(complex(vnet), vm, circuit, supply, f, method)
    var = sig_n**2 / 2 * (g[..., 0] ** 2 + g[..., 1] ** 2) + sig_m**2 / 2 * (
        g[..., 2] ** 2 + g[..., 3] ** 2
    )
    std = np.sqrt(var)
    return NoiseBound(
        std,
        std / math.sqrt(factor),
        std / c,
        sig_n,
        sig_m,
        factor,
        (s_n, s_m),
        None if fs is None else float(fs) / n,
    )


@dataclass(frozen=True)
class Design:
    """Result of :func:`design`.

    Attributes
    ----------
    rm : float
        Recommended measuring resistor, ohm.
    candidates : ndarray
        Rm values tried, ohm.
    worst_relative_std : ndarray
        Per candidate: the largest ``std(Ca)/Ca`` over the capacitance range.
    worst_sensitivity : ndarray
        Per candidate: the smallest ``|d ln Vm / d ln Ca|`` over the range (how far the
        measured phasor moves per relative capacitance change).
    criterion : str
        ``"bound"`` or ``"sensitivity"``.
    ca_grid : ndarray
        Capacitances evaluated, F.
    relative_std : ndarray
        ``std(Ca)/Ca`` over ``ca_grid`` at the recommended Rm.
    transducer_current_fraction : float
        ``min |Ia|/|Im|`` over the range at the recommended Rm: the share of the
        measured current that flows through the transducer rather than Ct.
    pin_range : tuple of float or None
        Lowest and highest ADC-pin voltage of the Vm channel over the range, V.
    clip_margin : float or None
        Smallest distance from the pin range to the ADC limits, as a fraction of the span
        (negative: clipping).
    range_used : float or None
        Largest peak-to-peak pin swing as a fraction of the ADC span.
    suggested_gain : float or None
        Amplifier gain that would make the largest Vm swing use 80 % of the ADC span.
    warnings : list of str
        Findings that need the designer's attention.
    update_rate : float or None
        Estimates per second, ``fs / window_length`` (when ``fs`` is known, e.g. from the
        board).
    """

    rm: float
    candidates: np.ndarray
    worst_relative_std: np.ndarray
    worst_sensitivity: np.ndarray
    criterion: str
    ca_grid: np.ndarray
    relative_std: np.ndarray
    transducer_current_fraction: float
    pin_range: tuple | None
    clip_margin: float | None
    range_used: float | None
    suggested_gain: float | None
    warnings: list = field(default_factory=list)
    update_rate: float | None = None


def design(
    ca_range: tuple[float, float],
    supply: Supply | None = None,
    *,
    f: float | None = None,
    vnet: float | None = None,
    window_length: int | None = None,
    ct: float | None = None,
    rs: float | None = None,
    noise_rms: float = 1e-3,
    window: Any = "rect",
    chain: Chain | None = None,
    rm_candidates: Any = None,
    criterion: str = "bound",
    n_ca: int = 9,
    clip_margin: float = 0.05,
    chain_vnet: Chain | None = None,
    fs: float | None = None,
    board: Any = None,
) -> Design:
    """Recommend Rm for a transducer's capacitance range and check Ct and the ADC range.

    For every candidate Rm the noise bound (:func:`noise_bound`) is evaluated over
    ``n_ca`` log-spaced capacitances in ``ca_range``; the recommendation minimises the
    worst-case relative standard deviation (``criterion="bound"``) or maximises the
    worst-case sensitivity ``|d ln Vm / d ln Ca|`` (``"sensitivity"``; noise-model free).
    Then, at the recommended Rm:

    * Ct: the share ``|Ia|/|Im|`` of the measured current that reaches the transducer;
      below 0.2 Ct shunts most of the signal (warning);
    * ADC (with ``chain``): the Vm channel's pin range against ``[v_min, v_max]``
      (clipping margin below ``clip_margin`` of the span: warning) and the fraction of the
      span used (below 10 %: warning, with the gain that would use 80 %).

    Parameters
    ----------
    ca_range : (float, float)
        Smallest and largest transducer capacitance, F.
    supply : Supply, optional
        HV supply model (default ``board.supply``; needed without a board).
    f : float, optional
        Sensing frequency, Hz (default ``board.f``).
    vnet : float, optional
        Sensing amplitude, V (default ``board.amplitude``).
    window_length : int, optional
        Samples per estimate (default, with a board: ten sensing cycles).
    ct : float, optional
        Transient-suppression capacitor, F (default ``board.circuit.ct``, else 220 pF).
    rs : float, optional
        Electrode resistance, ohm (default ``board.circuit.rs``, else 0).
    noise_rms : float, default 1 mV
        White noise per sample (at the ADC pin with a chain), V rms.
    window : str, default "rect"
        Detector window.
    chain : Chain, optional
        Measurement chain of the Vm channel (enables quantisation and the ADC checks), and
        of the Vnet channel unless ``chain_vnet`` is given (default ``board.vm``).
    rm_candidates : array_like, optional
        Rm values to try, ohm (default: E12 over 1 kohm ... 10 Mohm).
    criterion : {"bound", "sensitivity"}
        What to optimise.
    n_ca : int, default 9
        Capacitances evaluated across the range.
    clip_margin : float, default 0.05
        Required distance from the ADC limits, fraction of the span.
    chain_vnet : Chain, optional
        Measurement chain of the Vnet channel (default ``board.vnet``, else ``chain``).
    fs : float, optional
        Sample rate, Hz, for ``update_rate`` (default ``board.fs``).
    board : Board, str, path-like or mapping, optional
        The set-up (:func:`selfsense.board.resolve`): its supply, tone, Ct, Rs, chains and
        sample rate are the defaults of the arguments above; explicit ones override. Rm is
        what is chosen, so the board's is not used.

    Returns
    -------
    Design

    Raises
    ------
    ValueError
        An empty or non-positive range, or an unknown criterion;
        :class:`~selfsense.errors.ParameterError` when a needed argument is missing and
        there is no board.
    """
    supply, f, vnet, ct, rs, fs, chain, chain_vnet, window_length = fill(
        board,
        supply=supply,
        f=f,
        vnet=vnet,
        ct=ct,
        rs=rs,
        fs=fs,
        chain=chain,
        chain_vnet=chain_vnet,
        window_length=window_length,
    ).values()
    require("design", supply=supply, f=f, vnet=vnet, window_length=window_length)
    assert supply is not None and f is not None and vnet is not None
    assert window_length is not None  # (for the type checker: require raised otherwise)
    ct = Board.seed().circuit.ct if ct is None else float(ct)  # the seed board's
    rs = 0.0 if rs is None else float(rs)
    lo, hi = float(ca_range[0]), float(ca_range[1])
    if not (0 < lo <= hi < math.inf):
        raise ValueError(f"ca_range = {ca_range} is out of range: requires 0 < min <= max < inf")
    if criterion not in ("bound", "sensitivity"):
        raise ValueError(f"criterion must be 'bound' or 'sensitivity', got {criterion!r}")
    cands = np.asarray(RM_CANDIDATES if rm_candidates is None else rm_candidates, dtype=np.float64)
    grid = np.geomspace(lo, hi, int(n_ca)) if hi > lo else np.array([lo])
    worst_std = np.empty(cands.size)
    worst_sens = np.empty(cands.size)

    def bound(circ: Circuit) -> NoiseBound:
        return noise_bound(
            grid,
            circ,
            supply,
            f,
            vnet,
            window_length=window_length,
            noise_rms=noise_rms,
            window=window,
            chain_vm=chain,
            chain_vnet=chain_vnet,
        )

    for i, rm in enumerate(cands):
        circ = Circuit(rm=float(rm), ct=ct, rs=rs)
        with np.errstate(invalid="ignore", divide="ignore"):
            b = bound(circ)
        rel = b.relative_std
        worst_std[i] = np.inf if not np.all(np.isfinite(rel)) else rel.max()
        h = 1e-4
        vp = forward(grid * (1 + h), circ, supply, f, vnet).vm
        vq = forward(grid * (1 - h), circ, supply, f, vnet).vm
        v0 = forward(grid, circ, supply, f, vnet).vm
        worst_sens[i] = np.min(np.abs((vp - vq) / (2 * h * v0)))
    best = int(np.argmin(worst_std) if criterion == "bound" else np.argmax(worst_sens))
    rm = float(cands[best])
    circ = Circuit(rm=rm, ct=ct, rs=rs)
    b = bound(circ)
    r = forward(grid, circ, supply, f, vnet)
    frac = float(np.min(np.abs(r.ia) / np.abs(r.im)))
    warnings = []
    if best in (0, cands.size - 1):
        warnings.append(
            f"the recommended Rm = {rm:g} ohm is at the end of the candidate list: widen it"
        )
    if frac < 0.2:
        warnings.append(
            f"Ct = {ct:g} F carries most of the measured current (only {frac:.0%} reaches the "
            "transducer at the smallest Ca): reduce Ct or raise f"
        )
    pin = margin = used = gain = None
    if chain is not None:
        amp = abs(chain.response(f)) * np.abs(r.vm)
        pin = (float(chain.offset - amp.max()), float(chain.offset + amp.max()))
        span = chain.adc.v_max - chain.adc.v_min
        margin = float(min(pin[0] - chain.adc.v_min, chain.adc.v_max - pin[1]) / span)
        used = float(2 * amp.max() / span)
        gain = float(chain.gain * 0.8 / used)
        if margin < clip_margin:
            warnings.append(
                f"the Vm channel comes within {margin:.1%} of the ADC limits (clipping below 0): "
                f"lower the gain or the sensing amplitude"
            )
        if used < 0.1:
            warnings.append(
                f"the Vm channel uses only {used:.1%} of the ADC span: an amplifier gain of about "
                f"{gain:.3g} would use 80 % (quantisation then matters less)"
            )
    return Design(
        rm,
        cands,
        worst_std,
        worst_sens,
        criterion,
        grid,
        b.relative_std,
        frac,
        pin,
        margin,
        used,
        gain,
        warnings,
        None if fs is None else float(fs) / int(window_length),
    )
