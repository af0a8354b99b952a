"""Fault scenarios on the circuit simulator: ADC codes plus the ground-truth fault intervals.

Each function simulates one fault the field sees with :mod:`selfsense.sim` (the core
time-domain simulator: charge-form transducer with Ca(t) and Rp(t), Zener clamp, Trek-like
supply with its 350 V/µs slew, chains and ADCs, noise) and returns a
:class:`FaultStream`: the two-channel codes in the pipeline's column order (Vnet, Vm),
the fault's bit, its sample intervals, and what the pipeline must be told (lost samples,
the HV command). What the simulator has no input for is added here:

* a parameter that changes mid-run (an amplifier gain, the electrode resistance Rs) is
  simulated as consecutive segments, each a new simulator settled in its periodic steady
  state with its tones phase-shifted to the segment's first absolute sample (so the
  stream stays phase-continuous);
* a disconnected transducer is a tiny Ca (a floating lead's 1 pF), a short a tiny Rp;
* a stuck channel and lost samples are post-processing of the code stream.

The transducer is a Peano-HASEL-like load whose capacitance follows the HV
quasi-statically: ``Ca = 150 pF + 1.5 nF · (V / 5.5 kV)²``.

For example:

>>> from selfsense.sim import faults
>>> from selfsense.health import HealthConfig
>>> from selfsense.pipeline import records
>>> s = faults.open_circuit(duration=0.2, onset=0.1)
>>> r = s.run(s.pipeline(health=HealthConfig()))
>>> bool(r["faults"][-1] & s.fault)
True
"""

from __future__ import annotations

import copy
import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from selfsense.health import Fault
from selfsense.sim import presets
from selfsense.sim.config import SimulationConfig, Tone
from selfsense.sim.run import stream

__all__ = [
    "FaultStream",
    "BOARDS",
    "board",
    "hasel_ca",
    "clean",
    "breakdown",
    "open_circuit",
    "short",
    "clipping",
    "stuck_channel",
    "lost_samples",
    "hv_transient",
    "electrode_degradation",
    "electrode_single_tone",
    "partial_leak",
    "charge_drift",
    "SCENARIOS",
    "LoopRun",
    "closed_loop",
]

#: The two set-ups: ``(window_length, factory)``; each factory takes a noise seed and
#: returns a :class:`~selfsense.sim.SimulationConfig` with a Trek supply and the noise
#: that reproduces the seed paper's reported capacitance noise (``paper_noise``).
BOARDS: dict[str, tuple[int, Callable[[int], SimulationConfig]]] = {
    "seed": (
        400,
        lambda seed: presets.seed_board(supply=presets.trek(), noise=presets.paper_noise(seed)),
    ),
    "upgrade": (
        1000,
        lambda seed: presets.upgrade_board(supply=presets.trek(), noise=presets.paper_noise(seed)),
    ),
}

TREK_GAIN = 5000.0  # V of HV per V of command (presets.trek)


def board(name: str, seed: int = 0) -> tuple[SimulationConfig, int]:
    """A board's simulation set-up and its window length.

    Parameters
    ----------
    name : {"seed", "upgrade"}
        The seed's 40 kHz / 1 kHz board (400-sample windows, 100 Hz updates) or the
        1 MHz / 10 kHz upgrade (1000-sample windows, 1 kHz updates).
    seed : int
        Noise seed.

    Returns
    -------
    config : SimulationConfig
    window_length : int
        Samples per window (and per hop).
    """
    if name not in BOARDS:
        raise ValueError(f"board must be one of {sorted(BOARDS)}, got {name!r}")
    n, make = BOARDS[name]
    return make(seed), n


def hasel_ca(hv: np.ndarray | float) -> np.ndarray:
    """Capacitance of the quasi-static Peano-HASEL-like load, F.

    Parameters
    ----------
    hv : float or ndarray
        HV across the transducer, V.

    Returns
    -------
    ndarray
        ``150 pF + 1.5 nF · (hv / 5.5 kV)²``.
    """
    v = np.asarray(hv, float) / 5500.0
    return 150e-12 + 1.5e-9 * v * v


