"""The seed paper's experiments (Figs. 2b, 2d, 3 and 5) in simulation.

Every run has the same signal path:

    HV command (function of t, DAC updated at ``dac_rate``) → :class:`~selfsense.control.Amplifier`
    (Trek 50/12-like) → transducer ``step`` (block stepping) → :class:`~selfsense.control.SensingSource`
    (quasi-static exact sensing network per sample, chain, ADC noise) → sensing-only fused
    pipeline → capacitance per window.

The truth (the model's displacement, capacitance and stretch) is taken at the last sample of
each window, i.e. at the instant the estimate becomes available in real time, so the
estimate carries the window's latency (``window_length / (2 fs)``: 5 ms at the seed's
rates, 0.5 ms in the upgrade) as a real-time sensor would.

**What is simulated quasi-statically.** The sensing network is solved at its steady state
for each sample's capacitance: the HV-coupled current ``v·dC/dt``, the HV supply's ripple and
noise (the seed's ≈ 40 kHz ripple and 0-2 kHz noise, its 100 pF p-p with HV on) and the
EMCO's distortion are not in this model (the circuit simulator ``selfsense.sim`` adds them);
the only noise is white ADC noise (``noise_codes``). The trial-to-trial spread therefore
comes from ADC noise alone, not from actuator-to-actuator or run-to-run variation.

Each experiment is a set of seeded :class:`~selfsense.experiments.executor.Trial` s run by
:func:`~selfsense.experiments.executor.run_trials` (serial, process pool or Dask), then
analysed in the caller. All numbers are SI unless a key says otherwise.
"""

from __future__ import annotations

import functools
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from selfsense._rates import BoardRates
from selfsense.errors import ParameterError, UnknownNameError
from selfsense.experiments.executor import Trial, timed_trials, trial_seed, trials

__all__ = [
    "PAPER",
    "SensingConfig",
    "SensedRun",
    "trek_board",
    "sense",
    "sense_trial",
    "fig2b",
    "fig2d",
    "fig3",
    "fig5",
    "write_figures",
]

#: The seed's reported numbers for these figures.
PAPER = {
    "fig2b_rmse": 0.0299,
    "fig2d_rmse": 0.0048,
    "fig3_r2_peano": 0.992,
    "fig3_r2_folded": 0.987,
    "fig3_nrmse_amplitude": 0.04,
    "fig3_nrmse_freq_le_1hz_max": 0.10,
    "fig5_noise_pp_no_hv_pF": 1.0,
    "fig5_noise_pp_hv_0g_pF": 100.0,
    "fig5_noise_pp_hv_100g_pF": 50.0,
}

AMPLITUDES = (500.0, 1000.0, 1500.0, 2000.0, 2500.0)
FREQUENCIES = (0.1, 0.2, 0.5, 1.0, 2.0, 3.0, 4.0, 5.0)
OFFSET = 3500.0
LOADS = {"peano": 0.200, "folded": 0.150}  # kg


def trek_board(name: str = "seed") -> Any:
    """A board preset with the Trek 50/12's output network (:meth:`Supply.trek_50_12`) as
    its supply: the paper's Figs. 2-5 drive their devices with the Trek amplifier.

    Parameters
    ----------
    name : str
        Board preset.

    Returns
    -------
    Board
    """
    from selfsense.board import Board
    from selfsense.circuit import Supply

    return Board.preset(name).replace(supply=Supply.trek_50_12())


@dataclass(frozen=True)
class SensingConfig(BoardRates):
    """The board, windows and noise of the sensing path.

    Attributes
    ----------
    name : str
        Label.
    board : Board
        The set-up (given as anything :func:`selfsense.board.resolve` takes; default
        :meth:`Board.seed`): the sample rate, the sensing tone, the network, the supply
        network and both channels' chains of the sensing source and of the pipeline.
    window_length : int
        Demodulation window, samples.
    hop : int
        Samples per update.
    noise_codes : float
        ADC noise, codes rms.
    window : str
        Detector window.
    dac_rate : float
        Update rate of the HV command into the amplifier, Hz.
    """

    name: str = "seed"
    board: Any = None
    window_length: int = 400
    hop: int = 400
    noise_codes: float = 0.5
    window: str = "rect"
    dac_rate: float = 1000.0

    def __post_init__(self) -> None:
        from selfsense.board import resolve

        object.__setattr__(self, "board", resolve(self.board))

    @classmethod
    def seed(cls, noise_codes: float = 0.5) -> SensingConfig:
        """The seed board driven by the Trek (:func:`trek_board` of :meth:`Board.seed`:
        40 kHz ADC, 1 kHz sine), 400-sample windows (100 Hz updates).

        Parameters
        ----------
        noise_codes : float
            ADC noise, codes rms.
        """
        return cls("seed", trek_board("seed"), 400, 400, noise_codes)

    @classmethod
    def upgrade(cls, noise_codes: float = 0.5) -> SensingConfig:
        """The proposed upgrade driven by the Trek (:func:`trek_board` of
        :meth:`Board.upgrade`: 1 MHz ADC, 10 kHz sine, 16-bit converters), 1000-sample
        windows (1 kHz updates).

        Parameters
        ----------
        noise_codes : float
            ADC noise, codes rms (the same noise as the seed by default).
        """
        return cls("upgrade", trek_board("upgrade"), 1000, 1000, noise_codes)

    @classmethod
    def named(cls, name: str, noise_codes: float = 0.5) -> SensingConfig:
        """``"seed"`` or ``"upgrade"`` (above: the Trek's output network on the preset),
        or any other board preset or board file as it is (its own supply network), with
        10-cycle windows.

        Parameters
        ----------
        name : str
            Configuration name, board preset or board file (.toml/.json).
        noise_codes : float
            ADC noise, codes rms.
        """
        from selfsense.board import Board, default_window, resolve

        if name == "seed":
            return cls.seed(noise_codes)
        if name == "upgrade":
            return cls.upgrade(noise_codes)
        if not isinstance(name, str) or not (
            name in Board.presets() or name.lower().endswith((".toml", ".json"))
        ):
            raise UnknownNameError(
                f"config must be 'seed', 'upgrade', a board preset {tuple(Board.presets())} "
                f"or a board file, got {name!r}",
                parameter="config",
                value=name,
            )
        b = resolve(name)
        n = default_window(b.fs, b.f)
        return cls(name, b, n, n, noise_codes)

    @property
    def update_period(self) -> float:
        """Time between capacitance estimates, s."""
        return self.hop / self.fs


