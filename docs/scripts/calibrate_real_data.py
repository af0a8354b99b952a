"""Align and calibrate the seed paper's EMCO C80 recordings; print the table of
docs/calibration.md and draw docs/figures/calibration_real.png.

    python docs/scripts/calibrate_real_data.py [--data DIR] [--figure PATH] [--json DIR]

DIR defaults to <repo>/../shared/data/emco-c80. Needs matplotlib for the figure.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from selfsense.align import align, pair, refine_lag, resample
from selfsense.calibration import fit_polynomial, metrics, phase_lag, select_model
from selfsense.io import emco_c80_loads, load_emco_c80

REPO = Path(__file__).resolve().parents[2]


def drive_frequency(t: np.ndarray, y: np.ndarray, rate: float = 20.0) -> float:
    """Fundamental of the drive, Hz: the largest FFT peak of the (uniformly resampled) truth."""
    g, v = resample(t, y, rate)
    v = np.nan_to_num(v - np.nanmean(v))
    spec = np.abs(np.fft.rfft(v * np.hanning(v.size)))
    f = np.fft.rfftfreq(v.size, 1 / rate)
    spec[f < 0.01] = 0
    return float(f[int(np.argmax(spec))])


def analyse(data: Path, load: str) -> dict:
    cap, las = load_emco_c80(data, load)
    al = refine_lag(cap, las, align(cap, las))
    p = pair(cap, las, al)
    naive = fit_polynomial(p.x, p.y, 2, robust=None, input_unit="arbitrary")
    sel = select_model(p.x, p.y, input_unit="arbitrary")
    best = sel.best
    est = best(p.x)
    m = metrics(p.y, est)
    m2 = metrics(p.y, naive(p.x))
    f = drive_frequency(p.t, p.y)
    rate = 50.0
    _, e_u = resample(p.t, est, rate)
    _, y_u = resample(p.t, p.y, rate)
    pl = phase_lag(e_u, y_u, 1 / rate, f=f)
    return {
        "load": load,
        "cap": cap,
        "las": las,
        "al": al,
        "pair": p,
        "best": best,
        "sel": sel,
        "naive": naive,
        "m": m,
        "m2": m2,
        "f": f,
        "pl": pl,
    }


def table(rows: list[dict]) -> str:
    head = (
        "| load | lag by correlation (s) | refined lag (s) | method | r | peak ratio | onset agreement (s) | points used (dropped) | "
        "2nd-order R² | 2nd-order RMSE (mm) | best form (CV) | R² | RMSE (mm) | NRMSE | % error | residual lag (ms / °) |"
    )
    sep = "| " + " | ".join(["---"] * (head.count("|") - 1)) + " |"
    out = [head, sep]
    for r in rows:
        al, m, m2, pl = r["al"], r["m"], r["m2"], r["pl"]
        out.append(
            f"| {r['load']} | {al.correlation_lag:+.3f} | {al.lag:+.3f} | {al.method} | {al.correlation:.3f} | {al.peak_ratio:.3f} | "
            f"{al.onset_agreement:.2f} | {m['n']} ({r['pair'].n_dropped}) | {m2['r2']:.4f} | {m2['rmse'] * 1e3:.4f} | "
            f"{r['sel'].best_form} | {m['r2']:.4f} | {m['rmse'] * 1e3:.4f} | {m['nrmse']:.4f} | {m['percent_error']:.2f} | "
            f"{pl.seconds * 1e3:+.0f} / {pl.degrees:+.2f} |"
        )
    return "\n".join(out)


def cv_table(rows: list[dict]) -> str:
    forms = [t["form"] for t in rows[0]["sel"].table]
    out = [
        "| load | " + " | ".join(f"{f}" for f in forms) + " |",
        "| " + " | ".join(["---"] * (len(forms) + 1)) + " |",
    ]
    for r in rows:
        cells = []
        for t in r["sel"].table:
            s = f"{t['cv_rmse'] * 1e3:.4f} ({t['cv_rmse_all'] * 1e3:.4f})"
            cells.append(f"**{s}**" if t["form"] == r["sel"].best_form else s)
        out.append(f"| {r['load']} | " + " | ".join(cells) + " |")
    return "\n".join(out)


def figure(rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = len(rows)
    fig, axes = plt.subplots(
        n, 2, figsize=(13, 2.7 * n), gridspec_kw={"width_ratios": [1, 2.4]}, squeeze=False
    )
    for ax, r in zip(axes, rows, strict=True):
        p, best, m = r["pair"], r["best"], r["m"]
        est = best(p.x) * 1e3
        y = p.y * 1e3
        sd = m["residual_std"] * 1e3
        a = ax[0]
        a.plot(y, est, ".", ms=1.0, alpha=0.3, color="C0", rasterized=True)
        lims = np.array([y.min(), y.max()])
        a.plot(lims, lims, "k-", lw=0.8)
        for k, ls in ((1, "--"), (2, ":")):
            a.plot(lims, lims + k * sd, "r" + ls, lw=0.8)
            a.plot(lims, lims - k * sd, "r" + ls, lw=0.8, label=f"±{k}σ" if k else None)
        a.set_xlabel("laser displacement (mm)")
        a.set_ylabel("estimate (mm)")
        a.set_title(
            f"{r['load']}: {r['sel'].best_form}, R² = {m['r2']:.4f}, RMSE = {m['rmse'] * 1e3:.3f} mm",
            fontsize=9,
        )
        h = a.get_lines()
        a.legend(
            [h[0], h[1], h[2], h[4]],
            ["samples", "y = x", "±1σ residual", "±2σ residual"],
            fontsize=7,
            loc="upper left",
            markerscale=6,
        )
        b = ax[1]
        b.plot(p.t, y, "k-", lw=0.8, label="laser (truth, shifted by the lag)")
        b.plot(p.t, est, "C1-", lw=0.7, alpha=0.9, label="estimate from the board's DFT output")
        b.set_xlabel("board time (s)")
        b.set_ylabel("displacement (mm)")
        al = r["al"]
        b.set_title(
            f"lag {al.lag:+.3f} s ({al.method}), r = {al.correlation:.3f}, points {m['n']}",
            fontsize=9,
        )
        b.legend(fontsize=7, loc="upper right")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=REPO.parent / "shared" / "data" / "emco-c80")
    ap.add_argument(
        "--figure", type=Path, default=REPO / "docs" / "figures" / "calibration_real.png"
    )
    ap.add_argument(
        "--json", type=Path, default=None, help="write each load's calibration JSON here"
    )
    args = ap.parse_args(argv)
    if not args.data.is_dir():
        print(f"no recordings at {args.data}", file=sys.stderr)
        return 2
    rows = [analyse(args.data, load) for load in emco_c80_loads(args.data)]
    print(table(rows))
    print()
    print(cv_table(rows))
    print()
    freqs = ", ".join(f"{r['load']} {r['f']:.4f} Hz" for r in rows)
    rates = ", ".join(f"{r['load']} {r['al'].rate:.2f} Hz" for r in rows)
    print(f"drive frequency (FFT peak of the laser): {freqs}")
    print(f"rate of the common time base used by align: {rates}")
    if args.json:
        args.json.mkdir(parents=True, exist_ok=True)
        for r in rows:
            r["best"].input_name, r["best"].input_unit = "DFT output", "a.u."
            r["best"].to_json(args.json / f"calibration_{r['load']}.json")
    figure(rows, args.figure)
    print(f"figure: {args.figure}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