@dataclass
class FaultStream:
    """A simulated stream and its ground truth.

    Attributes
    ----------
    name : str
        Scenario name.
    config : SimulationConfig
        The simulated set-up (its network, supply and chains configure the pipeline).
    window_length : int
        Window and hop of the pipeline, samples.
    codes : ndarray of int32, shape (n, 2)
        ADC codes, columns (Vnet, Vm) as the pipeline takes them.
    fault : Fault
        The bit the fault must raise (``Fault(0)`` for a clean stream).
    intervals : list of (int, int)
        Absolute sample intervals ``[start, end)`` of the fault.
    hv : ndarray
        HV command at each absolute sample, V.
    gaps : list of (int, int)
        ``(index into codes, samples lost there)``.
    extra_tones : tuple of float
        Further sensing tones, Hz (multi-tone identification).
    note : str
        How the fault was simulated, in words.
    """

    name: str
    config: SimulationConfig
    window_length: int
    codes: np.ndarray
    fault: Fault
    intervals: list[tuple[int, int]]
    hv: np.ndarray
    gaps: list[tuple[int, int]] = field(default_factory=list)
    extra_tones: tuple[float, ...] = ()
    note: str = ""

    @property
    def onset(self) -> int:
        """First faulty absolute sample (``-1`` for a clean stream)."""
        return self.intervals[0][0] if self.intervals else -1

    @property
    def samples(self) -> int:
        """Absolute samples the stream spans (codes plus lost samples)."""
        return len(self.codes) + sum(n for _, n in self.gaps)

    def pipeline(self, **kw: Any):
        """A pipeline for this stream (network, supply and chains of the simulated set-up).

        Parameters
        ----------
        **kw
            Further :func:`selfsense.pipeline.build_pipeline` keywords (``health``,
            ``pid``, ``calibration``, ``window``, ...).

        Returns
        -------
        selfsense._core.Pipeline
        """
        from selfsense.pipeline import build_pipeline

        c, n = self.config, self.window_length
        kw.setdefault("window", "hann")
        return build_pipeline(
            c.resolved_tones[0].frequency,
            window_length=n,
            hop=n,
            board=c.board,
            extra_tones=self.extra_tones,
            **kw,
        )

    def run(self, pipe) -> dict[str, np.ndarray]:
        """Feed the stream window by window (telling the pipeline the HV command, the
        window's mean, and the lost samples) and name the records.

        Parameters
        ----------
        pipe : selfsense._core.Pipeline
            A pipeline without a controller (e.g. from :meth:`pipeline`).

        Returns
        -------
        dict of str to ndarray
            :func:`selfsense.pipeline.records` of every window, plus ``start``: each
            window's first absolute sample.
        """
        from selfsense.pipeline import records

        n = self.window_length
        out = []
        cuts = sorted(self.gaps) + [(len(self.codes), 0)]
        pos, lost = 0, 0
        for at, k in cuts:
            while pos < at:
                end = min(at, pos + n - (pos + lost) % n)  # to the next window boundary
                # the HV command during the window (its mean: the monitor's DC balance
                # takes it as the window's HV)
                w0 = pos + lost - (pos + lost) % n
                pipe.drive = float(self.hv[w0 : w0 + n].mean())
                out.append(pipe.process(self.codes[pos:end]))
                pos = end
            if k:
                out.append(pipe.gap(k))
                lost += k
        r = records(np.concatenate(out))
        r["start"] = np.arange(len(r["ca"])) * n
        return r

    def window_of(self, sample: int) -> int:
        """Index of the first window that ends after absolute ``sample``."""
        return sample // self.window_length


def _resumed(config: SimulationConfig, start: int, **changes: Any) -> SimulationConfig:
    """``config`` (with ``changes``) whose sample 0 is absolute sample ``start``: tones
    phase-shifted, noise reseeded."""
    c = copy.deepcopy(config)
    for k, v in changes.items():
        setattr(c, k, v)
    c.tones = [
        Tone(t.amplitude, t.frequency, t.phase + 2 * math.pi * ((t.frequency * start / c.fs) % 1.0))
        for t in c.resolved_tones
    ]
    c.noise = replace(c.noise, seed=c.noise.seed + start)
    return c


