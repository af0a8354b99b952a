"""Running the simulator: block streams, whole runs, the exact AC solution, and the
round trip ADC codes → detector → de-embedding → solve.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass

import numpy as np

from selfsense._core import PhaseDetector, Simulator
from selfsense.board import Board
from selfsense.sim.config import SimulationConfig

__all__ = [
    "Block",
    "stream",
    "simulate",
    "ac_solution",
    "phasors_from_codes",
    "round_trip",
    "RoundTrip",
    "project_solve",
]

Signal = float | Callable[[np.ndarray], np.ndarray] | np.ndarray


@dataclass
class Block:
    """One block of a simulated stream.

    Attributes
    ----------
    start : int
        Absolute index of the block's first sample.
    t : ndarray
        Sample times, s.
    codes : ndarray of uint32, shape (n, 2)
        ADC codes in the pipeline's order: column 0 the Vnet reference channel
        (``config.board.vnet``), column 1 the Vm channel (``config.board.vm``).
    internals : dict of ndarray or None
        ``vj``, ``vo`` (V), ``ia`` (A), ``vhv``, ``vm``, ``vg`` (V), ``q`` (C), ``ca`` (F)
        at the sample instants, when recording.
    """

    start: int
    t: np.ndarray
    codes: np.ndarray
    internals: dict | None


def _eval(x: Signal, t: np.ndarray, start: int, name: str):
    if callable(x):
        return np.ascontiguousarray(x(t), dtype=float)
    a = np.asarray(x, dtype=float)
    if a.ndim == 0:
        return float(a)
    if a.ndim != 1 or a.size < start + t.size:
        raise ValueError(
            f"{name}: an array input must be 1-D and cover the whole run ({start + t.size} samples), got shape {a.shape}"
        )
    return np.ascontiguousarray(a[start : start + t.size])


def _first(x: Signal, name: str) -> float:
    v = _eval(x, np.zeros(1), 0, name)
    return float(v) if np.ndim(v) == 0 else float(v[0])


def stream(
    config: SimulationConfig,
    n: int,
    *,
    ca: Signal,
    rp: Signal = math.inf,
    command: Signal = 0.0,
    block: int = 1 << 16,
    record: bool = False,
    settle: bool = True,
    supply_scale: Callable[[float], float] | None = None,
    dtype=np.uint32,
) -> Iterator[Block]:
    """Simulate ``n`` samples as a generator of blocks (long runs never sit in memory).

    Parameters
    ----------
    config : SimulationConfig
        The set-up.
    n : int
        Number of samples.
    ca : float, callable or ndarray
        Transducer capacitance, F: a constant, a function of time (s) (e.g. a
        :mod:`~selfsense.sim.waveforms` waveform or a transducer model), or an array of
        ``n`` values.
    rp : float, callable or ndarray
        Transducer parallel resistance, Ω (``inf``: lossless).
    command : float, callable or ndarray
        Supply command: HV in volts for :class:`IdealSupply` (gain 1), the amplifier input
        for Trek (÷5000) and EMCO (0-5 V).
    block : int
        Samples per block.
    record : bool
        Also return the internals.
    settle : bool
        Start in the periodic steady state of the initial values (no start-up transient).
    supply_scale : callable, optional
        ``supply_scale(t_block_start)``: multiplier of the supply noise per block
        (load dependence).
    dtype : numpy dtype
        dtype of the codes: ``uint32`` (any ADC up to 32 bits) or ``uint16`` / ``int16``
        / ``int32`` when both ADCs fit (int16 is the detector's fastest input).

    Yields
    ------
    Block
    """
    if block < 1:
        raise ValueError(f"block must be >= 1, got {block}")
    dtype = np.dtype(dtype)
    if dtype.kind not in "ui":
        raise ValueError(f"dtype must be an integer dtype, got {dtype}")
    bits = max(config.board.vm.adc.bits, config.board.vnet.adc.bits)
    if 2**bits - 1 > np.iinfo(dtype).max:
        raise ValueError(f"dtype {dtype} cannot hold {bits}-bit ADC codes")
    sim = Simulator(config.to_dict())
    if settle:
        sim.settle(_first(command, "command"), _first(ca, "ca"), _first(rp, "rp"))
    fs = float(config.fs)
    for start in range(0, n, block):
        m = min(block, n - start)
        t = (start + np.arange(m)) / fs
        if supply_scale is not None:
            sim.set_supply_scale(float(supply_scale(t[0])))
        cav = _eval(ca, t, start, "ca")
        codes, internals = sim.process(
            m, _eval(command, t, start, "command"), cav, _eval(rp, t, start, "rp"), record
        )
        if internals is not None:
            internals["ca"] = np.broadcast_to(np.asarray(cav, float), (m,)).copy()
        yield Block(start, t, codes if dtype == np.uint32 else codes.astype(dtype), internals)


def simulate(config: SimulationConfig, duration: float, **kwargs) -> Block:
    """Simulate ``duration`` seconds in one go.

    Parameters
    ----------
    config : SimulationConfig
        The set-up.
    duration : float
        Seconds to simulate.
    **kwargs
        ``ca``, ``rp``, ``command``, ``block``, ``record``, ``settle``, ``supply_scale``
        as for :func:`stream`.

    Returns
    -------
    Block
        The whole run as one block.
    """
    n = int(round(duration * config.fs))
    blocks = list(stream(config, n, **kwargs))
    if not blocks:
        raise ValueError(f"duration {duration} s gives no samples at fs = {config.fs}")
    internals = None
    recorded = [b.internals for b in blocks if b.internals is not None]  # all or none
    if recorded:
        internals = {k: np.concatenate([r[k] for r in recorded]) for k in recorded[0]}
    return Block(
        0,
        np.concatenate([b.t for b in blocks]),
        np.concatenate([b.codes for b in blocks]),
        internals,
    )


def ac_solution(
    network: Board, f: float, ca: float, rp: float = math.inf, vnet: complex = 1.0
) -> dict:
    """Exact small-signal phasors of a board's network at ``f`` Hz: the core's forward
    model, :func:`selfsense.forward` (independent of the simulator's state-space form; the
    Zener clamp is off in the small-signal solution), for transducer capacitance ``ca`` (F)
    and dielectric resistance ``rp`` (ohm) driven by the generator phasor ``vnet`` (V).

    Parameters
    ----------
    network : Board
        The set-up (its circuit, with ``rp`` replaced, and its supply network).
    f, ca, rp : float
        Frequency (Hz), capacitance (F), parallel resistance (ohm).
    vnet : complex
        Generator phasor, V.

    Returns
    -------
    dict
        Phasors ``vm``, ``vj``, ``vo`` (V), ``ia``, ``im`` (A) and the supply impedance
        ``zsup`` (ohm).
    """
    from selfsense.solve import forward

    circuit = network.circuit.replace(rp=rp)
    r = forward(np.array([float(ca)]), circuit, network.supply, float(f), complex(vnet))
    return {
        "vm": complex(r.vm[0]),
        "vj": complex(r.vj[0]),
        "vo": complex(r.vo[0]),
        "ia": complex(r.ia[0]),
        "im": complex(r.im[0]),
        "zsup": network.supply.impedance(float(f)),
    }


def phasors_from_codes(
    codes: np.ndarray,
    config: SimulationConfig,
    f: float,
    window_length: int,
    hop: int | None = None,
    window="hann",
    start: int = 0,
) -> tuple[np.ndarray, np.ndarray]:
    """Demodulate both ADC channels at ``f`` and de-embed their chains.

    Parameters
    ----------
    codes : ndarray, shape (n, 2)
        ADC codes from :func:`stream` / :func:`simulate`.
    config : SimulationConfig
        The set-up (its chains are de-embedded).
    f : float
        Sensing frequency, Hz.
    window_length, hop : int
        Detector window and hop, samples.
    window : str
        Detector window (``"hann"`` rejects the HV-coupled low-frequency current far
        better than ``"rect"``; design notes §1).
    start : int
        Absolute index of ``codes[0]`` (the phase reference is absolute sample 0).

    Returns
    -------
    vnet, vm : ndarray of complex
        Chain-input phasors (V) of Vnet and Vm, one per window, referenced to sample 0
        (the library's channel order).
    """
    from selfsense.demod import board_phasors

    # the simulator writes (Vnet, Vm) whatever order the board's own stream has
    board = config.board.replace(f=float(f), order="vnet,vm")
    return board_phasors(codes, board, window_length, hop, window=window, start=start)


def _deembed(x: np.ndarray, config: SimulationConfig, f: float) -> tuple[np.ndarray, np.ndarray]:
    """(Vnet, Vm) chain-input phasors behind detector outputs ``x`` (codes, columns
    (Vnet, Vm)): :meth:`selfsense.Chain.deembed` of each channel's chain."""
    return config.board.vnet.deembed(x[:, 0], f), config.board.vm.deembed(x[:, 1], f)


def project_solve(vnet, vm, f, network, method: str = "phasor"):
    """Ca from de-embedded phasors with the project's solver,
    :func:`selfsense.solve_capacitance` (lossless dielectric, Rs estimated).

    Parameters
    ----------
    vnet, vm : ndarray of complex
        De-embedded Vnet and Vm phasors, V.
    f : float
        Sensing frequency, Hz.
    network : Board
        The simulated set-up (its circuit and supply are passed to the solver).
    method : str
        Solver method (see :func:`selfsense.solve_capacitance`).

    Returns
    -------
    ndarray of float
        Ca, F.
    """
    from selfsense.solve import solve_capacitance

    return solve_capacitance(vnet, vm, network.circuit, network.supply, f, method)


@dataclass
class RoundTrip:
    """Result of :func:`round_trip`.

    Attributes
    ----------
    t : ndarray
        Window centre times, s.
    ca_true : ndarray
        True Ca at the window centres, F.
    ca_est : ndarray
        Estimated Ca, F.
    vnet, vm : ndarray of complex
        De-embedded phasors, V.
    """

    t: np.ndarray
    ca_true: np.ndarray
    ca_est: np.ndarray
    vnet: np.ndarray
    vm: np.ndarray

    @property
    def relative_error(self) -> np.ndarray:
        """``ca_est / ca_true − 1``."""
        return self.ca_est / self.ca_true - 1


def round_trip(
    config: SimulationConfig,
    duration: float,
    *,
    ca: Signal,
    window_length: int,
    solve: Callable | None = None,
    window="hann",
    rp: Signal = math.inf,
    command: Signal = 0.0,
    block: int = 1 << 16,
) -> RoundTrip:
    """Simulated ADC streams → detector → de-embedding → capacitance solve.

    Parameters
    ----------
    config : SimulationConfig
        The set-up; its first tone is the sensing frequency.
    duration : float
        Seconds to simulate.
    ca : float or callable
        True transducer capacitance, F (constant or function of time).
    window_length : int
        Detector window (and hop), samples.
    solve : callable, optional
        ``solve(vnet, vm, f, board) -> ca`` on arrays of phasors. Default:
        :func:`project_solve` (``selfsense.solve_capacitance``, exact phasor method).
    window : str
        Detector window.
    rp, command, block
        As for :func:`stream`.

    Returns
    -------
    RoundTrip
    """
    if solve is None:
        solve = project_solve
    f = config.resolved_tones[0].frequency
    n = int(round(duration * config.fs))
    det = PhaseDetector(f, config.fs, window_length, None, 2, "iq", window)
    blocks = stream(config, n, ca=ca, rp=rp, command=command, block=block)
    x = np.concatenate([det.process(b.codes) for b in blocks])
    vnet, vm = _deembed(x, config, f)
    k = np.arange(vm.size)
    t = (k * window_length + (window_length - 1) / 2) / config.fs
    ca_true = np.asarray(ca(t), float) if callable(ca) else np.full(t.shape, float(ca))
    est = np.asarray(solve(vnet, vm, f, config.board), float)
    return RoundTrip(t, ca_true, est, vnet, vm)
