"""Capacitance solves and the exact forward model of the sensing network.

* :func:`forward`: for given transducer capacitances, the steady-state phasors of every
  branch (what the board would measure).
* :func:`solve_capacitance`: from measured phasors ``vnet`` and ``vm`` back to ``Ca``,
  by one of four methods (see ``docs/a1-derivation.md``):

  ``"phasor"`` (default)
      complex inversion of the network; exact.
  ``"a1_exact"``
      the paper's Appendix-A1 chain of triangles, corrected and exact, in real arithmetic.
  ``"a1"``
      A1 with eqs. A1-3 and A1-7 corrected; A1-10/14 (supply magnitudes in parallel) and
      A1-18 as printed: the method the authors ran.
  ``"a1_printed"``
      eqs. A1-1 ... A1-19 exactly as printed (to reproduce the paper's error).

* :func:`solve_condition`: how many digits a solve can keep for a given operating point.

The kernels are in the Rust core; this module only shapes arrays. SI units throughout.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

import selfsense._core as _core
from selfsense._arrays import as_array, broadcast_shapes
from selfsense.circuit import Circuit, Supply
from selfsense.errors import ParameterTypeError

__all__ = [
    "METHODS",
    "SolveStatus",
    "Solution",
    "ForwardResult",
    "forward",
    "forward_codes",
    "solve_capacitance",
    "solve_condition",
]

METHODS = ("phasor", "a1_exact", "a1", "a1_printed")

SolveStatus = enum.IntEnum(  # type: ignore[misc]  # members named by the core at import
    "SolveStatus", [(n, i) for i, n in enumerate(_core.solve_status_names())]
)
SolveStatus.__doc__ = """Per-element outcome of :func:`solve_capacitance` (``full=True``).