@dataclass
class SensedRun:
    """One sensed run, one row per window (at the window's last sample).

    Attributes
    ----------
    t : ndarray
        Time at the end of each window, s.
    ca : ndarray
        Self-sensed capacitance, F.
    c_true : ndarray
        The model's capacitance at that instant, F.
    x_true : ndarray
        The model's displacement (or imposed extension) at that instant, m.
    hv : ndarray
        HV at the actuator, V.
    x_est : ndarray or None
        The pipeline's calibrated output per window (displacement, m) when it carried a
        calibration, else None.
    """

    t: np.ndarray
    ca: np.ndarray
    c_true: np.ndarray
    x_true: np.ndarray
    hv: np.ndarray
    x_est: np.ndarray | None = None

    def as_dict(self) -> dict[str, np.ndarray]:
        """The arrays by name (``x_est`` only when present)."""
        d = dict(t=self.t, ca=self.ca, c_true=self.c_true, x_true=self.x_true, hv=self.hv)
        if self.x_est is not None:
            d["x_est"] = self.x_est
        return d


def sense(
    transducer: Any,
    duration: float,
    config: SensingConfig,
    seed: int,
    hv: Callable[[np.ndarray], np.ndarray] | None = None,
    load: float = 0.0,
    load_fn: Callable[[np.ndarray], np.ndarray] | None = None,
    state: Any = None,
    block_time: float = 0.1,
    calibration: Any = None,
    chunk: int | None = None,
) -> SensedRun:
    """Drive a transducer and self-sense it through the amplifier, sensing source and pipeline.

    Parameters
    ----------
    transducer : selfsense.transducers.Transducer
        The device.
    duration : float
        Simulated time, s.
    config : SensingConfig
        Rates and noise.
    seed : int
        ADC noise seed.
    hv : callable, optional
        Commanded HV ``hv(t)`` (V) for an array of times (s), sampled at each DAC update and
        held; None for no HV (0 V, no amplifier).
    load : float
        Constant load (N; for the stretch sensor the imposed extension, m).
    load_fn : callable, optional
        Per-sample load ``load_fn(t)`` instead of ``load``.
    state : optional
        Initial transducer state (default: rest at ``hv(0)`` and the initial load).
    block_time : float
        Simulated time per Python-level block, s (the work inside a block is vectorised).
    calibration : selfsense.calibration.Calibration, optional
        Capacitance (F) → displacement (m) map carried *inside* the fused pipeline: the
        run's ``x_est`` is then the core's per-window output, as on the real-time path.
    chunk : int, optional
        Feed the pipeline in chunks of this many samples (a serial link's packets; window
        boundaries need not align with them). Default: one chunk per block.

    Returns
    -------
    SensedRun
    """
    from selfsense.control.loop import Amplifier, SensingSource
    from selfsense.pipeline import build_pipeline, records

    c = config
    src = SensingSource(c.board, noise_codes=c.noise_codes, seed=int(seed) % (2**63))
    pipe = build_pipeline(
        board=c.board,
        window_length=c.window_length,
        hop=c.hop,
        window=c.window,
        calibration=calibration,
    )
    if chunk is not None and int(chunk) < 1:
        raise ParameterError(
            f"chunk must be >= 1 sample, got {chunk}", parameter="chunk", value=chunk
        )
    amp = Amplifier()
    dt = 1.0 / c.fs
    m = max(1, int(round(c.fs / c.dac_rate)))  # samples per DAC update
    per_block = max(1, int(round(block_time * c.fs / m)))
    B = m * per_block
    n_total = int(round(duration * c.fs))
    l0 = float(load_fn(np.zeros(1))[0]) if load_fn is not None else float(load)
    v_now = float(np.asarray(hv(np.zeros(1)))[0]) if hv is not None else 0.0
    if state is None:
        state = transducer.initial_state(v_now, l0)
    c_now = float(transducer.observe(state)[0])
    N, hop = c.window_length, c.hop
    next_end = N - 1
    ca_l, xe_l, ct_l, x_l, hv_l, e_l = [], [], [], [], [], []
    for b0 in range(0, n_total, B):
        nb = min(B, n_total - b0)
        if hv is not None:
            starts = np.arange(0, nb, m)
            cmds = np.asarray(hv((b0 + starts) * dt), float)
            parts = []
            for s, cmd in zip(starts.tolist(), cmds.tolist(), strict=True):
                seg = amp.block(v_now, cmd / amp.gain, min(m, nb - s), dt, c_now)
                v_now = float(seg[-1])
                parts.append(seg)
            hvs = np.concatenate(parts)
        else:
            hvs = np.zeros(nb)
        lb = load_fn((b0 + np.arange(nb) + 1) * dt) if load_fn is not None else l0
        state, C, x = transducer.step(state, hvs, lb, dt)
        C = np.asarray(C, float)
        x = np.asarray(x, float)
        c_now = float(C[-1])
        codes = src.block(C)
        step = nb if chunk is None else int(chunk)
        for j in range(0, nb, step):
            rec = records(pipe.process(codes[j : j + step]))
            ca_l.append(rec["ca"])
            xe_l.append(rec["x"])
        if next_end < b0 + nb:
            idx = np.arange(next_end, b0 + nb, hop)
            loc = idx - b0
            ct_l.append(C[loc])
            x_l.append(x[loc])
            hv_l.append(hvs[loc])
            e_l.append(idx)
            next_end = int(idx[-1]) + hop
    ca = np.concatenate(ca_l) if ca_l else np.empty(0)
    ends = np.concatenate(e_l) if e_l else np.empty(0, int)
    k = min(len(ca), len(ends))
    cat = lambda lst: np.concatenate(lst)[:k] if lst else np.empty(0)  # noqa: E731
    x_est = np.concatenate(xe_l)[:k] if calibration is not None and xe_l else None
    return SensedRun((ends[:k] + 1) * dt, ca[:k], cat(ct_l), cat(x_l), cat(hv_l), x_est)