def _simulate(
    parts: list[tuple[SimulationConfig, int]], hv: np.ndarray, ca: np.ndarray, rp: np.ndarray
) -> np.ndarray:
    """Codes (Vnet, Vm) of consecutive segments ``(config, samples)``, each settled at its
    start; ``hv``, ``ca``, ``rp`` per absolute sample."""
    out: list[np.ndarray] = []
    start = 0
    for cfg, n in parts:
        c = _resumed(cfg, start) if start else cfg
        sl = slice(start, start + n)
        blocks = stream(c, n, ca=ca[sl], rp=rp[sl], command=hv[sl] / TREK_GAIN, block=1 << 18)
        out.extend(b.codes for b in blocks)
        start += n
    return np.concatenate(out).astype(np.int32)


def _drive(n: int, fs: float, level: float, swing: float = 0.0, f: float = 0.5) -> np.ndarray:
    """HV command per sample: ``level + swing · sin(2π f t)``, V."""
    t = np.arange(n) / fs
    return level + swing * np.sin(2 * np.pi * f * t)


def _switched(n: int, k0: int, k1: int | None, before: float, after: float) -> np.ndarray:
    """``n`` samples of ``before``, ``after`` on samples ``k0`` up to ``k1`` (the end if None)."""
    x = np.full(n, float(before))
    x[k0:k1] = after
    return x


@dataclass
class _Setup:
    """A scenario's set-up: the board's config and window, ``n`` samples, onset ``k0``."""

    cfg: SimulationConfig
    n_win: int
    n: int
    k0: int

    def stream(
        self, name, fault, hv, intervals=None, ca=None, rp=None, parts=None, note="", **kw
    ) -> FaultStream:
        """Simulate the HV ``hv`` (``ca`` default :func:`hasel_ca` of it, ``rp`` default ∞;
        ``parts`` default one segment) into a :class:`FaultStream` whose fault covers
        ``intervals`` (default from the onset to the end)."""
        n = len(hv)
        ca = hasel_ca(hv) if ca is None else ca
        rp = np.full(n, math.inf) if rp is None else rp
        codes = _simulate(parts or [(self.cfg, n)], hv, ca, rp)
        spans = [(self.k0, self.n)] if intervals is None else intervals
        return FaultStream(name, self.cfg, self.n_win, codes, fault, spans, hv, note=note, **kw)


def _setup(board_name: str, seed: int, duration: float, onset: float) -> _Setup:
    cfg, n_win = board(board_name, seed)
    return _Setup(cfg, n_win, int(round(duration * cfg.fs)), int(round(onset * cfg.fs)))


def clean(
    board_name: str = "seed",
    duration: float = 2.0,
    seed: int = 0,
    level: float = 3000.0,
    swing: float = 2500.0,
    f: float = 0.5,
    noise: Any = None,
) -> FaultStream:
    """A healthy stream: noise on, HV driven ``level ± swing`` at ``f`` Hz.

    Parameters
    ----------
    board_name : {"seed", "upgrade"}
        Set-up.
    duration : float
        Length, s.
    seed : int
        Noise seed.
    level, swing : float
        HV drive's mean and amplitude, V.
    f : float
        HV drive's frequency, Hz.
    noise : NoiseConfig, optional
        Noise instead of the board's ``paper_noise(seed)``.

    Returns
    -------
    FaultStream
        ``fault = Fault(0)``, no intervals.
    """
    u = _setup(board_name, seed, duration, 0.0)
    if noise is not None:
        u.cfg.noise = noise
    hv = _drive(u.n, u.cfg.fs, level, swing, f)
    return u.stream("clean", Fault(0), hv, [], note=f"HV {level:g} ± {swing:g} V at {f:g} Hz")


