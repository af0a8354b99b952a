"""Reproduce the seed paper's Figs. 2b, 2d, 3, 4, 5 and 6 in simulation, in the seed
configuration and the proposed upgrade; write ``docs/figures/paper_*.png``,
``docs/figures/fig4_realtime.png``, ``docs/figures/fig6_emco.png`` and ``docs/reproduction.md``.

    python docs/scripts/reproduce_paper.py                 # process pool on every core
    python docs/scripts/reproduce_paper.py --scheduler tcp://host:8786   # a Dask cluster
    python docs/scripts/reproduce_paper.py --quick         # 2 trials, for a smoke test

Run from the repository root.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import pathlib
import platform
import time

import numpy as np
from selfsense.experiments import (
    PAPER,
    SensingConfig,
    default_workers,
    fig2b,
    fig2d,
    fig3,
    fig5,
    write_figures,
)
from selfsense.experiments import emco as fig6_mod
from selfsense.experiments import realtime as fig4_mod

ROOT = pathlib.Path(__file__).resolve().parents[2]


def _f(x, nd=4):
    return "n/a" if x is None or (isinstance(x, float) and not np.isfinite(x)) else f"{x:.{nd}f}"


def _pm(m, s, nd=3):
    return f"{m:.{nd}f} ± {s:.1e}"


def main() -> None:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument(
        "--executor",
        default=None,
        help="local | process | dask (default: process, or dask with --scheduler)",
    )
    ap.add_argument("--workers", type=int, default=None, help="processes (default: every core)")
    ap.add_argument("--scheduler", default=None, help="Dask scheduler address")
    ap.add_argument(
        "--trials", type=int, default=10, help="trials per Fig. 3 condition, seed configuration"
    )
    ap.add_argument(
        "--upgrade-trials",
        type=int,
        default=5,
        help="trials per condition in the upgrade (default 5: its runs cost ~6x the seed's)",
    )
    ap.add_argument(
        "--fig4-trials", type=int, default=5, help="trials per Fig. 4 case, seed configuration"
    )
    ap.add_argument(
        "--fig4-upgrade-trials", type=int, default=2, help="trials per Fig. 4 case in the upgrade"
    )
    ap.add_argument("--fig6-trials", type=int, default=3, help="trials of the main Fig. 6 variant")
    ap.add_argument(
        "--quick", action="store_true", help="2 trials, 2 Fig. 5 cycles, shorter Figs. 4 and 6"
    )
    ap.add_argument("--quiet", action="store_true", help="no progress bars")
    ap.add_argument("--out", default=str(ROOT / "docs"), help="docs directory")
    a = ap.parse_args()
    f4_dur, f6_dur, f6_up_dur = 20.0, 40.0, 20.0
    if a.quick:
        a.trials = a.upgrade_trials = 2
        a.fig4_trials, a.fig4_upgrade_trials, a.fig6_trials = 2, 1, 2
        f4_dur, f6_dur, f6_up_dur = 10.0, 20.0, 10.0
    up_trials = a.upgrade_trials
    ex = dict(executor=a.executor, workers=a.workers, scheduler=a.scheduler, progress=not a.quiet)
    ex1 = dict(ex, executor=a.executor or ("dask" if a.scheduler else "process"))
    workers = a.workers or default_workers()
    walls = {}
    t_all = time.perf_counter()

    def timed(name, fn, **kw):
        t0 = time.perf_counter()
        r = fn(**kw)
        walls[name] = time.perf_counter() - t0
        print(f"{name}: {walls[name]:.1f} s")
        return r

    f2b = {c: timed(f"Fig. 2b ({c})", fig2b, config=c, **ex1) for c in ("seed", "upgrade")}
    f2b_quiet = timed("Fig. 2b (seed, noise off)", fig2b, config="seed", noise=False, **ex1)
    f2d = {c: timed(f"Fig. 2d ({c})", fig2d, config=c, **ex1) for c in ("seed", "upgrade")}
    f3 = timed("Fig. 3 (seed)", fig3, config="seed", n_trials=a.trials, **ex)
    f3u = timed("Fig. 3 (upgrade)", fig3, config="upgrade", n_trials=up_trials, **ex)
    cyc = 2 if a.quick else 5
    f5 = {c: timed(f"Fig. 5 ({c})", fig5, config=c, cycles=cyc, **ex1) for c in ("seed", "upgrade")}
    # Fig. 4: the calibration of each actuator is its Fig. 3 poly2, run inside the core pipeline
    f4 = {
        c: timed(
            f"Fig. 4 ({c})",
            fig4_mod.fig4,
            config=c,
            n_trials=nt,
            duration=f4_dur,
            calibrations={d: r["devices"][d]["calibration"] for d in r["devices"]},
            **ex,
        )
        for c, nt, r in (("seed", a.fig4_trials, f3), ("upgrade", a.fig4_upgrade_trials, f3u))
    }
    f6 = timed(
        "Fig. 6 (circuit simulator)",
        fig6_mod.fig6,
        n_trials=a.fig6_trials,
        duration=f6_dur,
        upgrade_duration=f6_up_dur,
        **ex,
    )
    total = time.perf_counter() - t_all

    figdir = pathlib.Path(a.out) / "figures"
    write_figures(str(figdir), f2b=f2b["seed"], f2d=f2d["seed"], f3=f3, f3_up=f3u, f5=f5["seed"])
    fig4_mod.write_figure(str(figdir / "fig4_realtime.png"), f4["seed"], f4["upgrade"])
    fig6_mod.write_figure(str(figdir / "fig6_emco.png"), f6)
    md = render(f2b, f2b_quiet, f2d, f3, f3u, f5, walls, total, workers, a, up_trials, cyc)
    md = md.replace(FIG46_MARK, render_fig4(f4, a) + "\n" + render_fig6(f6, f6_dur, f6_up_dur))
    (pathlib.Path(a.out) / "reproduction.md").write_text(md)
    print(f"wrote {a.out}/reproduction.md and figures; total {total:.1f} s")


FIG46_MARK = "<!-- fig4-fig6 -->"


def _ms(x, nd=3):
    m, sd = x
    return "n/a" if not np.isfinite(m) else f"{m:.{nd}f} ± {sd:.{nd}f}"


def render_fig4(f4, a) -> str:
    """The Fig. 4 section of reproduction.md."""
    S, U = f4["seed"], f4["upgrade"]
    names = {"peano": "Peano-HASEL 200 g", "folded": "folded HASEL 150 g"}
    rows = []
    for (d, c), C in S["cases"].items():
        Cu = U["cases"][(d, c)]
        pr = C["paper"]
        rows.append(
            f"| ({C['panel']}) {names[d]}, amplitude {c} | {pr[0]:.2f} / {pr[1]:.2f} | "
            f"{_ms(C['rmse_mm'])} / {_ms(C['percent'], 2)} | {_ms(Cu['rmse_mm'])} / {_ms(Cu['percent'], 2)} | "
            f"{C['range_mm']:.2f} |"
        )
    table = "\n".join(rows)
    pe = [C["percent"][0] for C in S["cases"].values()]
    pe_u = [C["percent"][0] for C in U["cases"].values()]
    # which case is worst / best per device, ours and the paper's
    order = []
    for d in names:
        ours = {c: S["cases"][(d, c)]["percent"][0] for (dd, c) in S["cases"] if dd == d}
        paper = {c: S["cases"][(d, c)]["paper"][1] for c in ours}
        rank = lambda m: (max(m, key=m.get), min(m, key=m.get))  # noqa: E731
        (w, b), (pw, pb) = rank(ours), rank(paper)
        same = "as in the paper" if (w, b) == (pw, pb) else f"the paper: worst {pw}, best {pb}"
        order.append(f"{names[d]}: worst {w}, best {b} ({same})")
    up = "lower" if np.mean(pe_u) < np.mean(pe) else "higher"
    return f"""## Fig. 4: real-time validation, the calibration running in the core

