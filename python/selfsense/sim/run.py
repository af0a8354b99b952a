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
from selfsense.errors import AllocationError, ParameterError, ParameterTypeError, ShapeError
from selfsense.sim.config import SimulationConfig
from selfsense.sim.waveforms import Waveform

__all__ = [
    "Block",
    "stream",
    "simulate",
    "ac_solution",
    "phasors_from_codes",
    "round_trip",
    "RoundTrip",
    "project_solve",
    "substeps_for",
    "DRIVE_TOLERANCE",
    "DRIVE_ERROR_CONSTANT",
    "CLAMP_SUBSTEPS",
    "MAX_AUTO_SUBSTEPS",
]

Signal = float | Callable[[np.ndarray], np.ndarray] | np.ndarray
Progress = bool | Callable[[int, int], object] | None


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
    progress: Progress = None,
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
    progress : bool or callable, optional
        ``True``: a progress bar on the terminal (``rich``); a callable:
        ``progress(done, n)`` after every block; default none.

    Yields
    ------
    Block

    Notes
    -----
    A callable ``command`` is evaluated at the end of every integration substep (a
    :class:`~selfsense.sim.waveforms.Waveform` through its ``grid``, band-limited for
    replays), so a drive with content above the sample rate or a step between two samples
    reaches the network as it is; arrays are per sample (linear in between). With
    ``config.substeps`` left ``None`` the count is :func:`substeps_for` the config and the
    command (its bandwidth and the clamp). Ctrl-C stops the stream between blocks
    (``KeyboardInterrupt``; inside a block the simulator checks every 2**20 samples).
    """
    if block < 1:
        raise ValueError(f"block must be >= 1, got {block}")
    dtype = np.dtype(dtype)
    if dtype.kind not in "ui":
        raise ValueError(f"dtype must be an integer dtype, got {dtype}")
    bits = max(config.board.vm.adc.bits, config.board.vnet.adc.bits)
    if 2**bits - 1 > np.iinfo(dtype).max:
        raise ValueError(f"dtype {dtype} cannot hold {bits}-bit ADC codes")
    total = substeps_for(config, command)
    # Beyond the core's 32 substeps per sample the run is simulated at r times the rate
    # with total/r substeps and every r-th sample kept: the same integration grid, the
    # same instants of the ADC (inputs given per sample are linear in between either way).
    r = -(-total // MAX_CORE_SUBSTEPS)
    sub = -(-total // r)
    d = config.to_dict()
    d["substeps"] = sub
    fs = float(config.fs)
    if r > 1:
        d["board"] = config.board.replace(fs=fs * r)
    sim = Simulator(d)
    if settle:
        sim.settle(_first(command, "command"), _first(ca, "ca"), _first(rp, "rp"))
    update, close = _progress(progress, n)
    try:
        for start in range(0, n, block):
            m = min(block, n - start)
            t = (start + np.arange(m)) / fs
            if supply_scale is not None:
                sim.set_supply_scale(float(supply_scale(t[0])))
            cav = _eval(ca, t, start, "ca")
            if r == 1:
                cmd = _command(command, t, start, fs, sub)
                codes, internals = sim.process(m, cmd, cav, _eval(rp, t, start, "rp"), record)
            else:
                # the fine samples of coarse samples start .. start + m − 1: those after
                # the previous coarse instant up to this block's last one
                f0 = 0 if start == 0 else (start - 1) * r + 1
                f1 = (start + m - 1) * r + 1
                tf = (f0 + np.arange(f1 - f0)) / (fs * r)
                keep = start * r - f0 + r * np.arange(m)
                cmd = (
                    _command(command, tf, f0, fs * r, sub)
                    if callable(command)
                    else _fine(command, tf, f0, r, n, "command")
                )
                codes, internals = sim.process(
                    f1 - f0,
                    cmd,
                    _fine(ca, tf, f0, r, n, "ca"),
                    _fine(rp, tf, f0, r, n, "rp"),
                    record,
                )
                codes = np.ascontiguousarray(codes[keep])
                if internals is not None:
                    internals = {k: v[keep] for k, v in internals.items()}
            if internals is not None:
                internals["ca"] = np.broadcast_to(np.asarray(cav, float), (m,)).copy()
            update(start + m)
            yield Block(start, t, codes if dtype == np.uint32 else codes.astype(dtype), internals)
    finally:
        close()


#: Largest substep count of the core per sample; :func:`stream` reaches larger counts by
#: simulating at a multiple of the sample rate.
MAX_CORE_SUBSTEPS = 32
#: Largest automatic substep count (:func:`substeps_for`).
MAX_AUTO_SUBSTEPS = 256
#: Largest substep count :func:`stream` takes from ``config.substeps``.
MAX_STREAM_SUBSTEPS = 1024


def _fine(x: Signal, tf: np.ndarray, f0: int, r: int, n: int, name: str):
    """An input at the fine samples ``tf`` (from fine sample ``f0``, ``r`` per sample of
    the run): callables at their instants, arrays of the run's ``n`` samples as the core
    takes them between samples (the command linear, Ca and Rp linear in 1/Ca, 1/Rp)."""
    if callable(x):
        return np.ascontiguousarray(x(tf), dtype=float)
    a = np.asarray(x, dtype=float)
    if a.ndim == 0:
        return float(a)
    if a.ndim != 1 or a.size < n:
        raise ShapeError(
            f"{name}: an array input must be 1-D and cover the whole run ({n} samples), got shape {a.shape}",
            parameter=name,
        )
    u = (f0 + np.arange(tf.size)) / r
    if name == "command":
        return np.interp(u, np.arange(a.size), a)
    # the core interpolates 1/Ca and 1/Rp linearly between samples: the same here
    with np.errstate(divide="ignore"):
        return 1.0 / np.interp(u, np.arange(a.size), 1.0 / a)


def _command(command: Signal, t: np.ndarray, start: int, fs: float, m: int):
    """The command of the samples ``t`` (from sample ``start``): a constant, per sample
    for an array, at the end of every substep for a callable (``m`` per sample: value
    ``k·m + j`` at ``(start + k − 1 + (j + 1)/m)/fs``; instants before 0 take the value
    at 0)."""
    if not callable(command):
        return _eval(command, t, start, "command")
    g0 = (start - 1) * m + 1
    count = t.size * m
    if isinstance(command, Waveform):
        v = command.grid(g0, 1.0 / (m * fs), count)
    else:
        v = np.asarray(command(np.maximum(g0 + np.arange(count), 0) / (m * fs)), dtype=float)
        v = np.broadcast_to(v, (count,))
    if g0 < 0:
        v = np.array(v, dtype=float)  # a writable copy
        v[:-g0] = v[-g0]
        return v
    return np.ascontiguousarray(v, dtype=float)


def _progress(progress: Progress, n: int):
    """``(update(done), close())`` of a progress argument."""
    if progress is None or progress is False:
        return (lambda done: None), (lambda: None)
    if callable(progress):
        cb = progress
        return (lambda done: cb(done, n)), (lambda: None)
    if progress is True:
        from rich.progress import Progress as Bar

        bar = Bar(transient=True)
        task = bar.add_task("simulating", total=n)
        bar.start()
        return (lambda done: bar.update(task, completed=done)), bar.stop
    raise ParameterTypeError(
        f"progress must be None, a bool or a callable progress(done, n), got {type(progress).__name__}",
        parameter="progress",
    )


#: Relative RMS error of Vm allowed on the response to a drive of known bandwidth (a
#: replayed recording) when the substep count is automatic: half of 0.5 %.
DRIVE_TOLERANCE = 2.5e-3

#: Measured error constant of the response to a supply drive: the RMS Vm error of a
#: replayed line at ``f`` is ≈ ``DRIVE_ERROR_CONSTANT·(2π f h)²`` (seed network, a 20 V,
#: 2 kHz line at 40 kHz: 2.0e-2 / 5.3e-3 / 1.4e-3 / 3.4e-4 with 1 / 2 / 4 / 8 substeps).
#: Larger than the tones' :data:`~selfsense.sim.TRBDF2_ERROR_CONSTANT`: the command is
#: linear inside a substep, and the current through Ca follows its slope.
DRIVE_ERROR_CONSTANT = 0.2


def substeps_for(config: SimulationConfig, command: Signal = 0.0) -> int:
    """The substep count a run of ``config`` driven by ``command`` uses.

    ``config.substeps`` when set; else the largest of ``config.resolved_substeps`` (the
    tones and the ripple), the count whose predicted Vm error at the command's
    ``bandwidth`` (a :func:`~selfsense.sim.waveforms.from_samples` replay states it),
    ``DRIVE_ERROR_CONSTANT·(2π·bandwidth·h)²``, is below :data:`DRIVE_TOLERANCE` (at most
    :data:`MAX_AUTO_SUBSTEPS`), and, when that drive can push the junction into the
    Zener clamp, :data:`CLAMP_SUBSTEPS` (the clamp's switching is resolved in micro steps,
    but its timing only to a substep).

    Parameters
    ----------
    config : SimulationConfig
        The set-up.
    command : float, callable or ndarray
        The supply command of the run.

    Returns
    -------
    int
        1 to :data:`MAX_AUTO_SUBSTEPS` (an explicit ``config.substeps`` as it is, 1 to
        :data:`MAX_STREAM_SUBSTEPS`); above 32 :func:`stream` simulates at a multiple of
        the sample rate.
    """
    if config.substeps is not None:
        m = config.substeps
        if not (isinstance(m, (int, np.integer)) and 1 <= m <= MAX_STREAM_SUBSTEPS):
            raise ParameterError(
                f"substeps must be an integer, 1 <= substeps <= {MAX_STREAM_SUBSTEPS}, got {m!r}",
                parameter="substeps",
                value=m,
            )
        return int(m)
    m = config.resolved_substeps
    bw = getattr(command, "bandwidth", None)
    if bw:
        wh = 2 * math.pi * float(bw) / config.fs
        m_drive = math.ceil(wh * math.sqrt(DRIVE_ERROR_CONSTANT / DRIVE_TOLERANCE))
        m = max(m, min(MAX_AUTO_SUBSTEPS, m_drive))
        if _may_clamp(config, command):
            m = max(m, CLAMP_SUBSTEPS)
    return m


#: Smallest automatic substep count when a replayed drive can reach the Zener clamp.
CLAMP_SUBSTEPS = 8


def _may_clamp(config: SimulationConfig, command) -> bool:
    """Whether the junction can reach the clamp voltage: the tones' amplitude plus the
    drive's peak fluctuation over its first 20 ms (an upper bound of vj: at most all of
    either reaches the junction)."""
    clamp = config.board.clamp.v
    if not math.isfinite(clamp):
        return False
    sample = command.grid(0, 1.0 / (8 * config.fs), int(8 * config.fs * 0.02))
    peak = 0.5 * float(np.max(sample) - np.min(sample))
    tones = sum(abs(t.amplitude) for t in config.resolved_tones)
    return tones + peak > clamp


def simulate(config: SimulationConfig, duration: float, **kwargs) -> Block:
    """Simulate ``duration`` seconds in one go.

    Parameters
    ----------
    config : SimulationConfig
        The set-up.
    duration : float
        Seconds to simulate (> 0, finite).
    **kwargs
        ``ca``, ``rp``, ``command``, ``block``, ``record``, ``settle``, ``supply_scale``,
        ``dtype``, ``progress`` as for :func:`stream`.

    Returns
    -------
    Block
        The whole run as one block.

    Raises
    ------
    AllocationError
        When the whole run's output (codes, times and, when recording, the internals)
        needs more memory than is available, before anything runs; the message names the
        bytes. :func:`stream` the run in blocks instead.
    """
    try:
        d = float(duration)
    except (TypeError, ValueError):
        raise ParameterTypeError(
            f"duration must be a real number of seconds, got {type(duration).__name__}",
            parameter="duration",
        ) from None
    if not (math.isfinite(d) and d > 0):
        raise ParameterError(
            f"duration must be > 0 s and finite, got {duration!r}",
            parameter="duration",
            value=duration,
        )
    n = int(round(d * config.fs))
    if n < 1:
        raise ParameterError(
            f"duration: {duration} s gives no samples at fs = {config.fs}",
            parameter="duration",
            value=duration,
        )
    record = bool(kwargs.get("record", False))
    dtype = np.dtype(kwargs.get("dtype", np.uint32))
    per_sample = 8 + 2 * dtype.itemsize + (8 * 8 if record else 0)
    need = n * per_sample
    avail = _available_memory()
    if avail is not None and need > avail:
        raise AllocationError(
            f"duration: {duration} s at fs = {config.fs:g} Hz is {n} samples, whose output "
            f"needs {need} bytes ({per_sample} per sample), more than the {avail} bytes of "
            "memory available: use sim.stream(config, n, ...) to process it in blocks",
            parameter="duration",
        )
    try:
        t = np.empty(n)
        codes = np.empty((n, 2), dtype)
        internals = None
    except MemoryError as e:
        raise AllocationError(
            f"duration: the output of {n} samples needs {need} bytes, which cannot be "
            "allocated: use sim.stream(config, n, ...) to process it in blocks",
            parameter="duration",
        ) from e
    for b in stream(config, n, **kwargs):
        k = b.start
        m = b.t.size
        t[k : k + m] = b.t
        codes[k : k + m] = b.codes
        if b.internals is not None:
            if internals is None:
                internals = {key: np.empty(n) for key in b.internals}
            for key, v in b.internals.items():
                internals[key][k : k + m] = v
    return Block(0, t, codes, internals)


def _available_memory() -> int | None:
    """Bytes of memory available to a new allocation (Linux ``MemAvailable``), or None
    where unknown."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return None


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
    ca : float, callable or ndarray
        True transducer capacitance, F: a constant, a function of time, or an array of
        the run's samples (as for :func:`stream`).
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
    if callable(ca):
        ca_true = np.asarray(ca(t), float)
    elif np.ndim(ca) == 0:
        ca_true = np.full(t.shape, float(ca))
    else:
        # per-sample values: their value at each window's centre (linear in between)
        a = np.asarray(ca, float)
        ca_true = np.interp(t * config.fs, np.arange(a.size), a)
    est = np.asarray(solve(vnet, vm, f, config.board), float)
    return RoundTrip(t, ca_true, est, vnet, vm)