def breakdown(
    board_name: str = "seed",
    duration: float = 0.6,
    onset: float = 0.2,
    heal: float = 0.2,
    rp: float = 1e6,
    hv: float = 200.0,
    seed: int = 0,
) -> FaultStream:
    """Dielectric breakdown and self-healing: Rp collapses from ∞ to ``rp`` at ``onset``
    and recovers ``heal`` seconds later.

    Parameters
    ----------
    board_name : {"seed", "upgrade"}
        Set-up.
    duration, onset, heal : float
        Length, fault onset, fault duration, s.
    rp : float
        Parallel resistance while broken down, Ω.
    hv : float
        Steady HV, V (a leak ``hv / rp`` through Rm must stay below the Zener clamp, else
        the window saturates and the fault shows as ``CLIPPED``).
    seed : int
        Noise seed.

    Returns
    -------
    FaultStream
        ``Fault.BREAKDOWN`` over ``[onset, onset + heal)``.
    """
    u = _setup(board_name, seed, duration, onset)
    k1 = u.k0 + int(round(heal * u.cfg.fs))
    r = _switched(u.n, u.k0, k1, math.inf, rp)
    note = f"Rp ∞ → {rp:.3g} Ω for {heal:g} s at {hv:g} V, then healed"
    return u.stream("breakdown", Fault.BREAKDOWN, np.full(u.n, hv), [(u.k0, k1)], rp=r, note=note)


def open_circuit(
    board_name: str = "seed",
    duration: float = 0.4,
    onset: float = 0.2,
    hv: float = 1000.0,
    ca_open: float = 1e-12,
    seed: int = 0,
) -> FaultStream:
    """The transducer disconnected at ``onset``: Ca drops to a floating lead's ``ca_open``.

    Parameters
    ----------
    board_name : {"seed", "upgrade"}
        Set-up.
    duration, onset : float
        Length and onset, s.
    hv : float
        Steady HV, V.
    ca_open : float
        Capacitance left when disconnected, F.
    seed : int
        Noise seed.

    Returns
    -------
    FaultStream
        ``Fault.OPEN`` from ``onset`` on.
    """
    u = _setup(board_name, seed, duration, onset)
    h = np.full(u.n, hv)
    ca = hasel_ca(h)
    ca[u.k0 :] = ca_open
    return u.stream(
        "open circuit", Fault.OPEN, h, ca=ca, note=f"Ca → {ca_open * 1e12:g} pF at {hv:g} V"
    )


def short(
    board_name: str = "seed",
    duration: float = 0.4,
    onset: float = 0.2,
    rp: float = 10.0,
    hv: float = 0.0,
    seed: int = 0,
) -> FaultStream:
    """The transducer shorted at ``onset``: Rp drops to ``rp``.

    Parameters
    ----------
    board_name : {"seed", "upgrade"}
        Set-up.
    duration, onset : float
        Length and onset, s.
    rp : float
        Resistance of the short, Ω.
    hv : float
        Steady HV, V (with HV on a short drives the junction into the Zener clamp and the
        window saturates: ``CLIPPED``).
    seed : int
        Noise seed.

    Returns
    -------
    FaultStream
        ``Fault.SHORT`` from ``onset`` on.
    """
    u = _setup(board_name, seed, duration, onset)
    r = _switched(u.n, u.k0, None, math.inf, rp)
    return u.stream("short", Fault.SHORT, np.full(u.n, hv), rp=r, note=f"Rp → {rp:g} Ω at {hv:g} V")


def clipping(
    board_name: str = "seed",
    duration: float = 0.4,
    onset: float = 0.2,
    gain: float = 20.0,
    seed: int = 0,
) -> FaultStream:
    """ADC saturation: the Vm channel's amplifier gain jumps ``gain``-fold at ``onset`` (a
    gain-resistor fault), so the sine overdrives the ADC's range; HV driven.

    Parameters
    ----------
    board_name : {"seed", "upgrade"}
        Set-up.
    duration, onset : float
        Length and onset, s.
    gain : float
        Factor on the Vm chain's gain.
    seed : int
        Noise seed.

    Returns
    -------
    FaultStream
        ``Fault.CLIPPED`` from ``onset`` on.
    """
    u = _setup(board_name, seed, duration, onset)
    hv = _drive(u.n, u.cfg.fs, 3000.0, 2500.0)
    vm = u.cfg.board.vm
    broken = replace(u.cfg, board=u.cfg.board.replace(vm=vm.with_gain(vm.gain * gain)))
    parts = [(u.cfg, u.k0), (broken, u.n - u.k0)]
    return u.stream(
        "ADC clipping", Fault.CLIPPED, hv, parts=parts, note=f"Vm amplifier gain ×{gain:g}"
    )