Code: `selfsense.experiments.realtime`. The drive is the seed's: a 3.25 kV-offset sine whose
frequency rises 0.1 → 2 Hz (linearly, over {S["duration"]:g} s: our choice, the paper gives no
duration) while the amplitude (a/b) rises 0.5 → 2.25 kV, (c/d) stays at 2.25 kV, (e/f) falls
2.25 → 0.5 kV, on the Fig. 3 actuators (Peano-HASEL 200 g, folded HASEL 150 g), Trek-like
amplifier, quasi-static sensing source as in Figs. 2-5. The calibration of each actuator is
its Fig. 3 2nd-order polynomial (fitted offline on the Fig. 3 characterisation in the same
configuration) and is **evaluated inside the fused core pipeline**
(`pipeline.build_pipeline(..., calibration=cal)` → `_core.Pipeline`), which is fed the ADC
codes in 250-sample chunks as they are simulated; the displacement compared with the truth
is the pipeline's own per-window output `x`. Over every window of every trial it differs from
the Python `Calibration` evaluated on the pipeline's capacitance by at most
{max(S["core_max_abs_diff_m"], U["core_max_abs_diff_m"]):.1e} m (both are the same core map;
`tests/test_experiments_fig4_fig6.py` also checks it against a NumPy evaluation of the
coefficients). {S["n_trials"]} trials per case in the seed configuration, {U["n_trials"]} in the
upgrade; ± is one standard deviation across trials (ADC noise only, hence tiny).