# ---------------------------------------------------------------------------------------
# drives and devices


@functools.cache
def _device(kind: str, retention: bool = False):
    from selfsense.transducers import CircularDea, FoldedHasel, PeanoHasel, StretchSensor
    from selfsense.transducers.hasel import PeanoHaselParams

    if kind == "peano":
        return (
            PeanoHasel(PeanoHaselParams(retention_gain=0.35, retention_time=40.0))
            if retention
            else PeanoHasel()
        )
    if kind == "folded":
        return FoldedHasel()
    if kind == "dea":
        return CircularDea()
    if kind == "stretch":
        return StretchSensor()
    raise UnknownNameError(f"unknown device {kind!r}", parameter="device", value=kind)


def _sine_hv(offset: float, amplitude: float, freq: float, lead: float):
    def hv(t):
        t = np.asarray(t, float)
        return offset + amplitude * np.sin(2 * np.pi * freq * (t - lead))

    return hv


def _dea_hv(peak: float, freq: float, ramp: float, pre: float):
    def hv(t):
        t = np.asarray(t, float)
        tt = np.maximum(t - pre, 0.0)
        return peak * np.minimum(1.0, tt / ramp) * 0.5 * (1 - np.cos(2 * np.pi * freq * tt))

    return hv


def _trapezoid_hv(peak: float, period: float, pre: float):
    # 0.05 Hz, asymmetric (as docs/transducers.md's Fig. (f)): 50 % slow rise, 20 % hold at
    # the peak, 20 % fall, 10 % at 0 V
    def hv(t):
        ph = (np.maximum(np.asarray(t, float) - pre, 0.0) / period) % 1.0
        return np.interp(ph, [0.0, 0.5, 0.7, 0.9, 1.0], [0.0, peak, peak, 0.0, 0.0])

    return hv


def _stretch_pattern(seed: int, duration: float, pre: float, peak: float = 0.012):
    """A smooth random stretch pattern (sum of 6 random sines, 0.15-1.5 Hz), 0..peak m."""
    rng = np.random.default_rng(seed)
    f = rng.uniform(0.15, 1.5, 6)
    ph = rng.uniform(0, 2 * np.pi, 6)
    a = rng.uniform(0.3, 1.0, 6)
    tt = np.linspace(0, duration, 4001)
    raw = (a[None, :] * np.sin(2 * np.pi * f[None, :] * tt[:, None] + ph)).sum(1)
    lo, hi = raw.min(), raw.max()

    def ext(t):
        t = np.asarray(t, float)
        s = np.maximum(t - pre, 0.0)
        r = (a[None, :] * np.sin(2 * np.pi * f[None, :] * s[:, None] + ph)).sum(1)
        e = peak * (r - lo) / (hi - lo)
        ramp = np.clip(s / 1.0, 0, 1)  # ease in from the mount over 1 s
        return np.clip(e * ramp, 0.0, None)

    return ext


def _cycles(freq: float) -> int:
    return 5 if freq >= 0.5 else 3