def stuck_channel(
    board_name: str = "seed",
    duration: float = 0.4,
    onset: float = 0.2,
    channel: int = 1,
    seed: int = 0,
) -> FaultStream:
    """A stuck ADC channel: from ``onset`` on, ``channel`` (0 Vnet, 1 Vm) repeats its code
    at the onset (post-processing of the code stream); HV driven.

    Parameters
    ----------
    board_name : {"seed", "upgrade"}
        Set-up.
    duration, onset : float
        Length and onset, s.
    channel : int
        Column that sticks.
    seed : int
        Noise seed.

    Returns
    -------
    FaultStream
        ``Fault.STUCK`` from ``onset`` on.
    """
    s = clean(board_name, duration, seed)
    k0 = int(round(onset * s.config.fs))
    s.codes[k0:, channel] = s.codes[k0, channel]
    return replace(
        s,
        name="stuck channel",
        fault=Fault.STUCK,
        intervals=[(k0, len(s.codes))],
        note=f"{('Vnet', 'Vm')[channel]} code frozen",
    )


def lost_samples(
    board_name: str = "seed",
    duration: float = 0.4,
    onset: float = 0.2,
    lost: int = 1234,
    seed: int = 0,
) -> FaultStream:
    """Samples dropped from the stream (a lost USB/DMA packet): ``lost`` samples removed
    at ``onset``; the pipeline is told with ``Pipeline.gap(lost)``.

    Parameters
    ----------
    board_name : {"seed", "upgrade"}
        Set-up.
    duration, onset : float
        Length and onset, s.
    lost : int
        Samples dropped.
    seed : int
        Noise seed.

    Returns
    -------
    FaultStream
        ``Fault.LOST_SAMPLES`` over the lost samples; ``gaps`` says where.
    """
    s = clean(board_name, duration, seed)
    k0 = int(round(onset * s.config.fs))
    codes = np.ascontiguousarray(np.concatenate([s.codes[:k0], s.codes[k0 + lost :]]))
    return replace(
        s,
        name="lost samples",
        codes=codes,
        fault=Fault.LOST_SAMPLES,
        intervals=[(k0, k0 + lost)],
        gaps=[(k0, lost)],
        note=f"{lost} samples dropped",
    )


def hv_transient(
    board_name: str = "seed",
    duration: float = 0.4,
    onset: float = 0.2,
    step: float = 10e3,
    seed: int = 0,
) -> FaultStream:
    """An HV step: the Trek supply's command steps 0 → ``step`` V at ``onset`` and the
    output slews at 350 V/µs; the current ``Ca·dV/dt`` drives the junction into the Zener
    clamp for the ramp's ~30 µs.

    Parameters
    ----------
    board_name : {"seed", "upgrade"}
        Set-up.
    duration, onset : float
        Length and onset, s.
    step : float
        HV step, V.
    seed : int
        Noise seed.

    Returns
    -------
    FaultStream
        ``Fault.HV_TRANSIENT`` over the window holding the step (the HV stays on after).
    """
    u = _setup(board_name, seed, duration, onset)
    hv = _switched(u.n, u.k0, None, 0.0, step)
    ca = np.full(u.n, hasel_ca(0.0))  # the actuator has no time to move during the step
    slew = int(math.ceil(step / presets.trek().slew * u.cfg.fs)) + 1
    note = f"0 → {step / 1e3:g} kV at 350 V/µs"
    return u.stream(
        "HV step transient", Fault.HV_TRANSIENT, hv, [(u.k0, u.k0 + slew)], ca=ca, note=note
    )