| case | paper RMSE (mm) / % | ours, seed: RMSE (mm) / % | ours, upgrade: RMSE (mm) / % | our range (mm) |
| --- | --- | --- | --- | --- |
{table}

Percent error is 100 × RMSE / range of the true displacement (the paper's numbers fit this:
0.05 mm at 1.81 % means a 2.8 mm range). Our percent errors ({min(pe):.1f}-{max(pe):.1f} % in the
seed configuration) compare with the paper's 1.5-3.4 %; our RMSEs in mm are larger because the
model HASELs' strokes are several times the seed's (see "Idealised transducers" above), and
the error scales with the stroke. Ordering of the cases: {"; ".join(order)}. What is left is
the actuator's dynamics (the capacitance, set by zipping, leads the displacement at the load,
Fig. 3h-i, and grows with frequency: the sweeps end at 2 Hz), not the sensing, so the
upgrade's faster, less noisy sensing gives {up} errors ({min(pe_u):.1f}-{max(pe_u):.1f} %), for the
reason given under Fig. 3.

![Fig. 4](figures/fig4_realtime.png)
"""


def render_fig6(f6, dur, up_dur) -> str:
    """The Fig. 6 section of reproduction.md."""
    from selfsense import Board
    from selfsense.experiments.emco import ONSET, vm_transfers
    from selfsense.transducers import PeanoHasel, weight

    V = f6["variants"]

    def fmt(x, nd=2):
        return "n/a" if not np.isfinite(x) else (f"{x:+.{nd}f}" if abs(x) < 100 else f"{x:+.3g}")

    rows = []
    for D in V.values():
        for c, C in D["cases"].items():
            pr = C["paper"]
            rows.append(
                f"| {D['label']} | ({C['panel']}) {c} | {pr[0]:.2f} / {pr[1]:.2f} | "
                f"{_ms(C['rmse_mm'])} / {_ms(C['percent'], 2)} | {fmt(C['ca_err_below_pct'])} | "
                f"{fmt(C['ca_err_above_pct'])} | "
                f"{'n/a' if not np.isfinite(C['noise_pct']) else format(C['noise_pct'], '.2f')} | "
                f"{100 * C['failed_frac']:.0f} |"
            )
    table = "\n".join(rows)
    get = lambda v, c, k: V.get(v, {}).get("cases", {}).get(c, {}).get(k, float("nan"))  # noqa: E731
    ca_on = float(PeanoHasel().quasi_static(ONSET, weight(0.137)).capacitance)
    tr = {f: vm_transfers(Board.seed(), f, ca_on) for f in (1e3, 10e3)}
    sens = {f: abs(vm_transfers(Board.seed(), f, 1.01 * ca_on)[0]) / abs(tr[f][0]) - 1 for f in tr}
    return f"""## Fig. 6: the EMCO C80 set-up, through the circuit simulator