OK (0) solved; NOT_FINITE (1) ``vnet`` or ``vm`` is NaN/inf; NO_SIGNAL (2) ``vnet == 0``;
VM_NOT_BELOW_VNET (3) ``|vm| >= |vnet|``; ZERO_CURRENT (4) ``vm == 0`` or the transducer
current is zero; NOT_CAPACITIVE (5) the recovered transducer is not a positive capacitance;
ASIN_DOMAIN (6) / SQRT_DOMAIN (7) an arcsine / square-root argument of the A1 chain is out
of its domain. Every status but OK comes with NaN outputs.
"""


@dataclass(frozen=True)
class Solution:
    """Result of :func:`solve_capacitance` with ``full=True`` (arrays of the broadcast shape,
    or floats in scalar mode).

    Attributes
    ----------
    ca : ndarray of float64
        Transducer capacitance Ca, F.
    rs : ndarray of float64
        Electrode resistance Rs, ohm: estimated by ``"phasor"`` (``estimate="rs"``) and
        ``"a1_exact"``; the circuit's ``rs`` otherwise. Noise can make an estimate slightly
        negative when Rs is near 0.
    rp : ndarray of float64
        Dielectric parallel resistance Rp, ohm: estimated by ``"phasor"`` with
        ``estimate="rp"`` (negative values mean noise around a lossless dielectric);
        ``inf`` otherwise.
    tan_delta : ndarray of float64
        Loss tangent ``1/(w Ca Rp)``, dimensionless (0 for the lossless methods).
    status : ndarray of uint8
        :class:`SolveStatus` codes; outputs are NaN wherever ``status != 0``.
    """

    ca: Any
    rs: Any
    rp: Any
    tan_delta: Any
    status: Any


@dataclass(frozen=True)
class ForwardResult:
    """Steady-state phasors of the network (complex128 arrays shaped like ``ca``).

    Attributes
    ----------
    vm : ndarray
        Voltage across Rm, V (what the board measures with ``vnet``).
    vj : ndarray
        Junction voltage (across Ct), V.
    im : ndarray
        Current through Rm, A.
    it : ndarray
        Current through Ct, A.
    ia : ndarray
        Current through the transducer and the supply, A.
    va : ndarray
        Voltage across the transducer, V.
    vo : ndarray
        Sensing-frequency voltage at the supply output, V.
    vm_hv : ndarray
        The HV side's transfer into the network: Vm per volt of the HV source at ``f``
        (V/V; the source in series with the supply's output network, as the simulator
        models it), independent of ``vnet``.
    """

    vm: np.ndarray
    vj: np.ndarray
    im: np.ndarray
    it: np.ndarray
    ia: np.ndarray
    va: np.ndarray
    vo: np.ndarray
    vm_hv: np.ndarray


def forward(
    ca: Any, circuit: Circuit, supply: Supply, f: float, vnet: complex = 1.0
) -> ForwardResult:
    """Exact steady-state phasors of the network for each transducer capacitance.

    Parameters
    ----------
    ca : array_like of float
        Transducer capacitance(s) Ca, F, each ``> 0`` and finite.
    circuit : Circuit
        Board and transducer (Rm, Ct, Rs, Rp; a finite ``rp`` is included).
    supply : Supply
        HV supply small-signal model.
    f : float
        Sensing frequency, Hz.
    vnet : complex, default 1.0
        Sine-generator phasor (amplitude and phase), V.

    Returns
    -------
    ForwardResult
        Phasors (V, A) shaped like ``ca``.

    Raises
    ------
    SelfsenseError
        (a ValueError) naming ``ca``, ``f``, ``vnet`` or a circuit/supply field; ``vnet``
        also when ``|vnet| / rm`` is beyond the float64 range (the currents are bounded by
        it and could not be represented), ``f`` when ``2 pi f`` is.

    Notes
    -----
    The network is evaluated in extended exponent range: for every accepted network and
    capacitance the phasors are finite (tiny ones may round to zero), voltages at most
    ``|vnet|`` and currents at most ``|vnet| / rm``, however extreme the fields.

    Examples
    --------
    >>> from selfsense import Circuit, Supply, forward
    >>> r = forward([200e-12, 400e-12], Circuit.authors_board(), Supply.authors_matlab(), 1e3, 12.0)
    >>> r.vm.shape
    (2,)
    """
    a = as_array("ca", ca, np.float64)
    flat = np.ascontiguousarray(a.reshape(-1))
    try:
        v = complex(vnet)
    except (TypeError, ValueError):
        raise ParameterTypeError(
            f"vnet: expected a complex number (the generator's phasor, V), got "
            f"{type(vnet).__name__}",
            parameter="vnet",
        ) from None
    try:
        fv = float(f)
    except (TypeError, ValueError):
        raise ParameterTypeError(
            f"f: expected a real number (Hz), got {type(f).__name__}", parameter="f"
        ) from None
    outs = _core.forward(flat, circuit, supply, fv, (v.real, v.imag))
    return ForwardResult(*(o.reshape(a.shape) for o in outs))


def forward_codes(
    ca: Any,
    circuit: Circuit,
    supply: Supply,
    f: float,
    fs: float,
    window_length: int,
    vnet: float = 12.0,
    codes_per_volt: float = 1000.0,
    noise: float = 0.0,
    seed: int = 0,
) -> np.ndarray:
    """ADC codes of the network's steady state, one window per capacitance: test vectors
    whose Ca is known exactly.

    Window ``k`` holds ``window_length`` samples of ``(Vnet, Vm)`` at Ca = ``ca[k]``, from
    :func:`forward`, with the tone's phase running on across windows (sample index from
    the start of the vector), times ``codes_per_volt``, plus Gaussian noise of ``noise``
    codes rms, rounded to int16. There is no chain: the codes are the network's volts
    (the solve takes the two channels' ratio, so any common scale reads the same Ca).

    Parameters
    ----------
    ca : array_like of float
        Ca of each window, F.
    circuit, supply : Circuit, Supply
        The network.
    f, fs : float
        Sensing frequency and sample rate, Hz.
    window_length : int
        Samples per window.
    vnet : float, default 12.0
        Amplitude of the sensing sine, V.
    codes_per_volt : float, default 1000.0
        ADC codes per volt, the same on both channels.
    noise : float, default 0.0
        Gaussian noise on every code, codes rms.
    seed : int, default 0
        Seed of the noise.

    Returns
    -------
    numpy.ndarray
        int16, shape ``(len(ca) * window_length, 2)``.
    """
    cas = np.asarray(ca, dtype=np.float64).reshape(-1)
    rng = np.random.default_rng(seed)
    n = int(window_length)
    blocks = []
    for w, c in enumerate(cas):
        vm = complex(forward(c, circuit, supply, f, vnet).vm)
        e = np.exp(2j * np.pi * f / fs * np.arange(w * n, (w + 1) * n))
        x = np.stack([vnet * codes_per_volt * e.real, codes_per_volt * (vm * e).real], 1)
        if noise:
            x = x + noise * rng.standard_normal(x.shape)
        blocks.append(np.round(x))
    return np.concatenate(blocks).astype(np.int16)


def solve_capacitance(
    vnet: Any,
    vm: Any,
    circuit: Circuit | None = None,
    supply: Supply | None = None,
    f: float | None = None,
    method: str = "phasor",
    full: bool = False,
    *,
    estimate: str = "rs",
    board: Any = None,
) -> Any:
    """Transducer capacitance from the measured sensing phasors.

    Parameters
    ----------
    vnet : complex or array_like of complex
        Sine-generator phasor(s) Vnet, V (after de-embedding the measurement chain).
    vm : complex or array_like of complex
        Phasor(s) of the voltage across Rm, V, on the same phase reference. ``vnet`` and
        ``vm`` broadcast against each other (a scalar ``vnet`` is typical).
    circuit : Circuit, optional
        Board and transducer; ``rs`` is used by ``"a1"``, ``"a1_printed"`` and by
        ``"phasor"`` with ``estimate="rp"``. Default: ``board.circuit``.
    supply : Supply, optional
        HV supply small-signal model. Default: ``board.supply``.
    f : float, optional
        Sensing frequency, Hz. Default: ``board.f``.
    method : {"phasor", "a1_exact", "a1", "a1_printed"}, default "phasor"
        Solver (see the module docstring and ``docs/solver-errors.md``).
    full : bool, default False
        Return a :class:`Solution` (Ca, Rs, Rp, tan delta, status) instead of Ca alone.
    estimate : {"rs", "rp"}, default "rs"
        With ``"phasor"``: ``"rs"`` assumes a lossless dielectric and estimates Rs;
        ``"rp"`` takes ``circuit.rs`` as known and estimates Rp and tan delta.
    board : Board, str or path, optional
        The set-up whose circuit, supply and tone fill what is not given (e.g. with
        :func:`selfsense.demod.board_phasors`).

    Returns
    -------
    float, ndarray of float64, or Solution
        Ca in F (the broadcast shape; a float in scalar mode). In array mode an element
        without a solution is NaN (its reason is in ``Solution.status``).

    Raises
    ------
    SelfsenseError
        (a ValueError) for an invalid circuit, supply or ``f``, and for a configuration
        whose solver constants leave the float64 range (then no measurement could be
        solved): ``rm`` below ``1/f64::MAX``, ``2 pi f ct`` or ``2 pi f`` above
        ``f64::MAX``, or a supply impedance that overflows (named ``cf`` or ``rps``), each
        with its allowed range; in scalar mode (both
        ``vnet`` and ``vm`` scalars) also for a measurement without a solution (NaN,
        ``vnet == 0``, ``|vm| >= |vnet|``, zero current, non-capacitive), naming ``vnet``
        or ``vm``.
    ValueError
        Unknown ``method`` or ``estimate``, or ``estimate="rp"`` with an A1 method.

    Examples
    --------
    >>> from selfsense import Circuit, Supply, forward, solve_capacitance
    >>> c, s = Circuit.authors_board(), Supply.authors_matlab()
    >>> vm = forward(470e-12, c, s, 1e3, 12.0).vm
    >>> round(solve_capacitance(12.0, complex(vm), c, s, 1e3) * 1e12, 6)
    470.0
    """
    from selfsense.board import fill, require

    circuit, supply, f = fill(board, circuit=circuit, supply=supply, f=f).values()
    require("solve_capacitance", circuit=circuit, supply=supply, f=f)
    assert f is not None  # (for the type checker: require raised otherwise)
    args = (circuit, supply, float(f), str(method), str(estimate))
    a = as_array("vnet", vnet, np.complex128)
    b = as_array("vm", vm, np.complex128)
    if a.ndim == 0 and b.ndim == 0:
        ca, rs, rp, td = _core.solve_scalar(
            (a.real.item(), a.imag.item()), (b.real.item(), b.imag.item()), *args
        )
        return Solution(ca, rs, rp, td, int(SolveStatus["OK"])) if full else ca
    shape = broadcast_shapes(("vnet", "vm"), a, b)
    out = _core.solve_array(_flat(a, shape), _flat(b, shape), *args, bool(full))
    if not full:
        return out.reshape(shape)
    return Solution(*(o.reshape(shape) for o in out))


def _flat(x: np.ndarray, shape: tuple[int, ...]) -> np.ndarray:
    """1-D contiguous view of ``x``: length 1 if it has one element, else broadcast to ``shape``."""
    if x.size == 1 and math.prod(shape) != 0:
        return np.ascontiguousarray(x.reshape(1))
    if x.shape != shape:
        x = np.broadcast_to(x, shape)
    return np.ascontiguousarray(x).reshape(-1)


def solve_condition(ca: Any, circuit: Circuit, supply: Supply, f: float) -> np.ndarray:
    """Error amplification of the exact solves at an operating point.

    The relative error of Ca from ``"phasor"`` or ``"a1_exact"`` is about
    ``kappa * 2.2e-16`` (float64 rounding of exact phasors), or ``kappa`` times the relative
    error of the measured phasors. ``kappa`` is the product of the cancellations the
    inversion cannot avoid::

        kappa = |Vnet|/|Vj| * |Im|/|Ia| * |Vj|/|Va| * |Zt|/|Im Zt|

    (Vj = Vnet - Vm, Ia = Im - It, Va = Vj - Vo, and Ca = -1/(w Im Zt)). It is large when
    Rm dwarfs the load (``|Vm|`` close to ``|Vnet|``), when Ct carries nearly all of Im (Ca's
    branch carries negligible current), when the supply takes most of the branch voltage
    (Cf small against Ca), or when Rs dwarfs Ca's reactance.

    Parameters
    ----------
    ca : array_like of float
        Transducer capacitance(s), F.
    circuit : Circuit
        Board and transducer.
    supply : Supply
        HV supply model.
    f : float
        Sensing frequency, Hz.

    Returns
    -------
    ndarray of float64
        ``kappa`` (>= 1), shaped like ``ca``; ``inf`` where it exceeds the float64 range
        or a phasor it divides by rounds to zero (then no digit of Ca survives).

    Notes
    -----
    ``|Vj|`` cancels and ``|Zt| / |Im Zt| = 1 / |sin(arg Va - arg Ia)|``: the product is
    evaluated in that form, so that networks of extreme magnitudes (``Ct = 1e300 F``,
    ``f = 1e-300 Hz``) give a large or infinite ``kappa``, never ``inf / inf = NaN``.
    """
    r = forward(ca, circuit, supply, f, 1.0)
    with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
        s = np.abs(np.sin(np.angle(r.va) - np.angle(r.ia)))
        kappa = (1.0 / np.abs(r.va)) * (np.abs(r.im) / np.abs(r.ia)) / s
    return np.where((r.va == 0) | (r.ia == 0) | (s == 0) | np.isnan(kappa), np.inf, kappa)
