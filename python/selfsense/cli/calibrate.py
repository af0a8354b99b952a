"""Fit a calibration from a sensed-capacitance recording and a displacement recording made
by independent instruments: align them (clock offset, sign, irregular sampling; refuses
when ambiguous), pair them, choose the calibration form by cross-validation (or take the
one given), and write the calibration JSON, a report and a plot.

Each input is a two-column CSV (value, time in s) like the authors' ``capacitance_*.csv``
and ``laser_*.csv``, or a ``selfsense.io`` recording with columns ``t`` and a value column
(``ca`` or ``x``)."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from selfsense.cli._output import emit, table

HELP = "capacitance + displacement recordings (aligned automatically) -> calibration JSON, report, plot"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "capacitance", help="sensed input: CSV (value, t) or a recording with columns t, ca"
    )
    p.add_argument("displacement", help="truth: CSV (value, t) or a recording with columns t, x")
    p.add_argument(
        "-o",
        "--output",
        default="calibration.json",
        help="calibration JSON (default calibration.json)",
    )
    p.add_argument(
        "--form",
        default="auto",
        help="'auto' (cross-validated choice), 'poly2', 'polyN', 'exponential', 'monotone'",
    )
    p.add_argument(
        "--displacement-scale",
        type=float,
        default=1e-3,
        help="multiplies the displacement column to get metres (default 1e-3: mm)",
    )
    p.add_argument("--max-lag", type=float, help="bound of the lag search, s")
    p.add_argument("--plot", default="calibration.png", help="figure path ('' for none)")


def _read(path: str, scale: float, name: str):
    from selfsense.io.tables import read_csv_recording

    p = Path(path)
    if p.suffix.lower() == ".npz" or (
        p.suffix.lower() == ".csv"
        and p.read_text(errors="ignore").startswith("# selfsense-recording")
    ):
        from selfsense.io import load

        r = load(p)
        col = next(c for c in r.columns if c != "t")
        return (np.asarray(r["t"], float), np.asarray(r[col], float) * scale)
    return read_csv_recording(p, scale=scale, name=name)


def run(args: argparse.Namespace) -> int:
    from selfsense.align import align, pair
    from selfsense.calibration import fit, metrics, select_model

    cap = _read(args.capacitance, 1.0, "capacitance")
    dis = _read(args.displacement, args.displacement_scale, "displacement")
    al = align(cap, dis, max_lag=args.max_lag)
    pr = pair(cap, dis, al, apply_sign=True)
    if args.form == "auto":
        cal = select_model(pr.x, pr.y).best
    else:
        cal = fit(pr.x, pr.y, args.form)
    m = metrics(pr.y, cal(pr.x))
    Path(args.output).write_text(cal.to_json())
    if args.plot:
        _plot(pr, cal, args.plot)
    rows = [
        ["lag (s)", f"{al.lag:.3f}"],
        ["sign", f"{al.sign:+d}"],
        ["points", str(len(pr.x))],
        ["form", cal.form],
        ["R²", f"{m['r2']:.4f}"],
        ["RMSE (m)", f"{m['rmse']:.3e}"],
        ["NRMSE", f"{m['nrmse']:.4f}"],
    ]
    emit(
        args,
        table(["quantity", "value"], rows) + f"\ncalibration: {args.output}",
        {
            "lag": al.lag,
            "sign": al.sign,
            "points": len(pr.x),
            "form": cal.form,
            "r2": m["r2"],
            "rmse": m["rmse"],
            "nrmse": m["nrmse"],
        },
    )
    return 0


def _plot(pr, cal, path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    est = cal(pr.x)
    res = pr.y - est
    sd = float(np.std(res))
    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 3.8))
    a.plot(pr.t, pr.y * 1e3, lw=1, label="truth")
    a.plot(pr.t, est * 1e3, lw=1, label="estimate")
    a.set_xlabel("time (s)")
    a.set_ylabel("displacement (mm)")
    a.legend()
    a.grid(alpha=0.3)
    lim = [np.nanmin(pr.y) * 1e3, np.nanmax(pr.y) * 1e3]
    b.plot(pr.y * 1e3, est * 1e3, ".", ms=2)
    b.plot(lim, lim, "k-", lw=1)
    b.fill_between(
        lim,
        [v - 2 * sd * 1e3 for v in lim],
        [v + 2 * sd * 1e3 for v in lim],
        color="k",
        alpha=0.1,
        label="±2σ residual",
    )
    b.set_xlabel("true (mm)")
    b.set_ylabel("estimated (mm)")
    b.legend()
    b.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