Code: `selfsense.experiments.emco` (supply noise: `selfsense.sim.presets.emco_c80_noise`).
Every run goes through the time-domain circuit simulator (`selfsense.sim`, the Rust
`Simulator`): the control input (HV / 1600, 0-5 V) drives the EMCO C80-like model (40 ms
dead time, 40 ms active rise, 0.35 s passive fall), the network is integrated in charge form
(so the HV-coupled current `d(Ca·v)/dt` is in the readout), the converter's output noise is
added, and the board's chains and 12-bit ADCs give the codes, which stream through a
sensing-only fused pipeline. The Peano-HASEL carries 137 g (the base load of the authors'
EMCO recordings in `../shared/data/emco-c80`; the paper does not give Fig. 6's) and is
stepped every 5 ms under the simulated HV. Drive: 0.1 Hz, 2.3 kV offset, amplitude (c)
0 → 1.5 kV, (d) 1.5 kV, (e) 1.5 → 0 kV, linear over {dur:g} s ({up_dur:g} s in the upgrade, whose
runs cost ≈ 10× more), after a 1 s lead-in. As in the paper the displacement is estimated
**offline**, by a 2nd-order polynomial fitted on the pooled capacitance and true displacement
of the three cases of each trial. The main variant has {V.get("interference", {}).get("n_trials", 0)} seeded
trials (± is their standard deviation), the others one.

**What is modelled and what is assumed.**

* *Measured:* the C80's output noise below 2 kHz, from the authors' ripple files
  (`sim.presets.EMCO_LF_RMS`: 1.8-2.0 V rms at 1.6-5.7 kV, 16.6 V rms at 7.15 kV where the
  converter oscillates near its limit), as a one-pole 2 kHz noise whose rms follows the HV.
  The EMCO's step-response figures (dead time, rise, fall) are the middle of the measured ranges.
* *From the paper, taken literally:* above 3.3 kV an interference appears "at the same
  frequency but out of phase with the sensing signal". We model it as an oscillation of the
  converter's output at 1 kHz (the seed's sensing frequency) whose rms is 0 up to 3.3 kV and
  grows by {f6["slope"] * 1e3:g} V rms per kV above it, phased exactly against the sensing
  signal at Vm (the phase comes from the network's two transfers to Vm,
  `experiments.emco.opposing_tone_phase`, at the actuator's capacitance at 3.3 kV).
* *Assumed:* the growth law and its level ({f6["slope"] * 1e3:g} V rms/kV, i.e.
  {f6["slope"] * 500:.2g} V rms at 3.8 kV; a parameter of `fig6`) and the exact phase lock. The
  unloaded ripple files show no such component below 5.7 kV (0.2-0.3 V rms in 0.9-1.1 kHz),
  only at 7.15 kV (5.0 V rms); with the actuator and the board connected the converter may
  start oscillating earlier, which is what the paper's 3.3 kV suggests, but we have no
  recording of it.
* *Not simulated:* the switching ripple. The files' ≈ 137 kHz line (11-62 V rms as read) is
  unreliable through the uncompensated divider, and read as recorded it keeps the board's
  13 V Zener clamp conducting: the older `emco_noise` preset, which puts those rms values at
  40 kHz, fails to solve on {100 * get("preset_ripple", "constant", "failed_frac"):.0f} % of the
  windows of the constant case and reads garbage on the rest (first rows), which the real board
  evidently does not do. The simulator has one ripple oscillator, and here it carries the
  1 kHz interference instead.

| variant | case | paper RMSE (mm) / % | ours: RMSE (mm) / % | Ca error at 1.5-3.2 kV (%) | Ca error at 3.4-3.8 kV (%) | Ca noise per update (%) | failed solves (%) |
| --- | --- | --- | --- | --- | --- | --- | --- |
{table}

"Ca error" is the mean of sensed / true capacitance − 1 over the windows whose HV lies in
the bin (the rising case reaches only ≈ 3.5 kV, at its last crest; the falling case ≈ 3.7 kV,
at its first). "Ca noise" is the window-to-window scatter of that ratio (from first
differences, so a slow bend does not count). Runs whose solve fails on more than 10 % of the
windows are not scored. Reading it:

* **The existing EMCO model does not distort above 3.3 kV** (Ca error above 3.4 kV
  {fmt(get("existing", "constant", "ca_err_above_pct"))} % in the constant case, against
  {fmt(get("existing", "constant", "ca_err_below_pct"))} % below): its noise is broadband and
  incoherent, so it scatters the readout ({get("existing", "constant", "noise_pct"):.1f} % per update) at
  every HV but does not bend it. The mechanism is not in it, and its percent errors
  ({get("existing", "rising", "percent")[0]:.2f} / {get("existing", "constant", "percent")[0]:.2f} /
  {get("existing", "falling", "percent")[0]:.2f} %) are the paper's order already.
* **With the converter oscillation the readout is pulled down above 3.3 kV**
  ({fmt(get("interference", "constant", "ca_err_above_pct"))} % in the constant case,
  {fmt(get("interference", "falling", "ca_err_above_pct"))} % in the falling one, mean over the bin;
  {fmt(get("interference", "constant", "ca_err_below_pct"))} % below), as the paper describes: the
  oscillation cancels part of the sensing signal at Vm, and a smaller Vm reads as a smaller
  capacitance. The flattened crests are visible in panels (c)-(e) and (g), the onset in (f).
  The offline poly2 absorbs part of the bend; the percent errors rise to
  {get("interference", "rising", "percent")[0]:.2f} / {get("interference", "constant", "percent")[0]:.2f} /
  {get("interference", "falling", "percent")[0]:.2f} % (paper 2.92 / 3.16 / 3.15 %). The size of
  that rise follows the assumed level, not a measurement.
* **The paper's mitigation, a larger sensing amplitude, is blocked on this board by its own
  clamp.** At 24 V the junction's sensing swing exceeds the 13 V Zener clamp and
  {100 * get("x2_stock_clamp", "constant", "failed_frac"):.0f} % of the solves fail. With the clamp
  raised to 30 V (a board change we assume), the doubled signal takes the bend from
  {fmt(get("interference", "constant", "ca_err_above_pct"))} to
  {fmt(get("x2_30v_clamp", "constant", "ca_err_above_pct"))} % and the noise from
  {get("interference", "constant", "noise_pct"):.1f} to {get("x2_30v_clamp", "constant", "noise_pct"):.1f} % per
  update (constant case): the interference and the noise stay, the signal doubles.
* **The upgrade moves the sensing tone away from the oscillation.** At 10 kHz a 1 kHz
  oscillation falls on a null of the 1 ms rectangular window and the bend disappears
  ({fmt(get("upgrade", "constant", "ca_err_above_pct"))} % above 3.4 kV); an oscillation at the new
  sensing frequency brings it back ({fmt(get("upgrade_at_10k", "constant", "ca_err_above_pct"))} %,
  last rows). Which of the two a real C80 does is not known. The upgrade's per-update noise is
  {"higher" if get("upgrade", "constant", "noise_pct") > get("existing", "constant", "noise_pct") else "lower"}
  ({get("upgrade", "constant", "noise_pct"):.1f} % against {get("existing", "constant", "noise_pct"):.1f} %;
  {get("upgrade", "constant", "noise_pct_100hz"):.1f} % when its windows are averaged to the seed's
  10 ms) because the board's Rm = 31.1 kΩ and Cf = 3 nF were chosen for 1 kHz: at 10 kHz the
  HV side couples {abs(tr[10e3][1]):.2f} V/V into Vm (against {abs(tr[1e3][1]):.2f} at 1 kHz), while
  a 1 % change of Ca moves Vm by only {100 * sens[10e3]:.2f} % (against {100 * sens[1e3]:.2f} %).
  `selfsense design` picks Rm for a given frequency; these runs keep the seed's board.

![Fig. 6](figures/fig6_emco.png)
"""


def render(f2b, f2b_quiet, f2d, f3, f3u, f5, walls, total, workers, a, up_trials, cyc) -> str:
    S, U = SensingConfig.seed(), SensingConfig.upgrade()
    rows = []

    def row(q, paper, s, u):
        rows.append(f"| {q} | {paper} | {s} | {u} |")

    row(
        "Fig. 2b DEA ΔC/C0 RMSE",
        PAPER["fig2b_rmse"],
        _f(f2b["seed"]["rmse"]),
        _f(f2b["upgrade"]["rmse"]),
    )
    row(
        "Fig. 2b peak ΔC/C0 (model / sensed)",
        "not stated",
        f"{f2b['seed']['peak_model']:.3f} / {f2b['seed']['peak_sensed']:.3f}",
        f"{f2b['upgrade']['peak_model']:.3f} / {f2b['upgrade']['peak_sensed']:.3f}",
    )
    row(
        "Fig. 2d stretch sensor ΔC/C0 RMSE",
        PAPER["fig2d_rmse"],
        _f(f2d["seed"]["rmse"]),
        _f(f2d["upgrade"]["rmse"]),
    )
    for d, name in (("peano", "Peano-HASEL 200 g"), ("folded", "folded HASEL 150 g")):
        Ds, Du = f3["devices"][d], f3u["devices"][d]
        row(
            f"Fig. 3e-f R² ({name}), pooled calibration data",
            PAPER[f"fig3_r2_{d}"],
            _f(Ds["r2"]),
            _f(Du["r2"]),
        )
        As, Au = Ds["amplitude"], Du["amplitude"]
        row(
            f"Fig. 3g NRMSE, mean over 0.5-2.5 kV ({name})",
            "≈ 0.04",
            f"{np.mean(As['nrmse_mean']):.3f} ({As['nrmse_mean'].min():.3f}-{As['nrmse_mean'].max():.3f})",
            f"{np.mean(Au['nrmse_mean']):.3f} ({Au['nrmse_mean'].min():.3f}-{Au['nrmse_mean'].max():.3f})",
        )
        Fs, Fu = Ds["frequency"], Du["frequency"]
        le1 = Fs["values"] <= 1.0
        row(
            f"Fig. 3h NRMSE, max over 0.1-1 Hz ({name})",
            "< 0.10",
            f"{Fs['nrmse_mean'][le1].max():.3f}",
            f"{Fu['nrmse_mean'][le1].max():.3f}",
        )
        for fq in (2.0, 3.0, 5.0):
            i = int(np.argmin(abs(Fs["values"] - fq)))
            row(
                f"Fig. 3h NRMSE at {fq:g} Hz ({name})",
                "worse than ≤ 1 Hz (text; values only in the figure)",
                _pm(Fs["nrmse_mean"][i], Fs["nrmse_std"][i]),
                _pm(Fu["nrmse_mean"][i], Fu["nrmse_std"][i]),
            )
        for fq in (1.0, 5.0):
            i = int(np.argmin(abs(Fs["values"] - fq)))
            row(
                f"Fig. 3i lag of estimate behind truth at {fq:g} Hz, deg ({name})",
                "the cause of the loss above 1 Hz (text; values only in the figure)",
                _pm(Fs["lag_deg_mean"][i], Fs["lag_deg_std"][i], 2),
                _pm(Fu["lag_deg_mean"][i], Fu["lag_deg_std"][i], 2),
            )
    n5s, n5u = f5["seed"]["noise_pp_pF"], f5["upgrade"]["noise_pp_pF"]
    row(
        "Fig. 5 capacitance noise p-p, no HV, 0 g (pF)",
        PAPER["fig5_noise_pp_no_hv_pF"],
        _f(n5s["no_hv_0g"], 3),
        _f(n5u["no_hv_0g"], 4),
    )
    row(
        "Fig. 5 capacitance noise p-p, 5.5 kV, 0 g (pF)",
        PAPER["fig5_noise_pp_hv_0g_pF"],
        _f(n5s["hv_0g"], 3),
        _f(n5u["hv_0g"], 4),
    )
    row(
        "Fig. 5 capacitance noise p-p, 5.5 kV, 100 g (pF)",
        PAPER["fig5_noise_pp_hv_100g_pF"],
        _f(n5s["hv_100g"], 3),
        _f(n5u["hv_100g"], 4),
    )
    for key, lab in (
        ("detect_20g_fresh", "fresh actuator"),
        ("detect_20g_retained", "after the trapezoid (charge retained)"),
    ):
        ds, du = f5["seed"][key], f5["upgrade"][key]
        row(
            f"Fig. 5 20 g at 0 V, {lab}: ΔC (pF), detected?",
            "detected" if key.endswith("fresh") else "not reported",
            f"{ds['delta_pF']:.3g}, {'yes' if ds['detected'] else 'no'}",
            f"{du['delta_pF']:.3g}, {'yes' if du['detected'] else 'no'}",
        )
    table = "\n".join(rows)

    def freq_table(res):
        out = [
            "| device | f (Hz) | "
            + " | ".join(f"{v:g}" for v in res["devices"]["peano"]["frequency"]["values"])
            + " |",
            "| --- | --- | "
            + " | ".join("---" for _ in res["devices"]["peano"]["frequency"]["values"])
            + " |",
        ]
        for d, D in res["devices"].items():
            F = D["frequency"]
            out.append(f"| {d} | NRMSE | " + " | ".join(f"{m:.3f}" for m in F["nrmse_mean"]) + " |")
            out.append(
                f"| {d} | lag (deg) | " + " | ".join(f"{m:+.1f}" for m in F["lag_deg_mean"]) + " |"
            )
        return "\n".join(out)

    def amp_table(res):
        vals = res["devices"]["peano"]["amplitude"]["values"]
        out = [
            "| device | amplitude (kV) | " + " | ".join(f"{v / 1e3:g}" for v in vals) + " |",
            "| --- | --- | " + " | ".join("---" for _ in vals) + " |",
        ]
        for d, D in res["devices"].items():
            A = D["amplitude"]
            out.append(f"| {d} | NRMSE | " + " | ".join(f"{m:.3f}" for m in A["nrmse_mean"]) + " |")
            out.append(
                f"| {d} | RMSE (mm) | " + " | ".join(f"{m:.3f}" for m in A["rmse_mm_mean"]) + " |"
            )
        return "\n".join(out)

    lat_s = S.window_length / (2 * S.fs) * 1e3
    lat_u = U.window_length / (2 * U.fs) * 1e3
    wt = "\n".join(f"| {k} | {v:.1f} |" for k, v in walls.items())
    P = f3["devices"]["peano"]
    Fo = f3["devices"]["folded"]
    std_max = max(
        float(np.max(D[t]["nrmse_std"]))
        for D in f3["devices"].values()
        for t in ("amplitude", "frequency")
    )
    cpu = f3["cpu_s"]
    return f"""# The seed paper's experiments, reproduced in simulation

Generated by `python docs/scripts/reproduce_paper.py` ({_dt.datetime.now(_dt.UTC):%Y-%m-%d %H:%M} UTC,
{workers} worker processes on `{platform.node() or "this machine"}`; executor
`{a.executor or ("dask" if a.scheduler else "process")}`). Code: `selfsense.experiments.paper`
(the experiments) and `selfsense.experiments.executor` (the pluggable executor). Tests:
`tests/test_experiments.py`.

**Signal path of every run.** HV command (DAC updated at 1 kHz) → `control.Amplifier`
(Trek 50/12-like: ×5000, 20 kHz bandwidth, 12 mA limit) → the transducer's block `step`
(`selfsense.transducers`) → `control.SensingSource` (the sensing network solved exactly for
each sample's capacitance, the board's chain and ADC, white ADC noise of 0.5 codes rms) →
a sensing-only fused pipeline (`pipeline.build_pipeline`, rectangular windows) →
capacitance per window. The truth is the model's displacement / capacitance at the last
sample of each window, i.e. when the estimate becomes available in real time, so the
estimate carries the window's latency ({lat_s:.1f} ms seed, {lat_u:.1f} ms upgrade).

| configuration | ADC | sensing sine | window | update |
| --- | --- | --- | --- | --- |
| seed | {S.fs / 1e3:g} kHz, `trek_board("seed")` (`Board.seed()`, Trek network) | {S.f / 1e3:g} kHz | {S.window_length} samples | {1 / S.update_period:g} Hz |
| upgrade | {U.fs / 1e6:g} MHz, `trek_board("upgrade")` (`Board.upgrade()`, Trek network) | {U.f / 1e3:g} kHz | {U.window_length} samples | {1 / U.update_period:g} Hz |

## What is simulated, and what is not

* **Quasi-static sensing (Figs. 2-5).** `SensingSource` takes the network at its steady
  state for each sample's capacitance. **Not modelled there:** the HV-coupled current
  `v·dC/dt`, the HV supply's ripple (the seed's ≈ 40 kHz) and its 0-2 kHz noise, electrode
  resistance changes, cable pickup. **Fig. 6** runs through the full circuit simulator
  (`selfsense.sim`) instead, which has the HV-coupled current, the EMCO model and its noise
  (section "Fig. 6" below).