def electrode_degradation(
    duration: float = 1.2,
    onset: float = 0.3,
    rs_fault: float = 20e3,
    rs_end: float = 60e3,
    hv: float = 1000.0,
    seed: int = 0,
    segment: int = 400,
) -> FaultStream:
    """Electrode degradation seen through multi-tone identification: on the seed board
    with three tones (1, 3.1, 7.3 kHz, 4 V each), Rs rises linearly from 1 Ω at ``onset``
    to ``rs_end`` at the end, simulated in ``segment``-sample segments of constant Rs.

    Parameters
    ----------
    duration, onset : float
        Length and start of the rise, s.
    rs_fault : float
        Rs that counts as degraded, Ω: the fault interval starts where Rs crosses it
        (set ``HealthConfig(rs_rise=...)`` to the same rise).
    rs_end : float
        Rs at the end, Ω.
    hv : float
        Steady HV, V.
    seed : int
        Noise seed.
    segment : int
        Samples per constant-Rs segment.

    Returns
    -------
    FaultStream
        ``Fault.ELECTRODE`` from the crossing on; ``extra_tones`` set.
    """
    u = _setup("seed", seed, duration, onset)
    cfg, n, k0 = u.cfg, u.n, u.k0
    cfg.tones = [Tone(4.0, 1e3), Tone(4.0, 3.1e3), Tone(4.0, 7.3e3)]
    k1 = n
    parts, rs_at = [], []
    for a in range(0, n, segment):
        m = min(segment, n - a)
        frac = max(0.0, (a - k0) / (k1 - k0))
        rs = 1.0 + (rs_end - 1.0) * frac
        rs_at.append((a, rs))
        parts.append((replace(cfg, board=cfg.board.replace(circuit={"rs": rs})), m))
    cross = next(a for a, rs in rs_at if rs - 1.0 > rs_fault)
    return u.stream(
        "electrode degradation",
        Fault.ELECTRODE,
        np.full(n, hv),
        [(cross, n)],
        parts=parts,
        extra_tones=(3.1e3, 7.3e3),
        note=f"Rs 1 Ω → {rs_end / 1e3:g} kΩ (multi-tone 1/3.1/7.3 kHz)",
    )


def electrode_single_tone(
    board_name: str = "seed",
    duration: float = 0.4,
    onset: float = 0.2,
    rs: float = 500e3,
    hv: float = 1000.0,
    seed: int = 0,
) -> FaultStream:
    """Electrode degradation seen with one sensing tone: Rs steps from the board's 1 Ω to
    ``rs`` at ``onset`` under a steady HV (two segments, each settled).

    With one tone an Rs rise and a dielectric loss are the same impedance change; the
    monitor tells them apart by the DC balance (a loss that is a breakdown conducts at DC,
    an Rs rise does not), so ``rs`` must give an apparent loss tangent ``ω·Ca·Rs`` above
    ``max_tan_delta`` (0.63 for 500 kΩ at 1 kHz and Ca(1 kV) = 200 pF) and ``hv`` must be
    above ``zero_command``.

    Parameters
    ----------
    board_name : {"seed", "upgrade"}
        Set-up.
    duration, onset : float
        Length and onset, s.
    rs : float
        Electrode resistance after the step, Ω.
    hv : float
        Steady HV, V.
    seed : int
        Noise seed.

    Returns
    -------
    FaultStream
        ``Fault.ELECTRODE`` from ``onset`` on.
    """
    u = _setup(board_name, seed, duration, onset)
    broken = replace(u.cfg, board=u.cfg.board.replace(circuit={"rs": rs}))
    parts = [(u.cfg, u.k0), (broken, u.n - u.k0)]
    note = f"Rs 1 Ω → {rs / 1e3:g} kΩ at {hv:g} V, one tone"
    return u.stream(
        "electrode (one tone)", Fault.ELECTRODE, np.full(u.n, hv), parts=parts, note=note
    )


