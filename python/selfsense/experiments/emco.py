"""Seed Fig. 6: the Peano-HASEL on the EMCO C80-like converter, through the circuit simulator.

Unlike Figs. 2-5 (quasi-static sensing source), every run here goes through the
time-domain circuit simulator (:mod:`selfsense.sim`, the Rust ``Simulator``): the EMCO
model (dead time, active rise, passive fall) makes the HV from a 0-5 V control input, the
network carries the HV-coupled current ``d(Ca·v)/dt`` and the converter's output noise, and
the board's two chains and ADCs produce the codes. Each 5 ms block the simulator runs with
the capacitance the actuator model produced over the previous block, and the actuator
(:class:`selfsense.transducers.PeanoHasel`, 137 g: the base load of the authors' own EMCO
C80 recordings; the paper does not state Fig. 6's) is then stepped under the simulated HV,
as :class:`selfsense.control.loop.CircuitPlant` does. The codes stream through a
sensing-only fused pipeline (:func:`selfsense.pipeline.build_pipeline`), and the
displacement is estimated offline with a 2nd-order polynomial fitted on the pooled
capacitance and true displacement of the three cases of each trial (the paper's procedure).

Drive: 0.1 Hz sine, 2.3 kV offset, amplitude (c) rising 0 → 1.5 kV, (d) constant 1.5 kV,
(e) falling 1.5 → 0 kV, linearly over the run (4 cycles by default, after a 1 s lead-in at
the offset that is discarded).

Supply noise (:func:`selfsense.sim.presets.emco_c80_noise`): the measured 0-2 kHz output
noise of the authors' C80 ripple files, and, in the variants that include it, the
interference the paper blames for the distortion above 3.3 kV: an oscillation of the
converter at the seed's sensing frequency (1 kHz) whose amplitude is zero up to 3.3 kV
and grows by ``slope`` (default 1 V rms per kV) above it, phased against the sensing
signal at Vm (computed from the network, :func:`opposing_tone_phase`). The onset and the
"same frequency, out of phase" are the paper's words; the growth law and level are
assumptions (see ``docs/reproduction.md``).
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from selfsense.board import Board
from selfsense.experiments.executor import Trial, timed_trials, trial_seed
from selfsense.sim import waveforms

__all__ = [
    "PAPER_FIG6",
    "CASES",
    "ONSET",
    "vm_transfers",
    "opposing_tone_phase",
    "fig6_hv",
    "emco_run",
    "fig6_trial",
    "fig6",
    "write_figure",
]

#: The seed's Fig. 6 numbers: RMSE (mm), percent error.
PAPER_FIG6 = {"rising": (0.04, 2.92), "constant": (0.07, 3.16), "falling": (0.05, 3.15)}
#: Case → (amplitude at the start, at the end), V.
CASES = {"rising": (0.0, 1500.0), "constant": (1500.0, 1500.0), "falling": (1500.0, 0.0)}
PANELS = {"rising": "c", "constant": "d", "falling": "e"}
OFFSET = 2300.0
FREQ = 0.1
LOAD = 0.137  # kg
ONSET = 3300.0  # V, the paper's
LEAD = 1.0  # s at the offset, discarded
BLOCK_TIME = 5e-3  # s per simulator / actuator block
#: Bins of ``|HV|`` (V) in which the capacitance error is reported: below and above the onset.
BELOW = (1500.0, 3200.0)
ABOVE = (3400.0, 3800.0)
#: Demodulation window per configuration (the board preset of the same name), samples.
WINDOWS = {"seed": 400, "upgrade": 1000}
#: Rates per configuration: (fs, f, window), fs and f from the board preset.
RATES = {k: (float(Board.preset(k).fs), float(Board.preset(k).f), n) for k, n in WINDOWS.items()}
#: A run whose solve fails on more than this fraction of its windows is not scored.
MAX_FAILED = 0.1


def vm_transfers(network: Any, f: float, ca: float) -> tuple[complex, complex]:
    """Small-signal transfers to Vm at ``f`` from the generator and from the HV source.

    Both come from the core's forward model, :func:`selfsense.forward` (seed Fig. S1,
    Zener off): ``Vm / Vg`` is its ``vm`` for a 1 V generator, ``Vm / Vhv`` its ``vm_hv``
    (the HV source in series with the supply's output network, as the simulator models
    it).

    Parameters
    ----------
    network : selfsense.Board
        Component values (Ω, F).
    f : float
        Frequency, Hz.
    ca : float
        Transducer capacitance, F.

    Returns
    -------
    (complex, complex)
        ``Vm / Vg`` and ``Vm / Vhv`` (V/V), with ``Vm = Vg − Vj``.
    """
    from selfsense.solve import forward

    if not (f > 0 and ca > 0):
        raise ValueError(f"vm_transfers: need f > 0 Hz and ca > 0 F, got {f}, {ca}")
    r = forward(float(ca), network.circuit, network.supply, f, 1.0)
    return complex(r.vm), complex(r.vm_hv)


def opposing_tone_phase(network: Any, f: float, ca: float) -> float:
    """Phase (rad) of the sensing tone that puts an HV-side ``cos(2πft)`` exactly against
    the sensing signal at Vm, for capacitance ``ca`` (F).

    Parameters
    ----------
    network : selfsense.Board
        Component values.
    f : float
        Sensing frequency, Hz.
    ca : float
        Capacitance at which the two are opposed, F.
    """
    h_gen, h_hv = vm_transfers(network, f, ca)
    return float((np.angle(h_hv) + math.pi - np.angle(h_gen)) % (2 * math.pi))


def fig6_hv(case: str, duration: float, lead: float = LEAD):
    """The Fig. 6 drive ``hv(t)`` (V): 2.3 kV + A(τ)·sin(2π·0.1·τ), ``τ = t − lead``.

    Parameters
    ----------
    case : {"rising", "constant", "falling"}
        Amplitude law (linear in time over ``duration``).
    duration : float
        Length of the driven part, s.
    lead : float
        Time at the offset first, s.
    """
    if case not in CASES:
        raise ValueError(f"case must be one of {tuple(CASES)}, got {case!r}")
    return waveforms.swept(OFFSET, *CASES[case], FREQ, FREQ, duration, lead)


def emco_run(
    case: str,
    duration: float = 40.0,
    config: str = "seed",
    seed: int = 0,
    amplitude: float = 12.0,
    zener_v: float = 13.0,
    interference: dict | None = None,
    supply_noise: bool = True,
    preset: str = "emco_c80_noise",
) -> dict:
    """One Fig. 6 run through the circuit simulator (see the module docstring).

    Parameters
    ----------
    case : {"rising", "constant", "falling"}
        Amplitude law.
    duration : float
        Driven time, s (after the 1 s lead-in).
    config : {"seed", "upgrade"}
        The board preset (:meth:`Board.seed`: 40 kHz / 1 kHz, 400-sample windows, or
        :meth:`Board.upgrade`: 1 MHz / 10 kHz, 1000), with ``amplitude`` and ``zener_v``.
    seed : int
        Noise seed.
    amplitude : float
        Sensing sine amplitude, V.
    zener_v : float
        The junction's Zener clamp voltage, V (the board's 13 V).
    interference : dict, optional
        ``frequency`` (Hz), ``onset`` (V), ``slope`` (V rms per V) of the converter
        oscillation (:func:`selfsense.sim.presets.emco_c80_noise`); None for none.
    supply_noise : bool
        Include the measured 0-2 kHz converter noise (the ADC and amplifier noise are
        always on).
    preset : {"emco_c80_noise", "emco_noise"}
        Supply-noise preset: :func:`~selfsense.sim.presets.emco_c80_noise` (above), or the
        older :func:`~selfsense.sim.presets.emco_noise` (the ripple files' rms read as a
        40 kHz ripple, and 0-2 kHz noise of 0.1 % of the HV; ``interference`` must be None).

    Returns
    -------
    dict
        Per window (at its last sample): ``t`` (s), ``ca`` (sensed, F; NaN where the solve
        failed), ``c_true`` (F), ``x_true`` (m), ``hv`` (V); and ``tone_phase`` (rad).
    """
    from selfsense._core import Simulator
    from selfsense.pipeline import build_pipeline, records
    from selfsense.sim import SimulationConfig, Tone, presets
    from selfsense.transducers import PeanoHasel, weight

    if config not in RATES:
        raise ValueError(f"config must be 'seed' or 'upgrade', got {config!r}")
    fs, f, n_win = RATES[config]
    if preset == "emco_noise":
        if interference is not None:
            raise ValueError(
                "preset 'emco_noise' uses the ripple oscillator itself: interference must be None"
            )
        noise = presets.emco_noise(seed)
    elif preset != "emco_c80_noise":
        raise ValueError(f"preset must be 'emco_c80_noise' or 'emco_noise', got {preset!r}")
    elif interference is not None:
        noise = presets.emco_c80_noise(
            seed,
            interference_frequency=interference["frequency"],
            onset=interference.get("onset", ONSET),
            slope=interference.get("slope", 1e-3),
        )
    else:
        noise = presets.emco_c80_noise(seed)
    if not supply_noise:
        noise.lf = ()
    board = Board.preset(config).replace(amplitude=float(amplitude), clamp={"v": zener_v})
    cfg = SimulationConfig(board=board, supply=presets.emco(), noise=noise)
    dev = PeanoHasel()
    load = weight(LOAD)
    # the sensing tone against the oscillation at the capacitance the actuator has at the onset
    phase = opposing_tone_phase(cfg.board, f, float(dev.quasi_static(ONSET, load).capacitance))
    cfg.tones = [Tone(float(amplitude), float(f), phase)]
    sim = Simulator(cfg.to_dict())
    hvf = fig6_hv(case, duration)
    gain, v_ctl = cfg.supply.gain, 5.0
    state = dev.initial_state(float(hvf(np.zeros(1))[0]), load)
    c_now = float(dev.observe(state)[0])
    sim.settle(float(hvf(np.zeros(1))[0]) / gain, c_now, math.inf)
    pipe = build_pipeline(f, window_length=n_win, board=cfg.board)
    B = int(round(BLOCK_TIME * fs))
    n = int(round((LEAD + duration) * fs))
    ca_in, x_in = np.full(B, c_now), np.full(B, float(dev.observe(state)[1]))
    est, ct, xt, hvt = [], [], [], []
    for b0 in range(0, n, B):
        m = min(B, n - b0)
        t = (b0 + np.arange(m)) / fs
        cmd = np.clip(hvf(t) / gain, 0.0, v_ctl)
        codes, rec = sim.process(m, cmd, np.ascontiguousarray(ca_in[:m]), None, True)
        est.append(records(pipe.process(codes))["ca"])
        hv = np.asarray(rec["vhv"])
        ct.append(ca_in[:m].copy())
        xt.append(x_in[:m].copy())
        hvt.append(hv)
        state, C, X = dev.step(state, hv, load, 1 / fs)
        ca_in, x_in = np.asarray(C, float), np.asarray(X, float)
    ca = np.concatenate(est)
    ends = np.arange(n_win - 1, n, n_win)[: ca.size]
    c_true, x_true, hv_at = (np.concatenate(a)[ends] for a in (ct, xt, hvt))
    return dict(
        t=(ends + 1) / fs,
        ca=ca[: ends.size],
        c_true=c_true,
        x_true=x_true,
        hv=hv_at,
        tone_phase=phase,
    )


def fig6_trial(task: Trial) -> dict:
    """One seeded Fig. 6 run (the function the executors map): :func:`emco_run` with
    ``task.params`` and ``seed=task.seed``; adds ``key``, ``seed`` and ``cpu_s``.

    Parameters
    ----------
    task : Trial
        Its ``params`` are :func:`emco_run`'s keywords.
    """
    t0 = time.process_time()
    out = emco_run(seed=task.seed % (2**63), **task.params)
    out.update(key=task.key, seed=task.seed, cpu_s=time.process_time() - t0)
    return out


#: The variants of :func:`fig6`: name → (label, emco_run keywords, trials: "n" or 1).
def _variants(slope: float, seed_trials: int, upgrade_duration: float) -> dict:
    itf = dict(frequency=1e3, onset=ONSET, slope=slope)
    up = dict(config="upgrade", duration=upgrade_duration)
    return {
        "preset_ripple": (
            "seed, the older emco_noise preset (files' ripple rms as a 40 kHz ripple)",
            dict(config="seed", preset="emco_noise"),
            1,
        ),
        "existing": (
            "seed, existing EMCO model (measured 0-2 kHz noise, no oscillation)",
            dict(config="seed"),
            1,
        ),
        "interference": (
            f"seed, + 1 kHz oscillation above 3.3 kV ({slope * 1e3:g} V rms/kV)",
            dict(config="seed", interference=itf),
            seed_trials,
        ),
        "x2_stock_clamp": (
            "seed, 24 V sensing sine, the board's 13 V Zener clamp",
            dict(config="seed", interference=itf, amplitude=24.0),
            1,
        ),
        "x2_30v_clamp": (
            "seed, 24 V sensing sine, clamp raised to 30 V",
            dict(config="seed", interference=itf, amplitude=24.0, zener_v=30.0),
            1,
        ),
        "upgrade": (
            "upgrade (10 kHz sensing), the same 1 kHz oscillation",
            dict(up, interference=itf),
            1,
        ),
        "upgrade_at_10k": (
            "upgrade, the oscillation moved to 10 kHz (worst case)",
            dict(up, interference=dict(itf, frequency=10e3)),
            1,
        ),
    }


def _noise(r: dict, n: int = 1) -> float:
    """Per-update noise of the relative capacitance error (%), from first differences (a
    slow bend does not count), after averaging ``n`` consecutive windows."""
    keep = r["t"] > LEAD
    rel = r["ca"][keep] / r["c_true"][keep] - 1
    m = rel.size // n * n
    a = rel[:m].reshape(-1, n).mean(axis=1)
    d = np.diff(a)
    d = d[np.isfinite(d)]
    return float(np.std(d) / math.sqrt(2) * 100) if d.size > 2 else math.nan


def _bin_error(r: dict, lo: float, hi: float) -> float:
    """Mean relative capacitance error (%) over windows with ``|HV|`` in [lo, hi)."""
    keep = (r["t"] > LEAD) & (r["hv"] >= lo) & (r["hv"] < hi) & np.isfinite(r["ca"])
    return float(np.mean(r["ca"][keep] / r["c_true"][keep] - 1) * 100) if keep.any() else math.nan


def fig6(
    n_trials: int = 3,
    duration: float = 40.0,
    upgrade_duration: float = 20.0,
    slope: float = 1e-3,
    seed: int = 0,
    variants: tuple[str, ...] | None = None,
    cases: tuple[str, ...] = tuple(CASES),
    executor: Any = "process",
    workers: int | None = None,
    progress: bool = True,
    scheduler: Any = None,
) -> dict:
    """Seed Fig. 6 in the circuit simulator, with the variants that show the distortion.

    Variants: ``preset_ripple`` (the older ``emco_noise`` preset), ``existing`` (the EMCO model with its measured 0-2 kHz noise only),
    ``interference`` (+ the 1 kHz oscillation above 3.3 kV; ``n_trials`` trials),
    ``x2_stock_clamp`` / ``x2_30v_clamp`` (the paper's mitigation: a 24 V sensing sine,
    with the board's 13 V Zener clamp and with a 30 V one), ``upgrade`` (1 MHz, 10 kHz
    sensing, the same 1 kHz oscillation) and ``upgrade_at_10k`` (the oscillation at the
    upgrade's sensing frequency).

    Parameters
    ----------
    n_trials : int
        Trials of the main (``interference``) variant; the others run one.
    duration : float
        Driven time per run, s (seed configuration).
    upgrade_duration : float
        Driven time of the upgrade's runs, s (shorter: 25× the samples).
    slope : float
        Growth of the oscillation above the onset, V rms per V.
    seed : int
        Base seed.
    variants : tuple of str, optional
        Subset of the variants (default all).
    cases : tuple of str
        Subset of ``"rising"``, ``"constant"``, ``"falling"`` (the calibration pools them).
    executor, workers, progress, scheduler
        See :func:`~selfsense.experiments.executor.run_trials`.

    Returns
    -------
    dict
        ``variants[name]``: ``label``, ``config``, ``cases[case]`` with ``rmse_mm`` and
        ``percent`` (mean, std over trials; NaN when the solve failed on more than
        :data:`MAX_FAILED` of the windows), ``noise_pct`` / ``noise_pct_100hz`` (per-update
        noise of the relative capacitance error, %, from first differences, and after
        averaging the windows to 10 ms),
        ``ca_err_below_pct`` / ``ca_err_above_pct`` (mean relative capacitance error in the
        ``|HV|`` bins :data:`BELOW` and :data:`ABOVE`, %), ``failed_frac`` (windows whose solve
        failed), ``trace`` (trial 0: ``t``, ``hv``, ``ca``, ``c_true``, ``x_true``,
        ``x_est``); and ``paper``, ``slope``, ``duration``, ``wall_s``, ``cpu_s``.
    """
    from selfsense.calibration import fit, percent_error, rmse

    allv = _variants(slope, n_trials, upgrade_duration)
    names = tuple(allv) if variants is None else tuple(variants)
    for v in names:
        if v not in allv:
            raise ValueError(f"unknown Fig. 6 variant {v!r}; choose from {tuple(allv)}")
    tasks = []
    for v in names:
        _, kw, nt = allv[v]
        for i in range(int(nt)):
            for c in cases:
                key = ("fig6", v, c, i)
                tasks.append(
                    Trial(
                        key,
                        dict(dict(duration=float(duration)), **kw, case=c),
                        trial_seed(seed, *key),
                    )
                )
    # the upgrade's runs are the long ones: first, for packing
    tasks.sort(key=lambda t: t.params.get("config") != "upgrade")
    desc = f"Fig. 6 ({len(tasks)} circuit runs)"
    res, wall = timed_trials(fig6_trial, tasks, executor, workers, progress, scheduler, desc)
    by = {t.key: r for t, r in zip(tasks, res, strict=True)}
    out: dict[str, Any] = dict(
        paper=PAPER_FIG6,
        slope=slope,
        duration=float(duration),
        wall_s=wall,
        cpu_s=float(sum(r["cpu_s"] for r in res)),
        variants={},
    )
    for v in names:
        label, kw, nt = allv[v]
        per_case: dict[str, dict[str, list]] = {
            c: dict(e=[], p=[], below=[], above=[], failed=[], noise=[], noise_100=[])
            for c in cases
        }
        traces = {}
        for i in range(int(nt)):
            runs = {c: by[("fig6", v, c, i)] for c in cases}
            keep = {c: (r["t"] > LEAD) & np.isfinite(r["ca"]) for c, r in runs.items()}
            ca_pool = np.concatenate([runs[c]["ca"][keep[c]] for c in cases])
            x_pool = np.concatenate([runs[c]["x_true"][keep[c]] for c in cases])
            cal = fit(ca_pool, x_pool, "poly2") if ca_pool.size >= 10 else None
            fs = RATES[kw.get("config", "seed")]
            per_10ms = max(1, int(round(0.01 * fs[0] / fs[2])))
            for c, r in runs.items():
                k = keep[c]
                est = cal(r["ca"]) if cal is not None else np.full(r["ca"].shape, np.nan)
                pc = per_case[c]
                failed = float(np.mean(~np.isfinite(r["ca"][r["t"] > LEAD])))
                scored = k.sum() > 1 and failed <= MAX_FAILED
                pc["e"].append(rmse(r["x_true"][k], est[k]) * 1e3 if scored else math.nan)
                pc["p"].append(percent_error(r["x_true"][k], est[k]) if scored else math.nan)
                pc["noise"].append(_noise(r) if scored else math.nan)
                pc["noise_100"].append(_noise(r, per_10ms) if scored else math.nan)
                pc["below"].append(_bin_error(r, *BELOW))
                pc["above"].append(_bin_error(r, *ABOVE))
                pc["failed"].append(failed)
                if i == 0:
                    traces[c] = dict(
                        t=r["t"],
                        hv=r["hv"],
                        ca=r["ca"],
                        c_true=r["c_true"],
                        x_true=r["x_true"],
                        x_est=est,
                    )

        def ms(a):
            a = np.asarray(a, float)
            if not np.isfinite(a).any():
                return (math.nan, math.nan)
            return (
                float(np.nanmean(a)),
                float(np.nanstd(a, ddof=1)) if np.isfinite(a).sum() > 1 else 0.0,
            )

        out["variants"][v] = dict(
            label=label,
            config=kw.get("config", "seed"),
            n_trials=int(nt),
            cases={
                c: dict(
                    rmse_mm=ms(pc["e"]),
                    percent=ms(pc["p"]),
                    ca_err_below_pct=ms(pc["below"])[0],
                    ca_err_above_pct=ms(pc["above"])[0],
                    failed_frac=float(np.mean(pc["failed"])),
                    noise_pct=ms(pc["noise"])[0],
                    noise_pct_100hz=ms(pc["noise_100"])[0],
                    panel=PANELS[c],
                    paper=PAPER_FIG6[c],
                    trace=traces[c],
                )
                for c, pc in per_case.items()
            },
        )
    return out


def write_figure(path: str, result: dict) -> str:
    """Fig. 6 panels: (c)-(e) true vs estimated displacement for the existing model and with
    the oscillation; (f) relative capacitance error against HV for every variant; (g) the
    falling case's capacitance, true vs sensed.

    Parameters
    ----------
    path : str
        Output PNG.
    result : dict
        :func:`fig6`.

    Returns
    -------
    str
        ``path``.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    V = result["variants"]
    fig = plt.figure(figsize=(14, 8.5))
    gs = fig.add_gridspec(2, 3)
    main = V.get("interference") or next(iter(V.values()))
    for j, c in enumerate(CASES):
        if c not in main["cases"]:
            continue
        a = fig.add_subplot(gs[0, j])
        C = main["cases"][c]
        tr = C["trace"]
        a.plot(tr["t"] - LEAD, tr["x_true"] * 1e3, "k-", lw=1.1, label="true")
        if "existing" in V and c in V["existing"]["cases"]:
            te = V["existing"]["cases"][c]["trace"]
            a.plot(
                te["t"] - LEAD,
                te["x_est"] * 1e3,
                "C0-",
                lw=0.6,
                alpha=0.7,
                label="estimate, existing EMCO model",
            )
        a.plot(
            tr["t"] - LEAD,
            tr["x_est"] * 1e3,
            "C3-",
            lw=0.6,
            alpha=0.8,
            label="estimate, + oscillation > 3.3 kV",
        )
        b = a.twinx()
        b.plot(tr["t"] - LEAD, tr["hv"] / 1e3, color="0.6", lw=0.6)
        b.axhline(ONSET / 1e3, color="0.6", ls=":", lw=0.8)
        b.set_ylabel("HV (kV)", color="0.5")
        m, p = C["rmse_mm"][0], C["percent"][0]
        pr = C["paper"]
        a.set(
            xlabel="t (s)",
            ylabel="displacement (mm)",
            title=f"({C['panel']}) amplitude {c}: {m:.3f} mm, {p:.2f} % (paper {pr[0]} mm, {pr[1]} %)",
        )
        a.title.set_fontsize(9)
        if j == 0:
            a.legend(loc="upper left", fontsize=7)
    a = fig.add_subplot(gs[1, :2])
    edges = np.arange(800.0, 4001.0, 100.0)
    mid = 0.5 * (edges[1:] + edges[:-1])
    for k, D in enumerate(V.values()):
        t_all = [D["cases"][c]["trace"] for c in D["cases"]]
        hv = np.concatenate([t["hv"][t["t"] > LEAD] for t in t_all])
        rel = np.concatenate([(t["ca"] / t["c_true"] - 1)[t["t"] > LEAD] for t in t_all]) * 100
        idx = np.digitize(hv, edges) - 1
        prof = np.array(
            [
                np.nanmean(rel[idx == i]) if np.isfinite(rel[idx == i]).any() else np.nan
                for i in range(mid.size)
            ]
        )
        failed = float(np.mean([C["failed_frac"] for C in D["cases"].values()]))
        if failed <= MAX_FAILED and np.isfinite(prof).any():
            a.plot(mid / 1e3, prof, "-o", ms=3, color=f"C{k}", label=D["label"])
        else:  # a broken readout (the clamp conducting): its errors would swamp the others
            a.plot(
                [],
                [],
                "-o",
                color=f"C{k}",
                label=f"{D['label']}: not plotted, {100 * failed:.0f} % of the solves fail",
            )
    a.axvline(ONSET / 1e3, color="0.5", ls=":")
    a.axhline(0, color="0.5", lw=0.5)
    a.set(
        xlabel="HV at the actuator (kV)",
        ylabel="sensed / true capacitance − 1 (%), mean per 100 V",
        title="(f) capacitance readout error against HV (all three cases, trial 0)",
    )
    a.legend(fontsize=7)
    a = fig.add_subplot(gs[1, 2])
    for v, style in (("existing", "C0-"), ("interference", "C3-"), ("x2_30v_clamp", "C2-")):
        if v in V and "falling" in V[v]["cases"]:
            tr = V[v]["cases"]["falling"]["trace"]
            sl = (tr["t"] > LEAD) & (tr["t"] < LEAD + 12)
            a.plot(
                tr["t"][sl] - LEAD,
                tr["ca"][sl] * 1e9,
                style,
                lw=0.6,
                label=V[v]["label"].split(",", 1)[-1],
            )
            truth = tr
    if "falling" in main["cases"]:
        sl = (truth["t"] > LEAD) & (truth["t"] < LEAD + 12)
        a.plot(truth["t"][sl] - LEAD, truth["c_true"][sl] * 1e9, "k-", lw=1.2, label="true")
    a.set(xlabel="t (s)", ylabel="C (nF)", title="(g) falling case, first cycle: capacitance")
    a.legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
