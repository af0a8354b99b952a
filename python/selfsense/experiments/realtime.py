"""Seed Fig. 4: real-time validation, with the calibration running in the core on streamed data.

The Peano-HASEL (200 g) and the folded HASEL (150 g) of Fig. 3 are driven by the
Trek 50/12-like amplifier with a 3.25 kV-offset sine whose frequency rises linearly from
0.1 to 2 Hz over the run while its amplitude

* (a/b) rises 0.5 → 2.25 kV,
* (c/d) stays at 2.25 kV,
* (e/f) falls 2.25 → 0.5 kV

(linear in time; the paper does not say how fast either changes: the sweep law and the
duration, 20 s by default, are our assumptions). The calibration is the 2nd-order
polynomial fitted offline on a Fig.-3-style characterisation of the same actuator (the
Fig. 3 result itself when given, else a one-trial characterisation run here). It is
**placed inside the fused core pipeline** (:func:`selfsense.pipeline.build_pipeline` →
``_core.Pipeline``), which is fed the simulated ADC stream in 250-sample chunks (not
aligned with the windows, as packets from a serial link would arrive), and its per-window
displacement output is compared with the model's true displacement at the instant each
window closes.

The signal path is that of :mod:`selfsense.experiments.paper` (Trek-like amplifier →
transducer → quasi-static sensing source with white ADC noise → pipeline); every trial is a
seeded :class:`~selfsense.experiments.executor.Trial`.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from selfsense.errors import UnknownNameError
from selfsense.experiments.executor import Trial, timed_trials, trial_seed
from selfsense.experiments.paper import LOADS, SensingConfig, _device, sense
from selfsense.sim import waveforms

__all__ = ["PAPER_FIG4", "CASES", "fig4_hv", "fig4_trial", "characterise", "fig4"]

#: The seed's Fig. 4 numbers: RMSE (mm) and percent error per case.
PAPER_FIG4 = {
    ("peano", "rising"): (0.05, 1.81),
    ("peano", "constant"): (0.07, 1.95),
    ("peano", "falling"): (0.04, 1.50),
    ("folded", "rising"): (0.03, 3.33),
    ("folded", "constant"): (0.03, 3.36),
    ("folded", "falling"): (0.02, 2.58),
}

#: Case → (amplitude at the start, amplitude at the end), V.
CASES = {"rising": (500.0, 2250.0), "constant": (2250.0, 2250.0), "falling": (2250.0, 500.0)}
#: Panel letters of the seed's figure.
PANELS = {
    ("peano", "rising"): "a",
    ("folded", "rising"): "b",
    ("peano", "constant"): "c",
    ("folded", "constant"): "d",
    ("peano", "falling"): "e",
    ("folded", "falling"): "f",
}
OFFSET = 3250.0
F_START, F_END = 0.1, 2.0
LEAD = 0.5  # s at the offset before the sweep starts (discarded)
CHUNK = 250  # samples per pipeline call


def fig4_hv(case: str, duration: float, lead: float = LEAD):
    """The Fig. 4 drive: ``hv(t)`` (V) for an array of times (s).

    Parameters
    ----------
    case : {"rising", "constant", "falling"}
        Amplitude law (see the module docstring).
    duration : float
        Length of the sweep, s (the frequency goes 0.1 → 2 Hz linearly over it).
    lead : float
        Time at the offset before the sweep, s.

    Returns
    -------
    callable
        ``3250 + A(τ)·sin(2π(f0·τ + (f1 − f0)·τ²/(2·duration)))`` with ``τ = t − lead``
        clipped to ``[0, duration]``.
    """
    if case not in CASES:
        raise UnknownNameError(
            f"case must be one of {tuple(CASES)}, got {case!r}", parameter="case", value=case
        )
    return waveforms.swept(OFFSET, *CASES[case], F_START, F_END, duration, lead)


def fig4_trial(task: Trial) -> dict[str, Any]:
    """One seeded Fig. 4 run (the function the executors map).

    Parameters
    ----------
    task : Trial
        ``params``: ``device``, ``case``, ``duration`` (s), ``config`` (a
        :meth:`~selfsense.experiments.paper.SensingConfig.named` name), ``calibration`` (a :class:`selfsense.calibration.Calibration`),
        ``noise_codes`` and ``chunk`` (samples per pipeline call).

    Returns
    -------
    dict
        The :class:`~selfsense.experiments.paper.SensedRun` arrays (``x_est`` is the
        core pipeline's output), plus ``key``, ``seed``, ``cpu_s``.
    """
    from selfsense.transducers import weight

    p = task.params
    cfg = SensingConfig.named(p.get("config", "seed"), p.get("noise_codes", 0.5))
    t0 = time.process_time()
    dur = float(p.get("duration", 20.0))
    run = sense(
        _device(p["device"]),
        LEAD + dur,
        cfg,
        task.seed,
        hv=fig4_hv(p["case"], dur),
        load=weight(LOADS[p["device"]]),
        calibration=p["calibration"],
        chunk=p.get("chunk", CHUNK),
    )
    out: dict[str, Any] = run.as_dict()
    out.update(key=task.key, seed=task.seed, cpu_s=time.process_time() - t0)
    return out


def characterise(
    config: str = "seed",
    devices: tuple[str, ...] = ("peano", "folded"),
    seed: int = 0,
    cycles: int | None = None,
    executor: Any = "local",
    workers: int | None = None,
    progress: bool = False,
    scheduler: Any = None,
) -> dict[str, Any]:
    """A one-trial Fig.-3-style characterisation: the 2nd-order calibration per device.

    Parameters
    ----------
    config : str
        :meth:`~selfsense.experiments.paper.SensingConfig.named`: ``"seed"``, ``"upgrade"``
        or another board preset or board file.
    devices : tuple of str
        ``"peano"`` and/or ``"folded"``.
    seed : int
        Base seed.
    cycles : int, optional
        Cycles per run (default: Fig. 3's).
    executor, workers, progress, scheduler
        See :func:`~selfsense.experiments.executor.run_trials`.

    Returns
    -------
    dict
        Device → :class:`selfsense.calibration.Calibration` (fitted on all amplitudes at
        0.5 Hz and the frequencies 0.1-1 Hz at 2.5 kV, as Fig. 3 does).
    """
    from selfsense.experiments.paper import AMPLITUDES, fig3

    r = fig3(
        config=config,
        n_trials=1,
        devices=devices,
        amplitudes=AMPLITUDES,
        frequencies=(0.1, 0.2, 0.5, 1.0),
        cycles=cycles,
        seed=seed,
        executor=executor,
        workers=workers,
        progress=progress,
        scheduler=scheduler,
    )
    return {d: r["devices"][d]["calibration"] for d in devices}


def fig4(
    config: str = "seed",
    n_trials: int = 5,
    calibrations: dict[str, Any] | None = None,
    devices: tuple[str, ...] = ("peano", "folded"),
    cases: tuple[str, ...] = tuple(CASES),
    duration: float = 20.0,
    seed: int = 0,
    noise_codes: float = 0.5,
    chunk: int = CHUNK,
    executor: Any = "process",
    workers: int | None = None,
    progress: bool = True,
    scheduler: Any = None,
) -> dict[str, Any]:
    """Seed Fig. 4: real-time validation with the calibration in the core pipeline.

    Parameters
    ----------
    config : str
        :meth:`~selfsense.experiments.paper.SensingConfig.named`: ``"seed"``, ``"upgrade"``
        or another board preset or board file (the calibration must come from the same
        configuration).
    n_trials : int
        Seeded trials per (device, case).
    calibrations : dict, optional
        Device → :class:`selfsense.calibration.Calibration` (capacitance in F →
        displacement in m), e.g. ``fig3(...)["devices"][d]["calibration"]``. Default: a
        one-trial characterisation (:func:`characterise`).
    devices : tuple of str
        ``"peano"`` and/or ``"folded"``.
    cases : tuple of str
        Any of ``"rising"``, ``"constant"``, ``"falling"``.
    duration : float
        Sweep length, s (after a 0.5 s lead-in at the offset, discarded).
    seed : int
        Base seed of the trials.
    noise_codes : float
        ADC noise, codes rms.
    chunk : int
        Samples per pipeline call.
    executor, workers, progress, scheduler
        See :func:`~selfsense.experiments.executor.run_trials`.

    Returns
    -------
    dict
        ``cases[(device, case)]`` with ``rmse_mm`` and ``percent`` (mean, std over trials),
        ``range_mm`` (mean), ``paper`` (RMSE mm, %), ``panel`` and ``trace`` (trial 0:
        ``t``, ``hv``, ``x_true``, ``x_est``, ``ca``); ``core_max_abs_diff_m``: the largest
        difference between the core pipeline's output and the Python calibration evaluated
        on the pipeline's own capacitance, over every window of every trial; plus
        ``calibrations``, ``config``, ``n_trials``, ``duration``, ``wall_s``, ``cpu_s``.
    """
    from selfsense.calibration import percent_error, rmse

    if calibrations is None:
        calibrations = characterise(
            config,
            devices,
            seed=seed,
            executor=executor,
            workers=workers,
            progress=progress,
            scheduler=scheduler,
        )
    tasks = []
    for d in devices:
        for c in cases:
            for i in range(int(n_trials)):
                key = ("fig4", config, d, c, i)
                tasks.append(
                    Trial(
                        key,
                        dict(
                            device=d,
                            case=c,
                            duration=float(duration),
                            config=config,
                            calibration=calibrations[d],
                            noise_codes=noise_codes,
                            chunk=int(chunk),
                        ),
                        trial_seed(seed, *key),
                    )
                )
    desc = f"Fig. 4 ({config}, {len(tasks)} runs)"
    res, wall = timed_trials(fig4_trial, tasks, executor, workers, progress, scheduler, desc)
    out: dict[str, Any] = dict(
        config=config,
        n_trials=int(n_trials),
        duration=float(duration),
        wall_s=wall,
        cpu_s=float(sum(r["cpu_s"] for r in res)),
        calibrations=calibrations,
        cases={},
    )
    worst = 0.0
    for d in devices:
        for c in cases:
            rows = [r for t, r in zip(tasks, res, strict=True) if t.key[2] == d and t.key[3] == c]
            e, p, rng = [], [], []
            for r in rows:
                keep = (r["t"] > LEAD) & np.isfinite(r["x_est"])
                e.append(rmse(r["x_true"][keep], r["x_est"][keep]) * 1e3)
                p.append(percent_error(r["x_true"][keep], r["x_est"][keep]))
                rng.append(float(np.ptp(r["x_true"][keep])) * 1e3)
                fin = np.isfinite(r["ca"])
                worst = max(
                    worst,
                    float(
                        np.max(np.abs(r["x_est"][fin] - calibrations[d](r["ca"][fin])), initial=0.0)
                    ),
                )

            def sd(v):
                return float(np.std(v, ddof=1)) if len(v) > 1 else 0.0

            r0 = rows[0]
            out["cases"][(d, c)] = dict(
                rmse_mm=(float(np.mean(e)), sd(e)),
                percent=(float(np.mean(p)), sd(p)),
                range_mm=float(np.mean(rng)),
                paper=PAPER_FIG4[(d, c)],
                panel=PANELS[(d, c)],
                trace=dict(
                    t=r0["t"], hv=r0["hv"], x_true=r0["x_true"], x_est=r0["x_est"], ca=r0["ca"]
                ),
            )
    out["core_max_abs_diff_m"] = worst
    return out


def write_figure(path: str, seed_result: dict, upgrade_result: dict | None = None) -> str:
    """Six panels (a-f), true vs in-core estimated displacement, seed configuration (and the
    upgrade's estimate overlaid when given).

    Parameters
    ----------
    path : str
        Output PNG.
    seed_result : dict
        :func:`fig4` in the seed configuration.
    upgrade_result : dict, optional
        :func:`fig4` in the upgrade.

    Returns
    -------
    str
        ``path``.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = {"peano": "Peano-HASEL 200 g", "folded": "folded HASEL 150 g"}
    fig, ax = plt.subplots(3, 2, figsize=(13, 9.5), sharex=True)
    for j, d in enumerate(("peano", "folded")):
        for i, c in enumerate(CASES):
            a = ax[i, j]
            C = seed_result["cases"].get((d, c))
            if C is None:
                a.axis("off")
                continue
            tr = C["trace"]
            a.plot(tr["t"] - LEAD, tr["x_true"] * 1e3, "k-", lw=1.1, label="true")
            a.plot(
                tr["t"] - LEAD,
                tr["x_est"] * 1e3,
                "C3--",
                lw=0.9,
                label="in-core estimate, seed 100 Hz",
            )
            if upgrade_result is not None and (d, c) in upgrade_result["cases"]:
                tu = upgrade_result["cases"][(d, c)]["trace"]
                a.plot(
                    tu["t"] - LEAD,
                    tu["x_est"] * 1e3,
                    "C0:",
                    lw=0.8,
                    label="in-core estimate, upgrade 1 kHz",
                )
            m, s = C["rmse_mm"]
            pm, ps = C["percent"]
            pr = C["paper"]
            a.set(
                ylabel="displacement (mm)",
                title=f"({C['panel']}) {names[d]}, amplitude {c}: RMSE {m:.3f} mm, {pm:.2f} % "
                f"(paper {pr[0]:.2f} mm, {pr[1]:.2f} %)",
            )
            a.title.set_fontsize(8)
            if i == 2:
                a.set_xlabel("t (s): frequency 0.1 → 2 Hz, 3.25 kV offset")
            if i == 0 and j == 0:
                a.legend(loc="upper left", fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