* **The only noise is white ADC noise** (0.5 codes rms on both channels, the same in both
  configurations). The seed's trial-to-trial spread also came from the actuators, the laser
  and the HV noise; ours comes from ADC noise alone, so our error bars are tiny (largest
  NRMSE standard deviation over 10 trials: {std_max:.1e}).
* **Idealised transducers** (`docs/transducers.md`): the HASEL models are 2-D two-arc
  zipping models with phenomenological damping and a first-order hydraulic lag τh = 15 ms
  between zipping (which sets C) and the displacement at the load. Their strokes
  ({P["range_mm"]:.1f} mm Peano, {Fo["range_mm"]:.1f} mm folded over these drives) exceed the seed's
  (≈ 3 mm / ≈ 1 mm inferred from Fig. 4), and nothing in them is fitted to the seed's data.
* **Fig. 4** (real-time validation, the calibration running inside the core pipeline on the
  streamed codes) and **Fig. 6** (EMCO C80, circuit simulator) have their own sections below.

## Side by side

Ours are means over trials (Fig. 3: {a.trials} trials per condition in the seed configuration,
{up_trials} in the upgrade); "± " is one standard deviation across trials.

| quantity | paper | ours, seed | ours, upgrade |
| --- | --- | --- | --- |
{table}

With ADC noise off, the Fig. 2b RMSE is {f2b_quiet["rmse"]:.4f} (quantisation without dither).