def sense_trial(task: Trial) -> dict[str, Any]:
    """Run one seeded trial of any experiment here (the function the executors map).

    Parameters
    ----------
    task : Trial
        ``task.params["experiment"]`` is ``"fig3"`` (``device``, ``amplitude``, ``frequency``,
        ``cycles``, ``lead``), ``"fig2b"``, ``"fig2d"`` (``duration``) or ``"fig5"``
        (``mass``, ``drive``, ``duration``, ``retention``, ``v_retained``); every experiment
        also takes ``config`` and ``noise_codes``. The noise comes from ``task.seed`` only.

    Returns
    -------
    dict
        The :class:`SensedRun` arrays, plus ``key``, ``seed`` and ``cpu_s`` (this trial's
        process CPU time, s).
    """
    from selfsense.transducers import weight

    p = dict(task.params)
    cfg = SensingConfig.named(p.get("config", "seed"), p.get("noise_codes", 0.5))
    t0 = time.process_time()
    exp = p["experiment"]
    if exp == "fig3":
        dev = _device(p["device"])
        f, a, lead = p["frequency"], p["amplitude"], p.get("lead", 0.5)
        dur = lead + p.get("cycles", _cycles(f)) / f
        run = sense(
            dev,
            dur,
            cfg,
            task.seed,
            hv=_sine_hv(OFFSET, a, f, lead),
            load=weight(LOADS[p["device"]]),
        )
    elif exp == "fig2b":
        pre = 0.5
        run = sense(
            _device("dea"),
            pre + p.get("duration", 12.0),
            cfg,
            task.seed,
            hv=_dea_hv(4400.0, 0.5, p.get("ramp", 10.0), pre),
        )
    elif exp == "fig2d":
        pre, dur = 0.5, p.get("duration", 20.0)
        run = sense(
            _device("stretch"),
            pre + dur,
            cfg,
            task.seed,
            hv=None,
            load_fn=_stretch_pattern(p.get("pattern_seed", 7), dur, pre),
        )
    elif exp == "fig5":
        dev = _device("peano", p.get("retention", True))
        load = weight(p.get("mass", 0.02))
        st = None
        if "v_retained" in p:
            st = dev.initial_state(0.0, load, v_retained=p["v_retained"])
        hv = (
            _trapezoid_hv(5500.0, 20.0, 0.5)
            if p.get("drive", "trapezoid") == "trapezoid"
            else (lambda t, v=float(p["drive"]): np.full(np.shape(t), v))
        )
        run = sense(dev, p.get("duration", 40.5), cfg, task.seed, hv=hv, load=load, state=st)
    else:
        raise UnknownNameError(f"unknown experiment {exp!r}", parameter="experiment", value=exp)
    out: dict[str, Any] = run.as_dict()
    out.update(key=task.key, seed=task.seed, cpu_s=time.process_time() - t0)
    return out


# ---------------------------------------------------------------------------------------
# Fig. 2b and 2d


def _relative_change(r: dict, c0_model: float) -> tuple[float, np.ndarray, np.ndarray]:
    """ΔC/C0 sensed (C0: the sensed mean over the first 0.5 s, its first window left out)
    and modelled (C0: ``c0_model``), and the rmse between them after the first 0.5 s."""
    pre = r["t"] <= 0.5
    c0_s = float(np.nanmean(r["ca"][pre][1:])) if pre.sum() > 1 else float(r["ca"][0])
    dc_s = r["ca"] / c0_s - 1
    dc_m = r["c_true"] / c0_model - 1
    d = ~pre & np.isfinite(dc_s)
    return float(np.sqrt(np.mean((dc_s[d] - dc_m[d]) ** 2))), dc_s, dc_m


def _run(tasks, executor, workers, progress, scheduler, desc):
    return timed_trials(sense_trial, tasks, executor, workers, progress, scheduler, desc)


def fig2b(
    config: str = "seed",
    seed: int = 0,
    noise: bool = True,
    duration: float = 12.0,
    executor: Any = "local",
    workers: int | None = None,
    progress: bool = False,
    scheduler: Any = None,
) -> dict:
    """Seed Fig. 2b: circular DEA, 0 → 4.4 kV at 0.5 Hz with rising amplitude.

    ΔC/C0 from self-sensing (C0: the sensed mean over the first 0.5 s at 0 V) against the
    λr⁴ − 1 of the model's stretch at the same instants.

    Parameters
    ----------
    config : str
        :meth:`~selfsense.experiments.paper.SensingConfig.named`: ``"seed"``, ``"upgrade"``
        or another board preset or board file.
    seed : int
        Base seed.
    noise : bool
        ADC noise on (0.5 codes rms) or off.
    duration : float
        Driven time, s (the amplitude ramps over the first 10 s, or 5/6 of a shorter run).
    executor, workers, progress, scheduler
        See :func:`~selfsense.experiments.executor.run_trials`.

    Returns
    -------
    dict
        ``rmse`` (of ΔC/C0, the paper's 0.0299), ``peak_model``, ``peak_sensed``, arrays
        ``t``, ``dc_sensed``, ``dc_model``, ``hv``, and ``wall_s``.
    """
    params = dict(
        experiment="fig2b",
        config=config,
        noise_codes=0.5 if noise else 0.0,
        duration=duration,
        ramp=min(10.0, duration * 5 / 6),
    )
    [r], wall = _run(
        [Trial(("fig2b", config), params, trial_seed(seed, "fig2b"))],
        executor,
        workers,
        progress,
        scheduler,
        "Fig. 2b",
    )
    rmse, dc_s, dc_m = _relative_change(r, float(_device("dea").quasi_static(0.0).capacitance))
    return dict(
        rmse=rmse,
        peak_model=float(dc_m.max()),
        peak_sensed=float(np.nanmax(dc_s)),
        t=r["t"],
        dc_sensed=dc_s,
        dc_model=dc_m,
        hv=r["hv"],
        wall_s=wall,
        cpu_s=r["cpu_s"],
    )