def partial_leak(
    board_name: str = "seed",
    duration: float = 0.4,
    onset: float = 0.2,
    rp: float = 30e6,
    hv: float = 3000.0,
    swing: float = 0.0,
    f: float = 0.5,
    seed: int = 0,
) -> FaultStream:
    """A partial leak of the dielectric under kV: Rp drops from ∞ to ``rp`` at ``onset``
    with a loss tangent far below ``max_tan_delta`` (0.009 for 30 MΩ at 1 kHz and
    Ca(3 kV) = 596 pF), so only the DC balance sees it.

    The simulated supply reaches the transducer at DC only through its bleeder Rpp
    (6.4 GΩ; seed eq. A1-10): the leak discharges Cf and Ca through Rp with the time
    constant (Cf + Ca)·(Rp ∥ Rpp) (11 ms for 3 MΩ, 0.11 s for 30 MΩ), so the leak current
    the junction sees decays with it.

    Parameters
    ----------
    board_name : {"seed", "upgrade"}
        Set-up.
    duration, onset : float
        Length and onset, s.
    rp : float
        Parallel resistance of the leak, Ω.
    hv : float
        HV drive's mean, V.
    swing : float
        HV drive's sine amplitude, V (0: steady).
    f : float
        HV drive's frequency, Hz.
    seed : int
        Noise seed.

    Returns
    -------
    FaultStream
        ``Fault.LEAK`` from ``onset`` on.
    """
    u = _setup(board_name, seed, duration, onset)
    r = _switched(u.n, u.k0, None, math.inf, rp)
    h = _drive(u.n, u.cfg.fs, hv, swing, f)
    drive = f"{hv:g} ± {swing:g} V at {f:g} Hz" if swing else f"{hv:g} V"
    return u.stream("partial leak", Fault.LEAK, h, rp=r, note=f"Rp ∞ → {rp / 1e6:g} MΩ at {drive}")


def charge_drift(
    board_name: str = "seed",
    duration: float = 2.6,
    pulse: tuple[float, float] = (0.9, 1.6),
    hv: float = 4000.0,
    offset: float = 0.12,
    seed: int = 0,
) -> FaultStream:
    """Space-charge / charge retention: after an HV pulse, Ca at 0 V sits ``offset``
    (relative) above its value before (seed Fig. 5: "slightly higher capacitance at 0 kV").

    Parameters
    ----------
    board_name : {"seed", "upgrade"}
        Set-up.
    duration : float
        Length, s.
    pulse : (float, float)
        Start and end of the HV pulse, s.
    hv : float
        Pulse HV, V.
    offset : float
        Relative rise of the 0 V capacitance after the pulse.
    seed : int
        Noise seed.

    Returns
    -------
    FaultStream
        ``Fault.DRIFT`` from ``pulse[1]`` on (the monitor compares Ca with its 0 V
        baseline only after ``HealthConfig.drift_settle`` at 0 V).
    """
    u = _setup(board_name, seed, duration, pulse[0])
    k1 = int(round(pulse[1] * u.cfg.fs))
    h = _switched(u.n, u.k0, k1, 0.0, hv)
    ca = hasel_ca(h)
    ca[k1:] *= 1.0 + offset
    note = f"Ca(0 V) +{offset:.0%} after a {hv / 1e3:g} kV pulse"
    return u.stream("charge drift", Fault.DRIFT, h, [(k1, u.n)], ca=ca, note=note)


#: Every fault scenario by name (each a function returning a :class:`FaultStream`).
SCENARIOS: dict[str, Callable[..., FaultStream]] = {
    "breakdown": breakdown,
    "open circuit": open_circuit,
    "short": short,
    "ADC clipping": clipping,
    "stuck channel": stuck_channel,
    "lost samples": lost_samples,
    "HV step transient": hv_transient,
    "electrode degradation": electrode_degradation,
    "electrode (one tone)": electrode_single_tone,
    "partial leak": partial_leak,
    "charge drift": charge_drift,
}


@dataclass
class LoopRun:
    """A closed loop through a fault (:func:`closed_loop`), one value per window.

    Attributes
    ----------
    t : ndarray
        Window end times, s.
    command : ndarray
        HV command, V.
    integral : ndarray
        The PID's integral term after each window, V.
    faults : ndarray of uint16
        Fault words.
    ca : ndarray
        Sensed capacitance, F.
    onset : int
        Window in which the fault starts.
    heal : int
        Window in which the fault ends (``len(t)`` if it does not).
    dt : float
        Window period, s.
    """

    t: np.ndarray
    command: np.ndarray
    integral: np.ndarray
    faults: np.ndarray
    ca: np.ndarray
    onset: int
    heal: int
    dt: float