### Fig. 3 in detail (seed configuration)

Calibration: one 2nd-order polynomial per actuator, fitted on the pooled capacitance and true
displacement of all trials of all amplitudes and of the frequencies ≤ 1 Hz (the paper's
procedure); R² per trial {P["r2_trials"][0]:.4f} ± {P["r2_trials"][1]:.1e} (Peano) and
{Fo["r2_trials"][0]:.4f} ± {Fo["r2_trials"][1]:.1e} (folded). Runs: 0.5 s lead-in (discarded),
then 5 cycles (3 cycles at 0.1 and 0.2 Hz).

{amp_table(f3)}

{freq_table(f3)}

Upgrade:

{freq_table(f3u)}

![Fig. 3](figures/paper_fig3.png)

![Fig. 2](figures/paper_fig2.png)

![Fig. 5](figures/paper_fig5.png)

*Fig. 5 trace: the seed configuration, {cyc} cycles of the 0.05 Hz trapezoid (10 s rise,
4 s hold, 4 s fall, 2 s at 0 V), 20 g, charge retention κ = 0.35, τr = 40 s; retained voltage
after 5 cycles {f5["seed"]["v_retained_end"]:.0f} V.*

{FIG46_MARK}

## Where our numbers differ from the paper's, and why

* **Fig. 2b/2d are better than the paper's** ({f2b["seed"]["rmse"]:.4f} vs 0.0299,
  {f2d["seed"]["rmse"]:.4f} vs 0.0048): our "optical" and "laser" references are the model's exact
  stretch at the same instant, so the RMSE holds only the sensing error (ADC noise ≈
  {n5s["no_hv_0g"]:.1f} pF p-p on 63 pF and 32 pF, and the {lat_s:.0f} ms window latency against a
  changing signal). The paper's include camera/laser error, synchronisation, the DEA's
  viscoelastic creep and the passive annulus, none of which is modelled.