def fig2d(
    config: str = "seed",
    seed: int = 0,
    noise: bool = True,
    duration: float = 20.0,
    executor: Any = "local",
    workers: int | None = None,
    progress: bool = False,
    scheduler: Any = None,
) -> dict:
    """Seed Fig. 2d: stretch sensor (mounted at 6.5 cm) under a random stretch pattern, no HV.

    ΔC/C0 from self-sensing (C0: sensed at the mount) against λ − 1 of the imposed stretch.

    Parameters
    ----------
    config : str
        :meth:`~selfsense.experiments.paper.SensingConfig.named`: ``"seed"``, ``"upgrade"``
        or another board preset or board file.
    seed : int
        Base seed (noise; the stretch pattern is fixed).
    noise : bool
        ADC noise on or off.
    duration : float
        Stretched time, s.
    executor, workers, progress, scheduler
        See :func:`~selfsense.experiments.executor.run_trials`.

    Returns
    -------
    dict
        ``rmse`` (the paper's 0.0048), ``range`` of ΔC/C0, arrays ``t``, ``dc_sensed``,
        ``dc_model``, ``extension``, and ``wall_s``.
    """
    params = dict(
        experiment="fig2d", config=config, noise_codes=0.5 if noise else 0.0, duration=duration
    )
    [r], wall = _run(
        [Trial(("fig2d", config), params, trial_seed(seed, "fig2d"))],
        executor,
        workers,
        progress,
        scheduler,
        "Fig. 2d",
    )
    c0_m = float(_device("stretch").quasi_static(0.0, 0.0).capacitance)
    rmse, dc_s, dc_m = _relative_change(r, c0_m)
    return dict(
        rmse=rmse,
        range=float(np.ptp(dc_m)),
        t=r["t"],
        dc_sensed=dc_s,
        dc_model=dc_m,
        extension=r["x_true"],
        wall_s=wall,
        cpu_s=r["cpu_s"],
    )


# ---------------------------------------------------------------------------------------
# Fig. 3


def fig3(
    config: str = "seed",
    n_trials: int = 10,
    devices: tuple[str, ...] = ("peano", "folded"),
    amplitudes: tuple[float, ...] = AMPLITUDES,
    frequencies: tuple[float, ...] = FREQUENCIES,
    cycles: int | None = None,
    seed: int = 0,
    noise_codes: float = 0.5,
    form: str = "poly2",
    executor: Any = "process",
    workers: int | None = None,
    progress: bool = True,
    scheduler: Any = None,
) -> dict:
    """Seed Fig. 3: offline characterisation of the Peano-HASEL (200 g) and folded HASEL (150 g).

    Conditions: amplitudes (3.5 kV offset, 0.5 Hz) and frequencies (2.5 kV amplitude,
    3.5 kV offset), ``n_trials`` seeded trials each; each run has a 0.5 s lead-in (discarded)
    and 5 cycles (3 below 0.5 Hz) unless ``cycles`` is given. Per device, one calibration
    (``form``, the paper's 2nd-order polynomial) is fitted on the pooled capacitance and
    true displacement of all trials of all amplitudes and of the frequencies ≤ 1 Hz; every
    run is then scored against the truth.

    Parameters
    ----------
    config : str
        :meth:`~selfsense.experiments.paper.SensingConfig.named`: ``"seed"``, ``"upgrade"``
        or another board preset or board file.
    n_trials : int
        Trials per condition.
    devices : tuple of str
        ``"peano"`` and/or ``"folded"``.
    amplitudes : tuple of float
        HV amplitudes at 0.5 Hz, V.
    frequencies : tuple of float
        HV frequencies at 2.5 kV amplitude, Hz.
    cycles : int, optional
        Cycles per run (default 5, 3 below 0.5 Hz).
    seed : int
        Base seed of the sweep.
    noise_codes : float
        ADC noise, codes rms.
    form : str
        Calibration form for :func:`selfsense.calibration.fit`.
    executor, workers, progress, scheduler
        See :func:`~selfsense.experiments.executor.run_trials`.

    Returns
    -------
    dict
        ``devices[name]`` with ``calibration``, ``r2`` (pooled calibration data; the
        paper's 0.992 / 0.987), ``r2_trials`` (mean, std over trials), ``amplitude`` and
        ``frequency`` tables (condition values, ``nrmse_mean``/``nrmse_std``,
        ``lag_deg_mean``/``lag_deg_std``, ``r2_mean``), ``typical`` (0.5 Hz, 2.5 kV trace of
        trial 0: ``t``, ``x_true``, ``x_est``), ``scatter`` (pooled ``x_true``, ``x_est``) and
        ``range_mm``; plus ``wall_s``, ``cpu_s`` (sum over trials), ``n_runs``, ``config``.
    """
    from selfsense.calibration import fit, metrics

    conds = []
    for d in devices:
        for a in amplitudes:
            conds.append(
                (
                    (d, "amp", float(a)),
                    dict(
                        experiment="fig3",
                        config=config,
                        noise_codes=noise_codes,
                        device=d,
                        amplitude=float(a),
                        frequency=0.5,
                        **({"cycles": cycles} if cycles else {}),
                    ),
                )
            )
        for f in frequencies:
            conds.append(
                (
                    (d, "freq", float(f)),
                    dict(
                        experiment="fig3",
                        config=config,
                        noise_codes=noise_codes,
                        device=d,
                        amplitude=2500.0,
                        frequency=float(f),
                        **({"cycles": cycles} if cycles else {}),
                    ),
                )
            )
    tasks = trials(conds, n_trials, base_seed=seed)
    # longest first: better packing on few workers
    order = sorted(
        range(len(tasks)),
        key=lambda i: (
            -(tasks[i].params.get("cycles") or _cycles(tasks[i].params["frequency"]))
            / tasks[i].params["frequency"]
        ),
    )
    res_sorted, wall = _run(
        [tasks[i] for i in order],
        executor,
        workers,
        progress,
        scheduler,
        f"Fig. 3 ({config}, {len(tasks)} runs)",
    )
    res: list[Any] = [None] * len(tasks)
    for j, i in enumerate(order):
        res[i] = res_sorted[j]
    cfg = SensingConfig.named(config)
    dt = cfg.update_period
    out: dict[str, Any] = dict(
        config=config,
        wall_s=wall,
        cpu_s=float(sum(r["cpu_s"] for r in res)),
        n_runs=len(res),
        devices={},
    )
    for d in devices:
        mine = [(t, r) for t, r in zip(tasks, res, strict=True) if t.key[0] == d]

        def steady(t, r):
            keep = r["t"] > t.params.get("lead", 0.5)
            return r["ca"][keep], r["x_true"][keep]

        cal_rows = [steady(t, r) for t, r in mine if t.key[1] == "amp" or t.key[2] <= 1.0]
        ca_cal = np.concatenate([a for a, _ in cal_rows])
        x_cal = np.concatenate([b for _, b in cal_rows])
        cal = fit(ca_cal, x_cal, form)
        r2 = metrics(x_cal, cal(ca_cal))["r2"]
        per_trial_r2 = []
        for i in range(n_trials):
            rows = [
                steady(t, r)
                for t, r in mine
                if t.key[-1] == i and (t.key[1] == "amp" or t.key[2] <= 1.0)
            ]
            a_ = np.concatenate([a for a, _ in rows])
            b_ = np.concatenate([b for _, b in rows])
            per_trial_r2.append(metrics(b_, cal(a_))["r2"])
        tables = {}
        for kind, values in (("amp", amplitudes), ("freq", frequencies)):
            tab: dict[str, Any] = dict(
                values=np.asarray(values, float),
                nrmse_mean=[],
                nrmse_std=[],
                lag_deg_mean=[],
                lag_deg_std=[],
                r2_mean=[],
                rmse_mm_mean=[],
            )
            for v in values:
                sc = [(t, r) for t, r in mine if t.key[1] == kind and t.key[2] == float(v)]
                ms = []
                for t, r in sc:
                    ca, x = steady(t, r)
                    ms.append(metrics(x, cal(ca), dt=dt, f=t.params["frequency"]))
                for name, k in (("nrmse", "nrmse"), ("lag_deg", "lag_deg")):
                    vals = np.array([m[k] for m in ms])
                    tab[f"{name}_mean"].append(float(np.mean(vals)))
                    tab[f"{name}_std"].append(float(np.std(vals, ddof=1)) if len(vals) > 1 else 0.0)
                tab["r2_mean"].append(float(np.mean([m["r2"] for m in ms])))
                tab["rmse_mm_mean"].append(float(np.mean([m["rmse"] for m in ms])) * 1e3)
            tables["amplitude" if kind == "amp" else "frequency"] = {
                k: np.asarray(v) for k, v in tab.items()
            }
        typ = [
            (t, r) for t, r in mine if t.key[1] == "amp" and t.key[2] == 2500.0 and t.key[-1] == 0
        ]
        typical = {}
        if typ:
            t_, r_ = typ[0]
            typical = dict(t=r_["t"], x_true=r_["x_true"], x_est=cal(r_["ca"]), hv=r_["hv"])
        out["devices"][d] = dict(
            calibration=cal,
            r2=float(r2),
            r2_trials=(
                float(np.mean(per_trial_r2)),
                float(np.std(per_trial_r2, ddof=1)) if n_trials > 1 else 0.0,
            ),
            amplitude=tables["amplitude"],
            frequency=tables["frequency"],
            typical=typical,
            scatter=dict(x_true=x_cal, x_est=cal(ca_cal)),
            range_mm=float(np.ptp(x_cal) * 1e3),
        )
    return out