def closed_loop(
    fault: str = "open circuit",
    board_name: str = "seed",
    duration: float = 1.0,
    onset: float = 0.5,
    heal: float | None = None,
    health: Any = None,
    setpoint: float = 600e-12,
    seed: int = 0,
) -> LoopRun:
    """Capacitance control through the fused pipeline on the simulator, with a fault.

    The plant is the quasi-static load of :func:`hasel_ca` behind the Trek supply; the
    pipeline's PID (integral-dominated, gains from the plant's slope at the setpoint)
    drives the HV so that the sensed Ca tracks ``setpoint``; the DAC interpolates the
    command linearly across each window. From ``onset`` the fault acts:
    ``"open circuit"`` (Ca → 1 pF), ``"breakdown"`` (Rp → 1 MΩ) or ``"short"`` (Rp → 10 Ω);
    it ends at ``onset + heal`` (self-healing) if ``heal`` is given.

    Parameters
    ----------
    fault : {"open circuit", "breakdown", "short"}
        What happens at ``onset``.
    board_name : {"seed", "upgrade"}
        Set-up.
    duration, onset : float
        Length and fault onset, s.
    heal : float, optional
        Fault duration, s (None: to the end).
    health : HealthConfig, optional
        Health monitor (default: ``HealthConfig()``).
    setpoint : float
        Capacitance setpoint, F.
    seed : int
        Noise seed.

    Returns
    -------
    LoopRun
    """
    from selfsense._core import Simulator
    from selfsense.health import HealthConfig
    from selfsense.pipeline import records

    faults_at = {"open circuit": (1e-12, math.inf), "breakdown": (None, 1e6), "short": (None, 10.0)}
    if fault not in faults_at:
        raise ValueError(f"fault must be one of {sorted(faults_at)}, got {fault!r}")
    cfg, n = board(board_name, seed)
    dt = n / cfg.fs
    windows = int(round(duration / dt))
    k_on = int(round(onset / dt))
    k_off = windows if heal is None else k_on + int(round(heal / dt))
    v0 = 5500.0 * math.sqrt((setpoint - 150e-12) / 1.5e-9)
    slope = 2 * 1.5e-9 * v0 / 5500.0**2  # dCa/dV at the setpoint, F/V
    pid = dict(
        kp=0.2 / slope,
        ki=2 * math.pi * 5.0 / slope,
        kd=0.0,
        out_min=0.0,
        out_max=8000.0,
        int_min=0.0,
        int_max=8000.0,
    )
    s = FaultStream("loop", cfg, n, np.zeros((0, 2), np.int32), Fault(0), [], np.zeros(0))
    pipe = s.pipeline(pid=pid, health=health if health is not None else HealthConfig())
    sim = Simulator(cfg.to_dict())
    sim.settle(v0 / TREK_GAIN, float(hasel_ca(v0)), math.inf)
    pipe.setpoint = setpoint
    pipe.integral = v0
    out = {k: np.full(windows, np.nan) for k in ("command", "integral", "faults", "ca")}
    prev = cmd = v0
    for k in range(-1, windows):
        ca_f, rp_f = faults_at[fault] if k_on <= k < k_off else (None, math.inf)
        ca = hasel_ca(prev + (cmd - prev) * (np.arange(1, n + 1) / n)) if ca_f is None else ca_f
        # the DAC interpolates the command across the window (first-order hold): a step
        # once per window through the 350 V/µs amplifier would itself hit the junction
        # (and so would a step of Ca under kV: the load follows the ramp)
        ramp = prev + (cmd - prev) * (np.arange(1, n + 1) / n)
        codes, _ = sim.process(n, ramp / TREK_GAIN, ca, rp_f, False)
        r = records(pipe.process(codes.astype(np.int32)))
        prev, cmd = cmd, (pipe.command if math.isfinite(pipe.command) else cmd)
        if k >= 0:
            out["command"][k] = pipe.command
            out["integral"][k] = pipe.integral
            out["faults"][k] = r["faults"][-1]
            out["ca"][k] = r["ca"][-1]
    return LoopRun(
        (np.arange(windows) + 1) * dt,
        out["command"],
        out["integral"],
        out["faults"].astype(np.uint16),
        out["ca"],
        k_on,
        k_off,
        dt,
    )