* **Fig. 3 R² ({P["r2"]:.4f} / {Fo["r2"]:.4f} vs 0.992 / 0.987) and the amplitude NRMSE** are in
  the paper's range but slightly better: the capacitance noise here is ADC noise only
  (≈ 1 pF p-p against a ≈ 1.7 nF span), not the seed's ≈ 50-100 pF p-p HV noise, so what is left
  is the poly2 misfit of the C → x map and the dynamic (hydraulic-lag, asymmetric damping)
  hysteresis. The NRMSE is largest at the smallest amplitude (0.5 kV), where the range is smallest.
* **NRMSE against frequency** follows the paper's shape (well below 0.10 up to 1 Hz, rising
  beyond) because the model's hydraulic lag τh = 15 ms was chosen to reproduce that
  shape; it is not a prediction.
* **Phase.** In the model the capacitance (zipping) *leads* the displacement at the load by
  atan(2πf·τh), so the estimate leads the truth (negative lag here, ≈ 25° at 5 Hz from the
  actuator), and the window latency ({lat_s:.0f} ms, 9° at 5 Hz) partly cancels it in the seed
  configuration. The paper plots a positive "lag" growing with frequency; whether its sign
  convention matches ours cannot be told from the text.
* **What the upgrade improves, and what it does not.** The upgrade cuts the capacitance
  noise {n5s["no_hv_0g"] / n5u["no_hv_0g"]:.0f}× without HV and {n5s["hv_0g"] / n5u["hv_0g"]:.0f}× at 5.5 kV
  (Fig. 5 rows; ADC noise only), the latency from {lat_s:.0f} ms to {lat_u:.1f} ms, and updates 10×
  faster. In this model that does **not** improve the NRMSE at 1-5 Hz or the phase: the
  error there is the actuator's own lead of capacitance over displacement, which the faster
  sensor measures more faithfully, so the estimate's lead *grows* by about the removed
  latency (≈ 8° at 5 Hz) once the seed's window no longer offsets it, and the NRMSE at 5 Hz
  rises from {f3["devices"]["peano"]["frequency"]["nrmse_mean"][-1]:.3f} to
  {f3u["devices"]["peano"]["frequency"]["nrmse_mean"][-1]:.3f} (Peano); for the same reason the
  amplitude-sweep NRMSE is slightly higher in the upgrade. (The paper itself claims only the
  1 kHz update rate for the upgrade; an improvement of the NRMSE and the phase above 1 Hz
  would follow if that loss were sensing latency, and in this model it is not.) A static calibration cannot remove it; a dynamic one (a lead-lag or
  first-order filter with τh on the estimate, fitted on the ≤ 1 Hz data) would, and the faster
  updates are what make such a filter usable above a few Hz.