# ---------------------------------------------------------------------------------------
# Fig. 5


def fig5(
    config: str = "seed",
    seed: int = 0,
    cycles: int = 5,
    executor: Any = "local",
    workers: int | None = None,
    progress: bool = False,
    scheduler: Any = None,
) -> dict:
    """Seed Fig. 5: sensitivity. A 0.05 Hz trapezoid 0 → 5.5 kV on a Peano-HASEL with charge
    retention (κ = 0.35, τr = 40 s) and 20 g; capacitance noise with and without HV; a 20 g
    load detected at 0 V.

    Runs (3 s each unless stated): the trapezoid (``cycles`` × 20 s, 20 g); 0 V held on a
    fresh actuator with 0 g and with 20 g; 0 V held with the voltage the model retains after
    the paper's 5 cycles, with 20 g and with 40 g (the 20 g added to the 20 g already on it);
    5.5 kV held with 0 g and with 100 g (HV on). Noise is the p-p of the sensed capacitance
    about a quadratic trend over the last 2 s of a hold.

    Parameters
    ----------
    config : str
        :meth:`~selfsense.experiments.paper.SensingConfig.named`: ``"seed"``, ``"upgrade"``
        or another board preset or board file.
    seed : int
        Base seed.
    cycles : int
        Trapezoid cycles.
    executor, workers, progress, scheduler
        See :func:`~selfsense.experiments.executor.run_trials`.

    Returns
    -------
    dict
        ``noise_pp_pF`` (``no_hv_0g``, ``hv_0g``, ``hv_100g``: p-p of the sensed capacitance
        about its mean over 2 s), ``detect_20g_fresh`` and ``detect_20g_retained``
        (``delta_pF``, ``noise_pp_pF``, ``detected``: ΔC > 2 × p-p noise; "retained" adds 20 g to
        20 g at 0 V after the trapezoid), the trapezoid trace
        (``t``, ``hv``, ``ca``, ``c_true``, ``x_true``), ``v_retained_end`` and ``wall_s``.
    """
    c = dict(experiment="fig5", config=config)
    dev = _device("peano", True)
    hvf = _trapezoid_hv(5500.0, 20.0, 0.5)
    # the model's retained voltage after the paper's 5 cycles (end of the last 0 V hold)
    tt = np.arange(0, 0.5 + 20.0 * 5, 2e-3)
    st, _, _ = dev.step(dev.initial_state(0.0, 0.0, v_retained=0.0), hvf(tt), 0.02 * 9.80665, 2e-3)
    v_ret = float(st.v_retained) if hasattr(st, "v_retained") else 0.0
    specs = {
        "trapezoid": dict(c, mass=0.02, drive="trapezoid", duration=0.5 + 20.0 * cycles),
        "fresh_0g": dict(c, mass=0.0, drive=0.0, duration=3.0, v_retained=0.0),
        "fresh_20g": dict(c, mass=0.02, drive=0.0, duration=3.0, v_retained=0.0),
        "ret_20g": dict(c, mass=0.02, drive=0.0, duration=3.0, v_retained=v_ret),
        "ret_40g": dict(c, mass=0.04, drive=0.0, duration=3.0, v_retained=v_ret),
        "hv_0g": dict(c, mass=0.0, drive=5500.0, duration=3.0, v_retained=0.35 * 5500.0),
        "hv_100g": dict(c, mass=0.1, drive=5500.0, duration=3.0, v_retained=0.35 * 5500.0),
    }
    tasks = [Trial(("fig5", k), p, trial_seed(seed, "fig5", k)) for k, p in specs.items()]
    res, wall = _run(tasks, executor, workers, progress, scheduler, "Fig. 5")
    r = {t.key[1]: x for t, x in zip(tasks, res, strict=True)}

    def tail(name):
        a = r[name]["ca"]
        return a[r[name]["t"] > r[name]["t"][-1] - 2.0]

    def pp(name):
        # p-p about a quadratic trend (removes the slow drift of a relaxing, retaining actuator)
        a = tail(name)
        a = a[np.isfinite(a)]
        u = np.linspace(-1, 1, a.size)
        return float(np.ptp(a - np.polyval(np.polyfit(u, a, 2), u))) * 1e12

    noise = dict(no_hv_0g=pp("fresh_0g"), hv_0g=pp("hv_0g"), hv_100g=pp("hv_100g"))

    def detect(a, b):
        delta = abs(float(np.mean(tail(b)) - np.mean(tail(a)))) * 1e12
        nz = max(pp(a), pp(b))
        return dict(delta_pF=delta, noise_pp_pF=nz, detected=bool(delta > 2 * nz))

    tr = r["trapezoid"]
    return dict(
        noise_pp_pF=noise,
        detect_20g_fresh=detect("fresh_0g", "fresh_20g"),
        detect_20g_retained=detect("ret_20g", "ret_40g"),
        t=tr["t"],
        hv=tr["hv"],
        ca=tr["ca"],
        c_true=tr["c_true"],
        x_true=tr["x_true"],
        v_retained_end=v_ret,
        wall_s=wall,
    )