* **Fig. 5 noise with HV on** ({n5s["hv_0g"]:.2f} pF vs 100 pF p-p): the HV noise is not modelled
  (see above); our "HV on" number is the ADC noise at the zipped capacitance (2.5 nF). The
  no-HV noise ({n5s["no_hv_0g"]:.2f} pF vs ≈ 1 pF p-p) agrees in order of magnitude.
* **Detecting 20 g at 0 V.** In the ideal (inextensible-film) HASEL model a fresh actuator at
  0 V does not deform under load, so the 20 g changes C by
  {f5["seed"]["detect_20g_fresh"]["delta_pF"]:.1e} pF: *not* detectable, unlike the paper. The real
  pouch stretches and its unzipped gap narrows under load, which the model does not include.
  With the charge retained after the trapezoid ({f5["seed"]["v_retained_end"]:.0f} V), the actuator
  re-activates at 0 V and adding 20 g changes C by {f5["seed"]["detect_20g_retained"]["delta_pF"]:.0f} pF,
  easily detected.

## Wall times

{workers} worker processes; Fig. 3 in the seed configuration ran 2 actuators × 13 conditions ×
{a.trials} trials = {f3["n_runs"]} runs ({cpu:.0f} s of worker CPU in the trial functions) in
**{walls["Fig. 3 (seed)"]:.0f} s**; the upgrade's {f3u["n_runs"]} runs (25× more samples each) took
{walls["Fig. 3 (upgrade)"]:.0f} s. Everything: {total:.0f} s. (Worker CPU / (workers × wall) for Fig. 3:
{cpu / (workers * walls["Fig. 3 (seed)"]):.0%}; well below 100 % means the machine was shared.)

| step | wall (s) |
| --- | --- |
{wt}

## What remains

* The "HV on" noise of Fig. 5 through the circuit simulator (Fig. 6 now uses it; Fig. 5 still
  uses the quasi-static source).
* Fig. 6's oscillation law (onset, growth, phase) is assumed: a recording of the C80's output
  with the actuator and board connected, above 3.3 kV, would replace it by a measurement.
* Trial-to-trial variation of the actuators (fabrication spread, temperature) to give
  error bars comparable with the paper's.
* A dynamic calibration (compensating the zipping-displacement lag) to show what the
  upgrade's 1 kHz updates buy above 1 Hz.
"""


if __name__ == "__main__":
    main()