# ---------------------------------------------------------------------------------------
# figures


def write_figures(
    outdir: str,
    f2b: dict | None = None,
    f2d: dict | None = None,
    f3: dict | None = None,
    f3_up: dict | None = None,
    f5: dict | None = None,
) -> list[str]:
    """Write ``paper_fig2.png``, ``paper_fig3.png`` and ``paper_fig5.png`` into ``outdir``.

    Parameters
    ----------
    outdir : str
        Directory (created if missing).
    f2b, f2d : dict, optional
        Results of :func:`fig2b` and :func:`fig2d`.
    f3, f3_up : dict, optional
        Results of :func:`fig3` in the seed configuration and the upgrade.
    f5 : dict, optional
        Result of :func:`fig5`.

    Returns
    -------
    list of str
        Paths written.
    """
    import os

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    os.makedirs(outdir, exist_ok=True)
    written = []
    if f2b is not None or f2d is not None:
        fig, ax = plt.subplots(1, 2, figsize=(11, 3.6))
        if f2b is not None:
            ax[0].plot(f2b["t"], f2b["dc_model"], "k-", lw=1.2, label="model λr⁴ − 1")
            ax[0].plot(f2b["t"], f2b["dc_sensed"], "C3.", ms=2, label="self-sensing")
            ax[0].set(
                xlabel="t (s)",
                ylabel="ΔC/C0",
                title=f"(b) circular DEA, RMSE {f2b['rmse']:.4f} (paper 0.0299)",
            )
            ax[0].legend(loc="upper left")
        if f2d is not None:
            ax[1].plot(f2d["t"], f2d["dc_model"], "k-", lw=1.2, label="model λ − 1")
            ax[1].plot(f2d["t"], f2d["dc_sensed"], "C0.", ms=2, label="self-sensing")
            ax[1].set(
                xlabel="t (s)",
                ylabel="ΔC/C0",
                title=f"(d) stretch sensor, RMSE {f2d['rmse']:.4f} (paper 0.0048)",
            )
            ax[1].legend(loc="upper left")
        fig.tight_layout()
        p = os.path.join(outdir, "paper_fig2.png")
        fig.savefig(p, dpi=130)
        plt.close(fig)
        written.append(p)
    if f3 is not None:
        devs = list(f3["devices"])
        fig, ax = plt.subplots(3, 3, figsize=(14, 11))
        names = {"peano": "Peano-HASEL 200 g", "folded": "folded HASEL 150 g"}
        for j, d in enumerate(devs[:2]):
            D = f3["devices"][d]
            ty = D["typical"]
            if ty:
                ax[0, j].plot(ty["t"], ty["x_true"] * 1e3, "k-", lw=1.2, label="true")
                ax[0, j].plot(
                    ty["t"], ty["x_est"] * 1e3, "C3--", lw=1, label="self-sensing (poly2)"
                )
                ax[0, j].set(
                    xlabel="t (s)",
                    ylabel="displacement (mm)",
                    title=f"({'cd'[j]}) {names[d]}: 3.5 ± 2.5 kV, 0.5 Hz",
                )
                ax[0, j].legend(loc="upper right", fontsize=8)
            sc = D["scatter"]
            k = max(1, len(sc["x_true"]) // 4000)
            ax[1, j].plot(sc["x_true"][::k] * 1e3, sc["x_est"][::k] * 1e3, ".", ms=1.5, color="C0")
            lim = [np.nanmin(sc["x_true"]) * 1e3, np.nanmax(sc["x_true"]) * 1e3]
            ax[1, j].plot(lim, lim, "k-", lw=0.8)
            ax[1, j].set(
                xlabel="true (mm)",
                ylabel="estimated (mm)",
                title=f"({'ef'[j]}) {names[d]}: R² {D['r2']:.4f} (paper {PAPER['fig3_r2_' + d]})",
            )
        for res, style, lab in (
            (f3, "-o", "seed 40 kHz/100 Hz"),
            (f3_up, "--s", "upgrade 1 MHz/1 kHz"),
        ):
            if res is None:
                continue
            for j, d in enumerate(res["devices"]):
                D = res["devices"][d]
                A, F = D["amplitude"], D["frequency"]
                panels = (
                    (ax[0, 2], A["values"] / 1e3, A, "nrmse"),
                    (ax[1, 2], F["values"], F, "nrmse"),
                    (ax[2, 0], F["values"], F, "lag_deg"),
                )
                for a, xs, S, key in panels:
                    a.errorbar(
                        xs,
                        S[f"{key}_mean"],
                        S[f"{key}_std"],
                        fmt=style,
                        color=f"C{j}",
                        ms=4,
                        capsize=2,
                        label=f"{d}, {lab}",
                    )
        ax[0, 2].axhline(0.04, color="gray", ls=":", label="paper ≈ 0.04")
        ax[0, 2].set(
            xlabel="HV amplitude (kV), 0.5 Hz", ylabel="NRMSE", title="(g) NRMSE vs amplitude"
        )
        ax[0, 2].legend(fontsize=7)
        ax[1, 2].axhline(0.10, color="gray", ls=":", label="paper: < 0.10 up to 1 Hz")
        ax[1, 2].set(
            xlabel="HV frequency (Hz), 2.5 kV",
            ylabel="NRMSE",
            xscale="log",
            title="(h) NRMSE vs frequency",
        )
        ax[1, 2].legend(fontsize=7)
        ax[2, 0].axhline(0, color="gray", lw=0.5)
        ax[2, 0].set(
            xlabel="HV frequency (Hz)",
            ylabel="lag of estimate behind truth (deg)",
            xscale="log",
            title="(i) phase lag (negative: the estimate leads)",
        )
        ax[2, 0].legend(fontsize=7)
        for j, d in enumerate(devs[:2]):
            D = f3["devices"][d]
            cal = D["calibration"]
            sc = D["scatter"]
            ax[2, 1 + j].axis("off")
            try:
                co = [1e3 * v * 1e-9**k for k, v in enumerate(cal.raw_polynomial())]
                form = (
                    "x (mm) = "
                    + " + ".join(f"{v:.4g}·C^{k}" if k else f"{v:.4g}" for k, v in enumerate(co))
                    + ", C in nF"
                )
            except Exception:  # a non-polynomial form
                form = repr(cal)
            txt = (
                f"{names[d]} (seed config)\ncalibration: {form}"
                + f"\nR² pooled {D['r2']:.4f}, per trial {D['r2_trials'][0]:.4f} ± {D['r2_trials'][1]:.4f}"
                f"\ndisplacement range {D['range_mm']:.2f} mm"
            )
            ax[2, 1 + j].text(0, 0.9, txt, va="top", fontsize=8, wrap=True)
        fig.tight_layout()
        p = os.path.join(outdir, "paper_fig3.png")
        fig.savefig(p, dpi=120)
        plt.close(fig)
        written.append(p)
    if f5 is not None:
        fig, ax = plt.subplots(2, 1, figsize=(10, 6), sharex=True)
        ax[0].plot(f5["t"], f5["hv"] / 1e3, "k-")
        ax[0].set(
            ylabel="HV (kV)", title="Fig. 5: 0.05 Hz trapezoid, Peano-HASEL, 20 g, charge retention"
        )
        ax[1].plot(f5["t"], f5["c_true"] * 1e9, "k-", lw=1, label="model")
        ax[1].plot(f5["t"], f5["ca"] * 1e9, "C3.", ms=1.5, label="self-sensing")
        ax[1].set(xlabel="t (s)", ylabel="C (nF)")
        ax[1].legend()
        fig.tight_layout()
        p = os.path.join(outdir, "paper_fig5.png")
        fig.savefig(p, dpi=120)
        plt.close(fig)
        written.append(p)
    return written
